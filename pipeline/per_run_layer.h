// The per-run layer: per_run.h5, every run's counts and sums per mu, for the fitter's bootstrap
// (resampling runs within an ensemble) and for any re-aggregation the tables do not cover.
//
// Runs are stored in table order, sorted by ensemble, so ensemble e holds runs
// [first_run[e], first_run[e] + n_runs[e]). R runs, G grid points, B stress-drop bins, C strain
// bins of the contacts profile (the longest run's; shorter runs are padded with zero counts).
//   /                  attrs: format ("yieldscale per-run layer"), format_version (1),
//                      program_version, git_revision, settings (JSON)
//   /mu                float64 [G]
//   /ensembles/        dimension int32 [E], N int64 [E], p_tilde float64 [E], L float64 [E],
//                      first_run int64 [E], n_runs int64 [E]
//   /runs/             attrs run_id, path (string vectors [R]); datasets [R]: ensemble int64,
//                      dimension int32, N int64, p_tilde, seed int64, complete int32, n_states
//                      int64, gamma_first, gamma_last, slip_threshold (float64)
//   /F/                n_states int64 [R] (slip-regime states), n_at_or_above int64 [R][G]
//                        F_r(mu_j) = n_at_or_above[r][j] / n_states[r]
//   /gamma_ms/         value float64 [R][G] (NaN where censored), censoring_gamma float64 [R]
//   /gamma_slip/       count int64 [R][G], sum float64 [R][G]
//   /slips/            n_slips, n_energy, n_contacts, below_histogram, above_histogram int64 [R];
//                      strain_span, sum_stress_drop, sum_energy_drop, sum_contacts_changed
//                      float64 [R]; histogram int64 [R][B]; edges float64 [B + 1]
//   /contacts/         recorded int32 [R], n_states int64 [R], sum float64 [R] (of dZ/Z_iso),
//                      bin_count int64 [R][C], bin_sum float64 [R][C]; attr bin_width
// Two-dimensional datasets are chunked and compressed (shuffle + deflate).
#pragma once

#include <filesystem>
#include <span>
#include <string>

#include "pipeline/ensemble.h"
#include "pipeline/mu_grid.h"
#include "pipeline/run_result.h"
#include "pipeline/slip_detector.h"

namespace pipeline {

inline constexpr int kPerRunLayerVersion = 1;

// Writes per_run.h5 at `path` (replacing it) through a temporary file; `runs` sorted by ensemble.
// Throws std::runtime_error (h5::Error) on I/O failure. Takes hdf5_mutex().
void write_per_run_layer(const std::filesystem::path& path, std::span<const RunResult> runs,
                         const MuGrid& grid, const SlipHistogramSpec& histogram,
                         const std::string& settings_json);

}  // namespace pipeline
