// A trajectory from a CSV file, bounded and checked (vsplan/scenario_file.hpp).
#include "vsplan/scenario_file.hpp"
#include "detail/format.hpp"

#include "vsplan/files.hpp"

#include <sys/stat.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <sstream>


namespace vsplan {

using detail::num;
using detail::repr;
using detail::quoted;
using detail::printable;

namespace {
}  // namespace

// ---------------------------------------------------------------- trajectory CSV

namespace {
std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

// A cell as a number (decimal, with nan and inf), independent of the C locale.
bool parse_number(const std::string& cell, double& v) {
  std::string c = trim(cell);
  if (!c.empty() && c[0] == '+') c.erase(0, 1);
  if (c.empty() || c[0] == '+') return false;
  const auto r = std::from_chars(c.data(), c.data() + c.size(), v);
  return r.ec == std::errc() && r.ptr == c.data() + c.size();
}

std::vector<std::string> split_cells(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return cells;
}
}  // namespace

RowMat read_trajectory_csv(const std::string& path, int dof, double tau) {
  if (dof < 1) throw std::invalid_argument("dof: expected >= 1, got " + std::to_string(dof));
  if (!(tau > 0) || !std::isfinite(tau)) throw std::invalid_argument("tau: expected a period > 0 s, got " + repr(tau));
  std::string text = read_regular_file(path, "trajectory", kMaxTrajectoryBytes);
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.erase(0, 3);
  if (text.find('\0') != std::string::npos) throw std::invalid_argument(path + ": not a text file (holds NUL bytes); expected a trajectory CSV");
  std::vector<std::vector<double>> rows;
  std::vector<int> row_lines;
  bool header_seen = false, has_time = false;
  int lineno = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty() || line[0] == '#') continue;
    const std::vector<std::string> cells = split_cells(line);
    const std::string where = path + ":" + std::to_string(lineno) + ": ";
    if (!header_seen && rows.empty()) {
      // A header: a first row none of whose cells is a number (a NaN is a number, not a name).
      bool any_number = false;
      double v = 0;
      for (const auto& c : cells) any_number = any_number || parse_number(c, v);
      if (!any_number) {
        header_seen = true;
        const std::string first = trim(cells[0]);
        has_time = !first.empty() && (first[0] == 't' || first[0] == 'T');
        continue;
      }
    }
    std::vector<double> r;
    for (std::size_t j = 0; j < cells.size(); ++j) {
      double v = 0;
      if (!parse_number(cells[j], v))
        throw std::invalid_argument(where + "column " + std::to_string(j + 1) + ": expected a number, got " + quoted(trim(cells[j])));
      if (!std::isfinite(v))
        throw std::invalid_argument(where + "column " + std::to_string(j + 1) + ": expected a finite number, got " + quoted(trim(cells[j])));
      r.push_back(v);
    }
    if (!rows.empty() && r.size() != rows[0].size())
      throw std::invalid_argument(where + "expected " + std::to_string(rows[0].size()) + " columns like the rows before, got " +
                                  std::to_string(r.size()));
    rows.push_back(std::move(r));
    row_lines.push_back(lineno);
  }
  if (rows.empty())
    throw std::invalid_argument(path + (header_seen ? ": holds only a header, no rows; expected at least 2 rows (control periods)"
                                                    : ": empty trajectory file; expected at least 2 rows (control periods)"));
  const int width = static_cast<int>(rows[0].size());
  if (!header_seen) has_time = width == dof + 1;
  const int off = has_time ? 1 : 0;
  if (width - off != dof)
    throw std::invalid_argument(path + ": expected " + std::to_string(dof) + " joint columns (rad) for the " + std::to_string(dof) +
                                "-DOF arm" + (has_time ? " after the time column" : "") + ", got " + std::to_string(width - off));
  if (rows.size() < 2) throw std::invalid_argument(path + ": expected at least 2 rows (control periods), got 1");
  RowMat q(static_cast<Eigen::Index>(rows.size()), dof);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (int j = 0; j < dof; ++j) q(static_cast<Eigen::Index>(i), j) = rows[i][static_cast<std::size_t>(j + off)];
    if (has_time && i > 0) {
      const double dt = rows[i][0] - rows[i - 1][0];
      if (std::abs(dt - tau) > 1e-6 * tau + 1e-9)
        throw std::invalid_argument(path + ":" + std::to_string(row_lines[i]) + ": time column: expected steps of tau = " +
                                    num(tau) + " s (the scenario's motion.tau_s), got " + num(dt) + " s");
    }
  }
  return q;
}

}  // namespace vsplan
