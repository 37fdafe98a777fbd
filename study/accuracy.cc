#include "study/accuracy.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <stdexcept>
#include <tuple>

#include "pipeline/analysis_settings.h"
#include "sim/io/run_file.h"
#include "sim/io/scene.h"
#include "sim/io/trajectory_schema.h"

namespace study {

namespace fs = std::filesystem;

RunTrace read_run_trace(const fs::path& run_file) {
  const auto reader = sim::io::RunFileReader::open(run_file);
  const auto& h = reader.header();
  const sim::io::SceneSpec scene = sim::io::parse_scene(h.scene_toml, run_file.string());
  RunTrace t;
  t.dimension = scene.dimension;
  t.N = scene.N;
  t.p_tilde = scene.p_tilde;
  t.seed = h.seed;
  t.d_gamma = scene.d_gamma;
  t.force_tol = scene.relax.force_tol;
  t.slip_threshold = pipeline::kSlipThresholdPerForceTol * scene.relax.force_tol;
  t.complete = reader.complete();
  auto series = [&](std::string_view name, bool required) {
    if (!scene.records(name)) {
      if (required) {
        throw std::runtime_error(run_file.string() + ": does not record " + std::string(name) +
                                 " (the accuracy study needs it)");
      }
      return std::vector<double>{};
    }
    return reader.read(name);
  };
  t.gamma = series(schema::kShearStrain, true);
  t.mu = series(schema::kStressRatio, true);
  t.cpu_seconds = series(schema::kStepCpuSeconds, false);
  t.wall_seconds = series(schema::kStepSeconds, false);
  t.force_evaluations = series(schema::kForceEvaluations, false);
  // The flushed prefix of every series (all equal in a complete run).
  std::size_t n = std::min(t.gamma.size(), t.mu.size());
  for (auto* v : {&t.cpu_seconds, &t.wall_seconds, &t.force_evaluations}) {
    if (!v->empty()) n = std::min(n, v->size());
  }
  for (auto* v : {&t.gamma, &t.mu, &t.cpu_seconds, &t.wall_seconds, &t.force_evaluations}) {
    if (!v->empty()) v->resize(n);
  }
  return t;
}

namespace {

// Sum of a per-step series over steps 1..n-1 (the first n states), per unit of strain; NaN when
// not recorded.
double per_strain(const std::vector<double>& v, std::size_t n, double strain) {
  n = std::min(n, v.size());
  if (n < 2 || !(strain > 0.0)) return kNaN;
  double sum = 0.0;
  for (std::size_t i = 1; i < n; ++i) sum += v[i];
  return sum / strain;
}

}  // namespace

RunComparison compare_runs(const RunTrace& ref, const RunTrace& var) {
  RunComparison c;
  c.dimension = var.dimension;
  c.N = var.N;
  c.p_tilde = var.p_tilde;
  c.seed = var.seed;
  c.d_gamma = var.d_gamma;
  if (ref.dimension != var.dimension || ref.N != var.N || ref.p_tilde != var.p_tilde ||
      ref.seed != var.seed) {
    throw std::invalid_argument("compare_runs: the runs are not of the same packing");
  }
  // Common strains: one run's step a whole multiple of the other's.
  const bool var_coarser = var.d_gamma >= ref.d_gamma;
  const double ratio = var_coarser ? var.d_gamma / ref.d_gamma : ref.d_gamma / var.d_gamma;
  const auto k = static_cast<std::size_t>(std::llround(ratio));
  if (k < 1 || std::abs(ratio - static_cast<double>(k)) > 1e-9 * ratio) {
    throw std::invalid_argument("compare_runs: strain steps " + std::to_string(ref.d_gamma) +
                                " and " + std::to_string(var.d_gamma) +
                                " are not whole multiples of each other");
  }
  // Index pairs (i in ref, j in var) at the same strain.
  std::vector<std::pair<std::size_t, std::size_t>> common;
  if (var_coarser) {
    for (std::size_t j = 0; j < var.mu.size() && j * k < ref.mu.size(); ++j) {
      common.emplace_back(j * k, j);
    }
  } else {
    for (std::size_t i = 0; i < ref.mu.size() && i * k < var.mu.size(); ++i) {
      common.emplace_back(i, i * k);
    }
  }
  if (common.size() < 2) return c;
  c.strain = var.gamma[common.back().second];

  // Cost over the strain both cover: the states of each run up to that strain.
  const std::size_t nv = common.back().second + 1;
  const std::size_t nr = common.back().first + 1;
  c.cpu_per_strain = per_strain(var.cpu_seconds, nv, c.strain);
  c.wall_per_strain = per_strain(var.wall_seconds, nv, c.strain);
  c.evals_per_strain = per_strain(var.force_evaluations, nv, c.strain);
  c.ref_cpu_per_strain = per_strain(ref.cpu_seconds, nr, c.strain);
  c.ref_wall_per_strain = per_strain(ref.wall_seconds, nr, c.strain);
  c.ref_evals_per_strain = per_strain(ref.force_evaluations, nr, c.strain);

  // Both runs on the common strains: what the coarser run can resolve.
  std::vector<double> g_c, mu_r, mu_v;
  for (const auto& [i, j] : common) {
    g_c.push_back(ref.gamma[i]);
    mu_r.push_back(ref.mu[i]);
    mu_v.push_back(var.mu[j]);
  }
  const std::size_t m = g_c.size();
  // Slips both could see: drops larger than both runs' thresholds.
  const double visible = std::max(ref.slip_threshold, var.slip_threshold);
  auto drops_of = [&](const std::vector<double>& mu) {
    std::vector<std::size_t> out;
    for (std::size_t i = 1; i < m; ++i) {
      if (mu[i - 1] - mu[i] > visible) out.push_back(i);
    }
    return out;
  };
  const std::vector<std::size_t> ref_slips = drops_of(mu_r);
  const std::vector<std::size_t> var_slips = drops_of(mu_v);
  // Plastic events of the reference: slips that are jumps, kJumpFactor times the change of the
  // steps before and after (a branch along which mu decreases smoothly, as happens before
  // yielding, drops at every step without any rearrangement).
  std::vector<std::size_t> events;
  std::vector<double> event_drops;
  for (std::size_t i : ref_slips) {
    const double drop = mu_r[i - 1] - mu_r[i];
    const double before = i >= 2 ? std::abs(mu_r[i - 1] - mu_r[i - 2]) : 0.0;
    const double after = i + 1 < m ? std::abs(mu_r[i + 1] - mu_r[i]) : 0.0;
    if (drop > kJumpFactor * std::max(before, after)) {
      events.push_back(i);
      event_drops.push_back(drop);
    }
  }
  c.gamma_first_slip = events.empty() ? kNaN : g_c[events.front()];

  // mu errors.
  double sum2 = 0.0;
  double max_before = 0.0;
  double max_all = 0.0;
  for (std::size_t i = 0; i < m; ++i) {
    const double d = std::abs(mu_v[i] - mu_r[i]);
    max_all = std::max(max_all, d);
    if (events.empty() || i < events.front()) {
      ++c.points_before;
      sum2 += d * d;
      max_before = std::max(max_before, d);
    }
  }
  c.max_dmu_all = max_all;
  if (c.points_before > 0) {
    c.max_dmu_before = max_before;
    c.rms_dmu_before = std::sqrt(sum2 / static_cast<double>(c.points_before));
  }

  // Where the runs leave the common path: |dmu| above half the median plastic event.
  std::size_t diverged = m;
  if (!event_drops.empty()) {
    std::nth_element(event_drops.begin(), event_drops.begin() + event_drops.size() / 2,
                     event_drops.end());
    const double divergence = 0.5 * event_drops[event_drops.size() / 2];
    for (std::size_t i = 0; i < m; ++i) {
      if (std::abs(mu_v[i] - mu_r[i]) > divergence) {
        diverged = i;
        c.gamma_diverged = g_c[i];
        break;
      }
    }
  }
  const std::size_t tracked_until = diverged == m ? m : diverged + kMatchWindowSteps;
  std::vector<bool> used(var_slips.size(), false);
  for (std::size_t r : ref_slips) {
    if (r > tracked_until) break;
    ++c.slips_tracked;
    // The variant slip nearest in strain within the window, not yet matched (both lists are
    // sorted: only the window is scanned).
    const std::size_t window = static_cast<std::size_t>(kMatchWindowSteps);
    std::ptrdiff_t best = -1;
    std::size_t best_distance = std::numeric_limits<std::size_t>::max();
    for (auto it =
             std::lower_bound(var_slips.begin(), var_slips.end(), r > window ? r - window : 0);
         it != var_slips.end() && *it <= r + window; ++it) {
      const auto v = static_cast<std::size_t>(it - var_slips.begin());
      if (used[v]) continue;
      const std::size_t distance = *it > r ? *it - r : r - *it;
      if (distance < best_distance) {
        best_distance = distance;
        best = static_cast<std::ptrdiff_t>(v);
      }
    }
    if (best < 0) {
      ++c.missed;
      continue;
    }
    used[static_cast<std::size_t>(best)] = true;
    if (best_distance == 0) {
      ++c.located;
    } else {
      ++c.mislocated;
    }
  }
  for (std::size_t v = 0; v < var_slips.size(); ++v) {
    if (!used[v] && var_slips[v] <= tracked_until) ++c.spurious;
  }
  // Whole-run counts on the common grid, each run at its own threshold: what each would report
  // at the same resolution in strain.
  for (std::size_t i = 1; i < m; ++i) {
    c.slips += mu_v[i - 1] - mu_v[i] > var.slip_threshold;
    c.ref_slips += mu_r[i - 1] - mu_r[i] > ref.slip_threshold;
  }
  return c;
}

std::vector<std::string> comparison_columns() {
  return {"variant",
          "d",
          "N",
          "p_tilde",
          "seed",
          "d_gamma",
          "strain",
          "cpu_per_strain",
          "wall_per_strain",
          "evals_per_strain",
          "ref_cpu_per_strain",
          "ref_wall_per_strain",
          "ref_evals_per_strain",
          "gamma_first_slip",
          "points_before",
          "max_dmu_before",
          "rms_dmu_before",
          "max_dmu_all",
          "gamma_diverged",
          "slips_tracked",
          "located",
          "mislocated",
          "missed",
          "spurious",
          "slips",
          "ref_slips"};
}

namespace {

std::string number(double v) {
  if (std::isnan(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

void write_row(std::ostream& out, const RunComparison& c) {
  out << c.variant << ',' << c.dimension << ',' << c.N << ',' << number(c.p_tilde) << ',' << c.seed
      << ',' << number(c.d_gamma) << ',' << number(c.strain) << ',' << number(c.cpu_per_strain)
      << ',' << number(c.wall_per_strain) << ',' << number(c.evals_per_strain) << ','
      << number(c.ref_cpu_per_strain) << ',' << number(c.ref_wall_per_strain) << ','
      << number(c.ref_evals_per_strain) << ',' << number(c.gamma_first_slip) << ','
      << c.points_before << ',' << number(c.max_dmu_before) << ',' << number(c.rms_dmu_before)
      << ',' << number(c.max_dmu_all) << ',' << number(c.gamma_diverged) << ',' << c.slips_tracked
      << ',' << c.located << ',' << c.mislocated << ',' << c.missed << ',' << c.spurious << ','
      << c.slips << ',' << c.ref_slips << '\n';
}

}  // namespace

std::vector<RunComparison> compare_workspace(const StudySpec& spec, const fs::path& workspace,
                                             const fs::path& out) {
  const Variant* reference = spec.reference();
  if (reference == nullptr) {
    throw StudyError("the study has no [[variant]] with reference = true: nothing to compare");
  }
  using Key = std::tuple<int, int, double, std::uint64_t>;
  std::map<Key, const PlannedRun*> reference_runs;
  for (const auto& run : spec.runs) {
    if (run.variant == reference->name) {
      reference_runs[{run.scene.dimension, run.scene.N, run.scene.p_tilde, run.seed}] = &run;
    }
  }
  std::map<std::string, RunTrace> cache;  // reference traces, read once
  std::vector<RunComparison> all;
  for (const auto& run : spec.runs) {
    if (run.variant == reference->name) continue;
    const auto it =
        reference_runs.find({run.scene.dimension, run.scene.N, run.scene.p_tilde, run.seed});
    if (it == reference_runs.end()) {
      throw StudyError(run.relative_path + ": no reference run of the same packing");
    }
    const fs::path ref_path = workspace / it->second->relative_path;
    auto cached = cache.find(ref_path.string());
    if (cached == cache.end()) {
      cached = cache.emplace(ref_path.string(), read_run_trace(ref_path)).first;
    }
    RunComparison c = compare_runs(cached->second, read_run_trace(workspace / run.relative_path));
    c.variant = run.variant;
    all.push_back(std::move(c));
  }
  fs::create_directories(out);
  {
    // What each variant sets, from its first planned run.
    std::ofstream csv(out / "variants.csv");
    csv << "variant,reference,baseline,method,force_tol,pressure_tol,d_gamma,extrapolate\n";
    for (const auto& v : spec.variants) {
      const auto run = std::find_if(spec.runs.begin(), spec.runs.end(),
                                    [&](const PlannedRun& r) { return r.variant == v.name; });
      if (run == spec.runs.end()) continue;
      const auto& r = run->scene.relax;
      csv << v.name << ',' << (v.reference ? 1 : 0) << ',' << (v.baseline ? 1 : 0) << ','
          << sim::io::to_string(r.method) << ',' << number(r.force_tol) << ','
          << number(r.pressure_tol) << ',' << number(run->scene.d_gamma) << ','
          << (r.extrapolate ? 1 : 0) << '\n';
    }
    if (!csv) throw StudyError((out / "variants.csv").string() + ": cannot write");
  }
  const fs::path file = out / "runs.csv";
  const fs::path temporary = out / "runs.csv.tmp";
  {
    std::ofstream csv(temporary);
    const auto columns = comparison_columns();
    for (std::size_t i = 0; i < columns.size(); ++i) csv << (i ? "," : "") << columns[i];
    csv << '\n';
    for (const auto& c : all) write_row(csv, c);
    if (!csv) throw StudyError(temporary.string() + ": cannot write");
  }
  fs::rename(temporary, file);
  return all;
}

}  // namespace study
