#include "app/simulate_one.h"

#include <cstdio>
#include <optional>

#include "app/command.h"
#include "app/progress.h"
#include "common/format.h"
#include "sim/io/h5md_sink.h"
#include "sim/io/run_file.h"
#include "sim/protocol/shear_run.h"

namespace fs = std::filesystem;

namespace app {

namespace {}  // namespace

SimulateOutcome simulate_one(const sim::io::SceneSpec& spec, const fs::path& path,
                             const SimulateOptions& options, const std::atomic<bool>* stop) {
  const std::uint64_t seed = spec.seed;
  const std::string run_id = sim::io::run_identity(spec, seed, options.initial);
  std::optional<sim::io::ResumeState> resume_state;
  std::optional<sim::io::RunFileWriter> writer;
  if (fs::exists(path)) {
    if (options.force) {
      fs::remove(path);
    } else {
      const auto reader = sim::io::RunFileReader::open(path);
      if (reader.header().run_id != run_id) {
        throw UsageError(path.string() + " exists and holds a different run (run id " +
                         reader.header().run_id + ", this scene and seed give " + run_id +
                         "); use another --out or --force");
      }
      if (reader.complete()) {
        if (!options.quiet) {
          std::fprintf(stderr, "%s is already complete; nothing to do\n", path.c_str());
        }
        return {SimulateStatus::kAlreadyComplete, 0.0};
      }
      if (!options.resume) {
        throw UsageError(path.string() +
                         " exists and is not complete: --resume continues it, --force restarts");
      }
      if (reader.checkpoint()) {
        sim::io::Checkpoint checkpoint;
        writer.emplace(sim::io::RunFileWriter::resume(path, &checkpoint));
        resume_state = sim::io::to_resume_state(checkpoint);
        resume_state->diameter = reader.header().diameter;
      } else {
        fs::remove(path);  // killed before its first checkpoint: nothing to keep
      }
    }
  }
  fs::create_directories(path.parent_path());
  if (!writer) {
    writer.emplace(sim::io::RunFileWriter::create(
        path, sim::io::make_run_header(spec, seed, options.initial)));
  }
  sim::io::H5mdSink sink(std::move(*writer));

  ProgressLine line(options.quiet);
  auto progress = [&](const sim::Progress& p) {
    if (p.preparing) {
      line.update(0.0, "preparing N=" + std::to_string(spec.N) +
                           " at p~=" + common::short_number(spec.p_tilde));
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
  const sim::io::RunSummary summary =
      sim::run_scene(spec, seed, sink, resume_state ? &*resume_state : nullptr, progress, stop,
                     resume_state ? nullptr : options.initial);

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
  std::string text = buf;
  if (spec.relax.method == sim::io::RelaxMethod::kNewton) {
    // What Newton's linear algebra did: a run that keeps falling back, or refactorises
    // at most steps, is better off with FIRE.
    text += "; newton: " + std::to_string(summary.newton_steps) + " steps, " +
            std::to_string(summary.factorizations) + " factorisations, " +
            std::to_string(summary.pcg_iterations) + " PCG iterations, " +
            std::to_string(summary.correction_columns) + " correction columns, " +
            std::to_string(summary.fallbacks) + " fallbacks (" +
            std::to_string(summary.lbfgs_fallbacks) + " through L-BFGS)";
  }
  line.finish(text);
  SimulateOutcome out;
  out.seconds = summary.wall_seconds;
  out.status = summary.interrupted            ? SimulateStatus::kInterrupted
               : summary.converged_everywhere ? SimulateStatus::kDone
                                              : SimulateStatus::kFailed;
  return out;
}

}  // namespace app
