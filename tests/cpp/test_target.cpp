// An uncertain target (docs/method.md s.12): the prior's input checks, the target-motion
// Jacobian and the measurement's dependence on the target error against finite differences,
// the augmented LQG-MP against a Monte Carlo of the tracker that ships (the true target drawn
// from the prior each run), the plant's draws against the prior, and a zero prior giving the
// known target's numbers bit for bit.
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <cmath>

#include <Eigen/Geometry>
#include "paper_scene.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/plant.hpp"
#include "vsplan/simulate.hpp"
#include "vsplan/tracker.hpp"

namespace vsplan {
namespace {

using test_support::expect_invalid;
using test_support::PaperScene;

Vec3 rotation_vector(const Mat3& R) {
  const Eigen::AngleAxisd a(R);
  return a.angle() * a.axis();
}

Mat4 inverse_rigid(const Mat4& T) {
  Mat4 I = Mat4::Identity();
  I.topLeftCorner<3, 3>() = T.topLeftCorner<3, 3>().transpose();
  I.topRightCorner<3, 1>() = -(I.topLeftCorner<3, 3>() * T.topRightCorner<3, 1>());
  return I;
}

// The tool seen from the target moved by T(d), placed back at bTo: bTo (bTo T(d))^-1 bTe.
Mat4 relative_tool(const Mat4& bTe, const Mat4& bTo, const Vec6& d) {
  return bTo * inverse_rigid(bTo * target_offset_transform(d)) * bTe;
}

Vec6 prior() {
  Vec6 p;
  p << 0.003, 0.002, 0.004, 0.6 * M_PI / 180, 0.4 * M_PI / 180, 0.8 * M_PI / 180;
  return p;
}

TEST(Target, ModelRefusesABadPrior) {
  PaperScene s;
  Vec6 p = Vec6::Zero();
  p[2] = -0.001;
  expect_invalid([&] { Model(s.robot, EyeInHandCamera(s.eTc), s.bTo, s.sigma, 0.05, p); }, "target_prior_std");
  p[2] = std::nan("");
  expect_invalid([&] { Model(s.robot, EyeInHandCamera(s.eTc), s.bTo, s.sigma, 0.05, p); }, "target_prior_std");
  p[2] = std::numeric_limits<double>::infinity();
  expect_invalid([&] { s.model->with_target_prior(p); }, "target_prior_std");
  const Model m = s.model->with_target_prior(prior());
  EXPECT_TRUE(m.has_target_prior());
  EXPECT_EQ(m.state_size(), 12);
  EXPECT_FALSE(s.model->has_target_prior());
  EXPECT_EQ(s.model->state_size(), 6);
}

TEST(Target, MotionJacobianMatchesFiniteDifferences) {
  PaperScene s;
  const Mat4 bTe = s.robot.fk(s.start);   // the tool away from the target: the lever arm counts
  const Mat6 E = target_motion_jacobian(bTe, s.bTo);
  const double h = 1e-6;
  for (int i = 0; i < 6; ++i) {
    Vec6 d = Vec6::Zero();
    d[i] = h;
    const Mat4 Tp = relative_tool(bTe, s.bTo, d), Tm = relative_tool(bTe, s.bTo, -d);
    Vec6 fd;
    fd.head<3>() = (Tp.topRightCorner<3, 1>() - Tm.topRightCorner<3, 1>()) / (2 * h);
    // The rotation as a base-frame small angle: R' = exp([w]x) R.
    fd.tail<3>() = rotation_vector(Tp.topLeftCorner<3, 3>() * Tm.topLeftCorner<3, 3>().transpose()) / (2 * h);
    EXPECT_LT((fd - E.col(i)).cwiseAbs().maxCoeff(), 1e-7) << "column " << i << "\n" << fd.transpose() << "\n"
                                                           << E.col(i).transpose();
  }
}

TEST(Target, MeasurementJacobianInTheTargetErrorMatchesFiniteDifferences) {
  // dz/dd = A E, computed by handing E to the camera in place of the tool Jacobian (s.12),
  // against the camera's measurement of the moved target itself.
  PaperScene s;
  const EyeInHandCamera cam(s.eTc);
  const Vec q = 0.5 * (s.start + s.goal);
  const Mat4 bTe = s.robot.fk(q);
  Mat Jd = target_motion_jacobian(bTe, s.bTo);
  Mat Hd(6, 6);
  Eigen::Ref<Mat> Href(Hd);
  Vec6 z;
  Mat6 N;
  ASSERT_TRUE(cam.evaluate(bTe, Jd, s.bTo, z, &Href, &N));
  const double h = 1e-6;
  for (int i = 0; i < 6; ++i) {
    Vec6 d = Vec6::Zero();
    d[i] = h;
    const Vec6 zp = cam.measure(s.robot, q, s.bTo * target_offset_transform(d));
    const Vec6 zm = cam.measure(s.robot, q, s.bTo * target_offset_transform(-d));
    const Vec6 fd = (zp - zm) / (2 * h);
    EXPECT_LT((fd - Hd.col(i)).cwiseAbs().maxCoeff(), 1e-6) << "column " << i;
  }
}

TEST(Target, ZeroPriorGivesTheKnownTargetsNumbersBitForBit) {
  PaperScene s;
  const RowMat q = s.straight(60);
  const Model zero = s.model->with_target_prior(Vec6::Zero());
  const Belief a = propagate(*s.model, q), b = propagate(zero, q);
  EXPECT_EQ(b.state_size(), 6);
  EXPECT_EQ(a.R_buffer(), b.R_buffer());
  EXPECT_EQ(a.pose_cov_buffer(), b.pose_cov_buffer());
  TrackerSettings st;
  const Simulation ma = simulate(*s.model, q, s.box, 300, 7, st, 1), mb = simulate(zero, q, s.box, 300, 7, st, 1);
  EXPECT_EQ(ma.successes, mb.successes);
  EXPECT_EQ((ma.final_positions - mb.final_positions).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Target, AugmentedGainsHaveTheStatesShape) {
  PaperScene s;
  const Model m = s.model->with_target_prior(prior());
  const RowMat q = s.straight(40);
  const LqgGains g = compute_gains(m, q);
  EXPECT_TRUE(g.uncertain_target());
  EXPECT_EQ(g.state_size, 12);
  ASSERT_EQ(g.goal_shift.rows(), 6);
  ASSERT_EQ(g.goal_shift.cols(), 6);
  EXPECT_EQ(g.L[0].rows(), 6);
  EXPECT_EQ(g.L[0].cols(), 12);
  EXPECT_EQ(g.K[5].rows(), 12);
  EXPECT_EQ(g.H[5].cols(), 12);
  EXPECT_EQ(g.P0.rows(), 12);
  EXPECT_NEAR(g.P0(8, 8), prior()[2] * prior()[2], 1e-18);
  // The goal shift keeps the tool on the moved target at the capture: J Gamma = -E.
  Mat4 T;
  Mat J(6, 6);
  s.robot.fk_jacobian(q.row(40).transpose(), T, J);
  const Mat6 E = target_motion_jacobian(T, s.bTo);
  EXPECT_LT((J * g.goal_shift + E).cwiseAbs().maxCoeff(), 1e-10);
  // At t = 0 the tool's pose spread relative to the true target adds the prior: J P0 J' + E D E'.
  const Belief b = propagate(m, q);
  s.robot.fk_jacobian(q.row(0).transpose(), T, J);
  const Mat6 E0 = target_motion_jacobian(T, s.bTo);
  const Mat3 expect = (J * s.model->motion_cov() * J.transpose() +
                       E0 * prior().array().square().matrix().asDiagonal() * E0.transpose())
                          .topLeftCorner<3, 3>();
  EXPECT_LT((b.ee_cov(0) - expect).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(b.R(3).rows(), 24);
  EXPECT_EQ(b.state_cov(3).rows(), 6);
}

TEST(Target, PlantDrawsTheTrueTargetFromThePrior) {
  PaperScene s;
  const Model m = s.model->with_target_prior(prior());
  GaussianPlant plant(m);
  const int runs = 4000;
  Eigen::Matrix<double, Eigen::Dynamic, 6> d(runs, 6);
  for (int r = 0; r < runs; ++r) {
    plant.start(s.start, Mat(), 3, r);
    const Mat4 D = inverse_rigid(s.bTo) * plant.target();   // T(d)
    d.row(r).head<3>() = D.topRightCorner<3, 1>().transpose();
    d.row(r).tail<3>() = rotation_vector(D.topLeftCorner<3, 3>()).transpose();
  }
  for (int i = 0; i < 6; ++i) {
    const double mean = d.col(i).mean();
    const double sd = std::sqrt((d.col(i).array() - mean).square().sum() / (runs - 1));
    EXPECT_LT(std::abs(mean), 4 * prior()[i] / std::sqrt(runs)) << i;
    EXPECT_NEAR(sd / prior()[i], 1.0, 0.05) << i;   // 5 % = 4.5 standard errors of an std estimate
  }
  // A fixed offset replaces the draw.
  Mat4 off = target_offset_transform(prior());
  plant.set_target_offset(off);
  plant.start(s.start, Mat(), 3, 1);
  EXPECT_LT((plant.target() - s.bTo * off).cwiseAbs().maxCoeff(), 1e-15);
  Mat4 bad = off;
  bad(0, 0) = 2;
  expect_invalid([&] { plant.set_target_offset(bad); }, "target_offset");
}

TEST(Target, AugmentedPredictionMatchesTheMonteCarloOfTheTracker) {
  // The final tool pose relative to the true target: LQG-MP's covariance and success
  // probability against runs of the shipped tracker on a plant that draws the target.
  PaperScene s;
  const Model m = s.model->with_target_prior(prior());
  const RowMat q = s.straight(80);
  const Belief b = propagate(m, q);
  TrackerSettings st;
  st.gate_threshold = std::numeric_limits<double>::infinity();
  st.abort_deviation = std::numeric_limits<double>::infinity();
  const long runs = 6000;
  const Simulation sim = simulate(m, b, s.box, runs, 11, st, 0);
  ASSERT_EQ(sim.aborted, 0);
  const Mat3 pred = b.ee_cov(80);
  const Vec3 mean_pred = b.ee_mean(80);
  for (int i = 0; i < 3; ++i) {
    // The std of a variance estimate is sqrt(2 / runs) of it: 5 of them, 9 %.
    EXPECT_NEAR(sim.final_cov(i, i) / pred(i, i), 1.0, 0.09) << i;
    EXPECT_LT(std::abs(sim.final_mean[i] - mean_pred[i]), 4 * std::sqrt(pred(i, i) / runs)) << i;
  }
  const double p = success_probability(b, s.box, ProbabilityMethod::Exact);
  EXPECT_TRUE(prediction_agrees(p, sim.success_rate, runs)) << p << " vs " << sim.success_rate;
  // The target-blind tracker (no prior) in the same world: its own prediction ignores the
  // target's error and is far too confident.
  const Belief blind = propagate(*s.model, q);
  const Tracker blind_tracker(*s.model, blind, st);
  const Simulation sim_blind = simulate(blind_tracker, GaussianPlant(m), s.box, runs, 11, 0);
  const double p_blind = success_probability(blind, s.box, ProbabilityMethod::Exact);
  std::printf("augmented: predicted %.4f, simulated %.4f; blind: predicted %.4f, simulated %.4f\n", p,
              sim.success_rate, p_blind, sim_blind.success_rate);
  EXPECT_FALSE(prediction_agrees(p_blind, sim_blind.success_rate, runs));
}

TEST(Target, TrackerFollowsAnOffsetTarget) {
  // Noise off, the true target 4 mm and 1 degree away from the believed one: the augmented
  // tracker moves the arm onto the true target; its estimate of the offset approaches it.
  PaperScene s;
  const Model m = s.model->with_target_prior(prior());
  const RowMat q = s.straight(100);
  Vec6 dtrue;
  dtrue << 0.004, -0.003, 0.002, 1.0 * M_PI / 180, -0.5 * M_PI / 180, 0.3 * M_PI / 180;
  GaussianPlant plant(m, false, false);
  plant.set_target_offset(target_offset_transform(dtrue));
  TrackerSettings st;
  const Tracker tr(m, q, st);
  EXPECT_EQ(tr.state_size(), 12);
  TrackerState state = tr.make_state();
  plant.start(q.row(0).transpose(), Mat(), 0, 0);
  const CaptureOutcome o = relative_to_true_target(run_capture(tr, state, plant, nullptr), plant.target(), s.bTo);
  ASSERT_FALSE(o.aborted);
  EXPECT_LT((o.final_position - s.target()).norm(), 2e-4);
  EXPECT_LT((tr.estimated_target_offset(state) - dtrue).head<3>().norm(), 2e-3);
  // The known-target tracker, blind to the offset, in the same world.
  GaussianPlant plant2(*s.model, false, false);
  plant2.set_target_offset(target_offset_transform(dtrue));
  const Tracker blind(*s.model, q, st);
  TrackerState s2 = blind.make_state();
  plant2.start(q.row(0).transpose(), Mat(), 0, 0);
  const CaptureOutcome o2 = relative_to_true_target(run_capture(blind, s2, plant2, nullptr), plant2.target(), s.bTo);
  // Its filter takes the offset for joint errors its small P0 rules out: the gate rejects the
  // measurements and it ends millimetres off (5.4 mm here).
  EXPECT_GT(s2.rejected, 50);
  EXPECT_GT((o2.final_position - s.target()).norm(), 3e-3);
}

}  // namespace
}  // namespace vsplan
