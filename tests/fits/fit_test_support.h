// Helpers shared by the fits tests: synthetic groups ready to fit, and fits with bootstrap
// errors from them.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "fits/auto_start.h"
#include "fits/bootstrap.h"
#include "fits/collapse_fit.h"
#include "fits/fit_data.h"
#include "fits/synthetic.h"
#include "tests/fits/temp_dir.h"

namespace fits::testing {

// A small, fast study: 5 sizes (2D N = 32..512), 60 runs of 600 correlated states each.
inline SyntheticSpec small_spec() {
  SyntheticSpec spec;
  spec.sizes = {32, 64, 128, 256, 512};
  spec.runs_per_size = 60;
  spec.states_per_run = 600;
  return spec;
}

// A synthetic study, prepared, linked to its run layer and started: everything a fit needs.
struct SyntheticGroup {
  RunLayer layer;
  PreparedGroup group;
  GroupRuns runs;
  GroupStart start;
};

inline SyntheticGroup make_group(const SyntheticSpec& spec, std::uint64_t seed,
                                 const DataOptions& data = {}) {
  SyntheticGroup g;
  g.layer = generate_run_layer(spec, seed);
  const std::vector<Group> groups = group_tables(tables_from_layer(g.layer));
  g.group = prepare_group(groups.at(0), data);
  const auto why = link_run_layer(g.group, g.layer, data, g.runs);
  EXPECT_FALSE(why.has_value()) << *why;
  g.start = find_start(g.group, StartOptions{});
  return g;
}

inline FitSpec spec_of(bool f, bool slip, bool ms, Corrections corrections = Corrections::kNone,
                       std::int64_t n_min = 0) {
  FitSpec s;
  s.observables = {f, slip, ms};
  s.corrections = corrections;
  s.n_min = n_min;
  return s;
}

// Fits and bootstraps over runs (`resamples` replicates).
inline FitResult fit_with_bootstrap(const SyntheticGroup& g, const FitSpec& spec, int resamples,
                                    const FitSettings& settings = {}) {
  std::unique_ptr<CollapseProblem> problem;
  FitResult r = fit_collapse(g.group, g.start, spec, settings, nullptr, &problem);
  if (problem && resamples > 0) {
    std::vector<BootstrapTarget> targets = {{problem.get(), &r}};
    ReplicateSource source(g.group, BootstrapMethod::kRuns, &g.runs, DataOptions{}, 12345,
                           needed_rows(g.group, targets));
    run_bootstrap(source, targets, resamples, settings);
  }
  check_alternatives(r);
  return r;
}

inline double truth_of(const ScalingTruth& t, Parameter p) {
  switch (p) {
    case Parameter::kMuC:
      return t.mu_c;
    case Parameter::kNu:
      return t.nu;
    case Parameter::kBetaOverNu:
      return t.beta_over_nu;
    case Parameter::kNuMs:
      return t.nu_ms;
    case Parameter::kBetaMsOverNuMs:
      return t.beta_ms_over_nu_ms;
    case Parameter::kOmega:
      return t.omega;
  }
  return 0.0;
}

}  // namespace fits::testing
