// The scenario reader: the schema it embeds, its messages (file, line, dotted key), the shipped
// model table, the roll-pitch-yaw convention and the trajectory CSV reader.
#include "vsplan/scenario_file.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>

#include "expect_invalid.hpp"

namespace {

const std::string kData = std::string(VSPLAN_MODEL_DIR) + "/..";

// The small test scenario (tests/data/scenarios/small.toml) with `from` replaced by `to`.
std::string small(const std::string& from = "", const std::string& to = "") {
  std::ifstream f(std::string(VSPLAN_TEST_DATA_DIR) + "/scenarios/small.toml");
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (!from.empty()) text.replace(text.find(from), from.size(), to);
  return text;
}

// The line of `what` in the small scenario.
int line_of(const std::string& what) {
  const std::string text = small();
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(text.find(what)), '\n'));
}

std::string error_of(const std::string& text) {
  try {
    vsplan::read_scenario_table(text, "s.toml");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ScenarioFile, SchemaKeysInOrder) {
  const auto keys = vsplan::scenario_keys();
  ASSERT_GE(keys.size(), 30u);
  EXPECT_EQ(keys.front(), "scenario.name");
  EXPECT_EQ(keys.back(), "output.folder");
}

TEST(ScenarioFile, DefaultsFilledAndIntegersExact) {
  const auto t = vsplan::read_scenario_table(small("seed = 11", "seed = 9223372036854775807"), "s.toml");
  EXPECT_EQ(t.integer("scenario.seed"), 9223372036854775807LL);
  EXPECT_EQ(t.integer("planner.candidates"), 3);
  EXPECT_EQ(t.str("planner.planner"), "rrtconnect");
  EXPECT_FALSE(t.has("camera.k_xy"));  // the engine's CameraNoise default
  EXPECT_EQ(t.lines.at("start.q_deg"), line_of("q_deg = "));
}

TEST(ScenarioFile, MessagesNameFileLineAndKey) {
  EXPECT_EQ(error_of("[motion]\ntau = 0.05\n"),
            "s.toml:2: motion.tau: unknown key (did you mean 'motion.tau_s'?); keys of [motion]: tau_s, joint_noise_std_deg, "
            "max_joint_speed_deg_s, max_joint_accel_deg_s2, actuator, servo_time_constant_s");
  EXPECT_EQ(error_of(small("candidates = 3", "candidates = 0")),
            "s.toml:" + std::to_string(line_of("candidates = 3")) + ": planner.candidates: out of range: expected an integer >= 1 and <= 10000, got 0");
  EXPECT_EQ(error_of(small("method = \"truncation\"", "method = \"bogus\"")),
            "s.toml:" + std::to_string(line_of("method = ")) + ": planner.method: expected one of 'exact', 'truncation', got 'bogus'");
  EXPECT_EQ(error_of("[scenario]\nseed = 1e30\n"),
            "s.toml:2: scenario.seed: out of range: expected an integer >= 0 and <= 9223372036854775807, got 1e+30");
  EXPECT_EQ(error_of(small("runs = 40", "runs = -5")),
            "s.toml:" + std::to_string(line_of("runs = 40")) + ": montecarlo.runs: out of range: expected an integer >= 0 and <= 10000000, got -5");
  EXPECT_NE(error_of("[scenario]\nname = " + std::string(3000, '[') + std::string(3000, ']') + "\n").find("s.toml:2: not valid TOML"),
            std::string::npos);
}

TEST(ScenarioFile, ShippedModelsIncludeTheUrdfOnes) {
  const auto names = vsplan::shipped_model_names(kData);
  EXPECT_NE(std::find(names.begin(), names.end(), "ur5_urdf"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "puma560"), names.end());
  EXPECT_EQ(vsplan::load_shipped_model("ur5_urdf", kData).dof(), 6);
  const auto t = vsplan::read_scenario_table(small(), "s.toml");
  EXPECT_EQ(vsplan::scenario_robot(t, ".", kData).dof(), 6);
}

TEST(ScenarioFile, RollPitchYawAboutFixedAxes) {
  const vsplan::Mat3 R = vsplan::rpy_to_matrix(vsplan::Vec3(0.0, 0.0, M_PI / 2));
  EXPECT_NEAR(R(1, 0), 1.0, 1e-15);
  EXPECT_NEAR(R(0, 1), -1.0, 1e-15);
}

TEST(ScenarioFile, TrajectoryCsvHeaderAndNaN) {
  const std::string path = testing::TempDir() + "/vsplan_nan.csv";
  std::ofstream(path) << "nan,0.1\n0.2,0.3\n";
  try {
    vsplan::read_trajectory_csv(path, 2, 0.05);
    FAIL() << "a NaN row was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(":1: column 1: expected a finite number"), std::string::npos) << e.what();
  }
  std::ofstream(path) << "\xEF\xBB\xBFt_s,q1_rad\n0,0.1\n0.05,0.2\n";
  EXPECT_EQ(vsplan::read_trajectory_csv(path, 1, 0.05).rows(), 2);
  vsplan::test_support::expect_invalid([] { vsplan::read_trajectory_csv("/dev/zero", 1, 0.05); }, "not a regular file");
}
