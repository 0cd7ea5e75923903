// An eye-in-hand capture controller built on vsplan, as a robot controller would embed it.
//
// It builds the paper's capture model (PUMA 560, hand-eye camera, target at the goal pose),
// plans the capture trajectory with vsplan's planner (or, with --straight, time-parameterises
// the straight joint path), predicts its success probability (LQG-MP), and then runs
// CaptureController against its own simulated arm: a noisy kinematic arm and camera written
// here, independent of the engine's Monte Carlo. It prints the outcome and exits 0 when every
// run completed and the success rate agrees with the prediction.
//
//   capture_controller [--runs N] [--seed S] [--straight]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include <vsplan/camera.hpp>
#include <vsplan/controller.hpp>
#include <vsplan/lqg.hpp>
#include <vsplan/planner.hpp>
#include <vsplan/probability.hpp>
#include <vsplan/robot.hpp>
#include <vsplan/simulate.hpp>
#include <vsplan/trajectory.hpp>

namespace {

constexpr double kDeg = M_PI / 180.0;

vsplan::Vec deg(std::initializer_list<double> v) {
  vsplan::Vec out(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double x : v) out[i++] = x * kDeg;
  return out;
}

/// The arm the controller drives: x_t = x_{t-1} + tau u + m_t and z = pose6(cTo(x)) + n,
/// n with the camera's distance- and angle-dependent stds.
class SimulatedArm {
 public:
  SimulatedArm(const vsplan::Model& model, const vsplan::Vec& q0, std::uint64_t seed)
      : model_(model), q_(q0), rng_(seed) {}

  vsplan::Vec6 measure() {
    const vsplan::Vec6 z = model_.camera().measure(model_.robot(), q_, model_.target());
    const vsplan::Mat6 N = model_.camera().noise_cov(model_.robot(), q_, model_.target());
    vsplan::Vec6 out;
    for (int i = 0; i < 6; ++i) out[i] = z[i] + std::sqrt(N(i, i)) * normal_(rng_);
    return out;
  }
  void command(const vsplan::Vec& u) {
    const vsplan::Vec& s = model_.joint_noise_std();
    for (int j = 0; j < q_.size(); ++j) q_[j] += model_.tau() * u[j] + s[j] * normal_(rng_);
  }
  vsplan::Vec3 tool_position() const { return model_.robot().fk(q_).topRightCorner<3, 1>(); }

 private:
  const vsplan::Model& model_;
  vsplan::Vec q_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace

int main(int argc, char** argv) {
  int runs = 300;
  std::uint64_t seed = 1;
  bool straight = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--straight")) straight = true;
    else {
      std::fprintf(stderr, "usage: %s [--runs N] [--seed S] [--straight]\n", argv[0]);
      return 2;
    }
  }
  if (runs < 1) {
    std::fprintf(stderr, "--runs: expected N >= 1, got %d\n", runs);
    return 2;
  }

  try {
    // The model: the paper's scenario (python/vsplan/data/scenarios/paper.toml).
    const vsplan::Robot robot = vsplan::load_model("puma560");
    vsplan::Mat4 eTc = vsplan::Mat4::Identity();
    eTc(1, 3) = 0.05;
    eTc(2, 3) = -0.15;
    const vsplan::Vec q_goal = deg({86.0, 52.17, -158.17, -8.0, -82.0, 0.0});
    const vsplan::Vec q_start = deg({85.4, 76.4, -156.0, -14.2, -80.8, -3.4});
    const vsplan::Model model(robot, vsplan::EyeInHandCamera(eTc, vsplan::CameraNoise()), robot.fk(q_goal),
                              deg({0.01, 0.05, 0.03, 0.02, 0.01, 0.02}), 0.05);
    const double alpha = 1.0, beta = 0.01;   // the scenario's LQR weights
    const vsplan::ToleranceBox box(model.target().topRightCorner<3, 1>(), vsplan::Vec3::Constant(0.0025));

    // The trajectory: planned (best of a few candidates) or the straight joint path.
    vsplan::MotionLimits limits;
    limits.max_joint_speed = deg({20, 20, 20, 30, 30, 30});
    limits.max_joint_accel = vsplan::Vec::Constant(6, 60.0 * kDeg);
    vsplan::RowMat q_traj;
    const auto t0 = std::chrono::steady_clock::now();
    if (straight) {
      q_traj = vsplan::time_parameterize(vsplan::straight_path(q_start, q_goal), model.tau(), limits);
    } else {
      vsplan::PlanOptions po;
      po.candidates = 4;
      po.seed = seed;
      po.threads = 1;
      po.limits = limits;
      po.q_goals = {q_goal};
      po.alpha = alpha;
      po.beta = beta;
      const vsplan::PlanResult plan = vsplan::plan(model, q_start, box, po);
      q_traj = plan.best_trajectory();
      std::printf("planned %zu candidates; best %d (%s), predicted success %.3f\n", plan.candidates.size(), plan.best,
                  plan.sources[plan.best].c_str(), plan.probabilities[plan.best]);
    }
    const double plan_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    const vsplan::Belief belief = vsplan::propagate(model, q_traj, alpha, beta);
    const int l = belief.steps();
    const double predicted = vsplan::success_probability(belief.ee_mean(l), belief.ee_cov(l), box,
                                                         vsplan::ProbabilityMethod::Exact);
    std::printf("trajectory: %d steps of %.3f s (%s, %.2f s to make); predicted success %.4f\n", l, model.tau(),
                straight ? "straight" : "planned", plan_s, predicted);

    // The controller, built once; reset() between runs.
    vsplan::ControllerOptions options;
    options.alpha = alpha;
    options.beta = beta;
    vsplan::CaptureController controller(model, q_traj, options);
    const vsplan::Mat P0 = vsplan::check_trajectory_and_p0(model, q_traj, std::nullopt);
    const Eigen::LLT<vsplan::Mat> P0_chol(P0);
    std::mt19937_64 start_rng(seed);
    std::normal_distribution<double> normal(0.0, 1.0);

    long successes = 0, completed = 0, rejected = 0;
    double worst_step_us = 0, total_step_us = 0;
    long steps = 0;
    for (int r = 0; r < runs; ++r) {
      vsplan::Vec w(6);
      for (int j = 0; j < 6; ++j) w[j] = normal(start_rng);
      const vsplan::Vec x0 = q_traj.row(0).transpose() + P0_chol.matrixL() * w;
      SimulatedArm arm(model, x0, seed * 1000003ull + static_cast<std::uint64_t>(r));
      controller.reset();
      while (!controller.finished()) {
        const vsplan::Vec6 z = arm.measure();
        const auto s0 = std::chrono::steady_clock::now();
        const vsplan::Vec& u = controller.step(z);
        const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - s0).count();
        worst_step_us = std::max(worst_step_us, us);
        total_step_us += us;
        ++steps;
        arm.command(u);
      }
      completed += controller.done();
      rejected += controller.rejected();
      successes += box.contains(arm.tool_position());
    }
    const double rate = static_cast<double>(successes) / runs;
    // The one agreement rule (docs/method.md s.15).
    const bool agrees = vsplan::prediction_agrees(predicted, rate, runs);
    std::printf("executed %d captures: %ld completed, %ld inside the box (%.3f; predicted %.3f, tolerance %.3f), "
                "%ld measurements rejected\n",
                runs, completed, successes, rate, predicted, vsplan::agreement_tolerance(predicted, runs), rejected);
    std::printf("controller step: mean %.2f us, worst %.2f us over %ld steps\n", total_step_us / steps, worst_step_us,
                steps);
    if (completed != runs || !agrees) {
      std::printf("FAILED: %s\n", completed != runs ? "some runs did not complete" : "success rate off the prediction");
      return 1;
    }
    std::printf("OK\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capture_controller: %s\n", e.what());
    return 1;
  }
}
