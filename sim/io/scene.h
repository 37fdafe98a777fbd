// Scene files: the TOML recipe of one simulation, parsed once into a plain, validated SceneSpec.
//
// A scene holds the physics (dimension, N, p~, strain range and step, relaxation method and
// tolerances), the seed, and `record`, the observables to compute and store. Parsing checks
// everything before any work starts: unknown keys, wrong types, out-of-range values and
// inconsistent combinations all throw SceneError, whose message names the dotted key (and the
// file, and the line when known), says what is wrong and what is allowed. Every key, with its
// unit, default and valid range, is listed in docs/scenes.md.
//
// Deliberately not here: no physics and no file output. Nothing downstream reads the scene file
// again, and the TOML library stays out of this header.
//
// Units (all of SceneSpec): lengths in small-grain diameters D_s, energies in K D_s^2, masses in
// small-grain masses m_s, time in sqrt(m_s / K); p~ = p D_s^(d-2) / K is dimensionless.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "sim/io/trajectory_schema.h"

namespace sim::io {

// Thrown for every invalid scene: syntax errors, unknown keys, wrong types, bad values.
class SceneError : public std::runtime_error {
 public:
  // `key` is the dotted scene key at fault ("relax.fire.dt"), empty for a TOML syntax error or an
  // unreadable file; `message` is the complete text returned by what().
  SceneError(std::string key, const std::string& message)
      : std::runtime_error(message), key_(std::move(key)) {}

  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

// Observables recorded when a scene has no `record` key.
inline constexpr std::array<std::string_view, 10> kDefaultRecord = {
    schema::kShearStrain,     schema::kStressTensor,    schema::kPressure,
    schema::kPressureTilde,   schema::kStressRatio,     schema::kPotentialEnergy,
    schema::kPackingFraction, schema::kRelaxIterations, schema::kForceEvaluations,
    schema::kMaxForce};

// Bidisperse species: N/2 small grains of diameter 1 and N/2 large of diameter size_ratio.
struct ParticlesSpec {
  double size_ratio = 1.4;  // D_l / D_s, > 1
  double stiffness = 1.0;   // K of U = (K/2) (delta_ij - r_ij)^2, > 0; sets the energy unit
  double density = 1.0;     // mass = density * D^d, so m_s = density; > 0

  bool operator==(const ParticlesSpec&) const = default;
};

enum class RelaxMethod { kFire, kDampedVerlet, kNewton };

// The scene spelling: "fire", "damped_verlet" or "newton".
std::string_view to_string(RelaxMethod method);

// Preparation: random placement at phi_start, then compression to the target p~.
struct PrepareSpec {
  // Default packing fraction of the initial random placement for a dimension.
  static constexpr double default_phi_start(int dimension) { return dimension == 3 ? 0.4 : 0.5; }

  double phi_start = 0.5;   // in (0, 1); a scene without it gets default_phi_start(dimension)
  int max_rescales = 2000;  // pressure rescales before preparation gives up, >= 1
  // How the compression relaxes. A scene without these keys gets relax.method, relax.force_tol
  // and relax.pressure_tol: set them to prepare every variant of a setting sweep (relaxation
  // method, tolerances, strain step) into the same initial state.
  RelaxMethod method = RelaxMethod::kFire;
  double force_tol = 1e-6;     // > 0, relative to p D_s^(d-1)
  double pressure_tol = 5e-3;  // > 0

  bool operator==(const PrepareSpec&) const = default;
};

// FIRE (Bitzek et al., PRL 97, 170201 (2006)), with an uphill counter as the stop rule.
struct FireSpec {
  double dt = 0.05;           // initial time step, dt_min <= dt <= dt_max
  double dt_max = 0.5;        // largest time step
  double dt_min = 1e-3;       // smallest time step, > 0
  int n_delay = 5;            // downhill steps before dt may grow, >= 1
  double f_inc = 1.1;         // dt growth factor, > 1
  double f_dec = 0.5;         // dt shrink factor on an uphill step, in (0, 1)
  double alpha_start = 0.25;  // initial velocity-mixing parameter, in (0, 1)
  double f_alpha = 0.99;      // alpha decay factor, in (0, 1)
  int max_uphill = 2000;      // consecutive uphill steps before the relaxation gives up, >= 1

  bool operator==(const FireSpec&) const = default;
};

// Damped velocity Verlet: extra force -B v, B = damping * sqrt(M p D_s^(d-2)) (the paper uses 5),
// M the large-grain mass and p the target pressure.
struct DampedVerletSpec {
  double dt = 0.1;       // time step, > 0
  double damping = 5.0;  // B in units of sqrt(M p D_s^(d-2)), > 0

  bool operator==(const DampedVerletSpec&) const = default;
};

// Relaxation to mechanical equilibrium at the target pressure, after preparation and after each
// strain step. Converged when the largest net force is below force_tol * p D_s^(d-1) and
// |p / p_target - 1| < pressure_tol.
struct RelaxSpec {
  RelaxMethod method = RelaxMethod::kFire;
  double force_tol = 1e-6;                // > 0, relative to the typical contact force p D_s^(d-1)
  double pressure_tol = 5e-3;             // > 0, the paper's 0.5%
  std::int64_t max_iterations = 1000000;  // per relaxation, >= 1
  int max_rescales = 200;                 // pressure rescales per strain step, >= 1
  bool extrapolate = true;                // start from the previous step's non-affine displacement
  FireSpec fire;
  DampedVerletSpec damped_verlet;

  bool operator==(const RelaxSpec&) const = default;
};

struct NeighborSpec {
  double skin = 0.3;  // Verlet skin in D_s, > 0

  bool operator==(const NeighborSpec&) const = default;
};

struct ContactsSpec {
  // A pair counts as a contact when its overlap exceeds min_overlap * p~ * sigma_ij; >= 0.
  double min_overlap = 1e-3;

  bool operator==(const ContactsSpec&) const = default;
};

// What is written when; steps are strain-step indices, 0 the prepared state, n_steps() the last.
struct OutputSpec {
  std::int64_t flush_every = 200;            // steps between flushes and checkpoints, >= 1
  std::int64_t snapshot_every = 0;           // a snapshot every this many steps, 0 = none; >= 0
  std::vector<std::int64_t> snapshot_steps;  // extra snapshot steps, sorted, no duplicates
  bool snapshot_first = true;                // snapshot of step 0
  bool snapshot_last = true;                 // snapshot of step n_steps()
  std::int64_t progress_every = 100;         // steps between progress reports, 0 = none; >= 0

  bool operator==(const OutputSpec&) const = default;
};

struct SceneSpec {
  // Required in a scene file; the struct defaults of N and p_tilde are "unset" and invalid.
  int dimension = 2;     // 2 or 3
  int N = 0;             // number of grains, even, >= 4 (the paper's symbol, hence upper case)
  double p_tilde = 0.0;  // target p~ = p D_s^(d-2) / K, > 0

  double d_gamma = 1e-4;   // strain step, > 0
  double gamma_max = 3.0;  // final strain, >= 0, a whole multiple of d_gamma
  std::uint64_t seed = 1;  // random seed, <= 2^63 - 1 (a TOML integer)
  // Observables to compute and store: names from schema::kAllObservables, in that order, no
  // duplicates; always contains shear_strain.
  std::vector<std::string> record{kDefaultRecord.begin(), kDefaultRecord.end()};

  ParticlesSpec particles;
  PrepareSpec prepare;
  RelaxSpec relax;
  NeighborSpec neighbor;
  ContactsSpec contacts;
  OutputSpec output;

  // Whether the observable `name` (a schema:: name) is recorded.
  bool records(std::string_view name) const;
  // Number of strain steps, llround(gamma_max / d_gamma).
  std::int64_t n_steps() const;
  // Whether a snapshot is due at strain step `step` (0 = the prepared state).
  bool snapshot_at(std::int64_t step) const;

  bool operator==(const SceneSpec&) const = default;
};

// Parses and validates a scene. `source_name` names the text in error messages.
SceneSpec parse_scene(std::string_view toml_text, std::string_view source_name = "<scene>");

// As above, after applying `overrides`, each "key=value" with a dotted key (relax.method=fire,
// relax.fire.dt=0.1, record=["stress_ratio","pressure"]), in order, to the TOML document before
// validation, so an overridden value is checked exactly like one in the file. The value is a TOML
// value; string keys also take a bare word (relax.method=fire), and `record` a bare
// comma-separated list (record=pressure,stress_ratio). Unknown keys throw, naming the key.
SceneSpec parse_scene(std::string_view toml_text, const std::vector<std::string>& overrides,
                      std::string_view source_name);

// Reads and parses a scene file; errors name the file.
SceneSpec load_scene(const std::filesystem::path& path);
SceneSpec load_scene(const std::filesystem::path& path, const std::vector<std::string>& overrides);

// Checks a SceneSpec built or changed in code (e.g. after a --seed override) with the same rules
// as parse_scene; throws SceneError.
void validate(const SceneSpec& spec, std::string_view source_name = "<scene>");

// The canonical TOML of a scene: every key, defaults filled in, fixed order, shortest round-trip
// numbers. parse_scene(to_toml(s)) == s for every valid s.
std::string to_toml(const SceneSpec& spec);

using SettingValue = std::variant<bool, std::int64_t, double, std::string>;

// Every scalar setting under its dotted key, in canonical order: relax.method as its name,
// record and output.snapshot_steps as comma-joined strings.
std::vector<std::pair<std::string, SettingValue>> scalar_settings(const SceneSpec& spec);

// Identifier of a run: 32 lowercase hex digits, two independent 64-bit hashes of the canonical
// TOML of the physics-relevant settings (everything except output.*) with `seed` in place of
// spec.seed. The same on every machine and in every program version that keeps the key set.
std::string run_id(const SceneSpec& spec, std::uint64_t seed);

}  // namespace sim::io
