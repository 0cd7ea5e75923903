// LQG-MP propagation time (docs/method.md s.3-5), all included: FK, Jacobian, H, N, Kalman and
// LQR gains, R_t, tool covariance. Used by scripts/bench_lqgmp.py; prints one JSON line.
//   bench_lqgmp [steps] [repeats] [model]
// The scene is the paper's (scenario paper.toml): the named arm (default puma560), the camera
// 15 cm behind and 5 cm beside the flange, the target the flange pose at the goal
// configuration, and a straight joint-space line of `steps` periods from the start (the
// scenario's, inside the joint limits: scripts/bench_lqgmp.py times the same scene from Python).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "vsplan/lqg.hpp"

namespace {

constexpr double kDeg = M_PI / 180.0;

template <class F>
double best_us(F&& f, int repeats) {
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const int steps = argc > 1 ? std::atoi(argv[1]) : 100;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 2000;
  const std::string name = argc > 3 ? argv[3] : "puma560";
  if (steps < 1 || repeats < 1) {
    std::fprintf(stderr, "bench_lqgmp: expected steps >= 1 and repeats >= 1\n");
    return 2;
  }
  try {
    const vsplan::Robot robot = vsplan::load_model(name);
    vsplan::Vec q_goal(6), q_start(6), sigma(6);
    q_goal << 86.0, 52.17, -158.17, -8.0, -82.0, 0.0;
    q_start << 85.4, 76.4, -156.0, -14.2, -80.8, -3.4;  // paper.toml's start, inside the joint limits
    sigma << 0.01, 0.05, 0.03, 0.02, 0.01, 0.02;
    q_goal *= kDeg;
    q_start *= kDeg;
    sigma *= kDeg;
    vsplan::Mat4 eTc = vsplan::Mat4::Identity();
    eTc.block<3, 1>(0, 3) << 0.0, 0.05, -0.15;
    const vsplan::EyeInHandCamera camera(eTc, vsplan::CameraNoise());
    const vsplan::Model model(robot, camera, robot.fk(q_goal), sigma, 0.05);
    vsplan::RowMat q(steps + 1, 6);
    for (int t = 0; t <= steps; ++t) {
      const double s = static_cast<double>(t) / steps;
      q.row(t) = ((1 - s) * q_start + s * q_goal).transpose();
    }
    double sink = 0;
    const double propagate_us = best_us(
        [&] {
          const vsplan::Belief b = vsplan::propagate(model, q);
          sink += b.ee_cov(steps)(0, 0);
        },
        repeats);
    const double gains_us = best_us(
        [&] {
          const vsplan::LqgGains g = vsplan::compute_gains(model, q);
          sink += g.K.back()(0, 0);
        },
        repeats);
    // The same scene with a position servo (docs/method.md s.20: the state doubles), timed in
    // this same run so that the ratio is measured under the same load.
    const vsplan::Model servo =
        model.with_actuator(vsplan::Actuator(vsplan::ActuatorKind::kPositionServo, vsplan::Vec::Constant(1, 0.06)));
    const double servo_us = best_us(
        [&] {
          const vsplan::Belief b = vsplan::propagate(servo, q);
          sink += b.ee_cov(steps)(0, 0);
        },
        repeats);
    const vsplan::Belief b = vsplan::propagate(model, q);
    std::printf(
        "{\"model\": \"%s\", \"steps\": %d, \"propagate_us\": %.3f, \"propagate_us_per_step\": %.4f, "
        "\"gains_us\": %.3f, \"servo_propagate_us\": %.3f, \"servo_over_integrator\": %.3f, "
        "\"final_ee_cov_trace_m2\": %.6e}\n",
        name.c_str(), steps, propagate_us, propagate_us / steps, gains_us, servo_us, servo_us / propagate_us,
        b.ee_cov(steps).trace());
    if (sink == 1234.5) std::puts("");  // keeps the work from being optimised away
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_lqgmp: %s\n", e.what());
    return 2;
  }
  return 0;
}
