#include "reports/fit_summary.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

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
    out[name] = Estimate{number(v, "value"), number(v, "error"), number(v, "systematic")};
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
  std::vector<GroupFit> groups;
  for (const auto& g : doc["groups"]) {
    GroupFit out;
    out.d = g.value("d", 0);
    out.p_tilde = number(g, "p_tilde");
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
        out.choice = text(c, "why");
      }
    }
    groups.push_back(std::move(out));
  }
  return groups;
}

}  // namespace reports
