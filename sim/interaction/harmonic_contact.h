// HarmonicContact: the paper's purely repulsive contact law, one pair at a time.
//
//   U_ij = (K/2) (sigma_ij - r)^2           for r < sigma_ij, else 0
//   F_ij = K (sigma_ij / r - 1) r_ij         force on i, r_ij = x_i - x_j, r = |r_ij|
//
// sigma_ij is the mean diameter of i and j (Thompson & Clark 2019, Methods; O'Hern et al.,
// PRE 68, 011306, 2003). Units: lengths in D_s, K the stiffness. The evaluator knows nothing of
// boxes or lists (see PairLoop).
#pragma once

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

 private:
  double stiffness_;
};

}  // namespace sim
