// The online capture controller: a Tracker (tracker.hpp) with the state of one run, for a
// controller that steps it once per control period. The gains are computed once, at
// construction (or taken from a Belief); the step is the Tracker's inline step, which
// allocates no heap memory. A controller owns all its mutable state and reads only the
// immutable tracker, so one thread can step a controller while another plans.
#pragma once

#include <cstdint>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/tracker.hpp"

namespace vsplan {

/// The settings of a CaptureController are those of its Tracker.
using ControllerOptions = TrackerSettings;

/// Tracks one nominal trajectory (Tracker, docs/method.md s.3). Call step() once per control
/// period, at t = 0, 1, ..., l-1, with the camera's measurement z_t of the target (pose6) taken
/// at the arm's state x_t; it returns the joint velocity command u_t (rad/s) to hold during
/// [t tau, (t+1) tau). After l steps done() is true. After an abort step() keeps returning the
/// command ramped down to zero within the acceleration limit; once it is zero, finished().
class VSPLAN_EXPORT CaptureController {
 public:
  /// \param q_traj nominal trajectory, (l+1) x dof, rad, l >= 1; width must equal model.dof().
  /// Throws std::invalid_argument naming the argument on bad input.
  CaptureController(const Model& model, const Eigen::Ref<const RowMat>& q_traj,
                    const TrackerSettings& settings = TrackerSettings());
  /// The gains and trajectory of a Belief (propagate), without computing them again.
  CaptureController(const Model& model, const Belief& belief, const TrackerSettings& settings = TrackerSettings());
  /// A tracker already built (shared, immutable).
  explicit CaptureController(std::shared_ptr<const Tracker> tracker);

  /// One control period with a measurement z (should be 6 entries; another size is rejected
  /// and counted as invalid). Returns the command (dof), rad/s, a reference to internal
  /// storage valid until the next call.
  const Vec& step(const Eigen::Ref<const Vec>& z) {
    if (z.size() != 6) return tracker_->step(state_, invalid_z_);
    return tracker_->step(state_, z.data());
  }
  /// One control period without a measurement (camera lost the target): predict only.
  const Vec& step() { return tracker_->step(state_, nullptr); }
  /// z: 6 doubles or nullptr (predict only). For the C interface.
  const Vec& step(const double* z) { return tracker_->step(state_, z); }

  /// Back to t = 0: zero estimate, P = P0, counters cleared, not done, not aborted.
  void reset() { tracker_->reset(state_); }

  int dof() const { return tracker_->dof(); }
  /// l: the number of steps the trajectory takes.
  int steps() const { return tracker_->steps(); }
  /// Steps taken so far (the index of the next step), 0..l.
  int t() const { return state_.t; }
  double tau() const { return tracker_->tau(); }
  bool done() const { return tracker_->done(state_); }
  bool aborted() const { return state_.aborted; }
  /// done(), or aborted with the command brought to zero.
  bool finished() const { return tracker_->finished(state_); }
  /// Measurements rejected by the gate or as invalid, since construction or reset().
  long rejected() const { return state_.rejected; }
  /// Measurements rejected as invalid (wrong size, not finite).
  long invalid() const { return state_.invalid; }
  /// Steps without a measurement.
  long missing() const { return state_.missing; }
  /// Commands clipped by a limit.
  long limited() const { return state_.limited; }
  /// Flags (StepFlag) of the last step.
  std::uint32_t last_flags() const { return state_.last_flags; }
  /// Squared Mahalanobis distance of the last innovation (NaN if there was none).
  double last_mahalanobis2() const { return state_.last_d2; }
  /// The filter's estimate xt of the deviation x_t - x*_t at the last step, (dof) rad.
  Vec estimate() const { return state_.xt.head(dof()); }
  /// The estimated target error (docs/method.md s.12), [m, m, m, rad, rad, rad]; zero when the
  /// model's target is known.
  Vec6 estimated_target_offset() const { return tracker_->estimated_target_offset(state_); }
  /// The target as now believed, bTo T(estimated_target_offset()).
  Mat4 believed_target() const { return tracker_->believed_target(state_); }
  /// The estimated state's size: dof, or dof + 6 with an uncertain target.
  int state_size() const { return tracker_->state_size(); }
  /// The estimate's covariance P, state_size square (the joints first), rad^2 (and m, rad).
  const Mat& covariance() const { return tracker_->covariance(state_); }
  /// The time index of estimate(): the last step's t (0 before any step).
  int estimate_t() const { return state_.estimate_t; }
  /// The estimated joint state x*_t + xt, t = estimate_t(), rad.
  Vec estimated_state() const { return tracker_->estimated_state(state_); }
  /// The last command (zero before any step), rad/s.
  const Vec& command() const { return state_.u; }
  /// The nominal trajectory, (l+1) x dof, rad.
  const RowMat& nominal() const { return tracker_->nominal(); }
  const TrackerSettings& settings() const { return tracker_->settings(); }
  const TrackerSettings& options() const { return tracker_->settings(); }
  const LqgGains& gains() const { return tracker_->gains(); }
  const Tracker& tracker() const { return *tracker_; }
  const std::shared_ptr<const Tracker>& tracker_ptr() const { return tracker_; }
  const TrackerState& state() const { return state_; }

 private:
  std::shared_ptr<const Tracker> tracker_;
  TrackerState state_;
  // A measurement of the wrong size is passed on as a non-finite one: rejected and counted.
  static constexpr double invalid_z_[6] = {NAN, NAN, NAN, NAN, NAN, NAN};
};

}  // namespace vsplan
