// LQG-MP (docs/method.md s.3-5): the propagated R_t against a Monte Carlo of the linearised
// closed loop (LQR on the estimate, Kalman filter in predict/update form), on the fixed-size 6-
// and 7-DOF paths; the fast path against a reference written with general matrices (6, 7 and
// 5 DOF, the last on the dynamic-size path, with steps out of view); the gains against the
// general matrix formulas; the filter's consistency; the tool statistics; the means driven by a
// biased camera (docs/method.md s.9.1) against the reference's F_t recursion and a Monte Carlo,
// and the belief unchanged by a zero bias; input checks.
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/QR>
#include <cmath>
#include <random>
#include <string>

#include "paper_scene.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/point_camera.hpp"

namespace vsplan {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct Scene {
  Model model;
  RowMat q;
};

// The paper's set-up: target = tool pose at the goal, camera 15 cm behind and 5 cm beside
// the flange, a straight joint-space line of `steps` periods.
Scene capture_scene(const Robot& robot, const Vec& q_goal, const Vec& q_start, const Vec& sigma, int steps,
                    const CameraNoise& noise = CameraNoise()) {
  Mat4 eTc = Mat4::Identity();
  eTc.block<3, 1>(0, 3) << 0.0, 0.05, -0.15;
  Model model(robot, EyeInHandCamera(eTc, noise), robot.fk(q_goal), sigma, 0.05);
  RowMat q(steps + 1, robot.dof());
  for (int t = 0; t <= steps; ++t) {
    const double s = static_cast<double>(t) / steps;
    q.row(t) = ((1 - s) * q_start + s * q_goal).transpose();
  }
  return {model, q};
}

Scene puma(int steps, const CameraNoise& noise = CameraNoise()) {
  Vec g(6), s(6), sigma(6);
  g << 86.0, 52.17, -158.17, -8.0, -82.0, 0.0;
  s << 85.2, 52.6, -117.0, -19.8, -113.9, 3.6;
  sigma << 0.01, 0.05, 0.03, 0.02, 0.01, 0.02;
  return capture_scene(load_model("puma560"), g * kDeg, s * kDeg, sigma * kDeg, steps, noise);
}

// The paper scene seen by a points camera: a 4 cm marker 5 cm beside the grasp point, as the
// shipped points scenario (biased measurements, docs/method.md s.9.1).
Scene points_scene(int steps, double pixel_std = 0.5) {
  const test_support::PaperScene p;
  const Mat pts = PointCamera::square_marker(0.04).rowwise() + Eigen::RowVector3d(0.0, 0.05, 0.0);
  const PointCamera cam(p.eTc, CameraIntrinsics(600, 600, 320, 240, 640, 480), pts, pixel_std, 5.0);
  return {Model(p.robot, cam, p.bTo, p.sigma, 0.05), p.straight(steps)};
}

// A points camera whose measurements are taken as unbiased (b = 0).
class UnbiasedPointCamera : public PointCamera {
 public:
  using PointCamera::PointCamera;
  explicit UnbiasedPointCamera(const PointCamera& c) : PointCamera(c) {}
  bool evaluate_with_bias(const Mat4& bTe, const Eigen::Ref<const Mat>& J, const Mat4& bTo, Vec6& z, Eigen::Ref<Mat>* H,
                          Mat6* noise_cov, Vec6* bias) const override {
    if (bias) bias->setZero();
    return evaluate(bTe, J, bTo, z, H, noise_cov);
  }
  std::shared_ptr<Camera> clone() const override { return std::make_shared<UnbiasedPointCamera>(*this); }
};

Scene arm7(int steps) {
  const Robot r = Robot::from_urdf(std::string(VSPLAN_TEST_DATA_DIR) + "/arm7_redundant.urdf", "arm7_link0", "arm7_hand_tcp");
  Vec g(7), d(7), sigma(7);
  g << 0.3, 0.6, -0.2, -1.4, 0.1, 1.9, 0.4;
  d << 0.1, -0.15, 0.1, 0.2, -0.1, 0.1, 0.2;
  sigma << 0.02, 0.05, 0.03, 0.02, 0.01, 0.02, 0.04;
  return capture_scene(r, g, g + d, sigma * kDeg, steps);
}

// Samples the linearised closed loop with the engine's gains, the measurement biased by b_t
// (docs/method.md s.9.1; zero for the paper's camera), and compares the sample covariance of
// [xb_l; xt_l] with R_l, element by element within 5 standard errors, and the sample mean of
// xb_l with m_x,l within 5 standard errors. Returns the largest |m_x,l| in standard errors.
double monte_carlo_check(const Scene& s, double alpha, double beta, const Mat& P0) {
  const Belief b = propagate(s.model, s.q, alpha, beta, P0);
  const LqgGains& g = b.gains();
  const int n = s.model.dof(), l = b.steps(), runs = 20000;
  const double tau = s.model.tau();
  const Vec sigma = s.model.joint_noise_std();
  std::mt19937_64 rng(2022);
  std::normal_distribution<double> gauss;
  const Mat C0 = Eigen::LLT<Mat>(P0).matrixL();
  Mat sum = Mat::Zero(2 * n, 2 * n);
  Vec ysum = Vec::Zero(2 * n);
  Vec xb(n), xt(n), e(n), w(6), y(2 * n);
  std::vector<Mat6> Nl(l + 1, Mat6::Zero());
  for (int t = 1; t <= l; ++t)
    if (g.visible[t]) Nl[t] = Eigen::LLT<Mat6>(g.noise_cov[t]).matrixL();
  for (int r = 0; r < runs; ++r) {
    for (int i = 0; i < n; ++i) e[i] = gauss(rng);
    xb = C0 * e;
    xt.setZero();
    for (int t = 1; t <= l; ++t) {
      const Vec ub = g.L[t - 1] * xt;
      for (int i = 0; i < n; ++i) xb[i] += tau * ub[i] + sigma[i] * gauss(rng);
      const Vec pred = xt + tau * ub;
      if (!g.visible[t]) {
        xt = pred;
        continue;
      }
      for (int i = 0; i < 6; ++i) w[i] = gauss(rng);
      const Vec zb = g.H[t] * xb + g.bias[t] + Nl[t] * w;
      xt = pred + g.K[t] * (zb - g.H[t] * pred);
    }
    y << xb, xt;
    ysum += y;
    sum.noalias() += y * y.transpose();
  }
  const Vec ymean = ysum / runs;
  const Mat Rmc = sum / runs - ymean * ymean.transpose();
  const Mat R = b.R(l);
  double worst = 0;
  for (int i = 0; i < 2 * n; ++i)
    for (int j = 0; j < 2 * n; ++j) {
      const double se = std::sqrt((R(i, i) * R(j, j) + R(i, j) * R(i, j)) / runs);
      worst = std::max(worst, std::abs(Rmc(i, j) - R(i, j)) / se);
    }
  EXPECT_LT(worst, 5.0) << "max |R_mc - R| / se";
  double worst_mean = 0, largest = 0;
  for (int i = 0; i < n; ++i) {
    const double se = std::sqrt(R(i, i) / runs);
    worst_mean = std::max(worst_mean, std::abs(ymean[i] - b.state_mean(l)[i]) / se);
    largest = std::max(largest, std::abs(b.state_mean(l)[i]) / se);
  }
  EXPECT_LT(worst_mean, 5.0) << "max |mean_mc - m_x| / se";
  return largest;
}

TEST(Lqg, MonteCarloOfTheLinearisedLoopSixDof) {
  const Scene s = puma(20);
  monte_carlo_check(s, 1.0, 1.0, s.model.motion_cov());
  Mat P0 = Mat::Identity(6, 6) * std::pow(0.3 * kDeg, 2);
  P0(0, 1) = P0(1, 0) = 0.5 * P0(0, 0);
  monte_carlo_check(s, 10.0, 0.2, P0);
}

TEST(Lqg, MonteCarloOfTheLinearisedLoopWithABiasedCamera) {
  const Scene s = points_scene(20);
  // The bias moves the final state by many standard errors of the Monte Carlo's mean with the
  // shipped scenario's weights (the tracker corrects a third of the estimated deviation per
  // period); with beta = 1 (5 %) the estimate's pull on the state is weaker.
  EXPECT_GT(monte_carlo_check(s, 1.0, 0.01, s.model.motion_cov()), 10.0);
  EXPECT_GT(monte_carlo_check(s, 1.0, 1.0, s.model.motion_cov()), 2.0);
}

TEST(Lqg, MonteCarloOfTheLinearisedLoopSevenDof) {
  const Scene s = arm7(15);
  monte_carlo_check(s, 2.0, 0.5, s.model.motion_cov());
}

TEST(Lqg, GainsMatchTheGeneralFormulas) {
  const Scene s = puma(12);
  const double alpha = 3.0, beta = 0.7, tau = s.model.tau();
  const Belief b = propagate(s.model, s.q, alpha, beta);
  const LqgGains& g = b.gains();
  const int n = 6, l = b.steps();
  ASSERT_EQ(g.L.size(), static_cast<size_t>(l));
  ASSERT_EQ(g.K.size(), static_cast<size_t>(l + 1));
  // LQR, docs/method.md s.3, with full matrices.
  const Mat I = Mat::Identity(n, n), A = I, B = tau * I, C = alpha * I, D = beta * I;
  Mat S = C;
  for (int t = l - 1; t >= 0; --t) {
    const Mat L = -(B.transpose() * S * B + D).inverse() * B.transpose() * S * A;
    EXPECT_LT((L - g.L[t]).cwiseAbs().maxCoeff(), 1e-12 * L.cwiseAbs().maxCoeff()) << "t = " << t;
    S = C + A.transpose() * S * A + A.transpose() * S * B * L;
  }
  // Kalman, docs/method.md s.3, in the textbook form (the Joseph form equals it for the optimal K).
  Mat P = s.model.motion_cov();
  EXPECT_EQ(g.K[0], Mat::Zero(n, 6));
  for (int t = 1; t <= l; ++t) {
    const Mat Pm = P + s.model.motion_cov();
    const Mat H = s.model.camera().measurement_jacobian(s.model.robot(), s.q.row(t).transpose(), s.model.target());
    const Mat N = s.model.camera().noise_cov(s.model.robot(), s.q.row(t).transpose(), s.model.target());
    const Mat K = Pm * H.transpose() * (H * Pm * H.transpose() + N).inverse();
    P = (I - K * H) * Pm;
    EXPECT_LT((K - g.K[t]).cwiseAbs().maxCoeff(), 1e-8 * K.cwiseAbs().maxCoeff()) << "t = " << t;
    EXPECT_LT((P - g.P[t]).cwiseAbs().maxCoeff(), 1e-8 * P.cwiseAbs().maxCoeff()) << "t = " << t;
  }
  // compute_gains is the same computation without R.
  const LqgGains g2 = compute_gains(s.model, s.q, alpha, beta);
  for (int t = 1; t <= l; ++t) EXPECT_EQ(g2.K[t], g.K[t]);
  EXPECT_EQ(g2.P[l], g.P[l]);
}

TEST(Lqg, BeliefIsConsistent) {
  for (const Scene& s : {puma(30), arm7(10)}) {
    const Belief b = propagate(s.model, s.q);
    const int n = s.model.dof();
    Mat E(n, 2 * n);
    E << Mat::Identity(n, n), -Mat::Identity(n, n);
    for (int t = 0; t <= b.steps(); ++t) {
      const Mat R = b.R(t);
      EXPECT_EQ(R, R.transpose());
      EXPECT_EQ(Mat(b.state_cov(t)), Mat(R.topLeftCorner(n, n)));
      // cov(xb - xt) is the filter's P_t.
      const Mat P = b.gains().P[t];
      EXPECT_LT((E * R * E.transpose() - P).cwiseAbs().maxCoeff(), 1e-8 * P.cwiseAbs().maxCoeff()) << "t = " << t;
      // Tool statistics at x*_t (docs/method.md s.5).
      const Vec q = s.q.row(t).transpose();
      EXPECT_LT((Vec3(b.ee_mean(t)) - s.model.robot().fk(q).topRightCorner<3, 1>()).norm(), 1e-14);
      const Mat Jp = s.model.robot().jacobian(q).topRows(3);
      const Mat Sig = Jp * b.state_cov(t) * Jp.transpose();
      EXPECT_LT((Mat(b.ee_cov(t)) - Sig).cwiseAbs().maxCoeff(), 1e-12 * Sig.cwiseAbs().maxCoeff());
    }
    EXPECT_EQ(Mat(b.R(0).bottomRows(n)), Mat::Zero(n, 2 * n));
    EXPECT_EQ(b.u_nominal().row(b.steps()), RowMat::Zero(1, n));
    EXPECT_LT((b.u_nominal().row(0) - (s.q.row(1) - s.q.row(0)) / s.model.tau()).norm(), 1e-12);
    const auto [center, axes] = b.ellipsoid(b.steps(), 3.0);
    EXPECT_LT((axes * axes.transpose() - 9.0 * Mat3(b.ee_cov(b.steps()))).cwiseAbs().maxCoeff(),
              1e-9 * Mat3(b.ee_cov(b.steps())).cwiseAbs().maxCoeff());
    EXPECT_EQ(center, Vec3(b.ee_mean(b.steps())));
  }
}

// ---------------------------------------------------------------- the fast path against a reference

// LQG-MP written out as docs/method.md s.3-5 and s.10 state it, with general matrices: the
// LQR recursion with A, B, C, D, the Kalman filter in Joseph form with S^-1 from a Cholesky
// solve, F_t and G_t formed in full and R_t = F R F' + G blkdiag(M, N) G'; the mean of
// [xb; xt] by the same F_t, m_t = F_t m_{t-1} + [0; K_t b_t] (s.9.1). The camera is asked
// through its public calls (visible, measurement_jacobian, noise_cov, measurement_bias).
struct Reference {
  std::vector<Mat> L, K, H, P, R;
  std::vector<Vec> mx;           // m_x,t, docs/method.md s.9.1
  std::vector<Vec6> bias;
  std::vector<Vec3> ee_nominal;
  std::vector<Mat6> N;
  std::vector<bool> visible;
  std::vector<Vec3> ee_mean;
  std::vector<Mat3> ee_cov;
};

Reference reference_lqgmp(const Model& m, const RowMat& q, double alpha, double beta, const Mat& P0) {
  const int n = m.dof(), l = static_cast<int>(q.rows()) - 1;
  const double tau = m.tau();
  const Mat I = Mat::Identity(n, n), A = I, B = tau * I, C = alpha * I, D = beta * I, V = I;
  const Mat W = Mat::Identity(6, 6), M = m.motion_cov(), Z = Mat::Zero(n, n);
  Reference r;
  r.L.resize(l);
  Mat S = C;
  for (int t = l - 1; t >= 0; --t) {
    r.L[t] = -(B.transpose() * S * B + D).llt().solve(B.transpose() * S * A);
    S = C + A.transpose() * S * A + A.transpose() * S * B * r.L[t];
  }
  Mat P = P0, R = Mat::Zero(2 * n, 2 * n);
  R.topLeftCorner(n, n) = P0;
  Vec mean = Vec::Zero(2 * n);
  for (int t = 0; t <= l; ++t) {
    const Vec qt = q.row(t).transpose();
    const bool seen = m.camera().visible(m.robot(), qt, m.target());
    const Mat H = seen ? m.camera().measurement_jacobian(m.robot(), qt, m.target()) : Mat(Mat::Zero(6, n));
    const Mat6 N = seen ? m.camera().noise_cov(m.robot(), qt, m.target()) : Mat6(Mat6::Zero());
    const Vec6 bt = seen ? m.camera().measurement_bias(m.robot(), qt, m.target()) : Vec6(Vec6::Zero());
    Mat K = Mat::Zero(n, 6);
    if (t > 0) {
      const Mat Pm = A * P * A.transpose() + V * M * V.transpose();
      if (seen) {
        const Mat Sk = H * Pm * H.transpose() + W * N * W.transpose();
        K = Sk.llt().solve(H * Pm).transpose();
      }
      const Mat IKH = I - K * H;
      P = IKH * Pm * IKH.transpose() + K * N * K.transpose();
      P = 0.5 * (P + P.transpose()).eval();
      const Mat BL = B * r.L[t - 1];
      Mat F(2 * n, 2 * n), G(2 * n, n + 6), Q = Mat::Zero(n + 6, n + 6);
      F << A, BL, K * H * A, A + BL - K * H * A;
      G << V, Mat::Zero(n, 6), K * H * V, K * W;
      Q.topLeftCorner(n, n) = M;
      Q.bottomRightCorner(6, 6) = N;
      R = F * R * F.transpose() + G * Q * G.transpose();
      R = 0.5 * (R + R.transpose()).eval();
      Vec drive = Vec::Zero(2 * n);
      drive.tail(n) = K * bt;
      mean = F * mean + drive;
    }
    r.K.push_back(K);
    r.H.push_back(H);
    r.N.push_back(N);
    r.P.push_back(P);
    r.R.push_back(R);
    r.visible.push_back(seen);
    r.bias.push_back(bt);
    r.mx.push_back(mean.head(n));
    const Mat Jp = m.robot().jacobian(qt).topRows(3);
    r.ee_nominal.push_back(m.robot().fk(qt).topRightCorner<3, 1>());
    r.ee_mean.push_back(r.ee_nominal.back() + Jp * mean.head(n));
    r.ee_cov.push_back(Jp * R.topLeftCorner(n, n) * Jp.transpose());
  }
  return r;
}

// max |a - b| / max |b| (0 when both are zero).
double rel_diff(const Mat& a, const Mat& b) {
  const double scale = b.cwiseAbs().maxCoeff(), diff = (a - b).cwiseAbs().maxCoeff();
  return scale == 0 ? diff : diff / scale;
}

// A random SPD P0 of the size of the joint noise: Q diag(d) Q' with eigenvalues from 0.1 to 2
// times (0.1 deg)^2 and a random rotation Q.
Mat random_p0(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss;
  std::uniform_real_distribution<double> unif(0.1, 2.0);
  Mat G(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) G(i, j) = gauss(rng);
  const Mat Q = Eigen::HouseholderQR<Mat>(G).householderQ();
  Vec d(n);
  for (int i = 0; i < n; ++i) d[i] = unif(rng) * std::pow(0.1 * kDeg, 2);
  Mat P0 = Q * d.asDiagonal() * Q.transpose();
  return 0.5 * (P0 + P0.transpose());
}

// Compares propagate and compute_gains with the reference at every step, to 1e-12 of each
// quantity's largest entry; returns the number of steps without a measurement.
int expect_matches_reference(const Model& m, const RowMat& q, double alpha, double beta, const Mat& P0) {
  const Belief b = propagate(m, q, alpha, beta, P0);
  const LqgGains gains = compute_gains(m, q, alpha, beta, P0);
  const Reference r = reference_lqgmp(m, q, alpha, beta, P0);
  const LqgGains& g = b.gains();
  const int n = m.dof(), l = b.steps();
  const double tol = 1e-12;
  EXPECT_EQ(l, q.rows() - 1);
  EXPECT_EQ(g.dof, n);
  EXPECT_EQ(g.steps, l);
  EXPECT_EQ(g.P0, P0);
  EXPECT_EQ(g.alpha, alpha);
  EXPECT_EQ(g.beta, beta);
  int blind = 0;
  for (int t = 0; t <= l; ++t) {
    if (t < l) EXPECT_LT(rel_diff(g.L[t], r.L[t]), tol) << "L, t = " << t;
    EXPECT_EQ(b.visible(t), r.visible[t]) << "t = " << t;
    blind += r.visible[t] ? 0 : 1;
    EXPECT_LT(rel_diff(g.H[t], r.H[t]), tol) << "H, t = " << t;
    EXPECT_LT(rel_diff(g.noise_cov[t], r.N[t]), tol) << "N, t = " << t;
    EXPECT_LT(rel_diff(g.K[t], r.K[t]), tol) << "K, t = " << t;
    EXPECT_LT(rel_diff(g.P[t], r.P[t]), tol) << "P, t = " << t;
    EXPECT_LT(rel_diff(b.R(t), r.R[t]), tol) << "R, t = " << t;
    EXPECT_LT(rel_diff(b.state_cov(t), r.R[t].topLeftCorner(n, n)), tol) << "X, t = " << t;
    EXPECT_LT(rel_diff(b.ee_cov(t), r.ee_cov[t]), tol) << "ee_cov, t = " << t;
    EXPECT_LT((Vec3(b.ee_mean(t)) - r.ee_mean[t]).norm(), 1e-14) << "t = " << t;
    EXPECT_LT((Vec3(b.ee_nominal(t)) - r.ee_nominal[t]).norm(), 1e-14) << "t = " << t;
    EXPECT_LT(rel_diff(g.bias[t], r.bias[t]), tol) << "bias, t = " << t;
    EXPECT_LT(rel_diff(b.state_mean(t), r.mx[t]), 1e-11) << "m_x, t = " << t;
    if (!g.biased) {
      // An unbiased camera: no mean propagation, the tool mean is g(x*_t) exactly.
      EXPECT_EQ(Vec(b.state_mean(t)), Vec::Zero(n)) << "t = " << t;
      EXPECT_EQ(Vec3(b.ee_mean(t)), Vec3(b.ee_nominal(t))) << "t = " << t;
    }
    // The public accessors and the buffers are the same data, R exactly symmetric.
    EXPECT_EQ(b.R(t), b.R(t).transpose()) << "t = " << t;
    EXPECT_EQ(Mat(b.state_cov(t)), Mat(b.R(t).topLeftCorner(n, n))) << "t = " << t;
    EXPECT_EQ(Mat(b.R(t)), Mat(Eigen::Map<const Mat>(b.R_buffer().data() + size_t(t) * 4 * n * n, 2 * n, 2 * n)));
    // compute_gains is the same pass without R.
    if (t < l) EXPECT_EQ(gains.L[t], g.L[t]);
    EXPECT_EQ(gains.K[t], g.K[t]) << "t = " << t;
    EXPECT_EQ(gains.P[t], g.P[t]) << "t = " << t;
    EXPECT_EQ(gains.H[t], g.H[t]) << "t = " << t;
    EXPECT_EQ(gains.visible[t], g.visible[t]) << "t = " << t;
  }
  return blind;
}

TEST(Lqg, FastPathMatchesTheReferenceSixDof) {
  const test_support::PaperScene scene;
  const Model& m = *scene.model;
  const RowMat q = scene.straight(40);
  EXPECT_EQ(expect_matches_reference(m, q, 1.0, 1.0, m.motion_cov()), 0);
  EXPECT_EQ(expect_matches_reference(m, q, 4.0, 0.3, random_p0(6, 7)), 0);
  // The target out of view from step 12 to 21 (docs/method.md s.10), then seen again.
  RowMat away = q;
  away.middleRows(12, 10).col(0).array() += M_PI / 2;
  away.middleRows(12, 10).col(4).array() += M_PI / 2;
  EXPECT_EQ(expect_matches_reference(m, away, 2.0, 0.5, random_p0(6, 8)), 10);
}

TEST(Lqg, FastPathMatchesTheReferenceWithABiasedCamera) {
  const Scene s = points_scene(40);
  const Model& m = s.model;
  EXPECT_EQ(expect_matches_reference(m, s.q, 1.0, 0.01, m.motion_cov()), 0);
  EXPECT_EQ(expect_matches_reference(m, s.q, 4.0, 0.3, random_p0(6, 11)), 0);
  // Out of view from step 12 to 21 (no update, no bias there), then seen again.
  RowMat away = s.q;
  away.middleRows(12, 10).col(0).array() += M_PI / 2;
  away.middleRows(12, 10).col(4).array() += M_PI / 2;
  EXPECT_EQ(expect_matches_reference(m, away, 2.0, 0.5, random_p0(6, 12)), 10);
  const Belief b = propagate(m, s.q, 1.0, 0.01);
  EXPECT_TRUE(b.gains().biased);
  const Vec3 shift = Vec3(b.ee_mean(40)) - Vec3(b.ee_nominal(40));
  EXPECT_GT(shift.norm(), 1e-3 * std::sqrt(Mat3(b.ee_cov(40)).trace())) << "the bias moves the predicted mean";
  for (int t = 0; t <= 40; ++t)
    if (b.visible(t)) EXPECT_GT(b.gains().bias[t].norm(), 0.0) << t;
}

// A zero bias changes nothing: with the same points camera taken as unbiased, every covariance and
// gain is bit-identical, the means are zero and the tool mean is g(x*_t); the biased belief's
// ee_nominal is that mean.
TEST(Lqg, ZeroBiasLeavesTheBeliefUnchanged) {
  const Scene s = points_scene(30);
  const auto& pc = dynamic_cast<const PointCamera&>(s.model.camera());
  const Model plain(s.model.robot(), UnbiasedPointCamera(pc), s.model.target(), s.model.joint_noise_std(), s.model.tau());
  const Belief b = propagate(s.model, s.q, 1.0, 0.01), u = propagate(plain, s.q, 1.0, 0.01);
  EXPECT_TRUE(b.gains().biased);
  EXPECT_FALSE(u.gains().biased);
  EXPECT_EQ(b.R_buffer(), u.R_buffer());
  EXPECT_EQ(b.state_cov_buffer(), u.state_cov_buffer());
  EXPECT_EQ(b.ee_cov_buffer(), u.ee_cov_buffer());
  EXPECT_EQ(b.ee_nominal_buffer(), u.ee_nominal_buffer());
  EXPECT_EQ(u.ee_mean_buffer(), u.ee_nominal_buffer());
  EXPECT_EQ(u.state_mean_buffer(), std::vector<double>(u.state_mean_buffer().size(), 0.0));
  EXPECT_NE(b.ee_mean_buffer(), b.ee_nominal_buffer());
  for (int t = 0; t <= b.steps(); ++t) {
    EXPECT_EQ(b.gains().K[t], u.gains().K[t]) << t;
    EXPECT_EQ(b.gains().P[t], u.gains().P[t]) << t;
    EXPECT_EQ(u.gains().bias[t], Vec6::Zero()) << t;
  }
  EXPECT_EQ(Vec(b.state_mean(0)), Vec::Zero(6));
}

TEST(Lqg, FastPathMatchesTheReferenceSevenAndFiveDof) {
  const Scene s7 = arm7(25);
  EXPECT_EQ(expect_matches_reference(s7.model, s7.q, 1.5, 0.8, random_p0(7, 9)), 0);
  const Robot so101 = Robot::from_urdf(std::string(VSPLAN_TEST_DATA_DIR) + "/so101_like.urdf", "base_link",
                                       "gripper_frame_link");
  ASSERT_EQ(so101.dof(), 5);
  Vec g(5), d(5), sigma(5);
  g << 0.3, 0.5, 0.6, 0.5, 0.2;
  d << 0.05, -0.08, 0.06, 0.1, -0.05;
  sigma << 0.03, 0.05, 0.04, 0.02, 0.03;
  const Scene s5 = capture_scene(so101, g, g + d, sigma * kDeg, 25);
  EXPECT_EQ(expect_matches_reference(s5.model, s5.q, 1.0, 1.0, s5.model.motion_cov()), 0);
  EXPECT_EQ(expect_matches_reference(s5.model, s5.q, 3.0, 0.4, random_p0(5, 10)), 0);
}

using vsplan::test_support::expect_invalid;

TEST(Lqg, BadInputIsNamed) {
  const Scene s = puma(10);
  const Model& m = s.model;
  expect_invalid([&] { propagate(m, s.q.topRows(1)); }, "q_traj");
  expect_invalid([&] { propagate(m, s.q.leftCols(5)); }, "q_traj");
  RowMat bad = s.q;
  bad(4, 1) = NAN;
  expect_invalid([&] { propagate(m, bad); }, "row 4");
  expect_invalid([&] { propagate(m, s.q, 0.0, 1.0); }, "alpha");
  expect_invalid([&] { propagate(m, s.q, 1.0, -2.0); }, "beta");
  expect_invalid([&] { compute_gains(m, s.q, NAN, 1.0); }, "alpha");
  expect_invalid([&] { propagate(m, s.q, 1.0, 1.0, Mat(-Mat::Identity(6, 6))); }, "P0");
  expect_invalid([&] { propagate(m, s.q, 1.0, 1.0, Mat(Mat::Identity(5, 5))); }, "P0");
  RowMat away = s.q;
  away.bottomRows(4).col(0).array() += M_PI / 2;
  away.bottomRows(4).col(4).array() += M_PI / 2;
  // docs/method.md s.10: where the target is out of view there is no update, K_t = 0.
  const Belief blind = propagate(m, away);
  for (int t = 0; t <= blind.steps(); ++t) {
    const bool seen = m.camera().visible(m.robot(), away.row(t).transpose(), m.target());
    EXPECT_EQ(blind.visible(t), seen) << t;
    if (!seen) {
      EXPECT_EQ(blind.gains().K[t].cwiseAbs().maxCoeff(), 0.0) << t;
      if (t > 0) EXPECT_LT((blind.gains().P[t] - blind.gains().P[t - 1] - m.motion_cov()).cwiseAbs().maxCoeff(), 1e-18);
    }
  }
  EXPECT_FALSE(blind.visible(7));
  EXPECT_TRUE(blind.visible(5));
  const Belief b = propagate(m, s.q);
  expect_invalid([&] { b.state_cov(11); }, "t");
  expect_invalid([&] { b.ee_cov(-1); }, "t");
  expect_invalid([&] { b.ellipsoid(0, 0.0); }, "k");
}

TEST(Lqg, ZeroMotionNoiseStaysFinite) {
  // M = 0 and P0 = 0: no uncertainty at all, and no NaN from the filter.
  Scene s = puma(8);
  const Model quiet(s.model.robot(), s.model.camera(), s.model.target(), Vec::Zero(6), s.model.tau());
  const Belief b = propagate(quiet, s.q);
  for (int t = 0; t <= b.steps(); ++t) {
    EXPECT_TRUE(b.R(t).allFinite());
    EXPECT_EQ(b.R(t).cwiseAbs().maxCoeff(), 0.0);
  }
}

}  // namespace
}  // namespace vsplan
