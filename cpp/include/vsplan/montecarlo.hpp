// Long Monte Carlos in bounded memory, and stopping them: runs are tallied block by block
// (counts and the moments of the final position, merged in block order so that the numbers
// do not depend on the thread count), only the per-run outputs asked for are kept, and a
// stop request set from another thread is honoured between runs.
#pragma once

#include <algorithm>
#include <atomic>
#include <functional>
#include <stdexcept>

#include "vsplan/common.hpp"

namespace vsplan {

struct Simulation;
struct CaptureOutcome;

/// A request to stop a long computation early. Set it from any thread (a signal handler's,
/// a GUI's); the computation checks it between runs and throws Stopped.
/// It also carries how far the computation is (runs done of total), for a progress bar in
/// another thread: the computation reports through a const token, as it only observes it.
class VSPLAN_EXPORT StopToken {
 public:
  void request() noexcept { flag_.store(true, std::memory_order_relaxed); }
  bool requested() const noexcept { return flag_.load(std::memory_order_relaxed); }
  void clear() noexcept { flag_.store(false, std::memory_order_relaxed); }

  /// Progress: `done` of `total` runs (0 of 0 until a computation starts).
  long done() const noexcept { return done_.load(std::memory_order_relaxed); }
  long total() const noexcept { return total_.load(std::memory_order_relaxed); }
  /// Called by the computation: it starts `total` runs / finished `n` more / is at done of total.
  void start(long total) const noexcept { done_.store(0, std::memory_order_relaxed), total_.store(total, std::memory_order_relaxed); }
  void advance(long n) const noexcept { done_.fetch_add(n, std::memory_order_relaxed); }
  void report(long done, long total) const noexcept {
    done_.store(done, std::memory_order_relaxed), total_.store(total, std::memory_order_relaxed);
  }

 private:
  std::atomic<bool> flag_{false};
  mutable std::atomic<long> done_{0}, total_{0};
};

/// Thrown by a computation whose StopToken was requested; none of its results are kept.
class VSPLAN_EXPORT Stopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The most runs one Monte Carlo accepts. Memory does not grow with the runs beyond the
/// per-run outputs asked for (MonteCarloOptions), so the bound is one of time, not memory.
inline constexpr long kMaxMonteCarloRuns = 1000000000L;

/// What a Monte Carlo keeps besides its summary (counts, rate, interval, moments).
struct VSPLAN_EXPORT MonteCarloOptions {
  /// Runs whose final position, success, divergence and length are kept: the first ones;
  /// -1 = every run (runs x 30 bytes).
  long kept_runs = -1;
  /// Runs whose tool trace is kept: the first ones; -1 = every run ((steps+1) x 24 bytes each).
  long traced_runs = 0;
  /// Checked between runs; nullptr = never stopped.
  const StopToken* stop = nullptr;

  /// Throws std::invalid_argument naming the field unless each count is >= -1.
  void validate() const;
  /// The counts for `runs` runs (-1 resolved, at most runs).
  long kept(long runs) const { return kept_runs < 0 ? runs : std::min(kept_runs, runs); }
  long traced(long runs) const { return traced_runs < 0 ? runs : std::min(traced_runs, runs); }
};

/// Counts and running moments (Welford) of the final positions of a set of runs; two
/// tallies merge exactly as if their runs had been added in order (Chan, Golub, LeVeque).
struct VSPLAN_EXPORT RunTally {
  long runs = 0, successes = 0, diverged = 0, aborted = 0;
  long n = 0;                    ///< runs that did not diverge: the moments are over these
  Vec3 mean = Vec3::Zero();      ///< m
  Mat3 m2 = Mat3::Zero();        ///< sum of outer products of deviations from the mean, m^2

  void add(const Vec3& final_position, bool diverged, bool aborted, bool success);
  void merge(const RunTally& other);
  /// The sample covariance m2 / (n - 1) (NaN for n < 2), m^2.
  Mat3 covariance() const;
};

/// Runs body(begin, end, tally) over [0, runs) in blocks of a size that depends on `runs`
/// only (at most ~4096 blocks), spread over `threads` std::threads that take the next free
/// block; the block tallies are merged in block order, so the result is the same for any
/// thread count. `stop` is checked before each block and handed to the body to check
/// between runs; once requested, Stopped is thrown after every thread has finished. After a
/// block throws, no further block starts, and the exception of the lowest block that threw is
/// rethrown after all threads have joined.
VSPLAN_EXPORT RunTally run_in_blocks(long runs, int threads, const StopToken* stop,
                                     const std::function<void(long, long, RunTally&)>& body);

/// Throws Stopped if `stop` is set (for bodies to call between runs).
inline void check_stop(const StopToken* stop) {
  if (stop && stop->requested()) throw Stopped("stopped on request");
}

/// Sizes the per-run outputs of `sim` for `runs` runs of `steps` periods as `options` asks
/// (final_positions kept_runs x 3, traces traced_runs x (steps+1) x 3, ...).
VSPLAN_EXPORT void allocate_outputs(Simulation& sim, long runs, int steps, const MonteCarloOptions& options);

/// Throws std::invalid_argument naming `runs` unless 1 <= runs <= kMaxMonteCarloRuns.
VSPLAN_EXPORT void check_runs(long runs);

/// Adds run r's outcome to `tally`, and to the per-run outputs of `sim` when r is a kept run.
VSPLAN_EXPORT void record_run(Simulation& sim, long r, const CaptureOutcome& outcome, bool success, RunTally& tally);

/// The symmetric square root of a symmetric positive semi-definite matrix (for drawing
/// N(0, P) offsets: x = sqrt(P) w); negative rounding-error eigenvalues count as 0.
VSPLAN_EXPORT Mat symmetric_sqrt(const Mat& P);

/// Sets the summary of `sim` (successes, rate, Wilson interval, final mean and covariance)
/// from the tally of all its runs.
VSPLAN_EXPORT void set_summary(Simulation& sim, const RunTally& tally);

}  // namespace vsplan
