// The 3D pair loop of accumulate_pair_forces (forces.h) on positions and forces padded to four
// doubles per particle. Eigen keeps a 3-vector in three scalars, so a pair's separation, its
// force and the updates of f_i and f_j were three operations each, with their loads and stores;
// on four lanes each is one (AVX2) or two (SSE2). The AVX2 form also takes the square roots and
// divisions of four listed pairs at once. Each value sees the operations of the portable loop in
// its order, so the forces, energy and virial are the same bits on every x86-64.
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "sim/dynamics/simd_pair.h"

#ifdef YS_SIMD_AVX2
#include <immintrin.h>
#endif
#include "sim/interaction/forces.h"

namespace sim::detail {

namespace {

// A particle's x, y, z and a zero in a Quad (simd_pair.h).
using simd::load4;
using simd::Quad;
using simd::splat4;
using simd::store4;

// Quads are passed differently without AVX (GCC's -Wpsabi at every call of the helpers): always
// inlined, in this file alone, they are never called through an ABI.
#pragma GCC diagnostic ignored "-Wpsabi"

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
  std::uint64_t signature = 0;  // with kEnergyAndSignature (touching_pair_signature)
  double r2_sum = 0.0;
  long long touching = 0;
  Quad virial[3] = {};  // the virial's columns W(., b), lane a = W(a, b)
};

// The pair loop of accumulate_pair_forces on the padded copies x and f (f zero on entry, lane 3
// of x zero), one pair at a time: the same operations on each value, in the same order, as the
// portable loop. By SSE2, as GCC and Clang compile the vector extension for baseline x86-64.
template <PairExtras kExtras>
[[gnu::noinline]] void pair_loop_sse2(const Inputs& in, const double* __restrict x,
                                      double* __restrict f, Totals& totals) {
  constexpr bool kWithEnergy = kExtras != PairExtras::kNone;
  constexpr bool kWithSignature = kExtras == PairExtras::kEnergyAndSignature;
  constexpr bool kWithSums = kExtras == PairExtras::kSums;
  double energy = 0.0;
  std::uint64_t signature = 0;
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
    const Quad fij = splat4(t.force_over_r) * d;
    store4(f + 4 * i, load4(f + 4 * i) + fij);
    store4(f + 4 * j, load4(f + 4 * j) - fij);
    if constexpr (kWithEnergy) energy += t.energy;
    if constexpr (kWithSignature) signature += touching_pair_signature(i, j);
    if constexpr (kWithSums) {
      virial0 += d * splat4(fij[0]);
      virial1 += d * splat4(fij[1]);
      virial2 += d * splat4(fij[2]);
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
  totals.signature = signature;
  totals.r2_sum = r2_sum;
  totals.touching = touching;
  totals.virial[0] = virial0;
  totals.virial[1] = virial1;
  totals.virial[2] = virial2;
}

#ifdef YS_SIMD_AVX2
// The AVX2 form takes the listed pairs four at a time: their r^2 in one register (the four
// separations' squares transposed), the four contact distances, and for all four one packed
// square root and one packed division; then each touching pair's force is added to f_i and
// subtracted from f_j in the list's order, and the others are skipped. The divider, shared by
// square roots and divisions and not pipelined, is what one pair at a time waited on. Packed
// square roots and divisions are IEEE's, correctly rounded like the scalar ones, so the bits are
// those of the SSE2 form.
#pragma GCC push_options
#pragma GCC target("avx2")

template <PairExtras kExtras>
[[gnu::noinline]] void pair_loop_avx2(const Inputs& in, const double* __restrict x,
                                      double* __restrict f, Totals& totals) {
  constexpr bool kWithEnergy = kExtras != PairExtras::kNone;
  constexpr bool kWithSignature = kExtras == PairExtras::kEnergyAndSignature;
  constexpr bool kWithSums = kExtras == PairExtras::kSums;
  const HarmonicContact contact = *in.contact;
  const double stiffness = contact.stiffness();
  const __m256d stiffness4 = _mm256_set1_pd(stiffness);
  const __m256d half_k = _mm256_set1_pd(0.5 * stiffness);  // HarmonicContact's 0.5 * K
  const __m256d half = _mm256_set1_pd(0.5);
  const double* const diameter = in.diameter;
  const LeesEdwardsBox<3> box = *in.box;
  double energy = 0.0;
  std::uint64_t signature = 0;                  // of the pairs taken one at a time
  __m256i signature4 = _mm256_setzero_si256();  // of those taken four at a time, by lane
  const __m256i offset_i = _mm256_set1_epi64x(static_cast<long long>(kSignatureOffsetI));
  const __m256i offset_j = _mm256_set1_epi64x(static_cast<long long>(kSignatureOffsetJ));
  double r2_sum = 0.0;
  long long touching = 0;
  __m256d virial0 = _mm256_setzero_pd();
  __m256d virial1 = _mm256_setzero_pd();
  __m256d virial2 = _mm256_setzero_pd();

  // Adds a touching pair's terms and its force.
  auto add = [&](std::uint32_t i, std::uint32_t j, __m256d d, double force_over_r, double e,
                 double r2) {
    const __m256d fij = _mm256_mul_pd(_mm256_set1_pd(force_over_r), d);
    _mm256_storeu_pd(f + 4 * i, _mm256_add_pd(_mm256_loadu_pd(f + 4 * i), fij));
    _mm256_storeu_pd(f + 4 * j, _mm256_sub_pd(_mm256_loadu_pd(f + 4 * j), fij));
    if constexpr (kWithEnergy) energy += e;
    if constexpr (kWithSums) {
      virial0 = _mm256_add_pd(virial0, _mm256_mul_pd(d, _mm256_permute4x64_pd(fij, 0x00)));
      virial1 = _mm256_add_pd(virial1, _mm256_mul_pd(d, _mm256_permute4x64_pd(fij, 0x55)));
      virial2 = _mm256_add_pd(virial2, _mm256_mul_pd(d, _mm256_permute4x64_pd(fij, 0xaa)));
      r2_sum += r2;
      ++touching;
    }
  };

  // Four pairs (i[q], j[q]) with separations d[q].
  auto four = [&](const std::uint32_t* i, const std::uint32_t* j, const __m256d* d) {
    const __m256d q0 = _mm256_mul_pd(d[0], d[0]);
    const __m256d q1 = _mm256_mul_pd(d[1], d[1]);
    const __m256d q2 = _mm256_mul_pd(d[2], d[2]);
    const __m256d q3 = _mm256_mul_pd(d[3], d[3]);
    const __m256d t0 = _mm256_unpacklo_pd(q0, q1);  // x0 x1 z0 z1
    const __m256d t1 = _mm256_unpackhi_pd(q0, q1);  // y0 y1 0 0
    const __m256d t2 = _mm256_unpacklo_pd(q2, q3);
    const __m256d t3 = _mm256_unpackhi_pd(q2, q3);
    const __m256d xx = _mm256_permute2f128_pd(t0, t2, 0x20);
    const __m256d yy = _mm256_permute2f128_pd(t1, t3, 0x20);
    const __m256d zz = _mm256_permute2f128_pd(t0, t2, 0x31);
    const __m256d r2 = _mm256_add_pd(_mm256_add_pd(xx, yy), zz);  // (d_x^2 + d_y^2) + d_z^2
    const __m256d di =
        _mm256_set_pd(diameter[i[3]], diameter[i[2]], diameter[i[1]], diameter[i[0]]);
    const __m256d dj =
        _mm256_set_pd(diameter[j[3]], diameter[j[2]], diameter[j[1]], diameter[j[0]]);
    const __m256d sigma = _mm256_mul_pd(half, _mm256_add_pd(di, dj));
    const __m256d on = _mm256_cmp_pd(r2, _mm256_mul_pd(sigma, sigma), _CMP_LT_OQ);
    const int mask = _mm256_movemask_pd(on);
    if (mask == 0) return;
    if constexpr (kWithSignature) {
      // touching_pair_signature of the four, zero where not touching: (i + a) (j + b) by
      // 32 x 32 -> 64-bit products (both factors are below 2^32).
      const __m256i iv = _mm256_add_epi64(
          _mm256_cvtepu32_epi64(_mm_loadu_si128(reinterpret_cast<const __m128i*>(i))), offset_i);
      const __m256i jv = _mm256_add_epi64(
          _mm256_cvtepu32_epi64(_mm_loadu_si128(reinterpret_cast<const __m128i*>(j))), offset_j);
      signature4 = _mm256_add_epi64(
          signature4, _mm256_and_si256(_mm256_mul_epu32(iv, jv), _mm256_castpd_si256(on)));
    }
    const __m256d r = _mm256_sqrt_pd(r2);
    const __m256d overlap = _mm256_sub_pd(sigma, r);
    alignas(32) double fo[4];
    alignas(32) double e[4];
    alignas(32) double r2s[4];
    _mm256_store_pd(fo, _mm256_div_pd(_mm256_mul_pd(stiffness4, overlap), r));
    if constexpr (kWithEnergy) {
      _mm256_store_pd(e, _mm256_mul_pd(_mm256_mul_pd(half_k, overlap), overlap));
    }
    if constexpr (kWithSums) _mm256_store_pd(r2s, r2);
    for (int q = 0; q < 4; ++q) {
      if (!(mask >> q & 1)) continue;
      add(i[q], j[q], d[q], fo[q], kWithEnergy ? e[q] : 0.0, kWithSums ? r2s[q] : 0.0);
    }
  };

  // One pair, the distance tested first (the rest of a list not a multiple of four).
  auto one = [&](std::uint32_t i, std::uint32_t j, __m256d d) {
    const __m256d sq = _mm256_mul_pd(d, d);
    const __m128d lo = _mm256_castpd256_pd128(sq);
    const double r2 = _mm_cvtsd_f64(
        _mm_add_sd(_mm_add_sd(lo, _mm_unpackhi_pd(lo, lo)), _mm256_extractf128_pd(sq, 1)));
    const double sigma = 0.5 * (diameter[i] + diameter[j]);
    if (!(r2 < sigma * sigma)) return;
    const PairTerm t = contact(std::sqrt(r2), sigma);
    add(i, j, d, t.force_over_r, t.energy, r2);
    if constexpr (kWithSignature) signature += touching_pair_signature(i, j);
  };

  // The listed pairs [0, count), pair k's particles and separation by pair_at(k, i, j): four at
  // a time, then one at a time.
  auto sweep = [&](std::size_t count, auto pair_at) {
    std::size_t k = 0;
    for (; k + 4 <= count; k += 4) {
      std::uint32_t i[4];
      std::uint32_t j[4];
      __m256d d[4];
      for (int q = 0; q < 4; ++q) d[q] = pair_at(k + q, i[q], j[q]);
      four(i, j, d);
    }
    for (; k < count; ++k) {
      std::uint32_t i = 0;
      std::uint32_t j = 0;
      const __m256d d = pair_at(k, i, j);
      one(i, j, d);
    }
  };
  // Locals, not reads through `in`, which the stores into f might alias.
  const auto* const interior = in.interior;
  const auto* const boundary = in.boundary;
  auto position = [&](std::uint32_t i) { return _mm256_loadu_pd(x + 4 * i); };
  sweep(in.interior_count, [&](std::size_t k, std::uint32_t& i, std::uint32_t& j) {
    i = interior[k].first;
    j = interior[k].second;
    return _mm256_sub_pd(position(i), position(j));
  });
  sweep(in.boundary_count, [&](std::size_t k, std::uint32_t& i, std::uint32_t& j) {
    const auto& b = boundary[k];
    i = b.i;
    j = b.j;
    const Vec<3> s = box.image_shift(b.image);
    return _mm256_sub_pd(_mm256_sub_pd(position(i), position(j)),
                         _mm256_set_pd(0.0, s[2], s[1], s[0]));
  });

  if constexpr (kWithSignature) {
    alignas(32) std::uint64_t lanes[4];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), signature4);
    signature += (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);  // mod 2^64: any order
  }
  totals.energy = energy;
  totals.signature = signature;
  totals.r2_sum = r2_sum;
  totals.touching = touching;
  totals.virial[0] = virial0;  // __m256d is GCC's vector of four doubles too
  totals.virial[1] = virial1;
  totals.virial[2] = virial2;
}

#pragma GCC pop_options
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
  if constexpr (kExtras == PairExtras::kEnergyAndSignature) {
    sums->touching_signature = totals.signature;
  }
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
template double padded_pair_forces3<PairExtras::kEnergyAndSignature>(const Configuration<3>&,
                                                                     const NeighborList<3>&,
                                                                     const HarmonicContact&,
                                                                     std::vector<Vec<3>>&,
                                                                     PairSums<3>*, bool);
template double padded_pair_forces3<PairExtras::kSums>(const Configuration<3>&,
                                                       const NeighborList<3>&,
                                                       const HarmonicContact&, std::vector<Vec<3>>&,
                                                       PairSums<3>*, bool);

}  // namespace sim::detail
