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

die() { echo "cost_scaling.sh: error: $*" >&2; exit 1; }

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${1:-/work/main/build}"
[[ $# -gt 0 ]] && shift
[[ "${1:-}" == "--" ]] && shift
results="${RESULTS:-$repo/tests/bench/results/cost_scaling.md}"
python=/usr/bin/python3   # Debian's, with python3-h5py and python3-numpy

[[ -d "$build" ]] || die "build directory '$build' does not exist"
[[ -x "$python" ]] || die "$python not found (apt-get install python3)"
"$python" -c 'import h5py, numpy' 2>/dev/null ||
  die "$python lacks h5py/numpy (apt-get install python3-h5py python3-numpy)"

if [[ ! -x "$build/yieldscale" ]]; then
  echo "cost_scaling.sh: building yieldscale in $build" >&2
  cmake --build "$build" -j2 --target yieldscale >&2 || die "building yieldscale failed"
fi

work="$(mktemp -d "${TMPDIR:-/tmp}/cost_scaling.XXXXXX")"
trap 'rm -rf "$work"' EXIT

# Run a private copy, so that a rebuild in the tree during the benchmark cannot touch it.
for try in 1 2 3 4 5 6; do
  cp "$build/yieldscale" "$work/yieldscale" && "$work/yieldscale" --help >/dev/null 2>&1 && break
  [[ $try -eq 6 ]] && die "$build/yieldscale does not run"
  sleep 20
done

mkdir -p "$(dirname "$results")"
"$python" "$here/cost_scaling.py" --build "$build" --exe "$work/yieldscale" --work "$work" \
  --out "$results" "$@" &
child=$!
# Stop the driver (which stops its own child) on Ctrl-C or kill, then clean up.
trap 'kill -TERM "$child" 2>/dev/null; wait "$child" 2>/dev/null; exit 130' INT TERM
wait "$child" || die "benchmark failed (see the message above)"
echo "cost_scaling.sh: wrote $results" >&2
