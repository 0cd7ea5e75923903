// Closed-loop Monte Carlo of the full nonlinear system (issue 4): the LQG tracker of
// METHOD.md s.3 run against the true kinematics and camera, with motion noise M and
// measurement noise N(x) drawn at the TRUE state. Runs are spread over threads; each run has
// its own generator keyed by (seed, run index), so results do not depend on the thread count.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <utility>
#include <vector>

#include "vsplan/camera.hpp"
#include "vsplan/common.hpp"
#include "vsplan/montecarlo.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/rng.hpp"

namespace vsplan {

/// Wilson score interval of a binomial proportion (successes of runs) at confidence z
/// (1.959964 = 95 %). Returns (lo, hi) within [0, 1].
VSPLAN_EXPORT std::pair<double, double> wilson_interval(long successes, long runs, double z = 1.959963984540054);

/// Threads for `runs` runs: `threads` (0 = std::thread::hardware_concurrency()), at most runs.
/// Throws std::invalid_argument naming `threads` when negative.
VSPLAN_EXPORT int resolve_threads(int threads, long runs);

/// Calls body(begin, end) on contiguous chunks of [0, runs) over `threads` std::threads
/// (the calling thread takes the first chunk). The first exception thrown by any chunk is
/// rethrown after all threads have joined.
VSPLAN_EXPORT void parallel_chunks(long runs, int threads, const std::function<void(long, long)>& body);

/// The result of a closed-loop Monte Carlo (LQG tracking or PBVS).
struct VSPLAN_EXPORT Simulation {
  long runs = 0;
  int steps = 0;                 ///< control periods per run (the trajectory's l)
  std::uint64_t seed = 0;
  int threads = 0;               ///< threads actually used
  /// Final true tool position of each run, runs x 3, m. A diverged run keeps the last
  /// position it reached.
  RowMat final_positions;
  /// Tool position per run and step, runs * (steps+1) * 3, row-major (run, step, xyz), m;
  /// empty unless traces were kept. Steps after a divergence (or after a PBVS run stopped
  /// at convergence) repeat the last position reached.
  std::vector<double> traces;
  std::vector<std::uint8_t> success;    ///< per run: ended inside the box and did not diverge
  std::vector<std::uint8_t> diverged;   ///< per run: target left the view or the state became non-finite
  std::vector<int> steps_run;           ///< per run: control periods actually run
  /// Runs whose per-run outputs above are kept (the first ones) and runs with a trace;
  /// the summary below is over all `runs` (montecarlo.hpp).
  long kept_runs = 0, traced_runs = 0;
  long successes = 0;
  long diverged_count = 0;
  double success_rate = 0;
  std::pair<double, double> confidence_interval{0.0, 1.0};   ///< Wilson 95 %
  Vec3 final_mean = Vec3::Zero();        ///< mean of final_positions over the runs that did not diverge, m
  Mat3 final_cov = Mat3::Zero();         ///< their sample covariance (n - 1), m^2

  /// Allocates the per-run outputs.
  void allocate(long runs, int steps, bool keep_traces);
  /// Fills successes, the rate, the interval and the final moments from the per-run outputs.
  void summarise(const ToleranceBox& box);
  double* trace(long run) { return traces.data() + static_cast<size_t>(run) * (steps + 1) * 3; }
};

/// Monte Carlo of LQG tracking along q_traj ((l+1) x dof), issue 4 item 1: per run
/// x_0 = x*_0 + N(0, P0) and estimate deviation 0; each period
///   u = u*_{t-1} + L_{t-1} xt,  x_t = x_{t-1} + tau u + m_t,  z_t = h(x_t) + n_t, n_t ~ N(0, N(x_t)),
///   xt <- (A + B L_{t-1}) xt + K_t (zb_t - H_t (A + B L_{t-1}) xt),  zb_t = z_t - h(x*_t)
/// with the gains of compute_gains. `runs` >= 1; threads as in resolve_threads.
/// Throws std::invalid_argument naming the argument on bad input, in particular `q_traj`
/// when the target is not in front of the camera at one of its rows.
VSPLAN_EXPORT Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box,
                                  long runs, std::uint64_t seed = 0, double alpha = 1.0, double beta = 1.0,
                                  const std::optional<Mat>& P0 = std::nullopt, int threads = 0,
                                  bool keep_traces = false);

/// The same Monte Carlo keeping only the per-run outputs `outputs` asks for (memory
/// O(kept_runs + traced_runs x steps) whatever `runs`, up to kMaxMonteCarloRuns); stops with
/// Stopped when outputs.stop is requested (montecarlo.hpp).
VSPLAN_EXPORT Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box,
                                  long runs, std::uint64_t seed, double alpha, double beta,
                                  const std::optional<Mat>& P0, int threads, const MonteCarloOptions& outputs);

/// Throws std::invalid_argument naming `name` unless the camera sees the target in front of
/// it at q (c_t_o z > 0); `what` describes q in the message ("row 3", "the start").
VSPLAN_EXPORT void check_target_in_front(const Model& model, const Eigen::Ref<const Vec>& q, const std::string& name,
                                         const std::string& what);

}  // namespace vsplan
