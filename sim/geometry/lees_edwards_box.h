// LeesEdwardsBox: a periodic box in D = 2 or 3 whose images across the y faces are shifted in x
// by the Lees-Edwards offset gamma L_y.
//
// The box answers geometric questions only (minimum image, wrapping, image shifts, volume); it
// knows nothing of particles or forces. Lengths are in small-grain diameters D_s.
//
// The cell vectors are a = (L_x, 0, 0), b = (U, L_y, 0), c = (0, 0, L_z), with U = gamma L_y the
// unwrapped offset. U and U - k L_x describe the same lattice for any integer k, so the offset
// used for minimum images is U wrapped into [-L_x/2, L_x/2), while image shifts stored by a
// neighbor list use U itself, which is continuous in the strain.
//
// The strain is kept as given (set_strain(step * d_gamma)) and never accumulated by repeated
// addition, so gamma = 3 after 30,000 steps carries no round-off drift.
#pragma once

#include <array>
#include <cmath>

#include "sim/geometry/vec.h"

namespace sim {

template <int D>
class LeesEdwardsBox {
  static_assert(D == 2 || D == 3, "LeesEdwardsBox supports D = 2 and D = 3");

 public:
  LeesEdwardsBox() : lengths_(Vec<D>::Ones()) {}
  explicit LeesEdwardsBox(const Vec<D>& lengths, double strain = 0.0)
      : lengths_(lengths), strain_(strain) {}

  const Vec<D>& lengths() const { return lengths_; }
  double length(int axis) const { return lengths_[axis]; }
  double volume() const { return lengths_.prod(); }
  double min_length() const { return lengths_.minCoeff(); }

  double strain() const { return strain_; }
  void set_strain(double strain) { strain_ = strain; }

  // gamma L_y, not wrapped: continuous in the strain.
  double unwrapped_offset() const { return strain_ * lengths_[1]; }

  // gamma L_y wrapped into [-L_x/2, L_x/2).
  double offset() const {
    const double u = unwrapped_offset();
    const double lx = lengths_[0];
    double w = u - lx * std::floor(u / lx + 0.5);
    if (w >= 0.5 * lx) w -= lx;  // guard the half-open interval against round-off
    return w;
  }

  // Scales every length by s (the strain is unchanged, so the offset scales with L_y).
  void scale(double s) { lengths_ *= s; }

  // The displacement of the image of a point n = (n_x, n_y[, n_z]) cells away:
  // n_x a + n_y b + n_z c, with b carrying the unwrapped offset.
  Vec<D> image_shift(const std::array<int, D>& n) const {
    Vec<D> s;
    s[0] = n[0] * lengths_[0] + n[1] * unwrapped_offset();
    s[1] = n[1] * lengths_[1];
    if constexpr (D == 3) s[2] = n[2] * lengths_[2];
    return s;
  }

  // The shortest image of a separation vector. The y image is applied first, with its x shift,
  // then x (and z); this is the true minimum image whenever |d| < min(L)/2 for the result.
  Vec<D> minimum_image(Vec<D> d) const {
    const double ny = std::nearbyint(d[1] / lengths_[1]);
    d[0] -= ny * offset();
    d[1] -= ny * lengths_[1];
    d[0] -= std::nearbyint(d[0] / lengths_[0]) * lengths_[0];
    if constexpr (D == 3) d[2] -= std::nearbyint(d[2] / lengths_[2]) * lengths_[2];
    return d;
  }

  // Maps a point into the primary cell: y in [0, L_y) (shifting x by the offset on each y
  // crossing), then x in [0, L_x) and z in [0, L_z).
  void wrap(Vec<D>& x) const {
    const double ny = std::floor(x[1] / lengths_[1]);
    x[0] -= ny * offset();
    x[1] -= ny * lengths_[1];
    if (x[1] >= lengths_[1]) {  // y - ny L_y rounded up to L_y: one more y crossing
      x[0] -= offset();
      x[1] -= lengths_[1];
    }
    if (x[1] < 0.0) x[1] = 0.0;
    wrap_axis(x, 0);
    if constexpr (D == 3) wrap_axis(x, 2);
  }

  // Cell matrix rows a, b(, c): b carries the wrapped offset (as LAMMPS's xy tilt).
  Mat<D> edges() const {
    Mat<D> e = Mat<D>::Zero();
    for (int a = 0; a < D; ++a) e(a, a) = lengths_[a];
    e(1, 0) = offset();
    return e;
  }

 private:
  void wrap_axis(Vec<D>& x, int a) const {
    x[a] -= std::floor(x[a] / lengths_[a]) * lengths_[a];
    if (x[a] >= lengths_[a]) x[a] -= lengths_[a];
    if (x[a] < 0.0) x[a] = 0.0;
  }

  Vec<D> lengths_;
  double strain_ = 0.0;
};

}  // namespace sim
