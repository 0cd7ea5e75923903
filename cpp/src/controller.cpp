#include "vsplan/controller.hpp"

#include "vsplan/trajectory.hpp"

#include <cmath>
#include <sstream>
#include <string>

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

void ControllerOptions::validate(int dof) const {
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
    check::vector(v, dof, name);
    for (Eigen::Index i = 0; i < v.size(); ++i)
      if (!(v[i] > 0))
        throw std::invalid_argument(name + ": expected limits > 0, got " + std::to_string(v[i]) + " at index " +
                                    std::to_string(i));
  };
  limit(max_speed, "max_speed");
  limit(max_accel, "max_accel");
  if (initial_command.size() != 0) check::vector(initial_command, dof, "initial_command");
}

CaptureController::CaptureController(const Model& model, const Eigen::Ref<const RowMat>& q_traj,
                                     const ControllerOptions& options)
    : dof_(model.dof()), tau_(model.tau()), options_(options) {
  options_.validate(dof_);
  P0_ = check_trajectory_and_p0(model, q_traj, options_.P0);
  if (options_.check_limits) {
    MotionLimits limits;
    limits.max_velocity = options_.max_speed;
    limits.max_acceleration = options_.max_accel;
    check_trajectory_limits(model.robot(), q_traj, tau_, &limits);
  }
  options_.P0 = P0_;
  gains_ = compute_gains(model, q_traj, options_.alpha, options_.beta, P0_);
  steps_ = static_cast<int>(q_traj.rows()) - 1;
  if (gains_.steps != steps_ || static_cast<int>(gains_.L.size()) < steps_ ||
      static_cast<int>(gains_.K.size()) < steps_ + 1 || static_cast<int>(gains_.P.size()) < steps_ + 1 ||
      static_cast<int>(gains_.H.size()) < steps_ + 1)
    throw std::runtime_error("CaptureController: compute_gains returned gains for " + std::to_string(gains_.steps) +
                             " steps, expected " + std::to_string(steps_));
  q_nom_ = q_traj;
  u_nom_ = (q_traj.bottomRows(steps_) - q_traj.topRows(steps_)) / tau_;
  M_ = model.motion_cov();
  has_speed_limit_ = options_.max_speed.size() == dof_;
  has_accel_limit_ = options_.max_accel.size() == dof_;
  if (options_.initial_command.size() == 0) options_.initial_command = Vec::Zero(dof_);

  xt_.resize(dof_);
  ub_.resize(dof_);
  u_.resize(dof_);
  u_prev_.resize(dof_);
  P_.resize(dof_, dof_);
  P_minus_.resize(dof_, dof_);
  HP_.resize(6, dof_);
  K_.resize(dof_, 6);
  KN_.resize(dof_, 6);
  IKH_.resize(dof_, dof_);
  tmp_.resize(dof_, dof_);
  reset();
}

void CaptureController::reset() {
  t_ = 0;
  estimate_t_ = 0;
  aborted_ = false;
  nominal_cov_ = true;
  rejected_ = invalid_ = missing_ = limited_ = 0;
  last_flags_ = 0;
  last_d2_ = std::numeric_limits<double>::quiet_NaN();
  xt_.setZero();
  ub_.setZero();
  u_.setZero();
  u_prev_ = options_.initial_command;
  P_ = P0_;
}

Vec CaptureController::estimated_state() const {
  return q_nom_.row(estimate_t_).transpose() + xt_;
}

}  // namespace vsplan
