// A scenario from its checked table: the robot, camera, target, noise and box it names
// (vsplan/scenario_file.hpp).
#include "vsplan/scenario_file.hpp"
#include "detail/format.hpp"
#include "detail/pose6.hpp"
#include "detail/scenario_schema.hpp"

#include "vsplan/point_camera.hpp"

#include <sys/stat.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <sstream>

#include "vsplan/trajectory.hpp"

namespace vsplan {

using detail::num;
using detail::quoted;
using detail::printable;
using detail::join;
using detail::suggest;

namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string parent_dir(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  return p.empty() ? std::string(".") : p.string();
}

// ---------------------------------------------------------------- checks that need the arm

void check_limits(const ScenarioTable& t, const Robot& robot, const Vec& q, const std::string& key) {
  const Mat& lim = robot.joint_limits();
  for (int i = 0; i < robot.dof(); ++i)
    if (!(q[i] >= lim(i, 0) - 1e-9 && q[i] <= lim(i, 1) + 1e-9)) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "out of range: expected joint %d within its limits [%.2f, %.2f] deg, got %.2f deg", i + 1,
                    lim(i, 0) / kDeg, lim(i, 1) / kDeg, q[i] / kDeg);
      t.fail(key + "[" + std::to_string(i) + "]", buf);
    }
}

Vec to_vec(const std::vector<double>& v, double scale = 1.0) {
  Vec out(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) out[static_cast<Eigen::Index>(i)] = v[i] * scale;
  return out;
}

Vec3 to_vec3(const std::vector<double>& v, double scale = 1.0) { return Vec3(v.at(0), v.at(1), v.at(2)) * scale; }

}  // namespace

// ---------------------------------------------------------------- geometry

Mat3 rpy_to_matrix(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Vec3::UnitZ()) * Eigen::AngleAxisd(rpy[1], Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Vec3::UnitX()))
      .toRotationMatrix();
}

Mat4 xyz_rpy_transform(const Vec3& xyz, const Vec3& rpy) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = rpy_to_matrix(rpy);
  T.topRightCorner<3, 1>() = xyz;
  return T;
}

// ---------------------------------------------------------------- the scenario

Robot scenario_robot(const ScenarioTable& t, const std::string& base_dir, const std::string& data_dir,
                     const std::optional<std::string>& urdf_xml) {
  const bool has_model = t.has("robot.model"), has_urdf = t.has("robot.urdf");
  const std::vector<std::string> names = shipped_model_names(data_dir);
  if (has_model == has_urdf)
    t.fail("robot", "expected exactly one of robot.model (a shipped model: " + join(names) +
                        ") or robot.urdf (a file), got " + (has_model ? "both" : "neither"));
  const Mat4 tool = xyz_rpy_transform(to_vec3(t.vec("robot.tool_xyz_m")), to_vec3(t.vec("robot.tool_rpy_deg"), kDeg));
  if (has_model) {
    for (const char* k : {"robot.base_link", "robot.tip_link", "robot.xacro_args", "robot.package_path"})
      if (t.has(k)) t.fail(k, "goes with robot.urdf, not with robot.model");
    const std::string& name = t.str("robot.model");
    if (std::find(names.begin(), names.end(), name) == names.end())
      t.fail("robot.model", "expected a shipped model (" + join(names) + "), got " + quoted(name) + suggest(name, names));
    try {
      const Robot base = load_shipped_model(name, data_dir);
      return base.with_tool(base.tool() * tool);
    } catch (const std::invalid_argument& e) {
      t.fail("robot.model", e.what());
    }
  }
  for (const char* k : {"robot.base_link", "robot.tip_link"})
    if (!t.has(k)) t.fail(k, "missing; expected a link name of the URDF (with robot.urdf)");
  fs::path path(t.str("robot.urdf"));
  if (path.is_relative()) path = fs::path(base_dir) / path;
  std::error_code ec;
  path = fs::absolute(path, ec).lexically_normal();
  if (!fs::is_regular_file(path, ec))
    t.fail("robot.urdf", fs::exists(path, ec) ? quoted(path.string()) + " is not a regular file (a folder, pipe or device)"
                                               : "no such file " + quoted(path.string()));
  const bool xacro = path.extension() == ".xacro";
  if (!xacro && t.has("robot.xacro_args"))
    t.fail("robot.xacro_args", "goes with a .xacro robot.urdf, got " + quoted(path.string()));
  if (xacro && !urdf_xml)
    t.fail("robot.urdf", quoted(path.string()) + " is a xacro file: the Python front end expands it (the xacro "
           "package from PyPI); elsewhere expand it to URDF first (xacro FILE.xacro > FILE.urdf)");
  try {
    if (urdf_xml)
      return Robot::from_urdf_string(*urdf_xml, t.str("robot.base_link"), t.str("robot.tip_link"), tool,
                                     quoted(path.string()));
    return Robot::from_urdf(path.string(), t.str("robot.base_link"), t.str("robot.tip_link"), tool);
  } catch (const std::invalid_argument& e) {
    t.fail("robot.urdf", e.what());
  }
}

namespace {

// camera.model = "points" (docs/method.md s.9): intrinsics, target points, pixel noise, margin;
// the target must be visible at the capture pose.
std::shared_ptr<const Camera> scenario_point_camera(const ScenarioTable& t, const Mat4& hand_eye, const Mat4& target) {
  for (const char* k : {"camera.k_xy", "camera.k_z", "camera.k_rxy", "camera.k_rz", "camera.floor_t_m", "camera.floor_r_rad"})
    if (t.has(k)) t.fail(k, "goes with camera.model = \"paper\"; the points camera's noise is camera.pixel_std_px");
  for (const char* k : {"camera.focal_px", "camera.principal_point_px", "camera.image_size_px", "camera.pixel_std_px"})
    if (!t.has(k)) t.fail(k, "missing; camera.model = \"points\" needs the intrinsics (focal_px, principal_point_px, "
                             "image_size_px) and pixel_std_px");
  const bool by_side = t.has("camera.marker_side_m"), by_points = t.has("camera.points_m");
  if (by_side == by_points)
    t.fail("camera.points_m", std::string("expected exactly one of camera.marker_side_m (a square marker) or camera.points_m, got ") +
                                  (by_side ? "both" : "neither"));
  const auto& size = t.vec("camera.image_size_px");
  for (double v : size)
    if (v != std::floor(v) || v > 1e8) t.fail("camera.image_size_px", "expected whole numbers of pixels, got " + std::to_string(v));
  const auto& f = t.vec("camera.focal_px");
  const auto& c = t.vec("camera.principal_point_px");
  const CameraIntrinsics K(f[0], f[1], c[0], c[1], static_cast<int>(size[0]), static_cast<int>(size[1]));
  Mat P;
  if (by_side) {
    P = PointCamera::square_marker(t.number("camera.marker_side_m"));
    const auto& o = t.vec("camera.marker_xyz_m");
    P.rowwise() += Eigen::RowVector3d(o[0], o[1], o[2]);
  } else {
    const auto& rows = t.matrix("camera.points_m");
    P.resize(static_cast<Eigen::Index>(rows.size()), 3);
    for (size_t i = 0; i < rows.size(); ++i)
      for (int j = 0; j < 3; ++j) P(static_cast<Eigen::Index>(i), j) = rows[i][static_cast<size_t>(j)];
  }
  std::shared_ptr<PointCamera> cam;
  try {
    cam = std::make_shared<PointCamera>(hand_eye, K, P, t.number("camera.pixel_std_px"), t.number("camera.margin_px"));
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    const std::string key = what.rfind("points", 0) == 0     ? (by_side ? "camera.marker_side_m" : "camera.points_m")
                            : what.rfind("margin_px", 0) == 0 ? "camera.margin_px"
                            : what.rfind("pixel_std", 0) == 0 ? "camera.pixel_std_px"
                                                              : "camera";
    t.fail(key, what);
  }
  // At the capture pose the tool frame is on the target: cTo = eTc^-1.
  Vec6 z;
  Mat6 N;
  const Mat J(6, 0);
  if (!cam->evaluate(target, J, target, z, nullptr, &N)) {
    const Mat4 cTo = hand_eye.inverse();
    z << cTo.topRightCorner<3, 1>(), detail::theta_u(cTo.topLeftCorner<3, 3>());
    const std::string why = cam->visibility_problem(z);
    t.fail("target", "expected the target visible to the points camera at the capture pose, got " +
                         (why.empty() ? std::string("a degenerate view of its points") : why) +
                         "; check camera.hand_eye_*, the intrinsics and the target points");
  }
  return cam;
}

}  // namespace

ScenarioSpec scenario_spec(const ScenarioTable& t, const Robot& robot) {
  const int dof = robot.dof();
  detail::check_joint_lists(t, dof);
  ScenarioSpec spec;
  spec.source = t.source;
  spec.seed = static_cast<std::uint64_t>(t.integer("scenario.seed"));
  spec.q_start = to_vec(t.vec("start.q_deg"), kDeg);
  check_limits(t, robot, spec.q_start, "start.q_deg");

  const bool by_goal = t.has("target.goal_deg"), by_pose = t.has("target.xyz_m");
  if (by_goal == by_pose)
    t.fail("target", std::string("expected exactly one of target.goal_deg (a capture configuration) or target.xyz_m (a pose), got ") +
                         (by_goal ? "both" : "neither"));
  if (by_goal) {
    if (t.has("target.rpy_deg")) t.fail("target.rpy_deg", "goes with target.xyz_m, not with target.goal_deg");
    spec.q_goal = to_vec(t.vec("target.goal_deg"), kDeg);
    check_limits(t, robot, *spec.q_goal, "target.goal_deg");
    spec.target = robot.fk(*spec.q_goal);
  } else {
    const Vec3 rpy = t.has("target.rpy_deg") ? to_vec3(t.vec("target.rpy_deg"), kDeg) : Vec3::Zero();
    spec.target = xyz_rpy_transform(to_vec3(t.vec("target.xyz_m")), rpy);
  }
  // An uncertain target (docs/method.md s.12).
  if (t.has("target.prior_std_mm")) spec.target_prior_std.head<3>() = to_vec3(t.vec("target.prior_std_mm"), 1e-3);
  if (t.has("target.prior_std_deg")) spec.target_prior_std.tail<3>() = to_vec3(t.vec("target.prior_std_deg"), kDeg);
  if (t.has("target.offset_mm") || t.has("target.offset_deg")) {
    Vec6 d = Vec6::Zero();
    if (t.has("target.offset_mm")) d.head<3>() = to_vec3(t.vec("target.offset_mm"), 1e-3);
    if (t.has("target.offset_deg")) d.tail<3>() = to_vec3(t.vec("target.offset_deg"), kDeg);
    if (d.tail<3>().norm() >= 180.0 * kDeg)
      t.fail("target.offset_deg", "expected a rotation vector shorter than 180 deg, got " +
                                      std::to_string(d.tail<3>().norm() / kDeg) + " deg");
    spec.target_offset = d;
  }
  if (t.str("planner.goal") == "goal_deg" && !spec.q_goal)
    t.fail("planner.goal", "'goal_deg' needs target.goal_deg, which is not given");

  spec.tool = xyz_rpy_transform(to_vec3(t.vec("robot.tool_xyz_m")), to_vec3(t.vec("robot.tool_rpy_deg"), kDeg));
  spec.hand_eye = xyz_rpy_transform(to_vec3(t.vec("camera.hand_eye_xyz_m")), to_vec3(t.vec("camera.hand_eye_rpy_deg"), kDeg));
  const bool points_camera = t.str("camera.model") == "points";
  // The target in front of the camera at the start and at the capture pose (a points camera
  // may start with the target out of view: docs/method.md s.10).
  for (int k = points_camera ? 1 : 0; k < 2; ++k) {
    const Mat4 bTe = k == 0 ? robot.fk(spec.q_start) : spec.target;
    const Mat4 cTo = (bTe * spec.hand_eye).inverse() * spec.target;
    try {
      check_target_depth(cTo, k == 0 ? "at the start configuration" : "at the capture pose");
    } catch (const std::invalid_argument& e) {
      t.fail(k == 0 ? "start.q_deg" : "target", std::string(e.what()) + "; check camera.hand_eye_xyz_m / hand_eye_rpy_deg");
    }
  }

  // The camera noise: the engine's coefficients where the file gives none.
  for (auto [key, dst] : {std::pair<const char*, double*>{"camera.k_xy", &spec.noise.k_xy}, {"camera.k_z", &spec.noise.k_z},
                          {"camera.k_rxy", &spec.noise.k_rxy}, {"camera.k_rz", &spec.noise.k_rz},
                          {"camera.floor_t_m", &spec.noise.floor_t}, {"camera.floor_r_rad", &spec.noise.floor_r}})
    if (t.has(key)) *dst = t.number(key);

  spec.tau = t.number("motion.tau_s");
  spec.joint_noise_std = to_vec(t.vec("motion.joint_noise_std_deg"), kDeg);
  {
    // docs/method.md s.20: the actuator and its time constants.
    spec.actuator.kind = parse_actuator_kind(t.str("motion.actuator"), "motion.actuator");
    if (t.has("motion.servo_time_constant_s")) {
      if (!spec.actuator.lagged())
        t.fail("motion.servo_time_constant_s", "goes with motion.actuator = \"position_servo\" or \"velocity_lag\", not \"" +
                                                   spec.actuator.name() + "\"");
      spec.actuator.time_constant = to_vec(t.vec("motion.servo_time_constant_s"), 1.0);
    } else if (spec.actuator.lagged()) {
      t.fail("motion.servo_time_constant_s", "needed with motion.actuator = \"" + spec.actuator.name() +
                                                 "\" (one time constant per joint, s; vsplan calibrate joints --write fits it)");
    }
  }
  if (t.has("planner.hold_s")) spec.hold_s = t.number("planner.hold_s");
  if (t.has("motion.max_joint_speed_deg_s")) spec.max_joint_speed = to_vec(t.vec("motion.max_joint_speed_deg_s"), kDeg);
  if (t.has("motion.max_joint_accel_deg_s2")) spec.max_joint_accel = to_vec(t.vec("motion.max_joint_accel_deg_s2"), kDeg);
  spec.box_half_width = to_vec3(t.vec("tolerance.half_width_mm"), 1e-3);
  if (t.has("tolerance.half_angle_deg")) {
    const std::vector<double> a = t.vec("tolerance.half_angle_deg");
    if (a.size() != 1 && a.size() != 3)
      t.fail("tolerance.half_angle_deg", "expected 3 numbers (x, y, z) or 1 for all axes, each > 0 deg, got a list of " +
                                             std::to_string(a.size()));
    spec.box_half_angle = a.size() == 1 ? Vec3::Constant(a[0] * kDeg) : to_vec3(a, kDeg);
  }
  spec.box_orientation = spec.target.topLeftCorner<3, 3>();
  if (t.has("tolerance.rpy_deg")) {
    if (!spec.box_half_angle) t.fail("tolerance.rpy_deg", "goes with tolerance.half_angle_deg, which is not given");
    spec.box_orientation = rpy_to_matrix(to_vec3(t.vec("tolerance.rpy_deg"), kDeg));
  }
  spec.alpha = t.number("lqg.alpha");
  spec.beta = t.number("lqg.beta");
  if (t.has("lqg.gate_probability")) spec.gate_probability = t.number("lqg.gate_probability");
  if (t.has("lqg.abort_deviation_deg")) spec.abort_deviation = t.number("lqg.abort_deviation_deg") * kDeg;
  if (t.has("lqg.p0_std_deg")) {
    spec.P0 = to_vec(t.vec("lqg.p0_std_deg"), kDeg).cwiseAbs2().asDiagonal();
  } else {
    if (!(spec.joint_noise_std.array() > 0).all())
      t.fail("lqg.p0_std_deg", "needed (all > 0) when some of motion.joint_noise_std_deg are 0, since P0 defaults to the joint noise");
    spec.P0 = spec.joint_noise_std.cwiseAbs2().asDiagonal();
  }
  std::shared_ptr<const Camera> camera;
  if (points_camera) {
    camera = scenario_point_camera(t, spec.hand_eye, spec.target);
  } else {
    for (const char* k : {"camera.focal_px", "camera.principal_point_px", "camera.image_size_px", "camera.marker_side_m",
                          "camera.points_m", "camera.pixel_std_px"})
      if (t.has(k)) t.fail(k, "goes with camera.model = \"points\", not with the paper model");
  }
  try {
    spec.noise.validate();
    if (!camera) camera = std::make_shared<EyeInHandCamera>(spec.hand_eye, spec.noise);
    spec.model.emplace(robot, camera, spec.target, spec.joint_noise_std, spec.tau, spec.target_prior_std, spec.actuator);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(t.source + ": " + e.what());
  }
  return spec;
}

ScenarioSpec parse_scenario(const std::string& text, const std::string& source, const std::string& base_dir) {
  const ScenarioTable t = read_scenario_table(text, source);
  return scenario_spec(t, scenario_robot(t, base_dir));
}

ScenarioSpec load_scenario(const std::string& path) {
  const ScenarioTable t = load_scenario_table(path);
  return scenario_spec(t, scenario_robot(t, parent_dir(path)));
}

Vec scenario_goal(const ScenarioSpec& spec) {
  if (spec.q_goal) return *spec.q_goal;
  const Model& m = spec.get_model();
  const IKResult ik = m.robot().ik(m.target(), spec.q_start, spec.seed);
  // An arm with fewer than 6 joints reaches the position and turns as close as it can.
  if (!(m.dof() >= 6 ? ik.success : ik.position_reached))
    throw std::invalid_argument(spec.source + ": target: inverse kinematics of the capture pose did not converge: " + ik.message);
  return ik.q;
}

RowMat straight_trajectory(const ScenarioSpec& spec) {
  const Model& m = spec.get_model();
  MotionLimits limits;
  limits.max_joint_speed = spec.max_joint_speed;
  limits.max_joint_accel = spec.max_joint_accel;
  return time_parameterize(straight_path(spec.q_start, scenario_goal(spec)), m.tau(), limits.or_defaults(m.dof()));
}

}  // namespace vsplan
