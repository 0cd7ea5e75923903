// The prediction's validity (docs/method.md s.19) against a Monte Carlo of the tracker that ships:
// the spread of the correction L_t xt_t and of its change per period, the expected number of
// (step, joint) pairs whose unclipped command reaches a limit, and of estimates beyond an abort
// bound, all counted on runs of Tracker x GaussianPlant with the limits off (so that what is
// counted is what LQG-MP describes). Then the planner: its candidates leave the corrections room.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>

#include "paper_scene.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/planner.hpp"
#include "vsplan/plant.hpp"
#include "vsplan/simulate.hpp"
#include "vsplan/tracker.hpp"
#include "vsplan/trajectory.hpp"
#include "vsplan/validity.hpp"

using namespace vsplan;
using vsplan::test_support::PaperScene;

namespace {

struct Counts {
  RowMat s1, s2, j1, j2;   // sums of ub, ub^2, jump, jump^2 per (t, j)
  double clips = 0, aborts = 0;
  long runs = 0;
};

// Runs the tracker with no limits, no gate and no abort on the model's world and counts the
// events `limits` (speed, acceleration) and `abort` would have caused.
Counts run(const Model& model, const Belief& b, const TrackerSettings& limits, long runs) {
  TrackerSettings free;
  free.alpha = b.gains().alpha;
  free.beta = b.gains().beta;
  free.gate_threshold = std::numeric_limits<double>::infinity();
  free.abort_deviation = std::numeric_limits<double>::infinity();
  free.check_limits = false;
  const Tracker tracker(model, b, free);
  const TrackerSettings lim = limits.resolved(model.dof());
  GaussianPlant plant(model);
  TrackerState s = tracker.make_state();
  const int l = b.steps(), dof = model.dof();
  const Mat start_sqrt = Eigen::LLT<Mat>(b.gains().P0.topLeftCorner(dof, dof)).matrixL();
  Counts c;
  c.s1 = c.s2 = c.j1 = c.j2 = RowMat::Zero(l, dof);
  c.runs = runs;
  const RowMat& un = b.u_nominal();
  for (long r = 0; r < runs; ++r) {
    tracker.reset(s);
    plant.start(b.x_nominal().row(0).transpose(), start_sqrt, 99, static_cast<std::uint64_t>(r));
    Vec ub_prev = Vec::Zero(dof), u_prev = Vec::Zero(dof);
    Vec6 z;
    for (int t = 0; t < l; ++t) {
      const bool have = plant.measure(z);
      const Vec u = tracker.step(s, have ? z.data() : nullptr);
      const Vec ub = u - un.row(t).transpose();
      for (int j = 0; j < dof; ++j) {
        const double d = ub[j] - ub_prev[j];
        c.s1(t, j) += ub[j];
        c.s2(t, j) += ub[j] * ub[j];
        c.j1(t, j) += d;
        c.j2(t, j) += d * d;
        const bool over_speed = std::abs(u[j]) > lim.max_joint_speed[j];
        const bool over_accel = std::abs(u[j] - u_prev[j]) > lim.max_joint_accel[j] * model.tau();
        c.clips += over_speed || over_accel;
        c.aborts += std::abs(s.xt[j]) > lim.abort_deviation;
      }
      ub_prev = ub;
      u_prev = u;
      plant.apply(u);
    }
  }
  return c;
}

}  // namespace

TEST(Validity, CorrectionSpreadAndClipsMatchTheMonteCarlo) {
  const PaperScene scene(0.0025, 0.05);
  const Model& model = *scene.model;
  // Timed at the limits: the nominal accelerates and cruises at them.
  const MotionLimits limits = MotionLimits::defaults(6);
  const RowMat traj = time_parameterize(straight_path(scene.start, scene.goal), model.tau(), limits);
  const Belief b = propagate(model, traj, 1.0, 0.01);
  TrackerSettings s;
  s.alpha = 1.0;
  s.beta = 0.01;
  s.max_joint_speed = limits.max_joint_speed;
  s.max_joint_accel = limits.max_joint_accel;
  s.abort_deviation = 3e-4;   // small enough to be crossed now and then
  const BeliefValidity v = assess_validity(b, s);
  ASSERT_TRUE(v.computed);
  EXPECT_GT(v.clip_probability, 0.99);   // at the limits every correction clips somewhere

  const long runs = 3000;
  const Counts c = run(model, b, s, runs);
  const int l = b.steps();
  int compared = 0;
  for (int t = 1; t < l; ++t)
    for (int j = 0; j < 6; ++j) {
      const double m = c.s1(t, j) / runs, sd = std::sqrt(c.s2(t, j) / runs - m * m);
      const double mj = c.j1(t, j) / runs, sdj = std::sqrt(c.j2(t, j) / runs - mj * mj);
      if (v.correction_std(t, j) > 1e-9) {
        EXPECT_NEAR(sd / v.correction_std(t, j), 1.0, 0.08) << "t " << t << " joint " << j;
        ++compared;
      }
      if (v.correction_jump_std(t, j) > 1e-9)
        EXPECT_NEAR(sdj / v.correction_jump_std(t, j), 1.0, 0.08) << "t " << t << " joint " << j;
    }
  EXPECT_GT(compared, 6 * (l - 1) / 2);
  // Expected counts: the (step, joint) pairs clipped and beyond the abort bound, per run.
  const double clips = c.clips / runs;
  EXPECT_NEAR(clips / v.expected_clips, 1.0, 0.1) << clips << " vs " << v.expected_clips;
  double expected_aborts = v.abort.sum();
  ASSERT_GT(expected_aborts, 0.05);
  EXPECT_NEAR(c.aborts / runs / expected_aborts, 1.0, 0.15) << c.aborts / runs << " vs " << expected_aborts;
}

TEST(Validity, MoreRoomFewerClips) {
  const PaperScene scene(0.0025, 0.05);
  const Model& model = *scene.model;
  const MotionLimits full = MotionLimits::defaults(6);
  TrackerSettings s;
  s.beta = 0.01;
  s.max_joint_speed = full.max_joint_speed;
  s.max_joint_accel = full.max_joint_accel;
  const RowMat path = straight_path(scene.start, scene.goal);
  const Belief fast = propagate(model, time_parameterize(path, model.tau(), full), 1.0, 0.01);
  const BeliefValidity vf = assess_validity(fast, s);
  const auto [fv, fa] = required_limit_fractions(vf, kCorrectionRoom, kMinLimitFraction);
  EXPECT_TRUE((fa.array() < 1.0).all());
  MotionLimits room = full;
  room.max_joint_speed = full.max_joint_speed.cwiseProduct(fv);
  room.max_joint_accel = full.max_joint_accel.cwiseProduct(fa);
  const Belief slow = propagate(model, time_parameterize(path, model.tau(), room), 1.0, 0.01);
  const BeliefValidity vs = assess_validity(slow, s);
  EXPECT_LT(vs.expected_clips, 0.1 * vf.expected_clips);
  EXPECT_TRUE((vs.peak_accel_fraction.array() <= fa.array() + 1e-6).all());
  // No limits, no clips; no abort bound, no aborts.
  TrackerSettings none;
  none.abort_deviation = std::numeric_limits<double>::infinity();
  const BeliefValidity v0 = assess_validity(fast, none);
  EXPECT_EQ(v0.clip_probability, 0.0);
  EXPECT_EQ(v0.abort_probability, 0.0);
}

TEST(Validity, PlannerLeavesRoomAndChecksInClosedLoop) {
  const PaperScene scene(0.0025, 0.05);
  PlanOptions o;
  o.candidates = 4;
  o.seed = 3;
  o.beta = 0.01;
  o.threads = 2;
  o.check_runs = 1000;
  o.keep_beliefs = true;
  const PlanResult p = plan(*scene.model, scene.start, scene.box, o);
  ASSERT_EQ(p.validity.size(), p.candidates.size());
  for (size_t i = 0; i < p.candidates.size(); ++i) {
    EXPECT_LE(p.accel_fraction.row(static_cast<Eigen::Index>(i)).maxCoeff(), kDefaultLimitFraction + 1e-12);
    EXPECT_LE(p.validity[i].peak_accel_fraction.maxCoeff(), kDefaultLimitFraction + 1e-6);
  }
  ASSERT_EQ(p.check.runs, 1000);
  ASSERT_FALSE(p.check.tries.empty());
  EXPECT_EQ(p.check.tries.back().runs, 1000);
  // The check's verdict is the rule's on its own numbers.
  EXPECT_EQ(p.check.agrees, prediction_agrees(p.check.predicted, p.check.success_rate, p.check.runs));
  EXPECT_TRUE(p.check.agrees) << p.check.summary;
  EXPECT_DOUBLE_EQ(p.check.predicted, p.probabilities[p.best]);
  // Deterministic: the same options, the same check.
  const PlanResult q = plan(*scene.model, scene.start, scene.box, o);
  EXPECT_EQ(q.check.successes, p.check.successes);
  EXPECT_EQ(q.best, p.best);
}

TEST(Agreement, TwoSidedOnThePrediction) {
  // docs/method.md s.15: the spread is the prediction's; both tails are treated alike.
  EXPECT_TRUE(prediction_agrees(0.968, 0.99, 200));    // 198 of 200 against 0.968
  EXPECT_TRUE(prediction_agrees(0.968, 0.946, 200));
  EXPECT_NEAR(agreement_tolerance(0.968, 200), 3 * std::sqrt(0.968 * 0.032 / 200), 1e-15);
  const double p = 0.9, tol = agreement_tolerance(p, 400);
  EXPECT_NEAR(tol, 3 * std::sqrt(p * (1 - p) / 400), 1e-15);
  EXPECT_TRUE(prediction_agrees(p, p + tol - 1e-12, 400));
  EXPECT_TRUE(prediction_agrees(p, p - tol + 1e-12, 400));
  EXPECT_FALSE(prediction_agrees(p, p + tol + 1e-9, 400));
  EXPECT_FALSE(prediction_agrees(p, p - tol - 1e-9, 400));
  // At the tails the one-point floor decides.
  EXPECT_DOUBLE_EQ(agreement_tolerance(0.9999, 1000000), 0.01);
  EXPECT_TRUE(prediction_agrees(0.0, 0.009, 1000));
  EXPECT_FALSE(prediction_agrees(0.0, 0.011, 1000));
  EXPECT_TRUE(prediction_agrees(1.0, 0.991, 1000));
  EXPECT_FALSE(prediction_agrees(1.0, 0.989, 1000));
  EXPECT_THROW(agreement_tolerance(1.5, 10), std::invalid_argument);
  EXPECT_THROW(prediction_agrees(0.5, -0.1, 10), std::invalid_argument);
}
