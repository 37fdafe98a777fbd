#include "sim/io/extxyz.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "sim/io/lammps_data.h"
#include "sim/io/snapshot.h"

namespace sim::io {
namespace {

using ::testing::HasSubstr;

std::filesystem::path reference(const std::string& name) {
  return std::filesystem::path(YS_TEST_DATA_DIR) / "reference" / name;
}

void expect_same(const Snapshot& actual, const Snapshot& expected) {
  EXPECT_EQ(actual.dimension, expected.dimension);
  EXPECT_EQ(actual.step, expected.step);
  EXPECT_EQ(actual.strain, expected.strain);
  EXPECT_EQ(actual.offset, expected.offset);
  EXPECT_EQ(actual.box_lengths, expected.box_lengths);
  EXPECT_EQ(actual.diameter, expected.diameter);
  EXPECT_EQ(actual.position, expected.position);
}

std::string error_of(const std::string& text) {
  std::istringstream in(text);
  try {
    read_extxyz(in, "test.xyz");
  } catch (const FormatError& error) {
    return error.what();
  }
  return "";
}

Snapshot random_snapshot(int dimension, std::size_t n, double strain, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Snapshot s;
  s.dimension = dimension;
  s.step = 987654321012;
  s.strain = strain;
  s.box_lengths = {9.0 + unit(rng), 11.0 + unit(rng)};
  if (dimension == 3) s.box_lengths.push_back(7.0 + unit(rng));
  s.offset = detail::wrap_offset(strain * s.box_lengths[1], s.box_lengths[0]);
  for (std::size_t i = 0; i < n; ++i) {
    s.diameter.push_back(i % 3 == 0 ? 1.4 : 1.0);
    for (int k = 0; k < dimension; ++k) {
      s.position.push_back(unit(rng) * s.box_lengths[static_cast<std::size_t>(k)]);
    }
  }
  return s;
}

TEST(ExtxyzWrite, TextOfATwoDimensionalSnapshot) {
  Snapshot s;
  s.dimension = 2;
  s.step = 3;
  s.strain = 0.1;
  s.box_lengths = {5.0, 4.0};
  s.offset = 0.4;
  s.diameter = {1.0, 1.4};
  s.position = {0.5, 1.25, 4.75, 3.0};
  std::ostringstream out;
  write_extxyz(s, out);
  EXPECT_EQ(out.str(),
            "2\n"
            "Lattice=\"5 0 0 0.4 4 0 0 0 1\" Properties=type:S:1:pos:R:3:radius:R:1 Time=0.1 "
            "step=3 strain=0.1 pbc=\"T T F\"\n"
            "S 0.5 1.25 0 0.5\n"
            "L 4.75 3 0 0.7\n");
}

TEST(ExtxyzWrite, ThreeDimensionalCellAndPbc) {
  Snapshot s;
  s.dimension = 3;
  s.box_lengths = {5.0, 4.0, 3.0};
  s.offset = -0.5;
  s.strain = -0.125;
  s.diameter = {1.4};
  s.position = {1.0, 2.0, 2.5};
  std::ostringstream out;
  write_extxyz(s, out);
  EXPECT_EQ(out.str(),
            "1\n"
            "Lattice=\"5 0 0 -0.5 4 0 0 0 3\" Properties=type:S:1:pos:R:3:radius:R:1 "
            "Time=-0.125 step=0 strain=-0.125 pbc=\"T T T\"\n"
            "L 1 2 2.5 0.7\n");
}

TEST(ExtxyzRead, HandWrittenFileWithSpeciesAndExtraColumn) {
  Snapshot expected;
  expected.dimension = 2;
  expected.step = 40;
  expected.strain = 1.5;
  expected.box_lengths = {8.0, 6.0};
  expected.offset = 1.0;
  expected.diameter = {1.0, 1.4, 1.0};
  // Particle 2 at (9, -1) wraps up one image (x + offset) and left one box length.
  expected.position = {1.0, 1.0, 2.0, 5.0, 0.5, 5.5};
  expect_same(read_extxyz(reference("extxyz_2d_sheared.xyz")), expected);
}

TEST(ExtxyzRead, DefaultsWithoutStepStrainAndPbc) {
  std::istringstream in(
      "1\nProperties=pos:R:3:radius:R:1 Lattice=\"4 0 0 3 4 0 0 0 4\"\n1 2 3 0.5\n");
  const Snapshot s = read_extxyz(in, "test.xyz");
  EXPECT_EQ(s.dimension, 3);  // no pbc key: periodic in all three, as ASE reads it
  EXPECT_EQ(s.step, 0);
  EXPECT_EQ(s.strain, 0.75);  // b_x / L_y
  EXPECT_EQ(s.offset, -1.0);  // b_x wrapped
  EXPECT_EQ(s.position, (std::vector<double>{1, 2, 3}));
}

TEST(ExtxyzErrors, NameTheLineAndWhatWasExpected) {
  const std::string good_comment =
      "Lattice=\"4 0 0 0 4 0 0 0 1\" Properties=type:S:1:pos:R:3:radius:R:1 pbc=\"T T F\"\n";
  EXPECT_THAT(error_of("two\n"), HasSubstr("test.xyz:1: expected the particle count"));
  EXPECT_THAT(error_of("2\n"), HasSubstr("test.xyz:1: file ends where the comment line"));
  EXPECT_THAT(error_of("1\nProperties=pos:R:3:radius:R:1\n"),
              HasSubstr("test.xyz:2: no Lattice=\"ax ay az bx by bz cx cy cz\" key"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0\"\n"),
              HasSubstr("test.xyz:2: Lattice needs 9 numbers, found 8"));
  EXPECT_THAT(error_of("1\nLattice=\"4 1 0 0 4 0 0 0 1\"\n"),
              HasSubstr("test.xyz:2: Lattice must be a = (Lx 0 0), b = (offset Ly 0)"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0 1\" pbc=\"T F T\"\n"),
              HasSubstr("test.xyz:2: pbc must be \"T T T\" (3D) or \"T T F\" (2D)"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0 1\" Properties=pos:R:3\n"),
              HasSubstr("test.xyz:2: Properties needs radius:R:1"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0 1\" Properties=pos:R:2:radius:R:1\n"),
              HasSubstr("test.xyz:2: Properties needs pos:R:3"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0 1\" Properties=pos:R:3:radius:X:1\n"),
              HasSubstr("test.xyz:2: Properties entry 'radius:X:1' must have type S, R, I or L"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0 1\" Properties=pos:R\n"),
              HasSubstr("test.xyz:2: Properties must be name:type:count triples"));
  EXPECT_THAT(error_of("1\nLattice=\"4 0 0 0 4 0 0 0 1\n"),
              HasSubstr("test.xyz:2: unterminated quoted value of key 'Lattice'"));
  EXPECT_THAT(error_of("2\n" + good_comment + "S 1 1 0 0.5\n"),
              HasSubstr("test.xyz:3: file ends where particle line 2 of 2 was expected"));
  EXPECT_THAT(error_of("1\n" + good_comment + "S 1 1 0\n"),
              HasSubstr("test.xyz:3: particle line has 4 columns, Properties says 5"));
  EXPECT_THAT(error_of("1\n" + good_comment + "S 1 x 0 0.5\n"),
              HasSubstr("test.xyz:3: expected a number for a position, found 'x'"));
  EXPECT_THAT(error_of("1\n" + good_comment + "S 1 1 0 -0.5\n"),
              HasSubstr("test.xyz:3: radius must be positive"));
  EXPECT_THAT(error_of("2\n" + good_comment + "S 1 1 0 0.5\nS 2 2 0.5 0.5\n"),
              HasSubstr("test.xyz:4: pbc=\"T T F\" (2D) but z = 0.5 differs from z = 0 at line 3"));
}

class ExtxyzRoundTrip : public ::testing::TestWithParam<int> {};

TEST_P(ExtxyzRoundTrip, IsExact) {
  const int dimension = GetParam();
  const auto path = std::filesystem::temp_directory_path() /
                    ("ys_extxyz_round_trip_" + std::to_string(dimension) + "d.xyz");
  for (const double strain : {0.0, 0.0123456789, -0.37, 2.71828}) {
    const Snapshot s = random_snapshot(dimension, 64, strain, 11);
    write_extxyz(s, path);
    expect_same(read_extxyz(path), s);
  }
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Dimensions, ExtxyzRoundTrip, ::testing::Values(2, 3),
                         [](const auto& param_info) {
                           return std::to_string(param_info.param) + "d";
                         });

TEST(ExtxyzRoundTrip, LammpsImportThenExportGivesIdenticalNumbers) {
  const auto path = std::filesystem::temp_directory_path() / "ys_extxyz_from_lammps.xyz";
  for (const char* name :
       {"lammps_2d_sphere_images.data", "lammps_3d_atomic.data", "lammps_2d_wrapped_tilt.data"}) {
    const Snapshot s =
        read_lammps_data(std::filesystem::path(YS_TEST_DATA_DIR) / "reference" / name);
    write_extxyz(s, path);
    expect_same(read_extxyz(path), s);
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace sim::io
