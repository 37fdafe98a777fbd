#!/usr/bin/env bash
# Cost of a yieldscale strain step against N (2D, p~ = 0.05: N = 64 ... 4096) and against p~
# (2D, N = 256: p~ = 0.1 ... 3e-4), with power-law fits: cost ~ N^a, iterations ~ p~^-b.
# Writes tests/bench/results/cost_scaling.md.
#
# usage: tests/bench/cost_scaling.sh [BUILD_DIR] [-- extra options of cost_scaling.py]
#   BUILD_DIR   yieldscale build directory (default /work/main/build); yieldscale is built
#               there if missing
#   env RESULTS report path (default tests/bench/results/cost_scaling.md)
# A few minutes on 2 cores. Details: docs/benchmarks.md.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
name=cost_scaling.sh
# shellcheck source=bench_env.sh
source "$here/bench_env.sh"
repo="$(cd "$here/../.." && pwd)"
build="${1:-/work/main/build}"
[[ $# -gt 0 ]] && shift
[[ "${1:-}" == "--" ]] && shift
results="${RESULTS:-$repo/tests/bench/results/cost_scaling.md}"

bench_check_python

bench_private_exe

bench_run_driver "$here/cost_scaling.py" --build "$build" --exe "$exe" --work "$work" \
  --out "$results" "$@"
