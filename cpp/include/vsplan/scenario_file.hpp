// Scenario files: the one reader of vsplan's scenario TOML, used by the Python front end
// (vsplan.scenario, through the bindings) and by the C interface (vsplan_c.h) alike, so both
// give the same verdict on the same file.
//
// Keys, types, lengths, ranges and defaults come from the schema data file
// (python/vsplan/data/scenario_schema.toml, embedded at build time; its header says how to add
// a key). Every error is a std::invalid_argument whose message names the file, the line where
// there is one, and the dotted key: "paper.toml:42: motion.tau: unknown key (did you mean
// 'motion.tau_s'?)".
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/robot.hpp"
#include "vsplan/tracker.hpp"

namespace vsplan {

/// One validated value, in file units: bool, int, float, str, vec (numbers), matrix (rows of
/// numbers) or table (string values).
using ScenarioValue = std::variant<bool, std::int64_t, double, std::string, std::vector<double>,
                                   std::vector<std::vector<double>>, std::map<std::string, std::string>>;

/// A scenario file checked against the schema, with the defaults filled in.
struct VSPLAN_EXPORT ScenarioTable {
  std::string source;                           ///< the file (or name) it came from, for messages
  std::map<std::string, ScenarioValue> values;  ///< "section.key" -> value (given or default)
  std::map<std::string, int> lines;             ///< "section.key" -> line in the file, for given keys

  bool has(const std::string& key) const { return values.count(key) > 0; }
  /// Typed access; throws std::invalid_argument naming the key when absent or of another type.
  double number(const std::string& key) const;  ///< an int or float key
  std::int64_t integer(const std::string& key) const;
  const std::string& str(const std::string& key) const;
  const std::vector<double>& vec(const std::string& key) const;
  const std::vector<std::vector<double>>& matrix(const std::string& key) const;
  /// An error about `key`: "<source>:<line>: <key>: <what>" (no line for a key not in the file).
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
};

/// The schema file's text (embedded at build time).
VSPLAN_EXPORT const std::string& scenario_schema();
/// Every "section.key" of the schema, in the schema's order.
VSPLAN_EXPORT std::vector<std::string> scenario_keys();

/// Parses TOML text (toml++) and checks it against the schema: unknown sections and keys (with
/// the closest known one suggested), types, fixed lengths, ranges, choices, required keys.
/// `with_lines = false` leaves line numbers out of the messages (text that was generated).
VSPLAN_EXPORT ScenarioTable read_scenario_table(const std::string& text, const std::string& source = "<string>",
                                                bool with_lines = true);
/// The same from a file: only a regular file of at most 1 MiB is read.
VSPLAN_EXPORT ScenarioTable load_scenario_table(const std::string& path);

/// The folder of vsplan's shipped data (models/, scenario_schema.toml): $VSPLAN_DATA_DIR, else
/// beside libvsplan (../data in the Python package, ../share/vsplan in an SDK install); "" if
/// none is found.
VSPLAN_EXPORT std::string default_data_dir();
/// Every shipped robot model: the DH models compiled in (model_names) and the URDF models
/// described by <data_dir>/models/<name>.toml (urdf, base_link, tip_link), sorted.
VSPLAN_EXPORT std::vector<std::string> shipped_model_names(const std::string& data_dir = default_data_dir());
/// The URDF file behind a shipped URDF model; throws std::invalid_argument naming the URDF models.
VSPLAN_EXPORT std::string shipped_model_urdf(const std::string& name, const std::string& data_dir = default_data_dir());
/// A shipped model by name; throws std::invalid_argument naming the known ones.
VSPLAN_EXPORT Robot load_shipped_model(const std::string& name, const std::string& data_dir = default_data_dir());

/// The arm of a scenario, its tool applied: robot.model (a shipped model) or robot.urdf with
/// base_link and tip_link (a relative path is taken from base_dir). `urdf_xml`: the URDF text
/// of robot.urdf when that is a .xacro file the caller expanded (the Python front end does,
/// with robot.xacro_args and robot.package_path); without it a .xacro file is an error.
VSPLAN_EXPORT Robot scenario_robot(const ScenarioTable& table, const std::string& base_dir = ".",
                                   const std::string& data_dir = default_data_dir(),
                                   const std::optional<std::string>& urdf_xml = std::nullopt);

/// What a scenario says, in SI units (m, rad, s).
struct VSPLAN_EXPORT ScenarioSpec {
  std::string source;                 ///< the file it came from
  std::optional<Model> model;         ///< robot (tool applied), camera, target, noise, tau
  Vec q_start;                        ///< (dof) rad
  std::optional<Vec> q_goal;          ///< (dof) rad, when the target came from target.goal_deg
  Mat4 tool = Mat4::Identity();       ///< flange -> tool (robot.tool_*)
  Mat4 hand_eye = Mat4::Identity();   ///< eTc, tool frame -> camera
  Mat4 target = Mat4::Identity();     ///< bTo
  CameraNoise noise;                  ///< the camera noise coefficients
  Vec joint_noise_std;                ///< (dof) rad
  Actuator actuator;                  ///< motion.actuator and motion.servo_time_constant_s (docs/method.md s.20)
  double hold_s = -1.0;               ///< planner.hold_s, s (negative: not given, from the actuator)
  double tau = 0.05;                  ///< control period, s
  Vec max_joint_speed;                ///< (dof) rad/s, or empty when not given
  Vec max_joint_accel;                ///< (dof) rad/s^2, or empty when not given
  double alpha = 1.0, beta = 1.0;     ///< LQR weights
  double gate_probability = kDefaultGateProbability;   ///< the tracker's gate (lqg.gate_probability)
  double abort_deviation = kDefaultAbortDeviation;     ///< rad (lqg.abort_deviation_deg)
  Mat P0;                             ///< dof x dof, rad^2
  /// The target prior's stds [m, m, m, rad, rad, rad] (docs/method.md s.12; zero: known).
  Vec6 target_prior_std = Vec6::Zero();
  /// target.offset_mm / offset_deg: the true target is target @ T(offset) in simulation; none:
  /// drawn from the prior.
  std::optional<Vec6> target_offset;
  Vec3 box_half_width = Vec3::Constant(0.0025);  ///< m
  /// rad (tolerance.half_angle_deg); none: the box limits the position only.
  std::optional<Vec3> box_half_angle;
  /// The orientation the tool must reach, the axes of the rotation error: the target's rotation,
  /// or tolerance.rpy_deg.
  Mat3 box_orientation = Mat3::Identity();
  std::uint64_t seed = 0;

  const Model& get_model() const { return *model; }
  /// The tolerance box: centred on the target position, half widths, and the angle limits
  /// about box_orientation when given (docs/method.md s.11).
  ToleranceBox box() const { return ToleranceBox(target.topRightCorner<3, 1>(), box_half_width, box_half_angle, box_orientation); }
};

/// The checks that need the arm (lengths of dof vectors, joint limits, exactly one target, the
/// target in front of the camera, P0) and the values in SI units.
VSPLAN_EXPORT ScenarioSpec scenario_spec(const ScenarioTable& table, const Robot& robot);

/// Reads a scenario file: load_scenario_table, scenario_robot (relative to the file),
/// scenario_spec. Throws std::invalid_argument naming the file and the key.
VSPLAN_EXPORT ScenarioSpec load_scenario(const std::string& path);
/// The same from text; relative URDF paths are taken from base_dir.
VSPLAN_EXPORT ScenarioSpec parse_scenario(const std::string& text, const std::string& source = "<string>",
                                          const std::string& base_dir = ".");

/// The goal configuration of a scenario: q_goal when given, else inverse kinematics of the
/// capture pose from q_start. Throws std::invalid_argument if IK does not converge.
VSPLAN_EXPORT Vec scenario_goal(const ScenarioSpec& spec);

/// The straight joint path q_start -> goal, time-parameterised at tau under the scenario's
/// speed and acceleration limits (MotionLimits::defaults where not given).
VSPLAN_EXPORT RowMat straight_trajectory(const ScenarioSpec& spec);

/// Rotation from roll, pitch, yaw (rad) about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll).
VSPLAN_EXPORT Mat3 rpy_to_matrix(const Vec3& rpy);
/// Homogeneous transform from a translation (m) and roll, pitch, yaw (rad).
VSPLAN_EXPORT Mat4 xyz_rpy_transform(const Vec3& xyz, const Vec3& rpy);

/// A trajectory CSV as vsplan writes it (a header t_s,q1_rad,...; or dof columns of rad, with
/// or without a time column, no header) -> (l+1) x dof. A header is a first row none of whose
/// cells is a number; a UTF-8 byte-order mark is skipped. A time column must step by tau.
/// Only a regular file of at most 64 MiB is read. Throws std::invalid_argument naming the file
/// and the line.
VSPLAN_EXPORT RowMat read_trajectory_csv(const std::string& path, int dof, double tau);

}  // namespace vsplan
