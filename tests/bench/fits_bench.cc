// Fit benchmarks on a paper-size study: 8 sizes (2D N = 32..4096) x 200 mu points, three
// observables, 400 runs of 2000 correlated states per size, with corrections to scaling in the
// data (synthetic, fits/synthetic.h; generated once per process, not timed).
//
//   BM_JointFitWithCorrectionsSweep   the target: the joint fit with fitted corrections
//                                     at 4 N_min (32, 64, 128, 256), multistart, and 200
//                                     bootstrap resamples over runs; goal < 10 s on one core
//   BM_JointFit                       one joint fit with corrections (multistart), no bootstrap
//   BM_Replicate                      one bootstrap replicate: rebuild the tables from resampled
//                                     runs and refit the four fits of the sweep
//   BM_DefaultCommand                 fit_group with the CLI's defaults (separate fits, with and
//                                     without corrections, window sweep, 200 resamples)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>

#include "fits/fit_study.h"
#include "fits/synthetic.h"

namespace {

struct PaperStudy {
  fits::RunLayer layer;
  fits::Group group;
};

const PaperStudy& paper_study() {
  static const PaperStudy study = [] {
    fits::SyntheticSpec spec;
    spec.sizes = {32, 64, 128, 256, 512, 1024, 2048, 4096};
    spec.mu_min = 0.0;
    spec.mu_max = 0.199;
    spec.mu_step = 0.001;
    spec.runs_per_size = 400;
    spec.states_per_run = 2000;
    for (auto* c :
         {&spec.truth.f_corrections, &spec.truth.slip_corrections, &spec.truth.ms_corrections}) {
      c->shift = 0.3;
      c->width = 0.5;
      c->amplitude = 0.3;
    }
    PaperStudy s;
    s.layer = fits::generate_run_layer(spec, 11);
    s.group = fits::group_tables(fits::tables_from_layer(s.layer)).at(0);
    return s;
  }();
  return study;
}

fits::StudyOptions sweep_options(int resamples) {
  fits::StudyOptions o;
  o.separate = false;
  o.without_corrections = false;
  o.with_corrections = true;
  o.n_min = {32, 64, 128, 256};
  o.window_sweep.clear();
  o.bootstrap = resamples;
  return o;
}

void BM_JointFitWithCorrectionsSweep(benchmark::State& state) {
  const PaperStudy& study = paper_study();
  std::size_t converged = 0;
  for (auto _ : state) {
    const fits::GroupResult r = fits::fit_group(study.group, &study.layer, sweep_options(200));
    converged = 0;
    for (const fits::FitResult& f : r.fits) converged += f.status == fits::FitStatus::kConverged;
    benchmark::DoNotOptimize(r.fits.data());
  }
  state.counters["fits"] = 4;
  state.counters["converged"] = static_cast<double>(converged);
}
BENCHMARK(BM_JointFitWithCorrectionsSweep)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);

void BM_JointFit(benchmark::State& state) {
  const PaperStudy& study = paper_study();
  fits::StudyOptions o = sweep_options(0);
  o.n_min = {32};
  for (auto _ : state) {
    const fits::GroupResult r = fits::fit_group(study.group, &study.layer, o);
    benchmark::DoNotOptimize(r.fits.data());
  }
}
BENCHMARK(BM_JointFit)->Unit(benchmark::kMillisecond)->Iterations(5);

void BM_Replicate(benchmark::State& state) {
  // 20 replicates per iteration minus the central fits, reported per replicate.
  const PaperStudy& study = paper_study();
  const fits::StudyOptions none = sweep_options(0);
  const fits::StudyOptions twenty = sweep_options(20);
  double central = 0.0;
  {
    const auto start = std::chrono::steady_clock::now();
    fits::fit_group(study.group, &study.layer, none);
    central = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const fits::GroupResult r = fits::fit_group(study.group, &study.layer, twenty);
    benchmark::DoNotOptimize(r.fits.data());
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    state.SetIterationTime(std::max(seconds - central, 0.0) / 20.0);
  }
}
BENCHMARK(BM_Replicate)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_DefaultCommand(benchmark::State& state) {
  const PaperStudy& study = paper_study();
  for (auto _ : state) {
    const fits::GroupResult r = fits::fit_group(study.group, &study.layer, fits::StudyOptions{});
    state.counters["fits"] = static_cast<double>(r.fits.size());
    benchmark::DoNotOptimize(r.fits.data());
  }
}
BENCHMARK(BM_DefaultCommand)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
