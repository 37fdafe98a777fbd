// The 3D pair loop of accumulate_pair_forces (forces.h) on positions and forces padded to four
// doubles per particle. Eigen keeps a 3-vector in three scalars, so a pair's separation, its
// force and the updates of f_i and f_j were three operations each, with their loads and stores;
// on four lanes each is one (AVX2) or two (SSE2). Each value sees the operations of the portable
// loop in its order, so the forces, energy and virial are the same bits on every x86-64.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "sim/dynamics/simd_pair.h"
#include "sim/interaction/forces.h"

namespace sim::detail {

namespace {

// Four doubles: one particle's x, y, z and a zero. GCC's and Clang's vector extension, so that
// one body compiles into SSE2 (two operations of two lanes each) and AVX2 (one of four).
using Quad = double __attribute__((vector_size(32)));

// The helpers take and return Quads, which without AVX are passed differently (GCC's -Wpsabi at
// every call): always inlined, in this file alone, they are never called through an ABI.
#pragma GCC diagnostic ignored "-Wpsabi"

[[gnu::always_inline]] inline Quad load4(const double* p) {
  Quad v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

[[gnu::always_inline]] inline void store4(double* p, const Quad& v) {
  std::memcpy(p, &v, sizeof v);
}

struct Inputs {
  const std::pair<std::uint32_t, std::uint32_t>* interior;
  std::size_t interior_count;
  const NeighborList<3>::ImagePair* boundary;
  std::size_t boundary_count;
  const LeesEdwardsBox<3>* box;
  const double* diameter;
  const HarmonicContact* contact;
};

struct Totals {
  double energy = 0.0;
  double r2_sum = 0.0;
  long long touching = 0;
  Quad virial[3] = {};  // the virial's columns W(., b), lane a = W(a, b)
};

// The pair loop of accumulate_pair_forces on the padded copies x and f (f zero on entry, lane 3
// of x zero): the same operations on each value, in the same order, as the portable loop.
template <PairExtras kExtras>
[[gnu::always_inline]] inline void pair_loop_body(const Inputs& in, const double* __restrict x,
                                                  double* __restrict f, Totals& totals) {
  constexpr bool kWithEnergy = kExtras != PairExtras::kNone;
  constexpr bool kWithSums = kExtras == PairExtras::kSums;
  double energy = 0.0;
  double r2_sum = 0.0;
  long long touching = 0;
  Quad virial0 = {};
  Quad virial1 = {};
  Quad virial2 = {};
  // Locals, not reads through `in`, which the stores into f might alias.
  const HarmonicContact contact = *in.contact;
  const double* const diameter = in.diameter;
  const auto* const interior = in.interior;
  const std::size_t interior_count = in.interior_count;
  const auto* const boundary = in.boundary;
  const std::size_t boundary_count = in.boundary_count;
  const LeesEdwardsBox<3> box = *in.box;
  auto visit = [&](std::uint32_t i, std::uint32_t j, const Quad& d) {
    const Quad sq = d * d;
    const double r2 = (sq[0] + sq[1]) + sq[2];  // Eigen's squaredNorm of a 3-vector
    const double sigma = 0.5 * (diameter[i] + diameter[j]);
    if (!(r2 < sigma * sigma)) return;
    const PairTerm t = contact(std::sqrt(r2), sigma);
    const Quad fo = {t.force_over_r, t.force_over_r, t.force_over_r, t.force_over_r};
    const Quad fij = fo * d;
    store4(f + 4 * i, load4(f + 4 * i) + fij);
    store4(f + 4 * j, load4(f + 4 * j) - fij);
    if constexpr (kWithEnergy) energy += t.energy;
    if constexpr (kWithSums) {
      const Quad f0 = {fij[0], fij[0], fij[0], fij[0]};
      const Quad f1 = {fij[1], fij[1], fij[1], fij[1]};
      const Quad f2 = {fij[2], fij[2], fij[2], fij[2]};
      virial0 += d * f0;
      virial1 += d * f1;
      virial2 += d * f2;
      r2_sum += r2;
      ++touching;
    }
  };
  for (std::size_t k = 0; k < interior_count; ++k) {
    const auto [i, j] = interior[k];
    visit(i, j, load4(x + 4 * i) - load4(x + 4 * j));
  }
  for (std::size_t k = 0; k < boundary_count; ++k) {
    const auto& p = boundary[k];
    const Vec<3> s = box.image_shift(p.image);
    const Quad shift = {s[0], s[1], s[2], 0.0};
    visit(p.i, p.j, (load4(x + 4 * p.i) - load4(x + 4 * p.j)) - shift);
  }
  totals.energy = energy;
  totals.r2_sum = r2_sum;
  totals.touching = touching;
  totals.virial[0] = virial0;
  totals.virial[1] = virial1;
  totals.virial[2] = virial2;
}

template <PairExtras kExtras>
[[gnu::noinline]] void pair_loop_sse2(const Inputs& in, const double* __restrict x,
                                      double* __restrict f, Totals& totals) {
  pair_loop_body<kExtras>(in, x, f, totals);
}

#ifdef YS_SIMD_AVX2
template <PairExtras kExtras>
[[gnu::noinline, gnu::target("avx2")]] void pair_loop_avx2(const Inputs& in,
                                                           const double* __restrict x,
                                                           double* __restrict f, Totals& totals) {
  pair_loop_body<kExtras>(in, x, f, totals);
}
#endif

// The padded copies, kept per thread so that an evaluation allocates nothing once they have
// grown; every value is written before it is read, so nothing passes from one call to the next.
struct Scratch {
  std::vector<double> x;
  std::vector<double> f;
};

Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

}  // namespace

template <PairExtras kExtras>
double padded_pair_forces3(const Configuration<3>& c, const NeighborList<3>& list,
                           const HarmonicContact& contact, std::vector<Vec<3>>& force,
                           PairSums<3>* sums, bool allow_avx2) {
  const std::size_t n = c.position.size();
  Scratch& s = scratch();
  s.x.resize(4 * n);
  s.f.assign(4 * n, 0.0);
  double* x = s.x.data();
  for (std::size_t i = 0; i < n; ++i) {
    x[4 * i] = c.position[i][0];
    x[4 * i + 1] = c.position[i][1];
    x[4 * i + 2] = c.position[i][2];
    x[4 * i + 3] = 0.0;
  }
  const Inputs in{list.interior().data(),
                  list.interior().size(),
                  list.boundary().data(),
                  list.boundary().size(),
                  &c.box,
                  c.diameter.data(),
                  &contact};
  Totals totals;
#ifdef YS_SIMD_AVX2
  if (allow_avx2 && simd::cpu_has_avx2()) {
    pair_loop_avx2<kExtras>(in, x, s.f.data(), totals);
  } else {
    pair_loop_sse2<kExtras>(in, x, s.f.data(), totals);
  }
#else
  (void)allow_avx2;
  pair_loop_sse2<kExtras>(in, x, s.f.data(), totals);
#endif
  force.resize(n);
  const double* f = s.f.data();
  for (std::size_t i = 0; i < n; ++i) force[i] = Vec<3>(f[4 * i], f[4 * i + 1], f[4 * i + 2]);
  if constexpr (kExtras == PairExtras::kSums) {
    sums->energy = totals.energy;
    for (int b = 0; b < 3; ++b) {
      for (int a = 0; a < 3; ++a) sums->virial(a, b) = totals.virial[b][a];
    }
    sums->r2_sum = totals.r2_sum;
    sums->touching = totals.touching;
  }
  return kExtras == PairExtras::kNone ? 0.0 : totals.energy;
}

template double padded_pair_forces3<PairExtras::kNone>(const Configuration<3>&,
                                                       const NeighborList<3>&,
                                                       const HarmonicContact&, std::vector<Vec<3>>&,
                                                       PairSums<3>*, bool);
template double padded_pair_forces3<PairExtras::kEnergy>(const Configuration<3>&,
                                                         const NeighborList<3>&,
                                                         const HarmonicContact&,
                                                         std::vector<Vec<3>>&, PairSums<3>*, bool);
template double padded_pair_forces3<PairExtras::kSums>(const Configuration<3>&,
                                                       const NeighborList<3>&,
                                                       const HarmonicContact&, std::vector<Vec<3>>&,
                                                       PairSums<3>*, bool);

}  // namespace sim::detail
