#include "reports/fit_summary.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "common/percentile.h"

namespace reports {

using Json = nlohmann::json;

namespace {

double number(const Json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number()) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return j[key].get<double>();
}

std::string text(const Json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_string()) return {};
  return j[key].get<std::string>();
}

std::string observables(const Json& j) {
  if (j.contains("observables_label") && j["observables_label"].is_string()) {
    return j["observables_label"].get<std::string>();
  }
  if (!j.contains("observables")) return {};
  const Json& o = j["observables"];
  if (o.is_string()) return o.get<std::string>();
  std::string s;
  for (const auto& e : o) {
    if (e.is_string()) s += (s.empty() ? "" : "+") + e.get<std::string>();
  }
  return s;
}

std::map<std::string, Estimate> parameters(const Json& j) {
  std::map<std::string, Estimate> out;
  if (!j.contains("parameters") || !j["parameters"].is_object()) return out;
  for (const auto& [name, v] : j["parameters"].items()) {
    if (!v.is_object()) continue;
    Estimate e{number(v, "value"), number(v, "error"), number(v, "systematic"), {}};
    if (v.contains("bootstrap_values") && v["bootstrap_values"].is_array()) {
      for (const auto& x : v["bootstrap_values"]) {
        e.replicates.push_back(x.is_number() ? x.get<double>()
                                             : std::numeric_limits<double>::quiet_NaN());
      }
    }
    out[name] = std::move(e);
  }
  return out;
}

}  // namespace

std::vector<GroupFit> read_fit_summary(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot read");
  Json doc;
  try {
    doc = Json::parse(in);
  } catch (const Json::exception& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
  if (!doc.contains("groups") || !doc["groups"].is_array()) {
    throw std::runtime_error(path.string() + ": no 'groups' array (not a yieldscale fit.json)");
  }
  const Json settings = doc.contains("settings") ? doc["settings"] : Json::object();
  std::vector<GroupFit> groups;
  for (const auto& g : doc["groups"]) {
    GroupFit out;
    out.d = g.value("d", 0);
    out.p_tilde = number(g, "p_tilde");
    out.error_method = text(g, "error_method");
    if (settings.is_object() && settings.contains("seed") && settings["seed"].is_number()) {
      out.bootstrap_seed = settings["seed"].get<long long>();
    }
    if (settings.is_object() && settings.contains("bootstrap") &&
        settings["bootstrap"].is_number()) {
      out.bootstrap_resamples = settings["bootstrap"].get<long long>();
    }
    for (const auto& e : g.value("bootstrap_runs", Json::array())) {
      if (!e.is_object()) continue;
      std::vector<long long> seeds;
      for (const auto& x : e.value("seeds", Json::array())) {
        if (x.is_number()) seeds.push_back(x.get<long long>());
      }
      out.bootstrap_runs.emplace_back(e.value("N", 0LL), std::move(seeds));
    }
    out.refused = g.value("refused", false);
    out.refusal = text(g, "refusal");
    for (const auto& f : g.value("fits", Json::array())) {
      GroupFit::Fit fit;
      fit.id = text(f, "id");
      fit.observables = observables(f);
      fit.corrections = text(f, "corrections");
      fit.n_min = f.contains("N_min") && f["N_min"].is_number() ? f["N_min"].get<long long>() : 0;
      fit.status = text(f, "status");
      fit.reason = text(f, "reason");
      fit.chi2_per_dof = number(f, "chi2_per_dof");
      fit.parameters = parameters(f);
      out.fits.push_back(std::move(fit));
    }
    if (g.contains("chosen") && g["chosen"].is_object()) {
      const Json& c = g["chosen"];
      const std::string id =
          c.contains("fit") && c["fit"].is_string() ? c["fit"].get<std::string>() : std::string();
      for (std::size_t i = 0; i < out.fits.size(); ++i) {
        if (out.fits[i].id == id) out.chosen = static_cast<int>(i);
      }
      if (out.chosen >= 0) {
        out.chosen_result = out.fits[static_cast<std::size_t>(out.chosen)];
        out.chosen_result.parameters = parameters(c);
        // The selection carries values and errors; the replicates are its fit's.
        for (auto& [name, e] : out.chosen_result.parameters) {
          const Estimate of_fit = out.fits[static_cast<std::size_t>(out.chosen)].parameter(name);
          if (e.replicates.empty() && of_fit.value == e.value) e.replicates = of_fit.replicates;
        }
        out.choice = text(c, "why");
      }
    }
    groups.push_back(std::move(out));
  }
  return groups;
}

PairedShift paired_shift(const GroupFit& reference, const GroupFit& variant,
                         const std::string& parameter) {
  PairedShift out;
  const auto* ref_fit = reference.headline();
  const auto* var_fit = variant.headline();
  if (ref_fit == nullptr || var_fit == nullptr) return out;
  const Estimate a = ref_fit->parameter(parameter);
  const Estimate b = var_fit->parameter(parameter);
  out.shift = b.value - a.value;
  if (reference.error_method != "run_bootstrap" || variant.error_method != "run_bootstrap") {
    out.why_not = "not both run-bootstrapped";
    return out;
  }
  if (reference.bootstrap_seed != variant.bootstrap_seed ||
      reference.bootstrap_resamples != variant.bootstrap_resamples) {
    out.why_not = "the fits' bootstrap seeds or resamples differ";
    return out;
  }
  bool seeds_known = !reference.bootstrap_runs.empty();
  for (const auto& e : reference.bootstrap_runs) seeds_known = seeds_known && !e.second.empty();
  if (!seeds_known || reference.bootstrap_runs != variant.bootstrap_runs) {
    out.why_not = "the replicates did not draw the same packings";
    return out;
  }
  if (a.replicates.empty() || a.replicates.size() != b.replicates.size()) {
    out.why_not = "no replicates recorded";
    return out;
  }
  std::vector<double> differences;
  for (std::size_t k = 0; k < a.replicates.size(); ++k) {
    if (std::isfinite(a.replicates[k]) && std::isfinite(b.replicates[k])) {
      differences.push_back(b.replicates[k] - a.replicates[k]);
    }
  }
  out.pairs = static_cast<int>(differences.size());
  constexpr std::size_t kMinPairs = 10;
  if (differences.size() < std::max(kMinPairs, a.replicates.size() / 2)) {
    out.why_not = "too few replicates converged in both fits";
    return out;
  }
  std::sort(differences.begin(), differences.end());
  out.error = common::one_sigma_half_range(differences);
  return out;
}

}  // namespace reports
