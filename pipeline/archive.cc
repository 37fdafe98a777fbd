#include "pipeline/archive.h"

#include <glob.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <sstream>
#include <system_error>
#include <thread>

#include "common/format.h"
#include "common/json_writer.h"
#include "pipeline/per_run_layer.h"
#include "pipeline/result_cache.h"
#include "pipeline/table_writer.h"
#include "pipeline/worker_pool.h"
#include "yieldscale/version.h"

namespace pipeline {
namespace {

namespace fs = std::filesystem;

constexpr std::string_view kAbsent = "<absent>";

bool is_run_file_name(const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension == ".h5" || extension == ".hdf5" || extension == ".h5md";
}

bool has_glob_characters(const std::string& text) {
  return text.find_first_of("*?[") != std::string::npos;
}

// True if `path` is `dir` or inside it (both canonical or both weakly canonical).
bool is_within(const fs::path& path, const fs::path& dir) {
  if (dir.empty()) return false;
  auto p = path.begin();
  for (auto d = dir.begin(); d != dir.end(); ++d, ++p) {
    if (d->empty()) continue;  // a trailing separator
    if (p == path.end() || *p != *d) return false;
  }
  return true;
}

void add_folder(const fs::path& folder, const fs::path& exclude, std::vector<fs::path>& out,
                std::vector<SkippedInput>& missing) {
  std::error_code error;
  fs::recursive_directory_iterator it(folder, fs::directory_options::skip_permission_denied, error);
  if (error) {
    missing.push_back({folder.string(), RunProblem::kUnreadable,
                       folder.string() + ": cannot list the folder: " + error.message()});
    return;
  }
  for (const fs::recursive_directory_iterator end; it != end; it.increment(error)) {
    if (error) {
      missing.push_back({folder.string(), RunProblem::kUnreadable,
                         folder.string() + ": listing stopped: " + error.message()});
      return;
    }
    const fs::path& path = it->path();
    std::error_code ignored;
    if (it->is_directory(ignored)) {
      if (is_within(fs::weakly_canonical(path, ignored), exclude)) it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file(ignored) && is_run_file_name(path)) out.push_back(path);
  }
}

void add_path(const fs::path& path, const fs::path& exclude, std::vector<fs::path>& out,
              std::vector<SkippedInput>& missing) {
  std::error_code error;
  if (fs::is_directory(path, error)) {
    add_folder(path, exclude, out, missing);
  } else if (fs::exists(path, error)) {
    out.push_back(path);
  } else {
    missing.push_back(
        {path.string(), RunProblem::kUnreadable, path.string() + ": no such file or folder"});
  }
}

std::string version_text() {
  return std::string(yieldscale::kProgramVersion) + " (" + yieldscale::kGitRevision + ")";
}

// Non-swept settings that differ between runs.
// Settings are compared among the runs of one dimension: the dimension is swept (an ensemble
// key), and some defaults follow it (prepare.phi_start).
std::vector<MixedSetting> find_mixed_settings(const std::vector<RunResult>& runs) {
  std::set<std::string> keys;
  std::set<int> dimensions;
  for (const RunResult& run : runs) {
    for (const auto& [key, value] : run.info.settings) keys.insert(key);
    dimensions.insert(run.info.key.dimension);
  }
  std::vector<MixedSetting> mixed;
  for (const std::string& key : keys) {
    std::map<std::string, std::int64_t> counts;
    std::map<std::string, std::string> example;
    bool differs = false;
    for (const int d : dimensions) {
      std::set<std::string> values;
      for (const RunResult& run : runs) {
        if (run.info.key.dimension != d) continue;
        const auto it = run.info.settings.find(key);
        values.insert(it == run.info.settings.end() ? std::string(kAbsent) : it->second);
      }
      differs = differs || values.size() > 1;
    }
    if (!differs) continue;
    for (const RunResult& run : runs) {
      const auto it = run.info.settings.find(key);
      const std::string value = it == run.info.settings.end() ? std::string(kAbsent) : it->second;
      ++counts[value];
      example.emplace(value, run.info.path);
    }
    if (counts.size() < 2) continue;
    MixedSetting m;
    m.key = key;
    m.values.assign(counts.begin(), counts.end());
    std::sort(m.values.begin(), m.values.end(),
              [](const auto& a, const auto& b) { return a.second > b.second; });
    m.example_path = example[m.values.back().first];
    mixed.push_back(std::move(m));
  }
  return mixed;
}

std::string provenance_json(const AnalyzeReport& report, const AnalyzeRequest& request) {
  common::JsonWriter json;
  json.begin_object();
  json.key("program").begin_object();
  json.key("name").value("yieldscale analyze");
  json.key("version").value(yieldscale::kProgramVersion);
  json.key("git_revision").value(yieldscale::kGitRevision);
  json.end_object();
  json.key("command").value(request.command_line);
  json.key("settings_source").value(request.settings_source);
  json.key("overrides").begin_array();
  for (const std::string& o : request.overrides) json.value(o);
  json.end_array();
  json.key("settings").raw(to_json(request.settings));

  json.key("tables").begin_array();
  for (const std::string& name : report.files_written) json.value(name);
  json.end_array();

  json.key("ensembles").begin_array();
  for (const EnsembleSummary& e : report.tables.ensembles) {
    json.begin_object();
    json.key("d").value(e.key.dimension);
    json.key("N").value(e.key.N);
    json.key("L").value(linear_size(e.key));
    json.key("p_tilde").value(e.key.p_tilde);
    json.key("n_runs").value(e.n_runs);
    json.key("n_states").value(e.n_states);
    json.key("n_runs_with_contacts").value(e.n_with_contacts);
    json.key("censored_mu_points").value(e.censored_mu_points);
    json.key("max_censored_runs").value(e.max_censored_runs);
    json.end_object();
  }
  json.end_array();

  // The settings every run shares (the mixed ones are listed below).
  json.key("run_settings").begin_object();
  if (!report.runs.empty()) {
    std::set<std::string> mixed_keys;
    for (const MixedSetting& m : report.mixed) mixed_keys.insert(m.key);
    for (const auto& [key, value] : report.runs.front().info.settings) {
      if (mixed_keys.count(key) == 0) json.key(key).value(value);
    }
  }
  json.end_object();
  json.key("mixed_settings").begin_array();
  for (const MixedSetting& m : report.mixed) {
    json.begin_object();
    json.key("key").value(m.key);
    json.key("values").begin_object();
    for (const auto& [value, count] : m.values) json.key(value).value(count);
    json.end_object();
    json.end_object();
  }
  json.end_array();

  json.key("inputs").begin_array();
  for (std::size_t r = 0; r < report.runs.size(); ++r) {
    const RunInfo& info = report.runs[r].info;
    json.begin_object();
    json.key("path").value(info.path);
    json.key("run_id").value(info.run_id);
    json.key("d").value(info.key.dimension);
    json.key("N").value(info.key.N);
    json.key("p_tilde").value(info.key.p_tilde);
    json.key("seed").value(info.seed);
    json.key("complete").value(info.complete);
    json.key("n_states").value(info.n_states);
    json.key("slip_threshold").value(info.slip_threshold);
    json.key("program_version").value(info.program_version);
    json.key("git_revision").value(info.git_revision);
    json.key("cached").value(static_cast<bool>(report.from_cache[r]));
    json.end_object();
  }
  json.end_array();
  json.key("skipped").begin_array();
  for (const SkippedInput& s : report.skipped) {
    json.begin_object();
    json.key("path").value(s.path);
    json.key("problem").value(to_string(s.problem));
    json.key("reason").value(s.reason);
    json.end_object();
  }
  json.end_array();
  json.end_object();
  return json.str();
}

// One file's outcome.
struct Outcome {
  std::optional<RunResult> result;
  bool from_cache = false;
  SkippedInput skipped;
};

Outcome process(const fs::path& path, const AnalyzeRequest& request, const ResultCache* cache) {
  Outcome outcome;
  outcome.skipped.path = path.string();
  std::optional<FileIdentity> identity;
  try {
    identity = identify(path);
  } catch (const fs::filesystem_error& e) {
    outcome.skipped.problem = RunProblem::kUnreadable;
    outcome.skipped.reason = path.string() + ": " + e.code().message();
    return outcome;
  }
  if (cache != nullptr) {
    if (std::optional<RunResult> cached = cache->load(*identity)) {
      cached->info.path = path.string();
      outcome.result = std::move(cached);
      outcome.from_cache = true;
      return outcome;
    }
  }
  try {
    RunResult result = analyze_run(path, request.settings, request.block_rows,
                                   !request.settings.include_incomplete);
    // A run still being written changes identity as it grows: cache complete runs only.
    if (cache != nullptr && result.info.complete) cache->store(*identity, result);
    outcome.result = std::move(result);
  } catch (const BadRunError& e) {
    outcome.skipped.problem = e.problem();
    outcome.skipped.reason = e.what();
  } catch (const std::exception& e) {
    // Not a defect of the file that RunReader names (e.g. out of memory): still this file's.
    outcome.skipped.problem = RunProblem::kCorrupt;
    outcome.skipped.reason = path.string() + ": " + e.what();
  }
  return outcome;
}

// An Outcome as bytes, for the way back from a worker process.
std::string encode(const Outcome& outcome) {
  std::string bytes(1, outcome.result ? 'R' : 'S');
  if (outcome.result) {
    bytes += outcome.from_cache ? '1' : '0';
    bytes += pipeline::encode(*outcome.result);
    return bytes;
  }
  const auto problem = static_cast<std::int32_t>(outcome.skipped.problem);
  bytes.append(reinterpret_cast<const char*>(&problem), sizeof problem);
  bytes += outcome.skipped.path;
  bytes += '\0';
  bytes += outcome.skipped.reason;
  return bytes;
}

std::optional<Outcome> decode_outcome(const std::string& bytes) {
  if (bytes.size() < 2) return std::nullopt;
  Outcome outcome;
  if (bytes[0] == 'R') {
    outcome.from_cache = bytes[1] == '1';
    outcome.result = decode(bytes.substr(2));
    if (!outcome.result) return std::nullopt;
    return outcome;
  }
  if (bytes[0] != 'S' || bytes.size() < 1 + sizeof(std::int32_t)) return std::nullopt;
  std::int32_t problem = 0;
  std::memcpy(&problem, bytes.data() + 1, sizeof problem);
  if (problem < 0 || problem > static_cast<std::int32_t>(RunProblem::kMixedSettings)) {
    return std::nullopt;
  }
  outcome.skipped.problem = static_cast<RunProblem>(problem);
  const std::string rest = bytes.substr(1 + sizeof problem);
  const std::size_t split = rest.find('\0');
  if (split == std::string::npos) return std::nullopt;
  outcome.skipped.path = rest.substr(0, split);
  outcome.skipped.reason = rest.substr(split + 1);
  return outcome;
}

}  // namespace

RunResult analyze_run(const fs::path& path, const AnalysisSettings& settings,
                      std::size_t block_rows, bool require_complete) {
  RunReaderOptions options;
  options.block_rows = block_rows;
  RunReader reader = RunReader::open(path, options);
  if (require_complete && !reader.info().complete) {
    throw BadRunError(RunProblem::kIncomplete,
                      path.string() + ": incomplete (" + std::to_string(reader.n_states()) +
                          " states flushed; still being written, or its writer was killed); "
                          "--set analysis.include_incomplete=true analyses the prefix");
  }
  RunResult result;
  result.info = reader.info();
  const std::optional<double> force_tol = std::isnan(result.info.force_tol)
                                              ? std::nullopt
                                              : std::optional<double>(result.info.force_tol);
  result.info.slip_threshold = settings.slip_threshold_for(force_tol);
  RunAnalysisSettings run_settings;
  run_settings.gamma_cut = settings.gamma_cut;
  run_settings.slip_threshold = result.info.slip_threshold;
  run_settings.count_adjacent = settings.count_adjacent;
  run_settings.slip_histogram = settings.slip_histogram;
  run_settings.contacts_gamma_bin = settings.contacts_gamma_bin;
  RunAnalysis analysis(settings.mu_grid, run_settings);
  StateBlock block;
  while (reader.next(block)) analysis.accumulate(block);
  result.measures = analysis.reduce();
  return result;
}

std::vector<fs::path> discover_inputs(const std::vector<std::string>& inputs,
                                      const fs::path& exclude_dir,
                                      std::vector<SkippedInput>& missing) {
  std::error_code ignored;
  const fs::path exclude =
      exclude_dir.empty() ? fs::path() : fs::weakly_canonical(exclude_dir, ignored);
  std::vector<fs::path> found;
  for (const std::string& input : inputs) {
    std::error_code error;
    if (!fs::exists(input, error) && has_glob_characters(input)) {
      glob_t matches{};
      const int status = ::glob(input.c_str(), 0, nullptr, &matches);
      if (status == 0) {
        for (std::size_t i = 0; i < matches.gl_pathc; ++i) {
          add_path(matches.gl_pathv[i], exclude, found, missing);
        }
      } else {
        missing.push_back({input, RunProblem::kUnreadable, input + ": no file matches"});
      }
      ::globfree(&matches);
      continue;
    }
    add_path(input, exclude, found, missing);
  }
  // Unique by canonical path, in a stable order.
  std::vector<std::pair<std::string, fs::path>> keyed;
  for (const fs::path& path : found) {
    std::error_code error;
    const fs::path canonical = fs::weakly_canonical(path, error);
    keyed.emplace_back(error ? path.string() : canonical.string(), path);
  }
  std::sort(keyed.begin(), keyed.end());
  keyed.erase(std::unique(keyed.begin(), keyed.end(),
                          [](const auto& a, const auto& b) { return a.first == b.first; }),
              keyed.end());
  std::vector<fs::path> unique;
  for (auto& [key, path] : keyed) unique.push_back(std::move(path));
  return unique;
}

AnalyzeReport analyze(const AnalyzeRequest& request) {
  const auto started = std::chrono::steady_clock::now();
  AnalyzeReport report;
  const std::vector<fs::path> files =
      discover_inputs(request.inputs, request.out_dir, report.skipped);

  std::optional<ResultCache> cache;
  if (request.use_cache) {
    const fs::path cache_dir = request.out_dir / "cache";
    std::error_code error;
    fs::create_directories(cache_dir, error);
    if (error) {
      throw std::runtime_error(cache_dir.string() +
                               ": cannot create the folder: " + error.message());
    }
    cache.emplace(cache_dir, fingerprint(request.settings), version_text());
  }

  // Parallel over files in worker processes (worker_pool.h: HDF5 serialises the calls of one
  // process); one job, or a failure to start workers, runs in this process.
  std::vector<Outcome> outcomes(files.size());
  unsigned jobs = request.jobs > 0 ? request.jobs : std::thread::hardware_concurrency();
  jobs = std::max(1u, std::min<unsigned>(jobs, static_cast<unsigned>(files.size())));
  report.jobs = jobs;
  std::size_t done = 0;
  const auto finish_one = [&](std::size_t i, Outcome outcome) {
    if (outcome.result && !outcome.from_cache)
      report.states_read += outcome.result->measures.n_states;
    outcomes[i] = std::move(outcome);
    if (request.progress) request.progress(++done, files.size(), report.states_read);
  };
  const ResultCache* cache_ptr = cache ? &*cache : nullptr;
  std::vector<std::size_t> in_process;
  if (jobs > 1) {
    const WorkerRun run = run_in_workers(
        files.size(), jobs,
        [&](std::size_t i) { return encode(process(files[i], request, cache_ptr)); },
        [&](std::size_t i, std::string&& bytes) {
          std::optional<Outcome> outcome = decode_outcome(bytes);
          if (!outcome) {
            outcome.emplace();
            outcome->skipped = {files[i].string(), RunProblem::kCorrupt,
                                files[i].string() + ": the worker's result could not be decoded"};
          }
          finish_one(i, std::move(*outcome));
        });
    for (const WorkerFailure& f : run.failures) {
      Outcome outcome;
      outcome.skipped = {files[f.index].string(), RunProblem::kCorrupt,
                         files[f.index].string() + ": " + f.reason};
      finish_one(f.index, std::move(outcome));
    }
    in_process = run.not_done;
  } else {
    for (std::size_t i = 0; i < files.size(); ++i) in_process.push_back(i);
  }
  for (const std::size_t i : in_process) finish_one(i, process(files[i], request, cache_ptr));

  std::vector<std::pair<RunResult, bool>> used;
  for (Outcome& o : outcomes) {
    if (o.result) {
      used.emplace_back(std::move(*o.result), o.from_cache);
    } else {
      report.skipped.push_back(std::move(o.skipped));
    }
  }
  std::sort(used.begin(), used.end(), [](const auto& a, const auto& b) {
    return std::tie(a.first.info.key, a.first.info.path) <
           std::tie(b.first.info.key, b.first.info.path);
  });
  for (auto& [run, cached] : used) {
    report.runs.push_back(std::move(run));
    report.from_cache.push_back(cached);
  }
  report.mixed = find_mixed_settings(report.runs);
  const auto finish = [&] {
    report.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return report;
  };

  if (report.runs.empty()) {
    report.exit_code = 2;
    report.failure = files.empty() ? "no run files found in the inputs" : "no usable run";
    return finish();
  }
  if (!report.mixed.empty() && !request.settings.allow_mixed) {
    report.refused_mixed = true;
    report.exit_code = 2;
    report.failure =
        "runs differ in settings that are not swept (see above); analyse them separately, or "
        "--set analysis.allow_mixed=true to pool them";
    return finish();
  }
  if (request.strict && !report.skipped.empty()) {
    report.exit_code = 2;
    report.failure = "--strict: " + std::to_string(report.skipped.size()) +
                     " input(s) could not be analysed; no tables written";
    return finish();
  }

  report.tables = aggregate(report.runs, request.settings.mu_grid, request.settings.slip_histogram);
  std::error_code error;
  fs::create_directories(request.out_dir, error);
  if (error) {
    throw std::runtime_error(request.out_dir.string() +
                             ": cannot create the folder: " + error.message());
  }
  report.files_written = write_tables(request.out_dir, report.tables);
  const std::string settings_json = to_json(request.settings);
  write_per_run_layer(request.out_dir / "per_run.h5", report.runs, request.settings.mu_grid,
                      request.settings.slip_histogram, settings_json);
  report.files_written.emplace_back("per_run.h5");
  report.files_written.emplace_back("tables.json");
  write_file_atomically(request.out_dir / "tables.json", provenance_json(report, request));
  return finish();
}

std::string format_summary(const AnalyzeReport& report, const AnalyzeRequest& request) {
  std::ostringstream out;
  std::size_t cached = 0;
  for (const bool c : report.from_cache) cached += c ? 1 : 0;
  out << "runs used: " << report.runs.size() << " (" << report.runs.size() - cached << " read, "
      << cached << " from the cache) in " << report.tables.ensembles.size()
      << " ensemble(s); skipped: " << report.skipped.size() << "\n";
  if (report.states_read > 0) {
    const double rate = static_cast<double>(report.states_read) / std::max(report.seconds, 1e-9);
    char line[160];
    std::snprintf(line, sizeof line, "read %lld states in %.2f s (%.3g states/s, %u jobs)\n",
                  static_cast<long long>(report.states_read), report.seconds, rate, report.jobs);
    out << line;
  }
  for (const EnsembleSummary& e : report.tables.ensembles) {
    out << "  d=" << e.key.dimension << " N=" << e.key.N
        << " p~=" << common::round_trip(e.key.p_tilde) << ": " << e.n_runs << " runs, "
        << e.n_states << " states";
    if (e.n_with_contacts > 0) out << ", " << e.n_with_contacts << " with contacts";
    if (e.censored_mu_points > 0) {
      out << "; gamma_ms censored at " << e.censored_mu_points << " of "
          << request.settings.mu_grid.size() << " mu (up to " << e.max_censored_runs
          << " runs never reach mu)";
    }
    out << "\n";
  }
  if (!report.skipped.empty()) {
    std::map<std::string, std::int64_t> by_problem;
    for (const SkippedInput& s : report.skipped) ++by_problem[std::string(to_string(s.problem))];
    out << "skipped:";
    for (const auto& [problem, count] : by_problem) out << " " << problem << " " << count;
    out << "\n";
    for (const SkippedInput& s : report.skipped) {
      out << "  [" << to_string(s.problem) << "] " << s.reason << "\n";
    }
  }
  if (!report.mixed.empty()) {
    out << (report.refused_mixed ? "refused: " : "pooled (allow_mixed): ")
        << "runs differ in non-swept settings:\n";
    for (const MixedSetting& m : report.mixed) {
      out << "  " << m.key << ":";
      for (const auto& [value, count] : m.values) out << " " << value << " (" << count << " runs)";
      out << "; e.g. " << m.example_path << "\n";
    }
  }
  if (!report.files_written.empty()) {
    out << "wrote:";
    for (const std::string& f : report.files_written) out << " " << (request.out_dir / f).string();
    out << "\n";
  }
  if (report.exit_code != 0) out << "error: " << report.failure << "\n";
  return out.str();
}

}  // namespace pipeline
