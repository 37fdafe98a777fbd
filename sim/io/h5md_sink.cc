#include "sim/io/h5md_sink.h"

#include <cstdio>

#include "sim/protocol/prepare.h"
#include "sim/protocol/shear_run.h"

namespace sim::io {

namespace {

// Two 64-bit FNV-1a variants (different offset bases) over a byte range, continued from h.
void hash_bytes(const void* data, std::size_t n, std::uint64_t h[2]) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h[0] = (h[0] ^ p[i]) * 1099511628211ull;
    h[1] = (h[1] ^ p[n - 1 - i]) * 1099511628211ull;
  }
}

std::string snapshot_hash(const Snapshot& s) {
  std::uint64_t h[2] = {1469598103934665603ull, 0x84222325cbf29ce4ull};
  hash_bytes(&s.dimension, sizeof s.dimension, h);
  hash_bytes(&s.strain, sizeof s.strain, h);
  hash_bytes(s.box_lengths.data(), s.box_lengths.size() * sizeof(double), h);
  hash_bytes(s.position.data(), s.position.size() * sizeof(double), h);
  hash_bytes(s.diameter.data(), s.diameter.size() * sizeof(double), h);
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(h[0]),
                static_cast<unsigned long long>(h[1]));
  return buf;
}

}  // namespace

std::string run_identity(const SceneSpec& spec, std::uint64_t seed, const Snapshot* initial) {
  const std::string id = run_id(spec, seed);
  if (!initial) return id;
  std::uint64_t h[2] = {1469598103934665603ull, 0x84222325cbf29ce4ull};
  const std::string text = id + "from" + snapshot_hash(*initial);
  hash_bytes(text.data(), text.size(), h);
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(h[0]),
                static_cast<unsigned long long>(h[1]));
  return buf;
}

RunHeader make_run_header(const SceneSpec& spec, std::uint64_t seed, const Snapshot* initial) {
  SceneSpec resolved = spec;
  resolved.seed = seed;
  RunHeader h;
  h.scene_toml = to_toml(resolved);
  h.seed = seed;
  h.run_id = run_identity(resolved, seed, initial);
  h.dimension = spec.dimension;
  h.settings = scalar_settings(resolved);
  h.diameter =
      initial ? initial->diameter : bidisperse_diameters(spec.N, spec.particles.size_ratio);
  h.species.resize(spec.N);
  const double split = 0.5 * (1.0 + spec.particles.size_ratio);
  for (int i = 0; i < spec.N; ++i) h.species[i] = h.diameter[i] < split ? 0 : 1;
  if (initial) h.settings.emplace_back("from", snapshot_hash(*initial));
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
  return ResumeState{c.step, c.position, c.box_lengths, c.strain, c.extra, {}};
}

void H5mdSink::on_step(std::int64_t step, std::span<const double> row) {
  writer_.append(step, row);
}

void H5mdSink::on_snapshot(const Snapshot& snapshot) { writer_.snapshot(snapshot); }

void H5mdSink::on_checkpoint(const ResumeState& state) { writer_.checkpoint(to_checkpoint(state)); }

void H5mdSink::on_finish(const RunSummary&) { writer_.finish(); }

}  // namespace sim::io
