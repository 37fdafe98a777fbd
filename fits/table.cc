#include "fits/table.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

namespace fits {
namespace {

struct ColumnSpec {
  const char* name;
  bool required;
};

// Column names per observable, in the order of the fields they fill:
// d, N, L, p_tilde, mu, value, se, n_runs, n_meas, n_censored.
std::array<ColumnSpec, 10> columns_of(Observable observable) {
  if (observable == Observable::kF) {
    return {{{"d", true},
             {"N", true},
             {"L", false},
             {"p_tilde", true},
             {"mu", true},
             {"F", true},
             {"F_se", true},
             {"n_runs", true},
             {"n_states", true},
             {"n_censored", false}}};
  }
  return {{{"d", true},
           {"N", true},
           {"L", false},
           {"p_tilde", true},
           {"mu", true},
           {"mean", true},
           {"se", true},
           {"n_runs", true},
           {"n_meas", true},
           {"n_censored", false}}};
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

bool equals_ignoring_case(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const char x = static_cast<char>(a[i] >= 'A' && a[i] <= 'Z' ? a[i] - 'A' + 'a' : a[i]);
    const char y = static_cast<char>(b[i] >= 'A' && b[i] <= 'Z' ? b[i] - 'A' + 'a' : b[i]);
    if (x != y) return false;
  }
  return true;
}

std::optional<double> parse_double(std::string_view s) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (s.empty() || equals_ignoring_case(s, "nan") || equals_ignoring_case(s, "-nan")) return kNaN;
  if (equals_ignoring_case(s, "inf") || equals_ignoring_case(s, "+inf")) {
    return std::numeric_limits<double>::infinity();
  }
  if (equals_ignoring_case(s, "-inf")) return -std::numeric_limits<double>::infinity();
  if (s.front() == '+') s.remove_prefix(1);
  double x = 0.0;
  const auto [end, error] = std::from_chars(s.data(), s.data() + s.size(), x);
  if (error != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return x;
}

std::optional<std::int64_t> parse_int(std::string_view s) {
  std::int64_t x = 0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, error] = std::from_chars(s.data(), s.data() + s.size(), x);
  if (error == std::errc() && end == s.data() + s.size()) return x;
  // Integers written as doubles ("400.0") are accepted if they are whole.
  const std::optional<double> d = parse_double(s);
  if (d && std::isfinite(*d) && *d == std::floor(*d) && std::fabs(*d) < 9.0e15) {
    return static_cast<std::int64_t>(*d);
  }
  return std::nullopt;
}

std::string format_number(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, x);
  return std::string(buffer, result.ptr);
}

}  // namespace

const char* observable_name(Observable observable) {
  switch (observable) {
    case Observable::kF:
      return "F";
    case Observable::kGammaSlip:
      return "gamma_slip";
    case Observable::kGammaMs:
      return "gamma_ms";
  }
  return "?";
}

std::optional<Observable> parse_observable(std::string_view name) {
  for (const Observable o : kAllObservables) {
    if (name == observable_name(o)) return o;
  }
  return std::nullopt;
}

std::string fnv1a64_hex(std::string_view bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  char buffer[17];
  static const char* kDigits = "0123456789abcdef";
  for (int i = 15; i >= 0; --i) {
    buffer[i] = kDigits[h & 0xF];
    h >>= 4;
  }
  buffer[16] = '\0';
  return buffer;
}

Table parse_table_csv(std::string_view text, Observable observable, const std::string& source) {
  Table table;
  table.observable = observable;
  table.source = source;
  table.hash = fnv1a64_hex(text);
  const auto columns = columns_of(observable);

  std::size_t line_start = 0;
  std::size_t line_number = 0;
  std::array<int, 10> index{};
  index.fill(-1);
  std::size_t n_fields = 0;
  bool have_header = false;
  while (line_start < text.size()) {
    std::size_t line_end = text.find('\n', line_start);
    if (line_end == std::string_view::npos) line_end = text.size();
    const std::string_view line = trim(text.substr(line_start, line_end - line_start));
    line_start = line_end + 1;
    ++line_number;
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> fields = split(line);
    const std::string where = source + ":" + std::to_string(line_number);
    if (!have_header) {
      have_header = true;
      n_fields = fields.size();
      for (std::size_t c = 0; c < columns.size(); ++c) {
        for (std::size_t f = 0; f < fields.size(); ++f) {
          if (fields[f] == columns[c].name) index[c] = static_cast<int>(f);
        }
        if (columns[c].required && index[c] < 0) {
          throw TableError(where + ": missing column '" + columns[c].name + "' (a " +
                           observable_name(observable) + " table needs " +
                           (observable == Observable::kF
                                ? "d,N,L,p_tilde,mu,F,F_se,n_runs,n_states"
                                : "d,N,L,p_tilde,mu,mean,se,n_runs,n_meas") +
                           ")");
        }
      }
      continue;
    }
    if (fields.size() != n_fields) {
      throw TableError(where + ": " + std::to_string(fields.size()) + " fields, the header has " +
                       std::to_string(n_fields));
    }
    const auto number = [&](int c) -> double {
      const std::optional<double> x = parse_double(fields[static_cast<std::size_t>(index[c])]);
      if (!x) {
        throw TableError(where + ": column '" + columns[static_cast<std::size_t>(c)].name +
                         "' is not a number: '" +
                         std::string(fields[static_cast<std::size_t>(index[c])]) + "'");
      }
      return *x;
    };
    const auto integer = [&](int c) -> std::int64_t {
      const std::optional<std::int64_t> x = parse_int(fields[static_cast<std::size_t>(index[c])]);
      if (!x) {
        throw TableError(where + ": column '" + columns[static_cast<std::size_t>(c)].name +
                         "' is not an integer: '" +
                         std::string(fields[static_cast<std::size_t>(index[c])]) + "'");
      }
      return *x;
    };
    TableRow row;
    row.d = static_cast<int>(integer(0));
    row.N = integer(1);
    row.p_tilde = number(3);
    row.mu = number(4);
    row.value = number(5);
    row.se = number(6);
    row.n_runs = integer(7);
    row.n_meas = integer(8);
    row.n_censored = index[9] >= 0 ? integer(9) : 0;
    if (row.d != 2 && row.d != 3) {
      throw TableError(where + ": column 'd' must be 2 or 3, not " + std::to_string(row.d));
    }
    if (row.N < 1) throw TableError(where + ": column 'N' must be positive");
    if (!std::isfinite(row.mu)) throw TableError(where + ": column 'mu' must be finite");
    if (!std::isfinite(row.p_tilde)) throw TableError(where + ": column 'p_tilde' must be finite");
    const double expected_l = std::pow(static_cast<double>(row.N), 1.0 / row.d);
    row.L = index[2] >= 0 ? number(2) : expected_l;
    if (!(std::fabs(row.L - expected_l) <= 1e-6 * expected_l)) {
      throw TableError(where + ": column 'L' (" + format_number(row.L) +
                       ") is not N^(1/d) = " + format_number(expected_l));
    }
    row.L = expected_l;
    table.rows.push_back(row);
  }
  if (!have_header) throw TableError(source + ": empty table (no header line)");
  return table;
}

Table read_table_csv(const std::filesystem::path& path, Observable observable) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return parse_table_csv(buffer.str(), observable, path.filename().string());
}

void write_table_csv(const std::filesystem::path& path, const Table& table) {
  std::string text = table.observable == Observable::kF
                         ? "d,N,L,p_tilde,mu,F,F_se,n_runs,n_states\n"
                         : (table.observable == Observable::kGammaMs
                                ? "d,N,L,p_tilde,mu,mean,se,n_runs,n_meas,n_censored\n"
                                : "d,N,L,p_tilde,mu,mean,se,n_runs,n_meas\n");
  for (const TableRow& row : table.rows) {
    text += std::to_string(row.d) + "," + std::to_string(row.N) + "," + format_number(row.L) + "," +
            format_number(row.p_tilde) + "," + format_number(row.mu) + "," +
            format_number(row.value) + "," + format_number(row.se) + "," +
            std::to_string(row.n_runs) + "," + std::to_string(row.n_meas);
    if (table.observable == Observable::kGammaMs) text += "," + std::to_string(row.n_censored);
    text += "\n";
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

TableSet read_table_dir(const std::filesystem::path& dir) {
  if (!std::filesystem::is_directory(dir)) {
    throw TableError(dir.string() +
                     ": not a directory (expected the tables of yieldscale analyze)");
  }
  TableSet set;
  set.dir = dir;
  bool any = false;
  for (const Observable o : kAllObservables) {
    const std::filesystem::path path = dir / (std::string(observable_name(o)) + ".csv");
    if (!std::filesystem::exists(path)) continue;
    set.tables[static_cast<std::size_t>(index_of(o))] = read_table_csv(path, o);
    any = true;
  }
  if (!any) {
    throw TableError(dir.string() + ": none of F.csv, gamma_slip.csv, gamma_ms.csv is there");
  }
  return set;
}

std::vector<std::int64_t> Group::sizes() const {
  std::set<std::int64_t> all;
  for (const auto& observable_rows : rows) {
    for (const TableRow& row : observable_rows) all.insert(row.N);
  }
  return {all.begin(), all.end()};
}

std::vector<std::int64_t> Group::sizes(Observable observable) const {
  std::set<std::int64_t> all;
  for (const TableRow& row : rows[static_cast<std::size_t>(index_of(observable))]) {
    all.insert(row.N);
  }
  return {all.begin(), all.end()};
}

std::vector<Group> group_tables(const TableSet& tables) {
  std::map<GroupKey, Group> groups;
  for (const Observable o : kAllObservables) {
    const auto& table = tables.tables[static_cast<std::size_t>(index_of(o))];
    if (!table) continue;
    for (const TableRow& row : table->rows) {
      const GroupKey key{row.d, row.p_tilde};
      Group& group = groups[key];
      group.key = key;
      group.rows[static_cast<std::size_t>(index_of(o))].push_back(row);
    }
  }
  std::vector<Group> out;
  for (auto& [key, group] : groups) {
    for (const Observable o : kAllObservables) {
      const std::size_t i = static_cast<std::size_t>(index_of(o));
      group.present[i] = tables.tables[i].has_value() && !group.rows[i].empty();
      std::stable_sort(group.rows[i].begin(), group.rows[i].end(),
                       [](const TableRow& a, const TableRow& b) {
                         return a.N != b.N ? a.N < b.N : a.mu < b.mu;
                       });
      // A repeated (N, mu) would count the same measurement twice.
      for (std::size_t r = 1; r < group.rows[i].size(); ++r) {
        if (group.rows[i][r].N == group.rows[i][r - 1].N &&
            group.rows[i][r].mu == group.rows[i][r - 1].mu) {
          throw TableError(std::string(observable_name(o)) + ".csv: duplicate row for d=" +
                           std::to_string(key.d) + " N=" + std::to_string(group.rows[i][r].N) +
                           " p_tilde=" + format_number(key.p_tilde) +
                           " mu=" + format_number(group.rows[i][r].mu));
        }
      }
    }
    out.push_back(std::move(group));
  }
  return out;
}

}  // namespace fits
