/* The C interface of vsplan: an online capture controller for hosts that cannot use C++.
 *
 * Build a controller from a scenario file (the TOML of vsplan's scenarios) and optionally a
 * trajectory CSV (as `vsplan plan` writes it); without one, the straight joint path from the
 * start to the goal, time-parameterised under the scenario's speed limits. Then, once per
 * control period, vsplan_controller_step with the camera's measured pose6 of the target
 * (6 doubles: c_t_o in m, theta-u in rad; NULL when the camera has none) returns the joint
 * velocity command (dof doubles, rad/s). See CaptureController in controller.hpp.
 *
 * No C++ exception crosses this interface. A function that fails returns NULL or a negative
 * value and leaves a message for vsplan_last_error() (per thread). Every pointer argument
 * may be NULL; that is an error, never a crash. */
#ifndef VSPLAN_C_H
#define VSPLAN_C_H

#include "vsplan/export.hpp"

#ifdef __cplusplus
extern "C" {
#endif

/** An opaque controller. */
typedef struct vsplan_controller vsplan_controller;

/** Bits returned by vsplan_controller_step (the StepFlag values of controller.hpp). */
enum {
  VSPLAN_STEP_MEASUREMENT_USED = 1,
  VSPLAN_STEP_MEASUREMENT_MISSING = 2,
  VSPLAN_STEP_MEASUREMENT_REJECTED = 4,
  VSPLAN_STEP_MEASUREMENT_INVALID = 8,
  VSPLAN_STEP_LIMITED = 16,
  VSPLAN_STEP_DONE = 32,
  VSPLAN_STEP_ABORTED = 64,
  VSPLAN_STEP_AFTER_END = 128,
  VSPLAN_STEP_NO_UPDATE = 256,
  VSPLAN_STEP_NOT_VISIBLE = 512
};

/** Settings beyond the scenario's; start from vsplan_controller_options_default(). */
typedef struct vsplan_controller_options {
  double gate_probability;     /**< gate = chi-square(6) quantile of this; 1.0 = no gate; NaN (the default) =
                                    the scenario's lqg.gate_probability (0.999 when it gives none) */
  double abort_deviation_rad;  /**< abort beyond this estimated deviation, rad; <= 0 = never; NaN (the
                                    default) = the scenario's lqg.abort_deviation_deg (0.1 rad when none) */
  const double* max_joint_speed;     /**< dof joint speed limits of the command, rad/s, or NULL (default:
                                    the scenario's motion.max_joint_speed_deg_s, or 20 deg/s) */
  const double* max_joint_accel;     /**< dof joint acceleration limits, rad/s^2, or NULL (default: the
                                    scenario's motion.max_joint_accel_deg_s2, or 60 deg/s^2) */
  int check_limits;            /**< 1 (default): refuse a trajectory outside the joint limits or faster
                                    than these limits (the message names the row, the joint and the
                                    limit); 0: accept it, for analysis only */
} vsplan_controller_options;

/** The library version, e.g. "0.1.0". */
VSPLAN_EXPORT const char* vsplan_version(void);
/** The message of the last failure in this thread ("" if none). Valid until the next call
 *  into vsplan from this thread. */
VSPLAN_EXPORT const char* vsplan_last_error(void);

/** Every "section.key" the scenario reader accepts, comma-separated. */
VSPLAN_EXPORT const char* vsplan_scenario_keys(void);

/** The defaults of vsplan_controller_options. */
VSPLAN_EXPORT vsplan_controller_options vsplan_controller_options_default(void);

/** A controller from a scenario file and an optional trajectory CSV (NULL: the straight
 *  path), its commands limited to the scenario's joint speed and acceleration limits (20
 *  deg/s and 60 deg/s^2 where it gives none, as the planner); a trajectory
 *  outside the joint limits or faster than those is refused. Returns NULL on failure (see
 *  vsplan_last_error). */
VSPLAN_EXPORT vsplan_controller* vsplan_controller_create(const char* scenario_path, const char* trajectory_csv);
/** The same with options (NULL: the defaults). */
VSPLAN_EXPORT vsplan_controller* vsplan_controller_create_ex(const char* scenario_path, const char* trajectory_csv,
                                                             const vsplan_controller_options* options);
/** Frees the controller; NULL is ignored. */
VSPLAN_EXPORT void vsplan_controller_destroy(vsplan_controller* c);

/** One control period: z = 6 doubles or NULL (predict only); writes dof doubles to u_out.
 *  Returns the step's flags (>= 0), or -1 on error. A measurement with a non-finite entry is
 *  rejected and counted (flag VSPLAN_STEP_MEASUREMENT_INVALID). After done or abort: zeros
 *  and VSPLAN_STEP_AFTER_END. */
VSPLAN_EXPORT int vsplan_controller_step(vsplan_controller* c, const double* z, double* u_out);
/** Back to the start of the trajectory. 0, or -1 on error. */
VSPLAN_EXPORT int vsplan_controller_reset(vsplan_controller* c);

/** 1 when the trajectory has ended, 0 if not, -1 on error. */
VSPLAN_EXPORT int vsplan_controller_done(const vsplan_controller* c);
/** 1 when aborted (estimated deviation beyond the bound), 0 if not, -1 on error. After an
    abort, keep stepping and sending the commands until vsplan_controller_finished: they bring
    the arm to rest within the acceleration limit. */
VSPLAN_EXPORT int vsplan_controller_aborted(const vsplan_controller* c);
/** 1 when there is nothing more to send (done, or aborted and ramped down to zero), 0 if
    not, -1 on error. */
VSPLAN_EXPORT int vsplan_controller_finished(const vsplan_controller* c);
/** Measurements rejected so far (gate or invalid), or -1 on error. */
VSPLAN_EXPORT long vsplan_controller_rejected(const vsplan_controller* c);
/** Joints, or -1. */
VSPLAN_EXPORT int vsplan_controller_dof(const vsplan_controller* c);
/** l, the steps of the trajectory, or -1. */
VSPLAN_EXPORT int vsplan_controller_steps(const vsplan_controller* c);
/** Steps taken so far, or -1. */
VSPLAN_EXPORT int vsplan_controller_t(const vsplan_controller* c);
/** The control period tau in s, or -1. */
VSPLAN_EXPORT double vsplan_controller_period(const vsplan_controller* c);

/** The nominal joint state at step t (0..l) into q_out (dof doubles, rad). 0 or -1. */
VSPLAN_EXPORT int vsplan_controller_nominal(const vsplan_controller* c, int t, double* q_out);
/** The estimated deviation from the nominal (dof doubles, rad). 0 or -1. */
VSPLAN_EXPORT int vsplan_controller_estimate(const vsplan_controller* c, double* x_out);
/** The estimated error of the target's pose (6 doubles: m, m, m and a rotation vector in rad, in
 *  the target frame; docs/method.md s.12) when the scenario gives [target] prior_std_mm /
 *  prior_std_deg, zeros otherwise; and the target as now believed, bTo T(d), row-major into
 *  believed_out (16 doubles; may be NULL). 0 or -1. */
VSPLAN_EXPORT int vsplan_controller_target_offset(const vsplan_controller* c, double* d_out, double* believed_out);
/** The scenario's noise-free measurement h(q) (6 doubles) at joints q (dof), for a host's
 *  simulation or checks. 0, or -1 (also when the target is not in front of the camera). */
VSPLAN_EXPORT int vsplan_controller_measure(const vsplan_controller* c, const double* q, double* z_out);
/** The measurement noise stds at q (6 doubles: m, m, m, rad, rad, rad). 0 or -1. */
VSPLAN_EXPORT int vsplan_controller_noise_std(const vsplan_controller* c, const double* q, double* std_out);
/** The tool position at q (3 doubles, m) and the tolerance box: centre (3) and half widths (3). 0 or -1. */
VSPLAN_EXPORT int vsplan_controller_tool_position(const vsplan_controller* c, const double* q, double* p_out);
VSPLAN_EXPORT int vsplan_controller_box(const vsplan_controller* c, double* center_out, double* half_width_out);
/** The box's rotation-error limits (tolerance.half_angle_deg, 3 doubles, rad) and the frame they are
 *  about (9 doubles, row-major rotation). 1 when the box has angle limits, 0 when it limits the position
 *  only (half_angle_out zeros), -1 on error. */
VSPLAN_EXPORT int vsplan_controller_box_angles(const vsplan_controller* c, double* half_angle_out, double* orientation_out);
/** The success test at joints q (dof doubles, rad): 1 when the tool pose is in the box (position and,
 *  with angle limits, rotation error), 0 when not, -1 on error. */
VSPLAN_EXPORT int vsplan_controller_in_box(const vsplan_controller* c, const double* q);

#ifdef __cplusplus
}
#endif

#endif /* VSPLAN_C_H */
