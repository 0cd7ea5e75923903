#include "vsplan/lqg.hpp"

#include "detail/pose6.hpp"
#include "detail/propagator.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <sstream>

namespace vsplan {

// ---------------------------------------------------------------- Belief

namespace {
void check_step(int t, int steps) {
  if (t < 0 || t > steps)
    throw std::invalid_argument("t: expected a step in [0, " + std::to_string(steps) + "], got " + std::to_string(t));
}
}  // namespace

Belief::Belief(int dof, int steps, int state_size, int joint_states)
    : dof_(dof), n_(state_size == 0 ? dof : state_size), na_(joint_states == 0 ? dof : joint_states), steps_(steps) {
  if (dof < 1) throw std::invalid_argument("dof: expected >= 1, got " + std::to_string(dof));
  if (steps < 1) throw std::invalid_argument("steps: expected >= 1, got " + std::to_string(steps));
  if (n_ < dof)
    throw std::invalid_argument("state_size: expected >= dof = " + std::to_string(dof) + " (or 0), got " +
                                std::to_string(state_size));
  if (na_ < dof || na_ > n_)
    throw std::invalid_argument("joint_states: expected in [dof, state_size] (or 0), got " +
                                std::to_string(joint_states));
  const size_t n = static_cast<size_t>(dof), ns = static_cast<size_t>(n_), T = static_cast<size_t>(steps) + 1;
  x_nominal_.resize(steps + 1, dof);
  u_nominal_.resize(steps + 1, dof);
  state_cov_.assign(T * n * n, 0.0);
  R_.assign(T * 4 * ns * ns, 0.0);
  ee_mean_.assign(T * 3, 0.0);
  ee_cov_.assign(T * 9, 0.0);
  ee_nominal_.assign(T * 3, 0.0);
  state_mean_.assign(T * n, 0.0);
  tool_rotation_.assign(T * 9, 0.0);
  motion_cov_.assign(T * 36, 0.0);
  motion_mean_.assign(T * 6, 0.0);
  pose_mean_.assign(T * 6, 0.0);
  pose_cov_.assign(T * 36, 0.0);
}

bool Belief::visible(int t) const {
  check_step(t, steps_);
  return gains_->visible.size() > static_cast<size_t>(t) && gains_->visible[t] != 0;
}

Eigen::Map<const Mat> Belief::state_cov(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Mat>(state_cov_.data() + static_cast<size_t>(t) * dof_ * dof_, dof_, dof_);
}

Eigen::Map<const Mat> Belief::R(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Mat>(R_.data() + static_cast<size_t>(t) * 4 * n_ * n_, 2 * n_, 2 * n_);
}

Eigen::Map<const Vec3> Belief::ee_mean(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Vec3>(ee_mean_.data() + static_cast<size_t>(t) * 3);
}

Eigen::Map<const Vec3> Belief::ee_nominal(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Vec3>(ee_nominal_.data() + static_cast<size_t>(t) * 3);
}

Eigen::Map<const Vec> Belief::state_mean(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Vec>(state_mean_.data() + static_cast<size_t>(t) * dof_, dof_);
}

Eigen::Map<const Mat3> Belief::ee_cov(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Mat3>(ee_cov_.data() + static_cast<size_t>(t) * 9);
}

std::pair<Vec3, Mat3> Belief::ellipsoid(int t, double k) const {
  check::positive(k, "k");
  const Mat3 S = ee_cov(t);
  Eigen::SelfAdjointEigenSolver<Mat3> eig(0.5 * (S + S.transpose()));
  // docs/method.md s.5: axes = V sqrt(D) k; an eigenvalue a rounding error below zero is a flat axis.
  const Vec3 radii = k * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return {Vec3(ee_mean(t)), eig.eigenvectors() * radii.asDiagonal()};
}

Eigen::Map<const Mat3> Belief::tool_rotation(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Mat3>(tool_rotation_.data() + static_cast<size_t>(t) * 9);
}

Eigen::Map<const Mat6> Belief::motion_cov(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Mat6>(motion_cov_.data() + static_cast<size_t>(t) * 36);
}

Eigen::Map<const Vec6> Belief::motion_mean(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Vec6>(motion_mean_.data() + static_cast<size_t>(t) * 6);
}

Eigen::Map<const Vec6> Belief::pose_mean(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Vec6>(pose_mean_.data() + static_cast<size_t>(t) * 6);
}

Eigen::Map<const Mat6> Belief::pose_cov(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Mat6>(pose_cov_.data() + static_cast<size_t>(t) * 36);
}

std::pair<Vec6, Mat6> Belief::pose_stats(int t, const Mat3& O) const {
  check_step(t, steps_);
  check::matrix(O, 3, 3, "orientation");
  return pose_moments(tool_rotation(t), ee_mean(t), motion_mean(t), motion_cov(t), O);
}

std::pair<Vec6, Mat6> pose_moments(const Mat3& R, const Vec3& position_mean, const Vec6& motion_mean,
                                   const Mat6& motion_cov, const Mat3& O) {
  // docs/method.md s.11: e = log(O' R(x)); with R(x* + dx) = exp([J_w dx]x) R(x*),
  // O' R = exp([O' J_w dx]x) O' R*, so de = Lw(e*) O' J_w dx (Lw: the inverse left Jacobian).
  const Vec3 e_nom = detail::theta_u(O.transpose() * R);
  const Mat3 G = detail::theta_u_interaction(e_nom) * O.transpose();
  Vec6 mean;
  mean.head<3>() = position_mean;
  mean.tail<3>() = e_nom + G * motion_mean.tail<3>();
  // S = B motion_cov B' with B = blkdiag(I, G), block by block.
  Mat6 S;
  S.topLeftCorner<3, 3>() = motion_cov.topLeftCorner<3, 3>();
  const Mat3 C = motion_cov.topRightCorner<3, 3>() * G.transpose();
  S.topRightCorner<3, 3>() = C;
  S.bottomLeftCorner<3, 3>() = C.transpose();
  const Mat3 Srr = G * motion_cov.bottomRightCorner<3, 3>() * G.transpose();
  S.bottomRightCorner<3, 3>() = 0.5 * (Srr + Srr.transpose());
  return {mean, S};
}

// ---------------------------------------------------------------- checks

Mat check_trajectory_and_p0(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const std::optional<Mat>& P0) {
  const int n = model.dof();
  if (q_traj.rows() < 2 || q_traj.cols() != n)
    throw std::invalid_argument("q_traj: expected shape (l+1, " + std::to_string(n) + ") with l+1 >= 2, got (" +
                                std::to_string(q_traj.rows()) + ", " + std::to_string(q_traj.cols()) + ")");
  for (Eigen::Index t = 0; t < q_traj.rows(); ++t)
    for (Eigen::Index j = 0; j < n; ++j)
      if (!std::isfinite(q_traj(t, j))) {
        std::ostringstream s;
        s << "q_traj: expected finite values, got " << q_traj(t, j) << " at row " << t << ", column " << j;
        throw std::invalid_argument(s.str());
      }
  if (P0) {
    // With an uncertain target P0 may be the whole state's (docs/method.md s.12), e.g. a filter's;
    // with a lagged actuator it is the joints' (the second states start from them, s.20).
    const int ns = model.state_size();
    check::spd(*P0, ns > n && P0->rows() == ns && !model.actuator().lagged() ? ns : n, "P0");
    return *P0;
  }
  return model.motion_cov();
}

Mat augmented_p0(const Model& model, const Mat& P0) {
  if (P0.rows() == model.state_size()) return P0;
  const int n = model.dof(), ns = model.state_size();
  if (ns == n) return P0;
  Mat A = Mat::Zero(ns, ns);
  A.topLeftCorner(n, n) = P0;
  // s.20: at rest at the start a servo's target is the joint itself (r_0 = q_0), a drive's
  // velocity is exactly zero.
  if (model.actuator().second_state_is_position()) {
    A.block(0, n, n, n) = P0;
    A.block(n, 0, n, n) = P0;
    A.block(n, n, n, n) = P0;
  }
  if (model.has_target_prior())
    A.bottomRightCorner<6, 6>().diagonal() = model.target_prior_std().array().square().matrix();
  return A;
}

namespace {

void run_any(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta, const Mat& P0,
             LqgGains& g, Belief* b) {
  switch (model.state_size()) {
    case 6:
      detail::run_propagator<6>(model, q_traj, alpha, beta, P0, g, b);
      break;
    case 7:
      detail::run_propagator<7>(model, q_traj, alpha, beta, P0, g, b);
      break;
    case 12:
      // A lagged 6-joint arm; the integrator with an uncertain target keeps the dynamic path.
      if (model.actuator().lagged())
        detail::run_propagator<12>(model, q_traj, alpha, beta, P0, g, b);
      else
        detail::run_propagator<Eigen::Dynamic>(model, q_traj, alpha, beta, P0, g, b);
      break;
    default:
      detail::run_propagator<Eigen::Dynamic>(model, q_traj, alpha, beta, P0, g, b);
  }
}

}  // namespace

LqgGains compute_gains(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                       const std::optional<Mat>& P0) {
  check::positive(alpha, "alpha");
  check::positive(beta, "beta");
  const Mat p0 = augmented_p0(model, check_trajectory_and_p0(model, q_traj, P0));
  LqgGains g;
  run_any(model, q_traj, alpha, beta, p0, g, nullptr);
  return g;
}

Belief propagate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                 const std::optional<Mat>& P0) {
  check::positive(alpha, "alpha");
  check::positive(beta, "beta");
  const Mat p0 = augmented_p0(model, check_trajectory_and_p0(model, q_traj, P0));
  const int steps = static_cast<int>(q_traj.rows()) - 1;
  Belief b(model.dof(), steps, model.state_size(), model.joint_state_size());
  b.set_tau(model.tau());
  b.set_pose_frame(model.target().topLeftCorner<3, 3>());
  RowMat& x = b.x_nominal_mut();
  RowMat& u = b.u_nominal_mut();
  if (model.actuator().lagged()) {
    // s.20: the joints lag the commanded path; the belief keeps both.
    b.actuator_nominal_mut() = actuator_nominal(model.actuator(), model.tau(), q_traj);
    b.q_command_mut() = q_traj;
    x = b.actuator_nominal().leftCols(model.dof());
  } else {
    x = q_traj;
  }
  u.topRows(steps) = (q_traj.bottomRows(steps) - q_traj.topRows(steps)) / model.tau();
  u.row(steps).setZero();
  auto g = std::make_shared<LqgGains>();
  run_any(model, q_traj, alpha, beta, p0, *g, &b);
  b.set_gains(std::move(g));
  return b;
}

}  // namespace vsplan
