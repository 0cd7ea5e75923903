// The online capture controller (METHOD.md s.3): one step per control period, LQR tracking
// of the nominal trajectory with a Kalman filter on the deviation from it, measurement
// gating, and the arm's joint speed and acceleration limits.
//
// The gains are computed once, at construction (compute_gains). The hot step is defined in
// this header (inline, below the class) so that it is compiled into the caller's unit: it
// allocates no heap memory, and a test compiled with EIGEN_RUNTIME_NO_MALLOC checks that
// the very code a controller runs stays silent. A controller owns all its mutable state and
// reads only the immutable gains; there are no shared mutable globals, so one thread can
// step a controller while another plans.
#pragma once

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>

#include "vsplan/camera.hpp"
#include "vsplan/common.hpp"
#include "vsplan/lqg.hpp"

namespace vsplan {

/// P(X <= x) for X ~ chi-square with 6 degrees of freedom: 1 - e^{-x/2} (1 + x/2 + x^2/8).
VSPLAN_EXPORT double chi_square6_cdf(double x);
/// 1 - chi_square6_cdf(x), accurate in the upper tail.
VSPLAN_EXPORT double chi_square6_sf(double x);
/// The p-quantile of chi-square(6), p in (0, 1); throws std::invalid_argument naming `p` otherwise.
VSPLAN_EXPORT double chi_square6_quantile(double p);

/// Settings of a CaptureController. Limits of size 0 mean "no limit".
struct VSPLAN_EXPORT ControllerOptions {
  double alpha = 1.0;                  ///< LQR state weight, C = alpha I
  double beta = 1.0;                   ///< LQR input weight, D = beta I
  std::optional<Mat> P0;               ///< initial estimate covariance, dof x dof, rad^2 (default diag(sigma^2))
  /// Gate on the squared Mahalanobis distance y' S^-1 y of the innovation y (S = H P- H' + N):
  /// a measurement above it is rejected. Default: the 0.999 quantile of chi-square(6).
  /// +inf disables the gate.
  double gate_threshold = chi_square6_quantile(0.999);
  Vec max_speed;                       ///< |u_i| <= max_speed_i, (dof) rad/s, or empty
  Vec max_accel;                       ///< |u_i - u_prev_i| <= max_accel_i tau, (dof) rad/s^2, or empty
  /// Abort when the estimated deviation max_i |xt_i| exceeds this, rad (+inf: never).
  double abort_deviation = 0.1;
  /// The command before the first step, for the acceleration limit, (dof) rad/s; empty = zero
  /// (the arm at rest).
  Vec initial_command;
  /// Refuse a trajectory outside the joint limits or faster than max_speed / max_accel
  /// (check_trajectory_limits). false only to analyse such a trajectory, never on an arm.
  bool check_limits = true;

  /// Throws std::invalid_argument naming the field unless consistent with dof.
  void validate(int dof) const;
};

/// What one step did; a bit set.
enum StepFlag : std::uint32_t {
  kStepMeasurementUsed = 1u << 0,      ///< the measurement updated the estimate
  kStepMeasurementMissing = 1u << 1,   ///< no measurement (predict only)
  kStepMeasurementRejected = 1u << 2,  ///< failed the gate (counted in rejected())
  kStepMeasurementInvalid = 1u << 3,   ///< wrong size or not finite (counted in rejected() and invalid())
  kStepLimited = 1u << 4,              ///< the command was clipped by a speed or acceleration limit
  kStepDone = 1u << 5,                 ///< this step ended the trajectory (or it had ended before)
  kStepAborted = 1u << 6,              ///< the controller is aborted (now or before): zero command
  kStepAfterEnd = 1u << 7,             ///< step() after done() or aborted(): nothing changed, zero command
  kStepNoUpdate = 1u << 8,             ///< step 0: the measurement is not used (METHOD.md s.4: K_0 = 0)
  kStepNotVisible = 1u << 9,           ///< the plan has no view of the target at this step: no update (s.10)
};

/// Tracks one nominal trajectory. Call step() once per control period, at t = 0, 1, ..., l-1,
/// with the camera's measurement z_t of the target (pose6: c_t_o in m, theta-u in rad) taken at
/// the arm's state x_t; it returns the joint velocity command u_t (rad/s) to hold during
/// [t tau, (t+1) tau). After l steps done() is true; the arm should then be at x*_l.
///
/// Per step (METHOD.md s.3, A = I, B = tau I, V = W = I):
///   t > 0:  xt- = xt + tau ub_{t-1},  P- = P + M
///           y = z_t - h(x*_t) - H_t xt-,  S = H_t P- H_t' + N_t,  d2 = y' S^-1 y
///           accepted (d2 <= gate): xt = xt- + K y, P = (I - K H) P- (Joseph), K = P- H' S^-1
///           missing, invalid or rejected: xt = xt-, P = P-
///   u_t = clip(u*_t + L_t xt),  ub_t = u_t - u*_t (the deviation actually commanded)
/// While every measurement so far was accepted P equals the precomputed P_t and the stored
/// Kalman gain K_t is used; after a missing or rejected one P is propagated online.
///
/// Bad input does not throw from step(): a measurement of the wrong size or with a non-finite
/// entry is rejected and counted (kStepMeasurementInvalid). step() after done() or aborted()
/// returns a zero command, changes nothing and sets kStepAfterEnd.
class VSPLAN_EXPORT CaptureController {
 public:
  /// \param q_traj nominal trajectory, (l+1) x dof, rad, l >= 1; width must equal model.dof().
  /// Throws std::invalid_argument naming the argument on bad input.
  CaptureController(const Model& model, const Eigen::Ref<const RowMat>& q_traj,
                    const ControllerOptions& options = ControllerOptions());

  /// One control period with a measurement z (should be 6 entries). Returns the command (dof), rad/s,
  /// a reference to internal storage valid until the next call.
  const Vec& step(const Eigen::Ref<const Vec>& z);
  /// One control period without a measurement (camera lost the target): predict only.
  const Vec& step();
  /// z: 6 doubles or nullptr (predict only). For the C interface.
  const Vec& step(const double* z);

  /// Back to t = 0: zero estimate, P = P0, counters cleared, not done, not aborted.
  void reset();

  int dof() const { return dof_; }
  /// l: the number of steps the trajectory takes.
  int steps() const { return steps_; }
  /// Steps taken so far (the index of the next step), 0..l.
  int t() const { return t_; }
  double tau() const { return tau_; }
  bool done() const { return t_ >= steps_; }
  bool aborted() const { return aborted_; }
  /// Measurements rejected by the gate or as invalid, since construction or reset().
  long rejected() const { return rejected_; }
  /// Measurements rejected as invalid (wrong size, not finite).
  long invalid() const { return invalid_; }
  /// Steps without a measurement.
  long missing() const { return missing_; }
  /// Commands clipped by a limit.
  long limited() const { return limited_; }
  /// Flags (StepFlag) of the last step.
  std::uint32_t last_flags() const { return last_flags_; }
  /// Squared Mahalanobis distance of the last innovation (NaN if there was none).
  double last_mahalanobis2() const { return last_d2_; }
  /// The filter's estimate xt of the deviation x_t - x*_t at the last step, (dof) rad.
  const Vec& estimate() const { return xt_; }
  /// Its covariance P, dof x dof, rad^2.
  const Mat& covariance() const { return P_; }
  /// The time index of estimate(): the last step's t (0 before any step).
  int estimate_t() const { return estimate_t_; }
  /// The estimated joint state x*_t + xt, t = estimate_t(), rad.
  Vec estimated_state() const;
  /// The last command (zero before any step), rad/s.
  const Vec& command() const { return u_; }
  /// The nominal trajectory, (l+1) x dof, rad.
  const RowMat& nominal() const { return q_nom_; }
  const ControllerOptions& options() const { return options_; }
  const LqgGains& gains() const { return gains_; }

 private:
  const Vec& finish_zero(std::uint32_t flags);
  const Vec& run(const double* z, bool have_z, bool valid_z);

  int dof_ = 0, steps_ = 0;
  double tau_ = 0;
  ControllerOptions options_;
  LqgGains gains_;
  RowMat q_nom_;         // (l+1) x dof
  RowMat u_nom_;         // l x dof
  Mat M_;                // diag(sigma^2)
  Mat P0_;
  bool has_speed_limit_ = false, has_accel_limit_ = false;

  // The state of the filter and the loop.
  int t_ = 0, estimate_t_ = 0;
  bool aborted_ = false;
  bool nominal_cov_ = true;   // P is still the precomputed P_t
  long rejected_ = 0, invalid_ = 0, missing_ = 0, limited_ = 0;
  std::uint32_t last_flags_ = 0;
  double last_d2_ = std::numeric_limits<double>::quiet_NaN();
  Vec xt_, ub_, u_, u_prev_;
  Mat P_;

  // Workspace of the step, sized at construction.
  Mat P_minus_, HP_, K_, KN_, IKH_, tmp_;
  Vec6 y_, Sy_, col_;
  Mat6 S_;
  Eigen::LLT<Mat6> llt_;
};

// ------------------------------------------------------------------ the hot step (inline)

inline const Vec& CaptureController::step(const Eigen::Ref<const Vec>& z) {
  bool valid = z.size() == 6 && z.allFinite();
  return run(valid ? z.data() : nullptr, true, valid);
}

inline const Vec& CaptureController::step() { return run(nullptr, false, false); }

inline const Vec& CaptureController::step(const double* z) {
  if (z == nullptr) return run(nullptr, false, false);
  bool valid = true;
  for (int i = 0; i < 6; ++i) valid = valid && std::isfinite(z[i]);
  return run(valid ? z : nullptr, true, valid);
}

inline const Vec& CaptureController::finish_zero(std::uint32_t flags) {
  u_.setZero();
  last_flags_ = flags;
  return u_;
}

inline const Vec& CaptureController::run(const double* z, bool have_z, bool valid_z) {
  if (aborted_ || done())
    return finish_zero(kStepAfterEnd | (aborted_ ? kStepAborted : 0u) | (done() ? kStepDone : 0u));

  std::uint32_t flags = 0;
  const int t = t_;
  last_d2_ = std::numeric_limits<double>::quiet_NaN();
  if (have_z && !valid_z) {
    ++invalid_;
    ++rejected_;
    flags |= kStepMeasurementInvalid;
  } else if (!have_z) {
    ++missing_;
    flags |= kStepMeasurementMissing;
  }

  if (t == 0) {
    // METHOD.md s.4: R_0 = blkdiag(P0, 0); the first estimate is the nominal start.
    if (valid_z) flags |= kStepNoUpdate;
  } else {
    // Predict (A = I, B = tau I, V = I).
    xt_.noalias() += tau_ * ub_;
    P_minus_ = P_;
    P_minus_ += M_;
    bool accepted = false;
    const bool planned_update = gains_.visible[t] != 0;
    if (!planned_update) flags |= kStepNotVisible;
    if (valid_z && planned_update) {
      const Mat& H = gains_.H[t];
      const Vec6& zn = gains_.z_nominal[t];
      for (int i = 0; i < 6; ++i) y_[i] = z[i] - zn[i];
      y_.noalias() -= H.lazyProduct(xt_);
      HP_.noalias() = H.lazyProduct(P_minus_);
      S_.noalias() = HP_.lazyProduct(H.transpose());
      S_ += gains_.noise_cov[t];
      llt_.compute(S_);
      if (llt_.info() == Eigen::Success) {
        Sy_ = llt_.solve(y_);
        last_d2_ = y_.dot(Sy_);
        accepted = last_d2_ <= options_.gate_threshold;
      }
      if (!accepted) {
        ++rejected_;
        flags |= kStepMeasurementRejected;
      }
    }
    if (accepted) {
      flags |= kStepMeasurementUsed;
      if (nominal_cov_) {
        xt_.noalias() += gains_.K[t].lazyProduct(y_);
        P_ = gains_.P[t];
      } else {
        // K = P- H' S^-1 = (S^-1 H P-)' as S is symmetric; column by column in fixed size.
        for (int j = 0; j < dof_; ++j) {
          col_ = HP_.col(j);
          llt_.solveInPlace(col_);
          K_.row(j) = col_.transpose();
        }
        xt_.noalias() += K_.lazyProduct(y_);
        // Joseph form: P = (I - K H) P- (I - K H)' + K N K'.
        IKH_.setIdentity();
        IKH_.noalias() -= K_.lazyProduct(gains_.H[t]);
        tmp_.noalias() = IKH_.lazyProduct(P_minus_);
        P_.noalias() = tmp_.lazyProduct(IKH_.transpose());
        KN_.noalias() = K_ * gains_.noise_cov[t];
        P_.noalias() += KN_.lazyProduct(K_.transpose());
        tmp_ = P_.transpose();
        P_ += tmp_;
        P_ *= 0.5;
      }
    } else {
      P_ = P_minus_;
      // Without a planned update P_t = P-_t is still the precomputed covariance.
      if (planned_update) nominal_cov_ = false;
    }
  }

  estimate_t_ = t;
  if (!(xt_.cwiseAbs().maxCoeff() <= options_.abort_deviation)) {
    aborted_ = true;
    ub_.setZero();
    return finish_zero(flags | kStepAborted);
  }

  // u_t = u*_t + L_t xt_t, then the arm's limits.
  u_.noalias() = gains_.L[t].lazyProduct(xt_);
  u_ += u_nom_.row(t).transpose();
  bool limited = false;
  if (has_accel_limit_) {
    for (int i = 0; i < dof_; ++i) {
      const double du = options_.max_accel[i] * tau_;
      const double lo = u_prev_[i] - du, hi = u_prev_[i] + du;
      if (u_[i] < lo) { u_[i] = lo; limited = true; }
      if (u_[i] > hi) { u_[i] = hi; limited = true; }
    }
  }
  if (has_speed_limit_) {
    for (int i = 0; i < dof_; ++i) {
      const double v = options_.max_speed[i];
      if (u_[i] < -v) { u_[i] = -v; limited = true; }
      if (u_[i] > v) { u_[i] = v; limited = true; }
    }
  }
  if (limited) {
    ++limited_;
    flags |= kStepLimited;
  }
  ub_ = u_;
  ub_ -= u_nom_.row(t).transpose();
  u_prev_ = u_;
  ++t_;
  if (done()) flags |= kStepDone;
  last_flags_ = flags;
  return u_;
}

}  // namespace vsplan
