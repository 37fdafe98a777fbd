// RunReader: streams one run file's series as blocks of states, with bounded memory.
//
// It opens a run file (sim/io/trajectory_schema.h), checks that it is one (a /parameters group
// with the schema version this program reads, the ensemble attributes dimension, N and p_tilde,
// the shear_strain and stress_ratio series as 1-D numeric datasets), reads the attributes into
// a RunInfo (the settings from the resolved scene) and then hands out the states in blocks of
// `block_rows`. Series stored with shuffle + deflate (as run files are) are read as stored
// chunk bytes and decoded outside HDF5 (chunk_codec.h), others by hyperslab reads. Memory is
// O(block_rows + chunk rows) per series, whatever the run length.
//
// Files still being written are read as their flushed prefix: the run's length is the shortest
// extent of the series used (and of shear_strain's steps), as of open(); `complete` in RunInfo
// says whether that is the whole run. In a complete run every series must have the same length.
//
// Every defect throws BadRunError naming the file, the object and what is wrong, classified by
// RunProblem: a file that is not HDF5, truncated or corrupt, not a run file, of another schema
// version, missing a dataset, with a shape that does not fit, non-finite values (reported with
// the row), steps or strains that do not increase, or no states at all. A problem found while
// streaming (a NaN in row 20,000) is thrown by next(): nothing read before it may be used.
//
// Threads: HDF5 is used from one thread at a time; RunReader takes hdf5_mutex() around every
// HDF5 call (opening, reading, closing), so readers on different threads may run concurrently
// and only their HDF5 calls (not the decompression) are serialised.
//
// Not here: analysis, or the policy on incomplete runs (analyze decides).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <string_view>

#include "pipeline/run_result.h"
#include "pipeline/state_block.h"

namespace pipeline {

enum class RunProblem {
  kUnreadable,     // missing, a folder, or not readable
  kNotHdf5,        // no HDF5 signature
  kCorrupt,        // HDF5 fails to open or read it: truncated or damaged
  kForeign,        // HDF5, but not a yieldscale run file
  kSchemaVersion,  // a run file of another schema version
  kMissingData,    // a required dataset or attribute is missing
  kBadShape,       // a dataset or attribute of the wrong shape or type
  kBadValue,       // an attribute with an impossible value (dimension 4, N = 0, ...)
  kNonFinite,      // NaN or infinity in a series
  kInconsistent,   // steps or strains not increasing, series of different lengths
  kEmpty,          // no states
  kIncomplete,     // not complete (still being written, or its writer was killed)
  kMixedSettings,  // non-swept settings differ from the other runs'
};

// Short stable name of a problem ("corrupt", "schema_version", ...), as the summary prints it.
std::string_view to_string(RunProblem problem);

class BadRunError : public std::runtime_error {
 public:
  BadRunError(RunProblem problem, const std::string& message)
      : std::runtime_error(message), problem_(problem) {}
  RunProblem problem() const { return problem_; }

 private:
  RunProblem problem_;
};

// The lock around every HDF5 call of the pipeline (the HDF5 library is not used concurrently).
std::mutex& hdf5_mutex();

struct RunReaderOptions {
  std::size_t block_rows = 8192;  // states per block, >= 1
  bool read_pressure = false;     // the analysis does not need it
  bool read_energy = true;        // for slip energy drops, when recorded
  bool read_contacts = true;      // Z, Z_iso and contact changes, when recorded
};

class RunReader {
 public:
  // Throws BadRunError.
  static RunReader open(const std::filesystem::path& path, const RunReaderOptions& options = {});

  RunReader(RunReader&&) noexcept;
  RunReader& operator=(RunReader&&) noexcept;
  ~RunReader();

  // slip_threshold is left NaN: it is an analysis setting.
  const RunInfo& info() const;
  std::int64_t n_states() const { return info().n_states; }

  // Fills `block` with the next states (views valid until the next call) and returns true, or
  // returns false after the last state. Throws BadRunError on a defect in the rows read.
  bool next(StateBlock& block);

 private:
  struct Impl;
  explicit RunReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pipeline
