// The run-file schema: dataset names, attribute names and the schema version.
//
// This is the one header that pipeline/ and fits/ may include from sim/: it is the contract
// between the simulator that writes run files and every stage that reads them. It holds names
// only, no HDF5 calls and no physics.
//
// Layout of one run file (H5MD 1.1, see docs/run-files.md):
//   /h5md                         attrs version=[1,1]; groups author{name}, creator{name,version}
//   /parameters                   attrs: schema_version, program_version, git_revision, run_id,
//                                 seed, scene (resolved scene, TOML text), one attribute per scalar
//                                 scene setting under its dotted key (N, dimension, p_tilde,
//                                 relax.method, ...), complete (0 while running, 1 written last)
//   /observables/<name>/step      int64 [T]
//   /observables/<name>/value     float64 or int64 [T] (scalars) or [T][d][d] (stress_tensor)
//   /particles/all/position/{step,value}   value float64 [S][N][d]
//   /particles/all/box/edges/{step,value}  value float64 [S][d][d]: rows are the cell vectors,
//                                 the second row carries the Lees-Edwards offset in x
//   /particles/all/box/shear_strain/{step,value}  value float64 [S]: gamma of each snapshot
//                                 (unwrapped; the offset in edges is wrapped)
//   /particles/all/diameter       float64 [N] (fixed during a run; lengths are scaled via the box)
//   /particles/all/species        int32 [N] (0 small, 1 large)
//   /checkpoint/slot0, /slot1     exact-resume state, see sim/io/run_file.h
#pragma once

#include <array>
#include <string_view>

namespace schema {

inline constexpr int kVersion = 1;

inline constexpr std::string_view kH5md = "/h5md";
inline constexpr std::string_view kParameters = "/parameters";
inline constexpr std::string_view kObservables = "/observables";
inline constexpr std::string_view kParticles = "/particles/all";
inline constexpr std::string_view kCheckpoint = "/checkpoint";

// Attributes of /parameters.
inline constexpr std::string_view kAttrSchemaVersion = "schema_version";
inline constexpr std::string_view kAttrProgramVersion = "program_version";
inline constexpr std::string_view kAttrGitRevision = "git_revision";
inline constexpr std::string_view kAttrRunId = "run_id";
inline constexpr std::string_view kAttrSeed = "seed";
inline constexpr std::string_view kAttrScene = "scene";
inline constexpr std::string_view kAttrComplete = "complete";

// Time series (H5MD "time-dependent data elements") are groups holding these two datasets.
inline constexpr std::string_view kStep = "step";    // int64 [T]
inline constexpr std::string_view kValue = "value";  // [T][...]

// Particle data and snapshot series.
inline constexpr std::string_view kDiameter = "/particles/all/diameter";
inline constexpr std::string_view kSpecies = "/particles/all/species";
inline constexpr std::string_view kBox = "/particles/all/box";  // attrs dimension, boundary
inline constexpr std::string_view kPosition = "/particles/all/position";
inline constexpr std::string_view kBoxEdges = "/particles/all/box/edges";
inline constexpr std::string_view kBoxShearStrain = "/particles/all/box/shear_strain";

// Observable series. Each lives in /observables/<name>/{step,value}.
inline constexpr std::string_view kShearStrain = "shear_strain";            // float64
inline constexpr std::string_view kStressTensor = "stress_tensor";          // float64 [d][d]
inline constexpr std::string_view kPressure = "pressure";                   // float64
inline constexpr std::string_view kPressureTilde = "p_tilde";               // float64
inline constexpr std::string_view kStressRatio = "stress_ratio";            // float64, mu
inline constexpr std::string_view kPotentialEnergy = "potential_energy";    // float64
inline constexpr std::string_view kPackingFraction = "packing_fraction";    // float64
inline constexpr std::string_view kRelaxIterations = "relax_iterations";    // int64
inline constexpr std::string_view kForceEvaluations = "force_evaluations";  // int64
inline constexpr std::string_view kMaxForce = "max_force";                  // float64
inline constexpr std::string_view kContactNumber = "contact_number";        // float64, Z
inline constexpr std::string_view kIsostaticContactNumber = "isostatic_contact_number";  // Z_iso
inline constexpr std::string_view kRattlers = "rattlers";               // int64, N_r
inline constexpr std::string_view kContactsMade = "contacts_made";      // int64
inline constexpr std::string_view kContactsBroken = "contacts_broken";  // int64
// The cost of a state: wall-clock and thread CPU seconds from the start of its strain step (of
// the preparation, for step 0) to the end of its measurement. The only recorded values that are
// not the same bits on every run; runs meant to be compared bit for bit leave them out.
inline constexpr std::string_view kStepSeconds = "step_seconds";         // float64
inline constexpr std::string_view kStepCpuSeconds = "step_cpu_seconds";  // float64

inline constexpr std::array<std::string_view, 17> kAllObservables = {
    kShearStrain,     kStressTensor,           kPressure,        kPressureTilde,    kStressRatio,
    kPotentialEnergy, kPackingFraction,        kRelaxIterations, kForceEvaluations, kMaxForce,
    kContactNumber,   kIsostaticContactNumber, kRattlers,        kContactsMade,     kContactsBroken,
    kStepSeconds,     kStepCpuSeconds};

}  // namespace schema
