// Ensemble aggregation: per-run results to one row per (d, N, p~[, mu]) of each table.
//
// Runs are grouped by EnsembleKey; within a group every run is one independent sample, and the
// standard errors come from run-to-run scatter (stats.h):
//   F(mu)           mean over runs with slip-regime states of n_at_or_above / n_states
//   gamma_ms(mu)    mean over the runs that reached mu; the others are counted as censored
//   gamma_slip(mu)  all measurements of the runs that have at least one, pooled (their sum over
//                   their number), with the cluster-robust error
//   contacts        mean over runs of each run's mean Delta Z / Z_iso, overall and per strain bin
//   slips           slips per unit strain (mean over runs); stress drop, energy drop and contacts
//                   changed per slip (pooled); the stress-drop density per histogram bin (pooled)
// Rows exist for every grid point of every group, also where nothing contributed (n_runs = 0,
// mean NaN), so each table has the same shape for every ensemble.
//
// Not here: reading runs, file formats (table_writer.h), or checks that runs may be mixed.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/mu_grid.h"
#include "pipeline/run_result.h"
#include "pipeline/slip_detector.h"
#include "pipeline/stats.h"

namespace pipeline {

struct FractionRow {
  EnsembleKey key;
  double mu = 0.0;
  Estimate F;
  std::int64_t n_states = 0;  // slip-regime states of the contributing runs
};

struct StrainRow {  // gamma_ms and gamma_slip
  EnsembleKey key;
  double mu = 0.0;
  Estimate strain;
  std::int64_t n_meas = 0;
  std::int64_t n_censored = 0;  // gamma_ms only: runs that never reached mu
};

struct ContactsRow {
  EnsembleKey key;
  Estimate excess;  // Delta Z / Z_iso
};

struct ContactsProfileRow {
  EnsembleKey key;
  double gamma = 0.0;  // bin centre
  Estimate excess;
};

struct SlipRow {
  EnsembleKey key;
  std::int64_t n_runs = 0;
  std::int64_t n_slips = 0;
  Estimate rate;  // slips per unit strain in the slip regime
  Estimate stress_drop;
  Estimate energy_drop;
  Estimate contacts_changed;
};

struct SlipSizeRow {
  EnsembleKey key;
  double low = 0.0;  // bin edges in stress drop
  double high = 0.0;
  std::int64_t count = 0;
  Estimate density;  // probability density of the stress drop per slip
};

// One ensemble's bookkeeping, for the summary and provenance.
struct EnsembleSummary {
  EnsembleKey key;
  std::int64_t n_runs = 0;
  std::int64_t n_states = 0;
  std::int64_t n_with_contacts = 0;
  // Grid points at which at least one run is censored, and the largest number censored.
  std::int64_t censored_mu_points = 0;
  std::int64_t max_censored_runs = 0;
};

struct EnsembleTables {
  std::vector<EnsembleSummary> ensembles;  // sorted by key
  std::vector<FractionRow> fraction;
  std::vector<StrainRow> gamma_ms;
  std::vector<StrainRow> gamma_slip;
  std::vector<ContactsRow> contacts;  // only ensembles with contacts recorded
  std::vector<ContactsProfileRow> contacts_profile;
  std::vector<SlipRow> slips;
  std::vector<SlipSizeRow> slip_sizes;
};

// L = N^(1/d), the linear system size in the scaling forms.
double linear_size(const EnsembleKey& key);

// Every run must have been analysed on `grid` with `histogram`.
EnsembleTables aggregate(std::span<const RunResult> runs, const MuGrid& grid,
                         const SlipHistogramSpec& histogram);

}  // namespace pipeline
