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

using namespace vsplan;

int main(int argc, char** argv) {
  const long runs = argc > 1 ? std::atol(argv[1]) : 10000;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 100;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 0;
  const bool pbvs = argc > 4 && std::strcmp(argv[4], "pbvs") == 0;
  const double deg = M_PI / 180;
  const Robot robot = load_model("puma560");
  Vec goal(6), start(6), sigma(6);
  goal << 86, 52.17, -158.17, -8, -82, 0;
  start << 85.2, 60.0, -150.0, -12.0, -90.0, 2.0;
  sigma << 0.01, 0.05, 0.03, 0.02, 0.01, 0.02;
  goal *= deg;
  start *= deg;
  sigma *= deg;
  Mat4 eTc = Mat4::Identity();
  eTc(1, 3) = 0.05;
  eTc(2, 3) = -0.15;
  const Mat4 bTo = robot.fk(goal);
  const Model model(robot, EyeInHandCamera(eTc), bTo, sigma, 0.05);
  const ToleranceBox box(bTo.topRightCorner<3, 1>(), Vec3::Constant(0.0025));
  RowMat traj(steps + 1, 6);
  for (int t = 0; t <= steps; ++t) traj.row(t) = (start + (goal - start) * (double(t) / steps)).transpose();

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
