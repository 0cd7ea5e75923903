#include "vsplan/simulate.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <exception>
#include <sstream>
#include <thread>

#include "vsplan/lqg.hpp"
#include "vsplan/montecarlo.hpp"

namespace vsplan {

std::pair<double, double> wilson_interval(long successes, long runs, double z) {
  if (runs < 1) return {0.0, 1.0};
  const double n = static_cast<double>(runs);
  const double p = static_cast<double>(successes) / n;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / n;
  const double centre = (p + z2 / (2 * n)) / denom;
  const double half = z / denom * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

int resolve_threads(int threads, long runs) {
  if (threads < 0) throw std::invalid_argument("threads: expected >= 0 (0 = all cores), got " + std::to_string(threads));
  long n = threads;
  if (n == 0) n = std::max(1u, std::thread::hardware_concurrency());
  return static_cast<int>(std::max(1L, std::min(n, runs)));
}

void parallel_chunks(long runs, int threads, const std::function<void(long, long)>& body) {
  if (runs <= 0) return;
  const int n = static_cast<int>(std::max(1L, std::min<long>(threads, runs)));
  std::vector<std::exception_ptr> errors(n);
  auto chunk = [&](int i) {
    const long begin = runs * i / n, end = runs * (i + 1) / n;
    try {
      body(begin, end);
    } catch (...) {
      errors[i] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(n - 1);
  for (int i = 1; i < n; ++i) pool.emplace_back(chunk, i);
  chunk(0);
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

void Simulation::allocate(long n, int l, bool keep_traces) {
  runs = n;
  steps = l;
  kept_runs = n;
  traced_runs = keep_traces ? n : 0;
  final_positions = RowMat::Zero(n, 3);
  traces.assign(keep_traces ? static_cast<size_t>(n) * (l + 1) * 3 : 0, 0.0);
  success.assign(n, 0);
  diverged.assign(n, 0);
  steps_run.assign(n, 0);
}

void Simulation::summarise(const ToleranceBox& box) {
  successes = 0;
  diverged_count = 0;
  Vec3 sum = Vec3::Zero();
  long kept = 0;
  for (long r = 0; r < runs; ++r) {
    const Vec3 p = final_positions.row(r).transpose();
    if (diverged[r]) {
      ++diverged_count;
      success[r] = 0;
      continue;
    }
    success[r] = box.contains(p) ? 1 : 0;
    successes += success[r];
    sum += p;
    ++kept;
  }
  success_rate = runs > 0 ? static_cast<double>(successes) / static_cast<double>(runs) : 0.0;
  confidence_interval = wilson_interval(successes, runs);
  final_mean = kept > 0 ? Vec3(sum / static_cast<double>(kept)) : Vec3::Constant(std::nan(""));
  final_cov.setZero();
  if (kept > 1) {
    for (long r = 0; r < runs; ++r) {
      if (diverged[r]) continue;
      const Vec3 d = final_positions.row(r).transpose() - final_mean;
      final_cov += d * d.transpose();
    }
    final_cov /= static_cast<double>(kept - 1);
  } else {
    final_cov.setConstant(std::nan(""));
  }
}

void check_target_in_front(const Model& model, const Eigen::Ref<const Vec>& q, const std::string& name,
                           const std::string& what) {
  Mat4 T;
  model.robot().fk_unchecked(q, T);
  const Mat4 cTo = model.camera().camera_to_target(T, model.target());
  try {
    check_target_depth(cTo, "at " + what);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(name + ": " + e.what());
  }
}

namespace {

template <class M>
using AlignedVector = std::vector<M, Eigen::aligned_allocator<M>>;

// Everything the runs share, read-only: METHOD.md s.3's gains folded into one-step maps.
template <int N>
struct LqgPlan {
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  using MatN6 = Eigen::Matrix<double, N, 6>;
  int dof = 0, steps = 0;
  double tau = 0;
  AlignedVector<MatN> L;      // L_{t-1}, t = 1..l (index t-1)
  AlignedVector<MatN> E;      // (I - K_t H_t)(I + tau L_{t-1}), index t-1
  AlignedVector<MatN6> K;     // K_t, index t-1
  AlignedVector<VecN> x_nom;  // x*_t, t = 0..l
  AlignedVector<VecN> u_nom;  // u*_t, t = 0..l-1
  AlignedVector<Vec6> z_nom;  // h(x*_t), t = 0..l
  MatN P0_sqrt;               // symmetric square root of P0
  VecN sigma;                 // joint noise stds

  LqgPlan(const Model& model, const Eigen::Ref<const RowMat>& q, const LqgGains& g, const Mat& P0) {
    dof = model.dof();
    steps = static_cast<int>(q.rows()) - 1;
    tau = model.tau();
    const Mat I = Mat::Identity(dof, dof);
    for (int t = 1; t <= steps; ++t) {
      const Mat Phi = I + tau * g.L[t - 1];
      L.emplace_back(g.L[t - 1]);
      K.emplace_back(g.K[t]);
      E.emplace_back((I - g.K[t] * g.H[t]) * Phi);
    }
    for (int t = 0; t <= steps; ++t) {
      x_nom.emplace_back(q.row(t).transpose());
      z_nom.push_back(g.z_nominal[t]);
      if (t < steps) u_nom.emplace_back((q.row(t + 1) - q.row(t)).transpose() / tau);
    }
    Eigen::SelfAdjointEigenSolver<Mat> es(P0);
    P0_sqrt = es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
    sigma = model.joint_noise_std();
  }
};

// One chunk of runs. All buffers are set up before the loop: a control period allocates nothing.
template <int N>
void run_lqg_chunk(const Model& model, const LqgPlan<N>& plan, std::uint64_t seed, long begin, long end,
                   const ToleranceBox& box, const StopToken* stop, Simulation& out, RunTally& tally) {
  using VecN = typename LqgPlan<N>::VecN;
  const int n = plan.dof;
  const Robot& robot = model.robot();
  const Camera& camera = model.camera();
  const Mat4& bTo = model.target();
  VecN x(n), xt(n), u(n), w(n), xt_next(n);
  Mat4 T;
  Vec6 z, zb;
  for (long r = begin; r < end; ++r) {
    check_stop(stop);
    Rng rng(seed, static_cast<std::uint64_t>(r));
    for (int j = 0; j < n; ++j) w[j] = rng.normal();
    x.noalias() = plan.P0_sqrt * w;
    x += plan.x_nom[0];
    xt.setZero();
    robot.fk_unchecked(x, T);
    Vec3 last = T.topRightCorner<3, 1>();
    double* tr = r < out.traced_runs ? out.trace(r) : nullptr;
    if (tr) for (int k = 0; k < 3; ++k) tr[k] = last[k];
    bool diverged = !last.allFinite();
    int t = 1;
    for (; t <= plan.steps && !diverged; ++t) {
      u.noalias() = plan.L[t - 1] * xt;
      u += plan.u_nom[t - 1];
      for (int j = 0; j < n; ++j) x[j] += plan.tau * u[j] + plan.sigma[j] * rng.normal();
      robot.fk_unchecked(x, T);
      if (!T.allFinite()) {
        diverged = true;
        break;
      }
      last = T.topRightCorner<3, 1>();
      if (tr) for (int k = 0; k < 3; ++k) tr[3 * t + k] = last[k];
      // Measurement of the true cTo, noise drawn with N(x_t) at the true state.
      if (!camera.sample_measurement(T, bTo, rng, z)) {
        diverged = true;
        ++t;
        break;
      }
      zb = z - plan.z_nom[t];
      xt_next.noalias() = plan.E[t - 1] * xt;
      xt_next.noalias() += plan.K[t - 1] * zb;
      xt.swap(xt_next);
    }
    // t is one past the last period whose state was reached; a diverged run holds its
    // last finite position from there on.
    if (tr)
      for (int s = t; s <= plan.steps; ++s)
        for (int k = 0; k < 3; ++k) tr[3 * s + k] = last[k];
    const bool success = !diverged && box.contains(last);
    tally.add(last, diverged, success);
    if (r < out.kept_runs) {
      for (int k = 0; k < 3; ++k) out.final_positions(r, k) = last[k];
      out.steps_run[r] = t - 1;
      out.diverged[r] = diverged ? 1 : 0;
      out.success[r] = success ? 1 : 0;
    }
  }
}

template <int N>
RunTally simulate_lqg(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const LqgGains& g, const Mat& P0,
                      std::uint64_t seed, int threads, const ToleranceBox& box, const StopToken* stop, Simulation& out) {
  const LqgPlan<N> plan(model, q_traj, g, P0);
  return run_in_blocks(out.runs, threads, stop, [&](long begin, long end, RunTally& tally) {
    run_lqg_chunk<N>(model, plan, seed, begin, end, box, stop, out, tally);
  });
}

}  // namespace

Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box, long runs,
                    std::uint64_t seed, double alpha, double beta, const std::optional<Mat>& P0, int threads,
                    bool keep_traces) {
  MonteCarloOptions outputs;
  outputs.traced_runs = keep_traces ? -1 : 0;
  return simulate(model, q_traj, box, runs, seed, alpha, beta, P0, threads, outputs);
}

Simulation simulate(const Model& model, const Eigen::Ref<const RowMat>& q_traj, const ToleranceBox& box, long runs,
                    std::uint64_t seed, double alpha, double beta, const std::optional<Mat>& P0, int threads,
                    const MonteCarloOptions& outputs) {
  if (runs < 1 || runs > kMaxMonteCarloRuns)
    throw std::invalid_argument("runs: expected 1 to " + std::to_string(kMaxMonteCarloRuns) + ", got " +
                                std::to_string(runs));
  outputs.validate();
  const int nthreads = resolve_threads(threads, runs);
  const Mat p0 = check_trajectory_and_p0(model, q_traj, P0);
  for (Eigen::Index t = 0; t < q_traj.rows(); ++t)
    check_target_in_front(model, q_traj.row(t).transpose(), "q_traj", "row " + std::to_string(t));
  const LqgGains gains = compute_gains(model, q_traj, alpha, beta, P0);

  Simulation out;
  out.seed = seed;
  out.threads = nthreads;
  allocate_outputs(out, runs, static_cast<int>(q_traj.rows()) - 1, outputs);
  const RunTally tally =
      model.dof() == 6 ? simulate_lqg<6>(model, q_traj, gains, p0, seed, nthreads, box, outputs.stop, out)
                       : simulate_lqg<Eigen::Dynamic>(model, q_traj, gains, p0, seed, nthreads, box, outputs.stop, out);
  set_summary(out, tally);
  return out;
}

}  // namespace vsplan
