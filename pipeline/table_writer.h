// Table writer: the ensemble tables as tidy, comment-free CSV files (DESIGN.md section 6).
//
//   F.csv               d,N,L,p_tilde,mu,F,F_se,n_runs,n_states
//   gamma_slip.csv      d,N,L,p_tilde,mu,mean,se,n_runs,n_meas
//   gamma_ms.csv        d,N,L,p_tilde,mu,mean,se,n_runs,n_meas,n_censored
//   contacts.csv        d,N,p_tilde,dZ_over_Ziso,se,n_runs          (when contacts are recorded)
//   contacts_gamma.csv  d,N,p_tilde,gamma,dZ_over_Ziso,se,n_runs    (when contacts are recorded)
//   slips.csv           d,N,L,p_tilde,n_runs,n_slips,rate,rate_se,stress_drop,stress_drop_se,
//                       energy_drop,energy_drop_se,contacts_changed,contacts_changed_se
//   slip_sizes.csv      d,N,L,p_tilde,stress_drop_lo,stress_drop_hi,count,pdf,pdf_se,n_runs
//
// One header line, then one row per key, sorted by (d, N, p~, mu). Numbers are the shortest text
// that reads back to the same double; unknown values (no contributing run, or a standard error
// from fewer than two runs) are written "nan". Extra columns only ever go at the end, after
// those DESIGN.md names. Provenance (settings, inputs, program version) is in the sidecar
// tables.json written next to the tables. Files are written to a temporary name and renamed, so
// a reader never sees half a table.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/ensemble.h"

namespace pipeline {

// Writes the tables into `dir` (which must exist) and returns the file names written. The
// contacts tables are written only when some ensemble recorded contacts.
std::vector<std::string> write_tables(const std::filesystem::path& dir,
                                      const EnsembleTables& tables);

// Writes `text` to `path` through a temporary file and a rename; throws std::runtime_error.
void write_file_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace pipeline
