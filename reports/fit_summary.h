// FitSummary: what the report needs of fit.json (format "yieldscale fit", documented in
// fits/fit_output.h): per (d, p~) group every fit of the N_min sweep and the chosen (headline)
// result. Read with nlohmann::json; missing or null values become NaN, never numbers.
#pragma once

#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace reports {

struct Estimate {
  double value = std::numeric_limits<double>::quiet_NaN();
  double error = std::numeric_limits<double>::quiet_NaN();
  double systematic = std::numeric_limits<double>::quiet_NaN();
};

struct GroupFit {
  struct Fit {
    std::string id;
    std::string observables;  // e.g. "F+gamma_slip+gamma_ms"
    std::string corrections;
    long long n_min = 0;
    std::string status;
    std::string reason;
    double chi2_per_dof = std::numeric_limits<double>::quiet_NaN();
    std::map<std::string, Estimate> parameters;
    Estimate parameter(const std::string& name) const {
      const auto it = parameters.find(name);
      return it == parameters.end() ? Estimate{} : it->second;
    }
  };
  int d = 0;
  double p_tilde = 0.0;
  bool refused = false;
  std::string refusal;
  std::vector<Fit> fits;
  int chosen = -1;     // index into fits, or -1
  Fit chosen_result;   // the chosen selection (values with statistical and systematic errors)
  std::string choice;  // why it was chosen
  const Fit* headline() const { return chosen >= 0 ? &chosen_result : nullptr; }
};

// Throws std::runtime_error naming the file on unreadable or malformed JSON.
std::vector<GroupFit> read_fit_summary(const std::filesystem::path& fit_json);

}  // namespace reports
