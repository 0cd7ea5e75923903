#include "vsplan/validity.hpp"

#include <algorithm>
#include <cmath>

#include "vsplan/probability.hpp"

namespace vsplan {

namespace {

// P(|m + s Z| > b) for Z standard normal, b > 0: both tails; a zero spread is a step.
double outside(double m, double s, double b) {
  if (!(s > 0)) return std::abs(m) > b * (1 + 1e-9) ? 1.0 : 0.0;
  return normal_cdf(-(b - m) / s) + normal_cdf(-(b + m) / s);
}

}  // namespace

BeliefValidity assess_validity(const Belief& b, const TrackerSettings& settings_in) {
  const int dof = b.dof(), n = b.state_size(), l = b.steps();
  const TrackerSettings s = settings_in.resolved(dof);
  const LqgGains& g = b.gains();
  const double tau = b.tau();
  BeliefValidity v;
  v.computed = true;
  v.speed_clip = RowMat::Zero(l, dof);
  v.accel_clip = RowMat::Zero(l, dof);
  v.abort = RowMat::Zero(l, dof);
  v.correction_std = RowMat::Zero(l, dof);
  v.correction_jump_std = RowMat::Zero(l, dof);
  v.peak_speed_fraction = Vec::Zero(dof);
  v.peak_accel_fraction = Vec::Zero(dof);
  v.correction_speed_fraction = Vec::Zero(dof);
  v.correction_accel_fraction = Vec::Zero(dof);
  v.persistence = Vec::Zero(l);
  if (l < 1 || static_cast<int>(g.L.size()) < l) return v;
  // w_t: a command clipped by delta at step t moves the joint by tau delta, which the loop then
  // shrinks by |1 + tau lambda_s| a step (the joints' block of L_s is lambda_s I, s.3, s.12).
  if (!g.lagged()) {
    double w = 1.0;
    for (int t = l - 1; t >= 0; --t) {
      v.persistence[t] = w;
      w *= std::abs(1.0 + tau * g.L[t](0, 0));
    }
  } else {
    // s.20: a clip delta of joint j at step t adds B e_j delta to the state, which the closed
    // loop carries to the end by F_{l-1} ... F_{t+1} (F_s = A + B L_{s-1}); the arm then settles
    // at its rest position (a servo's target r, a drive's q + T v), which a clip would move by
    // tau delta without the loop. w_t is the largest such fraction over the joints.
    Mat c(dof, n), cF(dof, n), Fs(n, n);
    c.setZero();
    for (int j = 0; j < dof; ++j) {
      if (g.A(j, dof + j) != 0.0 && g.A(dof + j, dof + j) == 1.0) {
        c(j, dof + j) = 1.0;   // a servo: it settles at its target
      } else {
        c(j, j) = 1.0;         // a drive: at q + v T(1 - b)/(1 - b) = q + T v
        const double one_minus_b = 1.0 - g.A(dof + j, dof + j);
        c(j, dof + j) = one_minus_b > 0 ? g.A(j, dof + j) / one_minus_b : 0.0;
      }
    }
    for (int t = l - 1; t >= 0; --t) {
      double w = 0.0;
      for (int j = 0; j < dof; ++j) w = std::max(w, std::abs(c.row(j).dot(g.B.col(j))) / tau);
      v.persistence[t] = w;
      if (t > 0) {
        Fs = g.A;
        Fs.noalias() += g.B * g.L[t];
        cF.noalias() = c * Fs;
        c.swap(cF);
      }
    }
  }

  const bool speed = s.max_joint_speed.size() > 0, accel = s.max_joint_accel.size() > 0;
  const Vec u_init = s.initial_command.size() ? s.initial_command : Vec::Zero(dof);
  // The deviation the abort watches: xt_q, or xt_q - Gamma dt with an uncertain target (s.12).
  Mat A = Mat::Zero(dof, n);
  A.leftCols(dof).setIdentity();
  if (g.uncertain_target() && g.goal_shift.size()) A.rightCols(6) = -g.goal_shift;

  const RowMat& un = b.u_nominal();
  // Preallocated: the loop allocates nothing (a few small products a step).
  Mat E(n, n), E_prev = Mat::Zero(n, n), F = Mat::Identity(n, n), LE(dof, n), C1(dof, n), C1E(dof, n), FE(n, n),
      Q(n, n), LQ(dof, n), AE(dof, n);
  Vec V(dof), Jc(dof), D(dof);
  double sum_clip = 0, sum_late = 0, sum_abort = 0;
  for (int t = 0; t < l; ++t) {
    E = b.R(t).bottomRightCorner(n, n);
    const Mat& L = g.L[t];
    // Only the diagonals are needed: var(row_j x) = row_j E row_j'.
    LE.noalias() = L * E;
    V = (LE.array() * L.array()).rowwise().sum();
    AE.noalias() = A * E;
    D = (AE.array() * A.array()).rowwise().sum();
    if (t == 0) {
      Jc = V;   // ub_{-1} = 0
    } else {
      // ub_t - ub_{t-1} = (L_t F_t - L_{t-1}) xt_{t-1} + L_t K_t nu_t, F_t = I + B L_{t-1}; the
      // innovation's part K S K' = E_t - F_t E_{t-1} F_t' (docs/method.md s.19).
      if (g.lagged()) {
        F = g.A;
        F.noalias() += g.B * g.L[t - 1];
      } else {
        F.setIdentity();
        F.topRows(dof) += tau * g.L[t - 1];
      }
      C1.noalias() = L * F;
      C1 -= g.L[t - 1];
      FE.noalias() = F * E_prev;
      Q = E;
      Q.noalias() -= FE * F.transpose();
      C1E.noalias() = C1 * E_prev;
      LQ.noalias() = L * Q;
      Jc = (C1E.array() * C1.array()).rowwise().sum() + (LQ.array() * L.array()).rowwise().sum();
    }
    const bool late = v.persistence[t] >= kPersistenceFloor;
    for (int j = 0; j < dof; ++j) {
      const double sv = std::sqrt(std::max(0.0, V[j])), sj = std::sqrt(std::max(0.0, Jc[j]));
      v.correction_std(t, j) = sv;
      v.correction_jump_std(t, j) = sj;
      const double u_nom = un(t, j), du_nom = un(t, j) - (t == 0 ? u_init[j] : un(t - 1, j));
      if (speed) {
        const double vmax = s.max_joint_speed[j];
        v.speed_clip(t, j) = outside(u_nom, sv, vmax);
        v.peak_speed_fraction[j] = std::max(v.peak_speed_fraction[j], std::abs(u_nom) / vmax);
        if (late) v.correction_speed_fraction[j] = std::max(v.correction_speed_fraction[j], sv / vmax);
      }
      if (accel) {
        const double dmax = s.max_joint_accel[j] * tau;
        if (std::isfinite(dmax)) {
          v.accel_clip(t, j) = outside(du_nom, sj, dmax);
          v.peak_accel_fraction[j] = std::max(v.peak_accel_fraction[j], std::abs(du_nom) / dmax);
          if (late) v.correction_accel_fraction[j] = std::max(v.correction_accel_fraction[j], sj / dmax);
        }
      }
      if (std::isfinite(s.abort_deviation))
        v.abort(t, j) = outside(0.0, std::sqrt(std::max(0.0, D[j])), s.abort_deviation);
      // A step is clipped when any joint is: the expected count is bounded by the joints' sum.
      const double clip = std::min(1.0, v.speed_clip(t, j) + v.accel_clip(t, j));
      sum_clip += clip;
      if (late) sum_late += clip;
      sum_abort += v.abort(t, j);
    }
    E_prev.swap(E);
  }
  v.expected_clips = sum_clip;
  v.clip_probability = std::min(1.0, sum_clip);
  v.late_clip_probability = std::min(1.0, sum_late);
  v.abort_probability = std::min(1.0, sum_abort);
  int updates = 0;
  for (int t = 1; t < l; ++t) updates += g.visible[static_cast<size_t>(t)] != 0;
  const double p_gate = std::isfinite(s.gate_threshold) ? chi_square6_sf(s.gate_threshold) : 0.0;
  v.expected_gated = updates * p_gate;
  v.gate_probability = 1.0 - std::pow(1.0 - p_gate, updates);
  return v;
}

void Belief::set_validity(const BeliefValidity& v) { validity_ = std::make_shared<const BeliefValidity>(v); }

std::pair<Vec, Vec> required_limit_fractions(const BeliefValidity& v, double z, double floor) {
  auto req = [&](const Vec& c) {
    Vec f(c.size());
    for (Eigen::Index j = 0; j < c.size(); ++j) f[j] = std::clamp(1.0 - z * c[j], floor, 1.0);
    return f;
  };
  return {req(v.correction_speed_fraction), req(v.correction_accel_fraction)};
}

}  // namespace vsplan
