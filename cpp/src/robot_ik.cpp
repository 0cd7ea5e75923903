// Inverse kinematics: KDL's Levenberg-Marquardt from many seeds, polished, limits first
// (vsplan/robot.hpp).
#include "detail/robot_impl.hpp"
#include "vsplan/robot.hpp"
#include "detail/format.hpp"
#include "detail/pose6.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <kdl/chain.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <random>

namespace vsplan {

using detail::num;

namespace {

// What an unsuccessful IK run could not do, in words.
std::string ik_message(const IKResult& r, int dof, double tolerance, bool inside) {
  if (!inside) return "no solution inside the joint limits was found (best " + num(r.position_error, 3) + " m, " + num(r.orientation_error, 3) + " rad off)";
  if (!r.position_reached)
    return "the position is not reached: " + num(r.position_error, 3) + " m off at best (orientation " + num(r.orientation_error, 3) + " rad off)";
  const Vec3 axis = r.orientation_residual.normalized();
  std::string s = "the position is reached (" + num(r.position_error, 3) + " m) but not the orientation: " +
                  num(r.orientation_error, 3) + " rad off at best, about the base-frame axis [" + num(axis.x(), 3) + ", " +
                  num(axis.y(), 3) + ", " + num(axis.z(), 3) + "]";
  if (dof < 6) s += " (a " + std::to_string(dof) + "-joint arm cannot set all three rotations at every position)";
  else s += " (tolerance " + num(tolerance, 3) + ")";
  return s;
}

}  // namespace

IKResult Robot::ik(const Mat4& T, const Eigen::Ref<const Vec>& q_seed, std::uint64_t seed, int max_restarts,
                   double tolerance) const {
  check::transform(T, "T");
  check_q(q_seed, "q_seed");
  if (max_restarts < 0) throw std::invalid_argument("max_restarts: expected >= 0, got " + std::to_string(max_restarts));
  check::positive(tolerance, "tolerance");
  const int n = dof();
  const Mat& L = impl_->limits;
  const KDL::Frame target = to_kdl(T);
  Eigen::Matrix<double, 6, 1> weights;
  weights << 1, 1, 1, 0.1, 0.1, 0.1;
  KDL::ChainIkSolverPos_LMA solver(impl_->chain, weights, 1e-12, 500, 1e-15);
  std::mt19937_64 rng(seed);

  IKResult best;
  best.q = q_seed;
  best.position_error = std::numeric_limits<double>::infinity();
  best.orientation_error = std::numeric_limits<double>::infinity();
  bool best_inside = false;
  KDL::JntArray qin(n), qout(n);
  for (int attempt = 0; attempt <= max_restarts; ++attempt) {
    for (int i = 0; i < n; ++i) {
      if (attempt == 0) {
        qin(i) = q_seed[i];
      } else {
        std::uniform_real_distribution<double> u(L(i, 0), L(i, 1));
        qin(i) = u(rng);
      }
    }
    solver.CartToJnt(qin, target, qout);
    best.iterations += solver.lastNrOfIter;
    Vec q(n);
    for (int i = 0; i < n; ++i) q[i] = qout(i);
    if (!q.allFinite()) continue;
    best.iterations += n >= 6 ? impl_->polish(T, q) : impl_->polish_position_first(T, q);
    // Wrap revolute joints by multiples of 2 pi into their limits where that fits, taking the
    // representative closest to the seed when several do.
    for (int i = 0; i < n; ++i) {
      if (impl_->types[i] != JointType::Revolute) continue;
      const double r = std::remainder(q[i], 2 * M_PI);
      double pick = q[i];
      bool found = false;
      for (int k = -3; k <= 3; ++k) {
        const double c = r + 2 * M_PI * k;
        if (c < L(i, 0) || c > L(i, 1)) continue;
        if (!found || std::abs(c - q_seed[i]) < std::abs(pick - q_seed[i])) pick = c;
        found = true;
      }
      q[i] = pick;
    }
    Mat4 Tq;
    impl_->evaluate<Mat>(q, Tq, nullptr);
    const double pe = (Tq.block<3, 1>(0, 3) - T.block<3, 1>(0, 3)).norm();
    const Mat3 dR = Tq.topLeftCorner<3, 3>().transpose() * T.topLeftCorner<3, 3>();
    const double oe = detail::theta_u(dR).norm();
    const bool inside = within_limits(q, 1e-9);
    const bool reached = inside && pe <= tolerance;
    // A solution inside the limits beats any outside; one that reaches the position beats any
    // that does not (what an arm with fewer than 6 joints can promise); among equals the
    // smaller error wins.
    bool better;
    if (inside != best_inside) better = inside;
    else if (reached != best.position_reached) better = reached;
    else if (reached) better = oe < best.orientation_error - 1e-12 || (oe <= best.orientation_error + 1e-12 && pe < best.position_error);
    else better = pe + oe < best.position_error + best.orientation_error;
    if (better) {
      best.q = q;
      best.position_error = pe;
      best.orientation_error = oe;
      best.orientation_residual = detail::theta_u(T.topLeftCorner<3, 3>() * Tq.topLeftCorner<3, 3>().transpose());
      best.restarts = attempt;
      best_inside = inside;
      best.position_reached = reached;
    }
    if (best_inside && best.position_error <= tolerance && best.orientation_error <= tolerance) {
      best.success = true;
      break;
    }
  }
  if (!best.success) best.message = ik_message(best, n, tolerance, best_inside);
  return best;
}

// ---------------------------------------------------------------- polishing an IK solution (Robot::Impl)

int Robot::Impl::polish(const Mat4& target, Vec& q) const {
  const int n = static_cast<int>(pre.size());
  const Vec3 p_t = target.block<3, 1>(0, 3);
  const Mat3 R_t = target.topLeftCorner<3, 3>();
  Mat4 T;
  Mat J(6, n);
  auto error = [&](const Mat4& Tq) {
    Vec6 e;
    e.head<3>() = p_t - Tq.block<3, 1>(0, 3);
    e.tail<3>() = detail::theta_u(R_t * Tq.topLeftCorner<3, 3>().transpose());
    return e;
  };
  evaluate<Mat>(q, T, &J);
  Vec6 e = error(T);
  int it = 0;
  for (; it < 20 && e.norm() > 1e-15; ++it) {
    const Vec dq = J.completeOrthogonalDecomposition().solve(e);
    Vec q_new = q + dq;
    Mat4 T_new;
    evaluate<Mat>(q_new, T_new, nullptr);
    const Vec6 e_new = error(T_new);
    if (!(e_new.norm() < e.norm())) break;
    q = q_new;
    e = e_new;
    evaluate<Mat>(q, T, &J);
  }
  return it;
}

int Robot::Impl::polish_position_first(const Mat4& target, Vec& q) const {
  const int n = static_cast<int>(pre.size());
  const Vec3 p_t = target.block<3, 1>(0, 3);
  const Mat3 R_t = target.topLeftCorner<3, 3>();
  Mat4 T;
  Mat J(6, n);
  auto errors = [&](const Mat4& Tq, Vec3& ep, Vec3& eo) {
    ep = p_t - Tq.block<3, 1>(0, 3);
    eo = detail::theta_u(R_t * Tq.topLeftCorner<3, 3>().transpose());
  };
  auto better = [](double ep_new, double eo_new, double ep, double eo) {
    if (ep >= 1e-6) return ep_new < ep;                                     // still reaching
    if (ep_new <= std::max(ep, 1e-10) && eo_new < eo - 1e-15) return true;  // turning
    return ep_new < ep && eo_new <= eo + 1e-12;                             // settling
  };
  // The orientation's optimum may lie outside the joint limits: joints are kept inside them,
  // and a joint at a limit that a step would push further out is held for that step.
  for (int i = 0; i < n; ++i) {
    if (types[i] == JointType::Revolute && (q[i] < limits(i, 0) || q[i] > limits(i, 1))) {
      const double r = limits(i, 0) + std::fmod(std::fmod(q[i] - limits(i, 0), 2 * M_PI) + 2 * M_PI, 2 * M_PI);
      if (r <= limits(i, 1)) q[i] = r;
    }
    q[i] = std::clamp(q[i], limits(i, 0), limits(i, 1));
  }
  auto step_of = [&](const Mat& Jq, const Vec3& ep_, const Vec3& eo_) {
    std::vector<char> held(n, 0);
    Vec dq = Vec::Zero(n);
    for (int pass = 0; pass <= n; ++pass) {
      Mat Jm = Jq;
      for (int i = 0; i < n; ++i)
        if (held[i]) Jm.col(i).setZero();
      const Mat Jp = Jm.topRows<3>(), Jo = Jm.bottomRows<3>();
      const Eigen::CompleteOrthogonalDecomposition<Mat> cp(Jp);
      const Vec dq1 = cp.solve(ep_);
      const Mat Np = Mat::Identity(n, n) - cp.pseudoInverse() * Jp;
      const Vec dq2 = (Jo * Np).completeOrthogonalDecomposition().solve(eo_ - Jo * dq1);
      dq = dq1 + Np * dq2;
      for (int i = 0; i < n; ++i)
        if (held[i]) dq[i] = 0;
      bool changed = false;
      for (int i = 0; i < n; ++i) {
        const double span = 1e-12 * (1 + std::abs(q[i]));
        if (!held[i] && ((q[i] <= limits(i, 0) + span && dq[i] < 0) || (q[i] >= limits(i, 1) - span && dq[i] > 0))) {
          held[i] = 1;
          changed = true;
        }
      }
      if (!changed) break;
    }
    return dq;
  };
  auto inside = [&](Vec x) {
    for (int i = 0; i < n; ++i) x[i] = std::clamp(x[i], limits(i, 0), limits(i, 1));
    return x;
  };
  Vec3 ep, eo;
  evaluate<Mat>(q, T, &J);
  errors(T, ep, eo);
  int it = 0;
  for (; it < 100; ++it) {
    const Vec dq = step_of(J, ep, eo);
    bool moved = false;
    for (double step = 1.0; step > 1e-3 && !moved; step *= 0.5) {
      const Vec q_new = inside(q + step * dq);
      Mat4 T_new;
      evaluate<Mat>(q_new, T_new, nullptr);
      Vec3 ep_new, eo_new;
      errors(T_new, ep_new, eo_new);
      if (better(ep_new.norm(), eo_new.norm(), ep.norm(), eo.norm())) {
        q = q_new;
        ep = ep_new;
        eo = eo_new;
        moved = true;
      }
    }
    if (!moved) break;
    evaluate<Mat>(q, T, &J);
  }
  // The position to rounding; the orientation moves by the square of what is left.
  for (int k = 0; k < 3 && ep.norm() > 1e-15; ++k, ++it) {
    const Vec q_new = inside(q + J.topRows<3>().completeOrthogonalDecomposition().solve(ep));
    Mat4 T_new;
    evaluate<Mat>(q_new, T_new, &J);
    Vec3 ep_new, eo_new;
    errors(T_new, ep_new, eo_new);
    if (!(ep_new.norm() < ep.norm())) break;
    q = q_new;
    ep = ep_new;
    eo = eo_new;
  }
  return it;
}

}  // namespace vsplan
