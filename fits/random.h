// Rng: a small, fully specified pseudo-random generator and the few distributions the fitter
// needs (uniform, integer below n, standard normal, gamma).
//
// The engine is xoshiro256** (Blackman and Vigna) seeded through splitmix64, and the
// distributions are written out here (Marsaglia's polar method, Marsaglia and Tsang's gamma
// sampler), because std::normal_distribution and friends are not specified by the standard: the
// synthetic data sets and the bootstrap resamples must be the same numbers on every platform.
// A (seed, stream) pair names an independent sequence, so replicate b of a bootstrap can be
// drawn without drawing replicates 0..b-1.
//
// Not here: cryptographic quality, or thread safety (one Rng per thread of work).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace fits {

class Rng {
 public:
  explicit Rng(std::uint64_t seed, std::uint64_t stream = 0);

  // The next 64 random bits.
  std::uint64_t next();
  // Uniform in [0, 1), 53 random bits.
  double uniform();
  // Uniform integer in [0, n); n > 0. Unbiased (rejection of the short residue class).
  std::uint64_t below(std::uint64_t n);
  // Standard normal deviate.
  double normal();
  // Gamma(shape, scale 1) deviate; shape > 0.
  double gamma(double shape);

 private:
  std::array<std::uint64_t, 4> state_{};
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace fits
