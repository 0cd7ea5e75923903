#include "vsplan/lqg.hpp"
#include "vsplan/validity.hpp"
#include "tracker_settings.hpp"

#include "bindings.hpp"
#include "trajectory_limits.hpp"

namespace vsplan::py_bindings {

namespace {

// A read-only (rows, cols) NumPy view of a contiguous row-major buffer owned by `owner`.
py::array_t<double> matrix_view(const double* data, py::ssize_t rows, py::ssize_t cols, py::handle owner) {
  const py::ssize_t s = sizeof(double);
  py::array_t<double> a({rows, cols}, {cols * s, s}, data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// Stacks equally sized matrices into a fresh (count, rows, cols) array.
template <class M>
py::array_t<double> stack(const std::vector<M>& ms, py::ssize_t rows, py::ssize_t cols) {
  py::array_t<double> a({static_cast<py::ssize_t>(ms.size()), rows, cols});
  auto r = a.mutable_unchecked<3>();
  for (size_t k = 0; k < ms.size(); ++k)
    for (py::ssize_t i = 0; i < rows; ++i)
      for (py::ssize_t j = 0; j < cols; ++j) r(k, i, j) = ms[k](i, j);
  return a;
}

py::array_t<double> stack_vec6(const std::vector<Vec6>& vs) {
  py::array_t<double> a({static_cast<py::ssize_t>(vs.size()), py::ssize_t(6)});
  auto r = a.mutable_unchecked<2>();
  for (size_t k = 0; k < vs.size(); ++k)
    for (py::ssize_t j = 0; j < 6; ++j) r(k, j) = vs[k][j];
  return a;
}

std::optional<Mat> optional_p0(py::handle obj, int dof) {
  if (obj.is_none()) return std::nullopt;
  (void)dof;   // (dof, dof), or (dof + 6, dof + 6) with an uncertain target: checked by the engine
  return to_mat(obj, "P0", -1, -1);
}

RowMat to_trajectory(py::handle obj, int dof) {
  Mat q = to_mat(obj, "q_traj", -1, dof);
  return q;
}

}  // namespace

void bind_lqg(py::module_& m) {
  py::class_<BeliefValidity>(m, "Validity", R"doc(When a belief's prediction holds (docs/method.md s.19), for one tracker.

LQG-MP assumes the tracker's command is never clipped and the run never aborts. Per step t
(0..l-1) and joint: speed_clip, accel_clip (P that the command reaches the limit), abort (P that
the deviation the abort watches crosses its bound), correction_std and correction_jump_std
(rad/s). The totals are union bounds over the path: clip_probability, abort_probability;
gate_probability = P(the gate rejects at least one measurement).)doc")
      .def_readonly("speed_clip", &BeliefValidity::speed_clip, "(l, dof) P(|u_t,j| > max_joint_speed_j).")
      .def_readonly("accel_clip", &BeliefValidity::accel_clip,
                    "(l, dof) P(|u_t,j - u_t-1,j| > max_joint_accel_j tau).")
      .def_readonly("abort", &BeliefValidity::abort, "(l, dof) P(the watched deviation of joint j > abort_deviation).")
      .def_readonly("correction_std", &BeliefValidity::correction_std, "(l, dof) std of the correction L_t xt_t, rad/s.")
      .def_readonly("correction_jump_std", &BeliefValidity::correction_jump_std,
                    "(l, dof) std of the correction's change per period, rad/s.")
      .def_readonly("peak_speed_fraction", &BeliefValidity::peak_speed_fraction,
                    "(dof,) the nominal's largest |u*| over max_joint_speed.")
      .def_readonly("peak_accel_fraction", &BeliefValidity::peak_accel_fraction,
                    "(dof,) the nominal's largest |u*_t - u*_t-1| over max_joint_accel tau.")
      .def_readonly("correction_speed_fraction", &BeliefValidity::correction_speed_fraction,
                    "(dof,) the largest correction std over max_joint_speed.")
      .def_readonly("correction_accel_fraction", &BeliefValidity::correction_accel_fraction,
                    "(dof,) the largest correction-jump std over max_joint_accel tau.")
      .def_readonly("clip_probability", &BeliefValidity::clip_probability,
                    "Bound on P(a correction reaches a speed or acceleration limit anywhere along the path).")
      .def_readonly("late_clip_probability", &BeliefValidity::late_clip_probability,
                    "The same over the steps whose clips persist to the end (persistence >= 0.01); what ranking uses.")
      .def_readonly("persistence", &BeliefValidity::persistence,
                    "(l,) the part of a clip at step t still in the state at the end of the path.")
      .def_readonly("abort_probability", &BeliefValidity::abort_probability,
                    "Bound on P(the estimate crosses the abort bound anywhere along the path).")
      .def_readonly("gate_probability", &BeliefValidity::gate_probability,
                    "P(the gate rejects at least one measurement) under the model.")
      .def_readonly("expected_clips", &BeliefValidity::expected_clips,
                    "Expected number of clipped (step, joint) pairs.")
      .def_readonly("expected_gated", &BeliefValidity::expected_gated, "Expected number of gated measurements.")
      .def("as_dict", [](const BeliefValidity& v) {
        py::dict d;
        d["clip_probability"] = v.clip_probability;
        d["late_clip_probability"] = v.late_clip_probability;
        d["abort_probability"] = v.abort_probability;
        d["gate_probability"] = v.gate_probability;
        d["expected_clips"] = v.expected_clips;
        d["expected_gated"] = v.expected_gated;
        d["peak_speed_fraction"] = v.peak_speed_fraction;
        d["peak_accel_fraction"] = v.peak_accel_fraction;
        d["correction_speed_fraction"] = v.correction_speed_fraction;
        d["correction_accel_fraction"] = v.correction_accel_fraction;
        return d;
      }, "The totals and per-joint fractions as a dict (what reports carry).")
      .def("__repr__", [](const BeliefValidity& v) {
        return "Validity(clip_probability=" + std::to_string(v.clip_probability) +
               ", abort_probability=" + std::to_string(v.abort_probability) + ")";
      });

  py::class_<Belief>(m, "Belief",
                     R"doc(LQG-MP belief along a nominal trajectory (docs/method.md s.3-5).

The arrays are read-only views of the engine's buffers (no copy).)doc")
      .def_property_readonly("dof", &Belief::dof)
      .def_property_readonly("steps", &Belief::steps, "l; there are l+1 time points.")
      .def_property_readonly("tau", &Belief::tau, "Control period, s.")
      .def_property_readonly(
          "state_cov",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return stacked_view(b.state_cov_buffer().data(), b.steps() + 1, b.dof(), b.dof(), self);
          },
          "X_t, (l+1, dof, dof), rad^2: the top-left block of R_t.")
      .def_property_readonly(
          "R",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return stacked_view(b.R_buffer().data(), b.steps() + 1, 2 * b.state_size(), 2 * b.state_size(), self);
          },
          "R_t, (l+1, 2n, 2n): covariance of [true deviation; its estimate], n = state_size (with an\n"
          "uncertain target the state is [joint deviation; target error], docs/method.md s.12).")
      .def_property_readonly(
          "ee_mean",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.ee_mean_buffer().data(), b.steps() + 1, 3, self);
          },
          "Predicted mean of the tool position g(x*_t) + J_t m_x,t, (l+1, 3), m (docs/method.md s.5, s.9.1);\n"
          "ee_nominal for an unbiased camera.")
      .def_property_readonly(
          "ee_nominal",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.ee_nominal_buffer().data(), b.steps() + 1, 3, self);
          },
          "Tool position at the nominal state g(x*_t), (l+1, 3), m.")
      .def_property_readonly(
          "state_mean",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.state_mean_buffer().data(), b.steps() + 1, b.dof(), self);
          },
          "m_x,t, the mean of the true deviation x_t - x*_t, (l+1, dof), rad: driven by the camera's\n"
          "measurement bias (docs/method.md s.9.1), zero for an unbiased camera.")
      .def_property_readonly(
          "ee_cov",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return stacked_view(b.ee_cov_buffer().data(), b.steps() + 1, 3, 3, self);
          },
          "Tool position covariance J X_t J', (l+1, 3, 3), m^2.")
      .def_property_readonly(
          "pose_mean",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.pose_mean_buffer().data(), b.steps() + 1, 6, self);
          },
          "Predicted mean of [tool position (base frame), m; rotation error e = log(O' R_tool) about the target\n"
          "frame O, rad], (l+1, 6) (docs/method.md s.11); the first three columns are ee_mean.")
      .def_property_readonly(
          "pose_cov",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return stacked_view(b.pose_cov_buffer().data(), b.steps() + 1, 6, 6, self);
          },
          "Covariance of [tool position (base frame); rotation error (target frame)], (l+1, 6, 6), m and rad\n"
          "(docs/method.md s.11); the top-left 3x3 blocks are ee_cov.")
      .def_property_readonly(
          "tool_rotation",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return stacked_view(b.tool_rotation_buffer().data(), b.steps() + 1, 3, 3, self);
          },
          "Tool rotation at the nominal state R(x*_t), (l+1, 3, 3), base frame.")
      .def_property_readonly("pose_frame", [](const Belief& b) { return Mat3(b.pose_frame()); },
                             "The rotation O of pose_mean / pose_cov's rotation error: the model's target rotation.")
      .def(
          "pose_stats",
          [](const Belief& b, int t, py::object orientation) {
            if (t < 0) t += b.steps() + 1;
            const Mat3 O = orientation.is_none() ? b.pose_frame() : Mat3(to_mat(orientation, "orientation", 3, 3));
            return b.pose_stats(t, O);
          },
          py::arg("t") = -1, py::arg("orientation") = py::none(),
          "(mean (6,), cov (6, 6)) of [position; rotation error about orientation (3, 3)] at step t (default the end;\n"
          "orientation default pose_frame): what success_probability uses for a box with that orientation.")
      .def_property_readonly(
          "x_nominal",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.x_nominal().data(), b.steps() + 1, b.dof(), self);
          },
          "Nominal joints x*_t, (l+1, dof), rad; with a lagged actuator where the joints are, behind the\n"
          "commanded path q_command (docs/method.md s.20).")
      .def_property_readonly(
          "q_command",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.q_command().data(), b.steps() + 1, b.dof(), self);
          },
          "The commanded trajectory, (l+1, dof), rad: the rows the tracker is built from (x_nominal for the\n"
          "integrator).")
      .def_property_readonly(
          "actuator_nominal",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.actuator_nominal().data(), b.steps() + 1, b.joint_state_size(), self);
          },
          "The arm's nominal states [q*, s*], (l+1, joint_state_size) (x_nominal for the integrator).")
      .def_property_readonly("joint_state_size", &Belief::joint_state_size,
                             "The arm's states: dof, or 2 dof with a lagged actuator (docs/method.md s.20).")
      .def_property_readonly(
          "u_nominal",
          [](py::object self) {
            const Belief& b = self.cast<const Belief&>();
            return matrix_view(b.u_nominal().data(), b.steps() + 1, b.dof(), self);
          },
          "Nominal controls u*_t, (l+1, dof), rad/s; u*_l = 0.")
      .def_property_readonly(
          "L", [](const Belief& b) { return stack(b.gains().L, b.dof(), b.state_size()); },
          "LQR gains L_t, (l, dof, n): ub_t = L_t xt_t (a copy); n = state_size.")
      .def_property_readonly(
          "K", [](const Belief& b) { return stack(b.gains().K, b.state_size(), 6); },
          "Kalman gains K_t, (l+1, n, 6); K_0 = 0 (a copy).")
      .def_property_readonly(
          "H", [](const Belief& b) { return stack(b.gains().H, 6, b.state_size()); },
          "Measurement Jacobians H_t at x*_t, (l+1, 6, n) (a copy); with an uncertain target the last six\n"
          "columns are dz/dd (docs/method.md s.12).")
      .def_property_readonly(
          "P", [](const Belief& b) { return stack(b.gains().P, b.state_size(), b.state_size()); },
          "Filter covariances P_t, (l+1, n, n), rad^2 (a copy).")
      .def_property_readonly("state_size", &Belief::state_size,
                             "n: the estimated state's size: the arm's states (dof, or [q; s] 2 dof with a lagged\n"
                             "actuator, s.20), then 6 with an uncertain target (its pose error; docs/method.md s.12).")
      .def_property_readonly(
          "goal_shift",
          [](const Belief& b) -> py::object {
            if (!b.gains().uncertain_target()) return py::none();
            return py::cast(Mat(b.gains().goal_shift));
          },
          "Gamma (dof, 6): the joint offset Gamma d that keeps the tool on the target moved by d at the\n"
          "capture (docs/method.md s.12); None when the target is known.")
      .def_property_readonly(
          "z_nominal", [](const Belief& b) { return stack_vec6(b.gains().z_nominal); },
          "Nominal measurements h(x*_t), (l+1, 6) (a copy).")
      .def_property_readonly(
          "noise_cov", [](const Belief& b) { return stack(b.gains().noise_cov, 6, 6); },
          "Measurement noise covariances N_t at x*_t, (l+1, 6, 6) (a copy; zero where not visible).")
      .def_property_readonly(
          "measurement_bias", [](const Belief& b) { return stack_vec6(b.gains().bias); },
          "Measurement biases b_t at x*_t, (l+1, 6), m and rad (a copy; zero where not visible and for an unbiased\n"
          "camera; docs/method.md s.9.1).")
      .def_property_readonly(
          "noise_var",
          [](const Belief& b) {
            std::vector<Vec6> d;
            for (const Mat6& N : b.gains().noise_cov) d.push_back(N.diagonal());
            return stack_vec6(d);
          },
          "Diagonals of N_t, (l+1, 6) (a copy).")
      .def_property_readonly(
          "visible",
          [](const Belief& b) {
            py::array_t<bool> a(static_cast<py::ssize_t>(b.steps()) + 1);
            auto r = a.mutable_unchecked<1>();
            for (int t = 0; t <= b.steps(); ++t) r(t) = b.visible(t);
            return a;
          },
          "(l+1,) bool: whether step t had a measurement update (the target visible at x*_t; docs/method.md s.10).")
      .def_property_readonly("alpha", [](const Belief& b) { return b.gains().alpha; }, "LQR state weight of the gains.")
      .def_property_readonly("beta", [](const Belief& b) { return b.gains().beta; }, "LQR input weight of the gains.")
      .def_property_readonly("P0", [](const Belief& b) { return b.gains().P0; },
                             "Initial estimate covariance (n, n) of the gains, rad^2 (with an uncertain target\n"
                             "blkdiag(P0, diag(target_prior_std^2))).")
      .def(
          "ellipsoid",
          [](const Belief& b, int t, double k) {
            if (t < 0) t += b.steps() + 1;  // Python-style negative index
            return b.ellipsoid(t, k);
          },
          py::arg("t"), py::arg("k") = 3.0,
          "k-sigma ellipsoid of the tool position at step t: (center (3,), axes (3, 3) with the semi-axes as columns), m.")
      .def_property_readonly(
          "validity",
          [](const Belief& b) -> py::object {
            if (!b.validity()) return py::none();
            return py::cast(*b.validity());
          },
          "The Validity of the prediction for the tracker it was planned or propagated for (docs/method.md\n"
          "s.19), or None.")
      .def_property_readonly(
          "clip_probability",
          [](const Belief& b) {
            if (!b.validity())
              throw std::invalid_argument("belief: not assessed against a tracker (vsplan.assess_validity)");
            return b.validity()->clip_probability;
          },
          "Bound on P(a correction reaches a speed or acceleration limit anywhere along the path), for the\n"
          "tracker of vsplan.plan or vsplan.propagate (docs/method.md s.19).")
      .def("__repr__", [](const Belief& b) {
        return "Belief(dof=" + std::to_string(b.dof()) + ", steps=" + std::to_string(b.steps()) + ")";
      });

  // After Belief's class, so that the signature names its Python type.
  m.def(
      "assess_validity",
      [](const Belief& b, py::object settings, py::kwargs kw) {
        const TrackerSettings s = settings_from_python(settings, kw);
        py::gil_scoped_release release;
        return assess_validity(b, s);
      },
      py::arg("belief"), py::arg("settings") = py::none(),
      "The Validity of belief's prediction for a tracker (a TrackerSettings and/or its fields as keywords;\n"
      "docs/method.md s.19).");

  m.def(
      "pose_moments",
      [](py::object R, py::object position_mean, py::object motion_mean, py::object motion_cov, py::object orientation) {
        const Mat3 Rm = to_mat(R, "R", 3, 3);
        const Vec3 p = to_vec(position_mean, "position_mean", 3);
        const Vec6 w = to_vec(motion_mean, "motion_mean", 6);
        const Mat6 S = to_mat(motion_cov, "motion_cov", 6, 6);
        const Mat3 O = orientation.is_none() ? Mat3::Identity() : Mat3(to_mat(orientation, "orientation", 3, 3));
        return pose_moments(Rm, p, w, S, O);
      },
      py::arg("R"), py::arg("position_mean"), py::arg("motion_mean"), py::arg("motion_cov"),
      py::arg("orientation") = py::none(),
      R"doc((mean (6,), cov (6, 6)) of [position; rotation error log(O' R_tool)] from the nominal tool rotation R (3, 3),
the position mean (3,), and the mean (6,) and covariance (6, 6) of the tool's small motion J dx (rows [v; w],
base frame), linearised about R (docs/method.md s.11). orientation: O (3, 3), default identity.)doc");

  m.def(
      "propagate",
      [](const Model& model, py::object q_traj, double alpha, double beta, py::object P0, py::object max_joint_speed,
         py::object max_joint_accel, bool check_limits, py::object settings) {
        const RowMat q = to_trajectory(q_traj, model.dof());
        const std::optional<Mat> p0 = optional_p0(P0, model.dof());
        check_limits_from_python(model, q, max_joint_speed, max_joint_accel, check_limits);
        // docs/method.md s.19: assessed against `settings`, else a tracker with these limits.
        py::dict kw;
        if (settings.is_none()) {
          kw["max_joint_speed"] = max_joint_speed;
          kw["max_joint_accel"] = max_joint_accel;
        }
        kw["alpha"] = alpha;
        kw["beta"] = beta;
        kw["check_limits"] = false;
        TrackerSettings s = settings_from_python(settings, kw);
        s.P0.reset();
        py::gil_scoped_release release;
        Belief b = propagate(model, q, alpha, beta, p0);
        b.set_validity(assess_validity(b, s));
        return b;
      },
      py::arg("model"), py::arg("q_traj"), py::arg("alpha") = 1.0, py::arg("beta") = 1.0, py::arg("P0") = py::none(),
      py::arg("max_joint_speed") = py::none(), py::arg("max_joint_accel") = py::none(), py::arg("check_limits") = true,
      py::arg("settings") = py::none(),
      (std::string(R"doc(LQG-MP along q_traj (l+1, dof), one row per control period (docs/method.md s.3-5).

u*_t = (q_{t+1} - q_t) / tau; LQR cost C = alpha I, D = beta I; P0 (dof, dof) SPD,
default diag(joint_noise_std^2). Returns a Belief, its validity (docs/method.md s.19) assessed
against `settings` (a TrackerSettings: its limits, abort bound and gate), else against a tracker
with max_joint_speed and max_joint_accel.
)doc") + kLimitsDoc).c_str());
}

}  // namespace vsplan::py_bindings
