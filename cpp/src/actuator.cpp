#include "vsplan/actuator.hpp"

#include <cmath>

namespace vsplan {

const char* actuator_kind_name(ActuatorKind kind) {
  switch (kind) {
    case ActuatorKind::kIntegrator:
      return "integrator";
    case ActuatorKind::kPositionServo:
      return "position_servo";
    case ActuatorKind::kVelocityLag:
      return "velocity_lag";
  }
  return "unknown";
}

ActuatorKind parse_actuator_kind(const std::string& name, const std::string& what) {
  for (ActuatorKind k : {ActuatorKind::kIntegrator, ActuatorKind::kPositionServo, ActuatorKind::kVelocityLag})
    if (name == actuator_kind_name(k)) return k;
  throw std::invalid_argument(what + ": expected \"integrator\", \"position_servo\" or \"velocity_lag\", got \"" +
                              name + "\"");
}

Actuator::Actuator(ActuatorKind k, Vec time_constant_s) : kind(k), time_constant(std::move(time_constant_s)) {}

void Actuator::validate(int dof, const std::string& what) const {
  if (!lagged()) {
    if (time_constant.size() != 0)
      throw std::invalid_argument(what + ": the integrator has no time constants, got " +
                                  std::to_string(time_constant.size()));
    return;
  }
  if (time_constant.size() != 1 && time_constant.size() != dof)
    throw std::invalid_argument(what + ": expected 1 or " + std::to_string(dof) + " time constants for \"" + name() +
                                "\", got " + std::to_string(time_constant.size()));
  for (Eigen::Index j = 0; j < time_constant.size(); ++j)
    if (!(std::isfinite(time_constant[j]) && time_constant[j] > 0))
      throw std::invalid_argument(what + ": expected time constants > 0 s, got " + std::to_string(time_constant[j]) +
                                  " at index " + std::to_string(j));
}

Actuator Actuator::resolved(int dof) const {
  validate(dof);
  Actuator a = *this;
  if (lagged() && a.time_constant.size() == 1 && dof != 1) a.time_constant = Vec::Constant(dof, time_constant[0]);
  return a;
}

double Actuator::max_time_constant() const { return lagged() && time_constant.size() ? time_constant.maxCoeff() : 0.0; }

ActuatorStep Actuator::step(int dof, double tau) const {
  const Actuator a = resolved(dof);
  ActuatorStep s;
  s.a11 = Vec::Ones(dof);
  s.a12 = Vec::Zero(dof);
  s.a22 = Vec::Ones(dof);
  s.b1 = Vec::Constant(dof, tau);
  s.b2 = Vec::Zero(dof);
  for (int j = 0; j < dof && a.lagged(); ++j) {
    const double T = a.time_constant[j];
    // 1 - e^{-tau/T} without cancellation for T >> tau.
    const double one_minus = -std::expm1(-tau / T), e = 1.0 - one_minus;
    if (a.kind == ActuatorKind::kPositionServo) {
      s.a11[j] = e;
      s.a12[j] = one_minus;
      s.b1[j] = one_minus * tau;
      s.a22[j] = 1.0;
      s.b2[j] = tau;
    } else {
      s.a11[j] = 1.0;
      s.a12[j] = T * one_minus;
      s.b1[j] = tau - T * one_minus;
      s.a22[j] = e;
      s.b2[j] = one_minus;
    }
  }
  return s;
}

RowMat actuator_nominal(const Actuator& actuator, double tau, const Eigen::Ref<const RowMat>& q_cmd) {
  const int dof = static_cast<int>(q_cmd.cols()), rows = static_cast<int>(q_cmd.rows());
  if (!actuator.lagged()) return q_cmd;
  const ActuatorStep c = actuator.step(dof, tau);
  RowMat x(rows, 2 * dof);
  x.row(0).head(dof) = q_cmd.row(0);
  // At rest at t = 0: a servo's target is where the joint is, a drive's velocity is zero.
  if (actuator.second_state_is_position())
    x.row(0).tail(dof) = q_cmd.row(0);
  else
    x.row(0).tail(dof).setZero();
  for (int t = 1; t < rows; ++t)
    for (int j = 0; j < dof; ++j) {
      const double u = (q_cmd(t, j) - q_cmd(t - 1, j)) / tau, q = x(t - 1, j), s = x(t - 1, dof + j);
      x(t, j) = c.a11[j] * q + c.a12[j] * s + c.b1[j] * u;
      // The servo's target is the commanded row itself (no rounding drift from the sum).
      x(t, dof + j) = actuator.second_state_is_position() ? q_cmd(t, j) : c.a22[j] * s + c.b2[j] * u;
    }
  return x;
}

void actuator_matrices(const Actuator& actuator, int dof, double tau, int n, Mat& A, Mat& B) {
  const int na = actuator.states_per_joint() * dof;
  if (n < na) throw std::invalid_argument("n: expected >= " + std::to_string(na) + ", got " + std::to_string(n));
  const ActuatorStep c = actuator.step(dof, tau);
  A.setIdentity(n, n);
  B.setZero(n, dof);
  for (int j = 0; j < dof; ++j) {
    A(j, j) = c.a11[j];
    B(j, j) = c.b1[j];
    if (actuator.lagged()) {
      A(j, dof + j) = c.a12[j];
      A(dof + j, dof + j) = c.a22[j];
      B(dof + j, j) = c.b2[j];
    }
  }
}

}  // namespace vsplan
