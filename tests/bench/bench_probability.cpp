// Times the success-probability methods (METHOD.md s.6) on the paper's final covariance in a
// +-2.5 mm box: sequential truncation and the exact box probability at abs_tol 1e-4 (3-D),
// plus the normal cdf and quantile the exact method is built on. Prints one "name value" line
// per figure (microseconds per call) for scripts/bench_probability.py.
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "vsplan/probability.hpp"

using Clock = std::chrono::steady_clock;

template <class F>
double time_us(F&& f, int reps) {
  f();  // warm up
  const auto t0 = Clock::now();
  for (int i = 0; i < reps; ++i) f();
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / reps;
}

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::atoi(argv[1]) : 2000;
  vsplan::Mat3 S;
  S << 0.9198, 0.0921, 0.5957, 0.0921, 1.2549, 0.1591, 0.5957, 0.1591, 2.7584;
  S *= 1e-6;
  const vsplan::Vec3 mean = vsplan::Vec3::Zero();
  const vsplan::ToleranceBox box(mean, vsplan::Vec3::Constant(0.0025));
  const vsplan::Vec mu = mean, lo = box.lower(), hi = box.upper();
  const vsplan::Mat P = S;

  volatile double sink = 0;
  std::uint64_t seed = 0;
  long evaluations = 0;
  double value = 0, error = 0;
  const double exact_us = time_us([&] {
    const vsplan::BoxProbability r = vsplan::mvn_box_probability(mu, P, lo, hi, 1e-4, seed++);
    evaluations = r.evaluations;
    value = r.value;
    error = r.error;
    sink = sink + r.value;
  }, reps);
  const double trunc_us = time_us([&] {
    sink = sink + vsplan::success_probability(mean, S, box, vsplan::ProbabilityMethod::Truncation);
  }, reps * 10);
  double x = -3.0;
  const double cdf_ns = 1e3 * time_us([&] {
    sink = sink + vsplan::normal_cdf(x);
    x += 1e-5;
  }, reps * 100);
  double p = 0.01;
  const double quantile_ns = 1e3 * time_us([&] {
    sink = sink + vsplan::normal_quantile(p);
    p += 4e-7;
  }, reps * 100);
  const double mc_ms = 1e-3 * time_us([&] {
    sink = sink + vsplan::success_probability(mean, S, box, vsplan::ProbabilityMethod::MonteCarlo, seed++);
  }, 3);

  std::printf("exact_us %.3f\n", exact_us);
  std::printf("exact_value %.6f\n", value);
  std::printf("exact_error %.2e\n", error);
  std::printf("exact_evaluations %ld\n", evaluations);
  std::printf("exact_ns_per_evaluation %.1f\n", 1e3 * exact_us / static_cast<double>(evaluations));
  std::printf("truncation_us %.3f\n", trunc_us);
  std::printf("montecarlo_ms %.2f\n", mc_ms);
  std::printf("normal_cdf_ns %.1f\n", cdf_ns);
  std::printf("normal_quantile_ns %.1f\n", quantile_ns);
  return sink == 12345.678 ? 1 : 0;
}
