// RunFileWriter under crashes: writer processes SIGKILLed at chosen and at random moments leave
// files holding every flushed row; resume continues them to files identical, dataset for
// dataset and bit for bit, to uninterrupted runs; corrupt checkpoint slots are skipped.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "h5/file.h"
#include "sim/io/run_file.h"
#include "sim/io/trajectory_schema.h"
#include "tests/io/sample_run.h"

namespace {

using sim::io::Checkpoint;
using sim::io::RunFileError;
using sim::io::RunFileReader;
using sim::io::RunFileWriter;
using sim::io::RunHeader;
using ::testing::HasSubstr;

constexpr int kFlushEvery = 8;
constexpr std::int64_t kTotalSteps = 120;
constexpr io_test::Cadence kCadence = {.snapshot_every = 5, .checkpoint_every = 13};

class RunFileCrash : public ::testing::Test {
 protected:
  RunFileCrash() {
    RunFileWriter writer = RunFileWriter::create(reference_, header_);
    io_test::write_steps(writer, 0, kTotalSteps, kCadence);
    writer.finish();
  }

  // Whatever steps the file holds must be the sample values: steps 0, 1, ... in order.
  static void expect_valid_prefix(const RunFileReader& reader, std::size_t at_least) {
    const RunHeader& h = reader.header();
    std::size_t offset = 0;
    for (const sim::io::SeriesSpec& s : h.series) {
      const std::size_t rows = reader.rows(s.name);
      EXPECT_GE(rows, at_least) << s.name;
      const std::vector<std::int64_t> steps = reader.steps(s.name);
      const std::vector<double> values = reader.read(s.name);
      ASSERT_EQ(steps.size(), rows);
      ASSERT_EQ(values.size(), rows * s.row_size());
      for (std::size_t r = 0; r < rows; ++r) {
        ASSERT_EQ(steps[r], static_cast<std::int64_t>(r)) << s.name;
        const std::vector<double> row = io_test::sample_row(h, steps[r]);
        for (std::size_t k = 0; k < s.row_size(); ++k) {
          ASSERT_EQ(values[r * s.row_size() + k], row[offset + k]) << s.name << " row " << r;
        }
      }
      offset += s.row_size();
    }
    const std::vector<std::int64_t> snapshots = reader.snapshot_steps();
    for (std::size_t i = 0; i < snapshots.size(); ++i) {
      ASSERT_EQ(snapshots[i], static_cast<std::int64_t>(i) * kCadence.snapshot_every);
      EXPECT_EQ(reader.read_snapshot(i).position,
                io_test::sample_snapshot(h, snapshots[i]).position);
    }
  }

  // Resumes `path_`, writes the rest of the run, and compares with the uninterrupted run.
  void resume_and_compare(std::int64_t expected_checkpoint_step) {
    Checkpoint checkpoint;
    RunFileWriter writer = RunFileWriter::resume(path_, &checkpoint);
    EXPECT_EQ(checkpoint.step, expected_checkpoint_step);
    EXPECT_EQ(checkpoint, io_test::sample_checkpoint(header_, checkpoint.step));
    EXPECT_FALSE(std::filesystem::exists(path_.string() + ".resume.tmp"));
    io_test::write_steps(writer, checkpoint.step + 1, kTotalSteps, kCadence);
    writer.finish();
    io_test::expect_same_files(path_, reference_);
  }

  io_test::TempDir dir_;
  std::filesystem::path path_ = dir_ / "run.h5";
  std::filesystem::path reference_ = dir_ / "reference.h5";
  RunHeader header_ = io_test::sample_header(2, kFlushEvery);
};

// The writer SIGKILLs itself with rows buffered, and with rows and a snapshot on disk after its
// last checkpoint.
TEST_F(RunFileCrash, KilledWriterLeavesEveryFlushedRow) {
  constexpr std::int64_t kKillAfter = 44;  // 45 rows appended; 40 flushed; checkpoints 12, 25, 38
  const pid_t child = io_test::spawn([&] {
    RunFileWriter writer = RunFileWriter::create(path_, header_);
    io_test::write_steps(writer, 0, kKillAfter + 1, kCadence);
    std::raise(SIGKILL);
  });
  const int status = io_test::wait_for(child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);

  const RunFileReader reader = RunFileReader::open(path_, sim::io::SchemaCheck::kStrict);
  EXPECT_FALSE(reader.complete());
  EXPECT_EQ(reader.header(), header_);
  expect_valid_prefix(reader, 40);
  for (const sim::io::SeriesSpec& s : header_.series) EXPECT_EQ(reader.rows(s.name), 40u);
  EXPECT_EQ(reader.snapshot_steps(), (std::vector<std::int64_t>{0, 5, 10, 15, 20, 25, 30, 35, 40}));
  ASSERT_TRUE(reader.checkpoint().has_value());
  EXPECT_EQ(*reader.checkpoint(), io_test::sample_checkpoint(header_, 38));
}

TEST_F(RunFileCrash, ResumeAfterKillIsBitIdenticalToAnUninterruptedRun) {
  const pid_t child = io_test::spawn([&] {
    RunFileWriter writer = RunFileWriter::create(path_, header_);
    io_test::write_steps(writer, 0, 45, kCadence);
    std::raise(SIGKILL);
  });
  io_test::wait_for(child);
  resume_and_compare(38);
}

TEST_F(RunFileCrash, ResumeAfterCleanStopAndAgainAfterASecondKill) {
  {  // stopped on request: rows flushed by the destructor, past the last checkpoint (25)
    RunFileWriter writer = RunFileWriter::create(path_, header_);
    io_test::write_steps(writer, 0, 30, kCadence);
  }
  const pid_t child = io_test::spawn([&] {
    Checkpoint checkpoint;
    RunFileWriter writer = RunFileWriter::resume(path_, &checkpoint);
    io_test::write_steps(writer, checkpoint.step + 1, 70, kCadence);
    std::raise(SIGKILL);
  });
  io_test::wait_for(child);
  resume_and_compare(64);
}

// The parent kills the writer at random moments: inside HDF5 calls, between a checkpoint's data
// and its checksum, during flushes. Every time the file opens, holds at least every row the
// writer had reported flushed, and resumes to the uninterrupted run's bytes.
TEST_F(RunFileCrash, KilledAtRandomMomentsThenResumed) {
  std::mt19937 random(20240607);
  for (int trial = 0; trial < 6; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    std::filesystem::remove(path_);
    io_test::Pipe report;
    const pid_t child = io_test::spawn([&] {
      report.close_read();
      RunFileWriter writer = RunFileWriter::create(path_, header_);
      const RunHeader& h = writer.header();
      for (std::int64_t step = 0; step < kTotalSteps; ++step) {
        writer.append(step, io_test::sample_row(h, step));
        if ((step + 1) % kFlushEvery == 0) report.send(step + 1);
        if (step % kCadence.snapshot_every == 0) writer.snapshot(io_test::sample_snapshot(h, step));
        if (step % kCadence.checkpoint_every == kCadence.checkpoint_every - 1) {
          writer.checkpoint(io_test::sample_checkpoint(h, step));
          report.send(-(step + 1));  // negative: a checkpoint of step -value - 1 is sealed
        }
      }
      for (;;) ::pause();  // wait to be killed, never finish
    });
    report.close_write();
    const std::int64_t threshold = std::uniform_int_distribution<std::int64_t>(16, 100)(random);
    std::int64_t flushed = 0;
    std::int64_t sealed = -1;
    std::int64_t message = 0;
    while (flushed < threshold && report.receive(&message)) {
      if (message > 0) flushed = std::max(flushed, message);
      if (message < 0) sealed = -message - 1;
    }
    std::this_thread::sleep_for(
        std::chrono::microseconds(std::uniform_int_distribution<int>(0, 3000)(random)));
    ::kill(child, SIGKILL);
    const int status = io_test::wait_for(child);
    ASSERT_TRUE(WIFSIGNALED(status)) << "writer exited on its own";
    while (report.receive(&message)) {  // reports sent before the kill landed
      if (message > 0) flushed = std::max(flushed, message);
      if (message < 0) sealed = -message - 1;
    }

    const RunFileReader reader = RunFileReader::open(path_);
    EXPECT_FALSE(reader.complete());
    expect_valid_prefix(reader, static_cast<std::size_t>(flushed));
    const std::optional<Checkpoint> checkpoint = reader.checkpoint();
    if (sealed < 0 && !checkpoint) continue;  // killed before the first checkpoint
    ASSERT_TRUE(checkpoint.has_value());
    EXPECT_GE(checkpoint->step, sealed);
    EXPECT_EQ(*checkpoint, io_test::sample_checkpoint(header_, checkpoint->step));
    resume_and_compare(checkpoint->step);
  }
}

// Opens the file read-write without SWMR and dies, as a writer killed inside finish() would.
TEST_F(RunFileCrash, WriterKilledInsideFinishLeavesAReadableFile) {
  {
    RunFileWriter writer = RunFileWriter::create(path_, header_);
    io_test::write_steps(writer, 0, 20, kCadence);
  }
  const pid_t child = io_test::spawn([&] {
    h5::File file = h5::File::open(path_, h5::OpenMode::kReadWrite);
    std::raise(SIGKILL);
  });
  io_test::wait_for(child);
  EXPECT_THROW(h5::File::open(path_, h5::OpenMode::kSwmrRead), h5::Error);
  EXPECT_THROW(h5::File::open(path_, h5::OpenMode::kReadOnly), h5::Error);
  const RunFileReader reader = RunFileReader::open(path_);
  EXPECT_FALSE(reader.complete());
  expect_valid_prefix(reader, 20);
}

class RunFileCheckpoint : public RunFileCrash {
 protected:
  // A stopped run with checkpoints at steps 12 (slot0) and 25 (slot1).
  void write_partial() {
    RunFileWriter writer = RunFileWriter::create(path_, header_);
    io_test::write_steps(writer, 0, 30, kCadence);
  }

  void overwrite(const std::string& dataset, std::size_t index, double value) {
    h5::File file = h5::File::open(path_, h5::OpenMode::kReadWrite);
    h5::Dataset d = file.root().open_dataset(dataset);
    std::vector<double> values = d.read_float64();
    values.at(index) = value;
    d.write(values);
  }
};

TEST_F(RunFileCheckpoint, CorruptNewestSlotFallsBackToTheOlder) {
  write_partial();
  ASSERT_EQ(RunFileReader::open(path_).checkpoint()->step, 25);
  overwrite("/checkpoint/slot1/position", 3, 0.5);
  const std::optional<Checkpoint> checkpoint = RunFileReader::open(path_).checkpoint();
  ASSERT_TRUE(checkpoint.has_value());
  EXPECT_EQ(*checkpoint, io_test::sample_checkpoint(header_, 12));
  resume_and_compare(12);
}

TEST_F(RunFileCheckpoint, CorruptChecksumOrExtraInvalidatesTheSlot) {
  write_partial();
  {
    h5::File file = h5::File::open(path_, h5::OpenMode::kReadWrite);
    h5::Dataset checksum = file.root().open_dataset("/checkpoint/slot1/checksum");
    std::vector<std::int64_t> value = checksum.read_int64();
    value[0] ^= 1;
    checksum.write(value);
  }
  EXPECT_EQ(RunFileReader::open(path_).checkpoint()->step, 12);
  overwrite("/checkpoint/slot0/extra", 2, -1.0);
  EXPECT_FALSE(RunFileReader::open(path_).checkpoint().has_value());
  try {
    RunFileWriter::resume(path_, nullptr);
    FAIL();
  } catch (const RunFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path_.string() + ": no valid checkpoint"));
  }
}

TEST_F(RunFileCheckpoint, ResumeRefusesACompleteRun) {
  try {
    RunFileWriter::resume(reference_, nullptr);
    FAIL();
  } catch (const RunFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("complete"));
  }
}

}  // namespace
