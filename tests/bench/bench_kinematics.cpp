// FK + Jacobian per call, in microseconds, for the compiled-in models and an optional URDF
// chain. Used by scripts/bench_kinematics.py; prints one JSON object per line.
//   bench_kinematics [calls] [name urdf base_link tip_link]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "vsplan/robot.hpp"

namespace {

// Best of several batches, so that a busy machine inflates the figure less.
double time_fk_jacobian(const vsplan::Robot& robot, long calls) {
  const int n = robot.dof();
  const vsplan::Mat& L = robot.joint_limits();
  std::mt19937_64 rng(1);
  const int pool = 256;
  std::vector<vsplan::Vec> qs(pool, vsplan::Vec(n));
  for (auto& q : qs)
    for (int i = 0; i < n; ++i) q[i] = std::uniform_real_distribution<double>(L(i, 0), L(i, 1))(rng);
  vsplan::Mat4 T;
  vsplan::Mat J(6, n);
  double sink = 0, best = 1e300;
  for (int batch = 0; batch < 5; ++batch) {
    const auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < calls; ++k) {
      robot.fk_jacobian(qs[k % pool], T, J);
      sink += T(0, 3) + J(0, 0);
    }
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count() / calls);
  }
  if (sink == 1234.5) std::puts("");  // keeps the loop from being optimised away
  return best;
}

double time_fk(const vsplan::Robot& robot, long calls) {
  const int n = robot.dof();
  vsplan::Vec q = vsplan::Vec::Constant(n, 0.3);
  vsplan::Mat4 T;
  double sink = 0, best = 1e300;
  for (int batch = 0; batch < 5; ++batch) {
    const auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < calls; ++k) {
      q[k % n] += 1e-9;
      robot.fk_unchecked(q, T);
      sink += T(0, 3);
    }
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count() / calls);
  }
  if (sink == 1234.5) std::puts("");
  return best;
}

void report(const std::string& name, const vsplan::Robot& robot, long calls) {
  std::printf("{\"model\": \"%s\", \"dof\": %d, \"fk_jacobian_us\": %.4f, \"fk_us\": %.4f}\n", name.c_str(),
              robot.dof(), time_fk_jacobian(robot, calls), time_fk(robot, calls));
}

}  // namespace

int main(int argc, char** argv) {
  const long calls = argc > 1 ? std::atol(argv[1]) : 200000;
  if (calls <= 0) {
    std::fprintf(stderr, "calls: expected a positive count, got %s\n", argv[1]);
    return 2;
  }
  try {
    for (const auto& name : vsplan::model_names()) report(name, vsplan::load_model(name), calls);
    if (argc > 5) report(argv[2], vsplan::Robot::from_urdf(argv[3], argv[4], argv[5]), calls);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_kinematics: %s\n", e.what());
    return 2;
  }
  return 0;
}
