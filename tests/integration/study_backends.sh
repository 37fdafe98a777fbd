#!/usr/bin/env bash
# Real-engine test of the study backends: the same tiny study run by the local pool, as a Slurm
# job array on a one-node Slurm started here (scripts/slurm-local.sh), and under
# `mpirun -np 2` (scripts/mpi-local.sh) must give bitwise the same run files.
#
#   tests/integration/study_backends.sh BUILD_DIR     (root; installs Slurm/OpenMPI if missing)
set -uo pipefail

root=$(cd "$(dirname "$0")/../.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
bin="$build/yieldscale"
work=$(mktemp -d /tmp/ys-backends.XXXXXX)
passed=0
failed=0
cleanup() {
  "$root/scripts/slurm-local.sh" stop >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT
check() {  # name, command...
  local name=$1
  shift
  if "$@"; then
    echo "study_backends: ok   $name"
    passed=$((passed + 1))
  else
    echo "study_backends: FAIL $name" >&2
    failed=$((failed + 1))
  fi
}

cat > "$work/tiny.toml" <<'TOML'
[study]
name = "backends"
runs = 3
[scene]
dimension = 2
d_gamma = 1e-3
gamma_max = 0.1
[scene.output]
flush_every = 25
[sweep]
N = [16, 32]
p_tilde = [0.05]
TOML

same_runs() {  # two workspaces hold identical trajectory data
  local a=$1 b=$2 f
  [ "$(cd "$a" && find runs -name '*.h5' | sort)" = "$(cd "$b" && find runs -name '*.h5' | sort)" ] ||
    { echo "different run files in $a and $b" >&2; return 1; }
  for f in $(cd "$a" && find runs -name '*.h5' | sort); do
    h5diff -q "$a/$f" "$b/$f" /observables || { echo "observables differ: $f" >&2; return 1; }
    h5diff -q "$a/$f" "$b/$f" /particles || { echo "particles differ: $f" >&2; return 1; }
  done
}

"$bin" study "$work/tiny.toml" --out "$work/local" -j 2 --no-analysis --quiet
check "local backend completes" "$bin" study "$work/tiny.toml" --out "$work/local" --collect --no-analysis

# Slurm: submit the array, wait for it, then check.
if "$root/scripts/slurm-local.sh" start >"$work/slurm-start.log" 2>&1; then
  # shellcheck disable=SC1091
  source "${YS_SLURM_DIR:-/tmp/ys-slurm}/env.sh"
  job=$("$bin" study "$work/tiny.toml" --out "$work/slurm" --backend slurm --tasks 4 --quiet | tail -n 1)
  for _ in $(seq 1 240); do
    [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break
    sleep 0.5
  done
  check "slurm array completes every run" "$bin" study "$work/tiny.toml" --out "$work/slurm" --collect --no-analysis
  check "slurm runs equal local runs" same_runs "$work/local" "$work/slurm"
  "$root/scripts/slurm-local.sh" stop >/dev/null 2>&1
else
  cat "$work/slurm-start.log" >&2
  check "slurm starts" false
fi

# MPI: two ranks take the runs round-robin; rank 0 waits for all.
if "$root/scripts/mpi-local.sh" check >/dev/null 2>&1; then
  # shellcheck disable=SC1091
  source "$root/scripts/mpi-local.sh"
  ys_mpirun -np 2 "$bin" study "$work/tiny.toml" --out "$work/mpi" --backend mpi --no-analysis \
    --quiet </dev/null >"$work/mpi.log" 2>&1 || cat "$work/mpi.log" >&2
  check "mpi ranks complete every run" "$bin" study "$work/tiny.toml" --out "$work/mpi" --collect --no-analysis
  check "mpi runs equal local runs" same_runs "$work/local" "$work/mpi"
else
  check "mpirun available" false
fi

echo "study_backends: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
