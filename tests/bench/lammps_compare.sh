#!/usr/bin/env bash
# yieldscale against LAMMPS (the shared reference scripts) on the same packings: CPU and wall
# time per strain step, force evaluations per step, mu(gamma) before the first plastic event,
# and where LAMMPS's time goes. Writes tests/bench/results/lammps_compare.md.
#
# usage: tests/bench/lammps_compare.sh [BUILD_DIR] [-- extra options of lammps_compare.py]
#   BUILD_DIR   yieldscale build directory (default /work/main/build); yieldscale and
#               sim_bench (the force-kernel row) are built there if missing
#   env LAMMPS_SCRIPTS  folder with in.aqs2d, in.aqs3d, relax.inc, make_table.py
#                       (default /work/shared/lammps)
#   env RESULTS         report path (default tests/bench/results/lammps_compare.md)
# Installs the Debian package `lammps` if `lmp` is missing. About 20 minutes on 2 cores
# (six packings per case: --packings K after -- sets K).
# Details: docs/benchmarks.md.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
name=lammps_compare.sh
# shellcheck source=bench_env.sh
source "$here/bench_env.sh"
repo="$(cd "$here/../.." && pwd)"
build="${1:-/work/main/build}"
[[ $# -gt 0 ]] && shift
[[ "${1:-}" == "--" ]] && shift
scripts="${LAMMPS_SCRIPTS:-/work/shared/lammps}"
results="${RESULTS:-$repo/tests/bench/results/lammps_compare.md}"

bench_check_python
for f in in.aqs2d in.aqs3d relax.inc make_table.py; do
  [[ -f "$scripts/$f" ]] || die "$scripts/$f not found (set LAMMPS_SCRIPTS)"
done

if ! command -v lmp >/dev/null 2>&1; then
  echo "lammps_compare.sh: installing the Debian package lammps" >&2
  sudo=""
  [[ $(id -u) -eq 0 ]] || sudo="sudo"
  $sudo apt-get install -y lammps >&2 || { $sudo apt-get update >&2 &&
    $sudo apt-get install -y lammps >&2; } || die "could not install lammps with apt-get"
  command -v lmp >/dev/null 2>&1 || die "lammps installed but 'lmp' is not on PATH"
fi

bench_private_exe

# The report's row for yieldscale's force kernel comes from sim_bench (an EXCLUDE_FROM_ALL
# target, so `make build` leaves it out): built here if missing. Without it the row is left out.
if [[ ! -x "$build/tests/sim_bench" ]]; then
  echo "$name: building sim_bench in $build (for the force-kernel row)" >&2
  cmake --build "$build" -j2 --target sim_bench >&2 ||
    echo "$name: warning: could not build sim_bench; the report leaves out the kernel row" >&2
fi

bench_run_driver "$here/lammps_compare.py" --build "$build" --exe "$exe" --work "$work" \
  --out "$results" --lammps-scripts "$scripts" "$@"
