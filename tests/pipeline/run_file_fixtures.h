// Run files for tests, written by the simulator's own writer (sim::io::RunFileWriter), so they
// have exactly the layout `yieldscale simulate` produces, filled with a synthetic or hand-built
// series instead of a simulation.
#pragma once

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "common/format.h"
#include "common/json_writer.h"
#include "pipeline/synthetic_series.h"
#include "sim/io/h5md_sink.h"
#include "sim/io/run_file.h"
#include "sim/io/scene.h"
#include "sim/protocol/shear_run.h"

namespace pipeline::testing {

struct FixtureRun {
  int dimension = 2;
  int N = 64;
  double p_tilde = 0.05;
  double d_gamma = 1e-3;
  std::uint64_t seed = 1;
  bool contacts = true;  // record contact_number, isostatic_contact_number, rattlers, changes
  bool finish = true;    // false: leave the run incomplete, as a killed writer does
  int flush_every = 100;
  std::vector<std::string> extra_overrides;  // more scene overrides (relax.force_tol=1e-7, ...)
};

inline sim::io::SceneSpec fixture_scene(const FixtureRun& run, std::int64_t n_states) {
  std::vector<std::string> overrides = {
      "d_gamma=" + common::round_trip(run.d_gamma),
      "gamma_max=" + common::round_trip(run.d_gamma * static_cast<double>(n_states - 1)),
      "output.flush_every=" + std::to_string(run.flush_every), "output.snapshot_first=false",
      "output.snapshot_last=false"};
  std::string record =
      "record=[\"shear_strain\",\"stress_tensor\",\"pressure\",\"p_tilde\",\"stress_ratio\","
      "\"potential_energy\",\"packing_fraction\",\"relax_iterations\",\"force_evaluations\","
      "\"max_force\"";
  if (run.contacts) {
    record +=
        ",\"contact_number\",\"isostatic_contact_number\",\"rattlers\",\"contacts_made\","
        "\"contacts_broken\"";
  }
  overrides.push_back(record + "]");
  overrides.insert(overrides.end(), run.extra_overrides.begin(), run.extra_overrides.end());
  const std::string toml = "dimension = " + std::to_string(run.dimension) +
                           "\nN = " + std::to_string(run.N) +
                           "\np_tilde = " + common::round_trip(run.p_tilde) + "\n";
  return sim::io::parse_scene(toml, overrides, "fixture");
}

// Writes `series` (its gamma is replaced by d_gamma * i, as the simulator's) to `path`.
inline void write_run_file(const std::filesystem::path& path, const FixtureRun& run,
                           const SyntheticSeries& series) {
  const auto n = static_cast<std::int64_t>(series.mu.size());
  const sim::io::SceneSpec spec = fixture_scene(run, n);
  const sim::io::RunHeader header = sim::io::make_run_header(spec, run.seed);
  sim::io::RunFileWriter writer = sim::io::RunFileWriter::create(path, header);
  const std::vector<sim::SeriesColumn> layout = sim::series_layout(spec);
  std::vector<double> row;
  for (std::int64_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    row.clear();
    const double pressure = series.pressure.empty() ? 1.0 : series.pressure[k];
    for (const sim::SeriesColumn& c : layout) {
      const std::string& name = c.name;
      if (name == "shear_strain") {
        row.push_back(spec.d_gamma * static_cast<double>(i));
      } else if (name == "stress_tensor") {
        // sigma_xy = -mu p, isotropic diagonal p.
        const double shear = -series.mu[k] * pressure;
        for (int a = 0; a < spec.dimension; ++a) {
          for (int b = 0; b < spec.dimension; ++b) {
            row.push_back(a == b ? pressure : (a + b == 1 ? shear : 0.0));
          }
        }
      } else if (name == "pressure" || name == "p_tilde") {
        row.push_back(pressure);
      } else if (name == "stress_ratio") {
        row.push_back(series.mu[k]);
      } else if (name == "potential_energy") {
        row.push_back(series.energy.empty() ? 0.0 : series.energy[k]);
      } else if (name == "packing_fraction") {
        row.push_back(0.85);
      } else if (name == "relax_iterations" || name == "force_evaluations") {
        row.push_back(100.0);
      } else if (name == "max_force") {
        row.push_back(1e-7);
      } else if (name == "contact_number") {
        row.push_back(series.z[k]);
      } else if (name == "isostatic_contact_number") {
        row.push_back(series.z_iso[k]);
      } else if (name == "rattlers") {
        row.push_back(static_cast<double>(series.rattlers[k]));
      } else if (name == "contacts_made") {
        row.push_back(static_cast<double>(series.contacts_made[k]));
      } else if (name == "contacts_broken") {
        row.push_back(static_cast<double>(series.contacts_broken[k]));
      } else {
        for (std::size_t w = 0; w < c.width(); ++w) row.push_back(0.0);
      }
    }
    writer.append(i, row);
  }
  if (run.finish) writer.finish();
}

// A synthetic series of n states for a fixture run.
inline SyntheticSeries fixture_series(const FixtureRun& run, std::int64_t n_states) {
  SyntheticSeriesSpec spec;
  spec.n_states = n_states;
  spec.d_gamma = run.d_gamma;
  spec.dimension = run.dimension;
  spec.N = run.N;
  spec.seed = run.seed;
  return make_synthetic_series(spec);
}

}  // namespace pipeline::testing
