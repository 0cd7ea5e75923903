#pragma once
// Reading input files: the one bounded reader of every file vsplan reads (scenarios, models,
// trajectories, URDFs; the Python front end's xacro, YAML and log readers call it too).

#include <cstddef>
#include <string>

#include "vsplan/export.hpp"

namespace vsplan {

/// The largest URDF file read (bytes): real arms are well below 2 MiB.
inline constexpr std::size_t kMaxUrdfBytes = std::size_t{16} << 20;
/// The largest scenario or models.toml file read (bytes).
inline constexpr std::size_t kMaxScenarioBytes = std::size_t{1} << 20;
/// The largest trajectory CSV read (bytes).
inline constexpr std::size_t kMaxTrajectoryBytes = std::size_t{64} << 20;

/// The bytes of the regular file `path`, at most `max_bytes`. Throws std::invalid_argument naming
/// the file and `what` it should be ("scenario", "URDF", ...) when it is missing, a folder, not a
/// regular file (a FIFO is refused at once, never waited on; a device is never read), larger than
/// `max_bytes`, or unreadable.
VSPLAN_EXPORT std::string read_regular_file(const std::string& path, const std::string& what, std::size_t max_bytes);

/// Throws std::invalid_argument naming `path`, the line and the byte when `text` is not UTF-8
/// (a UTF-16 file, recognised by its byte-order mark, is named as such).
VSPLAN_EXPORT void check_utf8(const std::string& text, const std::string& path, const std::string& what);

}  // namespace vsplan
