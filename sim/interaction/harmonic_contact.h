// HarmonicContact: the paper's purely repulsive contact law, one pair at a time.
//
//   U_ij = (K/2) (sigma_ij - r)^2           for r < sigma_ij, else 0
//   F_ij = K (sigma_ij / r - 1) r_ij         force on i, r_ij = x_i - x_j, r = |r_ij|
//
// sigma_ij is the mean diameter of i and j (Thompson & Clark 2019, Methods; O'Hern et al.,
// PRE 68, 011306, 2003). Units: lengths in D_s, K the stiffness. The evaluator knows nothing of
// boxes or lists (see PairLoop).
#pragma once

#include <array>
#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace sim {

struct PairTerm {
  double energy;        // U_ij
  double force_over_r;  // F_ij = force_over_r * r_ij
};

class HarmonicContact {
 public:
  explicit HarmonicContact(double stiffness) : stiffness_(stiffness) {}

  double stiffness() const { return stiffness_; }

  // Precondition: 0 < r < sigma (the caller tests r^2 < sigma^2 first).
  PairTerm operator()(double r, double sigma) const {
    const double overlap = sigma - r;
    return {0.5 * stiffness_ * overlap * overlap, stiffness_ * overlap / r};
  }

  // Two pairs at once, from their r^2 (r = sqrt(r^2), then as operator() on each), lane by
  // lane: packed square roots and divisions are IEEE's, correctly rounded like the scalar ones,
  // so each term has the bits operator() gives it. The square root and the division take most
  // of a pair's time, and the divider they share takes two lanes in about the time of one.
  // Precondition: 0 < r^2 < sigma^2 for both.
  std::array<PairTerm, 2> operator()(double r2_a, double sigma_a, double r2_b,
                                     double sigma_b) const {
#if defined(__SSE2__)
    const __m128d r = _mm_sqrt_pd(_mm_set_pd(r2_b, r2_a));  // lanes: a, b
    const __m128d overlap = _mm_sub_pd(_mm_set_pd(sigma_b, sigma_a), r);
    const __m128d energy = _mm_mul_pd(_mm_mul_pd(_mm_set1_pd(0.5 * stiffness_), overlap), overlap);
    const __m128d force_over_r = _mm_div_pd(_mm_mul_pd(_mm_set1_pd(stiffness_), overlap), r);
    return {PairTerm{_mm_cvtsd_f64(energy), _mm_cvtsd_f64(force_over_r)},
            PairTerm{_mm_cvtsd_f64(_mm_unpackhi_pd(energy, energy)),
                     _mm_cvtsd_f64(_mm_unpackhi_pd(force_over_r, force_over_r))}};
#else
    return {(*this)(std::sqrt(r2_a), sigma_a), (*this)(std::sqrt(r2_b), sigma_b)};
#endif
  }

 private:
  double stiffness_;
};

}  // namespace sim
