// Study files: a sweep of scenes (dimension, sizes N, pressures p~, seeds) plus the settings of
// the analysis, fit and report stages, parsed once into a plain StudySpec.
//
//   [study]    name, runs (seeds per (N, p~)), seed_start (default 1)
//   [scene]    a base scene: any scene key (docs/scenes.md) except N, p_tilde and seed
//   [sweep]    N = [...], p_tilde = [...]  (both required, non-empty, no duplicates)
//   [analysis] passed to `yieldscale analyze` as --set analysis.<key>=<value>
//   [fit]      passed to `yieldscale fit` as --set fit.<key>=<value>
//   [report]   passed to `yieldscale report`
//
// Every scene of the sweep is validated before any work; an error names the study file, the
// sweep point and the key. Not here: running anything (study/workspace.h, app/).
#pragma once

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/io/scene.h"

namespace study {

class StudyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One run of a study: a scene, a seed and where its run file lives in the workspace.
struct PlannedRun {
  std::size_t index = 0;
  sim::io::SceneSpec scene;  // with scene.seed == seed
  std::uint64_t seed = 0;
  std::string run_id;
  std::string relative_path;  // e.g. runs/d2/p0.05/N128/seed0007.h5
};

struct StudySpec {
  std::string name;
  std::string source_text;  // the study file as read (hashed into reports)
  int runs_per_point = 1;
  std::uint64_t seed_start = 1;
  std::vector<int> sizes;
  std::vector<double> pressures;
  // key=value overrides for the later stages, in file order.
  std::vector<std::string> analysis;
  std::vector<std::string> fit;
  std::vector<std::string> report;
  // Every run, largest N first within each pressure (long runs start early in a pool).
  std::vector<PlannedRun> runs;
};

StudySpec load_study(const std::filesystem::path& path);
StudySpec parse_study(std::string_view text, std::string_view source_name);

// "d2/p0.05/N128/seed0007.h5" under runs/.
std::string run_relative_path(const sim::io::SceneSpec& scene, std::uint64_t seed);

}  // namespace study
