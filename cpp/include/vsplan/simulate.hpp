// Closed-loop Monte Carlo of the full nonlinear system (docs/method.md s.14): the tracker that
// ships (tracker.hpp) run against a plant (plant.hpp), by default the model's own world with
// motion noise M and measurement noise drawn at the TRUE state. Runs are spread over threads; each run has
// its own generator keyed by (seed, run index), so results do not depend on the thread count.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <utility>
#include <vector>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"
#include "vsplan/montecarlo.hpp"
#include "vsplan/plant.hpp"
#include "vsplan/tracker.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/rng.hpp"

namespace vsplan {

/// Wilson score interval of a binomial proportion (successes of runs) at confidence z
/// (1.959964 = 95 %). Returns (lo, hi) within [0, 1].
VSPLAN_EXPORT std::pair<double, double> wilson_interval(long successes, long runs, double z = 1.959963984540054);

/// The agreement rule of docs/method.md s.15, two-sided on the prediction: a predicted
/// probability p agrees with a simulated rate over `runs` runs when |p - rate| <=
/// agreement_tolerance(p, runs) = max(0.01, 3 sqrt(p (1 - p) / runs)), the rate's spread if p is right.
VSPLAN_EXPORT double agreement_tolerance(double predicted, long runs);
VSPLAN_EXPORT bool prediction_agrees(double predicted, double rate, long runs);

/// The result of a closed-loop Monte Carlo (LQG tracking or PBVS).
struct VSPLAN_EXPORT Simulation {
  long runs = 0;
  int steps = 0;                 ///< control periods per run (the trajectory's l)
  std::uint64_t seed = 0;
  int threads = 0;               ///< threads actually used
  /// Final true tool position of each kept run, kept_runs x 3, m. A diverged run keeps the
  /// last position it reached.
  RowMat final_positions;
  /// Tool position per run and step, traced_runs * (steps+1) * 3, row-major (run, step, xyz),
  /// m; empty unless traces were kept. Steps after a run ended early (divergence, abort, a
  /// PBVS stop at convergence) repeat the last position reached.
  std::vector<double> traces;
  std::vector<std::uint8_t> success;         ///< per kept run: ended inside the box, not diverged or aborted
  std::vector<std::uint8_t> diverged_runs;   ///< per kept run: the state became non-finite (PBVS: or it lost the target)
  std::vector<std::uint8_t> aborted_runs;    ///< per kept run: the tracker aborted (brought the arm to rest)
  std::vector<int> steps_run;                ///< per kept run: control periods actually run
  /// Runs whose per-run outputs above are kept (the first ones) and runs with a trace;
  /// the summary below is over all `runs` (montecarlo.hpp).
  long kept_runs = 0, traced_runs = 0;
  long successes = 0;
  long diverged = 0;             ///< runs that diverged (failures)
  long aborted = 0;              ///< runs the tracker aborted (failures)
  double success_rate = 0;
  std::pair<double, double> confidence_interval{0.0, 1.0};   ///< Wilson 95 %
  Vec3 final_mean = Vec3::Zero();        ///< mean of final_positions over the runs that did not diverge, m
  Mat3 final_cov = Mat3::Zero();         ///< their sample covariance (n - 1), m^2

  double* trace(long run) { return traces.data() + static_cast<size_t>(run) * (steps + 1) * 3; }
};

/// The one run loop of a capture, as vsplan.execute runs it on an arm: each period the plant's
/// measurement (or none), the tracker's step, the command applied to the plant; until the
/// tracker is finished (done, or aborted and at rest) or the state diverges. `state` is reset
/// by the caller (Tracker::reset) and the plant started (Plant::start). trace: null or
/// (steps+1) x 3 doubles, the tool position after each period (later rows repeat the last).
VSPLAN_EXPORT CaptureOutcome run_capture(const Tracker& tracker, TrackerState& state, Plant& plant, double* trace);

/// Monte Carlo of `tracker` on copies of `plant` (Plant::clone, one per thread): run r starts
/// at the nominal start plus a draw from N(0, P0) (the tracker's P0) in the stream (seed, r),
/// runs run_capture and is a success when it ends inside `box` without diverging or aborting.
/// Memory O(kept_runs + traced_runs x steps) whatever `runs` (up to kMaxMonteCarloRuns); stops
/// with Stopped when outputs.stop is requested (montecarlo.hpp). threads: 0 = every core.
VSPLAN_EXPORT Simulation simulate(const Tracker& tracker, const Plant& plant, const ToleranceBox& box, long runs,
                                  std::uint64_t seed = 0, int threads = 0,
                                  const MonteCarloOptions& outputs = MonteCarloOptions());

/// The same on the model's own world (GaussianPlant, docs/method.md s.1), with a tracker built
/// from `settings` along q_traj ((l+1) x dof).
VSPLAN_EXPORT Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box,
                                  long runs, std::uint64_t seed, const TrackerSettings& settings, int threads = 0,
                                  const MonteCarloOptions& outputs = MonteCarloOptions());

/// The same with the gains of a Belief (propagate): no second LQG pass.
VSPLAN_EXPORT Simulation simulate(const Model& model, const Belief& belief, const ToleranceBox& box, long runs,
                                  std::uint64_t seed, const TrackerSettings& settings, int threads = 0,
                                  const MonteCarloOptions& outputs = MonteCarloOptions());

/// Shorthand: TrackerSettings with alpha, beta and P0, the rest default (gate, abort, no
/// speed or acceleration limit).
VSPLAN_EXPORT Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box,
                                  long runs, std::uint64_t seed = 0, double alpha = 1.0, double beta = 1.0,
                                  const std::optional<Mat>& P0 = std::nullopt, int threads = 0,
                                  bool keep_traces = false);

/// Throws std::invalid_argument naming `name` unless the camera sees the target in front of
/// it at q (c_t_o z > 0); `what` describes q in the message ("row 3", "the start").
VSPLAN_EXPORT void check_target_in_front(const Model& model, const Eigen::Ref<const Vec>& q, const std::string& name,
                                         const std::string& what);

}  // namespace vsplan
