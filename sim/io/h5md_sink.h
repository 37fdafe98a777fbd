// H5mdSink: the EventSink that writes one H5MD run file (sim/io/run_file.h) per run.
//
// It maps simulation events to the run file: each step row to the observable series, snapshots
// to /particles/all, checkpoints to the alternating checkpoint slots (each flush of the file),
// and the end of the run to the `complete` flag, written last.
#pragma once

#include <filesystem>
#include <memory>

#include "sim/io/event_sink.h"
#include "sim/io/run_file.h"
#include "sim/io/scene.h"

namespace sim::io {

// The identity of a run: run_id(spec, seed), or for a run started from a given configuration
// (simulate --from) a hash of that id and every byte of the configuration.
std::string run_identity(const SceneSpec& spec, std::uint64_t seed,
                         const Snapshot* initial = nullptr);

// The run-file header of a scene: settings, species, series and snapshot layout. With
// `initial`, its diameters and a `from` setting (the configuration's hash) are recorded.
RunHeader make_run_header(const SceneSpec& spec, std::uint64_t seed,
                          const Snapshot* initial = nullptr);

class H5mdSink : public EventSink {
 public:
  explicit H5mdSink(RunFileWriter writer) : writer_(std::move(writer)) {}

  void on_step(std::int64_t step, std::span<const double> row) override;
  void on_snapshot(const Snapshot& snapshot) override;
  void on_checkpoint(const ResumeState& state) override;
  void on_finish(const RunSummary& summary) override;

 private:
  RunFileWriter writer_;
};

// ResumeState <-> Checkpoint (the run file's exact-resume record).
Checkpoint to_checkpoint(const ResumeState& state);
ResumeState to_resume_state(const Checkpoint& checkpoint);

}  // namespace sim::io
