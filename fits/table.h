// Tables: the ensemble tables the fitter reads (DESIGN.md section 6), one row per (d, N, p~, mu).
//
//   F.csv                 d,N,L,p_tilde,mu,F,F_se,n_runs,n_states
//   gamma_slip.csv        d,N,L,p_tilde,mu,mean,se,n_runs,n_meas
//   gamma_ms.csv          d,N,L,p_tilde,mu,mean,se,n_runs,n_meas[,n_censored]
//
// Columns are found by name in the header, so extra columns (the pipeline adds n_censored to
// gamma_ms.csv) and any column order are accepted; a missing column, a short row or a value that
// is not a number is a TableError naming the file, line and column. "nan" (any case), "" and
// "inf" parse as numbers; whether a row is usable is decided by the fitter, not here. Rows may
// come in any order and each (d, N, p~) may have its own mu grid with gaps.
//
// Not here: deciding which rows enter a fit (fit_data.h), or the per-run layer (run_layer.h).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace fits {

enum class Observable { kF = 0, kGammaSlip = 1, kGammaMs = 2 };
inline constexpr int kNumObservables = 3;
inline constexpr std::array<Observable, kNumObservables> kAllObservables = {
    Observable::kF, Observable::kGammaSlip, Observable::kGammaMs};

// "F", "gamma_slip", "gamma_ms"; the table file is name + ".csv".
const char* observable_name(Observable observable);
std::optional<Observable> parse_observable(std::string_view name);
inline int index_of(Observable observable) { return static_cast<int>(observable); }

// Bad input in a table file or table directory (the CLI maps it to exit code 2).
class TableError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TableRow {
  int d = 0;
  std::int64_t N = 0;
  double L = 0.0;  // N^(1/d)
  double p_tilde = 0.0;
  double mu = 0.0;
  double value = 0.0;  // F, or the mean strain
  double se = 0.0;     // standard error from run-to-run scatter; NaN if unknown
  std::int64_t n_runs = 0;
  std::int64_t n_meas = 0;      // F: slip-regime states; strains: measurements
  std::int64_t n_censored = 0;  // gamma_ms: runs that never reached mu (0 if no column)
};

struct Table {
  Observable observable = Observable::kF;
  std::vector<TableRow> rows;
  std::string source;  // file name, for messages
  std::string hash;    // FNV-1a 64 of the file bytes, hex; empty for tables built in memory
};

// Reads one table; throws TableError (bad content) or std::runtime_error (cannot open).
Table read_table_csv(const std::filesystem::path& path, Observable observable);

// Parses CSV text (`source` names it in messages).
Table parse_table_csv(std::string_view text, Observable observable, const std::string& source);

// Writes a table in the layout above (gamma_ms with n_censored), shortest round-trip numbers.
void write_table_csv(const std::filesystem::path& path, const Table& table);

// FNV-1a 64-bit hash of `bytes`, as 16 hex digits.
std::string fnv1a64_hex(std::string_view bytes);

// Tables of one directory: every observable whose file exists. Throws TableError if none does.
struct TableSet {
  std::filesystem::path dir;
  std::array<std::optional<Table>, kNumObservables> tables;
};
TableSet read_table_dir(const std::filesystem::path& dir);

// One (d, p~) group: the rows of each observable sorted by (N, mu). Tables with several
// dimensions or pressures split into groups, fitted separately.
struct GroupKey {
  int d = 0;
  double p_tilde = 0.0;
  bool operator==(const GroupKey&) const = default;
  auto operator<=>(const GroupKey&) const = default;
};

struct Group {
  GroupKey key;
  std::array<std::vector<TableRow>, kNumObservables> rows;
  std::array<bool, kNumObservables> present{};  // the observable's table was given

  // Distinct N over all present observables, ascending.
  std::vector<std::int64_t> sizes() const;
  // Distinct N of one observable, ascending.
  std::vector<std::int64_t> sizes(Observable observable) const;
};

std::vector<Group> group_tables(const TableSet& tables);

}  // namespace fits
