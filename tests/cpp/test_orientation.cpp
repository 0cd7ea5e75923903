// The orientation tolerance (docs/method.md s.11): the pose box's input checks and pose test,
// the n-D sequential truncation against the 3-D one and against the exact 6-D box probability,
// and the belief's pose statistics (their blocks, their frame, and the 6-D success probability
// with loose limits equal to the 3-D one).
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>

#include "paper_scene.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/probability.hpp"

namespace vsplan {
namespace {

using test_support::expect_invalid;
constexpr double kDeg = M_PI / 180.0;

Mat3 rot(double angle, const Vec3& axis) { return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix(); }

Mat4 pose(const Mat3& R, const Vec3& p) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = p;
  return T;
}

TEST(Orientation, BoxRefusesBadAnglesAndFrames) {
  const Vec3 c = Vec3::Zero(), h = Vec3::Constant(0.0025);
  expect_invalid([&] { ToleranceBox(c, h, Vec3(0.1, 0.0, 0.1)); }, "half_angle");
  expect_invalid([&] { ToleranceBox(c, h, Vec3(0.1, -0.1, 0.1)); }, "half_angle");
  expect_invalid([&] { ToleranceBox(c, h, Vec3(0.1, std::nan(""), 0.1)); }, "half_angle");
  expect_invalid([&] { ToleranceBox(c, h, Vec3(0.1, 0.1, std::numeric_limits<double>::infinity())); }, "half_angle");
  Mat3 skewed = Mat3::Identity();
  skewed(0, 1) = 0.1;
  expect_invalid([&] { ToleranceBox(c, h, Vec3::Constant(0.1), skewed); }, "orientation");
  Mat3 mirror = Mat3::Identity();
  mirror(2, 2) = -1;
  expect_invalid([&] { ToleranceBox(c, h, Vec3::Constant(0.1), mirror); }, "orientation");
  Mat3 nan = Mat3::Identity();
  nan(1, 1) = std::nan("");
  expect_invalid([&] { ToleranceBox(c, h, Vec3::Constant(0.1), nan); }, "orientation");
  // No angles: a position box, whatever the orientation.
  const ToleranceBox b(c, h, std::nullopt, rot(0.3, Vec3(1, 2, 3)));
  EXPECT_FALSE(b.has_angles());
  EXPECT_EQ(b.dimension(), 3);
}

TEST(Orientation, PoseTestUsesTheRotationErrorAboutTheBoxAxes) {
  const Vec3 c(0.4, -0.1, 0.3), h(0.002, 0.003, 0.004);
  const Vec3 a(2 * kDeg, 3 * kDeg, 4 * kDeg);
  const Mat3 O = rot(0.7, Vec3(0.3, -1.0, 0.5));
  const ToleranceBox box(c, h, a, O);
  EXPECT_EQ(box.dimension(), 6);
  for (int axis = 0; axis < 3; ++axis) {
    const Vec3 u = Vec3::Unit(axis);
    // A rotation about the box's own axis `axis`: R = O exp(theta u) has error theta u.
    EXPECT_TRUE(box.contains(pose(O * rot(0.95 * a[axis], u), c)));
    EXPECT_TRUE(box.contains(pose(O * rot(-0.95 * a[axis], u), c)));
    EXPECT_FALSE(box.contains(pose(O * rot(1.05 * a[axis], u), c)));
    EXPECT_NEAR((box.rotation_error(O * rot(0.5 * a[axis], u)) - 0.5 * a[axis] * u).norm(), 0.0, 1e-12);
    // The same angle about the base axis is another error when O is not the identity.
    const Vec3 e = box.rotation_error(rot(0.5 * a[axis], u) * O);
    EXPECT_NEAR((e - 0.5 * a[axis] * O.transpose() * u).norm(), 0.0, 1e-12);
  }
  // Inside in angle, outside in position; and the position-only test.
  EXPECT_FALSE(box.contains(pose(O, c + Vec3(0, 0.0031, 0))));
  EXPECT_TRUE(box.contains(Vec3(c + Vec3(0, 0.0029, 0))));
  const ToleranceBox flat(c, h);
  EXPECT_TRUE(flat.contains(pose(rot(2.0, Vec3(1, 1, 0)), c)));  // any rotation: position only
  EXPECT_EQ(box.lower_bounds().size(), 6);
  EXPECT_DOUBLE_EQ(box.upper_bounds()[5], a[2]);
  EXPECT_DOUBLE_EQ(box.lower_bounds()[1], c[1] - h[1]);
}

TEST(Orientation, NdTruncationIsTheThreeDimensionalOne) {
  Mat3 S;
  S << 0.9198, 0.0921, 0.5957, 0.0921, 1.2549, 0.1591, 0.5957, 0.1591, 2.7584;
  S *= 1e-6;
  const Vec3 mu(0.0003, -0.0002, 0.0001);
  const ToleranceBox box(Vec3::Zero(), Vec3::Constant(0.0025));
  const auto s3 = truncation_steps(mu, S, box);
  const auto sn = truncation_steps(Vec(mu), Mat(S), Vec(box.lower()), Vec(box.upper()));
  ASSERT_EQ(sn.size(), 6u);
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(sn[k].axis, s3[k].axis);
    EXPECT_EQ(sn[k].side, s3[k].side);
    EXPECT_NEAR(sn[k].probability, s3[k].probability, 1e-14);
    EXPECT_NEAR((sn[k].mean - s3[k].mean).norm(), 0.0, 1e-15);
    EXPECT_NEAR((sn[k].cov - s3[k].cov).norm(), 0.0, 1e-18);
  }
}

// A 6-D pose covariance: position block of mm^2, rotation block of (deg)^2, correlated.
Mat random_pose_cov(std::mt19937_64& g) {
  std::normal_distribution<double> N;
  Mat A(6, 6);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) A(i, j) = N(g);
  Mat S = A * A.transpose() / 6.0 + 0.3 * Mat::Identity(6, 6);
  Vec scale(6);
  scale << 1e-3, 1e-3, 1e-3, kDeg, kDeg, kDeg;
  return scale.asDiagonal() * S * scale.asDiagonal();
}

TEST(Orientation, TwelvePlaneTruncationAgainstTheExactSixDimensionalBox) {
  std::mt19937_64 g(11);
  std::normal_distribution<double> N;
  for (int trial = 0; trial < 12; ++trial) {
    const Mat S = random_pose_cov(g);
    Vec mu(6);
    for (int i = 0; i < 6; ++i) mu[i] = 0.3 * std::sqrt(S(i, i)) * N(g);
    // Limits between 1.5 and 3.5 standard deviations.
    Vec3 h, a;
    for (int i = 0; i < 3; ++i) {
      h[i] = (1.5 + 2.0 * (trial % 5) / 4.0) * std::sqrt(S(i, i));
      a[i] = (3.5 - 2.0 * (trial % 3) / 2.0) * std::sqrt(S(i + 3, i + 3));
    }
    const ToleranceBox box(Vec3::Zero(), h, a);
    const auto steps = truncation_steps(mu, S, box.lower_bounds(), box.upper_bounds());
    ASSERT_EQ(steps.size(), 12u);
    double p = 1.0;
    for (const auto& s : steps) p *= s.probability;
    EXPECT_DOUBLE_EQ(p, pose_success_probability(mu, S, box, ProbabilityMethod::Truncation));
    const BoxProbability exact = mvn_box_probability(mu, S, box.lower_bounds(), box.upper_bounds(), 1e-5, 3);
    EXPECT_LE(exact.error, 1e-5);
    // Truncation is the paper's approximation: within a few points of the exact value (the 3-D
    // worked example of docs/method.md s.6 differs by 0.011).
    EXPECT_NEAR(p, exact.value, 0.03) << "trial " << trial;
    const double e = pose_success_probability(mu, S, box, ProbabilityMethod::Exact, 5);
    EXPECT_NEAR(e, exact.value, 3e-4);
    const double mc = mvn_box_probability_mc(mu, S, box.lower_bounds(), box.upper_bounds(), 200000, 9);
    EXPECT_NEAR(mc, exact.value, 4.0 * std::sqrt(exact.value * (1 - exact.value) / 200000) + 1e-4);
  }
}

TEST(Orientation, PoseProbabilityChecksItsInput) {
  const ToleranceBox flat(Vec3::Zero(), Vec3::Constant(0.0025));
  expect_invalid([&] { pose_success_probability(Vec6::Zero(), Mat6::Identity() * 1e-6, flat); }, "box");
  const ToleranceBox box(Vec3::Zero(), Vec3::Constant(0.0025), Vec3::Constant(0.05));
  Mat6 bad = Mat6::Identity() * 1e-6;
  bad(0, 0) = -1e-6;
  expect_invalid([&] { pose_success_probability(Vec6::Zero(), bad, box); }, "cov");
  bad = Mat6::Identity() * 1e-6;
  bad(0, 5) = 1e-7;  // not symmetric
  expect_invalid([&] { pose_success_probability(Vec6::Zero(), bad, box, ProbabilityMethod::Truncation); }, "cov");
}

TEST(Orientation, BeliefPoseStatistics) {
  test_support::PaperScene scene;
  const RowMat q = scene.straight(40);
  const Belief b = propagate(*scene.model, q);
  const Mat3 O = scene.bTo.topLeftCorner<3, 3>();
  EXPECT_NEAR((b.pose_frame() - O).norm(), 0.0, 1e-15);
  for (int t : {0, 20, 40}) {
    const Mat6 P = b.pose_cov(t);
    EXPECT_NEAR((P.topLeftCorner<3, 3>() - b.ee_cov(t)).norm(), 0.0, 1e-18);
    EXPECT_NEAR((Vec3(b.pose_mean(t).head<3>()) - b.ee_mean(t)).norm(), 0.0, 1e-15);
    EXPECT_NEAR((P - P.transpose()).norm(), 0.0, 1e-20);
    const auto [m, S] = b.pose_stats(t, O);
    EXPECT_NEAR((m - b.pose_mean(t)).norm(), 0.0, 1e-15);
    EXPECT_NEAR((S - P).norm(), 0.0, 1e-18);
    // The nominal rotation error is the rotation vector of O' R(x*_t).
    const Mat3 R = Eigen::Map<const Mat3>(b.tool_rotation(t).data());
    const Eigen::AngleAxisd aa(O.transpose() * R);
    EXPECT_NEAR((Vec3(b.pose_mean(t).tail<3>()) - aa.angle() * aa.axis()).norm(), 0.0, 1e-9);
  }
  // At the goal the tool frame is the target frame: zero nominal error, G = O'.
  EXPECT_NEAR(Vec3(b.pose_mean(40).tail<3>()).norm(), 0.0, 1e-9);
  const Mat6 M = b.motion_cov(40);
  EXPECT_NEAR((Mat3(b.pose_cov(40).bottomRightCorner<3, 3>()) - O.transpose() * M.bottomRightCorner<3, 3>() * O).norm(),
              0.0, 1e-12 * M.norm());
  // About another orientation: the nominal error is the rotation vector of O2' R(x*), and the
  // rotation block changes with it (the inverse left Jacobian; checked against a Monte Carlo of
  // the forward kinematics in tests/python/test_orientation.py).
  const Mat3 O2 = O * rot(0.5, Vec3(0.6, -0.4, 0.7));
  const auto [mb, Sb] = b.pose_stats(40, O2);
  const Eigen::AngleAxisd ab(O2.transpose() * Eigen::Map<const Mat3>(b.tool_rotation(40).data()));
  EXPECT_NEAR((mb.tail<3>() - ab.angle() * ab.axis()).norm(), 0.0, 1e-9);
  EXPECT_NEAR((Mat3(Sb.topLeftCorner<3, 3>()) - b.ee_cov(40)).norm(), 0.0, 1e-18);
  EXPECT_GT((Sb - b.pose_cov(40)).norm(), 1e-3 * b.pose_cov(40).norm());
}

TEST(Orientation, LooseAngleLimitsGiveThePositionProbability) {
  test_support::PaperScene scene;
  const Belief b = propagate(*scene.model, scene.straight(40));
  const Mat3 O = scene.bTo.topLeftCorner<3, 3>();
  const ToleranceBox flat = scene.box;
  const ToleranceBox loose(flat.center, flat.half_width, Vec3::Constant(1.0), O);  // ~57 deg: many sigma
  const double p3 = success_probability(b, flat, ProbabilityMethod::Exact);
  const double p6 = success_probability(b, loose, ProbabilityMethod::Exact);
  // Limits many sigma out are dropped (their tails are far below the tolerance): the 3-D number.
  EXPECT_EQ(p6, p3);
  for (std::uint64_t seed : {1u, 2u})
    EXPECT_EQ(success_probability(b, loose, ProbabilityMethod::Exact, -1, seed),
              success_probability(b, flat, ProbabilityMethod::Exact, -1, seed));
  // Truncation: the position planes come first, so the product is the 3-D one times ~1.
  EXPECT_NEAR(success_probability(b, loose, ProbabilityMethod::Truncation),
              success_probability(b, flat, ProbabilityMethod::Truncation), 1e-9);
  // A binding limit lowers it.
  const Mat6 P = b.pose_cov(40);
  const Vec3 sd = P.bottomRightCorner<3, 3>().diagonal().cwiseSqrt();
  const ToleranceBox tight(flat.center, flat.half_width, sd, O);  // one sigma on each axis
  EXPECT_LT(success_probability(b, tight, ProbabilityMethod::Exact), p3 - 0.05);
  // One loose axis dropped, two binding: against the full 6-D integral at a finer tolerance.
  const ToleranceBox mixed(flat.center, flat.half_width, Vec3(sd[0], 12.0 * sd[1], sd[2]), O);
  const auto [m6, S6] = b.pose_stats(40, O);
  const BoxProbability full = mvn_box_probability(m6, S6, mixed.lower_bounds(), mixed.upper_bounds(), 2e-5, 4);
  EXPECT_NEAR(success_probability(b, mixed, ProbabilityMethod::Exact), full.value, 2e-4);
  // t counts from the end when negative; out of range names t.
  EXPECT_DOUBLE_EQ(success_probability(b, tight, ProbabilityMethod::Truncation, -1),
                   success_probability(b, tight, ProbabilityMethod::Truncation, 40));
  expect_invalid([&] { success_probability(b, tight, ProbabilityMethod::Exact, 41); }, "t");
  expect_invalid([&] { success_probability(b, tight, ProbabilityMethod::Exact, -42); }, "t");
}

}  // namespace
}  // namespace vsplan
