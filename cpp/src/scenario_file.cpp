#include "vsplan/scenario_file.hpp"

#include "vsplan/files.hpp"
#include "vsplan/point_camera.hpp"

#include <dlfcn.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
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

#include "vsplan/trajectory.hpp"

namespace vsplan {

// The schema file's text, generated at build time (scenario_schema_text.cpp).
namespace detail {
extern const char* const kScenarioSchemaText;
}

namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr std::size_t kMaxScenarioBytes = 1u << 20;
constexpr std::size_t kMaxTrajectoryBytes = 64u << 20;

// ---------------------------------------------------------------- formatting

// The shortest decimal that reads back as v (Python's repr of a float).
std::string fmt_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  for (int p = 1; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  std::string s = buf;
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

std::string fmt_g(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// The length of the valid UTF-8 sequence at s[i], or 0.
std::size_t utf8_length(const std::string& s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k)
    if ((b(i + k) & 0xC0) != 0x80) return 0;
  if (n == 2 && c < 0xC2) return 0;                                   // overlong
  if (n == 3 && c == 0xE0 && b(i + 1) < 0xA0) return 0;              // overlong
  if (n == 3 && c == 0xED && b(i + 1) >= 0xA0) return 0;             // surrogate
  if (n == 4 && ((c == 0xF0 && b(i + 1) < 0x90) || c > 0xF4 || (c == 0xF4 && b(i + 1) >= 0x90))) return 0;
  return n;
}

// Text for a message: one line, valid UTF-8 (control characters and bad bytes as \xNN).
std::string escaped(const std::string& s, bool quote_chars) {
  std::string out;
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    const std::size_t n = utf8_length(s, i);
    if (n == 1 && c >= 0x20 && c != 0x7f && !(quote_chars && (c == '\\' || c == '\''))) {
      out += static_cast<char>(c);
    } else if (n == 1 && quote_chars && (c == '\\' || c == '\'')) {
      out += '\\';
      out += static_cast<char>(c);
    } else if (n > 1) {
      // C1 controls (U+0080..U+009F) and the line and paragraph separators end lines too.
      const unsigned char d = static_cast<unsigned char>(s[i + 1]);
      const bool breaks = (n == 2 && c == 0xC2 && d < 0xA0) ||
                          (n == 3 && c == 0xE2 && d == 0x80 && (static_cast<unsigned char>(s[i + 2]) & 0xFE) == 0xA8);
      if (breaks) {
        char buf[12];
        std::snprintf(buf, sizeof buf, "\\u%04x", n == 2 ? d : 0x2000 + (static_cast<unsigned char>(s[i + 2]) - 0x80));
        out += buf;
      } else {
        out.append(s, i, n);
      }
      i += n;
      continue;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
    ++i;
  }
  return out;
}

// A string as a one-line quoted literal.
std::string quoted(const std::string& s) { return "'" + escaped(s, true) + "'"; }

// A name from a file, with control characters escaped so that a message stays one line.
std::string printable(const std::string& s) {
  const std::string q = quoted(s);
  return q.find('\\') == std::string::npos ? s : q;
}

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

// Ratcliff-Obershelp similarity (difflib.SequenceMatcher.ratio without junk heuristics).
std::size_t matched(const std::string& a, std::size_t a0, std::size_t a1, const std::string& b, std::size_t b0,
                    std::size_t b1) {
  std::size_t best = 0, ba = a0, bb = b0;
  for (std::size_t i = a0; i < a1; ++i)
    for (std::size_t j = b0; j < b1; ++j) {
      std::size_t k = 0;
      while (i + k < a1 && j + k < b1 && a[i + k] == b[j + k]) ++k;
      if (k > best) best = k, ba = i, bb = j;
    }
  if (best == 0) return 0;
  return best + matched(a, a0, ba, b, b0, bb) + matched(a, ba + best, a1, b, bb + best, b1);
}

double similarity(const std::string& a, const std::string& b) {
  if (a.empty() && b.empty()) return 1.0;
  return 2.0 * static_cast<double>(matched(a, 0, a.size(), b, 0, b.size())) / static_cast<double>(a.size() + b.size());
}

// " (did you mean 'x'?)" for the closest option with similarity >= 0.5, else "".
std::string suggest(const std::string& name, const std::vector<std::string>& options) {
  double best = 0.5;
  std::string pick;
  for (const auto& o : options) {
    const double r = similarity(name, o);
    if (r > best || (r == best && !pick.empty() && o > pick) || (r == best && pick.empty())) best = r, pick = o;
  }
  return pick.empty() ? std::string() : " (did you mean '" + pick + "'?)";
}

// ---------------------------------------------------------------- reading files

std::string parent_dir(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  return p.empty() ? std::string(".") : p.string();
}

// ---------------------------------------------------------------- the schema

enum class Kind { Str, Int, Float, Bool, Vec, Matrix, Table };

struct KeySpec {
  std::string key, section, name, doc;
  Kind kind = Kind::Str;
  std::optional<ScenarioValue> def;
  bool required = false;
  int length = 0;  // vec: > 0 fixed, -1 = dof, 0 = any
  int columns = 0, min_rows = 0;
  std::optional<double> min, max;
  std::optional<std::int64_t> imin, imax;
  bool positive = false, nonempty = false;
  std::vector<std::string> choices;
};

struct Schema {
  std::vector<KeySpec> keys;
  std::vector<std::string> sections;  // in order of first appearance
  const KeySpec* find(const std::string& section, const std::string& name) const {
    for (const auto& k : keys)
      if (k.section == section && k.name == name) return &k;
    return nullptr;
  }
  bool has_section(const std::string& s) const { return std::find(sections.begin(), sections.end(), s) != sections.end(); }
  std::vector<std::string> names_in(const std::string& section) const {
    std::vector<std::string> out;
    for (const auto& k : keys)
      if (k.section == section) out.push_back(k.name);
    return out;
  }
  std::vector<std::string> dotted_in(const std::string& section) const {
    std::vector<std::string> out;
    for (const auto& k : keys)
      if (k.section == section) out.push_back(k.key);
    return out;
  }
  std::vector<std::string> all() const {
    std::vector<std::string> out;
    for (const auto& k : keys) out.push_back(k.key);
    return out;
  }
};

std::optional<double> as_double(const toml::node* n) {
  if (!n) return std::nullopt;
  if (auto v = n->as_integer()) return static_cast<double>(v->get());
  if (auto v = n->as_floating_point()) return v->get();
  return std::nullopt;
}

// A default value from the schema, converted as a file's value would be.
ScenarioValue schema_value(const toml::node& n, const KeySpec& k) {
  const auto bad = [&] { return std::logic_error("scenario schema: " + k.key + ": default of the wrong type"); };
  switch (k.kind) {
    case Kind::Str:
      if (auto v = n.as_string()) return v->get();
      throw bad();
    case Kind::Bool:
      if (auto v = n.as_boolean()) return v->get();
      throw bad();
    case Kind::Int:
      if (auto v = n.as_integer()) return v->get();
      throw bad();
    case Kind::Float:
      if (auto d = as_double(&n)) return *d;
      throw bad();
    case Kind::Vec: {
      const toml::array* a = n.as_array();
      if (!a) throw bad();
      std::vector<double> out;
      for (const auto& e : *a) {
        auto d = as_double(&e);
        if (!d) throw bad();
        out.push_back(*d);
      }
      return out;
    }
    case Kind::Matrix: {
      const toml::array* a = n.as_array();
      if (!a) throw bad();
      std::vector<std::vector<double>> out;
      for (const auto& row : *a) {
        const toml::array* r = row.as_array();
        if (!r) throw bad();
        out.emplace_back();
        for (const auto& e : *r) {
          auto d = as_double(&e);
          if (!d) throw bad();
          out.back().push_back(*d);
        }
      }
      return out;
    }
    case Kind::Table: {
      const toml::table* t = n.as_table();
      if (!t) throw bad();
      std::map<std::string, std::string> out;
      for (const auto& [name, v] : *t) {
        if (!v.as_string()) throw bad();
        out[std::string(name.str())] = v.as_string()->get();
      }
      return out;
    }
  }
  throw bad();
}

Schema parse_schema(const std::string& text) {
  toml::table doc;
  try {
    doc = toml::parse(std::string_view(text), std::string_view("scenario_schema.toml"));
  } catch (const toml::parse_error& e) {
    throw std::logic_error("scenario schema: line " + std::to_string(e.source().begin.line) + ": " +
                           std::string(e.description()));
  }
  Schema s;
  const toml::array* entries = doc["key"].as_array();
  if (!entries) throw std::logic_error("scenario schema: expected [[key]] entries");
  static const std::set<std::string> fields = {"key", "type", "doc", "default", "required", "length", "columns",
                                               "min_rows", "min", "max", "positive", "choices", "nonempty",
                                               "engine_default"};
  for (const auto& e : *entries) {
    const toml::table* t = e.as_table();
    if (!t) throw std::logic_error("scenario schema: each [[key]] is a table");
    KeySpec k;
    k.key = t->get_as<std::string>("key") ? t->get_as<std::string>("key")->get() : "";
    const std::size_t dot = k.key.find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == k.key.size() || k.key.find('.', dot + 1) != std::string::npos)
      throw std::logic_error("scenario schema: key '" + k.key + "': expected \"section.name\"");
    k.section = k.key.substr(0, dot);
    k.name = k.key.substr(dot + 1);
    for (const auto& [f, v] : *t)
      if (!fields.count(std::string(f.str())))
        throw std::logic_error("scenario schema: " + k.key + ": unknown field '" + std::string(f.str()) + "'");
    const std::string type = t->get_as<std::string>("type") ? t->get_as<std::string>("type")->get() : "";
    static const std::map<std::string, Kind> kinds = {{"str", Kind::Str},       {"int", Kind::Int},
                                                      {"float", Kind::Float},   {"bool", Kind::Bool},
                                                      {"vec", Kind::Vec},       {"matrix", Kind::Matrix},
                                                      {"table", Kind::Table}};
    if (!kinds.count(type)) throw std::logic_error("scenario schema: " + k.key + ": unknown type '" + type + "'");
    k.kind = kinds.at(type);
    if (auto d = t->get_as<std::string>("doc")) k.doc = d->get();
    if (auto r = t->get_as<bool>("required")) k.required = r->get();
    if (auto p = t->get_as<bool>("positive")) k.positive = p->get();
    if (auto p = t->get_as<bool>("nonempty")) k.nonempty = p->get();
    if (const toml::node* l = t->get("length")) {
      if (auto n = l->as_integer()) k.length = static_cast<int>(n->get());
      else if (l->as_string() && l->as_string()->get() == "dof") k.length = -1;
      else throw std::logic_error("scenario schema: " + k.key + ": length is a number or \"dof\"");
    }
    if (auto c = t->get_as<std::int64_t>("columns")) k.columns = static_cast<int>(c->get());
    if (auto c = t->get_as<std::int64_t>("min_rows")) k.min_rows = static_cast<int>(c->get());
    for (const char* bound : {"min", "max"}) {
      const toml::node* b = t->get(bound);
      if (!b) continue;
      auto& dst = bound[1] == 'i' ? k.min : k.max;
      auto& idst = bound[1] == 'i' ? k.imin : k.imax;
      if (k.kind == Kind::Int) {
        if (!b->as_integer()) throw std::logic_error("scenario schema: " + k.key + ": integer bounds for an int");
        idst = b->as_integer()->get();
      }
      dst = as_double(b);
      if (!dst) throw std::logic_error(std::string("scenario schema: ") + k.key + ": " + bound + " is a number");
    }
    if (const toml::array* c = t->get_as<toml::array>("choices"))
      for (const auto& v : *c) k.choices.push_back(v.as_string() ? v.as_string()->get() : "");
    if (const toml::node* d = t->get("default")) k.def = schema_value(*d, k);
    if (s.find(k.section, k.name)) throw std::logic_error("scenario schema: " + k.key + " listed twice");
    if (!s.has_section(k.section)) s.sections.push_back(k.section);
    s.keys.push_back(std::move(k));
  }
  return s;
}

const Schema& schema() {
  static const Schema s = parse_schema(detail::kScenarioSchemaText);
  return s;
}

// ---------------------------------------------------------------- checking one value

std::string expected(const KeySpec& k) {
  std::string what;
  switch (k.kind) {
    case Kind::Str: what = "a string"; break;
    case Kind::Int: what = "an integer"; break;
    case Kind::Float: what = "a number"; break;
    case Kind::Bool: what = "true or false"; break;
    case Kind::Vec:
      what = "a list of " + (k.length == -1 ? std::string("dof") : k.length > 0 ? std::to_string(k.length) : std::string("any")) +
             " numbers";
      break;
    case Kind::Matrix: what = "a list of rows of " + std::to_string(k.columns) + " numbers"; break;
    case Kind::Table: what = "a table of strings, {name = \"value\"}"; break;
  }
  if (!k.choices.empty()) {
    std::vector<std::string> q;
    for (const auto& c : k.choices) q.push_back(quoted(c));
    what = "one of " + join(q);
  }
  if (k.nonempty) what = "a non-empty string";
  std::vector<std::string> range;
  if (k.positive) range.push_back("> 0");
  if (k.imin) range.push_back(">= " + std::to_string(*k.imin));
  else if (k.min) range.push_back(">= " + fmt_g(*k.min));
  if (k.imax) range.push_back("<= " + std::to_string(*k.imax));
  else if (k.max) range.push_back("<= " + fmt_g(*k.max));
  if (!range.empty()) what += std::string(k.kind == Kind::Vec || k.kind == Kind::Matrix ? " each " : " ") + join(range, " and ");
  return what;
}

// The range part alone, for one number: "a number > 0", "an integer >= 1".
std::string expected_number(const KeySpec& k) {
  KeySpec one = k;
  one.kind = k.kind == Kind::Int ? Kind::Int : Kind::Float;
  one.choices.clear();
  return expected(one);
}

std::string describe(const toml::node& n) {
  if (n.is_table()) return "a table";
  if (auto a = n.as_array()) return "a list of " + std::to_string(a->size());
  if (auto s = n.as_string()) return "str " + quoted(s->get());
  if (auto i = n.as_integer()) return "int " + std::to_string(i->get());
  if (auto f = n.as_floating_point()) return "float " + fmt_double(f->get());
  if (auto b = n.as_boolean()) return std::string("bool ") + (b->get() ? "true" : "false");
  return "a date or time";
}

std::string shown(const toml::node& n) {
  if (auto i = n.as_integer()) return std::to_string(i->get());
  if (auto f = n.as_floating_point()) return fmt_double(f->get());
  return describe(n);
}

class Checker {
 public:
  Checker(const std::string& source, bool with_lines) : source_(source), with_lines_(with_lines) {}

  [[noreturn]] void fail(const toml::node* at, const std::string& key, const std::string& what) const {
    std::string where = source_;
    if (with_lines_ && at && at->source().begin.line > 0) where += ":" + std::to_string(at->source().begin.line);
    throw std::invalid_argument(where + ": " + key + ": " + what);
  }

  bool in_range(double x, const KeySpec& k) const {
    return !((k.positive && !(x > 0)) || (k.min && x < *k.min) || (k.max && x > *k.max));
  }

  double element(const toml::node& e, const KeySpec& k, const std::string& dotted) const {
    const auto d = as_double(&e);
    if (!d) fail(&e, dotted, "expected a number, got " + describe(e));
    if (!std::isfinite(*d)) fail(&e, dotted, "expected a finite number, got " + shown(e));
    if (!in_range(*d, k)) fail(&e, dotted, "out of range: expected " + expected_number(k) + ", got " + shown(e));
    return *d;
  }

  ScenarioValue value(const toml::node& n, const KeySpec& k) const {
    const std::string& dotted = k.key;
    const auto type_error = [&]() { fail(&n, dotted, "expected " + expected(k) + ", got " + describe(n)); };
    switch (k.kind) {
      case Kind::Str: {
        if (!n.as_string()) type_error();
        const std::string& v = n.as_string()->get();
        if (!k.choices.empty() && std::find(k.choices.begin(), k.choices.end(), v) == k.choices.end())
          fail(&n, dotted, "expected " + expected(k) + ", got " + quoted(v) + suggest(v, k.choices));
        if (k.nonempty && v.find_first_not_of(" \t") == std::string::npos)
          fail(&n, dotted, "expected a non-empty string, got " + quoted(v));
        return v;
      }
      case Kind::Bool:
        if (!n.as_boolean()) type_error();
        return n.as_boolean()->get();
      case Kind::Int: {
        std::int64_t v = 0;
        if (auto i = n.as_integer()) {
          v = i->get();
        } else if (auto f = n.as_floating_point()) {
          const double x = f->get();
          if (!std::isfinite(x) || x != std::floor(x)) type_error();
          // An integral float beyond the int64 range is out of range, not a wrong type.
          if (!(x >= -9.2233720368547758e18 && x < 9.2233720368547758e18))
            fail(&n, dotted, "out of range: expected " + expected(k) + ", got " + shown(n));
          v = static_cast<std::int64_t>(x);
        } else {
          type_error();
        }
        if ((k.positive && v <= 0) || (k.imin && v < *k.imin) || (k.imax && v > *k.imax))
          fail(&n, dotted, "out of range: expected " + expected(k) + ", got " + shown(n));
        return v;
      }
      case Kind::Float: {
        const auto d = as_double(&n);
        if (!d) type_error();
        if (!std::isfinite(*d)) fail(&n, dotted, "expected " + expected(k) + ", got " + shown(n) + " (not finite)");
        if (!in_range(*d, k)) fail(&n, dotted, "out of range: expected " + expected(k) + ", got " + shown(n));
        return *d;
      }
      case Kind::Vec: {
        const toml::array* a = n.as_array();
        if (!a) type_error();
        std::vector<double> out;
        // Types first, then the length, then the ranges (a list of the wrong length is
        // reported as such even when an element is also out of range).
        for (std::size_t i = 0; i < a->size(); ++i) {
          const toml::node& e = *a->get(i);
          const auto d = as_double(&e);
          const std::string at = dotted + "[" + std::to_string(i) + "]";
          if (!d) fail(&e, at, "expected a number, got " + describe(e));
          if (!std::isfinite(*d)) fail(&e, at, "expected a finite number, got " + shown(e));
          out.push_back(*d);
        }
        if (k.length > 0 && static_cast<int>(a->size()) != k.length)
          fail(&n, dotted, "expected " + expected(k) + ", got a list of " + std::to_string(a->size()));
        for (std::size_t i = 0; i < a->size(); ++i) element(*a->get(i), k, dotted + "[" + std::to_string(i) + "]");
        return out;
      }
      case Kind::Matrix: {
        const toml::array* a = n.as_array();
        if (!a) type_error();
        if (static_cast<int>(a->size()) < k.min_rows)
          fail(&n, dotted, "expected at least " + std::to_string(k.min_rows) + " rows of " + std::to_string(k.columns) +
                               " numbers, got " + std::to_string(a->size()));
        std::vector<std::vector<double>> out;
        for (std::size_t i = 0; i < a->size(); ++i) {
          const toml::node& row = *a->get(i);
          const std::string at = dotted + "[" + std::to_string(i) + "]";
          const toml::array* r = row.as_array();
          if (!r || (k.columns > 0 && static_cast<int>(r->size()) != k.columns))
            fail(&row, at, "expected a list of " + std::to_string(k.columns) + " numbers, got " + describe(row));
          out.emplace_back();
          for (std::size_t j = 0; j < r->size(); ++j)
            out.back().push_back(element(*r->get(j), k, at + "[" + std::to_string(j) + "]"));
        }
        return out;
      }
      case Kind::Table: {
        const toml::table* t = n.as_table();
        if (!t) type_error();
        std::map<std::string, std::string> out;
        for (const auto& [name, v] : *t) {
          const std::string at = dotted + "." + printable(std::string(name.str()));
          if (!v.as_string()) fail(&v, at, "expected a string, got " + describe(v));
          out[std::string(name.str())] = v.as_string()->get();
        }
        return out;
      }
    }
    type_error();
    return {};
  }

 private:
  const std::string& source_;
  bool with_lines_;
};

int line_of(const toml::node& n) { return static_cast<int>(n.source().begin.line); }

// The earliest line of a node or of anything inside it (implicit tables have no line).
int first_line(const toml::node& n) {
  int best = line_of(n) > 0 ? line_of(n) : std::numeric_limits<int>::max();
  if (auto t = n.as_table())
    for (const auto& [k, v] : *t) best = std::min(best, first_line(v));
  return best;
}

void check_unknown(const toml::table& doc, const Checker& c) {
  const Schema& s = schema();
  // Report the problem that comes first in the file.
  int best_line = std::numeric_limits<int>::max();
  std::function<void()> report;
  const auto consider = [&](int line, std::function<void()> f) {
    if (!report || line < best_line) best_line = line, report = std::move(f);
  };
  for (const auto& [sk, node] : doc) {
    const std::string sec = printable(std::string(sk.str()));
    const toml::node* np = &node;
    if (!node.is_table()) {
      if (s.has_section(sec)) {
        consider(first_line(node), [&c, np, sec] {
          c.fail(np, sec, "expected a table [" + sec + "], got " + describe(*np));
        });
        continue;
      }
      // A key at the top level: perhaps it belongs in a section.
      std::vector<std::string> homes;
      for (const auto& k : s.keys)
        if (k.name == sec) homes.push_back(k.key);
      const std::string hint = !homes.empty() ? " (did you mean '" + homes[0] + "'?)" : suggest(sec, s.all());
      consider(first_line(node), [&c, np, sec, hint] { c.fail(np, sec, "unknown key at the top level" + hint); });
      continue;
    }
    if (!s.has_section(sec)) {
      const std::string msg = "unknown section" + suggest(sec, s.sections) + "; sections: " + join(s.sections);
      consider(first_line(node), [&c, np, sec, msg] { c.fail(np, "[" + sec + "]", msg); });
      continue;
    }
    for (const auto& [kk, value] : *node.as_table()) {
      const std::string key = printable(std::string(kk.str()));
      if (s.find(sec, key)) continue;
      const std::string dotted = sec + "." + key;
      // The same key in another section is the likeliest slip, then a near spelling.
      std::string hint;
      for (const auto& k : s.keys)
        if (k.name == key && hint.empty()) hint = " (did you mean '" + k.key + "'?)";
      if (hint.empty()) hint = suggest(dotted, s.dotted_in(sec));
      if (hint.empty()) hint = suggest(dotted, s.all());
      const std::string msg = "unknown key" + hint + "; keys of [" + sec + "]: " + join(s.names_in(sec));
      const toml::node* vp = &value;
      consider(first_line(value), [&c, vp, dotted, msg] { c.fail(vp, dotted, msg); });
    }
  }
  if (report) report();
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

// ---------------------------------------------------------------- ScenarioTable

namespace {
template <class T>
const T& typed(const ScenarioTable& t, const std::string& key, const char* what) {
  auto it = t.values.find(key);
  if (it == t.values.end()) t.fail(key, "missing");
  const T* v = std::get_if<T>(&it->second);
  if (!v) t.fail(key, std::string("expected ") + what);
  return *v;
}
}  // namespace

double ScenarioTable::number(const std::string& key) const {
  auto it = values.find(key);
  if (it != values.end())
    if (const auto* i = std::get_if<std::int64_t>(&it->second)) return static_cast<double>(*i);
  return typed<double>(*this, key, "a number");
}
std::int64_t ScenarioTable::integer(const std::string& key) const { return typed<std::int64_t>(*this, key, "an integer"); }
const std::string& ScenarioTable::str(const std::string& key) const { return typed<std::string>(*this, key, "a string"); }
const std::vector<double>& ScenarioTable::vec(const std::string& key) const {
  return typed<std::vector<double>>(*this, key, "a list of numbers");
}
const std::vector<std::vector<double>>& ScenarioTable::matrix(const std::string& key) const {
  return typed<std::vector<std::vector<double>>>(*this, key, "a list of rows of numbers");
}

void ScenarioTable::fail(const std::string& key, const std::string& what) const {
  std::string where = source;
  // "start.q_deg[4]" is on the line of start.q_deg; "robot" (a rule between keys) on none.
  auto it = lines.find(key.substr(0, key.find('[')));
  if (it != lines.end() && it->second > 0) where += ":" + std::to_string(it->second);
  throw std::invalid_argument(where + ": " + key + ": " + what);
}

// ---------------------------------------------------------------- the schema and the table

const std::string& scenario_schema() {
  static const std::string text = detail::kScenarioSchemaText;
  return text;
}

std::vector<std::string> scenario_keys() { return schema().all(); }

ScenarioTable read_scenario_table(const std::string& text, const std::string& source, bool with_lines) {
  const Checker c(source, with_lines);
  toml::table doc;
  try {
    doc = toml::parse(std::string_view(text), std::string_view(source));
  } catch (const toml::parse_error& e) {
    std::string where = source;
    if (with_lines && e.source().begin.line > 0) where += ":" + std::to_string(e.source().begin.line);
    throw std::invalid_argument(where + ": not valid TOML: " + escaped(std::string(e.description()), false));
  }
  check_unknown(doc, c);
  ScenarioTable t;
  t.source = source;
  for (const auto& k : schema().keys) {
    const toml::node* n = nullptr;
    if (const toml::table* sec = doc.get_as<toml::table>(k.section)) n = sec->get(k.name);
    if (n) {
      t.values[k.key] = c.value(*n, k);
      if (with_lines) t.lines[k.key] = line_of(*n);
    } else if (k.required) {
      t.fail(k.key, "missing; expected " + expected(k) + " (" + k.doc + ")");
    } else if (k.def) {
      t.values[k.key] = *k.def;
    }
  }
  return t;
}

ScenarioTable load_scenario_table(const std::string& path) {
  return read_scenario_table(read_regular_file(path, "scenario", kMaxScenarioBytes), path);
}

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
    const Eigen::AngleAxisd aa(Mat3(cTo.topLeftCorner<3, 3>()));
    z << cTo.topRightCorner<3, 1>(), aa.angle() * aa.axis();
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
  for (const auto& k : schema().keys)
    if (k.length == -1 && t.has(k.key) && static_cast<int>(t.vec(k.key).size()) != dof)
      t.fail(k.key, "expected a list of " + std::to_string(dof) + " numbers (one per joint of the " + std::to_string(dof) +
                        "-DOF arm), got a list of " + std::to_string(t.vec(k.key).size()));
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
  if (!(tau > 0) || !std::isfinite(tau)) throw std::invalid_argument("tau: expected a period > 0 s, got " + fmt_double(tau));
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
                                    fmt_g(tau) + " s (the scenario's motion.tau_s), got " + fmt_g(dt) + " s");
    }
  }
  return q;
}

}  // namespace vsplan
