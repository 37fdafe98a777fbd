// Synthetic stress-ratio series that look like a sheared packing's: elastic loading interrupted
// by slips, with a slip rate that grows with mu, so that mu plateaus near mu_c after an initial
// rise. For benchmarks, tests and demonstrations of the pipeline only; no physics is claimed.
//
// Model, per strain step d_gamma: mu += slope d_gamma + noise; with probability
// rate d_gamma exp((mu - mu_c) / width) a slip drops mu by a power-law distributed amount
// (exponent 1.5 above drop_min), and the energy by a proportional amount; contacts change at
// slips. Deterministic for a seed.
#pragma once

#include <cstdint>
#include <vector>

namespace pipeline {

struct SyntheticSeriesSpec {
  std::int64_t n_states = 30001;
  double d_gamma = 1e-4;
  int dimension = 2;
  int N = 256;
  double mu_c = 0.1;
  double slope = 2.0;             // d mu / d gamma on elastic branches
  double width = 0.01;            // how sharply the slip rate rises near mu_c
  double rate = 50.0;             // slips per unit strain at mu = mu_c
  double drop_min = 2e-3;         // smallest slip
  double noise = 2e-6;            // relaxation noise in mu per state
  double excess_contacts = 0.05;  // mean Delta Z / Z_iso
  std::uint64_t seed = 1;
};

struct SyntheticSeries {
  std::vector<std::int64_t> step;
  std::vector<double> gamma;
  std::vector<double> mu;
  std::vector<double> pressure;
  std::vector<double> energy;
  std::vector<double> z;
  std::vector<double> z_iso;
  std::vector<std::int64_t> rattlers;
  std::vector<std::int64_t> contacts_made;
  std::vector<std::int64_t> contacts_broken;
};

SyntheticSeries make_synthetic_series(const SyntheticSeriesSpec& spec);

}  // namespace pipeline
