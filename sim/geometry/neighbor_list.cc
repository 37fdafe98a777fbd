#include "sim/geometry/neighbor_list.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <functional>
#include <stdexcept>

namespace sim {

namespace {

std::uint32_t get_i(const std::pair<std::uint32_t, std::uint32_t>& p) { return p.first; }
template <typename ImagePair>
std::uint32_t get_i(const ImagePair& p) {
  return p.i;
}

// Sorts v by `less`, an order by particle i (of n) first: a counting sort by i, then each group
// (a few tens of pairs) sorted on its own, several times faster than one sort of the whole list.
template <typename T, typename Less>
void sort_grouped(std::vector<T>& v, Less less, int n, std::vector<T>& scratch,
                  std::vector<int>& start) {
  start.assign(n + 1, 0);
  for (const T& p : v) ++start[get_i(p) + 1];
  for (int i = 0; i < n; ++i) start[i + 1] += start[i];
  scratch.resize(v.size());
  for (const T& p : v) scratch[start[get_i(p)]++] = p;
  v.swap(scratch);
  auto begin = v.begin();
  for (auto end = v.begin(); end != v.end(); begin = end) {
    while (end != v.end() && get_i(*end) == get_i(*begin)) ++end;
    std::sort(begin, end, less);
  }
}

// Smallest singular value of the simple-shear matrix [[1, g], [0, 1]].
double shear_sigma_min(double g) { return std::sqrt(1.0 + 0.25 * g * g) - 0.5 * std::abs(g); }

}  // namespace

template <int D>
NeighborList<D>::NeighborList(double cutoff, double skin, double near_skin)
    : cutoff_(cutoff), skin_(skin), near_skin_(near_skin) {
  if (!(cutoff > 0.0) || !(skin > 0.0)) {
    throw std::invalid_argument("NeighborList: cutoff and skin must be positive");
  }
  if (!(near_skin > 0.0) || !(near_skin <= skin)) {
    throw std::invalid_argument("NeighborList: the near skin must be in (0, skin]");
  }
}

template <int D>
void NeighborList<D>::build(const Configuration<D>& c) {
  built_interior_.clear();
  built_boundary_.clear();
  const double r = radius();
  bool cells = c.box.min_length() > 2.0 * r;
  for (int a = 0; a < D; ++a) cells = cells && std::floor(c.box.length(a) / r) >= 3.0;
  uses_cells_ = cells;
  if (cells) {
    build_cells(c);
  } else {
    build_all_pairs(c);
  }
  sort_pairs(c.size());
  smallest_ =
      c.diameter.empty() ? cutoff_ : *std::min_element(c.diameter.begin(), c.diameter.end());
  built_.position = c.position;
  built_.strain = c.box.strain();
  built_.length_x = c.box.length(0);
  ++builds_;
  refresh(c);
}

template <int D>
void NeighborList<D>::refresh(const Configuration<D>& c) {
  // Filtered in the built lists' order, so the listed pairs are sorted as they are.
  const Vec<D>* x = c.position.data();
  const double* diameter = c.diameter.data();
  auto near = [&](std::uint32_t i, std::uint32_t j, const Vec<D>& d) {
    const double reach = 0.5 * (diameter[i] + diameter[j]) + near_skin_;
    return d.squaredNorm() < reach * reach;
  };
  interior_.clear();
  for (const auto& p : built_interior_) {
    if (near(p.first, p.second, x[p.first] - x[p.second])) interior_.push_back(p);
  }
  boundary_.clear();
  for (const auto& p : built_boundary_) {
    if (near(p.i, p.j, x[p.i] - x[p.j] - c.box.image_shift(p.image))) boundary_.push_back(p);
  }
  listed_.position = c.position;
  listed_.strain = c.box.strain();
  listed_.length_x = c.box.length(0);
  motion_bound_ = 0.0;
}

template <int D>
void NeighborList<D>::add_pair(std::uint32_t i, std::uint32_t j, const std::array<int, D>& n) {
  bool zero = true;
  for (int a = 0; a < D; ++a) zero = zero && n[a] == 0;
  if (zero) {
    built_interior_.emplace_back(i, j);
  } else {
    built_boundary_.push_back({i, j, n});
  }
}

template <int D>
void NeighborList<D>::sort_pairs(int n) {
  sort_grouped(built_interior_, std::less<>(), n, interior_scratch_, sort_start_);
  sort_grouped(
      built_boundary_,
      [](const ImagePair& a, const ImagePair& b) {
        if (a.i != b.i) return a.i < b.i;
        if (a.j != b.j) return a.j < b.j;
        return a.image < b.image;
      },
      n, boundary_scratch_, sort_start_);
}

template <int D>
void NeighborList<D>::build_cells(const Configuration<D>& c) {
  const auto& box = c.box;
  std::array<int, D> n_cells;
  Vec<D> width;
  int total = 1;
  for (int a = 0; a < D; ++a) {
    n_cells[a] = static_cast<int>(std::floor(box.length(a) / radius()));
    width[a] = box.length(a) / n_cells[a];
    total *= n_cells[a];
  }
  auto cell_coord = [&](double x, int a) {
    int k = static_cast<int>(x / width[a]);
    return std::clamp(k, 0, n_cells[a] - 1);
  };
  auto cell_index = [&](const std::array<int, D>& k) {
    int idx = k[D - 1];
    for (int a = D - 2; a >= 0; --a) idx = idx * n_cells[a] + k[a];
    return idx;
  };

  // Cells are found from wrapped copies; pair separations from the positions themselves.
  const int n = c.size();
  wrapped_ = c.position;
  for (auto& x : wrapped_) box.wrap(x);
  // Counting sort of the particles by cell: deterministic order (by particle index in a cell).
  cell_of_.assign(n, 0);
  cell_start_.assign(total + 1, 0);
  for (int i = 0; i < n; ++i) {
    std::array<int, D> k;
    for (int a = 0; a < D; ++a) k[a] = cell_coord(wrapped_[i][a], a);
    cell_of_[i] = cell_index(k);
    ++cell_start_[cell_of_[i] + 1];
  }
  for (int k = 0; k < total; ++k) cell_start_[k + 1] += cell_start_[k];
  cell_particles_.assign(n, 0);
  {
    std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (int i = 0; i < n; ++i) cell_particles_[fill[cell_of_[i]]++] = i;
  }
  in_cells_.resize(n);
  for (int p = 0; p < n; ++p) in_cells_[p] = wrapped_[cell_particles_[p]];
  // Through local pointers: the stores of add_pair() would make the compiler reload members.
  const int* const cell_start = cell_start_.data();
  const int* const cell_particles = cell_particles_.data();
  const Vec<D>* const in_cells = in_cells_.data();

  const double lx = box.length(0);
  const double ly = box.length(1);
  const double offset = box.offset();
  const double unwrapped = box.unwrapped_offset();
  const double half_lx = 0.5 * lx;
  const double lz = box.length(D - 1);
  const double half_lz = 0.5 * lz;
  // Round-off of the wrapped separations is ~1e-16 of the box: 1e-9 of r^2 is far beyond it.
  constexpr double kPrefilterMargin = 1.0 + 1e-9;
  const double* const diameter = c.diameter.data();

  // Half the stencil: each pair of particles in different cells is found once, from the
  // particle whose cell comes first in the order (row y, then column x, then z): the cells of
  // the next row (across the y face at the Lees-Edwards offset, around the particle's own x),
  // and in its own row the next column's cells, and in 3D its own column's next cell; pairs in
  // one cell once, from the particle of lower index.
  for (int i = 0; i < n; ++i) {
    const Vec<D> xi = wrapped_[i];
    const int cy = cell_coord(xi[1], 1);
    const int cz = D == 3 ? cell_coord(xi[D - 1], D - 1) : 0;
    for (int dy = 0; dy <= 1; ++dy) {
      int row = cy + dy;
      const int ny = row >= n_cells[1] ? 1 : 0;
      row -= ny * n_cells[1];
      // The image of j across the y face sits at x_j + ny * offset: search around x_i - ny*offset.
      double xs = xi[0] - ny * offset;
      xs -= std::floor(xs / lx) * lx;
      const int cx = cell_coord(xs, 0);
      for (int dx = dy == 0 ? 0 : -1; dx <= 1; ++dx) {
        const int col = (cx + dx + n_cells[0]) % n_cells[0];
        const int z_span = D == 3 ? 1 : 0;
        const int z_first = dy == 0 && dx == 0 ? 0 : -z_span;
        for (int dz = z_first; dz <= z_span; ++dz) {
          std::array<int, D> k;
          k[0] = col;
          k[1] = row;
          if constexpr (D == 3) k[2] = (cz + dz + n_cells[2]) % n_cells[2];
          const int cell = cell_index(k);
          const bool own = dy == 0 && dx == 0 && dz == 0;
          const int end = cell_start[cell + 1];
          for (int p = cell_start[cell]; p < end; ++p) {
            const int j = cell_particles[p];
            if (own && j <= i) continue;
            const double reach = 0.5 * (diameter[i] + diameter[j]) + skin_;
            const double r2 = reach * reach;
            // A cheap test first, on the wrapped copies (the image of j in this cell, to the
            // nearest x and z image): the same minimum-image separation up to round-off for
            // every pair within the radius, so with its margin it drops no pair the test below
            // keeps, and that test decides on the positions themselves as it always has.
            {
              const Vec<D>& xj = in_cells[p];
              double s2 = 0.0;
              // In (-1.5 L_x, 1.5 L_x): both copies in [0, L_x), |offset| <= L_x / 2.
              double sx = xi[0] - xj[0] - ny * offset;
              if (sx > half_lx) sx -= lx;
              if (sx < -half_lx) sx += lx;
              s2 += sx * sx;
              const double sy = xi[1] - xj[1] - ny * ly;
              s2 += sy * sy;
              if constexpr (D == 3) {
                double sz = xi[2] - xj[2];
                if (sz > half_lz) sz -= lz;
                if (sz < -half_lz) sz += lz;
                s2 += sz * sz;
              }
              if (!(s2 < kPrefilterMargin * r2)) continue;
            }
            // Listed as (lower index, higher index), the separation and image of that order.
            const int lo = std::min(i, j);
            const int hi = std::max(i, j);
            Vec<D> d = c.position[lo] - c.position[hi];
            std::array<int, D> img;
            img[1] = static_cast<int>(std::nearbyint(d[1] / ly));
            d[1] -= img[1] * ly;
            d[0] -= img[1] * unwrapped;
            img[0] = static_cast<int>(std::nearbyint(d[0] / lx));
            d[0] -= img[0] * lx;
            if constexpr (D == 3) {
              img[2] = static_cast<int>(std::nearbyint(d[2] / box.length(2)));
              d[2] -= img[2] * box.length(2);
            }
            if (d.squaredNorm() < r2) add_pair(lo, hi, img);
          }
        }
      }
    }
  }
}

template <int D>
void NeighborList<D>::build_all_pairs(const Configuration<D>& c) {
  const auto& box = c.box;
  const double r = radius();
  const double lx = box.length(0);
  const double ly = box.length(1);
  const double unwrapped = box.unwrapped_offset();
  const int reach_y = static_cast<int>(std::ceil(r / ly));
  const int reach_x = static_cast<int>(std::ceil(r / lx));
  const int reach_z = D == 3 ? static_cast<int>(std::ceil(r / box.length(D - 1))) : 0;
  const int n = c.size();
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j) {
      const double reach = 0.5 * (c.diameter[i] + c.diameter[j]) + skin_;
      const double r2 = reach * reach;
      const Vec<D> d0 = c.position[i] - c.position[j];
      // Centred on the nearest y image: positions may lie outside the primary cell.
      const int cy = static_cast<int>(std::nearbyint(d0[1] / ly));
      for (int ny = cy - reach_y; ny <= cy + reach_y; ++ny) {
        const double dx0 = d0[0] - ny * unwrapped;
        const int cx = static_cast<int>(std::nearbyint(dx0 / lx));
        for (int nx = cx - reach_x; nx <= cx + reach_x; ++nx) {
          const int cz =
              D == 3 ? static_cast<int>(std::nearbyint(d0[D - 1] / box.length(D - 1))) : 0;
          for (int nz = cz - reach_z; nz <= cz + reach_z; ++nz) {
            std::array<int, D> img;
            img[0] = nx;
            img[1] = ny;
            if constexpr (D == 3) img[2] = nz;
            if (i == j) {
              // A particle and its own image: keep one of each +-n pair, never n = 0.
              int first = 0;
              for (int a = D - 1; a >= 0; --a) {
                if (img[a] != 0) first = img[a];
              }
              if (first <= 0) continue;
            }
            const Vec<D> d = d0 - box.image_shift(img);
            if (d.squaredNorm() < r2) add_pair(i, j, img);
          }
        }
      }
    }
  }
}

template <int D>
double NeighborList<D>::allowed_bound(const Configuration<D>& c, const Reference& from,
                                      double reach, double margin) const {
  const double s = c.box.length(0) / from.length_x;
  const double sigma_min = s * shear_sigma_min(c.box.strain() - from.strain);
  // A pair of contact distance sigma not found was at least sigma + reach apart: it stays at
  // least sigma + margin apart while sigma_min (sigma + reach) - (u_(1) + u_(2)) >= sigma +
  // margin. Linear in sigma, so the tightest of all pairs is at the smallest or the largest.
  // Half of it, against the mean of the two largest |u| (nonaffine_bound()).
  const auto room = [&](double sigma) { return sigma_min * (sigma + reach) - sigma - margin; };
  return 0.5 * std::min(room(smallest_), room(cutoff_));
}

template <int D>
double NeighborList<D>::nonaffine_bound(const Configuration<D>& c, const Reference& from) const {
  const double s = c.box.length(0) / from.length_x;
  const double dg = c.box.strain() - from.strain;
  // The two largest |u_i|^2: a pair's separation changes by at most |u_i| + |u_j|, at most the
  // sum of the two largest (i != j; a particle and its own image move together). Positions are
  // wrapped only before a build (they move continuously otherwise), so u_i needs no minimum
  // image; were one wrapped since, its |u_i| would only be larger, and the bound still one.
  double first = 0.0;
  double second = 0.0;
  for (int i = 0; i < c.size(); ++i) {
    Vec<D> affine = from.position[i];
    affine[0] += dg * affine[1];
    affine *= s;
    const double u2 = (c.position[i] - affine).squaredNorm();
    if (u2 > second) {
      second = std::min(first, u2);
      first = std::max(first, u2);
    }
  }
  return 0.5 * (std::sqrt(first) + std::sqrt(second));
}

template <int D>
bool NeighborList<D>::update(const Configuration<D>& c, double max_step) {
  assert(static_cast<int>(listed_.position.size()) == c.size());
  motion_bound_ += max_step;
  const double allowed = allowed_bound(c, listed_, near_skin_, 0.0);
  if (motion_bound_ < allowed) return false;
  motion_bound_ = nonaffine_bound(c, listed_);
  if (motion_bound_ < allowed) return false;
  // The listed pairs could miss one that touches. The built ones serve while every pair they
  // do not hold is still at least sigma_ij + near_skin apart (never with one reach, where the
  // allowance is not positive: no pass over the positions then).
  const double built_allowed = allowed_bound(c, built_, skin_, near_skin_);
  if (built_allowed > 0.0 && nonaffine_bound(c, built_) < built_allowed) {
    refresh(c);
    ++refreshes_;
  } else {
    build(c);
  }
  return true;
}

template class NeighborList<2>;
template class NeighborList<3>;

}  // namespace sim
