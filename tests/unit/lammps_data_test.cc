#include "sim/io/lammps_data.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "sim/io/snapshot.h"

namespace sim::io {
namespace {

using ::testing::HasSubstr;

std::filesystem::path reference(const std::string& name) {
  return std::filesystem::path(YS_TEST_DATA_DIR) / "reference" / name;
}

// A scratch directory per test, removed afterwards.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("ys_lammps_" + std::string(info->test_suite_name()) + "_" + info->name());
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

void expect_same(const Snapshot& actual, const Snapshot& expected) {
  EXPECT_EQ(actual.dimension, expected.dimension);
  EXPECT_EQ(actual.step, expected.step);
  EXPECT_EQ(actual.strain, expected.strain);
  EXPECT_EQ(actual.offset, expected.offset);
  EXPECT_EQ(actual.box_lengths, expected.box_lengths);
  EXPECT_EQ(actual.diameter, expected.diameter);
  EXPECT_EQ(actual.position, expected.position);
}

Snapshot read_text(const std::string& text, std::optional<int> dimension = std::nullopt) {
  std::istringstream in(text);
  return read_lammps_data(in, "test.data", dimension);
}

// The message of the FormatError that reading `text` throws ("" if none is thrown).
std::string error_of(const std::string& text, std::optional<int> dimension = std::nullopt) {
  try {
    read_text(text, dimension);
  } catch (const FormatError& error) {
    return error.what();
  }
  return "";
}

// A random bidisperse packing-like snapshot with positions in the primary cell.
Snapshot random_snapshot(int dimension, std::size_t n, double strain, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Snapshot s;
  s.dimension = dimension;
  s.step = 1234;
  s.strain = strain;
  s.box_lengths = {9.0 + unit(rng), 11.0 + unit(rng)};
  if (dimension == 3) s.box_lengths.push_back(7.0 + unit(rng));
  s.offset = detail::wrap_offset(strain * s.box_lengths[1], s.box_lengths[0]);
  for (std::size_t i = 0; i < n; ++i) {
    s.diameter.push_back(i % 2 == 0 ? 1.0 : 1.4);
    for (int k = 0; k < dimension; ++k) {
      s.position.push_back(unit(rng) * s.box_lengths[static_cast<std::size_t>(k)]);
    }
  }
  return s;
}

// ---------------------------------------------------------------- reference files

TEST(LammpsDataRead, TwoDimensionalSphereWithImageFlags) {
  Snapshot expected;
  expected.dimension = 2;
  expected.box_lengths = {8.0, 6.0};
  expected.offset = 1.5;
  expected.strain = 0.25;
  // Sorted by id; worked out in data/reference/lammps_2d_sphere_images.data's terms:
  // id 1: x = (2 + 4) + 1 * 8 = 14 -> 6; id 2: unwrapped (-10, -0.25), wrapped up one image
  // (x + 1.5) and by two box lengths; id 4: the image up and the wrap cancel.
  expected.diameter = {1.4, 1.0, 1.0, 1.4};
  expected.position = {6.0, 4.0, 7.5, 5.75, 0.5, 0.5, 4.25, 5.5};
  expect_same(read_lammps_data(reference("lammps_2d_sphere_images.data")), expected);
  expect_same(read_lammps_data(reference("lammps_2d_sphere_images.data"), 2), expected);
}

TEST(LammpsDataRead, ThreeDimensionalAtomic) {
  Snapshot expected;
  expected.dimension = 3;
  expected.box_lengths = {4.0, 4.0, 4.0};
  expected.offset = -0.5;
  expected.strain = -0.125;
  expected.diameter = {1.0, 1.4, 1.0, 1.4};
  expected.position = {0.5, 0.5, 1.0, 3.5, 3.5, 3.5, 1.0, 1.0, 2.0, 2.0, 2.0, 1.5};
  expect_same(read_lammps_data(reference("lammps_3d_atomic.data")), expected);
  expect_same(read_lammps_data(reference("lammps_3d_atomic.data"), 3), expected);
}

TEST(LammpsDataRead, TiltBeyondHalfBoxWrapsTheOffsetButNotTheStrain) {
  Snapshot expected;
  expected.dimension = 2;
  expected.box_lengths = {10.0, 8.0};
  expected.offset = -3.0;   // 7 - 10
  expected.strain = 0.875;  // 7 / 8, as read
  expected.diameter = {1.4, 1.0, 1.0};
  // id 1: y = 9 -> 1 with x - offset = 2 + 3; id 2: y = -1 -> 7 with x + offset = -4 -> 6.
  expected.position = {5.0, 1.0, 6.0, 7.0, 9.5, 4.0};
  expect_same(read_lammps_data(reference("lammps_2d_wrapped_tilt.data")), expected);
}

TEST(LammpsDataRead, SourceIsThePathInErrors) {
  try {
    read_lammps_data(reference("lammps_3d_atomic.data"), 2);
    FAIL() << "expected a FormatError";
  } catch (const FormatError& error) {
    EXPECT_EQ(error.source(), reference("lammps_3d_atomic.data").string());
    EXPECT_EQ(error.line(), 19);  // the first line whose z differs from the first atom's
    EXPECT_THAT(error.what(),
                HasSubstr("lammps_3d_atomic.data:19: dimension 2 was requested but z differs "
                          "between atoms (z = -0.5 at line 18, z = 1.5 at line 19)"));
  }
}

TEST(LammpsDataRead, MissingFileIsARuntimeError) {
  EXPECT_THROW(read_lammps_data(reference("does_not_exist.data")), std::runtime_error);
}

TEST(LammpsDataRead, DimensionOtherThanTwoOrThreeIsRejected) {
  EXPECT_THROW(read_lammps_data(reference("lammps_3d_atomic.data"), 1), std::invalid_argument);
}

// ---------------------------------------------------------------- parsing details

// A minimal valid 2D file; tests replace pieces of it.
const std::string kMinimal2d =
    "title line\n"
    "\n"
    "2 atoms\n"
    "2 atom types\n"
    "0 4 xlo xhi\n"
    "0 4 ylo yhi\n"
    "-0.5 0.5 zlo zhi\n"
    "\n"
    "Atoms # sphere\n"
    "\n"
    "1 1 1 1 1 1 0\n"
    "2 2 1.4 1 3 3 0\n";

TEST(LammpsDataRead, OrthogonalBoxHasNoOffset) {
  const Snapshot s = read_text(kMinimal2d);
  EXPECT_EQ(s.dimension, 2);
  EXPECT_EQ(s.offset, 0.0);
  EXPECT_EQ(s.strain, 0.0);
  EXPECT_EQ(s.step, 0);
  EXPECT_EQ(s.position, (std::vector<double>{1, 1, 3, 3}));
}

TEST(LammpsDataRead, CommentsAnywhereAndCrLfLineEnds) {
  const std::string text =
      "# a title that looks like a comment\r\n"
      "2 atoms # count\r\n"
      "# a comment line in the header\r\n"
      "2 atom types\r\n"
      "0 4 xlo xhi\r\n"
      "0 4 ylo yhi\r\n"
      "Atoms # sphere (the style word comes first)\r\n"
      "# a comment line in the section\r\n"
      "2 2 1.4 1 3 3 0 # large\r\n"
      "1 1 1 1 1 1 0\r\n";
  const Snapshot s = read_text(text);
  EXPECT_EQ(s.diameter, (std::vector<double>{1.0, 1.4}));
  EXPECT_EQ(s.position, (std::vector<double>{1, 1, 3, 3}));
  EXPECT_EQ(s.box_lengths, (std::vector<double>{4, 4}));  // zlo zhi defaults to -0.5 0.5
}

TEST(LammpsDataRead, StyleFromColumnCount) {
  const std::string header = "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms\n\n";
  const Snapshot sphere = read_text(header + "1 1 1.2 1 1 1 0\n2 2 1.3 1 3 3 0\n");
  EXPECT_EQ(sphere.diameter, (std::vector<double>{1.2, 1.3}));
  const Snapshot sphere_images =
      read_text(header + "1 1 1.2 1 1 1 0 0 0 0\n2 2 1.3 1 3 3 0 1 0 0\n");
  EXPECT_EQ(sphere_images.position, (std::vector<double>{1, 1, 3, 3}));
  const Snapshot atomic = read_text(header + "1 2 1 1 0\n2 1 3 3 0\n");
  EXPECT_EQ(atomic.diameter, (std::vector<double>{1.4, 1.0}));
  const Snapshot atomic_images = read_text(header + "1 2 1 1 0 0 0 0\n2 1 3 3 0 0 0 0\n");
  EXPECT_EQ(atomic_images.diameter, (std::vector<double>{1.4, 1.0}));
}

TEST(LammpsDataRead, UnknownSectionsAreSkippedWhereverTheyAre) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n\n"
      "PairIJ Coeffs # soft\n\n1 1 10 1\n1 2 10 1.2\n2 2 10 1.4\n\n"
      "Atoms # sphere\n\n1 1 1 1 1 1 0\n2 2 1.4 1 3 3 0\n\n"
      "Velocities\n\n1 0 0 0 0 0 0\n2 0 0 0 0 0 0\n\n"
      "Bond Coeffs # harmonic\n\n1 harmonic 1 1\n";
  EXPECT_EQ(read_text(text).size(), 2u);
}

TEST(LammpsDataRead, TitleOfOwnFilesCarriesStepAndStrain) {
  const std::string body =
      "\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n1 0 0 xy xz yz\n"
      "Atoms # sphere\n1 1 1 1 1 1 0\n2 2 1.4 1 3 3 0\n";
  // 1.25 * 4 = 5 = 1 + one box length: consistent with xy = 1.
  const Snapshot own = read_text("yieldscale snapshot, step = 17, strain = 1.25" + body);
  EXPECT_EQ(own.step, 17);
  EXPECT_EQ(own.strain, 1.25);
  EXPECT_EQ(own.offset, 1.0);
  // A strain that disagrees with the box is ignored: the box decides.
  const Snapshot edited = read_text("yieldscale snapshot, step = 17, strain = 1.3" + body);
  EXPECT_EQ(edited.step, 17);
  EXPECT_EQ(edited.strain, 0.25);
  // Other titles are not interpreted.
  const Snapshot foreign = read_text("LAMMPS data file, timestep = 17, strain = 1.25" + body);
  EXPECT_EQ(foreign.step, 0);
  EXPECT_EQ(foreign.strain, 0.25);
}

TEST(LammpsDataRead, OffsetWrapsIntoHalfOpenInterval) {
  EXPECT_EQ(detail::wrap_offset(5.0, 10.0), -5.0);
  EXPECT_EQ(detail::wrap_offset(-5.0, 10.0), -5.0);
  EXPECT_EQ(detail::wrap_offset(4.75, 10.0), 4.75);
  EXPECT_EQ(detail::wrap_offset(-15.5, 10.0), 4.5);
  EXPECT_EQ(detail::wrap_offset(25.0, 10.0), -5.0);
  const double almost_half = std::nextafter(5.0, 0.0);
  EXPECT_EQ(detail::wrap_offset(almost_half, 10.0), almost_half);
}

TEST(LammpsDataRead, PositionOnTheUpperFaceWrapsToZeroWithTheOffset) {
  const std::string text =
      "t\n1 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n1 0 0 xy xz yz\n"
      "Atoms # sphere\n1 1 1 1 0.5 4 0\n";
  const Snapshot s = read_text(text);
  EXPECT_EQ(s.position, (std::vector<double>{3.5, 0.0}));  // 0.5 - 1 + 4
}

TEST(LammpsDataRead, DimensionDetection) {
  // Thin box, equal z: 2D. Thick box, differing z: 3D.
  EXPECT_EQ(read_text(kMinimal2d).dimension, 2);
  const std::string thick =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n"
      "Atoms # sphere\n1 1 1 1 1 1 1\n2 2 1.4 1 3 3 3\n";
  EXPECT_EQ(read_text(thick).dimension, 3);
  EXPECT_EQ(read_text(thick).box_lengths, (std::vector<double>{4, 4, 4}));
  // Equal z in a thick box is ambiguous; an explicit dimension settles it either way.
  const std::string flat_in_thick =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n"
      "Atoms # sphere\n1 1 1 1 1 1 2\n2 2 1.4 1 3 3 2\n";
  EXPECT_THAT(error_of(flat_in_thick),
              HasSubstr("test.data: cannot tell the dimension: all atoms have z = 2 (2D) but "
                        "zhi - zlo = 4 >= 2 * largest diameter 1.4 (3D)"));
  EXPECT_EQ(read_text(flat_in_thick, 2).dimension, 2);
  EXPECT_EQ(read_text(flat_in_thick, 3).dimension, 3);
  EXPECT_EQ(read_text(flat_in_thick, 3).position, (std::vector<double>{1, 1, 2, 3, 3, 2}));
}

// ---------------------------------------------------------------- errors

TEST(LammpsDataErrors, LooksTwoDimensionalButThreeRequested) {
  EXPECT_THAT(error_of(kMinimal2d, 3),
              HasSubstr("test.data:9: dimension 3 was requested but the file looks 2D: all atoms "
                        "have z = 0 and zhi - zlo = 1 < 2 * largest diameter 1.4"));
}

TEST(LammpsDataErrors, DifferingZButTwoRequested) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n"
      "Atoms # sphere\n1 1 1 1 1 1 1\n2 2 1.4 1 3 3 3\n";
  EXPECT_THAT(error_of(text, 2),
              HasSubstr("test.data:9: dimension 2 was requested but z differs between atoms "
                        "(z = 1 at line 8, z = 3 at line 9)"));
}

TEST(LammpsDataErrors, MissingAtomsSection) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n\nMasses\n\n1 1\n2 1.96\n"
      "\nPair Coeffs\n\n1 1 1\n2 1 1\n";
  EXPECT_THAT(error_of(text),
              HasSubstr("test.data: no Atoms section (sections found: Masses, Pair Coeffs)"));
  EXPECT_THAT(error_of("t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n"),
              HasSubstr("test.data: no Atoms section (sections found: none)"));
}

TEST(LammpsDataErrors, AtomCountDisagreesWithHeader) {
  const std::string text =
      "t\n3 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n\nAtoms # sphere\n\n"
      "1 1 1 1 1 1 0\n2 2 1.4 1 3 3 0\n\nVelocities\n\n1 0 0 0 0 0 0\n";
  EXPECT_THAT(error_of(text),
              HasSubstr("test.data:7: Atoms section has 2 lines, expected 3 (the header's atoms, "
                        "line 2)"));
}

TEST(LammpsDataErrors, VelocityAndMassCountsAreChecked) {
  EXPECT_THAT(error_of(kMinimal2d + "\nVelocities\n\n1 0 0 0 0 0 0\n"),
              HasSubstr("test.data:14: Velocities section has 1 lines, expected 2"));
  EXPECT_THAT(error_of(kMinimal2d + "\nMasses\n\n1 1\n"),
              HasSubstr("test.data:14: Masses section has 1 lines, expected 2 (the header's atom "
                        "types, line 4)"));
}

TEST(LammpsDataErrors, DuplicateId) {
  const std::string text =
      "t\n3 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n"
      "1 1 1 1 1 1 0\n3 2 1.4 1 3 3 0\n1 1 1 1 2 2 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:9: atom id 1 appears twice (lines 7 and 9)"));
}

TEST(LammpsDataErrors, IdOutsideOneToN) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n"
      "1 1 1 1 1 1 0\n3 2 1.4 1 3 3 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:8: atom id 3 is outside 1..2 (ids must be "
                                        "1..N for the header's 2 atoms)"));
}

TEST(LammpsDataErrors, TiltInXzOrYz) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n0.5 0.25 0 xy xz yz\n"
      "Atoms # sphere\n1 1 1 1 1 1 1\n2 2 1.4 1 3 3 3\n";
  EXPECT_THAT(error_of(text),
              HasSubstr("test.data:7: xz and yz tilts must be 0 (only the xy tilt is a "
                        "Lees-Edwards offset), found xz = 0.25, yz = 0"));
}

TEST(LammpsDataErrors, AmbiguousColumnCount) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms\n1 1 1 1 1 0\n2 2 1 3 3 0\n";
  EXPECT_THAT(error_of(text),
              HasSubstr("test.data:7: cannot tell the atom_style from 6 columns: sphere has 7 or "
                        "10 columns (id type diameter density x y z [ix iy iz]), atomic has 5 or "
                        "8 columns (id type x y z [ix iy iz]); write 'Atoms # sphere' or "
                        "'Atoms # atomic' to say which"));
}

TEST(LammpsDataErrors, DeclaredStyleDisagreesWithColumns) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n1 1 1 1 0\n2 2 3 3 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:7: 'Atoms # sphere' expects 7 or 10 columns"
                                        " (id type diameter density x y z [ix iy iz]), found 5"));
}

TEST(LammpsDataErrors, UnsupportedAtomStyle) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # full\n"
      "1 1 1 0 1 1 0\n2 1 2 0 3 3 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:6: atom_style full is not supported"));
}

TEST(LammpsDataErrors, InconsistentColumnCount) {
  const std::string text =
      "t\n2 atoms\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n"
      "1 1 1 1 1 1 0 0 0 0\n2 2 1.4 1 3 3 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:8: Atoms line has 7 columns but the first one "
                                        "(line 7) has 10"));
}

TEST(LammpsDataErrors, AtomicTypeWithoutDiameter) {
  const std::string text =
      "t\n2 atoms\n3 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # atomic\n1 1 1 1 0\n2 3 3 3 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:8: atom_style atomic: type 3 has no diameter"));
}

TEST(LammpsDataErrors, TypeOutsideHeaderRange) {
  const std::string text =
      "t\n2 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # atomic\n1 1 1 1 0\n2 2 3 3 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:8: atom type 2 is outside 1..1"));
}

TEST(LammpsDataErrors, NonPositiveDiameter) {
  const std::string text =
      "t\n1 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n1 1 0 1 1 1 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:7: diameter must be positive, found 0"));
}

TEST(LammpsDataErrors, BadNumbers) {
  const std::string text =
      "t\n1 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n1 1 1 1 1 1,5 0\n";
  EXPECT_THAT(error_of(text), HasSubstr("test.data:7: expected a number for y, found '1,5'"));
  const std::string nan_text =
      "t\n1 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n1 1 1 1 nan 1 0\n";
  EXPECT_THAT(error_of(nan_text), HasSubstr("test.data:7: expected a number for x, found 'nan'"));
  const std::string id_text =
      "t\n1 atoms\n1 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms # sphere\n1.5 1 1 1 1 1 0\n";
  EXPECT_THAT(error_of(id_text), HasSubstr("test.data:7: expected an integer for the atom id"));
}

TEST(LammpsDataErrors, HeaderProblems) {
  EXPECT_THAT(error_of("t\n2 atom types\n0 4 xlo xhi\n0 4 ylo yhi\nAtoms\n"),
              HasSubstr("test.data:5: no 'N atoms' header line before the first section"));
  EXPECT_THAT(error_of("t\n2 atoms\n2 atom types\n0 4 xlo xhi\n"),
              HasSubstr("test.data: no 'ylo yhi' header line in the file"));
  EXPECT_THAT(error_of("t\n2 atoms\n2 atom typos\n"),
              HasSubstr("test.data:3: unknown header keyword 'atom typos'"));
  EXPECT_THAT(error_of("t\n2 atoms\n3 atoms\n"),
              HasSubstr("test.data:3: header keyword 'atoms' appears twice (first at line 2)"));
  EXPECT_THAT(error_of("t\n2 atoms\n2 atom types\n4 0 xlo xhi\n"),
              HasSubstr("test.data:4: 'xlo xhi' needs hi > lo, found 4 0"));
  EXPECT_THAT(error_of("t\n2 atoms\n2 atom types\n0 4 1 xlo xhi\n"),
              HasSubstr("test.data:4: header keyword 'xlo xhi' expects 2 number(s), found 3"));
  EXPECT_THAT(error_of(""), HasSubstr("test.data: empty file"));
}

TEST(LammpsDataErrors, SecondAtomsSection) {
  EXPECT_THAT(error_of(kMinimal2d + "\nAtoms # sphere\n\n1 1 1 1 1 1 0\n2 2 1.4 1 3 3 0\n"),
              HasSubstr("test.data:14: second Atoms section (the first is at line 9)"));
}

// ---------------------------------------------------------------- writing

TEST(LammpsDataWrite, TextOfATwoDimensionalSnapshot) {
  Snapshot s;
  s.dimension = 2;
  s.step = 3;
  s.strain = 0.1;
  s.box_lengths = {5.0, 4.0};
  s.offset = 0.4;
  s.diameter = {1.0, 1.4};
  s.position = {0.5, 1.25, 4.75, 3.0};
  std::ostringstream out;
  write_lammps_data(s, out);
  EXPECT_EQ(out.str(),
            "yieldscale snapshot, step = 3, strain = 0.1, dimension = 2, atom_style sphere\n"
            "\n"
            "2 atoms\n"
            "2 atom types\n"
            "\n"
            "0 5 xlo xhi\n"
            "0 4 ylo yhi\n"
            "-0.5 0.5 zlo zhi\n"
            "0.4 0 0 xy xz yz\n"
            "\n"
            "Atoms # sphere\n"
            "\n"
            "1 1 1 1 0.5 1.25 0 0 0 0\n"
            "2 2 1.4 1 4.75 3 0 0 0 0\n");
  std::ostringstream atomic;
  write_lammps_data(s, atomic, LammpsAtomStyle::kAtomic);
  EXPECT_THAT(atomic.str(), HasSubstr("Masses\n\n1 1\n2 1.96\n\nAtoms # atomic\n\n"
                                      "1 1 0.5 1.25 0 0 0 0\n2 2 4.75 3 0 0 0 0\n"));
}

TEST(LammpsDataWrite, AtomicStyleNeedsTheTwoDiameters) {
  Snapshot s = random_snapshot(2, 4, 0.0, 1);
  s.diameter[2] = 1.2;
  std::ostringstream out;
  EXPECT_THROW(write_lammps_data(s, out, LammpsAtomStyle::kAtomic), std::invalid_argument);
  EXPECT_NO_THROW(write_lammps_data(s, out, LammpsAtomStyle::kSphere));
}

TEST(LammpsDataWrite, InconsistentSnapshotIsRejected) {
  Snapshot s = random_snapshot(3, 4, 0.0, 2);
  s.position.pop_back();
  std::ostringstream out;
  EXPECT_THROW(write_lammps_data(s, out), std::invalid_argument);
  s = random_snapshot(2, 4, 0.0, 2);
  s.box_lengths.push_back(3.0);
  EXPECT_THROW(write_lammps_data(s, out), std::invalid_argument);
  s = random_snapshot(2, 4, 0.0, 2);
  s.diameter[0] = -1.0;
  EXPECT_THROW(write_lammps_data(s, out), std::invalid_argument);
}

TEST(LammpsDataWrite, UnwritablePathIsARuntimeError) {
  const Snapshot s = random_snapshot(2, 2, 0.0, 3);
  EXPECT_THROW(write_lammps_data(s, "/nonexistent_dir_for_test/x.data"), std::runtime_error);
}

// ---------------------------------------------------------------- round trips

class LammpsDataRoundTrip : public ::testing::TestWithParam<std::tuple<int, LammpsAtomStyle>> {};

TEST_P(LammpsDataRoundTrip, IsExact) {
  const auto [dimension, style] = GetParam();
  ScratchDir dir;
  // Strains inside and beyond one box wrap, negative, and zero.
  for (const double strain : {0.0, 0.0123456789, -0.37, 2.71828}) {
    const Snapshot s = random_snapshot(dimension, 64, strain, 7);
    const auto path = dir.path() / "round_trip.data";
    write_lammps_data(s, path, style);
    expect_same(read_lammps_data(path), s);
    expect_same(read_lammps_data(path, dimension), s);
  }
}

INSTANTIATE_TEST_SUITE_P(
    DimensionsAndStyles, LammpsDataRoundTrip,
    ::testing::Combine(::testing::Values(2, 3),
                       ::testing::Values(LammpsAtomStyle::kSphere, LammpsAtomStyle::kAtomic)),
    [](const auto& param_info) {
      return std::to_string(std::get<0>(param_info.param)) + "d_" +
             (std::get<1>(param_info.param) == LammpsAtomStyle::kSphere ? "sphere" : "atomic");
    });

TEST(LammpsDataRoundTrip, ReferenceFileSurvivesWriteAndRead) {
  ScratchDir dir;
  for (const char* name :
       {"lammps_2d_sphere_images.data", "lammps_3d_atomic.data", "lammps_2d_wrapped_tilt.data"}) {
    const Snapshot s = read_lammps_data(reference(name));
    write_lammps_data(s, dir.path() / name);
    expect_same(read_lammps_data(dir.path() / name), s);
  }
}

}  // namespace
}  // namespace sim::io
