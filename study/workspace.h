// Workspace: the folder a study runs in, and the rules that make it safe to re-run, resume and
// share between runners.
//
//   DIR/study.toml        the study file as given (its hash goes into reports)
//   DIR/manifest.tsv      one line per run: index, run id, seed, scene file, run file
//   DIR/scenes/*.toml     the canonical scene of each sweep point
//   DIR/runs/d2/p0.05/N128/seed0007.h5 (+ .lock)   run files and their claim locks
//
// prepare_workspace() writes the manifest atomically (temporary file + rename) and refuses a
// workspace whose existing runs were made with different settings (a run path whose recorded run
// id differs). A runner claims a run with an exclusive, non-blocking flock() on its .lock file
// before touching the run file; the kernel drops the claim when the process dies (SIGKILL
// included), so a crashed runner never blocks a run and two runners never run one twice.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "study/study_spec.h"

namespace study {

struct ManifestEntry {
  std::size_t index = 0;
  std::string run_id;
  std::uint64_t seed = 0;
  std::string scene_file;  // relative to the workspace
  std::string run_file;    // relative to the workspace
};

// Writes (or checks) the workspace of `spec` in `dir`. Throws StudyError on a mismatch.
std::vector<ManifestEntry> prepare_workspace(const StudySpec& spec,
                                             const std::filesystem::path& dir);

std::vector<ManifestEntry> read_manifest(const std::filesystem::path& manifest);

// A held claim on one run (movable; released on destruction or process exit).
class RunClaim {
 public:
  // Returns nothing when another live process holds the claim.
  static std::optional<RunClaim> try_claim(const std::filesystem::path& run_file);
  RunClaim(RunClaim&& other) noexcept;
  RunClaim& operator=(RunClaim&&) = delete;
  RunClaim(const RunClaim&) = delete;
  ~RunClaim();

 private:
  explicit RunClaim(int fd) : fd_(fd) {}
  int fd_;
};

// The runs assigned to shard `shard` of `shards` (round-robin by index).
std::vector<ManifestEntry> shard_of(const std::vector<ManifestEntry>& all, std::size_t shard,
                                    std::size_t shards);

}  // namespace study
