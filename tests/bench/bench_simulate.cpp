// Rollout-steps per second of vsplan::simulate (LQG tracking) and vsplan::simulate_pbvs on the
// PUMA 560 paper-like scenario, for scripts/bench_simulate.py.
// Usage: bench_simulate [runs] [steps] [threads] [lqg|limits|pbvs]; prints one JSON line.
// lqg: the tracker with its gate and abort (the defaults); limits: and speed and acceleration
// limits on the command (the tracker as it runs on an arm).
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
  const char* kind = argc > 4 ? argv[4] : "lqg";
  const bool pbvs = std::strcmp(kind, "pbvs") == 0;
  const bool limits = std::strcmp(kind, "limits") == 0;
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
    TrackerSettings settings;
    if (limits) {
      settings.max_joint_speed = Vec::Constant(6, 20.0 * M_PI / 180.0);
      settings.max_joint_accel = Vec::Constant(6, 60.0 * M_PI / 180.0);
    }
    MonteCarloOptions outputs;
    outputs.kept_runs = -1;
    sim = simulate(model, traj, box, runs, 1, settings, threads, outputs);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  long total = 0;
  for (long r = 0; r < runs; ++r) total += sim.steps_run[r];
  std::printf("{\"kind\": \"%s\", \"runs\": %ld, \"steps\": %d, \"threads\": %d, \"seconds\": %.6f, "
              "\"rollout_steps\": %ld, \"steps_per_second\": %.1f, \"success_rate\": %.6f}\n",
              kind, runs, steps, sim.threads, s, total, total / s, sim.success_rate);
  return 0;
}
