// Scenario files in C++: a small, strict reader of the TOML subset that vsplan's scenario
// files use (python/vsplan/data/scenarios/paper.toml; the schema of python/vsplan/scenario.py),
// for hosts that embed the engine without Python (the C interface, vsplan_c.h).
//
// Subset: [table] headers, `key = value` with value a number, a "string", true/false or an
// array of numbers (may span lines), and # comments. Anything else is an error that names
// the file and the line. Keys are checked against the schema: an unknown section or key, a
// wrong type or a bad length is an error naming the dotted key.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "vsplan/camera.hpp"
#include "vsplan/common.hpp"

namespace vsplan {

/// A parsed TOML value of the subset.
using TomlValue = std::variant<double, std::string, bool, std::vector<double>>;
/// section -> key -> value; keys before any [section] go under "".
using TomlTables = std::map<std::string, std::map<std::string, TomlValue>>;

/// Parses the subset; throws std::invalid_argument("<source>:<line>: ...") on anything else.
VSPLAN_EXPORT TomlTables parse_toml_subset(const std::string& text, const std::string& source = "<string>");

/// What a controller needs from a scenario, in SI units (m, rad, s).
struct VSPLAN_EXPORT ScenarioSpec {
  std::string source;                 ///< the file it came from
  std::optional<Model> model;         ///< robot (tool applied), camera, target, noise, tau
  Vec q_start;                        ///< (dof) rad
  std::optional<Vec> q_goal;          ///< (dof) rad, when the target came from target.goal_deg
  Vec max_joint_speed;                ///< (dof) rad/s, or empty when not given
  Vec max_joint_accel;                ///< (dof) rad/s^2, or empty when not given
  double alpha = 1.0, beta = 1.0;     ///< LQR weights
  Mat P0;                             ///< dof x dof, rad^2
  Vec3 box_half_width = Vec3::Constant(0.0025);  ///< m
  std::uint64_t seed = 0;

  const Model& get_model() const { return *model; }
};

/// Reads a scenario file (as vsplan.scenario.load does, for the keys a controller uses):
/// robot.model | robot.urdf (+ base_link, tip_link, relative to the file), robot.tool_*,
/// camera.hand_eye_xyz_m / hand_eye_rpy_deg (R = Rz(yaw) Ry(pitch) Rx(roll)) and the noise
/// coefficients, target.goal_deg (target = fk(goal)) | target.xyz_m (+ rpy_deg), start.q_deg,
/// motion.tau_s, joint_noise_std_deg, max_joint_speed_deg_s, max_joint_accel_deg_s2, tolerance.half_width_mm,
/// lqg.alpha / beta / p0_std_deg. Throws std::invalid_argument naming the file and the key.
VSPLAN_EXPORT ScenarioSpec load_scenario(const std::string& path);
/// The same from text; relative URDF paths are taken from base_dir.
VSPLAN_EXPORT ScenarioSpec parse_scenario(const std::string& text, const std::string& source = "<string>",
                                          const std::string& base_dir = ".");

/// The goal configuration of a scenario: q_goal when given, else inverse kinematics of the
/// capture pose from q_start. Throws std::invalid_argument if IK does not converge.
VSPLAN_EXPORT Vec scenario_goal(const ScenarioSpec& spec);

/// Every "section.key" the reader accepts (the schema of python/vsplan/scenario.py).
VSPLAN_EXPORT std::vector<std::string> scenario_keys();

/// The straight joint path q_start -> goal, time-parameterised at tau under the scenario's
/// speed and acceleration limits (20 deg/s and 60 deg/s^2 when not given, the planner's defaults).
VSPLAN_EXPORT RowMat straight_trajectory(const ScenarioSpec& spec);

/// A trajectory CSV as vsplan writes it (header t_s,q1_rad,...; or dof columns of rad without
/// a time column) -> (l+1) x dof. A time column must step by tau. Throws
/// std::invalid_argument naming the file and the line.
VSPLAN_EXPORT RowMat read_trajectory_csv(const std::string& path, int dof, double tau);

}  // namespace vsplan
