// The points camera (docs/method.md s.9): G (through ViSP's interaction matrices) against
// central finite differences of the projection, the hot path's covariance against
// pixel_std^2 (G'G)^-1 with that G, the measurement and H against EyeInHandCamera, visibility at
// the image border, pose estimation from exact pixels, no allocation in evaluate, the
// estimate's second-order bias (docs/method.md s.9.1) against Box's formula with Hessians from
// finite differences of G and against a Monte Carlo of the estimator, tracking from a guess,
// bad input.
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <Eigen/Geometry>
#include <atomic>
#include <cmath>
#include <random>

#include "vsplan/camera.hpp"
#include "vsplan/point_camera.hpp"

#include <visp3/core/vpPoint.h>
#include <visp3/vision/vpPose.h>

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

using test_support::expect_invalid;

Mat3 random_rotation(std::mt19937_64& rng, double max_angle) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> a(0, max_angle);
  const Vec3 axis = Vec3(g(rng), g(rng), g(rng)).normalized();
  return Eigen::AngleAxisd(a(rng), axis).toRotationMatrix();
}

Mat4 pose(const Mat3& R, const Vec3& p) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = p;
  return T;
}

Mat3 detail_rotation(const Vec6& z) {
  const double a = z.tail<3>().norm();
  return a == 0 ? Mat3::Identity() : Mat3(Eigen::AngleAxisd(a, z.tail<3>() / a).toRotationMatrix());
}

Vec6 pose6_of(const Mat4& T) {
  const Eigen::AngleAxisd aa(Mat3(T.topLeftCorner<3, 3>()));
  Vec6 z;
  z << T.topRightCorner<3, 1>(), aa.angle() * aa.axis();
  return z;
}

// A non-planar set of 6 points and the square marker, seen from random poses in front.
std::vector<Mat> point_sets() {
  Mat cube(6, 3);
  cube << 0.03, 0.02, 0.0, -0.025, 0.03, 0.01, -0.03, -0.02, 0.0, 0.02, -0.03, -0.015, 0.0, 0.0, 0.03, 0.01, 0.01, -0.02;
  return {PointCamera::square_marker(0.05), cube};
}

const CameraIntrinsics kIntr(610.0, 590.0, 318.0, 243.0, 640, 480);

TEST(PointCamera, PixelJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(21);
  for (const Mat& P : point_sets()) {
    const PointCamera cam(Mat4::Identity(), kIntr, P, 0.5);
    for (int k = 0; k < 8; ++k) {
      std::uniform_real_distribution<double> u(-0.04, 0.04);
      const Mat4 cTo = pose(random_rotation(rng, k < 2 ? 1e-3 : 2.5), Vec3(u(rng), u(rng), 0.3 + 0.1 * k));
      const Vec6 z = pose6_of(cTo);
      const Mat G = cam.pixel_jacobian(z);
      ASSERT_EQ(G.rows(), 2 * P.rows());
      const double h = 1e-6;
      for (int j = 0; j < 6; ++j) {
        Vec6 zp = z, zm = z;
        zp[j] += h;
        zm[j] -= h;
        const Mat d = (cam.project(zp) - cam.project(zm)) / (2 * h);
        for (Eigen::Index i = 0; i < P.rows(); ++i) {
          EXPECT_NEAR(G(2 * i, j), d(i, 0), 1e-5 * (1 + std::abs(d(i, 0)))) << "pose " << k << " point " << i << " col " << j;
          EXPECT_NEAR(G(2 * i + 1, j), d(i, 1), 1e-5 * (1 + std::abs(d(i, 1)))) << "pose " << k << " point " << i << " col " << j;
        }
      }
      // The hot path's closed form against sigma^2 (G'G)^-1 with ViSP's G.
      const Mat6 N = cam.noise_cov_at(z);
      const Mat6 Nref = 0.25 * (G.transpose() * G).inverse();
      EXPECT_LT((N - Nref).norm(), 1e-9 * Nref.norm()) << "pose " << k;
      EXPECT_GT((N - Mat6(N.diagonal().asDiagonal())).cwiseAbs().maxCoeff(), 0.0) << "N is full";
    }
  }
}

TEST(PointCamera, MeasuresThePose6OfEyeInHandCamera) {
  std::mt19937_64 rng(22);
  const Robot robot = load_model("ur5");
  Vec q(6);
  q << 0.3, -1.2, 1.5, -1.7, -1.5, 0.4;
  const Mat4 eTc = pose(random_rotation(rng, 0.5), Vec3(0.01, 0.05, 0.02));
  const Mat4 bTo = robot.fk(q) * eTc * pose(random_rotation(rng, 0.6), Vec3(0.01, -0.02, 0.4));
  const PointCamera pc(eTc, kIntr, PointCamera::square_marker(0.06), 0.3);
  const EyeInHandCamera ec(eTc);
  EXPECT_LT((pc.measure(robot, q, bTo) - ec.measure(robot, q, bTo)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((pc.measurement_jacobian(robot, q, bTo) - ec.measurement_jacobian(robot, q, bTo)).cwiseAbs().maxCoeff(), 1e-12);
  ASSERT_TRUE(pc.visible(robot, q, bTo));
  const Mat uv = pc.pixels(robot, q, bTo);
  EXPECT_LT((uv - pc.project(pc.measure(robot, q, bTo))).cwiseAbs().maxCoeff(), 1e-12);
  const Mat6 N = pc.noise_cov(robot, q, bTo);
  EXPECT_LT((N - pc.noise_cov_at(pc.measure(robot, q, bTo))).norm(), 1e-12 * N.norm());
  // Exact pixels give back the pose, with or without a guess.
  const Vec6 z = pc.measure(robot, q, bTo);
  EXPECT_LT((pc.estimate_pose(uv) - z).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_LT((pc.estimate_pose(uv, Vec6(z + Vec6::Constant(0.01))) - z).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(PointCamera, VisibilityAtTheImageBorder) {
  for (double margin : {0.0, 12.0}) {
    const PointCamera cam(Mat4::Identity(), kIntr, PointCamera::square_marker(0.04), 0.5, margin);
    // Slide the marker along x until its right corners sit on the last visible column.
    const double Z = 0.5, h = 0.02;
    const double u_edge = kIntr.width - 1 - margin;
    const double x_edge = (u_edge - kIntr.u0) * Z / kIntr.px - h;
    for (double eps : {-1e-9, 1e-9}) {
      Vec6 z;
      z << x_edge + eps, 0, Z, 0, 0, 0;
      const bool inside = eps < 0;
      EXPECT_EQ(cam.visible_at(z), inside) << "margin " << margin << " eps " << eps;
      EXPECT_EQ(cam.visibility_problem(z).empty(), inside);
    }
    // And the top row (v = margin).
    const double y_edge = (margin - kIntr.v0) * Z / kIntr.py + h;
    for (double eps : {-1e-9, 1e-9}) {
      Vec6 z;
      z << 0, y_edge + eps, Z, 0, 0, 0;
      EXPECT_EQ(cam.visible_at(z), eps > 0) << "margin " << margin << " eps " << eps;
    }
  }
  // A target behind the camera, or one point of it behind.
  const PointCamera cam(Mat4::Identity(), kIntr, PointCamera::square_marker(0.04), 0.5);
  Vec6 z;
  z << 0, 0, -0.3, 0, 0, 0;
  EXPECT_FALSE(cam.visible_at(z));
  EXPECT_NE(cam.visibility_problem(z).find("behind"), std::string::npos);
  z << 0, 0, 0.01, 0, 1.5, 0;  // tilted so that one side is behind the camera plane
  EXPECT_FALSE(cam.visible_at(z));
}

TEST(PointCamera, EvaluateAllocatesNothingAndAgreesWithTheChecked) {
  const Robot robot = load_model("puma560");
  Vec q(6);
  q << 0.2, 0.5, -2.0, 0.1, -1.0, 0.3;
  Mat4 eTc = Mat4::Identity();
  eTc(2, 3) = 0.02;
  const Mat4 bTo = robot.fk(q) * eTc * pose(Eigen::AngleAxisd(0.3, Vec3(1, 2, 0).normalized()).toRotationMatrix(), Vec3(0.02, 0.01, 0.35));
  const PointCamera cam(eTc, kIntr, PointCamera::square_marker(0.05), 0.4);
  Eigen::Matrix<double, 6, 6> J, H;
  Eigen::Ref<Mat> Href(H);
  Mat4 bTe;
  Vec6 z;
  Mat6 N;
  robot.fk_jacobian(q, bTe, J);
  Vec6 b;
  g_allocs = 0;
  g_count = true;
  const bool ok = cam.evaluate(bTe, J, bTo, z, &Href, &N);
  const bool ok_b = cam.evaluate_with_bias(bTe, J, bTo, z, &Href, &N, &b);
  g_count = false;
  ASSERT_TRUE(ok);
  ASSERT_TRUE(ok_b);
  if (kCountsMallocs) EXPECT_EQ(g_allocs.load(), 0);
  EXPECT_LT((N - cam.noise_cov(robot, q, bTo)).norm(), 1e-12 * N.norm());
  EXPECT_LT((H - cam.measurement_jacobian(robot, q, bTo)).norm(), 1e-12);
  // The bias of the hot path is the checked one (the pose from bTe and from z differ by rounding).
  EXPECT_GT(b.norm(), 0.0);
  EXPECT_LT((b - cam.bias_at(z)).norm(), 1e-10 * b.norm());
  EXPECT_LT((b - cam.measurement_bias(robot, q, bTo)).norm(), 1e-10 * b.norm());
  // The paper's camera is unbiased.
  const EyeInHandCamera ec(eTc);
  Vec6 be = Vec6::Constant(1.0), ze;
  Mat6 Ne;
  ASSERT_TRUE(ec.evaluate_with_bias(bTe, J, bTo, ze, nullptr, &Ne, &be));
  EXPECT_EQ(be, Vec6::Zero());
  EXPECT_EQ(ec.measurement_bias(robot, q, bTo), Vec6::Zero());
}

// From noisy pixels, estimate_pose lands where ViSP's own Lagrange + virtual visual servoing
// lands (equal focal lengths: ViSP's normalised-coordinate residual is the pixel one scaled).
TEST(PointCamera, EstimatePoseAgreesWithVispVirtualVisualServoing) {
  std::mt19937_64 rng(23);
  std::normal_distribution<double> noise(0.0, 0.7);
  const CameraIntrinsics K(600, 600, 320, 240, 640, 480);
  for (const Mat& P : point_sets()) {
    const PointCamera cam(Mat4::Identity(), K, P, 0.7);
    for (int k = 0; k < 20; ++k) {
      std::uniform_real_distribution<double> u(-0.05, 0.05);
      const Vec6 z = pose6_of(pose(random_rotation(rng, 0.8), Vec3(u(rng), u(rng), 0.25 + 0.02 * k)));
      Mat uv = cam.project(z);
      for (Eigen::Index i = 0; i < uv.rows(); ++i) uv.row(i) += Eigen::RowVector2d(noise(rng), noise(rng));
      const Vec6 mine = cam.estimate_pose(uv);
      vpPose pose;
      for (Eigen::Index i = 0; i < P.rows(); ++i) {
        vpPoint p(P(i, 0), P(i, 1), P(i, 2));
        p.set_x((uv(i, 0) - K.u0) / K.px);
        p.set_y((uv(i, 1) - K.v0) / K.py);
        pose.addPoint(p);
      }
      vpHomogeneousMatrix M;
      pose.setVvsEpsilon(1e-16);
      pose.setVvsIterMax(500);
      pose.computePose(vpPose::LAGRANGE_VIRTUAL_VS, M);
      Mat4 T;
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) T(i, j) = M[i][j];
      const Vec6 visp = pose6_of(T);
      // ViSP stops on a small change of its residual, short of the minimum: it lands within a
      // hundredth of the estimate's own std of ours, and ours fits the pixels at least as well.
      const Vec6 sd = cam.noise_cov_at(z).diagonal().cwiseSqrt();
      EXPECT_LT(((mine - visp).array() / sd.array()).abs().maxCoeff(), 0.01) << "pose " << k << "\nmine " << mine.transpose() << "\nvisp " << visp.transpose();
      auto residual = [&](const Vec6& zz) { return (cam.project(zz) - uv).squaredNorm(); };
      EXPECT_LE(residual(mine), residual(visp) * (1 + 1e-7)) << "pose " << k;
      EXPECT_LT(((mine - z).array() / sd.array()).abs().maxCoeff(), 10.0) << "pose " << k;
    }
  }
}

// Box's second-order bias written out with full Hessians: Hess_i from central differences of
// the analytic G (pixel_jacobian, through ViSP), v_i = tr(A^-1 Hess_i), b = -(s^2/2) A^-1 G' v.
Vec6 box_bias_reference(const PointCamera& cam, const Vec6& z) {
  const Mat G = cam.pixel_jacobian(z);
  const Mat6 A = G.transpose() * G;
  const Mat6 Ainv = A.inverse();
  const Eigen::Index m = G.rows();
  std::vector<Mat6> hess(m, Mat6::Zero());
  for (int j = 0; j < 6; ++j) {
    const double h = 1e-6 * std::max(1.0, std::abs(z[j]));
    Vec6 zp = z, zm = z;
    zp[j] += h;
    zm[j] -= h;
    const Mat dG = (cam.pixel_jacobian(zp) - cam.pixel_jacobian(zm)) / (2 * h);
    for (Eigen::Index i = 0; i < m; ++i) hess[i].row(j) = dG.row(i);
  }
  Vec v(m);
  for (Eigen::Index i = 0; i < m; ++i) v[i] = (Ainv * 0.5 * (hess[i] + hess[i].transpose())).trace();
  return -0.5 * cam.pixel_std() * cam.pixel_std() * Ainv * (G.transpose() * v);
}

TEST(PointCamera, BiasMatchesBoxFormulaWithFiniteDifferenceHessians) {
  std::mt19937_64 rng(24);
  for (const Mat& P : point_sets()) {
    const PointCamera cam(Mat4::Identity(), kIntr, P, 0.8);
    for (int k = 0; k < 8; ++k) {
      std::uniform_real_distribution<double> u(-0.04, 0.04);
      const Vec6 z = pose6_of(pose(random_rotation(rng, k < 2 ? 1e-3 : 1.2), Vec3(u(rng), u(rng), 0.25 + 0.05 * k)));
      const Vec6 b = cam.bias_at(z), ref = box_bias_reference(cam, z);
      // In the estimate's own stds, so that metres and radians weigh alike.
      const Vec6 sd = cam.noise_cov_at(z).diagonal().cwiseSqrt();
      EXPECT_LT(((b - ref).array() / sd.array()).abs().maxCoeff(), 1e-6 * (ref.array() / sd.array()).abs().maxCoeff())
          << "pose " << k << "\nb   " << b.transpose() << "\nref " << ref.transpose();
      // Second order in the pixel noise.
      const PointCamera twice(Mat4::Identity(), kIntr, P, 1.6);
      EXPECT_LT((twice.bias_at(z) - 4.0 * b).norm(), 1e-9 * b.norm()) << "pose " << k;
    }
  }
}

// The bias against the mean error of the estimator over noisy pixels. Antithetic pairs (e, -e)
// cancel the first-order error exactly, so the pair means spread only by the second-order terms
// and 2x10^4 pairs resolve the bias to about a per cent of itself. Box's formula is the leading
// term of an expansion in the pixel noise; the residual tolerance (5 % of b) is for the next one.
void expect_bias_matches_monte_carlo(const PointCamera& cam, const Vec6& z, std::uint64_t seed, bool compare_estimate_pose) {
  ASSERT_TRUE(cam.visible_at(z));
  const Vec6 b = cam.bias_at(z);
  const Vec6 sd = cam.noise_cov_at(z).diagonal().cwiseSqrt();
  const Mat uv0 = cam.project(z);
  const Eigen::Index n = uv0.rows();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss;
  const int pairs = 20000;
  Vec6 sum = Vec6::Zero(), sum2 = Vec6::Zero();
  int far = 0, same = 0, mirror = 0;
  for (int r = 0; r < pairs; ++r) {
    Mat e(n, 2);
    for (Eigen::Index i = 0; i < n; ++i) e.row(i) << gauss(rng), gauss(rng);
    Vec6 pair = Vec6::Zero();
    for (double sgn : {1.0, -1.0}) {
      const Mat uv = uv0 + sgn * cam.pixel_std() * e;
      const Vec6 zt = cam.track_pose(uv, z);
      if (compare_estimate_pose && r < 250) {
        // estimate_pose with the true pose as its guess lands on the same minimum, or on a
        // planar marker's mirror pose where that fits the pixels better (the linear start; at 1 px
        // on 40 px, tilted, a fifth of the time).
        const Vec6 ze = cam.estimate_pose(uv, z);
        auto residual = [&](const Vec6& zz) { return (cam.project(zz) - uv).squaredNorm(); };
        if (((ze - zt).array() / sd.array()).abs().maxCoeff() < 1e-6)
          ++same;
        else if (residual(ze) < residual(zt))
          ++mirror;
      }
      if (((zt - z).array() / sd.array()).abs().maxCoeff() > 8) ++far;
      pair += 0.5 * (zt - z);
    }
    sum += pair;
    sum2 += pair.cwiseProduct(pair);
  }
  // Tracking from the truth stays near it (at 1 px on 40 px, one estimate in ~10^4 lands past
  // 8 stds, where the true pose's basin is barely a minimum any more).
  EXPECT_LE(far, 2);
  if (compare_estimate_pose) EXPECT_EQ(same + mirror, 500) << same << " the same, " << mirror << " mirror poses";
  const Vec6 mean = sum / pairs;
  const Vec6 se = ((sum2 / pairs - mean.cwiseProduct(mean)) / (pairs - 1)).cwiseSqrt();
  for (int j = 0; j < 6; ++j)
    EXPECT_LT(std::abs(mean[j] - b[j]), 4 * se[j] + 0.05 * std::abs(b[j]))
        << "component " << j << ": Monte Carlo " << mean[j] << " +- " << se[j] << ", Box " << b[j];
  // The bias is resolved: the depth's is many standard errors from zero, and a sizeable
  // fraction of the estimate's std.
  EXPECT_GT(std::abs(b[2]), 30 * se[2]);
  EXPECT_GT(std::abs(b[2]), 0.05 * sd[2]);
}

TEST(PointCamera, BiasMatchesMonteCarloOfEstimatePose) {
  const CameraIntrinsics K(600, 600, 320, 240, 640, 480);
  // 1 px on a small far marker (3 cm at 0.45 m, 40 px), tilted by 25 and 15 degrees.
  const PointCamera small(Mat4::Identity(), K, PointCamera::square_marker(0.03), 1.0);
  const Mat3 tilt = (Eigen::AngleAxisd(-15 * M_PI / 180, Vec3::UnitY()) * Eigen::AngleAxisd(25 * M_PI / 180, Vec3::UnitX()))
                        .toRotationMatrix();
  expect_bias_matches_monte_carlo(small, pose6_of(pose(tilt, Vec3(0.03, -0.02, 0.45))), 25, true);
  // The capture pose of the points scenario: 4 cm at 0.15 m seen square on, 0.5 px.
  const PointCamera near(Mat4::Identity(), K, PointCamera::square_marker(0.04), 0.5);
  expect_bias_matches_monte_carlo(near, pose6_of(pose(Mat3::Identity(), Vec3(0.0, 0.0, 0.15))), 26, false);
}

// Tracking from a guess stays in the guess's basin: a planar marker seen obliquely has a mirror
// pose that the linear initialisation of estimate_pose without a guess sometimes picks; the
// simulated measurement starts from the truth and never does.
TEST(PointCamera, TrackingFromTheTruthDoesNotFlip) {
  const CameraIntrinsics K(600, 600, 320, 240, 640, 480);
  const PointCamera cam(Mat4::Identity(), K, PointCamera::square_marker(0.04), 0.5);
  const Vec6 z = pose6_of(pose(Eigen::AngleAxisd(28 * M_PI / 180, Vec3(1, 0, 0)).toRotationMatrix(), Vec3(0.0, 0.0, 0.45)));
  const Vec6 sd = cam.noise_cov_at(z).diagonal().cwiseSqrt();
  std::mt19937_64 rng(26);
  std::normal_distribution<double> gauss;
  const Mat uv0 = cam.project(z);
  int flips_tracked = 0;
  for (int r = 0; r < 3000; ++r) {
    Mat uv = uv0;
    for (int i = 0; i < 4; ++i) uv.row(i) += cam.pixel_std() * Eigen::RowVector2d(gauss(rng), gauss(rng));
    if (((cam.track_pose(uv, z) - z).array() / sd.array()).abs().maxCoeff() > 8) ++flips_tracked;
  }
  EXPECT_EQ(flips_tracked, 0);
  // The simulated measurement: at the true pose, the same estimate as track_pose from the truth.
  Rng r1(7, 8), r2(7, 8);
  const Mat4 bTo = pose(detail_rotation(z), z.head<3>());
  int far = 0;
  for (int k = 0; k < 2000; ++k) {
    Vec6 m;
    ASSERT_TRUE(cam.sample_measurement(Mat4::Identity(), bTo, r1, m));
    Mat uv = uv0;
    for (int i = 0; i < 4; ++i) {
      uv(i, 0) += cam.pixel_std() * r2.normal();
      uv(i, 1) += cam.pixel_std() * r2.normal();
    }
    EXPECT_LT((m - cam.track_pose(uv, z)).cwiseAbs().maxCoeff(), 1e-9) << k;
    if (((m - z).array() / sd.array()).abs().maxCoeff() > 8) ++far;
  }
  EXPECT_EQ(far, 0);
  // Bad input is named.
  expect_invalid([&] { cam.track_pose(Mat::Zero(3, 2), z); }, "pixels");
  Vec6 bad = z;
  bad[1] = NAN;
  expect_invalid([&] { cam.track_pose(uv0, bad); }, "guess");
}

TEST(PointCamera, BadInputIsNamed) {
  const Mat sq = PointCamera::square_marker(0.05);
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, sq.topRows(3), 0.5); }, "points");
  Mat line(4, 3);
  line << 0, 0, 0, 0.01, 0.01, 0, 0.02, 0.02, 0, 0.03, 0.03, 0;
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, line, 0.5); }, "collinear");
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, Mat::Zero(4, 3), 0.5); }, "points");
  Mat nan = sq;
  nan(1, 1) = NAN;
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, nan, 0.5); }, "points");
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, sq, 0.0); }, "pixel_std");
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, sq, -1.0); }, "pixel_std");
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, sq, 0.5, -1.0); }, "margin_px");
  expect_invalid([&] { PointCamera(Mat4::Identity(), kIntr, sq, 0.5, 300.0); }, "margin_px");
  expect_invalid([&] { PointCamera(2.0 * Mat4::Identity(), kIntr, sq, 0.5); }, "hand_eye");
  for (int f = 0; f < 6; ++f) {
    CameraIntrinsics k = kIntr;
    const char* name[] = {"px", "py", "u0", "v0", "width", "height"};
    if (f == 0) k.px = 0;
    if (f == 1) k.py = -5;
    if (f == 2) k.u0 = 0;
    if (f == 3) k.v0 = NAN;
    if (f == 4) k.width = 0;
    if (f == 5) k.height = -1;
    expect_invalid([&] { PointCamera(Mat4::Identity(), k, sq, 0.5); }, name[f]);
  }
  expect_invalid([] { PointCamera::square_marker(0.0); }, "side");
  const PointCamera cam(Mat4::Identity(), kIntr, sq, 0.5);
  expect_invalid([&] { cam.estimate_pose(Mat::Zero(3, 2)); }, "pixels");
  Mat px = Mat::Constant(4, 2, 100.0);
  px(2, 1) = NAN;
  expect_invalid([&] { cam.estimate_pose(px); }, "pixels");
  // Not visible at the query: named, and the problem said.
  const Robot robot = load_model("ur5");
  const Vec q = Vec::Zero(6);
  const Mat4 off_image = robot.fk(q) * pose(Mat3::Identity(), Vec3(0.5, 0.0, 0.3));
  expect_invalid([&] { cam.noise_cov(robot, q, off_image); }, "outside the image");
  const Mat4 behind = robot.fk(q) * pose(Mat3::Identity(), Vec3(0.0, 0.0, -0.3));
  expect_invalid([&] { cam.noise_cov(robot, q, behind); }, "target");
  expect_invalid([&] { cam.pixels(robot, q, behind); }, "target");
  EXPECT_FALSE(cam.visible(robot, q, behind));
}

}  // namespace
}  // namespace vsplan
