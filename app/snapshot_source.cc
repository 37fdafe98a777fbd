#include "app/snapshot_source.h"

#include <algorithm>
#include <cstring>
#include <fstream>

#include "app/command.h"
#include "sim/io/extxyz.h"
#include "sim/io/lammps_data.h"
#include "sim/io/run_file.h"

namespace app {

bool is_hdf5_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char signature[8] = {};
  in.read(signature, sizeof signature);
  return in.gcount() == 8 && std::memcmp(signature, "\x89HDF\r\n\x1a\n", 8) == 0;
}

namespace {

double setting_or(const sim::io::RunHeader& h, const std::string& key, double fallback) {
  for (const auto& [k, v] : h.settings) {
    if (k == key) {
      if (const double* d = std::get_if<double>(&v)) return *d;
      if (const std::int64_t* i = std::get_if<std::int64_t>(&v)) return static_cast<double>(*i);
    }
  }
  return fallback;
}

}  // namespace

LoadedSnapshot load_snapshot(const std::filesystem::path& path, std::optional<std::int64_t> step,
                             std::optional<int> dimension) {
  if (!std::filesystem::exists(path)) throw UsageError(path.string() + ": no such file");
  LoadedSnapshot out;
  if (is_hdf5_file(path)) {
    const auto reader = sim::io::RunFileReader::open(path);
    const auto steps = reader.snapshot_steps();
    if (steps.empty()) {
      throw UsageError(path.string() + " holds no snapshot (the scene recorded none)");
    }
    std::size_t index = steps.size() - 1;
    if (step) {
      const auto it = std::find(steps.begin(), steps.end(), *step);
      if (it == steps.end()) {
        std::string list;
        for (auto s : steps) list += (list.empty() ? "" : ", ") + std::to_string(s);
        throw UsageError(path.string() + " has no snapshot at step " + std::to_string(*step) +
                         " (snapshots at steps " + list + ")");
      }
      index = static_cast<std::size_t>(it - steps.begin());
    }
    out.snapshot = reader.read_snapshot(index);
    out.format = "run file";
    out.stiffness = setting_or(reader.header(), "particles.stiffness", 1.0);
    out.min_overlap = setting_or(reader.header(), "contacts.min_overlap", out.min_overlap);
    return out;
  }
  if (step) throw UsageError("--step applies to run files only, not to " + path.string());
  const auto ext = path.extension().string();
  if (ext == ".xyz" || ext == ".extxyz") {
    out.snapshot = sim::io::read_extxyz(path);
    out.format = "extended xyz";
  } else {
    out.snapshot = sim::io::read_lammps_data(path, dimension);
    out.format = "lammps data";
  }
  return out;
}

}  // namespace app
