// Cameras (docs/method.md s.1-2, s.9): the abstract Camera (measured target pose h(q), its
// Jacobian H(q), noise covariance N(q), measurement bias b(q), visibility, a simulated
// measurement) and the paper's
// eye-in-hand camera; and the Model that bundles robot, camera, target, motion noise and
// control period.
#pragma once

#include <memory>
#include <string>

#include "vsplan/common.hpp"
#include "vsplan/rng.hpp"
#include "vsplan/robot.hpp"

namespace vsplan {

/// Measurement noise stds (docs/method.md s.1), with d = |c_t_o| (m) and phi = angle between the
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
/// assumes a target at a distance in front, and at the lens the pose degenerates. Every
/// camera counts such a target as not visible.
inline constexpr double kMinTargetDepth = 0.01;

/// The one check that the camera sees the target: throws std::invalid_argument, naming
/// `what` (e.g. "at the capture pose"), unless cTo puts it at least kMinTargetDepth in
/// front of the camera. The scenario readers and the Monte Carlo's start checks call it.
VSPLAN_EXPORT void check_target_depth(const Mat4& cTo, const std::string& what);

/// A camera rigidly mounted on the tool frame (the flange when there is no tool), as the
/// estimator and the simulated world see it: the measurement h(x) of the target pose, its
/// Jacobian H(x), the noise covariance N(x) (docs/method.md s.1-2, s.9) and a simulated noisy
/// measurement at a true pose. Immutable; shared between models and threads through
/// std::shared_ptr<const Camera>. A new kind of camera is a new subclass in its own file.
class VSPLAN_EXPORT Camera {
 public:
  virtual ~Camera();

  /// eTc, tool frame -> camera frame (4x4 rigid).
  const Mat4& hand_eye() const { return eTc_; }
  /// cTo = (bTe eTc)^-1 bTo; checks both transforms.
  Mat4 camera_to_target(const Mat4& bTe, const Mat4& bTo) const;

  /// Hot path, no checks and no heap allocation: from the tool pose bTe and the tool
  /// Jacobian J (6 x dof, base frame, at the tool point, rows [v; w]) fills z = pose6 of cTo
  /// (c_t_o in m, theta-u in rad), H = dz/dq (6 x dof, may be null) and the full 6x6 noise
  /// covariance N (may be null). Returns false when the target is not visible (behind the
  /// camera, too close, or outside the image); the outputs are then unspecified.
  virtual bool evaluate(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                        Eigen::Ref<Mat>* H, Mat6* noise_cov) const = 0;
  /// evaluate, and also the measurement bias b (may be null): the mean of the measurement's
  /// error, E[z_measured] - h(x), at the tool pose bTe, pose6 units (docs/method.md s.9.1). Hot
  /// path, allocation-free. The default calls evaluate and sets b = 0 (an unbiased camera, as
  /// EyeInHandCamera); b is unspecified when it returns false.
  virtual bool evaluate_with_bias(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                                  Eigen::Ref<Mat>* H, Mat6* noise_cov, Vec6* bias) const;
  /// A simulated noisy measurement z of the target taken at the TRUE tool pose bTe, drawing
  /// from rng. Returns false (z unspecified) when there is no measurement (not visible).
  /// Allocation-free for the shipped cameras.
  virtual bool sample_measurement(const Mat4& bTe, const Mat4& bTo, Rng& rng, Vec6& z) const = 0;
  /// A copy of the same kind.
  virtual std::shared_ptr<Camera> clone() const = 0;
  /// The class name, for messages ("EyeInHandCamera").
  virtual std::string kind() const = 0;

  /// Checked conveniences at a joint configuration q; each throws std::invalid_argument
  /// naming `target` when the target is not visible at q.
  /// z = pose6 of cTo (m, rad).
  virtual Vec6 measure(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;
  /// H = dz/dq (6 x dof).
  Mat measurement_jacobian(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;
  /// N(q), 6x6.
  Mat6 noise_cov(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;
  /// b(q), the measurement's mean error (6, pose6 units: m, rad); zero for an unbiased camera.
  Vec6 measurement_bias(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;
  /// Whether the target is visible at q (evaluate returns true).
  bool visible(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;

 protected:
  /// \param hand_eye eTc (4x4 rigid), checked.
  explicit Camera(const Mat4& hand_eye);
  Camera(const Camera&) = default;
  Camera& operator=(const Camera&) = default;
  /// Why the target is not visible from the tool pose bTe, for the exception of the checked
  /// calls; starts with "target: ".
  virtual std::string not_visible_message(const Mat4& bTe, const Mat4& bTo) const;

  Mat4 eTc_;
  Mat4 cTe_;
};

/// The paper's camera (docs/method.md s.1): the pose of the target measured directly, with
/// distance- and angle-dependent noise (diagonal N). Visible = the target in front of the
/// camera (c_t_o z >= kMinTargetDepth).
class VSPLAN_EXPORT EyeInHandCamera : public Camera {
 public:
  /// \param hand_eye eTc, tool frame -> camera frame (4x4 rigid).
  EyeInHandCamera(const Mat4& hand_eye, const CameraNoise& noise = CameraNoise());

  const CameraNoise& noise() const { return noise_; }

  bool evaluate(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z, Eigen::Ref<Mat>* H,
                Mat6* noise_cov) const override;
  /// z = h(x) + diag(stds) w, w ~ N(0, I_6) drawn in the order of z.
  bool sample_measurement(const Mat4& bTe, const Mat4& bTo, Rng& rng, Vec6& z) const override;
  std::shared_ptr<Camera> clone() const override;
  std::string kind() const override { return "EyeInHandCamera"; }

 protected:
  std::string not_visible_message(const Mat4& bTe, const Mat4& bTo) const override;

 private:
  CameraNoise noise_;
};

/// T(d) = [R(d_rot), d_pos; 0 1]: the target offset d = [d_pos (m); d_rot (theta-u, rad)] as a
/// transform in the target frame (docs/method.md s.12); the true target is bTo T(d).
VSPLAN_EXPORT Mat4 target_offset_transform(const Vec6& d);

/// The linear map from a target offset d (docs/method.md s.12) to the resulting motion of the
/// tool relative to the target, written as a tool twist [v; w] at the tool point in the base
/// frame (the rows of a tool Jacobian): moving the target by T(d) moves the tool, seen from the
/// target, by E d + O(|d|^2) with
///   E = [[-R_o, [p_e - p_o]x R_o], [0, -R_o]],   bTo = [R_o, p_o], bTe = [., p_e].
/// A camera's H = dz/dq = A J (A: d z / d tool twist) thus gives dz/dd = A E.
VSPLAN_EXPORT Mat6 target_motion_jacobian(const Mat4& bTe, const Mat4& bTo);

}  // namespace vsplan
