// The planning stage on the paper's scenario (python/vsplan/data/scenarios/paper.toml, built
// here in C++ with the same numbers): candidates planned, time-parameterised and evaluated.
// Used by scripts/bench_plan.py; prints one JSON object per configuration.
//   bench_plan [candidates=100] [repeats=5] [method=exact]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "vsplan/planner.hpp"

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

vsplan::Vec deg(std::initializer_list<double> v) {
  vsplan::Vec out(v.size());
  int i = 0;
  for (double x : v) out[i++] = x * kDeg;
  return out;
}

struct Figures {
  double total = 1e300;
  vsplan::PlanTiming timing;
  double best_probability = 0;
  int candidates = 0;
};

Figures run(const vsplan::Model& model, const vsplan::Vec& q_start, const vsplan::ToleranceBox& box,
            const vsplan::PlanOptions& o, int repeats) {
  Figures f;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const vsplan::PlanResult p = vsplan::plan(model, q_start, box, o);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (s < f.total) {
      f.total = s;
      f.timing = p.timing;
      f.best_probability = p.probabilities[p.best];
      f.candidates = static_cast<int>(p.candidates.size());
    }
  }
  return f;
}

void print(const char* name, const vsplan::PlanOptions& o, const Figures& f) {
  std::printf(
      "{\"config\": \"%s\", \"candidates\": %d, \"threads\": %d, \"seconds\": %.6f, \"ik\": %.6f, "
      "\"planning\": %.6f, \"parameterisation\": %.6f, \"evaluation\": %.6f, \"best_probability\": %.6f}\n",
      name, f.candidates, o.threads, f.total, f.timing.ik, f.timing.planning, f.timing.parameterisation,
      f.timing.evaluation, f.best_probability);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  const int candidates = argc > 1 ? std::atoi(argv[1]) : 100;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 5;
  const std::string method = argc > 3 ? argv[3] : "exact";

  const vsplan::Robot robot = vsplan::load_model("puma560");
  vsplan::Mat4 eTc = vsplan::Mat4::Identity();
  eTc.block<3, 1>(0, 3) << 0.0, 0.05, -0.15;
  const vsplan::EyeInHandCamera camera(eTc, vsplan::CameraNoise());
  const vsplan::Mat4 target = robot.fk(deg({86.0, 52.17, -158.17, -8.0, -82.0, 0.0}));
  const vsplan::Model model(robot, camera, target, deg({0.01, 0.05, 0.03, 0.02, 0.01, 0.02}), 0.05);
  const vsplan::Vec q_start = deg({85.4, 76.4, -156.0, -14.2, -80.8, -3.4});
  const vsplan::ToleranceBox box(target.block<3, 1>(0, 3), vsplan::Vec3::Constant(0.0025));

  vsplan::PlanOptions o;
  o.candidates = candidates;
  o.method = vsplan::parse_probability_method(method);
  o.limits.max_joint_speed = deg({20, 20, 20, 30, 30, 30});
  o.threads = 0;
  print("planner", o, run(model, q_start, box, o, repeats));
  o.threads = 1;
  print("planner_1thread", o, run(model, q_start, box, o, repeats));
  // Baseline: the simplest plan, the straight joint-space line to the nearest IK goal.
  vsplan::PlanOptions s = o;
  s.threads = 0;
  s.candidates = 1;
  print("straight_line", s, run(model, q_start, box, s, repeats));
  return 0;
}
