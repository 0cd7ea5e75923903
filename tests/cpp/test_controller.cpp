// CaptureController: the filter against a plain re-implementation of docs/method.md s.3, gating,
// predict-only steps, limits, done/abort, bad input, thread safety, and a step that
// allocates nothing.
//
// The no-allocation test is armed twice over. (1) This unit is compiled with
// EIGEN_RUNTIME_NO_MALLOC and an eigen_assert that records failures, and the controller's
// step is defined inline in controller.hpp, so the step under test is compiled right here
// with Eigen's allocation check active. (2) malloc itself is interposed (glibc) and counts
// every heap allocation of the process while armed, including any inside libvsplan.so or
// the C++ runtime. A sanity test shows that both guards do catch an allocation.
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <string>
#include <thread>

namespace {
std::atomic<long> g_eigen_assert_failures{0};
}
inline void vsplan_test_note_eigen_assert() { g_eigen_assert_failures.fetch_add(1); }
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) ((x) ? (void)0 : vsplan_test_note_eigen_assert())

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "vsplan/controller.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/robot.hpp"

// ---------------------------------------------------------------- counting malloc (glibc)
// Not under AddressSanitizer (scripts/test-sanitizers): there malloc is ASan's, and blocks from
// __libc_malloc freed through it abort the program at start-up. Only guard (1) is armed there.
#include "sanitizers.hpp"
namespace {
std::atomic<bool> g_malloc_armed{false};
std::atomic<long> g_mallocs{0};
}  // namespace
#if VSPLAN_TEST_UNDER_ASAN
constexpr bool kCountsMallocs = false;
#else
constexpr bool kCountsMallocs = true;
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}
namespace {
inline void note_malloc() {
  if (g_malloc_armed.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace
extern "C" {
void* malloc(std::size_t n) {
  note_malloc();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  note_malloc();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  note_malloc();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t a, std::size_t n) {
  note_malloc();
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  note_malloc();
  return __libc_memalign(a, n);
}
int posix_memalign(void** p, std::size_t a, std::size_t n) {
  note_malloc();
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12;
}
}
#endif

namespace {

using namespace vsplan;

/// Both guards armed for the lifetime of the object.
struct NoHeap {
  long eigen0, malloc0;
  NoHeap() : eigen0(g_eigen_assert_failures.load()), malloc0(g_mallocs.load()) {
    Eigen::internal::set_is_malloc_allowed(false);
    g_malloc_armed = true;
  }
  ~NoHeap() { release(); }
  void release() {
    g_malloc_armed = false;
    Eigen::internal::set_is_malloc_allowed(true);
  }
  long eigen_failures() const { return g_eigen_assert_failures.load() - eigen0; }
  long mallocs() const { return g_mallocs.load() - malloc0; }
};

constexpr double kDeg = M_PI / 180.0;

Vec deg(std::initializer_list<double> v) {
  Vec out(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double x : v) out[i++] = x * kDeg;
  return out;
}

/// The paper scenario (python/vsplan/data/scenarios/paper.toml).
struct Scenario {
  Robot robot = load_model("puma560");
  Vec q_start = deg({85.4, 76.4, -156.0, -14.2, -80.8, -3.4});
  Vec q_goal = deg({86.0, 52.17, -158.17, -8.0, -82.0, 0.0});
  Model model = make_model();

  Model make_model() const {
    Mat4 eTc = Mat4::Identity();
    eTc(1, 3) = 0.05;
    eTc(2, 3) = -0.15;
    const Vec sigma = deg({0.01, 0.05, 0.03, 0.02, 0.01, 0.02});
    return Model(robot, EyeInHandCamera(eTc, CameraNoise()), robot.fk(q_goal), sigma, 0.05);
  }
  /// Straight joint path start -> goal with a smooth (1 - cos) profile, l steps.
  RowMat trajectory(int l) const {
    RowMat q(l + 1, 6);
    for (int t = 0; t <= l; ++t) {
      const double s = 0.5 * (1.0 - std::cos(M_PI * t / l));
      q.row(t) = (q_start + s * (q_goal - q_start)).transpose();
    }
    return q;
  }
  Vec6 measure(const Vec& q) const { return model.camera().measure(model.robot(), q, model.target()); }
};

/// docs/method.md s.3 written out plainly: K from a dense inverse, P by the Joseph form, every
/// step online (the controller uses the stored gains while it can).
struct PlainFilter {
  const LqgGains& g;
  double tau;
  Mat M;
  Vec xt, ub;
  Mat P;
  int t = 0;
  PlainFilter(const LqgGains& gains, double tau_, const Mat& M_, const Mat& P0)
      : g(gains), tau(tau_), M(M_), xt(Vec::Zero(gains.dof)), ub(Vec::Zero(gains.dof)), P(P0) {}
  Vec step(const Vec6* z, const RowMat& u_nom) {
    const int n = g.dof;
    if (t > 0) {
      xt = xt + tau * ub;
      Mat Pm = P + M;
      if (z) {
        const Mat& H = g.H[t];
        Mat S = H * Pm * H.transpose();
        S += Mat(g.noise_cov[t]);
        Mat K = Pm * H.transpose() * S.inverse();
        xt = xt + K * (*z - g.z_nominal[t] - H * xt);
        Mat I = Mat::Identity(n, n);
        P = (I - K * H) * Pm * (I - K * H).transpose() + K * Mat(g.noise_cov[t]) * K.transpose();
      } else {
        P = Pm;
      }
    }
    ub = g.L[t] * xt;
    const Vec u = u_nom.row(t).transpose() + ub;
    ++t;
    return u;
  }
};

RowMat nominal_controls(const RowMat& q, double tau) {
  const Eigen::Index l = q.rows() - 1;
  return (q.bottomRows(l) - q.topRows(l)) / tau;
}

class ControllerTest : public ::testing::Test {
 protected:
  Scenario sc;
  RowMat q = sc.trajectory(40);
};

TEST(ChiSquare6, QuantileInvertsTheCdf) {
  for (double p : {1e-6, 0.01, 0.5, 0.9, 0.999, 0.999999}) {
    const double x = chi_square6_quantile(p);
    if (p < 0.5) EXPECT_NEAR(chi_square6_cdf(x) / p, 1.0, 1e-13) << p;
    else EXPECT_NEAR(chi_square6_sf(x) / (1 - p), 1.0, 1e-12) << p;
  }
  // The cdf against a numerical integral of the density x^2 e^{-x/2} / 16 (Simpson).
  for (double x : {0.01, 0.5, 3.0, 12.0, 30.0}) {
    const int n = 20000;
    double s = 0;
    for (int i = 0; i <= n; ++i) {
      const double u = x * i / n, w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
      s += w * u * u * std::exp(-0.5 * u) / 16.0;
    }
    EXPECT_NEAR(chi_square6_cdf(x), s * x / (3.0 * n), 1e-12) << x;
  }
  EXPECT_NEAR(chi_square6_cdf(7.0) + chi_square6_sf(7.0), 1.0, 1e-15);
  // scipy.stats.chi2.ppf(0.999, 6)
  EXPECT_NEAR(chi_square6_quantile(0.999), 22.457744484825323, 1e-12);
  EXPECT_EQ(ControllerOptions().gate_threshold, chi_square6_quantile(0.999));
  EXPECT_THROW(chi_square6_quantile(1.0), std::invalid_argument);
  EXPECT_THROW(chi_square6_quantile(0.0), std::invalid_argument);
}

TEST_F(ControllerTest, MatchesThePlainFilterWithDropoutsAndStoredGains) {
  CaptureController c(sc.model, q);
  ControllerOptions o;
  const Mat P0 = check_trajectory_and_p0(sc.model, q, std::nullopt);
  PlainFilter ref(c.gains(), sc.model.tau(), sc.model.motion_cov(), P0);
  const RowMat u_nom = nominal_controls(q, sc.model.tau());
  // A true state off the nominal by a fixed small deviation, measured without noise; a dropout
  // at step 25 switches the controller from the stored gains to the online covariance.
  const Vec dev = deg({0.02, -0.03, 0.02, 0.01, -0.02, 0.03});
  for (int t = 0; t < 40; ++t) {
    const Vec x = q.row(t).transpose() + dev;
    const Vec6 z = sc.measure(x);
    const bool drop = (t == 25 || t == 26);
    const Vec u = drop ? Vec(c.step()) : Vec(c.step(z));
    const Vec ur = ref.step(drop ? nullptr : &z, u_nom);
    ASSERT_LT((u - ur).cwiseAbs().maxCoeff(), 1e-10) << "t = " << t;
    ASSERT_LT((c.estimate() - ref.xt).cwiseAbs().maxCoeff(), 1e-12) << "t = " << t;
    ASSERT_LT((c.covariance() - ref.P).cwiseAbs().maxCoeff(), 1e-15) << "t = " << t;
    if (t > 0 && !drop) {
      EXPECT_TRUE(c.last_flags() & kStepMeasurementUsed) << t;
    }
  }
  EXPECT_TRUE(c.done());
  EXPECT_EQ(c.missing(), 2);
  EXPECT_EQ(c.rejected(), 0);
  // The estimate has converged towards the true deviation (noise-free measurements).
  EXPECT_LT((c.estimate() - dev).norm(), 0.5 * dev.norm());
}

TEST_F(ControllerTest, StoredGainsEqualTheOnlineCovarianceWhenNothingIsMissed) {
  CaptureController c(sc.model, q);
  for (int t = 0; t < 40; ++t) {
    c.step(sc.measure(q.row(t).transpose()));
    EXPECT_LT((c.covariance() - c.gains().P[t]).cwiseAbs().maxCoeff(), 1e-18);
  }
}

TEST_F(ControllerTest, GatesAnOutlierAndTreatsItAsMissing) {
  CaptureController a(sc.model, q), b(sc.model, q);
  const Vec dev = deg({0.02, -0.03, 0.02, 0.01, -0.02, 0.03});
  for (int t = 0; t < 20; ++t) {
    const Vec6 z = sc.measure(q.row(t).transpose() + dev);
    if (t == 12) {
      Vec6 bad = z;
      bad[0] += 0.3;      // 30 cm off: hundreds of sigmas
      bad[4] -= 0.2;
      a.step(bad);
      b.step();
      EXPECT_TRUE(a.last_flags() & kStepMeasurementRejected);
      EXPECT_FALSE(a.last_flags() & kStepMeasurementUsed);
      EXPECT_GT(a.last_mahalanobis2(), 1e3);
      EXPECT_EQ(a.rejected(), 1);
    } else {
      a.step(z);
      b.step(z);
      if (t > 0) EXPECT_LT(a.last_mahalanobis2(), a.options().gate_threshold) << t;
    }
    ASSERT_EQ(a.estimate(), b.estimate()) << t;
    ASSERT_EQ(a.covariance(), b.covariance()) << t;
    ASSERT_EQ(a.command(), b.command()) << t;
  }
  EXPECT_EQ(a.rejected(), 1);
  EXPECT_EQ(b.rejected(), 0);
  EXPECT_EQ(b.missing(), 1);

  // With the gate open (inf) the same outlier is used and pulls the estimate.
  ControllerOptions open;
  open.gate_threshold = std::numeric_limits<double>::infinity();
  open.abort_deviation = std::numeric_limits<double>::infinity();
  CaptureController c(sc.model, q, open);
  for (int t = 0; t < 13; ++t) {
    Vec6 z = sc.measure(q.row(t).transpose() + dev);
    if (t == 12) z[0] += 0.3;
    c.step(z);
  }
  EXPECT_TRUE(c.last_flags() & kStepMeasurementUsed);
  EXPECT_EQ(c.rejected(), 0);
  EXPECT_GT((c.estimate() - a.estimate()).norm(), 1e-3);
}

TEST_F(ControllerTest, PredictOnlyStepsGrowTheCovarianceByM) {
  CaptureController c(sc.model, q);
  const RowMat u_nom = nominal_controls(q, sc.model.tau());
  const Mat M = sc.model.motion_cov();
  Mat P = c.covariance();
  for (int t = 0; t < 40; ++t) {
    const Vec u = c.step();
    EXPECT_TRUE(c.last_flags() & kStepMeasurementMissing);
    if (t > 0) P += M;
    EXPECT_LT((c.covariance() - P).cwiseAbs().maxCoeff(), 1e-18);
    // No information: the estimate stays at the nominal, the command is the nominal one.
    EXPECT_EQ(c.estimate(), Vec::Zero(6));
    EXPECT_LT((u - u_nom.row(t).transpose()).cwiseAbs().maxCoeff(), 1e-15);
  }
  EXPECT_EQ(c.missing(), 40);
  EXPECT_TRUE(c.done());
}

TEST_F(ControllerTest, SpeedAndAccelerationLimits) {
  const RowMat u_nom = nominal_controls(q, sc.model.tau());
  ControllerOptions o;
  const double vmax = 0.5 * u_nom.cwiseAbs().maxCoeff();
  const double amax = 0.5 * ((u_nom.bottomRows(39) - u_nom.topRows(39)).cwiseAbs().maxCoeff() / sc.model.tau());
  o.max_joint_speed = Vec::Constant(6, vmax);
  o.max_joint_accel = Vec::Constant(6, amax);
  o.abort_deviation = std::numeric_limits<double>::infinity();   // an abort would drop to zero at once
  o.check_limits = false;   // a nominal trajectory faster than the limits, to see the clipping
  CaptureController c(sc.model, q, o);
  Vec prev = Vec::Zero(6);
  bool any_limited = false;
  for (int t = 0; t < 40; ++t) {
    const Vec u = c.step();
    EXPECT_LE(u.cwiseAbs().maxCoeff(), vmax * (1 + 1e-12)) << t;
    EXPECT_LE((u - prev).cwiseAbs().maxCoeff(), amax * sc.model.tau() * (1 + 1e-12)) << t;
    any_limited = any_limited || (c.last_flags() & kStepLimited);
    prev = u;
  }
  EXPECT_TRUE(any_limited);
  EXPECT_GT(c.limited(), 0);
  // Clipping moves the arm off the nominal: the prediction uses the command actually sent,
  // so the estimate carries the lag (tau * sum of the clipped differences).
  EXPECT_GT(c.estimate().norm(), 1e-3);

  // Limits that never bind change nothing.
  ControllerOptions wide;
  wide.max_joint_speed = Vec::Constant(6, 1e3);
  wide.max_joint_accel = Vec::Constant(6, 1e6);
  CaptureController a(sc.model, q, wide), b(sc.model, q);
  for (int t = 0; t < 40; ++t) {
    const Vec6 z = sc.measure(q.row(t).transpose());
    EXPECT_EQ(Vec(a.step(z)), Vec(b.step(z)));
    EXPECT_FALSE(a.last_flags() & kStepLimited);
  }
}

TEST_F(ControllerTest, DoneAfterTheTrajectoryThenZeroCommands) {
  CaptureController c(sc.model, q);
  for (int t = 0; t < 40; ++t) {
    EXPECT_FALSE(c.done());
    EXPECT_EQ(c.t(), t);
    c.step(sc.measure(q.row(t).transpose()));
  }
  EXPECT_TRUE(c.done());
  EXPECT_TRUE(c.last_flags() & kStepDone);
  const Vec est = c.estimate();
  const Vec u = c.step(sc.measure(q.row(40).transpose()));
  EXPECT_EQ(u, Vec::Zero(6));
  EXPECT_TRUE(c.last_flags() & kStepAfterEnd);
  EXPECT_TRUE(c.last_flags() & kStepDone);
  EXPECT_EQ(c.estimate(), est);
  EXPECT_EQ(c.t(), 40);
  c.reset();
  EXPECT_FALSE(c.done());
  EXPECT_EQ(c.t(), 0);
  EXPECT_EQ(c.missing() + c.rejected(), 0);
}

TEST_F(ControllerTest, AbortsOnALargeEstimatedDeviation) {
  ControllerOptions o;
  o.gate_threshold = std::numeric_limits<double>::infinity();
  o.abort_deviation = 2.0 * kDeg;
  CaptureController c(sc.model, q, o);
  const Vec dev = Vec::Constant(6, 4.0 * kDeg);
  int t = 0;
  for (; t < 40 && !c.aborted(); ++t) c.step(sc.measure(q.row(t).transpose() + dev));
  ASSERT_TRUE(c.aborted());
  EXPECT_TRUE(c.last_flags() & kStepAborted);
  EXPECT_EQ(c.command(), Vec::Zero(6));
  EXPECT_GT(c.estimate().cwiseAbs().maxCoeff(), 2.0 * kDeg);
  EXPECT_FALSE(c.done());
  const Vec u = c.step(sc.measure(q.row(t).transpose()));
  EXPECT_EQ(u, Vec::Zero(6));
  EXPECT_TRUE(c.last_flags() & kStepAfterEnd);
  EXPECT_TRUE(c.last_flags() & kStepAborted);
}

TEST_F(ControllerTest, BadMeasurementsAreRejectedAndCounted) {
  CaptureController c(sc.model, q), ref(sc.model, q);
  c.step(sc.measure(q.row(0).transpose()));
  ref.step(sc.measure(q.row(0).transpose()));
  Vec short_z = Vec::Zero(5);
  c.step(short_z);
  EXPECT_TRUE(c.last_flags() & kStepMeasurementInvalid);
  Vec6 nan_z = sc.measure(q.row(2).transpose());
  nan_z[3] = std::nan("");
  c.step(nan_z);
  EXPECT_TRUE(c.last_flags() & kStepMeasurementInvalid);
  Vec6 inf_z = sc.measure(q.row(3).transpose());
  inf_z[0] = std::numeric_limits<double>::infinity();
  c.step(inf_z.data());
  EXPECT_EQ(c.invalid(), 3);
  EXPECT_EQ(c.rejected(), 3);
  EXPECT_EQ(c.missing(), 0);
  for (int i = 0; i < 3; ++i) ref.step();
  EXPECT_EQ(c.estimate(), ref.estimate());
  EXPECT_EQ(c.covariance(), ref.covariance());
  EXPECT_TRUE(c.estimate().allFinite());
  c.step(static_cast<const double*>(nullptr));
  EXPECT_TRUE(c.last_flags() & kStepMeasurementMissing);
}

TEST_F(ControllerTest, BadConstructionInputThrowsNamingTheArgument) {
  auto message = [&](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  const RowMat narrow = q.leftCols(5);
  EXPECT_NE(message([&] { CaptureController(sc.model, narrow); }).find("q_traj"), std::string::npos);
  const RowMat one = q.topRows(1);
  EXPECT_NE(message([&] { CaptureController(sc.model, one); }).find("q_traj"), std::string::npos);
  ControllerOptions o;
  o.max_joint_speed = Vec::Constant(5, 1.0);
  EXPECT_NE(message([&] { CaptureController(sc.model, q, o); }).find("max_joint_speed"), std::string::npos);
  o = ControllerOptions();
  o.max_joint_accel = Vec::Constant(6, -1.0);
  EXPECT_NE(message([&] { CaptureController(sc.model, q, o); }).find("max_joint_accel"), std::string::npos);
  o = ControllerOptions();
  o.gate_threshold = -1;
  EXPECT_NE(message([&] { CaptureController(sc.model, q, o); }).find("gate_threshold"), std::string::npos);
  o = ControllerOptions();
  o.abort_deviation = 0;
  EXPECT_NE(message([&] { CaptureController(sc.model, q, o); }).find("abort_deviation"), std::string::npos);
  o = ControllerOptions();
  o.beta = 0;
  EXPECT_NE(message([&] { CaptureController(sc.model, q, o); }).find("beta"), std::string::npos);
}

// ---------------------------------------------------------------- no heap in the step

TEST(NoHeapGuard, CatchesAnAllocation) {
  NoHeap guard;
  Vec v(64);            // a dynamic vector: one heap allocation
  v.setOnes();
  const double s = v.sum();
  guard.release();
  EXPECT_EQ(s, 64.0);
  EXPECT_GE(guard.eigen_failures(), 1);
  if (kCountsMallocs) EXPECT_GE(guard.mallocs(), 1);
}

TEST_F(ControllerTest, StepAllocatesNothingOnEveryPath) {
  ControllerOptions o;
  const RowMat u_nom = nominal_controls(q, sc.model.tau());
  o.max_joint_speed = Vec::Constant(6, 0.8 * u_nom.cwiseAbs().maxCoeff());
  o.max_joint_accel = Vec::Constant(6, 1.0);
  o.check_limits = false;   // the clipping path too
  CaptureController c(sc.model, q, o);
  // Measurements prepared beforehand (measure() itself is not the hot path).
  std::vector<Vec6> zs;
  for (int t = 0; t <= 40; ++t) zs.push_back(sc.measure(q.row(t).transpose()));
  Vec short_z = Vec::Zero(3);
  Vec6 outlier = zs[7];
  outlier[2] += 1.0;
  Vec6 nan_z = zs[9];
  nan_z[1] = std::nan("");
  long flags_seen = 0;
  {
    NoHeap guard;
    for (int t = 0; t < 40; ++t) {
      if (t == 5) c.step();
      else if (t == 7) c.step(outlier);
      else if (t == 8) c.step(short_z);
      else if (t == 9) c.step(nan_z.data());
      else if (t == 10) c.step(static_cast<const double*>(nullptr));
      else c.step(zs[t]);     // before t = 5 the stored gains, after it the online Joseph update
      flags_seen |= c.last_flags();
    }
    c.step(zs[40]);           // after done
    flags_seen |= c.last_flags();
    c.reset();
    for (int t = 0; t < 40; ++t) c.step(zs[t]);
    guard.release();
    EXPECT_EQ(guard.eigen_failures(), 0);
    EXPECT_EQ(guard.mallocs(), 0);
  }
  // Every path was taken.
  for (std::uint32_t f : {kStepMeasurementUsed, kStepMeasurementMissing, kStepMeasurementRejected,
                          kStepMeasurementInvalid, kStepLimited, kStepDone, kStepAfterEnd, kStepNoUpdate})
    EXPECT_TRUE(flags_seen & f) << "flag " << f;
  EXPECT_TRUE(c.done());

  // The abort path too.
  ControllerOptions ab;
  ab.gate_threshold = std::numeric_limits<double>::infinity();
  ab.abort_deviation = 1e-4;
  CaptureController d(sc.model, q, ab);
  Vec6 far = sc.measure(q.row(1).transpose() + Vec::Constant(6, 0.02));
  {
    NoHeap guard;
    d.step(zs[0]);
    d.step(far);
    d.step(far);
    guard.release();
    EXPECT_EQ(guard.eigen_failures(), 0);
    EXPECT_EQ(guard.mallocs(), 0);
  }
  EXPECT_TRUE(d.aborted());
}

// ---------------------------------------------------------------- threads

TEST_F(ControllerTest, SteppingWhileAnotherThreadPlansGivesTheSameCommands) {
  auto run = [&](std::vector<Vec>& out) {
    CaptureController c(sc.model, q);
    const Vec dev = deg({0.01, -0.02, 0.01, 0.0, 0.02, -0.01});
    for (int t = 0; t < 40; ++t) {
      if (t % 7 == 3) out.push_back(c.step());
      else out.push_back(c.step(sc.measure(q.row(t).transpose() + dev)));
    }
  };
  std::vector<Vec> alone, together;
  run(alone);
  std::atomic<bool> stop{false};
  std::thread planner([&] {
    const RowMat other = sc.trajectory(25);
    while (!stop) {
      Belief b = propagate(sc.model, other, 2.0, 0.5);
      CaptureController other_c(sc.model, other);
      other_c.step();
      (void)b;
    }
  });
  for (int k = 0; k < 20; ++k) {
    together.clear();
    run(together);
    ASSERT_EQ(together.size(), alone.size());
    for (size_t i = 0; i < alone.size(); ++i) ASSERT_EQ(together[i], alone[i]) << i;
  }
  stop = true;
  planner.join();
}

}  // namespace
