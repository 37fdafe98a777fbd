// Forces, energy and virial agree with each other: central finite differences of the energy
// give the forces, the virial gives dU/dgamma under affine shear and dU/dV under uniform
// scaling, the forces sum to zero, and the forces do not depend on how the Lees-Edwards offset
// or the particle images are represented. 2D and 3D, on overlapping configurations with many
// contacts across the sheared y faces.
#include "sim/interaction/forces.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "sim/dynamics/pressure_control.h"
#include "sim/dynamics/system.h"
#include "sim/geometry/configuration.h"
#include "sim/geometry/neighbor_list.h"
#include "sim/interaction/pair_loop.h"
#include "sim/protocol/prepare.h"
#include "tests/support/dims.h"

namespace sim {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kStiffness = 1.0;
constexpr double kSkin = 0.3;
constexpr double kPTilde = 0.05;  // overlaps of about 5% of a diameter

// Finite-difference step for positions and for strain and scale (lengths are O(1-10), so a
// relative step of 1e-5 moves each separation by at most ~1e-4).
constexpr double kStep = 1e-5;
// No listed pair may be within this of contact, so no stencil point crosses r = sigma (where
// U'' jumps): a stencil changes a listed separation (r < 1.7) by at most 1.7 kStep, ~60x less.
constexpr double kContactGap = 1e-3;
// Central differences: truncation h^2 |U'''| / 6 with |U'''| <~ 10 K / D_s for overlaps of a
// few percent and r >~ 0.5, so ~2e-10; round-off of the energy sum, (pairs ~ 200) * eps * U / h
// with U ~ 0.1, so ~2e-10. Forces are ~0.03 K D_s (the perturbation), so the error is <~ 1e-8 of
// the largest force; 1e-7 leaves a factor 10 (measured: ~3e-10).
constexpr double kFdRelTol = 1e-7;
// dU/dgamma and dU/dV relative to V p ~ 2.5: truncation h^2 |U_ggg| / 6 with |U_ggg| ~ sum over
// contacts of K r^3 ~ 200, so ~3e-9, i.e. ~1e-9 relative; round-off as above. 1e-8 leaves a
// factor 10 (measured: <= 3e-11).
constexpr double kVirialRelTol = 1e-8;
// Sum of N forces each O(p~): each component rounds at eps |F|, and N ~ 100 terms accumulate.
constexpr double kMomentumRelTol = 256 * kEps;
// Two representations of the same lattice vector differ by round-off in an image shift of size
// up to ~5 L ~ 50 D_s: 50 * eps ~ 1e-14 in a separation, times K; 1e-12 leaves a margin.
constexpr double kRepresentationTol = 1e-12;

template <typename T>
class ForceInvariants : public ::testing::Test {};
TYPED_TEST_SUITE(ForceInvariants, Dims);

template <int D>
int particles() {
  return D == 2 ? 40 : 48;
}

// A packing compressed to p~ = 0.05 from a dense random placement, then perturbed at random by
// up to 0.03 D_s per coordinate (so forces are far from balanced) and sheared affinely to
// `strain` (positions x += strain * y: the offset wraps several times for strain > 1). Seeds
// are tried in turn until no pair is within kContactGap of contact.
template <int D>
Configuration<D> overlapping_configuration(double strain, std::uint64_t seed) {
  const double phi = D == 2 ? 0.86 : 0.66;
  Configuration<D> base = random_placement<D>(particles<D>(), 1.4, phi, seed);
  System<D> system(base, grain_masses<D>(base.diameter, 1.0), kStiffness, kSkin);
  RelaxSettings settings;
  settings.max_rescales = 2000;
  settings.max_scale_step = 1e-2;
  const auto prepared = relax_at_pressure<D>(system, kStiffness * kPTilde, settings, nullptr);
  EXPECT_TRUE(prepared.converged) << prepared.reason;
  for (std::uint64_t attempt = 0; attempt < 200; ++attempt) {
    Configuration<D> c = system.config;
    std::mt19937_64 rng(seed * 1000 + attempt);
    for (auto& x : c.position) {
      for (int a = 0; a < D; ++a) x[a] += 0.03 * (2.0 * unit_random(rng) - 1.0);
    }
    c.shear_affine(strain, strain);
    NeighborList<D> list(1.4, kSkin);
    list.build(c);
    double gap = std::numeric_limits<double>::infinity();
    long long boundary_contacts = 0;
    for (const auto& [i, j] : list.interior()) {
      const double sigma = 0.5 * (c.diameter[i] + c.diameter[j]);
      gap = std::min(gap, std::abs((c.position[i] - c.position[j]).norm() - sigma));
    }
    for (const auto& p : list.boundary()) {
      const double sigma = 0.5 * (c.diameter[p.i] + c.diameter[p.j]);
      const double r = (c.position[p.i] - c.position[p.j] - c.box.image_shift(p.image)).norm();
      gap = std::min(gap, std::abs(r - sigma));
      boundary_contacts += r < sigma && p.image[1] != 0;
    }
    if (gap > kContactGap && boundary_contacts > 0) return c;
  }
  ADD_FAILURE() << "no configuration without near-contacts found";
  return system.config;
}

template <int D>
PairSums<D> sums_of(const Configuration<D>& c, std::vector<Vec<D>>* force = nullptr) {
  NeighborList<D> list(1.4, kSkin);
  list.build(c);
  std::vector<Vec<D>> f;
  PairSums<D> sums;
  compute_forces<D, true>(c, list, HarmonicContact(kStiffness), f, &sums);
  if (force) *force = f;
  return sums;
}

template <int D>
double energy_of(const Configuration<D>& c) {
  return sums_of(c).energy;
}

template <int D>
double largest_force(const std::vector<Vec<D>>& f) {
  double m = 0.0;
  for (const auto& v : f) m = std::max(m, v.norm());
  return m;
}

const std::vector<double> kStrains = {0.0, 0.37, 2.7, -1.3};

TYPED_TEST(ForceInvariants, ForcesAreMinusEnergyGradient) {
  constexpr int D = TypeParam::value;
  for (double strain : kStrains) {
    SCOPED_TRACE("strain " + std::to_string(strain));
    const Configuration<D> c = overlapping_configuration<D>(strain, 3);
    std::vector<Vec<D>> force;
    const PairSums<D> sums = sums_of(c, &force);
    ASSERT_GT(sums.touching, c.size());  // a well-connected overlapping packing
    const double scale = largest_force<D>(force);
    ASSERT_GT(scale, 0.0);
    double worst = 0.0;
    for (int i = 0; i < c.size(); ++i) {
      for (int a = 0; a < D; ++a) {
        Configuration<D> plus = c;
        Configuration<D> minus = c;
        plus.position[i][a] += kStep;
        minus.position[i][a] -= kStep;
        const double fd = -(energy_of(plus) - energy_of(minus)) / (2.0 * kStep);
        worst = std::max(worst, std::abs(fd - force[i][a]));
        EXPECT_NEAR(fd, force[i][a], kFdRelTol * scale) << "particle " << i << " axis " << a;
      }
    }
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", worst / scale);
    this->RecordProperty("relative_fd_error_at_strain_" + std::to_string(strain), text);
  }
}

TYPED_TEST(ForceInvariants, ShearStressIsEnergyStrainDerivative) {
  constexpr int D = TypeParam::value;
  for (double strain : kStrains) {
    SCOPED_TRACE("strain " + std::to_string(strain));
    const Configuration<D> c = overlapping_configuration<D>(strain, 4);
    const PairSums<D> sums = sums_of(c);
    const double volume = c.box.volume();
    const Mat<D> stress = sums.virial / volume;
    const double p = stress.trace() / D;
    ASSERT_GT(p, 0.0);
    // Central forces: the virial is symmetric.
    // Entry (a, b) sums d_a (f d_b), entry (b, a) d_b (f d_a): one rounding apart per pair.
    EXPECT_NEAR((stress - stress.transpose()).norm(), 0.0, 256 * kEps * p);
    // Affine shear x += dg y, box strain += dg: dU/dgamma = -V sigma_xy (stress positive under
    // compression, so a packing resisting positive shear has sigma_xy < 0 and mu > 0).
    Configuration<D> plus = c;
    Configuration<D> minus = c;
    plus.shear_affine(kStep, strain + kStep);
    minus.shear_affine(-kStep, strain - kStep);
    const double du_dgamma = (energy_of(plus) - energy_of(minus)) / (2.0 * kStep);
    EXPECT_NEAR(du_dgamma, -volume * stress(0, 1), kVirialRelTol * volume * p);
  }
}

TYPED_TEST(ForceInvariants, PressureIsMinusEnergyVolumeDerivative) {
  constexpr int D = TypeParam::value;
  for (double strain : kStrains) {
    SCOPED_TRACE("strain " + std::to_string(strain));
    const Configuration<D> c = overlapping_configuration<D>(strain, 5);
    const PairSums<D> sums = sums_of(c);
    const double volume = c.box.volume();
    const double p = sums.virial.trace() / (D * volume);
    // Uniform scaling of box and positions by s: V = s^D V0, so dU/dV = U'(s) / (D V0) at s = 1.
    Configuration<D> plus = c;
    Configuration<D> minus = c;
    plus.scale(1.0 + kStep);
    minus.scale(1.0 - kStep);
    const double du_ds = (energy_of(plus) - energy_of(minus)) / (2.0 * kStep);
    const double du_dv = du_ds / (D * volume);
    EXPECT_NEAR(-du_dv, p, kVirialRelTol * p);
    // Each diagonal component likewise: stretching axis a alone (x_a *= s, L_a *= s) gives
    // sigma_aa = -(1/V) dU/d(ln s). The stretch maps the cell vector b = (U, L_y, 0) to
    // (s U, L_y, 0) for a = x (strain s gamma), to (U, s L_y, 0) for a = y (strain gamma / s),
    // and leaves it for a = z.
    for (int a = 0; a < D; ++a) {
      auto stretched = [&](double s) {
        Configuration<D> t = c;
        Vec<D> l = t.box.lengths();
        l[a] *= s;
        const double g = a == 0 ? strain * s : (a == 1 ? strain / s : strain);
        t.box = LeesEdwardsBox<D>(l, g);
        for (auto& x : t.position) x[a] *= s;
        return t;
      };
      const double d =
          (energy_of(stretched(1.0 + kStep)) - energy_of(stretched(1.0 - kStep))) / (2.0 * kStep);
      EXPECT_NEAR(-d / volume, sums.virial(a, a) / volume, kVirialRelTol * p) << "axis " << a;
    }
  }
}

TYPED_TEST(ForceInvariants, TotalForceVanishes) {
  constexpr int D = TypeParam::value;
  for (double strain : kStrains) {
    const Configuration<D> c = overlapping_configuration<D>(strain, 6);
    std::vector<Vec<D>> force;
    sums_of(c, &force);
    Vec<D> total = Vec<D>::Zero();
    double sum_abs = 0.0;
    for (const auto& f : force) {
      total += f;
      sum_abs += f.norm();
    }
    EXPECT_LE(total.norm(), kMomentumRelTol * sum_abs) << "strain " << strain;
  }
}

TYPED_TEST(ForceInvariants, OffsetRepresentationDoesNotMatter) {
  constexpr int D = TypeParam::value;
  // The same lattice three ways: strain s, strain s + L_x / L_y (offset +L_x), strain
  // s - 2 L_x / L_y; and the same particles translated by random lattice vectors. Forces,
  // energy and virial agree to round-off.
  for (double strain : kStrains) {
    SCOPED_TRACE("strain " + std::to_string(strain));
    const Configuration<D> c = overlapping_configuration<D>(strain, 7);
    std::vector<Vec<D>> f0;
    const PairSums<D> s0 = sums_of(c, &f0);
    const double ratio = c.box.length(0) / c.box.length(1);
    std::vector<Configuration<D>> variants;
    for (double k : {1.0, -2.0}) {
      Configuration<D> t = c;
      t.box.set_strain(strain + k * ratio);
      variants.push_back(t);
    }
    {
      Configuration<D> t = c;
      std::mt19937_64 rng(17);
      for (auto& x : t.position) {
        std::array<int, D> n{};
        for (int a = 0; a < D; ++a) n[a] = static_cast<int>(rng() % 5) - 2;
        x += t.box.image_shift(n);
      }
      variants.push_back(t);
      Configuration<D> w = c;
      w.wrap_all();
      variants.push_back(w);
    }
    for (std::size_t v = 0; v < variants.size(); ++v) {
      std::vector<Vec<D>> f;
      const PairSums<D> s = sums_of(variants[v], &f);
      EXPECT_EQ(s.touching, s0.touching) << "variant " << v;
      EXPECT_NEAR(s.energy, s0.energy, kRepresentationTol) << "variant " << v;
      EXPECT_NEAR((s.virial - s0.virial).norm(), 0.0, kRepresentationTol * c.size())
          << "variant " << v;
      double worst = 0.0;
      for (int i = 0; i < c.size(); ++i) worst = std::max(worst, (f[i] - f0[i]).norm());
      EXPECT_LE(worst, kRepresentationTol) << "variant " << v;
    }
  }
}

TYPED_TEST(ForceInvariants, KernelsGiveTheBitsOfOnePairAtATime) {
  constexpr int D = TypeParam::value;
  // compute_forces evaluates the touching pairs two at a time in 2D (HarmonicContact's two-pair
  // form, packed square roots and divisions) and in 3D on positions and forces padded to four
  // lanes, by SSE2 or, where the processor has it, AVX2. The contact law one pair at a time, in
  // the list's order, must give the same forces, energy and virial bit for bit: IEEE square
  // roots and divisions are correctly rounded whatever the register, and each form makes the
  // same operations in the same order. With the particles taken one fewer at a time the number
  // of touching pairs is odd in some cases and even in others (the last pair then has no
  // partner).
  const Configuration<D> full = overlapping_configuration<D>(0.37, 7);
  int odd = 0;
  int even = 0;
  std::vector<std::uint64_t> signatures;  // of each drop's touching pairs
  for (int drop = 0; drop < 6; ++drop) {
    Configuration<D> c = full;
    c.position.resize(c.position.size() - drop);
    c.diameter.resize(c.diameter.size() - drop);
    NeighborList<D> list(1.4, kSkin);
    list.build(c);
    const HarmonicContact contact(kStiffness);
    std::vector<Vec<D>> reference(c.position.size(), Vec<D>::Zero());
    PairSums<D> expected;
    for_each_touching_pair(
        c, list, [&](std::uint32_t i, std::uint32_t j, const Vec<D>& d, double r2, double sigma) {
          const PairTerm t = contact(std::sqrt(r2), sigma);
          const Vec<D> fij = t.force_over_r * d;
          reference[i] += fij;
          reference[j] -= fij;
          expected.energy += t.energy;
          expected.virial.noalias() += d * fij.transpose();
          expected.r2_sum += r2;
          ++expected.touching;
          expected.touching_signature += touching_pair_signature(i, j);
        });
    (expected.touching % 2 == 1 ? odd : even) += 1;
    signatures.push_back(expected.touching_signature);
    SCOPED_TRACE(std::to_string(expected.touching) + " touching pairs");
    auto expect_reference_forces = [&](const std::vector<Vec<D>>& f) {
      ASSERT_EQ(f.size(), reference.size());
      for (std::size_t i = 0; i < f.size(); ++i) {
        for (int a = 0; a < D; ++a) EXPECT_EQ(f[i][a], reference[i][a]) << "particle " << i;
      }
    };
    auto expect_reference_sums = [&](const PairSums<D>& sums) {
      EXPECT_EQ(sums.touching, expected.touching);
      EXPECT_EQ(sums.energy, expected.energy);
      EXPECT_EQ(sums.r2_sum, expected.r2_sum);
      for (int a = 0; a < D * D; ++a) EXPECT_EQ(sums.virial.data()[a], expected.virial.data()[a]);
    };
    std::vector<Vec<D>> f;
    PairSums<D> sums;
    compute_forces<D, true>(c, list, contact, f, &sums);
    expect_reference_sums(sums);
    expect_reference_forces(f);
    EXPECT_EQ(compute_forces_energy<D>(c, list, contact, f), expected.energy);
    expect_reference_forces(f);
    std::uint64_t signature = 0;
    EXPECT_EQ(compute_forces_energy<D>(c, list, contact, f, &signature), expected.energy);
    expect_reference_forces(f);
    EXPECT_EQ(signature, expected.touching_signature);
    compute_forces<D, false>(c, list, contact, f);
    expect_reference_forces(f);
    if constexpr (D == 3) {
      // The SSE2 form, which compute_forces runs only where the processor has no AVX2.
      SCOPED_TRACE("SSE2");
      PairSums<D> sse2_sums;
      detail::padded_pair_forces3<PairExtras::kSums>(c, list, contact, f, &sse2_sums, false);
      expect_reference_sums(sse2_sums);
      expect_reference_forces(f);
      EXPECT_EQ(
          detail::padded_pair_forces3<PairExtras::kEnergy>(c, list, contact, f, nullptr, false),
          expected.energy);
      expect_reference_forces(f);
      detail::padded_pair_forces3<PairExtras::kNone>(c, list, contact, f, nullptr, false);
      expect_reference_forces(f);
      PairSums<D> signed_sums;
      EXPECT_EQ(detail::padded_pair_forces3<PairExtras::kEnergyAndSignature>(c, list, contact, f,
                                                                             &signed_sums, false),
                expected.energy);
      expect_reference_forces(f);
      EXPECT_EQ(signed_sums.touching_signature, expected.touching_signature);
    }
  }
  // Both parities were exercised.
  EXPECT_GT(odd, 0);
  EXPECT_GT(even, 0);
  // Each drop removed touching pairs, and each set of them has its own signature.
  for (std::size_t a = 0; a < signatures.size(); ++a) {
    for (std::size_t b = a + 1; b < signatures.size(); ++b) {
      EXPECT_NE(signatures[a], signatures[b]) << "drops " << a << " and " << b;
    }
  }
}

TEST(PaddedForces, ParticleTouchingItsOwnImage) {
  // In a box shorter than a contact distance a particle touches its own image across a face
  // (the list keeps one of each +-n pair): f_i gets +fij and -fij, and the padded 3D loop must
  // give the portable loop's bits there too, the net force and virial included.
  Configuration<3> c;
  c.box = LeesEdwardsBox<3>(Vec<3>(0.9, 3.0, 3.0), 0.01);
  c.position = {Vec<3>(0.2, 0.5, 0.7), Vec<3>(0.3, 1.9, 2.1), Vec<3>(0.6, 1.2, 1.4)};
  c.diameter = {1.0, 1.4, 1.0};
  NeighborList<3> list(1.4, kSkin);
  list.build(c);
  bool self = false;
  for (const auto& p : list.boundary()) self = self || p.i == p.j;
  ASSERT_TRUE(self) << "no particle is listed with its own image";
  // AVX2 takes the pairs four at a time and the rest one at a time: both ways are on the path.
  ASSERT_GE(list.boundary().size() % 4, 1u);
  ASSERT_GE(list.boundary().size(), 5u);
  const HarmonicContact contact(kStiffness);
  std::vector<Vec<3>> portable;
  PairSums<3> portable_sums;
  detail::pair_forces_by_twos<3, PairExtras::kSums>(c, list, contact, portable, &portable_sums);
  ASSERT_GT(portable_sums.touching, 0);
  PairSums<3> portable_signed;
  std::vector<Vec<3>> unused;
  detail::pair_forces_by_twos<3, PairExtras::kEnergyAndSignature>(c, list, contact, unused,
                                                                  &portable_signed);
  for (const bool avx2 : {false, true}) {
    SCOPED_TRACE(avx2 ? "AVX2 where the processor has it" : "SSE2");
    std::vector<Vec<3>> f;
    PairSums<3> signed_sums;
    detail::padded_pair_forces3<PairExtras::kEnergyAndSignature>(c, list, contact, f, &signed_sums,
                                                                 avx2);
    // The signature of the pairs taken four at a time and of the rest one at a time.
    EXPECT_EQ(signed_sums.touching_signature, portable_signed.touching_signature);
    PairSums<3> sums;
    detail::padded_pair_forces3<PairExtras::kSums>(c, list, contact, f, &sums, avx2);
    EXPECT_EQ(sums.touching, portable_sums.touching);
    EXPECT_EQ(sums.energy, portable_sums.energy);
    for (int a = 0; a < 9; ++a) EXPECT_EQ(sums.virial.data()[a], portable_sums.virial.data()[a]);
    ASSERT_EQ(f.size(), portable.size());
    for (std::size_t i = 0; i < f.size(); ++i) {
      for (int a = 0; a < 3; ++a) EXPECT_EQ(f[i][a], portable[i][a]) << "particle " << i;
    }
  }
}

}  // namespace
}  // namespace sim
