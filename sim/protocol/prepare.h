// Preparation: bidisperse random placement and compression to a target pressure, plus the
// mapping from a scene to the relaxation settings and the system it describes.
//
// Method (documented in docs/physics.md): particles are placed uniformly at random in a square
// (cubic) box at packing fraction phi_start, overlaps and all; then relax_at_pressure() alternates
// FIRE at fixed box with box rescales. While there is no contact the box shrinks by
// max_scale_step per rescale (the paper grows diameters in small steps: the same thing, in the
// other unit); once the packing carries pressure, Newton steps on p(s) bring it to the target.
#pragma once

#include <cstdint>
#include <random>

#include "sim/dynamics/pressure_control.h"
#include "sim/dynamics/system.h"
#include "sim/io/scene.h"

namespace sim {

// Diameters: the first N/2 small (1), the rest large (size_ratio).
std::vector<double> bidisperse_diameters(int n, double size_ratio);

// A double in [0, 1) from 53 random bits (the same on every platform, unlike
// std::uniform_real_distribution).
inline double unit_random(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

template <int D>
Configuration<D> random_placement(int n, double size_ratio, double phi, std::uint64_t seed);

RelaxSettings relax_settings(const io::SceneSpec& spec);

template <int D>
System<D> make_system(const io::SceneSpec& spec, Configuration<D> configuration);

// Compresses a random placement to the scene's p~ (force and pressure tolerances of the scene).
template <int D>
PressureRelaxResult prepare(System<D>& system, const io::SceneSpec& spec);

}  // namespace sim
