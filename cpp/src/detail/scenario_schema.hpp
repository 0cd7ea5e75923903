// What the scenario's schema (scenario_table.cpp) tells the rest of the scenario reader.
// Private to the engine's sources.
#pragma once

#include "vsplan/scenario_file.hpp"

namespace vsplan::detail {

/// Fails (t.fail, naming the key) unless every per-joint list of the schema present in `t`
/// has `dof` entries: the check that needs the arm.
void check_joint_lists(const ScenarioTable& t, int dof);

}  // namespace vsplan::detail
