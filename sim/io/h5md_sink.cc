#include "sim/io/h5md_sink.h"

#include "sim/protocol/prepare.h"
#include "sim/protocol/shear_run.h"

namespace sim::io {

RunHeader make_run_header(const SceneSpec& spec, std::uint64_t seed) {
  SceneSpec resolved = spec;
  resolved.seed = seed;
  RunHeader h;
  h.scene_toml = to_toml(resolved);
  h.seed = seed;
  h.run_id = run_id(resolved, seed);
  h.dimension = spec.dimension;
  h.settings = scalar_settings(resolved);
  h.diameter = bidisperse_diameters(spec.N, spec.particles.size_ratio);
  h.species.resize(spec.N);
  for (int i = 0; i < spec.N; ++i) h.species[i] = i < spec.N / 2 ? 0 : 1;
  for (const auto& c : series_layout(spec)) {
    h.series.push_back({c.name, c.integer ? SeriesType::kInt64 : SeriesType::kFloat64, c.shape});
  }
  const auto& o = spec.output;
  h.snapshots =
      o.snapshot_first || o.snapshot_last || o.snapshot_every > 0 || !o.snapshot_steps.empty();
  h.flush_every = static_cast<int>(o.flush_every);
  h.checkpoint_extra = predictor_state_size(spec);
  return h;
}

Checkpoint to_checkpoint(const ResumeState& s) {
  return Checkpoint{s.step, s.position, s.box_lengths, s.strain, s.extra};
}

ResumeState to_resume_state(const Checkpoint& c) {
  return ResumeState{c.step, c.position, c.box_lengths, c.strain, c.extra};
}

void H5mdSink::on_step(std::int64_t step, std::span<const double> row) {
  writer_.append(step, row);
}

void H5mdSink::on_snapshot(const Snapshot& snapshot) { writer_.snapshot(snapshot); }

void H5mdSink::on_checkpoint(const ResumeState& state) { writer_.checkpoint(to_checkpoint(state)); }

void H5mdSink::on_finish(const RunSummary&) { writer_.finish(); }

}  // namespace sim::io
