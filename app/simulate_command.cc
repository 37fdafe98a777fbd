// `yieldscale simulate`: one run of a scene into one run file.
#include <unistd.h>

#include <atomic>
#include <boost/program_options.hpp>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/command.h"
#include "app/progress.h"
#include "sim/io/h5md_sink.h"
#include "sim/io/run_file.h"
#include "sim/io/scene.h"
#include "sim/protocol/shear_run.h"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace app {

namespace {

std::atomic<bool> g_stop{false};

extern "C" void request_stop(int) { g_stop.store(true); }

constexpr const char* kUsage =
    "usage: yieldscale simulate --scene FILE --out DIR [--seed S] [--set key=value ...]\n"
    "                           [--resume | --force] [--quiet]\n"
    "Prepares one packing at the scene's p~ and shears it quasistatically; writes\n"
    "DIR/d<d>-N<N>-p<p~>-seed<S>.h5 (H5MD). Scene keys are listed in docs/scenes.md; --set\n"
    "overrides any of them with a dotted key (relax.method=damped_verlet). SIGINT/SIGTERM\n"
    "checkpoint and stop; --resume continues from the last checkpoint, bit for bit.";

std::string shortest(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

// The file name of a run: readable parameters plus the seed (the run id is inside the file).
std::string run_file_name(const sim::io::SceneSpec& spec, std::uint64_t seed) {
  char name[128];
  std::snprintf(name, sizeof name, "d%d-N%d-p%s-seed%04llu.h5", spec.dimension, spec.N,
                shortest(spec.p_tilde).c_str(), static_cast<unsigned long long>(seed));
  return name;
}

int simulate_command(const std::vector<std::string>& args) {
  std::string scene_path;
  std::string out_dir;
  std::vector<std::string> overrides;
  po::options_description opts("options");
  opts.add_options()("help,h", "show this help")(
      "scene", po::value<std::string>(&scene_path)->required(), "scene file (TOML)")(
      "out", po::value<std::string>(&out_dir)->required(), "output folder (created if missing)")(
      "seed", po::value<std::uint64_t>(), "random seed (default: the scene's `seed`)")(
      "set", po::value<std::vector<std::string>>(&overrides)->composing(),
      "override a scene key: --set key=value (repeatable)")(
      "resume", "continue a partial run from its last checkpoint (a fresh start if none)")(
      "force", "overwrite an existing run file")("quiet,q", "no progress output");
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(opts).run(), vm);
  if (vm.count("help")) {
    std::cout << kUsage << "\n\n" << opts;
    return 0;
  }
  po::notify(vm);
  const bool resume = vm.count("resume") > 0;
  const bool force = vm.count("force") > 0;
  if (resume && force) throw UsageError("--resume and --force exclude each other");

  sim::io::SceneSpec spec = sim::io::load_scene(scene_path, overrides);
  if (vm.count("seed")) {
    spec.seed = vm["seed"].as<std::uint64_t>();
    sim::io::validate(spec, scene_path);
  }
  const std::uint64_t seed = spec.seed;
  const std::string run_id = sim::io::run_id(spec, seed);

  fs::create_directories(out_dir);
  const fs::path path = fs::path(out_dir) / run_file_name(spec, seed);

  std::optional<sim::io::ResumeState> resume_state;
  std::optional<sim::io::RunFileWriter> writer;
  if (fs::exists(path)) {
    if (force) {
      fs::remove(path);
    } else {
      const auto reader = sim::io::RunFileReader::open(path);
      if (reader.header().run_id != run_id) {
        throw UsageError(path.string() + " exists and holds a different run (run id " +
                         reader.header().run_id + ", this scene and seed give " + run_id +
                         "); use another --out or --force");
      }
      if (reader.complete()) {
        std::fprintf(stderr, "%s is already complete; nothing to do\n", path.c_str());
        std::printf("%s\n", path.c_str());
        return 0;
      }
      if (!resume) {
        throw UsageError(path.string() +
                         " exists and is not complete: --resume continues it, --force restarts");
      }
      sim::io::Checkpoint checkpoint;
      writer.emplace(sim::io::RunFileWriter::resume(path, &checkpoint));
      resume_state = sim::io::to_resume_state(checkpoint);
    }
  }
  if (!writer)
    writer.emplace(sim::io::RunFileWriter::create(path, sim::io::make_run_header(spec, seed)));
  sim::io::H5mdSink sink(std::move(*writer));

  ProgressLine line(vm.count("quiet") > 0);
  auto progress = [&](const sim::Progress& p) {
    if (p.preparing) {
      line.update(0.0,
                  "preparing N=" + std::to_string(spec.N) + " at p~=" + shortest(spec.p_tilde));
      return;
    }
    char buf[200];
    const double rate =
        p.seconds > 0 ? static_cast<double>(p.step - p.first_step) / p.seconds : 0.0;
    std::snprintf(buf, sizeof buf,
                  "step %lld/%lld gamma %.4f mu %+.4f p~ %.5g it/step %.0f %.0f steps/s",
                  static_cast<long long>(p.step), static_cast<long long>(p.n_steps), p.strain,
                  p.stress_ratio, p.p_tilde, p.iterations_per_step, rate);
    const double done =
        static_cast<double>(p.step - p.first_step) / static_cast<double>(p.n_steps - p.first_step);
    line.update(done, buf);
  };
  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  const sim::io::RunSummary summary =
      sim::run_scene(spec, seed, sink, resume_state ? &*resume_state : nullptr, progress, &g_stop);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);

  char buf[400];
  std::snprintf(buf, sizeof buf, "%s: %s at step %lld/%lld, %.1f s, %lld force evaluations%s%s",
                path.c_str(), summary.interrupted ? "interrupted (checkpointed)" : "done",
                static_cast<long long>(summary.steps_done), static_cast<long long>(spec.n_steps()),
                summary.wall_seconds, summary.force_evaluations,
                summary.converged_everywhere ? "" : "; unconverged steps: ",
                summary.converged_everywhere ? ""
                                             : (std::to_string(summary.unconverged_steps) +
                                                ", first " + summary.first_failure)
                                                   .c_str());
  line.finish(buf);
  std::printf("%s\n", path.c_str());
  return summary.interrupted ? 1 : 0;
}

}  // namespace app
