// LAMMPS data files: read a configuration written by LAMMPS `write_data` (or by hand), and write
// one that LAMMPS `read_data` and OVITO accept.
//
// What is read: the header counts `atoms` and `atom types`, the box (`xlo xhi`, `ylo yhi`,
// `zlo zhi`, optional `xy xz yz`), and the `Atoms` section in atom_style sphere
// (id type diameter density x y z [ix iy iz]) or atomic (id type x y z [ix iy iz], diameter from
// the type: 1 -> 1.0, 2 -> 1.4). Every other section (Velocities, Masses, Pair Coeffs, ...) is
// skipped. The xy tilt becomes the Lees-Edwards offset; positions are unwrapped with their image
// flags and wrapped back into the primary cell [0, L_x) x [0, L_y) (x [0, L_z)).
//
// What is not: velocities, masses, molecular topology, any atom_style other than sphere and
// atomic, and boxes tilted in xz or yz. The exact conventions are in docs/formats.md.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "sim/io/snapshot.h"

namespace sim::io {

// A file that does not hold what its format promises. what() reads
// "<source>:<line>: <message>" (or "<source>: <message>" when no single line is at fault), so
// that editors and terminals can jump to the place.
class FormatError : public std::runtime_error {
 public:
  // `line` is 1-based; 0 means the error concerns the file as a whole.
  FormatError(std::string source, int line, const std::string& message);

  const std::string& source() const { return source_; }
  int line() const { return line_; }

 private:
  std::string source_;
  int line_;
};

// Reads one configuration. `dimension` (2 or 3) overrides the detection from the data: without
// it the file is 2D when all z are equal and zhi - zlo < 2 * (largest diameter), 3D when the z
// differ, and ambiguous otherwise (all z equal in a thick box), which is an error asking for
// the dimension. A given dimension that contradicts the data (2 with differing z; 3 for a file
// that looks 2D) is an error too.
//
// Snapshot.strain is xy / L_y as read (not wrapped), Snapshot.offset is xy wrapped into
// [-L_x/2, L_x/2). Snapshot.step is 0, except for files written by write_lammps_data, whose
// title line carries step and strain (the strain is taken from there when it agrees with xy,
// so that a strain beyond one box wrap survives a round trip).
//
// Throws FormatError naming the source, the line and what was expected; std::invalid_argument
// for a dimension other than 2 or 3; std::runtime_error when the file cannot be opened.
Snapshot read_lammps_data(const std::filesystem::path& path,
                          std::optional<int> dimension = std::nullopt);
Snapshot read_lammps_data(std::istream& in, std::string_view source_name,
                          std::optional<int> dimension = std::nullopt);

enum class LammpsAtomStyle {
  kSphere,  // id type diameter density x y z ix iy iz; type 1 small, 2 large; density 1
  kAtomic,  // id type x y z ix iy iz, plus a Masses section (1 and 1.96 in 2D, 1 and 2.744
            // in 3D, as the reference scripts use); diameters must be exactly 1 or 1.4
};

// Writes `snapshot` as a triclinic LAMMPS data file: origin at 0, xy = offset, 2D files with
// zlo -0.5, zhi 0.5 and z = 0, image flags 0. Numbers are written in the shortest form that reads
// back to the same double, so read_lammps_data(write_lammps_data(s)) == s exactly for a snapshot
// whose positions lie in the primary cell.
//
// Throws std::invalid_argument for an inconsistent snapshot (sizes, non-positive lengths or
// diameters, or a diameter the atomic style cannot carry) and std::runtime_error when the file
// cannot be written.
void write_lammps_data(const Snapshot& snapshot, const std::filesystem::path& path,
                       LammpsAtomStyle style = LammpsAtomStyle::kSphere);
void write_lammps_data(const Snapshot& snapshot, std::ostream& out,
                       LammpsAtomStyle style = LammpsAtomStyle::kSphere);

// Helpers shared by the text formats of sim/io (LAMMPS data, extended XYZ); not an API.
namespace detail {

// Diameters below this are the small species (D = 1), the others the large one (D = 1.4).
inline constexpr double kSpeciesDiameterThreshold = 1.2;

// The whole token as a finite double (a leading '+' is allowed), else nullopt.
std::optional<double> parse_double(std::string_view token);
// The whole token as an integer, else nullopt.
std::optional<long long> parse_integer(std::string_view token);

// `shift` wrapped into [-length_x/2, length_x/2).
double wrap_offset(double shift, double length_x);
// Moves every position into the primary cell: y (and z) into [0, L), x shifted by the offset on
// each y wrap, then into [0, L_x). Positions already inside are left bit-for-bit unchanged.
void wrap_into_primary_cell(Snapshot& snapshot);
// Throws std::invalid_argument unless the sizes and values of `snapshot` are consistent.
void validate_for_writing(const Snapshot& snapshot);

}  // namespace detail
}  // namespace sim::io
