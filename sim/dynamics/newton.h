// Newton relaxation at fixed box, with FIRE where Newton does not apply.
//
// Between plastic events the response of a jammed packing is nearly linear, so Newton's method
// on the contact energy converges in a few steps where FIRE needs hundreds. Each step solves
//   (H + lambda I) dx = F - <F>,
// H the contact Hessian (ContactHessian, rattlers' stress terms dropped), lambda = shift * K a
// tiny shift that makes the zero modes (global translations, contact-free rattlers) harmless,
// and <F> the mean force (zero up to round-off: removed so the translations get no step), with
// a factorisation by particle blocks (BlockLdlt: AMD ordering of the particles; the symbolic
// analysis is kept while the set of touching pairs is unchanged), or PCG preconditioned with an
// earlier factorisation (below). dx is capped so that no particle moves more than max_step, then
// a backtracking line search on the energy accepts the step (Armijo, or, where the energy change is
// below round-off, a lower largest force).
//
// NOTE: a factorisation is kept (NewtonWorkspace) and reused as the preconditioner of conjugate
// gradients on the current H: between plastic events H changes little from step to step (and
// from strain step to strain step), so PCG converges in a few iterations, each one triangular
// solve and one product with H, where a new factorisation costs tens to hundreds of solves. H is
// refactorised when PCG gives up (no convergence in max_pcg_iterations), after a step where it
// needed more than half of them, and after a failed line search or a non-descent step with a kept
// factorisation. The first step with a new factorisation is the plain Newton step.
//
// NOTE: what makes the kept factorisation age is mostly contacts made and broken (each one a
// block of H that the factorisation does not have; PCG pays about an iteration for each), not
// the slow drift of the contacts it has. So the preconditioner is corrected (LowRankUpdate) by
// the blocks of the touching pairs that differ from the factorised H: + the block of each pair
// made since, - the factorised block of each pair broken since, and the change of the block of
// each pair kept whose particles became or stopped being rattlers (their stress terms dropped or
// restored: without it, a broken contact that leaves a rattler would leave a negative stress
// term in the corrected matrix). Each block enters as its eigen-components above a quarter of
// its largest (for a single contact the normal stiffness; the much smaller stress term is left
// to PCG). Each new column costs one solve; beyond max_corrections columns H is refactorised (or,
// after a burst of changes at a relaxation's first step, the fallback takes over: burst_fallback).
// If the corrected matrix is not positive definite, H most likely is not either (an instability):
// the fallback (below) takes over without the factorisation that would confirm it.
//
// Fallback to L-BFGS or FIRE (lbfgs_relax, fire_relax from the current state) when Newton does
// not apply:
// - the largest force is at least newton_below (far from equilibrium: preparation from a random
//   placement, or the start of a large step, or of one begun inside a rearrangement); FIRE runs
//   until it is below (L-BFGS reduces it by fallback_reduction where factorisations are
//   expensive: lbfgs_far), then Newton;
// - H + lambda I is not positive definite (an unstable contact network: a plastic event, or a
//   state far from a minimum) even with a Levenberg-Marquardt shift up to damping_max, or after
//   max_damped_steps shifted steps (none by default), or PCG meets negative curvature; the
//   factorisation fails, the step is not a descent direction, the line search fails, or
//   max_stalls steps reduce the largest force by less than stall_ratio. L-BFGS (FIRE where it
//   stops; FIRE alone without lbfgs_fallbacks) then reduces the largest force by
//   fallback_reduction (fallback_reduction_cheap where a factorisation is cheap) and Newton
//   resumes; after max_fallbacks such rounds FIRE relaxes to force_tol.
//
// Converged when the largest net force is below force_tol (absolute, K D_s). Every force and
// energy evaluation is counted in system.force_evaluations; iterations are Newton steps plus
// L-BFGS and FIRE iterations; the reason says which phases ran and why they ended.
#pragma once

#include <limits>
#include <vector>

#include "sim/dynamics/block_ldlt.h"
#include "sim/dynamics/contact_hessian.h"
#include "sim/dynamics/fire.h"
#include "sim/dynamics/lbfgs.h"
#include "sim/dynamics/low_rank_update.h"
#include "sim/dynamics/relax_result.h"
#include "sim/dynamics/system.h"

namespace sim {

struct NewtonParams {
  // lambda / K. Must exceed the round-off of the zero-mode pivots (~1e-14 K) and stay far below
  // the smallest non-zero eigenvalue of a jammed packing (~1e-5 K at p~ = 1e-3, N = 1024), so the
  // shifted step is the Newton step to a relative 1e-5.
  double shift = 1e-10;
  double max_step = 0.1;  // largest displacement of a particle per step, D_s
  double newton_below = std::numeric_limits<double>::infinity();  // absolute, K D_s
  // After a failed Newton phase FIRE reduces the largest force by fallback_reduction (not below
  // force_tol), and Newton resumes; after max_fallbacks such rounds FIRE relaxes to force_tol.
  // 1e-4 rather than 1e-2: a Newton phase started in the middle of a plastic event meets the
  // instability again and costs a factorisation to find out (measured, 2D N = 1024, p~ = 1e-3:
  // 142 factorisations in 50 strain steps against 223).
  double fallback_reduction = 1e-4;
  // Where the kept factorisation is cheap (it cost fewer than cheap_factorisation_ratio PCG
  // iterations: NewtonWorkspace::factor_cost_ratio), Newton resumes once the fallback has reduced
  // the largest force by fallback_reduction_cheap instead: the L-BFGS iterations it saves cost
  // more than the factorisations that a Newton phase started nearer the event adds.
  // NOTE: measured with L-BFGS fallbacks at the matched tolerance of the LAMMPS comparison (40
  // strain steps at p~ = 1e-3, 3 rounds alternating): 2D N = 1024 (ratio 25-33), three
  // packings, force evaluations 38.4k / 38.3k / 35.5k at 1e-4 against 27.3k / 29.1k / 26.1k at
  // 1e-2, 81-107 factorisations against 107-112, CPU time 0.82-0.92x; 2D N = 256, 0.75x. In 3D
  // N = 512 (ratio 114-132) 1e-2 saved 30-37% of the evaluations but added 38-68% more
  // factorisations (about 250 evaluations each), and 1e-3 saved 17-23% for 3-25% more: the same
  // time or more, so there the reduction stays 1e-4. Measured again with the kept ordering (3D,
  // 40 strain steps, 1e-3 against 1e-4): 0.94-0.97x the time on six packings and 1.20-1.30x on
  // six others (docs/benchmarks.md).
  double fallback_reduction_cheap = 1e-2;
  double cheap_factorisation_ratio = 40.0;
  int max_fallbacks = 4;
  // The fallbacks before the last one cross the instability with L-BFGS (lbfgs_relax; FIRE
  // from where it stops if it fails) instead of FIRE. The last one, and the relaxation far from
  // equilibrium (newton_below), stay FIRE's.
  // NOTE: at the matched tolerance of the LAMMPS comparison (60 strain steps at p~ = 1e-3, three
  // packings of 2D N = 1024 and three of 3D N = 512) 0.61x the force evaluations of FIRE
  // fallbacks and 0.88x the CPU time (per packing 0.79-1.02x; docs/benchmarks.md).
  bool lbfgs_fallbacks = true;
  // Far from equilibrium (the largest force at least newton_below), where the kept factorisation
  // is expensive (not cheap in the sense of fallback_reduction_cheap), L-BFGS rather than FIRE
  // reduces the largest force by fallback_reduction before Newton starts, as after a failed
  // phase (FIRE from where it stops if it fails). Elsewhere, or where false or without
  // lbfgs_fallbacks, FIRE runs to newton_below. In a shear run such starts are mostly a strain
  // step begun inside a rearrangement (the predictor replaying the last step's): from
  // newton_below Newton's first step there mostly met the instability, at the cost of a
  // factorisation, and fell back anyway.
  // NOTE: 50 strain steps of twelve 3D N = 512 packings at p~ = 1e-3 (the matched tolerance of
  // the LAMMPS comparison): 485 factorisations against 702, 276.6k force evaluations against
  // 272.4k, CPU time 0.89x summed. In 2D, where a factorisation costs a few dozen evaluations,
  // the same change was neutral (docs/benchmarks.md), so it applies where factorisations cost.
  bool lbfgs_far = true;
  // L-BFGS, far from equilibrium and in the fallbacks, hands back to Newton once 25 of its
  // iterations in a row have made or broken no contact and the largest force has fallen 100x
  // (LbfgsParams::settle_iterations), if that comes before its target: the instability has been
  // crossed, and what is left is the convergence in the new basin, which took L-BFGS about 120
  // iterations after the last contact change on average (traces of six packings) and takes
  // Newton a few steps. Where the reduction is fallback_reduction_cheap
  // (1e-2) the target comes first.
  // NOTE: 50 strain steps of twelve 3D N = 512 packings at p~ = 1e-3 (the matched tolerance of
  // the LAMMPS comparison): 201.8k force evaluations against 275.2k, 487 factorisations against
  // 410, CPU time 0.90x (five alternated rounds; docs/benchmarks.md). Other settings (watched on
  // every iteration): 15-50 iterations and 3e-3-1e-1 trade evaluations (186.4k-218.9k) against
  // factorisations (455-590); the four timed took 0.914-1.001x against 0.918x for these.
  LbfgsParams lbfgs{.settle_iterations = 25};
  // With a factorisation of an earlier H (an earlier step, or an earlier strain step), the step
  // solves the current (H + lambda I) dx = F - <F> by conjugate gradients preconditioned with
  // it, to a residual below pcg_tolerance |F - <F>| or with every particle's residual force
  // below force_tol / 2 (the step then ends below tolerance but for the nonlinear terms, tiny
  // where the step is small), in at most max_pcg_iterations; otherwise H is refactorised (on
  // negative curvature: see max_damped_steps).
  double pcg_tolerance = 1e-4;
  // A full step that reduced the largest force by chord_ratio or more is followed by a chord
  // step: PCG on the H of that step's start (not assembled again) with the kept factorisation
  // and correction as they are. Near the minimum H changes over one step by a small fraction
  // of itself, so the chord step is nearly the Newton step; where it fails (no descent, a failed
  // line search or PCG), the step is retried with H assembled. 0: never.
  // NOTE: the second Newton step of a strain step is usually such a step (from ~1e-8 to below
  // force_tol). Together with the per-particle stop of PCG, measured on 3D N = 512,
  // p~ = 0.05 (100 strain steps, two packings, matched tolerance 6.25e-9): PCG iterations
  // 572 -> 512 and 516 -> 450, H not assembled again in 71 of 187 steps (first packing), CPU time
  // about 0.9x (docs/benchmarks.md).
  double chord_ratio = 1e-2;
  int max_pcg_iterations = 20;
  // A new pattern of touching pairs is analysed with the particles' order of the last analysis
  // (BlockLdlt::analyze, keep_ordering) where that does not fill in much more.
  bool keep_ordering = true;
  // Columns of the low-rank correction of the kept factorisation (0: no correction), used only
  // where a factorisation costs at least correction_cost_ratio solves (counted in flops; see
  // NewtonWorkspace::factor_cost_ratio).
  // NOTE: 40 from measurements at the matched tolerance of the LAMMPS comparison, time with /
  // without the correction: 3D N = 512 (ratio 114-132): 0.66 at p~ = 0.05, 0.92 at p~ = 1e-3;
  // 2D N = 2048, p~ = 0.05 (ratio 45): 0.80; 2D N = 1024 (ratio 25-33): 0.99 at p~ = 0.05, 1.07
  // at 1e-3; 2D N = 256 (11-18): 1.03 and 1.09. Where a factorisation is cheap, refactorising
  // gains as much, and the refactorisations the correction saves are also where a stale
  // preconditioner made PCG search long enough to meet an instability's negative curvature:
  // with the correction PCG converges in a few iterations and the instability is met later, as
  // a stalled line search (more FIRE fallbacks at low p~). Measured again with the factorisation
  // by particle blocks (a third of the time in 3D): 3D N = 512, 0.71 at p~ = 0.05 and 1.03 at
  // 1e-3 (medians of 5 and 3 whole runs).
  int max_corrections = 32;
  double correction_cost_ratio = 40.0;
  // At the first step of a relaxation that starts with Newton (not after a fallback, nor after
  // the relaxation far from equilibrium), where the correction is used: if
  // the contacts made and broken since the kept factorisation need more columns than
  // max_corrections although those it had already taken were under half of them (a burst
  // since the last relaxation ended, not a slow accumulation), the fallback takes over at once
  // instead of a refactorisation.
  // NOTE: traced in 50 strain steps of three 3D N = 512 packings at p~ = 1e-3 (matched
  // tolerance): of the factorisations after such a burst, 31 were not positive definite and 4
  // were (with 16 or more columns kept before, 1 and 1); at p~ = 0.05 (300 steps, two
  // packings) one burst, positive definite, and the slow accumulations (31 columns kept) always
  // were. Over twelve packings at 1e-3, 0.85x the factorisations and 0.98x the time
  // (docs/benchmarks.md).
  bool burst_fallback = true;
  int max_backtracks = 12;  // halvings of the step in the line search
  int max_stalls = 3;
  // Levenberg-Marquardt: where H + lambda I is not positive definite (away from a minimum, or in
  // a plastic event), the shift is raised from damping_start (in K) by 10x until it is, up to
  // damping_max, and lowered 10x after each accepted step (to 0 below 1e-3 damping_start); at
  // most max_damped_steps such steps and refactorisations before FIRE takes over.
  // NOTE: none by default. Each shifted step costs a factorisation, and FIRE crosses a plastic
  // event for less: measured on 2D N = 1024, p~ = 0.05 (100 strain steps, 3 events), 30 shifted
  // steps allowed took 74 factorisations and 0.38 s, none 11 and 0.26 s. With none, PCG's first
  // direction of negative curvature hands over to FIRE without a factorisation.
  double damping_start = 1e-4;
  double damping_max = 1.0;
  int max_damped_steps = 0;
  double stall_ratio = 0.5;
  FireParams fire;
};

// Solver state that may be kept between relaxations of nearly the same packing (the relaxations
// of one strain step at fixed pressure, and those of consecutive strain steps): the Hessian
// pattern, the symbolic analysis and the last factorisation, used as a preconditioner. Reusing it
// changes the path, not the minimum. After reset() the next relaxation takes the path of a fresh
// workspace bit for bit (what is kept, the pattern and its analysis, is a function of the touching
// pairs), so a run that resets where it writes a checkpoint resumes bit for bit.
template <int D>
struct NewtonWorkspace {
  ContactHessian<D> hessian;
  BlockLdlt<D> factor;
  bool analyzed = false;  // factor holds the analysis of hessian's current pattern
  bool factored = false;  // factor holds a positive-definite factorisation
  long long factorizations = 0;
  long long analyses = 0;
  long long newton_steps = 0;
  long long fallbacks = 0;
  long long lbfgs_relaxations = 0;   // fallbacks crossed by L-BFGS
  long long pcg_solves = 0;          // steps solved by preconditioned conjugate gradients
  long long pcg_iterations = 0;      // their iterations (one preconditioner solve each)
  long long pcg_failures = 0;        // PCG solves that gave up (then H was refactorised, or
                                     // for a chord step assembled again)
  long long correction_columns = 0;  // columns added to the correction (one solve each)
  long long chord_steps = 0;         // accepted steps with the H of the previous step's start
  // Flops of the kept factorisation over those of one PCG iteration with it (set with it).
  double factor_cost_ratio = 0.0;
  Eigen::VectorXd rhs;
  Eigen::VectorXd step;
  Eigen::VectorXd residual;  // PCG scratch
  Eigen::VectorXd direction;
  Eigen::VectorXd preconditioned;
  Eigen::VectorXd product;
  // The touching pairs of the factorised H and their blocks; the correction for the pairs that
  // differ now.
  std::vector<typename ContactHessian<D>::Key> factor_keys;
  std::vector<Mat<D>> factor_blocks;
  std::vector<char> factor_rattlers;
  LowRankUpdate correction;
  Eigen::VectorXd column;  // scratch: one dense column of W

  // Forgets the factorisation, the analysis and the ordering (the counters and allocations
  // stay).
  void reset() {
    factored = false;
    analyzed = false;
    factor.forget_ordering();
    correction.clear();
  }
  std::vector<Vec<D>> start_position;
  std::vector<Vec<D>> start_force;
  LbfgsWorkspace lbfgs;
};

// Relaxes at fixed box to the largest force below force_tol (absolute), in at most
// max_iterations iterations (Newton steps plus FIRE iterations). workspace may be null (a fresh
// one is used).
template <int D>
RelaxResult newton_relax(System<D>& system, const NewtonParams& params, double force_tol,
                         long long max_iterations, NewtonWorkspace<D>* workspace);

template <int D>
RelaxResult newton_relax(System<D>& system, const NewtonParams& params, double force_tol,
                         long long max_iterations) {
  return newton_relax<D>(system, params, force_tol, max_iterations, nullptr);
}

}  // namespace sim
