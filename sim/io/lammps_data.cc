#include "sim/io/lammps_data.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <istream>
#include <map>
#include <ostream>
#include <sstream>
#include <utility>
#include <vector>

#include "common/format.h"

namespace sim::io {

FormatError::FormatError(std::string source, int line, const std::string& message)
    : std::runtime_error(line > 0 ? source + ":" + std::to_string(line) + ": " + message
                                  : source + ": " + message),
      source_(std::move(source)),
      line_(line) {}

namespace detail {

std::optional<double> parse_double(std::string_view token) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return std::nullopt;
  double value = 0.0;
  const char* end = token.data() + token.size();
  auto [ptr, error] = std::from_chars(token.data(), end, value);
  if (error != std::errc() || ptr != end || !std::isfinite(value)) return std::nullopt;
  return value;
}

std::optional<long long> parse_integer(std::string_view token) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return std::nullopt;
  long long value = 0;
  const char* end = token.data() + token.size();
  auto [ptr, error] = std::from_chars(token.data(), end, value);
  if (error != std::errc() || ptr != end) return std::nullopt;
  return value;
}

double wrap_offset(double shift, double length_x) {
  const double half = 0.5 * length_x;
  if (shift >= -half && shift < half) return shift;
  double wrapped = shift - length_x * std::floor(shift / length_x + 0.5);
  // NOTE: floor() of a rounded quotient can land one period off at the interval ends.
  if (wrapped >= half) wrapped -= length_x;
  if (wrapped < -half) wrapped += length_x;
  if (wrapped >= half) wrapped = -half;
  return wrapped;
}

namespace {

// Replaces `value` by its image in [0, length) and returns the number of periods removed.
double wrap_periodic(double& value, double length) {
  if (value >= 0.0 && value < length) return 0.0;
  double periods = std::floor(value / length);
  value -= periods * length;
  if (value >= length) {
    value -= length;
    periods += 1.0;
  }
  if (value < 0.0) {
    value += length;
    periods -= 1.0;
  }
  if (value < 0.0 || value >= length) value = 0.0;  // only for |value| below one ulp of length
  return periods;
}

}  // namespace

void wrap_into_primary_cell(Snapshot& snapshot) {
  const auto dim = static_cast<std::size_t>(snapshot.dimension);
  const double length_x = snapshot.box_lengths[0];
  const double length_y = snapshot.box_lengths[1];
  for (std::size_t i = 0; i < snapshot.size(); ++i) {
    double* r = &snapshot.position[i * dim];
    const double periods_y = wrap_periodic(r[1], length_y);
    if (periods_y != 0.0) r[0] -= periods_y * snapshot.offset;
    wrap_periodic(r[0], length_x);
    if (dim == 3) wrap_periodic(r[2], snapshot.box_lengths[2]);
  }
}

void validate_for_writing(const Snapshot& snapshot) {
  auto fail = [](const std::string& message) {
    throw std::invalid_argument("cannot write snapshot: " + message);
  };
  if (snapshot.dimension != 2 && snapshot.dimension != 3) {
    fail("dimension is " + std::to_string(snapshot.dimension) + ", expected 2 or 3");
  }
  const auto dim = static_cast<std::size_t>(snapshot.dimension);
  if (snapshot.box_lengths.size() != dim) {
    fail("box_lengths has " + std::to_string(snapshot.box_lengths.size()) + " entries, expected " +
         std::to_string(dim));
  }
  for (double length : snapshot.box_lengths) {
    if (!std::isfinite(length) || length <= 0.0) fail("box lengths must be finite and positive");
  }
  if (snapshot.position.size() != dim * snapshot.size()) {
    fail("position has " + std::to_string(snapshot.position.size()) + " entries, expected " +
         std::to_string(dim) + " * " + std::to_string(snapshot.size()) + " (dimension * N)");
  }
  for (std::size_t i = 0; i < snapshot.size(); ++i) {
    const double d = snapshot.diameter[i];
    if (!std::isfinite(d) || d <= 0.0) {
      fail("diameter of particle " + std::to_string(i) + " is " + common::round_trip(d) +
           ", expected a finite positive value");
    }
  }
  for (double x : snapshot.position) {
    if (!std::isfinite(x)) fail("positions must be finite");
  }
  if (!std::isfinite(snapshot.offset) || !std::isfinite(snapshot.strain)) {
    fail("offset and strain must be finite");
  }
}

}  // namespace detail

namespace {

using detail::parse_double;
using detail::parse_integer;

constexpr double kSmallDiameter = 1.0;  // type 1 of atom_style atomic
constexpr double kLargeDiameter = 1.4;  // type 2 of atom_style atomic
// Masses of the reference LAMMPS scripts: proportional to area (2D) or volume (3D).
constexpr double kLargeMass2d = 1.96;
constexpr double kLargeMass3d = 2.744;
// NOTE: thin means zhi - zlo < kThinFactor * (largest diameter). A 3D periodic box must be
// longer than twice the contact range (the largest diameter) for the minimum image to hold, so
// no valid 3D packing has a thinner box, while 2D files use a box of about one diameter.
constexpr double kThinFactor = 2.0;
// The strain on the title line of our own files is trusted when (strain L_y - xy) is a whole
// number of L_x to this relative precision.
constexpr double kTitleStrainTolerance = 1e-9;
constexpr std::string_view kTitlePrefix = "yieldscale snapshot";

// Styles LAMMPS writes after "Atoms #" that this reader does not handle.
constexpr std::array<std::string_view, 17> kOtherAtomStyles = {
    "angle",    "body",      "bond", "bpm/sphere", "charge", "dielectric", "dipole", "dpd", "edpd",
    "electron", "ellipsoid", "full", "hybrid",     "line",   "molecular",  "peri",   "tri"};

// Header keywords that LAMMPS knows and this reader ignores.
constexpr std::array<std::string_view, 17> kIgnoredHeaderKeywords = {
    "bonds",
    "angles",
    "dihedrals",
    "impropers",
    "bond types",
    "angle types",
    "dihedral types",
    "improper types",
    "extra bond per atom",
    "extra angle per atom",
    "extra dihedral per atom",
    "extra improper per atom",
    "extra special per atom",
    "ellipsoids",
    "lines",
    "triangles",
    "bodies",
};

std::string_view trim(std::string_view text) {
  const auto is_space = [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; };
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_space(text.back())) text.remove_suffix(1);
  return text;
}

std::vector<std::string_view> split(std::string_view text) {
  std::vector<std::string_view> tokens;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    const std::size_t start = i;
    while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i > start) tokens.push_back(text.substr(start, i - start));
  }
  return tokens;
}

std::string join(const std::vector<std::string_view>& tokens, std::size_t first) {
  std::string joined;
  for (std::size_t i = first; i < tokens.size(); ++i) {
    if (!joined.empty()) joined += ' ';
    joined += tokens[i];
  }
  return joined;
}

// One line of the file, split at the first '#'.
struct Line {
  int number = 0;            // 1-based
  std::string_view content;  // before '#', trimmed
  std::string_view comment;  // after '#', trimmed
};

bool starts_section(const Line& line) {
  return !line.content.empty() && std::isalpha(static_cast<unsigned char>(line.content[0]));
}

enum class AtomStyle { kSphere, kAtomic };

struct Header {
  std::optional<long long> atoms;
  std::optional<long long> atom_types;
  std::array<std::optional<std::pair<double, double>>, 3> bounds;  // lo, hi per axis
  double tilt_xy = 0.0;
  std::map<std::string, int> seen;  // keyword -> line
};

struct ParsedAtom {
  int line = 0;
  double diameter = 0.0;
  std::array<double, 3> position{};
  std::array<long long, 3> image{};
};

class DataFileReader {
 public:
  DataFileReader(std::istream& in, std::string_view source) : source_(source) {
    std::string text;
    while (std::getline(in, text)) {
      if (!text.empty() && text.back() == '\r') text.pop_back();
      storage_.push_back(std::move(text));
    }
    lines_.reserve(storage_.size());
    for (std::size_t i = 0; i < storage_.size(); ++i) {
      std::string_view view = storage_[i];
      Line line;
      line.number = static_cast<int>(i) + 1;
      const std::size_t hash = view.find('#');
      line.content = trim(view.substr(0, hash));
      if (hash != std::string_view::npos) line.comment = trim(view.substr(hash + 1));
      lines_.push_back(line);
    }
  }

  Snapshot read(std::optional<int> dimension) {
    if (lines_.empty()) fail(0, "empty file: expected a LAMMPS data file (title line, header)");
    std::size_t next = read_header();
    check_header(next);
    std::optional<std::vector<ParsedAtom>> atoms;
    int atoms_line = 0;
    std::vector<std::string> sections;
    while (next < lines_.size()) {
      const Line& title = lines_[next];
      std::size_t end = next + 1;
      std::vector<const Line*> body;
      for (; end < lines_.size() && !starts_section(lines_[end]); ++end) {
        if (!lines_[end].content.empty()) body.push_back(&lines_[end]);
      }
      const std::string name(title.content);
      sections.push_back(name);
      if (name == "Atoms") {
        if (atoms) {
          fail(title.number,
               "second Atoms section (the first is at line " + std::to_string(atoms_line) + ")");
        }
        atoms = parse_atoms(title, body);
        atoms_line = title.number;
      } else if (name == "Velocities") {
        check_count(title, body, *header_.atoms, "atoms");
      } else if (name == "Masses") {
        check_count(title, body, *header_.atom_types, "atom types");
      }  // every other section is skipped
      next = end;
    }
    if (!atoms) {
      std::string found;
      for (const std::string& name : sections) found += (found.empty() ? "" : ", ") + name;
      fail(0, "no Atoms section (sections found: " + (found.empty() ? "none" : found) + ")");
    }
    return build_snapshot(*atoms, atoms_line, dimension);
  }

 private:
  [[noreturn]] void fail(int line, const std::string& message) const {
    throw FormatError(std::string(source_), line, message);
  }

  double number(const Line& line, std::string_view token, std::string_view what) const {
    const auto value = parse_double(token);
    if (!value) {
      fail(line.number,
           "expected a number for " + std::string(what) + ", found '" + std::string(token) + "'");
    }
    return *value;
  }

  long long integer(const Line& line, std::string_view token, std::string_view what) const {
    const auto value = parse_integer(token);
    if (!value) {
      fail(line.number,
           "expected an integer for " + std::string(what) + ", found '" + std::string(token) + "'");
    }
    return *value;
  }

  // Parses the header (from line 2 on) and returns the index of the first section line.
  std::size_t read_header() {
    std::size_t i = 1;  // line 1 is the title, always skipped
    for (; i < lines_.size(); ++i) {
      const Line& line = lines_[i];
      if (line.content.empty()) continue;
      if (starts_section(line)) break;
      const std::vector<std::string_view> tokens = split(line.content);
      std::size_t count = 0;
      while (count < tokens.size() && parse_double(tokens[count])) ++count;
      const std::string keyword = join(tokens, count);
      if (keyword.empty()) {
        fail(line.number, "header line has numbers but no keyword (expected e.g. '4 atoms')");
      }
      auto expect_count = [&](std::size_t expected) {
        if (count != expected) {
          fail(line.number, "header keyword '" + keyword + "' expects " + std::to_string(expected) +
                                " number(s), found " + std::to_string(count));
        }
      };
      if (const auto [it, inserted] = header_.seen.emplace(keyword, line.number); !inserted) {
        fail(line.number, "header keyword '" + keyword + "' appears twice (first at line " +
                              std::to_string(it->second) + ")");
      }
      if (keyword == "atoms") {
        expect_count(1);
        header_.atoms = integer(line, tokens[0], "the number of atoms");
        if (*header_.atoms < 0) fail(line.number, "the number of atoms must not be negative");
      } else if (keyword == "atom types") {
        expect_count(1);
        header_.atom_types = integer(line, tokens[0], "the number of atom types");
        if (*header_.atom_types < 1) fail(line.number, "the number of atom types must be >= 1");
      } else if (keyword == "xlo xhi" || keyword == "ylo yhi" || keyword == "zlo zhi") {
        expect_count(2);
        const auto axis = static_cast<std::size_t>(keyword[0] - 'x');
        const double lo = number(line, tokens[0], keyword.substr(0, 3));
        const double hi = number(line, tokens[1], keyword.substr(4, 3));
        if (!(hi > lo)) {
          fail(line.number, "'" + keyword + "' needs hi > lo, found " + common::round_trip(lo) +
                                " " + common::round_trip(hi));
        }
        header_.bounds[axis] = std::make_pair(lo, hi);
      } else if (keyword == "xy xz yz") {
        expect_count(3);
        header_.tilt_xy = number(line, tokens[0], "xy");
        const double xz = number(line, tokens[1], "xz");
        const double yz = number(line, tokens[2], "yz");
        if (xz != 0.0 || yz != 0.0) {
          const std::string found =
              "xz = " + common::round_trip(xz) + ", yz = " + common::round_trip(yz);
          fail(line.number,
               "xz and yz tilts must be 0 (only the xy tilt is a Lees-Edwards offset), found " +
                   found);
        }
      } else if (std::find(kIgnoredHeaderKeywords.begin(), kIgnoredHeaderKeywords.end(), keyword) ==
                 kIgnoredHeaderKeywords.end()) {
        fail(line.number, "unknown header keyword '" + keyword +
                              "' (expected 'atoms', 'atom types', 'xlo xhi', 'ylo yhi', "
                              "'zlo zhi', 'xy xz yz' or another LAMMPS header keyword)");
      }
    }
    return i;
  }

  void check_header(std::size_t next) {
    const int line = next < lines_.size() ? lines_[next].number : 0;
    const std::string where = next < lines_.size() ? "before the first section" : "in the file";
    if (!header_.atoms) fail(line, "no 'N atoms' header line " + where);
    if (!header_.atom_types) fail(line, "no 'N atom types' header line " + where);
    if (!header_.bounds[0]) fail(line, "no 'xlo xhi' header line " + where);
    if (!header_.bounds[1]) fail(line, "no 'ylo yhi' header line " + where);
    // LAMMPS's default when the line is missing.
    if (!header_.bounds[2]) header_.bounds[2] = std::make_pair(-0.5, 0.5);
  }

  void check_count(const Line& title, const std::vector<const Line*>& body, long long expected,
                   std::string_view what) const {
    if (static_cast<long long>(body.size()) != expected) {
      fail(title.number, std::string(title.content) + " section has " +
                             std::to_string(body.size()) + " lines, expected " +
                             std::to_string(expected) + " (the header's " + std::string(what) +
                             ", line " + std::to_string(header_.seen.at(std::string(what))) + ")");
    }
  }

  AtomStyle atom_style(const Line& title, std::size_t columns, int first_line) const {
    const std::vector<std::string_view> words = split(title.comment);
    const std::string_view declared = words.empty() ? std::string_view() : words[0];
    auto columns_hint = [](AtomStyle style) {
      return style == AtomStyle::kSphere ? "7 or 10 columns (id type diameter density x y z "
                                           "[ix iy iz])"
                                         : "5 or 8 columns (id type x y z [ix iy iz])";
    };
    std::optional<AtomStyle> style;
    if (declared == "sphere") style = AtomStyle::kSphere;
    if (declared == "atomic") style = AtomStyle::kAtomic;
    if (style) {
      const bool fits = *style == AtomStyle::kSphere ? (columns == 7 || columns == 10)
                                                     : (columns == 5 || columns == 8);
      if (!fits) {
        fail(first_line, "'Atoms # " + std::string(declared) + "' expects " + columns_hint(*style) +
                             ", found " + std::to_string(columns));
      }
      return *style;
    }
    if (std::find(kOtherAtomStyles.begin(), kOtherAtomStyles.end(), declared) !=
        kOtherAtomStyles.end()) {
      fail(title.number, "atom_style " + std::string(declared) +
                             " is not supported (expected 'Atoms # sphere' or 'Atoms # atomic')");
    }
    if (columns == 7 || columns == 10) return AtomStyle::kSphere;
    if (columns == 5 || columns == 8) return AtomStyle::kAtomic;
    fail(first_line, "cannot tell the atom_style from " + std::to_string(columns) +
                         " columns: sphere has " + columns_hint(AtomStyle::kSphere) +
                         ", atomic has " + columns_hint(AtomStyle::kAtomic) +
                         "; write 'Atoms # sphere' or 'Atoms # atomic' to say which");
  }

  std::vector<ParsedAtom> parse_atoms(const Line& title, const std::vector<const Line*>& body) {
    check_count(title, body, *header_.atoms, "atoms");
    std::vector<ParsedAtom> atoms(body.size());
    if (body.empty()) return atoms;
    const std::size_t columns = split(body[0]->content).size();
    const AtomStyle style = atom_style(title, columns, body[0]->number);
    const std::size_t first_coordinate = style == AtomStyle::kSphere ? 4 : 2;
    const auto n = static_cast<long long>(body.size());
    for (const Line* line : body) {
      const std::vector<std::string_view> tokens = split(line->content);
      if (tokens.size() != columns) {
        fail(line->number, "Atoms line has " + std::to_string(tokens.size()) +
                               " columns but the first one (line " +
                               std::to_string(body[0]->number) + ") has " +
                               std::to_string(columns));
      }
      const long long id = integer(*line, tokens[0], "the atom id");
      if (id < 1 || id > n) {
        fail(line->number, "atom id " + std::to_string(id) + " is outside 1.." + std::to_string(n) +
                               " (ids must be 1..N for the header's " + std::to_string(n) +
                               " atoms)");
      }
      ParsedAtom& atom = atoms[static_cast<std::size_t>(id - 1)];
      if (atom.line != 0) {
        fail(line->number, "atom id " + std::to_string(id) + " appears twice (lines " +
                               std::to_string(atom.line) + " and " + std::to_string(line->number) +
                               ")");
      }
      atom.line = line->number;
      const long long type = integer(*line, tokens[1], "the atom type");
      if (type < 1 || type > *header_.atom_types) {
        fail(line->number, "atom type " + std::to_string(type) + " is outside 1.." +
                               std::to_string(*header_.atom_types) + " (the header's atom types)");
      }
      if (style == AtomStyle::kSphere) {
        atom.diameter = number(*line, tokens[2], "the diameter");
        if (atom.diameter <= 0.0) {
          fail(line->number, "diameter must be positive, found " + std::string(tokens[2]));
        }
        number(*line, tokens[3], "the density");
      } else if (type == 1 || type == 2) {
        atom.diameter = type == 1 ? kSmallDiameter : kLargeDiameter;
      } else {
        fail(line->number, "atom_style atomic: type " + std::to_string(type) +
                               " has no diameter (type 1 is D = 1, type 2 is D = 1.4); "
                               "use atom_style sphere for other diameters");
      }
      static constexpr std::array<std::string_view, 3> kAxis = {"x", "y", "z"};
      static constexpr std::array<std::string_view, 3> kImage = {"ix", "iy", "iz"};
      for (std::size_t k = 0; k < 3; ++k) {
        atom.position[k] = number(*line, tokens[first_coordinate + k], kAxis[k]);
        if (columns > first_coordinate + 3) {
          atom.image[k] = integer(*line, tokens[first_coordinate + 3 + k], kImage[k]);
        }
      }
    }
    return atoms;
  }

  int decide_dimension(const std::vector<ParsedAtom>& atoms, int atoms_line,
                       std::optional<int> requested) const {
    const auto [zlo, zhi] = *header_.bounds[2];
    double largest = kLargeDiameter;  // for a file without atoms
    if (!atoms.empty()) {
      largest = 0.0;
      for (const ParsedAtom& atom : atoms) largest = std::max(largest, atom.diameter);
    }
    // In file order: the first atom, and the first one whose z differs from it.
    const ParsedAtom* first = nullptr;
    for (const ParsedAtom& atom : atoms) {
      if (!first || atom.line < first->line) first = &atom;
    }
    const ParsedAtom* differing = nullptr;
    for (const ParsedAtom& atom : atoms) {
      if (atom.position[2] != first->position[2] && (!differing || atom.line < differing->line)) {
        differing = &atom;
      }
    }
    const bool thin = zhi - zlo < kThinFactor * largest;
    const std::string thickness = "zhi - zlo = " + common::round_trip(zhi - zlo) +
                                  (thin ? " < " : " >= ") + common::round_trip(kThinFactor) +
                                  " * largest diameter " + common::round_trip(largest);
    const std::string z_differ =
        differing ? "z differs between atoms (z = " + common::round_trip(first->position[2]) +
                        " at line " + std::to_string(first->line) +
                        ", z = " + common::round_trip(differing->position[2]) + " at line " +
                        std::to_string(differing->line) + ")"
                  : "";
    const std::string z_equal =
        atoms.empty() ? "there are no atoms"
                      : "all atoms have z = " + common::round_trip(first->position[2]);
    const int line = requested ? atoms_line : 0;
    if (requested == 2) {
      if (differing) fail(differing->line, "dimension 2 was requested but " + z_differ);
      return 2;
    }
    if (requested == 3) {
      if (!differing && thin) {
        fail(line,
             "dimension 3 was requested but the file looks 2D: " + z_equal + " and " + thickness);
      }
      return 3;
    }
    if (differing) return 3;
    if (thin) return 2;
    fail(0, "cannot tell the dimension: " + z_equal + " (2D) but " + thickness +
                " (3D); pass the dimension explicitly");
  }

  // Step and strain from a title line written by write_lammps_data.
  void read_title(Snapshot& snapshot, double length_x, double length_y, double tilt_xy) const {
    const std::string_view title = trim(storage_[0]);
    if (title.substr(0, kTitlePrefix.size()) != kTitlePrefix) return;
    std::string text(title);
    std::replace(text.begin(), text.end(), ',', ' ');
    const std::vector<std::string_view> tokens = split(text);
    for (std::size_t i = 0; i + 2 < tokens.size(); ++i) {
      if (tokens[i + 1] != "=") continue;
      if (tokens[i] == "step") {
        if (const auto step = parse_integer(tokens[i + 2])) snapshot.step = *step;
      } else if (tokens[i] == "strain") {
        const auto strain = parse_double(tokens[i + 2]);
        if (!strain) continue;
        double mismatch = *strain * length_y - tilt_xy;
        mismatch -= length_x * std::round(mismatch / length_x);
        if (std::abs(mismatch) <= kTitleStrainTolerance * length_x) snapshot.strain = *strain;
      }
    }
  }

  Snapshot build_snapshot(const std::vector<ParsedAtom>& atoms, int atoms_line,
                          std::optional<int> requested) const {
    Snapshot snapshot;
    snapshot.dimension = decide_dimension(atoms, atoms_line, requested);
    const auto dim = static_cast<std::size_t>(snapshot.dimension);
    std::array<double, 3> lo{};
    std::array<double, 3> length{};
    for (std::size_t k = 0; k < 3; ++k) {
      lo[k] = header_.bounds[k]->first;
      length[k] = header_.bounds[k]->second - header_.bounds[k]->first;
    }
    snapshot.box_lengths.assign(length.begin(), length.begin() + static_cast<long>(dim));
    const double tilt_xy = header_.tilt_xy;
    snapshot.offset = detail::wrap_offset(tilt_xy, length[0]);
    snapshot.strain = tilt_xy / length[1];
    read_title(snapshot, length[0], length[1], tilt_xy);

    snapshot.diameter.reserve(atoms.size());
    snapshot.position.reserve(dim * atoms.size());
    for (const ParsedAtom& atom : atoms) {
      snapshot.diameter.push_back(atom.diameter);
      const auto ix = static_cast<double>(atom.image[0]);
      const auto iy = static_cast<double>(atom.image[1]);
      const auto iz = static_cast<double>(atom.image[2]);
      snapshot.position.push_back((atom.position[0] - lo[0]) + (ix * length[0] + iy * tilt_xy));
      snapshot.position.push_back((atom.position[1] - lo[1]) + iy * length[1]);
      if (dim == 3) snapshot.position.push_back((atom.position[2] - lo[2]) + iz * length[2]);
    }
    detail::wrap_into_primary_cell(snapshot);
    return snapshot;
  }

  std::string_view source_;
  std::vector<std::string> storage_;
  std::vector<Line> lines_;
  Header header_;
};

}  // namespace

Snapshot read_lammps_data(std::istream& in, std::string_view source_name,
                          std::optional<int> dimension) {
  if (dimension && *dimension != 2 && *dimension != 3) {
    throw std::invalid_argument("read_lammps_data: dimension must be 2 or 3, got " +
                                std::to_string(*dimension));
  }
  DataFileReader reader(in, source_name);
  return reader.read(dimension);
}

Snapshot read_lammps_data(const std::filesystem::path& path, std::optional<int> dimension) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error("cannot open LAMMPS data file '" + path.string() +
                             "' for reading: " + std::strerror(errno));
  }
  return read_lammps_data(in, path.string(), dimension);
}

void write_lammps_data(const Snapshot& snapshot, std::ostream& out, LammpsAtomStyle style) {
  detail::validate_for_writing(snapshot);
  const bool atomic = style == LammpsAtomStyle::kAtomic;
  if (atomic) {
    for (std::size_t i = 0; i < snapshot.size(); ++i) {
      const double d = snapshot.diameter[i];
      if (d != kSmallDiameter && d != kLargeDiameter) {
        throw std::invalid_argument("cannot write atom_style atomic: particle " +
                                    std::to_string(i) + " has diameter " + common::round_trip(d) +
                                    ", but the type carries only 1 or 1.4; use atom_style sphere");
      }
    }
  }
  const auto dim = static_cast<std::size_t>(snapshot.dimension);
  const double length_x = snapshot.box_lengths[0];
  const double length_y = snapshot.box_lengths[1];
  const double tilt_xy = detail::wrap_offset(snapshot.offset, length_x);

  std::ostringstream text;
  text << kTitlePrefix << ", step = " << snapshot.step
       << ", strain = " << common::round_trip(snapshot.strain) << ", dimension = " << dim
       << ", atom_style " << (atomic ? "atomic" : "sphere") << "\n\n";
  text << snapshot.size() << " atoms\n2 atom types\n\n";
  text << "0 " << common::round_trip(length_x) << " xlo xhi\n";
  text << "0 " << common::round_trip(length_y) << " ylo yhi\n";
  if (dim == 3) {
    text << "0 " << common::round_trip(snapshot.box_lengths[2]) << " zlo zhi\n";
  } else {
    text << "-0.5 0.5 zlo zhi\n";
  }
  text << common::round_trip(tilt_xy) << " 0 0 xy xz yz\n\n";
  if (atomic) {
    text << "Masses\n\n1 1\n2 " << common::round_trip(dim == 2 ? kLargeMass2d : kLargeMass3d)
         << "\n\n";
  }
  text << "Atoms # " << (atomic ? "atomic" : "sphere") << "\n\n";
  for (std::size_t i = 0; i < snapshot.size(); ++i) {
    const double d = snapshot.diameter[i];
    const int type = d < detail::kSpeciesDiameterThreshold ? 1 : 2;
    text << i + 1 << ' ' << type << ' ';
    if (!atomic) text << common::round_trip(d) << " 1 ";
    const double* r = &snapshot.position[i * dim];
    text << common::round_trip(r[0]) << ' ' << common::round_trip(r[1]) << ' '
         << (dim == 3 ? common::round_trip(r[2]) : "0") << " 0 0 0\n";
  }
  out << text.str();
}

void write_lammps_data(const Snapshot& snapshot, const std::filesystem::path& path,
                       LammpsAtomStyle style) {
  std::ostringstream text;
  write_lammps_data(snapshot, text, style);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    throw std::runtime_error("cannot open '" + path.string() +
                             "' for writing: " + std::strerror(errno));
  }
  out << text.str();
  out.close();
  if (!out) throw std::runtime_error("writing '" + path.string() + "' failed");
}

}  // namespace sim::io
