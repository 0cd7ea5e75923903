#include "vsplan/lqg.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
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

Belief::Belief(int dof, int steps) : dof_(dof), steps_(steps) {
  if (dof < 1) throw std::invalid_argument("dof: expected >= 1, got " + std::to_string(dof));
  if (steps < 1) throw std::invalid_argument("steps: expected >= 1, got " + std::to_string(steps));
  const size_t n = static_cast<size_t>(dof), T = static_cast<size_t>(steps) + 1;
  x_nominal_.resize(steps + 1, dof);
  u_nominal_.resize(steps + 1, dof);
  state_cov_.assign(T * n * n, 0.0);
  R_.assign(T * 4 * n * n, 0.0);
  ee_mean_.assign(T * 3, 0.0);
  ee_cov_.assign(T * 9, 0.0);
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
  return Eigen::Map<const Mat>(R_.data() + static_cast<size_t>(t) * 4 * dof_ * dof_, 2 * dof_, 2 * dof_);
}

Eigen::Map<const Vec3> Belief::ee_mean(int t) const {
  check_step(t, steps_);
  return Eigen::Map<const Vec3>(ee_mean_.data() + static_cast<size_t>(t) * 3);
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
    check::spd(*P0, n, "P0");
    return *P0;
  }
  return model.motion_cov();
}

namespace {

// LQR for A = I, B = tau I, C = alpha I, D = beta I (docs/method.md s.3): every S_t is a multiple
// s_t of the identity, so L_t = lambda_t I with lambda_t = -tau s_{t+1} / (tau^2 s_{t+1} + beta)
// and s_t = alpha + s_{t+1} + tau s_{t+1} lambda_t.
std::vector<double> lqr_scalars(int steps, double tau, double alpha, double beta) {
  std::vector<double> lambda(steps);
  double s = alpha;
  for (int t = steps - 1; t >= 0; --t) {
    lambda[t] = -tau * s / (tau * tau * s + beta);
    s = alpha + s + tau * s * lambda[t];
  }
  return lambda;
}

[[noreturn]] void not_finite(int t, const char* what) {
  throw std::runtime_error(std::string("propagate: ") + what + " became non-finite at step " + std::to_string(t) +
                           "; the trajectory's noise or gains are out of range");
}

// One pass forward along the trajectory: camera model, Kalman gains (Joseph form) and, when
// `belief` is given, R_t and the tool statistics (docs/method.md s.3-5). N = 6 uses fixed-size
// types; N = Eigen::Dynamic handles any dof. The loop allocates nothing but the gain storage.
template <int N>
struct Propagator {
  static constexpr int N2 = N == Eigen::Dynamic ? Eigen::Dynamic : 2 * N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  using Mat6N = Eigen::Matrix<double, 6, N>;
  using MatN6 = Eigen::Matrix<double, N, 6>;
  using Mat3N = Eigen::Matrix<double, 3, N>;
  using MatR = Eigen::Matrix<double, N2, N2>;

  const Model& model;
  int n;
  MatN P, Pm, IKH, Gam, Tmp, Tmp2, Ytl, Ytr, Ybl, Ybr, Dif, XX, XE, EE, MG;
  Mat6N J, H, HPm, Kt;
  MatN6 K, KN;
  Mat3N Jp;
  Mat6 S;
  VecN m2;
  Eigen::LLT<Mat6> llt;

  explicit Propagator(const Model& m) : model(m), n(m.dof()) {
    for (MatN* A : {&P, &Pm, &IKH, &Gam, &Tmp, &Tmp2, &Ytl, &Ytr, &Ybl, &Ybr, &Dif, &XX, &XE, &EE, &MG}) A->resize(n, n);
    J.resize(6, n);
    H.resize(6, n);
    HPm.resize(6, n);
    Kt.resize(6, n);
    K.resize(n, 6);
    KN.resize(n, 6);
    Jp.resize(3, n);
    m2 = model.joint_noise_std().array().square().matrix();
  }

  // FK, Jacobian and camera at x*_t; fills H, N, visibility and the tool statistics inputs.
  bool observe(const Eigen::Ref<const RowMat>& q_traj, int t, LqgGains& g, Mat4& T) {
    Eigen::Map<const Vec> q(q_traj.data() + static_cast<Eigen::Index>(t) * q_traj.outerStride(), n);
    model.robot().fk_jacobian(q, T, J);
    Eigen::Ref<Mat> Href(H);
    Vec6 z;
    Mat6 Nt;
    const bool seen = model.camera().evaluate(T, J, model.target(), z, &Href, &Nt);
    if (!seen) {
      H.setZero();
      Nt.setZero();
    }
    g.H[t] = H;
    g.z_nominal[t] = z;
    g.noise_cov[t] = Nt;
    g.visible[t] = seen ? 1 : 0;
    Jp = J.template topRows<3>();
    return seen;
  }

  void tool_stats(Belief& b, int t, const Mat4& T, const MatN& X) {
    Eigen::Map<Vec3>(b.ee_mean_data(t)) = T.topRightCorner<3, 1>();
    Mat3 E = Jp * X * Jp.transpose();
    Eigen::Map<Mat3>(b.ee_cov_data(t)) = 0.5 * (E + E.transpose());
  }

  // Kalman gain and Joseph-form update (docs/method.md s.3) from P_{t-1} to P_t; where the
  // target is not visible no update (s.10): K = 0, P = P-.
  void kalman(int t, const Mat6& Nt, bool seen) {
    Pm = P;
    Pm.diagonal() += m2;                       // P-_t = A P A' + V M V' with A = V = I
    if (!seen) {
      K.setZero();
      Gam.setZero();
      KN.setZero();
      P = Pm;
      return;
    }
    HPm.noalias() = H * Pm;
    S.noalias() = HPm * H.transpose();
    S += Nt;                                   // + W N W', W = I
    S = 0.5 * (S + S.transpose()).eval();
    llt.compute(S);
    if (llt.info() != Eigen::Success) {
      // S = H P H' + N with N > 0 is SPD; only rounding can break the factorisation.
      S.diagonal().array() += 1e-12 * S.diagonal().maxCoeff();
      llt.compute(S);
      if (llt.info() != Eigen::Success) not_finite(t, "the innovation covariance");
    }
    Kt = HPm;
    llt.solveInPlace(Kt);                      // K' = S^-1 H P-, i.e. K = P- H' S^-1
    K = Kt.transpose();
    Gam.noalias() = K * H;
    IKH = -Gam;
    IKH.diagonal().array() += 1.0;
    Tmp.noalias() = IKH * Pm;
    P.noalias() = Tmp * IKH.transpose();
    KN.noalias() = K * Nt;
    P.noalias() += KN * K.transpose();
    Tmp = 0.5 * (P + P.transpose());
    P = Tmp;
    if (!P.allFinite()) not_finite(t, "the filter covariance");
  }

  void run(const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta, const Mat& P0, LqgGains& g,
           Belief* b) {
    const int steps = static_cast<int>(q_traj.rows()) - 1;
    const double tau = model.tau();
    g.dof = n;
    g.steps = steps;
    g.L.resize(steps);
    g.K.resize(steps + 1);
    g.H.resize(steps + 1);
    g.P.resize(steps + 1);
    g.z_nominal.resize(steps + 1);
    g.noise_cov.resize(steps + 1);
    g.visible.assign(steps + 1, 0);
    g.alpha = alpha;
    g.beta = beta;
    g.P0 = P0;
    const std::vector<double> lambda = lqr_scalars(steps, tau, alpha, beta);
    for (int t = 0; t < steps; ++t) g.L[t] = lambda[t] * Mat::Identity(n, n);

    Mat4 T;
    observe(q_traj, 0, g, T);
    P = P0;
    g.P[0] = P;
    g.K[0] = Mat::Zero(n, 6);
    if (b) {
      // R_0 = blkdiag(P0, 0): the estimate starts at the nominal state, the truth off it by P0.
      Eigen::Map<MatR> R0(b->R_data(0), 2 * n, 2 * n);
      R0.setZero();
      R0.topLeftCorner(n, n) = P;
      Eigen::Map<MatN>(b->state_cov_data(0), n, n) = P;
      tool_stats(*b, 0, T, P);
    }
    for (int t = 1; t <= steps; ++t) {
      const bool seen = observe(q_traj, t, g, T);
      kalman(t, g.noise_cov[t], seen);
      g.K[t] = K;
      g.P[t] = P;
      if (!b) continue;
      // docs/method.md s.4 with A = I, B L_{t-1} = c I, Gam = K_t H_t:
      //   F = [I, cI; Gam, (1+c) I - Gam],  G = [I, 0; Gam, K],
      //   R_t = F R F' + G blkdiag(M, N) G', done by blocks of R = [XX, XE; XE', EE].
      const double c = tau * lambda[t - 1];
      Eigen::Map<const MatR> Rp(b->R_data(t - 1), 2 * n, 2 * n);
      const auto A = Rp.template block<N, N>(0, 0, n, n);
      const auto Bm = Rp.template block<N, N>(0, n, n, n);
      const auto C = Rp.template block<N, N>(n, 0, n, n);
      const auto D = Rp.template block<N, N>(n, n, n, n);
      // Y = F R
      Ytl = A + c * C;
      Ytr = Bm + c * D;
      Dif = A - C;
      Ybl.noalias() = Gam * Dif;
      Ybl += (1.0 + c) * C;
      Dif = Bm - D;
      Ybr.noalias() = Gam * Dif;
      Ybr += (1.0 + c) * D;
      // F R F' = Y F', top-left, top-right and bottom-right blocks
      XX = Ytl + c * Ytr;
      Dif = Ytl - Ytr;
      XE.noalias() = Dif * Gam.transpose();
      XE += (1.0 + c) * Ytr;
      Dif = Ybl - Ybr;
      EE.noalias() = Dif * Gam.transpose();
      EE += (1.0 + c) * Ybr;
      // + G blkdiag(M, N) G' = [M, M Gam'; Gam M, Gam M Gam' + K N K']
      XX.diagonal() += m2;
      MG = m2.asDiagonal() * Gam.transpose();
      XE += MG;
      EE.noalias() += Gam * MG;
      EE.noalias() += KN * K.transpose();

      Eigen::Map<MatR> Rt(b->R_data(t), 2 * n, 2 * n);
      Tmp = 0.5 * (XX + XX.transpose());
      Tmp2 = 0.5 * (EE + EE.transpose());
      if (!Tmp.allFinite() || !Tmp2.allFinite() || !XE.allFinite()) not_finite(t, "R_t");
      Rt.template block<N, N>(0, 0, n, n) = Tmp;
      Rt.template block<N, N>(0, n, n, n) = XE;
      Rt.template block<N, N>(n, 0, n, n) = XE.transpose();
      Rt.template block<N, N>(n, n, n, n) = Tmp2;
      Eigen::Map<MatN>(b->state_cov_data(t), n, n) = Tmp;
      tool_stats(*b, t, T, Tmp);
    }
  }
};

void run_any(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta, const Mat& P0,
             LqgGains& g, Belief* b) {
  if (model.dof() == 6) {
    Propagator<6>(model).run(q_traj, alpha, beta, P0, g, b);
  } else {
    Propagator<Eigen::Dynamic>(model).run(q_traj, alpha, beta, P0, g, b);
  }
}

}  // namespace

LqgGains compute_gains(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                       const std::optional<Mat>& P0) {
  check::positive(alpha, "alpha");
  check::positive(beta, "beta");
  const Mat p0 = check_trajectory_and_p0(model, q_traj, P0);
  LqgGains g;
  run_any(model, q_traj, alpha, beta, p0, g, nullptr);
  return g;
}

Belief propagate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                 const std::optional<Mat>& P0) {
  check::positive(alpha, "alpha");
  check::positive(beta, "beta");
  const Mat p0 = check_trajectory_and_p0(model, q_traj, P0);
  const int steps = static_cast<int>(q_traj.rows()) - 1;
  Belief b(model.dof(), steps);
  b.set_tau(model.tau());
  RowMat& x = b.x_nominal_mut();
  RowMat& u = b.u_nominal_mut();
  x = q_traj;
  u.topRows(steps) = (q_traj.bottomRows(steps) - q_traj.topRows(steps)) / model.tau();
  u.row(steps).setZero();
  auto g = std::make_shared<LqgGains>();
  run_any(model, q_traj, alpha, beta, p0, *g, &b);
  b.set_gains(std::move(g));
  return b;
}

}  // namespace vsplan
