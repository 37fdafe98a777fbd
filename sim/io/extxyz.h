// Extended XYZ: one configuration as text that OVITO and ASE open directly, for looking at a
// packing and for exchanging it exactly (every number reads back to the same double).
//
// Written (one frame):
//   N
//   Lattice="Lx 0 0 offset Ly 0 0 0 Lz" Properties=type:S:1:pos:R:3:radius:R:1 Time=gamma
//       step=S strain=gamma pbc="T T T"
//   S x y z r            (one line per particle: S small, L large, r = diameter / 2)
// 2D snapshots get c = (0, 0, 1), z = 0 and pbc="T T F". The species label goes in a column named
// `type` rather than `species`: ASE maps `species` to chemical elements and rejects "L", while
// OVITO takes either name as the particle type. Time is the strain, the clock of quasistatic
// shear.
//
// Not handled: trajectories (read_extxyz reads the first frame), cells other than the sheared
// box above, velocities and other per-particle data. Details in docs/formats.md.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <string_view>

#include "sim/io/lammps_data.h"  // FormatError
#include "sim/io/snapshot.h"

namespace sim::io {

// Writes `snapshot` as one extended XYZ frame. Throws std::invalid_argument for an inconsistent
// snapshot and std::runtime_error when the file cannot be written.
void write_extxyz(const Snapshot& snapshot, const std::filesystem::path& path);
void write_extxyz(const Snapshot& snapshot, std::ostream& out);

// Reads the first frame of an extended XYZ file. Needs `Lattice` of the form written above,
// `Properties` with pos:R:3 and radius:R:1 (other columns are skipped); the dimension is 2 when
// pbc ends in F (then all z must be equal), else 3. step and strain come from their keys
// (defaults: 0 and offset / L_y); the offset is the lattice b_x wrapped into [-L_x/2, L_x/2) and
// positions are wrapped into the primary cell, so a file written by write_extxyz reads back
// exactly. Throws FormatError naming the source, the line and what was expected, and
// std::runtime_error when the file cannot be opened.
Snapshot read_extxyz(const std::filesystem::path& path);
Snapshot read_extxyz(std::istream& in, std::string_view source_name);

}  // namespace sim::io
