// `yieldscale simulate`: one run of a scene into one run file, or the runs of a study manifest
// assigned to this process (by index, by shard, or by claiming whatever is free).
#include <unistd.h>

#include <atomic>
#include <boost/program_options.hpp>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/command.h"
#include "app/progress.h"
#include "app/simulate_one.h"
#include "app/snapshot_source.h"
#include "common/format.h"
#include "sim/io/run_file.h"
#include "sim/io/scene.h"
#include "study/workspace.h"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace app {

namespace {

std::atomic<bool> g_stop{false};

extern "C" void request_stop(int) { g_stop.store(true); }

constexpr const char* kUsage =
    "usage: yieldscale simulate --scene FILE --out DIR [--seed S] [--set key=value ...]\n"
    "                           [--resume | --force] [--quiet]\n"
    "       yieldscale simulate --manifest FILE (--index I | --shard I --shards K | --claim)\n"
    "Prepares one packing at the scene's p~ and shears it quasistatically; writes\n"
    "DIR/d<d>-N<N>-p<p~>-seed<S>.h5 (H5MD). Scene keys are listed in docs/scenes.md; --set\n"
    "overrides any of them with a dotted key (relax.method=damped_verlet). SIGINT/SIGTERM\n"
    "checkpoint and stop; --resume continues from the last checkpoint, bit for bit.\n"
    "--from FILE shears a given configuration instead of a prepared one (pass it again with\n"
    "--resume: the run's identity includes the configuration).\n"
    "With --manifest (a study workspace's manifest.tsv), runs study runs: one (--index), every\n"
    "run with index = I mod K (--shard/--shards, what a Slurm array task or MPI rank calls), or\n"
    "every run not claimed by another process (--claim). Complete runs are skipped, partial\n"
    "ones resumed; a run is claimed (flock) before it is touched.";

// Runs manifest entries; prints "done <index>" (or "skip"/"busy") per entry on stdout.
int run_manifest(const fs::path& manifest, const std::vector<study::ManifestEntry>& entries,
                 bool quiet) {
  const fs::path workspace = manifest.parent_path();
  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  int failures = 0;
  for (const auto& e : entries) {
    if (g_stop.load()) break;
    const fs::path run_file = workspace / e.run_file;
    auto claim = study::RunClaim::try_claim(run_file);
    if (!claim) {
      std::printf("busy %zu\n", e.index);
      std::fflush(stdout);
      continue;
    }
    sim::io::SceneSpec spec = sim::io::load_scene(workspace / e.scene_file);
    spec.seed = e.seed;
    if (sim::io::run_id(spec, e.seed) != e.run_id) {
      throw UsageError(manifest.string() + ": run " + std::to_string(e.index) + " has run id " +
                       e.run_id + " but its scene and seed give " + sim::io::run_id(spec, e.seed) +
                       " (scene file changed?)");
    }
    SimulateOptions options;
    options.resume = true;
    options.quiet = quiet;
    const SimulateOutcome outcome = simulate_one(spec, run_file, options, &g_stop);
    if (outcome.status == SimulateStatus::kInterrupted) break;
    if (outcome.status == SimulateStatus::kFailed) ++failures;
    std::printf("%s %zu %.3f\n",
                outcome.status == SimulateStatus::kAlreadyComplete ? "skip" : "done", e.index,
                outcome.seconds);
    std::fflush(stdout);
  }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (g_stop.load()) return 1;
  return failures > 0 ? 1 : 0;
}

}  // namespace

std::string run_file_name(const sim::io::SceneSpec& spec, std::uint64_t seed) {
  char name[128];
  std::snprintf(name, sizeof name, "d%d-N%d-p%s-seed%04llu.h5", spec.dimension, spec.N,
                common::short_number(spec.p_tilde).c_str(), static_cast<unsigned long long>(seed));
  return name;
}

int simulate_command(const std::vector<std::string>& args) {
  std::string scene_path;
  std::string out_dir;
  std::string manifest;
  std::vector<std::string> overrides;
  po::options_description opts("options");
  opts.add_options()("help,h", "show this help")("scene", po::value<std::string>(&scene_path),
                                                 "scene file (TOML)")(
      "out", po::value<std::string>(&out_dir), "output folder (created if missing)")(
      "seed", po::value<std::uint64_t>(), "random seed (default: the scene's `seed`)")(
      "set", po::value<std::vector<std::string>>(&overrides)->composing(),
      "override a scene key: --set key=value (repeatable)")(
      "resume", "continue a partial run from its last checkpoint (a fresh start if none)")(
      "force", "overwrite an existing run file")("quiet,q", "no progress output")(
      "manifest", po::value<std::string>(&manifest), "a study manifest (manifest.tsv)")(
      "index", po::value<std::size_t>(), "with --manifest: run this entry")(
      "shard", po::value<std::size_t>(),
      "with --manifest: run entries with index = shard mod shards")(
      "shards", po::value<std::size_t>(), "with --shard: number of shards")(
      "claim", "with --manifest: run every entry no other process has claimed")(
      "from", po::value<std::string>(),
      "start the shear from this configuration (run file, LAMMPS data or extended XYZ): no "
      "preparation; N, dimension and diameters come from the file, the pressure target from the "
      "scene")("from-step", po::value<std::int64_t>(),
               "with --from a run file: the snapshot step (default: the last)")(
      "dim", po::value<int>(), "with --from a LAMMPS data file of ambiguous dimension: 2 or 3");
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(opts).run(), vm);
  if (vm.count("help")) {
    std::cout << kUsage << "\n\n" << opts;
    return 0;
  }
  po::notify(vm);
  const bool quiet = vm.count("quiet") > 0;

  if (!manifest.empty()) {
    if (!scene_path.empty() || !out_dir.empty() || !overrides.empty()) {
      throw UsageError(
          "--manifest takes its scenes and paths from the manifest: drop --scene, "
          "--out and --set");
    }
    const auto entries = study::read_manifest(manifest);
    const int modes = static_cast<int>(vm.count("index") + vm.count("shard") + vm.count("claim"));
    if (modes != 1) throw UsageError("--manifest needs one of --index, --shard or --claim");
    if (vm.count("index")) {
      const std::size_t i = vm["index"].as<std::size_t>();
      if (i >= entries.size()) {
        throw UsageError("--index " + std::to_string(i) + " is out of range: the manifest has " +
                         std::to_string(entries.size()) + " runs");
      }
      return run_manifest(manifest, {entries[i]}, quiet);
    }
    if (vm.count("shard")) {
      if (!vm.count("shards")) throw UsageError("--shard needs --shards");
      const std::size_t shard = vm["shard"].as<std::size_t>();
      const std::size_t shards = vm["shards"].as<std::size_t>();
      if (shards == 0 || shard >= shards) {
        throw UsageError("--shard must lie in [0, --shards)");
      }
      return run_manifest(manifest, study::shard_of(entries, shard, shards), quiet);
    }
    return run_manifest(manifest, entries, quiet);
  }

  if (scene_path.empty()) throw UsageError("--scene is required (or --manifest)");
  if (out_dir.empty()) throw UsageError("--out is required");
  SimulateOptions options;
  options.resume = vm.count("resume") > 0;
  options.force = vm.count("force") > 0;
  options.quiet = quiet;
  if (options.resume && options.force) {
    throw UsageError("--resume and --force exclude each other");
  }
  sim::io::SceneSpec spec = sim::io::load_scene(scene_path, overrides);
  if (vm.count("seed")) spec.seed = vm["seed"].as<std::uint64_t>();
  std::optional<LoadedSnapshot> initial;
  if (vm.count("from")) {
    std::optional<std::int64_t> step;
    std::optional<int> dim;
    if (vm.count("from-step")) step = vm["from-step"].as<std::int64_t>();
    if (vm.count("dim")) dim = vm["dim"].as<int>();
    initial = load_snapshot(vm["from"].as<std::string>(), step, dim);
    spec.N = static_cast<int>(initial->snapshot.size());
    spec.dimension = initial->snapshot.dimension;
    options.initial = &initial->snapshot;
  } else if (vm.count("from-step") || vm.count("dim")) {
    throw UsageError("--from-step and --dim go with --from");
  }
  sim::io::validate(spec, scene_path);
  fs::create_directories(out_dir);
  const fs::path path = fs::path(out_dir) / run_file_name(spec, spec.seed);
  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  const SimulateOutcome outcome = simulate_one(spec, path, options, &g_stop);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  std::printf("%s\n", path.c_str());
  return outcome.status == SimulateStatus::kInterrupted || outcome.status == SimulateStatus::kFailed
             ? 1
             : 0;
}

}  // namespace app
