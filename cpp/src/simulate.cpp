#include "vsplan/simulate.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <exception>
#include <sstream>

#include "vsplan/lqg.hpp"
#include "vsplan/montecarlo.hpp"
#include "detail/threads.hpp"

namespace vsplan {

std::pair<double, double> wilson_interval(long successes, long runs, double z) {
  if (runs < 1) return {0.0, 1.0};
  const double n = static_cast<double>(runs);
  const double p = static_cast<double>(successes) / n;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / n;
  const double centre = (p + z2 / (2 * n)) / denom;
  const double half = z / denom * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

double agreement_tolerance(double predicted, long runs) {
  if (runs < 1) throw std::invalid_argument("runs: expected >= 1, got " + std::to_string(runs));
  if (!(predicted >= 0 && predicted <= 1))
    throw std::invalid_argument("predicted: expected a probability in [0, 1], got " + std::to_string(predicted));
  // docs/method.md s.15: the spread a rate over `runs` runs has when the prediction is right.
  return std::max(0.01, 3.0 * std::sqrt(predicted * (1 - predicted) / static_cast<double>(runs)));
}

bool prediction_agrees(double predicted, double rate, long runs) {
  if (!(rate >= 0 && rate <= 1)) throw std::invalid_argument("rate: expected a rate in [0, 1], got " + std::to_string(rate));
  return std::abs(predicted - rate) <= agreement_tolerance(predicted, runs);
}

void check_target_in_front(const Model& model, const Eigen::Ref<const Vec>& q, const std::string& name,
                           const std::string& what) {
  Mat4 T;
  model.robot().fk_unchecked(q, T);
  const Mat4 cTo = model.camera().camera_to_target(T, model.target());
  try {
    check_target_depth(cTo, "at " + what);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(name + ": " + e.what());
  }
}

namespace {

// The one run loop, on any plant type: on Plant (virtual calls) for run_capture and any plant,
// on the final GaussianPlant (its measure and apply inlined) for the Monte Carlo's fast path.
// Both instantiations run the same statements, so they give the same numbers.
template <class PlantT>
CaptureOutcome run_capture_on(const Tracker& tracker, TrackerState& state, PlantT& plant, double* trace) {
  const int l = tracker.steps();
  // An abort ramps the command down within the acceleration limit: a bounded number of
  // periods more than the trajectory, which this cap only guards.
  const int max_periods = 2 * l + 10000;
  CaptureOutcome o;
  Vec6 z;
  Vec3 last = plant.tool_pose().template topRightCorner<3, 1>();
  o.diverged = !plant.finite();
  if (trace)
    for (int k = 0; k < 3; ++k) trace[k] = last[k];
  int k = 0;
  while (!o.diverged && !tracker.finished(state) && k < max_periods) {
    const bool have = plant.measure(z);
    const Vec& u = tracker.step(state, have ? z.data() : nullptr);
    plant.apply(u);
    ++k;
    if (!plant.finite()) {
      o.diverged = true;
      break;
    }
    last = plant.tool_pose().template topRightCorner<3, 1>();
    if (trace && k <= l)
      for (int c = 0; c < 3; ++c) trace[3 * k + c] = last[c];
  }
  if (trace)
    for (int s = std::min(k, l) + 1; s <= l; ++s)
      for (int c = 0; c < 3; ++c) trace[3 * s + c] = last[c];
  o.periods = k;
  o.aborted = state.aborted;
  o.final_position = last;
  if (!o.diverged) o.final_pose = plant.tool_pose();
  return o;
}

}  // namespace

CaptureOutcome run_capture(const Tracker& tracker, TrackerState& state, Plant& plant, double* trace) {
  return run_capture_on<Plant>(tracker, state, plant, trace);
}

Simulation simulate(const Tracker& tracker, const Plant& plant, const ToleranceBox& box, long runs, std::uint64_t seed,
                    int threads, const MonteCarloOptions& outputs) {
  check_runs(runs);
  outputs.validate();
  if (plant.dof() != tracker.dof())
    throw std::invalid_argument("plant: expected a plant of " + std::to_string(tracker.dof()) + " joints, got " +
                                std::to_string(plant.dof()));
  if (std::abs(plant.tau() - tracker.tau()) > 1e-12 * std::max(1.0, tracker.tau()))
    throw std::invalid_argument("plant: expected the tracker's control period " + std::to_string(tracker.tau()) +
                                " s, got " + std::to_string(plant.tau()) + " s");
  const int nthreads = detail::resolve_threads(threads, runs);
  const Mat P0_sqrt = symmetric_sqrt(*tracker.settings().P0);
  const Vec q0 = tracker.nominal().row(0).transpose();

  Simulation out;
  out.seed = seed;
  out.threads = nthreads;
  allocate_outputs(out, runs, tracker.steps(), outputs);
  // One plant and one tracker state per block, reused run after run: a period allocates nothing.
  auto block = [&](auto& world, long begin, long end, RunTally& t) {
    TrackerState state = tracker.make_state();
    for (long r = begin; r < end; ++r) {
      check_stop(outputs.stop);
      tracker.reset(state);
      world.start(q0, P0_sqrt, seed, static_cast<std::uint64_t>(r));
      double* tr = r < out.traced_runs ? out.trace(r) : nullptr;
      // The pose test (docs/method.md s.11) against the run's true target (s.12).
      const CaptureOutcome o =
          relative_to_true_target(run_capture_on(tracker, state, world, tr), world.target(), tracker.target());
      record_run(out, r, o, !o.diverged && !o.aborted && box.contains(o.final_pose), t);
    }
  };
  const auto* gaussian = dynamic_cast<const GaussianPlant*>(&plant);
  const RunTally tally = run_in_blocks(runs, nthreads, outputs.stop, [&](long begin, long end, RunTally& t) {
    if (gaussian) {
      GaussianPlant world(*gaussian);   // the fast path: the same loop without virtual calls
      block(world, begin, end, t);
    } else {
      std::unique_ptr<Plant> world = plant.clone();
      block(*world, begin, end, t);
    }
  });
  set_summary(out, tally);
  return out;
}

Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box, long runs,
                    std::uint64_t seed, const TrackerSettings& settings, int threads, const MonteCarloOptions& outputs) {
  check_runs(runs);
  outputs.validate();
  const Tracker tracker(model, q_traj, settings);
  return simulate(tracker, GaussianPlant(model), box, runs, seed, threads, outputs);
}

Simulation simulate(const Model& model, const Belief& belief, const ToleranceBox& box, long runs, std::uint64_t seed,
                    const TrackerSettings& settings, int threads, const MonteCarloOptions& outputs) {
  check_runs(runs);
  outputs.validate();
  const Tracker tracker(model, belief, settings);
  return simulate(tracker, GaussianPlant(model), box, runs, seed, threads, outputs);
}

Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box, long runs,
                    std::uint64_t seed, double alpha, double beta, const std::optional<Mat>& P0, int threads,
                    bool keep_traces) {
  TrackerSettings settings;
  settings.alpha = alpha;
  settings.beta = beta;
  settings.P0 = P0;
  MonteCarloOptions outputs;
  outputs.traced_runs = keep_traces ? -1 : 0;
  return simulate(model, q_traj, box, runs, seed, settings, threads, outputs);
}

}  // namespace vsplan
