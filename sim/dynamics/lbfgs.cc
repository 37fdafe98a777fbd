#include "sim/dynamics/lbfgs.h"

#include <algorithm>
#include <cmath>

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

// The passes of the two-loop recursion. Each makes its update of d, then returns w.d in sum4's
// four partial sums (the same additions in the same order, so the same bits), written out on
// arrays declared not to overlap, in functions of their own: with restrict the compiler keeps
// two partial sums in one SIMD register, where with possible overlap it kept the loops scalar
// (and it did too through sum4's lambda, or when the pass was inlined into its caller).
enum class Pass {
  kDot,       // w.v, d untouched
  kFirst,     // d = src - a v (src distinct from d)
  kSubtract,  // d = d - a v
  kScale,     // d = a d
  kAdd,       // d = d + a v
  kNegAdd,    // d = -(d + a v)
};

// The update of pass P at index i.
template <Pass P>
inline void pass_element(double* d, const double* src, double a, const double* v, std::size_t i) {
  if constexpr (P == Pass::kFirst) d[i] = src[i] - a * v[i];
  if constexpr (P == Pass::kSubtract) d[i] = d[i] - a * v[i];
  if constexpr (P == Pass::kScale) d[i] *= a;
  if constexpr (P == Pass::kAdd) d[i] = d[i] + a * v[i];
  if constexpr (P == Pass::kNegAdd) d[i] = -(d[i] + a * v[i]);
}

template <Pass P>
[[gnu::noinline]] double pass(double* __restrict d, const double* __restrict src, double a,
                              const double* __restrict v, const double* __restrict w,
                              std::size_t n) {
  auto update = [&](std::size_t i) { pass_element<P>(d, src, a, v, i); };
  auto term = [&](std::size_t i) {
    if constexpr (P == Pass::kDot) {
      return v[i] * w[i];
    } else {
      return w[i] * d[i];
    }
  };
  double sum[4] = {0.0, 0.0, 0.0, 0.0};
  std::size_t k = 0;
  for (; k + 4 <= n; k += 4) {
    for (std::size_t l = 0; l < 4; ++l) {
      update(k + l);
      sum[l] += term(k + l);
    }
  }
  for (; k < n; ++k) {
    update(k);
    sum[0] += term(k);
  }
  return (sum[0] + sum[1]) + (sum[2] + sum[3]);
}

// The update of a pass alone (the last pass of each loop needs no dot product).
template <Pass P>
[[gnu::noinline]] void pass_update(double* __restrict d, const double* __restrict src, double a,
                                   const double* __restrict v, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) pass_element<P>(d, src, a, v, i);
}

// x += c d over n values.
[[gnu::noinline]] void pass_axpy(double* __restrict x, double c, const double* __restrict d,
                                 std::size_t n) {
  for (std::size_t k = 0; k < n; ++k) x[k] += c * d[k];
}

// g.d over the particles' D-vectors in sum4's partial sums, and the largest |d_i|^2.
template <int D>
[[gnu::noinline]] double pass_slope(const double* __restrict g, const double* __restrict d,
                                    std::size_t particles, double& largest2) {
  double m2 = 0.0;
  const double slope = sum4(particles, [&](std::size_t i) {
    double gd = 0.0;
    double d2 = 0.0;
    for (int c = 0; c < D; ++c) {
      const std::size_t k = D * i + c;
      gd += g[k] * d[k];
      d2 += d[k] * d[k];
    }
    m2 = std::max(m2, d2);
    return gd;
  });
  largest2 = m2;
  return slope;
}

// After a step of `applied` along d, with the new forces f: s = applied d, y = g_new - g and
// g = g_new = -f; returns s.y, and sets y.y and the largest |f_i|^2.
template <int D>
[[gnu::noinline]] double pass_pair(double* __restrict s, double* __restrict y, double* __restrict g,
                                   const double* __restrict d, const double* __restrict f,
                                   double applied, std::size_t particles, double& yy_out,
                                   double& f2_out) {
  double yy = 0.0;
  double yy_odd = 0.0;
  double f2 = 0.0;
  const double sy = sum4(particles, [&](std::size_t i) {
    double sy_i = 0.0;
    double yy_i = 0.0;
    double f2_i = 0.0;
    for (int c = 0; c < D; ++c) {
      const std::size_t k = D * i + c;
      const double g_new = -f[k];
      const double sk = applied * d[k];
      const double yk = g_new - g[k];
      s[k] = sk;
      y[k] = yk;
      sy_i += sk * yk;
      yy_i += yk * yk;
      f2_i += g_new * g_new;
      g[k] = g_new;
    }
    ((i & 1) ? yy_odd : yy) += yy_i;
    f2 = std::max(f2, f2_i);
    return sy_i;
  });
  yy_out = yy + yy_odd;
  f2_out = f2;
  return sy;
}

}  // namespace

void lbfgs_direction(const double* s, const double* y, const double* rho, double* a, int slots,
                     int stored, int newest, double gamma, const double* g, double* d,
                     std::size_t dofs) {
  auto s_col = [&](int j) { return s + static_cast<std::size_t>(j) * dofs; };
  auto y_col = [&](int j) { return y + static_cast<std::size_t>(j) * dofs; };
  // Each dot product is fused with the update before it: 2 stored + 2 passes.
  if (stored == 0) {
    for (std::size_t k = 0; k < dofs; ++k) d[k] = -gamma * g[k];
    return;
  }
  int j = newest;
  a[j] = rho[j] * pass<Pass::kDot>(nullptr, nullptr, 0.0, s_col(j), g, dofs);
  for (int c = 0; c < stored; ++c) {
    const double* yj = y_col(j);
    const double aj = a[j];
    if (c + 1 < stored) {
      const int older = (j + slots - 1) % slots;
      const double* so = s_col(older);
      const double dot = c == 0 ? pass<Pass::kFirst>(d, g, aj, yj, so, dofs)
                                : pass<Pass::kSubtract>(d, nullptr, aj, yj, so, dofs);
      j = older;
      a[j] = rho[j] * dot;
    } else if (c == 0) {
      pass_update<Pass::kFirst>(d, g, aj, yj, dofs);
    } else {
      pass_update<Pass::kSubtract>(d, nullptr, aj, yj, dofs);
    }
  }
  // j is the oldest pair now.
  double b = rho[j] * pass<Pass::kScale>(d, nullptr, gamma, nullptr, y_col(j), dofs);
  for (int c = 0; c < stored; ++c) {
    const double* sj = s_col(j);
    const double coefficient = a[j] - b;
    if (c + 1 < stored) {
      const int younger = (j + 1) % slots;
      const double dot = pass<Pass::kAdd>(d, nullptr, coefficient, sj, y_col(younger), dofs);
      j = younger;
      b = rho[j] * dot;
    } else {
      pass_update<Pass::kNegAdd>(d, nullptr, coefficient, sj, dofs);
    }
  }
}

// NOTE: memory 4, chosen with earlier forms of this code (the evaluations with a version on Eigen
// vectors, the times with this one before the trapezoidal line search). Force evaluations of
// whole Newton runs (30 strain steps at p~ = 1e-3, the matched tolerance; three packings of 2D
// N = 1024 and two of 3D N = 512), relative to memory 4 in the same run: memory 2 1.2-1.8x, 3
// 1.2-1.5x (and one run that stalled), 6 0.86-1.27x, 8 (2D only) 1.05-1.66x. CPU time of the
// same runs with memories 3, 4 and 6, two rounds: 4 the fastest in 7 of the 10 packing-rounds,
// 6 in the other 3. Each stored pair adds two passes over the coordinates.
template <int D>
RelaxResult lbfgs_relax(System<D>& system, const LbfgsParams& params, double force_tol,
                        long long max_iterations, LbfgsWorkspace& ws) {
  const long long evals_before = system.force_evaluations;
  const std::size_t n = system.config.position.size();
  const std::size_t dofs = D * n;
  const int m = std::max(1, params.memory);
  const int slots = m + 1;  // a step whose pair is not stored goes into the spare column
  ws.s.resize(dofs * slots);
  ws.y.resize(dofs * slots);
  ws.rho.resize(slots);
  ws.a.resize(slots);
  ws.g.resize(dofs);
  ws.d.resize(dofs);
  // Flat views of the coordinates (Vec<D> is D contiguous doubles). The loops below each make
  // one pass over them: the vector work per iteration is 2 memory + 3 passes.
  double* const x = system.config.position.data()->data();
  double* const g = ws.g.data();
  double* const d = ws.d.data();
  double* const rho = ws.rho.data();
  double* const a = ws.a.data();
  auto s_col = [&](int j) { return ws.s.data() + static_cast<std::size_t>(j) * dofs; };
  auto y_col = [&](int j) { return ws.y.data() + static_cast<std::size_t>(j) * dofs; };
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
  int stored = 0;  // pairs in the ring, the newest at `newest`
  int newest = 0;
  long long it = 0;
  double best = fmax;
  double best_energy = energy;
  long long best_it = 0;

  auto finish = [&](bool converged, const char* reason) {
    return relax_result(converged, it, fmax, system.force_evaluations - evals_before, reason);
  };

  auto direction = [&]() {
    lbfgs_direction(ws.s.data(), ws.y.data(), rho, a, slots, stored, newest, gamma, g, d, dofs);
  };
  // g.d and the largest |d_i|.
  auto measure_direction = [&](double& slope, double& step_max) {
    double m2 = 0.0;
    slope = pass_slope<D>(g, d, n, m2);
    step_max = std::sqrt(m2);
  };

  if (!std::isfinite(fmax)) return finish(false, "non-finite force");
  if (fmax < force_tol) return finish(true, "force below tolerance");
  for (it = 1; it <= max_iterations; ++it) {
    direction();
    double slope = 0.0;
    double step_max = 0.0;
    measure_direction(slope, step_max);
    const double energy0 = energy;
    bool accepted = false;
    double applied = 0.0;
    for (int attempt = 0; attempt < 2 && !accepted; ++attempt) {
      if (attempt == 1 || !(slope < 0.0)) {
        // Not a descent direction, or its line search failed: drop the memory.
        if (stored == 0 && attempt == 1) break;
        stored = 0;
        gamma = params.initial_gamma / stiffness;
        direction();
        measure_direction(slope, step_max);
      }
      if (!(slope < 0.0) || !std::isfinite(step_max)) break;
      double alpha = std::min(1.0, params.max_step / step_max);
      applied = 0.0;
      for (int tries = 0; tries <= params.max_backtracks; ++tries) {
        const double delta = alpha - applied;
        pass_axpy(x, delta, d, dofs);
        system.note_moved(std::abs(delta) * step_max);
        applied = alpha;
        const double e = system.evaluate_energy();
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
        pass_axpy(x, -applied, d, dofs);
        system.note_moved(applied * step_max);
        energy = system.evaluate_energy();
        fmax = system.max_force();
        take_gradient();
      }
    }
    if (!accepted) return finish(false, "line search failed");
    {
      // s = applied d, y = g_new - g, into the column after the newest; kept where s.y > 0.
      const int slot = stored == 0 ? 0 : (newest + 1) % slots;
      double* s = s_col(slot);
      double* y = y_col(slot);
      const double* f = force();
      double yy = 0.0;
      double f2 = 0.0;  // largest |F_i|^2
      const double sy = pass_pair<D>(s, y, g, d, f, applied, n, yy, f2);
      fmax = std::sqrt(f2);
      if (!std::isfinite(fmax)) return finish(false, "non-finite force");
      if (sy > 0.0 && yy > 0.0) {
        rho[slot] = 1.0 / sy;
        newest = slot;
        stored = std::min(stored + 1, m);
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
  }
  it = max_iterations;
  return finish(false, "iteration limit reached");
}

template RelaxResult lbfgs_relax<2>(System<2>&, const LbfgsParams&, double, long long,
                                    LbfgsWorkspace&);
template RelaxResult lbfgs_relax<3>(System<3>&, const LbfgsParams&, double, long long,
                                    LbfgsWorkspace&);

}  // namespace sim
