#include "vsplan/pbvs.hpp"
#include "detail/format.hpp"

#include "vsplan/montecarlo.hpp"
#include "vsplan/plant.hpp"
#include "vsplan/simulate.hpp"

#include "visp_convert.hpp"
#include "detail/pose6.hpp"
#include "detail/threads.hpp"

#include <visp3/core/vpColVector.h>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/visual_features/vpFeatureThetaU.h>
#include <visp3/visual_features/vpFeatureTranslation.h>
#include <visp3/vs/vpServo.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <sstream>

namespace vsplan {

using detail::num;


namespace {

Mat4 pose_from_z(const Vec6& z) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = detail::rotation(z.tail<3>());
  T.topRightCorner<3, 1>() = z.head<3>();
  return T;
}

Mat4 rigid_inverse(const Mat4& T) {
  Mat4 I = Mat4::Identity();
  I.topLeftCorner<3, 3>() = T.topLeftCorner<3, 3>().transpose();
  I.topRightCorner<3, 1>() = -T.topLeftCorner<3, 3>().transpose() * T.topRightCorner<3, 1>();
  return I;
}

using detail::to_visp;

}  // namespace

// ---------------------------------------------------------------- options

void PbvsOptions::validate(int dof) const {
  check::positive(gain, "gain");
  if (!(adaptive_ratio >= 1.0) || !std::isfinite(adaptive_ratio))
    throw std::invalid_argument("adaptive_ratio: expected a finite lambda(0) / lambda(inf) >= 1 (1 = constant gain), got " +
                                num(adaptive_ratio));
  check::non_negative(gain_slope, "gain_slope");
  if (steps < 1) throw std::invalid_argument("steps: expected >= 1, got " + std::to_string(steps));
  if (max_joint_speed.size() != 0) {
    check::vector(max_joint_speed, dof, "max_joint_speed");
    for (int i = 0; i < dof; ++i)
      if (!(max_joint_speed[i] > 0))
        throw std::invalid_argument("max_joint_speed: expected speeds > 0 rad/s, got " + num(max_joint_speed[i]) +
                                    " at index " + std::to_string(i));
  }
  check::non_negative(damping, "damping");
  check::positive(singular_threshold, "singular_threshold");
  check::positive(tolerance_t, "tolerance_t");
  check::positive(tolerance_r, "tolerance_r");
}

Vec PbvsOptions::speed_limits(int dof) const {
  return max_joint_speed.size() == dof ? max_joint_speed : Vec::Constant(dof, M_PI / 2);
}

// ---------------------------------------------------------------- the law

struct PbvsLaw::Impl {
  Model model;
  PbvsOptions opt;
  Vec limits;
  vpServo task;
  vpFeatureTranslation s_t{vpFeatureTranslation::cdMc}, s_t_star{vpFeatureTranslation::cdMc};
  vpFeatureThetaU s_tu{vpFeatureThetaU::cdRc}, s_tu_star{vpFeatureThetaU::cdRc};
  Mat4 cdTo;   // the camera's view of the target at the capture pose: eTc^-1
  Vec6 zd;
  Mat4 T;
  Mat J, Jc;

  Impl(const Model& m, const PbvsOptions& o) : model(m), opt(o) {
    const int n = m.dof();
    limits = o.speed_limits(n);
    cdTo = rigid_inverse(m.camera().hand_eye());
    zd.head<3>() = cdTo.topRightCorner<3, 1>();
    zd.tail<3>() = detail::theta_u(cdTo.topLeftCorner<3, 3>());
    J.resize(6, n);
    Jc.resize(6, n);
    task.setServo(vpServo::EYEINHAND_CAMERA);
    task.setInteractionMatrixType(vpServo::CURRENT, vpServo::PSEUDO_INVERSE);
    if (o.adaptive_ratio > 1.0) {
      const double g0 = o.adaptive_ratio * o.gain;
      task.setLambda(g0, o.gain, o.gain_slope > 0 ? o.gain_slope : 7.5 * g0);
    } else {
      task.setLambda(o.gain);
    }
    // s* = 0: the desired camera frame is the camera at the capture pose.
    s_t_star.buildFrom(vpHomogeneousMatrix());
    s_tu_star.buildFrom(vpHomogeneousMatrix());
    task.addFeature(s_t, s_t_star);
    task.addFeature(s_tu, s_tu_star);
  }
  ~Impl() { task.kill(); }
};

PbvsLaw::PbvsLaw(const Model& model, const PbvsOptions& options) {
  options.validate(model.dof());
  impl_ = std::make_unique<Impl>(model, options);
}

PbvsLaw::~PbvsLaw() = default;

const Vec6& PbvsLaw::z_desired() const { return impl_->zd; }

void PbvsLaw::command(const Eigen::Ref<const Vec>& q, const Vec6& z, Eigen::Ref<Vec> qd, bool* converged) {
  Impl& m = *impl_;
  const int n = m.model.dof();
  // cd_T_c = cd_T_o (c_T_o measured)^-1: where the camera is, seen from where it should be.
  const Mat4 cdTc = m.cdTo * rigid_inverse(pose_from_z(z));
  if (converged) {
    const double angle = detail::theta_u(cdTc.topLeftCorner<3, 3>()).norm();
    *converged = cdTc.topRightCorner<3, 1>().norm() < m.opt.tolerance_t && angle < m.opt.tolerance_r;
  }
  const vpHomogeneousMatrix M = to_visp(cdTc);
  m.s_t.buildFrom(M);
  m.s_tu.buildFrom(M);
  const vpColVector v = m.task.computeControlLaw();   // camera twist [v; w] in the camera frame
  Vec6 vc;
  for (int i = 0; i < 6; ++i) vc[i] = v[i];

  // Camera-frame Jacobian: v_c = cRb (v_e + w x (p_c - p_e)), w_c = cRb w.
  m.model.robot().fk_jacobian(q, m.T, m.J);
  const Mat3 bRe = m.T.topLeftCorner<3, 3>();
  const Mat4& eTc = m.model.camera().hand_eye();
  const Mat3 cRb = (bRe * eTc.topLeftCorner<3, 3>()).transpose();
  const Vec3 r = bRe * eTc.topRightCorner<3, 1>();
  for (int j = 0; j < n; ++j) {
    const Vec3 ve = m.J.block<3, 1>(0, j), w = m.J.block<3, 1>(3, j);
    m.Jc.block<3, 1>(0, j) = cRb * (ve + w.cross(r));
    m.Jc.block<3, 1>(3, j) = cRb * w;
  }
  // Damped least squares, the damping switched on smoothly below the singular threshold.
  // From the 6x6 eigen-decomposition Jc Jc' = U S^2 U' (cheaper than an SVD of Jc, any dof):
  // qd = V S/(S^2 + l^2) U' v = Jc' U (S^2 + l^2)^-1 U' v.
  const Mat6 G = m.Jc * m.Jc.transpose();
  const Eigen::SelfAdjointEigenSolver<Mat6> es(G);
  const Vec6 s2 = es.eigenvalues().cwiseMax(0.0);   // ascending
  const double ratio = std::sqrt(s2[0]) / m.opt.singular_threshold;
  const double lambda2 = ratio < 1.0 ? (1.0 - ratio * ratio) * m.opt.damping * m.opt.damping : 0.0;
  Vec6 proj = es.eigenvectors().transpose() * vc;
  const double floor = 1e-12 * std::max(1.0, s2[5]);
  for (int i = 0; i < 6; ++i) {
    const double d = s2[i] + lambda2;
    proj[i] = d > floor ? proj[i] / d : 0.0;
  }
  qd = m.Jc.transpose() * (es.eigenvectors() * proj);
  double scale = 1.0;
  for (int j = 0; j < n; ++j) scale = std::max(scale, std::abs(qd[j]) / m.limits[j]);
  if (scale > 1.0) qd /= scale;
}

// ---------------------------------------------------------------- start and prediction

Mat check_pbvs_start(const Model& model, const Eigen::Ref<const Vec>& q_start, const std::optional<Mat>& P0) {
  model.robot().check_q(q_start, "q_start");
  check_target_in_front(model, q_start, "q_start", "the start configuration");
  if (P0) {
    check::spd(*P0, model.dof(), "P0");
    return *P0;
  }
  return model.motion_cov();
}

PbvsPrediction predict_pbvs(const Model& model, const Eigen::Ref<const Vec>& q_start, const PbvsOptions& options,
                            const std::optional<Mat>& P0) {
  const int n = model.dof();
  options.validate(n);
  const Mat X0 = check_pbvs_start(model, q_start, P0);
  PbvsLaw law(model, options);
  const Robot& robot = model.robot();
  const Camera& camera = model.camera();
  const double tau = model.tau();
  const int steps = options.steps;

  PbvsPrediction p;
  p.dof = n;
  p.steps = steps;
  p.tau = tau;
  p.q = RowMat::Zero(steps + 1, n);
  p.qd = RowMat::Zero(steps + 1, n);
  p.ee_mean = RowMat::Zero(steps + 1, 3);
  p.state_cov.assign(static_cast<size_t>(steps + 1) * n * n, 0.0);
  p.ee_cov.assign(static_cast<size_t>(steps + 1) * 9, 0.0);

  const Mat M = model.motion_cov();
  Mat X = X0, A(n, n), Fz(n, 6), Fx(n, n), J(6, n);
  Vec x = q_start, qd(n), qp(n), qm(n), xp(n);
  // docs/method.md s.20: with a lagged actuator the state is [q; s], the command a function of
  // the joints and the measurement: the deviation's transition is A_a + B_a [Fx + Fz H, 0].
  const bool lag = model.actuator().lagged();
  const int na = model.joint_state_size();
  Mat Aa, Ba, Xa, Fa;
  Vec xa;
  if (lag) {
    actuator_matrices(model.actuator(), n, tau, na, Aa, Ba);
    Xa = Mat::Zero(na, na);
    Xa.topLeftCorner(n, n) = X0;
    xa = Vec::Zero(na);
    xa.head(n) = q_start;
    if (model.actuator().second_state_is_position()) {
      Xa.block(0, n, n, n) = X0;
      Xa.block(n, 0, n, n) = X0;
      Xa.block(n, n, n, n) = X0;
      xa.tail(n) = q_start;
    }
  }
  Mat4 T;
  Vec6 z;
  Mat6 N;
  const double hz = 1e-7, hx = 1e-7;
  bool stopped = false;
  for (int t = 0; t <= steps; ++t) {
    robot.fk_jacobian(x, T, J);
    p.q.row(t) = x.transpose();
    p.ee_mean.row(t) = T.topRightCorner<3, 1>().transpose();
    Eigen::Map<Mat>(p.state_cov.data() + static_cast<size_t>(t) * n * n, n, n) = X;
    Eigen::Map<Mat3>(p.ee_cov.data() + static_cast<size_t>(t) * 9) = J.topRows<3>() * X * J.topRows<3>().transpose();
    if (t == steps) break;
    if (!camera.evaluate(T, J, model.target(), z, nullptr, &N))
      throw std::runtime_error("predict_pbvs: the noise-free PBVS run loses the target (behind the camera) at step " +
                               std::to_string(t));
    bool conv = false;
    law.command(x, z, qd, &conv);
    if (conv && p.converged_step < 0) p.converged_step = t;
    // A converged run stops (qd = 0) but the noisy runs do not, so the spread keeps being
    // propagated with the law linearised at the final point.
    if (conv) stopped = true;
    // docs/method.md s.4 analogue: linearise f(x, z) at (x*_t, h(x*_t)) by central differences.
    for (int i = 0; i < 6; ++i) {
      Vec6 zp = z, zm = z;
      zp[i] += hz;
      zm[i] -= hz;
      law.command(x, zp, qp);
      law.command(x, zm, qm);
      Fz.col(i) = (qp - qm) / (2 * hz);
    }
    for (int j = 0; j < n; ++j) {
      xp = x;
      xp[j] += hx;
      law.command(xp, z, qp);
      xp[j] = x[j] - hx;
      law.command(xp, z, qm);
      Fx.col(j) = (qp - qm) / (2 * hx);
    }
    const Mat H = camera.measurement_jacobian(robot, x, model.target());
    if (lag) {
      Fa = Aa;
      Fa.leftCols(n).noalias() += Ba * (Fx + Fz * H);
      const Mat BF = Ba * Fz;
      Xa = Fa * Xa * Fa.transpose() + BF * N * BF.transpose();
      Xa.topLeftCorner(n, n) += M;
      Xa = 0.5 * (Xa + Xa.transpose()).eval();
      X = Xa.topLeftCorner(n, n);
      if (!stopped) p.qd.row(t) = qd.transpose();
      // A stopped command leaves a lagging arm to settle.
      xa = Aa * xa + Ba * (stopped ? Vec(Vec::Zero(n)) : qd);
      x = xa.head(n);
      continue;
    }
    A = Mat::Identity(n, n) + tau * (Fx + Fz * H);
    X = A * X * A.transpose() + tau * tau * Fz * N * Fz.transpose() + M;
    X = 0.5 * (X + X.transpose()).eval();
    if (!stopped) {
      p.qd.row(t) = qd.transpose();
      x += tau * qd;
    }
  }
  return p;
}

// ---------------------------------------------------------------- Monte Carlo

Simulation simulate_pbvs(const Model& model, const Eigen::Ref<const Vec>& q_start, const ToleranceBox& box, long runs,
                         std::uint64_t seed, const PbvsOptions& options, const std::optional<Mat>& P0, int threads,
                         bool keep_traces) {
  MonteCarloOptions outputs;
  outputs.traced_runs = keep_traces ? -1 : 0;
  return simulate_pbvs(model, q_start, box, runs, seed, options, P0, threads, outputs);
}

Simulation simulate_pbvs(const Model& model, const Eigen::Ref<const Vec>& q_start, const ToleranceBox& box, long runs,
                         std::uint64_t seed, const PbvsOptions& options, const std::optional<Mat>& P0, int threads,
                         const MonteCarloOptions& outputs) {
  check_runs(runs);
  const int n = model.dof();
  options.validate(n);
  outputs.validate();
  const Mat X0 = check_pbvs_start(model, q_start, P0);
  const int nthreads = detail::resolve_threads(threads, runs);
  const Mat X0_sqrt = symmetric_sqrt(X0);
  const int steps = options.steps;
  const Vec q0 = q_start;

  Simulation out;
  out.seed = seed;
  out.threads = nthreads;
  allocate_outputs(out, runs, steps, outputs);
  // The world is the model's own (docs/method.md s.1), the same plant the tracker's Monte Carlo runs on.
  const GaussianPlant prototype(model, options.noise, options.noise);
  const Mat start_sqrt = options.noise ? X0_sqrt : Mat();
  const RunTally tally = run_in_blocks(runs, nthreads, outputs.stop, [&](long begin, long end, RunTally& tally) {
    std::unique_ptr<Plant> world = prototype.clone();
    Vec qd(n);
    Vec6 z;
    for (long r = begin; r < end; ++r) {
      check_stop(outputs.stop);
      PbvsLaw law(model, options);   // vpServo is stateful and not thread-safe: one per run
      world->start(q0, start_sqrt, seed, static_cast<std::uint64_t>(r));
      CaptureOutcome o;
      Vec3 last = world->tool_pose().topRightCorner<3, 1>();
      double* tr = r < out.traced_runs ? out.trace(r) : nullptr;
      if (tr) for (int k = 0; k < 3; ++k) tr[k] = last[k];
      int t = 0;
      for (; t < steps; ++t) {
        // Plain PBVS has no estimate to coast on: a lost target ends the run as diverged.
        if (!world->measure(z)) {
          o.diverged = true;
          break;
        }
        bool conv = false;
        law.command(world->joints(), z, qd, &conv);
        if (conv) break;
        world->apply(qd);
        if (!world->finite()) {
          o.diverged = true;
          break;
        }
        last = world->tool_pose().topRightCorner<3, 1>();
        if (tr) for (int k = 0; k < 3; ++k) tr[3 * (t + 1) + k] = last[k];
      }
      // t = the periods run; later trace rows hold the last position reached.
      if (tr)
        for (int s = t + 1; s <= steps; ++s)
          for (int k = 0; k < 3; ++k) tr[3 * s + k] = last[k];
      o.periods = t;
      o.final_position = last;
      if (!o.diverged) o.final_pose = world->tool_pose();
      // The pose test (docs/method.md s.11) against the run's true target (s.12).
      o = relative_to_true_target(o, world->target(), model.target());
      record_run(out, r, o, !o.diverged && box.contains(o.final_pose), tally);
    }
  });
  set_summary(out, tally);
  return out;
}

}  // namespace vsplan
