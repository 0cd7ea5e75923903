// The eye-in-hand camera (METHOD.md s.1-2): the measured target pose h(q), its exact
// Jacobian H(q), and the distance- and angle-dependent measurement noise N(q); and the
// Model that bundles robot, camera, target, motion noise and control period.
#pragma once

#include <string>

#include "vsplan/common.hpp"
#include "vsplan/robot.hpp"

namespace vsplan {

/// Measurement noise stds (METHOD.md s.1), with d = |c_t_o| (m) and phi = angle between the
/// camera's z axis and c_t_o (rad):
///   [k_xy d + floor_t, k_xy d + floor_t, k_z d + floor_t,
///    k_rxy phi^2 + floor_r, k_rxy phi^2 + floor_r, k_rz phi^2 + floor_r]
/// (m for the translation, rad for theta-u). With `constant` set the stds are `constant_std`.
struct VSPLAN_EXPORT CameraNoise {
  double k_xy = 0.005, k_z = 0.008, k_rxy = 0.035, k_rz = 0.042;
  double floor_t = 1e-4, floor_r = 1e-4;
  bool constant = false;
  Vec6 constant_std = Vec6::Zero();

  /// A constant-noise model with the given stds (6), m and rad.
  static CameraNoise constant_noise(const Vec6& stds);
  /// Throws std::invalid_argument naming the coefficient unless all are finite and >= 0
  /// and the stds cannot reach zero: floor_r > 0 (phi reaches 0 on the optical axis) and
  /// floor_t > 0 unless k_xy, k_z > 0 (d > 0 in front of the camera); constant stds > 0.
  void validate() const;
  /// The six stds at distance d and viewing angle phi.
  Vec6 stds(double d, double phi) const;
};

/// The nearest the target may be to the camera along its optical axis (c_t_o z), m. Nearer
/// (or behind), a pose measurement is not meaningful: the noise model of docs/method.md s.1
/// assumes a target at a distance in front, and at the lens the pose degenerates. The camera
/// counts such a target as not visible.
inline constexpr double kMinTargetDepth = 0.01;

/// The one check that the camera sees the target: throws std::invalid_argument, naming
/// `what` (e.g. "at the capture pose"), unless cTo puts it at least kMinTargetDepth in
/// front of the camera.
VSPLAN_EXPORT void check_target_depth(const Mat4& cTo, const std::string& what);

/// A camera rigidly mounted on the tool frame (the flange when there is no tool).
class VSPLAN_EXPORT EyeInHandCamera {
 public:
  /// \param hand_eye eTc, tool frame -> camera frame (4x4 rigid).
  EyeInHandCamera(const Mat4& hand_eye, const CameraNoise& noise = CameraNoise());

  const Mat4& hand_eye() const { return eTc_; }
  const CameraNoise& noise() const { return noise_; }

  /// cTo = (bTe eTc)^-1 bTo.
  Mat4 camera_to_target(const Mat4& bTe, const Mat4& bTo) const;

  /// z = [c_t_o (m); theta-u of c_R_o (rad), theta in [0, pi]] at q. Throws
  /// std::invalid_argument if the target is not in front of the camera (c_t_o z < kMinTargetDepth).
  Vec6 measure(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;
  /// H = dz/dq (6 x dof), exact (the theta-u interaction matrix, no small-angle shortcut).
  Mat measurement_jacobian(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;
  /// N(q): diagonal 6x6 covariance of the measurement noise.
  Mat6 noise_cov(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;

  /// Hot path, no checks and no heap allocation: from the tool pose bTe and the tool
  /// Jacobian J (6 x dof, base frame, at the tool point, rows [v; w]) fills
  /// z (6), H (6 x dof, may be null) and the noise variances (6, may be null).
  /// Returns false (and leaves the outputs unspecified) when the target is not in front
  /// of the camera (c_t_o z < kMinTargetDepth).
  bool evaluate(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                Eigen::Ref<Mat>* H, Vec6* noise_var) const;

 private:
  Mat4 eTc_;
  Mat4 cTe_;
  CameraNoise noise_;
};

/// Everything fixed about one capture: the arm, its camera, the target bTo, the
/// per-period joint noise stds sigma_j (rad, METHOD.md s.1: M = diag(sigma^2)) and the
/// control period tau (s). Immutable; cheap to copy.
class VSPLAN_EXPORT Model {
 public:
  Model(const Robot& robot, const EyeInHandCamera& camera, const Mat4& target, const Vec& joint_noise_std,
        double tau);

  const Robot& robot() const { return robot_; }
  const EyeInHandCamera& camera() const { return camera_; }
  /// bTo, the target in the base frame; also the capture pose of the tool frame.
  const Mat4& target() const { return target_; }
  const Vec& joint_noise_std() const { return sigma_; }
  double tau() const { return tau_; }
  int dof() const { return robot_.dof(); }
  /// M = diag(sigma^2), dof x dof.
  Mat motion_cov() const;

 private:
  Robot robot_;
  EyeInHandCamera camera_;
  Mat4 target_;
  Vec sigma_;
  double tau_;
};

}  // namespace vsplan
