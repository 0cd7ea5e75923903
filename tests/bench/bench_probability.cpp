// Times the success-probability methods (docs/method.md s.6) on the paper's final covariance in a
// +-2.5 mm box: sequential truncation, the exact box probability at abs_tol 1e-4 (3-D) with a
// new seed each call, Monte Carlo with 1e6 draws, and the normal cdf and quantile the exact
// method is built on; and the exact probability of the 6-D pose box of scripts/bench_probability.py. Each figure is the best mean over several batches (robust to a loaded
// machine). Prints one JSON line for scripts/bench_probability.py.
//     bench_probability [calls_per_batch=500]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "vsplan/probability.hpp"

using Clock = std::chrono::steady_clock;

template <class F>
double best_us(F&& f, int calls, int batches = 7) {
  f();  // warm up
  double best = 1e300;
  for (int b = 0; b < batches; ++b) {
    const auto t0 = Clock::now();
    for (int i = 0; i < calls; ++i) f();
    best = std::min(best, std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / calls);
  }
  return best;
}

int main(int argc, char** argv) {
  const int calls = argc > 1 ? std::max(1, std::atoi(argv[1])) : 500;
  vsplan::Mat3 S;
  S << 0.9198, 0.0921, 0.5957, 0.0921, 1.2549, 0.1591, 0.5957, 0.1591, 2.7584;
  S *= 1e-6;
  const vsplan::Vec3 mean = vsplan::Vec3::Zero();
  const vsplan::ToleranceBox box(mean, vsplan::Vec3::Constant(0.0025));
  const vsplan::Vec mu = mean, lo = box.lower(), hi = box.upper();
  const vsplan::Mat P = S;

  volatile double sink = 0;
  std::uint64_t seed = 0;
  long evaluations = 0, calls_made = 0;
  double error_max = 0;
  const double exact_us = best_us([&] {
    const vsplan::BoxProbability r = vsplan::mvn_box_probability(mu, P, lo, hi, 1e-4, seed++);
    evaluations += r.evaluations;
    ++calls_made;
    error_max = std::max(error_max, r.error);
    sink = sink + r.value;
  }, calls);
  const double value = vsplan::mvn_box_probability(mu, P, lo, hi, 1e-4, 0).value;
  const double trunc_us = best_us([&] {
    sink = sink + vsplan::success_probability(mean, S, box, vsplan::ProbabilityMethod::Truncation);
  }, calls * 20);
  const double truncation = vsplan::success_probability(mean, S, box, vsplan::ProbabilityMethod::Truncation);
  double x = -3.0;
  const double cdf_ns = 1e3 * best_us([&] {
    sink = sink + vsplan::normal_cdf(x);
    x += 1e-5;
  }, calls * 200);
  double p = 0.01;
  const double quantile_ns = 1e3 * best_us([&] {
    sink = sink + vsplan::normal_quantile(p);
    p = p < 0.99 ? p + 1e-6 : 0.01;
  }, calls * 200);
  const double mc_ms = 1e-3 * best_us([&] {
    sink = sink + vsplan::success_probability(mean, S, box, vsplan::ProbabilityMethod::MonteCarlo, seed++);
  }, 1, 3);

  const double mean_evals = static_cast<double>(evaluations) / static_cast<double>(calls_made);

  // The 6-D pose box of scripts/bench_probability.py (docs/method.md s.11): the paper's position
  // block, rotation stds 0.25, 0.35, 0.2 deg, correlations 0.1-0.4, a +-2.5 mm, +-0.5 deg box.
  const double deg = 3.14159265358979323846 / 180.0;
  vsplan::Vec sd(6);
  sd << std::sqrt(S(0, 0)), std::sqrt(S(1, 1)), std::sqrt(S(2, 2)), 0.25 * deg, 0.35 * deg, 0.2 * deg;
  vsplan::Mat R = vsplan::Mat::Identity(6, 6);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = S(i, j) / (sd[i] * sd[j]);
  R.block(3, 3, 3, 3) << 1.0, 0.3, -0.1, 0.3, 1.0, 0.2, -0.1, 0.2, 1.0;
  R.block(0, 3, 3, 3) << 0.4, -0.2, 0.1, 0.1, 0.3, -0.2, -0.3, 0.1, 0.2;
  R.block(3, 0, 3, 3) = R.block(0, 3, 3, 3).transpose();
  const vsplan::Mat P6 = sd.asDiagonal() * R * sd.asDiagonal();
  vsplan::Vec hi6(6);
  hi6 << 0.0025, 0.0025, 0.0025, 0.5 * deg, 0.5 * deg, 0.5 * deg;
  const vsplan::Vec lo6 = -hi6, mu6 = vsplan::Vec::Zero(6);
  long evaluations6 = 0, calls6 = 0;
  const double exact6_us = best_us([&] {
    const vsplan::BoxProbability r = vsplan::mvn_box_probability(mu6, P6, lo6, hi6, 1e-4, seed++);
    evaluations6 += r.evaluations;
    ++calls6;
    sink = sink + r.value;
  }, std::max(calls / 10, 5));
  const double value6 = vsplan::mvn_box_probability(mu6, P6, lo6, hi6, 1e-4, 0).value;
  const double mean_evals6 = static_cast<double>(evaluations6) / static_cast<double>(calls6);
  std::printf(
      "{\"exact_us\": %.4f, \"exact_value\": %.7f, \"exact_error_max\": %.3e, \"exact_mean_evaluations\": %.1f, "
      "\"exact_ns_per_evaluation\": %.2f, \"truncation_us\": %.4f, \"truncation_value\": %.7f, "
      "\"montecarlo_ms\": %.3f, \"normal_cdf_ns\": %.2f, \"normal_quantile_ns\": %.2f, \"pose6_exact_us\": %.2f, "
      "\"pose6_exact_value\": %.7f, \"pose6_exact_mean_evaluations\": %.1f, \"pose6_exact_ns_per_evaluation\": %.2f}\n",
      exact_us, value, error_max, mean_evals, 1e3 * exact_us / mean_evals, trunc_us, truncation, mc_ms, cdf_ns,
      quantile_ns, exact6_us, value6, mean_evals6, 1e3 * exact6_us / mean_evals6);
  return sink == 12345.678 ? 1 : 0;
}
