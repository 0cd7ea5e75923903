// The actuator: how a joint answers the velocity command u the tracker sends for one control
// period (docs/method.md s.20). Every model is linear, the same for each joint up to its time
// constant, and moves the joint position q; the lagged ones carry one more state a joint:
//
//   "integrator"      q_t = q_{t-1} + tau u_{t-1} + m_t                       (the paper, s.1)
//   "position_servo"  r_t = r_{t-1} + tau u_{t-1}        (the position target streamed to the
//                     q_t = a q_{t-1} + (1 - a) r_t + m_t  servo, servoj style; a = e^{-tau/T})
//   "velocity_lag"    v_t = b v_{t-1} + (1 - b) u_{t-1}  (a velocity drive with a first-order
//                     q_t = q_{t-1} + T (1 - b) v_{t-1} + (tau - T (1 - b)) u_{t-1} + m_t
//                                                        lag, b = e^{-tau/T}, exact for u held)
//
// so that with s the second state (r or v), per joint
//   q_t = a11 q_{t-1} + a12 s_{t-1} + b1 u_{t-1} + m_t,   s_t = a22 s_{t-1} + b2 u_{t-1}.
// The disturbance m_t acts on the joint: a servo pulls it back, an integrator keeps it.
#pragma once

#include <string>

#include "vsplan/common.hpp"

namespace vsplan {

enum class ActuatorKind : int { kIntegrator = 0, kPositionServo = 1, kVelocityLag = 2 };

/// The scenario's name of a kind: "integrator", "position_servo", "velocity_lag".
VSPLAN_EXPORT const char* actuator_kind_name(ActuatorKind kind);
/// The kind of a name; throws std::invalid_argument naming `what` and the names it accepts.
VSPLAN_EXPORT ActuatorKind parse_actuator_kind(const std::string& name, const std::string& what = "actuator");

/// One period of the actuator, per joint (see the header's comment); an integrator has
/// a11 = 1, b1 = tau and no second state.
struct VSPLAN_EXPORT ActuatorStep {
  Vec a11, a12, a22, b1, b2;
};

/// An actuator model with its per-joint time constants T_j, s (none for the integrator).
struct VSPLAN_EXPORT Actuator {
  ActuatorKind kind = ActuatorKind::kIntegrator;
  Vec time_constant;   ///< T_j, s, one per joint (or one for all); empty for the integrator

  Actuator() = default;
  Actuator(ActuatorKind k, Vec time_constant_s);
  static Actuator integrator() { return Actuator(); }

  /// Whether the joints lag their command (a second state per joint).
  bool lagged() const { return kind != ActuatorKind::kIntegrator; }
  /// States per joint: 1, or 2 for a lagged actuator.
  int states_per_joint() const { return lagged() ? 2 : 1; }
  std::string name() const { return actuator_kind_name(kind); }
  /// Throws std::invalid_argument naming `what` unless the time constants suit the kind and
  /// dof (finite, > 0; one or dof of them for a lagged kind, none for the integrator).
  void validate(int dof, const std::string& what = "actuator") const;
  /// A copy with a single time constant repeated for every joint, validated.
  Actuator resolved(int dof) const;
  /// The per-joint coefficients of one period tau.
  ActuatorStep step(int dof, double tau) const;
  /// The longest time constant, s (0 for the integrator).
  double max_time_constant() const;
  /// The hold at the goal that lets the lag settle (docs/method.md s.20): 5 T_max, 0 for the
  /// integrator.
  double default_hold() const { return 5.0 * max_time_constant(); }
  /// Whether the second state moves with the joint at rest (a servo's target does, a
  /// velocity does not): the steady state of a joint at rest at q is s = q or s = 0.
  bool second_state_is_position() const { return kind == ActuatorKind::kPositionServo; }
  bool operator==(const Actuator& o) const {
    return kind == o.kind && time_constant.size() == o.time_constant.size() &&
           (time_constant.size() == 0 || time_constant == o.time_constant);
  }
  bool operator!=(const Actuator& o) const { return !(*this == o); }
};

/// The nominal states along the commanded trajectory q_cmd ((l+1) x dof, one row per period;
/// u*_t = (q_cmd_{t+1} - q_cmd_t) / tau), the arm at rest at q_cmd_0 at t = 0:
/// (l+1) x (states_per_joint dof), rows [q*_t, s*_t]. For the integrator q* = q_cmd.
VSPLAN_EXPORT RowMat actuator_nominal(const Actuator& actuator, double tau, const Eigen::Ref<const RowMat>& q_cmd);

/// The state transition A (n x n) and input matrix B (n x dof) of the deviation
/// [q; s; rest], n >= states_per_joint dof; the rest (a target error) is constant.
VSPLAN_EXPORT void actuator_matrices(const Actuator& actuator, int dof, double tau, int n, Mat& A, Mat& B);

}  // namespace vsplan
