// Pipeline benchmarks: throughput of `yieldscale analyze` on the paper's run length.
//
//   BM_Accumulators/<grid points>   all per-run accumulators (F, gamma_ms, gamma_slip, slips) on
//                                   in-memory series of 30,001 states: states/s and MB/s of the
//                                   columns read (gamma, mu, energy: 24 bytes per state)
//   BM_AccumulatorsWithContacts/200 the same plus Delta Z / Z_iso and contact changes (48 B)
//   BM_ReadRuns/<threads>           RunReader alone over the archive (HDF5 reading and
//                                   decompression, validation) on threads of one process:
//                                   states/s and MB/s of file
//   BM_EndToEnd/<jobs>              analyze() over the archive without the cache, with <jobs>
//                                   worker processes: reading, accumulators, aggregation and
//                                   all outputs
//
// The archive: 400 runs x 30,001 states (2D, N = 256, d_gamma = 1e-4, contacts recorded, HDF5
// chunks of 500 rows), written once by the simulator's run-file writer from synthetic series
// (pipeline/synthetic_series.h) into $YS_BENCH_ARCHIVE (default
// /tmp/yieldscale-bench-archive), and reused while its marker file is present.
#include <benchmark/benchmark.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "pipeline/archive.h"
#include "pipeline/run_analysis.h"
#include "pipeline/run_reader.h"
#include "pipeline/synthetic_series.h"
#include "tests/pipeline/run_file_fixtures.h"

namespace {

namespace fs = std::filesystem;

constexpr int kArchiveRuns = 400;
constexpr std::int64_t kStates = 30001;
constexpr int kMemoryRuns = 16;

fs::path archive_dir() {
  const char* dir = std::getenv("YS_BENCH_ARCHIVE");
  return dir != nullptr ? fs::path(dir) : fs::path("/tmp/yieldscale-bench-archive");
}

pipeline::testing::FixtureRun archive_run(int index) {
  pipeline::testing::FixtureRun run;
  run.N = 256;
  run.d_gamma = 1e-4;
  run.flush_every = 500;
  run.seed = static_cast<std::uint64_t>(index + 1);
  return run;
}

// Writes the archive unless it is complete; returns its folder.
const fs::path& archive() {
  static const fs::path dir = [] {
    const fs::path d = archive_dir();
    const fs::path marker = d / "ARCHIVE_COMPLETE";
    if (fs::exists(marker)) return d;
    fs::create_directories(d / "runs");
    std::fprintf(stderr, "writing the benchmark archive (%d runs x %lld states) to %s\n",
                 kArchiveRuns, static_cast<long long>(kStates), d.c_str());
    for (int r = 0; r < kArchiveRuns; ++r) {
      const auto run = archive_run(r);
      const fs::path path = d / "runs" / ("run" + std::to_string(r) + ".h5");
      fs::remove(path);
      pipeline::testing::write_run_file(path, run, pipeline::testing::fixture_series(run, kStates));
    }
    std::ofstream(marker) << kArchiveRuns << " runs\n";
    return d;
  }();
  return dir;
}

std::uintmax_t archive_bytes() {
  std::uintmax_t bytes = 0;
  for (const auto& e : fs::directory_iterator(archive() / "runs")) bytes += e.file_size();
  return bytes;
}

const std::vector<pipeline::SyntheticSeries>& memory_series() {
  static const std::vector<pipeline::SyntheticSeries> series = [] {
    std::vector<pipeline::SyntheticSeries> all;
    for (int r = 0; r < kMemoryRuns; ++r) {
      pipeline::SyntheticSeriesSpec spec;
      spec.n_states = kStates;
      spec.N = 256;
      spec.seed = static_cast<std::uint64_t>(r + 1);
      all.push_back(pipeline::make_synthetic_series(spec));
    }
    return all;
  }();
  return series;
}

void accumulate_runs(benchmark::State& state, bool contacts) {
  const auto points = static_cast<double>(state.range(0));
  const pipeline::MuGrid grid =
      pipeline::MuGrid::range(0.0, 0.2, 0.2 / std::max(points - 1.0, 1.0));
  const auto& all = memory_series();
  std::vector<std::vector<double>> changed(all.size());
  for (std::size_t r = 0; r < all.size(); ++r) {
    for (std::size_t i = 0; i < all[r].mu.size(); ++i) {
      changed[r].push_back(
          static_cast<double>(all[r].contacts_made[i] + all[r].contacts_broken[i]));
    }
  }
  pipeline::RunAnalysisSettings settings;
  std::int64_t states = 0;
  constexpr std::size_t kBlock = 8192;  // the reader's default block
  for (auto _ : state) {
    for (std::size_t r = 0; r < all.size(); ++r) {
      const pipeline::SyntheticSeries& s = all[r];
      pipeline::RunAnalysis analysis(grid, settings);
      for (std::size_t start = 0; start < s.mu.size(); start += kBlock) {
        const std::size_t n = std::min(kBlock, s.mu.size() - start);
        pipeline::StateBlock block;
        block.first = static_cast<std::int64_t>(start);
        block.gamma = {s.gamma.data() + start, n};
        block.mu = {s.mu.data() + start, n};
        block.energy = {s.energy.data() + start, n};
        if (contacts) {
          block.z = {s.z.data() + start, n};
          block.z_iso = {s.z_iso.data() + start, n};
          block.contacts_changed = {changed[r].data() + start, n};
        }
        analysis.accumulate(block);
      }
      benchmark::DoNotOptimize(analysis.reduce());
      states += static_cast<std::int64_t>(s.mu.size());
    }
  }
  state.SetItemsProcessed(states);
  state.SetBytesProcessed(states * (contacts ? 48 : 24));
  state.counters["grid_points"] = static_cast<double>(grid.size());
}

void BM_Accumulators(benchmark::State& state) { accumulate_runs(state, false); }
BENCHMARK(BM_Accumulators)->Arg(2)->Arg(20)->Arg(200)->Arg(2000)->Unit(benchmark::kMillisecond);

void BM_AccumulatorsWithContacts(benchmark::State& state) { accumulate_runs(state, true); }
BENCHMARK(BM_AccumulatorsWithContacts)->Arg(200)->Unit(benchmark::kMillisecond);

void BM_ReadRuns(benchmark::State& state) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(archive() / "runs")) files.push_back(e.path());
  const auto threads = static_cast<unsigned>(state.range(0));
  std::int64_t states = 0;
  for (auto _ : state) {
    std::atomic<std::size_t> next{0};
    std::atomic<std::int64_t> read{0};
    const auto work = [&] {
      for (std::size_t i = next++; i < files.size(); i = next++) {
        pipeline::RunReader reader = pipeline::RunReader::open(files[i]);
        pipeline::StateBlock block;
        while (reader.next(block)) read += static_cast<std::int64_t>(block.size());
      }
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    states += read.load();
  }
  state.SetItemsProcessed(states);
  state.SetBytesProcessed(static_cast<std::int64_t>(archive_bytes()) *
                          static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_ReadRuns)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1)
    ->Repetitions(3);

void BM_EndToEnd(benchmark::State& state) {
  pipeline::AnalyzeRequest request;
  request.inputs = {(archive() / "runs").string()};
  request.out_dir = archive() / ("out-" + std::to_string(state.range(0)));
  request.jobs = static_cast<unsigned>(state.range(0));
  request.use_cache = false;
  std::int64_t states = 0;
  for (auto _ : state) {
    const pipeline::AnalyzeReport report = pipeline::analyze(request);
    if (report.exit_code != 0 || report.runs.size() != kArchiveRuns) {
      state.SkipWithError(report.failure.c_str());
      return;
    }
    states += report.states_read;
  }
  state.SetItemsProcessed(states);
  state.SetBytesProcessed(static_cast<std::int64_t>(archive_bytes()) *
                          static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_EndToEnd)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1)
    ->Repetitions(3);

}  // namespace

BENCHMARK_MAIN();
