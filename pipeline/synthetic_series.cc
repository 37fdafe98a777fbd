#include "pipeline/synthetic_series.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace pipeline {

SyntheticSeries make_synthetic_series(const SyntheticSeriesSpec& spec) {
  std::mt19937_64 random(spec.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const auto n = static_cast<std::size_t>(std::max<std::int64_t>(spec.n_states, 0));
  SyntheticSeries s;
  s.step.resize(n);
  s.gamma.resize(n);
  s.mu.resize(n);
  s.pressure.resize(n);
  s.energy.resize(n);
  s.z.resize(n);
  s.z_iso.resize(n);
  s.rattlers.resize(n);
  s.contacts_made.resize(n);
  s.contacts_broken.resize(n);
  const double d = spec.dimension;
  const double fluctuation = 1.0 / std::sqrt(static_cast<double>(spec.N));
  double mu = 0.02 * normal(random) * fluctuation;
  double energy = 0.05 * spec.N;
  std::int64_t rattlers = spec.N / 20;
  for (std::size_t i = 0; i < n; ++i) {
    bool slipped = false;
    if (i > 0) {
      mu += spec.slope * spec.d_gamma + spec.noise * normal(random);
      energy += 0.5 * spec.N * spec.d_gamma * mu;
      const double hazard =
          spec.rate * spec.d_gamma * std::exp((mu - spec.mu_c) / (spec.width + fluctuation * 0.02));
      if (uniform(random) < hazard) {
        const double drop =
            std::min(spec.drop_min * std::pow(1.0 - uniform(random), -1.0 / 1.5), 0.2);
        mu -= drop;
        energy -= 2.0 * spec.N * drop * drop;
        slipped = true;
      }
    }
    if (uniform(random) < 0.01) {
      rattlers =
          std::clamp<std::int64_t>(rattlers + (uniform(random) < 0.5 ? -1 : 1), 0, spec.N / 5);
    }
    const double active = static_cast<double>(spec.N - rattlers);
    const double z_iso = 2.0 * (d * active - d + 1.0) / active;
    s.step[i] = static_cast<std::int64_t>(i);
    s.gamma[i] = spec.d_gamma * static_cast<double>(i);
    s.mu[i] = mu;
    s.pressure[i] = 1.0 + 0.002 * normal(random);
    s.energy[i] = energy;
    s.z[i] = z_iso * (1.0 + spec.excess_contacts * (1.0 + 0.1 * normal(random)));
    s.z_iso[i] = z_iso;
    s.rattlers[i] = rattlers;
    s.contacts_made[i] = slipped ? 1 + static_cast<std::int64_t>(uniform(random) * 10) : 0;
    s.contacts_broken[i] = slipped ? 1 + static_cast<std::int64_t>(uniform(random) * 10) : 0;
  }
  return s;
}

}  // namespace pipeline
