// Conversion between the file-side Snapshot (runtime dimension) and the templated
// Configuration<D> the physics works on.
#pragma once

#include <stdexcept>
#include <string>

#include "sim/geometry/configuration.h"
#include "sim/io/snapshot.h"

namespace sim::io {

// Throws std::invalid_argument when the snapshot is inconsistent with D.
template <int D>
Configuration<D> to_configuration(const Snapshot& s) {
  const std::size_t n = s.diameter.size();
  if (s.dimension != D || s.box_lengths.size() != static_cast<std::size_t>(D) ||
      s.position.size() != n * D) {
    throw std::invalid_argument("snapshot of dimension " + std::to_string(s.dimension) + " with " +
                                std::to_string(n) +
                                " particles has inconsistent sizes for D = " + std::to_string(D));
  }
  Configuration<D> c;
  Vec<D> lengths;
  for (int a = 0; a < D; ++a) lengths[a] = s.box_lengths[a];
  // The strain carries the offset exactly (it may wrap several times); a snapshot without one
  // (strain 0, offset set) takes it from the offset.
  const double strain = (s.strain == 0.0 && s.offset != 0.0) ? s.offset / lengths[1] : s.strain;
  c.box = LeesEdwardsBox<D>(lengths, strain);
  c.diameter = s.diameter;
  c.position.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int a = 0; a < D; ++a) c.position[i][a] = s.position[i * D + a];
  }
  return c;
}

// Positions are wrapped into the primary cell in the snapshot (the configuration is unchanged).
template <int D>
Snapshot to_snapshot(const Configuration<D>& c, std::int64_t step) {
  Snapshot s;
  s.dimension = D;
  s.step = step;
  s.strain = c.box.strain();
  s.offset = c.box.offset();
  for (int a = 0; a < D; ++a) s.box_lengths.push_back(c.box.length(a));
  s.position.reserve(c.position.size() * D);
  for (auto x : c.position) {
    c.box.wrap(x);
    for (int a = 0; a < D; ++a) s.position.push_back(x[a]);
  }
  s.diameter = c.diameter;
  return s;
}

}  // namespace sim::io
