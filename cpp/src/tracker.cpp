#include "vsplan/tracker.hpp"

#include <cmath>
#include <sstream>
#include <string>

#include "vsplan/trajectory.hpp"

namespace vsplan {

namespace {
// e^{-h} sum_{k>=3} h^k / k!: the cdf at x = 2h without the cancellation of 1 - e^{-h}(...).
double chi6_lower_series(double h) {
  double term = h * h * h / 6.0, sum = 0.0;
  for (int k = 4; k < 200 && term > 1e-18 * sum; ++k) {
    sum += term;
    term *= h / k;
  }
  return std::exp(-h) * (sum + term);
}
}  // namespace

double chi_square6_cdf(double x) {
  if (std::isnan(x)) return x;
  if (x <= 0) return 0.0;
  const double h = 0.5 * x;
  if (h < 3.0) return chi6_lower_series(h);
  return 1.0 - chi_square6_sf(x);
}

double chi_square6_sf(double x) {
  if (std::isnan(x)) return x;
  if (x <= 0) return 1.0;
  const double h = 0.5 * x;
  if (h < 3.0) return 1.0 - chi6_lower_series(h);
  return std::exp(-h) * (1.0 + h + 0.5 * h * h);
}

double chi_square6_quantile(double p) {
  if (!(p > 0.0 && p < 1.0)) {
    std::ostringstream s;
    s << "p: expected a probability in (0, 1), got " << p;
    throw std::invalid_argument(s.str());
  }
  // Solve on the tail that is small, so its relative accuracy carries over to x: bisection
  // on a bracket, then Newton with the density x^2 e^{-x/2} / 16.
  const bool upper = p > 0.5;
  const double target = upper ? 1.0 - p : p;
  auto tail = [upper](double x) { return upper ? chi_square6_sf(x) : chi_square6_cdf(x); };
  auto below = [&](double x) { return upper ? tail(x) > target : tail(x) < target; };
  double lo = 0.0, hi = 1.0;
  while (below(hi)) hi *= 2.0;
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    (below(mid) ? lo : hi) = mid;
  }
  double x = 0.5 * (lo + hi);
  for (int i = 0; i < 3; ++i) {
    const double pdf = x * x * std::exp(-0.5 * x) / 16.0;
    if (!(pdf > 0)) break;
    const double dx = (tail(x) - target) / pdf;
    x += upper ? dx : -dx;
  }
  return x;
}

void TrackerSettings::validate(int dof) const {
  check::positive(alpha, "alpha");
  check::positive(beta, "beta");
  if (std::isnan(gate_threshold) || gate_threshold <= 0)
    throw std::invalid_argument("gate_threshold: expected a squared Mahalanobis distance > 0 (or inf), got " +
                                std::to_string(gate_threshold));
  if (std::isnan(abort_deviation) || abort_deviation <= 0)
    throw std::invalid_argument("abort_deviation: expected a bound > 0 rad (or inf), got " +
                                std::to_string(abort_deviation));
  auto limit = [dof](const Vec& v, const std::string& name) {
    if (v.size() == 0) return;
    if (v.size() != 1) check::vector(v, dof, name);
    for (Eigen::Index i = 0; i < v.size(); ++i)
      if (!(v[i] > 0))
        throw std::invalid_argument(name + ": expected limits > 0, got " + std::to_string(v[i]) + " at index " +
                                    std::to_string(i));
  };
  limit(max_joint_speed, "max_joint_speed");
  limit(max_joint_accel, "max_joint_accel");
  if (initial_command.size() != 0) check::vector(initial_command, dof, "initial_command");
}

TrackerSettings TrackerSettings::resolved(int dof) const {
  validate(dof);
  TrackerSettings s = *this;
  if (s.max_joint_speed.size() == 1 && dof != 1) s.max_joint_speed = Vec::Constant(dof, max_joint_speed[0]);
  if (s.max_joint_accel.size() == 1 && dof != 1) s.max_joint_accel = Vec::Constant(dof, max_joint_accel[0]);
  return s;
}

namespace {
Mat6 inverse_spd6(const Mat6& S) {
  Eigen::LLT<Mat6> llt(S);
  if (llt.info() != Eigen::Success) throw std::runtime_error("Tracker: an innovation covariance is not positive definite");
  return llt.solve(Mat6::Identity());
}
}  // namespace

Tracker::Tracker(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const TrackerSettings& settings)
    : dof_(model.dof()), ns_(model.state_size()), tau_(model.tau()), settings_(settings.resolved(model.dof())) {
  const Mat P0 = check_trajectory_and_p0(model, q_traj, settings_.P0);
  P0_ = P0.topLeftCorner(dof_, dof_);
  init(model, q_traj);   // the limit check before the gains: a refused trajectory costs nothing
  // With a lagged actuator the gains take the joints' P0 (augmented_p0 adds the second states).
  const Mat P0g = model.actuator().lagged() ? P0_ : P0;
  gains_ = std::make_shared<const LqgGains>(compute_gains(model, q_traj, settings_.alpha, settings_.beta, P0g));
  prepare_gate();
}

Tracker::Tracker(const Model& model, const Eigen::Ref<const RowMat>& q_traj, std::shared_ptr<const LqgGains> gains,
                 const TrackerSettings& settings)
    : dof_(model.dof()),
      ns_(model.state_size()),
      tau_(model.tau()),
      settings_(settings.resolved(model.dof())),
      gains_(std::move(gains)) {
  if (!gains_) throw std::invalid_argument("gains: expected gains, got none");
  if (gains_->state_size != ns_)
    throw std::invalid_argument("gains: expected gains for an estimated state of " + std::to_string(ns_) +
                                (ns_ > dof_ ? " (joints and the uncertain target)" : " (the joints)") + ", got " +
                                std::to_string(gains_->state_size) + "; compute them with the same model");
  if (!settings_.P0) settings_.P0 = gains_->lagged() ? Mat(gains_->P0.topLeftCorner(dof_, dof_)) : gains_->P0;
  const Mat P0 = check_trajectory_and_p0(model, q_traj, settings_.P0);
  P0_ = P0.topLeftCorner(dof_, dof_);
  const LqgGains& g = *gains_;
  if (g.dof != dof_ || g.steps != static_cast<int>(q_traj.rows()) - 1)
    throw std::invalid_argument("gains: expected gains for " + std::to_string(q_traj.rows() - 1) + " steps of " +
                                std::to_string(dof_) + " joints, got " + std::to_string(g.steps) + " steps of " +
                                std::to_string(g.dof));
  if (g.alpha != settings_.alpha || g.beta != settings_.beta)
    throw std::invalid_argument("settings: alpha and beta must be those of the gains (alpha = " +
                                std::to_string(g.alpha) + ", beta = " + std::to_string(g.beta) + ")");
  if (g.P0.rows() != ns_ || !(g.P0.topLeftCorner(P0.rows(), P0.cols()) - P0).isZero(0.0))
    throw std::invalid_argument("settings: P0 must be the gains' P0");
  init(model, q_traj);
  prepare_gate();
}

Tracker::Tracker(const Model& model, const Belief& belief, const TrackerSettings& settings)
    : Tracker(model, belief.q_command(), belief.gains_ptr(), [&] {
        TrackerSettings s = settings;
        s.alpha = belief.gains().alpha;
        s.beta = belief.gains().beta;
        if (!s.P0) s.P0 = belief.gains().lagged() ? Mat(belief.gains().P0.topLeftCorner(belief.dof(), belief.dof()))
                                                  : belief.gains().P0;
        return s;
      }()) {}

void Tracker::init(const Model& model, const Eigen::Ref<const RowMat>& q_traj) {
  if (settings_.check_limits) {
    MotionLimits limits;
    limits.max_joint_speed = settings_.max_joint_speed;
    limits.max_joint_accel = settings_.max_joint_accel;
    check_trajectory_limits(model.robot(), q_traj, tau_, &limits);
  }
  settings_.P0 = P0_;
  steps_ = static_cast<int>(q_traj.rows()) - 1;
  // The nominal joints: the commanded rows, or where a lagged actuator has them (s.20).
  q_cmd_ = q_traj;
  q_nom_ = model.actuator().lagged() ? RowMat(actuator_nominal(model.actuator(), tau_, q_traj).leftCols(dof_))
                                     : q_cmd_;
  u_nom_ = (q_traj.bottomRows(steps_) - q_traj.topRows(steps_)) / tau_;
  M_ = Mat::Zero(ns_, ns_);
  M_.topLeftCorner(dof_, dof_) = model.motion_cov();
  target_ = model.target();
  has_speed_limit_ = settings_.max_joint_speed.size() == dof_;
  has_accel_limit_ = settings_.max_joint_accel.size() == dof_;
  if (settings_.initial_command.size() == 0) settings_.initial_command = Vec::Zero(dof_);
}

void Tracker::prepare_gate() {
  const LqgGains& g = *gains_;
  if (g.steps != steps_ || static_cast<int>(g.L.size()) < steps_ || static_cast<int>(g.K.size()) < steps_ + 1 ||
      static_cast<int>(g.P.size()) < steps_ + 1 || static_cast<int>(g.H.size()) < steps_ + 1 ||
      static_cast<int>(g.visible.size()) < steps_ + 1 || static_cast<int>(g.noise_cov.size()) < steps_ + 1)
    throw std::runtime_error("Tracker: gains for " + std::to_string(g.steps) + " steps, expected " +
                             std::to_string(steps_));
  // A camera that sees the target nowhere along the trajectory is a set-up error (a hand-eye
  // transform the wrong way round, the wrong target), not a capture to run blind.
  bool any = false;
  for (int t = 0; t <= steps_; ++t) any = any || g.visible[t] != 0;
  if (!any)
    throw std::invalid_argument("q_traj: the camera sees the target at none of its " + std::to_string(steps_ + 1) +
                                " rows (behind the camera, too close, or outside the image); check the hand-eye "
                                "transform and the target");
  // The innovation information S_t^-1 on the nominal covariance, for the gate (docs/method.md s.14).
  S_inv_.assign(static_cast<size_t>(steps_) + 1, Mat6::Zero());
  for (int t = 1; t <= steps_; ++t) {
    if (!g.visible[t]) continue;
    const Mat Pm = g.P[t - 1] + M_;
    S_inv_[t] = inverse_spd6(g.H[t] * Pm * g.H[t].transpose() + g.noise_cov[t]);
  }
}

TrackerState Tracker::make_state() const {
  TrackerState s;
  const int n = ns_;
  s.xt.resize(n);
  s.ub.resize(dof_);
  s.u.resize(dof_);
  s.u_prev.resize(dof_);
  s.dev.resize(dof_);
  s.xa.resize(n);
  s.P.resize(n, n);
  s.P_minus.resize(n, n);
  s.HP.resize(6, n);
  s.X.resize(6, n);
  s.K.resize(n, 6);
  s.KN.resize(n, 6);
  s.IKH.resize(n, n);
  s.tmp.resize(n, n);
  // A default-constructed Eigen::LLT leaves its status unset, and copying or moving the state
  // would read it (undefined behaviour, which UBSan reports): give it one.
  s.llt.compute(Mat6::Identity());
  reset(s);
  return s;
}

void Tracker::reset(TrackerState& s) const {
  if (s.xt.size() != ns_ || s.P.rows() != ns_ || s.HP.cols() != ns_ || s.u.size() != dof_)
    throw std::invalid_argument("state: expected a state made by this tracker's make_state (dof " +
                                std::to_string(dof_) + ", state size " + std::to_string(ns_) + ")");
  s.t = 0;
  s.estimate_t = 0;
  s.aborted = false;
  s.nominal_cov = true;
  s.rejected = s.invalid = s.missing = s.limited = 0;
  s.last_flags = 0;
  s.last_d2 = std::numeric_limits<double>::quiet_NaN();
  s.xt.setZero();
  s.ub.setZero();
  s.u.setZero();
  s.u_prev = settings_.initial_command;
  s.P = gains_->P0;
}

Vec Tracker::estimated_state(const TrackerState& s) const {
  return q_nom_.row(s.estimate_t).transpose() + s.xt.head(dof_);
}

Vec6 Tracker::estimated_target_offset(const TrackerState& s) const {
  if (!gains_->uncertain_target()) return Vec6::Zero();
  return s.xt.tail<6>();
}

Mat4 Tracker::believed_target(const TrackerState& s) const {
  if (!gains_->uncertain_target()) return target_;
  return target_ * target_offset_transform(s.xt.tail<6>());
}

// ------------------------------------------------------------------ the step

const Vec& Tracker::finish_zero(TrackerState& s, std::uint32_t flags) const {
  s.u.setZero();
  s.last_flags = flags;
  return s.u;
}

const Vec& Tracker::step(TrackerState& s, const double* z) const {
  bool valid = z != nullptr;
  if (valid)
    for (int i = 0; i < 6; ++i) valid = valid && std::isfinite(z[i]);
  if (dof_ == 6 && ns_ == 6) return step_n<6>(s, valid ? z : nullptr, z != nullptr, valid);
  return step_n<Eigen::Dynamic>(s, valid ? z : nullptr, z != nullptr, valid);
}

template <int N>
void Tracker::predict_cov(TrackerState& s, const Eigen::Ref<const Mat>& P, Eigen::Map<Eigen::Matrix<double, N, N>> Pm) const {
  // P- = A P A' + M (A = I for the integrator; s.20 for a lagged actuator).
  const LqgGains& g = *gains_;
  const int ns = ns_;
  if (g.lagged()) {
    Eigen::Map<Mat> tmp(s.IKH.data(), ns, ns);   // free until the update
    tmp.noalias() = g.A * P;
    Pm.noalias() = tmp * g.A.transpose();
  } else {
    Pm = P;
  }
  Pm += Eigen::Map<const Eigen::Matrix<double, N, N>>(M_.data(), ns, ns);
}

template <int N>
void Tracker::limit(TrackerState& s, std::uint32_t& flags) const {
  const int n = dof_;
  Eigen::Map<Eigen::Matrix<double, N, 1>> u(s.u.data(), n);
  const Eigen::Map<const Eigen::Matrix<double, N, 1>> u_prev(s.u_prev.data(), n);
  bool limited = false;
  if (has_accel_limit_) {
    for (int i = 0; i < n; ++i) {
      const double du = settings_.max_joint_accel[i] * tau_;
      const double lo = u_prev[i] - du, hi = u_prev[i] + du;
      if (u[i] < lo) { u[i] = lo; limited = true; }
      if (u[i] > hi) { u[i] = hi; limited = true; }
    }
  }
  if (has_speed_limit_) {
    for (int i = 0; i < n; ++i) {
      const double v = settings_.max_joint_speed[i];
      if (u[i] < -v) { u[i] = -v; limited = true; }
      if (u[i] > v) { u[i] = v; limited = true; }
    }
  }
  if (limited) {
    ++s.limited;
    flags |= kStepLimited;
  }
}

template <int N>
const Vec& Tracker::step_n(TrackerState& s, const double* z, bool have_z, bool valid_z) const {
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  using Mat6N = Eigen::Matrix<double, 6, N>;
  using MatN6 = Eigen::Matrix<double, N, 6>;
  const int ns = ns_, nu = dof_;   // the state's size and the command's (equal for a known target)
  const LqgGains& g = *gains_;

  if (s.aborted) {
    // Bring the command to rest within the acceleration limit, then stay there.
    if (settled_(s)) return finish_zero(s, kStepAfterEnd | kStepAborted);
    std::uint32_t flags = kStepAborted;
    s.u.setZero();
    limit<N>(s, flags);
    s.u_prev = s.u;
    s.last_flags = flags;
    return s.u;
  }
  if (done(s)) return finish_zero(s, kStepAfterEnd | kStepDone);

  Eigen::Map<VecN> xt(s.xt.data(), ns), ub(s.ub.data(), nu), u(s.u.data(), nu);
  std::uint32_t flags = 0;
  const int t = s.t;
  s.last_d2 = std::numeric_limits<double>::quiet_NaN();
  if (have_z && !valid_z) {
    ++s.invalid;
    ++s.rejected;
    flags |= kStepMeasurementInvalid;
  } else if (!have_z) {
    ++s.missing;
    flags |= kStepMeasurementMissing;
  }

  if (t == 0) {
    // docs/method.md s.4: R_0 = blkdiag(P0, 0); the first estimate is the nominal start.
    if (valid_z) flags |= kStepNoUpdate;
  } else {
    // Predict (A = I, B = tau I, V = I; with the target error B = [tau I; 0], s.12; with a
    // lagged actuator the actuator's A and B, s.20).
    if constexpr (N == Eigen::Dynamic) {
      if (g.lagged()) {
        Eigen::Map<Vec> xa(s.xa.data(), ns);
        xa.noalias() = g.A * xt;
        xa.noalias() += g.B * ub;
        xt = xa;
      } else {
        xt.head(nu) += tau_ * ub;
      }
    } else {
      xt.noalias() += tau_ * ub;
    }
    const bool planned_update = g.visible[t] != 0;
    if (!planned_update) flags |= kStepNotVisible;
    bool accepted = false;
    if (valid_z && planned_update) {
      const Eigen::Map<const Mat6N> H(g.H[t].data(), 6, ns);
      for (int i = 0; i < 6; ++i) s.y[i] = z[i] - g.z_nominal[t][i];
      s.y.noalias() -= H * xt;
      if (s.nominal_cov) {
        s.last_d2 = s.y.dot(S_inv_[t] * s.y);
        accepted = s.last_d2 <= settings_.gate_threshold;
      } else {
        Eigen::Map<MatN> Pm(s.P_minus.data(), ns, ns);
        predict_cov<N>(s, Eigen::Map<const MatN>(s.P.data(), ns, ns), Pm);
        Eigen::Map<Mat6N> HP(s.HP.data(), 6, ns);
        HP.noalias() = H * Pm;
        s.S.noalias() = HP * H.transpose();
        s.S += g.noise_cov[t];
        s.llt.compute(s.S);
        if (s.llt.info() == Eigen::Success) {
          s.Sy = s.llt.solve(s.y);
          s.last_d2 = s.y.dot(s.Sy);
          accepted = s.last_d2 <= settings_.gate_threshold;
        }
      }
      if (!accepted) {
        ++s.rejected;
        flags |= kStepMeasurementRejected;
      }
    }
    if (accepted) {
      flags |= kStepMeasurementUsed;
      if (s.nominal_cov) {
        xt.noalias() += Eigen::Map<const MatN6>(g.K[t].data(), ns, 6) * s.y;
      } else {
        const Eigen::Map<const Mat6N> H(g.H[t].data(), 6, ns);
        Eigen::Map<MatN> Pm(s.P_minus.data(), ns, ns), P(s.P.data(), ns, ns), IKH(s.IKH.data(), ns, ns),
            tmp(s.tmp.data(), ns, ns);
        Eigen::Map<Mat6N> HP(s.HP.data(), 6, ns);
        Eigen::Map<MatN6> K(s.K.data(), ns, 6), KN(s.KN.data(), ns, 6);
        // K = P- H' S^-1 = (S^-1 H P-)' as S is symmetric: one solve for all n columns.
        Eigen::Map<Mat6N> X(s.X.data(), 6, ns);
        X = HP;
        s.llt.solveInPlace(X);
        K = X.transpose();
        xt.noalias() += K * s.y;
        // Joseph form: P = (I - K H) P- (I - K H)' + K N K'.
        IKH.setIdentity();
        IKH.noalias() -= K * H;
        tmp.noalias() = IKH * Pm;
        P.noalias() = tmp * IKH.transpose();
        KN.noalias() = K * g.noise_cov[t];
        P.noalias() += KN * K.transpose();
        tmp = P.transpose();
        P += tmp;
        P *= 0.5;
      }
    } else if (planned_update || !s.nominal_cov) {
      // No update: P_t = P-_t. Without a planned update that is what the precomputed P_t is.
      if (s.nominal_cov) {
        Eigen::Map<MatN>(s.P.data(), ns, ns) = Eigen::Map<const MatN>(g.P[t - 1].data(), ns, ns);
        s.nominal_cov = false;
      }
      Eigen::Map<MatN> P(s.P.data(), ns, ns), tmp(s.tmp.data(), ns, ns);
      tmp = P;
      predict_cov<N>(s, tmp, P);
    }
  }

  s.estimate_t = t;
  // The estimated deviation from the nominal trajectory; with an uncertain target from the
  // trajectory moved with the estimated target, xt_q - Gamma dt (s.12).
  double deviation;
  if constexpr (N == Eigen::Dynamic) {
    if (g.uncertain_target()) {
      Eigen::Map<Vec> dev(s.dev.data(), nu);
      dev.noalias() = g.goal_shift * xt.tail(6);
      dev = xt.head(nu) - dev;
      deviation = dev.cwiseAbs().maxCoeff();
    } else {
      deviation = xt.head(nu).cwiseAbs().maxCoeff();   // the joints (s.20: not the actuator's states)
    }
  } else {
    deviation = xt.cwiseAbs().maxCoeff();
  }
  if (!(deviation <= settings_.abort_deviation)) {
    s.aborted = true;
    ub.setZero();
    flags |= kStepAborted;
    u.setZero();
    limit<N>(s, flags);
    s.u_prev = s.u;
    s.last_flags = flags;
    return s.u;
  }

  // u_t = u*_t + L_t xt_t, then the arm's limits.
  const Eigen::Map<const VecN> u_nom(u_nom_.data() + static_cast<std::ptrdiff_t>(t) * nu, nu);   // row t, contiguous
  u.noalias() = Eigen::Map<const MatN>(g.L[t].data(), nu, ns) * xt;
  u += u_nom;
  limit<N>(s, flags);
  ub = u - u_nom;
  Eigen::Map<VecN>(s.u_prev.data(), nu) = u;
  ++s.t;
  if (done(s)) flags |= kStepDone;
  s.last_flags = flags;
  return s.u;
}

}  // namespace vsplan
