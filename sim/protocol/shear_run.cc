#include "sim/protocol/shear_run.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "sim/io/convert.h"
#include "sim/io/trajectory_schema.h"
#include "sim/observe/contacts.h"
#include "sim/observe/mechanics.h"
#include "sim/protocol/prepare.h"

namespace sim {

std::vector<SeriesColumn> series_layout(const io::SceneSpec& spec) {
  std::vector<SeriesColumn> columns;
  const auto d = static_cast<std::size_t>(spec.dimension);
  for (const auto& name : spec.record) {
    SeriesColumn c;
    c.name = name;
    c.integer = name == schema::kRelaxIterations || name == schema::kForceEvaluations ||
                name == schema::kRattlers || name == schema::kContactsMade ||
                name == schema::kContactsBroken;
    if (name == schema::kStressTensor) c.shape = {d, d};
    columns.push_back(std::move(c));
  }
  return columns;
}

std::size_t predictor_state_size(const io::SceneSpec& spec) {
  return 4 + static_cast<std::size_t>(spec.N) * static_cast<std::size_t>(spec.dimension);
}

namespace {

// Everything measured at the end of one strain step; the row is assembled from it.
template <int D>
struct StepMeasurement {
  Mechanics<D> mechanics;
  PressureRelaxResult relax;
  ContactStats contacts;
  ContactChanges changes;
  double seconds = 0.0;      // wall clock, from the start of the step
  double cpu_seconds = 0.0;  // this thread's CPU time, from the start of the step
};

// Wall and thread CPU clocks, read together at the start of a step.
struct StepClock {
  std::chrono::steady_clock::time_point wall;
  double cpu = 0.0;

  static double thread_cpu() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  }
  static StepClock now() { return {std::chrono::steady_clock::now(), thread_cpu()}; }
  template <int D>
  void stop(StepMeasurement<D>& m) const {
    m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall).count();
    m.cpu_seconds = thread_cpu() - cpu;
  }
};

template <int D>
void append_row(const std::vector<SeriesColumn>& layout, const StepMeasurement<D>& m, double strain,
                std::vector<double>& row) {
  row.clear();
  for (const auto& c : layout) {
    const std::string& n = c.name;
    if (n == schema::kShearStrain) {
      row.push_back(strain);
    } else if (n == schema::kStressTensor) {
      for (int a = 0; a < D; ++a) {
        for (int b = 0; b < D; ++b) row.push_back(m.mechanics.stress(a, b));
      }
    } else if (n == schema::kPressure) {
      row.push_back(m.mechanics.pressure);
    } else if (n == schema::kPressureTilde) {
      row.push_back(m.mechanics.p_tilde);
    } else if (n == schema::kStressRatio) {
      row.push_back(m.mechanics.stress_ratio);
    } else if (n == schema::kPotentialEnergy) {
      row.push_back(m.mechanics.energy);
    } else if (n == schema::kPackingFraction) {
      row.push_back(m.mechanics.packing_fraction);
    } else if (n == schema::kRelaxIterations) {
      row.push_back(static_cast<double>(m.relax.iterations));
    } else if (n == schema::kForceEvaluations) {
      row.push_back(static_cast<double>(m.relax.force_evaluations));
    } else if (n == schema::kMaxForce) {
      row.push_back(m.relax.max_force);
    } else if (n == schema::kContactNumber) {
      row.push_back(m.contacts.contact_number);
    } else if (n == schema::kIsostaticContactNumber) {
      row.push_back(m.contacts.isostatic_contact_number);
    } else if (n == schema::kRattlers) {
      row.push_back(static_cast<double>(m.contacts.rattlers));
    } else if (n == schema::kContactsMade) {
      row.push_back(static_cast<double>(m.changes.made));
    } else if (n == schema::kContactsBroken) {
      row.push_back(static_cast<double>(m.changes.broken));
    } else if (n == schema::kStepSeconds) {
      row.push_back(m.seconds);
    } else if (n == schema::kStepCpuSeconds) {
      row.push_back(m.cpu_seconds);
    } else {
      throw std::logic_error("series_layout: no measurement for observable " + n);
    }
  }
}

// The predictor: between plastic events the non-affine response to a strain step is nearly
// linear (NUMERICS.md), so each step starts from the affine step plus the previous step's
// non-affine displacement and box scale. After a stress drop the extrapolation is switched off
// for one step (the rearrangement does not repeat).
template <int D>
struct Predictor {
  bool active = false;
  double scale = 1.0;
  double last_stress_ratio = 0.0;
  double base_strain = 0.0;  // box strain of the initial state (non-zero with --from)
  std::vector<Vec<D>> displacement;

  static constexpr std::size_t kHeader = 4;
  std::vector<double> save() const {
    std::vector<double> e{active ? 1.0 : 0.0, scale, last_stress_ratio, base_strain};
    for (const auto& u : displacement) {
      for (int a = 0; a < D; ++a) e.push_back(u[a]);
    }
    return e;
  }
  void load(const std::vector<double>& e, int n) {
    displacement.assign(n, Vec<D>::Zero());
    if (e.empty()) return;
    if (e.size() != kHeader + static_cast<std::size_t>(n) * D) {
      throw std::runtime_error("checkpoint: predictor state has the wrong size");
    }
    active = e[0] != 0.0;
    scale = e[1];
    last_stress_ratio = e[2];
    base_strain = e[3];
    for (int i = 0; i < n; ++i) {
      for (int a = 0; a < D; ++a) displacement[i][a] = e[kHeader + i * D + a];
    }
  }
};

template <int D>
Configuration<D> configuration_from(const io::SceneSpec& spec, const io::ResumeState& state) {
  Configuration<D> c;
  c.diameter = state.diameter.empty() ? bidisperse_diameters(spec.N, spec.particles.size_ratio)
                                      : state.diameter;
  if (c.diameter.size() != static_cast<std::size_t>(spec.N) ||
      state.position.size() != static_cast<std::size_t>(spec.N) * D ||
      state.box_lengths.size() != static_cast<std::size_t>(D)) {
    throw std::runtime_error("checkpoint does not match the scene (N or dimension)");
  }
  Vec<D> lengths;
  for (int a = 0; a < D; ++a) lengths[a] = state.box_lengths[a];
  c.box = LeesEdwardsBox<D>(lengths, state.strain);
  c.position.resize(spec.N);
  for (int i = 0; i < spec.N; ++i) {
    for (int a = 0; a < D; ++a) c.position[i][a] = state.position[i * D + a];
  }
  return c;
}

template <int D>
io::ResumeState resume_state(const Configuration<D>& c, std::int64_t step,
                             const Predictor<D>& predictor) {
  io::ResumeState s;
  s.step = step;
  s.strain = c.box.strain();
  for (int a = 0; a < D; ++a) s.box_lengths.push_back(c.box.length(a));
  s.position.reserve(c.position.size() * D);
  for (const auto& x : c.position) {
    for (int a = 0; a < D; ++a) s.position.push_back(x[a]);
  }
  s.extra = predictor.save();
  return s;
}

}  // namespace

template <int D>
io::RunSummary run_scene(const io::SceneSpec& spec, std::uint64_t seed, io::EventSink& sink,
                         const io::ResumeState* resume, const ProgressCallback& progress,
                         const std::atomic<bool>* stop, const io::Snapshot* initial) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  io::RunSummary summary;
  const std::vector<SeriesColumn> layout = series_layout(spec);
  const bool want_stats = spec.records(schema::kContactNumber) ||
                          spec.records(schema::kIsostaticContactNumber) ||
                          spec.records(schema::kRattlers);
  const bool want_changes =
      spec.records(schema::kContactsMade) || spec.records(schema::kContactsBroken);
  const double p_target = spec.particles.stiffness * spec.p_tilde;
  const double min_overlap = spec.contacts.min_overlap * spec.p_tilde;
  const RelaxSettings settings = relax_settings(spec);
  const std::int64_t n_steps = spec.n_steps();

  auto note_failure = [&](std::int64_t step, const PressureRelaxResult& r) {
    if (r.converged) return;
    summary.converged_everywhere = false;
    ++summary.unconverged_steps;
    if (summary.first_failure.empty()) {
      summary.first_failure = "step " + std::to_string(step) + ": " + r.reason;
    }
  };

  Predictor<D> predictor;
  std::int64_t start_step = 0;
  std::optional<System<D>> system_holder;
  std::vector<double> row;
  std::vector<std::uint64_t> previous_contacts;

  auto measure = [&](System<D>& sys, const PairSums<D>& sums, const PressureRelaxResult& r) {
    StepMeasurement<D> m;
    m.mechanics = measure_mechanics(sys.config, sums, spec.particles.stiffness);
    m.relax = r;
    if (want_stats || want_changes) {
      auto keys = contact_keys(sys.config, sys.list, min_overlap);
      if (want_stats) m.contacts = contact_statistics(spec.N, D, keys);
      if (want_changes) {
        m.changes = contact_changes(previous_contacts, keys);
        previous_contacts = std::move(keys);
      }
    }
    return m;
  };

  if (resume) {
    system_holder.emplace(make_system(spec, configuration_from<D>(spec, *resume)));
    predictor.load(resume->extra, spec.N);
    start_step = resume->step;
    if (want_changes)
      previous_contacts = contact_keys(system_holder->config, system_holder->list, min_overlap);
  } else {
    if (initial) {
      Configuration<D> c = io::to_configuration<D>(*initial);
      if (c.size() != spec.N) {
        throw std::invalid_argument("initial configuration has " + std::to_string(c.size()) +
                                    " particles, the scene N = " + std::to_string(spec.N));
      }
      predictor.base_strain = c.box.strain();
      system_holder.emplace(make_system(spec, std::move(c)));
    } else {
      system_holder.emplace(make_system(spec, random_placement<D>(spec.N, spec.particles.size_ratio,
                                                                  spec.prepare.phi_start, seed)));
    }
    predictor.displacement.assign(spec.N, Vec<D>::Zero());
    if (progress) {
      Progress p;
      p.preparing = true;
      p.n_steps = n_steps;
      progress(p);
    }
    System<D>& sys = *system_holder;
    const StepClock clock0 = StepClock::now();
    PressureRelaxResult r = prepare(sys, spec);
    note_failure(0, r);
    PairSums<D> sums = sys.evaluate_sums();
    StepMeasurement<D> m = measure(sys, sums, r);
    m.changes = {};
    clock0.stop(m);
    predictor.last_stress_ratio = m.mechanics.stress_ratio;
    append_row(layout, m, 0.0, row);
    sink.on_step(0, row);
    if (spec.snapshot_at(0)) sink.on_snapshot(io::to_snapshot(sys.config, 0));
    sink.on_checkpoint(resume_state(sys.config, 0, predictor));
  }
  System<D>& sys = *system_holder;

  std::vector<Vec<D>> affine_positions;
  // Newton's factorisation is kept from strain step to strain step (as the preconditioner of the
  // next steps) and forgotten after every checkpoint, so that a run resumed from a checkpoint
  // takes the same path as the uninterrupted run.
  NewtonWorkspace<D> newton_workspace;
  // What the summary totals, at the end or at a stop.
  const auto add_totals = [&]() {
    summary.force_evaluations = sys.force_evaluations;
    summary.wall_seconds = std::chrono::duration<double>(clock::now() - t0).count();
    summary.newton_steps = newton_workspace.newton_steps;
    summary.factorizations = newton_workspace.factorizations;
    summary.pcg_iterations = newton_workspace.pcg_iterations;
    summary.correction_columns = newton_workspace.correction_columns;
    summary.fallbacks = newton_workspace.fallbacks;
    summary.lbfgs_fallbacks = newton_workspace.lbfgs_relaxations;
  };
  std::int64_t last_checkpoint = start_step;
  long long iterations_since_report = 0;
  std::int64_t steps_since_report = 0;
  const auto shear_start = clock::now();
  for (std::int64_t step = start_step + 1; step <= n_steps; ++step) {
    const StepClock step_clock = StepClock::now();
    const double old_strain = sys.config.box.strain();
    const double applied_strain = static_cast<double>(step) * spec.d_gamma;
    const double new_strain = predictor.base_strain + applied_strain;
    sys.config.shear_affine(new_strain - old_strain, new_strain);
    double moved = 0.0;
    if (spec.relax.extrapolate) {
      affine_positions = sys.config.position;
      if (predictor.active) {
        for (int i = 0; i < spec.N; ++i) {
          sys.config.position[i] += predictor.displacement[i];
          moved = std::max(moved, predictor.displacement[i].squaredNorm());
        }
        moved = std::sqrt(moved);
        sys.config.scale(predictor.scale);
      }
    }
    sys.note_moved(moved);

    PairSums<D> sums;
    PressureRelaxResult r = relax_at_pressure(sys, p_target, settings, &sums, &newton_workspace);
    note_failure(step, r);
    StepMeasurement<D> m = measure(sys, sums, r);

    if (spec.relax.extrapolate) {
      const double total_scale = (predictor.active ? predictor.scale : 1.0) * r.scale;
      for (int i = 0; i < spec.N; ++i) {
        predictor.displacement[i] = sys.config.box.minimum_image(sys.config.position[i] -
                                                                 total_scale * affine_positions[i]);
      }
      predictor.scale = total_scale;
      // After a stress drop (a plastic event) the displacement is no guide to the next step.
      predictor.active = m.mechanics.stress_ratio >= predictor.last_stress_ratio && r.converged;
    }
    predictor.last_stress_ratio = m.mechanics.stress_ratio;

    step_clock.stop(m);
    append_row(layout, m, applied_strain, row);
    sink.on_step(step, row);
    if (spec.snapshot_at(step)) sink.on_snapshot(io::to_snapshot(sys.config, step));
    if (step % kWrapInterval == 0) {
      sys.config.wrap_all();
      sys.list.build(sys.config);
    }
    const bool stopping = stop != nullptr && stop->load();
    // Rows 0..step are in the file: checkpoint when they fill whole chunks of flush_every.
    const bool regular = (step + 1) % spec.output.flush_every == 0 || step == n_steps;
    // Newton keeps a factorisation from step to step, reset at the regular checkpoints only. A
    // checkpoint at the step a stop request arrives would resume with a fresh one, off the
    // uninterrupted path; so a stopped Newton run keeps its last regular checkpoint, and the
    // resumed run redoes the steps since (at most flush_every - 1), bit for bit.
    const bool stop_checkpoint = stopping && settings.method != RelaxMethod::kNewton;
    if (regular || stop_checkpoint) {
      sink.on_checkpoint(resume_state(sys.config, step, predictor));
      newton_workspace.reset();
      last_checkpoint = step;
    }
    if (stopping && step < n_steps) {
      summary.steps_done = last_checkpoint;  // what a resume continues from
      summary.interrupted = true;
      add_totals();
      return summary;
    }

    iterations_since_report += r.iterations;
    ++steps_since_report;
    if (progress && spec.output.progress_every > 0 &&
        (step % spec.output.progress_every == 0 || step == n_steps)) {
      Progress p;
      p.step = step;
      p.n_steps = n_steps;
      p.first_step = start_step;
      p.strain = applied_strain;
      p.stress_ratio = m.mechanics.stress_ratio;
      p.p_tilde = m.mechanics.p_tilde;
      p.iterations_per_step =
          static_cast<double>(iterations_since_report) / static_cast<double>(steps_since_report);
      p.seconds = std::chrono::duration<double>(clock::now() - shear_start).count();
      progress(p);
      iterations_since_report = 0;
      steps_since_report = 0;
    }
  }
  summary.steps_done = n_steps;
  add_totals();
  sink.on_finish(summary);
  return summary;
}

template io::RunSummary run_scene<2>(const io::SceneSpec&, std::uint64_t, io::EventSink&,
                                     const io::ResumeState*, const ProgressCallback&,
                                     const std::atomic<bool>*, const io::Snapshot*);
template io::RunSummary run_scene<3>(const io::SceneSpec&, std::uint64_t, io::EventSink&,
                                     const io::ResumeState*, const ProgressCallback&,
                                     const std::atomic<bool>*, const io::Snapshot*);

io::RunSummary run_scene(const io::SceneSpec& spec, std::uint64_t seed, io::EventSink& sink,
                         const io::ResumeState* resume, const ProgressCallback& progress,
                         const std::atomic<bool>* stop, const io::Snapshot* initial) {
  if (spec.dimension == 2) return run_scene<2>(spec, seed, sink, resume, progress, stop, initial);
  if (spec.dimension == 3) return run_scene<3>(spec, seed, sink, resume, progress, stop, initial);
  throw std::invalid_argument("dimension must be 2 or 3");
}

}  // namespace sim
