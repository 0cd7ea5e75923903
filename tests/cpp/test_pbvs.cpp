// The PBVS baseline: the ViSP law against its closed form and a finite-difference camera
// motion, noise-free convergence, the Monte Carlo against the linearised prediction,
// determinism across thread counts, speed limits and bad input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "vsplan/pbvs.hpp"
#include "vsplan/probability.hpp"
#include "paper_scene.hpp"

using namespace vsplan;

namespace {

using Scene = vsplan::test_support::PaperScene;

Vec3 theta_u(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

}  // namespace

TEST(PbvsLaw, CameraMovesAsTheClassicalPbvsLawSays) {
  // With s = (cd_t_c, theta-u(cd_R_c)) and s* = 0, L is block diagonal and L_w theta-u = theta-u,
  // so v_c = -lambda cd_R_c' cd_t_c and w_c = -lambda theta-u. Check the joint command by moving
  // the arm a tiny step and reading the camera's displacement from forward kinematics.
  Scene s;
  PbvsOptions o;
  o.adaptive_ratio = 1.0;
  o.gain = 0.7;
  o.max_joint_speed = Vec::Constant(6, 100.0);
  PbvsLaw law(*s.model, o);
  const Vec q = s.start;
  const Vec6 z = s.model->camera().measure(s.robot, q, s.bTo);
  Vec qd(6);
  bool conv = true;
  law.command(q, z, qd, &conv);
  EXPECT_FALSE(conv);

  const Mat4 bTc = s.robot.fk(q) * s.eTc;
  const Mat4 cdTc = (s.bTo * s.eTc).inverse() * bTc;   // the camera at the capture pose is bTo eTc
  const Mat3 cdRc = cdTc.topLeftCorner<3, 3>();
  const Vec3 v_expected = -o.gain * cdRc.transpose() * cdTc.topRightCorner<3, 1>();
  const Vec3 w_expected = -o.gain * theta_u(cdRc);

  const double dt = 1e-6;
  const Mat4 bTc_p = s.robot.fk(q + dt * qd) * s.eTc, bTc_m = s.robot.fk(q - dt * qd) * s.eTc;
  const Mat4 d = bTc_m.inverse() * bTc_p;   // camera displacement over 2 dt, in the camera frame
  const Vec3 v = d.topRightCorner<3, 1>() / (2 * dt);
  const Vec3 w = theta_u(d.topLeftCorner<3, 3>()) / (2 * dt);
  EXPECT_LT((v - v_expected).norm(), 1e-6 + 1e-4 * v_expected.norm()) << v.transpose() << " vs " << v_expected.transpose();
  EXPECT_LT((w - w_expected).norm(), 1e-6 + 1e-4 * w_expected.norm()) << w.transpose() << " vs " << w_expected.transpose();
}

TEST(PbvsLaw, DesiredMeasurementIsTheCapturePose) {
  Scene s;
  PbvsLaw law(*s.model, PbvsOptions());
  const Vec6 z = s.model->camera().measure(s.robot, s.goal, s.bTo);
  EXPECT_LT((law.z_desired() - z).norm(), 1e-9);
  Vec qd(6);
  bool conv = false;
  law.command(s.goal, z, qd, &conv);
  EXPECT_TRUE(conv);
  EXPECT_LT(qd.norm(), 1e-9);
}

TEST(Pbvs, NoiseFreeRunConvergesOnTheTarget) {
  Scene s;
  PbvsOptions o;
  o.noise = false;
  const Simulation sim = simulate_pbvs(*s.model, s.start, s.box, 2, 0, o, std::nullopt, 1);
  for (long r = 0; r < 2; ++r) {
    EXPECT_LT((sim.final_positions.row(r).transpose() - s.target()).norm(), 1e-4);
    EXPECT_LT(sim.steps_run[r], o.steps);   // stopped at convergence
    EXPECT_EQ(sim.diverged_runs[r], 0);
  }
  const PbvsPrediction p = predict_pbvs(*s.model, s.start, o);
  EXPECT_GE(p.converged_step, 0);
  EXPECT_EQ(p.converged_step, sim.steps_run[0]);
  EXPECT_LT((p.ee_mean.row(p.steps).transpose() - sim.final_positions.row(0).transpose()).norm(), 1e-12);
}

TEST(Pbvs, MonteCarloMatchesTheLinearisedPrediction) {
  Scene s;
  PbvsOptions o;
  o.steps = 150;
  const PbvsPrediction p = predict_pbvs(*s.model, s.start, o);
  const long runs = 800;
  const Simulation sim = simulate_pbvs(*s.model, s.start, s.box, runs, 4, o, std::nullopt, 2);
  ASSERT_EQ(sim.diverged, 0);
  const Mat3 cov = p.ee_cov_at(p.steps);
  const Vec3 mean = p.ee_mean.row(p.steps).transpose();
  // On average within 2 mm of the target.
  EXPECT_LT((sim.final_mean - s.target()).norm(), 2e-3);
  EXPECT_LT((mean - s.target()).norm(), 1e-4);
  for (int i = 0; i < 3; ++i) {
    // Variance estimate from n runs: relative standard error sqrt(2 / n) = 5 %.
    EXPECT_NEAR(sim.final_cov(i, i), cov(i, i), 0.2 * cov(i, i)) << i;
    EXPECT_NEAR(sim.final_mean[i], mean[i], 4 * std::sqrt(cov(i, i) / runs) + 2e-5) << i;
  }
  const double prob = success_probability(mean, cov, s.box, ProbabilityMethod::Exact);
  EXPECT_NEAR(sim.success_rate, prob, 3.5 * std::sqrt(prob * (1 - prob) / runs) + 0.01);
}

TEST(Pbvs, SameNumbersForAnyThreadCount) {
  Scene s;
  PbvsOptions o;
  o.steps = 40;
  const Simulation one = simulate_pbvs(*s.model, s.start, s.box, 37, 9, o, std::nullopt, 1, true);
  const Simulation two = simulate_pbvs(*s.model, s.start, s.box, 37, 9, o, std::nullopt, 2, true);
  EXPECT_TRUE((one.final_positions.array() == two.final_positions.array()).all());
  EXPECT_EQ(one.traces, two.traces);
}

TEST(Pbvs, JointSpeedLimitsHold) {
  Scene s;
  PbvsOptions o;
  o.steps = 50;
  o.max_joint_speed = Vec::Constant(6, 0.02);
  const PbvsPrediction p = predict_pbvs(*s.model, s.start, o);
  EXPECT_LE(p.qd.cwiseAbs().maxCoeff(), 0.02 + 1e-12);
  EXPECT_GT(p.qd.cwiseAbs().maxCoeff(), 0.019);   // the limit binds from this far away
}

TEST(Pbvs, BadInput) {
  Scene s;
  auto expect_named = [](auto&& call, const std::string& name) {
    try {
      call();
      ADD_FAILURE() << "expected std::invalid_argument naming " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  PbvsOptions o;
  expect_named([&] { simulate_pbvs(*s.model, s.start, s.box, 0, 0, o); }, "runs");
  o.gain = 0;
  expect_named([&] { simulate_pbvs(*s.model, s.start, s.box, 5, 0, o); }, "gain");
  o.gain = -1;
  expect_named([&] { predict_pbvs(*s.model, s.start, o); }, "gain");
  o = PbvsOptions();
  o.steps = 0;
  expect_named([&] { simulate_pbvs(*s.model, s.start, s.box, 5, 0, o); }, "steps");
  o = PbvsOptions();
  o.adaptive_ratio = 0.5;
  expect_named([&] { predict_pbvs(*s.model, s.start, o); }, "adaptive_ratio");
  o = PbvsOptions();
  o.max_joint_speed = Vec::Constant(5, 1.0);
  expect_named([&] { predict_pbvs(*s.model, s.start, o); }, "max_joint_speed");
  expect_named([&] { predict_pbvs(*s.model, Vec::Zero(5)); }, "q_start");
  Mat4 back = s.eTc;
  back.topLeftCorner<3, 3>() = Eigen::AngleAxisd(M_PI, Vec3::UnitX()).toRotationMatrix();
  const Model away(s.robot, EyeInHandCamera(back), s.bTo, s.sigma, 0.05);
  expect_named([&] { simulate_pbvs(away, s.start, s.box, 5); }, "q_start");
  expect_named([&] { predict_pbvs(away, s.start); }, "q_start");
}
