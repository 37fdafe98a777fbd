#include "sim/dynamics/newton.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace sim {

namespace {

// Armijo constant of the line search: accept when the energy falls by this fraction of the
// decrease the linear model predicts.
constexpr double kArmijo = 1e-4;
// The energy is a sum of pair terms, each with a relative round-off ~1e-16 times a few: a change
// below 1e-12 of the energy is round-off (as in tests/physics), and then the largest force
// decides.
constexpr double kEnergyRoundoff = 1e-12;

// PCG stops at the latest when every particle's residual force is below this times force_tol:
// the linear model then puts the largest force below tolerance with a margin of 2 for the
// nonlinear terms (the chord steps of 3D N = 512 at p~ = 0.05 landed at 2e-11 to 1.3e-10 against
// this stop's 1.6e-10).
constexpr double kLinearResidualFactor = 0.5;

// A pair's eigen-components below this fraction of its largest are left out of the correction:
// for a single contact that is the stress term, K delta / r against the normal stiffness K.
constexpr double kCorrectionComponentRatio = 0.25;

// z = (M + W S W^T)^-1 r: the kept factorisation and its correction.
template <int D>
void precondition(NewtonWorkspace<D>& ws, const Eigen::VectorXd& r, Eigen::VectorXd& z) {
  ws.factor.solve(r, z);
  ws.correction.correct(z);
}

// What changed about a touching pair since the factorisation, in the top bits of its tag.
enum class PairChange : std::uint64_t { kMade = 1, kBroken = 2, kRattler = 3 };

std::uint64_t pair_tag(const std::pair<std::uint32_t, std::uint32_t>& key, PairChange change) {
  return (static_cast<std::uint64_t>(change) << 62) |
         (static_cast<std::uint64_t>(key.first) << 31) | key.second;
}

// What a factorisation costs in solves with it, counted in multiply-adds: the factorisation
// against the two triangular solves plus the product with H of a PCG iteration.
template <int D>
double factorisation_cost_ratio(const BlockLdlt<D>& factor, Eigen::Index hessian_nonzeros) {
  const double solve = factor.solve_flops() + 2.0 * static_cast<double>(hessian_nonzeros);
  return solve > 0.0 ? factor.factorisation_flops() / solve : 0.0;
}

enum class Correction {
  kReady,               // the corrected factorisation is the preconditioner
  kTooMany,             // more than max_columns columns: refactorise
  kNotPositiveDefinite  // the corrected matrix is not positive definite (or is singular)
};

// Brings ws.correction to the touching pairs of ws.hessian that differ from the factorised H.
template <int D>
Correction update_correction(NewtonWorkspace<D>& ws, int max_columns) {
  if (max_columns <= 0) return Correction::kReady;
  const auto& keys = ws.hessian.keys();
  const auto& blocks = ws.hessian.key_blocks();
  const auto& rattler = ws.hessian.rattler_flags();
  const auto& old_keys = ws.factor_keys;
  const auto& old_rattler = ws.factor_rattlers;
  struct Change {
    std::uint64_t tag;
    std::uint32_t p;
    std::uint32_t q;
    Mat<D> block;  // enters the correction with sign +1
  };
  std::vector<Change> changes;
  std::size_t a = 0;
  std::size_t b = 0;
  while (a < old_keys.size() || b < keys.size()) {
    if (b == keys.size() || (a < old_keys.size() && old_keys[a] < keys[b])) {
      const auto [p, q] = old_keys[a];
      changes.push_back({pair_tag(old_keys[a], PairChange::kBroken), p, q, -ws.factor_blocks[a]});
      ++a;
    } else if (a == old_keys.size() || keys[b] < old_keys[a]) {
      const auto [p, q] = keys[b];
      changes.push_back({pair_tag(keys[b], PairChange::kMade), p, q, blocks[b]});
      ++b;
    } else {
      const auto [p, q] = keys[b];
      if (rattler[p] != old_rattler[p] || rattler[q] != old_rattler[q]) {
        changes.push_back(
            {pair_tag(keys[b], PairChange::kRattler), p, q, blocks[b] - ws.factor_blocks[a]});
      }
      ++a;
      ++b;
    }
  }
  std::vector<std::uint64_t> changed_tags;
  changed_tags.reserve(changes.size());
  for (const Change& c : changes) changed_tags.push_back(c.tag);
  std::sort(changed_tags.begin(), changed_tags.end());
  const auto changed = [&](std::uint64_t tag) {
    return std::binary_search(changed_tags.begin(), changed_tags.end(), tag);
  };
  ws.correction.retain(changed);
  std::vector<std::uint64_t> present;
  present.reserve(ws.correction.columns().size());
  for (const auto& c : ws.correction.columns()) present.push_back(c.tag);
  std::sort(present.begin(), present.end());
  // The new columns, all of them before any is solved for: after a plastic event far more
  // contacts differ than max_columns allows, and the solves of the columns up to it (one each)
  // would be lost with the refactorisation (in 3D N = 512 at p~ = 1e-3, about a third of all
  // columns were so lost).
  std::vector<LowRankUpdate::Column> added;
  Eigen::SelfAdjointEigenSolver<Mat<D>> eigen;
  for (const Change& change : changes) {
    if (std::binary_search(present.begin(), present.end(), change.tag)) continue;
    eigen.compute(change.block);
    const double largest = eigen.eigenvalues().cwiseAbs().maxCoeff();
    for (int k = 0; k < D; ++k) {
      const double lambda = eigen.eigenvalues()[k];
      if (!(std::abs(lambda) > kCorrectionComponentRatio * largest)) continue;
      if (ws.correction.size() + static_cast<int>(added.size()) >= max_columns) {
        return Correction::kTooMany;
      }
      LowRankUpdate::Column& column = added.emplace_back();
      column.tag = change.tag;
      column.sign = lambda > 0.0 ? 1.0 : -1.0;
      const double scale = std::sqrt(std::abs(lambda));
      for (int c = 0; c < D; ++c) {
        const double v = scale * eigen.eigenvectors()(c, k);
        column.entry.emplace_back(D * static_cast<int>(change.p) + c, v);
        column.entry.emplace_back(D * static_cast<int>(change.q) + c, -v);
      }
    }
  }
  const int dofs = static_cast<int>(ws.rhs.size());
  ws.column.setZero(dofs);
  for (LowRankUpdate::Column& column : added) {
    for (const auto& [row, v] : column.entry) ws.column[row] = v;
    ws.factor.solve(ws.column, column.z);
    for (const auto& [row, v] : column.entry) ws.column[row] = 0.0;
    ws.correction.add(std::move(column));
    ++ws.correction_columns;
  }
  // A column added or dropped leaves the correction not ready, as does a refused refresh.
  return ws.correction.ready() || ws.correction.refresh() ? Correction::kReady
                                                          : Correction::kNotPositiveDefinite;
}

// max_i |r_i| over the particles' D-vectors of r.
template <int D>
double largest_particle_norm(const Eigen::VectorXd& r) {
  double m2 = 0.0;
  for (Eigen::Index i = 0; i + D <= r.size(); i += D) {
    m2 = std::max(m2, r.template segment<D>(i).squaredNorm());
  }
  return std::sqrt(m2);
}

// Conjugate gradients on ws.hessian (H + lambda I at the current positions) dx = ws.rhs,
// preconditioned with the factorisation in ws.factor (of an earlier, positive-definite H) and its
// correction, from dx = 0 until |r| <= tolerance or max_i |r_i| <= particle_tolerance (r_i the
// residual of particle i). Returns the iterations (each one preconditioner
// solve and one product with H); minus them if it met a direction of negative curvature (H is not
// positive definite: an instability); 0 if it gave up otherwise (no convergence in max_iterations,
// zero curvature or a non-positive preconditioned residual, which round-off can make).
template <int D>
int preconditioned_cg(NewtonWorkspace<D>& ws, double tolerance, double particle_tolerance,
                      int max_iterations) {
  const double gate = particle_tolerance * std::sqrt(static_cast<double>(ws.rhs.size() / D));
  auto small_enough = [&]() {
    const double norm = ws.residual.norm();
    if (norm <= tolerance) return true;
    if (!(norm <= gate)) return false;
    return largest_particle_norm<D>(ws.residual) <= particle_tolerance;
  };
  ws.step.setZero(ws.rhs.size());
  ws.residual = ws.rhs;
  precondition(ws, ws.residual, ws.preconditioned);
  ws.direction = ws.preconditioned;
  double rz = ws.residual.dot(ws.preconditioned);
  for (int k = 1; k <= max_iterations; ++k) {
    ws.hessian.multiply(ws.direction, ws.product);
    const double curvature = ws.direction.dot(ws.product);
    if (curvature < 0.0 && rz > 0.0) return -k;
    if (!(curvature > 0.0) || !(rz > 0.0)) return 0;
    const double a = rz / curvature;
    ws.step += a * ws.direction;
    ws.residual -= a * ws.product;
    if (small_enough()) return k;
    precondition(ws, ws.residual, ws.preconditioned);
    const double rz_next = ws.residual.dot(ws.preconditioned);
    ws.direction = ws.preconditioned + (rz_next / rz) * ws.direction;
    rz = rz_next;
  }
  return 0;
}

std::string short_number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", v);
  return buffer;
}

// How far a fallback reduces the largest force before Newton resumes: nearer the event where
// a factorisation is cheap. Before the first factorisation its cost is unknown (0) and taken as
// cheap: where it is not, that costs one early hand-back.
template <int D>
bool cheap_factorisation(const NewtonParams& params, const NewtonWorkspace<D>& ws) {
  return ws.factor_cost_ratio < params.cheap_factorisation_ratio;
}

template <int D>
double fallback_reduction(const NewtonParams& params, const NewtonWorkspace<D>& ws) {
  return cheap_factorisation(params, ws) ? params.fallback_reduction_cheap
                                         : params.fallback_reduction;
}

enum class PhaseEnd { kConverged, kFallback, kIterationLimit };

struct Phase {
  PhaseEnd end = PhaseEnd::kIterationLimit;
  long long steps = 0;
  std::string why;
};

// Newton steps from the current state until the largest force is below force_tol. On entry
// system.force holds the forces at the current positions, energy and fmax their energy and
// largest force; on return they describe the final state.
template <int D>
Phase newton_phase(System<D>& system, const NewtonParams& params, double force_tol,
                   long long budget, NewtonWorkspace<D>& ws, double& energy, double& fmax,
                   bool first_phase) {
  Phase phase;
  auto& x = system.config.position;
  const std::size_t n = x.size();
  const int dofs = static_cast<int>(D * n);
  const double stiffness = system.contact.stiffness();
  bool refactor = !ws.factored;
  int stalls = 0;
  double damping = 0.0;  // Levenberg-Marquardt shift on top of params.shift, in K
  int damped_steps = 0;
  int last_pcg_iterations = 0;
  // The next step may solve with the H of this step's start (a chord step): set after a full
  // step that reduced the largest force by chord_ratio or more.
  bool chord = false;
  auto stop = [&](PhaseEnd end, std::string why) {
    phase.end = end;
    phase.why = std::move(why);
    return phase;
  };
  while (!(fmax < force_tol)) {
    if (phase.steps >= budget) return stop(PhaseEnd::kIterationLimit, "iteration limit reached");
    ++phase.steps;
    ++ws.newton_steps;
    // Right-hand side: the forces without their mean (zero up to round-off).
    Vec<D> mean = Vec<D>::Zero();
    for (const auto& f : system.force) mean += f;
    mean /= static_cast<double>(n);
    ws.rhs.resize(dofs);
    for (std::size_t i = 0; i < n; ++i) {
      for (int a = 0; a < D; ++a) ws.rhs[D * i + a] = system.force[i][a] - mean[a];
    }

    bool fresh = false;      // the step solves with a factorisation of H at these positions
    bool assembled = false;  // ws.hessian holds H + (shift + damping) I at these positions
    auto assemble = [&]() {
      if (ws.hessian.assemble(system.config, system.list, stiffness,
                              (params.shift + damping) * stiffness,
                              /*stabilize_rattlers=*/true)) {
        ws.analyzed = false;  // the analysis belongs to the previous pattern
      }
      assembled = true;
    };
    bool solved = false;
    bool by_pcg = !refactor && ws.factored;
    const bool chord_step = chord && by_pcg;
    chord = false;
    if (chord_step) {
      assembled = true;  // H of the previous step's start, and its correction, as they are
    } else if (by_pcg) {
      assemble();
      if (ws.factor_cost_ratio >= params.correction_cost_ratio) {
        const int kept_columns = ws.correction.size();
        const Correction c = update_correction(ws, params.max_corrections);
        if (c == Correction::kNotPositiveDefinite && damping == 0.0 &&
            params.max_damped_steps == 0) {
          // The kept factorisation corrected for the contacts made and broken is not positive
          // definite, so neither, most likely, is H (an instability); a factorisation would
          // mostly confirm it. The next Newton phase refactorises.
          ws.factored = false;
          return stop(PhaseEnd::kFallback,
                      "corrected factorisation not positive definite at "
                      "newton step " +
                          std::to_string(phase.steps));
        }
        if (c == Correction::kTooMany && params.burst_fallback && first_phase && phase.steps == 1 &&
            2 * kept_columns < params.max_corrections && damping == 0.0 &&
            params.max_damped_steps == 0) {
          // A burst of contacts made and broken since the last relaxation ended: a
          // rearrangement under way, where H is mostly not positive definite (see
          // burst_fallback). The fallback takes over without the factorisation.
          ws.factored = false;
          return stop(PhaseEnd::kFallback,
                      "a burst of contact changes at newton step 1 (more than " +
                          std::to_string(params.max_corrections - kept_columns) +
                          " correction columns)");
        }
        by_pcg = c == Correction::kReady;
      }
    }
    if (by_pcg) {
      const int pcg =
          preconditioned_cg(ws, params.pcg_tolerance * ws.rhs.norm(),
                            kLinearResidualFactor * force_tol, params.max_pcg_iterations);
      ++ws.pcg_solves;
      last_pcg_iterations = pcg;
      if (pcg > 0) {
        ws.pcg_iterations += pcg;
        solved = true;
      } else {
        ws.pcg_iterations += pcg < 0 ? -pcg : params.max_pcg_iterations;
        ++ws.pcg_failures;
        if (chord_step) continue;  // again with H assembled here
        if (pcg < 0 && damping == 0.0 && params.max_damped_steps == 0) {
          // H is not positive definite here, and no shifted steps are allowed: a factorisation
          // would only confirm it.
          return stop(PhaseEnd::kFallback,
                      "negative curvature at newton step " + std::to_string(phase.steps));
        }
      }
    }
    if (!solved) {
      last_pcg_iterations = 0;
      ws.factored = false;
      if (!assembled) assemble();
      if (!ws.analyzed) {
        ws.factor.analyze(ws.hessian.lower(), params.keep_ordering);
        ws.analyzed = true;
        ++ws.analyses;
      }
      const bool factorized = ws.factor.factorize(ws.hessian.lower());
      ++ws.factorizations;
      if (!factorized) {
        return stop(PhaseEnd::kFallback,
                    "factorisation failed at newton step " + std::to_string(phase.steps));
      }
      const long long negative = ws.factor.non_positive_pivots();
      if (negative > 0) {
        // Not positive definite: raise the Levenberg-Marquardt shift and refactorise.
        damping = damping == 0.0 ? params.damping_start : 10.0 * damping;
        if (damping > params.damping_max || ++damped_steps > params.max_damped_steps) {
          return stop(PhaseEnd::kFallback,
                      "Hessian not positive definite (" + std::to_string(negative) +
                          " non-positive pivots) at newton step " + std::to_string(phase.steps));
        }
        refactor = true;
        continue;
      }
      ws.factor_cost_ratio = factorisation_cost_ratio(ws.factor, ws.hessian.lower().nonZeros());
      ws.factor_keys = ws.hessian.keys();
      ws.factor_blocks = ws.hessian.key_blocks();
      ws.factor_rattlers = ws.hessian.rattler_flags();
      ws.correction.clear();
      ws.factored = true;
      fresh = true;
      ws.factor.solve(ws.rhs, ws.step);
    }
    double slope = 0.0;  // F . dx: the energy decrease the linear model predicts per unit step
    double step2 = 0.0;  // largest |dx_i|^2
    for (std::size_t i = 0; i < n; ++i) {
      double s2 = 0.0;
      for (int a = 0; a < D; ++a) {
        slope += system.force[i][a] * ws.step[D * i + a];
        s2 += ws.step[D * i + a] * ws.step[D * i + a];
      }
      step2 = std::max(step2, s2);
    }
    const double step_max = std::sqrt(step2);
    if (!(slope > 0.0) || !std::isfinite(step_max)) {
      if (chord_step) continue;  // again with H assembled here
      if (!fresh) {
        refactor = true;
        continue;
      }
      return stop(PhaseEnd::kFallback,
                  "not a descent direction at newton step " + std::to_string(phase.steps));
    }

    // Backtracking line search from x0 along dx, at most max_step per particle.
    ws.start_position = x;
    ws.start_force = system.force;
    const double energy0 = energy;
    const double fmax0 = fmax;
    double alpha = std::min(1.0, params.max_step / step_max);
    double applied = 0.0;
    bool accepted = false;
    for (int tries = 0; tries <= params.max_backtracks; ++tries) {
      for (std::size_t i = 0; i < n; ++i) {
        for (int a = 0; a < D; ++a) x[i][a] = ws.start_position[i][a] + alpha * ws.step[D * i + a];
      }
      system.note_moved(std::abs(alpha - applied) * step_max);
      applied = alpha;
      // Forces and energy only (the same bits as evaluate_sums, without the virial).
      const double e_trial = system.evaluate_energy();
      const double f_trial = system.max_force();
      if (std::isfinite(e_trial) && std::isfinite(f_trial) &&
          (e_trial <= energy0 - kArmijo * alpha * slope ||
           (e_trial <= energy0 + kEnergyRoundoff * std::abs(energy0) && f_trial < fmax0))) {
        energy = e_trial;
        fmax = f_trial;
        accepted = true;
        break;
      }
      alpha *= 0.5;
    }
    if (!accepted) {
      x = ws.start_position;
      system.note_moved(applied * step_max);
      system.force = ws.start_force;
      if (chord_step) continue;
      if (!fresh) {
        refactor = true;
        continue;
      }
      return stop(PhaseEnd::kFallback,
                  "line search failed at newton step " + std::to_string(phase.steps));
    }
    const double ratio = fmax / fmax0;
    // The factorisation is kept as the preconditioner of the next steps (PCG on the H of their
    // positions) until PCG needs more than half its iterations.
    refactor = 2 * last_pcg_iterations > params.max_pcg_iterations;
    if (chord_step) ++ws.chord_steps;
    chord = damping == 0.0 && alpha == 1.0 && ratio <= params.chord_ratio;
    if (damping > 0.0) {
      // A shifted step: lower the shift toward the Newton step. Such steps do not count as
      // stalls but are limited in number.
      damping = damping < 1e-3 * params.damping_start ? 0.0 : 0.1 * damping;
      if (++damped_steps > params.max_damped_steps) {
        return stop(PhaseEnd::kFallback, "no convergence after " + std::to_string(damped_steps) +
                                             " shifted newton steps");
      }
      continue;
    }
    if (!(ratio <= params.stall_ratio) && ++stalls > params.max_stalls) {
      return stop(PhaseEnd::kFallback, "no progress after " + std::to_string(phase.steps) +
                                           " newton steps (largest force " + short_number(fmax) +
                                           ")");
    }
  }
  return stop(PhaseEnd::kConverged, "");
}

}  // namespace

template <int D>
RelaxResult newton_relax(System<D>& system, const NewtonParams& params, double force_tol,
                         long long max_iterations, NewtonWorkspace<D>* workspace) {
  NewtonWorkspace<D> local;
  NewtonWorkspace<D>& ws = workspace ? *workspace : local;
  const long long evals_before = system.force_evaluations;
  long long iterations = 0;
  std::string story;
  double fmax = 0.0;
  double energy = 0.0;

  auto finish = [&](bool converged, const std::string& reason) {
    return relax_result(converged, iterations, fmax, system.force_evaluations - evals_before,
                        story.empty() ? reason : story + "; " + reason);
  };
  auto add = [&](const std::string& what) { story += (story.empty() ? "" : "; ") + what; };
  // FIRE from the current state to `tol`; false if it failed (the reason is then in story).
  auto fire = [&](double tol, const char* label) {
    const RelaxResult r = fire_relax(system, params.fire, tol, max_iterations - iterations);
    iterations += r.iterations;
    fmax = r.max_force;
    if (!r.converged) {
      add(std::string(label) + ": FIRE stopped: " + r.reason);
      return false;
    }
    add(std::string(label) + ": FIRE to " + short_number(tol) + " in " +
        std::to_string(r.iterations) + " iterations");
    return true;
  };
  // L-BFGS from the current state to `tol`, FIRE from where it stops if it fails; false if
  // that failed too. The story reads "<label> to ..." or "<label> stopped after ...".
  auto lbfgs = [&](double tol, const std::string& label) {
    const RelaxResult r =
        lbfgs_relax(system, params.lbfgs, tol, max_iterations - iterations, ws.lbfgs);
    iterations += r.iterations;
    fmax = r.max_force;
    if (r.converged) {
      add(label + " to " + short_number(tol) + " in " + std::to_string(r.iterations) +
          " iterations");
      return true;
    }
    add(label + " stopped after " + std::to_string(r.iterations) + " iterations: " + r.reason);
    return fire(tol, "then FIRE");
  };
  auto measure = [&]() {
    energy = system.evaluate_energy();
    fmax = system.max_force();
  };

  measure();
  if (!std::isfinite(fmax)) return finish(false, "non-finite force");
  if (fmax < force_tol) return finish(true, "force below tolerance");
  // Newton's first phase starts the relaxation (see burst_fallback) unless L-BFGS or FIRE ran
  // first.
  bool newton_first = true;
  if (!(fmax < params.newton_below)) {
    newton_first = false;
    const bool by_lbfgs =
        params.lbfgs_fallbacks && params.lbfgs_far && !cheap_factorisation(params, ws);
    if (by_lbfgs ? !lbfgs(std::max(force_tol, params.fallback_reduction * fmax),
                          "far from equilibrium: L-BFGS")
                 : !fire(std::max(force_tol, params.newton_below), "far from equilibrium")) {
      return finish(false, "not converged");
    }
    if (fmax < force_tol) return finish(true, "converged");
    measure();
  }

  for (int attempt = 0; attempt <= params.max_fallbacks; ++attempt) {
    const Phase phase = newton_phase(system, params, force_tol, max_iterations - iterations, ws,
                                     energy, fmax, newton_first && attempt == 0);
    iterations += phase.steps;
    if (phase.end == PhaseEnd::kConverged) {
      return finish(true, "newton converged in " + std::to_string(phase.steps) + " steps");
    }
    if (phase.end == PhaseEnd::kIterationLimit) return finish(false, "iteration limit reached");
    ++ws.fallbacks;
    const double tol = attempt < params.max_fallbacks
                           ? std::max(force_tol, fallback_reduction(params, ws) * fmax)
                           : force_tol;
    if (params.lbfgs_fallbacks && attempt < params.max_fallbacks) {
      ++ws.lbfgs_relaxations;
      if (!lbfgs(tol, "fell back to L-BFGS (" + phase.why + "):")) {
        return finish(false, "not converged");
      }
    } else if (!fire(tol, ("fell back to FIRE (" + phase.why + ")").c_str())) {
      return finish(false, "not converged");
    }
    if (fmax < force_tol) return finish(true, "converged");
    measure();
  }
  return finish(fmax < force_tol, fmax < force_tol ? "converged" : "not converged");
}

template RelaxResult newton_relax<2>(System<2>&, const NewtonParams&, double, long long,
                                     NewtonWorkspace<2>*);
template RelaxResult newton_relax<3>(System<3>&, const NewtonParams&, double, long long,
                                     NewtonWorkspace<3>*);

}  // namespace sim
