// Serial kinematic chains: built with KDL from a DH table or from a URDF file
// (parsed with urdfdom), evaluated by an allocation-free recursion of our own
// so that forward kinematics and the Jacobian are thread-safe and fast.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vsplan/common.hpp"

namespace vsplan {

enum class JointType { Revolute, Prismatic };

/// Result of inverse kinematics.
struct IKResult {
  Vec q;                       ///< joint configuration, (dof), rad or m
  bool success = false;        ///< the whole pose: position_error and orientation_error <= tolerance, inside the limits
  bool position_reached = false;  ///< position_error <= tolerance inside the limits (orientation as close as found)
  double position_error = 0;   ///< |p(q) - p_target|, m
  double orientation_error = 0;///< angle of R(q)^T R_target, rad
  Vec3 orientation_residual = Vec3::Zero();  ///< rotation vector of R_target R(q)^T, base frame, rad
  std::string message;         ///< what was not reached, in words; empty on success
  int iterations = 0;          ///< LMA iterations summed over all restarts
  int restarts = 0;            ///< random restarts used (0 = the seed converged)
};

/// One row of a DH table, in SI units.
struct DHRow {
  double a = 0, alpha = 0, d = 0, offset = 0;
  JointType type = JointType::Revolute;
};

/// A serial chain from a base frame to a tool frame. Immutable once built;
/// copies share the same kinematic data. All methods are const and thread-safe.
class VSPLAN_EXPORT Robot {
 public:
  /// Standard DH: T_i = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) for a revolute joint;
  /// for a prismatic joint T_i = Rz(offset_i) Tz(q_i + d_i) Tx(a_i) Rx(alpha_i).
  /// modified = true uses Craig's convention: T_i = Rx(alpha_i) Tx(a_i) Rz(q_i + offset_i) Tz(d_i),
  /// the row holding alpha_{i-1} and a_{i-1}.
  /// \param tool fixed 4x4 transform appended after the last joint (identity if empty).
  /// \param joint_limits (dof x 2) [lower, upper]; default [-pi, pi] (revolute), [-1, 1] m (prismatic).
  static Robot from_dh(const std::vector<DHRow>& rows, bool modified = false,
                       const std::optional<Mat4>& tool = std::nullopt,
                       const std::optional<Mat>& joint_limits = std::nullopt,
                       const std::string& name = "dh");

  /// A chain from base_link to tip_link of a URDF file. Joint limits come from the URDF
  /// (continuous joints get [-2 pi, 2 pi]). Errors name the file, the line where known,
  /// and the links that exist.
  static Robot from_urdf(const std::string& path, const std::string& base_link,
                         const std::string& tip_link, const std::optional<Mat4>& tool = std::nullopt);
  /// The same from URDF text; `source` names it in error messages.
  static Robot from_urdf_string(const std::string& xml, const std::string& base_link,
                                const std::string& tip_link, const std::optional<Mat4>& tool = std::nullopt,
                                const std::string& source = "<string>");

  int dof() const;
  const std::string& name() const;
  /// (dof x 2) lower and upper joint limits, rad or m.
  const Mat& joint_limits() const;
  /// (dof) the joint speed limits the robot description gives (URDF `<limit velocity=...>`),
  /// rad/s or m/s; empty when it gives none for some joint (DH chains; a URDF joint without a
  /// positive velocity, which URDF writers use for "not given"). The online controllers fall
  /// back to these when their settings name no limit (issue 26).
  const Vec& joint_speed_limits() const;
  const std::vector<JointType>& joint_types() const;
  const std::vector<std::string>& joint_names() const;
  /// The fixed tool transform appended after the last joint.
  const Mat4& tool() const;
  /// A copy of this robot with another tool transform.
  Robot with_tool(const Mat4& tool) const;
  /// A copy with other joint limits, (dof x 2).
  Robot with_joint_limits(const Mat& limits) const;

  /// The robot as text from which from_recipe rebuilds it bit for bit: how it was built (the
  /// DH rows, or the URDF text and its links, every number as a hexadecimal float), its tool
  /// and its joint limits. For shipping a robot to another process (pickle).
  std::string recipe() const;
  /// The robot recipe() describes; throws std::invalid_argument("recipe: ...") on other text.
  static Robot from_recipe(const std::string& recipe);

  /// Base -> tool transform. Checks q (length dof, finite).
  Mat4 fk(const Eigen::Ref<const Vec>& q) const;
  /// Geometric Jacobian (6 x dof) in the base frame at the tool point, rows [v; w].
  Mat jacobian(const Eigen::Ref<const Vec>& q) const;
  /// Hot path: both at once, no checks, no heap allocation up to 16 joints (thread-safe).
  /// \warning q must have length dof and J must be 6 x dof; neither is checked.
  void fk_jacobian(const Eigen::Ref<const Vec>& q, Mat4& T, Eigen::Ref<Mat> J) const;
  /// Base-frame pose of each joint's frame at q: dof transforms, joint i's frame placed by
  /// q_1..q_i (its own motion included). Its z axis is the joint's axis (unit, in the URDF's
  /// sense: positive q turns right-handed about it or slides along it) and its origin lies on
  /// the axis. fk(q) = joint_frames(q).back() * flange_from_last_joint() * tool().
  std::vector<Mat4> joint_frames(const Eigen::Ref<const Vec>& q) const;
  /// The fixed transform from the last joint's frame (see joint_frames) to the flange.
  Mat4 flange_from_last_joint() const;
  /// Hot path: the tool pose only, no checks, no heap allocation.
  void fk_unchecked(const Eigen::Ref<const Vec>& q, Mat4& T) const;

  /// Inverse kinematics of the full pose T (base -> tool) with KDL's Levenberg-Marquardt
  /// solver from q_seed, then from seeded random restarts inside the joint limits.
  /// A solution is wrapped by 2 pi into the limits where a revolute joint allows it.
  /// An arm with fewer than 6 joints reaches the position first and the orientation as far as
  /// it can (the least orientation error over the restarts; all restarts are run unless the
  /// whole pose is reached): position_reached, orientation_error and message say what it got.
  IKResult ik(const Mat4& T, const Eigen::Ref<const Vec>& q_seed, std::uint64_t seed = 0,
              int max_restarts = 50, double tolerance = 1e-7) const;

  /// True when q lies inside the joint limits (inclusive, with slack tol).
  bool within_limits(const Eigen::Ref<const Vec>& q, double tol = 1e-12) const;
  /// Throws std::invalid_argument naming `name` unless q has length dof and is finite.
  void check_q(const Eigen::Ref<const Vec>& q, const std::string& name = "q") const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  explicit Robot(std::shared_ptr<const Impl> impl);
  std::shared_ptr<const Impl> impl_;
};

/// One link of a URDF file and the joint above it (empty for the root link).
struct UrdfLink {
  std::string name;        ///< the link
  std::string parent;      ///< its parent link, "" for the root
  std::string joint;       ///< the joint from parent to this link, "" for the root
  std::string joint_type;  ///< "revolute", "continuous", "prismatic", "fixed", "floating", "planar"; "" for the root
  /// Why Robot::from_urdf_string refuses a chain through the joint above ("joint 'j' line 12 is
  /// floating ..."), "" when it can model it: floating and planar joints, mimic joints, a zero or
  /// non-finite axis, limits with lower > upper.
  std::string problem;
};
/// The links of a URDF document, depth first from the root (children in file order), without
/// recursion whatever the depth. A document that is not a tree (a link that is the child of two
/// joints, a closed loop) is refused as by Robot::from_urdf_string, naming `source` and the line.
VSPLAN_EXPORT std::vector<UrdfLink> urdf_links(const std::string& xml, const std::string& source = "<string>");

/// Names of the robot models compiled into the library ("puma560", "ur10", "ur5", ...).
VSPLAN_EXPORT std::vector<std::string> model_names();
/// A compiled-in model by name; throws std::invalid_argument listing the names otherwise.
VSPLAN_EXPORT Robot load_model(const std::string& name);

}  // namespace vsplan
