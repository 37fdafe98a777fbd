// Simulator benchmarks: the force kernel (ns per particle per evaluation) and whole strain
// steps (wall time and force evaluations per step) for 2D N=1024 and 3D N=512 at p~ = 0.05 and
// 1e-3, with FIRE, damped Verlet and Newton, with and without contact recording; and FIRE next to
// Newton at the tight tolerance of tests/bench/lammps_compare.sh (force_tol 6.25e-9).
//
// Packings are prepared once per (d, N, p~) and cached for the process; the strain-step
// benchmarks resume the shear protocol from the prepared state, so each iteration is a block of
// real strain steps (affine step, prediction, relaxation at fixed pressure, measurement).
#include <benchmark/benchmark.h>

#include <Eigen/SparseCholesky>
#include <chrono>
#include <cstdio>
#include <map>
#include <tuple>

#include "sim/dynamics/newton.h"
#include "sim/dynamics/system.h"
#include "sim/io/convert.h"
#include "sim/io/event_sink.h"
#include "sim/io/scene.h"
#include "sim/protocol/prepare.h"
#include "sim/protocol/shear_run.h"

namespace {

const char* const kMethods[] = {"fire", "damped_verlet", "newton"};

sim::io::SceneSpec bench_scene(int d, int n, double p_tilde, const std::string& method,
                               bool contacts, std::int64_t steps, double force_tol = 1e-6) {
  char tol[64];
  std::snprintf(tol, sizeof tol, "relax.force_tol=%.17g", force_tol);
  std::vector<std::string> overrides = {"relax.method=" + method,
                                        tol,
                                        "gamma_max=" + std::to_string(steps * 1e-4),
                                        "d_gamma=1e-4",
                                        "output.flush_every=1000000",
                                        "output.snapshot_first=false",
                                        "output.snapshot_last=false"};
  if (contacts) {
    overrides.push_back(
        "record=[\"shear_strain\",\"stress_tensor\",\"pressure\",\"stress_ratio\","
        "\"potential_energy\",\"relax_iterations\",\"force_evaluations\",\"contact_number\","
        "\"isostatic_contact_number\",\"rattlers\",\"contacts_made\",\"contacts_broken\"]");
  }
  const std::string toml = "dimension = " + std::to_string(d) + "\nN = " + std::to_string(n) +
                           "\np_tilde = " + std::to_string(p_tilde) + "\n";
  return sim::io::parse_scene(toml, overrides, "bench");
}

// Prepared state at step 0, cached per (d, N, p~).
const sim::io::ResumeState& prepared(int d, int n, double p_tilde) {
  static std::map<std::tuple<int, int, double>, sim::io::ResumeState> cache;
  auto key = std::make_tuple(d, n, p_tilde);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  auto spec = bench_scene(d, n, p_tilde, "fire", false, 0);
  sim::io::MemorySink sink;
  sim::run_scene(spec, 1, sink);
  return cache.emplace(key, sink.checkpoints.front()).first->second;
}

// The p~ of a benchmark's second argument: 0 for 0.05, 1 for 1e-3.
double p_tilde_arg(const benchmark::State& state) { return state.range(1) == 0 ? 0.05 : 1e-3; }

// A System at the prepared packing of (D, n, p~) (the scene's method does not enter it).
template <int D>
sim::System<D> prepared_system(int n, double p_tilde) {
  const auto& ck = prepared(D, n, p_tilde);
  auto spec = bench_scene(D, n, p_tilde, "fire", false, 0);
  sim::io::Snapshot snap;
  snap.dimension = D;
  snap.box_lengths = ck.box_lengths;
  snap.strain = ck.strain;
  snap.position = ck.position;
  snap.diameter = sim::bidisperse_diameters(n, 1.4);
  return sim::make_system<D>(spec, sim::io::to_configuration<D>(snap));
}

template <int D>
void BM_Forces(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double p_tilde = p_tilde_arg(state);
  auto system = prepared_system<D>(n, p_tilde);
  for (auto _ : state) {
    benchmark::DoNotOptimize(system.evaluate_forces());
  }
  // Printed in seconds with an SI prefix: "15n" is 15 ns per particle per evaluation.
  state.counters["per_particle"] =
      benchmark::Counter(static_cast<double>(n) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// Evaluations with the energy, without and with the touching pairs' signature (as L-BFGS makes
// them). Each iteration makes both, one after the other (in turns first), so that the two are
// timed in the same state of the machine, whose speed changes between processes and within one
// (docs/benchmarks.md): the counters without_sig and with_sig are their mean times, and
// with_sig / without_sig is the signature's cost.
template <int D>
void BM_ForcesEnergy(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double p_tilde = p_tilde_arg(state);
  auto system = prepared_system<D>(n, p_tilde);
  std::uint64_t signature = 0;
  double seconds[2] = {0.0, 0.0};
  bool first = false;  // which of the two comes first, alternately
  for (auto _ : state) {
    double total = 0.0;
    first = !first;
    for (const bool with_signature : {first, !first}) {
      const auto t0 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(
          sim::compute_forces_energy<D>(system.config, system.list, system.contact, system.force,
                                        with_signature ? &signature : nullptr));
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      seconds[with_signature ? 1 : 0] += t;
      total += t;
    }
    state.SetIterationTime(total);
  }
  benchmark::DoNotOptimize(signature);
  const double count = static_cast<double>(state.iterations());
  state.counters["without_sig"] = seconds[0] / count;
  state.counters["with_sig"] = seconds[1] / count;
  state.counters["ratio"] = seconds[1] / seconds[0];
}

// One neighbor-list build (cells, then the sorted pairs) at the prepared packing.
template <int D>
void BM_NeighborBuild(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double p_tilde = p_tilde_arg(state);
  auto system = prepared_system<D>(n, p_tilde);
  for (auto _ : state) {
    system.list.build(system.config);
    benchmark::DoNotOptimize(system.list.interior().data());
  }
  state.counters["pairs"] =
      static_cast<double>(system.list.interior().size() + system.list.boundary().size());
}

// Runs `steps` strain steps from the prepared packing per iteration; counters: time and force
// evaluations per strain step.
void time_strain_steps(benchmark::State& state, const sim::io::SceneSpec& spec,
                       const sim::io::ResumeState& prepared_state, std::int64_t steps_per_run) {
  long long evals = 0;
  for (auto _ : state) {
    sim::io::MemorySink sink;
    auto summary = sim::run_scene(spec, 1, sink, &prepared_state);
    evals += summary.force_evaluations;
  }
  const double steps = static_cast<double>(steps_per_run) * static_cast<double>(state.iterations());
  // Printed in seconds with an SI prefix: "1.2m" is 1.2 ms per strain step.
  state.counters["per_step"] =
      benchmark::Counter(steps, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["evals_per_step"] = static_cast<double>(evals) / steps;
}

template <int D>
void BM_StrainStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double p_tilde = p_tilde_arg(state);
  const std::string method = kMethods[state.range(2)];
  const bool contacts = state.range(3) != 0;
  // The paper's damped dynamics needs 10-100x the force evaluations of FIRE: fewer steps.
  const std::int64_t kSteps = method == "damped_verlet" ? 5 : 20;
  const auto& ck = prepared(D, n, p_tilde);
  auto spec = bench_scene(D, n, p_tilde, method, contacts, kSteps);
  time_strain_steps(state, spec, ck, kSteps);
}

// One Newton step's linear algebra on a prepared packing (range(2)): 0 assembly of H, 1 the
// symbolic analysis (AMD ordering of the particles), 2 the numeric factorisation by particle
// blocks (BlockLdlt, what Newton uses), 3 one solve with it (what PCG uses per iteration), 4 and
// 5 the same factorisation and solve by Eigen's scalar SimplicialLDLT (for reference).
template <int D>
void BM_NewtonAlgebra(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double p_tilde = p_tilde_arg(state);
  const int part = static_cast<int>(state.range(2));
  auto system = prepared_system<D>(n, p_tilde);
  sim::NewtonWorkspace<D> ws;
  ws.hessian.assemble(system.config, system.list, 1.0, 1e-10, true);
  ws.factor.analyze(ws.hessian.lower());
  if (!ws.factor.factorize(ws.hessian.lower())) state.SkipWithError("factorisation failed");
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>> scalar;
  scalar.compute(ws.hessian.lower());
  Eigen::VectorXd b = Eigen::VectorXd::Ones(D * n);
  Eigen::VectorXd x;
  for (auto _ : state) {
    if (part == 0) {
      benchmark::DoNotOptimize(ws.hessian.assemble(system.config, system.list, 1.0, 1e-10, true));
    } else if (part == 1) {
      ws.factor.analyze(ws.hessian.lower());
    } else if (part == 2) {
      benchmark::DoNotOptimize(ws.factor.factorize(ws.hessian.lower()));
    } else if (part == 3) {
      ws.factor.solve(b, x);
      benchmark::DoNotOptimize(x.data());
    } else if (part == 4) {
      scalar.factorize(ws.hessian.lower());
    } else {
      x = scalar.solve(b);
      benchmark::DoNotOptimize(x.data());
    }
  }
  state.counters["dofs"] = static_cast<double>(D * n);
  state.counters["nnz_H_lower"] = static_cast<double>(ws.hessian.lower().nonZeros());
  state.counters["nnz_L"] = static_cast<double>(D * D * ws.factor.block_nonzeros());
}

// FIRE or Newton at force_tol 6.25e-9 (lammps_compare.sh's matched tolerance), from the same
// prepared packing, no contact recording.
template <int D>
void BM_StrainStepMatched(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const double p_tilde = p_tilde_arg(state);
  const std::string method = state.range(2) == 0 ? "fire" : "newton";
  const std::int64_t kSteps = 20;
  const auto& ck = prepared(D, n, p_tilde);
  auto spec = bench_scene(D, n, p_tilde, method, false, kSteps, 6.25e-9);
  time_strain_steps(state, spec, ck, kSteps);
}

void ForceArgs(benchmark::internal::Benchmark* b, int n) {
  b->Args({n, 0})->Args({n, 1})->ArgNames({"N", "p_low"})->Unit(benchmark::kMicrosecond);
}

void StepArgs(benchmark::internal::Benchmark* b, int n) {
  for (int p : {0, 1}) {
    for (int method : {0, 1, 2}) {
      for (int contacts : {0, 1}) b->Args({n, p, method, contacts});
    }
  }
  // method: 0 FIRE, 1 damped Verlet, 2 Newton.
  b->ArgNames({"N", "p_low", "method", "contacts"})->Unit(benchmark::kMillisecond);
}

void MatchedArgs(benchmark::internal::Benchmark* b, int n) {
  for (int p : {0, 1}) {
    for (int method : {0, 1}) b->Args({n, p, method});
  }
  // newton: 0 FIRE, 1 Newton.
  b->ArgNames({"N", "p_low", "newton"})->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_Forces<2>)->Apply([](auto* b) { ForceArgs(b, 1024); });
BENCHMARK(BM_Forces<3>)->Apply([](auto* b) { ForceArgs(b, 512); });
BENCHMARK(BM_ForcesEnergy<2>)->Apply([](auto* b) { ForceArgs(b, 1024); }) -> UseManualTime();
BENCHMARK(BM_ForcesEnergy<3>)->Apply([](auto* b) { ForceArgs(b, 512); }) -> UseManualTime();
BENCHMARK(BM_NeighborBuild<2>)->Apply([](auto* b) { ForceArgs(b, 1024); });
BENCHMARK(BM_NeighborBuild<3>)->Apply([](auto* b) { ForceArgs(b, 512); });
BENCHMARK(BM_StrainStep<2>)->Apply([](auto* b) { StepArgs(b, 1024); }) -> Iterations(3);
BENCHMARK(BM_StrainStep<3>)->Apply([](auto* b) { StepArgs(b, 512); }) -> Iterations(3);
BENCHMARK(BM_NewtonAlgebra<2>)
    ->ArgsProduct({{1024}, {0, 1}, {0, 1, 2, 3, 4, 5}})
    ->ArgNames({"N", "p_low", "part"})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NewtonAlgebra<3>)
    ->ArgsProduct({{512}, {0, 1}, {0, 1, 2, 3, 4, 5}})
    ->ArgNames({"N", "p_low", "part"})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StrainStepMatched<2>)->Apply([](auto* b) { MatchedArgs(b, 1024); }) -> Iterations(3);
BENCHMARK(BM_StrainStepMatched<3>)->Apply([](auto* b) { MatchedArgs(b, 512); }) -> Iterations(3);

}  // namespace

BENCHMARK_MAIN();
