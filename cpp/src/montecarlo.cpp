#include "vsplan/montecarlo.hpp"

#include "vsplan/simulate.hpp"
#include "detail/threads.hpp"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <string>
#include <vector>

namespace vsplan {

void MonteCarloOptions::validate() const {
  if (kept_runs < -1)
    throw std::invalid_argument("kept_runs: expected a count >= 0 (or -1 = every run), got " + std::to_string(kept_runs));
  if (traced_runs < -1)
    throw std::invalid_argument("traced_runs: expected a count >= 0 (or -1 = every run), got " +
                                std::to_string(traced_runs));
}

void RunTally::add(const Vec3& p, bool div, bool abort, bool success) {
  ++runs;
  if (abort) ++aborted;
  if (div) {
    ++diverged;
    return;
  }
  if (success) ++successes;
  ++n;
  const Vec3 d = p - mean;
  mean += d / static_cast<double>(n);
  m2.noalias() += d * (p - mean).transpose();
}

void RunTally::merge(const RunTally& o) {
  runs += o.runs;
  successes += o.successes;
  diverged += o.diverged;
  aborted += o.aborted;
  if (o.n == 0) return;
  if (n == 0) {
    n = o.n;
    mean = o.mean;
    m2 = o.m2;
    return;
  }
  const double na = static_cast<double>(n), nb = static_cast<double>(o.n), nt = na + nb;
  const Vec3 d = o.mean - mean;
  mean += d * (nb / nt);
  m2 += o.m2 + (na * nb / nt) * d * d.transpose();
  n += o.n;
}

Mat3 RunTally::covariance() const {
  if (n < 2) return Mat3::Constant(std::numeric_limits<double>::quiet_NaN());
  Mat3 c = m2 / static_cast<double>(n - 1);
  return 0.5 * (c + c.transpose());
}

RunTally run_in_blocks(long runs, int threads, const StopToken* stop,
                       const std::function<void(long, long, RunTally&)>& body) {
  if (runs <= 0) return RunTally();
  // The block size depends on `runs` only: the merge order, hence every bit of the
  // result, is the same for any thread count.
  const long block = std::max(256L, (runs + 4095) / 4096);
  const long blocks = (runs + block - 1) / block;
  std::vector<RunTally> tallies(static_cast<size_t>(blocks));
  std::atomic<bool> failed{false};
  if (stop) stop->start(runs);
  // Once a block has thrown or a stop is requested, the blocks not yet started are skipped.
  detail::parallel_for(blocks, threads, [&](long b) {
    if (failed.load(std::memory_order_relaxed) || (stop && stop->requested())) return;
    try {
      body(b * block, std::min(runs, (b + 1) * block), tallies[static_cast<size_t>(b)]);
    } catch (...) {
      failed = true;
      throw;
    }
    if (stop) stop->advance(std::min(runs, (b + 1) * block) - b * block);
  });
  check_stop(stop);
  RunTally total;
  for (const RunTally& t : tallies) total.merge(t);
  return total;
}

void check_runs(long runs) {
  if (runs < 1 || runs > kMaxMonteCarloRuns)
    throw std::invalid_argument("runs: expected 1 to " + std::to_string(kMaxMonteCarloRuns) + ", got " +
                                std::to_string(runs));
}

void record_run(Simulation& sim, long r, const CaptureOutcome& o, bool success, RunTally& tally) {
  tally.add(o.final_position, o.diverged, o.aborted, success);
  if (r >= sim.kept_runs) return;
  for (int k = 0; k < 3; ++k) sim.final_positions(r, k) = o.final_position[k];
  sim.steps_run[static_cast<size_t>(r)] = o.periods;
  sim.diverged_runs[static_cast<size_t>(r)] = o.diverged ? 1 : 0;
  sim.aborted_runs[static_cast<size_t>(r)] = o.aborted ? 1 : 0;
  sim.success[static_cast<size_t>(r)] = success ? 1 : 0;
}

Mat symmetric_sqrt(const Mat& P) {
  Eigen::SelfAdjointEigenSolver<Mat> es(P);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
}

void allocate_outputs(Simulation& sim, long runs, int steps, const MonteCarloOptions& options) {
  options.validate();
  sim.runs = runs;
  sim.steps = steps;
  sim.kept_runs = options.kept(runs);
  sim.traced_runs = options.traced(runs);
  sim.final_positions = RowMat::Zero(sim.kept_runs, 3);
  sim.traces.assign(static_cast<size_t>(sim.traced_runs) * (steps + 1) * 3, 0.0);
  sim.success.assign(static_cast<size_t>(sim.kept_runs), 0);
  sim.diverged_runs.assign(static_cast<size_t>(sim.kept_runs), 0);
  sim.aborted_runs.assign(static_cast<size_t>(sim.kept_runs), 0);
  sim.steps_run.assign(static_cast<size_t>(sim.kept_runs), 0);
}

void set_summary(Simulation& sim, const RunTally& tally) {
  sim.successes = tally.successes;
  sim.diverged = tally.diverged;
  sim.aborted = tally.aborted;
  sim.success_rate = tally.runs > 0 ? static_cast<double>(tally.successes) / static_cast<double>(tally.runs) : 0.0;
  sim.confidence_interval = wilson_interval(tally.successes, tally.runs);
  sim.final_mean = tally.n > 0 ? tally.mean : Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  sim.final_cov = tally.covariance();
}

}  // namespace vsplan
