// Planning (planner.hpp): IK goals, OMPL candidates, the workspace check, selection.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "vsplan/planner.hpp"
#include "vsplan/point_camera.hpp"

using namespace vsplan;

namespace {

constexpr double kDeg = M_PI / 180.0;

Vec deg(std::initializer_list<double> v) {
  Vec out(v.size());
  int i = 0;
  for (double x : v) out[i++] = x * kDeg;
  return out;
}

// The paper scenario (python/vsplan/data/scenarios/paper.toml).
struct Scenario {
  Robot robot = load_model("puma560");
  Mat4 eTc = [] {
    Mat4 T = Mat4::Identity();
    T.block<3, 1>(0, 3) << 0.0, 0.05, -0.15;
    return T;
  }();
  Vec q_goal = deg({86.0, 52.17, -158.17, -8.0, -82.0, 0.0});
  Vec q_start = deg({85.4, 76.4, -156.0, -14.2, -80.8, -3.4});
  Mat4 target = robot.fk(q_goal);
  Model model{robot, EyeInHandCamera(eTc, CameraNoise()), target, deg({0.01, 0.05, 0.03, 0.02, 0.01, 0.02}), 0.05};
  ToleranceBox box{target.block<3, 1>(0, 3), Vec3::Constant(0.0025)};
  PlanOptions options() const {
    PlanOptions o;
    o.candidates = 24;
    o.seed = 5;
    o.method = ProbabilityMethod::Truncation;
    o.limits.max_joint_speed = deg({20, 20, 20, 30, 30, 30});
    o.limits.max_joint_accel = deg({60, 60, 60, 90, 90, 90});
    return o;
  }
};

template <class E, class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("wrong exception type: ") + e.what();
  }
  return "no exception";
}

double orientation_error(const Mat4& a, const Mat4& b) {
  return Eigen::AngleAxisd(Mat3(a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>())).angle();
}

}  // namespace

TEST(Planner, CaptureGoalsAreIkSolutionsOfSeveralBranches) {
  Scenario s;
  PlanOptions o = s.options();
  const WorkspaceChecker checker(s.model, o.workspace);
  const GoalSet g = capture_goals(s.model, s.q_start, o, checker);
  ASSERT_GE(g.q.rows(), 2) << "the PUMA 560 has several IK branches inside its limits here";
  for (Eigen::Index i = 0; i < g.q.rows(); ++i) {
    const Vec q = g.q.row(i).transpose();
    const Mat4 T = s.robot.fk(q);
    EXPECT_LT((T.block<3, 1>(0, 3) - s.target.block<3, 1>(0, 3)).norm(), 1e-6);
    EXPECT_LT(orientation_error(T, s.target), 1e-6);
    EXPECT_TRUE(s.robot.within_limits(q));
    for (Eigen::Index k = 0; k < i; ++k) EXPECT_GT((g.q.row(i) - g.q.row(k)).norm(), o.goal_distinct);
    if (i > 0) EXPECT_GE((q - s.q_start).norm(), (g.q.row(i - 1).transpose() - s.q_start).norm());
  }
  // The paper's goal configuration is one of them.
  double nearest = 1e9;
  for (Eigen::Index i = 0; i < g.q.rows(); ++i) nearest = std::min(nearest, (g.q.row(i).transpose() - s.q_goal).norm());
  EXPECT_LT(nearest, 1e-5);
}

TEST(Planner, CandidatesRunFromStartToTheCaptureWithinTheLimits) {
  Scenario s;
  const PlanOptions o = s.options();
  const PlanResult p = plan(s.model, s.q_start, s.box, o);
  ASSERT_EQ(static_cast<int>(p.candidates.size()), o.candidates);
  ASSERT_EQ(p.probabilities.size(), o.candidates);
  int distinct = 0;
  for (size_t i = 0; i < p.candidates.size(); ++i) {
    const RowMat& q = p.candidates[i];
    EXPECT_TRUE(q.row(0).transpose() == s.q_start);
    EXPECT_TRUE(q.row(q.rows() - 1) == p.goals.row(p.goal_index[i]));
    EXPECT_LT((s.robot.fk(q.row(q.rows() - 1).transpose()).block<3, 1>(0, 3) - s.target.block<3, 1>(0, 3)).norm(), 1e-4);
    for (Eigen::Index t = 0; t + 1 < q.rows(); ++t)
      for (int j = 0; j < 6; ++j) ASSERT_LE(std::abs(q(t + 1, j) - q(t, j)), o.limits.max_joint_speed[j] * 0.05 + 1e-12);
    bool unique = true;
    for (size_t k = 0; k < i; ++k)
      unique = unique && !(p.candidates[k].rows() == q.rows() && p.candidates[k].isApprox(q, 1e-9));
    distinct += unique;
  }
  EXPECT_GE(distinct, o.candidates / 2);
  // The straight line to the nearest goal comes first.
  EXPECT_EQ(p.sources[0], "straight");
  EXPECT_EQ(p.paths[0].rows(), 2);
  // best = argmax, and the probabilities are propagate + success_probability of that candidate.
  Eigen::Index argmax;
  p.probabilities.maxCoeff(&argmax);
  EXPECT_DOUBLE_EQ(p.probabilities[p.best], p.probabilities[argmax]);
  for (size_t r = 1; r < p.ranking.size(); ++r)
    EXPECT_GE(p.probabilities[p.ranking[r - 1]], p.probabilities[p.ranking[r]]);
  for (int i : {0, 5, p.best}) {
    const Belief b = propagate(s.model, p.candidates[i], o.alpha, o.beta);
    const int l = b.steps();
    EXPECT_DOUBLE_EQ(p.probabilities[i], success_probability(Vec3(b.ee_mean(l)), Mat3(b.ee_cov(l)), s.box, o.method));
  }
  EXPECT_TRUE(p.best_belief.x_nominal().isApprox(p.best_trajectory()));
  EXPECT_GE(p.timing.total, p.timing.ik + p.timing.planning + p.timing.parameterisation + p.timing.evaluation - 1e-9);
}

TEST(Planner, SameSeedSameCandidatesWhateverTheThreads) {
  Scenario s;
  PlanOptions o = s.options();
  o.candidates = 12;
  o.threads = 1;
  const PlanResult a = plan(s.model, s.q_start, s.box, o);
  o.threads = 3;
  const PlanResult b = plan(s.model, s.q_start, s.box, o);
  ASSERT_EQ(a.candidates.size(), b.candidates.size());
  for (size_t i = 0; i < a.candidates.size(); ++i) {
    ASSERT_EQ(a.candidates[i].rows(), b.candidates[i].rows());
    EXPECT_TRUE(a.candidates[i] == b.candidates[i]) << i;
  }
  EXPECT_TRUE(a.probabilities == b.probabilities);
  o.seed = 6;
  const PlanResult c = plan(s.model, s.q_start, s.box, o);
  bool differs = false;
  for (size_t i = 0; i < std::min(a.candidates.size(), c.candidates.size()); ++i)
    differs = differs || a.candidates[i].rows() != c.candidates[i].rows() || !(a.candidates[i] == c.candidates[i]);
  EXPECT_TRUE(differs);
}

TEST(Planner, EveryPlannerGivesExactSolutions) {
  Scenario s;
  PlanOptions o = s.options();
  o.candidates = 6;
  o.straight_lines = false;
  for (const auto& name : planner_names()) {
    o.planner = name;
    const PlanResult p = plan(s.model, s.q_start, s.box, o);
    ASSERT_FALSE(p.candidates.empty()) << name;
    for (size_t i = 0; i < p.candidates.size(); ++i) {
      EXPECT_EQ(p.sources[i].rfind(name, 0), 0u) << name;
      EXPECT_TRUE(p.candidates[i].row(0).transpose() == s.q_start) << name;
      EXPECT_TRUE(p.candidates[i].row(p.candidates[i].rows() - 1) == p.goals.row(p.goal_index[i])) << name;
    }
  }
}

TEST(Planner, WorkspaceCheckerSeesObstaclesAndTheFieldOfView) {
  Scenario s;
  WorkspaceOptions w;
  const WorkspaceChecker free_space(s.model, w);
  EXPECT_EQ(free_space.why_invalid(s.q_start), "");
  // The skeleton is connected and ends at the tool point, then the camera.
  const auto segs = free_space.link_segments(s.q_start);
  for (size_t i = 1; i < segs.size(); ++i) EXPECT_LT((segs[i].first - segs[i - 1].second).norm(), 1e-12);
  const Mat4 T = s.robot.fk(s.q_start);
  EXPECT_LT((segs.back().first - T.block<3, 1>(0, 3)).norm(), 1e-12);
  EXPECT_LT((segs.back().second - (T * s.eTc).block<3, 1>(0, 3)).norm(), 1e-12);
  // The elbow of the PUMA (the origin of DH frame 3, where joint 4's axis meets the forearm
  // link) lies on the skeleton: compute it from the DH table directly.
  {
    const double a[] = {0, 0.4318, 0.0203}, al[] = {M_PI / 2, 0, -M_PI / 2}, d[] = {0, 0, 0.15005};
    Mat4 A = Mat4::Identity();
    for (int i = 0; i < 3; ++i) {
      const double th = s.q_start[i];
      Mat4 Ti;
      Ti << std::cos(th), -std::sin(th) * std::cos(al[i]), std::sin(th) * std::sin(al[i]), a[i] * std::cos(th),
          std::sin(th), std::cos(th) * std::cos(al[i]), -std::cos(th) * std::sin(al[i]), a[i] * std::sin(th), 0,
          std::sin(al[i]), std::cos(al[i]), d[i], 0, 0, 0, 1;
      A = A * Ti;
    }
    // Frame 3's z axis is joint 4's axis: the skeleton runs along it, so its origin is on a segment line.
    const Vec3 o3 = A.block<3, 1>(0, 3), z3 = A.block<3, 1>(0, 2);
    double best = 1e9;
    for (const auto& sg : segs) {
      const Vec3 dir = sg.second - sg.first;
      if (dir.norm() < 1e-6 || std::abs(dir.normalized().dot(z3)) < 1 - 1e-9) continue;
      best = std::min(best, (o3 - sg.first).cross(dir.normalized()).norm());
    }
    EXPECT_LT(best, 1e-9);
  }
  // A sphere on the forearm makes the start invalid, with the reason.
  const Vec3 mid = 0.5 * (segs[segs.size() - 3].first + segs[segs.size() - 3].second);
  w.spheres.push_back({mid, 0.02});
  const WorkspaceChecker blocked(s.model, w);
  EXPECT_NE(blocked.why_invalid(s.q_start).find("in collision"), std::string::npos);
  EXPECT_FALSE(blocked.valid(s.q_start));
  // The same with a box, and not when it is moved away.
  WorkspaceOptions wb;
  BoxObstacle box;
  box.pose.block<3, 1>(0, 3) = mid + Vec3(0.0, 0.0, 0.07);
  box.half_extents = Vec3(0.05, 0.05, 0.03);
  wb.boxes.push_back(box);
  wb.link_radius = 0.05;
  EXPECT_NE(WorkspaceChecker(s.model, wb).why_invalid(s.q_start).find("box obstacle 0"), std::string::npos);
  wb.boxes[0].pose.block<3, 1>(0, 3) = Vec3(3.0, 3.0, 3.0);
  EXPECT_EQ(WorkspaceChecker(s.model, wb).why_invalid(s.q_start), "");
  // Field of view: the start sees the target about 7 degrees off the axis.
  const auto [angle, front] = free_space.view_angle(s.q_start);
  EXPECT_TRUE(front);
  WorkspaceOptions fov;
  fov.fov_half_angle = 0.5 * angle;
  EXPECT_NE(WorkspaceChecker(s.model, fov).why_invalid(s.q_start).find("not in view"), std::string::npos);
  fov.fov_half_angle = 2.0 * angle;
  EXPECT_EQ(WorkspaceChecker(s.model, fov).why_invalid(s.q_start), "");
}

TEST(Planner, ObstacleOnTheStraightLineIsAvoided) {
  Scenario s;
  PlanOptions o = s.options();
  o.candidates = 6;
  o.q_goals = {s.q_goal};
  // A sphere at the tool position halfway along the straight joint-space line.
  const Vec mid_q = 0.5 * (s.q_start + s.q_goal);
  const Vec3 p = s.robot.fk(mid_q).block<3, 1>(0, 3);
  o.workspace.spheres.push_back({p, 0.01});
  o.workspace.link_radius = 0.01;
  const PlanResult r = plan(s.model, s.q_start, s.box, o);
  const WorkspaceChecker checker(s.model, o.workspace);
  EXPECT_FALSE(checker.motion_valid(s.q_start, s.q_goal, o.resolution));
  for (const auto& src : r.sources) EXPECT_NE(src, "straight");
  for (const auto& q : r.candidates)
    for (Eigen::Index t = 0; t < q.rows(); ++t) EXPECT_TRUE(checker.valid(q.row(t).transpose())) << t;
}

TEST(Planner, BadInputNamesTheCause) {
  Scenario s;
  PlanOptions o = s.options();
  o.candidates = 2;
  Vec out = s.q_start;
  out[4] = 2.0;  // joint 5 limit is 100 deg
  std::string m = message_of<std::invalid_argument>([&] { plan(s.model, out, s.box, o); });
  EXPECT_NE(m.find("q_start"), std::string::npos) << m;
  EXPECT_NE(m.find("joint limits"), std::string::npos) << m;

  // Start in collision.
  {
    PlanOptions oc = o;
    oc.workspace.spheres.push_back({s.robot.fk(s.q_start).block<3, 1>(0, 3), 0.02});
    m = message_of<std::invalid_argument>([&] { plan(s.model, s.q_start, s.box, oc); });
    EXPECT_NE(m.find("q_start: in collision"), std::string::npos) << m;
  }
  // Unreachable capture pose: 3 m away.
  {
    Mat4 far = s.target;
    far.block<3, 1>(0, 3) += Vec3(3.0, 0.0, 0.0);
    const Model m2(s.robot, s.model.camera(), far, s.model.joint_noise_std(), s.model.tau());
    PlanOptions ou = o;
    ou.ik_attempts = 4;
    m = message_of<std::invalid_argument>([&] { plan(m2, s.q_start, s.box, ou); });
    EXPECT_NE(m.find("unreachable"), std::string::npos) << m;
    EXPECT_NE(m.find("residual"), std::string::npos) << m;
  }
  // No solution within the iteration budget: the straight line is blocked and one iteration is too few.
  {
    PlanOptions ob = o;
    ob.q_goals = {s.q_goal};
    ob.workspace.spheres.push_back({s.robot.fk(0.5 * (s.q_start + s.q_goal)).block<3, 1>(0, 3), 0.01});
    ob.workspace.link_radius = 0.01;
    // RRT (unlike RRTConnect, which can connect both trees in its first iteration) needs
    // more than one iteration to get around the obstacle.
    ob.planner = "rrt";
    ob.max_iterations = 1;
    ob.max_attempts = 3;
    m = message_of<std::runtime_error>([&] { plan(s.model, s.q_start, s.box, ob); });
    EXPECT_NE(m.find("max_iterations"), std::string::npos) << m;
  }
  PlanOptions op = o;
  op.planner = "nope";
  m = message_of<std::invalid_argument>([&] { plan(s.model, s.q_start, s.box, op); });
  EXPECT_NE(m.find("planner"), std::string::npos) << m;
  op = o;
  op.candidates = 0;
  EXPECT_NE(message_of<std::invalid_argument>([&] { plan(s.model, s.q_start, s.box, op); }).find("candidates"),
            std::string::npos);
}

// require_visible_s (docs/method.md s.10): a points camera (the test scenario of
// tests/python/test_point_scenario.py) and a start with joint 1 turned 12 deg, so that the
// marker is outside the image for the first part of every candidate.
TEST(Planner, CandidatesThatLoseTheTargetInTheirLastSecondsAreRefused) {
  Scenario s;
  Mat pts = PointCamera::square_marker(0.04);
  pts.col(1).array() += 0.05;
  const PointCamera cam(s.eTc, CameraIntrinsics(600, 600, 320, 240, 640, 480), pts, 0.5, 5.0);
  const Model model(s.robot, cam, s.target, s.model.joint_noise_std(), s.model.tau());
  Vec q_start = s.q_goal;
  q_start[0] += 12.0 * kDeg;
  PlanOptions o = s.options();
  o.candidates = 6;
  o.seed = 1;
  o.q_goals = {s.q_goal};
  const auto seen_in_tail = [&](const RowMat& traj, double seconds) {
    const int l = static_cast<int>(traj.rows()) - 1;
    for (int t = std::max(1, l - static_cast<int>(std::floor(seconds / model.tau() + 1e-9))); t <= l; ++t)
      if (!cam.visible(s.robot, traj.row(t).transpose(), s.target)) return false;
    return true;
  };
  const PlanResult off = plan(model, q_start, s.box, o);
  EXPECT_EQ(off.visibility_refused, 0);
  int losing = 0;
  for (const RowMat& c : off.candidates) losing += seen_in_tail(c, 1.0) ? 0 : 1;
  ASSERT_GE(losing, 1);

  // A requirement every candidate meets (the straight line sees the marker over its last 7
  // periods) changes nothing.
  PlanOptions met = o;
  met.require_visible_s = 6 * model.tau();
  const PlanResult same = plan(model, q_start, s.box, met);
  EXPECT_EQ(same.visibility_refused, 0);
  ASSERT_EQ(same.candidates.size(), off.candidates.size());
  for (size_t i = 0; i < off.candidates.size(); ++i) EXPECT_TRUE(same.candidates[i].isApprox(off.candidates[i], 0.0));
  EXPECT_EQ(same.probabilities, off.probabilities);

  PlanOptions on = o;
  on.require_visible_s = 1.0;
  const PlanResult p = plan(model, q_start, s.box, on);
  EXPECT_EQ(static_cast<int>(p.candidates.size()), o.candidates);
  EXPECT_GE(p.visibility_refused, losing);
  for (const RowMat& c : p.candidates) EXPECT_TRUE(seen_in_tail(c, 1.0));
  int listed = 0;
  for (const std::string& r : p.rejected) listed += r.find("refused: the target is not visible") != std::string::npos;
  EXPECT_EQ(listed, p.visibility_refused);

  // Nothing left, and a bad value: named.
  on.require_visible_s = 100.0;
  on.max_attempts = 4;
  EXPECT_NE(message_of<std::runtime_error>([&] { plan(model, q_start, s.box, on); }).find("require_visible_s"),
            std::string::npos);
  on.require_visible_s = -1.0;
  EXPECT_NE(message_of<std::invalid_argument>([&] { plan(model, q_start, s.box, on); }).find("require_visible_s"),
            std::string::npos);
}
