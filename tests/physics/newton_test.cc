// Newton relaxation: the contact Hessian against finite differences of the forces (2D and 3D,
// under a Lees-Edwards offset), Newton and FIRE finding the same minimum, and the shear protocol
// with relax.method = "newton": converged at every step, pressure held, mu(gamma) as FIRE's before
// the first plastic event, bitwise reruns and resumption, and low pressure.
#include "sim/dynamics/newton.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "sim/dynamics/contact_hessian.h"
#include "sim/dynamics/fire.h"
#include "sim/dynamics/pressure_control.h"
#include "sim/dynamics/system.h"
#include "sim/io/event_sink.h"
#include "sim/io/scene.h"
#include "sim/io/trajectory_schema.h"
#include "sim/protocol/prepare.h"
#include "sim/protocol/shear_run.h"
#include "tests/support/dims.h"
#include "tests/support/packings.h"
#include "tests/support/run_rows.h"

namespace sim {
namespace {

constexpr double kStiffness = 1.0;
constexpr double kPTilde = 0.05;
constexpr int kN = 32;

// Central differences of the forces with step h: truncation error ~ h^2 |F'''| (zero for a
// contact that stays on one side of r = sigma; the harmonic law is quadratic in d, and the
// geometric nonlinearity gives |F'''| ~ K / r^2 ~ 1) plus round-off ~ eps |F| / h ~ 1e-17 / 1e-6.
// 1e-6 of |H v| is far above both and far below a wrong sign or a missing term (~ delta / r
// ~ 5e-2 of |H v|).
constexpr double kFiniteDifferenceStep = 1e-6;
constexpr double kHessianRelativeTol = 1e-6;
// Entries of H are sums of <~ 20 terms of order K: the shift changes the rounding by ~ 20 eps K.
constexpr double kShiftRoundoff = 1e-13;
// Absolute force tolerance of the same-minimum comparison: far below p~ = 0.05, above round-off.
constexpr double kTightForceTol = 1e-11;
// Two states with forces below f_tol in one basin differ by <~ f_tol / lambda_min per particle
// (lambda_min >~ 1e-4 K for N = 32 at p~ = 0.05): 1e-7 D_s; 1e-6 leaves a factor 10. Rattlers
// (no contact) do not feel the minimum and are left out.
constexpr double kSamePositionTol = 1e-6;
// Energies of two such states differ by ~ N f_tol^2 / lambda_min ~ 1e-16 plus round-off.
constexpr double kSameEnergyTol = 1e-10;

template <typename T>
class Newton : public ::testing::Test {};
TYPED_TEST_SUITE(Newton, Dims);

using testing::system_of;

// A packing at p~ = 0.05, relaxed tightly by FIRE from a dense random placement.
template <int D>
Configuration<D> jammed(std::uint64_t seed) {
  return testing::jammed<D>(kN, kPTilde, seed);
}

template <int D>
Eigen::VectorXd forces_of(System<D>& s) {
  s.evaluate_forces();
  Eigen::VectorXd f(D * s.config.size());
  for (int i = 0; i < s.config.size(); ++i) {
    for (int a = 0; a < D; ++a) f[D * i + a] = s.force[i][a];
  }
  return f;
}

template <int D>
void displace(System<D>& s, const Eigen::VectorXd& v, double h) {
  double largest = 0.0;
  for (int i = 0; i < s.config.size(); ++i) {
    Vec<D> dx;
    for (int a = 0; a < D; ++a) dx[a] = h * v[D * i + a];
    s.config.position[i] += dx;
    largest = std::max(largest, dx.norm());
  }
  s.note_moved(largest);
}

TYPED_TEST(Newton, HessianMatchesCentralDifferencesOfForcesUnderShear) {
  constexpr int D = TypeParam::value;
  // A dense random placement (many overlaps, some deep), sheared to gamma = 0.37 so that pairs
  // across the y faces go through the Lees-Edwards offset.
  Configuration<D> c = random_placement<D>(kN, 1.4, D == 2 ? 0.9 : 0.7, 21);
  c.shear_affine(0.37, 0.37);
  System<D> s = system_of(c);
  ContactHessian<D> hessian;
  hessian.assemble(s.config, s.list, kStiffness, 0.0, /*stabilize_rattlers=*/false);
  ASSERT_GT(hessian.contacts(), static_cast<std::size_t>(kN));
  ContactHessian<D> shifted;  // at the same positions, with a shift
  shifted.assemble(s.config, s.list, kStiffness, 0.25, false);
  std::mt19937_64 rng(4);
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd v(D * kN);
    for (Eigen::Index k = 0; k < v.size(); ++k) v[k] = 2.0 * unit_random(rng) - 1.0;
    const Eigen::VectorXd hv = hessian.lower().template selfadjointView<Eigen::Lower>() * v;
    const double h = kFiniteDifferenceStep;
    displace(s, v, h);
    const Eigen::VectorXd f_plus = forces_of(s);
    displace(s, v, -2.0 * h);
    const Eigen::VectorXd f_minus = forces_of(s);
    displace(s, v, h);
    const Eigen::VectorXd fd = -(f_plus - f_minus) / (2.0 * h);  // H v = -dF/dh
    EXPECT_LT((hv - fd).norm(), kHessianRelativeTol * hv.norm()) << "trial " << trial;
  }
  // The shift adds lambda on the diagonal only.
  const Eigen::SparseMatrix<double> diff = shifted.lower() - hessian.lower();
  for (Eigen::Index col = 0; col < diff.outerSize(); ++col) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(diff, col); it; ++it) {
      EXPECT_NEAR(it.value(), it.row() == it.col() ? 0.25 : 0.0, kShiftRoundoff);
    }
  }
}

TYPED_TEST(Newton, FindsTheMinimumFireFinds) {
  constexpr int D = TypeParam::value;
  const Configuration<D> packing = jammed<D>(9);
  // A perturbation of 1e-3 D_s per coordinate (a few percent of the typical overlap) keeps the
  // state where H is positive definite, so that Newton runs alone.
  const Configuration<D> start = testing::perturbed(packing, 1e-3, 1);
  System<D> by_fire = system_of(start);
  System<D> by_newton = system_of(start);
  const RelaxResult rf = fire_relax(by_fire, FireParams{}, kTightForceTol, 1000000);
  const RelaxResult rn = newton_relax(by_newton, NewtonParams{}, kTightForceTol, 1000000);
  ASSERT_TRUE(rf.converged) << rf.reason;
  ASSERT_TRUE(rn.converged) << rn.reason;
  EXPECT_NE(rn.reason.find("newton converged"), std::string::npos) << rn.reason;
  EXPECT_LT(rn.max_force, kTightForceTol);
  EXPECT_EQ(by_newton.evaluate_forces(), rn.max_force);
  EXPECT_EQ(rn.force_evaluations, by_newton.force_evaluations - 1);
  EXPECT_LT(rn.force_evaluations, rf.force_evaluations / 10) << rn.reason;
  this->RecordProperty("newton_evaluations", std::to_string(rn.force_evaluations));
  this->RecordProperty("fire_evaluations", std::to_string(rf.force_evaluations));

  const double e_fire = by_fire.evaluate_sums().energy;
  const double e_newton = by_newton.evaluate_sums().energy;
  EXPECT_NEAR(e_newton, e_fire, kSameEnergyTol * e_fire);
  // Positions up to a global translation (a zero mode), over particles with contacts.
  ContactHessian<D> hessian;
  hessian.assemble(by_fire.config, by_fire.list, kStiffness, 0.0, true);
  std::vector<char> touching(kN, 0);
  for (const auto& [i, j] : by_fire.list.interior()) {
    const double sigma = 0.5 * (by_fire.config.diameter[i] + by_fire.config.diameter[j]);
    if ((by_fire.config.position[i] - by_fire.config.position[j]).norm() < sigma) {
      touching[i] = touching[j] = 1;
    }
  }
  Vec<D> shift = Vec<D>::Zero();
  int count = 0;
  for (int i = 0; i < kN; ++i) {
    if (!touching[i]) continue;
    shift += by_newton.config.position[i] - by_fire.config.position[i];
    ++count;
  }
  ASSERT_GT(count, kN / 2);
  shift /= count;
  double worst = 0.0;
  for (int i = 0; i < kN; ++i) {
    if (!touching[i]) continue;
    const Vec<D> d = by_newton.config.position[i] - by_fire.config.position[i] - shift;
    worst = std::max(worst, d.norm());
  }
  EXPECT_LT(worst, kSamePositionTol);
}

// Largest distance between the positions of particles with contacts in `a` and `b`, after
// removing the mean displacement (a global translation is a zero mode).
template <int D>
double largest_difference(const System<D>& a, const System<D>& b) {
  std::vector<char> touching(a.config.size(), 0);
  for (const auto& [i, j] : a.list.interior()) {
    const double sigma = 0.5 * (a.config.diameter[i] + a.config.diameter[j]);
    if ((a.config.position[i] - a.config.position[j]).norm() < sigma) touching[i] = touching[j] = 1;
  }
  Vec<D> shift = Vec<D>::Zero();
  int count = 0;
  for (int i = 0; i < a.config.size(); ++i) {
    if (!touching[i]) continue;
    shift += b.config.position[i] - a.config.position[i];
    ++count;
  }
  EXPECT_GT(count, a.config.size() / 2);
  shift /= count;
  double worst = 0.0;
  for (int i = 0; i < a.config.size(); ++i) {
    if (touching[i]) {
      worst = std::max(worst, (b.config.position[i] - a.config.position[i] - shift).norm());
    }
  }
  return worst;
}

// Shears two copies of `packing` by `steps` strain steps of `step`, relaxing one with params_a
// and ws_a, the other with params_b and ws_b, to kTightForceTol: both must converge at every
// step and stay within same_minimum_tol of each other.
template <int D>
void shear_side_by_side(const Configuration<D>& packing, int steps, double step,
                        const NewtonParams& params_a, NewtonWorkspace<D>& ws_a,
                        const NewtonParams& params_b, NewtonWorkspace<D>& ws_b,
                        double same_minimum_tol) {
  System<D> a = system_of(packing);
  System<D> b = system_of(packing);
  for (int k = 1; k <= steps; ++k) {
    a.config.shear_affine(step, k * step);
    b.config.shear_affine(step, k * step);
    a.note_moved(step * a.config.box.lengths()[1]);
    b.note_moved(step * b.config.box.lengths()[1]);
    const RelaxResult ra = newton_relax(a, params_a, kTightForceTol, 1000000, &ws_a);
    const RelaxResult rb = newton_relax(b, params_b, kTightForceTol, 1000000, &ws_b);
    ASSERT_TRUE(ra.converged) << "step " << k << ": " << ra.reason;
    ASSERT_TRUE(rb.converged) << "step " << k << ": " << rb.reason;
    ASSERT_LT(rb.max_force, kTightForceTol);
    ASSERT_LT(largest_difference(a, b), same_minimum_tol) << "step " << k;
  }
}

// A workspace kept from the relaxation of a packing serves the next strain step as the
// preconditioner of PCG (no new factorisation), and finds the minimum a fresh workspace finds.
// After reset() the path is the fresh one, bit for bit.
TYPED_TEST(Newton, KeptWorkspaceFindsTheMinimumAFreshOneFinds) {
  constexpr int D = TypeParam::value;
  const Configuration<D> packing = jammed<D>(9);
  NewtonWorkspace<D> kept;
  System<D> first = system_of(packing);
  // Away from the minimum FIRE's 1e-9 relative, so that Newton factorises H at least once.
  first.config.shear_affine(1e-4, 1e-4);
  ASSERT_TRUE(newton_relax(first, NewtonParams{}, kTightForceTol, 1000000, &kept).converged);
  ASSERT_GE(kept.factorizations, 1);
  const long long factorizations = kept.factorizations;

  Configuration<D> next = first.config;
  next.shear_affine(1e-4, next.box.strain() + 1e-4);  // the next strain step
  System<D> by_kept = system_of(next);
  System<D> by_fresh = system_of(next);
  const RelaxResult rk = newton_relax(by_kept, NewtonParams{}, kTightForceTol, 1000000, &kept);
  const RelaxResult rf = newton_relax(by_fresh, NewtonParams{}, kTightForceTol, 1000000);
  ASSERT_TRUE(rk.converged) << rk.reason;
  ASSERT_TRUE(rf.converged) << rf.reason;
  EXPECT_NE(rk.reason.find("newton converged"), std::string::npos) << rk.reason;
  EXPECT_EQ(kept.factorizations, factorizations) << "the kept factorisation should do";
  EXPECT_GT(kept.pcg_solves, 0);
  const double e_kept = by_kept.evaluate_sums().energy;
  const double e_fresh = by_fresh.evaluate_sums().energy;
  EXPECT_NEAR(e_kept, e_fresh, kSameEnergyTol * e_fresh);
  EXPECT_LT(largest_difference(by_fresh, by_kept), kSamePositionTol);
  this->RecordProperty("pcg_iterations", std::to_string(kept.pcg_iterations));

  kept.reset();
  System<D> after_reset = system_of(next);
  System<D> fresh_again = system_of(next);
  newton_relax(after_reset, NewtonParams{}, kTightForceTol, 1000000, &kept);
  newton_relax(fresh_again, NewtonParams{}, kTightForceTol, 1000000);
  ASSERT_EQ(after_reset.config.position.size(), fresh_again.config.position.size());
  EXPECT_EQ(std::memcmp(after_reset.config.position.data(), fresh_again.config.position.data(),
                        sizeof(Vec<D>) * fresh_again.config.position.size()),
            0);
}

// Strain steps with one kept workspace, with and without the low-rank correction of its
// factorisation: the same minima, and with the correction the contacts made and broken cost
// columns (one solve each) instead of PCG iterations and refactorisations.
TYPED_TEST(Newton, CorrectedFactorisationServesAcrossContactChanges) {
  constexpr int D = TypeParam::value;
  // N = 64, 20 steps of 1e-3: contacts are made and broken from step 7 (3D) and 11 (2D) on,
  // and one plastic event (step 12 in 3D, 18 in 2D), after which both land in one minimum.
  constexpr int kCorrectionN = 64;
  constexpr int kSteps = 20;
  constexpr double kStep = 1e-3;
  // Minima found to kTightForceTol agree to ~ f_tol / lambda_min; lambda_min >~ 1e-5 K at
  // N = 64, p~ = 0.05: 1e-6 D_s, and 1e-5 leaves a factor 10.
  constexpr double kSameMinimumTol = 1e-5;
  const Configuration<D> packing = testing::jammed<D>(kCorrectionN, kPTilde, 3);
  NewtonParams plain;
  plain.max_corrections = 0;
  NewtonParams corrected;
  ASSERT_GT(corrected.max_corrections, 0);
  // At N = 64 a factorisation costs ~10 solves, below the default cost ratio: force it.
  corrected.correction_cost_ratio = 0.0;
  NewtonWorkspace<D> ws_plain;
  NewtonWorkspace<D> ws_corrected;
  ASSERT_NO_FATAL_FAILURE(shear_side_by_side(packing, kSteps, kStep, plain, ws_plain, corrected,
                                             ws_corrected, kSameMinimumTol));
  EXPECT_EQ(ws_plain.correction_columns, 0);
  EXPECT_GT(ws_corrected.correction_columns, 0) << "no contact changed: the test tests nothing";
  EXPECT_LE(ws_corrected.factorizations, ws_plain.factorizations);
  EXPECT_LT(ws_corrected.pcg_iterations + ws_corrected.correction_columns +
                ws_corrected.factorizations * (kCorrectionN * D),
            ws_plain.pcg_iterations + ws_plain.factorizations * (kCorrectionN * D))
      << "solves, counting a factorisation as one solve per unknown";
  this->RecordProperty("pcg_iterations_plain", std::to_string(ws_plain.pcg_iterations));
  this->RecordProperty("pcg_iterations_corrected", std::to_string(ws_corrected.pcg_iterations));
  this->RecordProperty("factorizations_plain", std::to_string(ws_plain.factorizations));
  this->RecordProperty("factorizations_corrected", std::to_string(ws_corrected.factorizations));
  this->RecordProperty("correction_columns", std::to_string(ws_corrected.correction_columns));
}

// Where more contacts differ from the factorised H than max_corrections columns allow, H is
// refactorised without a column solved first (each would be lost with the refactorisation).
TYPED_TEST(Newton, TooManyContactChangesCostNoColumn) {
  constexpr int D = TypeParam::value;
  const Configuration<D> packing = testing::jammed<D>(64, kPTilde, 3);
  NewtonParams params;
  params.max_corrections = 1;
  params.correction_cost_ratio = 0.0;  // a factorisation at N = 64 is cheap: force the correction
  params.burst_fallback = false;       // the refactorisation path (the other: the test below)
  NewtonWorkspace<D> ws;
  System<D> first = system_of(packing);
  first.config.shear_affine(1e-4, 1e-4);  // away from FIRE's minimum, so that H is factorised
  ASSERT_TRUE(newton_relax(first, params, kTightForceTol, 1000000, &ws).converged);
  ASSERT_TRUE(ws.factored);
  const auto factorised = ws.factor_keys;
  const long long factorizations = ws.factorizations;
  const long long columns = ws.correction_columns;

  // A strain step of 3e-2 makes and breaks several contacts; one Newton step of it.
  Configuration<D> next = first.config;
  next.shear_affine(3e-2, next.box.strain() + 3e-2);
  System<D> strained = system_of(next);
  newton_relax(strained, params, kTightForceTol, 1, &ws);
  const auto& now = ws.hessian.keys();
  std::vector<typename ContactHessian<D>::Key> differ;
  std::set_symmetric_difference(factorised.begin(), factorised.end(), now.begin(), now.end(),
                                std::back_inserter(differ));
  ASSERT_GE(differ.size(), 2u) << "each differing contact needs a column: the test tests nothing";
  EXPECT_EQ(ws.factorizations, factorizations + 1);
  EXPECT_EQ(ws.correction_columns, columns) << "columns solved for and then discarded";
}

// Strain steps with and without chord steps (the H of the previous step's start reused near
// the minimum): the same minima, and the chord steps replace assemblies of H.
TYPED_TEST(Newton, ChordStepsReachTheSameMinima) {
  constexpr int D = TypeParam::value;
  constexpr int kSteps = 10;
  constexpr double kStep = 1e-4;
  // As in CorrectedFactorisationServesAcrossContactChanges: minima to kTightForceTol agree to
  // ~ f_tol / lambda_min ~ 1e-6 D_s here.
  constexpr double kSameMinimumTol = 1e-5;
  const Configuration<D> packing = testing::jammed<D>(kN, kPTilde, 4);
  NewtonParams plain;
  plain.chord_ratio = 0.0;
  const NewtonParams chord;
  ASSERT_GT(chord.chord_ratio, 0.0);
  NewtonWorkspace<D> ws_plain;
  NewtonWorkspace<D> ws_chord;
  ASSERT_NO_FATAL_FAILURE(shear_side_by_side(packing, kSteps, kStep, plain, ws_plain, chord,
                                             ws_chord, kSameMinimumTol));
  EXPECT_EQ(ws_plain.chord_steps, 0);
  EXPECT_GT(ws_chord.chord_steps, 0) << "no chord step was taken: the test tests nothing";
  // Each step without a chord assembles H once; the chord run must not assemble more often.
  EXPECT_LE(ws_chord.newton_steps - ws_chord.chord_steps, ws_plain.newton_steps);
  this->RecordProperty("newton_steps_plain", std::to_string(ws_plain.newton_steps));
  this->RecordProperty("newton_steps_chord", std::to_string(ws_chord.newton_steps));
  this->RecordProperty("chord_steps", std::to_string(ws_chord.chord_steps));
}

TYPED_TEST(Newton, FallsBackToFireFarFromEquilibrium) {
  constexpr int D = TypeParam::value;
  // A random placement with deep overlaps: Newton's region of validity is far away.
  System<D> s = system_of(random_placement<D>(kN, 1.4, D == 2 ? 0.9 : 0.7, 5));
  NewtonParams params;
  params.newton_below = kPTilde;  // FIRE while the largest force exceeds p
  const RelaxResult r = newton_relax(s, params, kTightForceTol, 1000000);
  ASSERT_TRUE(r.converged) << r.reason;
  EXPECT_LT(r.max_force, kTightForceTol);
  EXPECT_NE(r.reason.find("far from equilibrium: FIRE"), std::string::npos) << r.reason;
  // Without the FIRE phase Newton must still converge (through its own fallbacks if needed).
  System<D> t = system_of(random_placement<D>(kN, 1.4, D == 2 ? 0.9 : 0.7, 5));
  const RelaxResult r2 = newton_relax(t, NewtonParams{}, kTightForceTol, 1000000);
  ASSERT_TRUE(r2.converged) << r2.reason;
  EXPECT_LT(r2.max_force, kTightForceTol);
  this->RecordProperty("reason_far", r.reason);
  this->RecordProperty("reason_direct", r2.reason);
}

// Far from equilibrium where factorisations are expensive, L-BFGS (not FIRE) takes the largest
// force down before Newton: from the same perturbed packing both paths reach the minimum FIRE
// alone finds, and the hand-over follows the factorisation's cost as documented.
TYPED_TEST(Newton, CrossesFarFromEquilibriumByLbfgsWhereFactorisationsCost) {
  constexpr int D = TypeParam::value;
  const Configuration<D> packing = jammed<D>(9);
  // As in FindsTheMinimumFireFinds: 1e-3 D_s per coordinate stays in the packing's basin, and
  // gives forces of ~1e-3 K D_s, above the newton_below of 1e-4 below, so the far path runs.
  const Configuration<D> start = testing::perturbed(packing, 1e-3, 3);
  NewtonParams expensive;
  expensive.newton_below = 1e-4;
  expensive.cheap_factorisation_ratio = 0.0;  // every factorisation counts as expensive
  NewtonParams cheap = expensive;
  cheap.cheap_factorisation_ratio = std::numeric_limits<double>::infinity();
  NewtonParams off = expensive;
  off.lbfgs_far = false;

  System<D> by_fire = system_of(start);
  ASSERT_TRUE(fire_relax(by_fire, FireParams{}, kTightForceTol, 1000000).converged);
  System<D> by_lbfgs = system_of(start);
  System<D> by_cheap = system_of(start);
  System<D> by_off = system_of(start);
  ASSERT_GT(by_lbfgs.evaluate_forces(), expensive.newton_below) << "the far path would not run";
  const RelaxResult rl = newton_relax(by_lbfgs, expensive, kTightForceTol, 1000000);
  const RelaxResult rc = newton_relax(by_cheap, cheap, kTightForceTol, 1000000);
  const RelaxResult ro = newton_relax(by_off, off, kTightForceTol, 1000000);
  for (const RelaxResult* r : {&rl, &rc, &ro}) {
    ASSERT_TRUE(r->converged) << r->reason;
    EXPECT_LT(r->max_force, kTightForceTol);
  }
  EXPECT_EQ(rl.reason.rfind("far from equilibrium: L-BFGS to ", 0), 0u) << rl.reason;
  EXPECT_EQ(rc.reason.rfind("far from equilibrium: FIRE to ", 0), 0u) << rc.reason;
  EXPECT_EQ(ro.reason.rfind("far from equilibrium: FIRE to ", 0), 0u) << ro.reason;
  EXPECT_NE(rl.reason.find("newton converged"), std::string::npos) << rl.reason;
  EXPECT_LT(largest_difference(by_fire, by_lbfgs), kSamePositionTol);
  EXPECT_LT(largest_difference(by_fire, by_cheap), kSamePositionTol);
  this->RecordProperty("reason_lbfgs", rl.reason);
  this->RecordProperty("reason_fire", rc.reason);
}

// A burst of contact changes since the kept factorisation, at a relaxation's first step: the
// fallback takes over without a factorisation, and the relaxation reaches the minimum the
// refactorising path reaches.
TYPED_TEST(Newton, BurstOfContactChangesFallsBackWithoutAFactorisation) {
  constexpr int D = TypeParam::value;
  // As in CorrectedFactorisationServesAcrossContactChanges: minima to kTightForceTol agree to
  // ~ f_tol / lambda_min here.
  constexpr double kSameMinimumTol = 1e-5;
  NewtonParams params;
  params.correction_cost_ratio = 0.0;  // the correction at N = 32 too
  params.max_corrections = 2;          // a few contacts changed make a burst here
  NewtonParams without = params;
  without.burst_fallback = false;
  const Configuration<D> packing = jammed<D>(9);
  NewtonWorkspace<D> ws_burst;
  NewtonWorkspace<D> ws_without;
  System<D> a = system_of(packing);
  System<D> b = system_of(packing);
  // A first strain step leaves both workspaces with a factorisation and an empty correction.
  for (System<D>* s : {&a, &b}) {
    s->config.shear_affine(1e-4, 1e-4);
    s->note_moved(1e-4 * s->config.box.lengths()[1]);
  }
  ASSERT_TRUE(newton_relax(a, params, kTightForceTol, 1000000, &ws_burst).converged);
  ASSERT_TRUE(newton_relax(b, without, kTightForceTol, 1000000, &ws_without).converged);
  ASSERT_EQ(ws_burst.correction.size(), 0);
  // A large strain step makes and breaks contacts at once.
  constexpr double kLargeStep = 5e-2;
  for (System<D>* s : {&a, &b}) {
    s->config.shear_affine(kLargeStep, 1e-4 + kLargeStep);
    s->note_moved(kLargeStep * s->config.box.lengths()[1]);
  }
  const long long factorizations = ws_burst.factorizations;
  const RelaxResult ra = newton_relax(a, params, kTightForceTol, 1000000, &ws_burst);
  const RelaxResult rb = newton_relax(b, without, kTightForceTol, 1000000, &ws_without);
  ASSERT_TRUE(ra.converged) << ra.reason;
  ASSERT_TRUE(rb.converged) << rb.reason;
  ASSERT_EQ(ra.reason.rfind("fell back to L-BFGS (a burst of contact changes at newton step 1", 0),
            0u)
      << "no burst: the test tests nothing (" << ra.reason << ")";
  EXPECT_EQ(rb.reason.find("burst"), std::string::npos) << rb.reason;
  EXPECT_GT(ws_burst.factorizations, factorizations);  // Newton resumed after the fallback
  EXPECT_LT(ra.max_force, kTightForceTol);
  EXPECT_LT(largest_difference(a, b), kSameMinimumTol);
  this->RecordProperty("reason_burst", ra.reason);
  this->RecordProperty("reason_without", rb.reason);
}

// ---------------------------------------------------------------------------------------------
// The shear protocol with relax.method = "newton".

// Slack on |p~ / target - 1| < pressure_tol: the band check and the row compute p in a
// different order (a few ulps).
constexpr double kPressureBandSlack = 1e-14;

io::SceneSpec shear_scene(int dimension, int n, double p_tilde, double d_gamma, double gamma_max,
                          const std::string& method, const std::string& extra) {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer,
                "dimension = %d\nN = %d\np_tilde = %.17g\nseed = 7\nd_gamma = %.17g\n"
                "gamma_max = %.17g\n",
                dimension, n, p_tilde, d_gamma, gamma_max);
  std::string text = buffer;
  text +=
      "record = [\"shear_strain\", \"stress_tensor\", \"pressure\", \"p_tilde\", "
      "\"stress_ratio\", \"potential_energy\", \"relax_iterations\", \"force_evaluations\", "
      "\"max_force\", \"contact_number\", \"rattlers\", \"contacts_made\", "
      "\"contacts_broken\"]\n";
  text += extra;
  return io::parse_scene(text, {"relax.method=" + method}, "<newton test>");
}

// Every row converged: finite, p~ in the band, the largest force below tolerance.
void check_converged_rows(const io::SceneSpec& spec, const io::MemorySink& sink) {
  const std::size_t c_pt = column(spec, schema::kPressureTilde);
  const std::size_t c_f = column(spec, schema::kMaxForce);
  const double p_target = spec.p_tilde * spec.particles.stiffness;
  ASSERT_EQ(sink.rows.size(), static_cast<std::size_t>(spec.n_steps() + 1));
  for (std::size_t k = 0; k < sink.rows.size(); ++k) {
    const auto& row = sink.rows[k];
    for (double v : row) ASSERT_TRUE(std::isfinite(v)) << "step " << k;
    EXPECT_LT(std::abs(row[c_pt] / spec.p_tilde - 1.0),
              spec.relax.pressure_tol + kPressureBandSlack)
        << "step " << k;
    EXPECT_LT(row[c_f], spec.relax.force_tol * p_target) << "step " << k;
    if (::testing::Test::HasFailure()) return;
  }
}

double mean_evaluations(const io::SceneSpec& spec, const io::MemorySink& sink) {
  const std::size_t c_e = column(spec, schema::kForceEvaluations);
  double sum = 0.0;
  for (std::size_t k = 1; k < sink.rows.size(); ++k) sum += sink.rows[k][c_e];
  return sum / static_cast<double>(sink.rows.size() - 1);
}

struct ShearCase {
  int dimension;
  int n;
  double p_tilde;
};

void PrintTo(const ShearCase& c, std::ostream* os) {
  *os << c.dimension << "D N=" << c.n << " p~=" << c.p_tilde;
}

class NewtonShear : public ::testing::TestWithParam<ShearCase> {};

TEST_P(NewtonShear, ConvergesEveryStepWithPressureHeld) {
  const ShearCase sc = GetParam();
  // Preparation with Newton as well (FIRE compresses, Newton finishes).
  const io::SceneSpec spec = shear_scene(sc.dimension, sc.n, sc.p_tilde, 1e-3, 0.2, "newton",
                                         "[prepare]\nmethod = \"newton\"\n");
  ASSERT_EQ(spec.prepare.method, io::RelaxMethod::kNewton);
  ASSERT_EQ(spec.relax.method, io::RelaxMethod::kNewton);
  io::MemorySink sink;
  const io::RunSummary summary = run_scene(spec, spec.seed, sink);
  EXPECT_TRUE(summary.converged_everywhere) << summary.first_failure;
  EXPECT_EQ(summary.unconverged_steps, 0);
  EXPECT_EQ(summary.steps_done, spec.n_steps());
  check_converged_rows(spec, sink);
  RecordProperty("evaluations_per_step", std::to_string(mean_evaluations(spec, sink)));
}

INSTANTIATE_TEST_SUITE_P(Shear, NewtonShear,
                         ::testing::Values(ShearCase{2, 64, 0.05}, ShearCase{2, 64, 1e-3},
                                           ShearCase{3, 32, 0.05}),
                         [](const auto& tp) {
                           return std::to_string(tp.param.dimension) + "d_p" +
                                  (tp.param.p_tilde < 0.01 ? "1em3" : "0p05");
                         });

// mu(gamma) of Newton and FIRE runs agree until the first plastic event (the first drop of mu in
// either run). Both at force_tol 1e-9 and pressure_tol 1e-7: two states of one minimum branch
// then differ in mu by ~ force_tol (the residual forces) plus |d mu / d ln p| 1e-7 (the pressure
// band; d mu / d ln p = O(1)), ~1e-7; 1e-6 leaves a factor 10 and is far below the mean mu step
// (~1e-3 per d_gamma = 1e-3).
constexpr double kSameBranchMuTol = 1e-6;

TEST(NewtonShearAgreement, MuMatchesFireBeforeTheFirstPlasticEvent) {
  const std::string tight = "[relax]\nforce_tol = 1e-9\npressure_tol = 1e-7\n";
  const io::SceneSpec newton = shear_scene(2, 64, 0.05, 1e-3, 0.03, "newton", tight);
  const io::SceneSpec fire = shear_scene(2, 64, 0.05, 1e-3, 0.03, "fire", tight);
  // Both from the same prepared packing (preparation from a random placement takes another path
  // with Newton, so it may find another packing): FIRE's state at step 0.
  io::MemorySink by_fire;
  const io::RunSummary sf = run_scene(fire, fire.seed, by_fire);
  ASSERT_FALSE(by_fire.checkpoints.empty());
  ASSERT_EQ(by_fire.checkpoints.front().step, 0);
  io::MemorySink by_newton;
  const io::RunSummary sn = run_scene(newton, newton.seed, by_newton, &by_fire.checkpoints.front());
  by_newton.rows.insert(by_newton.rows.begin(), by_fire.rows.front());
  ASSERT_TRUE(sn.converged_everywhere) << sn.first_failure;
  ASSERT_TRUE(sf.converged_everywhere) << sf.first_failure;
  check_converged_rows(newton, by_newton);
  const std::size_t c_mu = column(newton, schema::kStressRatio);
  ASSERT_EQ(by_newton.rows.size(), by_fire.rows.size());
  std::size_t compared = 0;
  double worst = 0.0;
  for (std::size_t k = 0; k < by_fire.rows.size(); ++k) {
    if (k > 0 && (by_fire.rows[k][c_mu] < by_fire.rows[k - 1][c_mu] ||
                  by_newton.rows[k][c_mu] < by_newton.rows[k - 1][c_mu])) {
      break;
    }
    worst = std::max(worst, std::abs(by_newton.rows[k][c_mu] - by_fire.rows[k][c_mu]));
    ++compared;
  }
  EXPECT_GE(compared, 3u);
  EXPECT_LT(worst, kSameBranchMuTol) << "over the first " << compared << " states";
  RecordProperty("steps_compared", std::to_string(compared));
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", worst);
  RecordProperty("max_abs_d_mu", text);
  RecordProperty("newton_evaluations_per_step",
                 std::to_string(mean_evaluations(newton, by_newton)));
  RecordProperty("fire_evaluations_per_step", std::to_string(mean_evaluations(fire, by_fire)));
}

TEST(NewtonShearReproducibility, SameRunSameBits) {
  const io::SceneSpec spec = shear_scene(2, 64, 0.05, 1e-3, 0.1, "newton", "");
  io::MemorySink first;
  io::MemorySink second;
  run_scene(spec, spec.seed, first);
  run_scene(spec, spec.seed, second);
  ASSERT_EQ(first.rows.size(), second.rows.size());
  for (std::size_t k = 0; k < first.rows.size(); ++k) {
    EXPECT_TRUE(same_bits(first.rows[k], second.rows[k])) << "step " << k;
  }
  ASSERT_EQ(first.checkpoints.size(), second.checkpoints.size());
  for (std::size_t k = 0; k < first.checkpoints.size(); ++k) {
    EXPECT_TRUE(same_bits(first.checkpoints[k].position, second.checkpoints[k].position));
  }
}

class NewtonResume : public ::testing::TestWithParam<int> {};

TEST_P(NewtonResume, ContinuesBitForBit) {
  const int dimension = GetParam();
  const io::SceneSpec spec =
      shear_scene(dimension, 32, 0.05, 1e-3, 0.2, "newton", "[output]\nflush_every = 50\n");
  io::MemorySink full;
  run_scene(spec, spec.seed, full);
  const io::ResumeState* checkpoint = nullptr;
  for (const auto& c : full.checkpoints) {
    if (c.step == 99) checkpoint = &c;
  }
  ASSERT_NE(checkpoint, nullptr);
  io::MemorySink resumed;
  run_scene(spec, spec.seed, resumed, checkpoint);
  ASSERT_EQ(resumed.rows.size(), static_cast<std::size_t>(spec.n_steps() - 99));
  for (std::size_t k = 0; k < resumed.rows.size(); ++k) {
    const std::size_t step = 100 + k;
    EXPECT_TRUE(same_bits(resumed.rows[k], full.rows[step])) << "step " << step;
    if (::testing::Test::HasFailure()) return;
  }
  EXPECT_TRUE(same_bits(resumed.checkpoints.back().position, full.checkpoints.back().position));
}

INSTANTIATE_TEST_SUITE_P(Shear, NewtonResume, ::testing::Values(2, 3),
                         [](const auto& tp) { return std::to_string(tp.param) + "d"; });

// A stop request between regular checkpoints: the run returns without a checkpoint of its own,
// and resuming from its last one (step 99) gives the rows of the run that was never stopped.
TEST(NewtonStop, ResumesFromTheLastRegularCheckpointBitForBit) {
  const io::SceneSpec spec = shear_scene(2, 32, 0.05, 1e-3, 0.2, "newton",
                                         "[output]\nflush_every = 50\nprogress_every = 1\n");
  io::MemorySink full;
  run_scene(spec, spec.seed, full);
  std::atomic<bool> stop{false};
  io::MemorySink stopped;
  const io::RunSummary s = run_scene(
      spec, spec.seed, stopped, nullptr,
      [&](const Progress& p) {
        if (p.step == 130) stop = true;
      },
      &stop);
  ASSERT_TRUE(s.interrupted);
  EXPECT_EQ(s.steps_done, 99);  // the step a resume continues from
  ASSERT_FALSE(stopped.checkpoints.empty());
  EXPECT_EQ(stopped.checkpoints.back().step, 99);  // no checkpoint at the stop
  io::MemorySink resumed;
  run_scene(spec, spec.seed, resumed, &stopped.checkpoints.back());
  ASSERT_EQ(resumed.rows.size(), static_cast<std::size_t>(spec.n_steps() - 99));
  for (std::size_t k = 0; k < resumed.rows.size(); ++k) {
    EXPECT_TRUE(same_bits(resumed.rows[k], full.rows[100 + k])) << "step " << 100 + k;
    if (::testing::Test::HasFailure()) return;
  }
}

}  // namespace
}  // namespace sim
