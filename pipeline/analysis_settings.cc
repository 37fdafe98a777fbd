#include "pipeline/analysis_settings.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include "common/format.h"
#include "common/json_writer.h"

namespace pipeline {
namespace {

constexpr std::string_view kTable = "analysis";
constexpr int kMaxBinsPerDecade = 1000;

const std::vector<std::string_view>& known_keys() {
  static const std::vector<std::string_view> keys = {
      "gamma_cut",         "mu_min",        "mu_max",
      "mu_step",           "mu_list",       "slip_threshold",
      "count_adjacent",    "allow_mixed",   "include_incomplete",
      "slip_hist_min",     "slip_hist_max", "slip_bins_per_decade",
      "contacts_gamma_bin"};
  return keys;
}

bool is_range_key(std::string_view key) {
  return key == "mu_min" || key == "mu_max" || key == "mu_step";
}

std::string dotted(std::string_view key) { return std::string(kTable) + "." + std::string(key); }

// The entries of the resolved [analysis] table: key -> node, the nodes owned by `documents`.
class Entries {
 public:
  void set(std::string_view key, const toml::node* node) { nodes_[std::string(key)] = node; }
  void erase(std::string_view key) { nodes_.erase(std::string(key)); }
  bool has(std::string_view key) const { return nodes_.count(std::string(key)) > 0; }
  const toml::node* find(std::string_view key) const {
    const auto it = nodes_.find(std::string(key));
    return it == nodes_.end() ? nullptr : it->second;
  }
  std::vector<std::unique_ptr<toml::table>> documents;

 private:
  std::map<std::string, const toml::node*> nodes_;
};

[[noreturn]] void fail(std::string_view key, const std::string& what) {
  throw SettingsError(dotted(key), dotted(key) + ": " + what);
}

double read_double(const Entries& entries, std::string_view key, double fallback) {
  const toml::node* node = entries.find(key);
  if (node == nullptr) return fallback;
  if (const auto* f = node->as_floating_point()) return f->get();
  if (const auto* i = node->as_integer()) return static_cast<double>(i->get());
  fail(key, "expected a number");
}

bool read_bool(const Entries& entries, std::string_view key, bool fallback) {
  const toml::node* node = entries.find(key);
  if (node == nullptr) return fallback;
  if (const auto* b = node->as_boolean()) return b->get();
  fail(key, "expected true or false");
}

std::int64_t read_int(const Entries& entries, std::string_view key, std::int64_t fallback) {
  const toml::node* node = entries.find(key);
  if (node == nullptr) return fallback;
  if (const auto* i = node->as_integer()) return i->get();
  fail(key, "expected an integer");
}

void require_finite(std::string_view key, double value) {
  if (!std::isfinite(value)) fail(key, "must be finite");
}

void require_positive(std::string_view key, double value) {
  if (!(value > 0.0) || !std::isfinite(value)) fail(key, "must be a finite number > 0");
}

AnalysisSettings settings_from(const Entries& entries) {
  AnalysisSettings s;
  s.gamma_cut = read_double(entries, "gamma_cut", s.gamma_cut);
  require_finite("gamma_cut", s.gamma_cut);

  if (const toml::node* list = entries.find("mu_list"); list != nullptr) {
    const toml::array* array = list->as_array();
    if (array == nullptr) fail("mu_list", "expected an array of numbers");
    std::vector<double> values;
    for (const toml::node& element : *array) {
      if (const auto* f = element.as_floating_point()) {
        values.push_back(f->get());
      } else if (const auto* i = element.as_integer()) {
        values.push_back(static_cast<double>(i->get()));
      } else {
        fail("mu_list", "expected an array of numbers");
      }
    }
    try {
      s.mu_grid = MuGrid::list(std::move(values));
    } catch (const std::invalid_argument& e) {
      fail("mu_list", e.what());
    }
    s.mu_from_list = true;
  } else {
    s.mu_min = read_double(entries, "mu_min", s.mu_min);
    s.mu_max = read_double(entries, "mu_max", s.mu_max);
    s.mu_step = read_double(entries, "mu_step", s.mu_step);
    require_finite("mu_min", s.mu_min);
    require_finite("mu_max", s.mu_max);
    require_positive("mu_step", s.mu_step);
    if (s.mu_max < s.mu_min) fail("mu_max", "must be >= analysis.mu_min");
    try {
      s.mu_grid = MuGrid::range(s.mu_min, s.mu_max, s.mu_step);
    } catch (const std::invalid_argument& e) {
      fail("mu_step", e.what());
    }
  }

  if (const toml::node* node = entries.find("slip_threshold"); node != nullptr) {
    if (const auto* text = node->as_string()) {
      if (text->get() != "auto") fail("slip_threshold", "expected a number >= 0 or \"auto\"");
    } else {
      const double value = read_double(entries, "slip_threshold", 0.0);
      if (!(value >= 0.0) || !std::isfinite(value)) {
        fail("slip_threshold", "expected a number >= 0 or \"auto\"");
      }
      s.slip_threshold = value;
    }
  }
  s.count_adjacent = read_bool(entries, "count_adjacent", s.count_adjacent);
  s.allow_mixed = read_bool(entries, "allow_mixed", s.allow_mixed);
  s.include_incomplete = read_bool(entries, "include_incomplete", s.include_incomplete);

  s.slip_histogram.min = read_double(entries, "slip_hist_min", s.slip_histogram.min);
  s.slip_histogram.max = read_double(entries, "slip_hist_max", s.slip_histogram.max);
  require_positive("slip_hist_min", s.slip_histogram.min);
  require_positive("slip_hist_max", s.slip_histogram.max);
  if (!(s.slip_histogram.max > s.slip_histogram.min)) {
    fail("slip_hist_max", "must be > analysis.slip_hist_min");
  }
  const std::int64_t per_decade =
      read_int(entries, "slip_bins_per_decade", s.slip_histogram.bins_per_decade);
  if (per_decade < 1 || per_decade > kMaxBinsPerDecade) {
    fail("slip_bins_per_decade",
         "must be an integer in [1, " + std::to_string(kMaxBinsPerDecade) + "]");
  }
  s.slip_histogram.bins_per_decade = static_cast<int>(per_decade);
  s.contacts_gamma_bin = read_double(entries, "contacts_gamma_bin", s.contacts_gamma_bin);
  require_positive("contacts_gamma_bin", s.contacts_gamma_bin);
  return s;
}

void check_key(std::string_view key) {
  const auto& keys = known_keys();
  if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
    std::string list;
    for (const auto k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
    fail(key, "unknown analysis setting; known: " + list);
  }
}

std::unique_ptr<toml::table> parse_toml(std::string_view text, std::string_view source) {
  try {
    return std::make_unique<toml::table>(toml::parse(text, source));
  } catch (const toml::parse_error& e) {
    std::ostringstream message;
    message << source << ":" << e.source().begin.line << ": " << e.description();
    throw SettingsError("", message.str());
  }
}

// The value of one override as a TOML node: a TOML value, or for the keys that allow it a bare
// word (auto) or a bare comma-separated list.
std::unique_ptr<toml::table> parse_override_value(std::string_view key, std::string_view value) {
  const auto attempt = [](std::string text) -> std::unique_ptr<toml::table> {
    try {
      return std::make_unique<toml::table>(toml::parse("value = " + text + "\n"));
    } catch (const toml::parse_error&) {
      return nullptr;
    }
  };
  if (auto parsed = attempt(std::string(value))) return parsed;
  if (key == "mu_list") {
    if (auto parsed = attempt("[" + std::string(value) + "]")) return parsed;
  }
  if (key == "slip_threshold") {
    if (auto parsed = attempt("\"" + std::string(value) + "\"")) return parsed;
  }
  fail(key, "cannot read the value '" + std::string(value) + "' (expected a TOML value)");
}

}  // namespace

double AnalysisSettings::slip_threshold_for(std::optional<double> force_tol) const {
  if (slip_threshold) return *slip_threshold;
  return kSlipThresholdPerForceTol * force_tol.value_or(kDefaultForceTol);
}

AnalysisSettings parse_analysis_settings(std::string_view study_toml,
                                         const std::vector<std::string>& overrides,
                                         std::string_view source_name) {
  Entries entries;
  entries.documents.push_back(parse_toml(study_toml, source_name));
  if (const toml::node* node = entries.documents.back()->get(kTable); node != nullptr) {
    const toml::table* table = node->as_table();
    if (table == nullptr) throw SettingsError(std::string(kTable), "analysis: expected a table");
    for (const auto& [key, value] : *table) {
      check_key(key.str());
      entries.set(key.str(), &value);
    }
    if (entries.has("mu_list") &&
        (entries.has("mu_min") || entries.has("mu_max") || entries.has("mu_step"))) {
      fail("mu_list", "give either analysis.mu_list or the range mu_min, mu_max, mu_step");
    }
  }
  for (const std::string& assignment : overrides) {
    const std::size_t equals = assignment.find('=');
    if (equals == std::string::npos || equals == 0) {
      throw SettingsError("", "--set '" + assignment + "': expected key=value");
    }
    std::string_view key = std::string_view(assignment).substr(0, equals);
    const std::string_view value = std::string_view(assignment).substr(equals + 1);
    const std::string prefix = std::string(kTable) + ".";
    if (key.substr(0, prefix.size()) == prefix) key.remove_prefix(prefix.size());
    if (key.find('.') != std::string_view::npos) {
      throw SettingsError(std::string(key), "--set " + std::string(key) +
                                                ": analyze takes analysis.<key> settings only");
    }
    check_key(key);
    entries.documents.push_back(parse_override_value(key, value));
    entries.set(key, entries.documents.back()->get("value"));
    if (key == "mu_list") {
      entries.erase("mu_min");
      entries.erase("mu_max");
      entries.erase("mu_step");
    } else if (is_range_key(key)) {
      entries.erase("mu_list");
    }
  }
  return settings_from(entries);
}

AnalysisSettings load_analysis_settings(const std::optional<std::filesystem::path>& study,
                                        const std::vector<std::string>& overrides) {
  if (!study) return parse_analysis_settings("", overrides, "<defaults>");
  std::ifstream in(*study, std::ios::binary);
  if (!in) throw SettingsError("", study->string() + ": cannot read the study file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_analysis_settings(text.str(), overrides, study->string());
}

std::string to_json(const AnalysisSettings& s) {
  common::JsonWriter json;
  json.begin_object();
  json.key("gamma_cut").value(s.gamma_cut);
  if (s.mu_from_list) {
    json.key("mu_list").begin_array();
    for (const double mu : s.mu_grid.values()) json.value(mu);
    json.end_array();
  } else {
    json.key("mu_min").value(s.mu_min);
    json.key("mu_max").value(s.mu_max);
    json.key("mu_step").value(s.mu_step);
  }
  json.key("mu_points").value(static_cast<std::int64_t>(s.mu_grid.size()));
  if (s.slip_threshold) {
    json.key("slip_threshold").value(*s.slip_threshold);
  } else {
    json.key("slip_threshold").value("auto");
    json.key("slip_threshold_per_force_tol").value(kSlipThresholdPerForceTol);
  }
  json.key("count_adjacent").value(s.count_adjacent);
  json.key("allow_mixed").value(s.allow_mixed);
  json.key("include_incomplete").value(s.include_incomplete);
  json.key("slip_hist_min").value(s.slip_histogram.min);
  json.key("slip_hist_max").value(s.slip_histogram.max);
  json.key("slip_bins_per_decade").value(s.slip_histogram.bins_per_decade);
  json.key("contacts_gamma_bin").value(s.contacts_gamma_bin);
  json.end_object();
  std::string text = json.str();
  if (!text.empty() && text.back() == '\n') text.pop_back();
  return text;
}

std::string fingerprint(const AnalysisSettings& s) {
  std::string text = "gamma_cut=" + common::round_trip(s.gamma_cut) + ";mu=";
  for (const double mu : s.mu_grid.values()) text += common::round_trip(mu) + ",";
  text += ";slip_threshold=" + (s.slip_threshold
                                    ? common::round_trip(*s.slip_threshold)
                                    : "auto*" + common::round_trip(kSlipThresholdPerForceTol));
  text += ";count_adjacent=" + std::to_string(s.count_adjacent);
  text += ";slip_hist=" + common::round_trip(s.slip_histogram.min) + "," +
          common::round_trip(s.slip_histogram.max) + "," +
          std::to_string(s.slip_histogram.bins_per_decade);
  text += ";contacts_gamma_bin=" + common::round_trip(s.contacts_gamma_bin);
  return text;
}

}  // namespace pipeline
