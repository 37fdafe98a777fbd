#include "fits/auto_start.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/fits/fit_test_support.h"

namespace fits {
namespace {

using testing::make_group;
using testing::small_spec;

// The start only has to put the multistart in the right basin: mu_c within one transition
// width at L_ref (the multistart spans +-1 width), nu within the factor 1.5 it spans.
constexpr double kStartMuWidths = 1.0;
constexpr double kStartNuFactor = 1.5;

TEST(AutoStartTest, CrossingsOfAHandMadeTransition) {
  // F falls linearly from 1 at mu = 0.1 to 0 at mu = 0.2 (noise-free): the 84/50/16% crossings
  // are where the line takes those values.
  std::vector<PreparedRow> rows;
  for (int j = 0; j <= 20; ++j) {
    PreparedRow r;
    r.N = 64;
    r.L = 8.0;
    r.mu = 0.09 + 0.0055 * j;
    r.value = std::clamp(1.0 - (r.mu - 0.1) / 0.1, 0.0, 1.0);
    r.se = 0.01;
    r.usable = true;
    rows.push_back(r);
  }
  const SizeCrossing c = f_crossings(rows);
  EXPECT_NEAR(c.mu_50, 0.15, 1e-12);
  EXPECT_NEAR(c.mu_84, 0.1 + 0.1 * (1.0 - 0.841344746068543), 1e-12);
  EXPECT_NEAR(c.width, 0.1 * (0.841344746068543 - 0.5), 1e-12);
}

TEST(AutoStartTest, NoiseCrossingsAreRemovedByTheMonotoneFit) {
  std::vector<PreparedRow> rows;
  const double values[] = {1.0, 0.9, 0.45, 0.55, 0.4, 0.1, 0.0};
  for (int j = 0; j < 7; ++j) {
    PreparedRow r;
    r.N = 64;
    r.L = 8.0;
    r.mu = 0.05 + 0.01 * j;
    r.value = values[j];
    r.se = 0.02;
    r.usable = true;
    rows.push_back(r);
  }
  const SizeCrossing c = f_crossings(rows);
  // 0.45 and 0.55 pool to 0.5 at mu = 0.07 and 0.08.
  EXPECT_GE(c.mu_50, 0.07 - 1e-12);
  EXPECT_LE(c.mu_50, 0.08 + 1e-12);
}

TEST(AutoStartTest, StartsNearTheTruthFromFCrossings) {
  const SyntheticSpec spec = small_spec();
  for (std::uint64_t seed : {1, 2, 3}) {
    const testing::SyntheticGroup g = make_group(spec, seed);
    ASSERT_TRUE(g.start.ok);
    EXPECT_NE(g.start.method.find("F crossings"), std::string::npos);
    EXPECT_NEAR(g.start.axes.mu_c0, spec.truth.mu_c, kStartMuWidths * g.start.axes.mu_width);
    EXPECT_LT(std::fabs(std::log(g.start.state.nu[0] / spec.truth.nu)), std::log(kStartNuFactor));
    EXPECT_LT(std::fabs(std::log(g.start.state.nu_ms[0] / spec.truth.nu_ms)),
              std::log(kStartNuFactor));
    // The width at L_ref is the F transition width there: x_scale L_ref^(-1/nu) (the synthetic
    // P has leading coefficient 1/sqrt(2): a unit Gaussian in x / x_scale), within 30% (the
    // cubic terms skew it).
    const double expected =
        spec.truth.f_x_scale * std::pow(g.start.axes.L_ref, -1.0 / spec.truth.nu);
    EXPECT_NEAR(g.start.axes.mu_width / expected, 1.0, 0.3);
  }
}

TEST(AutoStartTest, StartsFromAScanWithoutF) {
  const SyntheticSpec spec = small_spec();
  const RunLayer layer = generate_run_layer(spec, 4);
  TableSet tables = tables_from_layer(layer);
  tables.tables[0].reset();  // no F
  tables.tables[2].reset();  // gamma_slip alone
  const std::vector<Group> groups = group_tables(tables);
  const PreparedGroup group = prepare_group(groups.at(0), DataOptions{});
  const GroupStart start = find_start(group, StartOptions{});
  ASSERT_TRUE(start.ok);
  EXPECT_NE(start.method.find("scan"), std::string::npos);
  // The scan grid has 41 mu_c points over the data range (0.14 / 41 = 0.0034 apart).
  EXPECT_NEAR(start.axes.mu_c0, spec.truth.mu_c, 0.01);
  EXPECT_LT(std::fabs(std::log(start.state.nu[0] / spec.truth.nu)), std::log(2.0));
}

TEST(AutoStartTest, OneSizeHasNoStart) {
  SyntheticSpec spec = small_spec();
  spec.sizes = {128};
  const std::vector<Group> groups = group_tables(tables_from_layer(generate_run_layer(spec, 1)));
  const GroupStart start = find_start(prepare_group(groups.at(0), DataOptions{}), StartOptions{});
  EXPECT_FALSE(start.ok);
  ASSERT_FALSE(start.notes.empty());
  EXPECT_NE(start.notes[0].find("two system sizes"), std::string::npos);
}

}  // namespace
}  // namespace fits
