// A camera that sees points (docs/method.md s.9): pinhole intrinsics, known target points,
// pixel noise. It measures the same pose6 as EyeInHandCamera; its noise covariance is that of
// a pose estimated from noisy pixels, sigma^2 (G'G)^-1, a full 6x6; it sees the target only when
// every point is in front and inside the image; and it estimates poses from pixels as a real
// system does (ViSP's vpPose).
#pragma once

#include <optional>

#include "vsplan/camera.hpp"
#include "vsplan/common.hpp"
#include "vsplan/rng.hpp"
#include "vsplan/robot.hpp"

namespace vsplan {

/// Pinhole intrinsics of an undistorted image, in pixels: u = u0 + px x / z, v = v0 + py y / z.
/// The image's pixel centres run over u in [0, width - 1], v in [0, height - 1].
struct VSPLAN_EXPORT CameraIntrinsics {
  double px = 600, py = 600;   ///< focal lengths, pixels
  double u0 = 320, v0 = 240;   ///< principal point, pixels
  int width = 640, height = 480;

  CameraIntrinsics() = default;
  CameraIntrinsics(double px_, double py_, double u0_, double v0_, int width_, int height_)
      : px(px_), py(py_), u0(u0_), v0(v0_), width(width_), height(height_) {}
  /// Throws std::invalid_argument naming the field unless px, py, u0, v0 are finite and > 0
  /// and width, height >= 1.
  void validate() const;
};

/// A camera rigidly mounted on the tool frame that sees n >= 4 known target points. Visible =
/// every point in front of the camera and inside the image by margin_px; the checked calls of
/// Camera (measure, measurement_jacobian, noise_cov) throw naming `target` and saying which
/// point is where when it is not.
class VSPLAN_EXPORT PointCamera : public Camera {
 public:
  /// \param hand_eye  eTc, tool frame -> camera frame (4x4 rigid).
  /// \param points    n x 3 target points in the target frame, m; n >= 4, not collinear.
  /// \param pixel_std std of the detector's pixel noise (each coordinate, independent), pixels, > 0.
  /// \param margin_px a point counts as visible only this far inside the image, pixels, >= 0.
  PointCamera(const Mat4& hand_eye, const CameraIntrinsics& intrinsics, const Eigen::Ref<const Mat>& points,
              double pixel_std, double margin_px = 0.0);

  /// The corners of a square of the given side (m, > 0), centred on the target frame's origin
  /// in its z = 0 plane: 4 x 3, counter-clockwise from (-s/2, -s/2).
  static Mat square_marker(double side);

  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  /// n x 3, m.
  const Mat& points() const { return points_; }
  int num_points() const { return static_cast<int>(points_.rows()); }
  double pixel_std() const { return pixel_std_; }
  double margin_px() const { return margin_px_; }

  /// Pixels of the target points at q, n x 2 (u, v), also where they are outside the image;
  /// throws std::invalid_argument naming `target` if a point is behind the camera.
  Mat pixels(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const;

  /// Pixels of the points for the pose z = pose6(cTo), n x 2. Points behind the camera get
  /// non-finite pixels.
  Mat project(const Vec6& z) const;
  /// Whether every point is in front of the camera and inside the image by the margin at z.
  bool visible_at(const Vec6& z) const;
  /// Why the target is not visible at z ("point 2 is behind the camera (z = -0.1 m)",
  /// "point 0 at (650.2, 10.0) px is outside the image ..."), or "" when it is.
  std::string visibility_problem(const Vec6& z) const;
  /// G = d[u_1 v_1 ... u_n v_n] / d z at z (2n x 6), from ViSP's point interaction matrices
  /// (vpFeaturePoint) mapped from the camera twist to the pose6 parameters.
  Mat pixel_jacobian(const Vec6& z) const;
  /// pixel_std^2 (G'G)^-1 at z, 6x6 (no visibility check).
  Mat6 noise_cov_at(const Vec6& z) const;
  /// The bias of the least-squares pose estimated from noisy pixels at z, to second order in the
  /// pixel noise (Box 1971; docs/method.md s.9.1): b = -(pixel_std^2 / 2) (G'G)^-1 G' v with
  /// v_i = tr((G'G)^-1 Hess_i), Hess_i the Hessian of pixel coordinate i w.r.t. pose6; 6
  /// (m, rad). No visibility check; throws as noise_cov_at.
  Vec6 bias_at(const Vec6& z) const;

  /// The pose6 of cTo from the points' pixels (n x 2): ViSP vpPose's linear solution
  /// (Lagrange, or Dementhon where Lagrange fails) refined by virtual visual servoing to the
  /// least-squares pixel fit; with a guess (pose6 of cTo), also refined from the guess, keeping
  /// the smaller residual. Throws std::invalid_argument naming `pixels` on bad input and
  /// std::runtime_error if no pose is found.
  Vec6 estimate_pose(const Eigen::Ref<const Mat>& pixels, const std::optional<Vec6>& guess = std::nullopt) const;
  /// The pose6 of cTo from the pixels by virtual visual servoing from `guess` alone, as a
  /// tracker refines its last estimate frame by frame: no linear initialisation, so the result
  /// stays in the guess's basin (a planar marker does not flip to its mirror pose). Throws
  /// std::invalid_argument naming `pixels` or `guess` on bad input and std::runtime_error if the
  /// refinement fails (a point behind the camera, a degenerate view).
  Vec6 track_pose(const Eigen::Ref<const Mat>& pixels, const Vec6& guess) const;

  /// Camera::evaluate with N = pixel_std^2 (G'G)^-1; allocation-free. Returns false when the
  /// target is not visible or its points pin down no pose (a plane seen edge-on); z and H are
  /// filled whenever the target's origin is in front of the camera, N only when visible.
  bool evaluate(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z, Eigen::Ref<Mat>* H,
                Mat6* noise_cov) const override;
  /// evaluate with b = bias_at(z) (docs/method.md s.9.1) when visible; allocation-free.
  bool evaluate_with_bias(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                          Eigen::Ref<Mat>* H, Mat6* noise_cov, Vec6* bias) const override;

  /// The simulated measurement at the true tool pose bTe: project the points, add N(0,
  /// pixel_std^2) to each pixel coordinate, estimate the pose as a tracking system does, from a
  /// guess near the truth (track_pose from the true pose; estimate_pose without a guess only
  /// where that refinement fails), so that a planar marker's pose does not flip. Returns false
  /// (z unspecified) when the target is not visible or no pose is found.
  /// Allocates (the pixel buffer; ViSP's pose estimation in the fallback).
  bool sample_measurement(const Mat4& bTe, const Mat4& bTo, Rng& rng, Vec6& z) const override;
  std::shared_ptr<Camera> clone() const override;
  std::string kind() const override { return "PointCamera"; }

 protected:
  std::string not_visible_message(const Mat4& bTe, const Mat4& bTo) const override;

 private:
  // Visibility (every point in front; inside the image by the margin when check_image) and,
  // when noise_cov is given, pixel_std^2 (G'G)^-1 at cRo, t; when bias is given, the estimate's
  // second-order bias (docs/method.md s.9.1); false when not visible or degenerate.
  bool image_terms(const Mat3& cRo, const Vec3& t, const Vec3& tu, bool check_image, Mat6* noise_cov,
                   Vec6* bias = nullptr) const;
  // The second-order bias of the least-squares pose (docs/method.md s.9.1) at cRo, t (pose6 z =
  // [t; tu]), from Jl = Lw^-1 at tu and Ai = (G'G)^-1.
  void second_order_bias(const Mat3& cRo, const Vec3& t, const Vec3& tu, const Mat3& Jl, const Mat6& Ai, Vec6& b) const;
  // Throws naming `pixels` unless they are n x 2 and finite.
  void check_pixels(const Eigen::Ref<const Mat>& pixels) const;
  // Virtual visual servoing (Gauss-Newton on the pixel residual) from z, in place; returns the
  // sum of squared pixel residuals before the last step (infinity when it fails).
  double refine_pose(const Eigen::Ref<const Mat>& pixels, Vec6& z) const;

  CameraIntrinsics intrinsics_;
  Mat points_;        // n x 3
  double pixel_std_;
  double margin_px_;
};

}  // namespace vsplan
