#include "vsplan/planner.hpp"
#include "detail/format.hpp"
#include "detail/threads.hpp"
#include "vsplan/rng.hpp"

#include "vsplan/simulate.hpp"

#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/est/BiEST.h>
#include <ompl/geometric/planners/est/EST.h>
#include <ompl/geometric/planners/rrt/LazyRRT.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>
#include <thread>

namespace vsplan {

using detail::num;
using detail::parallel_for;
using detail::resolve_threads;


namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A seed for item k of stream `stream` under the user's seed: independent of thread count.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t k) {
  return splitmix64(splitmix64(seed ^ (stream * 0xD1B54A32D192ED03ull)) + k);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---------------------------------------------------------------- geometry

double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

double point_aabb_distance(const Vec3& p, const Vec3& h) {
  return (p.cwiseAbs() - h).cwiseMax(0.0).norm();
}

// Distance from segment a-b (box coordinates) to the box +-h: the distance of a point moving
// along a line to a convex set is convex in the line parameter, so golden-section search finds
// its minimum.
double segment_aabb_distance(const Vec3& a, const Vec3& b, const Vec3& h) {
  auto f = [&](double t) { return point_aabb_distance(a + t * (b - a), h); };
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double lo = 0, hi = 1;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < 40 && hi - lo > 1e-7; ++it) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = f(x2);
    }
  }
  return std::min({f(0.0), f(1.0), f1, f2});
}

Vec3 project_on_line(const Vec3& p, const Vec3& o, const Vec3& d) { return o + d * (p - o).dot(d); }

}  // namespace

// ---------------------------------------------------------------- workspace

void WorkspaceOptions::validate() const {
  check::non_negative(link_radius, "link_radius");
  if (!(fov_half_angle > 0.0) || !(fov_half_angle <= kPi / 2 + 1e-12))
    throw std::invalid_argument("fov_half_angle: expected an angle in (0, pi/2] rad, got " + num(fov_half_angle, 4));
  for (size_t k = 0; k < spheres.size(); ++k) {
    check::vector(spheres[k].center, 3, "spheres[" + std::to_string(k) + "].center");
    check::positive(spheres[k].radius, "spheres[" + std::to_string(k) + "].radius");
  }
  for (size_t k = 0; k < boxes.size(); ++k) {
    check::transform(boxes[k].pose, "boxes[" + std::to_string(k) + "].pose");
    for (int i = 0; i < 3; ++i) check::positive(boxes[k].half_extents[i], "boxes[" + std::to_string(k) + "].half_extents");
  }
}

WorkspaceChecker::WorkspaceChecker(const Model& model, const WorkspaceOptions& options)
    : model_(model), options_(options) {
  options_.validate();
  for (const auto& b : options_.boxes) box_inv_.push_back(b.pose.inverse());
}

std::pair<double, bool> WorkspaceChecker::view_angle(const Eigen::Ref<const Vec>& q) const {
  model_.robot().check_q(q, "q");
  Mat4 T;
  model_.robot().fk_unchecked(q, T);
  const Mat4 bTc = T * model_.camera().hand_eye();
  const Vec3 c_t_o = bTc.topLeftCorner<3, 3>().transpose() * (model_.target().block<3, 1>(0, 3) - bTc.block<3, 1>(0, 3));
  return {std::atan2(c_t_o.head<2>().norm(), c_t_o.z()), c_t_o.z() >= kMinTargetDepth};
}

namespace {

// The skeleton of WorkspaceChecker::link_segments from the tool pose and base-frame Jacobian.
void skeleton(const Mat4& T, const Eigen::Ref<const Mat>& J, const std::vector<JointType>& types, const Mat4& eTc,
              std::vector<Vec3>& pts) {
  const int n = static_cast<int>(J.cols());
  const Vec3 p = T.block<3, 1>(0, 3);
  pts.clear();
  pts.push_back(Vec3::Zero());
  Vec3 prev_o = Vec3::Zero(), prev_d = Vec3::Zero();
  bool have_prev = false;
  for (int i = 0; i < n; ++i) {
    Vec3 d, o;
    if (types[i] == JointType::Revolute) {
      d = J.block<3, 1>(3, i).normalized();
      // v = z x (p - o): the foot of the perpendicular from p onto the axis is p + z x v.
      o = p + d.cross(Vec3(J.block<3, 1>(0, i)));
    } else {
      d = J.block<3, 1>(0, i).normalized();
      o = pts.back();
    }
    Vec3 entry;
    if (!have_prev) {
      entry = project_on_line(pts.back(), o, d);
    } else {
      const double b = prev_d.dot(d);
      const double denom = 1.0 - b * b;
      if (denom < 1e-10) {
        entry = project_on_line(pts.back(), o, d);
      } else {
        // Closest points of the previous axis and this one: the common normal (the DH link).
        const Vec3 w = prev_o - o;
        const double dd = prev_d.dot(w), e = d.dot(w);
        const double s = (b * e - dd) / denom, t = (e - b * dd) / denom;
        pts.push_back(prev_o + s * prev_d);
        entry = o + t * d;
      }
    }
    pts.push_back(entry);
    prev_o = entry;
    prev_d = d;
    have_prev = true;
  }
  if (have_prev) pts.push_back(project_on_line(p, prev_o, prev_d));
  pts.push_back(p);
  pts.push_back((T * eTc).block<3, 1>(0, 3));
}

}  // namespace

std::vector<std::pair<Vec3, Vec3>> WorkspaceChecker::link_segments(const Eigen::Ref<const Vec>& q) const {
  const Robot& robot = model_.robot();
  robot.check_q(q, "q");
  Mat4 T;
  Mat J(6, robot.dof());
  robot.fk_jacobian(q, T, J);
  std::vector<Vec3> pts;
  skeleton(T, J, robot.joint_types(), model_.camera().hand_eye(), pts);
  std::vector<std::pair<Vec3, Vec3>> segs;
  for (size_t i = 1; i < pts.size(); ++i) segs.emplace_back(pts[i - 1], pts[i]);
  return segs;
}

std::string WorkspaceChecker::check(const Eigen::Ref<const Vec>& q, bool want_reason) const {
  const Robot& robot = model_.robot();
  const Mat& L = robot.joint_limits();
  for (int j = 0; j < robot.dof(); ++j)
    if (!(q[j] >= L(j, 0) - 1e-9 && q[j] <= L(j, 1) + 1e-9)) {
      if (!want_reason) return "x";
      return "outside the joint limits: joint " + std::to_string(j) + " = " + num(q[j], 4) + " rad, limits [" +
             num(L(j, 0), 4) + ", " + num(L(j, 1), 4) + "]";
    }
  Mat4 T;
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 16> J(6, robot.dof());
  const bool obstacles = has_obstacles();
  if (obstacles)
    robot.fk_jacobian(q, T, J);
  else
    robot.fk_unchecked(q, T);
  const Mat4 bTc = T * model_.camera().hand_eye();
  const Vec3 c_t_o = bTc.topLeftCorner<3, 3>().transpose() * (model_.target().block<3, 1>(0, 3) - bTc.block<3, 1>(0, 3));
  if (!(c_t_o.z() >= kMinTargetDepth))
    return want_reason ? "target not in view: behind the camera or nearer than " + num(kMinTargetDepth, 4) + " m" : "x";
  const double angle = std::atan2(c_t_o.head<2>().norm(), c_t_o.z());
  if (angle > options_.fov_half_angle)
    return want_reason ? "target not in view: " + num(angle, 4) + " rad off the optical axis (limit " +
                             num(options_.fov_half_angle, 4) + " rad)"
                       : "x";
  if (!obstacles) return "";
  thread_local std::vector<Vec3> pts;
  skeleton(T, J, robot.joint_types(), model_.camera().hand_eye(), pts);
  const double r = options_.link_radius;
  for (size_t i = 1; i < pts.size(); ++i) {
    for (size_t k = 0; k < options_.spheres.size(); ++k) {
      const auto& s = options_.spheres[k];
      if (point_segment_distance(s.center, pts[i - 1], pts[i]) < s.radius + r)
        return want_reason ? "in collision: link " + std::to_string(i - 1) + " touches sphere obstacle " + std::to_string(k)
                           : "x";
    }
    for (size_t k = 0; k < options_.boxes.size(); ++k) {
      const Mat4& inv = box_inv_[k];
      const Vec3 a = inv.topLeftCorner<3, 3>() * pts[i - 1] + inv.block<3, 1>(0, 3);
      const Vec3 b = inv.topLeftCorner<3, 3>() * pts[i] + inv.block<3, 1>(0, 3);
      if (segment_aabb_distance(a, b, options_.boxes[k].half_extents) < r)
        return want_reason ? "in collision: link " + std::to_string(i - 1) + " touches box obstacle " + std::to_string(k)
                           : "x";
    }
  }
  return "";
}

bool WorkspaceChecker::valid(const Eigen::Ref<const Vec>& q) const {
  if (q.size() != model_.dof() || !q.allFinite()) return false;
  return check(q, false).empty();
}

std::string WorkspaceChecker::why_invalid(const Eigen::Ref<const Vec>& q) const {
  model_.robot().check_q(q, "q");
  return check(q, true);
}

bool WorkspaceChecker::motion_valid(const Eigen::Ref<const Vec>& a, const Eigen::Ref<const Vec>& b,
                                    double resolution) const {
  check::positive(resolution, "resolution");
  const double len = (b - a).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(len / resolution)));
  Vec q(a.size());
  for (int i = 0; i <= steps; ++i) {
    const double s = static_cast<double>(i) / steps;
    q = (1.0 - s) * a + s * b;
    if (!valid(q)) return false;
  }
  return true;
}

// ---------------------------------------------------------------- OMPL

namespace {

// OMPL 1.5's samplers draw from ompl::RNG; a sampler seeded per run makes runs reproducible
// without the process-wide seed (which can be set only once).
class SeededSampler : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, std::uint_fast32_t seed) : ob::RealVectorStateSampler(space) {
    rng_.setLocalSeed(seed);
  }
};

template <class P>
class Seeded : public P {
 public:
  Seeded(const ob::SpaceInformationPtr& si, std::uint_fast32_t seed) : P(si) { this->rng_.setLocalSeed(seed); }
};

const std::vector<std::string>& known_planners() {
  static const std::vector<std::string> names = {"rrtconnect", "rrt", "rrtstar", "lazyrrt", "est", "biest"};
  return names;
}

ob::PlannerPtr make_planner(const std::string& name, const ob::SpaceInformationPtr& si, std::uint_fast32_t seed,
                            const PlanOptions& o) {
  if (name == "rrtconnect") {
    auto p = std::make_shared<Seeded<og::RRTConnect>>(si, seed);
    if (o.range > 0) p->setRange(o.range);
    return p;
  }
  if (name == "rrt") {
    auto p = std::make_shared<Seeded<og::RRT>>(si, seed);
    if (o.range > 0) p->setRange(o.range);
    p->setGoalBias(o.goal_bias);
    return p;
  }
  if (name == "rrtstar") {
    auto p = std::make_shared<Seeded<og::RRTstar>>(si, seed);
    if (o.range > 0) p->setRange(o.range);
    p->setGoalBias(o.goal_bias);
    return p;
  }
  if (name == "lazyrrt") {
    auto p = std::make_shared<Seeded<og::LazyRRT>>(si, seed);
    if (o.range > 0) p->setRange(o.range);
    p->setGoalBias(o.goal_bias);
    return p;
  }
  if (name == "est") {
    auto p = std::make_shared<Seeded<og::EST>>(si, seed);
    if (o.range > 0) p->setRange(o.range);
    p->setGoalBias(o.goal_bias);
    return p;
  }
  if (name == "biest") {
    auto p = std::make_shared<Seeded<og::BiEST>>(si, seed);
    if (o.range > 0) p->setRange(o.range);
    return p;
  }
  std::string all;
  for (const auto& n : known_planners()) all += (all.empty() ? "" : ", ") + n;
  throw std::invalid_argument("planner: expected one of " + all + ", got '" + name + "'");
}

struct RunResult {
  bool exact = false;
  RowMat path;        // raw OMPL waypoints, start to goal
  RowMat shortcut;    // after shortcutting (empty when simplification is off)
  int goal = -1;
};

// Largest joint-space distance between points at equal arc-length fractions.
constexpr int kResample = 16;
double path_distance(const RowMat& a, const RowMat& b) { return (a - b).rowwise().norm().maxCoeff(); }

// Random shortcutting with the seeded generator. A shortcut that would bring the path within
// `min_distinct` of the straight line to its goal (already a candidate) is not taken, so that
// in free space simplification shortens paths without collapsing them all onto that line.
RowMat shortcut_path(const RowMat& path, const WorkspaceChecker& checker, double resolution, int attempts,
                     double min_distinct, std::uint64_t seed) {
  std::vector<Vec> pts;
  for (Eigen::Index i = 0; i < path.rows(); ++i) pts.push_back(path.row(i).transpose());
  const RowMat line = resample_path(straight_path(pts.front(), pts.back()), kResample);
  auto to_rows = [&](const std::vector<Vec>& v) {
    RowMat out(v.size(), path.cols());
    for (size_t i = 0; i < v.size(); ++i) out.row(i) = v[i].transpose();
    return out;
  };
  std::mt19937_64 rng(seed);
  for (int a = 0; a < attempts && pts.size() > 2; ++a) {
    std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
    size_t i = pick(rng), j = pick(rng);
    if (i > j) std::swap(i, j);
    if (j < i + 2) continue;
    std::vector<Vec> shorter(pts.begin(), pts.begin() + i + 1);
    shorter.insert(shorter.end(), pts.begin() + j, pts.end());
    if (path_distance(resample_path(to_rows(shorter), kResample), line) < min_distinct) continue;
    if (checker.motion_valid(pts[i], pts[j], resolution)) pts = std::move(shorter);
  }
  return to_rows(pts);
}

// OMPL's messages. Its log level and output handler are process-wide, so vsplan never sets
// the level, per call or at all (that would race with concurrent plans and silence the host's
// own OMPL use): it puts a router in front of whatever handler is installed, and the router
// drops the messages of threads that are running a quiet vsplan plan (thread_local), passing
// everything else on unchanged. When the host installs a handler of its own later, the next
// plan puts the router in front of that one.
thread_local int ompl_messages = 0;   // 0: pass on (not planning for vsplan); 1: drop all; 2: warnings and errors only

class OmplRouter : public ompl::msg::OutputHandler {
 public:
  void log(const std::string& text, ompl::msg::LogLevel level, const char* filename, int line) override {
    if (ompl_messages == 1 || (ompl_messages == 2 && level < ompl::msg::LOG_WARN)) return;
    if (ompl::msg::OutputHandler* next = next_.load()) next->log(text, level, filename, line);
  }
  std::atomic<ompl::msg::OutputHandler*> next_{nullptr};
};

void route_ompl_messages() {
  static OmplRouter router;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  ompl::msg::OutputHandler* current = ompl::msg::getOutputHandler();
  if (current == &router) return;
  router.next_ = current;
  ompl::msg::useOutputHandler(&router);
}

// While alive, OMPL's messages from this thread are vsplan's: dropped, or warnings only.
class OmplMessages {
 public:
  explicit OmplMessages(bool verbose) : saved_(ompl_messages) { ompl_messages = verbose ? 2 : 1; }
  ~OmplMessages() { ompl_messages = saved_; }
  OmplMessages(const OmplMessages&) = delete;
  OmplMessages& operator=(const OmplMessages&) = delete;

 private:
  int saved_;
};

RunResult run_planner(const Model& model, const WorkspaceChecker& checker, const Vec& q_start, const RowMat& goals,
                      const PlanOptions& o, std::uint64_t seed) {
  const OmplMessages messages(o.verbose);
  const int dof = model.dof();
  const Mat& L = model.robot().joint_limits();
  auto space = std::make_shared<ob::RealVectorStateSpace>(dof);
  ob::RealVectorBounds bounds(dof);
  for (int j = 0; j < dof; ++j) {
    bounds.setLow(j, L(j, 0));
    // OMPL requires low < high; a locked joint gets a sliver it can never use (states are checked).
    bounds.setHigh(j, L(j, 1) > L(j, 0) ? L(j, 1) : L(j, 0) + 1e-12);
  }
  space->setBounds(bounds);
  const auto sampler_seed = static_cast<std::uint_fast32_t>(derive_seed(seed, 1, 0) & 0xFFFFFFFFu);
  auto allocations = std::make_shared<std::uint_fast32_t>(0);
  space->setStateSamplerAllocator([sampler_seed, allocations](const ob::StateSpace* s) -> ob::StateSamplerPtr {
    return std::make_shared<SeededSampler>(s, sampler_seed + 7919u * (*allocations)++);
  });
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker([&checker, dof](const ob::State* st) {
    const double* v = st->as<ob::RealVectorStateSpace::StateType>()->values;
    return checker.valid(Eigen::Map<const Vec>(v, dof));
  });
  si->setStateValidityCheckingResolution(std::min(0.5, o.resolution / std::max(1e-12, space->getMaximumExtent())));
  si->setup();

  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  ob::ScopedState<ob::RealVectorStateSpace> start(space);
  for (int j = 0; j < dof; ++j) start[j] = q_start[j];
  pdef->addStartState(start);
  auto goal = std::make_shared<ob::GoalStates>(si);
  for (Eigen::Index g = 0; g < goals.rows(); ++g) {
    ob::ScopedState<ob::RealVectorStateSpace> gs(space);
    for (int j = 0; j < dof; ++j) gs[j] = goals(g, j);
    goal->addState(gs);
  }
  goal->setThreshold(1e-9);
  pdef->setGoal(goal);
  if (o.planner == "rrtstar") {
    // Stop at the first exact solution (the iteration budget bounds the rest).
    auto obj = std::make_shared<ob::PathLengthOptimizationObjective>(si);
    obj->setCostThreshold(ob::Cost(std::numeric_limits<double>::infinity()));
    pdef->setOptimizationObjective(obj);
  }

  auto planner = make_planner(o.planner, si, static_cast<std::uint_fast32_t>(derive_seed(seed, 2, 0) & 0xFFFFFFFFu), o);
  planner->setProblemDefinition(pdef);
  planner->setup();
  // Iteration-bounded, not wall-time: every planner asks the condition once per iteration.
  long calls = 0;
  const long budget = o.max_iterations;
  ob::PlannerTerminationCondition ptc([&calls, budget]() { return ++calls > budget; });
  const ob::PlannerStatus status = planner->solve(ptc);

  RunResult r;
  // OMPL 1.5.2's RRTConnect may report an approximate path grown from the goal tree: only an
  // exact solution that really runs from q_start to a goal counts.
  if (status != ob::PlannerStatus::EXACT_SOLUTION || !pdef->hasExactSolution()) return r;
  auto* path = pdef->getSolutionPath()->as<og::PathGeometric>();
  if (!path || path->getStateCount() < 2) return r;
  RowMat w(path->getStateCount(), dof);
  for (size_t i = 0; i < path->getStateCount(); ++i) {
    const double* v = path->getState(i)->as<ob::RealVectorStateSpace::StateType>()->values;
    for (int j = 0; j < dof; ++j) w(i, j) = v[j];
  }
  if ((w.row(0).transpose() - q_start).norm() > 1e-9) return r;
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (Eigen::Index g = 0; g < goals.rows(); ++g) {
    const double d = (w.row(w.rows() - 1) - goals.row(g)).norm();
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(g);
    }
  }
  if (best < 0 || best_d > 1e-6) return r;
  w.row(0) = q_start.transpose();
  w.row(w.rows() - 1) = goals.row(best);
  r.exact = true;
  r.goal = best;
  r.path = std::move(w);
  if (o.simplify) r.shortcut = shortcut_path(r.path, checker, o.resolution, o.simplify_attempts, o.min_distinct, derive_seed(seed, 3, 0));
  return r;
}

// The first period of the last `seconds` of traj (all of it when shorter; period 0 has no
// update in any case) at which the camera does not see the target at the nominal, or -1. The
// same test as the filter's (docs/method.md s.10: no update where not visible).
int first_unseen_in_tail(const Model& model, const RowMat& traj, double seconds) {
  const int l = static_cast<int>(traj.rows()) - 1;
  const int from = std::max(1, l - static_cast<int>(std::floor(seconds / model.tau() + 1e-9)));
  for (int t = from; t <= l; ++t) {
    const Vec q = traj.row(t).transpose();
    if (!model.camera().visible(model.robot(), q, model.target())) return t;
  }
  return -1;
}

void check_options(const PlanOptions& o) {
  if (o.candidates < 1) throw std::invalid_argument("candidates: expected >= 1, got " + std::to_string(o.candidates));
  if (o.max_iterations < 1) throw std::invalid_argument("max_iterations: expected >= 1, got " + std::to_string(o.max_iterations));
  if (o.max_attempts < 0) throw std::invalid_argument("max_attempts: expected >= 0, got " + std::to_string(o.max_attempts));
  if (o.threads < 0) throw std::invalid_argument("threads: expected >= 0 (0 = all cores), got " + std::to_string(o.threads));
  if (o.ik_attempts < 1) throw std::invalid_argument("ik_attempts: expected >= 1, got " + std::to_string(o.ik_attempts));
  if (o.max_goals < 1) throw std::invalid_argument("max_goals: expected >= 1, got " + std::to_string(o.max_goals));
  if (o.simplify_attempts < 0)
    throw std::invalid_argument("simplify_attempts: expected >= 0, got " + std::to_string(o.simplify_attempts));
  check::positive(o.alpha, "alpha");
  check::positive(o.beta, "beta");
  check::positive(o.resolution, "resolution");
  check::positive(o.ik_tolerance, "ik_tolerance");
  check::non_negative(o.min_distinct, "min_distinct");
  check::non_negative(o.goal_distinct, "goal_distinct");
  check::non_negative(o.range, "range");
  check::non_negative(o.require_visible_s, "require_visible_s");
  if (!(o.limit_fraction == 0.0 || (o.limit_fraction > 0.0 && o.limit_fraction <= 1.0)))
    throw std::invalid_argument("limit_fraction: expected a part of the limits in (0, 1], or 0 for the automatic one, got " +
                                num(o.limit_fraction, 4));
  if (!(o.max_clip_probability >= 0.0 && o.max_clip_probability <= 1.0))
    throw std::invalid_argument("max_clip_probability: expected a probability in [0, 1], got " +
                                num(o.max_clip_probability, 4));
  if (!(std::isfinite(o.hold_s) && o.hold_s <= 3600.0))
    throw std::invalid_argument("hold_s: expected a hold at the goal in [0, 3600] s (negative: from the actuator), got " +
                                num(o.hold_s, 4));
  if (o.check_runs < 0 || o.check_runs > kMaxMonteCarloRuns)
    throw std::invalid_argument("check_runs: expected 0 (no check) to " + std::to_string(kMaxMonteCarloRuns) + ", got " +
                                std::to_string(o.check_runs));
  if (o.check_attempts < 1)
    throw std::invalid_argument("check_attempts: expected >= 1, got " + std::to_string(o.check_attempts));
  if (!(o.goal_bias >= 0.0 && o.goal_bias <= 1.0))
    throw std::invalid_argument("goal_bias: expected a value in [0, 1], got " + num(o.goal_bias, 4));
  if (std::find(known_planners().begin(), known_planners().end(), o.planner) == known_planners().end()) {
    std::string all;
    for (const auto& n : known_planners()) all += (all.empty() ? "" : ", ") + n;
    throw std::invalid_argument("planner: expected one of " + all + ", got '" + o.planner + "'");
  }
}

}  // namespace

std::vector<std::string> planner_names() { return known_planners(); }

TrackerSettings PlanOptions::tracker_settings(int dof) const {
  TrackerSettings t;
  t.alpha = alpha;
  t.beta = beta;
  t.P0 = P0;
  const MotionLimits m = limits.or_defaults(dof);
  t.max_joint_speed = m.max_joint_speed;
  t.max_joint_accel = m.max_joint_accel;
  t.abort_deviation = abort_deviation;
  t.gate_threshold = gate_threshold;
  return t.resolved(dof);
}

const RowMat& PlanResult::best_trajectory() const {
  if (best < 0 || best >= static_cast<int>(candidates.size())) throw std::runtime_error("plan: no best candidate");
  return candidates[best];
}

// ---------------------------------------------------------------- goals

namespace {

// Joint j's value or limit in the unit a user reads: degrees for a revolute joint, m else.
std::string joint_value(const Robot& robot, int j, double v) {
  if (robot.joint_types()[j] == JointType::Prismatic) return num(v, 4) + " m";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << v * 180.0 / M_PI;
  return s.str() + " deg";
}

// Why a capture pose the IK reached is still no goal, in words ("" when none reached it): the
// solution closest to the joint limits and the joint furthest outside them, with its value and
// limits (1-based, as vsplan's messages count joints).
std::string outside_limits(const Robot& robot, const std::vector<IKResult>& results, double tol) {
  const Mat& L = robot.joint_limits();
  double least = std::numeric_limits<double>::infinity();
  int joint = -1, reached = 0;
  double value = 0;
  for (const IKResult& r : results) {
    if (!(r.position_error <= tol && r.orientation_error <= tol) || r.q.size() != robot.dof()) continue;
    ++reached;
    int worst = -1;
    double over = 0;
    for (int j = 0; j < robot.dof(); ++j) {
      const double v = std::max(L(j, 0) - r.q[j], r.q[j] - L(j, 1));
      if (v > over) over = v, worst = j;
    }
    if (worst >= 0 && over < least) least = over, joint = worst, value = r.q[worst];
  }
  if (joint < 0) return "";
  return "the pose is reached only outside the joint limits (" + std::to_string(reached) +
         " solutions): the closest puts joint " + std::to_string(joint + 1) + " '" + robot.joint_names()[joint] +
         "' at " + joint_value(robot, joint, value) + ", outside its limits [" + joint_value(robot, joint, L(joint, 0)) +
         ", " + joint_value(robot, joint, L(joint, 1)) + "]";
}

}  // namespace

GoalSet capture_goals(const Model& model, const Eigen::Ref<const Vec>& q_start, const PlanOptions& o,
                      const WorkspaceChecker& checker) {
  const Robot& robot = model.robot();
  const int dof = robot.dof();
  robot.check_q(q_start, "q_start");
  check_options(o);
  const Mat& L = robot.joint_limits();
  const Mat4& T = model.target();
  const int n = o.ik_attempts;

  // Seeds: q_start, then a Latin hypercube over the joint limits, so the starts cover every
  // IK branch the limits allow.
  std::mt19937_64 rng(derive_seed(o.seed, 10, 0));
  std::vector<Vec> seeds(n, Vec(dof));
  seeds[0] = q_start;
  if (n > 1) {
    for (int j = 0; j < dof; ++j) {
      std::vector<int> perm(n - 1);
      std::iota(perm.begin(), perm.end(), 0);
      std::shuffle(perm.begin(), perm.end(), rng);
      std::uniform_real_distribution<double> u(0.0, 1.0);
      for (int k = 1; k < n; ++k)
        seeds[k][j] = L(j, 0) + (perm[k - 1] + u(rng)) / (n - 1) * (L(j, 1) - L(j, 0));
    }
  }
  std::vector<IKResult> results(n);
  parallel_for(n, resolve_threads(o.threads, n),
               [&](int k) { results[k] = robot.ik(T, seeds[k], derive_seed(o.seed, 11, k), 0, o.ik_tolerance); });

  // Arms with 6 joints or more reach the whole pose; fewer reach the position and as much of
  // the orientation as they can (Robot::ik).
  const bool full_pose = dof >= 6;
  constexpr double kOrientationSlack = 1e-3;  // rad
  double best_reached = std::numeric_limits<double>::infinity();
  for (const IKResult& r : results)
    if (r.position_reached && robot.within_limits(r.q, 1e-9)) best_reached = std::min(best_reached, r.orientation_error);
  GoalSet out;
  out.attempts = n;
  out.best_position_error = std::numeric_limits<double>::infinity();
  out.best_orientation_error = std::numeric_limits<double>::infinity();
  std::vector<Vec> kept;
  for (int k = 0; k < n; ++k) {
    const IKResult& r = results[k];
    if (r.position_error + r.orientation_error < out.best_position_error + out.best_orientation_error) {
      out.best_position_error = r.position_error;
      out.best_orientation_error = r.orientation_error;
    }
    if (!(full_pose ? r.success : r.position_reached) || !robot.within_limits(r.q, 1e-9)) continue;
    // An arm with fewer than 6 joints: only the goals that turn the tool as close to the
    // target's orientation as the best one does (other local optima of the orientation).
    if (!full_pose && r.orientation_error > best_reached + kOrientationSlack) continue;
    ++out.successes;
    out.orientation_error = std::max(out.orientation_error, r.orientation_error);
    bool dup = false;
    for (const auto& q : kept) dup = dup || (q - r.q).norm() < std::max(o.goal_distinct, 1e-12);
    if (dup) continue;
    const std::string why = checker.why_invalid(r.q);
    if (!why.empty()) {
      out.rejected.push_back("IK goal " + std::to_string(kept.size() + out.rejected.size()) + ": " + why);
      kept.push_back(r.q);  // remembered so that its duplicates are not reported again
      continue;
    }
    kept.push_back(r.q);
  }
  std::vector<Vec> good;
  for (const auto& q : kept)
    if (checker.valid(q)) good.push_back(q);
  if (out.successes == 0) {
    const std::string what = std::string("model.target: the capture ") +
                             (full_pose ? "pose (tool frame on the target)" : "position (tool origin on the target's)") +
                             " is unreachable: ";
    const std::string outside = full_pose ? outside_limits(robot, results, o.ik_tolerance) : "";
    if (!outside.empty()) throw std::invalid_argument(what + outside);
    throw std::invalid_argument(what + "inverse kinematics failed in " + std::to_string(n) +
                                " seeded attempts, inside the joint limits or not; best residual " +
                                num(out.best_position_error, 4) + " m, " + num(out.best_orientation_error, 4) + " rad");
  }
  if (good.empty())
    throw std::invalid_argument("model.target: every inverse-kinematics solution of the capture pose is invalid (" +
                                out.rejected.front() + ")");
  std::stable_sort(good.begin(), good.end(),
                   [&](const Vec& a, const Vec& b) { return (a - q_start).norm() < (b - q_start).norm(); });
  if (static_cast<int>(good.size()) > o.max_goals) good.resize(o.max_goals);
  out.q.resize(good.size(), dof);
  for (size_t i = 0; i < good.size(); ++i) out.q.row(i) = good[i].transpose();
  return out;
}

// ---------------------------------------------------------------- plan

PlanResult plan(const Model& model, const Eigen::Ref<const Vec>& q_start_in, const ToleranceBox& box,
                const PlanOptions& options) {
  const auto t_all = std::chrono::steady_clock::now();
  PlanOptions o = options;
  check_options(o);
  const Robot& robot = model.robot();
  const int dof = robot.dof();
  robot.check_q(q_start_in, "q_start");
  const Vec q_start = q_start_in;
  o.limits = o.limits.or_defaults(dof);
  o.limits.validate(dof);
  if (o.P0) {
    // With an uncertain target also the whole state's (docs/method.md s.12).
    const int ns = model.state_size();
    check::spd(*o.P0, ns > dof && o.P0->rows() == ns ? ns : dof, "P0");
  }
  const int threads = resolve_threads(o.threads, std::numeric_limits<int>::max());
  const WorkspaceChecker checker(model, o.workspace);
  {
    const std::string why = checker.why_invalid(q_start);
    if (!why.empty()) throw std::invalid_argument("q_start: " + why);
  }
  route_ompl_messages();

  PlanResult res;
  // ---- goals
  auto t0 = std::chrono::steady_clock::now();
  if (o.q_goals.empty()) {
    GoalSet gs = capture_goals(model, q_start, o, checker);
    res.goals = gs.q;
    res.goal_orientation_error = gs.orientation_error;
    res.rejected = gs.rejected;
  } else {
    std::vector<Vec> good;
    for (size_t g = 0; g < o.q_goals.size(); ++g) {
      const std::string name = o.q_goals.size() == 1 ? "q_goal" : "q_goal[" + std::to_string(g) + "]";
      robot.check_q(o.q_goals[g], name);
      const std::string why = checker.why_invalid(o.q_goals[g]);
      if (!why.empty()) throw std::invalid_argument(name + ": " + why);
      bool dup = false;
      for (const auto& q : good) dup = dup || (q - o.q_goals[g]).norm() < std::max(o.goal_distinct, 1e-12);
      if (!dup) good.push_back(o.q_goals[g]);
    }
    res.goals.resize(good.size(), dof);
    for (size_t i = 0; i < good.size(); ++i) res.goals.row(i) = good[i].transpose();
  }
  res.timing.ik = seconds_since(t0);

  // ---- candidate paths
  t0 = std::chrono::steady_clock::now();
  struct Accepted {
    RowMat path, sampled;
    int goal;
    std::string source;
    std::uint64_t seed;
    RowMat traj;  // time-parameterised already (require_visible_s), else empty
  };
  std::vector<Accepted> accepted;
  auto distinct = [&](const RowMat& sampled) {
    for (const auto& a : accepted)
      if (path_distance(a.sampled, sampled) < o.min_distinct) return false;
    return true;
  };
  // With require_visible_s a path is parameterised as it comes and refused when the target
  // leaves the view in its last seconds; further planner runs then take its place.
  // docs/method.md s.19: candidates are timed at a part of the limits (the tracker keeps them whole).
  const bool automatic = o.limit_fraction == 0.0;
  const double f0 = automatic ? kDefaultLimitFraction : o.limit_fraction;
  auto scaled = [&](const Vec& fv, const Vec& fa) {
    MotionLimits m = o.limits;
    m.max_joint_speed = m.max_joint_speed.cwiseProduct(fv);
    m.max_joint_accel = m.max_joint_accel.cwiseProduct(fa);
    return m;
  };
  // docs/method.md s.20: with a lagged actuator the trajectory holds the goal while the joints
  // settle and the tracker corrects; the prediction covers the hold.
  const double hold_s = o.hold_s >= 0 ? o.hold_s : model.actuator().default_hold();
  res.hold_steps = hold_s > 0 ? static_cast<int>(std::ceil(hold_s / model.tau() - 1e-9)) : 0;
  auto timed_path = [&](const RowMat& path, const MotionLimits& m) {
    return hold_at_goal(time_parameterize(path, model.tau(), m), res.hold_steps);
  };
  auto sees_to_end = [&](Accepted& a) {
    if (!(o.require_visible_s > 0.0)) return true;
    a.traj = timed_path(a.path, scaled(Vec::Constant(dof, f0), Vec::Constant(dof, f0)));
    const int t = first_unseen_in_tail(model, a.traj, o.require_visible_s);
    if (t < 0) return true;
    ++res.visibility_refused;
    res.rejected.push_back("candidate from " + a.source + " to goal " + std::to_string(a.goal) +
                           " refused: the target is not visible at t = " + num(t * model.tau(), 4) + " s (step " +
                           std::to_string(t) + " of " + std::to_string(a.traj.rows() - 1) + "), within the last " +
                           num(o.require_visible_s, 4) + " s (require_visible_s)");
    return false;
  };
  const int want = o.candidates;
  if (o.straight_lines) {
    for (Eigen::Index g = 0; g < res.goals.rows() && static_cast<int>(accepted.size()) < want; ++g) {
      const Vec qg = res.goals.row(g).transpose();
      if (!checker.motion_valid(q_start, qg, o.resolution)) {
        res.rejected.push_back("straight line to goal " + std::to_string(g) + ": invalid on the way");
        continue;
      }
      RowMat p = straight_path(q_start, qg);
      RowMat s = resample_path(p, kResample);
      if (!distinct(s)) {
        res.rejected.push_back("straight line to goal " + std::to_string(g) + ": near-duplicate of another");
        continue;
      }
      Accepted a{p, s, static_cast<int>(g), "straight", 0, RowMat()};
      if (sees_to_end(a)) accepted.push_back(std::move(a));
    }
  }
  std::vector<Accepted> reserve;  // near-duplicates, used only when diversity runs out
  const int max_attempts = o.max_attempts > 0 ? o.max_attempts : 4 * want + 8;
  int next = 0;
  while (static_cast<int>(accepted.size()) < want && next < max_attempts) {
    const int needed = want - static_cast<int>(accepted.size());
    const int batch = std::min(std::max(needed, threads), max_attempts - next);
    std::vector<RunResult> runs(batch);
    std::vector<std::uint64_t> run_seeds(batch);
    for (int b = 0; b < batch; ++b) run_seeds[b] = derive_seed(o.seed, 20, static_cast<std::uint64_t>(next + b));
    parallel_for(batch, threads,
                 [&](int b) { runs[b] = run_planner(model, checker, q_start, res.goals, o, run_seeds[b]); });
    // Accept in attempt order, so the outcome does not depend on the thread count.
    for (int b = 0; b < batch && static_cast<int>(accepted.size()) < want; ++b) {
      ++res.planner_runs;
      RunResult& r = runs[b];
      if (!r.exact) {
        ++res.planner_failures;
        continue;
      }
      if (o.simplify && r.shortcut.rows() > 0) {
        RowMat s = resample_path(r.shortcut, kResample);
        if (distinct(s)) {
          Accepted a{r.shortcut, s, r.goal, o.planner + "+shortcut", run_seeds[b], RowMat()};
          if (sees_to_end(a)) {
            accepted.push_back(std::move(a));
            continue;
          }
        }
      }
      RowMat s = resample_path(r.path, kResample);
      if (distinct(s)) {
        Accepted a{r.path, s, r.goal, o.planner, run_seeds[b], RowMat()};
        if (sees_to_end(a)) accepted.push_back(std::move(a));
        continue;
      }
      ++res.duplicates;
      reserve.push_back({o.simplify && r.shortcut.rows() > 0 ? r.shortcut : r.path, s, r.goal,
                         o.planner + (o.simplify ? "+shortcut" : ""), run_seeds[b], RowMat()});
    }
    next += batch;
  }
  for (size_t k = 0; k < reserve.size() && static_cast<int>(accepted.size()) < want; ++k)
    if (sees_to_end(reserve[k])) accepted.push_back(std::move(reserve[k]));
  if (accepted.empty() && res.visibility_refused > 0)
    throw std::runtime_error("planner: every one of the " + std::to_string(res.visibility_refused) +
                             " candidates found loses the target within its last " + num(o.require_visible_s, 4) +
                             " s (require_visible_s; the last: " + res.rejected.back() + ")");
  if (accepted.empty())
    throw std::runtime_error("planner: no exact solution from " + o.planner + " within max_iterations=" +
                             std::to_string(o.max_iterations) + " in " + std::to_string(res.planner_runs) +
                             " attempts, and no valid straight line to any of the " + std::to_string(res.goals.rows()) +
                             " goal configurations");
  if (static_cast<int>(accepted.size()) < want)
    res.rejected.push_back("only " + std::to_string(accepted.size()) + " of " + std::to_string(want) +
                           " candidates found: " + std::to_string(res.planner_failures) + " of " +
                           std::to_string(res.planner_runs) + " planner runs had no exact solution" +
                           (res.visibility_refused > 0 ? ", " + std::to_string(res.visibility_refused) +
                                                             " candidates lost the target in their last " +
                                                             num(o.require_visible_s, 4) + " s"
                                                       : std::string()));
  res.timing.planning = seconds_since(t0);

  // ---- time parameterisation and evaluation (docs/method.md s.7, s.19): each candidate timed at
  // a part of the limits, propagated, and, in the automatic mode, timed again joint by joint at
  // what its predicted corrections need.
  t0 = std::chrono::steady_clock::now();
  const int n = static_cast<int>(accepted.size());
  const TrackerSettings tracker = o.tracker_settings(dof);
  struct Evaluated {
    RowMat traj;
    Belief belief;
    BeliefValidity validity;
    Vec fv, fa;
    double prob = 0;
    bool no_room = false;
    std::string failure;
  };
  // Time, propagate, score, assess; in the automatic mode at most two more timings.
  auto evaluate = [&](const RowMat& path, const RowMat* timed, Vec fv, Vec fa, bool adapt) {
    Evaluated e;
    try {
      for (int round = 0;; ++round) {
        e.traj = timed && round == 0 ? *timed : timed_path(path, scaled(fv, fa));
        e.belief = propagate(model, e.traj, o.alpha, o.beta, o.P0);
        e.validity = assess_validity(e.belief, tracker);
        e.belief.set_validity(e.validity);
        e.fv = fv;
        e.fa = fa;
        if (!adapt || round == 1) break;
        // Once more only where a joint needs visibly more room (the spread hardly moves with the timing).
        auto [rv, ra] = required_limit_fractions(e.validity, kCorrectionRoom, kMinLimitFraction);
        const bool tighter = ((rv.array() < fv.array() - 0.02) || (ra.array() < fa.array() - 0.02)).any();
        if (!tighter) break;
        fv = fv.cwiseMin(rv);
        fa = fa.cwiseMin(ra);
      }
      auto [rv, ra] = required_limit_fractions(e.validity, kCorrectionRoom, 0.0);
      e.no_room = (rv.array() < kMinLimitFraction).any() || (ra.array() < kMinLimitFraction).any();
      // 3-D or 6-D as the box says (docs/method.md s.11).
      e.prob = success_probability(e.belief, box, o.method, e.belief.steps(), o.probability_seed);
    } catch (const std::exception& ex) {
      e.failure = ex.what();
    }
    return e;
  };
  std::vector<Evaluated> ev(n);
  parallel_for(n, threads, [&](int i) {
    const RowMat* timed = accepted[i].traj.rows() > 0 ? &accepted[i].traj : nullptr;
    ev[i] = evaluate(accepted[i].path, timed, Vec::Constant(dof, f0), Vec::Constant(dof, f0), automatic);
  });
  res.timing.parameterisation = 0.0;   // inside the evaluation since the timing depends on the belief
  std::vector<Belief> kept;
  for (int i = 0; i < n; ++i) {
    if (!ev[i].failure.empty()) {
      res.rejected.push_back("candidate from " + accepted[i].source + " to goal " + std::to_string(accepted[i].goal) +
                             " dropped: " + ev[i].failure);
      continue;
    }
    const int k = static_cast<int>(res.candidates.size());
    res.candidates.push_back(std::move(ev[i].traj));
    res.paths.push_back(std::move(accepted[i].path));
    res.goal_index.push_back(accepted[i].goal);
    res.sources.push_back(accepted[i].source);
    res.seeds.push_back(accepted[i].seed);
    res.validity.push_back(std::move(ev[i].validity));
    res.no_room.push_back(ev[i].no_room ? 1 : 0);
    if (ev[i].no_room)
      res.rejected.push_back("candidate " + std::to_string(k) + " (from " + res.sources.back() + " to goal " +
                             std::to_string(accepted[i].goal) + "): its corrections do not fit inside the limits even at " +
                             num(kMinLimitFraction, 4) + " of them; late clip probability " +
                             num(res.validity.back().late_clip_probability, 4));
    kept.push_back(std::move(ev[i].belief));
  }
  if (res.candidates.empty()) {
    std::string first;
    for (const auto& e : ev) first = first.empty() ? e.failure : first;
    throw std::runtime_error("plan: every candidate trajectory failed evaluation (" + first + ")");
  }
  const int nc = static_cast<int>(res.candidates.size());
  res.probabilities.resize(nc);
  res.speed_fraction.resize(nc, dof);
  res.accel_fraction.resize(nc, dof);
  for (int i = 0, k = 0; i < n; ++i)
    if (ev[i].failure.empty()) {
      res.probabilities[k] = ev[i].prob;
      res.speed_fraction.row(k) = ev[i].fv.transpose();
      res.accel_fraction.row(k) = ev[i].fa.transpose();
      ++k;
    }
  // A candidate whose corrections are likely to clip is ranked after every one that fits (s.19).
  auto rank = [&]() {
    res.ranking.resize(nc);
    std::iota(res.ranking.begin(), res.ranking.end(), 0);
    std::stable_sort(res.ranking.begin(), res.ranking.end(), [&](int a, int b) {
      const bool ca = res.validity[a].late_clip_probability > o.max_clip_probability;
      const bool cb = res.validity[b].late_clip_probability > o.max_clip_probability;
      if (ca != cb) return cb;
      return res.probabilities[a] > res.probabilities[b];
    });
  };
  rank();
  res.best = res.ranking.front();

  // ---- the closed-loop check (docs/method.md s.19)
  if (o.check_runs > 0) {
    PlanCheck& c = res.check;
    c.runs = o.check_runs;
    c.seed = derive_seed(o.seed, 30, 0);
    auto run_check = [&](int k, bool retimed) {
      MonteCarloOptions summary_only;   // the rates are all the check needs: memory O(1) in the runs
      summary_only.kept_runs = 0;
      const Simulation sim = simulate(model, kept[k], box, o.check_runs, c.seed, tracker, threads, summary_only);
      PlanCheckTry t;
      t.candidate = k;
      t.retimed = retimed;
      t.predicted = res.probabilities[k];
      t.runs = sim.runs;
      t.successes = sim.successes;
      t.aborted = sim.aborted;
      t.success_rate = sim.success_rate;
      t.agrees = prediction_agrees(t.predicted, sim.success_rate, sim.runs);
      c.tries.push_back(t);
      return t.agrees;
    };
    int chosen = -1, attempts = 0;
    std::string did;
    const std::vector<int> order = res.ranking;
    for (size_t r = 0; r < order.size() && attempts < o.check_attempts && chosen < 0; ++r) {
      const int k = order[r];
      ++attempts;
      if (run_check(k, false)) {
        chosen = k;
        break;
      }
      if (attempts >= o.check_attempts) break;
      // More room: the same path at 0.6 of the fractions it had (not below the floor).
      const Vec fv = (0.6 * res.speed_fraction.row(k).transpose()).cwiseMax(kMinLimitFraction);
      const Vec fa = (0.6 * res.accel_fraction.row(k).transpose()).cwiseMax(kMinLimitFraction);
      if ((fv - res.speed_fraction.row(k).transpose()).cwiseAbs().maxCoeff() > 1e-9 ||
          (fa - res.accel_fraction.row(k).transpose()).cwiseAbs().maxCoeff() > 1e-9) {
        Evaluated e = evaluate(res.paths[k], nullptr, fv, fa, false);
        if (e.failure.empty()) {
          res.candidates[k] = std::move(e.traj);
          kept[k] = std::move(e.belief);
          res.validity[k] = std::move(e.validity);
          res.probabilities[k] = e.prob;
          res.speed_fraction.row(k) = fv.transpose();
          res.accel_fraction.row(k) = fa.transpose();
          ++attempts;
          if (run_check(k, true)) chosen = k;
        }
      }
    }
    std::ostringstream s;
    s.precision(4);
    const PlanCheckTry* last = nullptr;
    if (chosen < 0) {
      // Nothing agreed: keep the candidate that did best in closed loop, and say so.
      for (const auto& t : c.tries)
        if (!last || t.success_rate > last->success_rate) last = &t;
      chosen = last->candidate;
    } else {
      last = &c.tries.back();
    }
    res.best = chosen;
    c.successes = last->successes;
    c.aborted = last->aborted;
    c.success_rate = last->success_rate;
    c.predicted = last->predicted;
    c.agrees = last->agrees;
    c.confidence_interval = wilson_interval(c.successes, c.runs);
    const PlanCheckTry& first = c.tries.front();
    if (c.tries.size() == 1)
      s << "the best candidate (" << chosen << ") agrees with its closed loop";
    else if (c.agrees)
      s << "candidate " << first.candidate << " was predicted " << 100 * first.predicted << " % but simulated "
        << 100 * first.success_rate << " %; " << (last->retimed ? "re-timed with more room, candidate " : "candidate ")
        << chosen << " agrees (" << c.tries.size() << " checks)";
    else {
      // Say why, as far as the belief and the runs tell (docs/method.md s.19).
      const BeliefValidity& v = res.validity[chosen];
      s << "no candidate's prediction agrees with its closed loop after " << c.tries.size()
        << " checks; kept candidate " << chosen << ", predicted " << 100 * c.predicted << " %, simulated "
        << 100 * c.success_rate << " %: the prediction does not hold for this plan (" << c.aborted << " of "
        << c.runs << " runs aborted, abort probability <= " << 100 * v.abort_probability
        << " %; late corrections clip with probability <= " << 100 * v.late_clip_probability << " %"
        << (res.no_room[chosen] ? ", no room for them inside the limits" : "") << ")";
    }
    c.summary = s.str();
  }
  res.best_belief = kept[res.best];
  if (o.keep_beliefs) res.beliefs = std::move(kept);
  res.timing.evaluation = seconds_since(t0);
  res.timing.total = seconds_since(t_all);
  return res;
}

}  // namespace vsplan
