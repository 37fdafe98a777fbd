#include "sim/io/scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace sim::io {
namespace {

constexpr std::string_view kMinimal2d = "dimension = 2\nN = 64\np_tilde = 0.05\n";
constexpr std::string_view kMinimal3d = "dimension = 3\nN = 128\np_tilde = 0.05\n";

std::string minimal_with(std::string_view extra) {
  return std::string(kMinimal2d) + std::string(extra);
}

// The message of the SceneError thrown by `parse`, or "" when nothing is thrown.
template <class Parse>
SceneError error_of(Parse&& parse) {
  try {
    parse();
  } catch (const SceneError& e) {
    return e;
  }
  ADD_FAILURE() << "no SceneError thrown";
  return SceneError("", "");
}

TEST(SceneDefaults, EveryOptionalKeyHasItsDocumentedDefault) {
  const SceneSpec s = parse_scene(kMinimal2d);
  EXPECT_EQ(s.dimension, 2);
  EXPECT_EQ(s.N, 64);
  EXPECT_DOUBLE_EQ(s.p_tilde, 0.05);
  EXPECT_EQ(s.d_gamma, 1e-4);
  EXPECT_EQ(s.gamma_max, 3.0);
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(s.record,
            (std::vector<std::string>{"shear_strain", "stress_tensor", "pressure", "p_tilde",
                                      "stress_ratio", "potential_energy", "packing_fraction",
                                      "relax_iterations", "force_evaluations", "max_force"}));

  EXPECT_EQ(s.particles.size_ratio, 1.4);
  EXPECT_EQ(s.particles.stiffness, 1.0);
  EXPECT_EQ(s.particles.density, 1.0);

  EXPECT_EQ(s.prepare.phi_start, 0.5);
  EXPECT_EQ(s.prepare.max_rescales, 2000);

  EXPECT_EQ(s.relax.method, RelaxMethod::kFire);
  EXPECT_EQ(s.relax.force_tol, 1e-6);
  EXPECT_EQ(s.relax.pressure_tol, 5e-3);
  EXPECT_EQ(s.relax.max_iterations, 1000000);
  EXPECT_EQ(s.relax.max_rescales, 200);
  EXPECT_TRUE(s.relax.extrapolate);

  EXPECT_EQ(s.relax.fire.dt, 0.05);
  EXPECT_EQ(s.relax.fire.dt_max, 0.5);
  EXPECT_EQ(s.relax.fire.dt_min, 1e-3);
  EXPECT_EQ(s.relax.fire.n_delay, 5);
  EXPECT_EQ(s.relax.fire.f_inc, 1.1);
  EXPECT_EQ(s.relax.fire.f_dec, 0.5);
  EXPECT_EQ(s.relax.fire.alpha_start, 0.25);
  EXPECT_EQ(s.relax.fire.f_alpha, 0.99);
  EXPECT_EQ(s.relax.fire.max_uphill, 2000);

  EXPECT_EQ(s.relax.damped_verlet.dt, 0.1);
  EXPECT_EQ(s.relax.damped_verlet.damping, 5.0);

  EXPECT_EQ(s.neighbor.skin, 0.3);
  EXPECT_EQ(s.contacts.min_overlap, 1e-3);

  EXPECT_EQ(s.output.flush_every, 200);
  EXPECT_EQ(s.output.snapshot_every, 0);
  EXPECT_TRUE(s.output.snapshot_steps.empty());
  EXPECT_TRUE(s.output.snapshot_first);
  EXPECT_TRUE(s.output.snapshot_last);
  EXPECT_EQ(s.output.progress_every, 100);

  EXPECT_EQ(s.n_steps(), 30000);
}

TEST(SceneDefaults, StructDefaultsMatchParsedDefaults) {
  SceneSpec expected;
  expected.N = 64;
  expected.p_tilde = 0.05;
  EXPECT_EQ(parse_scene(kMinimal2d), expected);
}

TEST(SceneDefaults, PhiStartDependsOnDimension) {
  EXPECT_EQ(parse_scene(kMinimal2d).prepare.phi_start, 0.5);
  EXPECT_EQ(parse_scene(kMinimal3d).prepare.phi_start, 0.4);
  EXPECT_EQ(parse_scene(std::string(kMinimal3d) + "[prepare]\nphi_start = 0.3\n").prepare.phi_start,
            0.3);
}

// Without prepare.method/force_tol/pressure_tol the compression uses the shear's settings;
// given, they hold whatever the shear's relaxation is set to.
TEST(SceneDefaults, PreparationFollowsRelaxUnlessSet) {
  const SceneSpec a = parse_scene(
      minimal_with("[relax]\nmethod = \"damped_verlet\"\nforce_tol = 1e-9\npressure_tol = 1e-4\n"));
  EXPECT_EQ(a.prepare.method, RelaxMethod::kDampedVerlet);
  EXPECT_EQ(a.prepare.force_tol, 1e-9);
  EXPECT_EQ(a.prepare.pressure_tol, 1e-4);
  const SceneSpec b = parse_scene(
      minimal_with("[prepare]\nmethod = \"fire\"\nforce_tol = 1e-10\npressure_tol = 1e-6\n"
                   "[relax]\nmethod = \"damped_verlet\"\nforce_tol = 1e-3\n"),
      std::vector<std::string>{"relax.pressure_tol=0.01"}, "<scene>");
  EXPECT_EQ(b.prepare.method, RelaxMethod::kFire);
  EXPECT_EQ(b.prepare.force_tol, 1e-10);
  EXPECT_EQ(b.prepare.pressure_tol, 1e-6);
  EXPECT_EQ(b.relax.force_tol, 1e-3);
  // An override of relax.* reaches an unset prepare.* too.
  EXPECT_EQ(parse_scene(kMinimal2d, std::vector<std::string>{"relax.force_tol=1e-8"}, "<scene>")
                .prepare.force_tol,
            1e-8);
  // The canonical scene lists them resolved, so a run file's scene reads back the same.
  EXPECT_EQ(parse_scene(to_toml(a)), a);
}

TEST(SceneDefaults, ShearStrainIsAlwaysRecordedAndRecordIsCanonical) {
  const SceneSpec s =
      parse_scene(minimal_with("record = [\"stress_ratio\", \"pressure\", \"pressure\"]\n"));
  EXPECT_EQ(s.record, (std::vector<std::string>{"shear_strain", "pressure", "stress_ratio"}));
  EXPECT_TRUE(s.records("pressure"));
  EXPECT_FALSE(s.records("contact_number"));
  EXPECT_EQ(parse_scene(minimal_with("record = []\n")).record,
            (std::vector<std::string>{"shear_strain"}));
}

TEST(SceneDefaults, IntegersAreAcceptedForRealKeys) {
  const SceneSpec s = parse_scene("dimension = 2\nN = 64\np_tilde = 1\ngamma_max = 3\n");
  EXPECT_EQ(s.p_tilde, 1.0);
  EXPECT_EQ(s.gamma_max, 3.0);
}

TEST(SceneSteps, StepCountAndSnapshots) {
  const SceneSpec s = parse_scene(minimal_with(
      "d_gamma = 1e-3\ngamma_max = 0.2\n[output]\nsnapshot_every = 50\nsnapshot_steps = [7, 3, 7]\n"
      "snapshot_last = false\n"));
  EXPECT_EQ(s.n_steps(), 200);
  EXPECT_EQ(s.output.snapshot_steps, (std::vector<std::int64_t>{3, 7}));
  std::vector<std::int64_t> due;
  for (std::int64_t step = 0; step <= s.n_steps(); ++step) {
    if (s.snapshot_at(step)) due.push_back(step);
  }
  EXPECT_EQ(due, (std::vector<std::int64_t>{0, 3, 7, 50, 100, 150, 200}));

  const SceneSpec none =
      parse_scene(minimal_with("gamma_max = 0.001\nd_gamma = 1e-4\n[output]\nsnapshot_first = "
                               "false\nsnapshot_last = false\n"));
  EXPECT_EQ(none.n_steps(), 10);
  for (std::int64_t step = 0; step <= none.n_steps(); ++step) EXPECT_FALSE(none.snapshot_at(step));
}

TEST(SceneSteps, ZeroStrainIsAllowed) {
  EXPECT_EQ(parse_scene(minimal_with("gamma_max = 0.0\n")).n_steps(), 0);
}

TEST(SceneSteps, MultipleWithinRoundingIsAccepted) {
  // 0.3 / 1e-4 is not exactly 3000 in binary, but within the 1e-9 relative tolerance.
  EXPECT_EQ(parse_scene(minimal_with("gamma_max = 0.3\nd_gamma = 1e-4\n")).n_steps(), 3000);
  EXPECT_EQ(parse_scene(minimal_with("gamma_max = 0.7\nd_gamma = 0.1\n")).n_steps(), 7);
}

// ---------------------------------------------------------------------------------------------
// Bad scenes: each names its key.

struct BadScene {
  std::string name;  // test name
  std::string toml;  // complete scene text
  std::string key;   // expected SceneError::key()
  std::string hint;  // expected fragment of the message besides the key
};

void PrintTo(const BadScene& bad, std::ostream* os) { *os << bad.name; }

class SceneBad : public ::testing::TestWithParam<BadScene> {};

TEST_P(SceneBad, ThrowsSceneErrorNamingTheKey) {
  const BadScene& bad = GetParam();
  const SceneError e = error_of([&] { parse_scene(bad.toml, "bad.toml"); });
  const std::string what = e.what();
  EXPECT_EQ(e.key(), bad.key) << what;
  EXPECT_NE(what.find(bad.key), std::string::npos) << what;
  EXPECT_NE(what.find(bad.hint), std::string::npos) << what;
  EXPECT_EQ(what.rfind("bad.toml", 0), 0u) << "message should start with the file: " << what;
}

std::vector<BadScene> bad_scenes() {
  const std::string m(kMinimal2d);
  return {
      // Unknown keys, with suggestions.
      {"UnknownTopLevel", "dimension = 2\nN = 64\np_tilda = 0.05\n", "p_tilda",
       "did you mean 'p_tilde'"},
      {"UnknownCase", "dimension = 2\nn = 64\np_tilde = 0.05\n", "n", "did you mean 'N'"},
      {"UnknownNested", m + "[relax.fire]\ndtt = 0.1\n", "relax.fire.dtt",
       "did you mean 'relax.fire.dt'"},
      {"UnknownTable", m + "[relaxx]\nmethod = \"fire\"\n", "relaxx", "did you mean 'relax'"},
      {"KeyInWrongTable", m + "dt = 0.1\n", "dt", "'relax.fire.dt' or 'relax.damped_verlet.dt'"},
      {"UnknownFar", m + "[output]\ncolour = 1\n", "output.colour", "allowed in [output]:"},
      // Required keys.
      {"MissingDimension", "N = 64\np_tilde = 0.05\n", "dimension", "required key is missing"},
      {"MissingN", "dimension = 2\np_tilde = 0.05\n", "N", "an even integer >= 4"},
      {"MissingPTilde", "dimension = 2\nN = 64\n", "p_tilde", "required key is missing"},
      // Types.
      {"NString", "dimension = 2\nN = \"abc\"\np_tilde = 0.05\n", "N",
       "expected an integer, got a string \"abc\""},
      {"NFraction", "dimension = 2\nN = 2.5\np_tilde = 0.05\n", "N", "expected an integer"},
      {"NIntegralFloat", "dimension = 2\nN = 256.0\np_tilde = 0.05\n", "N", "expected an integer"},
      {"PTildeString", "dimension = 2\nN = 64\np_tilde = \"0.05\"\n", "p_tilde",
       "expected a number"},
      {"BoolAsInt", m + "[relax]\nextrapolate = 1\n", "relax.extrapolate", "expected a boolean"},
      {"MethodNotString", m + "[relax]\nmethod = 3\n", "relax.method", "expected a string"},
      {"TableAsScalar", m + "relax = 5\n", "relax", "expected a table"},
      {"ScalarAsTable", "N = 64\np_tilde = 0.05\n[dimension]\nx = 1\n", "dimension",
       "expected an integer, got a table"},
      {"ArrayOfTables", m + "[[output]]\nflush_every = 1\n", "output", "expected a table"},
      {"RecordNotArray", m + "record = \"pressure\"\n", "record", "expected an array of strings"},
      {"RecordElementNotString", m + "record = [\"pressure\", 3]\n", "record[1]",
       "expected a string"},
      {"SnapshotStepsNotIntegers", m + "[output]\nsnapshot_steps = [1.5]\n",
       "output.snapshot_steps[0]", "expected an integer"},
      // N, dimension.
      {"NOdd", "dimension = 2\nN = 63\np_tilde = 0.05\n", "N", "an even integer >= 4, got 63"},
      {"NTooSmall", "dimension = 2\nN = 2\np_tilde = 0.05\n", "N", ">= 4"},
      {"NNegative", "dimension = 2\nN = -4\np_tilde = 0.05\n", "N", ">= 4"},
      {"NOutOfIntRange", "dimension = 2\nN = 10000000000\np_tilde = 0.05\n", "N", "2147483647"},
      {"DimensionFour", "dimension = 4\nN = 64\np_tilde = 0.05\n", "dimension", "must be 2 or 3"},
      {"DimensionOne", "dimension = 1\nN = 64\np_tilde = 0.05\n", "dimension", "must be 2 or 3"},
      // Reals.
      {"PTildeZero", "dimension = 2\nN = 64\np_tilde = 0.0\n", "p_tilde", "a number > 0"},
      {"PTildeNegative", "dimension = 2\nN = 64\np_tilde = -1e-3\n", "p_tilde", "> 0"},
      {"PTildeNan", "dimension = 2\nN = 64\np_tilde = nan\n", "p_tilde", "finite"},
      {"PTildeInf", "dimension = 2\nN = 64\np_tilde = inf\n", "p_tilde", "finite"},
      {"DGammaZero", m + "d_gamma = 0.0\n", "d_gamma", "> 0"},
      {"DGammaNegative", m + "d_gamma = -1e-4\n", "d_gamma", "> 0"},
      {"GammaMaxNegative", m + "gamma_max = -1.0\n", "gamma_max", ">= 0"},
      {"GammaMaxNotMultiple", m + "gamma_max = 0.00015\nd_gamma = 1e-4\n", "gamma_max",
       "whole multiple of d_gamma"},
      {"TooManySteps", m + "d_gamma = 1e-300\n", "gamma_max", "strain steps"},
      {"SeedNegative", m + "seed = -1\n", "seed", "[0, 9223372036854775807]"},
      // Record names.
      {"RecordTypo", m + "record = [\"stress_ratoi\"]\n", "record[0]",
       "did you mean \"stress_ratio\"?"},
      {"RecordUnknown", m + "record = [\"pressure\", \"bogus\"]\n", "record[1]",
       "unknown observable \"bogus\"; allowed: shear_strain, stress_tensor"},
      // Tables.
      {"SizeRatioOne", m + "[particles]\nsize_ratio = 1.0\n", "particles.size_ratio", "> 1"},
      {"StiffnessZero", m + "[particles]\nstiffness = 0\n", "particles.stiffness", "> 0"},
      {"DensityNegative", m + "[particles]\ndensity = -1.0\n", "particles.density", "> 0"},
      {"PhiStartZero", m + "[prepare]\nphi_start = 0.0\n", "prepare.phi_start", "in (0, 1)"},
      {"PhiStartOne", m + "[prepare]\nphi_start = 1.0\n", "prepare.phi_start", "in (0, 1)"},
      {"PrepareRescalesZero", m + "[prepare]\nmax_rescales = 0\n", "prepare.max_rescales", ">= 1"},
      {"MethodUnknown", m + "[relax]\nmethod = \"lbfgs\"\n", "relax.method",
       "unknown method \"lbfgs\"; allowed: fire, damped_verlet, newton"},
      {"MethodTypo", m + "[relax]\nmethod = \"Fire\"\n", "relax.method", "did you mean \"fire\"?"},
      {"ForceTolZero", m + "[relax]\nforce_tol = 0.0\n", "relax.force_tol", "> 0"},
      {"PressureTolNegative", m + "[relax]\npressure_tol = -5e-3\n", "relax.pressure_tol", "> 0"},
      {"MaxIterationsZero", m + "[relax]\nmax_iterations = 0\n", "relax.max_iterations", ">= 1"},
      {"RelaxRescalesZero", m + "[relax]\nmax_rescales = 0\n", "relax.max_rescales", ">= 1"},
      {"FireDtZero", m + "[relax.fire]\ndt = 0.0\n", "relax.fire.dt", "> 0"},
      {"FireDtAboveMax", m + "[relax.fire]\ndt = 0.6\n", "relax.fire.dt",
       "[relax.fire.dt_min, relax.fire.dt_max]"},
      {"FireDtBelowMin", m + "[relax.fire]\ndt = 1e-4\n", "relax.fire.dt", "got 1e-4"},
      {"FireDtMinAboveMax", m + "[relax.fire]\ndt_min = 0.6\n", "relax.fire.dt_min",
       "<= relax.fire.dt_max"},
      {"FireNDelayZero", m + "[relax.fire]\nn_delay = 0\n", "relax.fire.n_delay", ">= 1"},
      {"FireFIncOne", m + "[relax.fire]\nf_inc = 1.0\n", "relax.fire.f_inc", "> 1"},
      {"FireFDecOne", m + "[relax.fire]\nf_dec = 1.0\n", "relax.fire.f_dec", "in (0, 1)"},
      {"FireFDecZero", m + "[relax.fire]\nf_dec = 0.0\n", "relax.fire.f_dec", "in (0, 1)"},
      {"FireAlphaStartOne", m + "[relax.fire]\nalpha_start = 1.0\n", "relax.fire.alpha_start",
       "in (0, 1)"},
      {"FireFAlphaZero", m + "[relax.fire]\nf_alpha = 0.0\n", "relax.fire.f_alpha", "in (0, 1)"},
      {"FireMaxUphillZero", m + "[relax.fire]\nmax_uphill = 0\n", "relax.fire.max_uphill", ">= 1"},
      {"VerletDtZero", m + "[relax.damped_verlet]\ndt = 0.0\n", "relax.damped_verlet.dt", "> 0"},
      {"VerletDampingNegative", m + "[relax.damped_verlet]\ndamping = -5.0\n",
       "relax.damped_verlet.damping", "> 0"},
      {"SkinZero", m + "[neighbor]\nskin = 0.0\n", "neighbor.skin", "> 0"},
      {"MinOverlapNegative", m + "[contacts]\nmin_overlap = -1e-3\n", "contacts.min_overlap",
       ">= 0"},
      {"FlushEveryZero", m + "[output]\nflush_every = 0\n", "output.flush_every", ">= 1"},
      {"SnapshotEveryNegative", m + "[output]\nsnapshot_every = -1\n", "output.snapshot_every",
       ">= 0"},
      {"SnapshotStepBeyondEnd",
       m + "gamma_max = 0.2\nd_gamma = 1e-3\n[output]\nsnapshot_steps = [5000]\n",
       "output.snapshot_steps[0]", "[0, 200]"},
      {"SnapshotStepNegative", m + "[output]\nsnapshot_steps = [-1]\n", "output.snapshot_steps[0]",
       "got -1"},
      {"SnapshotFirstNotBool", m + "[output]\nsnapshot_first = \"yes\"\n", "output.snapshot_first",
       "expected a boolean"},
      {"ProgressEveryNegative", m + "[output]\nprogress_every = -1\n", "output.progress_every",
       ">= 0"},
  };
}

INSTANTIATE_TEST_SUITE_P(AllClasses, SceneBad, ::testing::ValuesIn(bad_scenes()),
                         [](const auto& p) { return p.param.name; });

TEST(SceneErrors, MessageGivesFileAndLine) {
  const SceneError e = error_of([] {
    parse_scene("dimension = 2\nN = 64\np_tilde = 0.05\n[relax]\nforce_tol = -1.0\n", "s.toml");
  });
  EXPECT_EQ(std::string(e.what()), "s.toml:5: relax.force_tol: must be a number > 0, got -1");
}

TEST(SceneErrors, SyntaxErrorNamesFileAndLine) {
  const SceneError e = error_of([] { parse_scene("dimension = 2\nN = = 64\n", "s.toml"); });
  EXPECT_EQ(e.key(), "");
  EXPECT_EQ(std::string(e.what()).rfind("s.toml:2:", 0), 0u) << e.what();
  EXPECT_NE(std::string(e.what()).find("invalid TOML"), std::string::npos) << e.what();
}

TEST(SceneErrors, MissingFileNamesThePath) {
  const SceneError e = error_of([] { load_scene("/nonexistent/scene.toml"); });
  EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.toml"), std::string::npos);
}

TEST(SceneErrors, UnknownKeyListsAllowedKeys) {
  const SceneError e = error_of([] { parse_scene(minimal_with("[neighbor]\nsk = 0.1\n")); });
  EXPECT_NE(std::string(e.what()).find("allowed in [neighbor]: skin"), std::string::npos)
      << e.what();
}

// ---------------------------------------------------------------------------------------------
// Overrides.

TEST(SceneOverrides, NestedArraysAndBareStrings) {
  const SceneSpec s = parse_scene(
      kMinimal2d,
      {"relax.fire.dt=0.1", "record=[\"stress_ratio\",\"pressure\"]", "relax.method=damped_verlet",
       "output.snapshot_steps = [4, 2]", "seed=42", "p_tilde=1"},
      "<test>");
  EXPECT_EQ(s.relax.fire.dt, 0.1);
  EXPECT_EQ(s.record, (std::vector<std::string>{"shear_strain", "pressure", "stress_ratio"}));
  EXPECT_EQ(s.relax.method, RelaxMethod::kDampedVerlet);
  EXPECT_EQ(s.output.snapshot_steps, (std::vector<std::int64_t>{2, 4}));
  EXPECT_EQ(s.seed, 42u);
  EXPECT_EQ(s.p_tilde, 1.0);
}

TEST(SceneOverrides, QuotedStringAndBareList) {
  EXPECT_EQ(parse_scene(kMinimal2d, {"relax.method=\"damped_verlet\""}, "<test>").relax.method,
            RelaxMethod::kDampedVerlet);
  EXPECT_EQ(parse_scene(kMinimal2d, {"record=pressure, stress_ratio"}, "<test>").record,
            (std::vector<std::string>{"shear_strain", "pressure", "stress_ratio"}));
  EXPECT_EQ(parse_scene(kMinimal2d, {"record=[pressure]"}, "<test>").record,
            (std::vector<std::string>{"shear_strain", "pressure"}));
}

TEST(SceneOverrides, ReplaceFileValuesInOrder) {
  const std::string text = minimal_with("[relax]\nmethod = \"damped_verlet\"\n");
  EXPECT_EQ(parse_scene(text, {"relax.method=fire"}, "<test>").relax.method, RelaxMethod::kFire);
  EXPECT_EQ(parse_scene(text, {"N=128", "N=256"}, "<test>").N, 256);
}

TEST(SceneOverrides, WholeTable) {
  const SceneSpec s = parse_scene(kMinimal2d, {"relax.fire={dt = 0.1, dt_max = 1.0}"}, "<test>");
  EXPECT_EQ(s.relax.fire.dt, 0.1);
  EXPECT_EQ(s.relax.fire.dt_max, 1.0);
  EXPECT_EQ(s.relax.fire.f_inc, 1.1);
}

TEST(SceneOverrides, CanSupplyRequiredKeys) {
  EXPECT_EQ(parse_scene("dimension = 3\n", {"N=32", "p_tilde=1e-2"}, "<test>").N, 32);
}

TEST(SceneOverrides, UnknownKeyIsNamed) {
  const SceneError e = error_of([] { parse_scene(kMinimal2d, {"relax.fire.dtt=0.1"}, "<test>"); });
  EXPECT_EQ(e.key(), "relax.fire.dtt");
  EXPECT_NE(std::string(e.what()).find("did you mean 'relax.fire.dt'"), std::string::npos)
      << e.what();
}

TEST(SceneOverrides, BadValuesFailAsInAFileAndPointAtTheOverride) {
  SceneError e = error_of([] { parse_scene(kMinimal2d, {"N=abc"}, "s.toml"); });
  EXPECT_EQ(e.key(), "N");
  EXPECT_EQ(std::string(e.what()),
            "override 'N=abc': N: expected an integer, got a string \"abc\"");

  e = error_of([] { parse_scene(kMinimal2d, {"relax.fire.dt=-1"}, "s.toml"); });
  EXPECT_EQ(e.key(), "relax.fire.dt");
  EXPECT_NE(std::string(e.what()).find("override 'relax.fire.dt=-1'"), std::string::npos)
      << e.what();

  e = error_of([] { parse_scene(kMinimal2d, {"relax.method=lbfgs"}, "s.toml"); });
  EXPECT_EQ(e.key(), "relax.method");

  e = error_of([] { parse_scene(kMinimal2d, {"record=pressure,bogus"}, "s.toml"); });
  EXPECT_EQ(e.key(), "record[1]");
}

TEST(SceneOverrides, ValueCannotSmuggleInOtherKeys) {
  const SceneError e = error_of([] { parse_scene(kMinimal2d, {"N=64\np_tilde = 2.0"}, "<test>"); });
  EXPECT_EQ(e.key(), "N");
}

TEST(SceneOverrides, MalformedOverride) {
  EXPECT_THROW(parse_scene(kMinimal2d, {"relax.method"}, "<test>"), SceneError);
  const SceneError e = error_of([] { parse_scene(kMinimal2d, {"relax=1"}, "<test>"); });
  EXPECT_EQ(e.key(), "relax");
}

TEST(SceneOverrides, IntermediateMustBeATable) {
  const SceneError e =
      error_of([] { parse_scene(minimal_with("relax = 3\n"), {"relax.method=fire"}, "s.toml"); });
  EXPECT_EQ(e.key(), "relax");
}

TEST(SceneOverrides, LoadSceneAppliesOverrides) {
  const std::filesystem::path path =
      std::filesystem::path(YS_TEST_DATA_DIR) / "scenes" / "demo-2d.toml";
  EXPECT_EQ(load_scene(path, {"N=32"}).N, 32);
}

// ---------------------------------------------------------------------------------------------
// Canonical TOML, settings, run id.

SceneSpec every_setting_changed() {
  return parse_scene(R"(
dimension = 3
N = 100
p_tilde = 1e-3
d_gamma = 2.5e-4
gamma_max = 0.5
seed = 9223372036854775807
record = ["rattlers", "contact_number", "isostatic_contact_number", "contacts_made",
          "contacts_broken"]
[particles]
size_ratio = 1.25
stiffness = 2.0
density = 0.75
[prepare]
phi_start = 0.3
max_rescales = 10
method = "fire"
force_tol = 1e-11
pressure_tol = 2e-5
[relax]
method = "damped_verlet"
force_tol = 1e-12
pressure_tol = 1e-4
max_iterations = 123456789012
max_rescales = 7
extrapolate = false
[relax.fire]
dt = 0.01
dt_max = 0.02
dt_min = 0.001
n_delay = 3
f_inc = 1.3
f_dec = 0.25
alpha_start = 0.1
f_alpha = 0.9
max_uphill = 5
[relax.damped_verlet]
dt = 0.03
damping = 2.5
[neighbor]
skin = 0.125
[contacts]
min_overlap = 0.0
[output]
flush_every = 3
snapshot_every = 11
snapshot_steps = [1, 2, 2000]
snapshot_first = false
snapshot_last = false
progress_every = 0
)");
}

TEST(SceneToml, RoundTrip) {
  for (const SceneSpec& s :
       {parse_scene(kMinimal2d), parse_scene(kMinimal3d), every_setting_changed(),
        parse_scene(kMinimal2d, {"p_tilde=0.1", "relax.method=damped_verlet"}, "<t>")}) {
    const std::string text = to_toml(s);
    const SceneSpec back = parse_scene(text, "<canonical>");
    EXPECT_EQ(back, s) << text;
    EXPECT_EQ(to_toml(back), text);
  }
}

TEST(SceneToml, CanonicalTextOfMinimalScene) {
  const std::string text = to_toml(parse_scene(kMinimal2d));
  EXPECT_EQ(text.rfind("dimension = 2\nN = 64\np_tilde = 0.05\nd_gamma = 1e-4\ngamma_max = 3.0\n"
                       "seed = 1\nrecord = [\"shear_strain\", ",
                       0),
            0u)
      << text;
  EXPECT_NE(text.find("\n[relax.fire]\ndt = 0.05\ndt_max = 0.5\ndt_min = 0.001\nn_delay = 5\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("\n[output]\nflush_every = 200\nsnapshot_every = 0\nsnapshot_steps = []\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("method = \"fire\"\n"), std::string::npos);
}

TEST(SceneToml, RealsRoundTripExactly) {
  SceneSpec s = parse_scene(kMinimal2d);
  s.p_tilde = 0.1 + 0.2;  // 0.30000000000000004
  s.particles.stiffness = 1e22;
  s.contacts.min_overlap = 5e-324;
  EXPECT_EQ(parse_scene(to_toml(s)), s) << to_toml(s);
}

TEST(SceneSettings, EveryScalarSettingInCanonicalOrder) {
  const SceneSpec s = every_setting_changed();
  const auto settings = scalar_settings(s);
  std::set<std::string> keys;
  for (const auto& [key, value] : settings) EXPECT_TRUE(keys.insert(key).second) << key;

  // One entry per `key = value` line of the canonical TOML.
  std::size_t lines = 0;
  std::istringstream in(to_toml(s));
  for (std::string line; std::getline(in, line);) lines += line.find(" = ") != std::string::npos;
  EXPECT_EQ(settings.size(), lines);
  EXPECT_EQ(settings.size(), 40u);

  auto value_of = [&](std::string_view key) {
    for (const auto& [k, v] : settings) {
      if (k == key) return v;
    }
    ADD_FAILURE() << "no setting " << key;
    return SettingValue{};
  };
  EXPECT_EQ(settings.front().first, "dimension");
  EXPECT_EQ(value_of("dimension"), SettingValue(std::int64_t{3}));
  EXPECT_EQ(value_of("N"), SettingValue(std::int64_t{100}));
  EXPECT_EQ(value_of("p_tilde"), SettingValue(1e-3));
  EXPECT_EQ(value_of("seed"), SettingValue(std::int64_t{9223372036854775807}));
  EXPECT_EQ(value_of("relax.method"), SettingValue(std::string("damped_verlet")));
  EXPECT_EQ(value_of("relax.extrapolate"), SettingValue(false));
  EXPECT_EQ(value_of("relax.max_iterations"), SettingValue(std::int64_t{123456789012}));
  EXPECT_EQ(value_of("record"),
            SettingValue(std::string("shear_strain,contact_number,isostatic_contact_number,"
                                     "rattlers,contacts_made,contacts_broken")));
  EXPECT_EQ(value_of("output.snapshot_steps"), SettingValue(std::string("1,2,2000")));
}

TEST(SceneRunId, GoldenValue) {
  const SceneSpec s = parse_scene(kMinimal2d);
  const std::string id = run_id(s, 1);
  EXPECT_EQ(id.size(), 32u);
  EXPECT_EQ(id.find_first_not_of("0123456789abcdef"), std::string::npos);
  // Computed once, and checked against a separate implementation of the definition in
  // docs/scenes.md. A change here changes the id of every archived run.
  // The canonical scene gained prepare.method, prepare.force_tol and prepare.pressure_tol.
  EXPECT_EQ(id, "76fc6e6ab7711e728fc2682adaa7f4d2");
}

TEST(SceneRunId, DependsOnPhysicsAndSeedOnly) {
  const SceneSpec base = parse_scene(kMinimal2d);
  const std::string id = run_id(base, 1);
  EXPECT_EQ(run_id(base, 1), id);
  EXPECT_NE(run_id(base, 2), id);

  auto with = [&](std::string_view extra) { return run_id(parse_scene(minimal_with(extra)), 1); };
  EXPECT_NE(run_id(parse_scene("dimension = 2\nN = 66\np_tilde = 0.05\n"), 1), id);
  EXPECT_NE(run_id(parse_scene("dimension = 2\nN = 64\np_tilde = 0.050001\n"), 1), id);
  EXPECT_NE(with("[relax]\nmethod = \"damped_verlet\"\n"), id);
  EXPECT_NE(with("[relax.fire]\nf_alpha = 0.98\n"), id);

  // Output settings and spellings of the same values do not matter, and neither does spec.seed.
  EXPECT_EQ(with("[output]\nflush_every = 7\nsnapshot_every = 3\nprogress_every = 0\n"), id);
  EXPECT_EQ(with("seed = 99\n"), id);
  EXPECT_EQ(run_id(parse_scene("p_tilde = 5e-2\nN = 64\ndimension = 2\ngamma_max = 3\n"), 1), id);
  EXPECT_EQ(with("record = [\"max_force\", \"shear_strain\", \"stress_tensor\", \"pressure\", "
                 "\"p_tilde\", \"stress_ratio\", \"potential_energy\", \"packing_fraction\", "
                 "\"relax_iterations\", \"force_evaluations\"]\n"),
            id);
}

TEST(SceneValidate, AcceptsParsedAndRejectsBadStructs) {
  SceneSpec s = every_setting_changed();
  EXPECT_NO_THROW(validate(s));

  SceneSpec unset;
  EXPECT_EQ(error_of([&] { validate(unset); }).key(), "N");

  s.seed = 9223372036854775808ull;
  SceneError e = error_of([&] { validate(s, "cli"); });
  EXPECT_EQ(e.key(), "seed");
  EXPECT_EQ(std::string(e.what()).rfind("cli: seed: ", 0), 0u) << e.what();

  s = parse_scene(kMinimal2d);
  s.record = {"pressure", "shear_strain"};
  EXPECT_EQ(error_of([&] { validate(s); }).key(), "record[1]");
  s.record = {"pressure"};
  EXPECT_EQ(error_of([&] { validate(s); }).key(), "record");

  s = parse_scene(kMinimal2d);
  s.output.snapshot_steps = {5, 5};
  EXPECT_EQ(error_of([&] { validate(s); }).key(), "output.snapshot_steps[1]");

  s = parse_scene(kMinimal2d);
  s.p_tilde = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(error_of([&] { validate(s); }).key(), "p_tilde");
}

TEST(SceneMethod, Names) {
  EXPECT_EQ(to_string(RelaxMethod::kFire), "fire");
  EXPECT_EQ(to_string(RelaxMethod::kDampedVerlet), "damped_verlet");
  EXPECT_EQ(to_string(RelaxMethod::kNewton), "newton");
}

// ---------------------------------------------------------------------------------------------
// Shipped scenes and their documentation.

std::filesystem::path scenes_dir() { return std::filesystem::path(YS_TEST_DATA_DIR) / "scenes"; }

TEST(SceneFiles, EveryShippedSceneParses) {
  std::size_t count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(scenes_dir())) {
    if (entry.path().extension() != ".toml") continue;
    ++count;
    EXPECT_NO_THROW({
      const SceneSpec s = load_scene(entry.path());
      EXPECT_EQ(parse_scene(to_toml(s)), s);
    }) << entry.path();
  }
  EXPECT_GE(count, 4u);
}

TEST(SceneFiles, NamedScenesHaveTheirDocumentedSize) {
  const SceneSpec demo = load_scene(scenes_dir() / "demo-2d.toml");
  EXPECT_EQ(demo.dimension, 2);
  EXPECT_EQ(demo.N, 64);
  EXPECT_EQ(demo.n_steps(), 200);

  const SceneSpec quick2 = load_scene(scenes_dir() / "quick-2d.toml");
  EXPECT_EQ(quick2.dimension, 2);
  EXPECT_EQ(quick2.N, 256);
  EXPECT_EQ(quick2.gamma_max, 1.0);

  const SceneSpec quick3 = load_scene(scenes_dir() / "quick-3d.toml");
  EXPECT_EQ(quick3.dimension, 3);
  EXPECT_EQ(quick3.N, 128);
  EXPECT_EQ(quick3.prepare.phi_start, 0.4);

  const SceneSpec paper = load_scene(scenes_dir() / "paper-2d.toml");
  EXPECT_EQ(paper.N, 1024);
  EXPECT_EQ(paper.p_tilde, 0.05);
  EXPECT_EQ(paper.n_steps(), 30000);
  EXPECT_EQ(paper.relax.method, RelaxMethod::kDampedVerlet);
}

#ifdef YS_SOURCE_DIR
TEST(SceneFiles, ReferenceDocumentsEveryKey) {
  std::ifstream in(std::filesystem::path(YS_SOURCE_DIR) / "docs" / "scenes.md");
  ASSERT_TRUE(in) << "docs/scenes.md missing";
  std::stringstream text;
  text << in.rdbuf();
  for (const auto& [key, value] : scalar_settings(SceneSpec{})) {
    EXPECT_NE(text.str().find("`" + key + "`"), std::string::npos) << key << " is not documented";
  }
}
#endif

}  // namespace
}  // namespace sim::io
