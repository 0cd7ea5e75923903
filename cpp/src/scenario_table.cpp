// The scenario file as a table of typed values, checked against the schema (scenario_schema.toml,
// embedded at build time): reading the TOML, every key's type, range and unit, unknown keys with a
// suggestion, the defaults filled in (vsplan/scenario_file.hpp).
#include "vsplan/scenario_file.hpp"
#include "detail/format.hpp"
#include "detail/scenario_schema.hpp"

#include "vsplan/files.hpp"

#include <sys/stat.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <set>
#include <sstream>
#include <toml++/toml.h>


namespace vsplan {


using detail::num;
using detail::repr;
using detail::quoted;
using detail::printable;
using detail::join;
using detail::suggest;
using detail::escaped;


// The schema file's text, generated at build time (scenario_schema_text.cpp).
namespace detail {
extern const char* const kScenarioSchemaText;
}

namespace {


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
  else if (k.min) range.push_back(">= " + num(*k.min));
  if (k.imax) range.push_back("<= " + std::to_string(*k.imax));
  else if (k.max) range.push_back("<= " + num(*k.max));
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
  if (auto f = n.as_floating_point()) return "float " + repr(f->get());
  if (auto b = n.as_boolean()) return std::string("bool ") + (b->get() ? "true" : "false");
  return "a date or time";
}

std::string shown(const toml::node& n) {
  if (auto i = n.as_integer()) return std::to_string(i->get());
  if (auto f = n.as_floating_point()) return repr(f->get());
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

}  // namespace

void detail::check_joint_lists(const ScenarioTable& t, int dof) {
  for (const auto& k : schema().keys)
    if (k.length == -1 && t.has(k.key) && static_cast<int>(t.vec(k.key).size()) != dof)
      t.fail(k.key, "expected a list of " + std::to_string(dof) + " numbers (one per joint of the " + std::to_string(dof) +
                        "-DOF arm), got a list of " + std::to_string(t.vec(k.key).size()));
}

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

}  // namespace vsplan
