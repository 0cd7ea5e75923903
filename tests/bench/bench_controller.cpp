// Benchmark of CaptureController::step (scripts/bench_controller.py runs it): the paper's
// capture model, a measurement every step (the stored-gain path) or, with --dropouts, every
// fifth measurement missing (the online covariance path after the first gap). Prints one JSON
// object: mean, median, p99 and worst step time in microseconds over N steps.
//   bench_controller [--steps N] [--dropouts]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "vsplan/controller.hpp"
#include "vsplan/robot.hpp"
#include "vsplan/trajectory.hpp"

int main(int argc, char** argv) {
  long n = 100000;
  bool dropouts = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--steps") && i + 1 < argc) n = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--dropouts")) dropouts = true;
    else {
      std::fprintf(stderr, "usage: %s [--steps N] [--dropouts]\n", argv[0]);
      return 2;
    }
  }
  const double deg = M_PI / 180.0;
  using vsplan::Vec;
  const vsplan::Robot robot = vsplan::load_model("puma560");
  vsplan::Mat4 eTc = vsplan::Mat4::Identity();
  eTc(1, 3) = 0.05;
  eTc(2, 3) = -0.15;
  Vec goal(6), start(6), sigma(6);
  goal << 86.0, 52.17, -158.17, -8.0, -82.0, 0.0;
  start << 85.4, 76.4, -156.0, -14.2, -80.8, -3.4;
  sigma << 0.01, 0.05, 0.03, 0.02, 0.01, 0.02;
  goal *= deg;
  start *= deg;
  sigma *= deg;
  const vsplan::Model model(robot, vsplan::EyeInHandCamera(eTc), robot.fk(goal), sigma, 0.05);
  vsplan::MotionLimits lim = vsplan::MotionLimits::uniform(6, 20 * deg, 60 * deg);
  const vsplan::RowMat q = vsplan::time_parameterize(vsplan::straight_path(start, goal), model.tau(), lim);
  vsplan::CaptureController c(model, q);
  const int l = c.steps();
  std::vector<vsplan::Vec6> zs(l + 1);
  for (int t = 0; t <= l; ++t) {
    Vec x = q.row(t).transpose();
    x.array() += 0.01 * deg;
    zs[t] = model.camera().measure(robot, x, model.target());
  }

  std::vector<double> us;
  us.reserve(n);
  double sink = 0;
  long k = 0;
  while (k < n) {
    c.reset();
    for (int t = 0; t < l && k < n; ++t, ++k) {
      const bool drop = dropouts && t % 5 == 2;
      const auto t0 = std::chrono::steady_clock::now();
      const Vec& u = drop ? c.step() : c.step(zs[t]);
      const auto t1 = std::chrono::steady_clock::now();
      sink += u[0];
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
  }
  // The clock's own cost, to report beside.
  std::vector<double> clock_us(10000);
  for (auto& v : clock_us) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto t1 = std::chrono::steady_clock::now();
    v = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  std::sort(clock_us.begin(), clock_us.end());
  double mean = 0;
  for (double v : us) mean += v;
  mean /= static_cast<double>(us.size());
  std::vector<double> s = us;
  std::sort(s.begin(), s.end());
  auto pct = [&](double p) { return s[std::min(s.size() - 1, static_cast<size_t>(p * (s.size() - 1)))]; };
  const long over = static_cast<long>(std::count_if(us.begin(), us.end(), [](double v) { return v > 5.0; }));
  std::printf("{\"steps\": %zu, \"trajectory_steps\": %d, \"dropouts\": %s, \"mean_us\": %.4f, \"median_us\": %.4f, "
              "\"p99_us\": %.4f, \"p9999_us\": %.4f, \"worst_us\": %.4f, \"over_5us\": %ld, \"clock_median_us\": %.4f, \"sink\": %.6g}\n",
              us.size(), l, dropouts ? "true" : "false", mean, pct(0.5), pct(0.99), pct(0.9999), s.back(), over,
              clock_us[clock_us.size() / 2], sink);
  return 0;
}
