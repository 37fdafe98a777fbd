// Hard cases that must stay numerically stable (run_scene into a MemorySink): near isostaticity
// (p~ = 5e-5) and preparation at p~ = 1e-5, large overlaps (p~ = 0.2), the smallest and the
// largest boxes, a long run to gamma = 3 at the paper's strain step, preparation from huge
// overlaps, states with many rattlers, strain steps across several instabilities, and
// independence of the particle order and of the Lees-Edwards offset representation. Every run must
// end with finite values everywhere, the pressure in its band at every recorded step and every
// relaxation converged; a relaxation that cannot converge must be reported in the RunSummary. Sized
// for CI (also under ASan + UBSan): the whole file takes a few seconds in a Release build.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "sim/geometry/neighbor_list.h"
#include "sim/interaction/pair_loop.h"
#include "sim/io/convert.h"
#include "sim/io/event_sink.h"
#include "sim/io/scene.h"
#include "sim/io/trajectory_schema.h"
#include "sim/observe/contacts.h"
#include "sim/observe/describe.h"
#include "sim/protocol/prepare.h"
#include "sim/protocol/shear_run.h"
#include "tests/support/run_rows.h"

namespace sim {
namespace {

// Slack on |p~ / target - 1| < pressure_tol: the band check computes p = tr(W) / (d V), the row
// p = tr(W / V) / d, a few ulps apart.
constexpr double kPressureBandSlack = 1e-14;
// Z_iso and Z recomputed from the recorded N_r: a division and a few roundings.
constexpr double kContactArithmeticTol = 1e-12;

// Every observable, so that every column is checked for NaN and inf.
const std::vector<std::string> kRecordAll = {
    "record=[\"stress_tensor\",\"pressure\",\"p_tilde\",\"stress_ratio\",\"potential_energy\","
    "\"packing_fraction\",\"relax_iterations\",\"force_evaluations\",\"max_force\","
    "\"contact_number\",\"isostatic_contact_number\",\"rattlers\",\"contacts_made\","
    "\"contacts_broken\"]"};

// A scene from the required keys plus overrides ("d_gamma=1e-3", "relax.force_tol=1e-9").
io::SceneSpec make_scene(int dimension, int n, double p_tilde, std::vector<std::string> overrides,
                         bool record_all = true) {
  char text[160];
  std::snprintf(text, sizeof text, "dimension = %d\nN = %d\np_tilde = %.17g\n", dimension, n,
                p_tilde);
  if (record_all) overrides.insert(overrides.begin(), kRecordAll.begin(), kRecordAll.end());
  return io::parse_scene(text, overrides, "<hard case>");
}

struct RunResult {
  io::SceneSpec spec;
  io::MemorySink sink;
  io::RunSummary summary;
  double seconds = 0.0;

  std::vector<double> series(std::string_view name) const {
    const std::size_t c = column(spec, name);
    std::vector<double> v;
    for (const auto& row : sink.rows) v.push_back(row[c]);
    return v;
  }
};

RunResult shear(const io::SceneSpec& spec, const io::Snapshot* initial = nullptr) {
  RunResult r;
  r.spec = spec;
  const auto t0 = std::chrono::steady_clock::now();
  r.summary = run_scene(spec, spec.seed, r.sink, nullptr, {}, nullptr, initial);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ::testing::Test::RecordProperty("seconds", std::to_string(r.seconds));
  return r;
}

bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

// Everything a run emits is finite, the strains are exactly step * d_gamma, p~ is in its band and
// the largest force below tolerance at every recorded step.
void check_stable(const RunResult& r) {
  const io::SceneSpec& spec = r.spec;
  ASSERT_EQ(r.sink.rows.size(), static_cast<std::size_t>(spec.n_steps() + 1));
  ASSERT_TRUE(r.sink.finished);
  const std::size_t c_strain = column(spec, schema::kShearStrain);
  const std::size_t c_pt = column(spec, schema::kPressureTilde);
  const std::size_t c_f = column(spec, schema::kMaxForce);
  const double p_target = spec.p_tilde * spec.particles.stiffness;
  for (std::size_t k = 0; k < r.sink.rows.size(); ++k) {
    SCOPED_TRACE("step " + std::to_string(k));
    const auto& row = r.sink.rows[k];
    ASSERT_EQ(r.sink.steps[k], static_cast<std::int64_t>(k));
    ASSERT_TRUE(all_finite(row));
    EXPECT_EQ(row[c_strain], static_cast<double>(k) * spec.d_gamma);
    EXPECT_LT(std::abs(row[c_pt] / spec.p_tilde - 1.0),
              spec.relax.pressure_tol + kPressureBandSlack);
    EXPECT_LT(row[c_f], spec.relax.force_tol * p_target);
    if (::testing::Test::HasFailure()) return;
  }
  for (const auto& s : r.sink.snapshots) {
    EXPECT_TRUE(all_finite(s.position) && all_finite(s.box_lengths) && std::isfinite(s.strain) &&
                std::isfinite(s.offset))
        << "snapshot of step " << s.step;
  }
  for (const auto& c : r.sink.checkpoints) {
    EXPECT_TRUE(all_finite(c.position) && all_finite(c.box_lengths) && all_finite(c.extra) &&
                std::isfinite(c.strain))
        << "checkpoint of step " << c.step;
  }
}

void check_converged(const RunResult& r) {
  EXPECT_TRUE(r.summary.converged_everywhere) << r.summary.first_failure;
  EXPECT_EQ(r.summary.unconverged_steps, 0);
  EXPECT_TRUE(r.summary.first_failure.empty());
  EXPECT_EQ(r.summary.steps_done, r.spec.n_steps());
}

// Contact columns agree with each other at every step: N_r is a whole number in [0, N],
// Z_iso = 2 (d (N - N_r) - d + 1) / (N - N_r), N_c = Z (N - N_r) / 2 is a whole number, and
// Z >= Z_iso (a rigid packing at p > 0 is never hypostatic once rattlers are removed).
// Returns the largest N_r seen.
long long check_contact_columns(const RunResult& r) {
  const io::SceneSpec& spec = r.spec;
  const int d = spec.dimension;
  const std::vector<double> z = r.series(schema::kContactNumber);
  const std::vector<double> z_iso = r.series(schema::kIsostaticContactNumber);
  const std::vector<double> rattlers = r.series(schema::kRattlers);
  long long most = 0;
  for (std::size_t k = 0; k < z.size(); ++k) {
    SCOPED_TRACE("step " + std::to_string(k));
    const double n_r = rattlers[k];
    EXPECT_EQ(n_r, std::round(n_r));
    EXPECT_GE(n_r, 0.0);
    EXPECT_LT(n_r, spec.N);
    const double m = spec.N - n_r;
    EXPECT_NEAR(z_iso[k], 2.0 * (d * m - d + 1) / m, kContactArithmeticTol);
    const double n_c = z[k] * m / 2.0;
    EXPECT_NEAR(n_c, std::round(n_c), kContactArithmeticTol * m);
    EXPECT_GE(std::round(n_c), d * m - d + 1);  // Z >= Z_iso, counted in whole contacts
    most = std::max(most, static_cast<long long>(n_r));
    if (::testing::Test::HasFailure()) break;
  }
  return most;
}

// Overlap statistics (over touching pairs, relative to sigma_ij) of a snapshot.
struct OverlapStats {
  long long touching = 0;
  double mean = 0.0;
  double max = 0.0;
  double min_distance = 0.0;  // smallest centre distance / sigma_ij
};

template <int D>
OverlapStats overlaps_of(const io::Snapshot& s) {
  const Configuration<D> c = io::to_configuration<D>(s);
  NeighborList<D> list(*std::max_element(c.diameter.begin(), c.diameter.end()), 0.3);
  list.build(c);
  OverlapStats o;
  o.min_distance = 1.0;
  double sum = 0.0;
  for_each_touching_pair(c, list,
                         [&](std::uint32_t, std::uint32_t, const Vec<D>&, double r2, double sigma) {
                           const double delta = 1.0 - std::sqrt(r2) / sigma;
                           ++o.touching;
                           sum += delta;
                           o.max = std::max(o.max, delta);
                           o.min_distance = std::min(o.min_distance, 1.0 - delta);
                         });
  if (o.touching > 0) o.mean = sum / static_cast<double>(o.touching);
  return o;
}

OverlapStats overlaps_of(const io::Snapshot& s) {
  return s.dimension == 2 ? overlaps_of<2>(s) : overlaps_of<3>(s);
}

// The first step whose stress ratio is more than `drop` below the previous one (a plastic
// event, when `drop` exceeds every elastic change of one step); mu.size() when there is none.
std::size_t first_plastic_event(const std::vector<double>& mu, double drop) {
  for (std::size_t k = 1; k < mu.size(); ++k) {
    if (mu[k] < mu[k - 1] - drop) return k;
  }
  return mu.size();
}

// ---------------------------------------------------------------------------------------------
// Near isostaticity: soft modes, slow relaxation, overlaps ~ p~ D.

// Mean overlap / sigma over p~: for harmonic disks p = (K / (d V)) sum r delta, so
// delta_mean ~ (d V / (N_c <r>)) p~ ~ 1.2 p~ at Z = 4 in 2D; a factor 5 either way is O(p~).
constexpr double kOverlapOrderFactor = 5.0;
// The largest overlap over p~: contact forces have an exponential tail, the largest of ~100 is a
// few times the mean (measured: 3 p~); 10 p~ is still O(p~).
constexpr double kMaxOverlapFactor = 10.0;

TEST(HardCases, NearIsostaticity2d) {
  const io::SceneSpec spec = make_scene(
      2, 64, 5e-5, {"seed=4", "d_gamma=1e-4", "gamma_max=4e-3", "output.snapshot_every=10"});
  const RunResult r = shear(spec);
  check_stable(r);
  check_converged(r);
  const long long most_rattlers = check_contact_columns(r);
  RecordProperty("max_rattlers", std::to_string(most_rattlers));
  ASSERT_EQ(r.sink.snapshots.size(), 5u);
  double largest = 0.0;
  for (const auto& s : r.sink.snapshots) {
    SCOPED_TRACE("snapshot of step " + std::to_string(s.step));
    const OverlapStats o = overlaps_of(s);
    ASSERT_GT(o.touching, 0);
    EXPECT_GT(o.mean, spec.p_tilde / kOverlapOrderFactor);
    EXPECT_LT(o.mean, spec.p_tilde * kOverlapOrderFactor);
    EXPECT_LT(o.max, spec.p_tilde * kMaxOverlapFactor);
    largest = std::max(largest, o.max);
  }
  RecordProperty("max_overlap_over_p_tilde", std::to_string(largest / spec.p_tilde));
}

// Preparation at p~ = 1e-5 from the default dilute placement reaches the target: the seeds
// below used to run out of rescales, compressing by ~p~ per rescale from the residual pressure
// (~ force_tol p) that relaxations leave in unjammed packings.
struct LowPressureCase {
  int dimension;
  int n;
  std::vector<int> seeds;
};

void PrintTo(const LowPressureCase& c, std::ostream* os) { *os << c.dimension << "D N=" << c.n; }

// Contact threshold for these states, relative to p~ sigma_ij: the default 1e-3 misses weak
// real contacts at p~ = 1e-5 and N = 256 (seed 4 has one at 6.6e-4, and Z falls one contact
// short of Z_iso), while the residual overlaps left at force_tol = 1e-6 stay below 1.1e-5.
constexpr const char* kLowPressureMinOverlap = "contacts.min_overlap=1e-4";

class LowPressurePreparation : public ::testing::TestWithParam<LowPressureCase> {};

TEST_P(LowPressurePreparation, ReachesTarget) {
  const LowPressureCase c = GetParam();
  for (int seed : c.seeds) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const io::SceneSpec spec =
        make_scene(c.dimension, c.n, 1e-5,
                   {"seed=" + std::to_string(seed), "gamma_max=0", kLowPressureMinOverlap});
    const RunResult r = shear(spec);
    check_stable(r);
    check_converged(r);
    check_contact_columns(r);
  }
}

INSTANTIATE_TEST_SUITE_P(HardCases, LowPressurePreparation,
                         ::testing::Values(LowPressureCase{2, 256, {4}},
                                           LowPressureCase{3, 64, {1, 3}}),
                         [](const auto& tp) {
                           return std::to_string(tp.param.dimension) + "d_N" +
                                  std::to_string(tp.param.n);
                         });

// ---------------------------------------------------------------------------------------------
// Large overlaps: p~ = 0.2, overlaps ~ 0.2 D.

// Smallest centre distance / sigma_ij at p~ = 0.2: the largest overlaps are ~0.25 sigma; half a
// sigma would mean a grain squeezed halfway through another.
constexpr double kMinCentreDistance = 0.5;

class LargeOverlaps : public ::testing::TestWithParam<int> {};

TEST_P(LargeOverlaps, PressureHeldAndFinite) {
  const int d = GetParam();
  const io::SceneSpec spec = make_scene(d, 64, 0.2, {"seed=2", "d_gamma=1e-3", "gamma_max=0.05"});
  const RunResult r = shear(spec);
  check_stable(r);
  check_converged(r);
  check_contact_columns(r);
  for (const auto& s : r.sink.snapshots) {
    SCOPED_TRACE("snapshot of step " + std::to_string(s.step));
    const OverlapStats o = overlaps_of(s);
    EXPECT_GT(o.mean, spec.p_tilde / kOverlapOrderFactor);
    EXPECT_LT(o.mean, spec.p_tilde * kOverlapOrderFactor);
    // Centres stay well apart (measured: 0.77 sigma): nothing is pushed through a neighbour.
    EXPECT_GT(o.min_distance, kMinCentreDistance);
  }
}

INSTANTIATE_TEST_SUITE_P(HardCases, LargeOverlaps, ::testing::Values(2, 3),
                         [](const auto& tp) { return std::to_string(tp.param) + "d"; });

// ---------------------------------------------------------------------------------------------
// System sizes: the small-box pair search (N = 16 in 2D) and large boxes (cell lists).

template <int D>
bool uses_cells(const io::Snapshot& s) {
  const Configuration<D> c = io::to_configuration<D>(s);
  NeighborList<D> list(*std::max_element(c.diameter.begin(), c.diameter.end()), 0.3);
  list.build(c);
  return list.uses_cells();
}

bool uses_cells(const io::Snapshot& s) {
  return s.dimension == 2 ? uses_cells<2>(s) : uses_cells<3>(s);
}

struct SizeCase {
  int dimension;
  int n;
  double p_tilde;
  double gamma_max;  // at d_gamma = 1e-3
  bool cells;        // which pair search the box gets
  double phi_start;  // of the random placement
  int seed = 3;
};

void PrintTo(const SizeCase& c, std::ostream* os) {
  *os << c.dimension << "D N=" << c.n << " p~=" << c.p_tilde;
}

class SystemSize : public ::testing::TestWithParam<SizeCase> {};

TEST_P(SystemSize, PressureHeldAndFinite) {
  const SizeCase c = GetParam();
  char gamma_max[64];
  char phi_start[64];
  std::snprintf(gamma_max, sizeof gamma_max, "gamma_max=%.17g", c.gamma_max);
  std::snprintf(phi_start, sizeof phi_start, "prepare.phi_start=%.17g", c.phi_start);
  const io::SceneSpec spec =
      make_scene(c.dimension, c.n, c.p_tilde,
                 {"seed=" + std::to_string(c.seed), "d_gamma=1e-3", gamma_max, phi_start});
  const RunResult r = shear(spec);
  check_stable(r);
  check_converged(r);
  check_contact_columns(r);
  ASSERT_FALSE(r.sink.snapshots.empty());
  for (const auto& s : r.sink.snapshots) EXPECT_EQ(uses_cells(s), c.cells);
}

INSTANTIATE_TEST_SUITE_P(
    HardCases, SystemSize,
    // The large boxes start from placements above jamming (overlaps and all, as in
    // HugeOverlapPreparation): from the default dilute placement, compression alone takes
    // ~150,000 FIRE iterations at N = 4096 (~18 s), from phi = 0.95 ~8,000.
    // At p~ = 1e-5 the strain unjams the smallest box (seed 5, step 6): pressure control must
    // compress it back onto the target without cycling (compress, overshoot, decompress, unjam).
    ::testing::Values(SizeCase{2, 16, 0.05, 0.3, false, 0.5},
                      SizeCase{2, 16, 1e-3, 0.3, false, 0.5},
                      SizeCase{2, 16, 1e-5, 0.02, false, 0.5, 5},
                      SizeCase{2, 4096, 0.05, 0.005, true, 0.95},
                      SizeCase{3, 1024, 0.05, 0.005, true, 0.8}),
    [](const auto& tp) {
      char p[16];
      std::snprintf(p, sizeof p, "%.0e", tp.param.p_tilde);
      std::string name =
          std::to_string(tp.param.dimension) + "d_N" + std::to_string(tp.param.n) + "_p" + p;
      std::replace(name.begin(), name.end(), '-', 'm');
      return name;
    });

// ---------------------------------------------------------------------------------------------
// A long run at the paper's strain step: gamma = 3 in steps of 1e-4 (30,000 steps), N = 16.

// Unwrapped positions between rewraps (every kWrapInterval = 1000 steps, Delta gamma = 0.1)
// drift affinely by at most 0.1 L_y in x, plus non-affine motion of a few D over that strain:
// one box length beyond the primary cell on either side is ample, and a runaway is far outside.
constexpr double kPositionRangeBoxes = 1.0;
// gamma L_y less the wrapped offset is a whole number of L_x, up to the rounding of gamma L_y
// (gamma <= 3, L ~ 5: a few 1e-15 L).
constexpr double kOffsetLatticeTol = 1e-12;

TEST(HardCases, ToGammaThreeAtPaperStrainStep) {
  const io::SceneSpec spec = make_scene(2, 16, 0.05,
                                        {"seed=3", "d_gamma=1e-4", "gamma_max=3",
                                         "output.snapshot_every=500", "output.flush_every=500"},
                                        false);
  ASSERT_EQ(spec.n_steps(), 30000);
  const RunResult r = shear(spec);
  check_stable(r);
  check_converged(r);
  // Snapshots: the offset is gamma L_y wrapped into [-L_x/2, L_x/2), consistent with the strain.
  ASSERT_EQ(r.sink.snapshots.size(), 61u);
  int wraps = 0;
  for (std::size_t k = 0; k < r.sink.snapshots.size(); ++k) {
    const io::Snapshot& s = r.sink.snapshots[k];
    SCOPED_TRACE("snapshot of step " + std::to_string(s.step));
    EXPECT_EQ(s.strain, static_cast<double>(s.step) * spec.d_gamma);
    const double lx = s.box_lengths[0];
    const double ly = s.box_lengths[1];
    EXPECT_GE(s.offset, -0.5 * lx);
    EXPECT_LT(s.offset, 0.5 * lx);
    const double turns = std::round((s.strain * ly - s.offset) / lx);
    EXPECT_NEAR(s.strain * ly - s.offset, turns * lx, kOffsetLatticeTol * lx);
    if (k > 0) wraps += s.offset < r.sink.snapshots[k - 1].offset;
    for (std::size_t i = 0; i < s.position.size(); ++i) {
      const double length = s.box_lengths[i % 2];
      EXPECT_GE(s.position[i], 0.0);
      EXPECT_LT(s.position[i], length);
    }
  }
  // gamma L_y = 3 L_y in a square box: the offset wrapped three times.
  EXPECT_EQ(wraps, 3);
  // Checkpoints hold the positions unwrapped, as run: finite and near the primary cell.
  for (const auto& c : r.sink.checkpoints) {
    SCOPED_TRACE("checkpoint of step " + std::to_string(c.step));
    EXPECT_EQ(c.strain, static_cast<double>(c.step) * spec.d_gamma);
    for (std::size_t i = 0; i < c.position.size(); ++i) {
      const double length = c.box_lengths[i % 2];
      EXPECT_GT(c.position[i], -kPositionRangeBoxes * length);
      EXPECT_LT(c.position[i], (1.0 + kPositionRangeBoxes) * length);
    }
  }
  EXPECT_EQ(r.sink.checkpoints.back().strain, 3.0);
}

// ---------------------------------------------------------------------------------------------
// Preparation from random placement above jamming: huge overlaps, the box must expand.

// How far below phi_start the prepared packing must be: phi at p~ = 0.01 is ~0.86 (2D) and
// ~0.67 (3D) against 0.95 and 0.8, so the box must have grown by well over this.
constexpr double kMinExpansion = 0.05;

class HugeOverlapPreparation : public ::testing::TestWithParam<int> {};

TEST_P(HugeOverlapPreparation, ExpandsToTargetAndShears) {
  const int d = GetParam();
  const double phi_start = d == 2 ? 0.95 : 0.8;
  const io::SceneSpec spec =
      make_scene(d, 64, 0.01,
                 {"seed=5", "d_gamma=1e-3", "gamma_max=0.02",
                  std::string("prepare.phi_start=") + (d == 2 ? "0.95" : "0.8")});
  ASSERT_EQ(spec.prepare.phi_start, phi_start);
  const RunResult r = shear(spec);
  check_stable(r);
  check_converged(r);
  check_contact_columns(r);
  // The placement was far above jamming (phi_J ~ 0.84 in 2D, 0.64 in 3D): the box grew.
  const std::vector<double> phi = r.series(schema::kPackingFraction);
  EXPECT_LT(phi[0], phi_start - kMinExpansion);
  RecordProperty("prepared_packing_fraction", std::to_string(phi[0]));
  ASSERT_FALSE(r.sink.snapshots.empty());
  const OverlapStats o = overlaps_of(r.sink.snapshots.front());
  EXPECT_LT(o.max, spec.p_tilde * kMaxOverlapFactor);
}

INSTANTIATE_TEST_SUITE_P(HardCases, HugeOverlapPreparation, ::testing::Values(2, 3),
                         [](const auto& tp) { return std::to_string(tp.param) + "d"; });

// ---------------------------------------------------------------------------------------------
// States with many rattlers: p~ = 1e-5, N = 64. The recorded N_r, Z and Z_iso agree with each
// other and with a static recount (describe()) of the snapshots.

struct RattlerCase {
  int dimension;
  int n;
  double p_tilde;
  int seeds;  // runs with seeds 1, 2, ...
};

void PrintTo(const RattlerCase& c, std::ostream* os) {
  *os << c.dimension << "D N=" << c.n << " p~=" << c.p_tilde;
}

class Rattlers : public ::testing::TestWithParam<RattlerCase> {};

template <int D>
ContactStats static_count(const io::Snapshot& s, const io::SceneSpec& spec) {
  const StateDescription<D> desc =
      describe(io::to_configuration<D>(s), spec.particles.stiffness, spec.contacts.min_overlap);
  ContactStats c;
  c.contacts = desc.contacts;
  c.rattlers = desc.rattlers;
  c.contact_number = desc.contact_number;
  c.isostatic_contact_number = desc.isostatic_contact_number;
  return c;
}

// The largest N_r over the runs must be at least this (measured: 4 of 64 in 2D, 5 in 3D): the case
// really has several rattlers, not one or none.
constexpr long long kMinRattlers = 3;

TEST_P(Rattlers, CountsConsistent) {
  const RattlerCase c = GetParam();
  long long most = 0;
  for (int seed = 1; seed <= c.seeds; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const io::SceneSpec spec = make_scene(c.dimension, c.n, c.p_tilde,
                                          {"seed=" + std::to_string(seed), "d_gamma=1e-4",
                                           "gamma_max=6e-4", "output.snapshot_every=3"});
    const RunResult r = shear(spec);
    check_stable(r);
    check_converged(r);
    most = std::max(most, check_contact_columns(r));
    const std::vector<double> z = r.series(schema::kContactNumber);
    const std::vector<double> z_iso = r.series(schema::kIsostaticContactNumber);
    const std::vector<double> rattlers = r.series(schema::kRattlers);
    ASSERT_EQ(r.sink.snapshots.size(), 3u);
    for (const auto& s : r.sink.snapshots) {
      // describe() sets the contact threshold from the state's own p~, the run from the target:
      // both are 1e-3 of a typical overlap, and p~ agrees to 0.5%, far from any real contact.
      const auto k = static_cast<std::size_t>(s.step);
      const ContactStats st =
          c.dimension == 2 ? static_count<2>(s, spec) : static_count<3>(s, spec);
      EXPECT_EQ(static_cast<double>(st.rattlers), rattlers[k]) << "step " << k;
      EXPECT_NEAR(st.contact_number, z[k], kContactArithmeticTol) << "step " << k;
      EXPECT_NEAR(st.isostatic_contact_number, z_iso[k], kContactArithmeticTol) << "step " << k;
    }
  }
  RecordProperty("max_rattlers", std::to_string(most));
  EXPECT_GE(most, kMinRattlers);
}

INSTANTIATE_TEST_SUITE_P(HardCases, Rattlers,
                         ::testing::Values(RattlerCase{2, 64, 1e-5, 3},
                                           RattlerCase{3, 64, 1e-5, 2}),
                         [](const auto& tp) { return std::to_string(tp.param.dimension) + "d"; });

// ---------------------------------------------------------------------------------------------
// Strain steps across several instabilities at once.

struct StepCase {
  int dimension;
  double p_tilde;
  double d_gamma;
  double gamma_max;
};

void PrintTo(const StepCase& c, std::ostream* os) {
  *os << c.dimension << "D p~=" << c.p_tilde << " d_gamma=" << c.d_gamma;
}

class LargeStrainStep : public ::testing::TestWithParam<StepCase> {};

TEST_P(LargeStrainStep, ConvergesWithPressureHeld) {
  const StepCase c = GetParam();
  char d_gamma[64];
  char gamma_max[64];
  std::snprintf(d_gamma, sizeof d_gamma, "d_gamma=%.17g", c.d_gamma);
  std::snprintf(gamma_max, sizeof gamma_max, "gamma_max=%.17g", c.gamma_max);
  const io::SceneSpec spec = make_scene(c.dimension, 64, c.p_tilde, {"seed=6", d_gamma, gamma_max});
  const RunResult r = shear(spec);
  check_stable(r);
  check_converged(r);
  check_contact_columns(r);
  // Every step rearranges the packing (the elastic range of N = 64 is ~1e-3 or less): contacts
  // change at every step, and mu drops at some.
  const std::vector<double> made = r.series(schema::kContactsMade);
  const std::vector<double> broken = r.series(schema::kContactsBroken);
  for (std::size_t k = 1; k < made.size(); ++k) {
    EXPECT_GT(made[k] + broken[k], 0.0) << "step " << k;
  }
  const std::vector<double> mu = r.series(schema::kStressRatio);
  int drops = 0;
  for (std::size_t k = 1; k < mu.size(); ++k) drops += mu[k] < mu[k - 1];
  EXPECT_GT(drops, 0);
}

INSTANTIATE_TEST_SUITE_P(HardCases, LargeStrainStep,
                         ::testing::Values(StepCase{2, 0.01, 0.02, 0.4},
                                           StepCase{2, 0.01, 0.05, 0.5},
                                           StepCase{2, 1e-4, 0.05, 0.5},
                                           StepCase{3, 0.01, 0.05, 0.5}),
                         [](const auto& tp) {
                           return std::to_string(tp.param.dimension) + "d_p" +
                                  (tp.param.p_tilde < 1e-3 ? "1em4" : "1em2") + "_step" +
                                  (tp.param.d_gamma < 0.03 ? "2em2" : "5em2");
                         });

// ---------------------------------------------------------------------------------------------
// A relaxation that cannot converge is reported, not silent.

TEST(HardCases, NonConvergenceIsReported) {
  // Three FIRE iterations cannot relax anything.
  {
    const io::SceneSpec spec = make_scene(
        2, 32, 0.01, {"seed=1", "d_gamma=1e-3", "gamma_max=0.005", "relax.max_iterations=3"});
    const RunResult r = shear(spec);
    EXPECT_FALSE(r.summary.converged_everywhere);
    EXPECT_EQ(r.summary.unconverged_steps, spec.n_steps() + 1);
    EXPECT_EQ(r.summary.first_failure.rfind("step 0: ", 0), 0u) << r.summary.first_failure;
    EXPECT_NE(r.summary.first_failure.find("iteration limit"), std::string::npos)
        << r.summary.first_failure;
    EXPECT_EQ(r.summary.steps_done, spec.n_steps());
    for (const auto& row : r.sink.rows) EXPECT_TRUE(all_finite(row));
  }
  // A pressure band no Newton step reaches in one rescale.
  {
    const io::SceneSpec spec =
        make_scene(2, 32, 0.01,
                   {"seed=1", "d_gamma=1e-3", "gamma_max=0.005", "relax.pressure_tol=1e-15",
                    "relax.max_rescales=1", "prepare.max_rescales=1"});
    const RunResult r = shear(spec);
    EXPECT_FALSE(r.summary.converged_everywhere);
    EXPECT_GT(r.summary.unconverged_steps, 0);
    EXPECT_NE(r.summary.first_failure.find("rescale limit"), std::string::npos)
        << r.summary.first_failure;
    for (const auto& row : r.sink.rows) EXPECT_TRUE(all_finite(row));
  }
}

// ---------------------------------------------------------------------------------------------
// Independence of the particle order and of the offset representation. Both runs start from one
// prepared configuration (passed to run_scene as its initial state) and are compared step by step
// while the packing follows one branch: up to the first plastic event (a stress drop, see
// kPlasticDrop) in either run. Contacts may open and close on the branch (the state stays
// continuous in the strain), and mu may fall gently (states with a negative shear modulus are
// common at low p~ and small N); after the event the runs may take different branches at any
// tolerance (NUMERICS.md), so only ensembles compare.

// Tight tolerances for the compared runs, so that the comparison tests the code, not the
// tolerance: forces relative to p D_s^(d-1), and |p / p_target - 1|.
const std::vector<std::string> kTightRelax = {"relax.force_tol=1e-10", "relax.pressure_tol=1e-9"};
// |d mu| between two states relaxed into one minimum from different round-off: the residual
// force (1e-10 p D) displaces them by ~ f / lambda_min and moves mu by a few times that ratio;
// p agrees to 1e-9. Measured: up to 6e-11. 1e-8 leaves a factor 100 and is far below the change
// of mu in one step (~1e-4) or in a plastic event (>~ 1e-3).
constexpr double kSameBranchMuTol = 1e-8;
// A plastic event: mu drops by more than this in one step. Elastic changes per step are at most
// 3e-4 at the steps used (measured), stress drops of N = 64 packings 1e-3 to 1e-1; a smaller
// drop the criterion misses is compared through, so both runs must take it alike.
constexpr double kPlasticDrop = 1e-3;
// At least this many compared steps, or the case is vacuous (for OffsetRepresentation it also
// takes the wrapped offset across L_x / 2, at step 3).
constexpr std::size_t kMinComparedSteps = 5;
// Steps of each compared run.
constexpr int kComparedRunSteps = 10;

// A relaxed state at strain `strain`: the last snapshot of a run that shears the prepared state
// there in one step (the step-0 snapshot when strain = 0), at the default tolerances.
io::Snapshot relaxed_state(int dimension, int n, double p_tilde, std::uint64_t seed,
                           double strain) {
  std::vector<std::string> o = {"seed=" + std::to_string(seed)};
  char text[64];
  std::snprintf(text, sizeof text, "gamma_max=%.17g", strain);
  o.push_back(text);
  if (strain > 0.0) {
    std::snprintf(text, sizeof text, "d_gamma=%.17g", strain);
    o.push_back(text);
  }
  const io::SceneSpec spec = make_scene(dimension, n, p_tilde, o, false);
  io::MemorySink sink;
  run_scene(spec, spec.seed, sink);
  EXPECT_TRUE(sink.summary.converged_everywhere) << sink.summary.first_failure;
  EXPECT_FALSE(sink.snapshots.empty());
  EXPECT_EQ(sink.snapshots.back().strain, strain);
  return sink.snapshots.back();
}

// Fisher-Yates with 53-bit doubles (std::shuffle's use of the engine is implementation-defined).
std::vector<int> shuffled(int first, int last, std::mt19937_64& rng) {
  std::vector<int> v;
  for (int i = first; i < last; ++i) v.push_back(i);
  for (int i = static_cast<int>(v.size()) - 1; i > 0; --i) {
    const int j = static_cast<int>(unit_random(rng) * (i + 1));
    std::swap(v[i], v[j]);
  }
  return v;
}

// The snapshot with its particles permuted within each species (small first, then large).
io::Snapshot permuted(const io::Snapshot& s, std::uint64_t seed) {
  const int n = static_cast<int>(s.size());
  const int d = s.dimension;
  std::mt19937_64 rng(seed);
  std::vector<int> order = shuffled(0, n / 2, rng);
  const std::vector<int> large = shuffled(n / 2, n, rng);
  order.insert(order.end(), large.begin(), large.end());
  io::Snapshot p = s;
  for (int i = 0; i < n; ++i) {
    p.diameter[i] = s.diameter[order[i]];
    for (int a = 0; a < d; ++a) p.position[i * d + a] = s.position[order[i] * d + a];
  }
  return p;
}

// mu agrees at every step before the first plastic event of either run; returns the largest
// |d mu|.
double compare_branch(const RunResult& a, const RunResult& b) {
  const std::vector<double> mu_a = a.series(schema::kStressRatio);
  const std::vector<double> mu_b = b.series(schema::kStressRatio);
  const std::size_t end =
      std::min(first_plastic_event(mu_a, kPlasticDrop), first_plastic_event(mu_b, kPlasticDrop));
  EXPECT_GE(end, kMinComparedSteps);
  const std::vector<double> made = a.series(schema::kContactsMade);
  const std::vector<double> broken = a.series(schema::kContactsBroken);
  double changes = 0.0;
  for (std::size_t k = 1; k < end; ++k) changes += made[k] + broken[k];
  ::testing::Test::RecordProperty("compared_steps", std::to_string(end));
  ::testing::Test::RecordProperty("contact_changes_compared", std::to_string(changes));
  double worst = 0.0;
  for (std::size_t k = 0; k < end; ++k) {
    EXPECT_NEAR(mu_a[k], mu_b[k], kSameBranchMuTol) << "step " << k;
    worst = std::max(worst, std::abs(mu_a[k] - mu_b[k]));
  }
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", worst);
  ::testing::Test::RecordProperty("max_mu_difference", text);
  return worst;
}

struct BranchCase {
  int dimension;
  int n;
  double p_tilde;
  double d_gamma;
  std::uint64_t seed;  // of the common start
};

void PrintTo(const BranchCase& c, std::ostream* os) {
  *os << c.dimension << "D N=" << c.n << " p~=" << c.p_tilde << " d_gamma=" << c.d_gamma;
}

std::string branch_case_name(const ::testing::TestParamInfo<BranchCase>& tp) {
  return std::to_string(tp.param.dimension) + "d_N" + std::to_string(tp.param.n) + "_p" +
         (tp.param.p_tilde < 0.01 ? "1em3" : "5em2");
}

io::SceneSpec branch_scene(const BranchCase& c) {
  char d_gamma[64];
  char gamma_max[64];
  std::snprintf(d_gamma, sizeof d_gamma, "d_gamma=%.17g", c.d_gamma);
  std::snprintf(gamma_max, sizeof gamma_max, "gamma_max=%.17g", kComparedRunSteps * c.d_gamma);
  std::vector<std::string> o = kTightRelax;
  o.push_back(d_gamma);
  o.push_back(gamma_max);
  return make_scene(c.dimension, c.n, c.p_tilde, o);
}

class OrderIndependence : public ::testing::TestWithParam<BranchCase> {};

TEST_P(OrderIndependence, SameStressRatioBeforeFirstPlasticEvent) {
  const BranchCase c = GetParam();
  const io::Snapshot start = relaxed_state(c.dimension, c.n, c.p_tilde, c.seed, 0.0);
  const io::Snapshot shuffled_start = permuted(start, 99);
  const io::SceneSpec spec = branch_scene(c);
  const RunResult a = shear(spec, &start);
  const RunResult b = shear(spec, &shuffled_start);
  check_stable(a);
  check_stable(b);
  check_converged(a);
  check_converged(b);
  compare_branch(a, b);
}

INSTANTIATE_TEST_SUITE_P(HardCases, OrderIndependence,
                         ::testing::Values(BranchCase{2, 64, 0.05, 1e-4, 10},
                                           BranchCase{2, 64, 1e-3, 1e-5, 10},
                                           BranchCase{3, 64, 0.05, 1e-4, 10}),
                         branch_case_name);

class OffsetRepresentation : public ::testing::TestWithParam<BranchCase> {};

TEST_P(OffsetRepresentation, SameStressRatioForStrainShiftedByWholeTurns) {
  const BranchCase c = GetParam();
  // A state relaxed at s = 0.5 - 3 d_gamma: the wrapped offset gamma L_y reaches L_x / 2 and
  // jumps to -L_x / 2 within the compared steps (square box), while the unwrapped offsets of the
  // runs differ by whole turns throughout.
  const io::Snapshot start =
      relaxed_state(c.dimension, c.n, c.p_tilde, c.seed, 0.5 - 3.0 * c.d_gamma);
  const io::SceneSpec spec = branch_scene(c);
  const RunResult reference = shear(spec, &start);
  check_stable(reference);
  check_converged(reference);
  for (int turns : {1, -1, 3}) {
    SCOPED_TRACE("strain + " + std::to_string(turns) + " L_x / L_y");
    io::Snapshot shifted = start;
    shifted.strain += turns * start.box_lengths[0] / start.box_lengths[1];
    const RunResult r = shear(spec, &shifted);
    check_stable(r);
    check_converged(r);
    compare_branch(reference, r);
  }
}

INSTANTIATE_TEST_SUITE_P(HardCases, OffsetRepresentation,
                         ::testing::Values(BranchCase{2, 64, 0.05, 1e-4, 10},
                                           BranchCase{2, 64, 1e-3, 1e-5, 10},
                                           BranchCase{3, 64, 0.05, 1e-4, 10}),
                         branch_case_name);

}  // namespace
}  // namespace sim
