#include "sim/dynamics/lbfgs.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <utility>

#include "sim/dynamics/simd_pair.h"

namespace sim {

namespace {

constexpr double kArmijo = 1e-4;
// Energy changes below this fraction of the energy are round-off (as in Newton's line search);
// there the line search uses the slopes instead.
constexpr double kEnergyRoundoff = 1e-12;
// An energy decrease counted as progress, relative.
constexpr double kProgressEnergy = 1e-9;

// The sum of op(k) over k in [0, count), op also doing the pass's stores: in four partial sums,
// since the additions of one chain would each wait for the one before.
template <typename Op>
double sum4(std::size_t count, Op op) {
  double s0 = 0.0;
  double s1 = 0.0;
  double s2 = 0.0;
  double s3 = 0.0;
  std::size_t k = 0;
  for (; k + 4 <= count; k += 4) {
    s0 += op(k);
    s1 += op(k + 1);
    s2 += op(k + 2);
    s3 += op(k + 3);
  }
  for (; k < count; ++k) s0 += op(k);
  return (s0 + s1) + (s2 + s3);
}

// The passes below keep their sums in the four lanes of a Quad (indices by their remainder
// mod 4) and add the lanes at the end as (l0 + l1) + (l2 + l3): a fixed order of additions. Each
// is compiled twice from one body, for SSE2 (the compiler makes each Quad operation two of
// SSE2's) and for AVX2 (one each), chosen at run time: the same IEEE operations on every element
// in the same order, without fused multiply-adds, so the same bits either way.
using simd::load4;
using simd::Quad;
using simd::splat4;
using simd::store4;

// The helpers return Quads, which without AVX are returned differently (GCC's -Wpsabi, at every
// call, and where templates are instantiated, at the end of the file): always inlined, in this
// file alone, they are never called through an ABI, so the warning is off in this file.
#pragma GCC diagnostic ignored "-Wpsabi"

[[gnu::always_inline]] inline double lanes_sum(const Quad& v) {
  return (v[0] + v[1]) + (v[2] + v[3]);
}

// Values per step of the passes that also reduce over particles: whole particles, so that
// |v_i|^2 comes from the registers the pass holds (two particles per Quad in 2D, four particles
// in three Quads in 3D).
template <int D>
constexpr std::size_t kQuadsPerStep = D == 2 ? 1 : 3;

// The largest |v_i|^2 of the particles whose values are in sq (v squared), kQuadsPerStep<D>
// Quads, folded into m2; each |v_i|^2 summed as (v_0^2 + v_1^2) + v_2^2.
template <int D>
[[gnu::always_inline]] inline double fold_largest(const Quad* sq, double m2) {
  static_assert(D == 2 || D == 3);
  double p[4];
  if constexpr (D == 2) {
    p[0] = sq[0][0] + sq[0][1];
    p[1] = sq[0][2] + sq[0][3];
  } else {
    p[0] = (sq[0][0] + sq[0][1]) + sq[0][2];
    p[1] = (sq[0][3] + sq[1][0]) + sq[1][1];
    p[2] = (sq[1][2] + sq[1][3]) + sq[2][0];
    p[3] = (sq[2][1] + sq[2][2]) + sq[2][3];
  }
  constexpr int kParticles = D == 2 ? 2 : 4;
  for (int i = 0; i < kParticles; ++i) m2 = p[i] > m2 ? p[i] : m2;
  return m2;
}

// The largest |v_i|^2 over the particles' D-vectors v_i, particles [first, last).
template <int D>
double largest_squared(const double* __restrict v, std::size_t first, std::size_t last) {
  double m2 = 0.0;
  for (std::size_t i = first; i < last; ++i) {
    double v2 = 0.0;
    for (int c = 0; c < D; ++c) v2 += v[D * i + c] * v[D * i + c];
    m2 = v2 > m2 ? v2 : m2;
  }
  return m2;
}

// x += c d over n values.
[[gnu::always_inline]] inline void axpy_body(double* __restrict x, double c,
                                             const double* __restrict d, std::size_t n) {
  for (std::size_t k = 0; k < n; ++k) x[k] += c * d[k];
}

// After a step of `applied` along d, with the new forces f: s = applied d, y = g_new - g and
// g = g_new = -f over the n = D N values; returns s.y, and sets y.y and the largest |f_i|^2.
template <int D>
[[gnu::always_inline]] inline double pair_body(double* __restrict s, double* __restrict y,
                                               double* __restrict g, const double* __restrict d,
                                               const double* __restrict f, double applied,
                                               std::size_t n, double& yy_out, double& f2_out) {
  constexpr std::size_t kQuads = kQuadsPerStep<D>;
  const Quad c = splat4(applied);
  Quad sy = splat4(0.0);
  Quad yy = splat4(0.0);
  double f2 = 0.0;
  std::size_t k = 0;
  for (; k + 4 * kQuads <= n; k += 4 * kQuads) {
    Quad sq[kQuads];
    for (std::size_t l = 0; l < kQuads; ++l) {
      const std::size_t kl = k + 4 * l;
      const Quad g_new = -load4(f + kl);
      const Quad sk = c * load4(d + kl);
      const Quad yk = g_new - load4(g + kl);
      store4(s + kl, sk);
      store4(y + kl, yk);
      store4(g + kl, g_new);
      sy += sk * yk;
      yy += yk * yk;
      sq[l] = g_new * g_new;
    }
    f2 = fold_largest<D>(sq, f2);
  }
  double sy_sum = lanes_sum(sy);
  double yy_sum = lanes_sum(yy);
  const std::size_t done = k / D;  // particles whose largest force the loop took
  for (; k < n; ++k) {
    const double g_new = -f[k];
    const double sk = applied * d[k];
    const double yk = g_new - g[k];
    s[k] = sk;
    y[k] = yk;
    g[k] = g_new;
    sy_sum += sk * yk;
    yy_sum += yk * yk;
  }
  const double rest = largest_squared<D>(g, done, n / D);
  yy_out = yy_sum;
  f2_out = rest > f2 ? rest : f2;
  return sy_sum;
}

// s_a.g and y_a.g for the K stored columns (s + offset[a], y + offset[a]).
template <int K>
[[gnu::always_inline]] inline void dots_body(const double* __restrict s, const double* __restrict y,
                                             const std::size_t* offset, const double* __restrict g,
                                             std::size_t n, double* sg, double* yg) {
  const double* sa[K];
  const double* ya[K];
  Quad ps[K];
  Quad qs[K];
  for (int a = 0; a < K; ++a) {
    sa[a] = s + offset[a];
    ya[a] = y + offset[a];
    ps[a] = splat4(0.0);
    qs[a] = splat4(0.0);
  }
  std::size_t k = 0;
  for (; k + 4 <= n; k += 4) {
    const Quad gk = load4(g + k);
    for (int a = 0; a < K; ++a) {
      ps[a] += load4(sa[a] + k) * gk;
      qs[a] += load4(ya[a] + k) * gk;
    }
  }
  for (int a = 0; a < K; ++a) {
    double p = lanes_sum(ps[a]);
    double q = lanes_sum(qs[a]);
    for (std::size_t j = k; j < n; ++j) {
      p += sa[a][j] * g[j];
      q += ya[a][j] * g[j];
    }
    sg[a] = p;
    yg[a] = q;
  }
}

// d = cg g + sum_a (cs_a s_a + cy_a y_a) over the K stored columns; returns g.d and sets
// largest2 to the largest |d_i|^2.
template <int D, int K>
[[gnu::always_inline]] inline double combine_body(const double* __restrict s,
                                                  const double* __restrict y,
                                                  const std::size_t* offset, const double* cs,
                                                  const double* cy, double cg,
                                                  const double* __restrict g, double* __restrict d,
                                                  std::size_t n, double& largest2) {
  constexpr std::size_t kQuads = kQuadsPerStep<D>;
  const double* sa[K];
  const double* ya[K];
  Quad ca[K];
  Quad cb[K];
  for (int a = 0; a < K; ++a) {
    sa[a] = s + offset[a];
    ya[a] = y + offset[a];
    ca[a] = splat4(cs[a]);
    cb[a] = splat4(cy[a]);
  }
  const Quad c = splat4(cg);
  Quad slope = splat4(0.0);
  double m2 = 0.0;
  std::size_t k = 0;
  for (; k + 4 * kQuads <= n; k += 4 * kQuads) {
    Quad sq[kQuads];
    for (std::size_t l = 0; l < kQuads; ++l) {
      const std::size_t kl = k + 4 * l;
      const Quad gk = load4(g + kl);
      Quad v = c * gk;
      for (int a = 0; a < K; ++a) v += ca[a] * load4(sa[a] + kl) + cb[a] * load4(ya[a] + kl);
      store4(d + kl, v);
      slope += gk * v;
      sq[l] = v * v;
    }
    m2 = fold_largest<D>(sq, m2);
  }
  double result = lanes_sum(slope);
  const std::size_t done = k / D;  // particles whose largest |d_i| the loop took
  for (; k < n; ++k) {
    double v = cg * g[k];
    for (int a = 0; a < K; ++a) v += cs[a] * sa[a][k] + cy[a] * ya[a][k];
    d[k] = v;
    result += g[k] * v;
  }
  const double rest = largest_squared<D>(d, done, n / D);
  largest2 = rest > m2 ? rest : m2;
  return result;
}

// The passes, by SSE2 and by AVX2: one body each, inlined into a function per instruction set.
#ifdef YS_SIMD_AVX2
#define YS_LBFGS_AVX2 [[gnu::noinline, gnu::target("avx2")]]
#endif

[[gnu::noinline]] void axpy_sse2(double* __restrict x, double c, const double* __restrict d,
                                 std::size_t n) {
  axpy_body(x, c, d, n);
}

template <int D>
[[gnu::noinline]] double pair_sse2(double* __restrict s, double* __restrict y, double* __restrict g,
                                   const double* __restrict d, const double* __restrict f,
                                   double applied, std::size_t n, double& yy, double& f2) {
  return pair_body<D>(s, y, g, d, f, applied, n, yy, f2);
}

template <int K>
[[gnu::noinline]] void dots_sse2(const double* __restrict s, const double* __restrict y,
                                 const std::size_t* offset, const double* __restrict g,
                                 std::size_t n, double* sg, double* yg) {
  dots_body<K>(s, y, offset, g, n, sg, yg);
}

template <int D, int K>
[[gnu::noinline]] double combine_sse2(const double* __restrict s, const double* __restrict y,
                                      const std::size_t* offset, const double* cs, const double* cy,
                                      double cg, const double* __restrict g, double* __restrict d,
                                      std::size_t n, double& largest2) {
  return combine_body<D, K>(s, y, offset, cs, cy, cg, g, d, n, largest2);
}

#ifdef YS_SIMD_AVX2
YS_LBFGS_AVX2 void axpy_avx2(double* __restrict x, double c, const double* __restrict d,
                             std::size_t n) {
  axpy_body(x, c, d, n);
}

template <int D>
YS_LBFGS_AVX2 double pair_avx2(double* __restrict s, double* __restrict y, double* __restrict g,
                               const double* __restrict d, const double* __restrict f,
                               double applied, std::size_t n, double& yy, double& f2) {
  return pair_body<D>(s, y, g, d, f, applied, n, yy, f2);
}

template <int K>
YS_LBFGS_AVX2 void dots_avx2(const double* __restrict s, const double* __restrict y,
                             const std::size_t* offset, const double* __restrict g, std::size_t n,
                             double* sg, double* yg) {
  dots_body<K>(s, y, offset, g, n, sg, yg);
}

template <int D, int K>
YS_LBFGS_AVX2 double combine_avx2(const double* __restrict s, const double* __restrict y,
                                  const std::size_t* offset, const double* cs, const double* cy,
                                  double cg, const double* __restrict g, double* __restrict d,
                                  std::size_t n, double& largest2) {
  return combine_body<D, K>(s, y, offset, cs, cy, cg, g, d, n, largest2);
}
#undef YS_LBFGS_AVX2
#endif

void pass_axpy(bool avx2, double* x, double c, const double* d, std::size_t n) {
#ifdef YS_SIMD_AVX2
  if (avx2) return axpy_avx2(x, c, d, n);
#endif
  (void)avx2;
  axpy_sse2(x, c, d, n);
}

template <int D>
double pass_pair(bool avx2, double* s, double* y, double* g, const double* d, const double* f,
                 double applied, std::size_t n, double& yy, double& f2) {
#ifdef YS_SIMD_AVX2
  if (avx2) return pair_avx2<D>(s, y, g, d, f, applied, n, yy, f2);
#endif
  (void)avx2;
  return pair_sse2<D>(s, y, g, d, f, applied, n, yy, f2);
}

template <int K>
void pass_dots(bool avx2, const double* s, const double* y, const std::size_t* offset,
               const double* g, std::size_t n, double* sg, double* yg) {
#ifdef YS_SIMD_AVX2
  if (avx2) return dots_avx2<K>(s, y, offset, g, n, sg, yg);
#endif
  (void)avx2;
  dots_sse2<K>(s, y, offset, g, n, sg, yg);
}

template <int D, int K>
double pass_combine(bool avx2, const double* s, const double* y, const std::size_t* offset,
                    const double* cs, const double* cy, double cg, const double* g, double* d,
                    std::size_t n, double& largest2) {
#ifdef YS_SIMD_AVX2
  if (avx2) return combine_avx2<D, K>(s, y, offset, cs, cy, cg, g, d, n, largest2);
#endif
  (void)avx2;
  return combine_sse2<D, K>(s, y, offset, cs, cy, cg, g, d, n, largest2);
}

// Calls f(std::integral_constant<int, K>{}) for K = k in [1, LbfgsMemory::kMaxMemory].
template <typename F, int... K>
void with_count(int k, F&& f, std::integer_sequence<int, K...>) {
  ((k == K + 1 ? (f(std::integral_constant<int, K + 1>{}), true) : false) || ...);
}

template <typename F>
void with_count(int k, F&& f) {
  with_count(k, f, std::make_integer_sequence<int, LbfgsMemory::kMaxMemory>{});
}

}  // namespace

void LbfgsMemory::reset(int memory, std::size_t dofs) {
  memory_ = std::clamp(memory, 1, kMaxMemory);
  slots_ = memory_ + 1;
  dofs_ = dofs;
  // Every vector on a cache line of its own (kLine doubles), and a padding of whole lines
  // after each that spreads their starts evenly over 4 KB: vectors of a power-of-two size
  // (2D N = 1024: 16 KB) would otherwise all start at the same address modulo 4 KB, and a load
  // from one waits for a store to another at the same address modulo 4 KB (the processor
  // compares only those bits before it knows the whole address).
  constexpr std::size_t kLine = 8;
  const std::size_t vectors = 2 * static_cast<std::size_t>(slots_) + 2;
  const std::size_t pad = std::max<std::size_t>(1, 4096 / (8 * kLine * vectors)) * kLine;
  stride_ = (dofs + kLine - 1) / kLine * kLine + pad;
  buffer_.resize(vectors * stride_ + kLine);
  const auto address = reinterpret_cast<std::uintptr_t>(buffer_.data());
  const std::size_t misaligned = address % (8 * kLine);
  base_ = misaligned == 0 ? 0 : (8 * kLine - misaligned) / 8;
  clear();
}

void LbfgsMemory::push(double sy, double yy) {
  const int slot = next_slot();
  if (stored_ == memory_) {
    std::copy(slot_ + 1, slot_ + stored_, slot_);
    --stored_;
  }
  slot_[stored_++] = slot;
  sy_[slot][slot] = sy;
  yy_[slot][slot] = yy;
  pending_ = true;
}

template <int D>
double LbfgsMemory::direction(double gamma, const double* g, double* d, double& largest2) {
  const int k = stored_;
  if (k == 0) {
    double slope = 0.0;
    for (std::size_t i = 0; i < dofs_; ++i) {
      d[i] = -gamma * g[i];
      slope += g[i] * d[i];
    }
    largest2 = largest_squared<D>(d, 0, dofs_ / D);
    return slope;
  }
  std::size_t offset[kMaxMemory];
  for (int a = 0; a < k; ++a) offset[a] = static_cast<std::size_t>(slot_[a]) * stride_;
  double sg[kMaxMemory];
  double yg[kMaxMemory];
  with_count(k, [&](auto count) {
    pass_dots<decltype(count)::value>(avx2_, s_base(), y_base(), offset, g, dofs_, sg, yg);
  });
  if (pending_) {
    // The newest pair's entries with the older ones: s_a.y_new = s_a.g - s_a.g_old and
    // y_a.y_new = y_a.g - y_a.g_old.
    const int n = slot_[k - 1];
    for (int a = 0; a + 1 < k; ++a) {
      const int c = slot_[a];
      sy_[c][n] = sg[a] - sg_[c];
      yy_[c][n] = yy_[n][c] = yg[a] - yg_[c];
    }
    pending_ = false;
  }
  for (int a = 0; a < k; ++a) {
    sg_[slot_[a]] = sg[a];
    yg_[slot_[a]] = yg[a];
  }
  // u = R^-1 S^T g, w = R^-T ((D + gamma Y^T Y) u - gamma Y^T g): d = -gamma g - S w + gamma Y u.
  double u[kMaxMemory];
  for (int a = k - 1; a >= 0; --a) {
    double v = sg[a];
    for (int b = a + 1; b < k; ++b) v -= sy_[slot_[a]][slot_[b]] * u[b];
    u[a] = v / sy_[slot_[a]][slot_[a]];
  }
  double w[kMaxMemory];
  for (int a = 0; a < k; ++a) {
    double yyu = 0.0;
    for (int b = 0; b < k; ++b) yyu += yy_[slot_[a]][slot_[b]] * u[b];
    double v = sy_[slot_[a]][slot_[a]] * u[a] + gamma * (yyu - yg[a]);
    for (int b = 0; b < a; ++b) v -= sy_[slot_[b]][slot_[a]] * w[b];
    w[a] = v / sy_[slot_[a]][slot_[a]];
  }
  double cs[kMaxMemory];
  double cy[kMaxMemory];
  for (int a = 0; a < k; ++a) {
    cs[a] = -w[a];
    cy[a] = gamma * u[a];
  }
  double slope = 0.0;
  with_count(k, [&](auto count) {
    slope = pass_combine<D, decltype(count)::value>(avx2_, s_base(), y_base(), offset, cs, cy,
                                                    -gamma, g, d, dofs_, largest2);
  });
  return slope;
}

template double LbfgsMemory::direction<2>(double, const double*, double*, double&);
template double LbfgsMemory::direction<3>(double, const double*, double*, double&);

// NOTE: memory 4, chosen with the two-loop recursion (each stored pair two passes over the
// coordinates): force evaluations of whole Newton runs (30 strain steps at p~ = 1e-3, the
// matched tolerance; three packings of 2D N = 1024 and two of 3D N = 512), relative to memory 4
// in the same run: memory 2 1.2-1.8x, 3 1.2-1.5x (and one run that stalled), 6 0.86-1.27x, 8
// (2D only) 1.05-1.66x; CPU time with memories 3, 4 and 6, two rounds: 4 the fastest in 7 of the
// 10 packing-rounds, 6 in the other 3. With the compact form a pair costs two more columns in
// each of two passes, and memory 6 and 8 were measured again (40 strain steps of six packings
// each of 2D N = 1024 and 3D N = 512 at p~ = 1e-3, two rounds): CPU time summed 2D 5.14 s
// (memory 4), 5.60 s (6), 5.94 s (8), 3D 6.50, 6.32 and 6.41 s. 4 stays.

// The touching pairs' signature, for LbfgsParams::settle_iterations, is computed on every
// kSettleStride-th iteration only: it costs 7-8% of an evaluation in 3D and 34-37% in 2D
// (BM_ForcesEnergy, docs/benchmarks.md). 3D N = 512 at p~ = 1e-3, twelve packings, 50 strain
// steps: watched on every iteration (by a signature then costing 20% of an evaluation), 188.6k
// evaluations and 508 factorisations; on every fifth, 201.8k and 487; CPU time 0.92x and 0.90x
// that without the rule (five alternated rounds).
constexpr int kSettleStride = 5;

template <int D>
RelaxResult lbfgs_relax(System<D>& system, const LbfgsParams& params, double force_tol,
                        long long max_iterations, LbfgsWorkspace& ws) {
  const long long evals_before = system.force_evaluations;
  const std::size_t n = system.config.position.size();
  const std::size_t dofs = D * n;
  LbfgsMemory& memory = ws.memory;
  memory.reset(params.memory, dofs);
  const bool avx2 = memory.uses_avx2();
  // Flat views of the coordinates (Vec<D> is D contiguous doubles). The vector work of an
  // iteration: the direction's two passes over the stored pairs, the step, and the new pair.
  double* const x = system.config.position.data()->data();
  double* const g = memory.gradient();
  double* const d = memory.step_direction();
  auto force = [&]() { return static_cast<const double*>(system.force.data()->data()); };
  auto take_gradient = [&]() {
    const double* f = force();
    for (std::size_t k = 0; k < dofs; ++k) g[k] = -f[k];
  };

  const double stiffness = system.contact.stiffness();
  double energy = system.evaluate_energy();
  double fmax = system.max_force();
  take_gradient();
  double gamma = params.initial_gamma / stiffness;
  long long it = 0;
  double best = fmax;
  double best_energy = energy;
  long long best_it = 0;

  auto finish = [&](bool converged, const char* reason) {
    return relax_result(converged, it, fmax, system.force_evaluations - evals_before, reason);
  };

  // The direction into d; its slope g.d and the largest |d_i|.
  auto direction = [&](double& slope, double& step_max) {
    double m2 = 0.0;
    slope = memory.template direction<D>(gamma, g, d, m2);
    step_max = std::sqrt(m2);
  };

  if (!std::isfinite(fmax)) return finish(false, "non-finite force");
  if (fmax < force_tol) return finish(true, "force below tolerance");
  // Whether the contacts have settled (LbfgsParams::settle_iterations): the touching pairs'
  // signature at the end of every kSettleStride-th iteration (the evaluations of those
  // iterations compute it, the last one's stands), and the iterations since it last changed.
  // Watched only where it can stop L-BFGS before force_tol.
  const double settle_force = params.settle_below * fmax;
  const bool watch = params.settle_iterations > 0 && settle_force > force_tol;
  std::uint64_t signature = 0;
  long long settled = -1;  // none yet
  for (it = 1; it <= max_iterations; ++it) {
    const bool with_signature = watch && it % kSettleStride == 0;
    double slope = 0.0;
    double step_max = 0.0;
    direction(slope, step_max);
    const double energy0 = energy;
    bool accepted = false;
    double applied = 0.0;
    for (int attempt = 0; attempt < 2 && !accepted; ++attempt) {
      if (attempt == 1 || !(slope < 0.0)) {
        // Not a descent direction, or its line search failed: drop the memory.
        if (memory.stored() == 0 && attempt == 1) break;
        memory.clear();
        gamma = params.initial_gamma / stiffness;
        direction(slope, step_max);
      }
      if (!(slope < 0.0) || !std::isfinite(step_max)) break;
      double alpha = std::min(1.0, params.max_step / step_max);
      applied = 0.0;
      for (int tries = 0; tries <= params.max_backtracks; ++tries) {
        const double delta = alpha - applied;
        pass_axpy(avx2, x, delta, d, dofs);
        system.note_moved(std::abs(delta) * step_max);
        applied = alpha;
        const double e = system.evaluate_energy(with_signature);
        if (!std::isfinite(e)) {
          alpha *= 0.5;
          continue;
        }
        // The energy change, or where it is within round-off of the energy, its trapezoidal
        // estimate from the slopes at both ends, alpha (g0 + g).d / 2 (exact for a quadratic,
        // and free of the energy's round-off): near a minimum the changes fall below it.
        double change = e - energy0;
        if (std::abs(change) <= kEnergyRoundoff * std::abs(energy0)) {
          const double* f = force();
          const double end_slope = -sum4(dofs, [&](std::size_t k) { return f[k] * d[k]; });
          change = 0.5 * alpha * (slope + end_slope);
        }
        if (change <= kArmijo * alpha * slope) {
          energy = e;
          accepted = true;
          break;
        }
        alpha *= 0.5;
      }
      if (!accepted) {
        // Back to the start of the line search (up to round-off), forces evaluated there.
        pass_axpy(avx2, x, -applied, d, dofs);
        system.note_moved(applied * step_max);
        energy = system.evaluate_energy(with_signature);
        fmax = system.max_force();
        take_gradient();
      }
    }
    if (!accepted) return finish(false, "line search failed");
    {
      // s = applied d, y = g_new - g (g the direction's gradient, as push requires) into the
      // memory's next columns; kept where s.y > 0.
      double* s = memory.next_s();
      double* y = memory.next_y();
      const double* f = force();
      double yy = 0.0;
      double f2 = 0.0;  // largest |F_i|^2
      const double sy = pass_pair<D>(avx2, s, y, g, d, f, applied, dofs, yy, f2);
      fmax = std::sqrt(f2);
      if (!std::isfinite(fmax)) return finish(false, "non-finite force");
      if (sy > 0.0 && yy > 0.0) {
        memory.push(sy, yy);
        gamma = sy / yy;
      }
    }
    if (fmax < force_tol) return finish(true, "force below tolerance");
    // Progress: a new lowest largest force, or an energy fallen by more than round-off since
    // the last progress (an avalanche can keep the largest force up for thousands of
    // iterations while the energy falls).
    if (fmax < best || energy < best_energy - kProgressEnergy * std::abs(best_energy)) {
      best = std::min(best, fmax);
      best_energy = energy;
      best_it = it;
    } else if (it - best_it > params.max_stalled) {
      return finish(false, "no progress");
    }
    if (with_signature) {
      settled =
          settled >= 0 && system.touching_signature == signature ? settled + kSettleStride : 0;
      signature = system.touching_signature;
      if (settled >= params.settle_iterations && fmax < settle_force) {
        return finish(true, "contacts settled");
      }
    }
  }
  it = max_iterations;
  return finish(false, "iteration limit reached");
}

template RelaxResult lbfgs_relax<2>(System<2>&, const LbfgsParams&, double, long long,
                                    LbfgsWorkspace&);
template RelaxResult lbfgs_relax<3>(System<3>&, const LbfgsParams&, double, long long,
                                    LbfgsWorkspace&);

}  // namespace sim
