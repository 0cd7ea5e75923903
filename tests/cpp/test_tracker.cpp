// The one tracker step (docs/method.md s.3, s.14) against the equations written out plainly
// here (dynamic sizes, the Kalman gain solved from S every step, no stored S^-1), on runs
// with every branch: accepted, gated, missing and invalid measurements, clipped commands and
// an abort ramp; for the fixed-size 6-joint path and the dynamic 7-joint path. Then the
// plant seam: run_capture, the controller stepped by hand and simulate give the same numbers.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <memory>

#include "paper_scene.hpp"
#include "vsplan/controller.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/plant.hpp"
#include "vsplan/simulate.hpp"
#include "vsplan/tracker.hpp"

using namespace vsplan;
using vsplan::test_support::PaperScene;

namespace {

// The tracker's equations, straight from docs/method.md s.3 and s.14.
struct ReferenceTracker {
  const LqgGains& g;
  RowMat q;
  TrackerSettings s;
  Mat M;
  double tau;
  int t = 0;
  bool aborted = false, nominal = true;
  Vec xt, ub, u_prev;
  Mat P;

  ReferenceTracker(const Model& model, const RowMat& q_traj, const LqgGains& gains, const TrackerSettings& settings)
      : g(gains), q(q_traj), s(settings), M(model.motion_cov()), tau(model.tau()) {
    const int n = model.dof();
    xt = Vec::Zero(n);
    ub = Vec::Zero(n);
    u_prev = s.initial_command.size() ? s.initial_command : Vec::Zero(n);
    P = g.P0;
  }

  Vec clip(Vec u) const {
    for (Eigen::Index i = 0; i < u.size(); ++i) {
      if (s.max_joint_accel.size())
        u[i] = std::min(std::max(u[i], u_prev[i] - s.max_joint_accel[i] * tau), u_prev[i] + s.max_joint_accel[i] * tau);
      if (s.max_joint_speed.size()) u[i] = std::min(std::max(u[i], -s.max_joint_speed[i]), s.max_joint_speed[i]);
    }
    return u;
  }

  Vec step(const Vec6* z) {
    const int n = static_cast<int>(xt.size());
    if (aborted) {
      u_prev = clip(Vec::Zero(n));
      return u_prev;
    }
    if (t > 0) {
      xt = xt + tau * ub;
      const Mat Pprev = nominal ? g.P[t - 1] : P;
      const Mat Pm = Pprev + M;
      bool accepted = false;
      if (z && z->allFinite() && g.visible[t]) {
        const Mat& H = g.H[t];
        const Vec6 y = *z - g.z_nominal[t] - H * xt;
        const Mat S = H * Pm * H.transpose() + g.noise_cov[t];
        const double d2 = y.dot(S.llt().solve(y));
        accepted = d2 <= s.gate_threshold;
        if (accepted) {
          const Mat K = Pm * H.transpose() * S.inverse();
          xt = xt + K * y;
          const Mat IKH = Mat::Identity(n, n) - K * H;
          P = IKH * Pm * IKH.transpose() + K * g.noise_cov[t] * K.transpose();
          P = (0.5 * (P + P.transpose())).eval();
        }
      }
      if (!accepted && (g.visible[t] || !nominal)) {
        P = Pm;
        nominal = false;
      }
    }
    if (!(xt.cwiseAbs().maxCoeff() <= s.abort_deviation)) {
      aborted = true;
      u_prev = clip(Vec::Zero(n));
      return u_prev;
    }
    const Vec u_nom = (q.row(t + 1) - q.row(t)).transpose() / tau;
    const Vec u = clip(u_nom + g.L[t] * xt);
    ub = u - u_nom;
    u_prev = u;
    ++t;
    return u;
  }
};

struct Seen {
  bool rejected = false, missing = false, limited = false, aborted = false;
  long invalid = 0;
};

// Steps the tracker and the reference side by side on the measurements of a faulty plant;
// returns which branches the run went through.
Seen expect_same_as_reference(const Model& model, const RowMat& q, const TrackerSettings& settings,
                              const PlantFaults& faults, double tolerance) {
  const Tracker tracker(model, q, settings);
  TrackerState state = tracker.make_state();
  ReferenceTracker ref(model, q, tracker.gains(), tracker.settings());
  GaussianPlant plant(model, true, true, faults);
  plant.start(q.row(0).transpose(), symmetric_sqrt(*tracker.settings().P0), 3, 0);
  Seen seen;
  for (int k = 0; k < 3 * tracker.steps() && !tracker.finished(state); ++k) {
    Vec6 z;
    const bool have = plant.measure(z);
    // Every fourth frame arrives with a NaN: invalid.
    if (have && k % 4 == 3) z[2] = std::numeric_limits<double>::quiet_NaN();
    const Vec u = tracker.step(state, have ? z.data() : nullptr);
    const Vec u_ref = ref.step(have ? &z : nullptr);
    EXPECT_LE((u - u_ref).cwiseAbs().maxCoeff(), tolerance) << "period " << k;
    EXPECT_LE((state.xt - ref.xt).cwiseAbs().maxCoeff(), tolerance) << "period " << k;
    EXPECT_LE((tracker.covariance(state) - (ref.nominal ? tracker.gains().P[state.estimate_t] : ref.P)).norm(),
              1e-11 * ref.P.norm() + 1e-30)
        << "period " << k;
    seen.rejected = seen.rejected || (state.last_flags & kStepMeasurementRejected);
    seen.missing = seen.missing || (state.last_flags & kStepMeasurementMissing);
    seen.limited = seen.limited || (state.last_flags & kStepLimited);
    plant.apply(u);
  }
  EXPECT_EQ(state.aborted, ref.aborted);
  EXPECT_TRUE(tracker.finished(state));
  seen.aborted = state.aborted;
  seen.invalid = state.invalid;
  return seen;
}

PlantFaults some_faults() {
  PlantFaults f;
  f.dropout_steps = {5, 6, 7, 20};
  f.outlier_steps = {10, 30};
  f.outlier_size = 0.05;
  return f;
}

}  // namespace

TEST(Tracker, SixJointsFollowsTheEquations) {
  PaperScene s;
  const RowMat q = s.straight(60);
  TrackerSettings settings;
  settings.max_joint_speed = Vec::Constant(6, 0.5);
  settings.max_joint_accel = Vec::Constant(6, 0.02);   // tight: the correction is clipped
  settings.check_limits = false;
  const Seen seen = expect_same_as_reference(*s.model, q, settings, some_faults(), 1e-11);
  EXPECT_TRUE(seen.rejected);
  EXPECT_TRUE(seen.missing);
  EXPECT_TRUE(seen.limited);
  EXPECT_FALSE(seen.aborted);
  EXPECT_GT(seen.invalid, 0);
}

TEST(Tracker, SixJointsAbortRampsDownWithinTheAccelerationLimit) {
  PaperScene s;
  const RowMat q = s.straight(60);
  TrackerSettings settings;
  settings.max_joint_accel = Vec::Constant(6, 0.05);
  settings.abort_deviation = 1e-4;   // below the joints' own drift: it trips within a few periods
  settings.check_limits = false;
  // The arm already moving at the nominal speed, so that the ramp down takes several periods.
  settings.initial_command = (q.row(1) - q.row(0)).transpose() / s.model->tau();
  const PlantFaults f = some_faults();
  EXPECT_TRUE(expect_same_as_reference(*s.model, q, settings, f, 1e-11).aborted);

  // The commands after the abort decrease by at most max_joint_accel tau per period, to zero.
  const Tracker tracker(*s.model, q, settings);
  TrackerState st = tracker.make_state();
  GaussianPlant plant(*s.model, true, true, f);
  plant.start(q.row(0).transpose(), Mat(), 1, 0);
  Vec prev = settings.initial_command;
  int after = 0;
  while (!tracker.finished(st)) {
    Vec6 z;
    const bool have = plant.measure(z);
    const Vec u = tracker.step(st, have ? z.data() : nullptr);
    EXPECT_LE((u - prev).cwiseAbs().maxCoeff(), 0.05 * s.model->tau() * (1 + 1e-12));
    if (st.aborted) ++after;
    prev = u;
    plant.apply(u);
  }
  EXPECT_TRUE(st.aborted);
  EXPECT_GT(after, 1);
  EXPECT_EQ(prev.cwiseAbs().maxCoeff(), 0.0);
  // After that: zero, flagged as after the end.
  const Vec u = tracker.step(st, nullptr);
  EXPECT_EQ(u.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(st.last_flags & kStepAfterEnd);
}

TEST(Tracker, SevenJointsFollowsTheEquations) {
  const Robot robot = Robot::from_urdf(std::string(VSPLAN_TEST_DATA_DIR) + "/arm7_redundant.urdf", "arm7_link0",
                                       "arm7_hand_tcp");
  Vec goal(7), start(7);
  goal << 0.2, 0.3, -0.1, -1.9, 0.1, 2.2, 0.6;
  start = goal;
  start[1] -= 0.08;
  start[3] += 0.1;
  Mat4 eTc = Mat4::Identity();
  eTc(0, 3) = 0.04;
  eTc(2, 3) = -0.12;
  const Model model(robot, EyeInHandCamera(eTc), robot.fk(goal), Vec::Constant(7, 0.03 * PaperScene::kDeg), 0.05);
  RowMat q(41, 7);
  for (int t = 0; t <= 40; ++t) q.row(t) = (start + (goal - start) * (t / 40.0)).transpose();
  TrackerSettings settings;
  settings.max_joint_accel = Vec::Constant(7, 0.02);
  settings.check_limits = false;
  const Seen seen = expect_same_as_reference(model, q, settings, some_faults(), 1e-11);
  EXPECT_TRUE(seen.rejected);
  EXPECT_TRUE(seen.missing);
  EXPECT_TRUE(seen.limited);
}

TEST(Tracker, ReusesTheGainsOfABelief) {
  PaperScene s;
  const RowMat q = s.straight(30);
  const Belief b = propagate(*s.model, q, 2.0, 0.5);
  const Tracker from_belief(*s.model, b);
  EXPECT_EQ(from_belief.gains_ptr().get(), b.gains_ptr().get());   // the same object: no second pass
  TrackerSettings settings;
  settings.alpha = 2.0;
  settings.beta = 0.5;
  const Tracker fresh(*s.model, q, settings);
  TrackerState a = from_belief.make_state(), c = fresh.make_state();
  const Vec6 z = s.model->camera().measure(s.robot, q.row(0).transpose(), s.bTo);
  for (int t = 0; t < 30; ++t) {
    const Vec ua = from_belief.step(a, z.data());
    const Vec uc = fresh.step(c, z.data());
    EXPECT_EQ((ua - uc).cwiseAbs().maxCoeff(), 0.0);
  }
  // Settings that contradict the gains are refused.
  TrackerSettings other;
  other.alpha = 3.0;
  EXPECT_THROW(Tracker(*s.model, q, b.gains_ptr(), other), std::invalid_argument);
}

TEST(Tracker, BadSettings) {
  PaperScene s;
  const RowMat q = s.straight(10);
  auto refuses = [&](TrackerSettings t, const std::string& name) {
    try {
      Tracker tr(*s.model, q, t);
      ADD_FAILURE() << "accepted a bad " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  TrackerSettings t;
  t.alpha = 0;
  refuses(t, "alpha");
  t = {};
  t.gate_threshold = -1;
  refuses(t, "gate_threshold");
  t = {};
  t.abort_deviation = 0;
  refuses(t, "abort_deviation");
  t = {};
  t.max_joint_speed = Vec::Constant(3, 1.0);
  refuses(t, "max_joint_speed");
  t = {};
  t.max_joint_accel = Vec::Constant(6, -1.0);
  refuses(t, "max_joint_accel");
  // A limit given once applies to every joint.
  t = {};
  t.max_joint_speed = Vec::Constant(1, 1.0);
  const Tracker one(*s.model, q, t);
  EXPECT_EQ(one.settings().max_joint_speed.size(), 6);
}

TEST(Plant, RunCaptureIsTheControllerSteppedByHandAndARunOfSimulate) {
  PaperScene s;
  const RowMat q = s.straight(40);
  TrackerSettings settings;
  settings.max_joint_speed = Vec::Constant(6, 0.5);
  settings.max_joint_accel = Vec::Constant(6, 0.5);
  const auto tracker = std::make_shared<const Tracker>(*s.model, q, settings);
  const Mat S0 = symmetric_sqrt(*tracker->settings().P0);
  const Simulation sim = simulate(*tracker, GaussianPlant(*s.model), s.box, 8, 21, 2);
  for (long r = 0; r < 8; ++r) {
    // run_capture
    GaussianPlant plant(*s.model);
    plant.start(q.row(0).transpose(), S0, 21, r);
    TrackerState st = tracker->make_state();
    const CaptureOutcome o = run_capture(*tracker, st, plant, nullptr);
    // the controller, stepped by hand as an arm would
    CaptureController c(tracker);
    GaussianPlant arm(*s.model);
    arm.start(q.row(0).transpose(), S0, 21, r);
    while (!c.finished()) {
      Vec6 z;
      const bool have = arm.measure(z);
      arm.apply(have ? c.step(Eigen::Ref<const Vec>(z)) : c.step());
    }
    const Vec3 by_hand = arm.tool_pose().topRightCorner<3, 1>();
    EXPECT_EQ((o.final_position - by_hand).cwiseAbs().maxCoeff(), 0.0) << r;
    for (int k = 0; k < 3; ++k) EXPECT_EQ(sim.final_positions(r, k), by_hand[k]) << r;
    EXPECT_EQ(o.periods, 40);
  }
}

namespace {

// A plant of another type, for simulate's generic path: every call forwarded, virtually, to
// a GaussianPlant.
class ForwardingPlant : public Plant {
 public:
  explicit ForwardingPlant(const GaussianPlant& inner) : inner_(inner) {}
  int dof() const override { return inner_.dof(); }
  double tau() const override { return inner_.tau(); }
  void start(const Eigen::Ref<const Vec>& q, const Mat& S, std::uint64_t seed, std::uint64_t run) override {
    inner_.start(q, S, seed, run);
  }
  bool measure(Vec6& z) override { return static_cast<Plant&>(inner_).measure(z); }
  void apply(const Eigen::Ref<const Vec>& u) override { static_cast<Plant&>(inner_).apply(u); }
  const Vec& joints() const override { return inner_.joints(); }
  const Mat4& tool_pose() const override { return inner_.tool_pose(); }
  const Mat4& target() const override { return inner_.target(); }
  bool finite() const override { return inner_.finite(); }
  std::unique_ptr<Plant> clone() const override { return std::make_unique<ForwardingPlant>(inner_); }

 private:
  GaussianPlant inner_;
};

}  // namespace

TEST(Plant, SimulatesFastPathOnAGaussianPlantGivesTheGenericLoopsNumbers) {
  // simulate runs a GaussianPlant without virtual calls; any other plant through Plant&. With
  // the gate, both limits, the abort and faults active (so that every branch of the step is
  // taken), the two must agree to the last bit, run by run.
  PaperScene s;
  const RowMat q = s.straight(60);
  TrackerSettings settings;
  settings.max_joint_speed = Vec::Constant(6, 0.4);
  settings.max_joint_accel = Vec::Constant(6, 1.0);
  // An abort bound of 8 joint noise stds: on this scene about a fifth of the runs abort.
  settings.abort_deviation = 8 * s.model->joint_noise_std().maxCoeff();
  const Tracker tracker(*s.model, q, settings);
  for (bool faulty : {false, true}) {
    PlantFaults f;
    if (faulty) {
      f.dropout_rate = 0.1;
      f.outlier_rate = 0.05;
      f.outlier_size = 0.05;
    }
    const GaussianPlant gaussian(*s.model, true, true, f);
    MonteCarloOptions all;
    all.kept_runs = -1;
    all.traced_runs = 20;
    const Simulation fast = simulate(tracker, gaussian, s.box, 400, 5, 2, all);
    const Simulation generic = simulate(tracker, ForwardingPlant(gaussian), s.box, 400, 5, 2, all);
    ASSERT_EQ(fast.kept_runs, 400);
    EXPECT_EQ(fast.successes, generic.successes);
    EXPECT_EQ(fast.aborted, generic.aborted);
    EXPECT_EQ(fast.diverged, generic.diverged);
    EXPECT_EQ(fast.steps_run, generic.steps_run);
    EXPECT_EQ(fast.aborted_runs, generic.aborted_runs);
    EXPECT_EQ(fast.traces, generic.traces);
    EXPECT_EQ((fast.final_positions - generic.final_positions).cwiseAbs().maxCoeff(), 0.0);
    // The branches were taken: some runs aborted, some succeeded.
    EXPECT_GT(fast.aborted, 0) << faulty;
    EXPECT_GT(fast.successes, 0) << faulty;
  }
}

TEST(Plant, NoMeasurementWhereTheTargetIsNotVisible) {
  PaperScene s;
  // A camera looking backwards never sees the target: every period predicts only.
  Mat4 back = s.eTc;
  back.topLeftCorner<3, 3>() = Eigen::AngleAxisd(M_PI, Vec3::UnitX()).toRotationMatrix();
  const Model away(s.robot, EyeInHandCamera(back), s.bTo, s.sigma, 0.05);
  GaussianPlant plant(away);
  plant.set_recording(true);
  plant.start(s.start, Mat(), 0, 0);
  Vec6 z;
  EXPECT_FALSE(plant.measure(z));
  ASSERT_EQ(plant.events().size(), 1u);
  EXPECT_EQ(plant.events()[0].second, FrameEvent::kLost);
  // A trajectory along which it never sees the target is refused, naming q_traj.
  const RowMat q = s.straight(20);
  try {
    Tracker tracker(away, q);
    ADD_FAILURE() << "a tracker that never sees the target was built";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("q_traj"), std::string::npos) << e.what();
  }
  // One that sees it only from some row on runs: the updates where it is in view, predictions
  // elsewhere, and no run ends early for the missing frames.
  PaperScene near(0.0025);
  const RowMat q2 = near.straight(30);
  const Tracker tracker(*near.model, q2);
  GaussianPlant blind(*near.model, true, true, [] {
    PlantFaults f;
    for (int k = 0; k < 12; ++k) f.dropout_steps.push_back(k);   // the first 12 frames missing
    return f;
  }());
  const Simulation sim = simulate(tracker, blind, near.box, 50, 1, 1);
  EXPECT_EQ(sim.diverged, 0);
  for (long r = 0; r < sim.runs; ++r) EXPECT_EQ(sim.steps_run[r], 30);
}
