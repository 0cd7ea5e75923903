// The LQG-MP forward pass (docs/method.md s.3-5, s.12, s.20), a template over the estimated
// state's size: private to the library. It is instantiated in its own file (propagate.cpp), so
// that the heaviest code of the engine compiles beside the rest; lqg.cpp picks the size at run
// time (run_propagator).
#pragma once

#include "vsplan/lqg.hpp"

#include "pose6.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <sstream>

namespace vsplan {
namespace detail {


// LQR for A = I, B = tau I, C = alpha I, D = beta I (docs/method.md s.3): every S_t is a multiple
// s_t of the identity, so L_t = lambda_t I with lambda_t = -tau s_{t+1} / (tau^2 s_{t+1} + beta)
// and s_t = alpha + s_{t+1} + tau s_{t+1} lambda_t.
inline std::vector<double> lqr_scalars(int steps, double tau, double alpha, double beta) {
  std::vector<double> lambda(steps);
  double s = alpha;
  for (int t = steps - 1; t >= 0; --t) {
    lambda[t] = -tau * s / (tau * tau * s + beta);
    s = alpha + s + tau * s * lambda[t];
  }
  return lambda;
}

// LQR for a lagged actuator (docs/method.md s.20): per joint the 2-state system
// [q; s]' = [[a11, a12], [0, a22]] [q; s] + [b1; b2] u with cost alpha q^2 (every step, the last
// included) and beta u^2; the joints are decoupled, so the Riccati recursion is 2 x 2 a joint.
// Returns the rows [l_q, l_s] of step t, joint j at row t dof + j: ub_t,j = l_q q + l_s s.
inline Eigen::Matrix<double, Eigen::Dynamic, 2> lqr_lagged(int steps, int dof, const ActuatorStep& c, double alpha,
                                                    double beta) {
  Eigen::Matrix<double, Eigen::Dynamic, 2> L(static_cast<Eigen::Index>(steps) * dof, 2);
  for (int j = 0; j < dof; ++j) {
    Eigen::Matrix2d A;
    A << c.a11[j], c.a12[j], 0.0, c.a22[j];
    const Eigen::Vector2d B(c.b1[j], c.b2[j]);
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    S(0, 0) = alpha;
    for (int t = steps - 1; t >= 0; --t) {
      const Eigen::Vector2d SB = S * B;
      const double denom = B.dot(SB) + beta;
      const Eigen::RowVector2d Lt = -(SB.transpose() * A) / denom;   // -(B'SB + beta)^-1 B'S A
      L.row(static_cast<Eigen::Index>(t) * dof + j) = Lt;
      const Eigen::Matrix2d F = A + B * Lt;
      Eigen::Matrix2d Sn = A.transpose() * S * F;
      Sn(0, 0) += alpha;
      S = 0.5 * (Sn + Sn.transpose());
    }
  }
  return L;
}

[[noreturn]] inline void not_finite(int t, const char* what) {
  throw std::runtime_error(std::string("propagate: ") + what + " became non-finite at step " + std::to_string(t) +
                           "; the trajectory's noise or gains are out of range");
}

// A lagged actuator's closed-loop matrices (docs/method.md s.20) have per-joint 2 x 2 blocks of
// diagonals, [[D11, D12, C1], [D21, D22, C2], [0, 0, I]] over [q; s; target error] (C: the
// target's columns, dof x 6, with an uncertain target): Y = F X costs O(n dof) instead of O(n^3).
struct JointBlocks {
  Vec d11, d12, d21, d22;
  Mat c1, c2;   // empty without a target error
  // Y = F X (X and Y n x n, distinct).
  template <class MX, class MY>
  void left(const MX& X, MY& Y, int dof) const {
    const Eigen::Index n = X.cols();
    const auto Xq = X.topRows(dof);
    const auto Xs = X.middleRows(dof, dof);
    Y.topRows(dof) = d11.asDiagonal() * Xq;
    Y.topRows(dof) += d12.asDiagonal() * Xs;
    Y.middleRows(dof, dof) = d21.asDiagonal() * Xq;
    Y.middleRows(dof, dof) += d22.asDiagonal() * Xs;
    if (X.rows() > 2 * dof) {   // the target error: constant, and moving the arm's states through C
      if (c1.size()) {
        Y.topRows(dof).noalias() += c1 * X.bottomRows(6);
        Y.middleRows(dof, dof).noalias() += c2 * X.bottomRows(6);
      }
      Y.bottomRows(6) = X.bottomRows(6);
    }
    (void)n;
  }
};

// One pass forward along the trajectory: camera model, Kalman gains (Joseph form) and, when
// `belief` is given, R_t, the means of a biased camera (s.9.1) and the tool statistics
// (docs/method.md s.3-5). N is the estimated state's size: 6 and 7 (the joints of a known
// target) use fixed-size types, N = Eigen::Dynamic handles any size, among them the state
// [joints; target error] of an uncertain target (s.12). All storage, the gains' included,
// is sized before the step loop, which allocates nothing.
template <int N>
struct Propagator {
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  using Mat6N = Eigen::Matrix<double, 6, N>;
  using MatN6 = Eigen::Matrix<double, N, 6>;
  using Mat3N = Eigen::Matrix<double, 3, N>;
  static constexpr int N2 = N == Eigen::Dynamic ? Eigen::Dynamic : 2 * N;
  using MatR = Eigen::Matrix<double, N2, N2>;

  const Model& model;
  int n;      // the estimated state's size
  int dof;
  int na;     // the arm's states: dof, or 2 dof with a lagged actuator (s.20)
  bool aug;   // the state includes the target's pose error d (s.12)
  bool lag;   // a lagged actuator: xb' = A xb + B ub (s.20)
  MatN P, Pm, GP, E, X, F, FE, Aa;
  Mat Ba;     // with lag: the input matrix, n x dof
  JointBlocks Ab, Fb;   // with lag: A and F_t = A + B L_{t-1} by blocks
  Mat Jq;     // with aug or lag: the tool Jacobian (6 x dof); J = [Jq, 0, E_t]
  Mat6N J, H;
  MatN6 PHt, Wt, K, D;
  Mat3N Jp, JX, Jw, JwX;
  Mat3 pose_frame = Mat3::Identity();
  Mat6 S, L;
  VecN m2, mx, mxt, pred, pred2;
  Vec ubw;

  explicit Propagator(const Model& m)
      : model(m),
        n(m.state_size()),
        dof(m.dof()),
        na(m.joint_state_size()),
        aug(m.has_target_prior()),
        lag(m.actuator().lagged()) {
    for (MatN* A : {&P, &Pm, &GP, &E, &X}) A->resize(n, n);
    if (aug || lag) {
      F.resize(n, n);
      FE.resize(n, n);
      Jq.resize(6, dof);
    }
    if (lag) {
      for (Vec* v : {&Fb.d11, &Fb.d12, &Fb.d21, &Fb.d22}) v->resize(dof);
      if (aug) {
        Fb.c1.resize(dof, 6);
        Fb.c2.resize(dof, 6);
      }
      Mat A, B;
      actuator_matrices(m.actuator(), dof, m.tau(), n, A, B);
      Aa = A;
      Ba = B;
      Ab.d11 = A.diagonal().head(dof);
      Ab.d12 = A.block(0, dof, dof, dof).diagonal();
      Ab.d21 = Vec::Zero(dof);
      Ab.d22 = A.diagonal().segment(dof, dof);
    }
    J.resize(6, n);
    J.setZero();   // the second states do not move the tool: their columns stay zero
    H.resize(6, n);
    for (MatN6* A : {&PHt, &Wt, &K, &D}) A->resize(n, 6);
    Jp.resize(3, n);
    JX.resize(3, n);
    Jw.resize(3, n);
    JwX.resize(3, n);
    pose_frame = model.target().topLeftCorner<3, 3>();
    for (VecN* v : {&mx, &mxt, &pred, &pred2}) v->resize(n);
    ubw.resize(dof);
    m2.resize(n);
    m2.setZero();
    m2.head(dof) = model.joint_noise_std().array().square().matrix();   // M_aug = blkdiag(M, 0)
  }

  // d = a b and d -= a b. The lagged 6-joint state (N = 12) takes Eigen's coefficient-based
  // product: its GEMM path for these sizes blocks (and allocates) for nothing. The other sizes
  // keep Eigen's choice, so their numbers are those they always were.
  template <class D, class A, class B>
  static void prod(D& d, const A& a, const B& b) {
    if constexpr (N == 12)
      d.noalias() = a.lazyProduct(b);
    else
      d.noalias() = a * b;
  }
  template <class D, class A, class B>
  static void prod_sub(D& d, const A& a, const B& b) {
    if constexpr (N == 12)
      d.noalias() -= a.lazyProduct(b);
    else
      d.noalias() -= a * b;
  }

  // FK, Jacobian and camera at x*_t; fills H, N, visibility and the tool statistics inputs.
  bool observe(const double* qrow, int t, LqgGains& g, Mat4& T) {
    Eigen::Map<const Vec> qj(qrow, dof);
    if (aug || lag) {
      // s.12: the tool's motion relative to the true target, J_aug = [J_q, 0, E_t]; the camera's
      // H = A J then covers both (s.20: the actuator's second states do not move the tool).
      model.robot().fk_jacobian(qj, T, Jq);
      J.leftCols(dof) = Jq;
      if (aug) J.rightCols(6) = target_motion_jacobian(T, model.target());
    } else {
      model.robot().fk_jacobian(qj, T, J);
    }
    Eigen::Ref<Mat> Href(H);
    Vec6& z = g.z_nominal[t];
    Mat6& Nt = g.noise_cov[t];
    Vec6& bt = g.bias[t];
    const bool seen = model.camera().evaluate_with_bias(T, J, model.target(), z, &Href, &Nt, &bt);
    if (!seen) {
      H.setZero();
      Nt.setZero();
      bt.setZero();
    } else if (!g.biased && (bt.array() != 0.0).any()) {
      g.biased = true;
    }
    g.H[t] = H;
    g.visible[t] = seen ? 1 : 0;
    Jp = J.template topRows<3>();
    Jw = J.template bottomRows<3>();
    return seen;
  }

  // The tool's mean g(x*_t) + J_t m_x,t (docs/method.md s.5, s.9.1; m_x = 0 until a biased
  // measurement) and covariance J_t X_t J_t'.
  void tool_stats(Belief& b, int t, const Mat4& T, const MatN& Xt, bool biased) {
    Eigen::Map<Vec3>(b.ee_nominal_data(t)) = T.topRightCorner<3, 1>();
    Eigen::Map<Vec3> mean(b.ee_mean_data(t));
    mean = T.topRightCorner<3, 1>();
    if (biased) mean.noalias() += Jp * mx;
    if (lag && !aug) {
      JX.noalias() = Jp.leftCols(dof).lazyProduct(Xt.topRows(dof));   // s.20: zero columns of J skipped
    } else {
      prod(JX, Jp, Xt);
    }
    Mat3 Sig;
    if (lag && !aug)
      Sig.noalias() = JX.leftCols(dof).lazyProduct(Jp.leftCols(dof).transpose());
    else
      Sig.noalias() = JX * Jp.transpose();
    Eigen::Map<Mat3>(b.ee_cov_data(t)) = 0.5 * (Sig + Sig.transpose());
    // The pose (docs/method.md s.11): the motion J xb's moments, then about the target frame.
    if (lag && !aug)
      JwX.noalias() = Jw.leftCols(dof).lazyProduct(Xt.topRows(dof));
    else
      prod(JwX, Jw, Xt);
    Mat6 S6;
    S6.topLeftCorner<3, 3>() = Eigen::Map<const Mat3>(b.ee_cov_data(t));
    Mat3 C;
    if (lag && !aug)
      C.noalias() = JX.leftCols(dof).lazyProduct(Jw.leftCols(dof).transpose());
    else
      C.noalias() = JX * Jw.transpose();
    S6.topRightCorner<3, 3>() = C;
    S6.bottomLeftCorner<3, 3>() = C.transpose();
    if (lag && !aug)
      C.noalias() = JwX.leftCols(dof).lazyProduct(Jw.leftCols(dof).transpose());
    else
      C.noalias() = JwX * Jw.transpose();
    S6.bottomRightCorner<3, 3>() = 0.5 * (C + C.transpose());
    Eigen::Map<Mat6>(b.motion_cov_data(t)) = S6;
    Vec6 w = Vec6::Zero();
    if (biased) {
      w.head<3>().noalias() = Jp * mx;
      w.tail<3>().noalias() = Jw * mx;
    }
    Eigen::Map<Vec6>(b.motion_mean_data(t)) = w;
    const Mat3 R = T.topLeftCorner<3, 3>();
    Eigen::Map<Mat3>(b.tool_rotation_data(t)) = R;
    const auto [pm, pc] = pose_moments(R, Vec3(mean), w, S6, pose_frame);
    Eigen::Map<Vec6>(b.pose_mean_data(t)) = pm;
    Eigen::Map<Mat6>(b.pose_cov_data(t)) = pc;
  }

  // S = L L' (lower triangle of S read); false unless S is positive definite. Unrolled for the
  // 6 x 6 innovation covariance (Eigen's LLT also computes a norm and takes a generic loop).
  static bool cholesky(const Mat6& S, Mat6& L) {
    for (int j = 0; j < 6; ++j) {
      double d = S(j, j);
      for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
      if (!(d > 0)) return false;
      const double ljj = std::sqrt(d);
      L(j, j) = ljj;
      for (int i = j + 1; i < 6; ++i) {
        double v = S(i, j);
        for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
        L(i, j) = v / ljj;
      }
    }
    return true;
  }

  // Kalman gain and Joseph-form update (docs/method.md s.3) from P_{t-1} to P_t; where the
  // target is not visible no update (s.10): K = 0, P = P-. On an update GP = K_t H_t P-_t,
  // which is K_t S_t K_t' for the optimal gain (used by s.4 below).
  void kalman(int t, const Mat6& Nt, bool seen) {
    if (lag) {
      Ab.left(P, GP, dof);                     // s.20: P-_t = A P A' + V M V', V = [I; 0]
      FE = GP.transpose();                     // (A P)' = P A'
      Ab.left(FE, Pm, dof);
    } else {
      Pm = P;                                  // P-_t = A P A' + V M V' with A = V = I
    }
    Pm.diagonal() += m2;
    if (!seen) {
      K.setZero();
      P = Pm;
      return;
    }
    if (lag) {
      // s.20: the actuator's second states do not move the tool, so H's columns [dof, 2 dof) are
      // zero: only the joints' (and the target error's) columns enter.
      PHt.noalias() = Pm.leftCols(dof).lazyProduct(H.leftCols(dof).transpose());
      S.noalias() = H.leftCols(dof).lazyProduct(PHt.topRows(dof));
      if (aug) {
        PHt.noalias() += Pm.rightCols(6).lazyProduct(H.rightCols(6).transpose());
        S.noalias() += H.rightCols(6).lazyProduct(PHt.bottomRows(6));
      }
    } else {
      prod(PHt, Pm, H.transpose());           // P- H'
      prod(S, H, PHt);
    }
    S += Nt;                                   // + W N W', W = I
    S = 0.5 * (S + S.transpose()).eval();
    if (!cholesky(S, L)) {
      // S = H P H' + N with N > 0 is SPD; only rounding can break the factorisation.
      Mat6 Sr = S;
      Sr.diagonal().array() += 1e-12 * S.diagonal().maxCoeff();
      if (!cholesky(Sr, L)) not_finite(t, "the innovation covariance");
    }
    // K = P- H' S^-1 = P- H' L^-T L^-1 with S = L L', column by column (contiguous columns):
    // Wt L' = P- H' forward, then K L = Wt backward.
    Vec6 inv;
    for (int i = 0; i < 6; ++i) inv[i] = 1.0 / L(i, i);
    for (int i = 0; i < 6; ++i) {
      Wt.col(i) = PHt.col(i);
      for (int k = 0; k < i; ++k) Wt.col(i) -= L(i, k) * Wt.col(k);
      Wt.col(i) *= inv[i];
    }
    for (int i = 5; i >= 0; --i) {
      K.col(i) = Wt.col(i);
      for (int k = i + 1; k < 6; ++k) K.col(i) -= L(k, i) * K.col(k);
      K.col(i) *= inv[i];
    }
    // Joseph form without forming I - K H: with Y = (I - K H) P- = P- - K H P- and
    // Y H' - K N = P- H' - K (H P- H' + N) = P- H' - K S,
    //   (I - K H) P- (I - K H)' + K N K' = Y - (P- H' - K S) K'.
    prod(GP, K, PHt.transpose());             // K H P-
    Pm -= GP;                                  // Y (P- is not needed any more)
    D = PHt;
    prod_sub(D, K, S);
    prod_sub(Pm, D, K.transpose());
    P = 0.5 * (Pm + Pm.transpose());
    if (!P.allFinite()) not_finite(t, "the filter covariance");
  }

  void run(const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta, const Mat& P0, LqgGains& g,
           Belief* b) {
    const int steps = static_cast<int>(q_traj.rows()) - 1;
    const double tau = model.tau();
    g.dof = dof;
    g.state_size = n;
    g.joint_states = na;
    g.steps = steps;
    g.A.resize(0, 0);
    g.B.resize(0, 0);
    if (lag) {
      g.A = Aa;
      g.B = Ba;
    }
    g.L.assign(steps, Mat(dof, n));
    g.K.assign(steps + 1, Mat(n, 6));
    g.H.assign(steps + 1, Mat(6, n));
    g.P.assign(steps + 1, Mat(n, n));
    g.z_nominal.resize(steps + 1);
    g.noise_cov.resize(steps + 1);
    g.bias.resize(steps + 1);
    g.biased = false;
    g.visible.assign(steps + 1, 0);
    g.alpha = alpha;
    g.beta = beta;
    g.P0 = P0;
    const std::vector<double> lambda = lag ? std::vector<double>(steps, 0.0) : lqr_scalars(steps, tau, alpha, beta);
    g.goal_shift.resize(0, 0);
    if (lag) {
      // s.20: per joint ub = l_q qb + l_s sb; with an uncertain target the tracker steers to the
      // moved goal, where q (and a servo's target) sit Gamma d away: ub = L (xt_a - S Gamma dt).
      const auto Ll = lqr_lagged(steps, dof, model.actuator().step(dof, tau), alpha, beta);
      if (aug) {
        Mat4 Tl;
        model.robot().fk_jacobian(q_traj.row(steps).transpose(), Tl, Jq);
        g.goal_shift = Jq.completeOrthogonalDecomposition().solve(-target_motion_jacobian(Tl, model.target()));
      }
      const bool servo = model.actuator().second_state_is_position();
      for (int t = 0; t < steps; ++t) {
        Mat& Lt = g.L[t];
        Lt.setZero();
        const auto Lj = Ll.middleRows(static_cast<Eigen::Index>(t) * dof, dof);
        for (int j = 0; j < dof; ++j) {
          Lt(j, j) = Lj(j, 0);
          Lt(j, dof + j) = Lj(j, 1);
        }
        if (aug) {
          const Vec lsum = servo ? Vec(Lj.col(0) + Lj.col(1)) : Vec(Lj.col(0));
          Lt.rightCols(6) = -(lsum.asDiagonal() * g.goal_shift);
        }
      }
    } else if (aug) {
      // s.12: the capture configuration moves with the target by Gamma d, J_q(x*_l) Gamma = -E_l
      // (least squares, minimum norm), and the tracker steers the deviation from the moved
      // trajectory, ub = L (xt_q - Gamma dt) = lambda [I, -Gamma] xt.
      Mat4 Tl;
      model.robot().fk_jacobian(q_traj.row(steps).transpose(), Tl, Jq);
      const Mat6 El = target_motion_jacobian(Tl, model.target());
      g.goal_shift = Jq.completeOrthogonalDecomposition().solve(-El);
      for (int t = 0; t < steps; ++t) {
        g.L[t].leftCols(dof) = lambda[t] * Mat::Identity(dof, dof);
        g.L[t].rightCols(6) = -lambda[t] * g.goal_shift;
      }
    } else {
      for (int t = 0; t < steps; ++t) {
        g.L[t].setZero();
        g.L[t].diagonal().setConstant(lambda[t]);
      }
    }

    // The joints' nominal rows the camera is linearised at: the commanded ones, or with a
    // lagged actuator where the joints are (s.20).
    RowMat xq;
    if (lag) xq = actuator_nominal(model.actuator(), tau, q_traj).leftCols(dof);
    auto qrow = [&](int t) {
      return lag ? xq.data() + static_cast<Eigen::Index>(t) * dof
                 : q_traj.data() + static_cast<Eigen::Index>(t) * q_traj.outerStride();
    };
    Mat4 T;
    observe(qrow(0), 0, g, T);
    P = P0;
    g.P[0] = P;
    g.K[0].setZero();
    E.setZero();
    if (b) {
      // R_0 = blkdiag(P0, 0): the estimate starts at the nominal state, the truth off it by P0.
      Eigen::Map<MatR> R0(b->R_data(0), 2 * n, 2 * n);
      R0.setZero();
      R0.template block<N, N>(0, 0, n, n) = P;
      Eigen::Map<Mat>(b->state_cov_data(0), dof, dof) = P.topLeftCorner(dof, dof);
      // m_x,0 = m_xt,0 = 0: no update at t = 0, whatever b_0.
      mx.setZero();
      mxt.setZero();
      tool_stats(*b, 0, T, P, false);
    }
    for (int t = 1; t <= steps; ++t) {
      const bool seen = observe(qrow(t), t, g, T);
      kalman(t, g.noise_cov[t], seen);
      g.K[t] = K;
      g.P[t] = P;
      if (!b) continue;
      // R_t = F R_{t-1} F' + G blkdiag(M, N) G' in the error e = xb - xt and the estimate xt
      // (docs/method.md s.4): with the Kalman gain the two stay uncorrelated, cov(e_t) = P_t,
      // and E_t = cov(xt_t) = (1 + c)^2 E_{t-1} + K_t H_t P-_t with c = tau lambda_{t-1}
      // (K_t = 0 where not visible, s.10), so R_t = [P_t + E_t, E_t; E_t, E_t].
      // s.12: with the target error in the state, F = I + B L_{t-1}, B = [tau I; 0], is no longer
      // a multiple of I: E_t = F E_{t-1} F' + K_t H_t P-_t.
      const double c1 = 1.0 + tau * lambda[t - 1];
      if (lag) {
        // s.20: F = A + B L_{t-1}, by blocks (B is diagonal per joint, L_{t-1} has the per-joint
        // gains and, with a target error, its columns).
        const Mat& Lp = g.L[t - 1];
        const auto b1 = Ba.topRows(dof).diagonal(), b2 = Ba.middleRows(dof, dof).diagonal();
        for (int j = 0; j < dof; ++j) {
          const double lq = Lp(j, j), ls = Lp(j, dof + j);
          Fb.d11[j] = Ab.d11[j] + b1[j] * lq;
          Fb.d12[j] = Ab.d12[j] + b1[j] * ls;
          Fb.d21[j] = b2[j] * lq;
          Fb.d22[j] = Ab.d22[j] + b2[j] * ls;
        }
        if (aug) {
          Fb.c1.noalias() = b1.asDiagonal() * Lp.rightCols(6);
          Fb.c2.noalias() = b2.asDiagonal() * Lp.rightCols(6);
        }
        Fb.left(E, FE, dof);
        X = FE.transpose();                      // X is free until below
        Fb.left(X, E, dof);
        if (g.biased) {
          F = Aa;                                // the means below use F whole
          F.noalias() += Ba * Lp;
        }
      } else if (aug) {
        F.setIdentity();
        F.topRows(dof).noalias() += tau * g.L[t - 1];
        FE.noalias() = F * E;
        E.noalias() = FE * F.transpose();
      } else {
        E *= c1 * c1;
      }
      if (seen) E += 0.5 * (GP + GP.transpose());
      X = E + P;
      if (!E.allFinite()) not_finite(t, "R_t");
      Eigen::Map<MatR> Rt(b->R_data(t), 2 * n, 2 * n);
      Rt.template block<N, N>(0, 0, n, n) = X;
      Rt.template block<N, N>(0, n, n, n) = E;
      Rt.template block<N, N>(n, 0, n, n) = E;
      Rt.template block<N, N>(n, n, n, n) = E;
      Eigen::Map<Mat>(b->state_cov_data(t), dof, dof) = X.topLeftCorner(dof, dof);
      // docs/method.md s.9.1: the means of xb and xt through the same loop, driven by the bias,
      //   m_x,t  = m_x,t-1 + tau L_{t-1} m_xt,t-1
      //   m_xt,t = (1 + c) m_xt,t-1 + K_t (H_t (m_x,t - (1 + c) m_xt,t-1) + b_t);
      // both stay zero until the first biased measurement, and are skipped until then.
      if (g.biased) {
        if (lag) {
          pred = mxt;
          ubw.noalias() = g.L[t - 1] * pred;
          pred2.noalias() = Aa * mx;
          mx = pred2;
          mx.noalias() += Ba * ubw;
          mxt.noalias() = F * pred;
        } else if (aug) {
          pred = mxt;
          mx.head(dof).noalias() += tau * g.L[t - 1] * pred;
          mxt.noalias() = F * pred;
        } else {
          mx.noalias() += (tau * lambda[t - 1]) * mxt;
          mxt *= c1;  // the predicted estimate's mean
        }
        if (seen) {
          pred = mx - mxt;
          Vec6 y = g.bias[t];
          y.noalias() += H * pred;
          mxt.noalias() += K * y;
        }
        if (!mx.allFinite() || !mxt.allFinite()) not_finite(t, "the state mean");
        Eigen::Map<Vec>(b->state_mean_data(t), dof) = mx.head(dof);
      }
      tool_stats(*b, t, T, X, g.biased);
    }
  }
};

/// One forward pass with Propagator<N>, explicitly instantiated in propagate.cpp for N = 6, 7,
/// 12 and Dynamic.
template <int N>
void run_propagator(const Model& model, const Eigen::Ref<const RowMat>& q_traj, double alpha, double beta,
                    const Mat& P0, LqgGains& g, Belief* b) {
  Propagator<N>(model).run(q_traj, alpha, beta, P0, g, b);
}

// Instantiated in that file only, so that a file including this one compiles none of them.
#define VSPLAN_PROPAGATOR(N)                                                                                    \
  void run_propagator<N>(const Model&, const Eigen::Ref<const RowMat>&, double, double, const Mat&, LqgGains&, \
                         Belief*)
extern template VSPLAN_PROPAGATOR(6);
extern template VSPLAN_PROPAGATOR(7);
extern template VSPLAN_PROPAGATOR(12);
extern template VSPLAN_PROPAGATOR(Eigen::Dynamic);

}  // namespace detail
}  // namespace vsplan
