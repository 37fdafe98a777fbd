#!/usr/bin/env bash
# Smoke test of the local OpenMPI harness: 2 ranks each write their
# OMPI_COMM_WORLD_RANK/SIZE to a file of their own; both must appear.
#
#   tests/integration/mpi_smoke.sh          (root; installs openmpi-bin if missing)
set -euo pipefail

root=$(cd "$(dirname "$0")/../.." && pwd)
fail() {
  echo "mpi_smoke: FAIL: $*" >&2
  exit 1
}

"$root/scripts/mpi-local.sh" check >/dev/null || fail "scripts/mpi-local.sh check failed"
# shellcheck disable=SC1091
source "$root/scripts/mpi-local.sh"

work=$(mktemp -d /tmp/ys-mpi-smoke.XXXXXX)
trap 'rm -rf "$work"' EXIT

# shellcheck disable=SC2016 # expanded by each rank's shell
ys_mpirun -np 2 sh -c 'echo "$OMPI_COMM_WORLD_RANK $OMPI_COMM_WORLD_SIZE" > "$1/rank.$OMPI_COMM_WORLD_RANK"' \
  sh "$work" </dev/null >"$work/mpirun.log" 2>&1 || {
  cat "$work/mpirun.log" >&2
  fail "mpirun -np 2 failed (flags: $MPIRUN_FLAGS)"
}
for r in 0 1; do
  [ -f "$work/rank.$r" ] || fail "rank $r wrote no file"
  [ "$(cat "$work/rank.$r")" = "$r 2" ] || fail "rank.$r holds '$(cat "$work/rank.$r")', not '$r 2'"
done
n=$(find "$work" -name 'rank.*' | wc -l)
[ "$n" -eq 2 ] || fail "$n rank files, not 2"
echo "mpi_smoke: ranks 0 and 1 of 2 reported"
echo "mpi_smoke: 1 passed, 0 failed"
