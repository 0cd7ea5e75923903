// LQG-MP (docs/method.md s.3-5): LQR gains backward, Kalman gains forward (Joseph form), the
// joint covariance R_t of the true deviation and its estimate forward, their means where the
// camera's measurements are biased (s.9.1), and the tool position's mean and covariance per step.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"

namespace vsplan {

struct BeliefValidity;   // validity.hpp

/// Gains of the LQG tracker along one nominal trajectory of l+1 rows (docs/method.md s.3,
/// s.10). Neither set depends on measurements, so both are computed once per trajectory and
/// shared (immutable) by the belief, the tracker and the Monte Carlo.
///
/// The estimated state has n = state_size entries: the joint deviation (dof), followed, when the
/// model has a target prior, by the target's pose error d (6; docs/method.md s.12).
/// With a lagged actuator (docs/method.md s.20) the arm's part of the state is [q; s] (2 dof:
/// the joints, then the servo targets or the drive velocities), and the target error follows.
struct VSPLAN_EXPORT LqgGains {
  int dof = 0;
  int state_size = 0;            ///< n: the arm's states (dof, or 2 dof lagged), + 6 with an uncertain target
  int joint_states = 0;          ///< the arm's states: dof, or 2 dof with a lagged actuator
  /// The deviation's transition and input matrices with a lagged actuator (n x n, n x dof:
  /// xb_t = A xb_{t-1} + B ub_{t-1} + [m_t; 0]); empty for the integrator (A = I, B = [tau I; 0]).
  Mat A, B;
  int steps = 0;                 ///< l
  double alpha = 1.0;            ///< LQR state weight they were computed with, C = alpha I
  double beta = 1.0;             ///< LQR input weight, D = beta I
  Mat P0;                        ///< initial estimate covariance, n x n (blkdiag(P0_joints, diag(prior^2)))
  std::vector<Mat> L;            ///< L_t, t = 0..l-1, each dof x n: ub_t = L_t xt_t
  std::vector<Mat> K;            ///< K_t, t = 0..l, each n x 6; K_0 = 0, and K_t = 0 where not visible
  std::vector<Mat> H;            ///< H_t at x*_t, t = 0..l, each 6 x n (zero where not visible)
  /// Gamma, dof x 6: the joint offset that keeps the tool on the moved target at the capture,
  /// Gamma d (docs/method.md s.12); empty when the target is known.
  Mat goal_shift;
  std::vector<Vec6> z_nominal;   ///< h(x*_t), t = 0..l (unspecified where not visible)
  std::vector<Mat6> noise_cov;   ///< N_t, t = 0..l, full 6x6 (zero where not visible)
  /// b_t, the measurement bias at x*_t (Camera::evaluate_with_bias), t = 0..l, pose6 units
  /// (zero where not visible, and everywhere for an unbiased camera; docs/method.md s.9.1).
  std::vector<Vec6> bias;
  /// Whether some b_t is nonzero (then the belief propagates the means of s.9.1).
  bool biased = false;
  /// 1 where the camera sees the target at x*_t (a measurement update), t = 0..l
  /// (docs/method.md s.10: no update, K_t = 0, where 0).
  std::vector<std::uint8_t> visible;
  std::vector<Mat> P;            ///< filter covariance P_t, t = 0..l, n x n (P_0 = P0)
  /// Whether the estimate includes the target's pose error (state_size = joint_states + 6).
  bool uncertain_target() const { return state_size > (joint_states > 0 ? joint_states : dof); }
  /// Whether the arm's model is a lagged actuator (joint_states = 2 dof).
  bool lagged() const { return A.size() > 0; }
};

/// The belief along a nominal trajectory: LQG-MP's Gaussian of [true dev; estimate] and
/// the tool position. Buffers are contiguous, one column-major matrix (or vector) after another.
class VSPLAN_EXPORT Belief {
 public:
  Belief() = default;
  /// state_size: n, the estimated state's size (dof, or dof + 6 with an uncertain target; 0 = dof).
  /// joint_states: the arm's states (dof, or 2 dof with a lagged actuator; 0 = dof).
  Belief(int dof, int steps, int state_size = 0, int joint_states = 0);

  int dof() const { return dof_; }
  int state_size() const { return n_; }
  int steps() const { return steps_; }   ///< l; there are l+1 time points
  double tau() const { return tau_; }

  /// Nominal joints x*_t, (l+1) x dof, rad; and controls u*_t, (l+1) x dof, rad/s (u*_l = 0).
  /// With a lagged actuator x* is where the joints are, behind the commanded path (s.20).
  const RowMat& x_nominal() const { return x_nominal_; }
  const RowMat& u_nominal() const { return u_nominal_; }
  /// The commanded trajectory the belief was computed for ((l+1) x dof, rad; u*_t its
  /// differences over tau): x_nominal itself for the integrator.
  const RowMat& q_command() const { return q_command_.size() ? q_command_ : x_nominal_; }
  /// The arm's whole nominal state [q*_t, s*_t], (l+1) x joint_state_size (x_nominal for the
  /// integrator).
  const RowMat& actuator_nominal() const { return actuator_nominal_.size() ? actuator_nominal_ : x_nominal_; }
  /// The arm's states: dof, or 2 dof with a lagged actuator.
  int joint_state_size() const { return na_; }

  /// The joints' block of X_t (X_t = top-left n x n block of R_t): joint-space covariance at
  /// step t, dof x dof, rad^2.
  Eigen::Map<const Mat> state_cov(int t) const;
  /// R_t, 2n x 2n (docs/method.md s.4): the covariance of [true state; estimate], n = state_size()
  /// (with an uncertain target the state is [joint deviation; target error], s.12).
  Eigen::Map<const Mat> R(int t) const;
  /// m_x,t, the mean of the true deviation xb_t, dof, rad: zero unless the camera's
  /// measurements are biased (docs/method.md s.9.1).
  Eigen::Map<const Vec> state_mean(int t) const;
  /// The predicted mean of the tool position, g(x*_t) + J_t m_x,t, m (docs/method.md s.5,
  /// s.9.1); equal to ee_nominal(t) for an unbiased camera.
  Eigen::Map<const Vec3> ee_mean(int t) const;
  /// The tool position at the nominal state, g(x*_t), m.
  Eigen::Map<const Vec3> ee_nominal(int t) const;
  /// Sigma_t = J X_t J', 3x3, m^2. With an uncertain target, of the tool position relative to
  /// the true target (docs/method.md s.12): J = [J_q, E_t] over [joints; target error].
  Eigen::Map<const Mat3> ee_cov(int t) const;
  /// k-sigma ellipsoid at step t: center and semi-axes (columns), m.
  std::pair<Vec3, Mat3> ellipsoid(int t, double k = 3.0) const;

  // The tool pose (docs/method.md s.11).
  /// The tool rotation at the nominal state, R(x*_t), base frame.
  Eigen::Map<const Mat3> tool_rotation(int t) const;
  /// The covariance of the tool's small motion [dp; dphi] = J_t xb_t (base frame, rows [v; w]
  /// of the tool Jacobian): J_t X_t J_t', 6x6; its top-left block is ee_cov(t).
  Eigen::Map<const Mat6> motion_cov(int t) const;
  /// The mean of that motion, J_t m_x,t (zero for an unbiased camera).
  Eigen::Map<const Vec6> motion_mean(int t) const;
  /// The rotation the pose statistics below are taken about: the model's target rotation.
  const Mat3& pose_frame() const { return pose_frame_; }
  /// The mean of [tool position (base frame); rotation error e = log(O' R_tool) (the axes of
  /// O = pose_frame())] at step t: [ee_mean; log(O' R(x*_t)) + G_t J_w m_x,t], m and rad.
  Eigen::Map<const Vec6> pose_mean(int t) const;
  /// Its covariance B_t J_t X_t J_t' B_t', B_t = blkdiag(I, G_t), G_t = Lw(e*_t) O'
  /// (docs/method.md s.11), 6x6.
  Eigen::Map<const Mat6> pose_cov(int t) const;
  /// pose_mean / pose_cov about another frame's rotation O (a tolerance box's orientation).
  std::pair<Vec6, Mat6> pose_stats(int t, const Mat3& O) const;

  const std::vector<double>& state_cov_buffer() const { return state_cov_; }
  const std::vector<double>& R_buffer() const { return R_; }
  const std::vector<double>& ee_mean_buffer() const { return ee_mean_; }
  const std::vector<double>& ee_nominal_buffer() const { return ee_nominal_; }
  const std::vector<double>& state_mean_buffer() const { return state_mean_; }
  const std::vector<double>& ee_cov_buffer() const { return ee_cov_; }
  const std::vector<double>& pose_mean_buffer() const { return pose_mean_; }
  const std::vector<double>& pose_cov_buffer() const { return pose_cov_; }
  const std::vector<double>& tool_rotation_buffer() const { return tool_rotation_; }
  /// The gains the belief was computed with (shared, immutable).
  const LqgGains& gains() const { return *gains_; }
  const std::shared_ptr<const LqgGains>& gains_ptr() const { return gains_; }
  /// Whether step t had a measurement update (the target visible at x*_t).
  bool visible(int t) const;
  /// The validity of the prediction for the tracker it was assessed against (validity.hpp,
  /// docs/method.md s.19); null until assessed (plan() and vsplan.propagate assess it).
  const BeliefValidity* validity() const { return validity_.get(); }
  void set_validity(const BeliefValidity& v);   // defined in validity.cpp

  // Writable access for the propagation.
  double* state_cov_data(int t) { return state_cov_.data() + static_cast<size_t>(t) * dof_ * dof_; }
  double* R_data(int t) { return R_.data() + static_cast<size_t>(t) * 4 * n_ * n_; }
  double* ee_mean_data(int t) { return ee_mean_.data() + static_cast<size_t>(t) * 3; }
  double* ee_nominal_data(int t) { return ee_nominal_.data() + static_cast<size_t>(t) * 3; }
  double* state_mean_data(int t) { return state_mean_.data() + static_cast<size_t>(t) * dof_; }
  double* ee_cov_data(int t) { return ee_cov_.data() + static_cast<size_t>(t) * 9; }
  double* tool_rotation_data(int t) { return tool_rotation_.data() + static_cast<size_t>(t) * 9; }
  double* motion_cov_data(int t) { return motion_cov_.data() + static_cast<size_t>(t) * 36; }
  double* motion_mean_data(int t) { return motion_mean_.data() + static_cast<size_t>(t) * 6; }
  double* pose_mean_data(int t) { return pose_mean_.data() + static_cast<size_t>(t) * 6; }
  double* pose_cov_data(int t) { return pose_cov_.data() + static_cast<size_t>(t) * 36; }
  void set_pose_frame(const Mat3& O) { pose_frame_ = O; }
  RowMat& x_nominal_mut() { return x_nominal_; }
  RowMat& u_nominal_mut() { return u_nominal_; }
  RowMat& q_command_mut() { return q_command_; }
  RowMat& actuator_nominal_mut() { return actuator_nominal_; }
  void set_gains(std::shared_ptr<const LqgGains> g) { gains_ = std::move(g); }
  void set_tau(double tau) { tau_ = tau; }

 private:
  int dof_ = 0, n_ = 0, na_ = 0, steps_ = 0;
  double tau_ = 0;
  RowMat x_nominal_, u_nominal_, q_command_, actuator_nominal_;
  std::vector<double> state_cov_, R_, ee_mean_, ee_cov_, ee_nominal_, state_mean_;
  std::vector<double> tool_rotation_, motion_cov_, motion_mean_, pose_mean_, pose_cov_;
  Mat3 pose_frame_ = Mat3::Identity();
  std::shared_ptr<const LqgGains> gains_ = std::make_shared<LqgGains>();
  std::shared_ptr<const BeliefValidity> validity_;
};

/// Checks a nominal trajectory for `model` (at least 2 rows, dof columns, finite) and
/// returns P0 (given, checked SPD, or the default diag(joint_noise_std^2)): dof x dof, or with
/// an uncertain target also the whole state's (dof + 6 square, docs/method.md s.12).
/// (The gains' P0 adds the target prior's block to a dof x dof one, augmented_p0.)
VSPLAN_EXPORT Mat check_trajectory_and_p0(const Model& model, const Eigen::Ref<const RowMat>& q_traj,
                                          const std::optional<Mat>& P0);
/// blkdiag(P0, diag(target_prior_std^2)) with a target prior (docs/method.md s.12) and a
/// dof x dof P0; else P0 as it is.
VSPLAN_EXPORT Mat augmented_p0(const Model& model, const Mat& P0);

/// The LQR and Kalman gains along q_traj ((l+1) x dof, one row per control period;
/// u*_t = (q_{t+1} - q_t) / tau). C = alpha I, D = beta I. Where the camera does not see the
/// target at x*_t there is no update (visible[t] = 0, K_t = 0). Throws std::invalid_argument
/// on bad input (names the argument); std::runtime_error if a covariance turns non-finite.
VSPLAN_EXPORT LqgGains compute_gains(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha = 1.0,
                                     double beta = 1.0, const std::optional<Mat>& P0 = std::nullopt);

/// LQG-MP along q_traj: gains, R_t, X_t, tool mean and covariance per step.
/// The pose statistics of docs/method.md s.11 about the rotation O from the nominal tool
/// rotation R, the position mean, and the motion's mean w (6) and covariance S (6x6, [v; w]).
VSPLAN_EXPORT std::pair<Vec6, Mat6> pose_moments(const Mat3& R, const Vec3& position_mean, const Vec6& motion_mean,
                                                 const Mat6& motion_cov, const Mat3& O);

VSPLAN_EXPORT Belief propagate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha = 1.0,
                               double beta = 1.0, const std::optional<Mat>& P0 = std::nullopt);

}  // namespace vsplan
