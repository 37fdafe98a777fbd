// `yieldscale fit`: the command-line front of the scaling fits.
//
//   yieldscale fit TABLES_DIR --out DIR [options]   (yieldscale fit --help for all of them)
//
// Reads F.csv, gamma_slip.csv, gamma_ms.csv (whichever exist) and, when present, the per-run
// layer per_run.h5 from TABLES_DIR; fits each (d, p~) group (fit_study.h) and writes fit.json
// and fit.md into DIR (fit_output.h). argv[0] is the subcommand name ("fit"). Prints a summary
// to stdout and errors to stderr; progress goes to stderr unless --quiet. Returns the exit code:
// 0 fits done (whatever their statuses, which are results), 1 runtime failure, 2 bad input (an
// option, a table, or data that cannot be fitted at all, such as a single system size), with a
// message naming the problem. Never calls exit().
#pragma once

namespace fits {

int run_fit_command(int argc, char** argv);

}  // namespace fits
