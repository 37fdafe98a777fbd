// Forces, energy and virial of harmonic contacts over a neighbor list.
//
// compute_forces() is the hot kernel: it writes the net force on every particle and, only when
// asked (template flag), the energy, the virial W_ab = sum_pairs d_a F_b and the sum of r^2 over
// touching pairs used by pressure control. What is not asked for is not computed.
//
// Sign convention (DESIGN.md 4): d = x_i - x_j, F the force on i, so W is positive under
// compression; stress sigma = W / V, pressure p = tr(W) / (d V), stress ratio mu = -sigma_xy / p.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "sim/geometry/neighbor_list.h"
#include "sim/geometry/vec.h"
#include "sim/interaction/harmonic_contact.h"
#include "sim/interaction/pair_loop.h"

namespace sim {

template <int D>
struct PairSums {
  double energy = 0.0;
  Mat<D> virial = Mat<D>::Zero();
  double r2_sum = 0.0;  // sum of r^2 over touching pairs (pressure control's derivative)
  long long touching = 0;
  std::uint64_t touching_signature = 0;  // with kEnergyAndSignature: touching_pair_signature
};

// The signature of a set of touching pairs (i, j), listed with i <= j, is the sum (mod 2^64) of
// this over its pairs: the same for the same set in any order, and different when contacts are
// made or broken unless, by coincidence, those made and those broken have equal sums of it.
// Integer sums, so every form of the pair loop gives the same. L-BFGS watches it to see when the
// contacts have settled after an instability (LbfgsParams::settle_iterations).
inline constexpr std::uint64_t kSignatureOffsetI = 0x9E3779B9u;  // so that i + it < 2^32
inline constexpr std::uint64_t kSignatureOffsetJ = 0x7F4A7C15u;
inline std::uint64_t touching_pair_signature(std::uint32_t i, std::uint32_t j) {
  return (i + kSignatureOffsetI) * (j + kSignatureOffsetJ);
}

// What a force evaluation computes besides the forces. What is not asked for is not computed.
// kEnergyAndSignature: the energy and the touching pairs' signature (touching_pair_signature).
enum class PairExtras { kNone, kEnergy, kEnergyAndSignature, kSums };

namespace detail {

// accumulate_pair_forces in 3D (padded_forces.cc): the pair loop on copies of the positions and
// forces padded to four doubles per particle, so that a separation, a pair's force and each
// update of f_i and f_j is one operation on four lanes (two of SSE2's, or one of AVX2's where
// the processor has it and allow_avx2 is set) instead of three scalar ones, as Eigen does for a
// 3-vector; by AVX2 also the square roots and divisions of four listed pairs at once. The same
// IEEE operations on every value in the same order as pair_forces_by_twos (r^2 as Eigen's
// squaredNorm, (d_x^2 + d_y^2) + d_z^2, each term as HarmonicContact's, every sum in the list's
// order; no fused multiply-add), so the same bits on any processor. With the copies (two passes
// over the particles), an evaluation with energy in 3D N = 512 at p~ = 1e-3 (fastest of 5 in
// each of three processes, docs/benchmarks.md): 9.9-10.2 us by that loop, 7.7-8.2 us one pair
// at a time by AVX2, 8.8-14.0 us by SSE2; forces alone, four pairs at a time against one (three
// pairs of alternated processes), 7.1-10.4 us against 9.0-13.9 us.
template <PairExtras kExtras>
double padded_pair_forces3(const Configuration<3>& c, const NeighborList<3>& list,
                           const HarmonicContact& contact, std::vector<Vec<3>>& force,
                           PairSums<3>* sums, bool allow_avx2);

// The pair loop on the configuration's own vectors, the touching pairs two at a time: what
// accumulate_pair_forces runs in 2D (where Eigen's 2-vectors fill an SSE2 register already).
template <int D, PairExtras kExtras>
double pair_forces_by_twos(const Configuration<D>& c, const NeighborList<D>& list,
                           const HarmonicContact& contact, std::vector<Vec<D>>& force,
                           PairSums<D>* sums) {
  constexpr bool kWithEnergy = kExtras != PairExtras::kNone;
  constexpr bool kWithSignature = kExtras == PairExtras::kEnergyAndSignature;
  constexpr bool kWithSums = kExtras == PairExtras::kSums;
  force.assign(c.position.size(), Vec<D>::Zero());
  Vec<D>* f = force.data();
  double energy = 0.0;
  std::uint64_t signature = 0;
  double r2_sum = 0.0;
  long long touching = 0;
  Mat<D> virial = Mat<D>::Zero();
  auto add = [&](std::uint32_t i, std::uint32_t j, const Vec<D>& d, double r2, const PairTerm& t) {
    const Vec<D> fij = t.force_over_r * d;
    f[i] += fij;
    f[j] -= fij;
    if constexpr (kWithEnergy) energy += t.energy;
    if constexpr (kWithSignature) signature += touching_pair_signature(i, j);
    if constexpr (kWithSums) {
      virial.noalias() += d * fij.transpose();
      r2_sum += r2;
      ++touching;
    }
  };
  // Touching pairs by twos (HarmonicContact's two-pair form), each added in the list's order:
  // the same terms and the same sums as one pair at a time.
  struct Held {
    std::uint32_t i;
    std::uint32_t j;
    Vec<D> d;
    double r2;
    double sigma;
  } held{0, 0, Vec<D>::Zero(), 0.0, 0.0};
  bool holding = false;
  for_each_touching_pair(
      c, list, [&](std::uint32_t i, std::uint32_t j, const Vec<D>& d, double r2, double sigma) {
        if (!holding) {
          held = {i, j, d, r2, sigma};
          holding = true;
          return;
        }
        const auto [a, b] = contact(held.r2, held.sigma, r2, sigma);
        add(held.i, held.j, held.d, held.r2, a);
        add(i, j, d, r2, b);
        holding = false;
      });
  if (holding) add(held.i, held.j, held.d, held.r2, contact(std::sqrt(held.r2), held.sigma));
  if constexpr (kWithSignature) sums->touching_signature = signature;
  if constexpr (kWithSums) {
    sums->energy = energy;
    sums->virial = virial;
    sums->r2_sum = r2_sum;
    sums->touching = touching;
  }
  return energy;
}

}  // namespace detail

// Sets force[i] to the net contact force on i; returns the energy (but with kNone: 0); with
// kSums also fills *sums (energy, virial, r^2 sum, touching pairs), with kEnergyAndSignature
// its touching_signature.
template <int D, PairExtras kExtras>
double accumulate_pair_forces(const Configuration<D>& c, const NeighborList<D>& list,
                              const HarmonicContact& contact, std::vector<Vec<D>>& force,
                              PairSums<D>* sums) {
  if constexpr (D == 3) {
    return detail::padded_pair_forces3<kExtras>(c, list, contact, force, sums, true);
  } else {
    return detail::pair_forces_by_twos<D, kExtras>(c, list, contact, force, sums);
  }
}

// Sets force[i] to the net contact force on i. With kSums, also fills *sums.
template <int D, bool kSums>
void compute_forces(const Configuration<D>& c, const NeighborList<D>& list,
                    const HarmonicContact& contact, std::vector<Vec<D>>& force,
                    PairSums<D>* sums = nullptr) {
  accumulate_pair_forces<D, kSums ? PairExtras::kSums : PairExtras::kNone>(c, list, contact, force,
                                                                           sums);
}

// Sets force[i] to the net contact force on i and returns the energy: what a line search needs,
// without the virial and the pressure-control sums; and, if asked, the touching pairs'
// signature (touching_pair_signature).
template <int D>
double compute_forces_energy(const Configuration<D>& c, const NeighborList<D>& list,
                             const HarmonicContact& contact, std::vector<Vec<D>>& force,
                             std::uint64_t* touching_signature = nullptr) {
  if (touching_signature == nullptr) {
    return accumulate_pair_forces<D, PairExtras::kEnergy>(c, list, contact, force, nullptr);
  }
  PairSums<D> sums;
  const double energy =
      accumulate_pair_forces<D, PairExtras::kEnergyAndSignature>(c, list, contact, force, &sums);
  *touching_signature = sums.touching_signature;
  return energy;
}

}  // namespace sim
