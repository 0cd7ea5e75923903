// The eye-in-hand camera (docs/method.md s.1-2): H against central finite differences of the
// measurement on several arms and random hand-eye transforms, the hot path against ViSP's
// measure and an Eigen angle-axis, the noise formula, input checks, and no allocation in
// the per-period evaluation.
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <Eigen/Geometry>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>

#include "vsplan/model.hpp"

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpThetaUVector.h>
#include <visp3/core/vpTranslationVector.h>

// Counts heap allocations made by this thread while `g_count` is set (glibc: the real
// allocator stays reachable as __libc_malloc), so that the hot path can be shown to allocate nothing.
// Not under AddressSanitizer (scripts/test-sanitizers): there malloc is ASan's, and blocks from
// __libc_malloc freed through it abort the program at start-up; the count is then not checked.
namespace {
std::atomic<long> g_allocs{0};
thread_local bool g_count = false;
}  // namespace
#include "sanitizers.hpp"
#if VSPLAN_TEST_UNDER_ASAN
constexpr bool kCountsMallocs = false;
#else
constexpr bool kCountsMallocs = true;
extern "C" void* __libc_malloc(size_t);
extern "C" void* malloc(size_t n) {
  if (g_count) ++g_allocs;
  return __libc_malloc(n);
}
#endif

namespace vsplan {
namespace {

Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

Mat4 pose(const Mat3& R, const Vec3& p) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = p;
  return T;
}

Robot dh7() {
  std::vector<DHRow> rows = {{0, M_PI / 2, 0.33, 0.1},  {0.3, 0, 0, -0.2},       {0.25, M_PI / 2, 0, 0},
                             {0, -M_PI / 2, 0.4, 0.3},  {0, M_PI / 2, 0, 0},      {0, -M_PI / 2, 0.1, 0},
                             {0, 0, 0.08, 0.5}};
  return Robot::from_dh(rows, false, std::nullopt, std::nullopt, "dh7");
}

std::vector<Robot> arms() {
  std::vector<Robot> r = {load_model("puma560"), load_model("ur5"), load_model("ur10"), dh7()};
  r.push_back(Robot::from_urdf(std::string(VSPLAN_TEST_DATA_DIR) + "/arm7_redundant.urdf", "arm7_link0", "arm7_hand_tcp"));
  r.push_back(Robot::from_urdf(std::string(VSPLAN_TEST_DATA_DIR) + "/arm6_industrial.urdf", "base_link", "tool0"));
  return r;
}

struct Scene {
  Vec q;
  Mat4 eTc, bTo;
};

// A random configuration and hand-eye transform, and a target in front of the camera whose
// c_R_o is a rotation by `angle` about a random axis.
Scene make_scene(const Robot& robot, std::mt19937_64& rng, double angle) {
  std::uniform_real_distribution<double> u(-1.2, 1.2), p(-0.1, 0.1);
  Scene s;
  s.q = Vec(robot.dof());
  for (int i = 0; i < robot.dof(); ++i) s.q[i] = u(rng);
  s.eTc = pose(random_rotation(rng), Vec3(p(rng), p(rng), p(rng)));
  std::normal_distribution<double> g;
  const Vec3 axis = Vec3(g(rng), g(rng), g(rng)).normalized();
  const Mat4 cTo = pose(Eigen::AngleAxisd(angle, axis).toRotationMatrix(), Vec3(0.05, -0.03, 0.45));
  s.bTo = robot.fk(s.q) * s.eTc * cTo;
  return s;
}

TEST(Camera, JacobianMatchesCentralFiniteDifferences) {
  std::mt19937_64 rng(11);
  for (const Robot& robot : arms()) {
    for (double angle : {0.0, 1e-8, 1e-3, 0.3, 1.4, 2.6, 3.1, 3.14}) {
      const Scene s = make_scene(robot, rng, angle);
      const EyeInHandCamera cam(s.eTc);
      const Mat H = cam.measurement_jacobian(robot, s.q, s.bTo);
      ASSERT_EQ(H.rows(), 6);
      ASSERT_EQ(H.cols(), robot.dof());
      const double h = 1e-6;
      for (int j = 0; j < robot.dof(); ++j) {
        Vec qp = s.q, qm = s.q;
        qp[j] += h;
        qm[j] -= h;
        const Vec6 fd = (cam.measure(robot, qp, s.bTo) - cam.measure(robot, qm, s.bTo)) / (2 * h);
        EXPECT_LT((H.col(j) - fd).cwiseAbs().maxCoeff(), 1e-7)
            << robot.name() << " theta = " << angle << " joint " << j << "\nH:  " << H.col(j).transpose()
            << "\nfd: " << fd.transpose();
      }
    }
  }
}

TEST(Camera, HotPathAgreesWithVispAndEigen) {
  std::mt19937_64 rng(12);
  const Robot robot = load_model("ur5");
  for (double angle : {0.0, 1e-9, 0.5, 2.0, 3.0, 3.1405, 3.14159}) {
    const Scene s = make_scene(robot, rng, angle);
    const EyeInHandCamera cam(s.eTc);
    Mat4 bTe;
    Mat J(6, 6), H(6, 6);
    robot.fk_jacobian(s.q, bTe, J);
    Eigen::Ref<Mat> Href(H);
    Vec6 z;
    Mat6 var;
    ASSERT_TRUE(cam.evaluate(bTe, J, s.bTo, z, &Href, &var));
    const Vec6 zv = cam.measure(robot, s.q, s.bTo);
    EXPECT_LT((z - zv).cwiseAbs().maxCoeff(), 1e-12) << "theta = " << angle;
    // Independent: ViSP's cTo and theta-u (ViSP 3.5 keeps only about half the digits within
    // 1e-3 of theta = pi, so there only to 1e-6).
    {
      vpHomogeneousMatrix bTe_v, eTc_v, bTo_v;
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
          bTe_v[i][j] = bTe(i, j);
          eTc_v[i][j] = s.eTc(i, j);
          bTo_v[i][j] = s.bTo(i, j);
        }
      const vpHomogeneousMatrix cTo_v = (bTe_v * eTc_v).inverse() * bTo_v;
      const vpThetaUVector tu_v(cTo_v.getRotationMatrix());
      const vpTranslationVector t_v = cTo_v.getTranslationVector();
      const double tol = angle > 3.1 ? 1e-6 : 1e-12;
      for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(z[i], t_v[i], 1e-12) << "theta = " << angle;
        EXPECT_NEAR(z[3 + i], tu_v[i], tol) << "theta = " << angle;
      }
    }
    // Independent: cTo with Eigen's inverse, theta-u from Eigen's angle-axis.
    const Mat4 cTo = (bTe * s.eTc).inverse() * s.bTo;
    const Eigen::AngleAxisd aa(Mat3(cTo.topLeftCorner<3, 3>()));
    EXPECT_LT((z.head<3>() - cTo.topRightCorner<3, 1>()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((z.tail<3>() - aa.angle() * aa.axis()).cwiseAbs().maxCoeff(), 1e-9) << "theta = " << angle;
    EXPECT_NEAR(z.tail<3>().norm(), angle, 1e-9);
    EXPECT_LT((H - cam.measurement_jacobian(robot, s.q, s.bTo)).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(Camera, NoiseFollowsTheFormula) {
  std::mt19937_64 rng(13);
  const Robot robot = load_model("puma560");
  CameraNoise n;
  n.k_xy = 0.01;
  n.k_z = 0.02;
  n.k_rxy = 0.3;
  n.k_rz = 0.4;
  n.floor_t = 1e-3;
  n.floor_r = 2e-3;
  const Scene s = make_scene(robot, rng, 0.4);
  const EyeInHandCamera cam(s.eTc, n);
  const Vec3 t = cam.measure(robot, s.q, s.bTo).head<3>();
  const double d = t.norm(), phi = std::acos(t.z() / d);
  Vec6 stds;
  stds << 0.01 * d + 1e-3, 0.01 * d + 1e-3, 0.02 * d + 1e-3, 0.3 * phi * phi + 2e-3, 0.3 * phi * phi + 2e-3,
      0.4 * phi * phi + 2e-3;
  const Mat6 N = cam.noise_cov(robot, s.q, s.bTo);
  EXPECT_LT((N - Mat6(stds.array().square().matrix().asDiagonal())).cwiseAbs().maxCoeff(), 1e-12 * N.maxCoeff());

  Vec6 c;
  c << 1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3;
  const EyeInHandCamera constant(s.eTc, CameraNoise::constant_noise(c));
  EXPECT_EQ(constant.noise_cov(robot, s.q, s.bTo), Mat6(c.array().square().matrix().asDiagonal()));
}

TEST(Camera, EvaluateAllocatesNothing) {
  std::mt19937_64 rng(14);
  const Robot robot = load_model("puma560");
  const Scene s = make_scene(robot, rng, 1.0);
  const EyeInHandCamera cam(s.eTc);
  Eigen::Matrix<double, 6, 6> J, H;
  Eigen::Ref<Mat> Href(H);
  Mat4 bTe;
  Vec6 z;
    Mat6 var;
  g_allocs = 0;
  g_count = true;
  robot.fk_jacobian(s.q, bTe, J);
  const bool ok = cam.evaluate(bTe, J, s.bTo, z, &Href, &var);
  g_count = false;
  EXPECT_TRUE(ok);
  if (kCountsMallocs) EXPECT_EQ(g_allocs.load(), 0);
  // The counter works: a dynamic matrix does allocate.
  g_count = true;
  Mat big(50, 50);
  g_count = false;
  if (kCountsMallocs) EXPECT_GT(g_allocs.load(), 0);
  EXPECT_EQ(big.rows(), 50);
}

using vsplan::test_support::expect_invalid;

TEST(Camera, TargetBehindTheCameraIsAnError) {
  std::mt19937_64 rng(15);
  const Robot robot = load_model("ur5");
  const Scene s = make_scene(robot, rng, 0.1);
  const Mat4 behind = robot.fk(s.q) * s.eTc * pose(Mat3::Identity(), Vec3(0, 0.1, -0.3));
  const EyeInHandCamera cam(s.eTc);
  expect_invalid([&] { cam.measure(robot, s.q, behind); }, "front of the camera");
  expect_invalid([&] { cam.measurement_jacobian(robot, s.q, behind); }, "front of the camera");
  expect_invalid([&] { cam.noise_cov(robot, s.q, behind); }, "front of the camera");
  Mat4 bTe;
  Mat J(6, 6);
  robot.fk_jacobian(s.q, bTe, J);
  Vec6 z;
  EXPECT_FALSE(cam.evaluate(bTe, J, behind, z, nullptr, nullptr));
}

TEST(Camera, BadInputIsNamed) {
  for (const char* name : {"k_xy", "k_z", "k_rxy", "k_rz", "floor_t", "floor_r"}) {
    CameraNoise n;
    if (std::string(name) == "k_xy") n.k_xy = -1;
    if (std::string(name) == "k_z") n.k_z = -1;
    if (std::string(name) == "k_rxy") n.k_rxy = -1;
    if (std::string(name) == "k_rz") n.k_rz = -1;
    if (std::string(name) == "floor_t") n.floor_t = -1;
    if (std::string(name) == "floor_r") n.floor_r = -1;
    expect_invalid([&] { n.validate(); }, name);
    expect_invalid([&] { EyeInHandCamera(Mat4::Identity(), n); }, name);
  }
  CameraNoise zero_floor;
  zero_floor.floor_r = 0;
  expect_invalid([&] { zero_floor.validate(); }, "floor_r");
  expect_invalid([&] { CameraNoise::constant_noise(Vec6::Zero()); }, "stds");
  Mat4 skewed = Mat4::Identity();
  skewed(0, 1) = 0.2;
  expect_invalid([&] { EyeInHandCamera c(skewed); }, "hand_eye");

  const Robot robot = load_model("puma560");
  const EyeInHandCamera cam(Mat4::Identity());
  const Mat4 target = robot.fk(Vec::Zero(6));
  Vec sigma = Vec::Constant(6, 1e-4);
  expect_invalid([&] { Model(robot, cam, target, sigma, 0.0); }, "tau");
  expect_invalid([&] { Model(robot, cam, target, sigma, -0.1); }, "tau");
  expect_invalid([&] { Model(robot, cam, target, Vec::Constant(5, 1e-4), 0.05); }, "joint_noise_std");
  sigma[2] = -1e-4;
  expect_invalid([&] { Model(robot, cam, target, sigma, 0.05); }, "joint_noise_std");
  sigma[2] = NAN;
  expect_invalid([&] { Model(robot, cam, target, sigma, 0.05); }, "joint_noise_std");
  expect_invalid([&] { Model(robot, cam, 2.0 * target, Vec::Constant(6, 1e-4), 0.05); }, "target");
  const Model m(robot, cam, target, Vec::Constant(6, 2e-4), 0.05);
  EXPECT_EQ(m.motion_cov(), Mat(Vec::Constant(6, 4e-8).asDiagonal()));
  expect_invalid([&] { cam.measure(robot, Vec::Zero(5), target); }, "q");
}

}  // namespace
}  // namespace vsplan
