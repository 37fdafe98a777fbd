// The shear protocol end to end (run_scene into a MemorySink): pressure held at every step,
// finite values, bit-identical reruns, bit-identical resumption from any checkpoint, and a run
// to gamma = 3 (the Lees-Edwards offset wrapping many times, positions rewrapped at fixed steps).
#include "sim/protocol/shear_run.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <ostream>
#include <string>
#include <vector>

#include "sim/io/event_sink.h"
#include "sim/io/scene.h"
#include "sim/io/trajectory_schema.h"
#include "tests/support/run_rows.h"

namespace sim {
namespace {

// Stress ratios and pressures recomputed from the recorded stress tensor: a few roundings.
constexpr double kRecomputeTol = 1e-12;
// Slack on |p~ / target - 1| < pressure_tol. The run accepts a state only inside the band, but
// the band check computes p = tr(W) / (d V) and the row p = tr(W / V) / d: a few ulps apart.
constexpr double kPressureBandSlack = 1e-14;

struct SceneOptions {
  int dimension = 2;
  int n = 64;
  double p_tilde = 0.05;
  double d_gamma = 1e-3;
  double gamma_max = 0.2;
  std::uint64_t seed = 1;
  std::string extra;  // further TOML (tables last)
};

io::SceneSpec make_scene(const SceneOptions& o) {
  std::string text =
      "dimension = " + std::to_string(o.dimension) + "\n" + "N = " + std::to_string(o.n) + "\n" +
      "p_tilde = " + std::to_string(o.p_tilde) + "\n" + "seed = " + std::to_string(o.seed) + "\n";
  char buffer[128];
  std::snprintf(buffer, sizeof buffer, "d_gamma = %.17g\ngamma_max = %.17g\n", o.d_gamma,
                o.gamma_max);
  text += buffer;
  text += o.extra;
  return io::parse_scene(text, "<test scene>");
}

// Checks every recorded row: all values finite, the strain exactly step * d_gamma, p~ within the
// band, the largest force below tolerance, and p, p~ and mu consistent with the stress tensor.
void check_rows(const io::SceneSpec& spec, const io::MemorySink& sink) {
  const int d = spec.dimension;
  const std::size_t c_strain = column(spec, schema::kShearStrain);
  const std::size_t c_stress = column(spec, schema::kStressTensor);
  const std::size_t c_p = column(spec, schema::kPressure);
  const std::size_t c_pt = column(spec, schema::kPressureTilde);
  const std::size_t c_mu = column(spec, schema::kStressRatio);
  const std::size_t c_f = column(spec, schema::kMaxForce);
  const double p_target = spec.p_tilde * spec.particles.stiffness;
  ASSERT_EQ(sink.rows.size(), static_cast<std::size_t>(spec.n_steps() + 1));
  for (std::size_t k = 0; k < sink.rows.size(); ++k) {
    SCOPED_TRACE("step " + std::to_string(sink.steps[k]));
    const auto& row = sink.rows[k];
    ASSERT_EQ(sink.steps[k], static_cast<std::int64_t>(k));
    for (double v : row) ASSERT_TRUE(std::isfinite(v));
    EXPECT_EQ(row[c_strain], static_cast<double>(k) * spec.d_gamma);
    EXPECT_LT(std::abs(row[c_pt] / spec.p_tilde - 1.0),
              spec.relax.pressure_tol + kPressureBandSlack);
    EXPECT_LT(row[c_f], spec.relax.force_tol * p_target);
    double trace = 0.0;
    for (int a = 0; a < d; ++a) trace += row[c_stress + a * d + a];
    const double p = trace / d;
    EXPECT_NEAR(row[c_p], p, kRecomputeTol * p);
    EXPECT_NEAR(row[c_pt], p / spec.particles.stiffness, kRecomputeTol * p);
    EXPECT_NEAR(row[c_mu], -row[c_stress + 1] / p, kRecomputeTol);
    EXPECT_NEAR(row[c_stress + 1], row[c_stress + d], kRecomputeTol * p);  // symmetric
    if (::testing::Test::HasFailure()) return;
  }
}

struct PressureCase {
  int dimension;
  int n;
  double pressure_tol;
};

void PrintTo(const PressureCase& c, std::ostream* os) {
  *os << c.dimension << "D N=" << c.n << " pressure_tol=" << c.pressure_tol;
}

class PressureControl : public ::testing::TestWithParam<PressureCase> {};

TEST_P(PressureControl, HeldAtEveryStepWithFiniteValues) {
  const PressureCase pc = GetParam();
  SceneOptions o;
  o.dimension = pc.dimension;
  o.n = pc.n;
  o.d_gamma = 1e-3;
  o.gamma_max = 0.2;  // 200 steps
  o.seed = 7;
  o.extra = "[relax]\npressure_tol = " + std::to_string(pc.pressure_tol) + "\n";
  const io::SceneSpec spec = make_scene(o);
  ASSERT_EQ(spec.relax.pressure_tol, pc.pressure_tol);
  io::MemorySink sink;
  const io::RunSummary summary = run_scene(spec, spec.seed, sink);
  EXPECT_TRUE(summary.converged_everywhere) << summary.first_failure;
  EXPECT_EQ(summary.unconverged_steps, 0);
  EXPECT_EQ(summary.steps_done, spec.n_steps());
  EXPECT_TRUE(sink.finished);
  check_rows(spec, sink);
}

INSTANTIATE_TEST_SUITE_P(Shear, PressureControl,
                         ::testing::Values(PressureCase{2, 64, 5e-3}, PressureCase{3, 32, 5e-3},
                                           PressureCase{2, 64, 1e-4}, PressureCase{3, 32, 1e-4}),
                         [](const auto& tp) {
                           return std::to_string(tp.param.dimension) + "d_tol" +
                                  (tp.param.pressure_tol < 1e-3 ? "1em4" : "5em3");
                         });

class Reproducibility : public ::testing::TestWithParam<int> {};

TEST_P(Reproducibility, SameSeedSameBitsOtherSeedOtherBits) {
  SceneOptions o;
  o.dimension = GetParam();
  o.n = GetParam() == 2 ? 64 : 32;
  o.gamma_max = 0.1;
  o.extra =
      "record = [\"stress_tensor\", \"p_tilde\", \"stress_ratio\", \"potential_energy\", "
      "\"relax_iterations\", \"max_force\", \"contact_number\", \"rattlers\", "
      "\"contacts_made\", \"contacts_broken\"]\n";
  const io::SceneSpec spec = make_scene(o);
  io::MemorySink first;
  io::MemorySink second;
  io::MemorySink other;
  run_scene(spec, 11, first);
  run_scene(spec, 11, second);
  run_scene(spec, 12, other);
  ASSERT_EQ(first.rows.size(), second.rows.size());
  for (std::size_t k = 0; k < first.rows.size(); ++k) {
    EXPECT_TRUE(same_bits(first.rows[k], second.rows[k])) << "step " << first.steps[k];
  }
  ASSERT_EQ(first.checkpoints.size(), second.checkpoints.size());
  for (std::size_t k = 0; k < first.checkpoints.size(); ++k) {
    EXPECT_TRUE(same_bits(first.checkpoints[k].position, second.checkpoints[k].position));
  }
  ASSERT_EQ(other.rows.size(), first.rows.size());
  int differing = 0;
  for (std::size_t k = 0; k < first.rows.size(); ++k) {
    differing += !same_bits(first.rows[k], other.rows[k]);
  }
  EXPECT_EQ(differing, static_cast<int>(first.rows.size()));  // every state differs
}

INSTANTIATE_TEST_SUITE_P(Shear, Reproducibility, ::testing::Values(2, 3),
                         [](const auto& tp) { return std::to_string(tp.param) + "d"; });

// The cost columns: finite, non-negative, the preparation (step 0) costing something, and the
// physics of the run the same bits as without them (measuring the time changes nothing else).
TEST(StepCost, RecordedWithoutChangingThePhysics) {
  SceneOptions o;
  o.n = 32;
  o.gamma_max = 0.05;
  const std::string physics =
      "\"stress_tensor\", \"p_tilde\", \"stress_ratio\", \"potential_energy\", \"max_force\"";
  o.extra = "record = [" + physics + "]\n";
  const io::SceneSpec plain = make_scene(o);
  o.extra = "record = [" + physics + ", \"step_seconds\", \"step_cpu_seconds\"]\n";
  const io::SceneSpec timed = make_scene(o);
  io::MemorySink a;
  io::MemorySink b;
  run_scene(plain, 3, a);
  run_scene(timed, 3, b);
  const std::size_t c_wall = column(timed, schema::kStepSeconds);
  const std::size_t c_cpu = column(timed, schema::kStepCpuSeconds);
  ASSERT_EQ(c_cpu, c_wall + 1);
  ASSERT_EQ(c_cpu + 1, b.rows.front().size());  // the last two columns
  ASSERT_EQ(a.rows.size(), b.rows.size());
  double total_cpu = 0.0;
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    const auto& row = b.rows[k];
    EXPECT_TRUE(std::isfinite(row[c_wall]) && row[c_wall] >= 0.0) << "step " << k;
    EXPECT_TRUE(std::isfinite(row[c_cpu]) && row[c_cpu] >= 0.0) << "step " << k;
    total_cpu += row[c_cpu];
    const std::vector<double> physics_part(row.begin(), row.begin() + c_wall);
    EXPECT_TRUE(same_bits(a.rows[k], physics_part)) << "step " << k;
  }
  EXPECT_GT(b.rows.front()[c_wall], 0.0);  // a preparation takes a measurable time
  EXPECT_GT(total_cpu, 0.0);
}

// Preparation keys: runs that differ only in how they shear (method, tolerances, d_gamma)
// start from the same prepared state when prepare.* is set, bit for bit.
TEST(PreparedState, SharedAcrossShearSettingsWhenPrepareIsSet) {
  SceneOptions o;
  o.n = 32;
  o.gamma_max = 0.01;
  const std::string prepare =
      "[prepare]\nmethod = \"fire\"\nforce_tol = 1e-9\npressure_tol = 1e-6\n";
  o.extra = prepare + "[relax]\nmethod = \"damped_verlet\"\nforce_tol = 1e-4\n";
  const io::SceneSpec loose = make_scene(o);
  o.d_gamma = 1e-4;
  o.extra = prepare + "[relax]\nforce_tol = 1e-8\npressure_tol = 1e-4\n";
  const io::SceneSpec tight = make_scene(o);
  io::MemorySink a;
  io::MemorySink b;
  run_scene(loose, 5, a);
  run_scene(tight, 5, b);
  ASSERT_FALSE(a.checkpoints.empty());
  ASSERT_FALSE(b.checkpoints.empty());
  EXPECT_EQ(a.checkpoints.front().step, 0);
  EXPECT_TRUE(same_bits(a.checkpoints.front().position, b.checkpoints.front().position));
  EXPECT_TRUE(same_bits(a.checkpoints.front().box_lengths, b.checkpoints.front().box_lengths));
  // Without the keys each prepares with its own settings: other states.
  o.extra = "[relax]\nforce_tol = 1e-4\n";
  const io::SceneSpec own = make_scene(o);
  io::MemorySink c;
  run_scene(own, 5, c);
  EXPECT_FALSE(same_bits(c.checkpoints.front().position, b.checkpoints.front().position));
}

struct ResumeCase {
  int dimension;
  bool extrapolate;
  double gamma_max;
  std::int64_t resume_step;
};

void PrintTo(const ResumeCase& c, std::ostream* os) {
  *os << c.dimension << "D extrapolate=" << c.extrapolate << " gamma_max=" << c.gamma_max
      << " resume_step=" << c.resume_step;
}

class Resume : public ::testing::TestWithParam<ResumeCase> {};

TEST_P(Resume, ContinuesBitForBit) {
  const ResumeCase rc = GetParam();
  SceneOptions o;
  o.dimension = rc.dimension;
  o.n = 32;
  o.d_gamma = 1e-3;
  o.gamma_max = rc.gamma_max;
  o.seed = 5;
  o.extra =
      "record = [\"stress_tensor\", \"pressure\", \"p_tilde\", \"stress_ratio\", "
      "\"potential_energy\", \"packing_fraction\", \"relax_iterations\", \"force_evaluations\", "
      "\"max_force\", \"contact_number\", \"isostatic_contact_number\", \"rattlers\", "
      "\"contacts_made\", \"contacts_broken\"]\n"
      "[relax]\nextrapolate = " +
      std::string(rc.extrapolate ? "true" : "false") + "\n[output]\nflush_every = 50\n";
  const io::SceneSpec spec = make_scene(o);
  io::MemorySink full;
  run_scene(spec, spec.seed, full);
  // Checkpoints at 0 (the prepared state), whenever rows 0..step fill whole chunks of 50
  // (step = 49, 99, ...) and at the end.
  const std::int64_t n_steps = spec.n_steps();
  ASSERT_EQ(full.checkpoints.size(),
            static_cast<std::size_t>(1 + (n_steps + 1) / 50 + ((n_steps + 1) % 50 != 0)));
  const io::ResumeState* checkpoint = nullptr;
  for (const auto& c : full.checkpoints) {
    if (c.step == rc.resume_step) checkpoint = &c;
  }
  ASSERT_NE(checkpoint, nullptr) << "no checkpoint at step " << rc.resume_step;

  io::MemorySink resumed;
  run_scene(spec, spec.seed, resumed, checkpoint);
  ASSERT_EQ(resumed.rows.size(), static_cast<std::size_t>(n_steps - rc.resume_step));
  // contacts_made / contacts_broken really vary along the run (so their resumption is tested).
  const std::size_t c_made = column(spec, schema::kContactsMade);
  double changes = 0.0;
  for (std::size_t k = 0; k < resumed.rows.size(); ++k) {
    const std::int64_t step = rc.resume_step + 1 + static_cast<std::int64_t>(k);
    ASSERT_EQ(resumed.steps[k], step);
    EXPECT_TRUE(same_bits(resumed.rows[k], full.rows[step])) << "step " << step;
    if (::testing::Test::HasFailure()) return;
    changes += resumed.rows[k][c_made];
  }
  EXPECT_GT(changes, 0.0);
  // The final checkpoints agree as well.
  EXPECT_TRUE(same_bits(resumed.checkpoints.back().position, full.checkpoints.back().position));
  EXPECT_TRUE(same_bits(resumed.checkpoints.back().extra, full.checkpoints.back().extra));
}

INSTANTIATE_TEST_SUITE_P(Shear, Resume,
                         ::testing::Values(ResumeCase{2, true, 0.3, 149},
                                           ResumeCase{2, false, 0.3, 149},
                                           ResumeCase{2, true, 0.3, 0},
                                           ResumeCase{3, true, 0.3, 99},
                                           ResumeCase{3, false, 0.3, 199},
                                           // Across the rewrap at step kWrapInterval = 1000.
                                           ResumeCase{2, true, 1.1, 949}),
                         [](const auto& tp) {
                           return std::to_string(tp.param.dimension) + "d_" +
                                  (tp.param.extrapolate ? "extrapolate" : "plain") + "_from_" +
                                  std::to_string(tp.param.resume_step);
                         });

class LargeStrain : public ::testing::TestWithParam<int> {};

TEST_P(LargeStrain, ToGammaThreeWithPressureHeld) {
  SceneOptions o;
  o.dimension = GetParam();
  o.n = GetParam() == 2 ? 16 : 32;
  o.d_gamma = 1e-3;
  o.gamma_max = 3.0;  // 3000 steps: the offset wraps 3 L_x; rewrapped at steps 1000, 2000, 3000
  o.seed = 3;
  const io::SceneSpec spec = make_scene(o);
  ASSERT_GT(spec.n_steps(), 2 * kWrapInterval);
  io::MemorySink sink;
  const io::RunSummary summary = run_scene(spec, spec.seed, sink);
  EXPECT_TRUE(summary.converged_everywhere) << summary.first_failure;
  check_rows(spec, sink);
  ASSERT_FALSE(sink.checkpoints.empty());
  EXPECT_EQ(sink.checkpoints.back().strain, 3.0);
  for (double x : sink.checkpoints.back().position) EXPECT_TRUE(std::isfinite(x));
  // Sign convention (stress positive under compression, mu = -sigma_xy / p): a packing sheared
  // in +x at +y resists, so mu is positive on average in the slip regime, gamma > 0.5. Over
  // seeds 1-6 that mean was 0.03-0.05 (2D, N = 16) and 0.06-0.09 (3D, N = 32); a sign error
  // would make it negative. 0.01 is a floor clear of both.
  const std::size_t c_mu = column(spec, schema::kStressRatio);
  double sum = 0.0;
  int count = 0;
  for (std::size_t k = 501; k < sink.rows.size(); ++k) {
    sum += sink.rows[k][c_mu];
    ++count;
  }
  EXPECT_GT(sum / count, 0.01);
  RecordProperty("mean_stress_ratio_slip_regime", std::to_string(sum / count));
}

INSTANTIATE_TEST_SUITE_P(Shear, LargeStrain, ::testing::Values(2, 3),
                         [](const auto& tp) { return std::to_string(tp.param) + "d"; });

}  // namespace
}  // namespace sim
