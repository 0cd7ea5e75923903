#include "vsplan/robot.hpp"

#include "vsplan/files.hpp"

#include <console_bridge/console.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cmath>
#include <fstream>
#include <kdl/chain.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <map>
#include <atomic>
#include <mutex>
#include <random>
#include <sstream>

namespace vsplan {

namespace {

KDL::Frame to_kdl(const Mat4& T) {
  KDL::Rotation R(T(0, 0), T(0, 1), T(0, 2), T(1, 0), T(1, 1), T(1, 2), T(2, 0), T(2, 1), T(2, 2));
  return KDL::Frame(R, KDL::Vector(T(0, 3), T(1, 3), T(2, 3)));
}

}  // namespace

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
  void compile(const KDL::Chain& c) {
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
  int polish(const Mat4& target, Vec& q) const {
    const int n = static_cast<int>(pre.size());
    const Vec3 p_t = target.block<3, 1>(0, 3);
    const Mat3 R_t = target.topLeftCorner<3, 3>();
    Mat4 T;
    Mat J(6, n);
    auto error = [&](const Mat4& Tq) {
      Vec6 e;
      e.head<3>() = p_t - Tq.block<3, 1>(0, 3);
      const Eigen::AngleAxisd aa(Mat3(R_t * Tq.topLeftCorner<3, 3>().transpose()));
      e.tail<3>() = aa.angle() * aa.axis();
      return e;
    };
    evaluate<Mat>(q, T, &J);
    Vec6 e = error(T);
    int it = 0;
    for (; it < 20 && e.norm() > 1e-15; ++it) {
      const Vec dq = J.completeOrthogonalDecomposition().solve(e);
      Vec q_new = q + dq;
      Mat4 T_new;
      evaluate<Mat>(q_new, T_new, nullptr);
      const Vec6 e_new = error(T_new);
      if (!(e_new.norm() < e.norm())) break;
      q = q_new;
      e = e_new;
      evaluate<Mat>(q, T, &J);
    }
    return it;
  }

  // For arms that cannot set all six pose coordinates: the position as the first task and the
  // orientation, as far as the arm allows, in the null space of the position (Gauss-Newton on
  // the orientation error restricted to motions that keep the position). A step is accepted
  // while it lowers the position error, or leaves it below 1e-12 m and lowers the orientation
  // error. Returns the iterations used.
  int polish_position_first(const Mat4& target, Vec& q) const {
    const int n = static_cast<int>(pre.size());
    const Vec3 p_t = target.block<3, 1>(0, 3);
    const Mat3 R_t = target.topLeftCorner<3, 3>();
    Mat4 T;
    Mat J(6, n);
    auto errors = [&](const Mat4& Tq, Vec3& ep, Vec3& eo) {
      ep = p_t - Tq.block<3, 1>(0, 3);
      const Eigen::AngleAxisd aa(Mat3(R_t * Tq.topLeftCorner<3, 3>().transpose()));
      eo = aa.angle() * aa.axis();
    };
    auto better = [](double ep_new, double eo_new, double ep, double eo) {
      if (ep >= 1e-6) return ep_new < ep;                                     // still reaching
      if (ep_new <= std::max(ep, 1e-10) && eo_new < eo - 1e-15) return true;  // turning
      return ep_new < ep && eo_new <= eo + 1e-12;                             // settling
    };
    // The orientation's optimum may lie outside the joint limits: joints are kept inside them,
    // and a joint at a limit that a step would push further out is held for that step.
    for (int i = 0; i < n; ++i) {
      if (types[i] == JointType::Revolute && (q[i] < limits(i, 0) || q[i] > limits(i, 1))) {
        const double r = limits(i, 0) + std::fmod(std::fmod(q[i] - limits(i, 0), 2 * M_PI) + 2 * M_PI, 2 * M_PI);
        if (r <= limits(i, 1)) q[i] = r;
      }
      q[i] = std::clamp(q[i], limits(i, 0), limits(i, 1));
    }
    auto step_of = [&](const Mat& Jq, const Vec3& ep_, const Vec3& eo_) {
      std::vector<char> held(n, 0);
      Vec dq = Vec::Zero(n);
      for (int pass = 0; pass <= n; ++pass) {
        Mat Jm = Jq;
        for (int i = 0; i < n; ++i)
          if (held[i]) Jm.col(i).setZero();
        const Mat Jp = Jm.topRows<3>(), Jo = Jm.bottomRows<3>();
        const Eigen::CompleteOrthogonalDecomposition<Mat> cp(Jp);
        const Vec dq1 = cp.solve(ep_);
        const Mat Np = Mat::Identity(n, n) - cp.pseudoInverse() * Jp;
        const Vec dq2 = (Jo * Np).completeOrthogonalDecomposition().solve(eo_ - Jo * dq1);
        dq = dq1 + Np * dq2;
        for (int i = 0; i < n; ++i)
          if (held[i]) dq[i] = 0;
        bool changed = false;
        for (int i = 0; i < n; ++i) {
          const double span = 1e-12 * (1 + std::abs(q[i]));
          if (!held[i] && ((q[i] <= limits(i, 0) + span && dq[i] < 0) || (q[i] >= limits(i, 1) - span && dq[i] > 0))) {
            held[i] = 1;
            changed = true;
          }
        }
        if (!changed) break;
      }
      return dq;
    };
    auto inside = [&](Vec x) {
      for (int i = 0; i < n; ++i) x[i] = std::clamp(x[i], limits(i, 0), limits(i, 1));
      return x;
    };
    Vec3 ep, eo;
    evaluate<Mat>(q, T, &J);
    errors(T, ep, eo);
    int it = 0;
    for (; it < 100; ++it) {
      const Vec dq = step_of(J, ep, eo);
      bool moved = false;
      for (double step = 1.0; step > 1e-3 && !moved; step *= 0.5) {
        const Vec q_new = inside(q + step * dq);
        Mat4 T_new;
        evaluate<Mat>(q_new, T_new, nullptr);
        Vec3 ep_new, eo_new;
        errors(T_new, ep_new, eo_new);
        if (better(ep_new.norm(), eo_new.norm(), ep.norm(), eo.norm())) {
          q = q_new;
          ep = ep_new;
          eo = eo_new;
          moved = true;
        }
      }
      if (!moved) break;
      evaluate<Mat>(q, T, &J);
    }
    // The position to rounding; the orientation moves by the square of what is left.
    for (int k = 0; k < 3 && ep.norm() > 1e-15; ++k, ++it) {
      const Vec q_new = inside(q + J.topRows<3>().completeOrthogonalDecomposition().solve(ep));
      Mat4 T_new;
      evaluate<Mat>(q_new, T_new, &J);
      Vec3 ep_new, eo_new;
      errors(T_new, ep_new, eo_new);
      if (!(ep_new.norm() < ep.norm())) break;
      q = q_new;
      ep = ep_new;
      eo = eo_new;
    }
    return it;
  }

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
  void evaluate(const Eigen::Ref<const Vec>& q, Mat4& T, Jac* J, Mat4* frames = nullptr) const {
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
};

Robot::Robot(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

namespace {

Mat default_limits(const std::vector<JointType>& types) {
  Mat L(types.size(), 2);
  for (size_t i = 0; i < types.size(); ++i) {
    if (types[i] == JointType::Revolute)
      L.row(i) << -M_PI, M_PI;
    else
      L.row(i) << -1.0, 1.0;
  }
  return L;
}

void check_limits(const Mat& L, int dof, const std::string& name) {
  check::matrix(L, dof, 2, name);
  for (int i = 0; i < dof; ++i)
    if (!(L(i, 0) <= L(i, 1)))
      throw std::invalid_argument(name + ": expected lower <= upper in every row, got row " + std::to_string(i) +
                                  " = [" + std::to_string(L(i, 0)) + ", " + std::to_string(L(i, 1)) + "]");
}

std::shared_ptr<Robot::Impl> finish(std::shared_ptr<Robot::Impl> impl, const KDL::Chain& joints,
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

}  // namespace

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

namespace {

// What urdfdom reports through console_bridge while this thread parses (null: not parsing).
thread_local std::string* urdf_messages = nullptr;

// console_bridge's handler is process-wide: rather than swapping it for each parse (which
// would capture or silence the host's own messages from other threads), a router sits in
// front of whatever handler is installed; it keeps the warnings and errors of threads that
// are parsing for vsplan, and passes everything else on unchanged.
class ConsoleRouter : public console_bridge::OutputHandler {
 public:
  void log(const std::string& t, console_bridge::LogLevel level, const char* file, int line) override {
    if (std::string* sink = urdf_messages) {
      if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) *sink += (sink->empty() ? "" : "; ") + t;
      return;
    }
    if (console_bridge::OutputHandler* next = next_.load()) next->log(t, level, file, line);
  }
  std::atomic<console_bridge::OutputHandler*> next_{nullptr};
};

void route_console_messages() {
  static ConsoleRouter router;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  console_bridge::OutputHandler* current = console_bridge::getOutputHandler();
  if (current == &router) return;
  router.next_ = current;
  console_bridge::useOutputHandler(&router);
}

// Line numbers of the <link> and <joint> elements of a URDF document, by kind and name, so
// that errors urdfdom reports without a position ("Joint [j] ...") can point at the line.
struct UrdfLines {
  std::map<std::string, int> joint, link;
  int robot = 1;

  explicit UrdfLines(const TiXmlDocument& doc) {
    const TiXmlElement* root = doc.FirstChildElement("robot");
    if (!root) return;
    robot = root->Row();
    for (const TiXmlElement* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
      const char* name = e->Attribute("name");
      if (!name) continue;
      if (e->ValueStr() == "joint") joint.emplace(name, e->Row());
      if (e->ValueStr() == "link") link.emplace(name, e->Row());
    }
  }
  int of_joint(const std::string& name) const {
    auto it = joint.find(name);
    return it == joint.end() ? robot : it->second;
  }
  // The line of the element a urdfdom message is about: the first "[name]" in it that names
  // a joint or a link; the <robot> element otherwise.
  std::string locate(const std::string& message) const {
    for (size_t open = message.find('['); open != std::string::npos; open = message.find('[', open + 1)) {
      const size_t close = message.find(']', open);
      if (close == std::string::npos) break;
      const std::string name = message.substr(open + 1, close - open - 1);
      if (joint.count(name)) return "line " + std::to_string(joint.at(name)) + " (joint '" + name + "')";
      if (link.count(name)) return "line " + std::to_string(link.at(name)) + " (link '" + name + "')";
    }
    return "line " + std::to_string(robot) + " (robot element)";
  }
};

std::string link_list(const urdf::ModelInterface& model) {
  std::vector<std::string> names;
  for (const auto& kv : model.links_) names.push_back(kv.first);
  std::sort(names.begin(), names.end());
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// Edit distance between a and b, ignoring case: how far a mistyped link name is from a real one.
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) == std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (same ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// "no link named 'x'; closest: 'a', 'b', 'c'; links: ..." for a link name not in the model.
std::string unknown_link(const std::string& arg, const std::string& name, const std::string& source,
                         const urdf::ModelInterface& model) {
  std::vector<std::pair<size_t, std::string>> ranked;
  for (const auto& kv : model.links_) ranked.emplace_back(edit_distance(name, kv.first), kv.first);
  std::sort(ranked.begin(), ranked.end());
  std::string closest;
  for (size_t i = 0; i < ranked.size() && i < 3; ++i) closest += (i ? ", '" : "'") + ranked[i].second + "'";
  return arg + ": no link named '" + name + "' in " + source + "; closest: " + closest + "; links: " + link_list(model);
}

KDL::Frame to_kdl(const urdf::Pose& p) {
  double x, y, z, w;
  p.rotation.getQuaternion(x, y, z, w);
  return KDL::Frame(KDL::Rotation::Quaternion(x, y, z, w), KDL::Vector(p.position.x, p.position.y, p.position.z));
}

}  // namespace

namespace {

// The parsed model and the line numbers of its elements; errors name the source and the line.
struct ParsedUrdf {
  urdf::ModelInterfaceSharedPtr model;
  std::unique_ptr<UrdfLines> lines;
};

// A URDF is a tree: every link the child of at most one joint, and no closed loop (urdfdom
// accepts a loop that the root does not reach, and a link given two parents keeps the last; the
// walks from a link to the root would then go round forever). Checked on the document, before
// urdfdom builds anything, in time linear in its size.
void check_tree(const TiXmlDocument& doc, const std::string& source) {
  const TiXmlElement* root = doc.FirstChildElement("robot");
  if (!root) return;  // urdfdom reports it
  struct Edge {
    std::string joint, parent;
    int line;
  };
  std::map<std::string, Edge> parent_of;  // child link -> the joint above it
  for (const TiXmlElement* e = root->FirstChildElement("joint"); e; e = e->NextSiblingElement("joint")) {
    const char* name = e->Attribute("name");
    const TiXmlElement* c = e->FirstChildElement("child");
    const TiXmlElement* p = e->FirstChildElement("parent");
    const char* child = c ? c->Attribute("link") : nullptr;
    const char* parent = p ? p->Attribute("link") : nullptr;
    if (!name || !child || !parent) continue;  // urdfdom reports it
    const std::string where = "urdf " + source + " line " + std::to_string(e->Row()) + ": joint '" + name + "'";
    if (std::string(child) == parent)
      throw std::invalid_argument(where + ": link '" + child + "' is its own parent (a closed loop); a URDF is a tree");
    auto [it, fresh] = parent_of.emplace(child, Edge{name, parent, e->Row()});
    if (!fresh)
      throw std::invalid_argument(where + ": link '" + child + "' already has a parent, joint '" + it->second.joint +
                                  "' (line " + std::to_string(it->second.line) +
                                  "); a link with several parents closes a loop, and a URDF is a tree "
                                  "(vsplan cannot model closed chains)");
  }
  // Each link at most one parent: follow the parents from every link, colouring what is done.
  std::map<std::string, int> state;  // 1: on the current walk, 2: reaches a root
  for (const auto& kv : parent_of) {
    std::vector<std::string> walk;
    std::string link = kv.first;
    while (true) {
      auto st = state.find(link);
      if (st != state.end() && st->second == 2) break;
      if (st != state.end() && st->second == 1) {
        const Edge& e = parent_of.at(link);
        throw std::invalid_argument("urdf " + source + " line " + std::to_string(e.line) + ": joint '" + e.joint +
                                    "': a closed loop through link '" + link +
                                    "' (its parents lead back to it); a URDF is a tree (vsplan cannot model closed chains)");
      }
      state[link] = 1;
      walk.push_back(link);
      auto up = parent_of.find(link);
      if (up == parent_of.end()) break;
      link = up->second.parent;
    }
    for (const auto& l : walk) state[l] = 2;
  }
}

ParsedUrdf parse_urdf(const std::string& xml, const std::string& source) {
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) {
    std::ostringstream s;
    // TinyXML reports row 0 when the text holds no XML element at all.
    if (doc.ErrorRow() > 0)
      s << "urdf " << source << ": not well-formed XML at line " << doc.ErrorRow() << ", column " << doc.ErrorCol()
        << ": " << doc.ErrorDesc();
    else
      s << "urdf " << source << ": not an XML document (line 1): " << doc.ErrorDesc();
    throw std::invalid_argument(s.str());
  }
  ParsedUrdf parsed;
  parsed.lines = std::make_unique<UrdfLines>(doc);
  check_tree(doc, source);
  std::string messages;
  route_console_messages();
  urdf_messages = &messages;
  try {
    parsed.model = urdf::parseURDF(xml);
  } catch (const std::exception& e) {
    messages += e.what();
  }
  urdf_messages = nullptr;
  if (!parsed.model)
    throw std::invalid_argument("urdf " + source + ": not a valid URDF robot description at " + parsed.lines->locate(messages) +
                                (messages.empty() ? std::string() : ": " + messages));
  return parsed;
}

const char* joint_type_name(int type) {
  switch (type) {
    case urdf::Joint::REVOLUTE: return "revolute";
    case urdf::Joint::CONTINUOUS: return "continuous";
    case urdf::Joint::PRISMATIC: return "prismatic";
    case urdf::Joint::FIXED: return "fixed";
    case urdf::Joint::FLOATING: return "floating";
    case urdf::Joint::PLANAR: return "planar";
    default: return "unknown";
  }
}

// Why the engine cannot model joint j in a chain ("" when it can): the one place both
// Robot::from_urdf_string (which refuses it) and urdf_links (so `vsplan models`) ask.
std::string joint_problem(const urdf::Joint& j, const UrdfLines& lines, const std::string& source) {
  const std::string where = "urdf " + source + " line " + std::to_string(lines.of_joint(j.name)) + ": joint '" + j.name + "'";
  if (j.type == urdf::Joint::FLOATING || j.type == urdf::Joint::PLANAR)
    return where + " is " + joint_type_name(j.type) + "; expected revolute, continuous, prismatic or fixed";
  if (j.type != urdf::Joint::FIXED && j.mimic)
    return where + " mimics joint '" + j.mimic->joint_name +
           "' (a coupled joint); vsplan models independent joints only: make it fixed, or end the chain before it";
  if (j.type != urdf::Joint::FIXED) {
    const double norm = std::sqrt(j.axis.x * j.axis.x + j.axis.y * j.axis.y + j.axis.z * j.axis.z);
    if (!(norm > 1e-9) || !std::isfinite(norm))
      return where + ": expected a non-zero finite axis, got (" + std::to_string(j.axis.x) + ", " +
             std::to_string(j.axis.y) + ", " + std::to_string(j.axis.z) + ")";
  }
  if ((j.type == urdf::Joint::REVOLUTE || j.type == urdf::Joint::PRISMATIC) && j.limits &&
      !(j.limits->lower <= j.limits->upper))
    return where + ": expected limit lower <= upper, got lower=" + std::to_string(j.limits->lower) +
           " upper=" + std::to_string(j.limits->upper);
  return "";
}

}  // namespace

std::vector<UrdfLink> urdf_links(const std::string& xml, const std::string& source) {
  const ParsedUrdf parsed = parse_urdf(xml, source);
  std::vector<UrdfLink> out;
  // Depth first from the root, children in the order of the file's joints.
  std::vector<urdf::LinkConstSharedPtr> stack{parsed.model->getRoot()};
  while (!stack.empty()) {
    const urdf::LinkConstSharedPtr link = stack.back();
    stack.pop_back();
    UrdfLink l;
    l.name = link->name;
    if (link->parent_joint) {
      l.parent = link->parent_joint->parent_link_name;
      l.joint = link->parent_joint->name;
      l.joint_type = joint_type_name(link->parent_joint->type);
      l.problem = joint_problem(*link->parent_joint, *parsed.lines, source);
    }
    out.push_back(l);
    std::vector<std::pair<int, urdf::LinkConstSharedPtr>> children;
    for (const auto& c : link->child_links) children.emplace_back(parsed.lines->of_joint(c->parent_joint->name), c);
    std::sort(children.begin(), children.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    for (const auto& c : children) stack.push_back(c.second);
  }
  return out;
}

Robot Robot::from_urdf_string(const std::string& xml, const std::string& base_link, const std::string& tip_link,
                              const std::optional<Mat4>& tool, const std::string& source) {
  const ParsedUrdf parsed = parse_urdf(xml, source);
  const urdf::ModelInterfaceSharedPtr& model = parsed.model;
  const UrdfLines& lines = *parsed.lines;
  if (!model->getLink(base_link)) throw std::invalid_argument(unknown_link("base_link", base_link, source, *model));
  if (!model->getLink(tip_link)) throw std::invalid_argument(unknown_link("tip_link", tip_link, source, *model));

  // Walk from the tip up to the base, then build the chain base -> tip.
  std::vector<urdf::JointConstSharedPtr> joints;
  urdf::LinkConstSharedPtr link = model->getLink(tip_link);
  while (link->name != base_link) {
    if (!link->parent_joint) {
      std::string above;
      for (auto l = model->getLink(tip_link); l->parent_joint; l = model->getLink(l->parent_joint->parent_link_name))
        above = "'" + l->parent_joint->parent_link_name + "'" + (above.empty() ? "" : ", ") + above;
      throw std::invalid_argument("tip_link: '" + tip_link + "' is not below base_link '" + base_link + "' in " + source +
                                  "; links above '" + tip_link + "': " + (above.empty() ? "none (it is the root)" : above));
    }
    joints.push_back(link->parent_joint);
    link = model->getLink(link->parent_joint->parent_link_name);
    if (!link) throw std::invalid_argument("urdf " + source + ": broken parent link chain");
  }
  std::reverse(joints.begin(), joints.end());

  KDL::Chain chain;
  std::vector<std::pair<double, double>> limits;
  std::vector<double> speeds;  // URDF velocity per moving joint; 0 where not given
  for (const auto& j : joints) {
    const std::string where = "urdf " + source + " line " + std::to_string(lines.of_joint(j->name)) + ": joint '" + j->name + "'";
    const KDL::Frame f = to_kdl(j->parent_to_joint_origin_transform);
    const std::string problem = joint_problem(*j, lines, source);
    if (!problem.empty()) throw std::invalid_argument(problem);
    if (j->type != urdf::Joint::FIXED) {
      const double v = j->limits ? j->limits->velocity : 0.0;
      if (!std::isfinite(v) || v < 0)
        throw std::invalid_argument(where + ": expected a limit velocity >= 0 (rad/s or m/s), got " + std::to_string(v));
      speeds.push_back(v);
    }
    KDL::Vector axis(j->axis.x, j->axis.y, j->axis.z);
    if (j->type != urdf::Joint::FIXED) axis = axis / axis.Norm();
    switch (j->type) {
      case urdf::Joint::REVOLUTE:
      case urdf::Joint::CONTINUOUS: {
        chain.addSegment(KDL::Segment(j->child_link_name, KDL::Joint(j->name, f.p, f.M * axis, KDL::Joint::RotAxis), f));
        if (j->type == urdf::Joint::REVOLUTE && j->limits)
          limits.emplace_back(j->limits->lower, j->limits->upper);
        else
          limits.emplace_back(-2 * M_PI, 2 * M_PI);
        break;
      }
      case urdf::Joint::PRISMATIC: {
        chain.addSegment(KDL::Segment(j->child_link_name, KDL::Joint(j->name, f.p, f.M * axis, KDL::Joint::TransAxis), f));
        if (j->limits)
          limits.emplace_back(j->limits->lower, j->limits->upper);
        else
          limits.emplace_back(-1.0, 1.0);
        break;
      }
      case urdf::Joint::FIXED:
        chain.addSegment(KDL::Segment(j->child_link_name, KDL::Joint(j->name, KDL::Joint::None), f));
        break;
      default:
        throw std::invalid_argument(where + " is floating or planar; expected revolute, continuous, prismatic or fixed");
    }
  }
  auto impl = std::make_shared<Impl>();
  impl->name = model->getName();
  {
    std::ostringstream src;
    src << "urdf\n";
    for (const std::string* t : {&base_link, &tip_link, &source, &xml}) src << t->size() << '\n' << *t << '\n';
    impl->source = src.str();
  }
  finish(impl, chain, tool);
  impl->limits.resize(limits.size(), 2);
  for (size_t i = 0; i < limits.size(); ++i) impl->limits.row(i) << limits[i].first, limits[i].second;
  check_limits(impl->limits, static_cast<int>(limits.size()), "urdf " + source + " joint limits");
  // Speed limits only when every moving joint has one: a controller clipped on some joints and
  // free on others would look limited and not be.
  if (!speeds.empty() && std::all_of(speeds.begin(), speeds.end(), [](double v) { return v > 0; }))
    impl->speed_limits = Eigen::Map<const Vec>(speeds.data(), static_cast<Eigen::Index>(speeds.size()));
  return Robot(impl);
}

Robot Robot::from_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link,
                       const std::optional<Mat4>& tool) {
  const std::string xml = read_regular_file(path, "URDF", kMaxUrdfBytes);
  check_utf8(xml, path, "URDF");
  return from_urdf_string(xml, base_link, tip_link, tool, "'" + path + "'");
}

int Robot::dof() const { return static_cast<int>(impl_->pre.size()); }
const std::string& Robot::name() const { return impl_->name; }
const Mat& Robot::joint_limits() const { return impl_->limits; }
const Vec& Robot::joint_speed_limits() const { return impl_->speed_limits; }
const std::vector<JointType>& Robot::joint_types() const { return impl_->types; }
const std::vector<std::string>& Robot::joint_names() const { return impl_->joint_names; }
const Mat4& Robot::tool() const { return impl_->tool; }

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

namespace {

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

// What an unsuccessful IK run could not do, in words.
std::string ik_message(const IKResult& r, int dof, double tolerance, bool inside) {
  if (!inside) return "no solution inside the joint limits was found (best " + fmt(r.position_error) + " m, " + fmt(r.orientation_error) + " rad off)";
  if (!r.position_reached)
    return "the position is not reached: " + fmt(r.position_error) + " m off at best (orientation " + fmt(r.orientation_error) + " rad off)";
  const Vec3 axis = r.orientation_residual.normalized();
  std::string s = "the position is reached (" + fmt(r.position_error) + " m) but not the orientation: " +
                  fmt(r.orientation_error) + " rad off at best, about the base-frame axis [" + fmt(axis.x()) + ", " +
                  fmt(axis.y()) + ", " + fmt(axis.z()) + "]";
  if (dof < 6) s += " (a " + std::to_string(dof) + "-joint arm cannot set all three rotations at every position)";
  else s += " (tolerance " + fmt(tolerance) + ")";
  return s;
}

}  // namespace

IKResult Robot::ik(const Mat4& T, const Eigen::Ref<const Vec>& q_seed, std::uint64_t seed, int max_restarts,
                   double tolerance) const {
  check::transform(T, "T");
  check_q(q_seed, "q_seed");
  if (max_restarts < 0) throw std::invalid_argument("max_restarts: expected >= 0, got " + std::to_string(max_restarts));
  check::positive(tolerance, "tolerance");
  const int n = dof();
  const Mat& L = impl_->limits;
  const KDL::Frame target = to_kdl(T);
  Eigen::Matrix<double, 6, 1> weights;
  weights << 1, 1, 1, 0.1, 0.1, 0.1;
  KDL::ChainIkSolverPos_LMA solver(impl_->chain, weights, 1e-12, 500, 1e-15);
  std::mt19937_64 rng(seed);

  IKResult best;
  best.q = q_seed;
  best.position_error = std::numeric_limits<double>::infinity();
  best.orientation_error = std::numeric_limits<double>::infinity();
  bool best_inside = false;
  KDL::JntArray qin(n), qout(n);
  for (int attempt = 0; attempt <= max_restarts; ++attempt) {
    for (int i = 0; i < n; ++i) {
      if (attempt == 0) {
        qin(i) = q_seed[i];
      } else {
        std::uniform_real_distribution<double> u(L(i, 0), L(i, 1));
        qin(i) = u(rng);
      }
    }
    solver.CartToJnt(qin, target, qout);
    best.iterations += solver.lastNrOfIter;
    Vec q(n);
    for (int i = 0; i < n; ++i) q[i] = qout(i);
    if (!q.allFinite()) continue;
    best.iterations += n >= 6 ? impl_->polish(T, q) : impl_->polish_position_first(T, q);
    // Wrap revolute joints by multiples of 2 pi into their limits where that fits, taking the
    // representative closest to the seed when several do.
    for (int i = 0; i < n; ++i) {
      if (impl_->types[i] != JointType::Revolute) continue;
      const double r = std::remainder(q[i], 2 * M_PI);
      double pick = q[i];
      bool found = false;
      for (int k = -3; k <= 3; ++k) {
        const double c = r + 2 * M_PI * k;
        if (c < L(i, 0) || c > L(i, 1)) continue;
        if (!found || std::abs(c - q_seed[i]) < std::abs(pick - q_seed[i])) pick = c;
        found = true;
      }
      q[i] = pick;
    }
    Mat4 Tq;
    impl_->evaluate<Mat>(q, Tq, nullptr);
    const double pe = (Tq.block<3, 1>(0, 3) - T.block<3, 1>(0, 3)).norm();
    const Mat3 dR = Tq.topLeftCorner<3, 3>().transpose() * T.topLeftCorner<3, 3>();
    const double oe = Eigen::AngleAxisd(dR).angle();
    const bool inside = within_limits(q, 1e-9);
    const bool reached = inside && pe <= tolerance;
    // A solution inside the limits beats any outside; one that reaches the position beats any
    // that does not (what an arm with fewer than 6 joints can promise); among equals the
    // smaller error wins.
    bool better;
    if (inside != best_inside) better = inside;
    else if (reached != best.position_reached) better = reached;
    else if (reached) better = oe < best.orientation_error - 1e-12 || (oe <= best.orientation_error + 1e-12 && pe < best.position_error);
    else better = pe + oe < best.position_error + best.orientation_error;
    if (better) {
      best.q = q;
      best.position_error = pe;
      best.orientation_error = oe;
      const Eigen::AngleAxisd aa(Mat3(T.topLeftCorner<3, 3>() * Tq.topLeftCorner<3, 3>().transpose()));
      best.orientation_residual = aa.angle() * aa.axis();
      best.restarts = attempt;
      best_inside = inside;
      best.position_reached = reached;
    }
    if (best_inside && best.position_error <= tolerance && best.orientation_error <= tolerance) {
      best.success = true;
      break;
    }
  }
  if (!best.success) best.message = ik_message(best, n, tolerance, best_inside);
  return best;
}

// ---------------------------------------------------------------- compiled-in models

namespace {
struct ModelSpec {
  std::vector<DHRow> rows;
  bool modified;
  Mat limits;
};

std::map<std::string, ModelSpec> model_table() {
  std::map<std::string, ModelSpec> m;
  const double pi = M_PI, deg = M_PI / 180.0;
  auto ur = [&](double d1, double a2, double a3, double d4, double d5, double d6) {
    ModelSpec s;
    s.modified = false;
    s.rows = {{0, pi / 2, d1, 0}, {a2, 0, 0, 0}, {a3, 0, 0, 0}, {0, pi / 2, d4, 0}, {0, -pi / 2, d5, 0}, {0, 0, d6, 0}};
    s.limits = Mat(6, 2);
    for (int i = 0; i < 6; ++i) s.limits.row(i) << -2 * pi, 2 * pi;
    return s;
  };
  // Universal Robots' published DH parameters (standard convention), m.
  m["ur5"] = ur(0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823);
  m["ur10"] = ur(0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922);
  m["ur3"] = ur(0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819);
  // Unimation PUMA 560, standard DH as in Corke's Robotics Toolbox, with its joint limits.
  {
    ModelSpec s;
    s.modified = false;
    s.rows = {{0, pi / 2, 0, 0},          {0.4318, 0, 0, 0},        {0.0203, -pi / 2, 0.15005, 0},
              {0, pi / 2, 0.4318, 0},     {0, -pi / 2, 0, 0},       {0, 0, 0, 0}};
    s.limits = Mat(6, 2);
    s.limits << -160 * deg, 160 * deg, -45 * deg, 225 * deg, -225 * deg, 45 * deg, -110 * deg, 170 * deg,
        -100 * deg, 100 * deg, -266 * deg, 266 * deg;
    m["puma560"] = s;
  }
  return m;
}
}  // namespace

std::vector<std::string> model_names() {
  std::vector<std::string> names;
  for (const auto& kv : model_table()) names.push_back(kv.first);
  return names;
}

Robot load_model(const std::string& name) {
  const auto table = model_table();
  auto it = table.find(name);
  if (it == table.end()) {
    std::string all;
    for (const auto& kv : table) all += (all.empty() ? "" : ", ") + kv.first;
    throw std::invalid_argument("name: no compiled-in robot model '" + name + "'; known: " + all);
  }
  return Robot::from_dh(it->second.rows, it->second.modified, std::nullopt, it->second.limits, name);
}

}  // namespace vsplan
