// Rollout-steps per second of vsplan::simulate (LQG tracking) and vsplan::simulate_pbvs on the
// PUMA 560 paper-like scenario, for scripts/bench_simulate.py.
// Usage: bench_simulate [runs] [steps] [threads] [lqg|pbvs]; prints one JSON line.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "vsplan/pbvs.hpp"
#include "vsplan/simulate.hpp"
#include "paper_scene.hpp"

using namespace vsplan;

int main(int argc, char** argv) {
  const long runs = argc > 1 ? std::atol(argv[1]) : 10000;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 100;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 0;
  const bool pbvs = argc > 4 && std::strcmp(argv[4], "pbvs") == 0;
  const vsplan::test_support::PaperScene scene;
  const Model& model = *scene.model;
  const ToleranceBox& box = scene.box;
  const Vec& start = scene.start;
  const RowMat traj = scene.straight(steps);

  const auto t0 = std::chrono::steady_clock::now();
  Simulation sim;
  if (pbvs) {
    PbvsOptions o;
    o.steps = steps;
    sim = simulate_pbvs(model, start, box, runs, 1, o, std::nullopt, threads);
  } else {
    sim = simulate(model, traj, box, runs, 1, 1.0, 1.0, std::nullopt, threads);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  long total = 0;
  for (long r = 0; r < runs; ++r) total += sim.steps_run[r];
  std::printf("{\"kind\": \"%s\", \"runs\": %ld, \"steps\": %d, \"threads\": %d, \"seconds\": %.6f, "
              "\"rollout_steps\": %ld, \"steps_per_second\": %.1f, \"success_rate\": %.6f}\n",
              pbvs ? "pbvs" : "lqg", runs, steps, sim.threads, s, total, total / s, sim.success_rate);
  return 0;
}
