#include "vsplan/camera.hpp"

#include "visp_convert.hpp"

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpRotationMatrix.h>
#include <visp3/core/vpThetaUVector.h>
#include <visp3/core/vpTranslationVector.h>

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>

namespace vsplan {

namespace {

using detail::to_eigen;
using detail::to_visp;

Mat3 skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// theta-u of R with theta in [0, pi], through the quaternion (Eigen uses Shepperd's
// method), which stays accurate near theta = 0 and theta = pi where the usual
// (R - R')/(2 sinc) extraction loses digits.
Vec3 theta_u(const Mat3& R) {
  Eigen::Quaterniond q(R);
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double s = q.vec().norm();
  if (s < 1e-10) return (2.0 / q.w()) * q.vec();  // theta/s = 2/w (1 + O(s^2))
  const double theta = 2.0 * std::atan2(s, q.w());
  return (theta / s) * q.vec();
}

// The exact theta-u interaction matrix: with R' = [omega]x R (angular velocity omega in the
// frame R maps into), d(theta-u)/dt = Lw omega, Lw = I - [tu]x / 2 + c2 [tu]x^2, the inverse
// left Jacobian of SO(3); c2 = 1/theta^2 - cot(theta/2) / (2 theta). This is ViSP's
// I - theta/2 [u]x + (1 - sinc(theta)/sinc^2(theta/2)) [u]x^2 written in tu.
Mat3 theta_u_interaction(const Vec3& tu) {
  const double theta = tu.norm();
  double c2;
  if (theta < 1e-2) {
    const double t2 = theta * theta;
    c2 = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
  } else {
    const double h = 0.5 * theta;
    c2 = 1.0 / (theta * theta) - std::cos(h) / (std::sin(h) * 2.0 * theta);
  }
  const Mat3 S = skew(tu);
  return Mat3::Identity() - 0.5 * S + c2 * S * S;
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

[[noreturn]] void behind_camera(double z) {
  throw std::invalid_argument("target: expected in front of the camera (c_t_o z >= " + num(kMinTargetDepth) +
                              " m), got z = " + num(z) + " m");
}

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

Vec6 EyeInHandCamera::measure(const Robot& robot, const Eigen::Ref<const Vec>& q, const Mat4& bTo) const {
  robot.check_q(q);
  check::transform(bTo, "target");
  const vpHomogeneousMatrix cTo = (to_visp(robot.fk(q)) * to_visp(eTc_)).inverse() * to_visp(bTo);
  const vpTranslationVector t = cTo.getTranslationVector();
  if (!(t[2] >= kMinTargetDepth)) behind_camera(t[2]);
  const vpRotationMatrix R = cTo.getRotationMatrix();
  Vec6 z;
  z << t[0], t[1], t[2], 0, 0, 0;
  // ViSP 3.5 switches to a square-root extraction when 1 + cos(theta) < 1e-4, which keeps only
  // about half the digits (theta-u off by ~1e-9, so finite differences of h are off by ~1e-3);
  // there the quaternion route gives full precision.
  const double c = 0.5 * (R[0][0] + R[1][1] + R[2][2] - 1.0);
  if (1.0 + c > 1e-3) {
    const vpThetaUVector tu(R);
    z.tail<3>() << tu[0], tu[1], tu[2];
  } else {
    Mat3 Re;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) Re(i, j) = R[i][j];
    z.tail<3>() = theta_u(Re);
  }
  return z;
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
  // bTc = bTe eTc, cTo = cTb bTo (docs/method.md s.1), in fixed-size Eigen: this runs once per
  // control period inside the propagation and must not allocate.
  const Mat3 bRe = bTe.topLeftCorner<3, 3>();
  const Vec3 pe = bTe.topRightCorner<3, 1>();
  const Mat3 cRb = (bRe * eTc_.topLeftCorner<3, 3>()).transpose();
  const Vec3 pc = pe + bRe * eTc_.topRightCorner<3, 1>();
  const Vec3 po = bTo.topRightCorner<3, 1>();
  const Vec3 t = cRb * (po - pc);
  z.head<3>() = t;
  if (!(t.z() >= kMinTargetDepth)) return false;
  const Mat3 cRo = cRb * bTo.topLeftCorner<3, 3>();
  const Vec3 tu = theta_u(cRo);
  z.tail<3>() = tu;

  if (H) {
    // A tool twist (v_e, w) (base frame, at the tool point) moves the camera with
    // v_c = cRb (v_e + w x (p_c - p_e)), w_c = cRb w. Then (docs/method.md s.2)
    //   d t  = -v_c - w_c x t = -cRb v_e + [cRb (p_o - p_e)]x w_c,
    //   d tu = -Lw w_c, since d(cRo) = -[w_c]x cRo.
    const Mat3 Lw = theta_u_interaction(tu);
    const Vec3 r = cRb * (po - pe);
    for (Eigen::Index j = 0; j < J.cols(); ++j) {
      const Vec3 v = cRb * J.block<3, 1>(0, j);
      const Vec3 w = cRb * J.block<3, 1>(3, j);
      H->block<3, 1>(0, j) = r.cross(w) - v;
      H->block<3, 1>(3, j) = -(Lw * w);
    }
  }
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

// ---------------------------------------------------------------- Model

Model::Model(const Robot& robot, const Camera& camera, const Mat4& target, const Vec& joint_noise_std, double tau)
    : Model(robot, std::shared_ptr<const Camera>(camera.clone()), target, joint_noise_std, tau) {}

Model::Model(const Robot& robot, std::shared_ptr<const Camera> camera, const Mat4& target, const Vec& joint_noise_std,
             double tau)
    : robot_(robot), camera_(std::move(camera)) {
  if (!camera_) throw std::invalid_argument("camera: expected a camera, got null");
  check::transform(target, "target");
  check::vector(joint_noise_std, robot.dof(), "joint_noise_std");
  for (Eigen::Index i = 0; i < joint_noise_std.size(); ++i)
    if (!(joint_noise_std[i] >= 0))
      throw std::invalid_argument("joint_noise_std: expected stds >= 0 (rad), got " + num(joint_noise_std[i]) +
                                  " at index " + std::to_string(i));
  check::positive(tau, "tau");
  target_ = target;
  sigma_ = joint_noise_std;
  tau_ = tau;
}

Mat Model::motion_cov() const { return sigma_.array().square().matrix().asDiagonal(); }

}  // namespace vsplan
