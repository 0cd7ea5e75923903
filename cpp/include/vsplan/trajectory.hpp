// Nominal trajectories (docs/method.md s.2, s.7): a piecewise-linear joint path turned into
// rows one control period apart under per-joint velocity and acceleration limits, and the
// nominal controls u*_t = (x*_{t+1} - x*_t) / tau that LQG-MP linearises about.
#pragma once

#include <string>

#include "vsplan/common.hpp"
#include "vsplan/robot.hpp"

namespace vsplan {

/// Per-joint limits of the time parameterisation.
struct VSPLAN_EXPORT MotionLimits {
  Vec max_joint_speed;       ///< (dof), rad/s (m/s for prismatic joints), > 0
  Vec max_joint_accel;   ///< (dof), rad/s^2, > 0; +inf (or empty) = velocity-limited only

  /// The same limits for every joint.
  static MotionLimits uniform(int dof, double max_joint_speed, double max_joint_accel);
  /// The engine's limits where none are given (planning, a scenario without
  /// motion.max_joint_speed_deg_s / max_joint_accel_deg_s2): 20 deg/s and 60 deg/s^2 per joint.
  static MotionLimits defaults(int dof);
  /// These limits with every empty field replaced by the default.
  MotionLimits or_defaults(int dof) const;
  /// Throws std::invalid_argument naming the field unless sizes are dof and values > 0.
  void validate(int dof) const;
};

/// The one check that a nominal trajectory is one the arm can follow; every consumer of a
/// given trajectory (propagate, simulate, the controllers, the C interface, the command
/// line) calls it, with an explicit opt-out only for analysis. Throws std::invalid_argument
/// naming `name`, the row, the joint and the limit unless
///  - every row q_t (rad or m) is within robot.joint_limits() (inclusive, 1e-9 slack), and,
///    where `limits` is given (nullptr or empty vectors: not checked),
///  - every step |q_{t+1,j} - q_{t,j}| / tau <= max_velocity_j, the speed it commands, and
///  - every interior second difference |q_{t+1,j} - 2 q_{t,j} + q_{t-1,j}| / tau^2 <=
///    max_acceleration_j,
/// both with a relative slack of 1e-6 for the rounding of time_parameterize. The shape and
/// finiteness of q_traj are checked too (at least one row, robot.dof() columns).
VSPLAN_EXPORT void check_trajectory_limits(const Robot& robot, const Eigen::Ref<const RowMat>& q_traj, double tau,
                                           const MotionLimits* limits = nullptr,
                                           const std::string& name = "q_traj");

/// Time-parameterises the piecewise-linear path through the waypoints (k x dof, k >= 1):
/// each segment is traversed rest-to-rest on the time-optimal trapezoidal (or triangular)
/// speed profile along the segment, so every joint stays within its velocity and
/// acceleration limit and the velocity is continuous (zero at the waypoints). The total
/// duration is then stretched to a whole number n >= 1 of control periods and sampled
/// every tau: the result has n+1 rows, row 0 = waypoints[0] and row n = waypoints[k-1]
/// exactly, and |q_{t+1,j} - q_{t,j}| <= max_velocity_j * tau,
/// |q_{t+1,j} - 2 q_{t,j} + q_{t-1,j}| <= max_acceleration_j * tau^2 (up to rounding).
/// Repeated waypoints are skipped. Throws std::invalid_argument on bad input.
VSPLAN_EXPORT RowMat time_parameterize(const Eigen::Ref<const RowMat>& waypoints, double tau,
                                       const MotionLimits& limits);

/// traj with its last row repeated `steps` more times (>= 0): the arm commanded to stay at the
/// goal for that many periods (docs/method.md s.20).
VSPLAN_EXPORT RowMat hold_at_goal(const Eigen::Ref<const RowMat>& traj, int steps);

/// Duration (s) of the unstretched profile of time_parameterize (before rounding up to
/// whole periods).
VSPLAN_EXPORT double path_duration(const Eigen::Ref<const RowMat>& waypoints, const MotionLimits& limits);

/// Nominal controls u*_t = (q_{t+1} - q_t) / tau, (l+1) x dof, rad/s, with u*_l = 0.
VSPLAN_EXPORT RowMat nominal_controls(const Eigen::Ref<const RowMat>& q_traj, double tau);

/// The straight joint-space path from q_from to q_to as two waypoints (2 x dof).
VSPLAN_EXPORT RowMat straight_path(const Eigen::Ref<const Vec>& q_from, const Eigen::Ref<const Vec>& q_to);

/// Joint-space length of the path, sum of |w_{i+1} - w_i| (Euclidean), rad.
VSPLAN_EXPORT double path_length(const Eigen::Ref<const RowMat>& waypoints);

/// The path resampled at `count` points equally spaced in joint-space arc length
/// (count x dof); a zero-length path repeats its first point.
VSPLAN_EXPORT RowMat resample_path(const Eigen::Ref<const RowMat>& waypoints, int count);

}  // namespace vsplan
