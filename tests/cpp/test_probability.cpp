// Success probability (docs/method.md s.6): the normal cdf/quantile and the inverse Mills ratio
// against long-double references, the truncation against quadrature and its invariants, the
// exact box probability against closed forms (orthant probabilities, independent axes, a
// degenerate covariance) and Monte Carlo, and bad input.
#include <gtest/gtest.h>

#include "expect_invalid.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "vsplan/probability.hpp"

using namespace vsplan;

namespace {

constexpr double kPi = 3.14159265358979323846;

long double cdf_ref(long double x) { return 0.5L * std::erfc(-x / std::sqrt(2.0L)); }
long double pdf_ref(long double x) { return std::exp(-0.5L * x * x) / std::sqrt(2.0L * 3.14159265358979323846264338327950288L); }

Mat3 paper_cov() {
  Mat3 S;
  S << 0.9198, 0.0921, 0.5957, 0.0921, 1.2549, 0.1591, 0.5957, 0.1591, 2.7584;
  return S * 1e-6;
}

Mat random_spd(int n, std::mt19937_64& g) {
  std::normal_distribution<double> N;
  Mat A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = N(g);
  return A * A.transpose() + 0.2 * Mat::Identity(n, n);
}

using vsplan::test_support::expect_invalid;

}  // namespace

TEST(NormalDistribution, CdfMatchesLongDoubleReference) {
  // erfc at -x/sqrt(2) carries the rounding of its argument: relative error ~ x^2 eps.
  for (double x = -37.0; x <= 8.0; x += 0.0173) {
    const long double ref = cdf_ref(x);
    EXPECT_NEAR(normal_cdf(x), static_cast<double>(ref), (2e-15 + 3e-16 * x * x) * static_cast<double>(ref)) << x;
  }
  EXPECT_EQ(normal_cdf(-std::numeric_limits<double>::infinity()), 0.0);
  EXPECT_EQ(normal_cdf(std::numeric_limits<double>::infinity()), 1.0);
  EXPECT_NEAR(normal_pdf(0.3), static_cast<double>(pdf_ref(0.3L)), 1e-16);
}

TEST(NormalDistribution, QuantileInvertsTheCdf) {
  // Lower tail down to 1e-300 and the centre: Phi(Phi^-1(p)) = p to a few ulps of relative error.
  // Reference: one long-double Newton step from the returned x (quadratic convergence).
  auto x_ref = [](double x, long double p) { return static_cast<double>(x - (cdf_ref(x) - p) / pdf_ref(x)); };
  for (double lp = -300.0; lp < std::log10(0.5); lp += 0.37) {
    const double p = std::pow(10.0, lp);
    const double x = normal_quantile(p);
    EXPECT_NEAR(x, x_ref(x, p), 1e-15 * std::abs(x) + 1e-17) << p;
    // Upper tail: q = 1 - p rounded; 1 - q is exact.
    const double q = 1.0 - p;
    if (q < 1.0) {
      const double xu = normal_quantile(q);
      EXPECT_NEAR(xu, -x_ref(-xu, 1.0L - q), 1e-15 * std::abs(xu) + 1e-17) << q;
    }
  }
  for (double p = 0.001; p < 1.0; p += 0.0037) {
    const double x = normal_quantile(p);
    EXPECT_NEAR(static_cast<double>(cdf_ref(x)), p, 4e-16 + 1e-15 * p) << p;
  }
  EXPECT_NEAR(normal_quantile(0.975), 1.959963984540054, 1e-14);
  EXPECT_NEAR(normal_quantile(0.5), 0.0, 1e-17);
  EXPECT_EQ(normal_quantile(0.0), -std::numeric_limits<double>::infinity());
  EXPECT_EQ(normal_quantile(1.0), std::numeric_limits<double>::infinity());
  EXPECT_TRUE(std::isnan(normal_quantile(-0.1)));
  EXPECT_TRUE(std::isnan(normal_quantile(1.5)));
  EXPECT_TRUE(std::isnan(normal_quantile(std::nan(""))));
}

TEST(NormalDistribution, TabulatedCdfMatchesErfcOnADenseGrid) {
  // The integrand's Phi (docs/method.md s.6): within 1e-13 absolute everywhere and 1e-8 relative
  // for x <= 0 (the lower-tail frame the integrand works in), exact values at +-inf, NaN kept.
  const double inf = std::numeric_limits<double>::infinity();
  double worst_abs = 0, worst_rel = 0;
  for (double x = -40.0; x <= 40.0; x += 1.0 / 4096 + 1e-9) {
    const long double ref = cdf_ref(x);
    const double v = detail::normal_cdf_tabulated(x), err = std::abs(v - static_cast<double>(ref));
    worst_abs = std::max(worst_abs, err);
    if (x <= 0 && ref > 1e-300L) worst_rel = std::max(worst_rel, err / static_cast<double>(ref));
  }
  EXPECT_LT(worst_abs, 1e-13);
  EXPECT_LT(worst_rel, 1e-8);
  // The piece ends, where an index could go out of range.
  for (double x : {-8.0, -8.0 + 1e-15, -1.0 / 32, -0.0, 0.0, 1e-300, 8.0, 37.0})
    EXPECT_NEAR(detail::normal_cdf_tabulated(x), static_cast<double>(cdf_ref(x)), 1e-13) << x;
  EXPECT_EQ(detail::normal_cdf_tabulated(-inf), 0.0);
  EXPECT_EQ(detail::normal_cdf_tabulated(inf), 1.0);
  EXPECT_TRUE(std::isnan(detail::normal_cdf_tabulated(std::nan(""))));
}

TEST(NormalDistribution, TabulatedQuantileMatchesANewtonRefinedReference) {
  // The integrand's Phi^-1 (docs/method.md s.6): within 1e-12 (1 + |x|) on (0, 1), both tails down
  // to 1e-300 (beyond the tables it is AS241 itself). Reference: one long-double Newton step.
  auto x_ref = [](double p) {
    const double x = normal_quantile(p);
    return static_cast<double>(x - (cdf_ref(x) - static_cast<long double>(p)) / pdf_ref(x));
  };
  auto check = [&](double p) {
    const double ref = x_ref(p);
    EXPECT_NEAR(detail::normal_quantile_tabulated(p), ref, 1e-12 * (1 + std::abs(ref))) << p;
    const double q = 1.0 - p;  // the upper tail: Phi^-1(q) = -Phi^-1(1 - q), 1 - q exact
    if (q < 1.0 && q > 0.0) {
      const double refu = -x_ref(1.0 - q);
      EXPECT_NEAR(detail::normal_quantile_tabulated(q), refu, 1e-12 * (1 + std::abs(refu))) << q;
    }
  };
  for (double lp = -300.0; lp < std::log10(0.5); lp += 0.0137) check(std::pow(10.0, lp));
  for (double p = 1e-5; p < 0.5; p += 1.0 / 65536 + 1e-10) check(p);
  for (double p : {0.5, 0.25, 0.125, 0.25 + 1.0 / 128, std::ldexp(1.0, -61), std::ldexp(1.0, -62),
                   std::numeric_limits<double>::min(), std::nextafter(0.5, 0.0), std::nextafter(0.5, 1.0)})
    check(p);
  EXPECT_EQ(detail::normal_quantile_tabulated(0.5), 0.0);
}

TEST(NormalDistribution, InverseMillsRatioIsAccurateAndFiniteInTheFarTail) {
  // Long double reaches cdf(-40) ~ 1e-350 without underflow: an independent reference.
  for (double a = -40.0; a <= 8.0; a += 0.0131) {
    const long double ref = pdf_ref(a) / cdf_ref(a);
    const double lam = inverse_mills_ratio(a);
    ASSERT_TRUE(std::isfinite(lam)) << a;
    EXPECT_NEAR(lam, static_cast<double>(ref), 1e-13 * static_cast<double>(ref)) << a;
  }
  // Where even long double's cdf underflows: lambda ~ t + 1/t - 2/t^3 + 10/t^5 - 74/t^7, t = -alpha.
  for (double t : {100.0, 1e3, 1e6, 1e150}) {
    const double lam = inverse_mills_ratio(-t), u = 1.0 / t;
    EXPECT_NEAR(lam, t + u * (1 + u * u * (-2 + u * u * (10 - 74 * u * u))), 1e-15 * t) << t;
  }
}

TEST(ToleranceBox, ValidatesAndContains) {
  const ToleranceBox box(Vec3(0.5, -0.25, 0.125), Vec3(0.25, 0.5, 0.125));  // binary-exact faces
  EXPECT_TRUE(box.contains(Vec3(0.5, -0.25, 0.125)));
  EXPECT_TRUE(box.contains(Vec3(0.75, -0.75, 0.0)));  // faces belong to the box
  EXPECT_FALSE(box.contains(Vec3(0.7501, -0.25, 0.125)));
  EXPECT_FALSE(box.contains(Vec3(0.5, -0.7501, 0.125)));
  EXPECT_FALSE(box.contains(Vec3(0.5, -0.25, std::nan(""))));
  EXPECT_EQ(box.lower(), Vec3(0.25, -0.75, 0.0));
  EXPECT_EQ(box.upper(), Vec3(0.75, 0.25, 0.25));
  expect_invalid([] { ToleranceBox(Vec3::Zero(), Vec3(0.01, 0.0, 0.01)); }, "half_width");
  expect_invalid([] { ToleranceBox(Vec3::Zero(), Vec3(0.01, -1.0, 0.01)); }, "half_width");
  expect_invalid([] { ToleranceBox(Vec3(0, std::nan(""), 0), Vec3::Constant(0.01)); }, "center");
  expect_invalid([] { ToleranceBox(Vec3::Zero(), Vec3(0.01, INFINITY, 0.01)); }, "half_width");
}

TEST(Truncation, FirstPlaneMatchesQuadratureOfTheTruncatedNormal) {
  // The first plane x <= upper_x truncates the x marginal; the other components follow by
  // their linear regression on x. Reference: trapezoid quadrature of the truncated density.
  const Mat3 S = paper_cov();
  const Vec3 mean(0.0011, -0.0004, 0.0007);
  const ToleranceBox box(Vec3::Zero(), Vec3::Constant(0.0025));
  const auto steps = truncation_steps(mean, S, box);
  const double sx = std::sqrt(S(0, 0)), b = box.upper()[0];
  long double m0 = 0, m1 = 0, m2 = 0;
  const int n = 400000;
  const double lo = mean[0] - 12 * sx, h = (b - lo) / n;
  for (int i = 0; i <= n; ++i) {
    const long double x = lo + i * h, wgt = (i == 0 || i == n ? 0.5L : 1.0L) * pdf_ref((x - mean[0]) / sx) * h / sx;
    m0 += wgt;
    m1 += wgt * x;
    m2 += wgt * x * x;
  }
  const double mx = static_cast<double>(m1 / m0), vx = static_cast<double>(m2 / m0 - (m1 / m0) * (m1 / m0));
  EXPECT_NEAR(steps[0].probability, static_cast<double>(m0), 1e-9);
  EXPECT_NEAR(steps[0].mean[0], mx, 1e-10);
  EXPECT_NEAR(steps[0].cov(0, 0), vx, 1e-9 * S(0, 0));
  const Vec3 beta = S.col(0) / S(0, 0);  // regression of y on x
  for (int j = 1; j < 3; ++j) {
    EXPECT_NEAR(steps[0].mean[j], mean[j] + beta[j] * (mx - mean[0]), 1e-10);
    EXPECT_NEAR(steps[0].cov(j, 0), beta[j] * vx, 1e-9 * S(0, 0));
    EXPECT_NEAR(steps[0].cov(j, j), S(j, j) - beta[j] * beta[j] * (S(0, 0) - vx), 1e-9 * S(0, 0));
  }
}

TEST(Truncation, OrderProductAndInvariants) {
  const Mat3 S = paper_cov();
  const ToleranceBox box(Vec3(0.3, 0.1, -0.2), Vec3::Constant(0.0025));
  const auto steps = truncation_steps(box.center, S, box);
  ASSERT_EQ(steps.size(), 6u);
  double prod = 1;
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(steps[k].axis, k / 2);
    EXPECT_EQ(steps[k].side, k % 2 == 0 ? +1 : -1);
    EXPECT_GT(steps[k].probability, 0.0);
    EXPECT_LE(steps[k].probability, 1.0);
    // Each truncation shrinks the covariance (P - P' is PSD) and keeps it symmetric.
    const Mat3 before = k == 0 ? S : steps[k - 1].cov;
    EXPECT_TRUE(steps[k].cov.isApprox(steps[k].cov.transpose(), 0.0));
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Mat3>(before - steps[k].cov).eigenvalues().minCoeff(), -1e-20);
    EXPECT_TRUE(box.contains(steps[k].mean));
    prod *= steps[k].probability;
  }
  EXPECT_NEAR(success_probability(box.center, S, box, ProbabilityMethod::Truncation), prod, 1e-15);
  // The upper face of x removes mass above: the mean moves down.
  EXPECT_LT(steps[0].mean[0], box.center[0]);
  EXPECT_GT(steps[1].mean[0], steps[0].mean[0]);
  // The paper's worked check (docs/method.md s.6).
  EXPECT_NEAR(prod, 0.851, 1e-3);
  // A box many sigmas wide changes nothing.
  const ToleranceBox wide(box.center, Vec3::Constant(1.0));
  for (const auto& s : truncation_steps(box.center, S, wide)) {
    EXPECT_DOUBLE_EQ(s.probability, 1.0);
    EXPECT_TRUE(s.cov.isApprox(S, 1e-12));
  }
}

TEST(Truncation, FarOutsideOrDegenerateGivesZeroOrOneWithoutNaN) {
  const Mat3 S = paper_cov();
  const ToleranceBox box(Vec3::Zero(), Vec3::Constant(0.0025));
  for (double off : {0.05, 0.5, 1e3}) {  // 50 to 1e6 sigmas beyond the upper x face
    const auto steps = truncation_steps(Vec3(off, 0, 0), S, box);
    EXPECT_EQ(steps[0].probability, 0.0);
    for (const auto& s : steps) {
      EXPECT_TRUE(s.mean.allFinite()) << off;
      EXPECT_TRUE(s.cov.allFinite()) << off;
      EXPECT_GE(s.cov.diagonal().minCoeff(), 0.0);
    }
    EXPECT_EQ(success_probability(Vec3(off, 0, 0), S, box), 0.0);
  }
  // Zero variance along z: the z planes are certain inside, impossible outside.
  Mat3 D = S;
  D.row(2).setZero();
  D.col(2).setZero();
  const auto in = truncation_steps(Vec3::Zero(), D, box);
  EXPECT_EQ(in[4].probability, 1.0);
  EXPECT_EQ(in[5].probability, 1.0);
  EXPECT_EQ(success_probability(Vec3(0, 0, 0.003), D, box), 0.0);
  EXPECT_EQ(success_probability(Vec3::Zero(), Mat3::Zero(), box), 1.0);
}

TEST(Truncation, RejectsBadCovariance) {
  const ToleranceBox box;
  Mat3 A = paper_cov();
  A(0, 1) += 1e-7;  // asymmetric well beyond rounding
  expect_invalid([&] { truncation_steps(Vec3::Zero(), A, box); }, "cov");
  Mat3 N = paper_cov();
  N(2, 2) = -1e-6;
  expect_invalid([&] { truncation_steps(Vec3::Zero(), N, box); }, "cov");
  Mat3 R = paper_cov();
  R(0, 1) *= 1.0 + 1e-12;  // rounding-level asymmetry is averaged away
  EXPECT_NO_THROW(truncation_steps(Vec3::Zero(), R, box));
  expect_invalid([&] { truncation_steps(Vec3(0, NAN, 0), paper_cov(), box); }, "mean");
  Mat3 F = paper_cov();
  F(1, 1) = INFINITY;
  expect_invalid([&] { success_probability(Vec3::Zero(), F, box, ProbabilityMethod::Exact); }, "cov");
}

TEST(ExactBoxProbability, OneDimensionIsTheCdfDifference) {
  const Vec mean = Vec::Constant(1, 0.3);
  const Mat cov = Mat::Constant(1, 1, 4.0);
  const auto r = mvn_box_probability(mean, cov, Vec::Constant(1, -1.0), Vec::Constant(1, 2.0));
  EXPECT_NEAR(r.value, normal_cdf(0.85) - normal_cdf(-0.65), 1e-15);
  EXPECT_EQ(r.error, 0.0);
  // Far in the upper tail the difference keeps its relative accuracy.
  const auto t = mvn_box_probability(Vec::Zero(1), Mat::Identity(1, 1), Vec::Constant(1, 9.0), Vec::Constant(1, 10.0));
  EXPECT_NEAR(t.value, static_cast<double>(cdf_ref(-9.0L) - cdf_ref(-10.0L)), 1e-12 * t.value);
}

TEST(ExactBoxProbability, OrthantProbabilitiesHaveClosedForms) {
  // P(y > 0) for zero-mean y: 1/4 + asin(r)/(2 pi) in 2-D; 1/8 + sum asin(r_ij)/(4 pi) in 3-D.
  const double inf = std::numeric_limits<double>::infinity();
  Mat C2(2, 2);
  C2 << 2.0, 0.9, 0.9, 1.0;
  const double r2 = 0.9 / std::sqrt(2.0);
  const auto p2 = mvn_box_probability(Vec::Zero(2), C2, Vec::Zero(2), Vec::Constant(2, inf), 1e-5, 3);
  EXPECT_NEAR(p2.value, 0.25 + std::asin(r2) / (2 * kPi), 1e-5);
  EXPECT_LE(p2.error, 1e-5);
  Mat C3(3, 3);
  C3 << 1.0, 0.5, -0.3, 0.5, 2.0, 0.4, -0.3, 0.4, 1.5;
  double s = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) s += std::asin(C3(i, j) / std::sqrt(C3(i, i) * C3(j, j)));
  const double ref = 0.125 + s / (4 * kPi);
  for (std::uint64_t seed : {0u, 1u, 2u}) {
    const auto p3 = mvn_box_probability(Vec::Zero(3), C3, Vec::Constant(3, -inf), Vec::Zero(3), 1e-5, seed);
    EXPECT_NEAR(p3.value, ref, 2e-5) << seed;
    EXPECT_LE(p3.error, 1e-5);
  }
}

TEST(ExactBoxProbability, IndependentAxesGiveTheProduct) {
  Mat C = Mat::Zero(4, 4);
  C.diagonal() << 1.0, 0.25, 4.0, 9.0;
  const Vec mean = (Vec(4) << 0.1, -0.2, 0.3, 1.0).finished();
  const Vec lo = (Vec(4) << -1.0, -0.5, -2.0, 0.0).finished(), hi = (Vec(4) << 1.5, 0.1, 3.0, 2.0).finished();
  double ref = 1;
  for (int i = 0; i < 4; ++i) {
    const double s = std::sqrt(C(i, i));
    ref *= normal_cdf((hi[i] - mean[i]) / s) - normal_cdf((lo[i] - mean[i]) / s);
  }
  const auto r = mvn_box_probability(mean, C, lo, hi);
  EXPECT_NEAR(r.value, ref, 1e-12);  // the integrand is constant: no quadrature error
}

TEST(ExactBoxProbability, PaperCaseAndMonteCarlo) {
  const Mat3 S = paper_cov();
  const ToleranceBox box(Vec3::Zero(), Vec3::Constant(0.0025));
  const auto r = mvn_box_probability(Vec3::Zero(), S, box.lower(), box.upper(), 1e-4, 7);
  EXPECT_LE(r.error, 1e-4);
  EXPECT_NEAR(r.value, 0.840, 1e-3);  // docs/method.md s.6: about 0.840 (2e6 draws: 0.8399)
  const long draws = 400000;
  const double mc = mvn_box_probability_mc(Vec3::Zero(), S, box.lower(), box.upper(), draws, 11);
  EXPECT_NEAR(mc, r.value, 4.5 * std::sqrt(r.value * (1 - r.value) / draws) + r.error);
  EXPECT_EQ(success_probability(Vec3::Zero(), S, box, ProbabilityMethod::Exact, 7), r.value);
  // Same seed, same number.
  EXPECT_EQ(mvn_box_probability(Vec3::Zero(), S, box.lower(), box.upper(), 1e-4, 7).value, r.value);
}

TEST(ExactBoxProbability, RandomFiveDimensionalAgainstMonteCarlo) {
  std::mt19937_64 g(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    const Mat C = random_spd(5, g);
    Vec mean(5), lo(5), hi(5);
    for (int i = 0; i < 5; ++i) {
      mean[i] = 0.3 * U(g);
      lo[i] = -1.5 + U(g);
      hi[i] = lo[i] + 2.0 + 1.5 * U(g);
    }
    const auto r = mvn_box_probability(mean, C, lo, hi, 1e-4, trial);
    const long draws = 200000;
    const double mc = mvn_box_probability_mc(mean, C, lo, hi, draws, 100 + trial);
    EXPECT_LE(r.error, 1e-4);
    EXPECT_NEAR(r.value, mc, 4.5 * std::sqrt(std::max(mc * (1 - mc), 1e-4) / draws) + r.error) << trial;
  }
}

TEST(ExactBoxProbability, SingularCovarianceIsHandled) {
  // y = (x, x, 2x) for x ~ N(0, 1): the box is an interval of x.
  Mat C(3, 3);
  C << 1, 1, 2, 1, 1, 2, 2, 2, 4;
  const Vec lo = (Vec(3) << -1.0, -0.5, -3.0).finished(), hi = (Vec(3) << 2.0, 1.0, 1.0).finished();
  // x in [max(-1, -0.5, -1.5), min(2, 1, 0.5)] = [-0.5, 0.5]
  const auto r = mvn_box_probability(Vec::Zero(3), C, lo, hi);
  EXPECT_NEAR(r.value, normal_cdf(0.5) - normal_cdf(-0.5), 1e-12);
  // Rank 2 in 3-D: y3 = y1 - y2; against Monte Carlo.
  Mat B(3, 2);
  B << 1.0, 0.0, 0.3, 0.8, 0.7, -0.8;
  const Mat C2 = B * B.transpose();
  const Vec l2 = Vec::Constant(3, -0.6), h2 = Vec::Constant(3, 0.9);
  const auto r2 = mvn_box_probability(Vec::Zero(3), C2, l2, h2, 1e-4, 1);
  const long draws = 400000;
  const double mc = mvn_box_probability_mc(Vec::Zero(3), C2, l2, h2, draws, 3);
  EXPECT_TRUE(std::isfinite(r2.value));
  EXPECT_NEAR(r2.value, mc, 4.5 * std::sqrt(mc * (1 - mc) / draws) + r2.error);
  // A point mass.
  EXPECT_EQ(mvn_box_probability(Vec::Zero(2), Mat::Zero(2, 2), Vec::Constant(2, -1), Vec::Constant(2, 1)).value, 1.0);
  EXPECT_EQ(mvn_box_probability(Vec::Constant(2, 2), Mat::Zero(2, 2), Vec::Constant(2, -1), Vec::Constant(2, 1)).value, 0.0);
}

TEST(ExactBoxProbability, RejectsBadInput) {
  const Vec m = Vec::Zero(2), lo = Vec::Constant(2, -1), hi = Vec::Constant(2, 1);
  const Mat I = Mat::Identity(2, 2);
  expect_invalid([&] { mvn_box_probability(Vec(), Mat(), Vec(), Vec()); }, "mean");
  expect_invalid([&] { mvn_box_probability(m, Mat::Identity(3, 3), lo, hi); }, "cov");
  Mat neg = I;
  neg(0, 1) = neg(1, 0) = 2.0;  // eigenvalues 3 and -1
  expect_invalid([&] { mvn_box_probability(m, neg, lo, hi); }, "cov");
  expect_invalid([&] { mvn_box_probability(m, I, Vec::Constant(3, -1), hi); }, "lower");
  expect_invalid([&] { mvn_box_probability(m, I, lo, Vec::Constant(2, std::nan(""))); }, "upper");
  expect_invalid([&] { mvn_box_probability(m, I, hi, lo); }, "upper");
  expect_invalid([&] { mvn_box_probability(m, I, lo, hi, 0.0); }, "abs_tol");
  expect_invalid([&] { mvn_box_probability(m, I, lo, hi, 1e-4, 0, 4); }, "max_evaluations");
  expect_invalid([&] { mvn_box_probability_mc(m, I, lo, hi, 0); }, "samples");
  expect_invalid([] { parse_probability_method("sampling"); }, "truncation");
  EXPECT_EQ(parse_probability_method("exact"), ProbabilityMethod::Exact);
  EXPECT_EQ(parse_probability_method("montecarlo"), ProbabilityMethod::MonteCarlo);
}

TEST(ExactBoxProbability, StopsAtTheEvaluationBudget) {
  std::mt19937_64 g(9);
  const Mat C = random_spd(6, g);
  const auto r = mvn_box_probability(Vec::Zero(6), C, Vec::Constant(6, -1), Vec::Constant(6, 1), 1e-9, 0, 1000);
  EXPECT_LE(r.evaluations, 1000);
  EXPECT_GT(r.error, 1e-9);
  EXPECT_TRUE(std::isfinite(r.value));
}

TEST(ExactBoxProbability, ReportedErrorCoversTheTruthOnStronglyCorrelatedBoxes) {
  // Tool-like 3-D covariances (mm^2, +-2.5 mm box): one dominant direction, the others 1e-3 to
  // 1e-6 of it, offset means. References: Owen's T for the inner two coordinates and adaptive
  // quadrature over the third (tests/python/test_probability_correlated.py), the same to 1e-15
  // with another outer coordinate. Before the quintic transform (docs/method.md s.6) every seed
  // here stopped after 272 points at a value off by 1e-3 to 5e-3 with a reported error near 0.
  struct Case {
    Vec3 mean;
    Mat3 cov;
    double ref;
  };
  std::vector<Case> cases(3);
  cases[0].mean << 1.351124, -0.19653, 0.695263;
  cases[0].cov << 0.503793246, -0.739914614, -0.249862581, -0.739914614, 1.086740791, 0.366979162, -0.249862581,
      0.366979162, 0.123929818;
  cases[0].ref = 0.942390998301;
  cases[1].mean << -1.123456, -1.81016, 1.440198;
  cases[1].cov << 0.022726188, -0.095939452, 0.102531968, -0.095939452, 1.405680648, -1.568259114, 0.102531968,
      -1.568259114, 1.752121511;
  cases[1].ref = 0.718206615667;
  // Eigenvalues 1 / 1e-3 / 1e-6 of the largest.
  cases[2].mean << -0.809837, 1.634095, -0.595187;
  cases[2].cov << 0.930215468, 1.414323175, -0.113457846, 1.414323175, 2.150474959, -0.173041748, -0.113457846,
      -0.173041748, 0.016979007;
  cases[2].ref = 0.682713290738;
  const Vec lo = Vec::Constant(3, -2.5), hi = Vec::Constant(3, 2.5);
  for (std::size_t k = 0; k < cases.size(); ++k) {
    int covered = 0;
    for (std::uint64_t seed = 0; seed < 20; ++seed) {
      const auto r = mvn_box_probability(cases[k].mean, cases[k].cov, lo, hi, 1e-4, seed);
      EXPECT_LE(r.error, 1e-4);
      EXPECT_NEAR(r.value, cases[k].ref, 1.5e-4) << "case " << k << " seed " << seed;
      covered += std::abs(r.value - cases[k].ref) <= r.error + 1e-9;
    }
    EXPECT_GE(covered, 18) << "case " << k;
  }
}

TEST(ExactBoxProbability, FirstVariableCutLosesNothingMeasurable) {
  // A second variable nearly determined by the first (x_1 = 2 x_0 + 1e-4 z) with a tighter limit:
  // the first variable's interval is cut to where x_1 can be met. The limits x_0, x_1 in [-3, 2]
  // leave x_0 in [-1.5, 1], up to the 1e-4 blur (a second-order change, below 1e-8).
  Mat C(2, 2);
  C << 1.0, 2.0, 2.0, 4.0 + 1e-8;
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    const auto r = mvn_box_probability(Vec::Zero(2), C, Vec::Constant(2, -3.0), Vec::Constant(2, 2.0), 1e-7, seed);
    EXPECT_NEAR(r.value, normal_cdf(1.0) - normal_cdf(-1.5), 2e-7) << seed;
  }
}
