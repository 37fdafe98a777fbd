// Run files: the H5MD 1.1 file one simulation run writes (RunFileWriter) and its reader
// (RunFileReader). Layout and names: sim/io/trajectory_schema.h.
//
// One file per run, written by one process, readable by other processes while it is written,
// and crash-safe:
//   - every object is created up front, then the file enters SWMR write mode, so a writer killed
//     at any moment (SIGKILL, node failure of the process) leaves a file that opens and holds
//     every row flushed before the kill;
//   - rows are buffered in memory and flushed every `flush_every` rows (at multiples of it, so
//     that each compressed chunk is written once), at each snapshot and checkpoint, and at
//     finish();
//   - checkpoints go to two alternating slots, each sealed by a checksum written after its data,
//     so a kill while writing one leaves the other valid;
//   - /parameters attribute `complete` turns 1 only after everything else is closed.
// Resuming rewrites the file's valid prefix into a fresh file and atomically replaces the old
// one, so a resumed run's datasets hold the same bytes as an uninterrupted run's.
//
// Not here: what to record or when (sim/io/h5md_sink.h and the protocol decide), and analysis
// (the pipeline reads series through RunFileReader in chunks). Durability against power loss:
// flushes hand data to the operating system; only resume fsyncs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "sim/io/snapshot.h"

namespace sim::io {

enum class SeriesType { kFloat64, kInt64 };

// One observable series: /observables/<name>/{step, value}, value of shape [T, row_shape...].
struct SeriesSpec {
  std::string name;
  SeriesType type = SeriesType::kFloat64;
  std::vector<std::size_t> row_shape;  // {} scalar, {d, d} tensor

  std::size_t row_size() const;  // numbers per row: product of row_shape (1 for a scalar)
  bool operator==(const SeriesSpec&) const = default;
};

using AttributeValue = std::variant<bool, std::int64_t, double, std::string>;

// Everything a run file holds besides its rows, snapshots and checkpoints.
struct RunHeader {
  std::string scene_toml;  // resolved scene as TOML text
  std::uint64_t seed = 0;
  std::string run_id;  // hex string
  int dimension = 2;   // 2 or 3
  // Every scalar scene setting under its dotted key, stored as /parameters attributes. Keys
  // must not repeat the reserved attribute names (schema_version, program_version,
  // git_revision, run_id, seed, scene, complete), except a "seed" equal to `seed`, which is
  // then not stored twice (and not returned by the reader).
  std::vector<std::pair<std::string, AttributeValue>> settings;
  std::vector<double> diameter;    // N, in D_s
  std::vector<int> species;        // N, 0 small 1 large
  std::vector<SeriesSpec> series;  // in the order rows are appended
  bool snapshots = false;          // create /particles/all/{position, box/edges} time series
  // Rows buffered in memory between flushes; also the chunk length of the series datasets.
  // Values of about 100 or more keep chunks large enough to compress and read well.
  int flush_every = 100;
  std::size_t checkpoint_extra = 0;   // size of Checkpoint::extra, fixed for the run
  std::string author = "yieldscale";  // H5MD /h5md/author name

  bool operator==(const RunHeader&) const = default;
};

// Exact-resume state at the end of step `step`.
struct Checkpoint {
  std::int64_t step = -1;
  std::vector<double> position;     // N * d
  std::vector<double> box_lengths;  // d
  double strain = 0.0;
  std::vector<double> extra;  // opaque solver/predictor state, RunHeader::checkpoint_extra long

  bool operator==(const Checkpoint&) const = default;
};

// A run file is missing, not HDF5, not a run file, of another schema version, or its contents
// do not fit together. what() names the file and the object.
class RunFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes one run file. Move-only. Every member throws RunFileError or h5::Error (both
// std::runtime_error) on I/O failures and std::invalid_argument on arguments that do not fit
// the header; after an I/O failure the file is in the state of its last successful flush.
class RunFileWriter {
 public:
  // Creates `path` (throws if it exists), writes the header and every object the run will
  // need, and enters SWMR write mode. The file is built as path + ".create.tmp" and linked to
  // `path` once complete and flushed, so `path` is always a readable run file. Throws
  // std::invalid_argument on an inconsistent header.
  static RunFileWriter create(const std::filesystem::path& path, const RunHeader& header);

  // Reopens a partial run: reads its newest valid checkpoint, writes a fresh file holding the
  // header and the rows and snapshots the file held when that checkpoint was written (the same
  // bytes; all have steps <= checkpoint.step), replaces the old file atomically (write
  // path + ".resume.tmp", fsync, rename, fsync the folder) and returns the writer ready to
  // append step checkpoint.step + 1; *checkpoint receives the checkpoint (pass nullptr to
  // ignore it). Rows and snapshots written after the checkpoint are dropped. Both checkpoint
  // slots are carried over, so later checkpoints alternate as in an uninterrupted run. Throws
  // RunFileError if the file is complete, has no valid checkpoint, lacks rows the checkpoint
  // vouches for, or is of another schema version. No other process may be writing the file.
  static RunFileWriter resume(const std::filesystem::path& path, Checkpoint* checkpoint);

  RunFileWriter(RunFileWriter&&) noexcept;
  RunFileWriter& operator=(RunFileWriter&&) noexcept;
  RunFileWriter(const RunFileWriter&) = delete;
  RunFileWriter& operator=(const RunFileWriter&) = delete;
  // Without finish(): writes the buffered rows (errors are swallowed) and closes; the file stays
  // incomplete and resumable.
  ~RunFileWriter();

  const std::filesystem::path& path() const;
  const RunHeader& header() const;

  // Buffers one row for `step`: the values of every series in header order, concatenated
  // (int64 series as exactly representable doubles). Steps must increase. Flushes when the
  // number of rows in the file reaches a multiple of flush_every.
  void append(std::int64_t step, std::span<const double> row);

  // Writes a configuration to /particles/all (position, box/edges, box/shear_strain) and
  // flushes. Requires header().snapshots, steps increasing, s.dimension and sizes matching the
  // header, and s.diameter empty or equal to the header's (diameters are stored once). Box
  // edges are the rows of the cell matrix: (Lx, 0, 0), (offset, Ly, 0), (0, 0, Lz) (2x2 in 2D).
  void snapshot(const Snapshot& s);

  // Writes the buffered rows, then the checkpoint (with the number of rows and snapshots now in
  // the file) into the older slot, flushes, then its checksum (64-bit FNV-1a over all of it),
  // and flushes again. Requires c.step >= the steps of every row and snapshot so far and > the
  // previous checkpoint's step, and sizes matching the header.
  void checkpoint(const Checkpoint& c);

  // Writes the buffered rows, closes the file, reopens it (not SWMR: attributes must not change
  // under SWMR) and sets /parameters attribute complete = 1, the last write. The writer
  // accepts no further calls, also when this throws.
  void finish();

 private:
  struct Impl;
  explicit RunFileWriter(std::unique_ptr<Impl> impl);
  // The state, after checking the writer is neither moved-from nor finished.
  Impl& live(const char* call);
  std::unique_ptr<Impl> impl_;
};

enum class SchemaCheck {
  kLenient,  // open any schema version; schema_version() tells which
  kStrict,   // throw RunFileError unless schema_version() == schema::kVersion
};

// Reads a run file: complete, still being written by another process, or left by a killed
// writer (then only the flushed prefix is seen). Move-only. Throws RunFileError naming the file
// and object when the file is missing, not HDF5, lacks a group or dataset, or holds shapes that
// do not fit the header; HDF5 failures throw h5::Error.
//
// Files still being written: each query first picks up what the writer has flushed since, as
// long as this reader is the only handle of the file in this process. HDF5 1.10 shares one
// view of a file between all its opens in a process and cannot refresh one safely, so while
// several are open none refreshes: they all see the file as of the last refresh or open.
class RunFileReader {
 public:
  static RunFileReader open(const std::filesystem::path& path,
                            SchemaCheck check = SchemaCheck::kLenient);

  RunFileReader(RunFileReader&&) noexcept;
  RunFileReader& operator=(RunFileReader&&) noexcept;
  RunFileReader(const RunFileReader&) = delete;
  RunFileReader& operator=(const RunFileReader&) = delete;
  ~RunFileReader();

  const std::filesystem::path& path() const;
  // Reconstructed from the file: series specs from the datasets present, in creation order.
  const RunHeader& header() const;
  bool complete() const;  // as of open()
  int schema_version() const;
  std::string program_version() const;
  std::string git_revision() const;

  // Rows of a series readable now (a series' step and value datasets may differ by a row after
  // a kill; the shorter counts). Throws RunFileError for an unknown series.
  std::size_t rows(std::string_view series) const;
  std::vector<std::int64_t> steps(std::string_view series) const;
  // Rows [start, start + count) flattened (count is clipped at rows()); int64 series are
  // converted to double. Throws if start > rows().
  std::vector<double> read(std::string_view series, std::size_t start = 0,
                           std::size_t count = std::numeric_limits<std::size_t>::max()) const;

  std::vector<std::int64_t> snapshot_steps() const;  // empty without snapshots
  Snapshot read_snapshot(std::size_t index) const;   // index into snapshot_steps()

  // The newest checkpoint whose checksum verifies, if any.
  std::optional<Checkpoint> checkpoint() const;

 private:
  friend class RunFileWriter;
  struct Impl;
  explicit RunFileReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace sim::io
