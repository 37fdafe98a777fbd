// yieldscale: one executable, one verb per stage. Wiring only: parsing of arguments lives in
// the command files, the work in the stage libraries.
#include <boost/program_options/errors.hpp>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "app/command.h"
#include "sim/io/lammps_data.h"
#include "sim/io/scene.h"
#include "yieldscale/version.h"

#ifdef YS_HAVE_PIPELINE
#include "pipeline/cli.h"
#endif
#ifdef YS_HAVE_FITS
#include "fits/cli.h"
#endif

namespace {

constexpr const char* kUsage =
    "usage: yieldscale <command> [options]   (yieldscale <command> --help for its options)\n"
    "\n"
    "commands:\n"
    "  simulate   prepare and shear one packing described by a scene file; writes a run file\n"
    "  inspect    print the observables of a snapshot (run file, LAMMPS data, extended XYZ) as "
    "JSON\n"
    "  export     write a snapshot as extended XYZ and as a LAMMPS data file\n"
    "  report     Markdown report with tables (CSV, LaTeX) and figures from tables and fit.json\n"
    "  study      run a study (sweep of scenes) locally, on Slurm or MPI, then analyse it\n"
#ifdef YS_HAVE_PIPELINE
    "  analyze    slips, F(mu), gamma_ms and gamma_slip tables from stored runs\n"
#endif
#ifdef YS_HAVE_FITS
    "  fit        finite-size-scaling collapse of the tables (Ceres): fit.json and fit.md\n"
#endif
    "\n"
    "exit codes: 0 ok, 1 runtime failure, 2 bad input\n";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  if (std::strcmp(argv[1], "--version") == 0) {
    std::printf("yieldscale %s (%s)\n", yieldscale::kProgramVersion, yieldscale::kGitRevision);
    return 0;
  }
  const std::string command = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  try {
    if (command == "simulate") return app::simulate_command(args);
    if (command == "inspect") return app::inspect_command(args);
    if (command == "export") return app::export_command(args);
    if (command == "study") return app::study_command(args);
    if (command == "report") return app::report_command(args);
#ifdef YS_HAVE_PIPELINE
    if (command == "analyze") return pipeline::run_analyze_command(argc - 1, argv + 1);
#endif
#ifdef YS_HAVE_FITS
    if (command == "fit") return fits::run_fit_command(argc - 1, argv + 1);
#endif
    std::fprintf(stderr, "error: unknown command '%s'\n\n%s", command.c_str(), kUsage);
    return 2;
  } catch (const app::UsageError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const boost::program_options::error& e) {
    std::fprintf(stderr, "error: %s (see yieldscale %s --help)\n", e.what(), command.c_str());
    return 2;
  } catch (const sim::io::SceneError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const sim::io::FormatError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
