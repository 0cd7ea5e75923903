// The model of one capture (docs/method.md s.1, s.12, s.20): the arm, its camera, the target,
// the joint noise, the control period, the target's prior and the actuator.
#pragma once

#include <memory>

#include "vsplan/actuator.hpp"
#include "vsplan/camera.hpp"
#include "vsplan/common.hpp"
#include "vsplan/robot.hpp"

namespace vsplan {

/// Everything fixed about one capture: the arm, its camera, the target bTo, the
/// per-period joint noise stds sigma_j (rad, docs/method.md s.1: M = diag(sigma^2)), the
/// control period tau (s), and the prior of the target's pose error (docs/method.md s.12;
/// zero: the target is known). Immutable; cheap to copy.
class VSPLAN_EXPORT Model {
 public:
  /// The camera is copied (Camera::clone).
  /// target_prior_std: stds of the target's pose error d (docs/method.md s.12), [m, m, m, rad,
  /// rad, rad] about the target frame's axes, each finite and >= 0; zero: the target is known.
  /// actuator: how the joints answer the commands (actuator.hpp, docs/method.md s.20); the
  /// paper's integrator by default.
  Model(const Robot& robot, const Camera& camera, const Mat4& target, const Vec& joint_noise_std, double tau,
        const Vec6& target_prior_std = Vec6::Zero(), const Actuator& actuator = Actuator());
  /// The camera is shared (not null).
  Model(const Robot& robot, std::shared_ptr<const Camera> camera, const Mat4& target, const Vec& joint_noise_std,
        double tau, const Vec6& target_prior_std = Vec6::Zero(), const Actuator& actuator = Actuator());

  const Robot& robot() const { return robot_; }
  const Camera& camera() const { return *camera_; }
  const std::shared_ptr<const Camera>& camera_ptr() const { return camera_; }
  /// bTo, the target in the base frame; also the capture pose of the tool frame.
  const Mat4& target() const { return target_; }
  const Vec& joint_noise_std() const { return sigma_; }
  double tau() const { return tau_; }
  int dof() const { return robot_.dof(); }
  /// M = diag(sigma^2), dof x dof.
  Mat motion_cov() const;
  /// The target prior's stds (6): [m, m, m, rad, rad, rad]; zero when the target is known.
  const Vec6& target_prior_std() const { return prior_std_; }
  /// Whether some target prior std is > 0: the estimate then covers [joints; target offset].
  bool has_target_prior() const { return (prior_std_.array() > 0.0).any(); }
  /// The actuator, its time constants one per joint (docs/method.md s.20).
  const Actuator& actuator() const { return actuator_; }
  /// The arm's states: dof, or 2 dof with a lagged actuator ([q; s], actuator.hpp).
  int joint_state_size() const { return actuator_.states_per_joint() * dof(); }
  /// The size of the estimated state: the arm's states, then 6 more with a target prior
  /// (docs/method.md s.12, s.20).
  int state_size() const { return joint_state_size() + (has_target_prior() ? 6 : 0); }
  /// The same model with another target prior.
  Model with_target_prior(const Vec6& target_prior_std) const;
  /// The same model with another actuator.
  Model with_actuator(const Actuator& actuator) const;

 private:
  Robot robot_;
  std::shared_ptr<const Camera> camera_;
  Mat4 target_;
  Vec sigma_;
  double tau_;
  Vec6 prior_std_ = Vec6::Zero();
  Actuator actuator_;
};

}  // namespace vsplan
