// The plant seam (docs/method.md s.1, s.10): the "true world" a tracker acts on, its true
// joints, the motion noise, the camera's measurement of the true state and missing
// measurements. The Monte Carlo (simulate.hpp), vsplan.arm.SimulatedArm and the PBVS baseline
// all run on a Plant; a new world (a physics simulator, a recorded log) is a new subclass in
// its own file. GaussianPlant is the model of docs/method.md s.1 itself.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"
#include "vsplan/rng.hpp"

namespace vsplan {

/// A simulated world for one run at a time. Not thread-safe: one plant per thread (clone()).
class VSPLAN_EXPORT Plant {
 public:
  virtual ~Plant();
  virtual int dof() const = 0;
  /// The control period, s: apply() holds a command for this long.
  virtual double tau() const = 0;
  /// Starts run `run` of seed `seed`: the true joints x_0 = q_start + start_cov_sqrt w,
  /// w ~ N(0, I) (start_cov_sqrt empty: exactly q_start). Every draw of the run comes from the
  /// stream (seed, run), so a run is the same whichever thread runs it.
  virtual void start(const Eigen::Ref<const Vec>& q_start, const Mat& start_cov_sqrt, std::uint64_t seed,
                     std::uint64_t run) = 0;
  /// The camera's measurement of the target at the current true state, pose6 (m, rad).
  /// Returns false when there is none this period (not visible, dropped).
  virtual bool measure(Vec6& z) = 0;
  /// Holds joint velocities u (dof, rad/s) for one period.
  virtual void apply(const Eigen::Ref<const Vec>& u) = 0;
  /// The true joints, rad.
  virtual const Vec& joints() const = 0;
  /// The true tool pose bTe at the current joints.
  virtual const Mat4& tool_pose() const = 0;
  /// The true target bTo of the current run (docs/method.md s.12: the model's believed target
  /// moved by the run's target error; the model's target when it is known). The success test
  /// judges the tool against it.
  virtual const Mat4& target() const = 0;
  /// The true state is finite (a run whose state is not has diverged).
  virtual bool finite() const = 0;
  /// A plant of the same kind and settings, at no run.
  virtual std::unique_ptr<Plant> clone() const = 0;
};

/// Faults a GaussianPlant can inject, for tests of the online loop. Frames are counted from 0,
/// one per measure() call.
struct VSPLAN_EXPORT PlantFaults {
  double dropout_rate = 0.0;          ///< probability per frame of no measurement
  double outlier_rate = 0.0;          ///< probability per frame of an outlier
  double outlier_size = 0.2;          ///< an outlier adds +-this on every axis (m, rad), signs drawn
  std::vector<int> dropout_steps;     ///< frames dropped
  std::vector<int> outlier_steps;     ///< frames that are outliers
  int stale_from = -1;                ///< from this frame on, the frame before it is repeated (-1: never)
  /// Throws std::invalid_argument naming the field unless the rates are in [0, 1], the size > 0
  /// and the frames >= 0 (stale_from >= 1 or -1).
  void validate() const;
  bool any() const;
};

/// What happened to one frame of a GaussianPlant (for the record of faults).
enum class FrameEvent : int { kDropout = 0, kOutlier = 1, kStale = 2, kLost = 3 };
VSPLAN_EXPORT const char* frame_event_name(FrameEvent e);

/// The world of docs/method.md s.1:
///   x_t = x_{t-1} + tau u_{t-1} + m_t,   m_t ~ N(0, M), M = diag(joint_noise_std^2)
/// or, with a lagged actuator in the model (docs/method.md s.20, actuator.hpp), its two states a
/// joint with the disturbance m_t on the joint; the arm starts at rest (a servo's target at the
/// joint, a drive's velocity zero).
///   z_t = the camera's sample_measurement at the true tool pose (EyeInHandCamera: h(x_t) + n_t,
///         n_t ~ N(0, N(x_t)); PointCamera: estimate_pose of the projected points plus pixel noise)
/// with no measurement where the camera does not see the target. With a target prior in the
/// model (docs/method.md s.12) each run's true target is bTo T(d), d ~ N(0, diag(prior^2)),
/// unless a fixed target offset is set. Draw order per run: the start offset (dof normals),
/// the target error (6 normals, only with a prior and no fixed offset), then per period the
/// measurement's draws, then the motion's dof normals.
class VSPLAN_EXPORT GaussianPlant final : public Plant {
 public:
  /// motion_noise / measurement_noise off give the noise-free world.
  explicit GaussianPlant(const Model& model, bool motion_noise = true, bool measurement_noise = true,
                         const PlantFaults& faults = PlantFaults());

  int dof() const override { return model_.dof(); }
  double tau() const override { return model_.tau(); }
  void start(const Eigen::Ref<const Vec>& q_start, const Mat& start_cov_sqrt, std::uint64_t seed,
             std::uint64_t run) override;
  // measure and apply are defined below, inline: the Monte Carlo runs them on a GaussianPlant
  // without a virtual call (simulate.cpp).
  inline bool measure(Vec6& z) override;
  inline void apply(const Eigen::Ref<const Vec>& u) override;
  const Vec& joints() const override { return x_; }
  const Mat4& tool_pose() const override { return T_; }
  const Mat4& target() const override { return target_; }
  bool finite() const override { return finite_; }
  std::unique_ptr<Plant> clone() const override;

  /// Places the true joints at q (no draw), e.g. for a given start, the arm at rest there.
  void set_joints(const Eigen::Ref<const Vec>& q);
  /// The lagged actuator's second states (a servo's targets, rad, or a drive's velocities,
  /// rad/s); empty for the integrator.
  const Vec& actuator_state() const { return s_; }
  /// Every run's true target is model.target() @ offset (a rigid 4x4, checked); none: drawn from
  /// the model's target prior each run (the model's target when it has none).
  void set_target_offset(const std::optional<Mat4>& offset);
  const std::optional<Mat4>& target_offset() const { return target_offset_; }
  /// Record faults and lost frames (off by default: the Monte Carlo does not).
  void set_recording(bool on) { record_ = on; }
  /// (frame, event) of each fault or lost frame since start(), when recording.
  const std::vector<std::pair<int, FrameEvent>>& events() const { return events_; }
  /// Frames measured since start().
  int frames() const { return frame_; }
  const Model& model() const { return model_; }

 private:
  inline void update_pose();
  bool measure_with_faults(Vec6& z);
  Model model_;
  Mat4 target_;                        // this run's true target
  std::optional<Mat4> target_offset_;
  bool motion_noise_, measurement_noise_;
  PlantFaults faults_;
  bool has_faults_ = false;
  Rng rng_{0, 0};
  Vec x_, sigma_;
  Vec s_;              // the lagged actuator's second states (empty: the integrator)
  ActuatorStep act_;   // its per-joint coefficients
  bool lag_ = false, servo_ = false;
  inline void rest_actuator();
  Mat4 T_ = Mat4::Identity();
  Mat J_empty_;
  bool finite_ = true;
  int frame_ = 0;
  bool have_last_ = false;
  Vec6 last_z_ = Vec6::Zero();
  bool record_ = false;
  std::vector<std::pair<int, FrameEvent>> events_;
};

// ------------------------------------------------------------------ the hot path (inline)

inline void GaussianPlant::update_pose() {
  model_.robot().fk_unchecked(x_, T_);
  finite_ = x_.allFinite() && T_.allFinite();
}

inline bool GaussianPlant::measure(Vec6& z) {
  if (has_faults_ || record_) return measure_with_faults(z);
  ++frame_;
  if (!finite_) return false;
  return measurement_noise_ ? model_.camera().sample_measurement(T_, target_, rng_, z)
                            : model_.camera().evaluate(T_, J_empty_, target_, z, nullptr, nullptr);
}

inline void GaussianPlant::rest_actuator() {
  if (lag_) {
    if (servo_)
      s_ = x_;
    else
      s_.setZero();
  }
}

inline void GaussianPlant::apply(const Eigen::Ref<const Vec>& u) {
  const int n = model_.dof();
  const double tau = model_.tau();
  if (lag_) {
    for (int j = 0; j < n; ++j) {
      const double s = s_[j];
      s_[j] = act_.a22[j] * s + act_.b2[j] * u[j];
      x_[j] = act_.a11[j] * x_[j] + act_.a12[j] * s + act_.b1[j] * u[j] +
              (motion_noise_ ? sigma_[j] * rng_.normal() : 0.0);
    }
  } else {
    for (int j = 0; j < n; ++j) x_[j] += tau * u[j] + (motion_noise_ ? sigma_[j] * rng_.normal() : 0.0);
  }
  update_pose();
}

/// Why a run ended, and where.
struct VSPLAN_EXPORT CaptureOutcome {
  int periods = 0;          ///< control periods run (commands applied)
  bool diverged = false;    ///< the true state became non-finite
  bool aborted = false;     ///< the tracker aborted (the arm brought to rest)
  Vec3 final_position = Vec3::Zero();   ///< the true tool position at the end (the last finite one), m
  Mat4 final_pose = Mat4::Identity();   ///< the true tool pose at the end
};

/// The outcome's final pose and position as seen from the true target `true_target` placed at
/// the believed `target` (docs/method.md s.12): bTo true_target^-1 T, so that a tolerance box
/// about `target` judges the tool against the true target. Unchanged when the two are equal.
VSPLAN_EXPORT CaptureOutcome relative_to_true_target(const CaptureOutcome& o, const Mat4& true_target,
                                                     const Mat4& target);

}  // namespace vsplan
