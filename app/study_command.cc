// `yieldscale study`: runs every run of a study file in a workspace (locally, as a Slurm job
// array, or as MPI ranks), then analyses, fits and reports.
//
// Backends give the same run files bit for bit: every run depends only on its scene and seed,
// and every runner goes through the same claim-then-simulate path (`simulate --manifest`).
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "app/command.h"
#include "app/progress.h"
#include "reports/accuracy_report.h"
#include "reports/report.h"
#include "sim/io/run_file.h"
#include "study/accuracy.h"
#include "study/figure_data.h"
#include "study/study_spec.h"
#include "study/workspace.h"

#ifdef YS_HAVE_PIPELINE
#include "pipeline/cli.h"
#endif
#ifdef YS_HAVE_FITS
#include "fits/cli.h"
#endif

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace app {

namespace {

volatile sig_atomic_t g_signal = 0;
extern "C" void note_signal(int s) { g_signal = s; }

constexpr const char* kUsage =
    "usage: yieldscale study STUDY.toml --out DIR [--backend local|slurm|mpi] [-j N]\n"
    "                        [--collect] [--tasks K] [--no-submit] [--quiet]\n"
    "Runs every run of a study (data/studies/*.toml) in the workspace DIR, then analyses the\n"
    "runs (DIR/tables), fits the scaling collapse (DIR/fit) and writes the report.\n"
    "Re-running skips complete runs and resumes partial ones; a workspace made with other\n"
    "settings is refused. Backends:\n"
    "  local  (default) -j worker processes claiming runs, with progress and ETA\n"
    "  slurm  writes DIR/slurm/array.sbatch (K array tasks, one shard of the runs each,\n"
    "         requeue-safe) and submits it with sbatch; afterwards `--collect` analyses\n"
    "  mpi    under `mpirun -np K`: rank r runs the runs with index = r mod K; rank 0 waits for\n"
    "         every run, then analyses (rank and size from the MPI launcher's environment)";

fs::path self_executable() { return fs::read_symlink("/proc/self/exe"); }

bool run_complete(const fs::path& file) {
  if (!fs::exists(file)) return false;
  try {
    return sim::io::RunFileReader::open(file).complete();
  } catch (const std::exception&) {
    return false;
  }
}

std::size_t count_complete(const fs::path& dir, const std::vector<study::ManifestEntry>& entries) {
  std::size_t n = 0;
  for (const auto& e : entries) n += run_complete(dir / e.run_file) ? 1 : 0;
  return n;
}

struct Worker {
  pid_t pid = -1;
  int out = -1;  // read end of the worker's stdout
  std::string pending;
};

Worker spawn_worker(const fs::path& manifest) {
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error("pipe() failed");
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork() failed");
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    close(fds[0]);
    close(fds[1]);
    const std::string exe = self_executable();
    execl(exe.c_str(), exe.c_str(), "simulate", "--manifest", manifest.c_str(), "--claim",
          "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fds[1]);
  return Worker{pid, fds[0], {}};
}

// Local pool: workers claim runs until none is left; the parent shows progress.
int run_local(const fs::path& dir, const std::vector<study::ManifestEntry>& entries, int jobs,
              bool quiet) {
  const std::size_t total = entries.size();
  const std::size_t already = count_complete(dir, entries);
  if (already == total) return 0;
  const std::size_t todo = total - already;
  const int n_workers = static_cast<int>(std::min<std::size_t>(jobs, todo));
  std::vector<Worker> workers;
  struct sigaction sa {};
  sa.sa_handler = note_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  for (int w = 0; w < n_workers; ++w) workers.push_back(spawn_worker(dir / "manifest.tsv"));

  ProgressLine line(quiet);
  std::size_t done = 0;
  bool forwarded = false;
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    if (g_signal && !forwarded) {
      for (auto& w : workers) {
        if (w.pid > 0) kill(w.pid, SIGTERM);
      }
      forwarded = true;
    }
    std::vector<pollfd> fds;
    for (auto& w : workers) {
      if (w.out >= 0) fds.push_back({w.out, POLLIN, 0});
    }
    if (fds.empty()) break;
    poll(fds.data(), fds.size(), 500);
    for (auto& w : workers) {
      if (w.out < 0) continue;
      pollfd p{w.out, POLLIN, 0};
      if (poll(&p, 1, 0) <= 0) continue;
      char buf[512];
      const ssize_t n = read(w.out, buf, sizeof buf);
      if (n <= 0) {
        close(w.out);
        w.out = -1;
        continue;
      }
      w.pending.append(buf, static_cast<std::size_t>(n));
      std::size_t eol;
      while ((eol = w.pending.find('\n')) != std::string::npos) {
        const std::string msg = w.pending.substr(0, eol);
        w.pending.erase(0, eol + 1);
        if (msg.rfind("done ", 0) == 0) ++done;
      }
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    char text[160];
    std::snprintf(text, sizeof text, "runs %zu/%zu done (%zu before), %.2f runs/s, %d workers",
                  already + done, total, already, elapsed > 0 ? done / elapsed : 0.0, n_workers);
    line.update(static_cast<double>(done) / static_cast<double>(todo), text);
  }
  int failures = 0;
  for (auto& w : workers) {
    int status = 0;
    waitpid(w.pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failures;
  }
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
  const std::size_t complete = count_complete(dir, entries);
  char text[200];
  std::snprintf(text, sizeof text, "study runs: %zu/%zu complete%s", complete, total,
                g_signal ? " (interrupted: re-run to resume)" : "");
  line.finish(text);
  if (g_signal) return 1;
  if (complete != total) {
    std::fprintf(stderr, "error: %zu runs did not complete (%d workers failed); see above\n",
                 total - complete, failures);
    return 1;
  }
  return 0;
}

int write_slurm(const fs::path& study_file, const fs::path& dir, const study::StudySpec& spec,
                std::size_t n_runs, int tasks, bool submit) {
  const fs::path slurm = dir / "slurm";
  fs::create_directories(slurm);
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(tasks), n_runs);
  const fs::path script = slurm / "array.sbatch";
  const fs::path abs_dir = fs::absolute(dir);
  {
    std::ofstream out(script);
    out << "#!/bin/bash\n"
        << "#SBATCH --job-name=ys-" << spec.name << "\n"
        << "#SBATCH --array=0-" << (k - 1) << "\n"
        << "#SBATCH --ntasks=1\n"
        << "#SBATCH --requeue\n"
        << "#SBATCH --output=" << (fs::absolute(slurm) / "task-%a.log").string() << "\n"
        << "# One task runs one shard of the runs (index = task mod " << k << ").\n"
        << "# Requeue-safe: complete runs are skipped, partial ones resumed.\n"
        << "exec " << self_executable().string() << " simulate --manifest "
        << (abs_dir / "manifest.tsv").string() << " --shard \"$SLURM_ARRAY_TASK_ID\" --shards " << k
        << " --quiet\n";
  }
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  std::printf("%s\n", script.c_str());
  if (!submit) return 0;
  const std::string cmd = "sbatch --parsable " + script.string();
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run sbatch");
  char buf[128] = {};
  const bool got = std::fgets(buf, sizeof buf, pipe) != nullptr;
  const int status = pclose(pipe);
  if (!got || status != 0) {
    throw std::runtime_error(
        "sbatch failed (is Slurm available? --no-submit writes the script "
        "only): " +
        cmd);
  }
  std::string job(buf);
  while (!job.empty() && (job.back() == '\n' || job.back() == '\r')) job.pop_back();
  std::ofstream(slurm / "job_id") << job << "\n";
  std::fprintf(stderr,
               "submitted job array %s (%zu tasks); when it has finished: "
               "yieldscale study %s --out %s --collect\n",
               job.c_str(), k, study_file.c_str(), dir.c_str());
  std::printf("%s\n", job.c_str());
  return 0;
}

// Rank and size from the MPI launcher's environment (OpenMPI, MPICH/Hydra, PMIx).
bool mpi_rank(int& rank, int& size) {
  const char* pairs[][2] = {{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"},
                            {"PMIX_RANK", "PMIX_SIZE"},
                            {"PMI_RANK", "PMI_SIZE"}};
  for (const auto& p : pairs) {
    const char* r = std::getenv(p[0]);
    const char* s = std::getenv(p[1]);
    if (r && s) {
      rank = std::atoi(r);
      size = std::atoi(s);
      return size > 0 && rank >= 0 && rank < size;
    }
  }
  return false;
}

// Runs a stage's command in-process with a constructed argument list.
template <typename Command>
int call(Command command, std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return command(static_cast<int>(argv.size()), argv.data());
}

// After the runs: tables (analyze), figure inputs, fit, report.
// Analyses one folder of runs into `tables` and fits them into `fit_dir`; with
// `fit_may_fail`, a failed fit is a note (the report then says there is no fit), not an error.
int analyze_and_fit(const fs::path& study_file, const study::StudySpec& spec, const fs::path& runs,
                    const fs::path& tables, const fs::path& fit_dir, bool quiet,
                    bool fit_may_fail = false) {
#ifdef YS_HAVE_PIPELINE
  {
    std::vector<std::string> a = {"analyze",       runs.string(), "--out",
                                  tables.string(), "--study",     study_file.string()};
    if (quiet) a.push_back("--quiet");
    if (const int rc = call(pipeline::run_analyze_command, a); rc != 0) return rc;
  }
#else
  (void)study_file;
  (void)runs;
  (void)tables;
  (void)quiet;
  throw std::runtime_error("this build has no analysis stage (pipeline/)");
#endif
#ifdef YS_HAVE_FITS
  {
    std::vector<std::string> a = {"fit", tables.string(), "--out", fit_dir.string()};
    if (quiet) a.push_back("--quiet");
    for (const auto& kv : spec.fit) {
      const auto eq = kv.find('=');
      std::string key = kv.substr(4, eq - 4);  // drop "fit."
      std::replace(key.begin(), key.end(), '_', '-');
      std::string value = kv.substr(eq + 1);
      // A TOML string, as the study file's parser wrote it: "..." or '...'.
      if (value.size() >= 2 && (value.front() == '"' || value.front() == '\'') &&
          value.back() == value.front()) {
        value = value.substr(1, value.size() - 2);
      }
      if (value == "true") {
        a.push_back("--" + key);
      } else if (value != "false") {
        a.push_back("--" + key);
        a.push_back(value);
      }
    }
    if (const int rc = call(fits::run_fit_command, a); rc != 0) {
      if (!fit_may_fail) return rc;
      std::fprintf(stderr, "note: the fit of %s failed (exit %d); reported without it\n",
                   tables.c_str(), rc);
    }
  }
#else
  (void)spec;
  (void)fit_dir;
  (void)fit_may_fail;
#endif
  return 0;
}

// A study with variants: each variant analysed and fitted on its own, every run compared with
// the reference run of its packing, and the accuracy report.
int collect_variants(const fs::path& study_file, const fs::path& dir, const study::StudySpec& spec,
                     bool quiet) {
  for (const auto& v : spec.variants) {
    if (!quiet) std::fprintf(stderr, "variant %s: analysis and fit\n", v.name.c_str());
    if (const int rc = analyze_and_fit(study_file, spec, dir / "runs" / v.name,
                                       dir / "tables" / v.name, dir / "fit" / v.name, quiet,
                                       /*fit_may_fail=*/true);
        rc != 0) {
      std::fprintf(stderr, "error: the analysis or fit of variant %s failed\n", v.name.c_str());
      return rc;
    }
  }
  if (!quiet) std::fprintf(stderr, "comparing every run with its reference run\n");
  study::compare_workspace(spec, dir, dir / "accuracy");
  const auto report = reports::build_accuracy_report(dir, dir / "report");
  for (const auto& w : report.warnings) std::fprintf(stderr, "note: %s\n", w.c_str());
  std::fprintf(stderr, "report: %s\n", report.markdown.c_str());
  std::printf("%s\n", report.markdown.c_str());
  return 0;
}

int collect(const fs::path& study_file, const fs::path& dir, const study::StudySpec& spec,
            const std::vector<study::ManifestEntry>& entries, bool quiet) {
  if (!spec.variants.empty()) return collect_variants(study_file, dir, spec, quiet);
  const fs::path tables = dir / "tables";
  if (const int rc = analyze_and_fit(study_file, spec, dir / "runs", tables, dir / "fit", quiet);
      rc != 0) {
    return rc;
  }
  study::write_figure_data(dir, entries, dir / "figdata");
  reports::ReportInputs in;
  in.title = "yieldscale report: study " + spec.name;
  in.tables = tables;
  in.fit_json = dir / "fit" / "fit.json";
  in.figure_data = dir / "figdata";
  in.study_file = dir / "study.toml";
  const auto report = reports::build_report(in, dir / "report");
  for (const auto& w : report.warnings) std::fprintf(stderr, "note: %s\n", w.c_str());
  std::fprintf(stderr, "report: %s\n", report.markdown.c_str());
  std::printf("%s\n", report.markdown.c_str());
  return 0;
}

}  // namespace

int study_command(const std::vector<std::string>& args) {
  std::string study_file;
  std::string out_dir;
  std::string backend;
  int jobs = 0;
  int tasks = 0;
  po::options_description opts("options");
  opts.add_options()("help,h", "show this help")("study", po::value<std::string>(&study_file),
                                                 "study file (positional)")(
      "out", po::value<std::string>(&out_dir)->required(), "workspace folder")(
      "backend", po::value<std::string>(&backend)->default_value("local"), "local, slurm or mpi")(
      "jobs,j", po::value<int>(&jobs)->default_value(0),
      "local worker processes (default: number of cores)")(
      "tasks", po::value<int>(&tasks)->default_value(64), "slurm: array tasks (shards)")(
      "collect", "analyse, fit and report a workspace whose runs are complete (after slurm)")(
      "no-submit", "slurm: write the job script, do not call sbatch")(
      "no-analysis", "only run the simulations")("quiet,q", "no progress output");
  po::positional_options_description pos;
  pos.add("study", 1);
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(opts).positional(pos).run(), vm);
  if (vm.count("help")) {
    std::cout << kUsage << "\n\n" << opts;
    return 0;
  }
  po::notify(vm);
  if (study_file.empty()) throw UsageError("no study file given (see --help)");
  if (backend != "local" && backend != "slurm" && backend != "mpi") {
    throw UsageError("--backend must be local, slurm or mpi, not '" + backend + "'");
  }
  const bool quiet = vm.count("quiet") > 0;
  study::StudySpec spec;
  try {
    spec = study::load_study(study_file);
  } catch (const study::StudyError& e) {
    throw UsageError(e.what());
  }
  const fs::path dir = out_dir;
  std::vector<study::ManifestEntry> entries;
  try {
    entries = study::prepare_workspace(spec, dir);
  } catch (const study::StudyError& e) {
    throw UsageError(e.what());
  }

  if (vm.count("collect")) {
    const std::size_t complete = count_complete(dir, entries);
    if (complete != entries.size()) {
      std::fprintf(stderr, "error: %zu of %zu runs are not complete yet\n",
                   entries.size() - complete, entries.size());
      return 1;
    }
    if (vm.count("no-analysis")) return 0;
    return collect(study_file, dir, spec, entries, quiet);
  }
  if (backend == "slurm") {
    return write_slurm(study_file, dir, spec, entries.size(), std::max(tasks, 1),
                       !vm.count("no-submit"));
  }
  if (backend == "mpi") {
    int rank = 0;
    int size = 1;
    if (!mpi_rank(rank, size)) {
      throw UsageError("--backend mpi: no MPI rank in the environment (start with mpirun -np K)");
    }
    const fs::path exe = self_executable();
    const std::string cmd = exe.string() + " simulate --manifest " +
                            (dir / "manifest.tsv").string() + " --shard " + std::to_string(rank) +
                            " --shards " + std::to_string(size) + " --quiet > /dev/null";
    const int status = std::system(cmd.c_str());
    if (status != 0) return 1;
    if (rank != 0) return 0;
    while (count_complete(dir, entries) != entries.size()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    if (vm.count("no-analysis")) return 0;
    return collect(study_file, dir, spec, entries, quiet);
  }
  const int n_jobs = jobs > 0 ? jobs : static_cast<int>(std::thread::hardware_concurrency());
  const int rc = run_local(dir, entries, std::max(n_jobs, 1), quiet);
  if (rc != 0 || vm.count("no-analysis")) return rc;
  return collect(study_file, dir, spec, entries, quiet);
}

}  // namespace app
