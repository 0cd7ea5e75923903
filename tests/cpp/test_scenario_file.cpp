// The scenario reader: the schema it embeds, its messages (file, line, dotted key), the shipped
// model table, the roll-pitch-yaw convention and the trajectory CSV reader.
#include "vsplan/scenario_file.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>

#include "expect_invalid.hpp"

namespace {

const std::string kData = std::string(VSPLAN_MODEL_DIR) + "/..";

const char* kBase = R"(
[robot]
model = "puma560"
[camera]
hand_eye_xyz_m = [0.0, 0.05, -0.15]
[target]
goal_deg = [86.0, 52.17, -158.17, -8.0, -82.0, 0.0]
[start]
q_deg = [85.4, 76.4, -156.0, -14.2, -80.8, -3.4]
[motion]
joint_noise_std_deg = [0.01, 0.05, 0.03, 0.02, 0.01, 0.02]
)";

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
  const auto t = vsplan::read_scenario_table(std::string(kBase) + "[scenario]\nseed = 9223372036854775807\n", "s.toml");
  EXPECT_EQ(t.integer("scenario.seed"), 9223372036854775807LL);
  EXPECT_EQ(t.integer("planner.candidates"), 32);
  EXPECT_EQ(t.str("planner.method"), "exact");
  EXPECT_FALSE(t.has("camera.k_xy"));  // the engine's CameraNoise default
  EXPECT_EQ(t.lines.at("start.q_deg"), 9);
}

TEST(ScenarioFile, MessagesNameFileLineAndKey) {
  EXPECT_EQ(error_of("[motion]\ntau = 0.05\n"),
            "s.toml:2: motion.tau: unknown key (did you mean 'motion.tau_s'?); keys of [motion]: tau_s, joint_noise_std_deg, "
            "max_joint_speed_deg_s, max_joint_accel_deg_s2");
  EXPECT_EQ(error_of(std::string(kBase) + "[planner]\ncandidates = 0\n"),
            "s.toml:13: planner.candidates: out of range: expected an integer >= 1 and <= 10000, got 0");
  EXPECT_EQ(error_of(std::string(kBase) + "[planner]\nmethod = \"bogus\"\n"),
            "s.toml:13: planner.method: expected one of 'exact', 'truncation', got 'bogus'");
  EXPECT_EQ(error_of("[scenario]\nseed = 1e30\n"),
            "s.toml:2: scenario.seed: out of range: expected an integer >= 0 and <= 9223372036854775807, got 1e+30");
  EXPECT_EQ(error_of(std::string(kBase) + "[montecarlo]\nruns = -5\n"),
            "s.toml:13: montecarlo.runs: out of range: expected an integer >= 0 and <= 10000000, got -5");
  EXPECT_NE(error_of("[scenario]\nname = " + std::string(3000, '[') + std::string(3000, ']') + "\n").find("s.toml:2: not valid TOML"),
            std::string::npos);
}

TEST(ScenarioFile, ShippedModelsIncludeTheUrdfOnes) {
  const auto names = vsplan::shipped_model_names(kData);
  EXPECT_NE(std::find(names.begin(), names.end(), "ur5_urdf"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "puma560"), names.end());
  EXPECT_EQ(vsplan::load_shipped_model("ur5_urdf", kData).dof(), 6);
  const auto t = vsplan::read_scenario_table(std::string(kBase), "s.toml");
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
