#include "vsplan/simulate.hpp"

#include "bindings.hpp"
#include "simulate_common.hpp"
#include "stoppable.hpp"
#include "tracker_settings.hpp"

namespace vsplan::py_bindings {

void bind_simulate(py::module_& m) {
  py::class_<Simulation>(m, "Simulation", "Result of a closed-loop Monte Carlo (vsplan.simulate or vsplan.simulate_pbvs).")
      .def_readonly("runs", &Simulation::runs)
      .def_readonly("steps", &Simulation::steps, "Control periods per run.")
      .def_readonly("seed", &Simulation::seed)
      .def_readonly("threads", &Simulation::threads, "Threads actually used.")
      .def_property_readonly(
          "final_positions",
          [](py::object self) {
            const Simulation& s = self.cast<const Simulation&>();
            return readonly_view(s.final_positions.data(), {static_cast<py::ssize_t>(s.kept_runs), 3}, self);
          },
          "(kept_runs, 3) final true tool position of each run, m (a diverged run: the last position reached); "
          "kept_runs = runs unless fewer were asked for (keep_runs).")
      .def_property_readonly(
          "traces",
          [](py::object self) -> py::object {
            const Simulation& s = self.cast<const Simulation&>();
            if (s.traces.empty()) return py::none();
            return readonly_view(s.traces.data(),
                                 {static_cast<py::ssize_t>(s.traced_runs), static_cast<py::ssize_t>(s.steps) + 1, 3}, self);
          },
          "(traced_runs, steps+1, 3) tool position per run and step, m, or None unless keep_traces (True: every "
          "run; n: the first n). After a divergence (or a PBVS stop at convergence) the rows repeat the last "
          "position reached.")
      .def_readonly("kept_runs", &Simulation::kept_runs, "Runs whose final position, success, divergence and "
                    "length are kept (the first ones); the summary is over all runs.")
      .def_readonly("traced_runs", &Simulation::traced_runs, "Runs whose trace is kept (the first ones).")
      .def_property_readonly("success", [](const Simulation& s) {
            py::array_t<bool> a(static_cast<py::ssize_t>(s.kept_runs));
            auto r = a.mutable_unchecked<1>();
            for (long i = 0; i < s.kept_runs; ++i) r(i) = s.success[i] != 0;
            return a;
          }, "(runs,) bool: the run ended inside the box (and did not diverge).")
      .def_property_readonly("diverged_runs", [](const Simulation& s) {
            py::array_t<bool> a(static_cast<py::ssize_t>(s.kept_runs));
            auto r = a.mutable_unchecked<1>();
            for (long i = 0; i < s.kept_runs; ++i) r(i) = s.diverged_runs[i] != 0;
            return a;
          }, "(kept_runs,) bool: the run's state became non-finite (PBVS: or it lost the target); a failure.")
      .def_property_readonly("aborted_runs", [](const Simulation& s) {
            py::array_t<bool> a(static_cast<py::ssize_t>(s.kept_runs));
            auto r = a.mutable_unchecked<1>();
            for (long i = 0; i < s.kept_runs; ++i) r(i) = s.aborted_runs[i] != 0;
            return a;
          }, "(kept_runs,) bool: the tracker aborted the run (estimated deviation beyond abort_deviation); a failure.")
      .def_property_readonly("steps_run", [](const Simulation& s) {
            return py::array_t<int>(static_cast<py::ssize_t>(s.kept_runs), s.steps_run.data());
          }, "(runs,) control periods each run actually ran.")
      .def_readonly("successes", &Simulation::successes)
      .def_readonly("diverged", &Simulation::diverged, "Number of runs that diverged (counted as failures).")
      .def_readonly("aborted", &Simulation::aborted, "Number of runs the tracker aborted (counted as failures).")
      .def_readonly("success_rate", &Simulation::success_rate, "successes / runs.")
      .def_readonly("confidence_interval", &Simulation::confidence_interval, "(lo, hi) Wilson 95 % interval of the rate.")
      .def_property_readonly("final_mean", [](const Simulation& s) { return Vec3(s.final_mean); },
                             "(3,) mean final position of the runs that did not diverge, m.")
      .def_property_readonly("final_cov", [](const Simulation& s) { return Mat3(s.final_cov); },
                             "(3, 3) sample covariance of those final positions, m^2.")
      .def("__repr__", [](const Simulation& s) {
        return "Simulation(runs=" + std::to_string(s.runs) + ", steps=" + std::to_string(s.steps) +
               ", success_rate=" + std::to_string(s.success_rate) + ", diverged=" + std::to_string(s.diverged) + ", aborted=" + std::to_string(s.aborted) + ")";
      });

  m.def("agreement_tolerance", &agreement_tolerance, py::arg("predicted"), py::arg("runs"),
        "max(0.01, 3 sqrt(p (1 - p) / runs)) for the prediction p: how far a simulated rate over `runs` runs "
        "may be from it (docs/method.md s.15).");
  m.def("prediction_agrees", &prediction_agrees, py::arg("predicted"), py::arg("rate"), py::arg("runs"),
        "|predicted - rate| <= agreement_tolerance(predicted, runs): the one rule for 'the prediction agrees "
        "with the simulation', two-sided on the prediction (docs/method.md s.15).");
  m.def(
      "simulate",
      [](const Model& model, py::object q_traj, py::object box, long runs, py::object seed, py::object alpha,
         py::object beta, py::object P0, int threads, py::object keep_traces, py::object max_joint_speed,
         py::object max_joint_accel, py::object check_limits, py::object keep_runs, py::object stop,
         py::object settings, py::object target_offset, py::kwargs kw) {
        const ToleranceBox b = to_box(box);
        std::optional<Mat4> offset;
        if (!target_offset.is_none()) offset = to_transform(target_offset, "target_offset");
        const std::uint64_t s = to_seed(seed);
        py::dict fields(kw);
        auto given = [&](const char* name, py::object v) {
          if (!v.is_none()) fields[name] = v;
        };
        given("alpha", alpha);
        given("beta", beta);
        given("P0", P0);
        given("max_joint_speed", max_joint_speed);
        given("max_joint_accel", max_joint_accel);
        given("check_limits", check_limits);
        const TrackerSettings o = settings_from_python(settings, fields);
        MonteCarloOptions out;
        out.traced_runs = to_run_count(keep_traces, "keep_traces");
        out.kept_runs = to_run_count(keep_runs, "keep_runs");
        const StopToken* outer = to_stop_token(stop);
        const bool from_belief = py::isinstance<Belief>(q_traj);
        if (from_belief && (fields.contains("alpha") || fields.contains("beta") || fields.contains("P0")))
          throw std::invalid_argument("alpha: with a Belief the gains are the belief's; give alpha, beta and P0 to "
                                      "vsplan.propagate instead");
        const Belief* belief = from_belief ? &q_traj.cast<const Belief&>() : nullptr;
        const RowMat q = from_belief ? RowMat() : RowMat(to_mat(q_traj, "q_traj", -1, -1));
        return call_stoppable(
            [&](const StopToken* token) {
              MonteCarloOptions oo = out;
              oo.stop = token;
              if (!offset)
                return belief ? simulate(model, *belief, b, runs, s, o, threads, oo)
                              : simulate(model, q, b, runs, s, o, threads, oo);
              // docs/method.md s.12: every run's true target is model.target @ target_offset.
              check_runs(runs);
              GaussianPlant world(model);
              world.set_target_offset(offset);
              const Tracker tracker = belief ? Tracker(model, *belief, o) : Tracker(model, q, o);
              return simulate(tracker, world, b, runs, s, threads, oo);
            },
            outer);
      },
      py::arg("model"), py::arg("q_traj"), py::arg("box"), py::arg("runs"), py::arg("seed") = 0,
      py::arg("alpha") = py::none(), py::arg("beta") = py::none(), py::arg("P0") = py::none(), py::arg("threads") = 0,
      py::arg("keep_traces") = false, py::arg("max_joint_speed") = py::none(), py::arg("max_joint_accel") = py::none(),
      py::arg("check_limits") = py::none(), py::arg("keep_runs") = true, py::arg("stop") = py::none(),
      py::arg("settings") = py::none(), py::arg("target_offset") = py::none(),
      R"doc(Monte Carlo of the tracker that ships (CaptureController's step) along q_traj on the model's world.

q_traj: (l+1, dof) nominal trajectory, rad; or a Belief from vsplan.propagate, whose gains are
reused (no second LQG pass). Each run r: the true start q_traj[0] + N(0, P0), then per period
the camera's measurement at the TRUE state (none where the target is not visible), the
tracker's step (Kalman estimate, LQR correction, the chi-square gate, the speed and
acceleration limits, the abort), and the command applied with motion noise M; exactly as
vsplan.execute(vsplan.arm.SimulatedArm(model, seed, run=r), controller) does it. A run is a
success when it ends inside `box` (a ToleranceBox, or a (2, 3) array [center; half_width], m)
without diverging or aborting.

An uncertain target (a model with target_prior_std, docs/method.md s.12): each run draws its
true target from the prior, target_offset (4, 4) fixes it instead (the true target =
model.target @ target_offset; also for a model without a prior: a target-blind tracker in a
world whose target is off). The tool is judged against the true target: the box moves with it,
and final_positions are the tool's position seen from the true target placed at model.target. threads: 0 = all cores; results do not depend on it.

The tracker: `settings` (a vsplan.TrackerSettings) with the keywords given here applied on
top (alpha, beta, P0, max_joint_speed, max_joint_accel, check_limits, and any other field:
gate_probability, gate_threshold, abort_deviation, initial_command). With check_limits (the
default) q_traj must stay within the joint limits and the speed and acceleration limits given,
or a ValueError names the row, the joint and the limit; the same limits clip the command online.

keep_traces, keep_runs: True = every run, False = none, n = the first n runs, as in
simulate_pbvs; the summary is over all runs. Ctrl-C (or stop.request() on a StopToken passed as
`stop`) stops it within about a second with KeyboardInterrupt.
)doc");
}

}  // namespace vsplan::py_bindings
