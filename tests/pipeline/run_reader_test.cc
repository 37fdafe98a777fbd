// RunReader: chunked reading equals whole reading at every block size (including the HDF5 chunk
// boundaries), files still being written, and each class of bad input.
#include "pipeline/run_reader.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <limits>

#include "h5/file.h"
#include "pipeline/archive.h"
#include "pipeline/run_analysis.h"
#include "sim/io/trajectory_schema.h"
#include "tests/pipeline/run_file_fixtures.h"
#include "tests/pipeline/series_helpers.h"
#include "tests/pipeline/test_paths.h"

namespace pipeline {
namespace {

using testing::FixtureRun;
using testing::TempDir;

constexpr std::int64_t kStates = 1001;

RunMeasures read_and_measure(const std::filesystem::path& path, std::size_t block_rows,
                             const MuGrid& grid, const RunAnalysisSettings& settings) {
  RunReaderOptions options;
  options.block_rows = block_rows;
  RunReader reader = RunReader::open(path, options);
  RunAnalysis analysis(grid, settings);
  StateBlock block;
  std::int64_t expected_first = 0;
  while (reader.next(block)) {
    EXPECT_EQ(block.first, expected_first);
    EXPECT_LE(block.size(), block_rows);
    expected_first += static_cast<std::int64_t>(block.size());
    analysis.accumulate(block);
  }
  EXPECT_EQ(expected_first, reader.n_states());
  return analysis.reduce();
}

void expect_same(const RunMeasures& a, const RunMeasures& b) {
  EXPECT_EQ(a.n_states, b.n_states);
  EXPECT_EQ(a.fraction, b.fraction);
  EXPECT_EQ(a.first_reach.n_reached, b.first_reach.n_reached);
  for (std::size_t j = 0; j < a.first_reach.gamma_ms.size(); ++j) {
    const double x = a.first_reach.gamma_ms[j];
    const double y = b.first_reach.gamma_ms[j];
    EXPECT_TRUE((std::isnan(x) && std::isnan(y)) || x == y);
  }
  EXPECT_EQ(a.excursions.count, b.excursions.count);
  EXPECT_EQ(a.excursions.sum, b.excursions.sum);
  EXPECT_EQ(a.slips.n_slips, b.slips.n_slips);
  EXPECT_EQ(a.slips.sum_stress_drop, b.slips.sum_stress_drop);
  EXPECT_EQ(a.slips.sum_energy_drop, b.slips.sum_energy_drop);
  EXPECT_EQ(a.slips.sum_contacts_changed, b.slips.sum_contacts_changed);
  EXPECT_EQ(a.contacts.n_states, b.contacts.n_states);
  EXPECT_EQ(a.contacts.sum, b.contacts.sum);
  EXPECT_EQ(a.contacts.bin_count, b.contacts.bin_count);
}

TEST(RunReader, ReadsHeaderAndEverySeries) {
  TempDir dir;
  FixtureRun run;
  run.seed = 7;
  const SyntheticSeries series = testing::fixture_series(run, kStates);
  testing::write_run_file(dir / "run.h5", run, series);
  const RunReader reader = RunReader::open(dir / "run.h5");
  const RunInfo& info = reader.info();
  EXPECT_EQ(info.key.dimension, 2);
  EXPECT_EQ(info.key.N, 64);
  EXPECT_EQ(info.key.p_tilde, 0.05);
  EXPECT_EQ(info.seed, 7u);
  EXPECT_EQ(info.schema_version, schema::kVersion);
  EXPECT_TRUE(info.complete);
  EXPECT_EQ(info.n_states, kStates);
  EXPECT_EQ(info.d_gamma, 1e-3);
  EXPECT_EQ(info.force_tol, 1e-6);
  EXPECT_FALSE(info.run_id.empty());
  EXPECT_TRUE(info.has_energy);
  EXPECT_TRUE(info.has_contacts);
  EXPECT_TRUE(info.has_contact_changes);
  EXPECT_EQ(info.settings.count("N"), 0u);          // swept
  EXPECT_EQ(info.settings.count("seed"), 0u);       // swept
  EXPECT_EQ(info.settings.at("d_gamma"), "0.001");  // checked across runs
}

TEST(RunReader, ChunkedReadingEqualsWholeReadingAtEveryBoundary) {
  TempDir dir;
  FixtureRun run;  // HDF5 chunks of flush_every = 100 rows
  const SyntheticSeries series = testing::fixture_series(run, kStates);
  testing::write_run_file(dir / "run.h5", run, series);
  const MuGrid grid;
  RunAnalysisSettings settings;
  settings.slip_threshold = 1e-5;
  const RunMeasures whole = read_and_measure(dir / "run.h5", kStates, grid, settings);
  EXPECT_EQ(whole.n_states, kStates);
  EXPECT_GT(whole.slips.n_slips, 0);
  for (const std::size_t block : {1, 2, 99, 100, 101, 199, 200, 201, 500, 1000, 1001, 4096}) {
    SCOPED_TRACE(block);
    expect_same(read_and_measure(dir / "run.h5", block, grid, settings), whole);
  }
  // And the file holds exactly the series: the same as analysing it in memory.
  testing::Series in_memory;
  for (std::int64_t i = 0; i < kStates; ++i)
    in_memory.gamma.push_back(1e-3 * static_cast<double>(i));
  in_memory.mu = series.mu;
  in_memory.energy = series.energy;
  const RunMeasures memory = testing::measure(in_memory, grid, settings);
  EXPECT_EQ(memory.fraction, whole.fraction);
  EXPECT_EQ(memory.excursions.count, whole.excursions.count);
  EXPECT_EQ(memory.slips.n_slips, whole.slips.n_slips);
}

TEST(RunReader, ComputesIsostaticContactsFromRattlersWhenNotRecorded) {
  TempDir dir;
  FixtureRun run;
  run.extra_overrides = {
      "record=[\"shear_strain\",\"stress_ratio\",\"contact_number\",\"rattlers\"]"};
  SyntheticSeries series = testing::fixture_series(run, 11);
  testing::write_run_file(dir / "run.h5", run, series);
  RunReader reader = RunReader::open(dir / "run.h5");
  EXPECT_TRUE(reader.info().has_contacts);
  EXPECT_FALSE(reader.info().has_energy);
  StateBlock block;
  ASSERT_TRUE(reader.next(block));
  for (std::size_t i = 0; i < block.size(); ++i) {
    const double active = 64.0 - static_cast<double>(series.rattlers[i]);
    EXPECT_NEAR(block.z_iso[i], 2.0 * (2.0 * active - 1.0) / active, 1e-12);
    EXPECT_EQ(block.z[i], series.z[i]);
  }
}

// A writer killed after 250 rows with flush_every = 100 leaves 200 flushed rows; one still
// running shows the rows flushed so far.
TEST(RunReader, ReadsTheFlushedPrefixOfARunBeingWrittenOrKilled) {
  TempDir dir;
  const std::filesystem::path path = dir / "partial.h5";
  FixtureRun run;
  const SyntheticSeries series = testing::fixture_series(run, 1001);
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // Only async-signal-safe calls are guaranteed after fork in a threaded parent; gtest's
    // parent is single-threaded here, so the writer may run normally.
    ::close(ready[0]);
    const sim::io::SceneSpec spec = testing::fixture_scene(run, 1001);
    sim::io::RunFileWriter writer =
        sim::io::RunFileWriter::create(path, sim::io::make_run_header(spec, run.seed));
    SyntheticSeries copy = series;
    const std::vector<sim::SeriesColumn> layout = sim::series_layout(spec);
    std::size_t width = 0;
    for (const auto& c : layout) width += c.width();
    std::vector<double> row(width, 0.0);
    for (std::int64_t i = 0; i < 250; ++i) {
      std::size_t at = 0;
      for (const auto& c : layout) {
        if (c.name == "shear_strain") row[at] = 1e-3 * static_cast<double>(i);
        if (c.name == "stress_ratio") row[at] = copy.mu[static_cast<std::size_t>(i)];
        if (c.name == "isostatic_contact_number") row[at] = 4.0;
        at += c.width();
      }
      writer.append(i, row);
    }
    const char byte = 1;
    (void)!::write(ready[1], &byte, 1);
    ::pause();  // killed by the parent
    ::_exit(0);
  }
  ::close(ready[1]);
  char byte = 0;
  ASSERT_EQ(::read(ready[0], &byte, 1), 1);
  {
    RunReader reader = RunReader::open(path);  // the writer is alive
    EXPECT_FALSE(reader.info().complete);
    EXPECT_EQ(reader.n_states(), 200);
    StateBlock block;
    std::int64_t states = 0;
    while (reader.next(block)) states += static_cast<std::int64_t>(block.size());
    EXPECT_EQ(states, 200);
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(ready[0]);
  RunReader killed = RunReader::open(path);
  EXPECT_FALSE(killed.info().complete);
  EXPECT_EQ(killed.n_states(), 200);
  // analyze skips it by default and analyses the prefix when asked.
  AnalysisSettings settings;
  EXPECT_THROW(
      {
        try {
          analyze_run(path, settings, 8192, true);
        } catch (const BadRunError& e) {
          EXPECT_EQ(e.problem(), RunProblem::kIncomplete);
          throw;
        }
      },
      BadRunError);
  EXPECT_EQ(analyze_run(path, settings, 64, false).measures.n_states, 200);
}

// Bad input: each class is a BadRunError with its problem and a message naming the file.
RunProblem problem_of(const std::filesystem::path& path) {
  try {
    RunReader reader = RunReader::open(path);
    StateBlock block;
    while (reader.next(block)) {
    }
  } catch (const BadRunError& e) {
    EXPECT_NE(std::string(e.what()).find(path.filename().string()), std::string::npos) << e.what();
    return e.problem();
  }
  ADD_FAILURE() << path << " was read without error";
  return RunProblem::kUnreadable;
}

void write_good(const std::filesystem::path& path, std::int64_t states = 301) {
  FixtureRun run;
  testing::write_run_file(path, run, testing::fixture_series(run, states));
}

TEST(RunReaderBadInput, MissingFileAndFolder) {
  TempDir dir;
  EXPECT_EQ(problem_of(dir / "absent.h5"), RunProblem::kUnreadable);
  std::filesystem::create_directory(dir / "folder.h5");
  EXPECT_EQ(problem_of(dir / "folder.h5"), RunProblem::kUnreadable);
}

TEST(RunReaderBadInput, NotHdf5) {
  TempDir dir;
  std::ofstream(dir / "text.h5") << "step,gamma,mu\n0,0,0\n";
  EXPECT_EQ(problem_of(dir / "text.h5"), RunProblem::kNotHdf5);
}

TEST(RunReaderBadInput, Truncated) {
  TempDir dir;
  write_good(dir / "truncated.h5", 3001);
  const auto size = std::filesystem::file_size(dir / "truncated.h5");
  std::filesystem::resize_file(dir / "truncated.h5", size / 2);
  EXPECT_EQ(problem_of(dir / "truncated.h5"), RunProblem::kCorrupt);
}

TEST(RunReaderBadInput, CorruptData) {
  TempDir dir;
  write_good(dir / "corrupt.h5", 3001);
  // Overwrite the second half of the file (compressed chunks and metadata) with garbage.
  const auto size = std::filesystem::file_size(dir / "corrupt.h5");
  {
    std::fstream file(dir / "corrupt.h5", std::ios::in | std::ios::out | std::ios::binary);
    file.seekp(static_cast<std::streamoff>(size / 2));
    const std::string garbage(size / 2 - 16, '\xA5');
    file.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  EXPECT_EQ(problem_of(dir / "corrupt.h5"), RunProblem::kCorrupt);
}

TEST(RunReaderBadInput, ForeignHdf5) {
  TempDir dir;
  {
    const std::lock_guard<std::mutex> lock(hdf5_mutex());
    h5::File file = h5::File::create(dir / "foreign.h5");
    h5::Group group = file.root().create_group("data");
    group.set_int64_attribute("answer", 42);
  }
  EXPECT_EQ(problem_of(dir / "foreign.h5"), RunProblem::kForeign);
}

TEST(RunReaderBadInput, WrongSchemaVersion) {
  TempDir dir;
  write_good(dir / "future.h5");
  {
    const std::lock_guard<std::mutex> lock(hdf5_mutex());
    h5::File file = h5::File::open(dir / "future.h5", h5::OpenMode::kReadWrite);
    file.root()
        .open_group(schema::kParameters)
        .set_int64_attribute(schema::kAttrSchemaVersion, schema::kVersion + 1);
  }
  EXPECT_EQ(problem_of(dir / "future.h5"), RunProblem::kSchemaVersion);
}

// A run file by hand, with only some of what a run file holds.
void write_partial_layout(const std::filesystem::path& path, bool with_stress_ratio, bool with_n) {
  const std::lock_guard<std::mutex> lock(hdf5_mutex());
  h5::File file = h5::File::create(path);
  h5::Group root = file.root();
  h5::Group parameters = root.create_group("parameters");
  parameters.set_int64_attribute(schema::kAttrSchemaVersion, schema::kVersion);
  parameters.set_string_attribute(schema::kAttrRunId, "abc");
  parameters.set_uint64_attribute(schema::kAttrSeed, 1);
  parameters.set_int64_attribute(schema::kAttrComplete, 1);
  parameters.set_int64_attribute("dimension", 2);
  if (with_n) parameters.set_int64_attribute("N", 16);
  parameters.set_double_attribute("p_tilde", 0.01);
  const std::vector<std::int64_t> steps = {0, 1, 2};
  const std::vector<double> values = {0.0, 0.1, 0.2};
  for (const char* name : {"shear_strain", "stress_ratio"}) {
    if (std::string(name) == "stress_ratio" && !with_stress_ratio) continue;
    h5::Group series = root.create_group(std::string("observables/") + name);
    series.create_fixed_dataset("step", h5::Type::kInt64, {3})
        .write(std::span<const std::int64_t>(steps));
    series.create_fixed_dataset("value", h5::Type::kFloat64, {3})
        .write(std::span<const double>(values));
  }
}

TEST(RunReaderBadInput, MissingDatasetOrAttribute) {
  TempDir dir;
  write_partial_layout(dir / "no_mu.h5", false, true);
  EXPECT_EQ(problem_of(dir / "no_mu.h5"), RunProblem::kMissingData);
  write_partial_layout(dir / "no_n.h5", true, false);
  EXPECT_EQ(problem_of(dir / "no_n.h5"), RunProblem::kMissingData);
  write_partial_layout(dir / "minimal.h5", true, true);
  RunReader minimal = RunReader::open(dir / "minimal.h5");  // the minimum is enough
  EXPECT_EQ(minimal.n_states(), 3);
}

TEST(RunReaderBadInput, NaNInASeriesNamesTheRow) {
  TempDir dir;
  FixtureRun run;
  SyntheticSeries series = testing::fixture_series(run, 301);
  series.mu[250] = std::numeric_limits<double>::quiet_NaN();
  testing::write_run_file(dir / "nan.h5", run, series);
  EXPECT_EQ(problem_of(dir / "nan.h5"), RunProblem::kNonFinite);
  try {
    RunReader reader = RunReader::open(dir / "nan.h5");
    StateBlock block;
    while (reader.next(block)) {
    }
  } catch (const BadRunError& e) {
    EXPECT_NE(std::string(e.what()).find("stress_ratio"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("row 250"), std::string::npos) << e.what();
  }
}

TEST(RunReaderBadInput, EmptyRun) {
  TempDir dir;
  FixtureRun run;
  const sim::io::SceneSpec spec = testing::fixture_scene(run, 11);
  sim::io::RunFileWriter writer =
      sim::io::RunFileWriter::create(dir / "empty.h5", sim::io::make_run_header(spec, 1));
  writer.finish();
  EXPECT_EQ(problem_of(dir / "empty.h5"), RunProblem::kEmpty);
}

TEST(RunReaderBadInput, StrainThatDoesNotIncrease) {
  TempDir dir;
  {
    write_partial_layout(dir / "flat.h5", true, true);
    const std::lock_guard<std::mutex> lock(hdf5_mutex());
    h5::File file = h5::File::open(dir / "flat.h5", h5::OpenMode::kReadWrite);
    const std::vector<double> flat = {0.0, 0.1, 0.1};
    file.root().open_dataset("observables/shear_strain/value").write(std::span<const double>(flat));
  }
  EXPECT_EQ(problem_of(dir / "flat.h5"), RunProblem::kInconsistent);
}

}  // namespace
}  // namespace pipeline
