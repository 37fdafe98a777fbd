# Shared plumbing of the benchmark wrappers (sourced, not run). The wrapper sets `name` (for
# messages), `build` and `results` first, then calls, in order:
#   bench_check_python      Debian's python3 with h5py and numpy, as $python
#   bench_private_exe       builds yieldscale in $build if missing and copies it into $work
#                           (a fresh temporary folder, removed on exit), as $exe
#   bench_run_driver ARGS   runs the Python driver in the background, stops it on Ctrl-C or kill,
#                           and fails if it fails (the driver says what it wrote)
# shellcheck shell=bash

die() { echo "$name: error: $*" >&2; exit 1; }

python=/usr/bin/python3   # Debian's, with python3-h5py and python3-numpy

bench_check_python() {
  [[ -d "$build" ]] || die "build directory '$build' does not exist"
  [[ -x "$python" ]] || die "$python not found (apt-get install python3)"
  "$python" -c 'import h5py, numpy' 2>/dev/null ||
    die "$python lacks h5py/numpy (apt-get install python3-h5py python3-numpy)"
}

bench_private_exe() {
  if [[ ! -x "$build/yieldscale" ]]; then
    echo "$name: building yieldscale in $build" >&2
    cmake --build "$build" -j2 --target yieldscale >&2 || die "building yieldscale failed"
  fi
  work="$(mktemp -d "${TMPDIR:-/tmp}/$name.XXXXXX")"
  trap 'rm -rf "$work"' EXIT
  # A private copy, so that a rebuild in the tree during the benchmark cannot touch it.
  for try in 1 2 3 4 5 6; do
    cp "$build/yieldscale" "$work/yieldscale" && "$work/yieldscale" --help >/dev/null 2>&1 && break
    [[ $try -eq 6 ]] && die "$build/yieldscale does not run"
    sleep 20
  done
  exe="$work/yieldscale"
}

bench_run_driver() {
  mkdir -p "$(dirname "$results")"
  "$python" "$@" &
  local child=$!
  # Stop the driver (which stops its own child) on Ctrl-C or kill, then clean up.
  trap 'kill -TERM "$child" 2>/dev/null; wait "$child" 2>/dev/null; exit 130' INT TERM
  # The driver itself says what it wrote (nothing after --help).
  wait "$child" || die "benchmark failed (see the message above)"
}
