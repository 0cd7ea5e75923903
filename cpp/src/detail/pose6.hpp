// The pose6 parameterisation [t; theta-u] of docs/method.md s.1-2 in fixed-size Eigen: the
// rotation vector of a rotation matrix, its interaction matrix and inverse, Rodrigues' formula,
// and the measured pose with its joint-space Jacobian. Private to the engine's sources; used by
// every camera so that all of them measure the same quantity.
#pragma once

#include <Eigen/Geometry>
#include <cmath>

#include "vsplan/common.hpp"

namespace vsplan::detail {

inline Mat3 skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

/// theta-u of R with theta in [0, pi], through the quaternion (Shepperd's method in Eigen),
/// accurate near theta = 0 and theta = pi.
inline Vec3 theta_u(const Mat3& R) {
  Eigen::Quaterniond q(R);
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double s = q.vec().norm();
  if (s < 1e-10) return (2.0 / q.w()) * q.vec();  // theta/s = 2/w (1 + O(s^2))
  const double theta = 2.0 * std::atan2(s, q.w());
  return (theta / s) * q.vec();
}

/// R = exp([tu]x) (Rodrigues).
inline Mat3 rotation(const Vec3& tu) {
  const double theta = tu.norm();
  if (theta < 1e-12) return Mat3::Identity() + skew(tu);
  return Eigen::AngleAxisd(theta, tu / theta).toRotationMatrix();
}

/// The theta-u interaction matrix Lw: with R' = [omega]x R, d(theta-u)/dt = Lw omega.
/// Lw = I - [tu]x / 2 + c2 [tu]x^2, c2 = 1/theta^2 - cot(theta/2) / (2 theta) (the inverse of
/// SO(3)'s left Jacobian; ViSP's I - theta/2 [u]x + (1 - sinc(theta)/sinc^2(theta/2)) [u]x^2).
inline Mat3 theta_u_interaction(const Vec3& tu) {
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

/// Lw^-1, SO(3)'s left Jacobian: omega = Jl d(theta-u).
/// Jl = I + (1 - cos theta)/theta^2 [tu]x + (theta - sin theta)/theta^3 [tu]x^2.
inline Mat3 theta_u_interaction_inverse(const Vec3& tu) {
  const double theta = tu.norm();
  const double t2 = theta * theta;
  double c1, c2;
  if (theta < 1e-2) {
    c1 = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
    c2 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
  } else {
    c1 = (1.0 - std::cos(theta)) / t2;
    c2 = (theta - std::sin(theta)) / (t2 * theta);
  }
  const Mat3 S = skew(tu);
  return Mat3::Identity() + c1 * S + c2 * S * S;
}

/// The measured pose z = [c_t_o; theta-u of c_R_o] of the target bTo seen from the camera eTc
/// on the tool bTe (docs/method.md s.1), and, when H is given, H = dz/dq (6 x dof) from the
/// tool Jacobian J (6 x dof, base frame, at the tool point, rows [v; w]) (docs/method.md s.2).
/// Allocation-free. Also returns cRo (for cameras that project points).
inline void pose6_and_jacobian(const Mat4& eTc, const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo,
                               Vec6& z, Eigen::Ref<Mat>* H, Mat3& cRo) {
  const Mat3 bRe = bTe.topLeftCorner<3, 3>();
  const Vec3 pe = bTe.topRightCorner<3, 1>();
  const Mat3 cRb = (bRe * eTc.topLeftCorner<3, 3>()).transpose();
  const Vec3 pc = pe + bRe * eTc.topRightCorner<3, 1>();
  const Vec3 po = bTo.topRightCorner<3, 1>();
  const Vec3 t = cRb * (po - pc);
  cRo = cRb * bTo.topLeftCorner<3, 3>();
  const Vec3 tu = theta_u(cRo);
  z.head<3>() = t;
  z.tail<3>() = tu;
  if (!H) return;
  // A tool twist (v_e, w) (base frame, at the tool point) moves the camera with
  // v_c = cRb (v_e + w x (p_c - p_e)), w_c = cRb w; then d t = -v_c - w_c x t and
  // d tu = -Lw w_c (docs/method.md s.2).
  const Mat3 Lw = theta_u_interaction(tu);
  const Vec3 r = cRb * (po - pe);
  for (Eigen::Index j = 0; j < J.cols(); ++j) {
    const Vec3 v = cRb * J.block<3, 1>(0, j);
    const Vec3 w = cRb * J.block<3, 1>(3, j);
    H->block<3, 1>(0, j) = r.cross(w) - v;
    H->block<3, 1>(3, j) = -(Lw * w);
  }
}

}  // namespace vsplan::detail
