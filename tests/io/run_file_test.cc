// RunFileWriter and RunFileReader in normal operation: round trips, H5MD layout, flush
// boundaries seen from another process, row-range reads, argument checks, and the errors for
// files that are not (valid) run files. Exact equality throughout: this is pure I/O.
#include "sim/io/run_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <csignal>
#include <fstream>
#include <string>
#include <vector>

#include "h5/file.h"
#include "sim/io/trajectory_schema.h"
#include "tests/io/sample_run.h"
#include "yieldscale/version.h"

namespace {

using sim::io::Checkpoint;
using sim::io::RunFileError;
using sim::io::RunFileReader;
using sim::io::RunFileWriter;
using sim::io::RunHeader;
using sim::io::Snapshot;
using ::testing::HasSubstr;

void expect_snapshot_eq(const Snapshot& a, const Snapshot& b) {
  EXPECT_EQ(a.dimension, b.dimension);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.strain, b.strain);
  EXPECT_EQ(a.box_lengths, b.box_lengths);
  EXPECT_EQ(a.offset, b.offset);
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.diameter, b.diameter);
}

// The rows the sample run wrote for steps [0, rows), split per series and flattened.
std::vector<double> expected_series(const RunHeader& h, std::size_t series, std::size_t rows) {
  std::size_t offset = 0;
  for (std::size_t i = 0; i < series; ++i) offset += h.series[i].row_size();
  std::vector<double> out;
  for (std::size_t step = 0; step < rows; ++step) {
    const std::vector<double> row = io_test::sample_row(h, static_cast<std::int64_t>(step));
    out.insert(out.end(), row.begin() + static_cast<std::ptrdiff_t>(offset),
               row.begin() + static_cast<std::ptrdiff_t>(offset + h.series[series].row_size()));
  }
  return out;
}

// Every series holds exactly steps [0, rows) with the sample values.
void expect_sample_rows(const RunFileReader& reader, std::size_t rows) {
  const RunHeader& h = reader.header();
  std::vector<std::int64_t> steps(rows);
  for (std::size_t i = 0; i < rows; ++i) steps[i] = static_cast<std::int64_t>(i);
  for (std::size_t i = 0; i < h.series.size(); ++i) {
    const std::string& name = h.series[i].name;
    ASSERT_EQ(reader.rows(name), rows) << name;
    EXPECT_EQ(reader.steps(name), steps) << name;
    EXPECT_EQ(reader.read(name), expected_series(h, i, rows)) << name;
  }
}

class RunFile : public ::testing::TestWithParam<int> {
 protected:
  int dimension() const { return GetParam(); }
  io_test::TempDir dir_;
  std::filesystem::path path_ = dir_ / "run.h5";
};

TEST_P(RunFile, RoundTripOfEverySeriesSnapshotAndCheckpoint) {
  const RunHeader header = io_test::sample_header(dimension());
  {
    RunFileWriter writer = RunFileWriter::create(path_, header);
    io_test::write_steps(writer, 0, 41);
    writer.finish();
  }
  const RunFileReader reader = RunFileReader::open(path_, sim::io::SchemaCheck::kStrict);
  EXPECT_TRUE(reader.complete());
  EXPECT_EQ(reader.schema_version(), schema::kVersion);
  EXPECT_EQ(reader.program_version(), yieldscale::kProgramVersion);
  EXPECT_EQ(reader.git_revision(), yieldscale::kGitRevision);
  EXPECT_EQ(reader.header(), header);
  expect_sample_rows(reader, 41);
  const std::vector<std::int64_t> snapshot_steps = {0, 5, 10, 15, 20, 25, 30, 35, 40};
  ASSERT_EQ(reader.snapshot_steps(), snapshot_steps);
  for (std::size_t i = 0; i < snapshot_steps.size(); ++i) {
    expect_snapshot_eq(reader.read_snapshot(i),
                       io_test::sample_snapshot(header, snapshot_steps[i]));
  }
  EXPECT_THROW(reader.read_snapshot(snapshot_steps.size()), RunFileError);
  const std::optional<Checkpoint> checkpoint = reader.checkpoint();
  ASSERT_TRUE(checkpoint.has_value());
  EXPECT_EQ(*checkpoint, io_test::sample_checkpoint(header, 38));  // steps 12, 25, 38
}

TEST_P(RunFile, H5mdLayout) {
  const RunHeader header = io_test::sample_header(dimension());
  {
    RunFileWriter writer = RunFileWriter::create(path_, header);
    io_test::write_steps(writer, 0, 6);
    writer.finish();
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Group root = file.root();
  EXPECT_EQ(root.open_group("/h5md").read_int64_vector_attribute("version"),
            (std::vector<std::int64_t>{1, 1}));
  EXPECT_EQ(root.open_group("/h5md/author").read_string_attribute("name"), "yieldscale");
  EXPECT_EQ(root.open_group("/h5md/creator").read_string_attribute("name"), "yieldscale");
  EXPECT_EQ(root.open_group("/h5md/creator").read_string_attribute("version"),
            yieldscale::kProgramVersion);
  const h5::Group box = root.open_group(schema::kBox);
  EXPECT_EQ(box.read_int64_attribute("dimension"), dimension());
  EXPECT_EQ(box.read_string_vector_attribute("boundary"),
            std::vector<std::string>(static_cast<std::size_t>(dimension()), "periodic"));
  const h5::Group parameters = root.open_group(schema::kParameters);
  EXPECT_EQ(parameters.read_int64_attribute(schema::kAttrSchemaVersion), schema::kVersion);
  EXPECT_EQ(parameters.read_int64_attribute(schema::kAttrComplete), 1);
  EXPECT_EQ(parameters.read_uint64_attribute(schema::kAttrSeed), header.seed);
  EXPECT_EQ(parameters.read_string_attribute(schema::kAttrScene), header.scene_toml);
  EXPECT_EQ(parameters.read_string_attribute(schema::kAttrRunId), header.run_id);
  EXPECT_EQ(parameters.read_int64_attribute("N"), 5);
  EXPECT_EQ(parameters.read_double_attribute("p_tilde"), 1e-3);
  EXPECT_EQ(parameters.read_string_attribute("relax.method"), "fire");
  EXPECT_TRUE(parameters.read_bool_attribute("record.snapshots"));
  EXPECT_EQ(root.open_dataset(schema::kSpecies).type(), h5::Type::kInt32);
  const auto d = static_cast<std::size_t>(dimension());
  // Box edges: rows of the cell matrix, the Lees-Edwards offset in the second row.
  const h5::Dataset edges = root.open_dataset("/particles/all/box/edges/value");
  ASSERT_EQ(edges.shape(), (std::vector<std::size_t>{2, d, d}));
  const Snapshot s = io_test::sample_snapshot(header, 5);
  std::vector<double> matrix(d * d, 0.0);
  matrix[0] = s.box_lengths[0];
  matrix[d] = s.offset;
  matrix[d + 1] = s.box_lengths[1];
  if (d == 3) matrix[8] = s.box_lengths[2];
  EXPECT_EQ(edges.read_float64(1, 1), matrix);
  EXPECT_EQ(root.open_dataset("/particles/all/position/value").shape(),
            (std::vector<std::size_t>{2, io_test::kParticles, d}));
  EXPECT_EQ(root.open_dataset("/observables/stress_tensor/value").shape(),
            (std::vector<std::size_t>{6, d, d}));
  EXPECT_EQ(root.open_dataset("/observables/relax_iterations/value").type(), h5::Type::kInt64);
  EXPECT_EQ(root.open_dataset("/observables/relax_iterations/step").read_int64(),
            (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5}));
}

TEST_P(RunFile, SameInputsGiveTheSameBytes) {
  const RunHeader header = io_test::sample_header(dimension());
  for (const char* name : {"a.h5", "b.h5"}) {
    RunFileWriter writer = RunFileWriter::create(dir_ / name, header);
    io_test::write_steps(writer, 0, 30);
    writer.finish();
  }
  io_test::expect_same_files(dir_ / "a.h5", dir_ / "b.h5");
}

INSTANTIATE_TEST_SUITE_P(Dimensions, RunFile, ::testing::Values(2, 3), [](const auto& param_info) {
  return std::to_string(param_info.param) + "d";
});

class RunFileIo : public ::testing::Test {
 protected:
  io_test::TempDir dir_;
  std::filesystem::path path_ = dir_ / "run.h5";
};

// A writer process and this reader process in lock step: after every append the readers see
// exactly the rows of the flushes so far; the writer finishes while a reader holds the file.
TEST_F(RunFileIo, RowsBecomeVisibleAtEachFlushBoundary) {
  constexpr int kFlushEvery = 5;
  constexpr std::int64_t kSteps = 23;
  const RunHeader header = io_test::sample_header(2, kFlushEvery, false);
  io_test::Pipe report;
  io_test::Pipe ack;
  const pid_t child = io_test::spawn([&] {
    report.close_read();
    ack.close_write();
    RunFileWriter writer = RunFileWriter::create(path_, header);
    std::int64_t go = 0;
    for (std::int64_t step = 0; step < kSteps; ++step) {
      writer.append(step, io_test::sample_row(header, step));
      report.send(step);
      if (!ack.receive(&go)) return;
    }
    writer.finish();
    report.send(-1);
  });
  report.close_write();
  ack.close_read();
  std::optional<RunFileReader> live;  // stays open across flushes and the writer's finish()
  std::int64_t step = 0;
  while (report.receive(&step) && step >= 0) {
    const auto flushed = static_cast<std::size_t>((step + 1) / kFlushEvery * kFlushEvery);
    if (!live && flushed > 0) live.emplace(RunFileReader::open(path_));
    if (live) expect_sample_rows(*live, flushed);  // the only reader: it refreshes
    {
      // A second reader in this process shares the first one's view, which is current.
      const RunFileReader fresh = RunFileReader::open(path_);
      EXPECT_FALSE(fresh.complete());
      expect_sample_rows(fresh, flushed);
    }
    ack.send(1);
  }
  const int status = io_test::wait_for(child);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "writer process failed";
  ASSERT_TRUE(live.has_value());
  expect_sample_rows(*live, kSteps);
  EXPECT_FALSE(live->complete());  // as of its open
  live.reset();                    // else the next open would share its view
  const RunFileReader done = RunFileReader::open(path_);
  EXPECT_TRUE(done.complete());
  expect_sample_rows(done, kSteps);
}

TEST_F(RunFileIo, DestructorWithoutFinishKeepsBufferedRows) {
  const RunHeader header = io_test::sample_header(2, 8);
  {
    RunFileWriter writer = RunFileWriter::create(path_, header);
    io_test::write_steps(writer, 0, 11);
  }
  const RunFileReader reader = RunFileReader::open(path_);
  EXPECT_FALSE(reader.complete());
  expect_sample_rows(reader, 11);
}

TEST_F(RunFileIo, RowRangesAtChunkBoundariesEqualWholeReads) {
  constexpr int kFlushEvery = 16;  // also the chunk length
  const RunHeader header = io_test::sample_header(3, kFlushEvery, false);
  {
    RunFileWriter writer = RunFileWriter::create(path_, header);
    io_test::write_steps(writer, 0, 100, {.snapshot_every = 1, .checkpoint_every = 37});
    writer.finish();
  }
  const RunFileReader reader = RunFileReader::open(path_);
  for (const sim::io::SeriesSpec& s : header.series) {
    const std::vector<double> whole = reader.read(s.name);
    const std::size_t k = s.row_size();
    ASSERT_EQ(whole.size(), 100 * k);
    for (const std::size_t block : {1u, 15u, 16u, 17u, 48u, 99u, 100u}) {
      std::vector<double> joined;
      for (std::size_t start = 0; start < 100; start += block) {
        const std::vector<double> part = reader.read(s.name, start, block);  // clipped at 100
        joined.insert(joined.end(), part.begin(), part.end());
      }
      EXPECT_EQ(joined, whole) << s.name << " block " << block;
    }
    for (const std::size_t start : {15u, 16u, 31u, 32u, 99u}) {
      EXPECT_EQ(reader.read(s.name, start, 2),
                std::vector<double>(
                    whole.begin() + static_cast<std::ptrdiff_t>(start * k),
                    whole.begin() +
                        static_cast<std::ptrdiff_t>(std::min<std::size_t>(start + 2, 100) * k)));
    }
    EXPECT_TRUE(reader.read(s.name, 100).empty());
    EXPECT_THROW(reader.read(s.name, 101), RunFileError);
  }
  EXPECT_THROW(reader.rows("no_such_series"), RunFileError);
}

TEST_F(RunFileIo, ArgumentsThatDoNotFitTheHeaderAreRejected) {
  const RunHeader header = io_test::sample_header(2, 8);
  RunFileWriter writer = RunFileWriter::create(path_, header);
  EXPECT_THROW(RunFileWriter::create(path_, header), RunFileError);  // exists
  std::vector<double> row = io_test::sample_row(header, 0);
  EXPECT_THROW(writer.append(0, std::span<const double>(row).first(row.size() - 1)),
               std::invalid_argument);
  row[1] = 2.5;  // relax_iterations is int64
  EXPECT_THROW(writer.append(0, row), std::invalid_argument);
  writer.append(0, io_test::sample_row(header, 0));
  writer.append(1, io_test::sample_row(header, 1));
  EXPECT_THROW(writer.append(1, io_test::sample_row(header, 1)), std::invalid_argument);
  Snapshot s = io_test::sample_snapshot(header, 1);
  s.position.pop_back();
  EXPECT_THROW(writer.snapshot(s), std::invalid_argument);
  s = io_test::sample_snapshot(header, 1);
  s.diameter[0] = 2.0;
  EXPECT_THROW(writer.snapshot(s), std::invalid_argument);
  EXPECT_THROW(writer.checkpoint(io_test::sample_checkpoint(header, 0)), std::invalid_argument);
  Checkpoint c = io_test::sample_checkpoint(header, 1);
  c.extra.push_back(0.0);
  EXPECT_THROW(writer.checkpoint(c), std::invalid_argument);
  writer.checkpoint(io_test::sample_checkpoint(header, 1));
  EXPECT_THROW(writer.checkpoint(io_test::sample_checkpoint(header, 1)), std::invalid_argument);
  writer.snapshot(io_test::sample_snapshot(header, 5));  // a snapshot ahead of the rows
  EXPECT_THROW(writer.checkpoint(io_test::sample_checkpoint(header, 4)), std::invalid_argument);
  writer.finish();
  EXPECT_THROW(writer.append(2, io_test::sample_row(header, 2)), std::logic_error);

  RunHeader bad = header;
  bad.species.pop_back();
  EXPECT_THROW(RunFileWriter::create(dir_ / "bad.h5", bad), std::invalid_argument);
  bad = header;
  bad.series.push_back(bad.series[0]);
  EXPECT_THROW(RunFileWriter::create(dir_ / "bad.h5", bad), std::invalid_argument);
  bad = header;
  bad.settings.emplace_back("scene", std::string("x"));
  EXPECT_THROW(RunFileWriter::create(dir_ / "bad.h5", bad), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "bad.h5"));
  // The scene's own seed key may repeat the header's seed; it is stored once.
  RunHeader seeded = io_test::sample_header(2, 8, false);
  seeded.seed = 7;
  seeded.settings.emplace_back("seed", std::int64_t{7});
  RunFileWriter::create(dir_ / "seeded.h5", seeded).finish();
  EXPECT_EQ(RunFileReader::open(dir_ / "seeded.h5").header().seed, 7u);
}

TEST_F(RunFileIo, NoCheckpointMeansNone) {
  const RunHeader header = io_test::sample_header(2, 8, false);
  RunFileWriter::create(path_, header).finish();
  const RunFileReader reader = RunFileReader::open(path_);
  EXPECT_FALSE(reader.checkpoint().has_value());
  expect_sample_rows(reader, 0);
  EXPECT_TRUE(reader.snapshot_steps().empty());
}

// Errors for files that are not valid run files name the file and the object.
class RunFileErrors : public RunFileIo {
 protected:
  void write_sample() {
    RunFileWriter writer = RunFileWriter::create(path_, io_test::sample_header(2, 8));
    io_test::write_steps(writer, 0, 20);
    writer.finish();
  }

  // Replaces or removes a dataset of the finished sample file with the raw C API.
  void delete_link(const std::string& path) {
    h5::File file = h5::File::open(path_, h5::OpenMode::kReadWrite);
    ASSERT_GE(H5Ldelete(file.id(), path.c_str(), H5P_DEFAULT), 0);
  }

  std::string open_error(sim::io::SchemaCheck check = sim::io::SchemaCheck::kLenient) {
    try {
      RunFileReader::open(path_, check);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "no error";
  }
};

TEST_F(RunFileErrors, MissingFile) {
  EXPECT_THAT(open_error(), HasSubstr(path_.string() + ": no such file"));
}

TEST_F(RunFileErrors, TextFileNamedH5) {
  std::ofstream(path_) << "step,value\n0,1.0\n";
  EXPECT_THAT(open_error(), HasSubstr(path_.string() + ": not an HDF5 file"));
}

TEST_F(RunFileErrors, Hdf5FileThatIsNotARunFile) {
  h5::File::create(path_).root().create_group("data");
  const std::string error = open_error();
  EXPECT_THAT(error, HasSubstr(path_.string() + ":/parameters"));
  EXPECT_THAT(error, HasSubstr("not a yieldscale run file"));
}

TEST_F(RunFileErrors, MissingDataset) {
  write_sample();
  delete_link("/observables/stress_tensor/value");
  const std::string error = open_error();
  EXPECT_THAT(error, HasSubstr(path_.string() + ":/observables/stress_tensor/value"));
  EXPECT_THAT(error, HasSubstr("missing"));
}

TEST_F(RunFileErrors, MissingCheckpointSlot) {
  write_sample();
  delete_link("/checkpoint/slot1/checksum");
  EXPECT_THAT(open_error(), HasSubstr(path_.string() + ":/checkpoint/slot1/checksum"));
}

TEST_F(RunFileErrors, ShapeMismatch) {
  write_sample();
  delete_link(std::string(schema::kSpecies));
  {
    h5::File file = h5::File::open(path_, h5::OpenMode::kReadWrite);
    file.root().create_fixed_dataset(schema::kSpecies, h5::Type::kInt32, {io_test::kParticles + 1});
  }
  const std::string error = open_error();
  EXPECT_THAT(error, HasSubstr(path_.string() + ":/particles/all/species"));
  EXPECT_THAT(error, HasSubstr("shape [6], expected [5]"));
}

TEST_F(RunFileErrors, WrongSchemaVersion) {
  write_sample();
  {
    h5::File file = h5::File::open(path_, h5::OpenMode::kReadWrite);
    file.root().open_group(schema::kParameters).set_int64_attribute(schema::kAttrSchemaVersion, 99);
  }
  EXPECT_EQ(RunFileReader::open(path_).schema_version(), 99);  // lenient: exposed
  const std::string error = open_error(sim::io::SchemaCheck::kStrict);
  EXPECT_THAT(error, HasSubstr(path_.string() + ": schema version 99"));
  EXPECT_THAT(error, HasSubstr("reads version " + std::to_string(schema::kVersion)));
  EXPECT_THROW(RunFileWriter::resume(path_, nullptr), RunFileError);
}

}  // namespace
