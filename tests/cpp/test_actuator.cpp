// Lagged actuators (docs/method.md s.20): the discrete coefficients against a fine-step
// integration of the continuous model; the gains against a dense Riccati recursion; LQG-MP's
// joint and tool covariances against a Monte Carlo of Tracker x GaussianPlant with the same
// actuator; the tracker and the plant agree with each other without noise; the planner holds the
// goal; bad input is named.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>

#include "expect_invalid.hpp"
#include "paper_scene.hpp"
#include "vsplan/actuator.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/pbvs.hpp"
#include "vsplan/planner.hpp"
#include "vsplan/plant.hpp"
#include "vsplan/simulate.hpp"
#include "vsplan/tracker.hpp"
#include "vsplan/trajectory.hpp"
#include "vsplan/validity.hpp"

using namespace vsplan;
using vsplan::test_support::PaperScene;

namespace {

// One period of the continuous model by 20000 Euler substeps (an independent computation).
void fine_step(ActuatorKind kind, double T, double tau, double& q, double& s, double u) {
  const int n = 20000;
  const double h = tau / n;
  if (kind == ActuatorKind::kPositionServo) {
    s += tau * u;   // the target moves at the start of the period (servoj style)
    for (int k = 0; k < n; ++k) q += h * (s - q) / T;
  } else {
    for (int k = 0; k < n; ++k) {
      q += h * s;
      s += h * (u - s) / T;
    }
  }
}

Model lagged(const PaperScene& p, ActuatorKind kind, double T) {
  return p.model->with_actuator(Actuator(kind, Vec::Constant(1, T)));
}

}  // namespace

TEST(Actuator, CoefficientsMatchAFineIntegration) {
  for (ActuatorKind kind : {ActuatorKind::kPositionServo, ActuatorKind::kVelocityLag}) {
    for (double T : {0.005, 0.057, 0.3}) {
      const double tau = 0.05;
      const ActuatorStep c = Actuator(kind, Vec::Constant(1, T)).step(1, tau);
      double q = 0.3, s = kind == ActuatorKind::kPositionServo ? 0.1 : -0.2;
      const double u = 0.7;
      const double q1 = c.a11[0] * q + c.a12[0] * s + c.b1[0] * u, s1 = c.a22[0] * s + c.b2[0] * u;
      fine_step(kind, T, tau, q, s, u);
      EXPECT_NEAR(q1, q, 1e-5) << actuator_kind_name(kind) << " T " << T;
      EXPECT_NEAR(s1, s, 1e-5) << actuator_kind_name(kind) << " T " << T;
    }
  }
  const ActuatorStep i = Actuator().step(2, 0.05);
  EXPECT_EQ(i.a11[0], 1.0);
  EXPECT_EQ(i.b1[1], 0.05);
}

TEST(Actuator, NominalFollowsTheCommandsAndSettles) {
  PaperScene p;
  const RowMat cmd = hold_at_goal(p.straight(40), 30);
  const Actuator a(ActuatorKind::kPositionServo, Vec::Constant(1, 0.06));
  const RowMat x = actuator_nominal(a, 0.05, cmd);
  ASSERT_EQ(x.cols(), 12);
  EXPECT_TRUE(x.row(0).head(6).isApprox(cmd.row(0)));
  // Behind the commanded path while it moves, on the goal after the hold.
  EXPECT_GT((x.row(20).head(6) - cmd.row(20)).norm(), 1e-4);
  EXPECT_LT((x.row(x.rows() - 1).head(6) - cmd.row(cmd.rows() - 1)).norm(), 1e-9);
  const RowMat v = actuator_nominal(Actuator(ActuatorKind::kVelocityLag, Vec::Constant(1, 0.02)), 0.05, cmd);
  EXPECT_LT((v.row(v.rows() - 1).head(6) - cmd.row(cmd.rows() - 1)).norm(), 1e-9);
  EXPECT_LT(v.row(v.rows() - 1).tail(6).norm(), 1e-12);
}

TEST(Actuator, GainsAreTheDenseRiccatiRecursion) {
  PaperScene p;
  const Model m = lagged(p, ActuatorKind::kPositionServo, 0.06);
  const RowMat q = hold_at_goal(p.straight(30), 10);
  const double alpha = 2.0, beta = 0.5;
  const LqgGains g = compute_gains(m, q, alpha, beta);
  ASSERT_TRUE(g.lagged());
  ASSERT_EQ(g.state_size, 12);
  Mat A, B;
  actuator_matrices(m.actuator(), 6, m.tau(), 12, A, B);
  Mat C = Mat::Zero(12, 12);
  C.topLeftCorner(6, 6) = alpha * Mat::Identity(6, 6);
  Mat S = C;
  for (int t = g.steps - 1; t >= 0; --t) {
    const Mat G = B.transpose() * S * B + beta * Mat::Identity(6, 6);
    const Mat L = -G.ldlt().solve(B.transpose() * S * A);
    EXPECT_LT((L - g.L[t]).cwiseAbs().maxCoeff(), 1e-9 * (1 + L.cwiseAbs().maxCoeff())) << "step " << t;
    S = C + A.transpose() * S * (A + B * L);
  }
}

TEST(Actuator, NoiseFreeTrackerAndPlantStayOnTheNominal) {
  PaperScene p;
  for (ActuatorKind kind : {ActuatorKind::kPositionServo, ActuatorKind::kVelocityLag}) {
    const Model m = lagged(p, kind, kind == ActuatorKind::kPositionServo ? 0.06 : 0.02);
    const RowMat q = hold_at_goal(p.straight(40), 10);
    TrackerSettings s;
    s.check_limits = false;
    const Tracker tr(m, q, s);
    GaussianPlant plant(m, false, false);
    TrackerState st = tr.make_state();
    plant.start(q.row(0).transpose(), Mat(), 1, 0);
    const RowMat& nom = tr.nominal_joints();
    EXPECT_TRUE(tr.nominal().isApprox(q));
    for (int t = 0; t < tr.steps(); ++t) {
      EXPECT_LT((plant.joints() - nom.row(t).transpose()).cwiseAbs().maxCoeff(), 1e-9) << t;
      Vec6 z;
      const bool have = plant.measure(z);
      const Vec u = tr.step(st, have ? z.data() : nullptr);
      EXPECT_LT(st.xt.cwiseAbs().maxCoeff(), 1e-7) << "step " << t;
      plant.apply(u);
    }
    EXPECT_LT((plant.joints() - q.row(q.rows() - 1).transpose()).cwiseAbs().maxCoeff(), 1e-4);
  }
}

// LQG-MP's final joint and tool covariances against the closed loop (docs/method.md s.20).
TEST(Actuator, BeliefMatchesMonteCarlo) {
  PaperScene p;
  for (ActuatorKind kind : {ActuatorKind::kPositionServo, ActuatorKind::kVelocityLag}) {
    const Model m = lagged(p, kind, kind == ActuatorKind::kPositionServo ? 0.08 : 0.03);
    const RowMat q = hold_at_goal(p.straight(40), 12);
    const Belief b = propagate(m, q);
    ASSERT_EQ(b.joint_state_size(), 12);
    TrackerSettings s;
    s.check_limits = false;
    s.gate_threshold = std::numeric_limits<double>::infinity();
    s.abort_deviation = std::numeric_limits<double>::infinity();
    MonteCarloOptions o;
    o.kept_runs = -1;
    const long runs = 6000;
    const Simulation sim = simulate(m, b, p.box, runs, 7, s, 2, o);
    Mat P(runs, 3);
    for (long r = 0; r < runs; ++r) P.row(r) = sim.final_positions.row(r);
    const Vec3 mean = P.colwise().mean();
    const Mat D = P.rowwise() - mean.transpose();
    const Mat3 cov = D.transpose() * D / double(runs - 1);
    const Mat3 pred = b.ee_cov(b.steps());
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(std::sqrt(cov(i, i)), std::sqrt(pred(i, i)), 0.06 * std::sqrt(pred(i, i)))
          << actuator_kind_name(kind) << " axis " << i;
      EXPECT_NEAR(mean[i], b.ee_mean(b.steps())[i], 4 * std::sqrt(pred(i, i) / runs) + 1e-7);
    }
    const double p_pred = success_probability(b, p.box, ProbabilityMethod::Exact, b.steps());
    EXPECT_TRUE(prediction_agrees(p_pred, sim.success_rate, runs))
        << actuator_kind_name(kind) << ": predicted " << p_pred << ", simulated " << sim.success_rate;
  }
}

// With the integrator in the model, a servo arm ends biased; with the servo in the model, not.
TEST(Actuator, TheIntegratorModelIsBiasedOnAServoArm) {
  PaperScene p;
  const Model servo = lagged(p, ActuatorKind::kPositionServo, 0.06);
  const RowMat q = hold_at_goal(p.straight(40), 12);
  TrackerSettings s;
  s.check_limits = false;
  // The integrator's tracker on the servo's world, without noise.
  const Tracker wrong(*p.model, q, s);
  GaussianPlant plant(servo, false, false);
  TrackerState st = wrong.make_state();
  plant.start(q.row(0).transpose(), Mat(), 1, 0);
  while (!wrong.finished(st)) {
    Vec6 z;
    const bool have = plant.measure(z);
    plant.apply(wrong.step(st, have ? z.data() : nullptr));
  }
  const double bias_wrong = (plant.joints() - q.row(q.rows() - 1).transpose()).norm();
  EXPECT_GT(bias_wrong, 1e-4);   // rad: the corrections of the lag are still in the targets
}

TEST(Actuator, PlannerHoldsTheGoalAndChecks) {
  PaperScene p(0.004);
  const Model m = lagged(p, ActuatorKind::kPositionServo, 0.06);
  PlanOptions o;
  o.candidates = 2;
  o.seed = 3;
  o.max_iterations = 300;
  o.q_goals.push_back(p.goal);
  o.check_runs = 2000;
  const PlanResult r = plan(m, p.start, p.box, o);
  EXPECT_EQ(r.hold_steps, static_cast<int>(std::ceil(5 * 0.06 / 0.05 - 1e-9)));
  const RowMat& c = r.candidates[r.best];
  for (int k = 1; k <= r.hold_steps; ++k) EXPECT_TRUE(c.row(c.rows() - k).isApprox(c.row(c.rows() - 1)));
  EXPECT_TRUE(r.check.agrees) << r.check.summary;
  PlanOptions none = o;
  none.hold_s = 0;
  none.check_runs = 0;
  EXPECT_EQ(plan(m, p.start, p.box, none).hold_steps, 0);
  PlanOptions bad = none;
  bad.hold_s = std::numeric_limits<double>::quiet_NaN();
  vsplan::test_support::expect_invalid([&] { (void)plan(m, p.start, p.box, bad); }, "hold_s");
}

TEST(Actuator, BadInputIsNamed) {
  vsplan::test_support::expect_invalid([&] { (void)Actuator(ActuatorKind::kPositionServo, Vec()).validate(6); }, "time constants");
  vsplan::test_support::expect_invalid([&] { (void)Actuator(ActuatorKind::kPositionServo, Vec::Constant(1, -1.0)).validate(6); }, "> 0");
  vsplan::test_support::expect_invalid([&] { (void)Actuator(ActuatorKind::kVelocityLag, Vec::Constant(3, 0.1)).validate(6); }, "1 or 6");
  vsplan::test_support::expect_invalid([&] { (void)Actuator(ActuatorKind::kIntegrator, Vec::Constant(1, 0.1)).validate(6); }, "no time constants");
  vsplan::test_support::expect_invalid([&] { (void)parse_actuator_kind("servo"); }, "position_servo");
  PaperScene p;
  vsplan::test_support::expect_invalid([&] { (void)p.model->with_actuator(Actuator(ActuatorKind::kVelocityLag, Vec())); }, "time constants");
}

// The PBVS baseline's linearised prediction with a servo against its Monte Carlo (s.13, s.20).
TEST(Actuator, PbvsPredictionOnAServoArm) {
  PaperScene p(0.004);
  const Model m = lagged(p, ActuatorKind::kPositionServo, 0.06);
  PbvsOptions o;
  o.steps = 150;
  const PbvsPrediction pr = predict_pbvs(m, p.start, o);
  const long runs = 2000;
  const Simulation sim = simulate_pbvs(m, p.start, p.box, runs, 4, o, std::nullopt, 2);
  ASSERT_EQ(sim.diverged, 0);
  const Mat3 cov = pr.ee_cov_at(pr.steps);
  const Vec3 mean = pr.ee_mean.row(pr.steps).transpose();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(sim.final_cov(i, i), cov(i, i), 0.15 * cov(i, i)) << i;
    EXPECT_NEAR(sim.final_mean[i], mean[i], 4 * std::sqrt(cov(i, i) / runs) + 2e-5) << i;
  }
}
