#include "vsplan/pbvs.hpp"

#include "vsplan/lqg.hpp"

#include "bindings.hpp"
#include "simulate_common.hpp"
#include "stoppable.hpp"

namespace vsplan::py_bindings {

namespace {

PbvsOptions make_options(const Model& model, double gain, int steps, double adaptive_ratio, py::object max_joint_speed,
                         bool noise) {
  PbvsOptions o;
  o.gain = gain;
  o.steps = steps;
  o.adaptive_ratio = adaptive_ratio;
  o.noise = noise;
  if (!max_joint_speed.is_none()) o.max_joint_speed = to_vec(max_joint_speed, "max_joint_speed", model.dof());
  o.validate(model.dof());
  return o;
}

// vpServo inside PbvsLaw is not copyable; Python holds it by pointer with its dof.
struct PbvsLawHandle {
  std::unique_ptr<PbvsLaw> law;
  int dof = 0;
};

std::optional<Mat> optional_p0(const Model& model, py::object P0) {
  if (P0.is_none()) return std::nullopt;
  return to_mat(P0, "P0", model.dof(), model.dof());
}

}  // namespace

void bind_pbvs(py::module_& m) {
  py::class_<PbvsPrediction>(m, "PbvsPrediction",
                             "The noise-free PBVS run and its linearised spread (vsplan.predict_pbvs).")
      .def_readonly("dof", &PbvsPrediction::dof)
      .def_readonly("steps", &PbvsPrediction::steps)
      .def_readonly("tau", &PbvsPrediction::tau, "Control period, s.")
      .def_readonly("converged_step", &PbvsPrediction::converged_step,
                    "First step where the nominal run met the convergence tolerances, -1 if never.")
      .def_readonly("q", &PbvsPrediction::q, "(steps+1, dof) nominal joint states, rad.")
      .def_readonly("qd", &PbvsPrediction::qd, "(steps+1, dof) nominal joint velocity commands, rad/s.")
      .def_readonly("ee_mean", &PbvsPrediction::ee_mean, "(steps+1, 3) nominal tool position, m.")
      .def_property_readonly(
          "ee_cov",
          [](py::object self) {
            const PbvsPrediction& p = self.cast<const PbvsPrediction&>();
            return stacked_view(p.ee_cov.data(), p.steps + 1, 3, 3, self);
          },
          "(steps+1, 3, 3) predicted covariance of the tool position, m^2.")
      .def_property_readonly(
          "state_cov",
          [](py::object self) {
            const PbvsPrediction& p = self.cast<const PbvsPrediction&>();
            return stacked_view(p.state_cov.data(), p.steps + 1, p.dof, p.dof, self);
          },
          "(steps+1, dof, dof) predicted joint-space covariance, rad^2.")
      .def(
          "probability",
          [](const PbvsPrediction& p, py::object box, const std::string& method, py::object seed, int step,
             const Model* model) {
            const ToleranceBox b = to_box(box);
            const ProbabilityMethod mt = parse_probability_method(method);
            const std::uint64_t s = to_seed(seed);
            if (step < -(p.steps + 1) || step > p.steps)
              throw std::invalid_argument("step: expected an index in [-" + std::to_string(p.steps + 1) + ", " +
                                          std::to_string(p.steps) + "], got " + std::to_string(step));
            const int t = step < 0 ? p.steps + 1 + step : step;
            const Vec3 mean = p.ee_mean.row(t).transpose();
            const Mat3 cov = p.ee_cov_at(t);
            if (b.has_angles()) {
              // The pose (docs/method.md s.11) needs the arm's Jacobian and rotation at the nominal.
              if (!model || model->dof() != p.dof)
                throw std::invalid_argument("model: expected the prediction's Model (" + std::to_string(p.dof) +
                                            " joints) for a box with half_angle (the rotation error needs the arm)");
              const Vec q = p.q.row(t).transpose();
              Mat4 T;
              Mat J(6, p.dof);
              model->robot().fk_jacobian(q, T, J);
              const Mat X = p.state_cov_at(t);
              const Mat6 S = J * X * J.transpose();
              const auto [m6, c6] = pose_moments(T.topLeftCorner<3, 3>(), mean, Vec6::Zero(), S, b.orientation);
              py::gil_scoped_release release;
              return pose_success_probability(m6, c6, b, mt, s);
            }
            py::gil_scoped_release release;
            return success_probability(mean, cov, b, mt, s);
          },
          py::arg("box"), py::arg("method") = "exact", py::arg("seed") = 0, py::arg("step") = -1,
          py::arg("model") = nullptr,
          "Predicted probability that the tool is inside box at `step` (default: the end), by method "
          "'truncation', 'exact' or 'montecarlo'. For a box with half_angle, pass the prediction's model: the\n"
          "pose [position; rotation error] is scored in 6-D (docs/method.md s.11).");

  m.def(
      "predict_pbvs",
      [](const Model& model, py::object q_start, double gain, int steps, py::object P0, double adaptive_ratio,
         py::object max_joint_speed) {
        const Vec q = to_vec(q_start, "q_start", model.dof());
        const PbvsOptions o = make_options(model, gain, steps, adaptive_ratio, max_joint_speed, true);
        const std::optional<Mat> p0 = optional_p0(model, P0);
        py::gil_scoped_release release;
        return predict_pbvs(model, q, o, p0);
      },
      py::arg("model"), py::arg("q_start"), py::arg("gain") = 0.5, py::arg("steps") = 200, py::arg("P0") = py::none(),
      py::arg("adaptive_ratio") = 4.0, py::arg("max_joint_speed") = py::none(),
      R"doc(The plain PBVS loop's noise-free run from q_start and its predicted spread.

ViSP vpServo (eye-in-hand, cd_t_c and theta-u features, CURRENT interaction matrix), gain by
vpAdaptiveGain: lambda(inf) = gain (1/s), lambda(0) = adaptive_ratio * gain (adaptive_ratio=1:
constant gain); joint velocities by a damped pseudo-inverse of the camera Jacobian under max_joint_speed (rad/s, default pi/2). The covariance is propagated through
the loop linearised about the nominal run. Returns a PbvsPrediction.)doc");

  m.def(
      "simulate_pbvs",
      [](const Model& model, py::object q_start, py::object box, long runs, py::object seed, double gain, int steps,
         int threads, py::object keep_traces, py::object P0, double adaptive_ratio, py::object max_joint_speed, bool noise,
         py::object keep_runs, py::object stop) {
        const Vec q = to_vec(q_start, "q_start", model.dof());
        const ToleranceBox b = to_box(box);
        const std::uint64_t s = to_seed(seed);
        const PbvsOptions o = make_options(model, gain, steps, adaptive_ratio, max_joint_speed, noise);
        const std::optional<Mat> p0 = optional_p0(model, P0);
        MonteCarloOptions out;
        out.traced_runs = to_run_count(keep_traces, "keep_traces");
        out.kept_runs = to_run_count(keep_runs, "keep_runs");
        const StopToken* outer = to_stop_token(stop);
        return call_stoppable(
            [&](const StopToken* token) {
              MonteCarloOptions oo = out;
              oo.stop = token;
              return simulate_pbvs(model, q, b, runs, s, o, p0, threads, oo);
            },
            outer);
      },
      py::arg("model"), py::arg("q_start"), py::arg("box"), py::arg("runs"), py::arg("seed") = 0, py::arg("gain") = 0.5,
      py::arg("steps") = 200, py::arg("threads") = 0, py::arg("keep_traces") = false, py::arg("P0") = py::none(),
      py::arg("adaptive_ratio") = 4.0, py::arg("max_joint_speed") = py::none(), py::arg("noise") = true,
      py::arg("keep_runs") = true, py::arg("stop") = py::none(),
      R"doc(Monte Carlo of the plain PBVS loop from q_start (the law of predict_pbvs).

Each run: x_0 = q_start + N(0, P0), camera noise N(x) at the true state and motion noise M, stop at
convergence or after `steps`; a run that loses the target counts as diverged (a failure).
noise=False gives the nominal run. Returns a Simulation; same seed, same numbers for any threads.

keep_traces, keep_runs: True = every run, False = none, n = the first n runs: the runs whose
trace ((steps+1, 3) each) and whose final position, success, divergence and length are kept.
The summary (success rate, interval, final mean and covariance) is over all runs in any case,
so memory stays bounded by what is kept, whatever `runs` (at most MAX_MONTE_CARLO_RUNS).
Ctrl-C (or stop.request() on a StopToken passed as `stop`) stops it within about a second
with KeyboardInterrupt.)doc");

  py::class_<PbvsLawHandle>(m, "PbvsLaw",
                            "The plain PBVS law of predict_pbvs / simulate_pbvs, one command at a time (for an arm).")
      .def(py::init([](const Model& model, double gain, int steps, double adaptive_ratio, py::object max_joint_speed) {
             PbvsLawHandle h;
             h.law = std::make_unique<PbvsLaw>(model, make_options(model, gain, steps, adaptive_ratio, max_joint_speed, true));
             h.dof = model.dof();
             return h;
           }),
           py::arg("model"), py::arg("gain") = 0.5, py::arg("steps") = 200, py::arg("adaptive_ratio") = 4.0,
           py::arg("max_joint_speed") = py::none(), "The law's settings as in predict_pbvs.")
      .def(
          "command",
          [](PbvsLawHandle& h, py::object q, py::object z) {
            const Vec qv = to_vec(q, "q", h.dof);
            const Vec zv = to_vec(z, "z", 6);
            Vec qd(h.dof);
            bool converged = false;
            h.law->command(qv, Vec6(zv), qd, &converged);
            return py::make_tuple(qd, converged);
          },
          py::arg("q"), py::arg("z"),
          "(qd (dof,) rad/s, converged bool): the command at encoder joints q (dof,) for the measured pose6 z (6,).")
      .def_property_readonly("dof", [](const PbvsLawHandle& h) { return h.dof; })
      .def_property_readonly("z_desired", [](const PbvsLawHandle& h) { return Vec6(h.law->z_desired()); },
                             "(6,) the pose6 the camera measures at the capture pose.");
}

}  // namespace vsplan::py_bindings
