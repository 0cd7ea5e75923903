// A robot: its chain, joint limits and tool; forward kinematics and the Jacobian (docs/method.md
// s.1); DH parameters; the recipe that rebuilds it (vsplan/robot.hpp).
#include "detail/robot_impl.hpp"
#include "vsplan/robot.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <sstream>

namespace vsplan {

using detail::check_limits;
using detail::default_limits;
using detail::finish;
using detail::to_kdl;

Robot::Robot(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

Mat detail::default_limits(const std::vector<JointType>& types) {
  Mat L(types.size(), 2);
  for (size_t i = 0; i < types.size(); ++i) {
    if (types[i] == JointType::Revolute)
      L.row(i) << -M_PI, M_PI;
    else
      L.row(i) << -1.0, 1.0;
  }
  return L;
}

void detail::check_limits(const Mat& L, int dof, const std::string& name) {
  check::matrix(L, dof, 2, name);
  for (int i = 0; i < dof; ++i)
    if (!(L(i, 0) <= L(i, 1)))
      throw std::invalid_argument(name + ": expected lower <= upper in every row, got row " + std::to_string(i) +
                                  " = [" + std::to_string(L(i, 0)) + ", " + std::to_string(L(i, 1)) + "]");
}

std::shared_ptr<Robot::Impl> detail::finish(std::shared_ptr<Robot::Impl> impl, const KDL::Chain& joints,
                                    const std::optional<Mat4>& tool) {
  impl->compile(joints);
  if (impl->pre.empty()) throw std::invalid_argument("robot: expected at least one movable joint, got none");
  impl->chain = joints;
  if (tool) {
    check::transform(*tool, "tool");
    impl->set_tool(*tool);
  }
  impl->chain.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::None), to_kdl(impl->tool)));
  return impl;
}

Robot Robot::from_dh(const std::vector<DHRow>& rows, bool modified, const std::optional<Mat4>& tool,
                     const std::optional<Mat>& joint_limits, const std::string& name) {
  if (rows.empty()) throw std::invalid_argument("dh: expected at least one row, got none");
  KDL::Chain chain;
  std::vector<JointType> types;
  for (size_t i = 0; i < rows.size(); ++i) {
    const DHRow& r = rows[i];
    for (double v : {r.a, r.alpha, r.d, r.offset})
      if (!std::isfinite(v)) throw std::invalid_argument("dh: expected finite values, got a non-finite one in row " + std::to_string(i));
    const bool prismatic = r.type == JointType::Prismatic;
    types.push_back(r.type);
    const std::string jn = "joint" + std::to_string(i + 1);
    if (!modified) {
      // Rz(q + offset) Tz(d) Tx(a) Rx(alpha); prismatic: Rz(offset) Tz(q + d) Tx(a) Rx(alpha).
      if (!prismatic) {
        chain.addSegment(KDL::Segment(jn, KDL::Joint(jn, KDL::Joint::RotZ), KDL::Frame::DH(r.a, r.alpha, r.d, r.offset)));
      } else {
        chain.addSegment(KDL::Segment(jn, KDL::Joint(jn, KDL::Joint::TransZ), KDL::Frame::DH(r.a, r.alpha, r.d, r.offset)));
      }
    } else {
      // Rx(alpha) Tx(a) Rz(q + offset) Tz(d); prismatic: Rx(alpha) Tx(a) Rz(offset) Tz(q + d).
      KDL::Frame pre = KDL::Frame(KDL::Rotation::RotX(r.alpha)) * KDL::Frame(KDL::Vector(r.a, 0, 0));
      chain.addSegment(KDL::Segment("pre" + std::to_string(i + 1), KDL::Joint(KDL::Joint::None), pre));
      KDL::Frame post = KDL::Frame(KDL::Rotation::RotZ(r.offset)) * KDL::Frame(KDL::Vector(0, 0, r.d));
      chain.addSegment(KDL::Segment(jn, KDL::Joint(jn, prismatic ? KDL::Joint::TransZ : KDL::Joint::RotZ), post));
    }
  }
  auto impl = std::make_shared<Impl>();
  impl->name = name;
  {
    std::ostringstream src;
    src << "dh " << (modified ? 1 : 0) << ' ' << rows.size() << '\n' << std::hexfloat;
    for (const DHRow& r : rows)
      src << r.a << ' ' << r.alpha << ' ' << r.d << ' ' << r.offset << ' ' << (r.type == JointType::Prismatic ? 'P' : 'R')
          << '\n';
    src << name.size() << '\n' << name << '\n';
    impl->source = src.str();
  }
  finish(impl, chain, tool);
  if (joint_limits) {
    check_limits(*joint_limits, static_cast<int>(rows.size()), "joint_limits");
    impl->limits = *joint_limits;
  } else {
    impl->limits = default_limits(impl->types);
  }
  return Robot(impl);
}

const Vec& Robot::joint_speed_limits() const { return impl_->speed_limits; }

Robot Robot::with_tool(const Mat4& tool) const {
  check::transform(tool, "tool");
  auto impl = std::make_shared<Impl>(*impl_);
  impl->set_tool(tool);
  impl->chain = KDL::Chain();
  for (unsigned s = 0; s + 1 < impl_->chain.getNrOfSegments(); ++s) impl->chain.addSegment(impl_->chain.getSegment(s));
  impl->chain.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::None), to_kdl(tool)));
  return Robot(impl);
}

Robot Robot::with_joint_limits(const Mat& limits) const {
  check_limits(limits, dof(), "joint_limits");
  auto impl = std::make_shared<Impl>(*impl_);
  impl->limits = limits;
  return Robot(impl);
}

// ---------------------------------------------------------------- recipe (pickling)

namespace {

constexpr const char* kRecipeHeader = "vsplan-robot 1\n";

// A length-prefixed string: "<n>\n<n bytes>\n".
std::string read_counted(std::istream& in) {
  std::size_t n = 0;
  if (!(in >> n) || in.get() != '\n') throw std::invalid_argument("recipe: expected a length-prefixed string");
  std::string s(n, '\0');
  if (!in.read(s.data(), static_cast<std::streamsize>(n)) || in.get() != '\n')
    throw std::invalid_argument("recipe: truncated string");
  return s;
}

double read_double(std::istream& in) {
  std::string tok;
  if (!(in >> tok)) throw std::invalid_argument("recipe: expected a number");
  char* end = nullptr;
  const double v = std::strtod(tok.c_str(), &end);
  if (end == tok.c_str() || *end != '\0') throw std::invalid_argument("recipe: expected a number, got '" + tok + "'");
  return v;
}

}  // namespace

std::string Robot::recipe() const {
  if (impl_->source.empty()) throw std::runtime_error("robot: built without a recipe");
  std::ostringstream out;
  out << kRecipeHeader << impl_->source << std::hexfloat;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) out << impl_->tool(i, j) << ' ';
  out << '\n' << impl_->limits.rows() << '\n';
  for (Eigen::Index i = 0; i < impl_->limits.rows(); ++i) out << impl_->limits(i, 0) << ' ' << impl_->limits(i, 1) << '\n';
  return out.str();
}

Robot Robot::from_recipe(const std::string& recipe) {
  const std::string header(kRecipeHeader);
  if (recipe.compare(0, header.size(), header) != 0)
    throw std::invalid_argument("recipe: expected text from Robot.recipe() (starting '" + header.substr(0, header.size() - 1) + "')");
  std::istringstream in(recipe.substr(header.size()));
  std::string kind;
  in >> kind;
  auto read_rest = [&](auto build) {
    Mat4 tool;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) tool(i, j) = read_double(in);
    Eigen::Index n = 0;
    if (!(in >> n) || n < 1) throw std::invalid_argument("recipe: expected the joint limits' row count");
    Mat limits(n, 2);
    for (Eigen::Index i = 0; i < n; ++i) limits(i, 0) = read_double(in), limits(i, 1) = read_double(in);
    return build(tool).with_joint_limits(limits);
  };
  if (kind == "dh") {
    int modified = 0;
    std::size_t n = 0;
    if (!(in >> modified >> n) || n < 1) throw std::invalid_argument("recipe: expected the DH flags");
    std::vector<DHRow> rows(n);
    for (auto& r : rows) {
      r.a = read_double(in), r.alpha = read_double(in), r.d = read_double(in), r.offset = read_double(in);
      std::string t;
      in >> t;
      r.type = t == "P" ? JointType::Prismatic : JointType::Revolute;
    }
    in >> std::ws;
    const std::string name = read_counted(in);
    return read_rest([&](const Mat4& tool) { return from_dh(rows, modified != 0, tool, std::nullopt, name); });
  }
  if (kind == "urdf") {
    in.get();
    const std::string base = read_counted(in), tip = read_counted(in), source = read_counted(in), xml = read_counted(in);
    return read_rest([&](const Mat4& tool) { return from_urdf_string(xml, base, tip, tool, source); });
  }
  throw std::invalid_argument("recipe: unknown robot kind '" + kind + "'");
}

void Robot::check_q(const Eigen::Ref<const Vec>& q, const std::string& name) const {
  check::vector(q, dof(), name);
}

Mat4 Robot::fk(const Eigen::Ref<const Vec>& q) const {
  check_q(q);
  Mat4 T;
  impl_->evaluate<Mat>(q, T, nullptr);
  return T;
}

Mat Robot::jacobian(const Eigen::Ref<const Vec>& q) const {
  check_q(q);
  Mat4 T;
  Mat J(6, dof());
  impl_->evaluate<Mat>(q, T, &J);
  return J;
}

void Robot::fk_jacobian(const Eigen::Ref<const Vec>& q, Mat4& T, Eigen::Ref<Mat> J) const {
  impl_->evaluate<Eigen::Ref<Mat>>(q, T, &J);
}

void Robot::fk_unchecked(const Eigen::Ref<const Vec>& q, Mat4& T) const {
  impl_->evaluate<Mat>(q, T, nullptr);
}

std::vector<Mat4> Robot::joint_frames(const Eigen::Ref<const Vec>& q) const {
  check_q(q);
  std::vector<Mat4> frames(dof());
  Mat4 T;
  impl_->evaluate<Mat>(q, T, nullptr, frames.data());
  return frames;
}

Mat4 Robot::flange_from_last_joint() const {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = impl_->tail.R;
  T.block<3, 1>(0, 3) = impl_->tail.p;
  return T;
}

bool Robot::within_limits(const Eigen::Ref<const Vec>& q, double tol) const {
  if (q.size() != dof()) return false;
  for (int i = 0; i < dof(); ++i)
    if (q[i] < impl_->limits(i, 0) - tol || q[i] > impl_->limits(i, 1) + tol) return false;
  return true;
}

// ---------------------------------------------------------------- the chain's compilation and evaluation (Robot::Impl)

void Robot::Impl::compile(const KDL::Chain& c) {
  pre.clear();
  types.clear();
  joint_names.clear();
  Rigid acc;
  for (unsigned s = 0; s < c.getNrOfSegments(); ++s) {
    const KDL::Segment& seg = c.getSegment(s);
    const KDL::Joint& j = seg.getJoint();
    const Rigid tip = from_kdl(seg.getFrameToTip());
    if (j.getType() == KDL::Joint::None) {
      acc = acc * tip;
      continue;
    }
    // KDL: segment pose(q) = Trans(o) Rot(a, q) Trans(-o) tip (Trans(a q) tip if prismatic),
    // o and a the joint's origin and unit axis in the segment's root frame. With A a rotation
    // taking z onto a, Rot(a, q) = A Rz(q) A^T, so the joint frame is Trans(o) A.
    const KDL::Vector o = j.JointOrigin();
    const KDL::Vector a = j.JointAxis();
    Rigid at_joint;
    at_joint.p = Vec3(o.x(), o.y(), o.z());
    at_joint.R = frame_with_z(Vec3(a.x(), a.y(), a.z()));
    pre.push_back(acc * at_joint);
    const bool prismatic = j.getType() == KDL::Joint::TransAxis || j.getType() == KDL::Joint::TransX ||
                           j.getType() == KDL::Joint::TransY || j.getType() == KDL::Joint::TransZ;
    types.push_back(prismatic ? JointType::Prismatic : JointType::Revolute);
    joint_names.push_back(j.getName());
    acc = at_joint.inverse() * tip;
  }
  tail = acc;
  pre_axis.clear();
  for (const Rigid& r : pre) pre_axis.push_back(principal_axis(r.R));
  set_tool(tool);
}

template <class Jac>
void Robot::Impl::evaluate(const Eigen::Ref<const Vec>& q, Mat4& T, Jac* J, Mat4* frames) const {
  const int n = static_cast<int>(pre.size());
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
  // Joint axes and points on them in the base frame: on the stack up to 16 joints.
  Eigen::Matrix<double, 3, 2 * kStackJoints> stack;
  Eigen::Matrix3Xd heap;
  const bool on_heap = J && n > kStackJoints;
  if (on_heap) heap.resize(3, 2 * n);
  double* store = on_heap ? heap.data() : stack.data();  // unused without J
  Eigen::Map<Eigen::Matrix3Xd> zs(store, 3, n), os(store + 3 * n, 3, n);
  for (int i = 0; i < n; ++i) {
    p += R * pre[i].p;
    turn_by(R, pre[i].R, pre_axis[i]);
    if (J) {
      zs.col(i) = R.col(2);
      os.col(i) = p;
    }
    if (types[i] == JointType::Revolute) {
      const double c = std::cos(q[i]), s = std::sin(q[i]);
      const Vec3 x = R.col(0);
      R.col(0) = c * x + s * R.col(1);
      R.col(1) = c * R.col(1) - s * x;
    } else {
      p += q[i] * R.col(2);
    }
    if (frames) {
      frames[i].topLeftCorner<3, 3>() = R;
      frames[i].block<3, 1>(0, 3) = p;
      frames[i].row(3) << 0, 0, 0, 1;
    }
  }
  p += R * tail_tool.p;
  R = R * tail_tool.R;
  T.topLeftCorner<3, 3>() = R;
  T.block<3, 1>(0, 3) = p;
  T.row(3) << 0, 0, 0, 1;
  if (J) {
    for (int i = 0; i < n; ++i) {
      if (types[i] == JointType::Revolute) {
        J->template block<3, 1>(0, i) = zs.col(i).cross(p - os.col(i));
        J->template block<3, 1>(3, i) = zs.col(i);
      } else {
        J->template block<3, 1>(0, i) = zs.col(i);
        J->template block<3, 1>(3, i).setZero();
      }
    }
  }
}

// The two Jacobian types the engine evaluates with (robot.cpp, robot_ik.cpp).
template void Robot::Impl::evaluate<Mat>(const Eigen::Ref<const Vec>&, Mat4&, Mat*, Mat4*) const;
template void Robot::Impl::evaluate<Eigen::Ref<Mat>>(const Eigen::Ref<const Vec>&, Mat4&, Eigen::Ref<Mat>*, Mat4*) const;

}  // namespace vsplan
