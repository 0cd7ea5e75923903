// The one closed-loop step (docs/method.md s.3, s.10, s.14): the Kalman estimate of the
// deviation from the nominal trajectory, the LQR correction, the chi-square gate on the
// innovation, the arm's joint speed and acceleration limits, and the abort on a large
// estimated deviation. Everything a capture runs, online or in the Monte Carlo, is this step.
//
// A Tracker is immutable (the gains, the nominal trajectory, the settings) and shared by any
// number of runs and threads; a TrackerState is one run's mutable state (estimate, covariance,
// counters, workspace), as Model and Data are kept apart in pinocchio. The step (tracker.cpp)
// allocates no heap memory (test_controller counts every malloc of a run).
#pragma once

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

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

/// The default gate probability: a measurement whose innovation lies beyond this quantile of
/// chi-square(6) is rejected.
inline constexpr double kDefaultGateProbability = 0.999;
/// The default abort bound on the estimated deviation max_i |xt_i|, rad.
inline constexpr double kDefaultAbortDeviation = 0.1;

/// Everything that defines a tracker besides the model and the nominal trajectory.
/// Limits of size 0 mean "no limit".
struct VSPLAN_EXPORT TrackerSettings {
  double alpha = 1.0;                  ///< LQR state weight, C = alpha I
  double beta = 1.0;                   ///< LQR input weight, D = beta I
  /// initial estimate covariance, dof x dof, rad^2 (default diag(sigma^2)); with an uncertain
  /// target also the whole state's, dof + 6 square (docs/method.md s.12). A tracker's settings()
  /// hold the joints' block (its gains' P0 the whole).
  std::optional<Mat> P0;
  /// Gate on the squared Mahalanobis distance y' S^-1 y of the innovation y (S = H P- H' + N):
  /// a measurement above it is rejected. Default: the kDefaultGateProbability quantile of
  /// chi-square(6). +inf disables the gate.
  double gate_threshold = chi_square6_quantile(kDefaultGateProbability);
  /// |u_i| <= max_joint_speed_i, (dof) rad/s; one entry: the same for every joint; empty: no limit
  Vec max_joint_speed;
  /// |u_i - u_prev_i| <= max_joint_accel_i tau, (dof) rad/s^2; one entry: every joint; empty: no limit
  Vec max_joint_accel;
  /// Abort when the estimated deviation max_i |xt_i| exceeds this, rad (+inf: never). After an
  /// abort the command is brought to zero within max_joint_accel.
  double abort_deviation = kDefaultAbortDeviation;
  /// The command before the first step, for the acceleration limit, (dof) rad/s; empty = zero
  /// (the arm at rest).
  Vec initial_command;
  /// Refuse a trajectory outside the joint limits or faster than max_joint_speed /
  /// max_joint_accel (check_trajectory_limits). false only to analyse such a trajectory,
  /// never on an arm.
  bool check_limits = true;

  /// Throws std::invalid_argument naming the field unless consistent with dof.
  void validate(int dof) const;
  /// A copy with one-entry limits repeated for every joint and validated for dof.
  TrackerSettings resolved(int dof) const;
};

/// What one step did; a bit set.
enum StepFlag : std::uint32_t {
  kStepMeasurementUsed = 1u << 0,      ///< the measurement updated the estimate
  kStepMeasurementMissing = 1u << 1,   ///< no measurement (predict only)
  kStepMeasurementRejected = 1u << 2,  ///< failed the gate (counted in rejected())
  kStepMeasurementInvalid = 1u << 3,   ///< wrong size or not finite (counted in rejected() and invalid())
  kStepLimited = 1u << 4,              ///< the command was clipped by a speed or acceleration limit
  kStepDone = 1u << 5,                 ///< this step ended the trajectory (or it had ended before)
  kStepAborted = 1u << 6,              ///< the tracker is aborted (now or before): the command ramps to zero
  kStepAfterEnd = 1u << 7,             ///< step after the end (done, or aborted and at rest): zero command
  kStepNoUpdate = 1u << 8,             ///< step 0: the measurement is not used (docs/method.md s.4: K_0 = 0)
  kStepNotVisible = 1u << 9,           ///< the plan has no view of the target at this step: no update (s.10)
};

/// One run's mutable state of a Tracker; make it with Tracker::make_state (sized once, then
/// reused run after run with Tracker::reset).
struct VSPLAN_EXPORT TrackerState {
  int t = 0;                  ///< steps taken, 0..l (the index of the next step)
  int estimate_t = 0;         ///< the time index of xt (the last step's t)
  bool aborted = false;
  bool nominal_cov = true;    ///< P is still the precomputed P_t (every planned update accepted)
  long rejected = 0, invalid = 0, missing = 0, limited = 0;
  std::uint32_t last_flags = 0;
  double last_d2 = std::numeric_limits<double>::quiet_NaN();
  Vec xt;                     ///< estimate of x_t - x*_t, rad; with an uncertain target followed by
                              ///< the target error's estimate (6, m and rad; docs/method.md s.12)
  Vec ub;                     ///< the deviation actually commanded, u_t - u*_t, rad/s
  Vec u;                      ///< the command returned by the last step (zero before any), rad/s
  Vec u_prev;                 ///< the last command issued (initial_command before any step), rad/s
  Mat P;                      ///< the filter covariance when !nominal_cov (state_size square), rad^2

  // Workspace of the step.
  Mat P_minus, HP, X, K, KN, IKH, tmp;
  Vec dev, xa;
  Vec6 y, Sy;
  Mat6 S;
  Eigen::LLT<Mat6> llt;
};

/// Tracks one nominal trajectory of l+1 rows. step() once per control period, at
/// t = 0, 1, ..., l-1, with the camera's measurement z_t of the target (pose6: c_t_o in m,
/// theta-u in rad) taken at the arm's state x_t; it returns the joint velocity command u_t
/// (rad/s) to hold during [t tau, (t+1) tau). After l steps the run is done.
///
/// Per step (docs/method.md s.3, A = I, B = tau I, V = W = I):
///   t > 0:  xt- = xt + tau ub_{t-1},  P- = P + M
///           y = z_t - h(x*_t) - H_t xt-,  S = H_t P- H_t' + N_t,  d2 = y' S^-1 y
///           accepted (d2 <= gate): xt = xt- + K y, P = (I - K H) P- (Joseph), K = P- H' S^-1
///           missing, invalid or rejected: xt = xt-, P = P-
///   u_t = clip(u*_t + L_t xt),  ub_t = u_t - u*_t
/// While every planned update was accepted, P is the precomputed P_t, and the stored gain
/// K_t and the stored S_t^-1 are used; after a missing or rejected one P is propagated online.
/// When max |xt| exceeds abort_deviation the run aborts: from then on each step brings the
/// command towards zero by at most max_joint_accel tau (at once without an acceleration limit);
/// once it is zero the run is over (settled).
///
/// Bad input does not throw from step(): a measurement with a non-finite entry is rejected
/// and counted (kStepMeasurementInvalid).
class VSPLAN_EXPORT Tracker {
 public:
  /// Computes the gains for q_traj ((l+1) x dof, rad, l >= 1). Throws std::invalid_argument
  /// naming the argument on bad input, or a trajectory outside the limits (check_limits).
  Tracker(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const TrackerSettings& settings = {});
  /// Reuses gains already computed for q_traj (LqgGains of compute_gains or a Belief's); the
  /// settings' alpha, beta and P0 must be those of the gains (P0 unset = the gains' P0).
  Tracker(const Model& model, const Eigen::Ref<const RowMat>& q_traj, std::shared_ptr<const LqgGains> gains,
          const TrackerSettings& settings = {});
  /// The gains and the trajectory of a Belief (propagate), without a second LQG pass.
  Tracker(const Model& model, const Belief& belief, const TrackerSettings& settings = {});

  int dof() const { return dof_; }
  /// The estimated state's size: dof, or dof + 6 with an uncertain target (docs/method.md s.12).
  int state_size() const { return ns_; }
  int steps() const { return steps_; }   ///< l
  double tau() const { return tau_; }
  /// The trajectory it tracks, as commanded ((l+1) x dof, rad).
  const RowMat& nominal() const { return q_cmd_; }
  /// Where the joints are nominally: nominal() itself, or behind it with a lagged actuator
  /// (docs/method.md s.20).
  const RowMat& nominal_joints() const { return q_nom_; }
  const TrackerSettings& settings() const { return settings_; }
  const LqgGains& gains() const { return *gains_; }
  const std::shared_ptr<const LqgGains>& gains_ptr() const { return gains_; }

  /// A state sized for this tracker, at t = 0.
  TrackerState make_state() const;
  /// Back to t = 0: zero estimate, P = P0, counters cleared. `s` must come from make_state
  /// of a tracker of the same size.
  void reset(TrackerState& s) const;

  /// One control period: z = 6 doubles (the measurement) or nullptr (none: predict only).
  /// Returns s.u, the command (dof), rad/s.
  const Vec& step(TrackerState& s, const double* z) const;

  /// The run ended: l steps taken.
  bool done(const TrackerState& s) const { return s.t >= steps_; }
  /// The run is over: done, or aborted with the command at zero.
  bool finished(const TrackerState& s) const { return done(s) || (s.aborted && settled_(s)); }
  /// The filter covariance of the estimate at s.estimate_t, rad^2.
  const Mat& covariance(const TrackerState& s) const { return s.nominal_cov ? gains_->P[s.estimate_t] : s.P; }
  /// The estimated joint state x*_t + xt, t = s.estimate_t, rad.
  Vec estimated_state(const TrackerState& s) const;
  /// The estimated target error d (docs/method.md s.12), [m, m, m, rad, rad, rad]; zero when
  /// the target is known.
  Vec6 estimated_target_offset(const TrackerState& s) const;
  /// The target as now believed, bTo T(d_estimated) (the model's target when it is known).
  Mat4 believed_target(const TrackerState& s) const;
  /// The target the model gives, bTo.
  const Mat4& target() const { return target_; }

 private:
  void init(const Model& model, const Eigen::Ref<const RowMat>& q_traj);
  void prepare_gate();
  template <int N>
  const Vec& step_n(TrackerState& s, const double* z, bool have_z, bool valid_z) const;
  template <int N>
  void limit(TrackerState& s, std::uint32_t& flags) const;
  template <int N>
  void predict_cov(TrackerState& s, const Eigen::Ref<const Mat>& P, Eigen::Map<Eigen::Matrix<double, N, N>> Pm) const;
  // The last command issued is zero (the arm is commanded to rest).
  bool settled_(const TrackerState& s) const { return s.u_prev.cwiseAbs().maxCoeff() == 0.0; }
  const Vec& finish_zero(TrackerState& s, std::uint32_t flags) const;

  int dof_ = 0, ns_ = 0, steps_ = 0;
  double tau_ = 0;
  Mat4 target_ = Mat4::Identity();
  TrackerSettings settings_;
  std::shared_ptr<const LqgGains> gains_;
  RowMat q_cmd_;             // (l+1) x dof, the commanded rows
  RowMat q_nom_;             // (l+1) x dof, the nominal joints (q_cmd_ unless lagged)
  RowMat u_nom_;             // l x dof
  Mat M_;                    // blkdiag(diag(sigma^2), 0), state_size square
  Mat P0_;                   // the joints' start covariance (the gains' P0 adds the target prior)
  std::vector<Mat6> S_inv_;  // (H_t P-_t H_t' + N_t)^-1 on the nominal covariance, t = 0..l (0 where no update)
  bool has_speed_limit_ = false, has_accel_limit_ = false;
};

}  // namespace vsplan
