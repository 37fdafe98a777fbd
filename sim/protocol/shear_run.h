// The run protocol of the paper: random placement, compression to the target p~, then
// quasistatic simple shear in steps d_gamma at fixed pressure, relaxing after each step.
//
// Emits one row of recorded observables per state (step 0 is the prepared state), snapshots
// at the steps the scene asks for, and a checkpoint every output.flush_every steps, to an
// EventSink. Computes only what the scene records: contacts, rattlers and contact changes cost
// nothing unless recorded. Never opens files.
//
// Determinism: for a given scene and seed the rows are the same bits on every run, and a run
// resumed from any checkpoint continues with the same bits (the predictor state is part of the
// checkpoint; positions are wrapped only at fixed steps; see NeighborList on summation order).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sim/io/event_sink.h"
#include "sim/io/scene.h"

namespace sim {

// One column group of a step row: an observable and how many values it takes.
struct SeriesColumn {
  std::string name;
  bool integer = false;
  std::vector<std::size_t> shape;  // {} scalar, {d, d} tensor
  std::size_t width() const {
    std::size_t w = 1;
    for (auto s : shape) w *= s;
    return w;
  }
};

// The columns of a step row for a scene, in the order of spec.record.
std::vector<SeriesColumn> series_layout(const io::SceneSpec& spec);

struct Progress {
  std::int64_t step = 0;
  std::int64_t n_steps = 0;
  std::int64_t first_step = 0;  // the step this invocation started from (resume)
  double strain = 0.0;
  double stress_ratio = 0.0;
  double p_tilde = 0.0;
  double iterations_per_step = 0.0;  // mean since the last report
  double seconds = 0.0;              // since the shear started
  bool preparing = false;
};
using ProgressCallback = std::function<void(const Progress&)>;

// Runs the scene with `seed` (fresh, or from `resume` when given). Returns what happened; a
// relaxation that did not converge is reported in the summary and the run goes on. When
// *stop becomes true (e.g. from a signal handler) the run checkpoints after the current step
// and returns with summary.interrupted set, without on_finish.
//
// With `initial` (and no resume), the run starts from that configuration instead of a random
// placement: no compression, but step 0 still relaxes it at the scene's pressure. Its diameters
// and its strain (the Lees-Edwards offset) are kept; recorded strains count from 0.
template <int D>
io::RunSummary run_scene(const io::SceneSpec& spec, std::uint64_t seed, io::EventSink& sink,
                         const io::ResumeState* resume = nullptr,
                         const ProgressCallback& progress = {},
                         const std::atomic<bool>* stop = nullptr,
                         const io::Snapshot* initial = nullptr);

// Dispatches on spec.dimension (the one place dimension is chosen at run time).
io::RunSummary run_scene(const io::SceneSpec& spec, std::uint64_t seed, io::EventSink& sink,
                         const io::ResumeState* resume = nullptr,
                         const ProgressCallback& progress = {},
                         const std::atomic<bool>* stop = nullptr,
                         const io::Snapshot* initial = nullptr);

// Length of io::ResumeState::extra (the predictor state) for a scene.
std::size_t predictor_state_size(const io::SceneSpec& spec);

// Steps at which positions are wrapped back into the primary cell (and the list rebuilt).
inline constexpr std::int64_t kWrapInterval = 1000;

}  // namespace sim
