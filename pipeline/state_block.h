// StateBlock: a contiguous range of the states of one run, as the accumulators see it.
//
// A run is a sequence of relaxed (mechanically stable) states, one per strain step, state 0 the
// prepared packing. The reader hands the run to the accumulators a block at a time, in order;
// every accumulator carries what it needs from one block to the next, so the result does not
// depend on where the blocks are cut.
//
// The columns are views (no ownership) of equal length; optional columns are empty when the
// run did not record them. `level` is the MuGrid level of each stress ratio (the number of grid
// points <= mu), computed once per block by RunAnalysis and shared by all accumulators.
//
// Units: strain and stress ratio are dimensionless; pressure and energy are in the run file's
// units (K D_s^(d-2) and K D_s^2, see DESIGN.md section 4).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace pipeline {

struct StateBlock {
  std::int64_t first = 0;                    // index of the block's first state within the run
  std::span<const double> gamma;             // shear strain, strictly increasing along the run
  std::span<const double> mu;                // stress ratio -sigma_xy / p
  std::span<const std::int32_t> level;       // MuGrid level of mu
  std::span<const double> pressure;          // optional
  std::span<const double> energy;            // potential energy, optional
  std::span<const double> z;                 // contact number without rattlers, optional
  std::span<const double> z_iso;             // isostatic contact number, present when z is
  std::span<const double> contacts_changed;  // contacts made + broken in the step, optional

  std::size_t size() const { return gamma.size(); }
};

}  // namespace pipeline
