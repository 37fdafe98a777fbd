#include "sim/io/extxyz.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <istream>
#include <optional>
#include <ostream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "common/format.h"

namespace sim::io {
namespace {

using detail::parse_double;
using detail::parse_integer;

bool is_space(char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; }

std::vector<std::string_view> split(std::string_view text) {
  std::vector<std::string_view> tokens;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && is_space(text[i])) ++i;
    const std::size_t start = i;
    while (i < text.size() && !is_space(text[i])) ++i;
    if (i > start) tokens.push_back(text.substr(start, i - start));
  }
  return tokens;
}

std::string lowered(std::string_view text) {
  std::string result(text);
  for (char& c : result) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return result;
}

// One Properties entry, e.g. pos:R:3.
struct Column {
  std::string name;
  char type = 'R';
  std::size_t count = 1;
  std::size_t first = 0;  // index of its first token on a particle line
};

class ExtxyzReader {
 public:
  ExtxyzReader(std::istream& in, std::string_view source) : in_(in), source_(source) {}

  Snapshot read() {
    const std::string count_line = next_line("the particle count");
    const std::vector<std::string_view> count_tokens = split(count_line);
    const auto count = count_tokens.size() == 1 ? parse_integer(count_tokens[0]) : std::nullopt;
    if (!count || *count < 0) {
      fail(line_, "expected the particle count on the first line, found '" + count_line + "'");
    }
    const std::string comment = next_line("the comment line (Lattice, Properties, ...)");
    const int comment_line = line_;
    std::vector<std::pair<std::string, std::string>> keys = parse_key_values(comment);
    auto find = [&](std::string_view key) -> const std::string* {
      for (const auto& [name, value] : keys) {
        if (lowered(name) == key) return &value;
      }
      return nullptr;
    };

    Snapshot snapshot;
    const std::string* lattice = find("lattice");
    if (!lattice) fail(comment_line, "no Lattice=\"ax ay az bx by bz cx cy cz\" key");
    const std::array<double, 9> cell = parse_lattice(*lattice, comment_line);
    snapshot.dimension = 3;
    if (const std::string* pbc = find("pbc")) {
      std::string flags;  // first letters: "ttf" for "T T F" or "True True False"
      for (std::string_view flag : split(*pbc)) flags += lowered(flag.substr(0, 1));
      if (flags == "ttf") {
        snapshot.dimension = 2;
      } else if (flags != "ttt") {
        fail(comment_line, "pbc must be \"T T T\" (3D) or \"T T F\" (2D), found \"" + *pbc + "\"");
      }
    }
    snapshot.box_lengths = {cell[0], cell[4]};
    if (snapshot.dimension == 3) snapshot.box_lengths.push_back(cell[8]);
    snapshot.offset = detail::wrap_offset(cell[3], cell[0]);
    snapshot.strain = cell[3] / cell[4];
    if (const std::string* strain = find("strain")) {
      const auto value = parse_double(*strain);
      if (!value) fail(comment_line, "strain must be a number, found '" + *strain + "'");
      snapshot.strain = *value;
    }
    if (const std::string* step = find("step")) {
      const auto value = parse_integer(*step);
      if (!value) fail(comment_line, "step must be an integer, found '" + *step + "'");
      snapshot.step = *value;
    }

    const std::string* properties = find("properties");
    if (!properties) {
      fail(comment_line,
           "no Properties key (expected e.g. Properties=type:S:1:pos:R:3:radius:R:1)");
    }
    const std::vector<Column> columns = parse_properties(*properties, comment_line);
    const Column* position = nullptr;
    const Column* radius = nullptr;
    for (const Column& column : columns) {
      if (column.name == "pos") position = &column;
      if (column.name == "radius") radius = &column;
    }
    if (!position || position->type != 'R' || position->count != 3) {
      fail(comment_line, "Properties needs pos:R:3, found '" + *properties + "'");
    }
    if (!radius || radius->type != 'R' || radius->count != 1) {
      fail(comment_line, "Properties needs radius:R:1, found '" + *properties + "'");
    }
    const std::size_t width = columns.back().first + columns.back().count;

    const auto n = static_cast<std::size_t>(*count);
    const auto dim = static_cast<std::size_t>(snapshot.dimension);
    snapshot.position.reserve(dim * n);
    snapshot.diameter.reserve(n);
    std::optional<std::pair<double, int>> plane_z;  // z and line of the first particle in 2D
    for (std::size_t i = 0; i < n; ++i) {
      const std::string text =
          next_line("particle line " + std::to_string(i + 1) + " of " + std::to_string(n));
      const std::vector<std::string_view> tokens = split(text);
      if (tokens.size() != width) {
        fail(line_, "particle line has " + std::to_string(tokens.size()) +
                        " columns, Properties says " + std::to_string(width));
      }
      std::array<double, 3> r{};
      for (std::size_t k = 0; k < 3; ++k) {
        r[k] = number(tokens[position->first + k], "a position");
      }
      const double rad = number(tokens[radius->first], "the radius");
      if (rad <= 0.0) fail(line_, "radius must be positive, found " + common::round_trip(rad));
      snapshot.diameter.push_back(2.0 * rad);
      snapshot.position.push_back(r[0]);
      snapshot.position.push_back(r[1]);
      if (dim == 3) {
        snapshot.position.push_back(r[2]);
      } else if (!plane_z) {
        plane_z = std::make_pair(r[2], line_);
      } else if (r[2] != plane_z->first) {
        fail(line_, "pbc=\"T T F\" (2D) but z = " + common::round_trip(r[2]) +
                        " differs from z = " + common::round_trip(plane_z->first) + " at line " +
                        std::to_string(plane_z->second));
      }
    }
    detail::wrap_into_primary_cell(snapshot);
    return snapshot;
  }

 private:
  [[noreturn]] void fail(int line, const std::string& message) const {
    throw FormatError(std::string(source_), line, message);
  }

  std::string next_line(const std::string& expected) {
    std::string text;
    if (!std::getline(in_, text)) fail(line_, "file ends where " + expected + " was expected");
    ++line_;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    return text;
  }

  double number(std::string_view token, std::string_view what) const {
    const auto value = parse_double(token);
    if (!value) {
      fail(line_,
           "expected a number for " + std::string(what) + ", found '" + std::string(token) + "'");
    }
    return *value;
  }

  // key=value, key="quoted value" and bare keys (flags, value "T").
  std::vector<std::pair<std::string, std::string>> parse_key_values(std::string_view text) const {
    std::vector<std::pair<std::string, std::string>> keys;
    std::size_t i = 0;
    while (i < text.size()) {
      while (i < text.size() && is_space(text[i])) ++i;
      if (i == text.size()) break;
      const std::size_t start = i;
      while (i < text.size() && !is_space(text[i]) && text[i] != '=') ++i;
      std::string key(text.substr(start, i - start));
      if (i == text.size() || text[i] != '=') {
        keys.emplace_back(std::move(key), "T");
        continue;
      }
      ++i;  // '='
      std::string value;
      if (i < text.size() && (text[i] == '"' || text[i] == '\'')) {
        const char quote = text[i++];
        const std::size_t close = text.find(quote, i);
        if (close == std::string_view::npos) {
          fail(line_, "unterminated quoted value of key '" + key + "'");
        }
        value = std::string(text.substr(i, close - i));
        i = close + 1;
      } else {
        const std::size_t value_start = i;
        while (i < text.size() && !is_space(text[i])) ++i;
        value = std::string(text.substr(value_start, i - value_start));
      }
      keys.emplace_back(std::move(key), std::move(value));
    }
    return keys;
  }

  std::array<double, 9> parse_lattice(const std::string& value, int line) const {
    const std::vector<std::string_view> tokens = split(value);
    std::array<double, 9> cell{};
    if (tokens.size() != 9) {
      fail(line, "Lattice needs 9 numbers, found " + std::to_string(tokens.size()));
    }
    for (std::size_t k = 0; k < 9; ++k) {
      const auto x = parse_double(tokens[k]);
      if (!x) fail(line, "Lattice entry '" + std::string(tokens[k]) + "' is not a number");
      cell[k] = *x;
    }
    const bool sheared_box = cell[1] == 0.0 && cell[2] == 0.0 && cell[5] == 0.0 && cell[6] == 0.0 &&
                             cell[7] == 0.0 && cell[0] > 0.0 && cell[4] > 0.0 && cell[8] > 0.0;
    if (!sheared_box) {
      fail(line,
           "Lattice must be a = (Lx 0 0), b = (offset Ly 0), c = (0 0 Lz) with positive "
           "lengths, found \"" +
               value + "\"");
    }
    return cell;
  }

  std::vector<Column> parse_properties(const std::string& value, int line) const {
    std::vector<std::string_view> parts;
    std::string_view rest = value;
    while (true) {
      const std::size_t colon = rest.find(':');
      parts.push_back(rest.substr(0, colon));
      if (colon == std::string_view::npos) break;
      rest.remove_prefix(colon + 1);
    }
    if (parts.size() % 3 != 0) {
      fail(line, "Properties must be name:type:count triples, found '" + value + "'");
    }
    std::vector<Column> columns;
    std::size_t first = 0;
    for (std::size_t k = 0; k < parts.size(); k += 3) {
      Column column;
      column.name = std::string(parts[k]);
      const auto count = parse_integer(parts[k + 2]);
      if (parts[k + 1].size() != 1 ||
          std::string_view("SRIL").find(parts[k + 1][0]) == std::string_view::npos || !count ||
          *count < 1) {
        fail(line, "Properties entry '" + column.name + ":" + std::string(parts[k + 1]) + ":" +
                       std::string(parts[k + 2]) +
                       "' must have type S, R, I or L and a positive count");
      }
      column.type = parts[k + 1][0];
      column.count = static_cast<std::size_t>(*count);
      column.first = first;
      first += column.count;
      columns.push_back(std::move(column));
    }
    return columns;
  }

  std::istream& in_;
  std::string_view source_;
  int line_ = 0;
};

}  // namespace

void write_extxyz(const Snapshot& snapshot, std::ostream& out) {
  detail::validate_for_writing(snapshot);
  const auto dim = static_cast<std::size_t>(snapshot.dimension);
  const double length_z = dim == 3 ? snapshot.box_lengths[2] : 1.0;
  const std::string strain = common::round_trip(snapshot.strain);
  std::ostringstream text;
  text << snapshot.size() << '\n';
  text << "Lattice=\"" << common::round_trip(snapshot.box_lengths[0]) << " 0 0 "
       << common::round_trip(snapshot.offset) << ' ' << common::round_trip(snapshot.box_lengths[1])
       << " 0 0 0 " << common::round_trip(length_z) << "\" Properties=type:S:1:pos:R:3:radius:R:1"
       << " Time=" << strain << " step=" << snapshot.step << " strain=" << strain << " pbc=\""
       << (dim == 3 ? "T T T" : "T T F") << "\"\n";
  for (std::size_t i = 0; i < snapshot.size(); ++i) {
    const double d = snapshot.diameter[i];
    const double* r = &snapshot.position[i * dim];
    text << (d < detail::kSpeciesDiameterThreshold ? 'S' : 'L') << ' ' << common::round_trip(r[0])
         << ' ' << common::round_trip(r[1]) << ' ' << (dim == 3 ? common::round_trip(r[2]) : "0")
         << ' ' << common::round_trip(0.5 * d) << '\n';
  }
  out << text.str();
}

void write_extxyz(const Snapshot& snapshot, const std::filesystem::path& path) {
  std::ostringstream text;
  write_extxyz(snapshot, text);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    throw std::runtime_error("cannot open '" + path.string() +
                             "' for writing: " + std::strerror(errno));
  }
  out << text.str();
  out.close();
  if (!out) throw std::runtime_error("writing '" + path.string() + "' failed");
}

Snapshot read_extxyz(std::istream& in, std::string_view source_name) {
  ExtxyzReader reader(in, source_name);
  return reader.read();
}

Snapshot read_extxyz(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error("cannot open extended XYZ file '" + path.string() +
                             "' for reading: " + std::strerror(errno));
  }
  return read_extxyz(in, path.string());
}

}  // namespace sim::io
