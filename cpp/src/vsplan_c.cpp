// The C interface (vsplan_c.h): a thin shell over CaptureController and the scenario reader
// that turns every exception into a return code and a per-thread message.
#include "vsplan/vsplan_c.h"

#include <cmath>
#include <exception>
#include <memory>
#include <string>

#include "vsplan/controller.hpp"
#include "vsplan/scenario_file.hpp"
#include "vsplan/trajectory.hpp"

struct vsplan_controller {
  vsplan::ScenarioSpec spec;
  std::unique_ptr<vsplan::CaptureController> controller;
};

namespace {

thread_local std::string g_last_error;

void set_error(const std::string& what) { g_last_error = what; }

// Runs f, turning any exception into `fail` and a message naming the function.
template <class F, class R>
R guarded(const char* fn, R fail, F&& f) noexcept {
  try {
    g_last_error.clear();
    return f();
  } catch (const std::exception& e) {
    set_error(std::string(fn) + ": " + e.what());
  } catch (...) {
    set_error(std::string(fn) + ": unknown error");
  }
  return fail;
}

void need(const void* p, const char* name) {
  if (!p) throw std::invalid_argument(std::string(name) + ": expected a pointer, got NULL");
}

}  // namespace

extern "C" {

const char* vsplan_version(void) { return vsplan::version(); }

const char* vsplan_last_error(void) { return g_last_error.c_str(); }

const char* vsplan_scenario_keys(void) {
  static const std::string keys = [] {
    std::string s;
    for (const auto& k : vsplan::scenario_keys()) s += (s.empty() ? "" : ",") + k;
    return s;
  }();
  return keys.c_str();
}

vsplan_controller_options vsplan_controller_options_default(void) {
  vsplan_controller_options o;
  o.gate_probability = std::nan("");     // the scenario's lqg.gate_probability
  o.abort_deviation_rad = std::nan("");  // the scenario's lqg.abort_deviation_deg
  o.max_joint_speed = nullptr;
  o.max_joint_accel = nullptr;
  o.check_limits = 1;
  return o;
}

vsplan_controller* vsplan_controller_create_ex(const char* scenario_path, const char* trajectory_csv,
                                               const vsplan_controller_options* options) {
  return guarded("vsplan_controller_create", static_cast<vsplan_controller*>(nullptr), [&]() {
    need(scenario_path, "scenario_path");
    const vsplan_controller_options o = options ? *options : vsplan_controller_options_default();
    auto c = std::make_unique<vsplan_controller>();
    c->spec = vsplan::load_scenario(scenario_path);
    const vsplan::Model& model = c->spec.get_model();
    const int dof = model.dof();
    const vsplan::RowMat q = trajectory_csv ? vsplan::read_trajectory_csv(trajectory_csv, dof, model.tau())
                                            : vsplan::straight_trajectory(c->spec);
    vsplan::ControllerOptions co;
    co.alpha = c->spec.alpha;
    co.beta = c->spec.beta;
    co.P0 = c->spec.P0;
    // NaN: the scenario's (its lqg section, or the engine's defaults).
    const double gate = std::isnan(o.gate_probability) ? c->spec.gate_probability : o.gate_probability;
    if (!(gate > 0 && gate <= 1))
      throw std::invalid_argument("options.gate_probability: expected a probability in (0, 1] (or NaN: the "
                                  "scenario's), got " + std::to_string(o.gate_probability));
    co.gate_threshold = gate == 1.0 ? std::numeric_limits<double>::infinity() : vsplan::chi_square6_quantile(gate);
    const double abort = std::isnan(o.abort_deviation_rad) ? c->spec.abort_deviation : o.abort_deviation_rad;
    co.abort_deviation = abort > 0 ? abort : std::numeric_limits<double>::infinity();
    // The scenario's limits, or the engine's defaults where it gives none (MotionLimits::defaults,
    // as straight_trajectory): a controller on an arm always has limits.
    vsplan::MotionLimits given;
    given.max_joint_speed = c->spec.max_joint_speed;
    given.max_joint_accel = c->spec.max_joint_accel;
    const vsplan::MotionLimits limits = given.or_defaults(dof);
    co.max_joint_speed = o.max_joint_speed ? vsplan::Vec(Eigen::Map<const vsplan::Vec>(o.max_joint_speed, dof))
                                           : limits.max_joint_speed;
    co.max_joint_accel = o.max_joint_accel ? vsplan::Vec(Eigen::Map<const vsplan::Vec>(o.max_joint_accel, dof))
                                           : limits.max_joint_accel;
    if (o.check_limits != 0 && o.check_limits != 1)
      throw std::invalid_argument("options.check_limits: expected 1 (refuse, the default) or 0 (analysis), got " +
                                  std::to_string(o.check_limits));
    co.check_limits = o.check_limits == 1;
    c->controller = std::make_unique<vsplan::CaptureController>(model, q, co);
    return c.release();
  });
}

vsplan_controller* vsplan_controller_create(const char* scenario_path, const char* trajectory_csv) {
  return vsplan_controller_create_ex(scenario_path, trajectory_csv, nullptr);
}

void vsplan_controller_destroy(vsplan_controller* c) { delete c; }

int vsplan_controller_step(vsplan_controller* c, const double* z, double* u_out) {
  return guarded("vsplan_controller_step", -1, [&]() {
    need(c, "controller");
    need(u_out, "u_out");
    const vsplan::Vec& u = c->controller->step(z);
    for (Eigen::Index i = 0; i < u.size(); ++i) u_out[i] = u[i];
    return static_cast<int>(c->controller->last_flags());
  });
}

int vsplan_controller_reset(vsplan_controller* c) {
  return guarded("vsplan_controller_reset", -1, [&]() {
    need(c, "controller");
    c->controller->reset();
    return 0;
  });
}

int vsplan_controller_done(const vsplan_controller* c) {
  return guarded("vsplan_controller_done", -1, [&]() {
    need(c, "controller");
    return c->controller->done() ? 1 : 0;
  });
}

int vsplan_controller_aborted(const vsplan_controller* c) {
  return guarded("vsplan_controller_aborted", -1, [&]() {
    need(c, "controller");
    return c->controller->aborted() ? 1 : 0;
  });
}

int vsplan_controller_finished(const vsplan_controller* c) {
  return guarded("vsplan_controller_finished", -1, [&]() {
    need(c, "controller");
    return c->controller->finished() ? 1 : 0;
  });
}

long vsplan_controller_rejected(const vsplan_controller* c) {
  return guarded("vsplan_controller_rejected", -1L, [&]() {
    need(c, "controller");
    return c->controller->rejected();
  });
}

int vsplan_controller_dof(const vsplan_controller* c) {
  return guarded("vsplan_controller_dof", -1, [&]() {
    need(c, "controller");
    return c->controller->dof();
  });
}

int vsplan_controller_steps(const vsplan_controller* c) {
  return guarded("vsplan_controller_steps", -1, [&]() {
    need(c, "controller");
    return c->controller->steps();
  });
}

int vsplan_controller_t(const vsplan_controller* c) {
  return guarded("vsplan_controller_t", -1, [&]() {
    need(c, "controller");
    return c->controller->t();
  });
}

double vsplan_controller_period(const vsplan_controller* c) {
  return guarded("vsplan_controller_period", -1.0, [&]() {
    need(c, "controller");
    return c->controller->tau();
  });
}

int vsplan_controller_nominal(const vsplan_controller* c, int t, double* q_out) {
  return guarded("vsplan_controller_nominal", -1, [&]() {
    need(c, "controller");
    need(q_out, "q_out");
    const vsplan::RowMat& q = c->controller->nominal();
    if (t < 0 || t >= q.rows())
      throw std::invalid_argument("t: expected a step in [0, " + std::to_string(q.rows() - 1) + "], got " + std::to_string(t));
    for (Eigen::Index j = 0; j < q.cols(); ++j) q_out[j] = q(t, j);
    return 0;
  });
}

int vsplan_controller_estimate(const vsplan_controller* c, double* x_out) {
  return guarded("vsplan_controller_estimate", -1, [&]() {
    need(c, "controller");
    need(x_out, "x_out");
    const vsplan::Vec& x = c->controller->estimate();
    for (Eigen::Index j = 0; j < x.size(); ++j) x_out[j] = x[j];
    return 0;
  });
}

int vsplan_controller_target_offset(const vsplan_controller* c, double* d_out, double* believed_out) {
  return guarded("vsplan_controller_target_offset", -1, [&]() {
    need(c, "controller");
    need(d_out, "d_out");
    const vsplan::Vec6 d = c->controller->estimated_target_offset();
    for (int i = 0; i < 6; ++i) d_out[i] = d[i];
    if (believed_out) {
      const vsplan::Mat4 T = c->controller->believed_target();
      for (int r = 0; r < 4; ++r)
        for (int k = 0; k < 4; ++k) believed_out[4 * r + k] = T(r, k);
    }
    return 0;
  });
}

int vsplan_controller_measure(const vsplan_controller* c, const double* q, double* z_out) {
  return guarded("vsplan_controller_measure", -1, [&]() {
    need(c, "controller");
    need(q, "q");
    need(z_out, "z_out");
    const vsplan::Model& m = c->spec.get_model();
    const vsplan::Vec qv = Eigen::Map<const vsplan::Vec>(q, m.dof());
    const vsplan::Vec6 z = m.camera().measure(m.robot(), qv, m.target());
    for (int i = 0; i < 6; ++i) z_out[i] = z[i];
    return 0;
  });
}

int vsplan_controller_noise_std(const vsplan_controller* c, const double* q, double* std_out) {
  return guarded("vsplan_controller_noise_std", -1, [&]() {
    need(c, "controller");
    need(q, "q");
    need(std_out, "std_out");
    const vsplan::Model& m = c->spec.get_model();
    const vsplan::Vec qv = Eigen::Map<const vsplan::Vec>(q, m.dof());
    const vsplan::Mat6 N = m.camera().noise_cov(m.robot(), qv, m.target());
    for (int i = 0; i < 6; ++i) std_out[i] = std::sqrt(N(i, i));
    return 0;
  });
}

int vsplan_controller_tool_position(const vsplan_controller* c, const double* q, double* p_out) {
  return guarded("vsplan_controller_tool_position", -1, [&]() {
    need(c, "controller");
    need(q, "q");
    need(p_out, "p_out");
    const vsplan::Model& m = c->spec.get_model();
    const vsplan::Mat4 T = m.robot().fk(Eigen::Map<const vsplan::Vec>(q, m.dof()));
    for (int i = 0; i < 3; ++i) p_out[i] = T(i, 3);
    return 0;
  });
}

int vsplan_controller_box(const vsplan_controller* c, double* center_out, double* half_width_out) {
  return guarded("vsplan_controller_box", -1, [&]() {
    need(c, "controller");
    need(center_out, "center_out");
    need(half_width_out, "half_width_out");
    const vsplan::Mat4& T = c->spec.get_model().target();
    for (int i = 0; i < 3; ++i) {
      center_out[i] = T(i, 3);
      half_width_out[i] = c->spec.box_half_width[i];
    }
    return 0;
  });
}

int vsplan_controller_box_angles(const vsplan_controller* c, double* half_angle_out, double* orientation_out) {
  return guarded("vsplan_controller_box_angles", -1, [&]() {
    need(c, "controller");
    need(half_angle_out, "half_angle_out");
    need(orientation_out, "orientation_out");
    const vsplan::Mat3& O = c->spec.box_orientation;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) orientation_out[3 * i + j] = O(i, j);
    if (!c->spec.box_half_angle) {
      for (int i = 0; i < 3; ++i) half_angle_out[i] = 0.0;
      return 0;
    }
    for (int i = 0; i < 3; ++i) half_angle_out[i] = (*c->spec.box_half_angle)[i];
    return 1;
  });
}

int vsplan_controller_in_box(const vsplan_controller* c, const double* q) {
  return guarded("vsplan_controller_in_box", -1, [&]() {
    need(c, "controller");
    need(q, "q");
    const vsplan::Model& m = c->spec.get_model();
    const vsplan::Mat4 T = m.robot().fk(Eigen::Map<const vsplan::Vec>(q, m.dof()));
    return c->spec.box().contains(T) ? 1 : 0;
  });
}

}  // extern "C"
