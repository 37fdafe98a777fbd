// L-BFGS energy minimisation at fixed box: Newton's way through plastic events.
//
// Nocedal & Wright, Numerical Optimization (2006), algorithm 7.5: the direction from the last
// `memory` steps s_k and gradient changes y_k (the inverse Hessian in its compact form, below,
// over gamma I with gamma = s.y / y.y of the last pair), a step capped so that no particle moves
// more than max_step, and a backtracking line search on the energy (Armijo; where the energy change
// is within round-off of the energy, on its trapezoidal estimate alpha (g0 + g).d / 2 from the
// slopes at both ends). A pair with s.y <= 0 (negative curvature along the step, as inside an
// instability) is not stored. Where the direction is not a descent direction, or its line
// search fails, the memory is dropped and the step is steepest descent.
//
// What it is for: crossing an instability, where the Hessian is not positive definite and
// Newton does not apply. There (2D N = 1024 and 3D N = 512 at p~ = 1e-3, the matched tolerance
// of the LAMMPS comparison) whole Newton runs with it take 0.61x the force evaluations they took
// with FIRE fallbacks, each evaluation with the energy (compute_forces_energy: no virial). Its
// vector work per iteration is four passes over the coordinates (the direction's two, the step,
// the new pair), in `perf` of a Newton run of 2D N = 1024 at p~ = 1e-3 0.66 of the time of all
// its evaluations with the energy (0.75 before the layout of LbfgsMemory::reset), and in 3D
// N = 512 0.49 of an evaluation (docs/benchmarks.md).
//
// Stops when the largest net force is below force_tol (absolute, K D_s), after max_iterations,
// when a line search fails even along steepest descent, or after max_stalled iterations
// without progress (a new lowest largest force, or an energy fallen by more than 1e-9 of it);
// the result says which. With settle_iterations, it also stops, as converged (reason "contacts
// settled"), once the contacts have settled: what is left is the convergence in the new basin,
// which Newton does in a few steps. On a failed line search the positions are those of the last
// accepted step (up to round-off) and the forces are evaluated there.
#pragma once

#include <cstddef>
#include <vector>

#include "sim/dynamics/relax_result.h"
#include "sim/dynamics/simd_pair.h"
#include "sim/dynamics/system.h"

namespace sim {

struct LbfgsParams {
  int memory = 4;              // at most LbfgsMemory::kMaxMemory; measured: see lbfgs.cc
  double max_step = 0.1;       // largest displacement of a particle per iteration, D_s
  double initial_gamma = 0.1;  // first step -gamma F / K: below 1 / (largest eigenvalue of H)
  int max_backtracks = 20;     // halvings of the step in a line search
  long long max_stalled = 1000;
  // Stop once the contacts have settled: after settle_iterations iterations in a row whose
  // steps made or broke no contact (the same System::touching_signature after each), with the
  // largest force below settle_below times its value at the start. 0: off (the default here;
  // Newton's fallbacks use it, NewtonParams::lbfgs).
  int settle_iterations = 0;
  double settle_below = 1e-2;
};

// The L-BFGS inverse Hessian of the last pairs (s_j, y_j) over gamma I, in the compact form of
// Byrd, Nocedal & Schnabel (Math. Program. 63, 1994): with S and Y the stored pairs as
// columns, oldest first, R the upper triangle of S^T Y (R_ab = s_a.y_b, a <= b) and D its
// diagonal,
//   H = gamma I + [S  gamma Y] [[R^-T (D + gamma Y^T Y) R^-1, -R^-T], [-R^-1, 0]] [S^T; gamma Y^T],
// the same matrix as the two-loop recursion's (Nocedal & Wright, algorithm 7.4). d = -H g is then
// one pass over the columns for S^T g and Y^T g, a few small triangular solves, and one pass for
// the combination: two passes in all, where the recursion makes two per pair
// (docs/benchmarks.md).
//
// The new entries of R and Y^T Y a pair brings, s_a.y_new and y_a.y_new for the older pairs, come
// from those passes without one of their own: y_new = g_new - g_old, so s_a.y_new = s_a.g_new -
// s_a.g_old, the first from the next direction's pass and the second kept from the last. So a
// pair pushed must have y = (the gradient of the next direction) - (the gradient of the last).
class LbfgsMemory {
 public:
  static constexpr int kMaxMemory = 8;

  // Room for `memory` pairs (at most kMaxMemory) of `dofs` values; no pair stored.
  void reset(int memory, std::size_t dofs);
  void clear() {
    stored_ = 0;
    pending_ = false;
  }
  int stored() const { return stored_; }

  // The passes over the coordinates (the direction's, and lbfgs_relax's) by AVX2 if `on` and
  // the processor has it (the default), else by SSE2: the same results bit for bit (for tests
  // and benchmarks).
  void use_avx2(bool on) { avx2_ = on && simd::cpu_has_avx2(); }
  bool uses_avx2() const { return avx2_; }

  // Where the next pair's s and y are written (columns not among the stored ones).
  double* next_s() { return s_base() + static_cast<std::size_t>(next_slot()) * stride_; }
  double* next_y() { return y_base() + static_cast<std::size_t>(next_slot()) * stride_; }
  // Two more vectors of dofs values, laid out with the columns (lbfgs_relax's gradient and
  // direction; see reset()).
  double* gradient() { return s_base() + 2 * static_cast<std::size_t>(slots_) * stride_; }
  double* step_direction() { return gradient() + stride_; }
  // Keeps the pair written into next_s() and next_y(), with s.y > 0 and y.y; the oldest pair is
  // dropped if the memory is full.
  void push(double sy, double yy);

  // d = -H g, H the inverse Hessian of the stored pairs over gamma I. Returns g.d and sets
  // largest2 to the largest |d_i|^2 over the particles' D-vectors.
  template <int D>
  double direction(double gamma, const double* g, double* d, double& largest2);

 private:
  int next_slot() const { return stored_ == 0 ? 0 : (slot_[stored_ - 1] + 1) % slots_; }
  double* s_base() { return buffer_.data() + base_; }
  double* y_base() { return s_base() + static_cast<std::size_t>(slots_) * stride_; }

  std::size_t dofs_ = 0;
  std::size_t stride_ = 0;  // doubles from one vector to the next in buffer_
  int memory_ = 0;
  int slots_ = 0;  // memory + 1: the spare column takes the pair being written
  int stored_ = 0;
  bool pending_ = false;  // the newest pair's cross terms are still to be formed
  bool avx2_ = simd::cpu_has_avx2();
  int slot_[kMaxMemory] = {};  // the stored pairs' columns, oldest first
  // The columns s (slots of them), then y, then gradient() and step_direction(), stride_
  // apart from buffer_[base_] (the first cache line boundary in buffer_ when it was allocated).
  std::vector<double> buffer_;
  std::size_t base_ = 0;
  // s_a.y_b and y_a.y_b by column, and s_a.g and y_a.g at the last direction's gradient.
  double sy_[kMaxMemory + 1][kMaxMemory + 1] = {};
  double yy_[kMaxMemory + 1][kMaxMemory + 1] = {};
  double sg_[kMaxMemory + 1] = {};
  double yg_[kMaxMemory + 1] = {};
};

// Scratch kept between relaxations (allocations only: every relaxation starts without memory).
// The gradient and the direction are the memory's gradient() and step_direction().
struct LbfgsWorkspace {
  LbfgsMemory memory;
};

template <int D>
RelaxResult lbfgs_relax(System<D>& system, const LbfgsParams& params, double force_tol,
                        long long max_iterations, LbfgsWorkspace& ws);

}  // namespace sim
