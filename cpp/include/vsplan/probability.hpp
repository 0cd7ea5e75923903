// The probability of ending inside the tolerance box (docs/method.md s.6): sequential Gaussian
// truncation (the paper's approximation), the exact box probability of a multivariate normal
// (Genz's separation of variables with a randomized quasi-Monte Carlo rule), and plain
// Monte Carlo of the Gaussian.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "vsplan/common.hpp"

namespace vsplan {

class Belief;

/// Axis-aligned box center +- half_width in the base frame, m; optionally also limits on the
/// tool's rotation error e = log(orientation' R_tool) (its rotation vector, about the axes of
/// `orientation`), |e_i| <= half_angle_i rad (docs/method.md s.11). Without half_angle the box
/// is 3-D (position only).
struct VSPLAN_EXPORT ToleranceBox {
  Vec3 center = Vec3::Zero();
  Vec3 half_width = Vec3::Constant(0.0025);
  std::optional<Vec3> half_angle;       ///< rad, each > 0; none: position only
  Mat3 orientation = Mat3::Identity();  ///< the frame of the rotation error (a rotation, base frame)
  ToleranceBox() = default;
  /// Throws std::invalid_argument unless finite and half_width > 0.
  ToleranceBox(const Vec3& center, const Vec3& half_width);
  /// Also half_angle (rad, each > 0 and finite, or none) and orientation (orthonormal, det +1);
  /// throws std::invalid_argument naming half_angle or orientation otherwise.
  ToleranceBox(const Vec3& center, const Vec3& half_width, const std::optional<Vec3>& half_angle,
               const Mat3& orientation = Mat3::Identity());
  /// Whether the box limits the rotation error (6-D) or only the position (3-D).
  bool has_angles() const { return half_angle.has_value(); }
  /// 3 or 6: the dimension of the success test.
  int dimension() const { return has_angles() ? 6 : 3; }
  /// The position test (faces included).
  bool contains(const Vec3& p) const;
  /// The pose test: the position of T (base -> tool) in the box and, when the box has angles,
  /// |rotation_error(T)_i| <= half_angle_i for each axis.
  bool contains(const Mat4& T) const;
  /// e = rotation vector of orientation' R, rad, |e| <= pi (docs/method.md s.11).
  Vec3 rotation_error(const Mat3& R) const;
  Vec3 lower() const { return center - half_width; }
  Vec3 upper() const { return center + half_width; }
  /// The bounds of the success test in its dimension(): [center -+ half_width; -+ half_angle].
  Vec lower_bounds() const;
  Vec upper_bounds() const;
};

/// Standard normal density.
VSPLAN_EXPORT double normal_pdf(double x);
/// Standard normal cdf Phi(x) = erfc(-x / sqrt 2) / 2: full relative accuracy in the lower tail.
VSPLAN_EXPORT double normal_cdf(double x);
/// Phi^-1(p), Wichura's AS241 (PPND16, about 1e-16 relative); -inf at p = 0, +inf at p = 1,
/// NaN for p outside [0, 1] or NaN.
VSPLAN_EXPORT double normal_quantile(double p);
/// The inverse Mills ratio lambda = pdf(alpha) / cdf(alpha) of docs/method.md s.6, finite for every
/// finite alpha (a continued fraction where cdf(alpha) would underflow); ~ -alpha as alpha -> -inf.
VSPLAN_EXPORT double inverse_mills_ratio(double alpha);

namespace detail {
/// The tabulated Phi and Phi^-1 inside mvn_box_probability's integrand (docs/method.md s.6, fast
/// normal functions), for tests: Phi within 1e-13 absolute and 1e-11 relative below 0; Phi^-1
/// within 1e-12 (1 + |x|) for p in (0, 1). Phi^-1 is for 0 < p < 1 only.
VSPLAN_EXPORT double normal_cdf_tabulated(double x);
VSPLAN_EXPORT double normal_quantile_tabulated(double p);
}  // namespace detail

/// Draws used by success_probability(..., MonteCarlo): standard error <= 0.5 / sqrt(1e6) = 5e-4.
constexpr long kSuccessMonteCarloSamples = 1000000;

enum class ProbabilityMethod { Truncation, Exact, MonteCarlo };
/// The method every call uses unless told otherwise (the planner, the reports, Python).
inline constexpr ProbabilityMethod kDefaultProbabilityMethod = ProbabilityMethod::Exact;
/// "truncation", "exact" or "montecarlo"; throws std::invalid_argument otherwise.
VSPLAN_EXPORT ProbabilityMethod parse_probability_method(const std::string& name);

/// One half-space of the truncation: the probability of that plane given the earlier ones,
/// and the truncated Gaussian after it.
struct TruncationStep {
  int axis = 0;         ///< 0, 1, 2 = x, y, z
  int side = 0;         ///< +1: y_axis <= upper; -1: y_axis >= lower
  double probability = 1.0;
  Vec3 mean = Vec3::Zero();
  Mat3 cov = Mat3::Zero();
};

/// Sequential truncation (docs/method.md s.6) in the plane order x<=, x>=, y<=, y>=, z<=, z>=
/// (upper then lower face of each axis). Returns the six steps; the success probability
/// is the product of their probabilities.
VSPLAN_EXPORT std::vector<TruncationStep> truncation_steps(const Vec3& mean, const Mat3& cov, const ToleranceBox& box);

/// One half-space of the truncation in n dimensions (docs/method.md s.6, s.11).
struct TruncationStepN {
  int axis = 0;         ///< 0..n-1 (for a pose: x, y, z, rx, ry, rz)
  int side = 0;         ///< +1: y_axis <= upper; -1: y_axis >= lower
  double probability = 1.0;
  Vec mean;
  Mat cov;
};

/// Sequential truncation of y ~ N(mean, cov) in any dimension n, planes in the order
/// 0<=, 0>=, 1<=, 1>=, ... (2n of them); an infinite bound is a plane that keeps everything.
/// For n = 3 it is the computation of truncation_steps above. Throws std::invalid_argument
/// naming mean, cov, lower or upper.
VSPLAN_EXPORT std::vector<TruncationStepN> truncation_steps(const Vec& mean, const Mat& cov, const Vec& lower,
                                                            const Vec& upper);

/// Exact box probability with an error estimate.
struct BoxProbability {
  double value = 0;
  double error = 0;     ///< 3 standard errors of the randomized rule (3.5 when the integral is 2-D)
  long evaluations = 0;
};

/// P(lower <= y <= upper) for y ~ N(mean, cov), any dimension; infinite bounds allowed.
/// Genz's separation of variables (Genz-Bretz variable ordering) with a seeded randomized
/// quasi-Monte Carlo rule, 8 random shifts (Fibonacci lattices with a quintic periodizing transform
/// when the integral is 2-D, i.e. a full-rank 3-D box; a Richtmyer rule otherwise; docs/method.md
/// s.6), points increased until error <= abs_tol or
/// max_evaluations (>= 8) would be exceeded. cov: symmetric positive semi-definite (a singular one is handled: rows
/// beyond its rank are folded into the limits). Dimension 1 (or rank 1) is exact, error 0.
/// Throws std::invalid_argument naming mean, cov, lower, upper, abs_tol or max_evaluations.
VSPLAN_EXPORT BoxProbability mvn_box_probability(const Vec& mean, const Mat& cov, const Vec& lower, const Vec& upper,
                                                 double abs_tol = 1e-4, std::uint64_t seed = 0,
                                                 long max_evaluations = 2000000);

/// Monte Carlo of the Gaussian: the fraction of `samples` draws inside the box.
VSPLAN_EXPORT double mvn_box_probability_mc(const Vec& mean, const Mat& cov, const Vec& lower, const Vec& upper,
                                            long samples, std::uint64_t seed = 0);

/// The success probability of a tool position y ~ N(mean, cov) for the box, by method:
/// Truncation = product of the six truncation_steps probabilities; Exact = mvn_box_probability
/// at abs_tol 1e-4; MonteCarlo = mvn_box_probability_mc with kSuccessMonteCarloSamples draws.
/// cov must be symmetric (asymmetry below 1e-8 relative is averaged away) and positive
/// semi-definite, m^2; otherwise std::invalid_argument naming `cov`.
VSPLAN_EXPORT double success_probability(const Vec3& mean, const Mat3& cov, const ToleranceBox& box,
                                         ProbabilityMethod method = kDefaultProbabilityMethod,
                                         std::uint64_t seed = 0);

/// The success probability of a pose y = [position; rotation error] ~ N(mean, cov) for a box
/// with angles (docs/method.md s.11), by method: Truncation over the 12 planes of
/// truncation_steps(mean, cov, box.lower_bounds(), box.upper_bounds()), Exact at abs_tol 1e-4
/// (angle limits whose marginal tails hold < 1e-7 dropped; all three dropped, the 3-D number),
/// MonteCarlo with kSuccessMonteCarloSamples draws. Throws std::invalid_argument naming box when
/// it has no half_angle, cov when not a covariance.
VSPLAN_EXPORT double pose_success_probability(const Vec6& mean, const Mat6& cov, const ToleranceBox& box,
                                              ProbabilityMethod method = kDefaultProbabilityMethod,
                                              std::uint64_t seed = 0);

/// The success probability at step t (t < 0 counts from the end: -1 = the last) of a belief:
/// its tool position (ee_mean, ee_cov) for a 3-D box, its pose statistics about the box's
/// orientation (Belief::pose_stats) for a box with angles. Throws std::invalid_argument naming
/// t out of range.
VSPLAN_EXPORT double success_probability(const Belief& belief, const ToleranceBox& box,
                                         ProbabilityMethod method = kDefaultProbabilityMethod, int t = -1,
                                         std::uint64_t seed = 0);

}  // namespace vsplan
