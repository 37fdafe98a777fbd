// LeesEdwardsBox: the wrapped offset, the minimum image across every face (checked against a
// brute-force search over images), wrapping into the primary cell, and image shifts, at strains
// whose offset gamma L_y exceeds L_x (wrapping several times) and at negative strains.
#include "sim/geometry/lees_edwards_box.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "sim/protocol/prepare.h"  // unit_random
#include "tests/support/dims.h"

namespace sim {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
// Lengths here are at most ~100 D_s (|d| <= 5 L, offsets up to 6 L_x) and each result is a few
// additions of such numbers: round-off below 100 * eps * 16; 1e-11 leaves a wide margin.
constexpr double kLatticeTol = 1e-11;
// Ties in "shortest image" between the code and the brute force differ only by round-off.
constexpr double kLengthTol = 1e-11;

template <typename T>
class LeesEdwardsBoxTest : public ::testing::Test {};
TYPED_TEST_SUITE(LeesEdwardsBoxTest, Dims);

// Strains covering zero, small, half-box, gamma L_y > L_x (several wraps) and negative values.
const std::vector<double> kStrains = {0.0, 0.3, 0.5, -0.5, 1.0, 2.7, -1.3, 3.0, 5.65, -4.2};

template <int D>
std::vector<LeesEdwardsBox<D>> test_boxes(double strain) {
  std::vector<LeesEdwardsBox<D>> boxes;
  Vec<D> cube = Vec<D>::Constant(4.0);
  Vec<D> wide = Vec<D>::Constant(3.0);
  wide[0] = 7.3;  // L_x > L_y: the offset wraps less often
  Vec<D> tall = Vec<D>::Constant(5.0);
  tall[0] = 2.1;
  tall[1] = 6.4;  // L_y > L_x: gamma L_y > L_x already at gamma = 0.33
  if constexpr (D == 3) tall[2] = 4.5;
  for (const Vec<D>& l : {cube, wide, tall}) boxes.emplace_back(l, strain);
  return boxes;
}

// The separation d - n.(a, b, c), n found from d and its claimed image `m`; returns n.
template <int D>
std::array<int, D> lattice_index(const LeesEdwardsBox<D>& box, const Vec<D>& d, const Vec<D>& m) {
  std::array<int, D> n{};
  n[1] = static_cast<int>(std::lround((d[1] - m[1]) / box.length(1)));
  n[0] =
      static_cast<int>(std::lround((d[0] - m[0] - n[1] * box.unwrapped_offset()) / box.length(0)));
  if constexpr (D == 3) n[2] = static_cast<int>(std::lround((d[2] - m[2]) / box.length(2)));
  return n;
}

// The shortest image of d over every lattice vector that could matter (|d| <= 5 L, strain up to
// 6): all n_y in a window, and for each the three n_x nearest, and n_z likewise.
template <int D>
Vec<D> brute_force_shortest(const LeesEdwardsBox<D>& box, const Vec<D>& d) {
  Vec<D> best = d;
  double best2 = std::numeric_limits<double>::infinity();
  const int cy = static_cast<int>(std::lround(d[1] / box.length(1)));
  for (int ny = cy - 3; ny <= cy + 3; ++ny) {
    const double dx = d[0] - ny * box.unwrapped_offset();
    const int cx = static_cast<int>(std::lround(dx / box.length(0)));
    const int cz = D == 3 ? static_cast<int>(std::lround(d[D - 1] / box.length(D - 1))) : 0;
    const int zspan = D == 3 ? 2 : 0;
    for (int nx = cx - 3; nx <= cx + 3; ++nx) {
      for (int nz = cz - zspan; nz <= cz + zspan; ++nz) {
        std::array<int, D> n{};
        n[0] = nx;
        n[1] = ny;
        if constexpr (D == 3) n[2] = nz;
        const Vec<D> e = d - box.image_shift(n);
        if (e.squaredNorm() < best2) {
          best2 = e.squaredNorm();
          best = e;
        }
      }
    }
  }
  return best;
}

TYPED_TEST(LeesEdwardsBoxTest, OffsetWrappedIntoHalfOpenInterval) {
  constexpr int D = TypeParam::value;
  for (double g : kStrains) {
    for (const auto& box : test_boxes<D>(g)) {
      const double lx = box.length(0);
      const double w = box.offset();
      EXPECT_GE(w, -0.5 * lx) << "strain " << g;
      EXPECT_LT(w, 0.5 * lx) << "strain " << g;
      // Same lattice: the wrapped and unwrapped offsets differ by a whole number of L_x.
      const double k = (box.unwrapped_offset() - w) / lx;
      EXPECT_NEAR(k, std::round(k), kLatticeTol) << "strain " << g;
      EXPECT_DOUBLE_EQ(box.unwrapped_offset(), g * box.length(1));
    }
  }
  // Exactly half a box: the interval is half-open, so +L_x/2 maps to -L_x/2.
  LeesEdwardsBox<D> half(Vec<D>::Constant(4.0), 0.5);
  EXPECT_EQ(half.offset(), -2.0);
  LeesEdwardsBox<D> minus_half(Vec<D>::Constant(4.0), -0.5);
  EXPECT_EQ(minus_half.offset(), -2.0);
  LeesEdwardsBox<D> whole(Vec<D>::Constant(4.0), 3.0);  // U = 12 = 3 L_x
  EXPECT_EQ(whole.offset(), 0.0);
}

TYPED_TEST(LeesEdwardsBoxTest, ImageShiftIsTheLatticeWithUnwrappedOffset) {
  constexpr int D = TypeParam::value;
  for (double g : kStrains) {
    for (const auto& box : test_boxes<D>(g)) {
      std::array<int, D> n{};
      n[0] = 2;
      n[1] = -3;
      if constexpr (D == 3) n[2] = 1;
      const Vec<D> s = box.image_shift(n);
      EXPECT_NEAR(s[0], 2 * box.length(0) - 3 * g * box.length(1), kLatticeTol);
      EXPECT_NEAR(s[1], -3 * box.length(1), kLatticeTol);
      if constexpr (D == 3) {
        EXPECT_NEAR(s[2], box.length(2), kLatticeTol);
      }
      // The edges matrix carries the wrapped offset in its second row: the same lattice.
      const Mat<D> e = box.edges();
      EXPECT_EQ(e(1, 0), box.offset());
      EXPECT_EQ(e(1, 1), box.length(1));
      EXPECT_EQ(e(0, 1), 0.0);
    }
  }
}

TYPED_TEST(LeesEdwardsBoxTest, MinimumImageAcrossEveryFace) {
  constexpr int D = TypeParam::value;
  // Two points just inside opposite faces of each axis, and at corners: their true separation
  // is small only through the face (with the offset for the y faces).
  for (double g : kStrains) {
    for (const auto& box : test_boxes<D>(g)) {
      const Vec<D> l = box.lengths();
      for (int face = 0; face < D; ++face) {
        for (int sign : {-1, 1}) {
          Vec<D> xi = 0.5 * l;
          xi[face] = sign > 0 ? l[face] - 0.1 : 0.1;
          // The partner across the face: its image through n_face = sign sits at 0.3 beyond xi
          // (x shifted by the offset when the face is a y face).
          std::array<int, D> n{};
          n[face] = sign;
          Vec<D> true_d = Vec<D>::Zero();
          true_d[face] = -sign * 0.3;
          if (face != 0) true_d[0] = 0.25;
          const Vec<D> xj = xi - true_d - box.image_shift(n);
          Vec<D> xj_wrapped = xj;
          box.wrap(xj_wrapped);
          for (const Vec<D>& partner : {xj, xj_wrapped}) {
            const Vec<D> m = box.minimum_image(xi - partner);
            EXPECT_NEAR((m - true_d).norm(), 0.0, kLatticeTol)
                << "strain " << g << " face " << face << " sign " << sign;
          }
        }
      }
      // A corner: images across x, y (with offset) and z at once.
      std::array<int, D> n{};
      for (int a = 0; a < D; ++a) n[a] = 1;
      Vec<D> true_d = Vec<D>::Constant(-0.2);
      const Vec<D> xi = l - Vec<D>::Constant(0.05);
      Vec<D> xj = xi - true_d - box.image_shift(n);
      box.wrap(xj);
      EXPECT_NEAR((box.minimum_image(xi - xj) - true_d).norm(), 0.0, kLatticeTol)
          << "corner, strain " << g;
    }
  }
}

TYPED_TEST(LeesEdwardsBoxTest, MinimumImageIsShortestAndALatticeTranslate) {
  constexpr int D = TypeParam::value;
  std::mt19937_64 rng(20240611);
  for (double g : kStrains) {
    for (const auto& box : test_boxes<D>(g)) {
      const Vec<D> l = box.lengths();
      const double half_min = 0.5 * box.min_length();
      int short_cases = 0;
      for (int trial = 0; trial < 400; ++trial) {
        Vec<D> d;
        // Mostly separations of points in or near the cell, some far out (|d| up to 5 L).
        const double reach = trial % 4 == 0 ? 5.0 : 1.0;
        for (int a = 0; a < D; ++a) d[a] = (2.0 * unit_random(rng) - 1.0) * reach * l[a];
        const Vec<D> m = box.minimum_image(d);
        // d - m is a lattice vector.
        const auto n = lattice_index(box, d, m);
        EXPECT_NEAR((d - box.image_shift(n) - m).norm(), 0.0, kLatticeTol) << "strain " << g;
        // The result lies in the reduced cell: |m_y| <= L_y / 2, |m_x| <= L_x / 2.
        for (int a = 0; a < D; ++a) EXPECT_LE(std::abs(m[a]), 0.5 * l[a] + kLatticeTol);
        const Vec<D> best = brute_force_shortest(box, d);
        if (m.norm() < half_min) {
          ++short_cases;
          EXPECT_LE(m.norm(), best.norm() + kLengthTol) << "strain " << g;
        }
        if (best.norm() < half_min) {
          EXPECT_NEAR((m - best).norm(), 0.0, kLatticeTol) << "strain " << g;
        }
      }
      EXPECT_GT(short_cases, 20);  // the shortest-image branch was exercised
    }
  }
}

TYPED_TEST(LeesEdwardsBoxTest, WrapLandsInPrimaryCellByALatticeVector) {
  constexpr int D = TypeParam::value;
  std::mt19937_64 rng(7);
  for (double g : kStrains) {
    for (const auto& box : test_boxes<D>(g)) {
      const Vec<D> l = box.lengths();
      for (int trial = 0; trial < 300; ++trial) {
        Vec<D> x;
        for (int a = 0; a < D; ++a) x[a] = (2.0 * unit_random(rng) - 1.0) * 6.0 * l[a];
        Vec<D> w = x;
        box.wrap(w);
        for (int a = 0; a < D; ++a) {
          EXPECT_GE(w[a], 0.0);
          EXPECT_LT(w[a], l[a]);
        }
        const auto n = lattice_index(box, x, w);
        EXPECT_NEAR((x - box.image_shift(n) - w).norm(), 0.0, kLatticeTol) << "strain " << g;
        // Idempotent.
        Vec<D> w2 = w;
        box.wrap(w2);
        EXPECT_EQ(w2, w);
      }
    }
  }
}

TYPED_TEST(LeesEdwardsBoxTest, WrapAtTheFacesToRoundOff) {
  constexpr int D = TypeParam::value;
  // Points at or a hair from the faces, where floor() and the subtraction round: the result
  // must still be in [0, L) and a lattice translate of the point (to round-off), never off by
  // the offset.
  for (double g : {0.3, 2.7, -1.3}) {
    LeesEdwardsBox<D> box(Vec<D>::Constant(5.0), g);
    const double ly = box.length(1);
    const std::vector<double> ys = {0.0,
                                    -0.0,
                                    -1e-17,
                                    -std::numeric_limits<double>::denorm_min(),
                                    1e-300,
                                    std::nextafter(ly, 0.0),
                                    ly,
                                    std::nextafter(ly, 2 * ly),
                                    -ly,
                                    std::nextafter(-ly, 0.0),
                                    2 * ly - 1e-16,
                                    3 * ly};
    for (double y : ys) {
      Vec<D> x = Vec<D>::Constant(1.3);
      x[1] = y;
      Vec<D> w = x;
      box.wrap(w);
      for (int a = 0; a < D; ++a) {
        EXPECT_GE(w[a], 0.0) << "y = " << y;
        EXPECT_LT(w[a], box.length(a)) << "y = " << y;
      }
      const auto n = lattice_index(box, x, w);
      EXPECT_NEAR((x - box.image_shift(n) - w).norm(), 0.0, 16 * kEps * ly)
          << "strain " << g << " y = " << y << " wrapped to (" << w[0] << ", " << w[1] << ")";
    }
  }
}

TYPED_TEST(LeesEdwardsBoxTest, ScaleKeepsStrainAndScalesOffset) {
  constexpr int D = TypeParam::value;
  LeesEdwardsBox<D> box(Vec<D>::Constant(4.0), 0.3);
  const double v0 = box.volume();
  box.scale(1.01);
  EXPECT_EQ(box.strain(), 0.3);
  EXPECT_NEAR(box.unwrapped_offset(), 0.3 * 4.04, kLatticeTol);
  EXPECT_NEAR(box.volume(), v0 * std::pow(1.01, D), kLatticeTol);
}

}  // namespace
}  // namespace sim
