// Loading a snapshot from any file yieldscale reads: a run file (HDF5), a LAMMPS data file or
// an extended XYZ file, chosen by content (HDF5 signature) and extension (.xyz, .extxyz).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "sim/io/snapshot.h"

namespace app {

struct LoadedSnapshot {
  sim::io::Snapshot snapshot;
  std::string format;         // "run file", "lammps data", "extended xyz"
  double stiffness = 1.0;     // K of the run (run files), else 1
  double min_overlap = 1e-3;  // contact threshold of the run (run files), else the default
};

// step: for run files, the snapshot at that strain step (default: the last one stored); an
// error for other formats. dimension: for LAMMPS data files whose dimension is ambiguous.
LoadedSnapshot load_snapshot(const std::filesystem::path& path, std::optional<std::int64_t> step,
                             std::optional<int> dimension);

bool is_hdf5_file(const std::filesystem::path& path);

}  // namespace app
