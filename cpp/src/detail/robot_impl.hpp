// Robot::Impl, the compiled chain behind a Robot (robot.cpp, robot_urdf.cpp, robot_ik.cpp), and
// the helpers that build one. Private to the engine's sources.
#pragma once

#include "vsplan/robot.hpp"

#include "pose6.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>
#include <kdl/chain.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>

namespace vsplan {

namespace detail {

inline KDL::Frame to_kdl(const Mat4& T) {
  KDL::Rotation R(T(0, 0), T(0, 1), T(0, 2), T(1, 0), T(1, 1), T(1, 2), T(2, 0), T(2, 1), T(2, 2));
  return KDL::Frame(R, KDL::Vector(T(0, 3), T(1, 3), T(2, 3)));
}

}  // namespace detail

using detail::to_kdl;

// The chain in the form our recursion evaluates:
//   T(q) = Pre_1 M_1(q_1) Pre_2 M_2(q_2) ... Pre_n M_n(q_n) Tail Tool,
// every joint turned so that it moves about (or along) the z axis of its own frame:
// M_i = Rz(q_i) or Tz(q_i). R Rz(q) then costs two column updates instead of a 3x3 product.
struct Robot::Impl {
  static constexpr int kStackJoints = 16;  // fk_jacobian allocates nothing up to this many joints

  struct Rigid {
    Mat3 R = Mat3::Identity();
    Vec3 p = Vec3::Zero();
    Rigid operator*(const Rigid& o) const { return Rigid{R * o.R, R * o.p + p}; }
    Rigid inverse() const { return Rigid{R.transpose(), -(R.transpose() * p)}; }
  };

  std::string name;
  std::string source;               // how it was built, for Robot::recipe (tool and limits apart)
  KDL::Chain chain;                 // includes the tool as a last fixed segment
  std::vector<JointType> types;
  std::vector<std::string> joint_names;
  std::vector<Rigid> pre;           // dof entries: previous joint's moving frame -> joint i's frame
  // pre[i].R's structure, for evaluate(): -1 = general, 0/1/2 = a rotation about that axis
  // alone (DH chains and most URDF origins), 3 = the identity.
  std::vector<int> pre_axis;
  Rigid tail;                       // last joint's moving frame -> flange
  Rigid tail_tool;                  // tail * tool, what evaluate() applies
  Mat4 tool = Mat4::Identity();
  Mat limits;
  Vec speed_limits;                 // from the description (URDF velocity); empty when not every joint has one

  static Rigid from_kdl(const KDL::Frame& f) {
    Rigid r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r.R(i, j) = f.M(i, j);
      r.p[i] = f.p(i);
    }
    return r;
  }

  void set_tool(const Mat4& T) {
    tool = T;
    tail_tool = tail * Rigid{T.topLeftCorner<3, 3>(), T.block<3, 1>(0, 3)};
  }

  // A rotation whose z column is the unit vector along a, built column by column so that it is
  // orthonormal to rounding whatever a is. (Rotating z onto a by the shortest arc, as
  // Quaternion::FromTwoVectors does, loses half the digits when a is nearly -z: 1 + cos of an
  // angle near pi cancels, and a joint origin rolled by 3.14159 gave matrices 3e-5 off a
  // rotation.) x is the parent frame's x axis made orthogonal to a (y's where x is nearly along
  // a), so a = z gives the identity and a = -z gives diag(1, -1, -1).
  static Mat3 frame_with_z(const Vec3& a) {
    const Vec3 z = a.normalized();
    const Vec3 ref = std::abs(z.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    const Vec3 x = (ref - ref.dot(z) * z).normalized();
    Mat3 R;
    R.col(0) = x;
    R.col(1) = z.cross(x);
    R.col(2) = z;
    return R;
  }

  // Builds pre/tail from the KDL chain (without the tool segment).
  void compile(const KDL::Chain& c);

  // 3 when R is the identity, k when R is a rotation about axis k alone (row and column k are
  // the unit vector e_k), -1 otherwise; exact comparisons, so evaluate() does the same
  // arithmetic on the nonzero entries either way.
  static int principal_axis(const Mat3& R) {
    if (R == Mat3::Identity()) return 3;
    for (int k = 0; k < 3; ++k) {
      bool alone = R(k, k) == 1.0;
      for (int j = 0; j < 3; ++j)
        if (j != k) alone = alone && R(k, j) == 0.0 && R(j, k) == 0.0;
      if (alone) return k;
    }
    return -1;
  }

  // Gauss-Newton refinement of an IK solution on the exact pose error. KDL's LMA measures the
  // rotation error with Rotation::GetRot, which returns zero for any rotation whose matrix is
  // symmetric to 1e-6 (KDL::epsilon), so it stalls at orientation errors of 1e-8..1e-6 rad;
  // here the error is the angle-axis vector of R_target R(q)^T, accurate to machine precision.
  // Steps are accepted only while they reduce the error. Returns the iterations used.
  int polish(const Mat4& target, Vec& q) const;

  // For arms that cannot set all six pose coordinates: the position as the first task and the
  // orientation, as far as the arm allows, in the null space of the position (Gauss-Newton on
  // the orientation error restricted to motions that keep the position). A step is accepted
  // while it lowers the position error, or leaves it below 1e-12 m and lowers the orientation
  // error. Returns the iterations used.
  int polish_position_first(const Mat4& target, Vec& q) const;

  // R <- R pre.R for a joint's fixed rotation, by its structure (pre_axis).
  static void turn_by(Mat3& R, const Mat3& pre_R, int axis) {
    if (axis < 0) {
      R = R * pre_R;
    } else if (axis < 3) {
      // R Rk: columns a and b turn in their plane, column k stays.
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const double c = pre_R(a, a), s = pre_R(b, a);
      const Vec3 ca = R.col(a);
      R.col(a) = c * ca + s * R.col(b);
      R.col(b) = c * R.col(b) - s * ca;
    }
  }

  // T = base -> tool; J (6 x dof, rows [v; w]) when not null; frames[i] = base -> joint i's
  // frame after its motion, when not null (dof entries). No heap allocation.
  template <class Jac>
  void evaluate(const Eigen::Ref<const Vec>& q, Mat4& T, Jac* J, Mat4* frames = nullptr) const;  // robot.cpp
};

namespace detail {

/// The default joint limits: +-pi rad for a revolute joint, +-1 m for a prismatic one.
Mat default_limits(const std::vector<JointType>& types);
/// Throws std::invalid_argument naming `name` unless L is dof x 2 with lower <= upper.
void check_limits(const Mat& L, int dof, const std::string& name);
/// Compiles `joints` into impl, appends the tool (checked), and returns impl.
std::shared_ptr<Robot::Impl> finish(std::shared_ptr<Robot::Impl> impl, const KDL::Chain& joints,
                                    const std::optional<Mat4>& tool);

}  // namespace detail
}  // namespace vsplan
