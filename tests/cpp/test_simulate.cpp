// Closed-loop Monte Carlo of LQG tracking against LQG-MP's prediction (docs/method.md s.4-6, s.15),
// determinism across thread counts, the generator and the Wilson interval, bad input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "vsplan/lqg.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/simulate.hpp"
#include "paper_scene.hpp"

using namespace vsplan;
using vsplan::test_support::PaperScene;

namespace {

// The paper's set-up with a straight trajectory of `steps` periods.
struct Scene : vsplan::test_support::PaperScene {
  RowMat traj;
  explicit Scene(int steps = 60, double half_width = 0.0025) : PaperScene(half_width), traj(straight(steps)) {}
};

}  // namespace

TEST(Rng, NormalMomentsAndStreams) {
  Rng a(7, 0), b(7, 0), c(7, 1);
  EXPECT_EQ(a.next(), b.next());
  Rng d(7, 0);
  EXPECT_NE(d.next(), c.next());
  const int n = 200000;
  double s1 = 0, s2 = 0, s4 = 0;
  long inside = 0;
  Rng r(42, 3);
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    s1 += x;
    s2 += x * x;
    s4 += x * x * x * x;
    inside += std::abs(x) < 1.959963984540054;
  }
  EXPECT_NEAR(s1 / n, 0.0, 4 / std::sqrt(n));
  EXPECT_NEAR(s2 / n, 1.0, 4 * std::sqrt(2.0 / n));
  EXPECT_NEAR(s4 / n, 3.0, 4 * std::sqrt(96.0 / n));
  EXPECT_NEAR(double(inside) / n, 0.95, 4 * std::sqrt(0.95 * 0.05 / n));
}

TEST(Rng, ZigguratLayersCloseAtTheTop) {
  // With the right r, the 255 layers below the top one leave exactly v for the top layer.
  const ZigguratTable& z = ziggurat_table();
  const int n = ZigguratTable::kLayers;
  EXPECT_NEAR(z.x[n - 1] * (1.0 - z.fx[n - 1]), z.v, 1e-9 * z.v);
  for (int i = 0; i < n; ++i) EXPECT_GT(z.x[i], z.x[i + 1]);
  // Every layer has the area v.
  for (int i = 1; i < n - 1; ++i) EXPECT_NEAR(z.x[i] * (z.fx[i + 1] - z.fx[i]), z.v, 1e-12);
}

TEST(Rng, NormalMatchesTheNormalCdfInTheBodyAndTheTails) {
  // Counts in 50 equiprobable bins (Phi^-1 of k/50) and beyond +-3.5, +-4.5 (the ziggurat's
  // tail starts at 3.654) against their binomial expectations.
  const long n = 4000000;
  const int bins = 50;
  std::vector<long> count(bins, 0);
  long beyond35 = 0, beyond45 = 0, positive = 0;
  Rng r(11, 5);
  for (long k = 0; k < n; ++k) {
    const double x = r.normal();
    const double u = normal_cdf(x);
    count[std::min(bins - 1, static_cast<int>(u * bins))]++;
    beyond35 += std::abs(x) > 3.5;
    beyond45 += std::abs(x) > 4.5;
    positive += x > 0;
  }
  double chi2 = 0;
  const double e = double(n) / bins;
  for (long c : count) chi2 += (c - e) * (c - e) / e;
  EXPECT_LT(chi2, 49 + 5 * std::sqrt(2.0 * 49));   // chi-square(49): mean 49, sd 9.9
  auto near_binomial = [&](long c, double p) { EXPECT_NEAR(double(c), n * p, 5 * std::sqrt(n * p * (1 - p))); };
  near_binomial(beyond35, 2 * normal_cdf(-3.5));
  near_binomial(beyond45, 2 * normal_cdf(-4.5));
  near_binomial(positive, 0.5);
}

TEST(Wilson, EndpointsSolveTheScoreEquation) {
  // The Wilson interval is {p : |phat - p| <= z sqrt(p (1 - p) / n)}: its ends satisfy equality.
  const double z = 1.959963984540054;
  for (auto [k, n] : {std::pair<long, long>{86, 100}, {0, 50}, {50, 50}, {8196, 10000}}) {
    const auto [lo, hi] = wilson_interval(k, n);
    const double ph = double(k) / n;
    for (double p : {lo, hi}) {
      if (p <= 0 || p >= 1) continue;
      EXPECT_NEAR(std::abs(ph - p), z * std::sqrt(p * (1 - p) / n), 1e-12);
    }
    EXPECT_LE(lo, ph);
    EXPECT_GE(hi, ph);
  }
  EXPECT_DOUBLE_EQ(wilson_interval(0, 50).first, 0.0);
  EXPECT_DOUBLE_EQ(wilson_interval(50, 50).second, 1.0);
}

TEST(Simulate, MatchesThePredictionWithinTheStandardError) {
  Scene s(60);
  const Belief b = propagate(*s.model, s.traj);
  const Vec3 mean = b.ee_mean(b.steps());
  const Mat3 cov = b.ee_cov(b.steps());
  const double p = success_probability(mean, cov, s.box, ProbabilityMethod::Exact);
  const long runs = 6000;
  const Simulation sim = simulate(*s.model, s.traj, s.box, runs, 11, 1.0, 1.0, std::nullopt, 2);
  ASSERT_EQ(sim.diverged, 0);
  const double se = std::sqrt(p * (1 - p) / runs);
  EXPECT_GT(p, 0.2);
  EXPECT_LT(p, 0.95);
  EXPECT_NEAR(sim.success_rate, p, 3.5 * se + 0.005);
  EXPECT_LE(sim.confidence_interval.first, sim.success_rate);
  EXPECT_GE(sim.confidence_interval.second, sim.success_rate);
  // Final covariance within 10 % (sampling error of a covariance from 6000 runs is ~2 %).
  EXPECT_LT((sim.final_cov - cov).norm() / cov.norm(), 0.10);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(sim.final_cov(i, i), cov(i, i), 0.1 * cov(i, i));
    // The mean ends on the nominal to within 4 standard errors plus linearisation bias.
    EXPECT_NEAR(sim.final_mean[i], mean[i], 4 * std::sqrt(cov(i, i) / runs) + 2e-5);
  }
}

TEST(Simulate, SameNumbersForAnyThreadCount) {
  Scene s(30);
  const Simulation one = simulate(*s.model, s.traj, s.box, 301, 5, 1.0, 1.0, std::nullopt, 1, true);
  const Simulation two = simulate(*s.model, s.traj, s.box, 301, 5, 1.0, 1.0, std::nullopt, 2, true);
  const Simulation three = simulate(*s.model, s.traj, s.box, 301, 5, 1.0, 1.0, std::nullopt, 3, true);
  EXPECT_EQ(one.threads, 1);
  EXPECT_EQ(two.threads, 2);
  EXPECT_TRUE((one.final_positions.array() == two.final_positions.array()).all());
  EXPECT_TRUE((one.final_positions.array() == three.final_positions.array()).all());
  EXPECT_EQ(one.traces, two.traces);
  EXPECT_EQ(one.successes, three.successes);
  const Simulation other = simulate(*s.model, s.traj, s.box, 301, 6, 1.0, 1.0, std::nullopt, 2);
  EXPECT_FALSE((one.final_positions.array() == other.final_positions.array()).all());
}

TEST(Simulate, TracesStartAtTheInitialStateAndEndAtTheFinalPosition) {
  Scene s(20);
  Mat P0 = Mat::Identity(6, 6) * 1e-20;   // effectively x_0 = x*_0
  const Simulation sim = simulate(*s.model, s.traj, s.box, 4, 0, 1.0, 1.0, P0, 1, true);
  ASSERT_EQ(sim.traces.size(), size_t(4 * 21 * 3));
  const Mat4 T0 = s.robot.fk(s.traj.row(0).transpose());
  for (long r = 0; r < 4; ++r) {
    const double* tr = sim.traces.data() + r * 21 * 3;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(tr[k], T0(k, 3), 1e-9);
      EXPECT_EQ(tr[20 * 3 + k], sim.final_positions(r, k));
    }
    EXPECT_EQ(sim.steps_run[r], 20);
  }
}

TEST(Simulate, WildRunsAbortAndAreFailuresNotCrashes) {
  // Noise so large that the estimate leaves the abort bound (and the camera may lose the
  // target: missing measurements) in many runs.
  Scene s(40);
  const Model noisy(s.robot, EyeInHandCamera(s.eTc), s.bTo, Vec::Constant(6, 8 * PaperScene::kDeg), 0.05);
  const Simulation sim = simulate(noisy, s.traj, s.box, 400, 3, 1.0, 1.0, std::nullopt, 2, true);
  EXPECT_GT(sim.aborted, 0);
  long flagged = 0;
  for (long r = 0; r < sim.runs; ++r) {
    flagged += sim.aborted_runs[r];
    if (sim.aborted_runs[r] || sim.diverged_runs[r]) EXPECT_EQ(sim.success[r], 0);
    EXPECT_TRUE(sim.final_positions.row(r).allFinite());
  }
  EXPECT_EQ(flagged, sim.aborted);
  EXPECT_LE(sim.successes, sim.runs - sim.aborted - sim.diverged);
}

TEST(Simulate, BadInput) {
  Scene s(10);
  EXPECT_THROW(simulate(*s.model, s.traj, s.box, 0), std::invalid_argument);
  try {
    simulate(*s.model, s.traj, s.box, 0);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("runs"), std::string::npos);
  }
  EXPECT_THROW(simulate(*s.model, s.traj, s.box, 10, 0, 1.0, 1.0, std::nullopt, -1), std::invalid_argument);
  EXPECT_THROW(simulate(*s.model, s.traj.topRows(1), s.box, 10), std::invalid_argument);
  EXPECT_THROW(simulate(*s.model, s.traj, s.box, 10, 0, -1.0), std::invalid_argument);
}

TEST(Simulate, SevenJointArmUsesTheDynamicPathAndMatchesThePrediction) {
  const Robot robot = Robot::from_urdf(std::string(VSPLAN_TEST_DATA_DIR) + "/arm7_redundant.urdf", "arm7_link0",
                                       "arm7_hand_tcp");
  ASSERT_EQ(robot.dof(), 7);
  Vec goal(7), start(7);
  goal << 0.2, 0.3, -0.1, -1.9, 0.1, 2.2, 0.6;
  start = goal;
  start[1] -= 0.08;
  start[3] += 0.1;
  start[5] -= 0.05;
  Mat4 eTc = Mat4::Identity();
  eTc(0, 3) = 0.04;
  eTc(2, 3) = -0.12;
  const Mat4 bTo = robot.fk(goal);
  const Model model(robot, EyeInHandCamera(eTc), bTo, Vec::Constant(7, 0.03 * PaperScene::kDeg), 0.05);
  const ToleranceBox box(bTo.topRightCorner<3, 1>(), Vec3::Constant(0.001));
  const int l = 40;
  RowMat traj(l + 1, 7);
  for (int t = 0; t <= l; ++t) traj.row(t) = (start + (goal - start) * (double(t) / l)).transpose();
  const Belief b = propagate(model, traj);
  const Mat3 cov = b.ee_cov(l);
  const long runs = 4000;
  const Simulation sim = simulate(model, traj, box, runs, 2);
  ASSERT_EQ(sim.diverged, 0);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(sim.final_cov(i, i), cov(i, i), 0.1 * cov(i, i)) << i;
  const double p = success_probability(b.ee_mean(l), cov, box, ProbabilityMethod::Exact);
  EXPECT_NEAR(sim.success_rate, p, 3.5 * std::sqrt(p * (1 - p) / runs) + 0.005);
}
