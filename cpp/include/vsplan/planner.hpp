// Planning and selection (docs/method.md s.7): goal configurations from inverse kinematics of the
// capture pose, candidate joint paths from seeded OMPL runs (plus the straight joint-space
// line to every goal), each time-parameterised at tau, evaluated by LQG-MP and the success
// probability, ranked. OMPL stays inside planner.cpp: this header speaks Eigen only.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "vsplan/model.hpp"
#include "vsplan/common.hpp"
#include "vsplan/lqg.hpp"
#include "vsplan/probability.hpp"
#include "vsplan/tracker.hpp"
#include "vsplan/trajectory.hpp"
#include "vsplan/validity.hpp"

namespace vsplan {

/// A sphere in the base frame, m.
struct VSPLAN_EXPORT SphereObstacle {
  Vec3 center = Vec3::Zero();
  double radius = 0.0;
};

/// A box with its own frame: `pose` maps box coordinates to the base frame (4x4 rigid);
/// the box spans +-half_extents (m) along its own axes.
struct VSPLAN_EXPORT BoxObstacle {
  Mat4 pose = Mat4::Identity();
  Vec3 half_extents = Vec3::Zero();
};

/// The workspace validity check of a configuration.
struct VSPLAN_EXPORT WorkspaceOptions {
  std::vector<SphereObstacle> spheres;
  std::vector<BoxObstacle> boxes;
  /// Radius of every link capsule, m (links: see WorkspaceChecker::link_segments).
  double link_radius = 0.05;
  /// The target must lie in front of the camera with its line of sight at most this angle
  /// (rad, in (0, pi/2]) from the optical axis; pi/2 only asks for "in front", which the
  /// measurement model needs anyway.
  double fov_half_angle = 1.5707963267948966;
  /// Throws std::invalid_argument naming the field on bad values.
  void validate() const;
};

/// Validity of configurations for the planner: inside the joint limits, target in view,
/// no link capsule touching an obstacle. Immutable and thread-safe.
class VSPLAN_EXPORT WorkspaceChecker {
 public:
  WorkspaceChecker(const Model& model, const WorkspaceOptions& options);

  /// True when q is valid (see why_invalid).
  bool valid(const Eigen::Ref<const Vec>& q) const;
  /// "" when q is valid, else the reason ("joint 2 = ... outside the limits [...]",
  /// "the target is behind the camera", "the target is 0.9 rad off the optical axis (limit 0.5)",
  /// "link 3 touches sphere obstacle 0", ...).
  std::string why_invalid(const Eigen::Ref<const Vec>& q) const;
  /// Every configuration on the straight segment a -> b at steps of at most `resolution`
  /// (rad, joint-space Euclidean) is valid, ends included.
  bool motion_valid(const Eigen::Ref<const Vec>& a, const Eigen::Ref<const Vec>& b, double resolution) const;
  /// Angle (rad) between the camera's optical axis and the line of sight c_t_o at q, and
  /// whether the target is in front (c_t_o z > 0).
  std::pair<double, bool> view_angle(const Eigen::Ref<const Vec>& q) const;
  /// The link capsules' axes at q, each (start, end) in the base frame, m: the arm's
  /// kinematic skeleton from the base origin through the common normals of consecutive
  /// joint axes (found from the base-frame Jacobian) to the tool point, then the tool point
  /// to the camera. Prismatic joints add no offset of their own.
  std::vector<std::pair<Vec3, Vec3>> link_segments(const Eigen::Ref<const Vec>& q) const;
  bool has_obstacles() const { return !options_.spheres.empty() || !options_.boxes.empty(); }
  const WorkspaceOptions& options() const { return options_; }

 private:
  std::string check(const Eigen::Ref<const Vec>& q, bool want_reason) const;
  Model model_;
  WorkspaceOptions options_;
  std::vector<Mat4> box_inv_;
};

/// The automatic limit fraction (docs/method.md s.19): candidates are first timed at this part of
/// each speed and acceleration limit, then, joint by joint, at what their corrections need.
inline constexpr double kDefaultLimitFraction = 0.75;
/// The room a nominal leaves its corrections, in standard deviations of the correction (s.19).
inline constexpr double kCorrectionRoom = 2.5;
/// The smallest part of a limit the automatic timing gives a nominal; a candidate that would need
/// less has no room for its corrections (PlanResult::no_room).
inline constexpr double kMinLimitFraction = 0.2;

/// One closed-loop check of a candidate (docs/method.md s.19).
struct VSPLAN_EXPORT PlanCheckTry {
  int candidate = -1;          ///< index into PlanResult::candidates (after the check)
  bool retimed = false;        ///< the candidate re-timed with more room before this check
  double predicted = 0;        ///< its predicted success probability (the plan's method)
  long runs = 0, successes = 0, aborted = 0;
  double success_rate = 0;
  bool agrees = false;         ///< prediction_agrees(predicted, success_rate, runs)
};

/// The chosen plan run through the tracker that ships (PlanOptions::check_runs > 0).
struct VSPLAN_EXPORT PlanCheck {
  long runs = 0;               ///< 0: not checked
  std::uint64_t seed = 0;      ///< the Monte Carlo's seed (the same for every try)
  long successes = 0, aborted = 0;
  double success_rate = 0;
  std::pair<double, double> confidence_interval{0.0, 1.0};   ///< Wilson 95 %
  double predicted = 0;        ///< the chosen candidate's predicted probability
  bool agrees = false;
  std::vector<PlanCheckTry> tries;   ///< in order; the last agreeing one (or the best simulated) is chosen
  std::string summary;         ///< what the planner did, in words
};

/// Everything plan() can be told; the defaults are the ones of vsplan.plan.
struct VSPLAN_EXPORT PlanOptions {
  int candidates = 32;                ///< candidate trajectories returned (straight lines included)
  std::uint64_t seed = 0;             ///< seeds IK restarts, every OMPL run and the shortcutting
  std::string planner = "rrtconnect"; ///< one of planner_names()
  /// Goal configurations (each dof); empty: inverse kinematics of the capture pose.
  std::vector<Vec> q_goals;
  double alpha = 1.0, beta = 1.0;     ///< LQR weights, docs/method.md s.3
  std::optional<Mat> P0;              ///< initial filter covariance; default diag(sigma^2)
  ProbabilityMethod method = kDefaultProbabilityMethod;
  std::uint64_t probability_seed = 0; ///< seed of success_probability (exact / Monte Carlo)
  int threads = 0;                    ///< worker threads; 0 = all cores
  /// Time-parameterisation limits; empty vectors: 20 deg/s and 60 deg/s^2 for every joint.
  MotionLimits limits;
  bool simplify = true;               ///< shortcut OMPL paths (kept raw if that would duplicate)
  int simplify_attempts = 40;         ///< random shortcut attempts per path
  WorkspaceOptions workspace;
  int max_iterations = 2000;          ///< planner iterations per OMPL run (not wall time)
  int max_attempts = 0;               ///< OMPL runs at most; 0 = 4 * candidates + 8
  /// Planner step, rad; 0 = OMPL's default (0.2 x the joint space's diagonal, several rad:
  /// candidates then wander far from the capture).
  double range = 0.5;
  double goal_bias = 0.05;            ///< RRT, RRT*, LazyRRT, EST
  double resolution = 0.02;           ///< motion validity checking step, rad
  /// Two paths closer than this (rad, largest joint-space distance between points at equal
  /// arc-length fractions) are near-duplicates.
  double min_distinct = 0.05;
  int ik_attempts = 32;               ///< seeded IK starts (q_start first, then spread over the limits)
  int max_goals = 8;                  ///< goal configurations kept, nearest to q_start first
  double ik_tolerance = 1e-7;         ///< m and rad
  double goal_distinct = 1e-3;        ///< IK solutions closer than this (rad) are one goal
  bool straight_lines = true;         ///< the straight line to every goal as a candidate
  bool keep_beliefs = false;          ///< keep every candidate's Belief (memory ~ l dof^2 each)
  /// The target must be visible (Camera::visible at the nominal configuration, docs/method.md
  /// s.9-10) at every period of the last require_visible_s seconds of each candidate (all of
  /// it when shorter), s, >= 0; 0 = no requirement. A candidate that loses the target there is
  /// refused (PlanResult::visibility_refused) and further planner runs, within max_attempts,
  /// replace it: the filter would make no update where the tracker corrects the final pose.
  double require_visible_s = 0.0;
  bool verbose = false;               ///< let OMPL print warnings and errors
  /// The part of each speed and acceleration limit the nominal may use, in (0, 1]
  /// (docs/method.md s.19); 0 = automatic: kDefaultLimitFraction, then per joint 1 - z s with s
  /// the belief's largest correction std relative to the limit and z = kCorrectionRoom, at least
  /// kMinLimitFraction. The tracker itself keeps the whole limits.
  double limit_fraction = 0.0;
  /// The rest of the tracker the plan is for (with alpha, beta, P0 and `limits`): its abort bound
  /// and gate, for the validity (s.19) and the check.
  double abort_deviation = kDefaultAbortDeviation;
  double gate_threshold = chi_square6_quantile(kDefaultGateProbability);
  /// A candidate whose late_clip_probability (validity.hpp) exceeds this is ranked after every
  /// candidate that fits.
  double max_clip_probability = 0.5;
  /// Closed-loop Monte Carlo runs of the chosen plan (0 = no check; docs/method.md s.19).
  long check_runs = 0;
  /// Periods at the goal appended to every candidate, as seconds (docs/method.md s.20): the
  /// lagging joints settle and the tracker corrects; the prediction covers them. Negative: from
  /// the model's actuator (Actuator::default_hold, 0 for the integrator).
  double hold_s = -1.0;
  /// Checks at most: where one disagrees, the candidate is re-timed with more room and checked
  /// again, then the next candidate in the ranking.
  int check_attempts = 4;
  /// The tracker's settings these options describe (limits resolved).
  TrackerSettings tracker_settings(int dof) const;
};

/// Wall-clock seconds of each stage.
struct VSPLAN_EXPORT PlanTiming {
  double ik = 0, planning = 0, parameterisation = 0, evaluation = 0, total = 0;
};

/// Goal configurations of the capture pose.
struct VSPLAN_EXPORT GoalSet {
  RowMat q;                    ///< (goals x dof), nearest to q_start first
  int attempts = 0;            ///< IK runs
  int successes = 0;           ///< IK runs that converged inside the limits
  double best_position_error = 0, best_orientation_error = 0;  ///< of the best IK run, m and rad
  /// Largest orientation error of the kept goals, rad: 0 (to tolerance) for arms with 6 or more
  /// joints; for fewer, what the arm cannot turn (the position is reached, the orientation as
  /// close as the best IK run gets, goals within 1e-3 rad of it kept).
  double orientation_error = 0;
  std::vector<std::string> rejected;  ///< converged goals dropped by the workspace check, with the reason
};

/// The outcome of plan(): candidates ranked by success probability.
struct VSPLAN_EXPORT PlanResult {
  std::vector<RowMat> candidates;   ///< trajectories, each (l_i+1) x dof, one row per period
  std::vector<RowMat> paths;        ///< the waypoints each was parameterised from
  Vec probabilities;                ///< (candidates)
  std::vector<int> ranking;         ///< candidate indices, most likely first
  int best = -1;
  /// Periods each candidate holds the goal at its end (PlanOptions::hold_s, docs/method.md s.20).
  int hold_steps = 0;
  Belief best_belief;
  std::vector<Belief> beliefs;      ///< every candidate's, with keep_beliefs
  RowMat goals;                     ///< (goals x dof)
  double goal_orientation_error = 0;///< rad, GoalSet::orientation_error of the IK goals (0 with q_goals)
  std::vector<int> goal_index;      ///< the goal row each candidate ends at
  std::vector<std::string> sources; ///< "straight", "<planner>", "<planner>+shortcut"
  std::vector<std::uint64_t> seeds; ///< seed of the OMPL run (0 for straight lines)
  std::vector<std::string> rejected;///< dropped goals, paths and trajectories, with the reason
  int planner_runs = 0, planner_failures = 0, duplicates = 0;
  /// Candidate trajectories refused by PlanOptions::require_visible_s (each also in `rejected`).
  int visibility_refused = 0;
  /// Per candidate: the validity of its prediction for the tracker (docs/method.md s.19).
  std::vector<BeliefValidity> validity;
  /// Per candidate (rows) and joint: the part of the speed and acceleration limit its nominal
  /// was timed at.
  RowMat speed_fraction, accel_fraction;
  /// Per candidate: 1 when its corrections do not fit even at kMinLimitFraction (its
  /// clip_probability says how likely they clip).
  std::vector<std::uint8_t> no_room;
  /// The closed-loop check of the chosen plan (runs = 0 when not asked for).
  PlanCheck check;
  PlanTiming timing;
  const RowMat& best_trajectory() const;
};

/// Planner names plan() accepts.
VSPLAN_EXPORT std::vector<std::string> planner_names();

/// Goal configurations from many seeded IK runs of the capture pose (tool frame on
/// model.target()): inside the limits, valid for `checker`, deduplicated, nearest first.
/// Throws std::invalid_argument("model.target: ... unreachable ... residual ...") if none.
VSPLAN_EXPORT GoalSet capture_goals(const Model& model, const Eigen::Ref<const Vec>& q_start, const PlanOptions& options,
                                    const WorkspaceChecker& checker);

/// The whole planning stage. Throws std::invalid_argument for bad input (q_start outside
/// the limits or invalid, unreachable capture pose, bad options) and std::runtime_error when
/// no candidate is found within the iteration budget. Deterministic under options.seed,
/// whatever options.threads.
VSPLAN_EXPORT PlanResult plan(const Model& model, const Eigen::Ref<const Vec>& q_start, const ToleranceBox& box,
                              const PlanOptions& options = PlanOptions());

}  // namespace vsplan
