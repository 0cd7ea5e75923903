#include "vsplan/point_camera.hpp"
#include "detail/format.hpp"

#include <limits>
#include <memory>

#include "detail/pose6.hpp"
#include "visp_convert.hpp"

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpMatrix.h>
#include <visp3/core/vpPoint.h>
#include <visp3/core/vpRotationMatrix.h>
#include <visp3/core/vpThetaUVector.h>
#include <visp3/core/vpTranslationVector.h>
#include <visp3/vision/vpPose.h>
#include <visp3/visual_features/vpFeaturePoint.h>

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <cmath>
#include <sstream>

namespace vsplan {

using detail::num;


namespace {

using detail::skew;

// Closer than this to the camera plane a point counts as behind it (its pixels blow up).
constexpr double kMinDepth = 1e-6;

Vec6 pose6(const vpHomogeneousMatrix& M) {
  Mat3 R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = M[i][j];
  Vec6 z;
  z << M[0][3], M[1][3], M[2][3], 0, 0, 0;
  z.tail<3>() = detail::theta_u(R);
  return z;
}

vpHomogeneousMatrix from_pose6(const Vec6& z) {
  const Mat3 R = detail::rotation(z.tail<3>());
  vpHomogeneousMatrix M;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) M[i][j] = R(i, j);
    M[i][3] = z[i];
  }
  return M;
}

}  // namespace

// ---------------------------------------------------------------- CameraIntrinsics

void CameraIntrinsics::validate() const {
  check::positive(px, "intrinsics.px");
  check::positive(py, "intrinsics.py");
  check::positive(u0, "intrinsics.u0");
  check::positive(v0, "intrinsics.v0");
  if (width < 1) throw std::invalid_argument("intrinsics.width: expected >= 1 pixel, got " + std::to_string(width));
  if (height < 1) throw std::invalid_argument("intrinsics.height: expected >= 1 pixel, got " + std::to_string(height));
}

// ---------------------------------------------------------------- PointCamera

PointCamera::PointCamera(const Mat4& hand_eye, const CameraIntrinsics& intrinsics, const Eigen::Ref<const Mat>& points,
                         double pixel_std, double margin_px)
    : Camera(hand_eye), intrinsics_(intrinsics), pixel_std_(pixel_std), margin_px_(margin_px) {
  intrinsics.validate();
  if (points.cols() != 3 || points.rows() < 4)
    throw std::invalid_argument("points: expected shape (n, 3) with n >= 4 target points, got (" +
                                std::to_string(points.rows()) + ", " + std::to_string(points.cols()) + ")");
  check::finite(points, "points");
  // Not collinear: the centred points must span at least a plane. The second singular value
  // against the first (and against the points' size) is scale-free.
  const Eigen::RowVector3d c = points.colwise().mean();
  const Mat centred = points.rowwise() - c;
  const Vec3 s = Eigen::JacobiSVD<Mat>(centred).singularValues();
  if (!(s[0] > 0)) throw std::invalid_argument("points: expected distinct target points, got all at one place");
  if (s[1] <= 1e-6 * s[0])
    throw std::invalid_argument("points: expected target points that are not collinear, got points on one line");
  check::positive(pixel_std, "pixel_std");
  check::non_negative(margin_px, "margin_px");
  if (2 * margin_px >= std::min(intrinsics.width, intrinsics.height) - 1)
    throw std::invalid_argument("margin_px: expected less than half the image (" + std::to_string(intrinsics.width) + " x " +
                                std::to_string(intrinsics.height) + " px), got " + num(margin_px));
  points_ = points;
}

std::shared_ptr<Camera> PointCamera::clone() const { return std::make_shared<PointCamera>(*this); }

std::string PointCamera::not_visible_message(const Mat4& bTe, const Mat4& bTo) const {
  Vec6 z;
  Mat3 cRo;
  const Mat J(6, 0);
  detail::pose6_and_jacobian(eTc_, bTe, J, bTo, z, nullptr, cRo);
  if (!(z[2] >= kMinTargetDepth))
    return "target: expected in front of the camera (c_t_o z >= " + num(kMinTargetDepth) + " m), got z = " + num(z[2]) + " m";
  const std::string why = visibility_problem(z);
  if (why.empty()) return "target: expected target points that pin down a pose, got a degenerate view of them";
  return "target: expected visible to the PointCamera, got " + why;
}

Mat PointCamera::square_marker(double side) {
  check::positive(side, "side");
  const double h = 0.5 * side;
  Mat P(4, 3);
  P << -h, -h, 0, h, -h, 0, h, h, 0, -h, h, 0;
  return P;
}

Mat PointCamera::project(const Vec6& z) const {
  const Mat3 R = detail::rotation(z.tail<3>());
  const Vec3 t = z.head<3>();
  const auto& K = intrinsics_;
  Mat uv(points_.rows(), 2);
  for (Eigen::Index i = 0; i < points_.rows(); ++i) {
    const Vec3 p = R * points_.row(i).transpose() + t;
    if (!(p.z() > kMinDepth)) {
      uv.row(i).setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    uv(i, 0) = K.u0 + K.px * p.x() / p.z();
    uv(i, 1) = K.v0 + K.py * p.y() / p.z();
  }
  return uv;
}

std::string PointCamera::visibility_problem(const Vec6& z) const {
  const Mat3 R = detail::rotation(z.tail<3>());
  const Vec3 t = z.head<3>();
  const auto& K = intrinsics_;
  const double m = margin_px_;
  for (Eigen::Index i = 0; i < points_.rows(); ++i) {
    const Vec3 p = R * points_.row(i).transpose() + t;
    if (!(p.z() > kMinDepth))
      return "target point " + std::to_string(i) + " is behind the camera (z = " + num(p.z()) + " m)";
    const double u = K.u0 + K.px * p.x() / p.z(), v = K.v0 + K.py * p.y() / p.z();
    if (!(u >= m && u <= K.width - 1 - m && v >= m && v <= K.height - 1 - m))
      return "target point " + std::to_string(i) + " at (" + num(u) + ", " + num(v) + ") px is outside the image [" + num(m) +
             ", " + num(K.width - 1 - m) + "] x [" + num(m) + ", " + num(K.height - 1 - m) + "] (margin_px = " + num(m) + ")";
  }
  return "";
}

bool PointCamera::visible_at(const Vec6& z) const {
  return image_terms(detail::rotation(z.tail<3>()), z.head<3>(), z.tail<3>(), true, nullptr);
}

Mat PointCamera::pixel_jacobian(const Vec6& z) const {
  const vpHomogeneousMatrix cMo = from_pose6(z);
  const Vec3 t = z.head<3>();
  // A camera twist v_c = (v, w) changes pose6 by dz = Hc v_c, Hc = [-I, [t]x; 0, -Lw]
  // (docs/method.md s.2), so d pixels / dz = diag(px, py) L Hc^-1 with
  // Hc^-1 = [-I, -[t]x Jl; 0, -Jl], Jl = Lw^-1.
  const Mat3 Jl = detail::theta_u_interaction_inverse(z.tail<3>());
  Mat6 Hinv = Mat6::Zero();
  Hinv.topLeftCorner<3, 3>() = -Mat3::Identity();
  Hinv.topRightCorner<3, 3>() = -skew(t) * Jl;
  Hinv.bottomRightCorner<3, 3>() = -Jl;
  Mat G(2 * points_.rows(), 6);
  for (Eigen::Index i = 0; i < points_.rows(); ++i) {
    vpPoint P(points_(i, 0), points_(i, 1), points_(i, 2));
    P.track(cMo);
    if (!(P.get_Z() > kMinDepth))
      throw std::invalid_argument("z: target point " + std::to_string(i) + " is behind the camera (z = " + num(P.get_Z()) + " m)");
    vpFeaturePoint s;
    s.buildFrom(P.get_x(), P.get_y(), P.get_Z());
    const vpMatrix L = s.interaction();  // 2 x 6, d(x, y) / d(v, w) of the camera
    Eigen::Matrix<double, 2, 6> Le;
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 6; ++c) Le(r, c) = L[r][c];
    Le.row(0) *= intrinsics_.px;
    Le.row(1) *= intrinsics_.py;
    G.block<2, 6>(2 * i, 0) = Le * Hinv;
  }
  return G;
}

Vec6 PointCamera::bias_at(const Vec6& z) const {
  Vec6 b;
  if (!image_terms(detail::rotation(z.tail<3>()), z.head<3>(), z.tail<3>(), false, nullptr, &b))
    throw std::invalid_argument("z: expected a pose at which the points pin down a pose, got " +
                                (visibility_problem(z).empty() ? std::string("a degenerate view") : visibility_problem(z)));
  return b;
}

Mat6 PointCamera::noise_cov_at(const Vec6& z) const {
  Mat6 N;
  if (!image_terms(detail::rotation(z.tail<3>()), z.head<3>(), z.tail<3>(), false, &N))
    throw std::invalid_argument("z: expected a pose at which the points pin down a pose, got " +
                                (visibility_problem(z).empty() ? std::string("a degenerate view") : visibility_problem(z)));
  return N;
}

bool PointCamera::image_terms(const Mat3& cRo, const Vec3& t, const Vec3& tu, bool check_image, Mat6* noise_cov,
                              Vec6* bias) const {
  const auto& K = intrinsics_;
  const double m = margin_px_;
  const double umax = K.width - 1 - m, vmax = K.height - 1 - m;
  // docs/method.md s.9: pixel i moves with dp_i = [I, -[R P_i]x Jl] dz, p_i = R P_i + t, and
  // d(u, v)/dp_i = [px/z, 0, -px x/z^2; 0, py/z, -py y/z^2]; A = G'G accumulates per point.
  const bool fisher = noise_cov || bias;
  Mat3 Jl;
  Mat6 A;
  if (fisher) {
    Jl = detail::theta_u_interaction_inverse(tu);
    A.setZero();
  }
  for (Eigen::Index i = 0; i < points_.rows(); ++i) {
    const Vec3 rp = cRo * points_.row(i).transpose();
    const Vec3 p = rp + t;
    if (!(p.z() > kMinDepth)) return false;
    const double iz = 1.0 / p.z();
    const double x = p.x() * iz, y = p.y() * iz;
    if (check_image) {
      const double u = K.u0 + K.px * x, v = K.v0 + K.py * y;
      if (!(u >= m && u <= umax && v >= m && v <= vmax)) return false;
    }
    if (!fisher) continue;
    Eigen::Matrix<double, 2, 3> D;
    D << K.px * iz, 0, -K.px * x * iz, 0, K.py * iz, -K.py * y * iz;
    Eigen::Matrix<double, 2, 6> Gi;
    Gi.leftCols<3>() = D;
    Gi.rightCols<3>().noalias() = -(D * skew(rp)) * Jl;
    A.noalias() += Gi.transpose() * Gi;
  }
  if (!fisher) return true;
  Eigen::LLT<Mat6> llt(A);
  if (llt.info() != Eigen::Success) return false;  // the points pin no pose (e.g. a plane seen edge-on)
  Mat6 Ai = Mat6::Identity();
  llt.solveInPlace(Ai);
  if (noise_cov) {
    *noise_cov = Ai * (pixel_std_ * pixel_std_);
    *noise_cov = (0.5 * (*noise_cov + noise_cov->transpose())).eval();
  }
  if (bias) second_order_bias(cRo, t, tu, Jl, Ai, *bias);
  return true;
}

void PointCamera::second_order_bias(const Mat3& cRo, const Vec3& t, const Vec3& tu, const Mat3& Jl, const Mat6& Ai,
                                    Vec6& b) const {
  // docs/method.md s.9.1: b = -(sigma^2 / 2) A^-1 G' v, v_i = tr(A^-1 Hess_i), A = G'G, in closed
  // form. For any c_k with sum_k c_k c_k' = A^-1, v_i = sum_k (d^2/ds^2) pixel_i(z + s c_k). Along
  // d = [dt; dr], R(s) = exp([tu + s dr]x) has R' = [w]x R, w = Jl dr, and R'' = [w']x R + [w]x^2 R
  // with w' = (dJl[dr]) dr, so p = R P + t moves with p' = dt + w x rp, p'' = w' x rp + w x (w x rp)
  // (rp = R P), and x = X / Z with x'' = (X'' - 2 x' Z' - x Z'') / Z. Summed over k only moments
  // remain: sum p' p'' = Q S Q' with Q = [I, -[rp]x] and S = M A^-1 M', M = blkdiag(I, Jl);
  // sum p'' = w2 x rp + (S_rr - tr(S_rr) I) rp with w2 = sum w'.
  const auto& K = intrinsics_;
  const Mat3 Stt = Ai.topLeftCorner<3, 3>();
  const Mat3 Str = Ai.topRightCorner<3, 3>() * Jl.transpose();
  const Mat3 Crr = Ai.bottomRightCorner<3, 3>();
  const Mat3 Srr = Jl * Crr * Jl.transpose();
  // Jl = I + c1 S + c2 S^2, S = [tu]x, c1 = (1 - cos th) / th^2, c2 = (th - sin th) / th^3; along
  // dr, dJl = e1 (tu.dr) S + c1 [dr]x + e2 (tu.dr) S^2 + c2 ([dr]x S + S [dr]x) with
  // e_j = c_j'(th) / th (series below 0.1 rad, where the closed forms cancel). With [dr]x dr = 0
  // and sum_k dr_k dr_k' = Crr:
  //   w2 = e1 tu x (Crr tu) + e2 tu x (tu x (Crr tu)) + c2 (tr(Crr) tu - Crr tu).
  const double th = tu.norm(), t2 = th * th;
  double c2, e1, e2;
  if (th < 0.1) {
    c2 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362880.0;
    e1 = -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0 + t2 * t2 * t2 / 453600.0;
    e2 = -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0 + t2 * t2 * t2 / 4989600.0;
  } else {
    const double s = std::sin(th), h = std::sin(0.5 * th);
    const double omc = 2.0 * h * h;  // 1 - cos th
    c2 = (th - s) / (t2 * th);
    e1 = (th * s - 2.0 * omc) / (t2 * t2);
    e2 = (omc * th - 3.0 * (th - s)) / (t2 * t2 * th);
  }
  const Vec3 ct = Crr * tu;
  const Vec3 tct = tu.cross(ct);
  const Vec3 w2 = e1 * tct + e2 * tu.cross(tct) + c2 * (Crr.trace() * tu - ct);
  const double trS = Srr.trace();
  Vec3 gt = Vec3::Zero(), gr = Vec3::Zero();  // G' v = [gt; Jl' gr]
  for (Eigen::Index i = 0; i < points_.rows(); ++i) {
    const Vec3 rp = cRo * points_.row(i).transpose();
    const Vec3 p = rp + t;
    const double iz = 1.0 / p.z();
    const double x = p.x() * iz, y = p.y() * iz;
    // Third column of Q S Q' = Stt - [rp]x S_rt + S_tr [rp]x - [rp]x S_rr [rp]x.
    const Vec3 sez(rp.y(), -rp.x(), 0.0);  // [rp]x e_z
    const Vec3 pc = Stt.col(2) + Str * sez - rp.cross(Str.row(2).transpose()) - rp.cross(Srr * sez);
    const Vec3 p2 = w2.cross(rp) + Srr * rp - trS * rp;
    const double vx = (p2.x() - x * p2.z() - 2.0 * (pc.x() - x * pc.z()) * iz) * iz;
    const double vy = (p2.y() - y * p2.z() - 2.0 * (pc.y() - y * pc.z()) * iz) * iz;
    // G_i' [v_u; v_v] = [d; Jl' (rp x d)] with d = D' [px vx; py vy].
    const double du = K.px * K.px * iz * vx, dv = K.py * K.py * iz * vy;
    const Vec3 d(du, dv, -(x * du + y * dv));
    gt += d;
    gr += rp.cross(d);
  }
  Vec6 g;
  g << gt, Jl.transpose() * gr;
  b.noalias() = Ai * g;
  b *= -0.5 * pixel_std_ * pixel_std_;
}

bool PointCamera::evaluate(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                           Eigen::Ref<Mat>* H, Mat6* noise_cov) const {
  Mat3 cRo;
  detail::pose6_and_jacobian(eTc_, bTe, J, bTo, z, H, cRo);
  if (!(z[2] >= kMinTargetDepth)) return false;
  return image_terms(cRo, z.head<3>(), z.tail<3>(), true, noise_cov);
}

bool PointCamera::evaluate_with_bias(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                                     Eigen::Ref<Mat>* H, Mat6* noise_cov, Vec6* bias) const {
  Mat3 cRo;
  detail::pose6_and_jacobian(eTc_, bTe, J, bTo, z, H, cRo);
  if (!(z[2] >= kMinTargetDepth)) return false;
  return image_terms(cRo, z.head<3>(), z.tail<3>(), true, noise_cov, bias);
}

Mat PointCamera::pixels(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  Mat4 bTe;
  robot.fk_unchecked(q, bTe);
  Vec6 z;
  Mat3 cRo;
  const Mat J(6, 0);
  detail::pose6_and_jacobian(eTc_, bTe, J, bTo, z, nullptr, cRo);
  Mat uv = project(z);
  for (Eigen::Index i = 0; i < uv.rows(); ++i)
    if (!std::isfinite(uv(i, 0)))
      throw std::invalid_argument("target: expected every target point in front of the camera, got " + visibility_problem(z));
  return uv;
}

void PointCamera::check_pixels(const Eigen::Ref<const Mat>& pixels) const {
  if (pixels.rows() != points_.rows() || pixels.cols() != 2)
    throw std::invalid_argument("pixels: expected shape (" + std::to_string(points_.rows()) + ", 2), one (u, v) per target point, got (" +
                                std::to_string(pixels.rows()) + ", " + std::to_string(pixels.cols()) + ")");
  check::finite(pixels, "pixels");
}

Vec6 PointCamera::track_pose(const Eigen::Ref<const Mat>& pixels, const Vec6& guess) const {
  check_pixels(pixels);
  check::vector(guess, 6, "guess");
  Vec6 z = guess;
  if (!std::isfinite(refine_pose(pixels, z)))
    throw std::runtime_error("track_pose: the refinement from the guess failed (a target point behind the camera or a "
                             "degenerate view of the points)");
  return z;
}

Vec6 PointCamera::estimate_pose(const Eigen::Ref<const Mat>& pixels, const std::optional<Vec6>& guess) const {
  check_pixels(pixels);
  if (guess) check::vector(*guess, 6, "guess");
  const auto& K = intrinsics_;
  vpPose pose;
  for (Eigen::Index i = 0; i < points_.rows(); ++i) {
    vpPoint P(points_(i, 0), points_(i, 1), points_(i, 2));
    P.set_x((pixels(i, 0) - K.u0) / K.px);
    P.set_y((pixels(i, 1) - K.v0) / K.py);
    pose.addPoint(P);
  }
  // docs/method.md s.9: a linear initialisation (Lagrange; Dementhon where Lagrange fails),
  // then virtual visual servoing; from the guess as well when there is one.
  Vec6 linear;
  double r_linear = std::numeric_limits<double>::infinity();
  for (vpPose::vpPoseMethodType method : {vpPose::LAGRANGE, vpPose::DEMENTHON}) {
    try {
      vpHomogeneousMatrix M;
      if (pose.computePose(method, M) && std::isfinite(M[2][3]) && M[2][3] > 0) {
        linear = pose6(M);
        r_linear = refine_pose(pixels, linear);
      }
    } catch (const vpException&) {
      // a degenerate linear solution; try the other method
    }
    if (std::isfinite(r_linear)) break;
  }
  if (guess) {
    Vec6 z = *guess;
    const double r = refine_pose(pixels, z);
    if (r < r_linear) return z;
  }
  if (!std::isfinite(r_linear))
    throw std::runtime_error("estimate_pose: no pose found from the pixels (a degenerate image of the points)");
  return linear;
}

double PointCamera::refine_pose(const Eigen::Ref<const Mat>& pixels, Vec6& z) const {
  // Virtual visual servoing with unit gain, i.e. Gauss-Newton on the pixel residual: the camera
  // moves by the twist that cancels the first-order reprojection error, as vpPose::poseVirtualVS
  // does (ViSP's own loop allocates at every iteration; this one runs in fixed-size types and
  // minimises the pixel error, which is the maximum-likelihood estimate for i.i.d. pixel noise
  // and the one whose covariance is sigma^2 (G'G)^-1).
  const auto& K = intrinsics_;
  Mat3 R = detail::rotation(z.tail<3>());
  Vec3 t = z.head<3>();
  double r2 = std::numeric_limits<double>::infinity();
  for (int it = 0; it < 30; ++it) {
    Mat6 A = Mat6::Zero();
    Vec6 b = Vec6::Zero();
    double e2 = 0;
    for (Eigen::Index i = 0; i < points_.rows(); ++i) {
      const Vec3 rp = R * points_.row(i).transpose();
      const Vec3 p = rp + t;
      if (!(p.z() > kMinDepth)) return std::numeric_limits<double>::infinity();
      const double iz = 1.0 / p.z(), x = p.x() * iz, y = p.y() * iz;
      const Eigen::Vector2d e(pixels(i, 0) - (K.u0 + K.px * x), pixels(i, 1) - (K.v0 + K.py * y));
      e2 += e.squaredNorm();
      Eigen::Matrix<double, 2, 3> D;
      D << K.px * iz, 0, -K.px * x * iz, 0, K.py * iz, -K.py * y * iz;
      Eigen::Matrix<double, 2, 6> Gi;  // d pixels / d(dt, omega), R <- exp([omega]x) R, t <- t + dt
      Gi.leftCols<3>() = D;
      Gi.rightCols<3>().noalias() = -D * skew(rp);
      A.noalias() += Gi.transpose() * Gi;
      b.noalias() += Gi.transpose() * e;
    }
    r2 = e2;
    Eigen::LLT<Mat6> llt(A);
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    const Vec6 d = llt.solve(b);
    t += d.head<3>();
    R = detail::rotation(d.tail<3>()) * R;
    if (d.head<3>().norm() < 1e-13 * (1 + t.norm()) && d.tail<3>().norm() < 1e-12) break;
  }
  z.head<3>() = t;
  z.tail<3>() = detail::theta_u(R);
  return std::isfinite(r2) ? r2 : std::numeric_limits<double>::infinity();
}

bool PointCamera::sample_measurement(const Mat4& bTe, const Mat4& bTo, Rng& rng, Vec6& z) const {
  Vec6 z_true;
  static const Mat J(6, 0);
  if (!evaluate(bTe, J, bTo, z_true, nullptr, nullptr)) return false;
  Mat uv = project(z_true);
  for (Eigen::Index i = 0; i < uv.rows(); ++i) {
    uv(i, 0) += pixel_std_ * rng.normal();
    uv(i, 1) += pixel_std_ * rng.normal();
  }
  // A tracker refines its last estimate, close to the truth: start there (docs/method.md s.9).
  // Without a guess the linear initialisation can land on a planar marker's mirror pose.
  z = z_true;
  if (std::isfinite(refine_pose(uv, z))) return true;
  try {
    z = estimate_pose(uv);
  } catch (const std::exception&) {
    return false;
  }
  return true;
}

}  // namespace vsplan
