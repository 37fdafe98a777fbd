// Report tables: one table written as Markdown (into the report), CSV and LaTeX (beside it),
// and the number formats the reports share. Internal to reports/.
#pragma once

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "reports/fit_summary.h"

namespace reports::detail {

namespace fs = std::filesystem;

inline std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline std::string fmt(double v, int digits = 4) {
  if (!std::isfinite(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// "0.0612(8)" style: value with its error, or value alone.
inline std::string with_error(const Estimate& e) {
  if (!std::isfinite(e.value)) return "-";
  if (!std::isfinite(e.error) || e.error <= 0) return fmt(e.value, 4);
  return fmt(e.value, 4) + " ± " + fmt(e.error, 2);
}

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

inline std::string markdown(const Table& t) {
  std::string s = "|";
  for (const auto& h : t.header) s += " " + h + " |";
  s += "\n|";
  for (std::size_t i = 0; i < t.header.size(); ++i) s += "---|";
  s += "\n";
  for (const auto& r : t.rows) {
    s += "|";
    for (const auto& c : r) s += " " + c + " |";
    s += "\n";
  }
  return s;
}

inline std::string csv_cell(const std::string& c) {
  if (c.find_first_of(",\"\n") == std::string::npos) return c;
  std::string q = "\"";
  for (char ch : c) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

inline void write_csv(const Table& t, const fs::path& p) {
  std::ofstream out(p);
  for (std::size_t i = 0; i < t.header.size(); ++i) out << (i ? "," : "") << csv_cell(t.header[i]);
  out << "\n";
  for (const auto& r : t.rows) {
    for (std::size_t i = 0; i < r.size(); ++i) out << (i ? "," : "") << csv_cell(r[i]);
    out << "\n";
  }
}

inline std::string latex_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '_' || c == '%' || c == '&' || c == '#') o += '\\';
    o += c;
  }
  std::string::size_type pos;
  while ((pos = o.find("±")) != std::string::npos)
    o.replace(pos, std::string("±").size(), "$\\pm$");
  return o;
}

inline void write_latex(const Table& t, const fs::path& p, const std::string& caption) {
  std::ofstream out(p);
  out << "\\begin{table}\n\\centering\n\\begin{tabular}{" << std::string(t.header.size(), 'l')
      << "}\n\\hline\n";
  for (std::size_t i = 0; i < t.header.size(); ++i) {
    out << (i ? " & " : "") << latex_escape(t.header[i]);
  }
  out << " \\\\\n\\hline\n";
  for (const auto& r : t.rows) {
    for (std::size_t i = 0; i < r.size(); ++i) out << (i ? " & " : "") << latex_escape(r[i]);
    out << " \\\\\n";
  }
  out << "\\hline\n\\end{tabular}\n\\caption{" << latex_escape(caption) << "}\n\\end{table}\n";
}

inline void emit(const Table& t, const fs::path& out, const std::string& name,
                 const std::string& caption) {
  write_csv(t, out / "tables" / (name + ".csv"));
  write_latex(t, out / "tables" / (name + ".tex"), caption);
}

}  // namespace reports::detail
