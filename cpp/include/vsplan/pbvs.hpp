// The plain PBVS baseline (docs/method.md s.13): ViSP's vpServo, eye-in-hand, features
// s = (cd_t_c, theta-u of cd_R_c) with s* = 0 where the desired camera frame cd is the camera
// at the capture pose (tool frame on the target, so cd_T_o = eTc^-1), the CURRENT
// interaction matrix, and the camera velocity mapped to joint velocities by a damped
// pseudo-inverse of the camera-frame Jacobian under joint speed limits. Its Monte Carlo with
// the noise of the LQG simulation, and its predicted spread by linearising the closed loop.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"
#include "vsplan/montecarlo.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/simulate.hpp"

namespace vsplan {

/// Settings of the PBVS law and of its runs.
struct VSPLAN_EXPORT PbvsOptions {
  /// lambda, 1/s: v_c = -lambda L^+ (s - s*); with adaptive_ratio > 1 it is vpAdaptiveGain's
  /// lambda(inf), the gain at large errors.
  double gain = 0.5;
  /// vpAdaptiveGain's lambda(0) / lambda(inf), >= 1; 1 = constant gain. The default 4 (gain 2/s
  /// near convergence at gain 0.5) lets the loop settle within 200 periods of 0.05 s and damps the
  /// random walk of the motion noise, as in ViSP's examples (lambda(0) = 4, lambda(inf) = 0.4).
  double adaptive_ratio = 4.0;
  /// vpAdaptiveGain's slope lambda'(0); 0 = 7.5 lambda(0), ViSP's usual ratio.
  double gain_slope = 0.0;
  /// Control periods per run (the run stops earlier at convergence), >= 1.
  int steps = 200;
  /// Joint speed limits, rad/s (dof); empty = pi/2 for every joint. A command over the
  /// limits is scaled down as a whole, keeping its direction.
  Vec max_joint_speed;
  /// Damped pseudo-inverse of the 6 x dof camera Jacobian: below singular value
  /// `singular_threshold` the damping grows smoothly to `damping` (both in the Jacobian's
  /// units, m/rad and 1).
  double damping = 0.02;
  double singular_threshold = 0.05;
  /// Convergence: stop when the measured |cd_t_c| < tolerance_t (m) and |theta-u| < tolerance_r (rad).
  double tolerance_t = 1e-6;
  double tolerance_r = 1e-6;
  /// false: no motion or measurement noise and x_0 = q_start (the nominal run).
  bool noise = true;

  /// Throws std::invalid_argument naming the option (gain <= 0, steps < 1, ...).
  void validate(int dof) const;
  /// max_joint_speed or the default, length dof.
  Vec speed_limits(int dof) const;
};

/// One PBVS law instance. Holds a vpServo, which is not thread-safe: one per thread.
class VSPLAN_EXPORT PbvsLaw {
 public:
  PbvsLaw(const Model& model, const PbvsOptions& options);
  ~PbvsLaw();
  PbvsLaw(const PbvsLaw&) = delete;
  PbvsLaw& operator=(const PbvsLaw&) = delete;

  /// Joint velocity command qd (dof, rad/s) at the joint state q (dof, rad, read from the
  /// encoders) for the measurement z = [c_t_o (m); theta-u of c_R_o (rad)].
  /// \param converged set when the measured error is below the tolerances.
  void command(const Eigen::Ref<const Vec>& q, const Vec6& z, Eigen::Ref<Vec> qd, bool* converged = nullptr);

  /// The pose6 of cd_T_o, the measurement at the capture pose.
  const Vec6& z_desired() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The PBVS loop's nominal run and its predicted spread (the analogue of docs/method.md s.4):
/// x_{t+1} = x_t + tau f(x_t, z_t) + m,  z_t = h(x_t) + n_t, linearised about the noise-free run,
///   X_{t+1} = A_t X_t A_t' + tau^2 F_t N_t F_t' + M,  A_t = I + tau (df/dx + F_t H_t),  F_t = df/dz,
/// X_0 = P0; df/dx and df/dz by central differences of the law.
struct VSPLAN_EXPORT PbvsPrediction {
  int dof = 0, steps = 0;
  double tau = 0;
  int converged_step = -1;   ///< first step at which the nominal run met the tolerances (-1: never)
  RowMat q;                  ///< nominal joint states x*_t, (steps+1) x dof, rad
  RowMat qd;                 ///< nominal commands, (steps+1) x dof, rad/s (last row 0)
  RowMat ee_mean;            ///< tool position g(x*_t), (steps+1) x 3, m
  std::vector<double> state_cov;  ///< X_t, (steps+1) blocks of dof x dof column-major, rad^2
  std::vector<double> ee_cov;     ///< J X_t J', (steps+1) blocks of 3 x 3, m^2

  Eigen::Map<const Mat> state_cov_at(int t) const {
    return Eigen::Map<const Mat>(state_cov.data() + static_cast<size_t>(t) * dof * dof, dof, dof);
  }
  Eigen::Map<const Mat3> ee_cov_at(int t) const { return Eigen::Map<const Mat3>(ee_cov.data() + static_cast<size_t>(t) * 9); }
};

/// Checks q_start (length dof, finite, target in front of the camera) and P0 (SPD, or
/// diag(joint_noise_std^2) by default); throws std::invalid_argument naming the argument.
VSPLAN_EXPORT Mat check_pbvs_start(const Model& model, const Eigen::Ref<const Vec>& q_start,
                                   const std::optional<Mat>& P0);

/// The noise-free PBVS run from q_start over options.steps periods and its linearised spread.
/// Throws std::runtime_error if the nominal run loses the target.
VSPLAN_EXPORT PbvsPrediction predict_pbvs(const Model& model, const Eigen::Ref<const Vec>& q_start,
                                          const PbvsOptions& options = PbvsOptions(),
                                          const std::optional<Mat>& P0 = std::nullopt);

/// Monte Carlo of the PBVS loop from q_start: x_0 = q_start + N(0, P0); each period the
/// measurement of the true cTo with noise N(x_t), the law's command, x_{t+1} = x_t + tau qd + m.
/// A run stops at convergence or after options.steps periods; a run that loses the target
/// is counted as diverged (a failure). Same seed, same numbers, whatever the thread count.
VSPLAN_EXPORT Simulation simulate_pbvs(const Model& model, const Eigen::Ref<const Vec>& q_start,
                                       const ToleranceBox& box, long runs, std::uint64_t seed = 0,
                                       const PbvsOptions& options = PbvsOptions(),
                                       const std::optional<Mat>& P0 = std::nullopt, int threads = 0,
                                       bool keep_traces = false);

/// The same Monte Carlo keeping only the per-run outputs `outputs` asks for: memory is
/// O(kept_runs + traced_runs x steps), whatever `runs` (up to kMaxMonteCarloRuns); stops
/// with Stopped when outputs.stop is requested.
VSPLAN_EXPORT Simulation simulate_pbvs(const Model& model, const Eigen::Ref<const Vec>& q_start,
                                       const ToleranceBox& box, long runs, std::uint64_t seed,
                                       const PbvsOptions& options, const std::optional<Mat>& P0, int threads,
                                       const MonteCarloOptions& outputs);

}  // namespace vsplan
