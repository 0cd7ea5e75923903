// When the linear prediction holds (docs/method.md s.19): LQG-MP assumes the tracker's command
// is never clipped and the run never aborts. From the belief, the commanded velocity and its
// change per period are Gaussian (the nominal plus the LQR feedback on the estimate), so the
// probability that a correction reaches a speed or acceleration limit, that the estimate crosses
// the abort bound, or that the gate rejects a measurement can be read off before the arm moves.
#pragma once

#include <string>

#include "vsplan/common.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/tracker.hpp"

namespace vsplan {

/// A clip at step t leaves at the end of the path the part w_t = prod_{s > t} |1 + tau lambda_s|
/// of itself (the tracker corrects it from the next step on, docs/method.md s.19): the steps with
/// w_t at least this are those whose clips the prediction must avoid.
inline constexpr double kPersistenceFloor = 0.01;

/// The validity of a belief's prediction against a tracker's settings (docs/method.md s.19).
/// Probabilities per step are exact for the Gaussian of the belief; the totals over the path
/// are union bounds (the expected number of such events, at most 1), so they bound the
/// probability that it happens anywhere.
struct VSPLAN_EXPORT BeliefValidity {
  bool computed = false;
  /// P(|u_t,j| > max_joint_speed_j), l x dof, t = 0..l-1 (the steps the tracker takes).
  RowMat speed_clip;
  /// P(|u_t,j - u_{t-1},j| > max_joint_accel_j tau), l x dof (u_{-1} = 0: the arm at rest).
  RowMat accel_clip;
  /// P(|xt_t,j| > abort_deviation) of the deviation the abort watches, l x dof.
  RowMat abort;
  /// Standard deviation of the correction ub_t = L_t xt_t, l x dof, rad/s.
  RowMat correction_std;
  /// Standard deviation of the correction's change per period ub_t - ub_{t-1}, l x dof, rad/s.
  RowMat correction_jump_std;
  /// Per joint, the largest nominal |u*_t| / max_joint_speed and |u*_t - u*_{t-1}| / (max_joint_accel tau).
  Vec peak_speed_fraction, peak_accel_fraction;
  /// w_t, l: the part of a clip at step t still in the state at the end of the path.
  Vec persistence;
  /// Per joint, the largest correction std relative to the limit over the steps whose clips
  /// persist (w_t >= kPersistenceFloor): max_t correction_std / max_joint_speed and
  /// max_t correction_jump_std / (max_joint_accel tau).
  Vec correction_speed_fraction, correction_accel_fraction;
  /// Union bounds over the path (sums, clipped to 1).
  double clip_probability = 0;   ///< a correction reaches a speed or acceleration limit
  /// The same over the steps whose clips persist to the end (w_t >= kPersistenceFloor): what the
  /// ranking and the check's room go by; earlier clips are corrected before the end.
  double late_clip_probability = 0;
  double abort_probability = 0;  ///< the estimate crosses the abort bound
  /// P(the gate rejects at least one measurement) under the model: 1 - (1 - p_gate)^updates.
  double gate_probability = 0;
  /// Expected numbers of clipped (step, joint) pairs and of gated measurements along the path.
  double expected_clips = 0, expected_gated = 0;
};

/// The validity of `belief` for a tracker with `settings` (limits resolved for the belief's dof;
/// empty limits: never clipped). O(l n^2 dof). Throws std::invalid_argument naming a field of
/// settings on bad values.
VSPLAN_EXPORT BeliefValidity assess_validity(const Belief& belief, const TrackerSettings& settings);

/// The part of each limit (per joint, in (0, 1]) that a nominal may use so that the
/// corrections of `validity` keep `z` standard deviations of room: 1 - z * correction fraction,
/// clamped to [floor, 1]. first: speed, second: acceleration.
VSPLAN_EXPORT std::pair<Vec, Vec> required_limit_fractions(const BeliefValidity& validity, double z, double floor);

}  // namespace vsplan
