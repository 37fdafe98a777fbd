// NeighborList: the list holds exactly the brute-force O(N^2)-over-images pair set within each
// pair's contact distance plus the near skin (the skin, with one reach) at a build or refresh,
// and every pair within its contact distance (hence every touching pair) after any sequence of
// affine shear steps, small moves and box scalings followed by update(). Both the cell path and
// the small-box path, at strains up to gamma L_y > L_x and negative.
#include "sim/geometry/neighbor_list.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "sim/interaction/pair_loop.h"
#include "sim/protocol/prepare.h"  // unit_random, bidisperse_diameters
#include "tests/support/dims.h"

namespace sim {
namespace {

constexpr double kCutoff = 1.4;  // large-large contact distance
constexpr double kSkin = 0.3;
// Pairs within this of the list radius or the cutoff are ambiguous at round-off level between
// the list's arithmetic and the reference's (different association of the same sums); such
// marginal pairs are excluded from both sides. Positions are O(10), so round-off is ~1e-14.
constexpr double kMarginTol = 1e-9;

template <int D>
using PairKey = std::pair<std::pair<int, int>, std::array<int, D>>;

template <int D>
struct Found {
  std::vector<PairKey<D>> pairs;  // (i, j), image; as listed or found
  std::vector<double> distance;
};

// Every (i <= j, image n) with |x_i - x_j - n.(a, b, c)| < sigma_ij + extra (sigma_ij =
// (D_i + D_j) / 2, the pair's contact distance), n != 0 when i == j, one of each +-n for a
// particle and its own image (first non-zero component positive, as the list). Pairs within
// `margin` of that distance go to *marginal instead.
template <int D>
std::set<PairKey<D>> brute_force(const Configuration<D>& c, double extra, double margin,
                                 std::set<PairKey<D>>* marginal) {
  std::set<PairKey<D>> out;
  const auto& box = c.box;
  const double radius = *std::max_element(c.diameter.begin(), c.diameter.end()) + extra + margin;
  // Around the nearest image in each direction the residual is at most L/2, so images within
  // `radius` are at most ceil(radius / L) cells further on that axis.
  const int reach_x = static_cast<int>(std::ceil(radius / box.length(0)));
  const int reach_y = static_cast<int>(std::ceil(radius / box.length(1)));
  const int reach_z = D == 3 ? static_cast<int>(std::ceil(radius / box.length(D - 1))) : 0;
  for (int i = 0; i < c.size(); ++i) {
    for (int j = i; j < c.size(); ++j) {
      const Vec<D> d0 = c.position[i] - c.position[j];
      const int cy = static_cast<int>(std::lround(d0[1] / box.length(1)));
      for (int ny = cy - reach_y; ny <= cy + reach_y; ++ny) {
        const int cx =
            static_cast<int>(std::lround((d0[0] - ny * box.unwrapped_offset()) / box.length(0)));
        const int cz = D == 3 ? static_cast<int>(std::lround(d0[D - 1] / box.length(D - 1))) : 0;
        for (int nx = cx - reach_x; nx <= cx + reach_x; ++nx) {
          for (int nz = cz - reach_z; nz <= cz + reach_z; ++nz) {
            std::array<int, D> n{};
            n[0] = nx;
            n[1] = ny;
            if constexpr (D == 3) n[2] = nz;
            if (i == j) {
              int first = 0;
              for (int a = D - 1; a >= 0; --a) {
                if (n[a] != 0) first = n[a];
              }
              if (first <= 0) continue;
            }
            const double r = (d0 - box.image_shift(n)).norm();
            const double reach = 0.5 * (c.diameter[i] + c.diameter[j]) + extra;
            const PairKey<D> key{{i, j}, n};
            if (std::abs(r - reach) < margin) {
              if (marginal) marginal->insert(key);
            } else if (r < reach) {
              out.insert(key);
            }
          }
        }
      }
    }
  }
  return out;
}

template <int D>
std::vector<PairKey<D>> listed(const NeighborList<D>& list) {
  std::vector<PairKey<D>> out;
  for (const auto& [i, j] : list.interior()) {
    out.push_back({{static_cast<int>(i), static_cast<int>(j)}, std::array<int, D>{}});
  }
  for (const auto& p : list.boundary()) {
    out.push_back({{static_cast<int>(p.i), static_cast<int>(p.j)}, p.image});
  }
  return out;
}

template <int D>
double listed_distance(const Configuration<D>& c, const PairKey<D>& k) {
  return (c.position[k.first.first] - c.position[k.first.second] - c.box.image_shift(k.second))
      .norm();
}

template <int D>
std::set<PairKey<D>> touching_brute_force(const Configuration<D>& c) {
  // Touching: r^2 < sigma_ij^2, tested on the separation computed with the same expression and
  // in the same order as the pair loop, so the same bits decide (the candidates come from a
  // little beyond sigma_ij).
  std::set<PairKey<D>> out;
  const double no_margin = -1.0;
  for (const auto& k : brute_force<D>(c, kMarginTol, no_margin, nullptr)) {
    const double sigma = 0.5 * (c.diameter[k.first.first] + c.diameter[k.first.second]);
    const Vec<D> d =
        c.position[k.first.first] - c.position[k.first.second] - c.box.image_shift(k.second);
    if (d.squaredNorm() < sigma * sigma) out.insert(k);
  }
  return out;
}

template <int D>
std::set<PairKey<D>> touching_listed(const Configuration<D>& c, const NeighborList<D>& list,
                                     int* duplicates) {
  std::set<PairKey<D>> out;
  for_each_touching_pair(
      c, list, [&](std::uint32_t i, std::uint32_t j, const Vec<D>& d, double, double) {
        // Recover the image from the separation the loop used.
        const Vec<D> raw = c.position[i] - c.position[j];
        std::array<int, D> n{};
        n[1] = static_cast<int>(std::lround((raw[1] - d[1]) / c.box.length(1)));
        n[0] = static_cast<int>(
            std::lround((raw[0] - d[0] - n[1] * c.box.unwrapped_offset()) / c.box.length(0)));
        if constexpr (D == 3) {
          n[2] = static_cast<int>(std::lround((raw[2] - d[2]) / c.box.length(2)));
        }
        if (!out.insert({{static_cast<int>(i), static_cast<int>(j)}, n}).second) {
          ++*duplicates;
        }
      });
  return out;
}

// Checks the list against the brute force: exact equality of the pair set within the list
// radius right after a build, and after updates that every pair within the cutoff is listed
// (a listed pair farther than the radius is allowed: the skin at work). Plus touching pairs,
// no duplicates and sorted order.
template <int D>
void check_list(const Configuration<D>& c, const NeighborList<D>& list, bool just_built,
                const std::string& where) {
  SCOPED_TRACE(where);
  const auto pairs = listed(list);
  // Sorted (interior, then boundary, each by (i, j, image)), hence no duplicates if strictly so.
  const auto& in = list.interior();
  for (std::size_t k = 1; k < in.size(); ++k) ASSERT_LT(in[k - 1], in[k]);
  const auto& bd = list.boundary();
  for (std::size_t k = 1; k < bd.size(); ++k) {
    const auto a = std::make_tuple(bd[k - 1].i, bd[k - 1].j, bd[k - 1].image);
    const auto b = std::make_tuple(bd[k].i, bd[k].j, bd[k].image);
    ASSERT_LT(a, b);
  }
  const std::set<PairKey<D>> as_set(pairs.begin(), pairs.end());
  ASSERT_EQ(as_set.size(), pairs.size()) << "duplicate list entries";
  for (const auto& k : pairs) {
    ASSERT_LE(k.first.first, k.first.second);
    if (k.first.first == k.first.second) {
      ASSERT_NE(k.second, (std::array<int, D>{})) << "a particle listed with itself";
    }
  }

  if (just_built) {
    std::set<PairKey<D>> marginal;
    const auto ref = brute_force<D>(c, list.near_skin(), kMarginTol, &marginal);
    std::set<PairKey<D>> got;
    for (const auto& k : pairs) {
      if (!marginal.count(k)) got.insert(k);
    }
    EXPECT_EQ(got.size(), ref.size());
    for (const auto& k : ref) {
      EXPECT_TRUE(got.count(k)) << "missing pair " << k.first.first << "-" << k.first.second
                                << " at r = " << listed_distance<D>(c, k);
    }
    for (const auto& k : got) {
      EXPECT_TRUE(ref.count(k)) << "extra pair " << k.first.first << "-" << k.first.second
                                << " at r = " << listed_distance<D>(c, k);
    }
  }
  // Within the contact distance: everything the force loop could need.
  std::set<PairKey<D>> marginal;
  const auto ref = brute_force<D>(c, 0.0, kMarginTol, &marginal);
  for (const auto& k : ref) {
    EXPECT_TRUE(as_set.count(k)) << "pair within its contact distance not listed: " << k.first.first
                                 << "-" << k.first.second << " at r = " << listed_distance<D>(c, k);
  }
  int duplicates = 0;
  const auto touching = touching_listed(c, list, &duplicates);
  EXPECT_EQ(duplicates, 0);
  EXPECT_EQ(touching, touching_brute_force(c));
}

// Random bidisperse configuration in a box of the given lengths (not necessarily cubic).
template <int D>
Configuration<D> random_configuration(int n, const Vec<D>& lengths, double strain,
                                      std::uint64_t seed) {
  Configuration<D> c;
  c.box = LeesEdwardsBox<D>(lengths, strain);
  c.diameter = bidisperse_diameters(n, 1.4);
  std::mt19937_64 rng(seed);
  c.position.resize(n);
  for (auto& x : c.position) {
    for (int a = 0; a < D; ++a) x[a] = unit_random(rng) * lengths[a];
  }
  return c;
}

const std::vector<double> kStrains = {0.0, 0.3, 0.5, 1.0, 2.7, -1.3, 4.4, -0.5};

template <typename T>
class NeighborListTest : public ::testing::Test {};
TYPED_TEST_SUITE(NeighborListTest, Dims);

// A box that takes the cell path: at least three cells of width >= radius on every axis, with
// L_y > L_x so that gamma L_y > L_x from gamma ~ 0.85.
template <int D>
Vec<D> cell_box() {
  Vec<D> l;
  if constexpr (D == 2) {
    l << 9.1, 10.7;
  } else {
    l << 5.3, 6.2, 5.6;
  }
  return l;
}

TYPED_TEST(NeighborListTest, CellPathMatchesBruteForce) {
  constexpr int D = TypeParam::value;
  const int n = D == 2 ? 80 : 120;
  for (double g : kStrains) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      auto c = random_configuration<D>(n, cell_box<D>(), g, seed);
      NeighborList<D> list(kCutoff, kSkin);
      list.build(c);
      ASSERT_TRUE(list.uses_cells());
      check_list(c, list, true, "strain " + std::to_string(g) + " seed " + std::to_string(seed));
    }
  }
}

TYPED_TEST(NeighborListTest, SmallBoxPathMatchesBruteForce) {
  constexpr int D = TypeParam::value;
  // About three diameters wide: fewer than three cells of width >= radius.
  Vec<D> l = Vec<D>::Constant(3.3);
  l[0] = 3.0;
  const int n = D == 2 ? 8 : 14;
  for (double g : kStrains) {
    for (std::uint64_t seed : {4u, 5u, 6u}) {
      auto c = random_configuration<D>(n, l, g, seed);
      NeighborList<D> list(kCutoff, kSkin);
      list.build(c);
      ASSERT_FALSE(list.uses_cells());
      check_list(c, list, true, "strain " + std::to_string(g) + " seed " + std::to_string(seed));
    }
  }
}

TYPED_TEST(NeighborListTest, BothPathsAgreeAtTheSwitch) {
  constexpr int D = TypeParam::value;
  // Just above and just below three cells: both paths must give the same (sorted) list.
  const int n = D == 2 ? 12 : 30;
  for (double g : kStrains) {
    for (double length : {3.0 * (kCutoff + kSkin) + 0.01, 3.0 * (kCutoff + kSkin) - 0.01}) {
      auto c = random_configuration<D>(n, Vec<D>::Constant(length), g, 11);
      NeighborList<D> list(kCutoff, kSkin);
      list.build(c);
      EXPECT_EQ(list.uses_cells(), length > 3.0 * (kCutoff + kSkin));
      check_list(c, list, true, "strain " + std::to_string(g) + " L " + std::to_string(length));
    }
  }
}

TYPED_TEST(NeighborListTest, UnwrappedPositionsGiveTheSameList) {
  constexpr int D = TypeParam::value;
  // build() takes positions anywhere (they drift between wraps): translating particles by
  // lattice vectors, several cells in y (with the offset), must give the same pairs up to the
  // images, and match the brute force.
  for (bool small : {false, true}) {
    Vec<D> l = small ? Vec<D>::Constant(3.2) : cell_box<D>();
    const int n = small ? (D == 2 ? 8 : 14) : (D == 2 ? 80 : 120);
    for (double g : kStrains) {
      auto c = random_configuration<D>(n, l, g, 21);
      std::mt19937_64 rng(99);
      for (auto& x : c.position) {
        std::array<int, D> shift{};
        for (int a = 0; a < D; ++a) shift[a] = static_cast<int>(rng() % 7) - 3;
        x += c.box.image_shift(shift);
      }
      NeighborList<D> list(kCutoff, kSkin);
      list.build(c);
      EXPECT_EQ(list.uses_cells(), !small);
      check_list(c, list, true,
                 std::string(small ? "small" : "cells") + " strain " + std::to_string(g));
    }
  }
}

TEST(NeighborListTiny, PairTouchingThroughTwoImages) {
  // 2D, N = 4, L_x = 2.3 < 2 * list radius: two large grains 1.15 apart along x touch both
  // directly and through the x image (r = 1.15 < 1.4 both ways); each is listed, and also a
  // particle with its own images (2.3 > 1.7 in x but the y image at 1.6 is within the radius).
  Configuration<2> c;
  c.box = LeesEdwardsBox<2>(Vec<2>(2.3, 1.6), 0.0);
  c.diameter = {1.0, 1.0, 1.4, 1.4};
  c.position = {Vec<2>(0.2, 0.4), Vec<2>(1.5, 1.1), Vec<2>(0.5, 0.8), Vec<2>(1.65, 0.8)};
  for (double g : {0.0, 0.37, 2.7, -1.3}) {
    c.box.set_strain(g);
    NeighborList<2> list(kCutoff, kSkin);
    list.build(c);
    ASSERT_FALSE(list.uses_cells());
    check_list(c, list, true, "strain " + std::to_string(g));
    int duplicates = 0;
    const auto touching = touching_listed(c, list, &duplicates);
    int between_large = 0;
    for (const auto& k : touching) between_large += k.first == std::make_pair(2, 3);
    EXPECT_GE(between_large, 2) << "strain " << g;
  }
}

// With a near skin below the skin, an update that returns true has refreshed the listed pairs
// from the built ones or rebuilt: either way they are then exactly those within sigma_ij +
// near_skin (check_list), and the builds are fewer than the refreshes.
TYPED_TEST(NeighborListTest, StaysCompleteUnderShearMovesAndScaling) {
  constexpr int D = TypeParam::value;
  for (const double near_skin : {kSkin, 0.25 * kSkin}) {
    for (bool small : {false, true}) {
      SCOPED_TRACE("near skin " + std::to_string(near_skin));
      Vec<D> l = small ? Vec<D>::Constant(3.4) : cell_box<D>();
      const int n = small ? (D == 2 ? 8 : 14) : (D == 2 ? 80 : 64);
      auto c = random_configuration<D>(n, l, 0.0, 31);
      NeighborList<D> list(kCutoff, kSkin, near_skin);
      list.build(c);
      std::mt19937_64 rng(5);
      double strain = 0.0;
      long long rebuilds = 0;
      const int n_ops = 160;
      for (int op = 0; op < n_ops; ++op) {
        const int kind = op % 4;
        bool rebuilt = false;
        if (kind == 0 || kind == 2) {
          // Affine steps, forward to gamma ~ 3, then back by ~1.2: the offset wraps both ways.
          const double dg = (op < n_ops * 3 / 4 ? 0.035 : -0.04) * (1.0 + unit_random(rng));
          strain += dg;
          c.shear_affine(dg, strain);
          rebuilt = list.update(c, 0.0);
        } else if (kind == 1) {
          double max_step = 0.0;
          for (auto& x : c.position) {
            Vec<D> u;
            for (int a = 0; a < D; ++a) u[a] = 0.04 * (2.0 * unit_random(rng) - 1.0);
            x += u;
            max_step = std::max(max_step, u.norm());
          }
          rebuilt = list.update(c, max_step);
        } else {
          const double s = 1.0 + 0.006 * (2.0 * unit_random(rng) - 1.0);
          c.scale(s);
          rebuilt = list.update(c, 0.0);
        }
        rebuilds += rebuilt;
        check_list(c, list, rebuilt,
                   std::string(small ? "small" : "cells") + " op " + std::to_string(op) +
                       " strain " + std::to_string(strain));
        if (::testing::Test::HasFailure()) return;
      }
      EXPECT_GT(std::abs(strain) * c.box.length(1), c.box.length(0));  // offset wrapped
      EXPECT_EQ(rebuilds, list.builds() - 1 + list.refreshes());
      EXPECT_GT(list.builds(), 2);          // the skin was used up and the list rebuilt
      EXPECT_LT(list.builds(), n_ops / 2);  // but not at every step
      if (near_skin < kSkin) {
        EXPECT_GT(list.refreshes(), list.builds());  // refreshed in between
      } else {
        EXPECT_EQ(list.refreshes(), 0);  // one reach: every update that acts builds
      }
    }
  }
}

// Two small grains (contact distance 1) just beyond the list radius along x, in a box of the
// cell path, with nothing else near them.
template <int D>
Configuration<D> lone_pair(double gap) {
  Configuration<D> c;
  c.box = LeesEdwardsBox<D>(cell_box<D>(), 0.0);
  c.diameter = {1.0, 1.0};
  c.position.assign(2, c.box.lengths() / 2.0);
  c.position[0][0] -= 0.5 * (1.0 + kSkin + gap);
  c.position[1][0] += 0.5 * (1.0 + kSkin + gap);
  return c;
}

// A pair's separation changes by at most |u_i| + |u_j|, so the list may let the two largest
// non-affine displacements add up to the skin. Two grains closing head on, each 0.01 per move:
// the list must be rebuilt before they touch (a bound on one displacement alone would miss
// them), and while one grain moves alone it lasts until that grain has crossed nearly the
// whole skin (twice as far as the largest displacement alone would allow).
TYPED_TEST(NeighborListTest, TwoLargestDisplacementsUseUpTheSkin) {
  constexpr int D = TypeParam::value;
  for (bool both : {true, false}) {
    SCOPED_TRACE(both ? "both move" : "one moves");
    auto c = lone_pair<D>(0.005);
    NeighborList<D> list(kCutoff, kSkin);
    list.build(c);
    ASSERT_TRUE(list.interior().empty() && list.boundary().empty());
    constexpr double kMove = 0.01;
    double travelled = 0.0;  // by grain 0
    double first_rebuild = -1.0;
    while (c.position[1][0] - c.position[0][0] > 0.9) {
      c.position[0][0] += kMove;
      if (both) c.position[1][0] -= kMove;
      travelled += kMove;
      const bool rebuilt = list.update(c, kMove);
      if (rebuilt && first_rebuild < 0.0) first_rebuild = travelled;
      check_list(c, list, rebuilt, "moved " + std::to_string(travelled));
      if (::testing::Test::HasFailure()) return;
    }
    ASSERT_GT(first_rebuild, 0.0);
    // The skin closes at 0.15 each (both) or 0.3 (one); the first rebuild comes within a move
    // of that (the sums of 0.01 round either way at 1e-16), not earlier.
    const double skin_used = both ? 0.5 * kSkin : kSkin;
    EXPECT_GE(first_rebuild, skin_used - kMove - 1e-9);
    EXPECT_LE(first_rebuild, skin_used + kMove + 1e-9);
  }
}

// The listed pairs are refreshed from the built ones only while those still hold every pair
// within sigma_ij + near_skin. The pair of lone_pair() closes head on, each grain by 0.007 per
// move, so that the refreshes (every 0.0375 of the mean displacement) fall between the
// multiples of the near skin: refreshed from the built pairs for as long as those held only the
// pairs in contact (the skin's slack against zero instead of the near skin), the pair would be
// left out at a refresh 0.05 apart from contact and then touch unlisted.
TYPED_TEST(NeighborListTest, RefreshesOnlyWhileTheBuiltPairsHoldTheNearOnes) {
  constexpr int D = TypeParam::value;
  for (const double gap : {0.002, 0.01, 0.02}) {
    SCOPED_TRACE("gap " + std::to_string(gap));
    auto c = lone_pair<D>(gap);
    NeighborList<D> list(kCutoff, kSkin, 0.25 * kSkin);
    list.build(c);
    constexpr double kMove = 0.007;
    while (c.position[1][0] - c.position[0][0] > 0.9) {
      c.position[0][0] += kMove;
      c.position[1][0] -= kMove;
      check_list(c, list, list.update(c, kMove),
                 "at " + std::to_string(c.position[1][0] - c.position[0][0]));
      if (::testing::Test::HasFailure()) return;
    }
    EXPECT_GT(list.refreshes(), 0);
    EXPECT_GT(list.builds(), 1);
  }
}

TEST(NeighborListErrors, RejectsNonPositiveCutoffOrSkin) {
  EXPECT_THROW(NeighborList<2>(0.0, 0.3), std::invalid_argument);
  EXPECT_THROW(NeighborList<3>(1.4, 0.0), std::invalid_argument);
  EXPECT_THROW(NeighborList<2>(1.4, -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace sim
