// simulate_one(): one run of a scene into one run file, with the file rules of `simulate`:
// a complete file of the same run is left alone, a file of another run is refused, a partial
// one is resumed (with resume) or refused, and force starts over.
#pragma once

#include <atomic>
#include <filesystem>

#include "sim/io/scene.h"
#include "sim/io/snapshot.h"

namespace app {

struct SimulateOptions {
  bool resume = false;
  bool force = false;
  bool quiet = false;
  const sim::io::Snapshot* initial = nullptr;  // start from this configuration (--from)
};

enum class SimulateStatus { kDone, kAlreadyComplete, kInterrupted, kFailed };

struct SimulateOutcome {
  SimulateStatus status = SimulateStatus::kDone;
  double seconds = 0.0;
};

// spec.seed is the seed of the run. Throws UsageError for a file of another run or a partial
// file without options.resume. kFailed: the run finished but some relaxation did not converge.
SimulateOutcome simulate_one(const sim::io::SceneSpec& spec, const std::filesystem::path& path,
                             const SimulateOptions& options, const std::atomic<bool>* stop);

}  // namespace app
