#include "vsplan/probability.hpp"
#include "detail/format.hpp"

#include "detail/pose6.hpp"
#include "vsplan/lqg.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>

namespace vsplan {

using detail::num;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;
constexpr int kBlock = 8;          // integrand points evaluated together (GenzIntegrand::eval_block)
constexpr int kMaxBlockRank = 16;  // the largest rank eval_block serves when it is not fixed
// The first variable's interval is cut to where no later variable is more than kWindow of its
// conditional standard deviations outside its limits (GenzIntegrand): the mass cut away is at most
// Phi(-8) = 6e-16 a row.
constexpr double kWindow = 8.0;

inline double phi(double x) { return kInvSqrt2Pi * std::exp(-0.5 * x * x); }
inline double cdf(double x) { return 0.5 * std::erfc(-x * kInvSqrt2); }
inline double cdf_exact(double x) { return cdf(x); }

// Wichura, AS241 (PPND16). Valid for 0 < p < 1.
inline double quantile(double p) {
  const double q = p - 0.5;
  if (std::abs(q) <= 0.425) {
    const double r = 0.180625 - q * q;
    return q *
           (((((((2.5090809287301226727e3 * r + 3.3430575583588128105e4) * r + 6.7265770927008700853e4) * r +
                4.5921953931549871457e4) * r + 1.3731693765509461125e4) * r + 1.9715909503065514427e3) * r +
             1.3314166789178437745e2) * r + 3.3871328727963666080e0) /
           (((((((5.2264952788528545610e3 * r + 2.8729085735721942674e4) * r + 3.9307895800092710610e4) * r +
                2.1213794301586595867e4) * r + 5.3941960214247511077e3) * r + 6.8718700749205790830e2) * r +
             4.2313330701600911252e1) * r + 1.0);
  }
  double r = std::sqrt(-std::log(q < 0 ? p : 1.0 - p));
  double x;
  if (r <= 5.0) {
    r -= 1.6;
    x = (((((((7.74545014278341407640e-4 * r + 2.27238449892691845833e-2) * r + 2.41780725177450611770e-1) * r +
             1.27045825245236838258e0) * r + 3.64784832476320460504e0) * r + 5.76949722146069140550e0) * r +
          4.63033784615654529590e0) * r + 1.42343711074968357734e0) /
        (((((((1.05075007164441684324e-9 * r + 5.47593808499534494600e-4) * r + 1.51986665636164571966e-2) * r +
             1.48103976427480074590e-1) * r + 6.89767334985100004550e-1) * r + 1.67638483018380384940e0) * r +
          2.05319162663775882187e0) * r + 1.0);
  } else {
    r -= 5.0;
    x = (((((((2.01033439929228813265e-7 * r + 2.71155556874348757815e-5) * r + 1.24266094738807843860e-3) * r +
             2.65321895265761230930e-2) * r + 2.96560571828504891230e-1) * r + 1.78482653991729133580e0) * r +
          5.46378491116411436990e0) * r + 6.65790464350110377720e0) /
        (((((((2.04426310338993978564e-15 * r + 1.42151175831644588870e-7) * r + 1.84631831751005468180e-5) * r +
             7.86869131145613259100e-4) * r + 1.48753612908506148525e-2) * r + 1.36929880922735805310e-1) * r +
          5.99832206555887937690e-1) * r + 1.0);
  }
  return q < 0 ? -x : x;
}

// Tabulated cdf and quantile for the exact method's integrand (docs/method.md s.6, "Fast normal
// functions"): quintic Hermite pieces (value, first and second derivative matched at both ends)
// built once from erfc and AS241. Phi on [-8, 8] in 512 pieces of width 1/32; Phi^-1 on (0, 1/2]
// by octaves of p, 2^-(k+1) <= p < 2^-k for k = 1..kQuantileOctaves, each in 32 pieces linear in
// p, the upper half by symmetry. Outside the tables, the exact functions.
constexpr int kCdfPieces = 512;
constexpr double kCdfHalfRange = 8.0, kCdfScale = kCdfPieces / (2 * kCdfHalfRange);
constexpr int kQuantileOctaves = 60, kQuantileBits = 5, kQuantilePieces = 1 << kQuantileBits;
constexpr int kQuantileShift = 52 - kQuantileBits;  // mantissa bits below the piece index

// Coefficients of the quintic on t in [0, 1] with values f, first derivatives d and second
// derivatives s (all with respect to t) at t = 0 and t = 1.
void quintic(double f0, double d0, double s0, double f1, double d1, double s1, double* c) {
  const double a = f1 - f0 - d0 - 0.5 * s0, b = d1 - d0 - s0, e = s1 - s0;
  c[0] = f0;
  c[1] = d0;
  c[2] = 0.5 * s0;
  c[3] = 10 * a - 4 * b + 0.5 * e;
  c[4] = -15 * a + 7 * b - e;
  c[5] = 6 * a - 3 * b + 0.5 * e;
}

// Estrin's scheme: a shorter dependency chain than Horner's (the integrand is latency-bound).
inline double poly5(const double* c, double t) {
  const double t2 = t * t;
  return (c[0] + c[1] * t) + t2 * ((c[2] + c[3] * t) + t2 * (c[4] + c[5] * t));
}

struct NormalTables {
  // 6 coefficients a piece. quant: octave k = kQuantileOctaves first, so that the top bits of p
  // (exponent and piece) minus a constant are the piece's index.
  std::vector<double> cdf, quant;

  NormalTables() : cdf(6 * (kCdfPieces + 1)), quant(6 * kQuantileOctaves * kQuantilePieces) {
    const double h = 1.0 / kCdfScale;
    for (int i = 0; i < kCdfPieces; ++i) {
      const double x0 = -kCdfHalfRange + i * h, x1 = x0 + h;
      quintic(cdf_exact(x0), h * phi(x0), -h * h * x0 * phi(x0), cdf_exact(x1), h * phi(x1), -h * h * x1 * phi(x1),
              &cdf[6 * i]);
    }
    cdf[6 * kCdfPieces] = cdf_exact(kCdfHalfRange);  // x = 8 itself: a constant piece
    for (int k = 1; k <= kQuantileOctaves; ++k) {
      const double base = std::ldexp(1.0, -(k + 1)), dp = base / kQuantilePieces;  // dp/dt
      for (int j = 0; j < kQuantilePieces; ++j) {
        // x = Phi^-1(p): dx/dp = 1/phi(x), d2x/dp2 = x/phi(x)^2.
        double f[2], d[2], s[2];
        for (int e = 0; e < 2; ++e) {
          const double x = quantile(base + (j + e) * dp), g = 1.0 / phi(x);
          f[e] = x;
          d[e] = dp * g;
          s[e] = dp * dp * x * g * g;
        }
        quintic(f[0], d[0], s[0], f[1], d[1], s[1], &quant[6 * ((kQuantileOctaves - k) * kQuantilePieces + j)]);
      }
    }
  }

  // Phi(x); any x, +-inf and NaN included.
  double cdf_at(double x) const {
    if (!(std::abs(x) <= kCdfHalfRange)) return cdf_exact(x);
    const double u = (x + kCdfHalfRange) * kCdfScale;
    const int i = static_cast<int>(u);
    return poly5(&cdf[6 * i], u - i);
  }

  // cdf_at and quantile_at for K arguments at once: loops without branches (the arguments
  // outside the tables are redone one by one afterwards), the same arithmetic.
  template <int K>
  void cdfs(const double* x, double* r) const {
    const double* c0 = cdf.data();
    for (int j = 0; j < K; ++j) {
      // Clamped into the table, NaN included (to -8); such arguments are redone below.
      const double xc = x[j] > -kCdfHalfRange ? (x[j] < kCdfHalfRange ? x[j] : kCdfHalfRange) : -kCdfHalfRange;
      const double u = (xc + kCdfHalfRange) * kCdfScale;
      const int i = static_cast<int>(u);
      r[j] = poly5(c0 + 6 * i, u - i);
    }
    for (int j = 0; j < K; ++j)
      if (!(std::abs(x[j]) <= kCdfHalfRange)) r[j] = cdf_exact(x[j]);
  }
  template <int K>
  void quantiles(const double* p, double* r) const {
    constexpr std::uint64_t first = std::uint64_t{1022 - kQuantileOctaves} << kQuantileBits;
    constexpr std::uint64_t count = kQuantileOctaves * kQuantilePieces, low = (std::uint64_t{1} << kQuantileShift) - 1;
    const double* q0 = quant.data();
    bool outside = false;
    for (int j = 0; j < K; ++j) {
      const double v = std::min(p[j], 1.0 - p[j]);
      std::uint64_t bits;
      std::memcpy(&bits, &v, sizeof bits);
      std::uint64_t piece = (bits >> kQuantileShift) - first;
      outside |= piece >= count;
      piece = piece < count ? piece : 0;
      // t = the mantissa bits below the piece index, exact: 1 + t built from the bits, minus 1.
      const std::uint64_t one_t = ((bits & low) << kQuantileBits) | 0x3FF0000000000000ULL;
      double t;
      std::memcpy(&t, &one_t, sizeof t);
      const double xq = poly5(q0 + 6 * piece, t - 1.0);
      r[j] = p[j] > 0.5 ? -xq : xq;
    }
    if (outside)
      for (int j = 0; j < K; ++j) r[j] = quantile_at(p[j]);
  }

  // Phi^-1(p) for 0 < p < 1.
  double quantile_at(double p) const {
    const double v = std::min(p, 1.0 - p);  // 1 - p is exact for p >= 1/2
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    // Octave k has biased exponent 1022 - k: k = kQuantileOctaves starts the table.
    constexpr std::uint64_t first = std::uint64_t{1022 - kQuantileOctaves} << kQuantileBits;
    const std::uint64_t piece = (bits >> kQuantileShift) - first;
    if (piece >= static_cast<std::uint64_t>(kQuantileOctaves * kQuantilePieces)) return v == 0.5 ? 0.0 : quantile(p);
    const std::uint64_t one_t = ((bits & ((std::uint64_t{1} << kQuantileShift) - 1)) << kQuantileBits) | 0x3FF0000000000000ULL;
    double t;
    std::memcpy(&t, &one_t, sizeof t);
    const double x = poly5(&quant[6 * piece], t - 1.0);
    return p > 0.5 ? -x : x;
  }
};

const NormalTables& normal_tables() {
  static const NormalTables tables;
  return tables;
}

// lambda = pdf(alpha) / cdf(alpha) and delta = alpha + lambda (the variance factor of docs/method.md
// s.6 is lambda * delta). Below -5 both come from the continued fraction of the Mills ratio,
// lambda = t + 1/(t + 2/(t + 3/(t + ...))) with t = -alpha, so delta is the tail itself and
// neither cancels nor underflows.
struct Mills {
  double lambda;
  double delta;
};
inline Mills mills(double alpha) {
  if (alpha >= -5.0) {
    const double lambda = phi(alpha) / cdf(alpha);
    return {lambda, alpha + lambda};
  }
  const double t = -alpha;
  double d = t;
  for (int k = 60; k >= 2; --k) d = t + k / d;
  const double tail = 1.0 / d;
  return {t + tail, tail};
}

[[noreturn]] void fail(const std::string& name, const std::string& expected, const std::string& got) {
  throw std::invalid_argument(name + ": expected " + expected + ", got " + got);
}
// A symmetric positive semi-definite n x n covariance from `cov`: asymmetry up to 1e-8 of the
// largest entry is rounding and is averaged away; more, or an eigenvalue below -1e-10 of the
// largest, is an error naming the argument.
template <class M>
M checked_cov(const Eigen::Ref<const Mat>& cov, Eigen::Index n, const std::string& name) {
  check::matrix(cov, n, n, name);
  const double scale = cov.cwiseAbs().maxCoeff();
  M S = 0.5 * (cov + cov.transpose());
  if (scale == 0.0) return S;
  const double asym = (cov - cov.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-8 * scale)
    fail(name, "a symmetric matrix", "one with |P - P'| up to " + num(asym) + " (largest entry " + num(scale) + ")");
  double lo, hi;
  if constexpr (M::RowsAtCompileTime == 3) {
    Eigen::SelfAdjointEigenSolver<Mat3> es;
    es.computeDirect(S, Eigen::EigenvaluesOnly);
    lo = es.eigenvalues().minCoeff();
    hi = es.eigenvalues().cwiseAbs().maxCoeff();
  } else {
    Eigen::SelfAdjointEigenSolver<Mat> es(S, Eigen::EigenvaluesOnly);
    lo = es.eigenvalues().minCoeff();
    hi = es.eigenvalues().cwiseAbs().maxCoeff();
  }
  if (lo < -1e-10 * hi)
    fail(name, "a positive semi-definite covariance", "smallest eigenvalue " + num(lo) + " (largest " + num(hi) + ")");
  return S;
}

void check_bounds(const Vec& mean, const Eigen::Ref<const Vec>& lower, const Eigen::Ref<const Vec>& upper) {
  const Eigen::Index n = mean.size();
  if (lower.size() != n) fail("lower", "a vector of length " + std::to_string(n) + " like mean", "length " + std::to_string(lower.size()));
  if (upper.size() != n) fail("upper", "a vector of length " + std::to_string(n) + " like mean", "length " + std::to_string(upper.size()));
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isnan(lower[i])) fail("lower", "numbers or +-inf", "NaN at index " + std::to_string(i));
    if (std::isnan(upper[i])) fail("upper", "numbers or +-inf", "NaN at index " + std::to_string(i));
    if (lower[i] > upper[i])
      fail("upper", "upper >= lower", num(upper[i]) + " < " + num(lower[i]) + " at index " + std::to_string(i));
  }
}

// Genz's separation of variables (Genz 1992; Genz & Bretz 2009, s.4.1): after reordering and a
// Cholesky factor C of the reordered covariance, P = E_w[ prod_i (e_i - d_i) ] over the unit cube
// of dimension rank - 1, with d_i, e_i the conditional standardized limits given the earlier
// y_k = Phi^-1(d_k + w_k (e_k - d_k)). Rows beyond the rank are exact linear functions of the
// first `rank` y's; their limits are folded into the last variable's interval.
class GenzIntegrand {
 public:
  GenzIntegrand(const Vec& mean, const Mat& cov, const Vec& lower, const Vec& upper) {
    n_ = static_cast<int>(mean.size());
    a_.resize(n_);
    b_.resize(n_);
    C_.assign(static_cast<std::size_t>(n_) * n_, 0.0);
    Mat S = cov;
    for (int i = 0; i < n_; ++i) {
      a_[i] = lower[i] - mean[i];
      b_[i] = upper[i] - mean[i];
    }
    const double tol = 1e-12 * std::max(S.diagonal().maxCoeff(), 0.0);
    std::vector<double> y(n_, 0.0);
    rank_ = 0;
    for (int i = 0; i < n_; ++i) {
      // Genz-Bretz prioritisation: next, the variable least likely to be inside its limits
      // given the expected values of the variables already placed.
      int best = -1;
      double best_p = kInf, best_lo = 0, best_hi = 0;
      for (int j = i; j < n_; ++j) {
        double v = S(j, j), t = 0;
        for (int k = 0; k < i; ++k) {
          v -= c(j, k) * c(j, k);
          t += c(j, k) * y[k];
        }
        if (v <= tol) continue;
        const double s = std::sqrt(v);
        const double lo = (a_[j] - t) / s, hi = (b_[j] - t) / s;
        const double p = interval(lo, hi);
        if (p < best_p) {
          best = j;
          best_p = p;
          best_lo = lo;
          best_hi = hi;
        }
      }
      if (best < 0) break;  // the rest are exact linear functions of the first i variables
      swap_variables(S, i, best);
      double v = S(i, i);
      for (int k = 0; k < i; ++k) v -= c(i, k) * c(i, k);
      const double cii = std::sqrt(v);
      c(i, i) = cii;
      for (int l = i + 1; l < n_; ++l) {
        double x = S(l, i);
        for (int k = 0; k < i; ++k) x -= c(l, k) * c(i, k);
        c(l, i) = x / cii;
      }
      // Expected value of a standard normal truncated to [lo, hi].
      if (best_p > 1e-300) {
        y[i] = (phi(best_lo) - phi(best_hi)) / best_p;
      } else {
        y[i] = best_lo > 0 ? best_lo : (best_hi < 0 ? best_hi : 0.0);
      }
      rank_ = i + 1;
    }
    // Scale row i by 1/c_ii so that the integrand needs no divisions: the limits of variable i
    // are (a_i - t) / c_ii with t = sum_k c_ik y_k.
    for (int i = 0; i < rank_; ++i) {
      const double inv = 1.0 / c(i, i);
      a_[i] *= inv;
      b_[i] *= inv;
      for (int k = 0; k < i; ++k) c(i, k) *= inv;
    }
    if (rank_ > 0) {
      lo0_ = a_[0];
      hi0_ = b_[0];
      // Given y_0, row l is Gaussian with mean c_l0 y_0 and standard deviation
      // conditional_sd(l, 0); where that mean lies more than kWindow of them outside row l's
      // limits, the integrand integrates to at most Phi(-kWindow) of y_0's mass there. Cut such
      // y_0 away: a nearly deterministic later variable whose limit is tighter than y_0's own
      // would otherwise leave a sliver at an end of w_0 where the integrand is zero, which a
      // few hundred points can all miss while every shift agrees (docs/method.md s.6).
      if (rank_ >= 2) {
        for (int l = 1; l < n_; ++l) {
          const double g = c(l, 0);
          if (g == 0.0) continue;
          const double m = kWindow * conditional_sd(l, 0);
          double lo = (a_[l] - m) / g, hi = (b_[l] + m) / g;
          if (g < 0) std::swap(lo, hi);
          lo0_ = std::max(lo0_, lo);
          hi0_ = std::min(hi0_, hi);
        }
        if (!(lo0_ < hi0_)) hi0_ = lo0_;  // nothing left: probability <= Phi(-kWindow)
      }
      flip0_ = lo0_ > 0;
      d0_ = flip0_ ? cdf(-hi0_) : cdf(lo0_);
      p0_ = flip0_ ? cdf(-lo0_) - d0_ : cdf(hi0_) - d0_;
      p0_ = std::max(p0_, 0.0);
    }
  }

  int dimension() const { return n_; }
  int rank() const { return rank_; }
  /// Dimension of the integral: rank - 1 (0 for a rank of 0 or 1: exact).
  int cube_dimension() const { return std::max(rank_ - 1, 0); }

  /// The integrand at w in [0, 1]^cube_dimension; y: scratch of rank() entries.
  /// True when eval_block applies: full rank >= 2 (no folded rows), a non-empty first interval.
  bool blockable() const { return rank_ >= 2 && rank_ == n_ && rank_ <= kMaxBlockRank; }

  /// eval<R> at kBlock points at once, w row-major kBlock x cube_dimension, for rank = n (R = rank,
  /// or 0 for a rank up to kMaxBlockRank):
  /// the same arithmetic point by point (so the same numbers), interleaved so that the
  /// independent points' latency chains overlap; no branch depends on the point.
  template <int R>
  void eval_block(const double* w, double* out) const {
    static_assert(R == 0 || R >= 2, "blocks are for full-rank integrals of dimension >= 1");
    const int r = R > 0 ? R : rank_, m = r - 1;
    double f[kBlock], y[R > 0 ? R - 1 : kMaxBlockRank - 1][kBlock], x[2 * kBlock], c[2 * kBlock], u[kBlock];
    bool flip[kBlock];
    if (!(p0_ > 0)) {
      for (int b = 0; b < kBlock; ++b) out[b] = 0.0;
      return;
    }
    for (int b = 0; b < kBlock; ++b) {
      f[b] = p0_;
      u[b] = sample_point(d0_, p0_, flip0_, w[b * m]);
    }
    nt_.quantiles<kBlock>(u, y[0]);
    for (int b = 0; b < kBlock; ++b) y[0][b] = flip0_ ? -y[0][b] : y[0][b];
    for (int i = 1; i < r; ++i) {
      const double* ci = &C_[static_cast<std::size_t>(i) * n_];
      for (int b = 0; b < kBlock; ++b) {
        double t = 0;
        for (int k = 0; k < i; ++k) t += ci[k] * y[k][b];
        const double lo = a_[i] - t, hi = b_[i] - t;
        flip[b] = lo > 0;
        x[b] = flip[b] ? -hi : lo;
        x[kBlock + b] = flip[b] ? -lo : hi;
      }
      nt_.cdfs<2 * kBlock>(x, c);
      if (i == r - 1) {
        for (int b = 0; b < kBlock; ++b) f[b] *= std::max(c[kBlock + b] - c[b], 0.0);
      } else {
        for (int b = 0; b < kBlock; ++b) {
          const double d = c[b], p = c[kBlock + b] - d;
          const bool alive = p > 0;
          f[b] = alive ? f[b] * p : 0.0;
          u[b] = sample_point(d, alive ? p : 0.0, flip[b], w[b * m + i]);
        }
        nt_.quantiles<kBlock>(u, y[i]);
        for (int b = 0; b < kBlock; ++b) y[i][b] = flip[b] ? -y[i][b] : y[i][b];
      }
    }
    for (int b = 0; b < kBlock; ++b) out[b] = f[b];
  }

  template <int R>
  double eval(const double* w, double* y) const {
    const int r = R > 0 ? R : rank_;
    if (r == 0) return deterministic_inside();
    if (r == 1) {
      double lo = lo0_, hi = hi0_;
      if (r < n_ && !fold_deterministic(y, r, lo, hi)) return 0.0;
      return r < n_ ? interval(lo, hi) : p0_;
    }
    if (!(p0_ > 0)) return 0.0;
    double f = p0_;
    y[0] = sample(d0_, p0_, flip0_, w[0]);
    for (int i = 1; i < r; ++i) {
      const double* ci = &C_[static_cast<std::size_t>(i) * n_];
      double t = 0;
      for (int k = 0; k < i; ++k) t += ci[k] * y[k];
      double lo = a_[i] - t, hi = b_[i] - t;
      if (i == r - 1) {
        if (r < n_ && !fold_deterministic(y, r, lo, hi)) return 0.0;
        return f * fast_interval(lo, hi);
      }
      // Work in the lower tail for accuracy: flip an interval above the mean.
      const bool flip = lo > 0;
      if (flip) {
        const double tmp = lo;
        lo = -hi;
        hi = -tmp;
      }
      const double d = nt_.cdf_at(lo), p = nt_.cdf_at(hi) - d;
      if (!(p > 0)) return 0.0;
      f *= p;
      y[i] = sample(d, p, flip, w[i]);
    }
    return f;
  }

 private:
  // The standard deviation of row l, in its scaled units, given y_0..y_i: the y_k after i that
  // enter it and, below the rank, its own unit noise (a folded row has none).
  double conditional_sd(int l, int i) const {
    double v = l < rank_ ? 1.0 : 0.0;
    const int end = std::min(l, rank_);
    for (int k = i + 1; k < end; ++k) v += c(l, k) * c(l, k);
    return std::sqrt(v);
  }

  double& c(int i, int k) { return C_[static_cast<std::size_t>(i) * n_ + k]; }
  double c(int i, int k) const { return C_[static_cast<std::size_t>(i) * n_ + k]; }

  static double interval(double lo, double hi) {
    if (lo > 0) return std::max(cdf(-lo) - cdf(-hi), 0.0);
    return std::max(cdf(hi) - cdf(lo), 0.0);
  }

  void swap_variables(Mat& S, int i, int j) {
    if (i == j) return;
    S.row(i).swap(S.row(j));
    S.col(i).swap(S.col(j));
    std::swap(a_[i], a_[j]);
    std::swap(b_[i], b_[j]);
    for (int k = 0; k < i; ++k) std::swap(c(i, k), c(j, k));
  }

  // Rows j >= r: y_j = sum_{k<r} c_jk y_k exactly. Given y_0..y_{r-2}, each constrains the
  // last smooth variable y_{r-1} (standardized) linearly, or is a plain indicator.
  bool fold_deterministic(const double* y, int r, double& lo, double& hi) const {
    const int last = r - 1;
    for (int j = r; j < n_; ++j) {
      const double* cj = &C_[static_cast<std::size_t>(j) * n_];
      double t = 0;
      for (int k = 0; k < last; ++k) t += cj[k] * y[k];
      const double g = cj[last];
      if (g != 0.0) {
        double l = (a_[j] - t) / g, h = (b_[j] - t) / g;
        if (g < 0) std::swap(l, h);
        lo = std::max(lo, l);
        hi = std::min(hi, h);
        if (!(lo < hi)) return false;
      } else if (!(a_[j] <= t && t <= b_[j])) {
        return false;
      }
    }
    return true;
  }

  double fast_interval(double lo, double hi) const {
    if (lo > 0) return std::max(nt_.cdf_at(-lo) - nt_.cdf_at(-hi), 0.0);
    return std::max(nt_.cdf_at(hi) - nt_.cdf_at(lo), 0.0);
  }

  // The cdf value d + w p of the point, kept inside (0, 1).
  static double sample_point(double d, double p, bool flip, double w) {
    const double u = d + (flip ? 1.0 - w : w) * p;
    return std::min(std::max(u, std::numeric_limits<double>::min()), 1.0 - 0x1p-53);
  }

  // y = Phi^-1(d + w p) in the (possibly flipped) frame where [d, d + p] is the cdf interval.
  double sample(double d, double p, bool flip, double w) const {
    const double y = nt_.quantile_at(sample_point(d, p, flip, w));
    return flip ? -y : y;
  }

  double deterministic_inside() const {
    for (int j = 0; j < n_; ++j)
      if (!(a_[j] <= 0.0 && 0.0 <= b_[j])) return 0.0;
    return 1.0;
  }

  const NormalTables& nt_ = normal_tables();
  int n_ = 0, rank_ = 0;
  std::vector<double> a_, b_, C_;  // C_ row-major n x n; rows < rank scaled by 1/c_ii
  double lo0_ = 0, hi0_ = 0;         // limits of the first variable (fixed; cut by kWindow)
  double d0_ = 0, p0_ = 0;           // its cdf interval, in the lower-tail frame when flip0_
  bool flip0_ = false;
};

inline double uniform01(std::mt19937_64& g) { return static_cast<double>(g() >> 11) * 0x1p-53; }

std::vector<int> primes(int count) {
  std::vector<int> p;
  for (int k = 2; static_cast<int>(p.size()) < count; ++k) {
    bool prime = true;
    for (int q : p) {
      if (q * q > k) break;
      if (k % q == 0) {
        prime = false;
        break;
      }
    }
    if (prime) p.push_back(k);
  }
  return p;
}

// Randomized quasi-Monte Carlo with kShifts independent uniform shifts of one point set; the
// spread of the per-shift means gives the standard error. Two-dimensional integrals (3-D boxes)
// use Fibonacci lattices, the best rank-1 lattices in two dimensions, every other Fibonacci
// number (N x 2.6 a round), with the quintic periodizing transform w = u^3 (10 - 15 u + 6 u^2),
// weight 30 u^2 (1 - u)^2, on each coordinate (docs/method.md s.6: it puts points into the thin
// layers at the ends of w where a strongly correlated box's integrand changes, which the baker's
// transform left to chance). Higher dimensions: a Richtmyer (Kronecker) rule
// x_k = frac(k sqrt(p_j)) as in Genz's QSIMVN with the baker's (tent) transform, whose points are
// nested for every N, so that growing N only adds the new ones.
template <int R>
BoxProbability integrate(const GenzIntegrand& f, double abs_tol, std::uint64_t seed, long max_evaluations) {
  constexpr int kShifts = 8;
  const int m = f.cube_dimension();
  BoxProbability out;
  std::vector<double> w(std::max(m, 1)), y(std::max(f.rank(), 1));
  if (m == 0) {
    out.value = std::clamp(f.eval<R>(nullptr, y.data()), 0.0, 1.0);
    out.evaluations = 1;
    return out;
  }
  const bool block = f.blockable();
  std::vector<double> wb(static_cast<std::size_t>(kBlock) * m);
  std::array<double, kBlock> vals{}, weights{};
  std::mt19937_64 gen(seed);
  std::vector<double> shift(static_cast<std::size_t>(kShifts) * m);
  for (double& s : shift) s = uniform01(gen);
  // x >= 0 here (k q + shift, i / n + shift), so the integer part is the truncation.
  auto tent = [](double x) { return 1.0 - std::abs(2.0 * (x - static_cast<double>(static_cast<long>(x))) - 1.0); };
  // The quintic periodizing transform of u = frac(x); its weight multiplies the integrand.
  auto quintic_warp = [](double x, double& weight) {
    const double u = x - static_cast<double>(static_cast<long>(x)), v = u * (1.0 - u);
    weight *= 30.0 * v * v;
    return u * u * u * (10.0 + u * (6.0 * u - 15.0));
  };
  std::array<double, kShifts> sum{};
  long per_shift = 0;  // points of the current estimate, per shift
  long spent = 0;
  // The reported error: 3 standard errors (|t_7| > 3 has probability 2 %); 3.5 on the quintic
  // Fibonacci lattices, whose shift means have heavier tails on strongly correlated boxes
  // (docs/method.md s.6: 2.6 % of runs not covered at 3, 1.4 % at 3.5; |t_7| > 3.5: 1 %).
  const double se_multiple = m == 2 ? 3.5 : 3.0;
  auto finish_round = [&]() {
    double mean = 0;
    for (double v : sum) mean += v / per_shift;
    mean /= kShifts;
    double var = 0;
    for (double v : sum) var += (v / per_shift - mean) * (v / per_shift - mean);
    var /= kShifts - 1;
    out.value = std::clamp(mean, 0.0, 1.0);
    out.error = se_multiple * std::sqrt(var / kShifts);
    out.evaluations = spent;
  };
  if (m == 2) {
    // Fibonacci F_k, F_{k+1}: lattice z = (1, F_{k-1}) / F_k. Start at 34 points a shift.
    long f_prev = 21, f_cur = 34;
    while (kShifts * f_cur > max_evaluations && f_cur > 1) {
      const long back = f_cur - f_prev;
      f_cur = f_prev;
      f_prev = back;
    }
    while (true) {
      const long n = f_cur, g = f_prev;
      for (int s = 0; s < kShifts; ++s) {
        const double s0 = shift[2 * s], s1 = shift[2 * s + 1];
        double acc = 0;
        long ig = 0;  // i * g mod n, exact in integers
        long i = 0;
        if constexpr (R == 0 || R >= 2) {
          if (block) {
            for (; i + kBlock <= n; i += kBlock) {
              for (int b = 0; b < kBlock; ++b) {
                weights[b] = 1.0;
                wb[2 * b] = quintic_warp(static_cast<double>(i + b) / n + s0, weights[b]);
                wb[2 * b + 1] = quintic_warp(static_cast<double>(ig) / n + s1, weights[b]);
                ig += g;
                if (ig >= n) ig -= n;
              }
              f.eval_block<R>(wb.data(), vals.data());
              for (int b = 0; b < kBlock; ++b) acc += vals[b] * weights[b];
            }
          }
        }
        for (; i < n; ++i) {
          double weight = 1.0;
          w[0] = quintic_warp(static_cast<double>(i) / n + s0, weight);
          w[1] = quintic_warp(static_cast<double>(ig) / n + s1, weight);
          acc += f.eval<R>(w.data(), y.data()) * weight;
          ig += g;
          if (ig >= n) ig -= n;
        }
        sum[s] = acc;
      }
      per_shift = n;
      spent += kShifts * n;
      finish_round();
      // Two Fibonacci steps ahead.
      const long f1 = f_prev + f_cur, f2 = f1 + f_cur;
      if (out.error <= abs_tol || spent + kShifts * f2 > max_evaluations) break;
      f_prev = f1;
      f_cur = f2;
    }
    return out;
  }
  std::vector<double> q(m);
  const std::vector<int> p = primes(m);
  for (int j = 0; j < m; ++j) {
    const double r = std::sqrt(static_cast<double>(p[j]));
    q[j] = r - std::floor(r);
  }
  long n = std::min(32L, max_evaluations / kShifts);
  while (true) {
    for (int s = 0; s < kShifts; ++s) {
      const double* sh = &shift[static_cast<std::size_t>(s) * m];
      double acc = 0;
      long k = per_shift + 1;
      if constexpr (R == 0 || R >= 2) {
        if (block) {
          for (; k + kBlock - 1 <= n; k += kBlock) {
            for (int b = 0; b < kBlock; ++b)
              for (int j = 0; j < m; ++j) wb[b * m + j] = tent(static_cast<double>(k + b) * q[j] + sh[j]);
            f.eval_block<R>(wb.data(), vals.data());
            for (int b = 0; b < kBlock; ++b) acc += vals[b];
          }
        }
      }
      for (; k <= n; ++k) {
        for (int j = 0; j < m; ++j) w[j] = tent(static_cast<double>(k) * q[j] + sh[j]);
        acc += f.eval<R>(w.data(), y.data());
      }
      sum[s] += acc;
    }
    spent += kShifts * (n - per_shift);
    per_shift = n;
    finish_round();
    if (out.error <= abs_tol) break;
    // The error falls about as 1/n here (docs/method.md s.6): grow n to where it should reach the
    // tolerance, with a 10 % margin, by at least 1.25 and at most 2 (the points are nested).
    const double grow = std::clamp(1.1 * out.error / abs_tol, 1.25, 2.0);
    long next = (static_cast<long>(n * grow) + kBlock - 1) / kBlock * kBlock;
    if (kShifts * next > max_evaluations) break;
    n = next;
  }
  return out;
}

}  // namespace

double normal_pdf(double x) { return phi(x); }
double normal_cdf(double x) { return cdf(x); }
double normal_quantile(double p) {
  if (!(p >= 0.0 && p <= 1.0)) return std::numeric_limits<double>::quiet_NaN();
  if (p == 0.0) return -kInf;
  if (p == 1.0) return kInf;
  return quantile(p);
}
double inverse_mills_ratio(double alpha) { return mills(alpha).lambda; }
double detail::normal_cdf_tabulated(double x) { return normal_tables().cdf_at(x); }
double detail::normal_quantile_tabulated(double p) { return normal_tables().quantile_at(p); }

ToleranceBox::ToleranceBox(const Vec3& c, const Vec3& h) : center(c), half_width(h) {
  check::vector(center, 3, "center");
  check::vector(half_width, 3, "half_width");
  for (int i = 0; i < 3; ++i)
    if (!(half_width[i] > 0.0)) fail("half_width", "values > 0 (m)", num(half_width[i]) + " at index " + std::to_string(i));
}

ToleranceBox::ToleranceBox(const Vec3& c, const Vec3& h, const std::optional<Vec3>& a, const Mat3& o)
    : ToleranceBox(c, h) {
  if (a) {
    for (int i = 0; i < 3; ++i)
      if (!(std::isfinite((*a)[i]) && (*a)[i] > 0.0))
        fail("half_angle", "finite values > 0 (rad), or none for a position-only box",
             num((*a)[i]) + " at index " + std::to_string(i));
    half_angle = *a;
  }
  if (!o.allFinite()) fail("orientation", "a finite 3x3 rotation matrix", "a matrix with a non-finite entry");
  const double orth = (o.transpose() * o - Mat3::Identity()).cwiseAbs().maxCoeff();
  if (orth > 1e-6) fail("orientation", "an orthonormal 3x3 rotation matrix (R'R = I)", "|R'R - I| up to " + num(orth));
  const double det = o.determinant();
  if (!(det > 0.0)) fail("orientation", "a rotation matrix (det +1)", "det " + num(det) + " (a reflection)");
  orientation = o;
}

bool ToleranceBox::contains(const Vec3& p) const {
  for (int i = 0; i < 3; ++i)
    if (!(std::abs(p[i] - center[i]) <= half_width[i])) return false;
  return true;
}

bool ToleranceBox::contains(const Mat4& T) const {
  if (!contains(Vec3(T.topRightCorner<3, 1>()))) return false;
  if (!half_angle) return true;
  const Vec3 e = rotation_error(T.topLeftCorner<3, 3>());
  for (int i = 0; i < 3; ++i)
    if (!(std::abs(e[i]) <= (*half_angle)[i])) return false;
  return true;
}

Vec3 ToleranceBox::rotation_error(const Mat3& R) const { return detail::theta_u(orientation.transpose() * R); }

Vec ToleranceBox::lower_bounds() const {
  Vec v(dimension());
  v.head<3>() = lower();
  if (half_angle) v.tail<3>() = -*half_angle;
  return v;
}

Vec ToleranceBox::upper_bounds() const {
  Vec v(dimension());
  v.head<3>() = upper();
  if (half_angle) v.tail<3>() = *half_angle;
  return v;
}

ProbabilityMethod parse_probability_method(const std::string& name) {
  if (name == "truncation") return ProbabilityMethod::Truncation;
  if (name == "exact") return ProbabilityMethod::Exact;
  if (name == "montecarlo") return ProbabilityMethod::MonteCarlo;
  fail("method", "one of 'truncation', 'exact', 'montecarlo'", "'" + name + "'");
}

std::vector<TruncationStep> truncation_steps(const Vec3& mean, const Mat3& cov, const ToleranceBox& box) {
  check::vector(mean, 3, "mean");
  Mat3 P = checked_cov<Mat3>(cov, 3, "cov");
  Vec3 mu = mean;
  // A variance this small along a plane's normal is a point mass there.
  const double degenerate = 1e-14 * P.diagonal().maxCoeff();
  const Vec3 lower = box.lower(), upper = box.upper();
  std::vector<TruncationStep> steps;
  steps.reserve(6);
  for (int axis = 0; axis < 3; ++axis) {
    for (int side : {+1, -1}) {
      // docs/method.md s.6, plane a'y <= b with a = side * e_axis: b = upper (side +1), -lower (side -1).
      const double b = side > 0 ? upper[axis] : -lower[axis];
      const double amu = side * mu[axis];
      const double s2 = P(axis, axis);  // a'Pa
      TruncationStep st;
      st.axis = axis;
      st.side = side;
      if (!(s2 > degenerate)) {
        st.probability = amu <= b ? 1.0 : 0.0;
      } else {
        const double s = std::sqrt(s2);
        const double alpha = (b - amu) / s;
        const Mills ml = mills(alpha);
        const Vec3 Pa = side * P.col(axis);
        st.probability = cdf(alpha);
        // docs/method.md s.6: mean shift -P a lambda / s; variance factor alpha*lambda + lambda^2 = lambda*delta.
        mu -= Pa * (ml.lambda / s);
        const double factor = std::clamp(ml.lambda * ml.delta, 0.0, 1.0);
        P.noalias() -= (Pa * Pa.transpose()) * (factor / s2);
        P = 0.5 * (P + P.transpose()).eval();
        P.diagonal() = P.diagonal().cwiseMax(0.0);  // rounding when nearly all mass is cut
      }
      st.mean = mu;
      st.cov = P;
      steps.push_back(st);
    }
  }
  return steps;
}

std::vector<TruncationStepN> truncation_steps(const Vec& mean, const Mat& cov, const Vec& lower, const Vec& upper) {
  if (mean.size() < 1) fail("mean", "at least one dimension", "length 0");
  check::vector(mean, mean.size(), "mean");
  const Eigen::Index n = mean.size();
  Mat P = checked_cov<Mat>(cov, n, "cov");
  check_bounds(mean, lower, upper);
  Vec mu = mean;
  // The computation of the 3-D truncation_steps (docs/method.md s.6), plane by plane in n-D.
  const double degenerate = 1e-14 * P.diagonal().maxCoeff();
  std::vector<TruncationStepN> steps;
  steps.reserve(2 * n);
  for (Eigen::Index axis = 0; axis < n; ++axis) {
    for (int side : {+1, -1}) {
      const double b = side > 0 ? upper[axis] : -lower[axis];
      const double amu = side * mu[axis];
      const double s2 = P(axis, axis);
      TruncationStepN st;
      st.axis = static_cast<int>(axis);
      st.side = side;
      if (b == kInf) {
        st.probability = 1.0;  // an open side keeps everything
      } else if (!(s2 > degenerate)) {
        st.probability = amu <= b ? 1.0 : 0.0;
      } else {
        const double s = std::sqrt(s2);
        const double alpha = (b - amu) / s;
        const Mills ml = mills(alpha);
        const Vec Pa = side * P.col(axis);
        st.probability = cdf(alpha);
        mu -= Pa * (ml.lambda / s);
        const double factor = std::clamp(ml.lambda * ml.delta, 0.0, 1.0);
        P.noalias() -= (Pa * Pa.transpose()) * (factor / s2);
        P = 0.5 * (P + P.transpose()).eval();
        P.diagonal() = P.diagonal().cwiseMax(0.0);
      }
      st.mean = mu;
      st.cov = P;
      steps.push_back(std::move(st));
    }
  }
  return steps;
}

BoxProbability mvn_box_probability(const Vec& mean, const Mat& cov, const Vec& lower, const Vec& upper, double abs_tol,
                                   std::uint64_t seed, long max_evaluations) {
  if (mean.size() < 1) fail("mean", "at least one dimension", "length 0");
  check::vector(mean, mean.size(), "mean");
  const Eigen::Index n = mean.size();
  const Mat S = n == 3 ? Mat(checked_cov<Mat3>(cov, 3, "cov")) : checked_cov<Mat>(cov, n, "cov");
  check_bounds(mean, lower, upper);
  check::positive(abs_tol, "abs_tol");
  if (max_evaluations < 8) fail("max_evaluations", "a count >= 8 (one point for each of the 8 random shifts)", std::to_string(max_evaluations));
  const GenzIntegrand f(mean, S, lower, upper);
  // Fixed ranks get unrolled loops and the blocked integrand: 3 (a position box), 6 (a pose
  // box, s.11), 4 and 5 (a pose box with angle limits dropped, s.11).
  switch (f.rank()) {
    case 3: return integrate<3>(f, abs_tol, seed, max_evaluations);
    case 4: return integrate<4>(f, abs_tol, seed, max_evaluations);
    case 5: return integrate<5>(f, abs_tol, seed, max_evaluations);
    case 6: return integrate<6>(f, abs_tol, seed, max_evaluations);
    default: return integrate<0>(f, abs_tol, seed, max_evaluations);
  }
}

double mvn_box_probability_mc(const Vec& mean, const Mat& cov, const Vec& lower, const Vec& upper, long samples,
                              std::uint64_t seed) {
  if (mean.size() < 1) fail("mean", "at least one dimension", "length 0");
  check::vector(mean, mean.size(), "mean");
  const Eigen::Index n = mean.size();
  const Mat S = checked_cov<Mat>(cov, n, "cov");
  check_bounds(mean, lower, upper);
  if (samples < 1) fail("samples", "a count >= 1", std::to_string(samples));
  // A square root that also serves semi-definite covariances: V sqrt(D).
  Eigen::SelfAdjointEigenSolver<Mat> es(S);
  const Mat L = es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  std::mt19937_64 gen(seed);
  std::vector<double> z(n);
  long inside = 0;
  for (long s = 0; s < samples; ++s) {
    // Every draw uses n variates whether or not it leaves early: the stream stays aligned.
    for (Eigen::Index i = 0; i < n; ++i) z[i] = quantile((static_cast<double>(gen() >> 11) + 0.5) * 0x1p-53);
    bool in = true;
    for (Eigen::Index i = 0; i < n && in; ++i) {
      double y = mean[i];
      for (Eigen::Index j = 0; j < n; ++j) y += L(i, j) * z[j];
      in = lower[i] <= y && y <= upper[i];
    }
    inside += in;
  }
  return static_cast<double>(inside) / static_cast<double>(samples);
}

double success_probability(const Vec3& mean, const Mat3& cov, const ToleranceBox& box, ProbabilityMethod method,
                           std::uint64_t seed) {
  switch (method) {
    case ProbabilityMethod::Truncation: {
      double p = 1.0;
      for (const TruncationStep& s : truncation_steps(mean, cov, box)) p *= s.probability;
      return p;
    }
    case ProbabilityMethod::Exact:
      return mvn_box_probability(mean, cov, box.lower(), box.upper(), 1e-4, seed).value;
    case ProbabilityMethod::MonteCarlo:
      return mvn_box_probability_mc(mean, cov, box.lower(), box.upper(), kSuccessMonteCarloSamples, seed);
  }
  fail("method", "a ProbabilityMethod", "an unknown value");
}

double pose_success_probability(const Vec6& mean, const Mat6& cov, const ToleranceBox& box, ProbabilityMethod method,
                                std::uint64_t seed) {
  if (!box.has_angles())
    fail("box", "a box with half_angle for a pose [position; rotation error]", "a position-only box");
  const Vec mu = mean, lo = box.lower_bounds(), hi = box.upper_bounds();
  const Mat S = cov;
  switch (method) {
    case ProbabilityMethod::Truncation: {
      double p = 1.0;
      for (const TruncationStepN& s : truncation_steps(mu, S, lo, hi)) p *= s.probability;
      return p;
    }
    case ProbabilityMethod::Exact: {
      // An angle limit whose marginal leaves less than kNegligible outside is dropped
      // (docs/method.md s.11): P(all) and P(the others) differ by at most the dropped tails,
      // a hundredth of the tolerance together. All three dropped: the 3-D computation itself.
      constexpr double kNegligible = 1e-7;
      std::vector<Eigen::Index> keep = {0, 1, 2};
      double dropped = 0;
      for (Eigen::Index i = 3; i < 6; ++i) {
        const double sd = std::sqrt(std::max(S(i, i), 0.0));
        const double tails = sd > 0 ? cdf((lo[i] - mu[i]) / sd) + cdf((mu[i] - hi[i]) / sd)
                                    : (lo[i] <= mu[i] && mu[i] <= hi[i] ? 0.0 : 1.0);
        if (tails < kNegligible && dropped + tails < 3 * kNegligible) {
          dropped += tails;
        } else {
          keep.push_back(i);
        }
      }
      if (keep.size() == 3) return success_probability(Vec3(mean.head<3>()), Mat3(cov.topLeftCorner<3, 3>()), box,
                                                       ProbabilityMethod::Exact, seed);
      if (keep.size() == 6) return mvn_box_probability(mu, S, lo, hi, 1e-4, seed).value;
      const Eigen::Index n = static_cast<Eigen::Index>(keep.size());
      Vec m2(n), lo2(n), hi2(n);
      Mat S2(n, n);
      for (Eigen::Index a = 0; a < n; ++a) {
        m2[a] = mu[keep[a]];
        lo2[a] = lo[keep[a]];
        hi2[a] = hi[keep[a]];
        for (Eigen::Index b = 0; b < n; ++b) S2(a, b) = S(keep[a], keep[b]);
      }
      return mvn_box_probability(m2, S2, lo2, hi2, 1e-4, seed).value;
    }
    case ProbabilityMethod::MonteCarlo:
      return mvn_box_probability_mc(mu, S, lo, hi, kSuccessMonteCarloSamples, seed);
  }
  fail("method", "a ProbabilityMethod", "an unknown value");
}

double success_probability(const Belief& belief, const ToleranceBox& box, ProbabilityMethod method, int t,
                           std::uint64_t seed) {
  const int l = belief.steps();
  const int step = t < 0 ? t + l + 1 : t;
  if (step < 0 || step > l)
    fail("t", "a step in [-" + std::to_string(l + 1) + ", " + std::to_string(l) + "]", std::to_string(t));
  if (!box.has_angles()) return success_probability(Vec3(belief.ee_mean(step)), Mat3(belief.ee_cov(step)), box, method, seed);
  const auto [mean, cov] = belief.pose_stats(step, box.orientation);
  return pose_success_probability(mean, cov, box, method, seed);
}

}  // namespace vsplan
