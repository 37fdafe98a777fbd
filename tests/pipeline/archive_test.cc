// analyze(): incremental passes equal full passes, the cache follows file identity and settings,
// bad inputs are named and skipped (or fail with --strict), and mixed settings are refused.
#include "pipeline/archive.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "h5/file.h"
#include "pipeline/per_run_layer.h"
#include "tests/pipeline/run_file_fixtures.h"
#include "tests/pipeline/test_paths.h"

namespace pipeline {
namespace {

namespace fs = std::filesystem;
using testing::FixtureRun;
using testing::TempDir;

constexpr std::int64_t kStates = 601;

fs::path write_fixture(const fs::path& dir, int n, std::uint64_t seed,
                       std::vector<std::string> extra = {}) {
  FixtureRun run;
  run.N = n;
  run.seed = seed;
  run.extra_overrides = std::move(extra);
  const fs::path path = dir / ("d2-N" + std::to_string(n) + "-seed" + std::to_string(seed) + ".h5");
  testing::write_run_file(path, run, testing::fixture_series(run, kStates));
  return path;
}

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

AnalyzeRequest request_for(const std::vector<std::string>& inputs, const fs::path& out,
                           unsigned jobs = 2) {
  AnalyzeRequest r;
  r.inputs = inputs;
  r.out_dir = out;
  r.jobs = jobs;
  r.settings = parse_analysis_settings("", {"analysis.slip_threshold=1e-5"});
  return r;
}

// Every dataset of per_run.h5 as numbers, for comparing two passes.
std::vector<double> per_run_numbers(const fs::path& path) {
  const std::lock_guard<std::mutex> lock(hdf5_mutex());
  h5::File file = h5::File::open(path, h5::OpenMode::kReadOnly);
  std::vector<double> all;
  for (const char* name :
       {"mu", "runs/N", "runs/seed", "F/n_at_or_above", "gamma_ms/value", "gamma_slip/count",
        "gamma_slip/sum", "slips/histogram", "contacts/sum", "contacts/bin_count"}) {
    for (const double x : file.root().open_dataset(name).read_float64()) {
      all.push_back(std::isnan(x) ? -1e300 : x);  // censored gamma_ms: NaN compares unequal
    }
  }
  return all;
}

const std::vector<std::string> kTables = {
    "F.csv",          "gamma_slip.csv", "gamma_ms.csv",      "slips.csv",
    "slip_sizes.csv", "contacts.csv",   "contacts_gamma.csv"};

TEST(Analyze, IncrementalPassEqualsFullPass) {
  TempDir dir;
  fs::create_directories(dir / "runs");
  std::vector<fs::path> files;
  for (const int n : {16, 64}) {
    for (std::uint64_t seed = 1; seed <= 3; ++seed)
      files.push_back(write_fixture(dir / "runs", n, seed));
  }
  // Full pass over all six.
  const AnalyzeReport full = analyze(request_for({(dir / "runs").string()}, dir / "full"));
  ASSERT_EQ(full.exit_code, 0) << full.failure;
  EXPECT_EQ(full.runs.size(), 6u);
  EXPECT_EQ(full.tables.ensembles.size(), 2u);

  // Incremental: four runs first, then all six into the same output folder.
  fs::create_directories(dir / "some");
  for (std::size_t i : {0u, 2u, 3u, 5u})
    fs::copy_file(files[i], dir / "some" / files[i].filename());
  const AnalyzeReport first = analyze(request_for({(dir / "some").string()}, dir / "inc"));
  ASSERT_EQ(first.exit_code, 0);
  for (std::size_t i : {1u, 4u}) fs::copy_file(files[i], dir / "some" / files[i].filename());
  const AnalyzeReport second = analyze(request_for({(dir / "some").string()}, dir / "inc", 1));
  ASSERT_EQ(second.exit_code, 0);
  std::size_t cached = 0;
  for (const bool c : second.from_cache) cached += c;
  EXPECT_EQ(cached, 4u);  // only the two new runs were read
  EXPECT_EQ(second.states_read, 2 * kStates);

  // The same tables, byte for byte, whatever the order, worker processes and cache.
  for (const std::string& table : kTables) {
    SCOPED_TRACE(table);
    ASSERT_TRUE(fs::exists(dir / "full" / table));
    EXPECT_EQ(slurp(dir / "inc" / table), slurp(dir / "full" / table));
  }
  // Paths differ (runs/ vs some/); everything numeric in the per-run layer is equal.
  EXPECT_EQ(per_run_numbers(dir / "inc" / "per_run.h5"),
            per_run_numbers(dir / "full" / "per_run.h5"));

  // A third pass reads nothing.
  const AnalyzeReport third = analyze(request_for({(dir / "some").string()}, dir / "inc"));
  EXPECT_EQ(third.states_read, 0);
  EXPECT_EQ(slurp(dir / "inc" / "F.csv"), slurp(dir / "full" / "F.csv"));
}

TEST(Analyze, CacheIsInvalidatedBySettingsAndFileChanges) {
  TempDir dir;
  const fs::path run = write_fixture(dir.path(), 16, 1);
  AnalyzeRequest request = request_for({run.string()}, dir / "out");
  ASSERT_EQ(analyze(request).states_read, kStates);
  EXPECT_EQ(analyze(request).states_read, 0);
  request.settings = parse_analysis_settings("", {"gamma_cut=0.2"});
  EXPECT_EQ(analyze(request).states_read, kStates);  // other settings: re-read
  // A rewritten file (new size or time) is re-read.
  fs::remove(run);
  write_fixture(dir.path(), 16, 1, {"relax.force_tol=1e-7"});
  EXPECT_EQ(analyze(request).states_read, kStates);
  // A damaged cache entry is a miss, not an error.
  for (const auto& entry : fs::directory_iterator(dir / "out" / "cache")) {
    fs::resize_file(entry.path(), 20);
  }
  EXPECT_EQ(analyze(request).states_read, kStates);
}

TEST(Analyze, BadInputsAreNamedAndSkippedOrFailUnderStrict) {
  TempDir dir;
  fs::create_directories(dir / "runs" / "nested");
  write_fixture(dir / "runs", 16, 1);
  write_fixture(dir / "runs" / "nested", 16, 2);
  std::ofstream(dir / "runs" / "notes.h5") << "not HDF5";
  std::ofstream(dir / "runs" / "README.txt") << "not a run file name: ignored in folders";
  {
    FixtureRun run;
    run.N = 16;
    run.seed = 3;
    SyntheticSeries series = testing::fixture_series(run, kStates);
    series.mu[17] = std::numeric_limits<double>::infinity();
    testing::write_run_file(dir / "runs" / "inf.h5", run, series);
  }
  const AnalyzeReport report =
      analyze(request_for({(dir / "runs").string(), (dir / "absent.h5").string()}, dir / "out"));
  EXPECT_EQ(report.exit_code, 0);
  EXPECT_EQ(report.runs.size(), 2u);
  ASSERT_EQ(report.skipped.size(), 3u);
  std::map<std::string, RunProblem> problems;
  for (const SkippedInput& s : report.skipped)
    problems[fs::path(s.path).filename().string()] = s.problem;
  EXPECT_EQ(problems.at("absent.h5"), RunProblem::kUnreadable);
  EXPECT_EQ(problems.at("notes.h5"), RunProblem::kNotHdf5);
  EXPECT_EQ(problems.at("inf.h5"), RunProblem::kNonFinite);
  const std::string summary = format_summary(report, request_for({}, dir / "out"));
  EXPECT_NE(summary.find("not_hdf5"), std::string::npos) << summary;
  EXPECT_NE(summary.find("inf.h5"), std::string::npos) << summary;
  EXPECT_NE(slurp(dir / "out" / "tables.json").find("\"problem\": \"non_finite\""),
            std::string::npos);

  AnalyzeRequest strict = request_for({(dir / "runs").string()}, dir / "strict");
  strict.strict = true;
  const AnalyzeReport failed = analyze(strict);
  EXPECT_EQ(failed.exit_code, 2);
  EXPECT_FALSE(fs::exists(dir / "strict" / "F.csv"));
}

TEST(Analyze, NothingUsableIsBadInput) {
  TempDir dir;
  std::ofstream(dir / "a.h5") << "x";
  EXPECT_EQ(analyze(request_for({(dir / "a.h5").string()}, dir / "out")).exit_code, 2);
  EXPECT_EQ(analyze(request_for({(dir / "none*.h5").string()}, dir / "out")).exit_code, 2);
}

TEST(Analyze, GlobsExpandAndTheOutputFolderIsNotAnInput) {
  TempDir dir;
  write_fixture(dir.path(), 16, 1);
  write_fixture(dir.path(), 16, 2);
  const AnalyzeReport first = analyze(request_for({dir.path().string()}, dir / "out"));
  ASSERT_EQ(first.exit_code, 0);
  // out/per_run.h5 is inside the input folder now; it must not be taken for a run.
  const AnalyzeReport again = analyze(request_for({dir.path().string()}, dir / "out"));
  EXPECT_EQ(again.runs.size(), 2u);
  EXPECT_TRUE(again.skipped.empty());
  const AnalyzeReport globbed =
      analyze(request_for({(dir / "d2-N16-seed*.h5").string()}, dir / "out2"));
  EXPECT_EQ(globbed.runs.size(), 2u);
}

TEST(Analyze, RefusesMixedNonSweptSettingsUnlessAllowed) {
  TempDir dir;
  write_fixture(dir.path(), 16, 1);
  write_fixture(dir.path(), 16, 2);
  write_fixture(dir.path(), 16, 3, {"relax.force_tol=1e-7"});
  AnalyzeRequest request = request_for({dir.path().string()}, dir / "out");
  const AnalyzeReport refused = analyze(request);
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_TRUE(refused.refused_mixed);
  // relax.force_tol, and prepare.force_tol which follows it when not set.
  ASSERT_EQ(refused.mixed.size(), 2u);
  EXPECT_EQ(refused.mixed[0].key, "prepare.force_tol");
  EXPECT_EQ(refused.mixed[1].key, "relax.force_tol");
  EXPECT_NE(refused.mixed[1].example_path.find("seed3"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "out" / "F.csv"));
  request.settings.allow_mixed = true;
  const AnalyzeReport pooled = analyze(request);
  EXPECT_EQ(pooled.exit_code, 0);
  EXPECT_EQ(pooled.runs.size(), 3u);
  EXPECT_NE(slurp(dir / "out" / "tables.json").find("relax.force_tol"), std::string::npos);
}

}  // namespace
}  // namespace pipeline
