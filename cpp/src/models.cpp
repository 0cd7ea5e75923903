// Robots by name: the compiled-in DH tables (load_model, vsplan/robot.hpp) and the shipped URDF
// models of the data directory (load_shipped_model, vsplan/scenario_file.hpp).
#include "vsplan/scenario_file.hpp"
#include "detail/format.hpp"

#include "vsplan/files.hpp"

#include <dlfcn.h>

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
#include <set>
#include <sstream>
#include <toml++/toml.h>


namespace vsplan {

using detail::join;

namespace {
namespace fs = std::filesystem;
}  // namespace

// ---------------------------------------------------------------- shipped models

std::string default_data_dir() {
  if (const char* env = std::getenv("VSPLAN_DATA_DIR"); env && *env) return env;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&default_data_dir), &info) && info.dli_fname) {
    std::error_code ec;
    const fs::path lib = fs::weakly_canonical(fs::path(info.dli_fname), ec).parent_path();
    for (const fs::path& d : {lib / ".." / "data", lib / ".." / "share" / "vsplan"})
      if (fs::is_directory(d / "models", ec)) return fs::weakly_canonical(d, ec).string();
  }
  return "";
}

namespace {
struct UrdfModel {
  std::string urdf, base_link, tip_link;
};

std::map<std::string, UrdfModel> urdf_models(const std::string& data_dir) {
  std::map<std::string, UrdfModel> out;
  if (data_dir.empty()) return out;
  const fs::path dir = fs::path(data_dir) / "models";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.path().extension() != ".toml") continue;
    const std::string path = entry.path().string();
    toml::table t;
    try {
      t = toml::parse(std::string_view(read_regular_file(path, "model", kMaxScenarioBytes)), std::string_view(path));
    } catch (const toml::parse_error& e) {
      throw std::invalid_argument(path + ":" + std::to_string(e.source().begin.line) + ": not valid TOML: " +
                                  std::string(e.description()));
    }
    UrdfModel m;
    for (auto [field, dst] : {std::pair<const char*, std::string*>{"urdf", &m.urdf}, {"base_link", &m.base_link}, {"tip_link", &m.tip_link}}) {
      auto v = t.get_as<std::string>(field);
      if (!v) throw std::invalid_argument(path + ": " + field + ": missing; expected a string");
      *dst = v->get();
    }
    m.urdf = (dir / m.urdf).string();
    out[entry.path().stem().string()] = m;
  }
  return out;
}
}  // namespace

std::vector<std::string> shipped_model_names(const std::string& data_dir) {
  std::set<std::string> names;
  for (const auto& n : model_names()) names.insert(n);
  for (const auto& [n, m] : urdf_models(data_dir)) names.insert(n);
  return {names.begin(), names.end()};
}

std::string shipped_model_urdf(const std::string& name, const std::string& data_dir) {
  const auto table = urdf_models(data_dir);
  auto it = table.find(name);
  if (it == table.end()) {
    std::vector<std::string> urdf;
    for (const auto& [n, m] : table) urdf.push_back(n);
    throw std::invalid_argument("name: no shipped URDF model '" + name + "'; URDF models: " + (urdf.empty() ? "none" : join(urdf)));
  }
  std::error_code ec;
  return fs::weakly_canonical(it->second.urdf, ec).string();
}

Robot load_shipped_model(const std::string& name, const std::string& data_dir) {
  for (const auto& n : model_names())
    if (n == name) return load_model(name);
  const auto table = urdf_models(data_dir);
  auto it = table.find(name);
  if (it == table.end())
    throw std::invalid_argument("name: no shipped robot model '" + name + "'; known: " + join(shipped_model_names(data_dir)));
  return Robot::from_urdf(it->second.urdf, it->second.base_link, it->second.tip_link);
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
