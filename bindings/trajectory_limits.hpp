// The limit check of a given trajectory (check_trajectory_limits) as the Python calls take
// it: max_joint_speed / max_joint_accel (a number or (dof,), None = not checked) and the
// explicit opt-out check_limits=False.
#pragma once

#include "bindings.hpp"
#include "vsplan/model.hpp"
#include "vsplan/trajectory.hpp"

namespace vsplan::py_bindings {

MotionLimits motion_limits_from_python(py::handle max_joint_speed, py::handle max_joint_accel, Eigen::Index dof);

inline void check_limits_from_python(const Model& model, const RowMat& q, py::handle max_joint_speed,
                                     py::handle max_joint_accel, bool check_limits) {
  if (!check_limits) return;
  const MotionLimits limits = motion_limits_from_python(max_joint_speed, max_joint_accel, model.dof());
  check_trajectory_limits(model.robot(), q, model.tau(), &limits);
}

inline constexpr const char* kLimitsDoc =
    "max_joint_speed, max_joint_accel: the arm's limits (rad/s, rad/s^2; a number or (dof,); None = not "
    "checked); q_traj must stay within them and within the joint limits, or a ValueError names the row, the "
    "joint and the limit. check_limits=False skips this check, for analysing such a trajectory only.";

}  // namespace vsplan::py_bindings
