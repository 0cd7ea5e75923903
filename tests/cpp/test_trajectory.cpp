// Time parameterisation (trajectory.hpp) against closed-form trapezoid durations and the
// limits checked on the sampled rows.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "vsplan/trajectory.hpp"

#include "vsplan/controller.hpp"
#include "expect_invalid.hpp"
#include "paper_scene.hpp"

using namespace vsplan;

namespace {

RowMat rows(std::initializer_list<std::initializer_list<double>> r) {
  RowMat m(r.size(), r.begin()->size());
  int i = 0;
  for (const auto& row : r) {
    int j = 0;
    for (double v : row) m(i, j++) = v;
    ++i;
  }
  return m;
}

// Distance of q from the polyline through the waypoints.
double distance_to_path(const RowMat& w, const Vec& q) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i + 1 < w.rows(); ++i) {
    const Vec a = w.row(i).transpose(), b = w.row(i + 1).transpose();
    const Vec ab = b - a;
    const double t = ab.squaredNorm() > 0 ? std::clamp((q - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
    best = std::min(best, (a + t * ab - q).norm());
  }
  return best;
}

void expect_within_limits(const RowMat& q, double tau, const MotionLimits& lim) {
  for (Eigen::Index t = 0; t + 1 < q.rows(); ++t)
    for (Eigen::Index j = 0; j < q.cols(); ++j) {
      EXPECT_LE(std::abs(q(t + 1, j) - q(t, j)), lim.max_joint_speed[j] * tau * (1 + 1e-12) + 1e-15) << t << " " << j;
      if (t >= 1 && lim.max_joint_accel.size())
        EXPECT_LE(std::abs(q(t + 1, j) - 2 * q(t, j) + q(t - 1, j)), lim.max_joint_accel[j] * tau * tau * (1 + 1e-9) + 1e-15)
            << t << " " << j;
    }
}

}  // namespace

TEST(Trajectory, TrapezoidDurationMatchesClosedForm) {
  // 1 rad at 0.5 rad/s, 1 rad/s^2: 0.5 s accelerating, 1.5 s cruising, 0.5 s braking.
  const MotionLimits lim = MotionLimits::uniform(1, 0.5, 1.0);
  EXPECT_NEAR(path_duration(rows({{0.0}, {1.0}}), lim), 2.5, 1e-12);
  // 0.1 rad never reaches the cruise speed: triangle of 2 sqrt(d / a).
  EXPECT_NEAR(path_duration(rows({{0.0}, {0.1}}), lim), 2 * std::sqrt(0.1), 1e-12);
  // Velocity only: d / v.
  MotionLimits v_only = lim;
  v_only.max_joint_accel = Vec();
  EXPECT_NEAR(path_duration(rows({{0.0}, {-1.0}}), v_only), 2.0, 1e-12);
}

TEST(Trajectory, SlowestJointSetsTheSegmentTime) {
  MotionLimits lim;
  lim.max_joint_speed = (Vec(3) << 1.0, 0.2, 1.0).finished();
  lim.max_joint_accel = Vec::Constant(3, std::numeric_limits<double>::infinity());
  // Joint 1 moves 0.4 rad at 0.2 rad/s (2 s); joint 0 moves 1 rad at 1 rad/s (1 s).
  EXPECT_NEAR(path_duration(rows({{0, 0, 0}, {1.0, 0.4, 0.0}}), lim), 2.0, 1e-12);
  // Two segments add, a repeated waypoint adds nothing.
  EXPECT_NEAR(path_duration(rows({{0, 0, 0}, {1.0, 0.4, 0.0}, {1.0, 0.4, 0.0}, {1.0, 0.4, 0.5}}), lim), 2.5, 1e-12);
}

TEST(Trajectory, RowsArePeriodsApartOnThePathWithinTheLimits) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.5, 1.5), lim_u(0.2, 1.0);
  for (int trial = 0; trial < 30; ++trial) {
    const int dof = 6, k = 2 + trial % 4;
    RowMat w(k, dof);
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < dof; ++j) w(i, j) = u(rng);
    MotionLimits lim;
    lim.max_joint_speed = Vec(dof);
    lim.max_joint_accel = Vec(dof);
    for (int j = 0; j < dof; ++j) {
      lim.max_joint_speed[j] = lim_u(rng);
      lim.max_joint_accel[j] = 2 * lim_u(rng);
    }
    const double tau = trial % 2 ? 0.05 : 0.013;
    const RowMat q = time_parameterize(w, tau, lim);
    const double T = path_duration(w, lim);
    EXPECT_EQ(q.rows(), static_cast<Eigen::Index>(std::ceil(T / tau - 1e-9)) + 1);
    EXPECT_TRUE(q.row(0) == w.row(0));
    EXPECT_TRUE(q.row(q.rows() - 1) == w.row(k - 1));
    expect_within_limits(q, tau, lim);
    for (Eigen::Index t = 0; t < q.rows(); ++t) EXPECT_LT(distance_to_path(w, q.row(t).transpose()), 1e-12);
    // The profile is time-optimal per segment: some joint runs at its speed limit somewhere
    // unless a segment is too short to reach it; the total time is never shorter than the
    // slowest joint's distance over its speed.
    double lower = 0;
    for (int i = 1; i < k; ++i) {
      double s = 0;
      for (int j = 0; j < dof; ++j) s = std::max(s, std::abs(w(i, j) - w(i - 1, j)) / lim.max_joint_speed[j]);
      lower += s;
    }
    EXPECT_GE(T, lower - 1e-12);
  }
}

TEST(Trajectory, ZeroLengthPathGivesTwoEqualRows) {
  const RowMat q = time_parameterize(rows({{0.3, 0.2}, {0.3, 0.2}}), 0.05, MotionLimits::uniform(2, 1.0, 1.0));
  ASSERT_EQ(q.rows(), 2);
  EXPECT_TRUE(q.row(0) == q.row(1));
}

TEST(Trajectory, NominalControlsAreForwardDifferences) {
  const RowMat q = rows({{0.0, 1.0}, {0.1, 0.9}, {0.3, 0.9}});
  const RowMat u = nominal_controls(q, 0.1);
  EXPECT_NEAR(u(0, 0), 1.0, 1e-12);
  EXPECT_NEAR(u(0, 1), -1.0, 1e-12);
  EXPECT_NEAR(u(1, 0), 2.0, 1e-12);
  EXPECT_EQ(u.row(2).norm(), 0.0);
}

TEST(Trajectory, ResampleIsEquallySpacedInArcLength) {
  const RowMat w = rows({{0.0, 0.0}, {3.0, 0.0}, {3.0, 1.0}});  // length 4
  const RowMat r = resample_path(w, 5);
  ASSERT_EQ(r.rows(), 5);
  for (int i = 1; i < 5; ++i) EXPECT_NEAR((r.row(i) - r.row(i - 1)).norm(), 1.0, 1e-12) << i;
  EXPECT_NEAR(r(3, 0), 3.0, 1e-12);
  EXPECT_NEAR(path_length(w), 4.0, 1e-12);
}

TEST(Trajectory, BadInputNamesTheArgument) {
  const RowMat w = rows({{0.0, 0.0}, {1.0, 1.0}});
  const MotionLimits lim = MotionLimits::uniform(2, 1.0, 1.0);
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([&] { time_parameterize(w, 0.0, lim); }).find("tau"), std::string::npos);
  EXPECT_NE(message([&] { time_parameterize(w, 0.05, MotionLimits::uniform(3, 1.0, 1.0)); }).find("max_joint_speed"),
            std::string::npos);
  EXPECT_NE(message([&] { time_parameterize(w, 0.05, MotionLimits::uniform(2, 0.0, 1.0)); }).find("max_joint_speed"),
            std::string::npos);
  EXPECT_NE(message([&] { time_parameterize(w, 0.05, MotionLimits::uniform(2, 1.0, -1.0)); }).find("max_joint_accel"),
            std::string::npos);
  RowMat bad = w;
  bad(1, 0) = std::nan("");
  EXPECT_NE(message([&] { time_parameterize(bad, 0.05, lim); }).find("waypoints"), std::string::npos);
}

// ---------------------------------------------------------------- check_trajectory_limits

namespace {

std::string limit_error(const Robot& robot, const RowMat& q, double tau, const MotionLimits* lim) {
  try {
    check_trajectory_limits(robot, q, tau, lim);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(TrajectoryLimits, NamesTheRowTheJointAndTheLimit) {
  const test_support::PaperScene s;
  const double tau = 0.01, deg = M_PI / 180;
  MotionLimits lim = MotionLimits::uniform(6, 30 * deg, 90 * deg);
  const RowMat q = time_parameterize(straight_path(s.start, s.goal), tau, lim);
  EXPECT_EQ(limit_error(s.robot, q, tau, &lim), "");
  EXPECT_EQ(limit_error(s.robot, q, tau, nullptr), "");

  // A wrist joint 2 pi beyond its limit.
  RowMat beyond = q;
  beyond(4, 3) = s.robot.joint_limits()(3, 1) + 2 * M_PI;
  const std::string e1 = limit_error(s.robot, beyond, tau, nullptr);
  EXPECT_NE(e1.find("q_traj: row 4, joint 4: position"), std::string::npos) << e1;
  EXPECT_NE(e1.find("outside the joint limits"), std::string::npos) << e1;

  // A last row at 6600 deg/s against 30 deg/s.
  RowMat jump(q.rows() + 1, 6);
  jump.topRows(q.rows()) = q;
  jump.row(q.rows()) = q.row(q.rows() - 1);
  jump(q.rows(), 5) -= 6600 * deg * tau;
  const std::string e2 = limit_error(s.robot, jump, tau, &lim);
  EXPECT_NE(e2.find("row " + std::to_string(q.rows()) + ", joint 6: speed"), std::string::npos) << e2;
  EXPECT_NE(e2.find("6600 deg/s against 30 deg/s"), std::string::npos) << e2;
  EXPECT_NE(e2.find("max_joint_speed"), std::string::npos) << e2;
  EXPECT_EQ(limit_error(s.robot, jump, tau, nullptr), "");   // no speed limit given: joint limits only

  // An abrupt reversal: the acceleration limit.
  RowMat rev = q;
  const Eigen::Index k = q.rows() / 2;
  for (Eigen::Index t = k; t < q.rows(); ++t) rev(t, 1) = 2 * q(k - 1, 1) - q(t, 1);
  const std::string e3 = limit_error(s.robot, rev, tau, &lim);
  EXPECT_NE(e3.find("row " + std::to_string(k - 1) + ", joint 2: acceleration"), std::string::npos) << e3;

  test_support::expect_invalid([&] { check_trajectory_limits(s.robot, q.leftCols(5), tau); }, "q_traj");
  test_support::expect_invalid([&] { check_trajectory_limits(s.robot, q, -1.0); }, "tau");
}

TEST(TrajectoryLimits, ACaptureControllerIsNeverBuiltOnSuchATrajectory) {
  const test_support::PaperScene s;
  const double tau = s.model->tau(), deg = M_PI / 180;
  MotionLimits lim = MotionLimits::uniform(6, 30 * deg, 90 * deg);
  const RowMat q = time_parameterize(straight_path(s.start, s.goal), tau, lim);
  RowMat jump(q.rows() + 1, 6);
  jump.topRows(q.rows()) = q;
  jump.row(q.rows()) = q.row(q.rows() - 1);
  jump(q.rows(), 5) += 100 * deg;
  ControllerOptions o;
  o.max_joint_speed = lim.max_joint_speed;
  o.max_joint_accel = lim.max_joint_accel;
  EXPECT_NO_THROW(CaptureController(*s.model, q, o));
  test_support::expect_invalid([&] { CaptureController(*s.model, jump, o); }, "max_joint_speed");
  RowMat beyond = q;
  beyond(2, 4) += 4 * M_PI;
  test_support::expect_invalid([&] { CaptureController(*s.model, beyond); }, "joint limits");
  o.check_limits = false;   // analysis only
  EXPECT_NO_THROW(CaptureController(*s.model, jump, o));
}
