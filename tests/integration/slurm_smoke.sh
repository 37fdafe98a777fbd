#!/usr/bin/env bash
# Smoke test of the local Slurm harness: start it, run a 4-task job array,
# check each task's output, requeue one finished task and check it runs again.
# Exit 0 on success; non-zero with a message otherwise. Stops the cluster on
# exit when this test started it (a cluster that was already up is left up).
#
#   tests/integration/slurm_smoke.sh          (root; installs slurm/munge if missing)
set -euo pipefail

root=$(cd "$(dirname "$0")/../.." && pwd)
harness=$root/scripts/slurm-local.sh
export YS_SLURM_DIR=${YS_SLURM_DIR:-/tmp/ys-slurm}
JOB_TIMEOUT=${YS_SMOKE_TIMEOUT:-90}

work=$(mktemp -d /tmp/ys-slurm-smoke.XXXXXX)
started=0
fail() {
  echo "slurm_smoke: FAIL: $*" >&2
  if [ -n "${SLURM_CONF:-}" ]; then
    squeue -t all >&2 || true
    if [ -n "${jobid:-}" ]; then scontrol show job "$jobid" >&2 || true; fi
  fi
  for f in "$YS_SLURM_DIR"/log/slurmctld.log "$YS_SLURM_DIR"/log/slurmd.log; do
    [ -f "$f" ] && { echo "----- tail $f" >&2; tail -n 15 "$f" >&2; }
  done
  exit 1
}
cleanup() {
  local rc=$?
  if [ "$started" = 1 ]; then "$harness" stop || true; fi
  rm -rf "$work"
  exit "$rc"
}
trap cleanup EXIT

t0=$(date +%s)
if "$harness" status >/dev/null 2>&1; then
  echo "slurm_smoke: using the cluster already running in $YS_SLURM_DIR"
else
  started=1
  "$harness" start >/dev/null || fail "scripts/slurm-local.sh start failed"
fi
# shellcheck disable=SC1091
source "$YS_SLURM_DIR/env.sh"
[ -f "$SLURM_CONF" ] || fail "no SLURM_CONF at $SLURM_CONF"
echo "slurm_smoke: cluster up in $(($(date +%s) - t0)) s"

# task_state JOB_TASK: the state of one array task (finished ones stay listed for MinJobAge).
task_state() { squeue -h -t all -j "$1" -o %T 2>/dev/null | head -n 1; }

# wait_done JOB: until no task of the job is pending/running/completing.
wait_done() {
  local deadline=$(($(date +%s) + JOB_TIMEOUT)) active
  while [ "$(date +%s)" -lt "$deadline" ]; do
    active=$(squeue -h -j "$1" -t PENDING,RUNNING,CONFIGURING,COMPLETING,REQUEUED,RESIZING,SUSPENDED -o %i 2>/dev/null | wc -l)
    [ "$active" -eq 0 ] && return 0
    sleep 0.5
  done
  fail "job $1 still active after ${JOB_TIMEOUT}s"
}

cat >"$work/task.sh" <<'EOF'
#!/bin/bash
#SBATCH --job-name=ys-smoke
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.log
echo "$SLURM_ARRAY_TASK_ID" > "out.$SLURM_ARRAY_TASK_ID"
echo "$SLURM_ARRAY_JOB_ID $SLURM_ARRAY_TASK_ID ${SLURM_RESTART_COUNT:-0}" >> "runs.$SLURM_ARRAY_TASK_ID"
EOF

# 1. a 4-task array
jobid=$(sbatch --parsable --chdir="$work" --array=0-3 "$work/task.sh") || fail "sbatch failed"
jobid=${jobid%%;*}
[[ "$jobid" =~ ^[0-9]+$ ]] || fail "sbatch printed '$jobid', not a job id"
echo "slurm_smoke: submitted array job $jobid"
wait_done "$jobid"
for i in 0 1 2 3; do
  [ -f "$work/out.$i" ] || fail "task $i wrote no out.$i"
  [ "$(cat "$work/out.$i")" = "$i" ] || fail "out.$i holds '$(cat "$work/out.$i")', not $i"
  st=$(task_state "${jobid}_$i")
  [ "$st" = COMPLETED ] || fail "task ${jobid}_$i ended $st, not COMPLETED"
  read -r aj at _ <"$work/runs.$i"
  [ "$aj" = "$jobid" ] || fail "task $i saw SLURM_ARRAY_JOB_ID=$aj"
  [ "$at" = "$i" ] || fail "task $i saw SLURM_ARRAY_JOB_ID=$aj TASK_ID=$at"
done
echo "slurm_smoke: 4 tasks COMPLETED with the right outputs ($(($(date +%s) - t0)) s)"

# 2. requeue one finished task: it runs again (after cred_expire, 10 s here), others do not
rm -f "$work/out.2"
scontrol requeue "${jobid}_2" || fail "scontrol requeue ${jobid}_2 failed"
st=$(task_state "${jobid}_2")
case "$st" in
  PENDING | REQUEUED | RUNNING | COMPLETING | COMPLETED) ;;
  *) fail "after requeue task 2 is $st" ;;
esac
deadline=$(($(date +%s) + JOB_TIMEOUT))
while [ "$(wc -l <"$work/runs.2")" -lt 2 ] || [ "$(task_state "${jobid}_2")" != COMPLETED ]; do
  [ "$(date +%s)" -lt "$deadline" ] || fail "requeued task 2 did not run again within ${JOB_TIMEOUT}s (state $(task_state "${jobid}_2"))"
  sleep 0.5
done
[ "$(cat "$work/out.2")" = 2 ] || fail "requeued task 2 did not rewrite out.2"
restarts=$(scontrol show job "${jobid}_2" | sed -n 's/.*Restarts=\([0-9]*\).*/\1/p')
[ "$restarts" = 1 ] || fail "task 2 Restarts=$restarts, expected 1"
[ "$(tail -n 1 "$work/runs.2" | cut -d' ' -f3)" = 1 ] || fail "SLURM_RESTART_COUNT in the rerun is not 1"
for i in 0 1 3; do
  [ "$(wc -l <"$work/runs.$i")" -eq 1 ] || fail "task $i ran more than once"
done
echo "slurm_smoke: requeued task ${jobid}_2 ran again (Restarts=1) ($(($(date +%s) - t0)) s)"
echo "slurm_smoke: 1 passed, 0 failed"
