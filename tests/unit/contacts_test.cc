// Contacts: contact keys from a configuration (overlap threshold, images, one key per pair),
// iterative rattler removal, Z and Z_iso on hand-built contact graphs, and contact_changes.
#include "sim/observe/contacts.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "sim/geometry/configuration.h"
#include "sim/geometry/neighbor_list.h"

namespace sim {
namespace {

// Z and Z_iso are ratios of small integers: exact up to one rounding.
constexpr double kRatioTol = 1e-14;

using Keys = std::vector<std::uint64_t>;

// Sorted keys i * n + j (i < j) of the given edges.
Keys keys_of(int n, std::vector<std::pair<int, int>> edges) {
  Keys k;
  for (auto [i, j] : edges) {
    if (i > j) std::swap(i, j);
    k.push_back(static_cast<std::uint64_t>(i) * n + j);
  }
  std::sort(k.begin(), k.end());
  return k;
}

TEST(ContactStatistics, TwoContactsMakeARattlerIn2D) {
  // A triangle plus a center (K4: every particle has 3 contacts, the d + 1 needed in 2D), and
  // particle 4 touching only 0 and 1: a rattler. Its contacts do not count.
  const int n = 5;
  const Keys k = keys_of(n, {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}, {4, 0}, {4, 1}});
  const ContactStats s = contact_statistics(n, 2, k);
  EXPECT_EQ(s.rattlers, 1);
  EXPECT_EQ(s.contacts, 6);
  EXPECT_NEAR(s.contact_number, 2.0 * 6 / 4, kRatioTol);
  // Z_iso = 2 (d (N - N_r) - d + 1) / (N - N_r) = 2 (8 - 1) / 4.
  EXPECT_NEAR(s.isostatic_contact_number, 2.0 * 7 / 4, kRatioTol);
}

TEST(ContactStatistics, RattlerRemovalIsIterative) {
  // K4 core {0, 1, 2, 3}; a chain 0 - 4 - 5 - 6 with 4 also touching 1 and 5 also touching 2:
  // degrees 4:3, 5:3, 6:1. Removing 6 leaves 5 with 2 -> rattler; then 4 has 2 -> rattler.
  // The core keeps 3 each. A one-pass count would have kept 4 and 5.
  const int n = 7;
  const Keys k = keys_of(
      n, {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}, {0, 4}, {1, 4}, {4, 5}, {2, 5}, {5, 6}});
  const ContactStats s = contact_statistics(n, 2, k);
  EXPECT_EQ(s.rattlers, 3);
  EXPECT_EQ(s.contacts, 6);
  EXPECT_NEAR(s.contact_number, 3.0, kRatioTol);
  EXPECT_NEAR(s.isostatic_contact_number, 2.0 * (2 * 4 - 1) / 4, kRatioTol);
}

TEST(ContactStatistics, CascadeCanRemoveEverything) {
  // A ring: every particle has 2 contacts, all rattlers in 2D; Z and Z_iso are then 0.
  const int n = 6;
  const Keys k = keys_of(n, {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 5}, {5, 0}});
  const ContactStats s = contact_statistics(n, 2, k);
  EXPECT_EQ(s.rattlers, n);
  EXPECT_EQ(s.contacts, 0);
  EXPECT_EQ(s.contact_number, 0.0);
  EXPECT_EQ(s.isostatic_contact_number, 0.0);
  // Empty graph as well.
  const ContactStats e = contact_statistics(4, 3, {});
  EXPECT_EQ(e.rattlers, 4);
  EXPECT_EQ(e.contact_number, 0.0);
}

TEST(ContactStatistics, ThreeDimensionsNeedFourContacts) {
  // K5: every particle has 4 contacts, enough in 3D; particle 5 touches 0, 1, 2 (3 < 4): a
  // rattler in 3D, though not in 2D.
  const int n = 6;
  std::vector<std::pair<int, int>> e;
  for (int i = 0; i < 5; ++i) {
    for (int j = i + 1; j < 5; ++j) e.emplace_back(i, j);
  }
  e.insert(e.end(), {{5, 0}, {5, 1}, {5, 2}});
  const Keys k = keys_of(n, e);
  const ContactStats s3 = contact_statistics(n, 3, k);
  EXPECT_EQ(s3.rattlers, 1);
  EXPECT_EQ(s3.contacts, 10);
  EXPECT_NEAR(s3.contact_number, 2.0 * 10 / 5, kRatioTol);
  EXPECT_NEAR(s3.isostatic_contact_number, 2.0 * (3 * 5 - 2) / 5, kRatioTol);
  const ContactStats s2 = contact_statistics(n, 2, k);
  EXPECT_EQ(s2.rattlers, 0);
  EXPECT_EQ(s2.contacts, 13);
  EXPECT_NEAR(s2.contact_number, 2.0 * 13 / 6, kRatioTol);
  EXPECT_NEAR(s2.isostatic_contact_number, 2.0 * (2 * 6 - 1) / 6, kRatioTol);
}

TEST(ContactChanges, CountsMadeAndBroken) {
  EXPECT_EQ(contact_changes({}, {}).made, 0);
  EXPECT_EQ(contact_changes({}, {}).broken, 0);
  ContactChanges c = contact_changes({1, 5, 9}, {1, 6, 9, 12});
  EXPECT_EQ(c.made, 2);    // 6, 12
  EXPECT_EQ(c.broken, 1);  // 5
  c = contact_changes({2, 3, 4}, {});
  EXPECT_EQ(c.made, 0);
  EXPECT_EQ(c.broken, 3);
  c = contact_changes({}, {7, 8});
  EXPECT_EQ(c.made, 2);
  EXPECT_EQ(c.broken, 0);
  c = contact_changes({1, 2, 3}, {1, 2, 3});
  EXPECT_EQ(c.made, 0);
  EXPECT_EQ(c.broken, 0);
  c = contact_changes({0, 10, 20, 30}, {5, 15, 25});
  EXPECT_EQ(c.made, 3);
  EXPECT_EQ(c.broken, 4);
}

TEST(ContactKeys, FromAConfigurationIn2D) {
  // Unit disks on a square of side 0.95 (edges overlap by 0.05, diagonals 1.34 do not) around a
  // center disk (0.67 from each corner): corners have 3 contacts, the center 4. Disk 5 touches
  // corner 0 only; disk 6 sits across the sheared y face from corner 2 and touches it; disk 7
  // barely touches disk 6 (overlap below the threshold).
  Configuration<2> c;
  c.box = LeesEdwardsBox<2>(Vec<2>(10.0, 8.0), 0.3);  // offset 2.4
  c.diameter.assign(8, 1.0);
  const double s = 0.95;
  const Vec<2> o(4.0, 6.6);
  c.position = {o,
                o + Vec<2>(s, 0.0),
                o + Vec<2>(s, s),
                o + Vec<2>(0.0, s),
                o + Vec<2>(0.5 * s, 0.5 * s),
                o + Vec<2>(-0.9, -0.2),
                Vec<2>(0.0, 0.0),
                Vec<2>(0.0, 0.0)};
  // Disk 6: 0.9 above corner 2 through the y face: x_6 = x_2 + (0, 0.9) - (U, L_y).
  c.position[6] = c.position[2] + Vec<2>(0.1, 0.9) - c.box.image_shift({0, 1});
  c.position[7] = c.position[6] + Vec<2>(0.0, 1.0 - 1e-6);  // overlap 1e-6
  NeighborList<2> list(1.0, 0.3);
  list.build(c);

  const int n = 8;
  const Keys all = contact_keys(c, list, 0.0);
  const Keys expected_all = keys_of(
      n, {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {0, 4}, {1, 4}, {2, 4}, {3, 4}, {0, 5}, {2, 6}, {6, 7}});
  EXPECT_EQ(all, expected_all);

  // Threshold min_overlap * sigma = 1e-3: the 6-7 pair (overlap 1e-6) is dropped.
  const Keys strong = contact_keys(c, list, 1e-3);
  const Keys expected_strong =
      keys_of(n, {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {0, 4}, {1, 4}, {2, 4}, {3, 4}, {0, 5}, {2, 6}});
  EXPECT_EQ(strong, expected_strong);

  // Rattlers: 5 and 6 (one contact each) and 7 (none). Corners 0 and 2 lose one contact each
  // with them and keep 3: no cascade. N_r = 3, and 8 contacts among the 5 others.
  const ContactStats st = contact_statistics(n, 2, strong);
  EXPECT_EQ(st.rattlers, 3);
  EXPECT_EQ(st.contacts, 8);
  EXPECT_NEAR(st.contact_number, 2.0 * 8 / 5, kRatioTol);
  EXPECT_NEAR(st.isostatic_contact_number, 2.0 * (2 * 5 - 1) / 5, kRatioTol);

  // contact_changes between the two thresholds: one contact "broken".
  const ContactChanges ch = contact_changes(all, strong);
  EXPECT_EQ(ch.made, 0);
  EXPECT_EQ(ch.broken, 1);
}

TEST(ContactKeys, PairTouchingThroughTwoImagesHasOneKey) {
  // L_x = 2.3: large disks 1.15 apart touch directly and through the x image; one key.
  Configuration<2> c;
  c.box = LeesEdwardsBox<2>(Vec<2>(2.3, 5.0), 0.0);
  c.diameter = {1.4, 1.4};
  c.position = {Vec<2>(0.5, 2.0), Vec<2>(1.65, 2.0)};
  NeighborList<2> list(1.4, 0.3);
  list.build(c);
  const Keys k = contact_keys(c, list, 0.0);
  EXPECT_EQ(k, keys_of(2, {{0, 1}}));
}

TEST(ContactKeys, ThreeDimensionalBoundaryContact) {
  Configuration<3> c;
  c.box = LeesEdwardsBox<3>(Vec<3>(6.0, 6.0, 6.0), -1.3);
  c.diameter = {1.0, 1.4, 1.0};
  c.position = {Vec<3>(3.0, 0.1, 5.9), Vec<3>(0.0, 0.0, 0.0), Vec<3>(3.0, 3.0, 3.0)};
  // 1 sits 1.1 from 0 across the y and z faces at once (sigma = 1.2).
  c.position[1] = c.position[0] + Vec<3>(0.3, -0.8, 0.7) - c.box.image_shift({0, -1, 1});
  NeighborList<3> list(1.4, 0.3);
  list.build(c);
  EXPECT_EQ(contact_keys(c, list, 0.0), keys_of(3, {{0, 1}}));
}

}  // namespace
}  // namespace sim
