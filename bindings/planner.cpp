#include "vsplan/planner.hpp"

#include "bindings.hpp"
#include "tracker_settings.hpp"

namespace vsplan::py_bindings {

// bindings/trajectory.cpp
MotionLimits motion_limits_from_python(py::handle max_joint_speed, py::handle max_joint_accel, Eigen::Index dof);

namespace {

void add_obstacles(py::handle obstacles, WorkspaceOptions& w) {
  if (obstacles.is_none()) return;
  int k = 0;
  for (auto item : obstacles) {
    if (py::isinstance<SphereObstacle>(item))
      w.spheres.push_back(item.cast<SphereObstacle>());
    else if (py::isinstance<BoxObstacle>(item))
      w.boxes.push_back(item.cast<BoxObstacle>());
    else
      throw std::invalid_argument("obstacles[" + std::to_string(k) + "]: expected a SphereObstacle or a BoxObstacle, got " +
                                  std::string(py::str(py::type::of(item).attr("__name__"))));
    ++k;
  }
}

WorkspaceOptions workspace_options(py::handle obstacles, double link_radius, py::handle fov_half_angle) {
  WorkspaceOptions w;
  add_obstacles(obstacles, w);
  w.link_radius = link_radius;
  if (!fov_half_angle.is_none()) w.fov_half_angle = fov_half_angle.cast<double>();
  w.validate();
  return w;
}

// What one closed-loop check found (a PlanCheck or one of its tries), as the reports carry it.
py::dict check_outcome(long runs, long successes, long aborted, double rate, double predicted, bool agrees) {
  py::dict d;
  d["runs"] = runs;
  d["successes"] = successes;
  d["aborted"] = aborted;
  d["success_rate"] = rate;
  d["predicted"] = predicted;
  d["agrees"] = agrees;
  return d;
}

// One number of every candidate's validity, (candidates,).
Vec per_candidate(const PlanResult& p, double BeliefValidity::*field) {
  Vec c(static_cast<Eigen::Index>(p.validity.size()));
  for (size_t i = 0; i < p.validity.size(); ++i) c[static_cast<Eigen::Index>(i)] = p.validity[i].*field;
  return c;
}

py::list matrices(const std::vector<RowMat>& v) {
  py::list out;
  for (const auto& m : v) out.append(py::cast(m));
  return out;
}

}  // namespace

void bind_planner(py::module_& m) {
  py::class_<SphereObstacle>(m, "SphereObstacle", "A sphere obstacle in the base frame, m.")
      .def(py::init([](py::object center, double radius) {
             SphereObstacle s;
             s.center = to_vec(center, "center", 3);
             check::positive(radius, "radius");
             s.radius = radius;
             return s;
           }),
           py::arg("center"), py::arg("radius"))
      .def_readonly("center", &SphereObstacle::center)
      .def_readonly("radius", &SphereObstacle::radius)
      .def("__repr__", [](const SphereObstacle& s) { return "SphereObstacle(radius=" + std::to_string(s.radius) + ")"; });

  py::class_<BoxObstacle>(m, "BoxObstacle", "A box obstacle: +-half_extents (m) along the axes of its frame `pose` (4, 4).")
      .def(py::init([](py::object center, py::object half_extents, py::object pose) {
             BoxObstacle b;
             if (!pose.is_none()) b.pose = to_transform(pose, "pose");
             if (!center.is_none()) b.pose.block<3, 1>(0, 3) = to_vec(center, "center", 3);
             b.half_extents = to_vec(half_extents, "half_extents", 3);
             for (int i = 0; i < 3; ++i) check::positive(b.half_extents[i], "half_extents");
             return b;
           }),
           py::arg("center"), py::arg("half_extents"), py::arg("pose") = py::none(),
           "center (3,) m (overrides pose's translation; None: use pose), half_extents (3,) m, pose: rotation of the box.")
      .def_readonly("pose", &BoxObstacle::pose)
      .def_readonly("half_extents", &BoxObstacle::half_extents)
      .def("__repr__", [](const BoxObstacle&) { return std::string("BoxObstacle(...)"); });

  py::class_<WorkspaceChecker>(m, "WorkspaceChecker",
                               "Validity of configurations for the planner: joint limits, target in view, no obstacle contact.")
      .def(py::init([](const Model& model, py::object obstacles, double link_radius, py::object fov_half_angle) {
             return WorkspaceChecker(model, workspace_options(obstacles, link_radius, fov_half_angle));
           }),
           py::arg("model"), py::arg("obstacles") = py::none(), py::arg("link_radius") = 0.05,
           py::arg("fov_half_angle") = py::none(),
           "obstacles: list of SphereObstacle / BoxObstacle; link_radius m; fov_half_angle rad (None: in front only).")
      .def("valid", [](const WorkspaceChecker& c, py::object q) { return c.valid(to_vec(q, "q")); }, py::arg("q"),
           "True when q (dof,) is valid.")
      .def("why_invalid", [](const WorkspaceChecker& c, py::object q) { return c.why_invalid(to_vec(q, "q")); },
           py::arg("q"), "'' when q is valid, else the reason.")
      .def(
          "motion_valid",
          [](const WorkspaceChecker& c, py::object a, py::object b, double resolution) {
            return c.motion_valid(to_vec(a, "a"), to_vec(b, "b"), resolution);
          },
          py::arg("a"), py::arg("b"), py::arg("resolution") = 0.02,
          "Every configuration on the segment a -> b at steps <= resolution (rad) is valid.")
      .def("view_angle", [](const WorkspaceChecker& c, py::object q) { return c.view_angle(to_vec(q, "q")); }, py::arg("q"),
           "(angle of the line of sight to the optical axis (rad), target in front).")
      .def(
          "link_segments",
          [](const WorkspaceChecker& c, py::object q) {
            py::list out;
            for (const auto& s : c.link_segments(to_vec(q, "q"))) out.append(py::make_tuple(s.first, s.second));
            return out;
          },
          py::arg("q"), "Link capsule axes at q: list of (start (3,), end (3,)) in the base frame, m.");

  py::class_<PlanResult>(m, "Plan", "Candidate trajectories ranked by success probability (vsplan.plan).")
      .def_property_readonly("candidates", [](const PlanResult& p) { return matrices(p.candidates); },
                             "List of (l_i+1, dof) trajectories, one row per control period, rad.")
      .def_readonly("probabilities", &PlanResult::probabilities, "(candidates,) success probability of each.")
      .def_readonly("best", &PlanResult::best, "Index of the most likely candidate.")
      .def_readonly("hold_steps", &PlanResult::hold_steps,
                    "Periods each candidate holds the goal at its end (hold_s; docs/method.md s.20).")
      .def_property_readonly("best_trajectory", &PlanResult::best_trajectory, "(l+1, dof) the chosen trajectory.")
      .def_property_readonly("best_probability", [](const PlanResult& p) { return p.probabilities[p.best]; })
      .def_readonly("best_belief", &PlanResult::best_belief, "Belief of the chosen trajectory.")
      .def_property_readonly(
          "beliefs",
          [](py::object self) -> py::object {
            const PlanResult& p = self.cast<const PlanResult&>();
            if (p.beliefs.empty()) return py::none();
            py::list out;
            for (const auto& b : p.beliefs) out.append(py::cast(&b, py::return_value_policy::reference_internal, self));
            return out;
          },
          "Every candidate's Belief (keep_beliefs=True), else None.")
      .def_property_readonly("ranking", [](const PlanResult& p) { return p.ranking; }, "Candidate indices, most likely first.")
      .def_readonly("goals", &PlanResult::goals, "(goals, dof) goal configurations, nearest to q_start first.")
      .def_readonly("goal_orientation_error", &PlanResult::goal_orientation_error,
                    "rad: how far the goals' tool orientation is from the target's (0 for arms with 6+ joints;\n"
                    "an arm with fewer reaches the position and turns as close as it can).")
      .def_property_readonly("goal_index", [](const PlanResult& p) { return p.goal_index; },
                             "Goal row each candidate ends at.")
      .def_property_readonly("paths", [](const PlanResult& p) { return matrices(p.paths); },
                             "Waypoints (k_i, dof) each candidate was parameterised from.")
      .def_readonly("sources", &PlanResult::sources, "'straight', '<planner>' or '<planner>+shortcut' per candidate.")
      .def_readonly("seeds", &PlanResult::seeds, "Seed of each candidate's OMPL run (0: straight line).")
      .def_readonly("rejected", &PlanResult::rejected, "Dropped goals, paths and trajectories, with the reason.")
      .def_readonly("planner_runs", &PlanResult::planner_runs)
      .def_readonly("planner_failures", &PlanResult::planner_failures, "Runs with no exact solution in the budget.")
      .def_readonly("duplicates", &PlanResult::duplicates, "Near-duplicate paths dropped.")
      .def_readonly("visibility_refused", &PlanResult::visibility_refused,
                    "Candidates refused for losing the target in their last require_visible_s seconds.")
      .def_property_readonly(
          "timing",
          [](const PlanResult& p) {
            py::dict d;
            d["ik"] = p.timing.ik;
            d["planning"] = p.timing.planning;
            d["parameterisation"] = p.timing.parameterisation;
            d["evaluation"] = p.timing.evaluation;
            d["total"] = p.timing.total;
            return d;
          },
          "Wall-clock seconds: ik, planning, parameterisation, evaluation, total.")
      .def_property_readonly(
          "validity", [](const PlanResult& p) { return p.validity; },
          "Per candidate: the Validity of its prediction for the tracker (docs/method.md s.19).")
      .def_property_readonly(
          "clip_probabilities", [](const PlanResult& p) { return per_candidate(p, &BeliefValidity::clip_probability); },
          "(candidates,) bound on P(a correction reaches a limit) of each (docs/method.md s.19).")
      .def_property_readonly(
          "late_clip_probabilities",
          [](const PlanResult& p) { return per_candidate(p, &BeliefValidity::late_clip_probability); },
          "(candidates,) the same over the steps whose clips persist to the end: what the ranking goes by.")
      .def_readonly("speed_fraction", &PlanResult::speed_fraction,
                    "(candidates, dof) the part of max_joint_speed each candidate's nominal was timed at.")
      .def_readonly("accel_fraction", &PlanResult::accel_fraction,
                    "(candidates, dof) the part of max_joint_accel each candidate's nominal was timed at.")
      .def_property_readonly(
          "no_room",
          [](const PlanResult& p) {
            std::vector<bool> v;
            for (auto x : p.no_room) v.push_back(x != 0);
            return v;
          },
          "Per candidate: its corrections do not fit inside the limits even at the smallest timing fraction.")
      .def_property_readonly(
          "check",
          [](const PlanResult& p) -> py::object {
            const PlanCheck& c = p.check;
            if (c.runs == 0) return py::none();
            py::dict d = check_outcome(c.runs, c.successes, c.aborted, c.success_rate, c.predicted, c.agrees);
            d["seed"] = c.seed;
            d["confidence_interval"] = py::make_tuple(c.confidence_interval.first, c.confidence_interval.second);
            d["candidate"] = p.best;
            d["summary"] = c.summary;
            py::list tries;
            for (const auto& t : c.tries) {
              py::dict e = check_outcome(t.runs, t.successes, t.aborted, t.success_rate, t.predicted, t.agrees);
              e["candidate"] = t.candidate;
              e["retimed"] = t.retimed;
              tries.append(e);
            }
            d["tries"] = tries;
            return d;
          },
          "The closed-loop check of the chosen plan (docs/method.md s.19): dict with runs, success_rate,\n"
          "agrees, predicted, candidate, seed, summary and every try; None when check_runs = 0.")
      .def("__len__", [](const PlanResult& p) { return p.candidates.size(); })
      .def("__repr__", [](const PlanResult& p) {
        return "Plan(candidates=" + std::to_string(p.candidates.size()) + ", best=" + std::to_string(p.best) +
               ", probability=" + std::to_string(p.probabilities.size() ? p.probabilities[p.best] : 0.0) + ")";
      });

  m.def("planner_names", &planner_names, "Planner names vsplan.plan accepts.");

  m.def(
      "plan",
      [](const Model& model, py::object q_start, const ToleranceBox& box, int candidates, std::uint64_t seed,
         const std::string& planner, py::object q_goal, double alpha, double beta, const std::string& method, int threads,
         py::object max_joint_speed, py::object max_joint_accel, bool simplify, py::object obstacles, double link_radius,
         py::object fov_half_angle, int max_iterations, int max_attempts, double range, double min_distinct,
         int ik_attempts, int max_goals, bool straight_lines, py::object P0, bool keep_beliefs,
         std::uint64_t probability_seed, bool verbose,
         double require_visible_s, double limit_fraction, long check_runs, int check_attempts,
         double max_clip_probability, py::object settings, py::object hold_s) {
        const int dof = model.dof();
        PlanOptions o;
        const Vec qs = to_vec(q_start, "q_start", dof);
        o.candidates = candidates;
        o.seed = seed;
        o.planner = planner;
        if (!q_goal.is_none()) {
          py::array_t<double, py::array::c_style | py::array::forcecast> a;
          try {
            a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(q_goal);
          } catch (const py::error_already_set&) {
          }
          if (a && a.ndim() == 2) {
            const Mat g = to_mat(q_goal, "q_goal", -1, dof);
            for (Eigen::Index i = 0; i < g.rows(); ++i) o.q_goals.push_back(g.row(i).transpose());
          } else {
            o.q_goals.push_back(to_vec(q_goal, "q_goal", dof));
          }
        }
        o.alpha = alpha;
        o.beta = beta;
        o.method = parse_probability_method(method);
        o.threads = threads;
        o.limits = motion_limits_from_python(max_joint_speed, max_joint_accel, dof);
        o.simplify = simplify;
        o.workspace = workspace_options(obstacles, link_radius, fov_half_angle);
        o.max_iterations = max_iterations;
        o.max_attempts = max_attempts;
        o.range = range;
        o.min_distinct = min_distinct;
        o.ik_attempts = ik_attempts;
        o.max_goals = max_goals;
        o.straight_lines = straight_lines;
        if (!P0.is_none()) o.P0 = to_mat(P0, "P0");   // (dof, dof) or the whole state's: checked by plan
        o.keep_beliefs = keep_beliefs;
        o.probability_seed = probability_seed;
        o.verbose = verbose;
        o.require_visible_s = require_visible_s;
        o.limit_fraction = limit_fraction;
        o.check_runs = check_runs;
        o.check_attempts = check_attempts;
        o.max_clip_probability = max_clip_probability;
        if (!hold_s.is_none()) o.hold_s = hold_s.cast<double>();
        if (!settings.is_none()) {
          // The rest of the tracker the plan is for: its abort bound and gate, and its limits
          // where none are given here (docs/method.md s.19).
          const TrackerSettings t = settings_from_python(settings, py::dict()).resolved(dof);
          o.abort_deviation = t.abort_deviation;
          o.gate_threshold = t.gate_threshold;
          if (max_joint_speed.is_none() && t.max_joint_speed.size()) o.limits.max_joint_speed = t.max_joint_speed;
          if (max_joint_accel.is_none() && t.max_joint_accel.size()) o.limits.max_joint_accel = t.max_joint_accel;
        }
        py::gil_scoped_release release;
        return plan(model, qs, box, o);
      },
      py::arg("model"), py::arg("q_start"), py::arg("box"), py::arg("candidates") = 32, py::arg("seed") = 0,
      py::arg("planner") = "rrtconnect", py::arg("q_goal") = py::none(), py::arg("alpha") = 1.0, py::arg("beta") = 1.0,
      py::arg("method") = "exact", py::arg("threads") = 0, py::arg("max_joint_speed") = py::none(),
      py::arg("max_joint_accel") = py::none(), py::arg("simplify") = true, py::arg("obstacles") = py::none(),
      py::arg("link_radius") = 0.05, py::arg("fov_half_angle") = py::none(), py::arg("max_iterations") = 2000,
      py::arg("max_attempts") = 0, py::arg("range") = 0.5, py::arg("min_distinct") = 0.05, py::arg("ik_attempts") = 32,
      py::arg("max_goals") = 8, py::arg("straight_lines") = true, py::arg("P0") = py::none(),
      py::arg("keep_beliefs") = false, py::arg("probability_seed") = 0, py::arg("verbose") = false,
      py::arg("require_visible_s") = 0.0, py::arg("limit_fraction") = 0.0, py::arg("check_runs") = 2000,
      py::arg("check_attempts") = 4, py::arg("max_clip_probability") = 0.5, py::arg("settings") = py::none(),
      py::arg("hold_s") = py::none(),
      R"doc(Plan capture trajectories and rank them by success probability (docs/method.md s.7).

Goal configurations: q_goal ((dof,) or (k, dof)), else inverse kinematics of the capture pose
(tool frame on model.target), several branches, nearest to q_start first. Candidates: the
straight joint-space line to each goal, then seeded OMPL runs (planner: see planner_names())
with max_iterations iterations each and step `range` rad (0: OMPL's default), exact solutions only, near-duplicates (closer than
min_distinct rad) replaced; `candidates` in all. Each is time-parameterised at model.tau under
max_joint_speed (rad/s, default 20 deg/s) and max_joint_accel (rad/s^2, default 60 deg/s^2,
inf = none), propagated by LQG-MP (alpha, beta, P0) and scored by success_probability(method,
seed=probability_seed) of the final tool position. obstacles: SphereObstacle / BoxObstacle list,
links as capsules of link_radius m; fov_half_angle: rad, the target's largest angle off the
optical axis (None: in front only). require_visible_s: s; the target must stay visible
(camera.visible at the nominal) over the last require_visible_s of each candidate, the ones that
lose it are refused (plan.visibility_refused, plan.rejected) and further planner runs replace
them; 0 (the default): no requirement.

Room to correct (docs/method.md s.19): each candidate's nominal uses limit_fraction of each
speed and acceleration limit (0, the default: automatic, from the spread of the corrections
LQG-MP predicts), so the tracker's corrections fit inside them; plan.validity says how likely
they still clip, and a candidate with clip_probability above max_clip_probability is ranked after
every one that fits. settings: the TrackerSettings the plan is for (its abort bound and gate; its
limits where max_joint_speed / max_joint_accel are None). check_runs: the chosen plan is run
through that tracker in closed loop (plan.check; 0: no check); where the check disagrees, the
candidate is re-timed with more room and the next candidates tried, check_attempts checks at
most. hold_s: seconds each candidate holds the goal at its end (docs/method.md s.20; None: from
model.actuator, 5 time constants, 0 for the integrator); plan.hold_steps. threads=0: all cores;
the result does not depend on it.
Raises ValueError for bad input (q_start outside the limits or invalid, unreachable capture
pose) and RuntimeError when nothing is found within the iteration budget.)doc");
}

}  // namespace vsplan::py_bindings
