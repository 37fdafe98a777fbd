// EventSink: where a simulation sends what it produces. The simulator never opens files; a sink
// decides what to keep (H5mdSink writes run files, MemorySink keeps everything for tests).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sim/io/snapshot.h"

namespace sim::io {

// Exact-resume state at the end of a strain step: with it and the scene, a run continues
// bit-for-bit as if never interrupted.
struct ResumeState {
  std::int64_t step = -1;
  std::vector<double> position;     // N * d, as held (not wrapped: wrapping is part of the run)
  std::vector<double> box_lengths;  // d
  double strain = 0.0;
  std::vector<double> extra;     // predictor state (see sim/protocol/shear_run.h)
  std::vector<double> diameter;  // N; empty means the scene's bidisperse species
};

struct RunSummary {
  std::int64_t steps_done =
      0;                     // last step completed (interrupted: the step a resume continues from)
  bool interrupted = false;  // stopped on request after a checkpoint, before the end
  bool converged_everywhere = true;
  std::int64_t unconverged_steps = 0;
  std::string first_failure;  // empty when every relaxation converged
  double wall_seconds = 0.0;
  long long force_evaluations = 0;
  // relax.method = "newton" only: the shear's linear algebra in this process (a resumed run
  // counts from its resume; preparation is not included).
  long long newton_steps = 0;
  long long factorizations = 0;
  long long pcg_iterations = 0;
  long long correction_columns = 0;  // columns of the kept factorisation's low-rank correction
  long long fallbacks = 0;           // Newton phases that ended in a fallback
  long long lbfgs_fallbacks = 0;     // of them, crossed by L-BFGS
};

class EventSink {
 public:
  virtual ~EventSink() = default;
  // One row per strain step: the recorded observables in scene order (see series_layout()).
  virtual void on_step(std::int64_t step, std::span<const double> row) = 0;
  virtual void on_snapshot(const Snapshot& snapshot) = 0;
  // Called every output.flush_every steps and at the end, after on_step of that step.
  virtual void on_checkpoint(const ResumeState& state) = 0;
  virtual void on_finish(const RunSummary& summary) = 0;
};

// Keeps everything in memory (tests, small tools).
class MemorySink : public EventSink {
 public:
  void on_step(std::int64_t step, std::span<const double> row) override {
    steps.push_back(step);
    rows.emplace_back(row.begin(), row.end());
  }
  void on_snapshot(const Snapshot& snapshot) override { snapshots.push_back(snapshot); }
  void on_checkpoint(const ResumeState& state) override { checkpoints.push_back(state); }
  void on_finish(const RunSummary& s) override {
    summary = s;
    finished = true;
  }

  std::vector<std::int64_t> steps;
  std::vector<std::vector<double>> rows;
  std::vector<Snapshot> snapshots;
  std::vector<ResumeState> checkpoints;
  RunSummary summary;
  bool finished = false;
};

}  // namespace sim::io
