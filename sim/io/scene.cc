#include "sim/io/scene.h"

#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <system_error>
#include <type_traits>

namespace sim::io {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Relative tolerance on gamma_max being a whole multiple of d_gamma.
constexpr double kStepMultipleTolerance = 1e-9;
// More strain steps than this is a units mistake, and llround would lose exactness long before
// the int64 range ends.
constexpr double kMaxSteps = 1e12;

// ---------------------------------------------------------------------------------------------
// The key table: every setting, once, in canonical order, with its valid range.

// Valid values of one setting. Integer settings use [min, max] (and `even`); real settings use lo
// and hi, each open or closed. Rules that involve several keys or list contents (dt_min <= dt <=
// dt_max, gamma_max a multiple of d_gamma, record and snapshot_steps) live in
// check_cross_key_rules().
struct Rule {
  bool required = false;
  bool even = false;
  std::int64_t min = std::numeric_limits<std::int64_t>::min();
  std::int64_t max = std::numeric_limits<std::int64_t>::max();
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;
};

Rule any() { return {}; }
Rule at_least(std::int64_t min) { return {.min = min}; }
Rule int_in(std::int64_t min, std::int64_t max) { return {.min = min, .max = max}; }
Rule positive() { return {.lo = 0.0, .lo_open = true}; }
Rule non_negative() { return {.lo = 0.0}; }
Rule above(double lo) { return {.lo = lo, .lo_open = true}; }
Rule open_interval(double lo, double hi) {
  return {.lo = lo, .hi = hi, .lo_open = true, .hi_open = true};
}
Rule required(Rule rule) {
  rule.required = true;
  return rule;
}
Rule even(Rule rule) {
  rule.even = true;
  return rule;
}

// Calls visitor(dotted_key, member, rule) for every setting of `spec`, in canonical order:
// top-level keys first (TOML needs them before any [table]), then each table, its keys in a fixed
// order. Spec is SceneSpec or const SceneSpec.
template <class Spec, class Visitor>
void visit_settings(Spec& spec, Visitor&& visit) {
  visit("dimension", spec.dimension, required(int_in(2, 3)));
  visit("N", spec.N, required(even(at_least(4))));
  visit("p_tilde", spec.p_tilde, required(positive()));
  visit("d_gamma", spec.d_gamma, positive());
  visit("gamma_max", spec.gamma_max, non_negative());
  visit("seed", spec.seed, at_least(0));
  visit("record", spec.record, any());

  visit("particles.size_ratio", spec.particles.size_ratio, above(1.0));
  visit("particles.stiffness", spec.particles.stiffness, positive());
  visit("particles.density", spec.particles.density, positive());

  visit("prepare.phi_start", spec.prepare.phi_start, open_interval(0.0, 1.0));
  visit("prepare.max_rescales", spec.prepare.max_rescales, at_least(1));
  visit("prepare.method", spec.prepare.method, any());
  visit("prepare.force_tol", spec.prepare.force_tol, positive());
  visit("prepare.pressure_tol", spec.prepare.pressure_tol, positive());

  visit("relax.method", spec.relax.method, any());
  visit("relax.force_tol", spec.relax.force_tol, positive());
  visit("relax.pressure_tol", spec.relax.pressure_tol, positive());
  visit("relax.max_iterations", spec.relax.max_iterations, at_least(1));
  visit("relax.max_rescales", spec.relax.max_rescales, at_least(1));
  visit("relax.extrapolate", spec.relax.extrapolate, any());

  visit("relax.fire.dt", spec.relax.fire.dt, positive());
  visit("relax.fire.dt_max", spec.relax.fire.dt_max, positive());
  visit("relax.fire.dt_min", spec.relax.fire.dt_min, positive());
  visit("relax.fire.n_delay", spec.relax.fire.n_delay, at_least(1));
  visit("relax.fire.f_inc", spec.relax.fire.f_inc, above(1.0));
  visit("relax.fire.f_dec", spec.relax.fire.f_dec, open_interval(0.0, 1.0));
  visit("relax.fire.alpha_start", spec.relax.fire.alpha_start, open_interval(0.0, 1.0));
  visit("relax.fire.f_alpha", spec.relax.fire.f_alpha, open_interval(0.0, 1.0));
  visit("relax.fire.max_uphill", spec.relax.fire.max_uphill, at_least(1));

  visit("relax.damped_verlet.dt", spec.relax.damped_verlet.dt, positive());
  visit("relax.damped_verlet.damping", spec.relax.damped_verlet.damping, positive());

  visit("neighbor.skin", spec.neighbor.skin, positive());

  visit("contacts.min_overlap", spec.contacts.min_overlap, non_negative());

  visit("output.flush_every", spec.output.flush_every, at_least(1));
  visit("output.snapshot_every", spec.output.snapshot_every, at_least(0));
  visit("output.snapshot_steps", spec.output.snapshot_steps, any());
  visit("output.snapshot_first", spec.output.snapshot_first, any());
  visit("output.snapshot_last", spec.output.snapshot_last, any());
  visit("output.progress_every", spec.output.progress_every, at_least(0));
}

// The value shape of a setting, as far as overrides and error messages need it.
enum class Shape { kBool, kInteger, kReal, kString, kStringArray, kIntegerArray };

template <class T>
constexpr Shape shape_of() {
  if constexpr (std::is_same_v<T, bool>) {
    return Shape::kBool;
  } else if constexpr (std::is_integral_v<T>) {
    return Shape::kInteger;
  } else if constexpr (std::is_floating_point_v<T>) {
    return Shape::kReal;
  } else if constexpr (std::is_same_v<T, RelaxMethod>) {
    return Shape::kString;
  } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
    return Shape::kStringArray;
  } else {
    static_assert(std::is_same_v<T, std::vector<std::int64_t>>);
    return Shape::kIntegerArray;
  }
}

std::string_view shape_name(Shape shape) {
  switch (shape) {
    case Shape::kBool:
      return "a boolean (true or false)";
    case Shape::kInteger:
      return "an integer";
    case Shape::kReal:
      return "a number";
    case Shape::kString:
      return "a string";
    case Shape::kStringArray:
      return "an array of strings";
    case Shape::kIntegerArray:
      return "an array of integers";
  }
  return "a value";
}

std::string_view table_of(std::string_view key) {
  const auto dot = key.rfind('.');
  return dot == std::string_view::npos ? std::string_view{} : key.substr(0, dot);
}

std::string_view leaf_of(std::string_view key) {
  const auto dot = key.rfind('.');
  return dot == std::string_view::npos ? key : key.substr(dot + 1);
}

// Every known key: the settings with their shapes, and the tables that hold them.
struct KnownKeys {
  std::vector<std::pair<std::string, Shape>> settings;
  std::set<std::string, std::less<>> tables;

  const Shape* setting(std::string_view key) const {
    for (const auto& [name, shape] : settings) {
      if (name == key) return &shape;
    }
    return nullptr;
  }
  bool is_table(std::string_view key) const { return tables.find(key) != tables.end(); }
  bool known(std::string_view key) const { return setting(key) != nullptr || is_table(key); }

  // Keys (settings and tables) directly inside `table` ("" = top level), in canonical order.
  std::vector<std::string> children(std::string_view table) const {
    std::vector<std::string> out;
    auto add = [&](std::string_view key) {
      if (table_of(key) == table && std::find(out.begin(), out.end(), key) == out.end()) {
        out.emplace_back(key);
      }
    };
    for (const auto& [name, shape] : settings) {
      add(name);
      for (std::string_view t = table_of(name); !t.empty(); t = table_of(t)) add(t);
    }
    return out;
  }
};

const KnownKeys& known_keys() {
  static const KnownKeys keys = [] {
    KnownKeys k;
    const SceneSpec spec;
    visit_settings(spec, [&](std::string_view key, const auto& value, const Rule&) {
      k.settings.emplace_back(key, shape_of<std::remove_cvref_t<decltype(value)>>());
      for (std::string_view t = table_of(key); !t.empty(); t = table_of(t)) k.tables.emplace(t);
    });
    return k;
  }();
  return keys;
}

// ---------------------------------------------------------------------------------------------
// Formatting.

// Shortest text that reads back to the same double ("0.05", "1e-4", "3"), identical on every
// IEEE-754 machine.
std::string format_number(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, x);
  std::string text(buf, result.ptr);
  // "1e-04" -> "1e-4", "1e+22" -> "1e22".
  if (const auto e = text.find('e'); e != std::string::npos) {
    std::string exponent = text.substr(e + 1);
    const bool negative = exponent.starts_with('-');
    if (negative || exponent.starts_with('+')) exponent.erase(0, 1);
    exponent.erase(0, std::min(exponent.find_first_not_of('0'), exponent.size() - 1));
    text = text.substr(0, e + 1) + (negative ? "-" : "") + exponent;
  }
  return text;
}

// format_number() with a '.' or an exponent, so that TOML reads it back as a float.
std::string format_real(double x) {
  std::string text = format_number(x);
  if (text.find_first_of(".ein") == std::string::npos) text += ".0";
  return text;
}

std::string quote(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
          static constexpr char kHex[] = "0123456789abcdef";
          out += "\\u00";
          out += kHex[(c >> 4) & 0xf];
          out += kHex[c & 0xf];
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

template <class Range>
std::string join(const Range& items, std::string_view separator) {
  std::string out;
  for (const auto& item : items) {
    if (!out.empty()) out += separator;
    if constexpr (std::is_arithmetic_v<std::remove_cvref_t<decltype(item)>>) {
      out += std::to_string(item);
    } else {
      out += item;
    }
  }
  return out;
}

// Largest value of an integer setting type, as int64.
template <class T>
constexpr std::int64_t type_max() {
  return static_cast<std::int64_t>(std::min<std::uint64_t>(
      std::numeric_limits<T>::max(), std::numeric_limits<std::int64_t>::max()));
}

// The values an integer setting of type T takes, as a noun phrase ("an even integer >= 4").
// With `show_max`, the upper end is named even when it is only the type's limit.
template <class T>
std::string int_phrase(const Rule& rule, bool show_max = false) {
  const std::int64_t lo = std::max<std::int64_t>(rule.min, std::numeric_limits<T>::min());
  const std::int64_t hi = std::min<std::int64_t>(rule.max, type_max<T>());
  if (hi == lo + 1) return std::to_string(lo) + " or " + std::to_string(hi);
  const std::string noun = rule.even ? "an even integer" : "an integer";
  if (hi == type_max<T>() && !show_max) return noun + " >= " + std::to_string(lo);
  return noun + " in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

// The values a real setting takes, as a noun phrase ("a number in (0, 1)").
std::string real_phrase(const Rule& rule) {
  if (rule.lo == -kInf && rule.hi == kInf) return "a finite number";
  if (rule.hi == kInf) {
    return std::string("a number ") + (rule.lo_open ? "> " : ">= ") + format_number(rule.lo);
  }
  if (rule.lo == -kInf) {
    return std::string("a number ") + (rule.hi_open ? "< " : "<= ") + format_number(rule.hi);
  }
  return std::string("a number in ") + (rule.lo_open ? "(" : "[") + format_number(rule.lo) + ", " +
         format_number(rule.hi) + (rule.hi_open ? ")" : "]");
}

// Levenshtein distance, ignoring ASCII case, for "did you mean" suggestions.
std::size_t edit_distance(std::string_view a, std::string_view b) {
  auto lower = [](char c) { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; };
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      const std::size_t substitution = diagonal + (lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1);
      row[j] = std::min({row[j - 1] + 1, above + 1, substitution});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// The candidate nearest to `name` when it is close enough to be a typo, else "".
template <class Candidates>
std::string closest(std::string_view name, const Candidates& candidates) {
  std::string best;
  std::size_t best_distance = std::max<std::size_t>(1, name.size() / 3) + 1;
  for (const auto& candidate : candidates) {
    const std::size_t d = edit_distance(name, candidate);
    if (d < best_distance) {
      best_distance = d;
      best = std::string(candidate);
    }
  }
  return best;
}

constexpr std::array<std::string_view, 3> kMethodNames = {"fire", "damped_verlet", "newton"};

// "did you mean ...? " for a near miss, then the allowed names.
template <class Names>
std::string allowed_names(std::string_view name, const Names& names) {
  const std::string best = closest(name, names);
  return (best.empty() ? std::string() : "did you mean " + quote(best) + "? ") +
         "allowed: " + join(names, ", ");
}

// "did you mean ...? " plus the keys allowed where `key` was found.
std::string suggest(std::string_view key) {
  const KnownKeys& known = known_keys();
  const std::string_view table = table_of(key);
  const std::string_view leaf = leaf_of(key);
  const std::vector<std::string> siblings = known.children(table);

  std::vector<std::string> leaves;
  for (const std::string& sibling : siblings) leaves.emplace_back(leaf_of(sibling));
  std::string best = closest(leaf, leaves);
  if (!best.empty() && !table.empty()) best = std::string(table) + "." + best;
  std::vector<std::string> elsewhere;
  if (best.empty()) {
    for (const auto& [name, shape] : known.settings) {
      if (leaf_of(name) == leaf) elsewhere.push_back("'" + name + "'");
    }
    for (const std::string& t : known.tables) {
      if (leaf_of(t) == leaf) elsewhere.push_back("'" + t + "'");
    }
  }

  std::string out;
  if (!best.empty()) {
    out = "did you mean '" + best + "'? ";
  } else if (!elsewhere.empty()) {
    out = "did you mean " + join(elsewhere, " or ") + "? ";
  }
  out += (table.empty() ? std::string("allowed at the top level: ")
                        : "allowed in [" + std::string(table) + "]: ") +
         join(leaves, ", ");
  return out;
}

std::string_view node_type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::none:
      break;
  }
  return "nothing";
}

// The value of a node as it would be written, for "got ..." in messages.
std::string node_text(const toml::node& node) {
  if (const auto* s = node.as_string()) return quote(s->get());
  if (const auto* i = node.as_integer()) return std::to_string(i->get());
  if (const auto* f = node.as_floating_point()) return format_real(f->get());
  if (const auto* b = node.as_boolean()) return b->get() ? "true" : "false";
  return std::string(node_type_name(node));
}

// ---------------------------------------------------------------------------------------------
// Error reporting with locations.

constexpr std::string_view kOverrideSourcePrefix = "override ";

// Builds SceneErrors. When a TOML document is attached, the error points at the node of the key:
// the file and line it came from, or the override that set it.
class Diagnostics {
 public:
  Diagnostics(std::string_view source_name, const toml::table* doc)
      : source_name_(source_name), doc_(doc) {}

  SceneError error(std::string_view key, std::string_view message) const {
    std::string where = source_name_;
    if (const toml::node* node = find(key); node != nullptr) {
      const toml::source_region& region = node->source();
      if (region.path && !region.path->empty()) where = *region.path;
      if (region.begin.line > 0 && !where.starts_with(kOverrideSourcePrefix)) {
        where += ":" + std::to_string(region.begin.line);
      }
    }
    return SceneError(std::string(key),
                      where + ": " + std::string(key) + ": " + std::string(message));
  }

  // The node at a dotted key, with an optional "[index]" suffix for an array element.
  const toml::node* find(std::string_view key) const {
    if (doc_ == nullptr) return nullptr;
    std::size_t index = 0;
    bool has_index = false;
    if (const auto bracket = key.find('['); bracket != std::string_view::npos) {
      const std::string_view digits = key.substr(bracket + 1, key.size() - bracket - 2);
      has_index =
          std::from_chars(digits.data(), digits.data() + digits.size(), index).ec == std::errc{};
      key = key.substr(0, bracket);
    }
    const toml::node* node = doc_;
    while (!key.empty()) {
      const auto dot = key.find('.');
      const std::string_view part = key.substr(0, dot);
      const toml::table* table = node->as_table();
      if (table == nullptr) return nullptr;
      node = table->get(part);
      if (node == nullptr) return nullptr;
      key = dot == std::string_view::npos ? std::string_view{} : key.substr(dot + 1);
    }
    if (has_index) {
      const toml::array* array = node->as_array();
      if (array == nullptr || index >= array->size()) return node;
      return array->get(index);
    }
    return node;
  }

 private:
  std::string source_name_;
  const toml::table* doc_;
};

// ---------------------------------------------------------------------------------------------
// Reading: unknown keys first, then types, then values.

void check_unknown_keys(const toml::table& table, const std::string& prefix,
                        const Diagnostics& diag) {
  const KnownKeys& known = known_keys();
  for (const auto& [name, node] : table) {
    const std::string key =
        prefix.empty() ? std::string(name.str()) : prefix + "." + std::string(name.str());
    if (known.is_table(key)) {
      if (!node.is_table()) {
        throw diag.error(key, "expected a table ([" + key + "] section), got " +
                                  std::string(node_type_name(node)));
      }
      check_unknown_keys(*node.as_table(), key, diag);
    } else if (known.setting(key) == nullptr) {
      throw diag.error(key, "unknown key; " + suggest(key));
    }
  }
}

void check_observable_name(std::string_view key, std::string_view name, const Diagnostics& diag) {
  if (std::find(schema::kAllObservables.begin(), schema::kAllObservables.end(), name) ==
      schema::kAllObservables.end()) {
    throw diag.error(key, "unknown observable " + quote(name) + "; " +
                              allowed_names(name, schema::kAllObservables));
  }
}

std::optional<RelaxMethod> method_from_name(std::string_view name) {
  if (name == "fire") return RelaxMethod::kFire;
  if (name == "damped_verlet") return RelaxMethod::kDampedVerlet;
  if (name == "newton") return RelaxMethod::kNewton;
  return std::nullopt;
}

// Reads each setting present in the document into the spec, checking its type.
class Reader {
 public:
  explicit Reader(const Diagnostics& diag) : diag_(diag) {}

  template <class T>
  void operator()(std::string_view key, T& value, const Rule& rule) const {
    const toml::node* node = diag_.find(key);
    if (node == nullptr) {
      if (rule.required) {
        throw diag_.error(key, "required key is missing; expected " + phrase<T>(rule));
      }
      return;
    }
    read(key, *node, value, rule);
  }

 private:
  template <class T>
  static std::string phrase(const Rule& rule) {
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      return int_phrase<T>(rule);
    } else if constexpr (std::is_floating_point_v<T>) {
      return real_phrase(rule);
    } else {
      return std::string(shape_name(shape_of<T>()));
    }
  }

  SceneError type_error(std::string_view key, const toml::node& node, Shape shape) const {
    return diag_.error(key, "expected " + std::string(shape_name(shape)) + ", got " +
                                std::string(node_type_name(node)) +
                                (node.is_value() ? " " + node_text(node) : std::string()));
  }

  void read(std::string_view key, const toml::node& node, bool& value, const Rule&) const {
    if (!node.is_boolean()) throw type_error(key, node, Shape::kBool);
    value = node.as_boolean()->get();
  }

  template <class T>
  requires(std::is_integral_v<T> &&
           !std::is_same_v<T, bool>) void read(std::string_view key, const toml::node& node,
                                               T& value, const Rule& rule) const {
    if (!node.is_integer()) throw type_error(key, node, Shape::kInteger);
    const std::int64_t v = node.as_integer()->get();
    if (!std::in_range<T>(v)) {
      throw diag_.error(key, "must be " + int_phrase<T>(rule, true) + ", got " + std::to_string(v));
    }
    value = static_cast<T>(v);
  }

  void read(std::string_view key, const toml::node& node, double& value, const Rule&) const {
    if (node.is_integer()) {
      value = static_cast<double>(node.as_integer()->get());
      return;
    }
    if (!node.is_floating_point()) throw type_error(key, node, Shape::kReal);
    value = node.as_floating_point()->get();
    if (!std::isfinite(value)) {
      throw diag_.error(key, "must be a finite number, got " + format_number(value));
    }
    value += 0.0;  // -0.0 -> +0.0, so equal settings have equal canonical text
  }

  void read(std::string_view key, const toml::node& node, RelaxMethod& value, const Rule&) const {
    if (!node.is_string()) throw type_error(key, node, Shape::kString);
    const std::string& name = node.as_string()->get();
    const std::optional<RelaxMethod> method = method_from_name(name);
    if (!method) {
      throw diag_.error(key,
                        "unknown method " + quote(name) + "; " + allowed_names(name, kMethodNames));
    }
    value = *method;
  }

  void read(std::string_view key, const toml::node& node, std::vector<std::string>& value,
            const Rule&) const {
    if (!node.is_array()) throw type_error(key, node, Shape::kStringArray);
    const toml::array& array = *node.as_array();
    std::vector<bool> wanted(schema::kAllObservables.size(), false);
    for (std::size_t i = 0; i < array.size(); ++i) {
      const std::string element_key = std::string(key) + "[" + std::to_string(i) + "]";
      if (!array[i].is_string()) throw type_error(element_key, array[i], Shape::kString);
      const std::string& name = array[i].as_string()->get();
      check_observable_name(element_key, name, diag_);
      const auto it =
          std::find(schema::kAllObservables.begin(), schema::kAllObservables.end(), name);
      wanted[static_cast<std::size_t>(it - schema::kAllObservables.begin())] = true;
    }
    // NOTE: the strain is the abscissa of every other series, so it is always recorded.
    wanted[0] = true;
    static_assert(schema::kAllObservables[0] == schema::kShearStrain);
    value.clear();
    for (std::size_t i = 0; i < wanted.size(); ++i) {
      if (wanted[i]) value.emplace_back(schema::kAllObservables[i]);
    }
  }

  void read(std::string_view key, const toml::node& node, std::vector<std::int64_t>& value,
            const Rule&) const {
    if (!node.is_array()) throw type_error(key, node, Shape::kIntegerArray);
    const toml::array& array = *node.as_array();
    value.clear();
    for (std::size_t i = 0; i < array.size(); ++i) {
      if (!array[i].is_integer()) {
        throw type_error(std::string(key) + "[" + std::to_string(i) + "]", array[i],
                         Shape::kInteger);
      }
      value.push_back(array[i].as_integer()->get());
    }
    std::sort(value.begin(), value.end());
    value.erase(std::unique(value.begin(), value.end()), value.end());
  }

  const Diagnostics& diag_;
};

// ---------------------------------------------------------------------------------------------
// Validation of values, on the struct itself.

class RangeChecker {
 public:
  explicit RangeChecker(const Diagnostics& diag) : diag_(diag) {}

  template <class T>
  void operator()(std::string_view key, const T& value, const Rule& rule) const {
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      if (std::cmp_less(value, rule.min) || std::cmp_greater(value, rule.max) ||
          (rule.even && value % 2 != 0)) {
        const bool too_large = std::cmp_greater(value, rule.max);
        throw diag_.error(
            key, "must be " + int_phrase<T>(rule, too_large) + ", got " + std::to_string(value));
      }
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(value)) {
        throw diag_.error(key, "must be a finite number, got " + format_number(value));
      }
      const bool below = rule.lo_open ? !(value > rule.lo) : !(value >= rule.lo);
      const bool beyond = rule.hi_open ? !(value < rule.hi) : !(value <= rule.hi);
      if (below || beyond) {
        throw diag_.error(key, "must be " + real_phrase(rule) + ", got " + format_number(value));
      }
    }
  }

 private:
  const Diagnostics& diag_;
};

void check_cross_key_rules(const SceneSpec& spec, const Diagnostics& diag) {
  const double steps = spec.gamma_max / spec.d_gamma;
  if (!(steps <= kMaxSteps)) {
    throw diag.error("gamma_max", "gives " + format_number(steps) +
                                      " strain steps of d_gamma = " + format_number(spec.d_gamma) +
                                      "; at most " + format_number(kMaxSteps) + " are allowed");
  }
  const double n = static_cast<double>(std::llround(steps));
  if (std::abs(n * spec.d_gamma - spec.gamma_max) > kStepMultipleTolerance * spec.gamma_max) {
    const double below = std::floor(steps) * spec.d_gamma;
    const double above = std::ceil(steps) * spec.d_gamma;
    throw diag.error("gamma_max",
                     "must be a whole multiple of d_gamma = " + format_number(spec.d_gamma) +
                         ", got " + format_number(spec.gamma_max) + " (" + format_number(steps) +
                         " steps); the nearest allowed are " + format_number(below) + " and " +
                         format_number(above));
  }

  // Record: known names, canonical order, no duplicates, shear_strain included.
  std::size_t next = 0;
  for (std::size_t i = 0; i < spec.record.size(); ++i) {
    const std::string key = "record[" + std::to_string(i) + "]";
    check_observable_name(key, spec.record[i], diag);
    const auto it =
        std::find(schema::kAllObservables.begin(), schema::kAllObservables.end(), spec.record[i]);
    const auto position = static_cast<std::size_t>(it - schema::kAllObservables.begin());
    if (position < next) {
      throw diag.error(key, quote(spec.record[i]) +
                                " is out of order or repeated; a SceneSpec lists each observable "
                                "once, in the order of schema::kAllObservables (parse_scene "
                                "sorts them)");
    }
    next = position + 1;
  }
  if (!spec.records(schema::kShearStrain)) {
    throw diag.error("record", "must include \"shear_strain\" (parse_scene adds it)");
  }

  const FireSpec& fire = spec.relax.fire;
  if (fire.dt_min > fire.dt_max) {
    throw diag.error("relax.fire.dt_min",
                     "must be <= relax.fire.dt_max = " + format_number(fire.dt_max) + ", got " +
                         format_number(fire.dt_min));
  }
  if (fire.dt < fire.dt_min || fire.dt > fire.dt_max) {
    throw diag.error("relax.fire.dt", "must lie in [relax.fire.dt_min, relax.fire.dt_max] = [" +
                                          format_number(fire.dt_min) + ", " +
                                          format_number(fire.dt_max) + "], got " +
                                          format_number(fire.dt));
  }

  const std::vector<std::int64_t>& steps_list = spec.output.snapshot_steps;
  const std::int64_t last = spec.n_steps();
  for (std::size_t i = 0; i < steps_list.size(); ++i) {
    const std::string key = "output.snapshot_steps[" + std::to_string(i) + "]";
    if (steps_list[i] < 0 || steps_list[i] > last) {
      throw diag.error(key, "must be a strain step in [0, " + std::to_string(last) +
                                "] (n_steps = gamma_max / d_gamma), got " +
                                std::to_string(steps_list[i]));
    }
    if (i > 0 && steps_list[i] <= steps_list[i - 1]) {
      throw diag.error(key,
                       "must be sorted without repeats in a SceneSpec (parse_scene sorts "
                       "them), got " +
                           std::to_string(steps_list[i]) + " after " +
                           std::to_string(steps_list[i - 1]));
    }
  }
}

void validate_spec(const SceneSpec& spec, const Diagnostics& diag) {
  visit_settings(spec, RangeChecker(diag));
  check_cross_key_rules(spec, diag);
}

SceneSpec spec_from_document(const toml::table& doc, const Diagnostics& diag) {
  check_unknown_keys(doc, "", diag);
  SceneSpec spec;
  visit_settings(spec, Reader(diag));
  if (diag.find("prepare.phi_start") == nullptr) {
    spec.prepare.phi_start = PrepareSpec::default_phi_start(spec.dimension);
  }
  validate_spec(spec, diag);
  // After validation, so that a bad relax.* value is reported under its own key.
  if (diag.find("prepare.method") == nullptr) spec.prepare.method = spec.relax.method;
  if (diag.find("prepare.force_tol") == nullptr) spec.prepare.force_tol = spec.relax.force_tol;
  if (diag.find("prepare.pressure_tol") == nullptr) {
    spec.prepare.pressure_tol = spec.relax.pressure_tol;
  }
  return spec;
}

toml::table parse_document(std::string_view text, std::string_view source_name) {
  try {
    return toml::parse(text, source_name);
  } catch (const toml::parse_error& e) {
    const toml::source_region& region = e.source();
    std::ostringstream message;
    message << source_name;
    if (region.begin.line > 0) message << ":" << region.begin.line << ":" << region.begin.column;
    message << ": invalid TOML: " << e.description();
    throw SceneError("", message.str());
  }
}

// ---------------------------------------------------------------------------------------------
// Overrides.

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t");
  return s.substr(first, last - first + 1);
}

// Parses `value_text` as a TOML value; nullopt when it is not exactly one valid value.
std::optional<toml::table> parse_value(std::string_view value_text, const std::string& source) {
  try {
    toml::table t =
        toml::parse("value = " + std::string(value_text) + "\n", std::string_view(source));
    if (t.size() != 1 || t.get("value") == nullptr) return std::nullopt;
    return t;
  } catch (const toml::parse_error&) {
    return std::nullopt;
  }
}

std::vector<std::string> split_bare_list(std::string_view text) {
  text = trim(text);
  if (text.starts_with('[') && text.ends_with(']')) text = trim(text.substr(1, text.size() - 2));
  std::vector<std::string> items;
  while (!text.empty()) {
    const auto comma = text.find(',');
    items.emplace_back(trim(text.substr(0, comma)));
    text = comma == std::string_view::npos ? std::string_view{} : text.substr(comma + 1);
  }
  return items;
}

// The TOML value node of one override, parsed with the override as its source so that later
// errors point at it.
// `shape` is null for a table key.
toml::table override_value(const Shape* shape, std::string_view value_text,
                           const std::string& source) {
  const bool quoted = value_text.starts_with('"') || value_text.starts_with('\'');
  if (shape != nullptr && *shape == Shape::kString && !quoted) {
    return *parse_value(quote(value_text), source);
  }
  if (std::optional<toml::table> t = parse_value(value_text, source)) return std::move(*t);
  if (shape != nullptr && *shape == Shape::kStringArray) {
    std::vector<std::string> quoted_items;
    for (const std::string& item : split_bare_list(value_text)) quoted_items.push_back(quote(item));
    return *parse_value("[" + join(quoted_items, ", ") + "]", source);
  }
  // Not a TOML value: keep the text as a string, so that validation reports the expected type
  // under the key, exactly as for a wrong value in a file.
  return *parse_value(quote(value_text), source);
}

void apply_override(toml::table& doc, std::string_view text, const Diagnostics& diag) {
  const auto equals = text.find('=');
  if (equals == std::string_view::npos) {
    throw SceneError(std::string(trim(text)),
                     "override '" + std::string(text) + "' is not of the form key=value");
  }
  const std::string key(trim(text.substr(0, equals)));
  const std::string_view value_text = trim(text.substr(equals + 1));
  const std::string source = std::string(kOverrideSourcePrefix) + "'" + std::string(text) + "'";
  const KnownKeys& known = known_keys();
  if (!known.known(key)) {
    throw SceneError(key, source + ": " + key + ": unknown key; " + suggest(key));
  }
  const Shape* shape = known.setting(key);
  toml::table parsed = override_value(shape, value_text, source);

  toml::table* parent = &doc;
  std::string_view rest = key;
  std::string path;
  for (auto dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
    const std::string part(rest.substr(0, dot));
    path += (path.empty() ? "" : ".") + part;
    toml::node* node = parent->get(part);
    if (node == nullptr) node = &parent->insert(part, toml::table{}).first->second;
    if (!node->is_table()) {
      throw diag.error(path, "expected a table ([" + path + "] section), got " +
                                 std::string(node_type_name(*node)));
    }
    parent = node->as_table();
    rest = rest.substr(dot + 1);
  }
  const std::string leaf(rest);
  std::move(*parsed.get("value")).visit([&](auto&& value) {
    parent->insert_or_assign(leaf, std::move(value));
  });
}

// ---------------------------------------------------------------------------------------------
// Writing.

// Writes settings as canonical TOML, opening a [table] section whenever the table changes.
class TomlWriter {
 public:
  explicit TomlWriter(bool include_output) : include_output_(include_output) {}

  template <class T>
  void operator()(std::string_view key, const T& value, const Rule&) {
    const std::string_view table = table_of(key);
    if (table == "output" && !include_output_) return;
    if (table != table_) {
      out_ << "\n[" << table << "]\n";
      table_ = table;
    }
    out_ << leaf_of(key) << " = " << text(value) << "\n";
  }

  std::string str() const { return out_.str(); }

 private:
  static std::string text(bool v) { return v ? "true" : "false"; }
  static std::string text(double v) { return format_real(v); }
  static std::string text(RelaxMethod v) { return quote(to_string(v)); }
  template <class T>
  requires(std::is_integral_v<T>) static std::string text(T v) { return std::to_string(v); }
  static std::string text(const std::vector<std::string>& v) {
    std::vector<std::string> items;
    for (const std::string& s : v) items.push_back(quote(s));
    return "[" + join(items, ", ") + "]";
  }
  static std::string text(const std::vector<std::int64_t>& v) { return "[" + join(v, ", ") + "]"; }

  bool include_output_;
  std::string table_;
  std::ostringstream out_;
};

std::string canonical_toml(const SceneSpec& spec, bool include_output) {
  TomlWriter writer(include_output);
  visit_settings(spec, writer);
  return writer.str();
}

// FNV-1a over the bytes of `text` (forwards or backwards) from `basis`.
std::uint64_t fnv1a(std::string_view text, std::uint64_t basis, bool backwards) {
  constexpr std::uint64_t kPrime = 0x100000001b3ULL;
  std::uint64_t h = basis;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = backwards ? text[text.size() - 1 - i] : text[i];
    h ^= static_cast<unsigned char>(c);
    h *= kPrime;
  }
  return h;
}

// Final avalanche (the 64-bit finalizer of MurmurHash3), so that every input bit reaches every
// output bit.
std::uint64_t avalanche(std::uint64_t h) {
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ULL;
  h ^= h >> 33;
  return h;
}

std::string hex64(std::uint64_t h) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out(16, '0');
  for (int i = 15; i >= 0; --i) {
    out[static_cast<std::size_t>(i)] = kHex[h & 0xf];
    h >>= 4;
  }
  return out;
}

}  // namespace

std::string_view to_string(RelaxMethod method) {
  switch (method) {
    case RelaxMethod::kFire:
      return "fire";
    case RelaxMethod::kDampedVerlet:
      return "damped_verlet";
    case RelaxMethod::kNewton:
      return "newton";
  }
  return "unknown";
}

bool SceneSpec::records(std::string_view name) const {
  return std::find(record.begin(), record.end(), name) != record.end();
}

std::int64_t SceneSpec::n_steps() const {
  if (!(d_gamma > 0.0) || !(gamma_max >= 0.0)) return 0;
  return std::llround(gamma_max / d_gamma);
}

bool SceneSpec::snapshot_at(std::int64_t step) const {
  if (step == 0 && output.snapshot_first) return true;
  if (step == n_steps() && output.snapshot_last) return true;
  if (output.snapshot_every > 0 && step % output.snapshot_every == 0) return true;
  return std::binary_search(output.snapshot_steps.begin(), output.snapshot_steps.end(), step);
}

SceneSpec parse_scene(std::string_view toml_text, std::string_view source_name) {
  return parse_scene(toml_text, {}, source_name);
}

SceneSpec parse_scene(std::string_view toml_text, const std::vector<std::string>& overrides,
                      std::string_view source_name) {
  toml::table doc = parse_document(toml_text, source_name);
  const Diagnostics diag(source_name, &doc);
  for (const std::string& text : overrides) apply_override(doc, text, diag);
  return spec_from_document(doc, diag);
}

SceneSpec load_scene(const std::filesystem::path& path) { return load_scene(path, {}); }

SceneSpec load_scene(const std::filesystem::path& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SceneError("", path.string() + ": cannot open scene file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw SceneError("", path.string() + ": cannot read scene file");
  return parse_scene(text.str(), overrides, path.string());
}

void validate(const SceneSpec& spec, std::string_view source_name) {
  validate_spec(spec, Diagnostics(source_name, nullptr));
}

std::string to_toml(const SceneSpec& spec) { return canonical_toml(spec, true); }

std::vector<std::pair<std::string, SettingValue>> scalar_settings(const SceneSpec& spec) {
  std::vector<std::pair<std::string, SettingValue>> out;
  visit_settings(spec, [&](std::string_view key, const auto& value, const Rule&) {
    using T = std::remove_cvref_t<decltype(value)>;
    SettingValue v;
    if constexpr (std::is_same_v<T, bool> || std::is_same_v<T, double>) {
      v = value;
    } else if constexpr (std::is_integral_v<T>) {
      v = static_cast<std::int64_t>(value);
    } else if constexpr (std::is_same_v<T, RelaxMethod>) {
      v = std::string(to_string(value));
    } else {
      v = join(value, ",");
    }
    out.emplace_back(key, std::move(v));
  });
  return out;
}

std::string run_id(const SceneSpec& spec, std::uint64_t seed) {
  SceneSpec copy = spec;
  copy.seed = seed;
  const std::string text = "yieldscale run id v1\n" + canonical_toml(copy, false);
  // Two FNV-1a passes that differ in offset basis and byte order, so that a collision of one says
  // nothing about the other: 0xcbf29ce484222325 is the FNV-1a 64-bit basis, the second is the
  // same digits rotated by 32 bits.
  const std::uint64_t first = avalanche(fnv1a(text, 0xcbf29ce484222325ULL, false));
  const std::uint64_t second = avalanche(fnv1a(text, 0x84222325cbf29ce4ULL, true));
  return hex64(first) + hex64(second);
}

}  // namespace sim::io
