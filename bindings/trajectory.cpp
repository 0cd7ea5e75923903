#include "vsplan/trajectory.hpp"

#include "vsplan/robot.hpp"

#include <cmath>
#include <limits>

#include "bindings.hpp"

namespace vsplan::py_bindings {

namespace {

// A per-joint limit from a number (every joint) or a vector of length dof; None -> empty.
Vec joint_vector(py::handle obj, Eigen::Index dof, const std::string& name, bool allow_inf) {
  if (obj.is_none()) return Vec();
  Vec v;
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) {
    v = Vec::Constant(dof, obj.cast<double>());
  } else {
    py::array_t<double, py::array::c_style | py::array::forcecast> a;
    try {
      a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
    } catch (const py::error_already_set&) {
    }
    if (!a || a.ndim() != 1 || a.shape(0) != dof)
      throw std::invalid_argument(name + ": expected a number or a vector of length " + std::to_string(dof));
    v = Eigen::Map<const Vec>(a.data(), dof);
  }
  for (Eigen::Index j = 0; j < v.size(); ++j)
    if (std::isnan(v[j]) || (!allow_inf && std::isinf(v[j])) || !(v[j] > 0))
      throw std::invalid_argument(name + ": expected values > 0" + std::string(allow_inf ? " (inf allowed)" : "") +
                                  ", got " + std::to_string(v[j]) + " for joint " + std::to_string(j));
  return v;
}

}  // namespace

MotionLimits motion_limits_from_python(py::handle max_joint_speed, py::handle max_joint_accel, Eigen::Index dof) {
  MotionLimits m;
  m.max_joint_speed = joint_vector(max_joint_speed, dof, "max_joint_speed", false);
  m.max_joint_accel = joint_vector(max_joint_accel, dof, "max_joint_accel", true);
  return m;
}

void bind_trajectory(py::module_& m) {
  m.def(
      "default_motion_limits",
      [](int dof) {
        if (dof < 1) throw std::invalid_argument("dof: expected >= 1, got " + std::to_string(dof));
        const MotionLimits d = MotionLimits::defaults(dof);
        return py::make_tuple(d.max_joint_speed, d.max_joint_accel);
      },
      py::arg("dof"),
      "The engine's joint limits where none are given: (max_joint_speed (dof,) rad/s, max_joint_accel (dof,) rad/s^2).");
  m.def(
      "time_parameterize",
      [](py::object path, double tau, py::object max_joint_speed, py::object max_joint_accel) {
        const RowMat w = to_mat(path, "path");
        MotionLimits lim = motion_limits_from_python(max_joint_speed, max_joint_accel, w.cols());
        if (lim.max_joint_speed.size() == 0) throw std::invalid_argument("max_joint_speed: expected a number or a vector, got None");
        py::gil_scoped_release release;
        return time_parameterize(w, tau, lim);
      },
      py::arg("path"), py::arg("tau"), py::arg("max_joint_speed"), py::arg("max_joint_accel") = py::none(),
      R"doc(Time-parameterise a piecewise-linear joint path into a nominal trajectory.

path: (k, dof) waypoints, rad. tau: control period, s. max_joint_speed: rad/s, a number or (dof,).
max_joint_accel: rad/s^2, a number or (dof,), None = velocity-limited only.
Each segment runs rest-to-rest on its time-optimal trapezoidal profile; the duration is
stretched to whole periods. Returns (l+1, dof): row 0 = path[0], row l = path[-1] exactly,
|q[t+1] - q[t]| <= max_joint_speed tau.)doc");
  m.def(
      "path_duration",
      [](py::object path, py::object max_joint_speed, py::object max_joint_accel) {
        const RowMat w = to_mat(path, "path");
        MotionLimits lim = motion_limits_from_python(max_joint_speed, max_joint_accel, w.cols());
        if (lim.max_joint_speed.size() == 0) throw std::invalid_argument("max_joint_speed: expected a number or a vector, got None");
        return path_duration(w, lim);
      },
      py::arg("path"), py::arg("max_joint_speed"), py::arg("max_joint_accel") = py::none(),
      "Duration (s) of time_parameterize's profile before rounding up to whole periods.");
  m.def(
      "check_trajectory_limits",
      [](const Robot& robot, py::object q_traj, double tau, py::object max_joint_speed, py::object max_joint_accel) {
        const RowMat q = to_mat(q_traj, "q_traj");
        const MotionLimits lim = motion_limits_from_python(max_joint_speed, max_joint_accel, robot.dof());
        check_trajectory_limits(robot, q, tau, &lim);
      },
      py::arg("robot"), py::arg("q_traj"), py::arg("tau"), py::arg("max_joint_speed") = py::none(),
      py::arg("max_joint_accel") = py::none(),
      R"doc(Raise ValueError naming the row, the joint and the limit unless the arm can follow q_traj.

q_traj (l+1, dof), rad, one row per control period tau (s): every row within robot.joint_limits,
every step's speed |q[t+1] - q[t]| / tau within max_joint_speed (rad/s, a number or (dof,)) and
every second difference / tau^2 within max_joint_accel (rad/s^2); None = that limit unchecked.
The check propagate, simulate, CaptureController and the command line make (check_limits=True).)doc");
  m.def(
      "nominal_controls", [](py::object q_traj, double tau) { return nominal_controls(to_mat(q_traj, "q_traj"), tau); },
      py::arg("q_traj"), py::arg("tau"), "u*_t = (q[t+1] - q[t]) / tau, (l+1, dof), rad/s, with u*_l = 0.");
  m.def(
      "resample_path", [](py::object path, int count) { return resample_path(to_mat(path, "path"), count); },
      py::arg("path"), py::arg("count"), "The path at `count` points equally spaced in joint-space arc length.");
}

}  // namespace vsplan::py_bindings
