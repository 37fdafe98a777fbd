// `yieldscale analyze`: the command-line front of archive analysis (archive.h).
//
//   yieldscale analyze RUNS... --out DIR [--study FILE] [--set key=value ...] [--jobs N]
//                      [--strict] [--no-cache] [--quiet]
//
// argv[0] is the subcommand name ("analyze"); the options follow. Prints the summary to stdout
// and errors to stderr; progress goes to stderr when it is a terminal. Returns the exit code:
// 0 tables written, 1 runtime failure, 2 bad input (options, settings, no usable run, runs refused
// as mixed, or --strict with anything skipped). Never calls exit().
#pragma once

namespace pipeline {

int run_analyze_command(int argc, char** argv);

}  // namespace pipeline
