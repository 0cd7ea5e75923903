#include "vsplan/controller.hpp"

#include <cmath>
#include <memory>

#include "bindings.hpp"
#include "tracker_settings.hpp"

namespace vsplan::py_bindings {

namespace {

py::array_t<double> copy_vec(const Vec& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

}  // namespace

void bind_controller(py::module_& m) {

  py::class_<CaptureController>(m, "CaptureController",
                                R"doc(The online capture controller: one step per control period.

Tracks the nominal trajectory q_traj ((l+1, dof), rad) with the LQR gains and a Kalman
filter on the deviation (docs/method.md s.3, s.14), both computed at construction. step(z) takes the
camera's measured pose6 of the target (6,) (c_t_o in m, theta-u in rad) at the arm's current
state, or None when the camera lost it (predict only), and returns the joint velocity
command (dof,) in rad/s to hold for one period. After l steps `done` is True.

A measurement whose squared Mahalanobis distance against the predicted innovation covariance
exceeds the gate (default: chi-square(6) quantile 0.999) is rejected and treated as
missing; so is one of the wrong size or with a non-finite entry (counted in `rejected` and
`invalid`, no exception). Commands are clipped to max_joint_speed (rad/s) and max_joint_accel (rad/s^2,
against the previous command). When the estimated deviation exceeds abort_deviation (rad) the
controller aborts and ramps the command down to zero within max_joint_accel (`finished` once it
is zero). After that, and after done, step returns zeros and changes nothing.)doc")
      .def(py::init([](const Model& model, py::object q_traj, py::object alpha, py::object beta, py::object settings,
                       bool unlimited, py::kwargs kw) {
             py::dict fields(kw);
             if (!alpha.is_none()) fields["alpha"] = alpha;
             if (!beta.is_none()) fields["beta"] = beta;
             TrackerSettings o = settings_from_python(settings, fields);
             // The controller drives an arm: without a limit in the settings it takes the robot
             // description's (URDF velocity), and without either it does not start unless told
             // to (issue 26), so that a trajectory jumping a joint is refused as by vsplan
             // evaluate and the C interface, and every command is clipped.
             const bool no_limit = o.max_joint_speed.size() == 0 && o.max_joint_accel.size() == 0;
             if (no_limit && !unlimited && model.robot().joint_speed_limits().size() > 0)
               o.max_joint_speed = model.robot().joint_speed_limits();
             std::unique_ptr<CaptureController> c;
             if (py::isinstance<Belief>(q_traj)) {
               const Belief& belief = q_traj.cast<const Belief&>();
               if (fields.contains("alpha") || fields.contains("beta") || fields.contains("P0"))
                 throw std::invalid_argument("alpha: with a Belief the gains are the belief's; give alpha, beta and P0 "
                                             "to vsplan.propagate instead");
               py::gil_scoped_release release;
               c = std::make_unique<CaptureController>(model, belief, o);
             } else {
               const RowMat q = to_mat(q_traj, "q_traj", -1, model.dof());
               py::gil_scoped_release release;
               c = std::make_unique<CaptureController>(model, q, o);
             }
             // (Checked last, so that a bad argument is named first.)
             if (o.max_joint_speed.size() == 0 && o.max_joint_accel.size() == 0 && !unlimited)
               throw std::invalid_argument(
                   "settings: no joint speed or acceleration limit, and the robot description gives none; the "
                   "controller drives an arm: give settings with the arm's limits (Scenario.tracker_settings()), "
                   "max_joint_speed= and max_joint_accel=, or unlimited=True to run without limits (analysis and "
                   "simulation only)");
             return c.release();
           }),
           py::arg("model"), py::arg("q_traj"), py::arg("alpha") = py::none(), py::arg("beta") = py::none(),
           py::arg("settings") = py::none(), py::kw_only(), py::arg("unlimited") = false,
           R"doc(Build the controller; gains are computed here (or taken from a Belief).

Parameters
----------
model : Model
q_traj : (l+1, dof) nominal trajectory, rad, one row per control period; or a Belief from
    vsplan.propagate, whose trajectory and gains are used as they are
alpha, beta : LQR weights, C = alpha I, D = beta I (default: the settings')
settings : vsplan.TrackerSettings (None: the defaults)
unlimited : True to build it without any joint speed or acceleration limit; by default one is
    required: from `settings` (e.g. Scenario.tracker_settings()) or max_joint_speed= /
    max_joint_accel=; when these give none, the robot description's speed limits
    (model.robot.joint_speed_limits, a URDF's <limit velocity>); a controller with none of
    these is refused with a ValueError
**fields : any TrackerSettings field (P0, max_joint_speed, max_joint_accel, gate_probability,
    gate_threshold, abort_deviation, initial_command, check_limits), overriding `settings`

With check_limits (the default) a q_traj outside the joint limits or faster than
max_joint_speed / max_joint_accel is refused with a ValueError naming the row, the joint and the
limit.)doc")
      .def(
          "step",
          [](CaptureController& c, py::object z) {
            if (z.is_none()) return copy_vec(c.step());
            py::array_t<double, py::array::c_style | py::array::forcecast> a;
            try {
              a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(z);
            } catch (const py::error_already_set&) {
            }
            if (!a) throw std::invalid_argument("z: expected None or an array of 6 numbers, got " +
                                                std::string(py::str(py::type::of(z).attr("__name__"))));
            // Wrong size or non-finite: rejected and counted by the controller, as in C++.
            const Eigen::Index n = a.ndim() == 1 ? a.shape(0) : 0;   // not 1-D: invalid
            return copy_vec(c.step(Eigen::Map<const Vec>(a.data(), n)));
          },
          py::arg("z"),
          "One control period: z = measured pose6 (6,) or None; returns the command (dof,), rad/s.")
      .def("reset", &CaptureController::reset, "Back to t = 0: zero estimate, P0, counters cleared.")
      .def_property_readonly("done", &CaptureController::done, "True once l steps were taken.")
      .def_property_readonly("aborted", &CaptureController::aborted, "True after the deviation bound was exceeded.")
      .def_property_readonly("rejected", &CaptureController::rejected,
                             "Measurements rejected (by the gate or as invalid) since construction or reset().")
      .def_property_readonly("invalid", &CaptureController::invalid, "Measurements of the wrong size or not finite.")
      .def_property_readonly("missing", &CaptureController::missing, "Steps without a measurement (z=None).")
      .def_property_readonly("limited", &CaptureController::limited, "Commands clipped by a limit.")
      .def_property_readonly("t", &CaptureController::t, "Steps taken so far, 0..l.")
      .def_property_readonly("steps", &CaptureController::steps, "l, the steps of the trajectory.")
      .def_property_readonly("dof", &CaptureController::dof)
      .def_property_readonly("tau", &CaptureController::tau, "Control period, s.")
      .def_property_readonly("settings", [](const CaptureController& c) { return c.settings(); },
                             "The TrackerSettings in force (a copy; limits given as a number repeated per joint).")
      .def_property_readonly("finished", &CaptureController::finished,
                             "done, or aborted with the command ramped down to zero: nothing more to send.")
      .def_property_readonly("gate_threshold", [](const CaptureController& c) { return c.settings().gate_threshold; },
                             "The gate on the squared Mahalanobis distance.")
      .def_property_readonly("estimate", [](const CaptureController& c) { return copy_vec(c.estimate()); },
                             "Estimated deviation x_t - x*_t (dof,), rad, at t = estimate_t.")
      .def_property_readonly("estimate_t", &CaptureController::estimate_t, "Time index of the estimate.")
      .def_property_readonly("estimated_state", [](const CaptureController& c) { return copy_vec(c.estimated_state()); },
                             "Estimated joint state x*_t + estimate (dof,), rad.")
      .def_property_readonly("covariance", [](const CaptureController& c) { return Mat(c.covariance()); },
                             "Covariance of the estimate (n, n), n = state_size: the joints' (dof, dof) block first,\n"
                             "rad^2; with an uncertain target then the target error's (m, rad).")
      .def_property_readonly("state_size", &CaptureController::state_size,
                             "The estimated state's size: dof, or dof + 6 with an uncertain target.")
      .def_property_readonly("estimated_target_offset",
                             [](const CaptureController& c) { return Vec(c.estimated_target_offset()); },
                             "The estimated target error d (6,), [m, m, m, rad, rad, rad] in the target frame\n"
                             "(docs/method.md s.12); zero when the model's target is known.")
      .def_property_readonly("believed_target", [](const CaptureController& c) { return Mat4(c.believed_target()); },
                             "The target as now believed (4, 4): model.target @ target_offset_transform(d).")
      .def_property_readonly("command", [](const CaptureController& c) { return copy_vec(c.command()); },
                             "The last command (dof,), rad/s.")
      .def_property_readonly("last_flags", &CaptureController::last_flags, "StepFlag bits of the last step.")
      .def_property_readonly(
          "last_status",
          [](const CaptureController& c) {
            const std::uint32_t f = c.last_flags();
            py::dict d;
            d["used"] = bool(f & kStepMeasurementUsed);
            d["missing"] = bool(f & kStepMeasurementMissing);
            d["rejected"] = bool(f & kStepMeasurementRejected);
            d["invalid"] = bool(f & kStepMeasurementInvalid);
            d["limited"] = bool(f & kStepLimited);
            d["done"] = bool(f & kStepDone);
            d["aborted"] = bool(f & kStepAborted);
            d["after_end"] = bool(f & kStepAfterEnd);
            d["no_update"] = bool(f & kStepNoUpdate);
            d["not_visible"] = bool(f & kStepNotVisible);
            return d;
          },
          "The last step's flags as a dict of bools.")
      .def_property_readonly("last_mahalanobis2", &CaptureController::last_mahalanobis2,
                             "Squared Mahalanobis distance of the last innovation (nan if none).")
      .def_property_readonly("q_nominal", [](const CaptureController& c) { return RowMat(c.nominal()); },
                             "The nominal trajectory (l+1, dof), rad.")
      .def("__repr__", [](const CaptureController& c) {
        return "CaptureController(dof=" + std::to_string(c.dof()) + ", t=" + std::to_string(c.t()) + "/" +
               std::to_string(c.steps()) + ", done=" + (c.done() ? "True" : "False") +
               ", aborted=" + (c.aborted() ? "True" : "False") + ", rejected=" + std::to_string(c.rejected()) + ")";
      });

  m.attr("STEP_MEASUREMENT_USED") = static_cast<int>(kStepMeasurementUsed);
  m.attr("STEP_MEASUREMENT_MISSING") = static_cast<int>(kStepMeasurementMissing);
  m.attr("STEP_MEASUREMENT_REJECTED") = static_cast<int>(kStepMeasurementRejected);
  m.attr("STEP_MEASUREMENT_INVALID") = static_cast<int>(kStepMeasurementInvalid);
  m.attr("STEP_LIMITED") = static_cast<int>(kStepLimited);
  m.attr("STEP_DONE") = static_cast<int>(kStepDone);
  m.attr("STEP_ABORTED") = static_cast<int>(kStepAborted);
  m.attr("STEP_AFTER_END") = static_cast<int>(kStepAfterEnd);
  m.attr("STEP_NO_UPDATE") = static_cast<int>(kStepNoUpdate);
  m.attr("STEP_NOT_VISIBLE") = static_cast<int>(kStepNotVisible);
}

}  // namespace vsplan::py_bindings
