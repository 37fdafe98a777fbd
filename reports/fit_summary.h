// FitSummary: what the report needs of fit.json (format "yieldscale fit", documented in
// fits/fit_output.h): per (d, p~) group every fit of the N_min sweep and the chosen (headline)
// result. Read with nlohmann::json; missing or null values become NaN, never numbers.
#pragma once

#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace reports {

struct Estimate {
  double value = std::numeric_limits<double>::quiet_NaN();
  double error = std::numeric_limits<double>::quiet_NaN();
  double systematic = std::numeric_limits<double>::quiet_NaN();
  // The bootstrap replicates' estimates in replicate order (NaN: not converged); empty without.
  std::vector<double> replicates;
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
  std::string error_method;           // "run_bootstrap", "parametric_bootstrap", "covariance", ...
  long long bootstrap_seed = -1;      // the fit's settings.seed
  long long bootstrap_resamples = 0;  // settings.bootstrap
  // Run bootstrap: per ensemble in drawing order, N and the runs' seeds (fits/fit_output.h).
  std::vector<std::pair<long long, std::vector<long long>>> bootstrap_runs;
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

// The shift of a headline parameter between two fits of the same packings (variant minus
// reference) and the error of that shift. Their errors are correlated, so the shift's error is
// not the two combined. With the run bootstrap, replicate b of both fits drew the same packings
// when the seed, the number of resamples and the runs of every ensemble (seeds, in drawing order)
// agree; the differences of the replicates' estimates are then the shift's bootstrap
// distribution, and its error is half their 15.87-84.13 percentile range (as
// fits/bootstrap.cc, common/percentile.h), from at least max(10, half the replicates) pairs where
// both converged.
// Otherwise error is NaN and why_not says why; shift is NaN without two headlines.
struct PairedShift {
  double shift = std::numeric_limits<double>::quiet_NaN();
  double error = std::numeric_limits<double>::quiet_NaN();
  int pairs = 0;
  std::string why_not;
};
PairedShift paired_shift(const GroupFit& reference, const GroupFit& variant,
                         const std::string& parameter);

}  // namespace reports
