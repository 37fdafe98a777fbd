// Archive analysis: the work of `yieldscale analyze`, from a list of inputs to the tables.
//
//   1. Inputs: files, folders (searched recursively for *.h5, *.hdf5 and *.h5md, skipping the
//      output folder) and glob patterns, deduplicated by canonical path.
//   2. Per run, in parallel over files (worker processes, worker_pool.h): the cached result if
//      the file's identity and the analysis settings are unchanged (ResultCache), else
//      RunReader -> RunAnalysis. A file that cannot be analysed is skipped with its problem and
//      reason (also when the worker reading it crashes); so is an incomplete run unless
//      include_incomplete is set.
//   3. Runs whose non-swept settings differ (d_gamma, relax.force_tol, ...) are refused, unless
//      allow_mixed is set; the differing keys are reported either way.
//   4. Ensemble aggregation over the runs sorted by (ensemble, path), so the tables depend only
//      on the set of runs: an incremental pass gives the same tables as a full one.
//   5. Outputs in the output folder: the CSV tables (table_writer.h), per_run.h5 (the per-run
//      layer, per_run_layer.h), tables.json (provenance) and cache/.
//
// Outcome and exit code: 0 when tables were written; 2 (bad input) when no run is usable, when
// runs are refused as mixed, or with `strict` when anything was skipped (then nothing is
// written); runtime failures (an output folder that cannot be written) throw. With jobs > 1,
// analyze() forks: call it while no other thread of the process uses HDF5.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/analysis_settings.h"
#include "pipeline/ensemble.h"
#include "pipeline/run_reader.h"
#include "pipeline/run_result.h"

namespace pipeline {

struct AnalyzeRequest {
  std::vector<std::string> inputs;  // files, folders, glob patterns
  std::filesystem::path out_dir;
  AnalysisSettings settings;
  std::string settings_source = "defaults";  // the study file, for provenance
  std::vector<std::string> overrides;        // the --set assignments, for provenance
  unsigned jobs = 0;  // parallel worker processes over files (worker_pool.h); 0: one per
                      // hardware thread; 1: in this process
  bool strict = false;
  bool use_cache = true;
  std::size_t block_rows = 8192;
  std::string command_line;  // echoed into tables.json
  // Called after each run with (runs done, runs total, states read so far), in this process.
  std::function<void(std::size_t, std::size_t, std::int64_t)> progress;
};

struct SkippedInput {
  std::string path;
  RunProblem problem = RunProblem::kUnreadable;
  std::string reason;
};

// A non-swept setting whose value differs between runs: value -> number of runs ("<absent>" for
// runs without it).
struct MixedSetting {
  std::string key;
  std::vector<std::pair<std::string, std::int64_t>> values;
  std::string example_path;  // a run holding the less common value
};

struct AnalyzeReport {
  std::vector<RunResult> runs;   // used, sorted by (ensemble, path)
  std::vector<bool> from_cache;  // per run
  std::vector<SkippedInput> skipped;
  std::vector<MixedSetting> mixed;
  bool refused_mixed = false;
  std::int64_t states_read = 0;  // read from run files in this pass (not from the cache)
  double seconds = 0.0;
  unsigned jobs = 1;
  EnsembleTables tables;
  std::vector<std::string> files_written;
  int exit_code = 0;
  std::string failure;  // why exit_code is not 0
};

// Reads and analyses one run file; throws BadRunError. `info.slip_threshold` is set. With
// `require_complete`, an incomplete run throws BadRunError(kIncomplete) before any row is read.
RunResult analyze_run(const std::filesystem::path& path, const AnalysisSettings& settings,
                      std::size_t block_rows = 8192, bool require_complete = false);

// Expands inputs into run files (sorted, unique); inputs that match nothing are reported in
// `missing` with a reason.
std::vector<std::filesystem::path> discover_inputs(const std::vector<std::string>& inputs,
                                                   const std::filesystem::path& exclude_dir,
                                                   std::vector<SkippedInput>& missing);

// Steps 1-5 above. Throws std::runtime_error on runtime failures (output not writable).
AnalyzeReport analyze(const AnalyzeRequest& request);

// The human summary: runs used and from where, ensembles, what was skipped and why, censored
// gamma_ms counts, files written.
std::string format_summary(const AnalyzeReport& report, const AnalyzeRequest& request);

}  // namespace pipeline
