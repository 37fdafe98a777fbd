// Study files: a sweep of scenes (dimension, sizes N, pressures p~, seeds) plus the settings of
// the analysis, fit and report stages, parsed once into a plain StudySpec.
//
//   [study]    name, runs (seeds per (N, p~)), seed_start (default 1)
//   [scene]    a base scene: any scene key (docs/scenes.md) except N, p_tilde and seed
//   [sweep]    N = [...], p_tilde = [...]  (both required, non-empty, no duplicates);
//              dimension = [2, 3] optionally sweeps the dimension too (else [scene] sets it)
//   [[variant]] optional, repeated: name, reference = true (exactly one), baseline = true (at
//              most one), and scene keys (tables allowed) applied over [scene]. Every sweep point
//              and seed is run once per variant, under runs/<name>/: how the same packings fare
//              with other relaxation settings (the accuracy study, docs/accuracy.md).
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
  std::string relative_path;  // e.g. runs/d2/p0.05/N128/seed0007.h5 (runs/<variant>/d2/...)
  std::string variant;        // empty in a study without variants
};

// A named set of scene overrides applied over [scene] (see [[variant]] above).
struct Variant {
  std::string name;
  bool reference = false;  // the tight run every other variant is compared with
  bool baseline = false;   // the usual settings: single-setting changes are read against it
  std::vector<std::string> overrides;  // dotted key=value, in file order
};

struct StudySpec {
  std::string name;
  std::string source_text;  // the study file as read (hashed into reports)
  int runs_per_point = 1;
  std::uint64_t seed_start = 1;
  std::vector<int> dimensions;  // empty: the [scene] sets the dimension
  std::vector<int> sizes;
  std::vector<double> pressures;
  std::vector<Variant> variants;  // empty: one run per sweep point and seed
  // key=value overrides for the later stages, in file order.
  std::vector<std::string> analysis;
  std::vector<std::string> fit;
  std::vector<std::string> report;
  // Every run, largest N first within each pressure (long runs start early in a pool); with
  // variants, the reference's runs first.
  std::vector<PlannedRun> runs;

  const Variant* reference() const {
    for (const auto& v : variants) {
      if (v.reference) return &v;
    }
    return nullptr;
  }
};

StudySpec load_study(const std::filesystem::path& path);
StudySpec parse_study(std::string_view text, std::string_view source_name);

// "runs/d2/p0.05/N128/seed0007.h5", or "runs/<variant>/d2/..." for a variant.
std::string run_relative_path(const sim::io::SceneSpec& scene, std::uint64_t seed,
                              std::string_view variant = {});

}  // namespace study
