#!/usr/bin/env bash
# OpenMPI on this machine, for integration tests of the MPI backend.
#
#   scripts/mpi-local.sh check   install openmpi-bin if missing, then check that
#                                mpirun starts 2 ranks here (as root, in a
#                                container) with the flags below; prints them
#   scripts/mpi-local.sh flags   print the flags only (for: mpirun $(... flags) ...)
#   scripts/mpi-local.sh env     print export lines (MPIRUN_FLAGS, root override)
#
# Or source it from bash to get the function ys_mpirun (mpirun with the flags)
# and MPIRUN_FLAGS:   source scripts/mpi-local.sh; ys_mpirun -np 2 ./prog
#
# The flags (see docs/cluster.md for why each one):
#   --allow-run-as-root          CI and containers run as root; mpirun refuses without it
#   --oversubscribe              more ranks than the 2 cores is allowed (no slot errors)
#   --bind-to none               no core binding (pointless when oversubscribed)
#   --mca plm isolated           single node: launch local daemons only, never ssh/rsh
#                                and never srun (even inside a Slurm job)
#   --mca pml ob1 --mca btl self,vader
#                                shared memory only: no UCX/InfiniBand/OFI probing
#   --mca btl_vader_single_copy_mechanism none
#                                no CMA (process_vm_readv needs ptrace rights that
#                                container seccomp profiles often deny)
MPIRUN_FLAGS="--allow-run-as-root --oversubscribe --bind-to none --mca plm isolated --mca pml ob1 --mca btl self,vader --mca btl_vader_single_copy_mechanism none"
export MPIRUN_FLAGS

ys_mpirun() {
  # shellcheck disable=SC2086
  OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun $MPIRUN_FLAGS "$@"
}

# Sourced: provide the function and the variable, run nothing.
if [ "${BASH_SOURCE[0]}" != "$0" ]; then
  return 0
fi

set -euo pipefail

log() { echo "mpi-local: $*" >&2; }
die() {
  log "error: $*"
  exit 1
}

ensure_packages() {
  local missing=() t0
  dpkg-query -W -f='${Status}' openmpi-bin 2>/dev/null | grep -q "install ok installed" || missing+=(openmpi-bin)
  [ ${#missing[@]} -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || die "need root to install: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  t0=$(date +%s)
  if apt-cache policy "${missing[@]}" 2>/dev/null | grep -q "Candidate: (none)" ||
    [ -z "$(apt-cache policy "${missing[0]}" 2>/dev/null)" ]; then
    log "apt-get update"
    apt-get update -qq </dev/null
  fi
  log "installing: ${missing[*]}"
  apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null >&2 || die "apt-get install failed"
  log "installed in $(($(date +%s) - t0)) s"
}

# A real MPI program (MPI_Init + Allreduce + Finalize) built against the
# runtime library alone: Open MPI's handles are addresses of exported globals,
# so no mpi.h (libopenmpi-dev) is needed. Skipped when there is no C compiler.
mpi_program_check() {
  local tmp=$1 lib
  command -v cc >/dev/null 2>&1 || {
    log "no C compiler: skipping the MPI_Allreduce check"
    return 0
  }
  lib=$(find /usr/lib -name libmpi.so.40 2>/dev/null | head -n 1)
  [ -n "$lib" ] || {
    log "no libmpi.so.40: skipping the MPI_Allreduce check"
    return 0
  }
  cat >"$tmp/allreduce.c" <<'EOF'
#include <stdio.h>
typedef void *MPI_Comm, *MPI_Datatype, *MPI_Op;
extern char ompi_mpi_comm_world[], ompi_mpi_int[], ompi_mpi_op_sum[];
int MPI_Init(int *, char ***);
int MPI_Finalize(void);
int MPI_Comm_rank(MPI_Comm, int *);
int MPI_Comm_size(MPI_Comm, int *);
int MPI_Allreduce(const void *, void *, int, MPI_Datatype, MPI_Op, MPI_Comm);
int main(int argc, char **argv) {
  int r = -1, s = -1, x, sum = -1;
  if (MPI_Init(&argc, &argv)) return 1;
  MPI_Comm_rank(ompi_mpi_comm_world, &r);
  MPI_Comm_size(ompi_mpi_comm_world, &s);
  x = r + 1;
  if (MPI_Allreduce(&x, &sum, 1, ompi_mpi_int, ompi_mpi_op_sum, ompi_mpi_comm_world)) return 2;
  printf("rank %d of %d: allreduce sum %d\n", r, s, sum);
  MPI_Finalize();
  return sum == s * (s + 1) / 2 ? 0 : 3;
}
EOF
  cc -O1 -o "$tmp/allreduce" "$tmp/allreduce.c" "$lib" 2>"$tmp/cc.log" || {
    cat "$tmp/cc.log" >&2
    die "could not build the MPI_Allreduce check program"
  }
  ys_mpirun -np 2 "$tmp/allreduce" </dev/null >"$tmp/allreduce.out" 2>&1 || {
    cat "$tmp/allreduce.out" >&2
    die "MPI_Allreduce over 2 ranks failed with: mpirun $MPIRUN_FLAGS"
  }
  [ "$(grep -c 'allreduce sum 3' "$tmp/allreduce.out")" -eq 2 ] || {
    cat "$tmp/allreduce.out" >&2
    die "MPI_Allreduce gave a wrong result"
  }
  log "MPI_Init/Allreduce/Finalize over 2 ranks: ok"
}

do_check() {
  local tmp t0 out
  ensure_packages
  command -v mpirun >/dev/null 2>&1 || die "no mpirun after installing openmpi-bin"
  tmp=$(mktemp -d /tmp/ys-mpi-check.XXXXXX)
  # shellcheck disable=SC2064
  trap "rm -rf '$tmp'" EXIT
  log "$(mpirun --version 2>/dev/null | head -n 1)"
  t0=$(date +%s.%N)
  out=$(ys_mpirun -np 2 env </dev/null 2>&1) || {
    echo "$out" >&2
    die "mpirun -np 2 env failed with: mpirun $MPIRUN_FLAGS"
  }
  [ "$(grep -c '^OMPI_COMM_WORLD_RANK=' <<<"$out")" -eq 2 ] || {
    echo "$out" >&2
    die "mpirun -np 2 env did not show 2 ranks"
  }
  if ! grep -q '^OMPI_COMM_WORLD_RANK=0$' <<<"$out" || ! grep -q '^OMPI_COMM_WORLD_RANK=1$' <<<"$out"; then
    die "ranks 0 and 1 not both seen"
  fi
  log "mpirun -np 2 env: ranks 0 and 1 ($(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN {printf "%.2f", b - a}') s)"
  mpi_program_check "$tmp"
  echo "MPIRUN_FLAGS=\"$MPIRUN_FLAGS\""
}

case "${1:-}" in
  check) do_check ;;
  flags) echo "$MPIRUN_FLAGS" ;;
  env)
    echo "export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1"
    echo "export MPIRUN_FLAGS=\"$MPIRUN_FLAGS\""
    ;;
  *)
    echo "usage: $0 check|flags|env   (or: source $0; ys_mpirun -np 2 PROG)" >&2
    exit 2
    ;;
esac
