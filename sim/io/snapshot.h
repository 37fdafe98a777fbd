// Snapshot: one configuration as plain data, the currency of every file format.
//
// Runtime dimension on purpose: readers and writers of files (H5MD run files, LAMMPS data,
// extended XYZ) do not need the physics templates. Conversion to and from the templated
// sim::Configuration<D> lives in sim/io/convert.h. Units: lengths in small-grain diameters D_s.
#pragma once

#include <cstdint>
#include <vector>

namespace sim::io {

struct Snapshot {
  int dimension = 2;
  std::int64_t step = 0;            // strain step index (0 = prepared state)
  double strain = 0.0;              // accumulated shear strain gamma (not wrapped)
  std::vector<double> box_lengths;  // L_x, L_y[, L_z]
  double offset = 0.0;              // Lees-Edwards x shift of the image across y,
                                    // gamma L_y wrapped into [-L_x/2, L_x/2)
  std::vector<double> position;     // N * dimension, row-major (particle-major)
  std::vector<double> diameter;     // N

  std::size_t size() const { return diameter.size(); }
};

}  // namespace sim::io
