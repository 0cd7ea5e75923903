// Robot kinematics: FK against plain products of DH matrices, Jacobians against central
// finite differences, URDF against DH, IK round trips, bad input, and an allocation-free hot path.
#include <gtest/gtest.h>

#include <functional>

#include <Eigen/Geometry>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "vsplan/robot.hpp"

// Counts every malloc of the process (the library's included: glibc resolves malloc to the
// executable's definition), so that the hot path can be shown to allocate nothing.
// Not under AddressSanitizer (scripts/test-sanitizers): there malloc is ASan's, and blocks from
// __libc_malloc freed through it abort the program at start-up; the count is then not checked.
namespace {
std::atomic<long> malloc_count{0};
}
#include "sanitizers.hpp"
#if VSPLAN_TEST_UNDER_ASAN
constexpr bool kCountsMallocs = false;
#else
constexpr bool kCountsMallocs = true;
extern "C" void* __libc_malloc(size_t size);
extern "C" void* malloc(size_t size) {
  malloc_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
#endif

namespace {

using vsplan::DHRow;
using vsplan::JointType;
using vsplan::Mat;
using vsplan::Mat4;
using vsplan::Robot;
using vsplan::Vec;

Mat4 rot_x(double t) {
  Mat4 T = Mat4::Identity();
  T.block<3, 3>(0, 0) = Eigen::AngleAxisd(t, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return T;
}
Mat4 rot_z(double t) {
  Mat4 T = Mat4::Identity();
  T.block<3, 3>(0, 0) = Eigen::AngleAxisd(t, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}
Mat4 trans(double x, double y, double z) {
  Mat4 T = Mat4::Identity();
  T.block<3, 1>(0, 3) << x, y, z;
  return T;
}

// The DH rows multiplied out as written in robot.hpp.
Mat4 dh_product(const std::vector<DHRow>& rows, const Vec& q, bool modified, const Mat4& tool) {
  Mat4 T = Mat4::Identity();
  for (size_t i = 0; i < rows.size(); ++i) {
    const DHRow& r = rows[i];
    double theta = r.offset, d = r.d;
    (r.type == JointType::Revolute ? theta : d) += q[i];
    if (modified)
      T = T * rot_x(r.alpha) * trans(r.a, 0, 0) * rot_z(theta) * trans(0, 0, d);
    else
      T = T * rot_z(theta) * trans(0, 0, d) * trans(r.a, 0, 0) * rot_x(r.alpha);
  }
  return T * tool;
}

Mat4 random_transform(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond qu(n(rng), n(rng), n(rng), n(rng));
  qu.normalize();
  Mat4 T = Mat4::Identity();
  T.block<3, 3>(0, 0) = qu.toRotationMatrix();
  T.block<3, 1>(0, 3) << 0.1 * n(rng), 0.1 * n(rng), 0.1 * n(rng);
  return T;
}

std::vector<DHRow> random_rows(std::mt19937_64& rng, const std::string& types) {
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<DHRow> rows;
  for (char c : types)
    rows.push_back(DHRow{0.5 * u(rng), M_PI * u(rng), 0.3 * u(rng), M_PI * u(rng),
                         c == 'P' ? JointType::Prismatic : JointType::Revolute});
  return rows;
}

Vec random_q(std::mt19937_64& rng, const Robot& robot) {
  Vec q(robot.dof());
  for (int i = 0; i < robot.dof(); ++i)
    q[i] = std::uniform_real_distribution<double>(robot.joint_limits()(i, 0), robot.joint_limits()(i, 1))(rng);
  return q;
}

// Central differences: rows [dp/dq; w] with [w]x = dR/dq R^T.
Mat fd_jacobian(const Robot& robot, const Vec& q, double h = 1e-6) {
  Mat J(6, robot.dof());
  const Eigen::Matrix3d R = robot.fk(q).block<3, 3>(0, 0);
  for (int i = 0; i < robot.dof(); ++i) {
    Vec qp = q, qm = q;
    qp[i] += h;
    qm[i] -= h;
    const Mat4 Tp = robot.fk(qp), Tm = robot.fk(qm);
    J.block<3, 1>(0, i) = (Tp.block<3, 1>(0, 3) - Tm.block<3, 1>(0, 3)) / (2 * h);
    const Eigen::Matrix3d W = (Tp.block<3, 3>(0, 0) - Tm.block<3, 3>(0, 0)) / (2 * h) * R.transpose();
    J.block<3, 1>(3, i) << W(2, 1), W(0, 2), W(1, 0);
  }
  return J;
}

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

template <class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no std::invalid_argument thrown>";
}

const std::string kModels = VSPLAN_MODEL_DIR;
const std::string kData = VSPLAN_TEST_DATA_DIR;

struct DhCase {
  std::string types;
  bool modified;
  bool tool;
};

class DhChains : public ::testing::TestWithParam<DhCase> {};

TEST_P(DhChains, FkMatchesMatrixProducts) {
  const DhCase& c = GetParam();
  std::mt19937_64 rng(c.types.size() * 4 + c.modified * 2 + c.tool);
  const auto rows = random_rows(rng, c.types);
  const Mat4 tool = c.tool ? random_transform(rng) : Mat4::Identity();
  const Robot robot = Robot::from_dh(rows, c.modified, c.tool ? std::optional<Mat4>(tool) : std::nullopt);
  ASSERT_EQ(robot.dof(), static_cast<int>(c.types.size()));
  for (int k = 0; k < 20; ++k) {
    const Vec q = random_q(rng, robot);
    EXPECT_LT((robot.fk(q) - dh_product(rows, q, c.modified, tool)).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST_P(DhChains, JacobianMatchesFiniteDifferences) {
  const DhCase& c = GetParam();
  std::mt19937_64 rng(100 + c.types.size());
  const auto rows = random_rows(rng, c.types);
  const Robot robot = Robot::from_dh(rows, c.modified, c.tool ? std::optional<Mat4>(random_transform(rng)) : std::nullopt);
  for (int k = 0; k < 10; ++k) {
    const Vec q = random_q(rng, robot);
    const Mat J = robot.jacobian(q);
    ASSERT_EQ(J.rows(), 6);
    ASSERT_EQ(J.cols(), robot.dof());
    EXPECT_LT((J - fd_jacobian(robot, q)).cwiseAbs().maxCoeff(), 1e-7);
    // The hot path computes the same numbers.
    Mat4 T;
    Mat J2(6, robot.dof());
    robot.fk_jacobian(q, T, J2);
    EXPECT_EQ((J2 - J).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ((T - robot.fk(q)).cwiseAbs().maxCoeff(), 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Robot, DhChains,
                         ::testing::Values(DhCase{"RRRRRR", false, false}, DhCase{"RRRRRR", true, false},
                                           DhCase{"RRPRRR", false, true}, DhCase{"PRRRRRP", true, true},
                                           DhCase{"RPRRPRRRRRRRRRRR", false, true},
                                           // beyond the 16 joints kept on the stack
                                           DhCase{"RRRRPRRRRRRRRRRRRRRP", true, true}));

TEST(Robot, ShippedUrdfUr5EqualsTheDhUr5) {
  const Robot dh = vsplan::load_model("ur5");
  const std::string path = kModels + "/ur5_urdf.urdf";
  const Robot same = Robot::from_urdf(path, "base_link_inertia", "tool0");
  const Robot mount = Robot::from_urdf(path, "base_link", "tool0");
  ASSERT_EQ(same.dof(), 6);
  std::mt19937_64 rng(5);
  for (int k = 0; k < 20; ++k) {
    const Vec q = random_q(rng, same);
    EXPECT_LT((same.fk(q) - dh.fk(q)).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((same.jacobian(q) - dh.jacobian(q)).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((mount.fk(q) - rot_z(M_PI) * dh.fk(q)).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Robot, UrdfWithBranchesAndNonZAxes) {
  const Robot robot = Robot::from_urdf(kData + "/arm6_industrial.urdf", "world", "flange");
  ASSERT_EQ(robot.dof(), 6);
  // At q = 0 the arm is stretched along the base's x: pedestal, then offsets from the drawing.
  const Mat4 expected = trans(0.25, -0.10, 0.40) * rot_z(0.5235987756) *
                        trans(0.075 + 0.250 + 0.390 + 0.086, 0, 0.330 + 0.165 + 0.640 + 0.160);
  EXPECT_LT((robot.fk(Vec::Zero(6)) - expected).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(robot.joint_limits()(1, 0), -1.745, 1e-15);
  std::mt19937_64 rng(6);
  for (int k = 0; k < 5; ++k) {
    const Vec q = random_q(rng, robot);
    EXPECT_LT((robot.jacobian(q) - fd_jacobian(robot, q)).cwiseAbs().maxCoeff(), 1e-7);
  }
  const Robot arm7 = Robot::from_urdf(kData + "/arm7_redundant.urdf", "arm7_link0", "arm7_leftfinger");
  EXPECT_EQ(arm7.dof(), 8);
  EXPECT_EQ(arm7.joint_types().back(), JointType::Prismatic);
  const Vec q = random_q(rng, arm7);
  EXPECT_LT((arm7.jacobian(q) - fd_jacobian(arm7, q)).cwiseAbs().maxCoeff(), 1e-7);
}

// Robot::recipe / from_recipe (pickling for other processes): the rebuilt robot is the same to
// the last bit, DH and URDF, with a tool and changed limits; other text is refused.
TEST(Robot, RecipeRebuildsTheRobotBitForBit) {
  Mat lim(6, 2);
  for (int i = 0; i < 6; ++i) lim.row(i) << -2.0 + 0.1 * i, 2.5 - 0.05 * i;
  const Robot dh = vsplan::load_model("puma560").with_tool(trans(0.01, -0.02, 0.13) * rot_z(0.3)).with_joint_limits(lim);
  const Robot urdf = Robot::from_urdf(kData + "/arm6_industrial.urdf", "world", "flange", trans(0, 0, 0.05));
  std::mt19937_64 rng(11);
  for (const Robot* r : {&dh, &urdf}) {
    const Robot back = Robot::from_recipe(r->recipe());
    EXPECT_EQ(back.recipe(), r->recipe());
    EXPECT_EQ(back.name(), r->name());
    EXPECT_EQ(back.joint_names(), r->joint_names());
    EXPECT_TRUE((back.joint_limits().array() == r->joint_limits().array()).all());
    EXPECT_TRUE((back.tool().array() == r->tool().array()).all());
    for (int k = 0; k < 10; ++k) {
      const Vec q = random_q(rng, *r);
      EXPECT_TRUE((back.fk(q).array() == r->fk(q).array()).all());
      EXPECT_TRUE((back.jacobian(q).array() == r->jacobian(q).array()).all());
    }
  }
  EXPECT_THROW(Robot::from_recipe("vsplan-robot 1\nhexapod\n"), std::invalid_argument);
  EXPECT_THROW(Robot::from_recipe("not a recipe"), std::invalid_argument);
  EXPECT_THROW(Robot::from_recipe(dh.recipe().substr(0, 40)), std::invalid_argument);
}

// A joint origin rolled by the rounded pi of CAD exports turns the joint axis onto nearly -z;
// every built rotation stays orthonormal, and the joint frames carry the axes.
TEST(Robot, JointRolledByRoundedPiStaysARotation) {
  const std::string xml = R"(<robot name="r"><link name="a"/><link name="b"/>
    <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
      <origin xyz="0 0 0.1" rpy="3.14159 4.18253e-17 -3.14159"/><axis xyz="0 0 1"/>
      <limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>)";
  const Robot robot = Robot::from_urdf_string(xml, "a", "b");
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(-3.14159, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(4.18253e-17, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(3.14159, Eigen::Vector3d::UnitX())).toRotationMatrix();
  for (double q : {0.0, 0.7, -2.9}) {
    const Mat4 T = robot.fk(Vec::Constant(1, q));
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LT((R - expected * Eigen::AngleAxisd(q, Eigen::Vector3d::UnitZ()).toRotationMatrix()).cwiseAbs().maxCoeff(), 1e-15);
    const std::vector<Mat4> frames = robot.joint_frames(Vec::Constant(1, q));
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_LT((frames[0] * robot.flange_from_last_joint() - T).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LT((frames[0].block<3, 1>(0, 2) - expected.col(2)).norm(), 1e-15);
  }
}

// A 5-joint arm asked for a pose it cannot take: the position is reached, the orientation
// error is no worse than at the configuration the pose was tilted from, and the message says so.
TEST(Robot, IkOfAFiveJointArmReachesThePositionFirst) {
  const Robot arm = Robot::from_urdf(kData + "/so101_like.urdf", "base_link", "gripper_frame_link");
  ASSERT_EQ(arm.dof(), 5);
  Vec q0(5);
  q0 << 0.3, 0.5, 0.6, 0.5, 0.2;
  const Mat4 reachable = arm.fk(q0);
  const vsplan::IKResult whole = arm.ik(reachable, Vec::Zero(5), 3);
  EXPECT_TRUE(whole.success && whole.position_reached);
  EXPECT_TRUE(whole.message.empty());
  Mat4 tilt = Mat4::Identity();
  tilt.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const Mat4 T = reachable * tilt;
  const vsplan::IKResult r = arm.ik(T, q0, 1);
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(r.position_reached);
  EXPECT_LT(r.position_error, 1e-9);
  EXPECT_GT(r.orientation_error, 1e-4);
  EXPECT_LE(r.orientation_error, 0.3 + 1e-9);
  EXPECT_NE(r.message.find("a 5-joint arm cannot set all three rotations"), std::string::npos) << r.message;
  EXPECT_LT((arm.fk(r.q).block<3, 1>(0, 3) - T.block<3, 1>(0, 3)).norm(), 1e-9);
}

TEST(Robot, UrdfLinksListTheTree) {
  const auto links = vsplan::urdf_links(read(kData + "/so101_like.urdf"), "so101");
  ASSERT_EQ(links.size(), 9u);
  EXPECT_EQ(links[0].name, "base_link");
  EXPECT_TRUE(links[0].parent.empty() && links[0].joint.empty());
  int movable = 0;
  for (const auto& l : links) movable += l.joint_type == "revolute";
  EXPECT_EQ(movable, 6);
  EXPECT_NE(message_of([] { vsplan::urdf_links("<robot name='x'><link name='a'></robot>", "bad.urdf"); })
                .find("urdf bad.urdf: not well-formed XML at line 1"),
            std::string::npos);
}

// Issue 26: a closed loop (here b -> c -> b, not reached from the root) made the walks from a
// link to the root go round forever, allocating until std::bad_alloc; it is refused by name.
TEST(Robot, UrdfClosedLoopsAreRefusedNotWalked) {
  const std::string j = "<origin xyz='0 0 0.1'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/>";
  const auto joint = [&](const std::string& n, const std::string& p, const std::string& c) {
    return "<joint name='" + n + "' type='revolute'><parent link='" + p + "'/><child link='" + c + "'/>" + j + "</joint>\n";
  };
  const std::string loop = "<robot name='l'>\n<link name='r'/><link name='a'/><link name='b'/><link name='c'/>\n" +
                           joint("j1", "r", "a") + joint("j2", "b", "c") + joint("j3", "c", "b") + "</robot>";
  for (const auto& call : std::vector<std::function<void()>>{
           [&] { vsplan::Robot::from_urdf_string(loop, "r", "c"); }, [&] { vsplan::urdf_links(loop, "loop.urdf"); }}) {
    const std::string m = message_of(call);
    EXPECT_NE(m.find("a closed loop through link"), std::string::npos) << m;
  }
  const std::string two = "<robot name='t'>\n<link name='r'/><link name='a'/><link name='b'/>\n" + joint("j1", "r", "a") +
                          joint("j2", "a", "b") + joint("j3", "b", "a") + "</robot>";
  const std::string m = message_of([&] { vsplan::Robot::from_urdf_string(two, "r", "b"); });
  EXPECT_NE(m.find("line 5: joint 'j3': link 'a' already has a parent, joint 'j1' (line 3)"), std::string::npos) << m;
  const std::string mimic = "<robot name='m'>\n<link name='r'/><link name='a'/>\n<joint name='m1' type='revolute'>"
                            "<parent link='r'/><child link='a'/><mimic joint='x'/>" + j + "</joint></robot>";
  const auto links = vsplan::urdf_links(mimic, "m.urdf");
  ASSERT_EQ(links.size(), 2u);
  EXPECT_NE(links[1].problem.find("joint 'm1' mimics joint 'x'"), std::string::npos) << links[1].problem;
  EXPECT_NE(message_of([&] { vsplan::Robot::from_urdf_string(mimic, "r", "a"); }).find("mimics"), std::string::npos);
}

TEST(Robot, IkRoundTrips) {
  for (const std::string name : {"ur5", "puma560"}) {
    const Robot robot = vsplan::load_model(name);
    std::mt19937_64 rng(7);
    int solved = 0;
    const int trials = 40;
    for (int k = 0; k < trials; ++k) {
      const Mat4 T = robot.fk(random_q(rng, robot));
      const vsplan::IKResult r = robot.ik(T, random_q(rng, robot), k);
      if (!r.success) continue;
      ++solved;
      const Mat4 Tq = robot.fk(r.q);
      EXPECT_LT((Tq.block<3, 1>(0, 3) - T.block<3, 1>(0, 3)).norm(), 1e-6);
      EXPECT_LT(r.orientation_error, 1e-9);
      EXPECT_TRUE(robot.within_limits(r.q, 1e-9));
    }
    EXPECT_GE(solved, 0.9 * trials) << name;
  }
}

TEST(Robot, IkIsDeterministicPerSeed) {
  const Robot robot = vsplan::load_model("puma560");
  std::mt19937_64 rng(8);
  const Mat4 T = robot.fk(random_q(rng, robot));
  const Vec seed_q = random_q(rng, robot);
  const auto a = robot.ik(T, seed_q, 11), b = robot.ik(T, seed_q, 11);
  EXPECT_EQ((a.q - b.q).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(a.iterations, b.iterations);
}

TEST(Robot, HotPathDoesNotAllocate) {
  for (const std::string spec : {"ur5", "arm7", "dh16"}) {
    Robot robot = spec == "ur5"    ? vsplan::load_model("ur5")
                  : spec == "arm7" ? Robot::from_urdf(kData + "/arm7_redundant.urdf", "arm7_link0", "arm7_hand_tcp")
                                   : [] {
                                       std::mt19937_64 rng(9);
                                       return Robot::from_dh(random_rows(rng, std::string(16, 'R')), false, Mat4::Identity());
                                     }();
    const Vec q = Vec::Constant(robot.dof(), 0.2);
    Mat4 T;
    Mat J(6, robot.dof());
    Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 16> J_fixed(6, robot.dof());
    const long before = malloc_count.load();
    for (int k = 0; k < 100; ++k) {
      robot.fk_jacobian(q, T, J);
      robot.fk_jacobian(q, T, J_fixed);
      robot.fk_unchecked(q, T);
    }
    EXPECT_EQ(malloc_count.load() - before, 0) << spec;
    EXPECT_GT(J.cwiseAbs().sum(), 0.0);
  }
  // The counter does see allocations made inside the library: jacobian() returns a new matrix.
  const Robot ur5 = vsplan::load_model("ur5");
  const Vec q = Vec::Zero(6);
  const long before = malloc_count.load();
  const Mat J = ur5.jacobian(q);
  if (kCountsMallocs) EXPECT_GT(malloc_count.load() - before, 0);
  EXPECT_EQ(J.cols(), 6);
}

TEST(Robot, ConcurrentEvaluationIsConsistent) {
  const Robot robot = vsplan::load_model("ur10");
  std::mt19937_64 rng(10);
  std::vector<Vec> qs;
  std::vector<Mat> Js;
  for (int k = 0; k < 200; ++k) {
    qs.push_back(random_q(rng, robot));
    Js.push_back(robot.jacobian(qs.back()));
  }
  std::atomic<int> mismatches{0};
  auto work = [&] {
    Mat4 T;
    Mat J(6, 6);
    for (int rep = 0; rep < 20; ++rep)
      for (size_t k = 0; k < qs.size(); ++k) {
        robot.fk_jacobian(qs[k], T, J);
        if ((J - Js[k]).cwiseAbs().maxCoeff() != 0.0) ++mismatches;
      }
  };
  std::thread a(work), b(work);
  a.join();
  b.join();
  EXPECT_EQ(mismatches.load(), 0);
}

TEST(Robot, BadInputNamesTheArgument) {
  const Robot robot = vsplan::load_model("ur5");
  EXPECT_EQ(message_of([&] { robot.fk(Vec::Zero(5)); }), "q: expected a vector of length 6, got length 5");
  Vec q = Vec::Zero(6);
  q[3] = std::nan("");
  EXPECT_EQ(message_of([&] { robot.jacobian(q); }), "q: expected finite values, got nan at index 3");
  EXPECT_NE(message_of([&] { robot.ik(Mat4::Identity(), q); }).find("q_seed: expected finite values"), std::string::npos);
  EXPECT_NE(message_of([&] { robot.ik(2 * Mat4::Identity(), Vec::Zero(6)); }).find("T: expected a rigid transform"),
            std::string::npos);
  EXPECT_NE(message_of([] { Robot::from_dh({}); }).find("dh: expected at least one row"), std::string::npos);
  EXPECT_NE(message_of([] { Robot::from_dh({DHRow{0, std::nan(""), 0, 0}}); }).find("dh: expected finite values"),
            std::string::npos);
  std::mt19937_64 rng(11);
  const auto rows = random_rows(rng, "RRR");
  EXPECT_NE(message_of([&] { Robot::from_dh(rows, false, std::nullopt, Mat::Zero(2, 2)); })
                .find("joint_limits: expected shape (3, 2), got shape (2, 2)"),
            std::string::npos);
  Mat lim(3, 2);
  lim << -1, 1, 1, -1, -1, 1;
  EXPECT_NE(message_of([&] { Robot::from_dh(rows, false, std::nullopt, lim); }).find("got row 1"), std::string::npos);
  Mat4 scaled = Mat4::Identity();
  scaled(0, 0) = 2;
  EXPECT_NE(message_of([&] { Robot::from_dh(rows, false, scaled); }).find("tool: expected a rigid transform"),
            std::string::npos);
  EXPECT_NE(message_of([&] { robot.with_tool(scaled); }).find("tool:"), std::string::npos);
  const std::string known = message_of([] { vsplan::load_model("kuka"); });
  EXPECT_NE(known.find("name: no compiled-in robot model 'kuka'; known: "), std::string::npos);
  for (const auto& n : vsplan::model_names()) EXPECT_NE(known.find(n), std::string::npos);
}

TEST(Robot, BadUrdfNamesFileLineAndLinks) {
  const std::string path = kData + "/arm6_industrial.urdf";
  const std::string xml = read(path);
  const std::string unknown = message_of([&] { Robot::from_urdf(path, "world", "gripper"); });
  EXPECT_NE(unknown.find("tip_link: no link named 'gripper' in '" + path + "'"), std::string::npos) << unknown;
  const std::string typo = message_of([&] { Robot::from_urdf(path, "world", "tool_0"); });
  EXPECT_NE(typo.find("closest: 'tool0'"), std::string::npos) << typo;
  for (const char* link : {"base_link", "link_4", "tool0", "valve_block"}) EXPECT_NE(unknown.find(link), std::string::npos);
  // Cut the document inside the joint_3 element: an XML error with a line.
  const std::string cut = xml.substr(0, xml.find("<joint name=\"joint_3\""));
  const std::string bad_xml = message_of([&] { Robot::from_urdf_string(cut, "world", "tool0", std::nullopt, "cut.urdf"); });
  EXPECT_NE(bad_xml.find("urdf cut.urdf: not well-formed XML at line"), std::string::npos) << bad_xml;
  // A URDF error that urdfdom reports without a position: the line of the joint it names.
  std::string no_child = xml;
  const size_t at = no_child.find("<child link=\"link_4\"/>");
  no_child.erase(at, std::string("<child link=\"link_4\"/>").size());
  const int line = 1 + static_cast<int>(std::count(xml.begin(), xml.begin() + xml.find("<joint name=\"joint_4\""), '\n'));
  const std::string bad_urdf = message_of([&] { Robot::from_urdf_string(no_child, "world", "tool0", std::nullopt, "x.urdf"); });
  EXPECT_NE(bad_urdf.find("urdf x.urdf: not a valid URDF robot description at line " + std::to_string(line) +
                          " (joint 'joint_4')"),
            std::string::npos)
      << bad_urdf;
}

}  // namespace
