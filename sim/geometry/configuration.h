// Configuration: the geometric state of a packing (box, positions, diameters), no physics.
//
// Species: the first half of the particles is small (diameter 1 = D_s), the second half large
// (diameter size_ratio). Positions are stored particle-major; between neighbor-list rebuilds
// they may drift slightly out of the primary cell (every distance goes through the box).
#pragma once

#include <cmath>
#include <numbers>
#include <vector>

#include "sim/geometry/lees_edwards_box.h"
#include "sim/geometry/vec.h"

namespace sim {

template <int D>
struct Configuration {
  LeesEdwardsBox<D> box;
  std::vector<Vec<D>> position;
  std::vector<double> diameter;

  int size() const { return static_cast<int>(position.size()); }

  void wrap_all() {
    for (auto& x : position) box.wrap(x);
  }

  // Affine simple shear by d_gamma: x += d_gamma * y for every particle, and the box strain
  // advances to `new_strain` (passed in, so the strain is step * d_gamma without drift).
  void shear_affine(double d_gamma, double new_strain) {
    for (auto& x : position) x[0] += d_gamma * x[1];
    box.set_strain(new_strain);
  }

  // Scales the box and every position by s (diameters fixed): equivalent, for harmonic
  // contacts, to scaling every diameter by 1/s.
  void scale(double s) {
    for (auto& x : position) x *= s;
    box.scale(s);
  }
};

// Volume of a D-ball of diameter d.
template <int D>
constexpr double ball_volume(double d) {
  if constexpr (D == 2) {
    return std::numbers::pi * d * d / 4.0;
  } else {
    return std::numbers::pi * d * d * d / 6.0;
  }
}

template <int D>
double packing_fraction(const Configuration<D>& c) {
  double v = 0.0;
  for (double d : c.diameter) v += ball_volume<D>(d);
  return v / c.box.volume();
}

}  // namespace sim
