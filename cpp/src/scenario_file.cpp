#include "vsplan/scenario_file.hpp"

#include <Eigen/Geometry>
#include <cctype>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "vsplan/robot.hpp"
#include "vsplan/trajectory.hpp"

namespace vsplan {

// ---------------------------------------------------------------- the TOML subset

namespace {

struct Cursor {
  const std::string& text;
  const std::string& source;
  size_t pos = 0;
  int line = 1;

  [[noreturn]] void fail(const std::string& what) const {
    throw std::invalid_argument(source + ":" + std::to_string(line) + ": " + what);
  }
  bool at_end() const { return pos >= text.size(); }
  char peek() const { return at_end() ? '\0' : text[pos]; }
  char get() {
    const char c = text[pos++];
    if (c == '\n') ++line;
    return c;
  }
  // Spaces and tabs; with newlines also newlines and comments (inside arrays).
  void skip_blank(bool newlines) {
    while (!at_end()) {
      const char c = peek();
      if (c == ' ' || c == '\t' || c == '\r') {
        get();
      } else if (newlines && c == '\n') {
        get();
      } else if (newlines && c == '#') {
        while (!at_end() && peek() != '\n') get();
      } else {
        break;
      }
    }
  }
  // After a value: only blanks and an optional comment until the end of the line.
  void end_of_line() {
    skip_blank(false);
    if (peek() == '#')
      while (!at_end() && peek() != '\n') get();
    if (!at_end() && peek() != '\n') fail(std::string("unexpected '") + peek() + "' after the value");
    if (!at_end()) get();
  }
  std::string bare_key() {
    std::string k;
    while (!at_end() && (std::isalnum(static_cast<unsigned char>(peek())) || peek() == '_' || peek() == '-')) k += get();
    if (k.empty()) fail(std::string("expected a key (letters, digits, _ or -), got '") + (at_end() ? std::string("end of file") : std::string(1, peek())) + "'");
    return k;
  }
  double number() {
    const size_t start = pos;
    while (!at_end() && (std::isalnum(static_cast<unsigned char>(peek())) || peek() == '+' || peek() == '-' ||
                         peek() == '.' || peek() == '_'))
      get();
    std::string tok = text.substr(start, pos - start);
    std::string digits;
    for (size_t i = 0; i < tok.size(); ++i) {
      if (tok[i] == '_') {
        if (i == 0 || i + 1 == tok.size() || !std::isdigit(static_cast<unsigned char>(tok[i - 1])) ||
            !std::isdigit(static_cast<unsigned char>(tok[i + 1])))
          fail("bad number '" + tok + "'");
        continue;
      }
      digits += tok[i];
    }
    if (digits.empty()) fail("expected a value (number, \"string\", true, false or [numbers])");
    // Hex, octal, binary, inf and nan are TOML but not numbers a scenario needs.
    for (char c : digits)
      if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '+' || c == '-' || c == '.' || c == 'e' || c == 'E'))
        fail("expected a finite decimal number, got '" + tok + "'");
    size_t used = 0;
    double v = 0;
    try {
      v = std::stod(digits, &used);
    } catch (const std::exception&) {
      fail("expected a number, got '" + tok + "'");
    }
    if (used != digits.size() || !std::isfinite(v)) fail("expected a finite decimal number, got '" + tok + "'");
    return v;
  }
  std::string basic_string() {
    get();  // opening quote
    std::string s;
    while (true) {
      if (at_end() || peek() == '\n') fail("unterminated string");
      const char c = get();
      if (c == '"') break;
      if (c == '\\') {
        if (at_end()) fail("unterminated string");
        const char e = get();
        switch (e) {
          case '"': s += '"'; break;
          case '\\': s += '\\'; break;
          case 'n': s += '\n'; break;
          case 't': s += '\t'; break;
          case 'r': s += '\r'; break;
          default: fail(std::string("unsupported escape \\") + e + " in a string");
        }
      } else {
        s += c;
      }
    }
    return s;
  }
  TomlValue value() {
    const char c = peek();
    if (c == '"') {
      if (text.compare(pos, 3, "\"\"\"") == 0) fail("multi-line strings are not supported");
      return basic_string();
    }
    if (c == '\'') fail("literal 'strings' are not supported; use \"double quotes\"");
    if (c == '[') {
      get();
      std::vector<double> v;
      while (true) {
        skip_blank(true);
        if (peek() == ']') {
          get();
          break;
        }
        if (at_end()) fail("unterminated array");
        const char d = peek();
        if (d == '"' || d == '[' || d == 't' || d == 'f' || d == '{') fail("expected an array of numbers only");
        v.push_back(number());
        skip_blank(true);
        if (peek() == ',') {
          get();
        } else if (peek() != ']') {
          fail(std::string("expected ',' or ']' in the array, got '") + (at_end() ? std::string("end of file") : std::string(1, peek())) + "'");
        }
      }
      return v;
    }
    if (c == '{') fail("inline tables are not supported");
    if (text.compare(pos, 4, "true") == 0 && !std::isalnum(static_cast<unsigned char>(pos + 4 < text.size() ? text[pos + 4] : ' '))) {
      pos += 4;
      return true;
    }
    if (text.compare(pos, 5, "false") == 0 && !std::isalnum(static_cast<unsigned char>(pos + 5 < text.size() ? text[pos + 5] : ' '))) {
      pos += 5;
      return false;
    }
    return number();
  }
};

}  // namespace

TomlTables parse_toml_subset(const std::string& text, const std::string& source) {
  TomlTables tables;
  Cursor cur{text, source};
  std::string section;
  std::set<std::string> headers;
  tables[section];
  while (true) {
    cur.skip_blank(false);
    if (cur.at_end()) break;
    const char c = cur.peek();
    if (c == '\n') {
      cur.get();
      continue;
    }
    if (c == '#') {
      while (!cur.at_end() && cur.peek() != '\n') cur.get();
      continue;
    }
    if (c == '[') {
      cur.get();
      if (cur.peek() == '[') cur.fail("arrays of tables [[...]] are not supported");
      cur.skip_blank(false);
      section = cur.bare_key();
      cur.skip_blank(false);
      if (cur.peek() == '.') cur.fail("dotted table names are not supported");
      if (cur.peek() != ']') cur.fail("expected ']' after the table name");
      cur.get();
      if (!headers.insert(section).second) cur.fail("table [" + section + "] defined twice");
      tables[section];
      cur.end_of_line();
      continue;
    }
    std::string key;
    if (c == '"') key = cur.basic_string();
    else key = cur.bare_key();
    cur.skip_blank(false);
    if (cur.peek() == '.') cur.fail("dotted keys are not supported");
    if (cur.peek() != '=') cur.fail("expected '=' after the key '" + key + "'");
    cur.get();
    cur.skip_blank(false);
    const int line = cur.line;
    TomlValue v = cur.value();
    auto& table = tables[section];
    if (table.count(key)) {
      cur.line = line;
      cur.fail("key '" + (section.empty() ? key : section + "." + key) + "' defined twice");
    }
    table.emplace(key, std::move(v));
    cur.end_of_line();
  }
  return tables;
}

// ---------------------------------------------------------------- the schema

namespace {

enum class Kind { Str, Int, Float, Bool, Vec };
struct KeySpec {
  const char* name;
  Kind kind;
  int length;  // vectors: > 0 fixed, -1 = dof
};
struct SectionSpec {
  const char* name;
  std::vector<KeySpec> keys;
};

// The sections and keys of python/vsplan/scenario.py's SCHEMA (names, types, lengths).
const std::vector<SectionSpec>& schema() {
  static const std::vector<SectionSpec> s = {
      {"scenario", {{"name", Kind::Str, 0}, {"description", Kind::Str, 0}, {"seed", Kind::Int, 0}}},
      {"robot",
       {{"model", Kind::Str, 0}, {"urdf", Kind::Str, 0}, {"base_link", Kind::Str, 0}, {"tip_link", Kind::Str, 0},
        {"tool_xyz_m", Kind::Vec, 3}, {"tool_rpy_deg", Kind::Vec, 3}}},
      {"camera",
       {{"hand_eye_xyz_m", Kind::Vec, 3}, {"hand_eye_rpy_deg", Kind::Vec, 3}, {"k_xy", Kind::Float, 0},
        {"k_z", Kind::Float, 0}, {"k_rxy", Kind::Float, 0}, {"k_rz", Kind::Float, 0}, {"floor_t_m", Kind::Float, 0},
        {"floor_r_rad", Kind::Float, 0}}},
      {"target", {{"goal_deg", Kind::Vec, -1}, {"xyz_m", Kind::Vec, 3}, {"rpy_deg", Kind::Vec, 3}}},
      {"start", {{"q_deg", Kind::Vec, -1}}},
      {"motion", {{"tau_s", Kind::Float, 0}, {"joint_noise_std_deg", Kind::Vec, -1}, {"max_joint_speed_deg_s", Kind::Vec, -1},
                  {"max_joint_accel_deg_s2", Kind::Vec, -1}}},
      {"tolerance", {{"half_width_mm", Kind::Vec, 3}}},
      {"lqg", {{"alpha", Kind::Float, 0}, {"beta", Kind::Float, 0}, {"p0_std_deg", Kind::Vec, -1}}},
      {"planner", {{"planner", Kind::Str, 0}, {"candidates", Kind::Int, 0}, {"method", Kind::Str, 0}, {"goal", Kind::Str, 0}}},
      {"pbvs", {{"gain", Kind::Float, 0}, {"steps", Kind::Int, 0}}},
      {"montecarlo", {{"runs", Kind::Int, 0}, {"traces", Kind::Int, 0}, {"threads", Kind::Int, 0}}},
      {"output", {{"folder", Kind::Str, 0}}},
  };
  return s;
}

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::Str: return "a string";
    case Kind::Int: return "an integer";
    case Kind::Float: return "a number";
    case Kind::Bool: return "true or false";
    case Kind::Vec: return "an array of numbers";
  }
  return "";
}

const char* value_name(const TomlValue& v) {
  switch (v.index()) {
    case 0: return "a number";
    case 1: return "a string";
    case 2: return "a boolean";
    default: return "an array";
  }
}

class Reader {
 public:
  Reader(const TomlTables& t, const std::string& source) : t_(t), source_(source) { check(); }

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::invalid_argument(source_ + ": " + key + ": " + what);
  }
  bool has(const std::string& sec, const std::string& key) const {
    auto s = t_.find(sec);
    return s != t_.end() && s->second.count(key);
  }
  double number(const std::string& sec, const std::string& key, double def, bool positive, bool non_negative) const {
    if (!has(sec, key)) return def;
    const double v = std::get<double>(t_.at(sec).at(key));
    if ((positive && !(v > 0)) || (non_negative && !(v >= 0)))
      fail(sec + "." + key, std::string("out of range: expected a number ") + (positive ? "> 0" : ">= 0") + ", got " + fmt(v));
    return v;
  }
  std::string str(const std::string& sec, const std::string& key) const {
    return std::get<std::string>(t_.at(sec).at(key));
  }
  Vec vec(const std::string& sec, const std::string& key, int n, bool positive = false, bool non_negative = false) const {
    if (!has(sec, key)) fail(sec + "." + key, "missing; expected a list of " + std::to_string(n) + " numbers");
    const auto& a = std::get<std::vector<double>>(t_.at(sec).at(key));
    if (static_cast<int>(a.size()) != n)
      fail(sec + "." + key, "expected a list of " + std::to_string(n) + " numbers" +
                                (n > 3 ? " (one per joint of the " + std::to_string(n) + "-DOF arm)" : std::string()) +
                                ", got a list of " + std::to_string(a.size()));
    Vec v(n);
    for (int i = 0; i < n; ++i) {
      v[i] = a[i];
      if ((positive && !(a[i] > 0)) || (non_negative && !(a[i] >= 0)))
        fail(sec + "." + key + "[" + std::to_string(i) + "]",
             std::string("out of range: expected a number ") + (positive ? "> 0" : ">= 0") + ", got " + fmt(a[i]));
    }
    return v;
  }
  Vec vec_or(const std::string& sec, const std::string& key, int n, const Vec& def) const {
    return has(sec, key) ? vec(sec, key, n) : def;
  }

 private:
  static std::string fmt(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  }
  void check() const {
    for (const auto& [sec, keys] : t_) {
      if (sec.empty()) {
        if (!keys.empty()) fail(keys.begin()->first, "unknown key at the top level (keys belong in a [section])");
        continue;
      }
      const SectionSpec* spec = nullptr;
      for (const auto& s : schema())
        if (sec == s.name) spec = &s;
      if (!spec) {
        std::string all;
        for (const auto& s : schema()) all += (all.empty() ? "" : ", ") + std::string(s.name);
        throw std::invalid_argument(source_ + ": [" + sec + "]: unknown section; sections: " + all);
      }
      for (const auto& [key, value] : keys) {
        const KeySpec* k = nullptr;
        for (const auto& ks : spec->keys)
          if (key == ks.name) k = &ks;
        if (!k) {
          std::string all;
          for (const auto& ks : spec->keys) all += (all.empty() ? "" : ", ") + std::string(ks.name);
          fail(sec + "." + key, "unknown key; keys of [" + sec + "]: " + all);
        }
        bool ok = false;
        switch (k->kind) {
          case Kind::Str: ok = value.index() == 1; break;
          case Kind::Bool: ok = value.index() == 2; break;
          case Kind::Float: ok = value.index() == 0; break;
          case Kind::Int: ok = value.index() == 0 && std::get<double>(value) == std::floor(std::get<double>(value)); break;
          case Kind::Vec: ok = value.index() == 3; break;
        }
        if (!ok) fail(sec + "." + key, std::string("expected ") + kind_name(k->kind) + ", got " + value_name(value));
        if (k->kind == Kind::Vec && k->length > 0 && static_cast<int>(std::get<3>(value).size()) != k->length)
          fail(sec + "." + key, "expected a list of " + std::to_string(k->length) + " numbers, got a list of " +
                                    std::to_string(std::get<3>(value).size()));
      }
    }
  }
  const TomlTables& t_;
  const std::string& source_;
};

constexpr double kDeg = M_PI / 180.0;

/// R = Rz(yaw) Ry(pitch) Rx(roll), as vsplan.scenario.rpy_to_matrix.
Mat4 xyz_rpy(const Vec& xyz, const Vec& rpy_rad) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(rpy_rad[2], Vec3::UnitZ()) * Eigen::AngleAxisd(rpy_rad[1], Vec3::UnitY()) *
                             Eigen::AngleAxisd(rpy_rad[0], Vec3::UnitX()))
                                .toRotationMatrix();
  T.topRightCorner<3, 1>() = xyz.head<3>();
  return T;
}

std::string parent_dir(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : path.substr(0, slash == 0 ? 1 : slash);
}

void check_limits(const Robot& robot, const Vec& q, const std::string& source, const std::string& key) {
  const Mat& lim = robot.joint_limits();
  for (int i = 0; i < robot.dof(); ++i)
    if (!(q[i] >= lim(i, 0) - 1e-9 && q[i] <= lim(i, 1) + 1e-9)) {
      std::ostringstream s;
      s << source << ": " << key << "[" << i << "]: out of range: expected joint " << i + 1 << " within its limits ["
        << lim(i, 0) / kDeg << ", " << lim(i, 1) / kDeg << "] deg, got " << q[i] / kDeg << " deg";
      throw std::invalid_argument(s.str());
    }
}

}  // namespace

std::vector<std::string> scenario_keys() {
  std::vector<std::string> out;
  for (const auto& sec : schema())
    for (const auto& k : sec.keys) out.push_back(std::string(sec.name) + "." + k.name);
  return out;
}

ScenarioSpec parse_scenario(const std::string& text, const std::string& source, const std::string& base_dir) {
  const TomlTables tables = parse_toml_subset(text, source);
  const Reader r(tables, source);
  ScenarioSpec spec;
  spec.source = source;
  if (r.has("scenario", "seed")) spec.seed = static_cast<std::uint64_t>(r.number("scenario", "seed", 0, false, true));

  // The arm, with its tool.
  const bool has_model = r.has("robot", "model"), has_urdf = r.has("robot", "urdf");
  if (has_model == has_urdf)
    r.fail("robot", std::string("expected exactly one of robot.model (a compiled-in model) or robot.urdf (a file), got ") +
                        (has_model ? "both" : "neither"));
  const Mat4 tool = xyz_rpy(r.vec_or("robot", "tool_xyz_m", 3, Vec::Zero(3)),
                            r.vec_or("robot", "tool_rpy_deg", 3, Vec::Zero(3)) * kDeg);
  std::optional<Robot> robot;
  if (has_model) {
    if (r.has("robot", "base_link") || r.has("robot", "tip_link"))
      r.fail(r.has("robot", "base_link") ? "robot.base_link" : "robot.tip_link", "goes with robot.urdf, not with robot.model");
    const std::string name = r.str("robot", "model");
    try {
      const Robot base = load_model(name);
      robot = base.with_tool(base.tool() * tool);
    } catch (const std::invalid_argument& e) {
      r.fail("robot.model", e.what());
    }
  } else {
    for (const char* k : {"base_link", "tip_link"})
      if (!r.has("robot", k)) r.fail(std::string("robot.") + k, "missing; expected a link name of the URDF (with robot.urdf)");
    std::string path = r.str("robot", "urdf");
    if (path.empty() || path[0] != '/') path = base_dir + "/" + path;
    try {
      robot = Robot::from_urdf(path, r.str("robot", "base_link"), r.str("robot", "tip_link"), tool);
    } catch (const std::invalid_argument& e) {
      r.fail("robot.urdf", e.what());
    }
  }
  const int dof = robot->dof();

  // The camera.
  if (!r.has("camera", "hand_eye_xyz_m")) r.fail("camera.hand_eye_xyz_m", "missing; expected a list of 3 numbers (m)");
  const Mat4 eTc = xyz_rpy(r.vec("camera", "hand_eye_xyz_m", 3), r.vec_or("camera", "hand_eye_rpy_deg", 3, Vec::Zero(3)) * kDeg);
  CameraNoise noise;
  noise.k_xy = r.number("camera", "k_xy", noise.k_xy, false, true);
  noise.k_z = r.number("camera", "k_z", noise.k_z, false, true);
  noise.k_rxy = r.number("camera", "k_rxy", noise.k_rxy, false, true);
  noise.k_rz = r.number("camera", "k_rz", noise.k_rz, false, true);
  noise.floor_t = r.number("camera", "floor_t_m", noise.floor_t, true, false);
  noise.floor_r = r.number("camera", "floor_r_rad", noise.floor_r, true, false);

  // Start and target.
  spec.q_start = r.vec("start", "q_deg", dof) * kDeg;
  check_limits(*robot, spec.q_start, source, "start.q_deg");
  const bool by_goal = r.has("target", "goal_deg"), by_pose = r.has("target", "xyz_m");
  if (by_goal == by_pose)
    r.fail("target", std::string("expected exactly one of target.goal_deg (a capture configuration) or target.xyz_m (a pose), got ") +
                         (by_goal ? "both" : "neither"));
  Mat4 target;
  if (by_goal) {
    if (r.has("target", "rpy_deg")) r.fail("target.rpy_deg", "goes with target.xyz_m, not with target.goal_deg");
    spec.q_goal = r.vec("target", "goal_deg", dof) * kDeg;
    check_limits(*robot, *spec.q_goal, source, "target.goal_deg");
    target = robot->fk(*spec.q_goal);
  } else {
    target = xyz_rpy(r.vec("target", "xyz_m", 3), r.vec_or("target", "rpy_deg", 3, Vec::Zero(3)) * kDeg);
  }

  // Motion and the LQG weights.
  const double tau = r.number("motion", "tau_s", 0.05, true, false);
  if (tau > 10.0) r.fail("motion.tau_s", "out of range: expected a number <= 10, got " + std::to_string(tau));
  const Vec sigma = r.vec("motion", "joint_noise_std_deg", dof, false, true) * kDeg;
  if (r.has("motion", "max_joint_speed_deg_s")) spec.max_joint_speed = r.vec("motion", "max_joint_speed_deg_s", dof, true) * kDeg;
  if (r.has("motion", "max_joint_accel_deg_s2")) spec.max_joint_accel = r.vec("motion", "max_joint_accel_deg_s2", dof, true) * kDeg;
  if (r.has("tolerance", "half_width_mm")) spec.box_half_width = r.vec("tolerance", "half_width_mm", 3, true) * 1e-3;
  spec.alpha = r.number("lqg", "alpha", 1.0, true, false);
  spec.beta = r.number("lqg", "beta", 1.0, true, false);
  if (r.has("lqg", "p0_std_deg")) {
    const Vec s = r.vec("lqg", "p0_std_deg", dof, true) * kDeg;
    spec.P0 = s.cwiseAbs2().asDiagonal();
  } else {
    if (!(sigma.array() > 0).all())
      r.fail("lqg.p0_std_deg", "needed (all > 0) when some of motion.joint_noise_std_deg are 0, since P0 defaults to the joint noise");
    spec.P0 = sigma.cwiseAbs2().asDiagonal();
  }

  try {
    noise.validate();
    spec.model.emplace(*robot, EyeInHandCamera(eTc, noise), target, sigma, tau);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source + ": " + e.what());
  }
  // The target in front of the camera at the start and at the capture pose.
  for (int k = 0; k < 2; ++k) {
    const Mat4 bTe = k == 0 ? robot->fk(spec.q_start) : target;
    const Mat4 cTo = spec.model->camera().camera_to_target(bTe, target);
    try {
      check_target_depth(cTo, k == 0 ? "at the start configuration" : "at the capture pose");
    } catch (const std::invalid_argument& e) {
      r.fail(k == 0 ? "start.q_deg" : "target", std::string(e.what()) + "; check camera.hand_eye_xyz_m / hand_eye_rpy_deg");
    }
  }
  return spec;
}

ScenarioSpec load_scenario(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::invalid_argument(path + ": no such scenario file (or not readable)");
  std::stringstream s;
  s << f.rdbuf();
  return parse_scenario(s.str(), path, parent_dir(path));
}

Vec scenario_goal(const ScenarioSpec& spec) {
  if (spec.q_goal) return *spec.q_goal;
  const Model& m = spec.get_model();
  const IKResult ik = m.robot().ik(m.target(), spec.q_start, spec.seed);
  if (!ik.success)
    throw std::invalid_argument(spec.source + ": target: inverse kinematics of the capture pose did not converge (position error " +
                                std::to_string(ik.position_error) + " m)");
  return ik.q;
}

RowMat straight_trajectory(const ScenarioSpec& spec) {
  const Model& m = spec.get_model();
  const int dof = m.dof();
  MotionLimits limits;
  limits.max_velocity = spec.max_joint_speed.size() == dof ? spec.max_joint_speed : Vec(Vec::Constant(dof, 20.0 * kDeg));
  limits.max_acceleration = spec.max_joint_accel.size() == dof ? spec.max_joint_accel : Vec(Vec::Constant(dof, 60.0 * kDeg));
  return time_parameterize(straight_path(spec.q_start, scenario_goal(spec)), m.tau(), limits);
}

RowMat read_trajectory_csv(const std::string& path, int dof, double tau) {
  std::ifstream f(path);
  if (!f) throw std::invalid_argument(path + ": no such trajectory file (or not readable)");
  std::vector<std::vector<double>> rows;
  std::vector<int> row_lines;
  bool has_time = false, header_seen = false;
  std::string line;
  int lineno = 0;
  while (std::getline(f, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    if (!header_seen && rows.empty()) {
      bool alpha = false;
      for (const auto& c : cells)
        for (char ch : c)
          if (std::isalpha(static_cast<unsigned char>(ch)) && ch != 'e' && ch != 'E') alpha = true;
      if (alpha) {
        header_seen = true;
        std::string first = cells.empty() ? "" : cells[0];
        first.erase(0, first.find_first_not_of(" \t"));
        has_time = !first.empty() && (first[0] == 't' || first[0] == 'T');
        continue;
      }
    }
    std::vector<double> r;
    for (const auto& c : cells) {
      size_t used = 0;
      double v = 0;
      try {
        v = std::stod(c, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || c.find_first_not_of(" \t", used) != std::string::npos || !std::isfinite(v))
        throw std::invalid_argument(path + ":" + std::to_string(lineno) + ": expected comma-separated finite numbers, got '" + c + "'");
      r.push_back(v);
    }
    if (!rows.empty() && r.size() != rows[0].size())
      throw std::invalid_argument(path + ":" + std::to_string(lineno) + ": expected " + std::to_string(rows[0].size()) +
                                  " columns like the rows before, got " + std::to_string(r.size()));
    rows.push_back(std::move(r));
    row_lines.push_back(lineno);
  }
  if (rows.empty()) throw std::invalid_argument(path + ": empty trajectory file");
  const int width = static_cast<int>(rows[0].size());
  if (!header_seen) has_time = width == dof + 1;
  const int off = has_time ? 1 : 0;
  if (width - off != dof)
    throw std::invalid_argument(path + ": expected " + std::to_string(dof) + " joint columns (rad) for the " + std::to_string(dof) +
                                "-DOF arm" + (has_time ? " after the time column" : "") + ", got " + std::to_string(width - off));
  if (rows.size() < 2) throw std::invalid_argument(path + ": expected at least 2 rows (control periods), got 1");
  RowMat q(static_cast<Eigen::Index>(rows.size()), dof);
  for (size_t i = 0; i < rows.size(); ++i) {
    for (int j = 0; j < dof; ++j) q(static_cast<Eigen::Index>(i), j) = rows[i][j + off];
    if (has_time && i > 0) {
      const double dt = rows[i][0] - rows[i - 1][0];
      if (std::abs(dt - tau) > 1e-6 * tau + 1e-9)
        throw std::invalid_argument(path + ":" + std::to_string(row_lines[i]) + ": time column: expected steps of tau = " +
                                    std::to_string(tau) + " s, got " + std::to_string(dt) + " s");
    }
  }
  return q;
}

}  // namespace vsplan
