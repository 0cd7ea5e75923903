// TrackerSettings from Python: a vsplan.TrackerSettings and/or keywords naming its fields
// (alpha, beta, P0, max_joint_speed, max_joint_accel, gate_probability or gate_threshold,
// abort_deviation, initial_command, check_limits). The defaults live in the C++ struct only.
#pragma once

#include "bindings.hpp"
#include "vsplan/tracker.hpp"

namespace vsplan::py_bindings {

/// A copy of `settings` (None: the defaults) with the keywords in `kw` applied; a keyword
/// that is None leaves the field as it is. Throws std::invalid_argument naming an unknown
/// keyword or a bad value.
TrackerSettings settings_from_python(py::handle settings, const py::dict& kw);

/// The keywords of TrackerSettings, for error messages.
extern const char* const kTrackerSettingsDoc;

}  // namespace vsplan::py_bindings
