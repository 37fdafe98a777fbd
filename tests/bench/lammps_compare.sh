#!/usr/bin/env bash
# yieldscale against LAMMPS (the shared reference scripts) on the same packings: CPU and wall
# time per strain step, force evaluations per step, mu(gamma) before the first plastic event,
# and where LAMMPS's time goes. Writes tests/bench/results/lammps_compare.md.
#
# usage: tests/bench/lammps_compare.sh [BUILD_DIR] [-- extra options of lammps_compare.py]
#   BUILD_DIR   yieldscale build directory (default /work/main/build); yieldscale is built
#               there if missing
#   env LAMMPS_SCRIPTS  folder with in.aqs2d, in.aqs3d, relax.inc, make_table.py
#                       (default /work/shared/lammps)
#   env RESULTS         report path (default tests/bench/results/lammps_compare.md)
# Installs the Debian package `lammps` if `lmp` is missing. About 10 minutes on 2 cores.
# Details: docs/benchmarks.md.
set -euo pipefail

die() { echo "lammps_compare.sh: error: $*" >&2; exit 1; }

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${1:-/work/main/build}"
[[ $# -gt 0 ]] && shift
[[ "${1:-}" == "--" ]] && shift
scripts="${LAMMPS_SCRIPTS:-/work/shared/lammps}"
results="${RESULTS:-$repo/tests/bench/results/lammps_compare.md}"
python=/usr/bin/python3   # Debian's, with python3-h5py and python3-numpy

[[ -d "$build" ]] || die "build directory '$build' does not exist"
[[ -x "$python" ]] || die "$python not found (apt-get install python3)"
"$python" -c 'import h5py, numpy' 2>/dev/null ||
  die "$python lacks h5py/numpy (apt-get install python3-h5py python3-numpy)"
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

if [[ ! -x "$build/yieldscale" ]]; then
  echo "lammps_compare.sh: building yieldscale in $build" >&2
  cmake --build "$build" -j2 --target yieldscale >&2 || die "building yieldscale failed"
fi

work="$(mktemp -d "${TMPDIR:-/tmp}/lammps_compare.XXXXXX")"
trap 'rm -rf "$work"' EXIT

# Run a private copy, so that a rebuild in the tree during the benchmark cannot touch it.
for try in 1 2 3 4 5 6; do
  cp "$build/yieldscale" "$work/yieldscale" && "$work/yieldscale" --help >/dev/null 2>&1 && break
  [[ $try -eq 6 ]] && die "$build/yieldscale does not run"
  sleep 20
done

mkdir -p "$(dirname "$results")"
"$python" "$here/lammps_compare.py" --build "$build" --exe "$work/yieldscale" --work "$work" \
  --out "$results" --lammps-scripts "$scripts" "$@" &
child=$!
# Stop the driver (which stops its own child) on Ctrl-C or kill, then clean up.
trap 'kill -TERM "$child" 2>/dev/null; wait "$child" 2>/dev/null; exit 130' INT TERM
wait "$child" || die "benchmark failed (see the message above)"
echo "lammps_compare.sh: wrote $results" >&2
