#!/usr/bin/env bash
# A real single-node Slurm (munged + slurmctld + slurmd) on this machine, for
# integration tests of the job-array backend.
#
#   scripts/slurm-local.sh start    install what is missing, write a private
#                                   config, start the daemons, wait for idle
#   scripts/slurm-local.sh stop     cancel jobs, stop the daemons it started
#                                   (pid files), remove its folder
#   scripts/slurm-local.sh status   sinfo + squeue (exit 1 when not running)
#   scripts/slurm-local.sh env      print the export line for client commands
#
# Everything lives under $YS_SLURM_DIR (default /tmp/ys-slurm); nothing under
# /etc is written. Client commands find the cluster through SLURM_CONF:
#   source "$YS_SLURM_DIR/env.sh"      (or: eval "$(scripts/slurm-local.sh env)")
#
# Environment:
#   YS_SLURM_DIR        state/config/log folder            (/tmp/ys-slurm)
#   YS_SLURM_TIMEOUT    seconds to wait for the node idle  (60)
#   YS_SLURMCTLD_PORT   slurmctld port                     (16817)
#   YS_SLURMD_PORT      slurmd port                        (16818)
#   YS_SLURM_KEEP=1     stop leaves the folder (logs) in place
# Needs root (daemons run as root; SlurmUser=root). No systemd is used.
set -euo pipefail

DIR=${YS_SLURM_DIR:-/tmp/ys-slurm}
TIMEOUT=${YS_SLURM_TIMEOUT:-60}
CTLD_PORT=${YS_SLURMCTLD_PORT:-16817}
SLURMD_PORT=${YS_SLURMD_PORT:-16818}
CONF=$DIR/etc/slurm.conf
RUN=$DIR/run
LOG=$DIR/log
MUNGE_SOCKET=$RUN/munge/munge.socket.2
NODE=$(hostname -s)
PACKAGES=(munge slurmctld slurmd slurm-client)

log() { echo "slurm-local: $*" >&2; }
die() {
  log "error: $*"
  exit 1
}

# ---------------------------------------------------------------- install
ensure_packages() {
  local missing=() p t0
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || die "need root to install: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  t0=$(date +%s)
  # Update the lists once, only when apt does not know a candidate yet.
  if apt-cache policy "${missing[@]}" 2>/dev/null | grep -q "Candidate: (none)" ||
    [ -z "$(apt-cache policy "${missing[0]}" 2>/dev/null)" ]; then
    log "apt-get update"
    apt-get update -qq </dev/null
  fi
  log "installing: ${missing[*]}"
  mkdir -p "$LOG"
  apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null >"$LOG/apt.log" 2>&1 ||
    {
      tail -n 30 "$LOG/apt.log" >&2
      die "apt-get install failed"
    }
  log "installed in $(($(date +%s) - t0)) s"
}

# ---------------------------------------------------------------- pids
# pid_alive FILE NAME: the pid in FILE is running and its command is NAME.
pid_alive() {
  local f=$1 name=$2 pid
  [ -s "$f" ] || return 1
  pid=$(tr -dc 0-9 <"$f")
  [ -n "$pid" ] && [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = "$name" ]
}

stop_pid() {
  local f=$1 name=$2 pid _
  pid_alive "$f" "$name" || {
    rm -f "$f"
    return 0
  }
  pid=$(tr -dc 0-9 <"$f")
  kill -TERM "$pid" 2>/dev/null || true
  for _ in $(seq 1 50); do
    [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$name" ] || break
    sleep 0.2
  done
  if [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$name" ]; then
    log "$name ($pid) ignored TERM for 10 s: KILL"
    kill -KILL "$pid" 2>/dev/null || true
  fi
  rm -f "$f"
}

all_running() {
  pid_alive "$RUN/munged.pid" munged && pid_alive "$RUN/slurmctld.pid" slurmctld &&
    pid_alive "$RUN/slurmd.pid" slurmd
}

# ---------------------------------------------------------------- config
node_line() {
  # slurmd -C reports the hardware; the config takes its layout when its CPU
  # count agrees with what this process may use (nproc), else just CPUs=.
  local c cpus mem nproc_n layout=""
  c=$(slurmd -C 2>/dev/null | head -n 1 || true)
  cpus=$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$c")
  mem=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$c")
  nproc_n=$(nproc)
  [ -n "$mem" ] || mem=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024))
  # Leave a margin (10%, at least 256 MB) so the node never drains on "Low RealMemory".
  local margin=$((mem / 10))
  [ "$margin" -lt 256 ] && margin=256
  mem=$((mem - margin))
  [ "$mem" -lt 256 ] && mem=256
  if [ -n "$cpus" ] && [ "$cpus" = "$nproc_n" ]; then
    layout=$(grep -o 'Boards=[0-9]* SocketsPerBoard=[0-9]* CoresPerSocket=[0-9]* ThreadsPerCore=[0-9]*' <<<"$c" || true)
  fi
  echo "NodeName=$NODE NodeAddr=127.0.0.1 NodeHostname=$NODE CPUs=$nproc_n ${layout:+$layout }RealMemory=$mem State=UNKNOWN"
}

write_config() {
  mkdir -p "$DIR/etc" "$RUN/munge" "$LOG" "$DIR/state/ctld" "$DIR/state/slurmd" "$DIR/munge"
  chmod 755 "$RUN/munge" # clients connect to the socket in it
  chmod 700 "$DIR/munge"  # the key
  cat >"$CONF" <<EOF
# Written by scripts/slurm-local.sh: one node on 127.0.0.1, no accounting.
ClusterName=ys-local
SlurmctldHost=$NODE(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
# cred_expire also sets how long a requeued job waits before it may run again
# (default 120 s); short here so requeue tests finish quickly.
AuthInfo=socket=$MUNGE_SOCKET,cred_expire=${YS_SLURM_CRED_EXPIRE:-10}
CredType=cred/munge
StateSaveLocation=$DIR/state/ctld
SlurmdSpoolDir=$DIR/state/slurmd
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# Containers: no cgroups, no systemd.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
SwitchType=switch/none
SchedulerType=sched/backfill
# A tiny test cluster: schedule every second, not every 30-60 s (a requeued
# task becomes eligible by time, not by an event, so this bounds its wait).
SchedulerParameters=sched_interval=1,bf_interval=1
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
ReturnToService=2
# Finished jobs stay visible to 'squeue -t all' / 'scontrol show job' for 5 min.
MinJobAge=300
SlurmdTimeout=60
InactiveLimit=0
KillWait=5
$(node_line)
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
  cat >"$DIR/env.sh" <<EOF
# source this file to point sbatch/squeue/scontrol at the local cluster
export SLURM_CONF=$CONF
EOF
}

ensure_munge_key() {
  local key=$DIR/munge/munge.key
  [ -s "$key" ] && return 0
  if command -v mungekey >/dev/null 2>&1; then
    mungekey --create --keyfile="$key" >/dev/null 2>&1 || true
  fi
  [ -s "$key" ] || dd if=/dev/urandom of="$key" bs=1024 count=1 status=none
  chmod 400 "$key"
}

# ---------------------------------------------------------------- start
tail_logs() {
  local f
  for f in "$LOG/munged.log" "$LOG/slurmctld.log" "$LOG/slurmd.log"; do
    [ -f "$f" ] || continue
    echo "----- tail $f" >&2
    tail -n 20 "$f" >&2
  done
}

fail_start() {
  log "error: $*"
  tail_logs
  do_stop_daemons
  exit 1
}

node_state() { SLURM_CONF=$CONF sinfo -h -N -n "$NODE" -o %T 2>/dev/null | head -n 1; }

wait_idle() {
  local deadline=$(($(date +%s) + TIMEOUT)) st=""
  while [ "$(date +%s)" -lt "$deadline" ]; do
    st=$(node_state || true)
    case "$st" in
      idle | mixed | allocated) return 0 ;;
    esac
    sleep 0.5
  done
  fail_start "node $NODE not idle after ${TIMEOUT}s (sinfo state: '${st:-no answer}')"
}

do_start() {
  local t0
  [ "$(id -u)" -eq 0 ] || die "run as root (the daemons run as root here)"
  if [ -d /run/systemd/system ]; then
    log "note: systemd runs here; its slurm/munge units are not used (private daemons, ports $CTLD_PORT/$SLURMD_PORT)"
  fi
  ensure_packages
  t0=$(date +%s.%N)
  if all_running && [ -f "$CONF" ] && [ -n "$(node_state)" ]; then
    log "already running ($DIR)"
    print_env
    return 0
  fi
  # Partly up (a crash, an earlier failure): start again from scratch.
  do_stop_daemons
  local port
  for port in "$CTLD_PORT" "$SLURMD_PORT"; do
    if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
      die "port $port is in use (another Slurm?): set YS_SLURMCTLD_PORT / YS_SLURMD_PORT"
    fi
  done
  rm -rf "$DIR/state" "$RUN"
  write_config
  ensure_munge_key
  : >"$LOG/munged.log"

  munged --socket="$MUNGE_SOCKET" --key-file="$DIR/munge/munge.key" \
    --pid-file="$RUN/munged.pid" --log-file="$LOG/munged.log" \
    --seed-file="$DIR/munge/munged.seed" --force </dev/null ||
    fail_start "munged did not start"
  local _
  for _ in $(seq 1 50); do [ -S "$MUNGE_SOCKET" ] && break; sleep 0.1; done
  [ -S "$MUNGE_SOCKET" ] || fail_start "munged socket $MUNGE_SOCKET did not appear"
  munge -n --socket="$MUNGE_SOCKET" | unmunge --socket="$MUNGE_SOCKET" >/dev/null ||
    fail_start "munge credential round trip failed"

  export SLURM_CONF=$CONF
  # -c: no state from an earlier run; -i: ignore state-file errors.
  slurmctld -c -i </dev/null >>"$LOG/slurmctld.log" 2>&1 || fail_start "slurmctld did not start"
  slurmd -N "$NODE" </dev/null >>"$LOG/slurmd.log" 2>&1 || fail_start "slurmd did not start"
  for _ in $(seq 1 50); do
    pid_alive "$RUN/slurmctld.pid" slurmctld && pid_alive "$RUN/slurmd.pid" slurmd && break
    sleep 0.1
  done
  pid_alive "$RUN/slurmctld.pid" slurmctld || fail_start "slurmctld exited"
  pid_alive "$RUN/slurmd.pid" slurmd || fail_start "slurmd exited"
  wait_idle
  log "up in $(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN {printf "%.1f", b - a}') s: node $NODE idle ($DIR)"
  print_env
}

print_env() { echo "export SLURM_CONF=$CONF"; }

# ---------------------------------------------------------------- stop
do_stop_daemons() {
  # Cancel jobs first so their slurmstepd processes end with them.
  if pid_alive "$RUN/slurmctld.pid" slurmctld && [ -f "$CONF" ]; then
    SLURM_CONF=$CONF scancel --quiet --full --user=root 2>/dev/null || true
    local _
    for _ in $(seq 1 40); do
      [ -z "$(SLURM_CONF=$CONF squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.25
    done
  fi
  # Each daemon takes ~2 s to exit on TERM: stop both slurm daemons at once,
  # then munged (which they use while shutting down).
  stop_pid "$RUN/slurmd.pid" slurmd &
  stop_pid "$RUN/slurmctld.pid" slurmctld &
  wait
  stop_pid "$RUN/munged.pid" munged
}

do_stop() {
  do_stop_daemons
  if [ "${YS_SLURM_KEEP:-0}" = 1 ]; then
    rm -rf "$DIR/state" "$RUN"
    log "stopped (kept $DIR)"
  else
    # Only a folder this script made (it holds etc/slurm.conf from us).
    if [ -d "$DIR" ] && { [ ! -e "$DIR/etc/slurm.conf" ] || grep -q 'slurm-local.sh' "$DIR/etc/slurm.conf"; }; then
      rm -rf "$DIR"
    fi
    log "stopped"
  fi
}

do_status() {
  local ok=0 d
  for d in munged slurmctld slurmd; do
    if pid_alive "$RUN/$d.pid" "$d"; then
      printf '%-9s pid %s\n' "$d" "$(tr -dc 0-9 <"$RUN/$d.pid")"
    else
      printf '%-9s not running\n' "$d"
      ok=1
    fi
  done
  if [ "$ok" -eq 0 ]; then
    echo "SLURM_CONF=$CONF"
    SLURM_CONF=$CONF sinfo || ok=1
    SLURM_CONF=$CONF squeue || ok=1
  fi
  return "$ok"
}

case "${1:-}" in
  start) do_start ;;
  stop) do_stop ;;
  status) do_status ;;
  env) print_env ;;
  *)
    echo "usage: $0 start|stop|status|env   (folder: \$YS_SLURM_DIR, default /tmp/ys-slurm)" >&2
    exit 2
    ;;
esac
