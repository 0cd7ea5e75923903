// A robot from a URDF (urdfdom), with every problem of the file named by line (vsplan/robot.hpp).
#include "detail/robot_impl.hpp"
#include "vsplan/robot.hpp"
#include "detail/format.hpp"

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
#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <map>
#include <atomic>
#include <mutex>
#include <sstream>

namespace vsplan {

using detail::check_limits;
using detail::default_limits;
using detail::finish;
using detail::to_kdl;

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
const std::vector<JointType>& Robot::joint_types() const { return impl_->types; }
const std::vector<std::string>& Robot::joint_names() const { return impl_->joint_names; }
const Mat4& Robot::tool() const { return impl_->tool; }

}  // namespace vsplan
