#include "vsplan/camera.hpp"
#include "detail/format.hpp"

#include "detail/pose6.hpp"
#include "visp_convert.hpp"

#include <visp3/core/vpHomogeneousMatrix.h>

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>

namespace vsplan {

using detail::num;


namespace {

using detail::to_eigen;
using detail::to_visp;

using detail::theta_u;

}  // namespace

void check_target_depth(const Mat4& cTo, const std::string& what) {
  const double z = cTo(2, 3);
  if (!(z >= kMinTargetDepth))
    throw std::invalid_argument("the target must be in front of the camera " + what + ", at least " +
                                num(kMinTargetDepth) + " m along its optical axis (c_t_o z), got z = " + num(z) + " m");
}

// ---------------------------------------------------------------- CameraNoise

CameraNoise CameraNoise::constant_noise(const Vec6& stds) {
  CameraNoise n;
  n.constant = true;
  n.constant_std = stds;
  n.validate();
  return n;
}

void CameraNoise::validate() const {
  if (constant) {
    for (int i = 0; i < 6; ++i)
      if (!(constant_std[i] > 0) || !std::isfinite(constant_std[i]))
        throw std::invalid_argument("stds: expected six finite stds > 0 (m, m, m, rad, rad, rad), got " + num(constant_std[i]) +
                                    " at index " + std::to_string(i));
    return;
  }
  check::non_negative(k_xy, "k_xy");
  check::non_negative(k_z, "k_z");
  check::non_negative(k_rxy, "k_rxy");
  check::non_negative(k_rz, "k_rz");
  check::non_negative(floor_t, "floor_t");
  check::non_negative(floor_r, "floor_r");
  // The viewing angle reaches 0 (target on the optical axis), so only the floor keeps the
  // rotation stds positive; the distance stays > 0 in front of the camera.
  if (!(floor_r > 0))
    throw std::invalid_argument("floor_r: expected > 0 so that N stays positive definite at phi = 0, got " + num(floor_r));
  if (!(floor_t > 0) && !(k_xy > 0 && k_z > 0))
    throw std::invalid_argument("floor_t: expected > 0 (or k_xy > 0 and k_z > 0) so that N stays positive definite, got " +
                                num(floor_t));
}

Vec6 CameraNoise::stds(double d, double phi) const {
  if (constant) return constant_std;
  const double et = k_xy * d + floor_t, ez = k_z * d + floor_t;
  const double p2 = phi * phi;
  Vec6 s;
  s << et, et, ez, k_rxy * p2 + floor_r, k_rxy * p2 + floor_r, k_rz * p2 + floor_r;
  return s;
}

// ---------------------------------------------------------------- Camera

Camera::Camera(const Mat4& hand_eye) {
  check::transform(hand_eye, "hand_eye");
  eTc_ = hand_eye;
  cTe_ = to_eigen(to_visp(hand_eye).inverse());
}

Camera::~Camera() = default;

Mat4 Camera::camera_to_target(const Mat4& bTe, const Mat4& bTo) const {
  check::transform(bTe, "bTe");
  check::transform(bTo, "target");
  const vpHomogeneousMatrix cTo = (to_visp(bTe) * to_visp(eTc_)).inverse() * to_visp(bTo);
  return to_eigen(cTo);
}

std::string Camera::not_visible_message(const Mat4&, const Mat4&) const {
  return "target: expected visible to the " + kind() + ", got not visible";
}

Vec6 Camera::measure(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  Mat4 bTe;
  robot.fk_unchecked(q, bTe);
  Vec6 z;
  const Mat J(6, 0);
  if (!evaluate(bTe, J, bTo, z, nullptr, nullptr)) throw std::invalid_argument(not_visible_message(bTe, bTo));
  return z;
}

Mat Camera::measurement_jacobian(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  Mat4 bTe;
  Mat J(6, robot.dof());
  robot.fk_jacobian(q, bTe, J);
  Mat H(6, robot.dof());
  Eigen::Ref<Mat> Href(H);
  Vec6 z;
  if (!evaluate(bTe, J, bTo, z, &Href, nullptr)) throw std::invalid_argument(not_visible_message(bTe, bTo));
  return H;
}

Mat6 Camera::noise_cov(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  Mat4 bTe;
  Mat J(6, robot.dof());
  robot.fk_jacobian(q, bTe, J);
  Vec6 z;
  Mat6 N;
  if (!evaluate(bTe, J, bTo, z, nullptr, &N)) throw std::invalid_argument(not_visible_message(bTe, bTo));
  return N;
}

Vec6 Camera::measurement_bias(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  Mat4 bTe;
  Mat J(6, robot.dof());
  robot.fk_jacobian(q, bTe, J);
  Vec6 z, b;
  if (!evaluate_with_bias(bTe, J, bTo, z, nullptr, nullptr, &b)) throw std::invalid_argument(not_visible_message(bTe, bTo));
  return b;
}

bool Camera::evaluate_with_bias(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                                Eigen::Ref<Mat>* H, Mat6* noise_cov, Vec6* bias) const {
  if (bias) bias->setZero();
  return evaluate(bTe, J, bTo, z, H, noise_cov);
}

bool Camera::visible(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  Mat4 bTe;
  Mat J(6, robot.dof());
  robot.fk_jacobian(q, bTe, J);
  Vec6 z;
  return evaluate(bTe, J, bTo, z, nullptr, nullptr);
}

// ---------------------------------------------------------------- EyeInHandCamera

EyeInHandCamera::EyeInHandCamera(const Mat4& hand_eye, const CameraNoise& noise) : Camera(hand_eye), noise_(noise) {
  noise_.validate();
}

std::shared_ptr<Camera> EyeInHandCamera::clone() const { return std::make_shared<EyeInHandCamera>(*this); }

std::string EyeInHandCamera::not_visible_message(const Mat4& bTe, const Mat4& bTo) const {
  const Vec3 t = (bTe.topLeftCorner<3, 3>() * eTc_.topLeftCorner<3, 3>()).transpose() *
                 (bTo.topRightCorner<3, 1>() - bTe.topRightCorner<3, 1>() - bTe.topLeftCorner<3, 3>() * eTc_.topRightCorner<3, 1>());
  return "target: expected in front of the camera (c_t_o z >= " + num(kMinTargetDepth) + " m), got z = " + num(t.z()) +
         " m";
}

namespace {
// d = |c_t_o| and phi = the angle between the optical axis and c_t_o (docs/method.md s.1).
inline void distance_angle(const Vec6& z, double& d, double& phi) {
  d = z.head<3>().norm();
  phi = std::atan2(std::hypot(z[0], z[1]), z[2]);
}
}  // namespace

bool EyeInHandCamera::evaluate(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z,
                               Eigen::Ref<Mat>* H, Mat6* noise_cov) const {
  // docs/method.md s.1-2, in fixed-size Eigen: this runs once per control period inside the
  // propagation and must not allocate.
  Mat3 cRo;
  detail::pose6_and_jacobian(eTc_, bTe, J, bTo, z, H, cRo);
  if (!(z[2] >= kMinTargetDepth)) return false;
  if (noise_cov) {
    double d, phi;
    distance_angle(z, d, phi);
    noise_cov->setZero();
    noise_cov->diagonal() = noise_.stds(d, phi).array().square();
  }
  return true;
}

bool EyeInHandCamera::sample_measurement(const Mat4& bTe, const Mat4& bTo, Rng& rng, Vec6& z) const {
  static const Mat kNoJacobian(6, 0);
  if (!evaluate(bTe, kNoJacobian, bTo, z, nullptr, nullptr)) return false;
  double d, phi;
  distance_angle(z, d, phi);
  const Vec6 s = noise_.stds(d, phi);
  for (int i = 0; i < 6; ++i) z[i] += s[i] * rng.normal();
  return true;
}

// ---------------------------------------------------------------- the target offset (s.12)

Mat4 target_offset_transform(const Vec6& d) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = detail::rotation(d.tail<3>());
  T.topRightCorner<3, 1>() = d.head<3>();
  return T;
}

Mat6 target_motion_jacobian(const Mat4& bTe, const Mat4& bTo) {
  // docs/method.md s.12: the tool seen from the moved target, bTo' = D bTo with
  // D = bTo T(d) bTo^-1, is D^-1 bTe; to first order D^-1 moves a point p by
  // -R_o d_pos - (R_o d_rot) x (p - p_o) and turns by -R_o d_rot.
  const Mat3 Ro = bTo.topLeftCorner<3, 3>();
  const Vec3 r = bTe.topRightCorner<3, 1>() - bTo.topRightCorner<3, 1>();
  Mat6 E = Mat6::Zero();
  E.topLeftCorner<3, 3>() = -Ro;
  E.topRightCorner<3, 3>() = detail::skew(r) * Ro;
  E.bottomRightCorner<3, 3>() = -Ro;
  return E;
}

}  // namespace vsplan
