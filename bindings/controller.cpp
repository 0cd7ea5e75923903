#include "vsplan/controller.hpp"

#include <cmath>

#include "bindings.hpp"

namespace vsplan::py_bindings {

namespace {

Vec optional_limit(py::handle obj, const std::string& name, int dof) {
  if (obj.is_none()) return Vec();
  // A scalar applies to every joint.
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) return Vec::Constant(dof, obj.cast<double>());
  return to_vec(obj, name, dof);
}

py::array_t<double> copy_vec(const Vec& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

}  // namespace

void bind_controller(py::module_& m) {
  m.def("chi_square6_quantile", &chi_square6_quantile, py::arg("p"),
        "The p-quantile of the chi-square distribution with 6 degrees of freedom (the gate).");
  m.def("chi_square6_cdf", &chi_square6_cdf, py::arg("x"), "P(X <= x) for X ~ chi-square(6).");

  py::class_<CaptureController>(m, "CaptureController",
                                R"doc(The online capture controller: one step per control period.

Tracks the nominal trajectory q_traj ((l+1, dof), rad) with the LQR gains and a Kalman
filter on the deviation (METHOD.md s.3), both computed at construction. step(z) takes the
camera's measured pose6 of the target (6,) (c_t_o in m, theta-u in rad) at the arm's current
state, or None when the camera lost it (predict only), and returns the joint velocity
command (dof,) in rad/s to hold for one period. After l steps `done` is True.

A measurement whose squared Mahalanobis distance against the predicted innovation covariance
exceeds the gate (default: chi-square(6) quantile 0.999) is rejected and treated as
missing; so is one of the wrong size or with a non-finite entry (counted in `rejected` and
`invalid`, no exception). Commands are clipped to max_speed (rad/s) and max_accel (rad/s^2,
against the previous command). When the estimated deviation exceeds abort_deviation (rad) the
controller aborts. After done or abort, step returns zeros and changes nothing.)doc")
      .def(py::init([](const Model& model, py::object q_traj, double alpha, double beta, py::object P0,
                       py::object max_speed, py::object max_accel, double gate_probability, py::object gate_threshold,
                       double abort_deviation, py::object initial_command, bool check_limits) {
             const int dof = model.dof();
             ControllerOptions o;
             o.alpha = alpha;
             o.beta = beta;
             if (!P0.is_none()) o.P0 = to_mat(P0, "P0", dof, dof);
             o.max_speed = optional_limit(max_speed, "max_speed", dof);
             o.max_accel = optional_limit(max_accel, "max_accel", dof);
             if (!gate_threshold.is_none()) {
               o.gate_threshold = gate_threshold.cast<double>();
             } else {
               if (!(gate_probability > 0 && gate_probability <= 1))
                 throw std::invalid_argument("gate_probability: expected a probability in (0, 1], got " +
                                             std::to_string(gate_probability));
               o.gate_threshold = gate_probability == 1.0 ? std::numeric_limits<double>::infinity()
                                                          : chi_square6_quantile(gate_probability);
             }
             o.abort_deviation = abort_deviation;
             if (!initial_command.is_none()) o.initial_command = to_vec(initial_command, "initial_command", dof);
             o.check_limits = check_limits;
             const RowMat q = to_mat(q_traj, "q_traj", -1, dof);
             py::gil_scoped_release release;
             return new CaptureController(model, q, o);
           }),
           py::arg("model"), py::arg("q_traj"), py::arg("alpha") = 1.0, py::arg("beta") = 1.0, py::arg("P0") = py::none(),
           py::arg("max_speed") = py::none(), py::arg("max_accel") = py::none(), py::arg("gate_probability") = 0.999,
           py::arg("gate_threshold") = py::none(), py::arg("abort_deviation") = 0.1,
           py::arg("initial_command") = py::none(), py::arg("check_limits") = true,
           R"doc(Build the controller; gains are computed here.

Parameters
----------
model : Model
q_traj : (l+1, dof) nominal trajectory, rad, one row per control period
alpha, beta : LQR weights, C = alpha I, D = beta I
P0 : (dof, dof) initial estimate covariance, rad^2 (default diag(joint_noise_std^2))
max_speed : (dof,) or scalar joint speed limits, rad/s (None: none)
max_accel : (dof,) or scalar joint acceleration limits, rad/s^2 (None: none)
gate_probability : the gate is the chi-square(6) quantile of this (1.0: no gate)
gate_threshold : the gate as a squared Mahalanobis distance (overrides gate_probability)
abort_deviation : abort when max |estimated deviation| exceeds this, rad (inf: never)
initial_command : (dof,) the command before the first step, rad/s (default zeros: at rest)
check_limits : refuse (ValueError naming the row, the joint and the limit) a q_traj outside the
    joint limits or faster than max_speed / max_accel; False only to analyse such a trajectory)doc")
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
      .def_property_readonly("gate_threshold", [](const CaptureController& c) { return c.options().gate_threshold; },
                             "The gate on the squared Mahalanobis distance.")
      .def_property_readonly("estimate", [](const CaptureController& c) { return copy_vec(c.estimate()); },
                             "Estimated deviation x_t - x*_t (dof,), rad, at t = estimate_t.")
      .def_property_readonly("estimate_t", &CaptureController::estimate_t, "Time index of the estimate.")
      .def_property_readonly("estimated_state", [](const CaptureController& c) { return copy_vec(c.estimated_state()); },
                             "Estimated joint state x*_t + estimate (dof,), rad.")
      .def_property_readonly("covariance", [](const CaptureController& c) { return Mat(c.covariance()); },
                             "Covariance of the estimate (dof, dof), rad^2.")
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
}

}  // namespace vsplan::py_bindings
