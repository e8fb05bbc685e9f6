#!/usr/bin/env bash
# A single-node SLURM on this machine, to try and test `hydra/launcher=slurm` (SLURM 22.05, Debian).
#
#   scripts/slurm_local.sh start    # install (apt-get, if missing), munge key, munged, slurmctld, slurmd
#   export SLURM_CONF=/tmp/uavvlc-slurm/slurm.conf   # what sbatch/sinfo (and submitit) read
#   scripts/slurm_local.sh status
#   scripts/slurm_local.sh stop     # stops only the daemons this script started
#
# Idempotent: a daemon that already runs is left alone (and not stopped later). Every step that
# fails says which. Needs root (SlurmUser=root, munged started as the munge user). The node is this
# host (`hostname -s`) with CPUs=2 and its memory, partition `debug`; no cgroup.conf (22.05 has no
# CgroupPlugin=disabled and slurmd fails to start with one), linuxproc process tracking, no accounting.
set -euo pipefail

STATE=${UAVVLC_SLURM_DIR:-/tmp/uavvlc-slurm}
CONF=$STATE/slurm.conf
HOST=$(hostname -s)

fail() { echo "slurm_local: $*" >&2; exit 1; }
step() { echo "slurm_local: $*"; }

install_packages() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
    return
  fi
  command -v apt-get >/dev/null || fail "slurm-wlm and munge are not installed and apt-get is not available"
  step "installing slurm-wlm and munge (apt-get)"
  DEBIAN_FRONTEND=noninteractive apt-get update -qq || fail "apt-get update failed"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null || fail "apt-get install slurm-wlm munge failed"
}

start_munge() {
  if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    step "munged already runs: left alone"
    return
  fi
  if [ ! -s /etc/munge/munge.key ]; then
    step "creating /etc/munge/munge.key"
    mkdir -p /etc/munge
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none || fail "could not write the munge key"
  fi
  chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key || fail "could not set the munge key's owner and mode"
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge
  step "starting munged as the munge user"
  runuser -u munge -- /usr/sbin/munged || fail "munged did not start (see /var/log/munge/munged.log)"
  for _ in $(seq 1 20); do
    if munge -n | unmunge >/dev/null 2>&1 && [ -s /run/munge/munged.pid ]; then
      cp /run/munge/munged.pid "$STATE/munged.started"  # the daemon's own pid (it forks to detach)
      return
    fi
    sleep 0.25
  done
  fail "munged started but a munge/unmunge round trip fails"
}

write_conf() {
  local memory_mb
  memory_mb=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
  mkdir -p "$STATE/ctld" "$STATE/d"
  cat > "$CONF" <<EOF
ClusterName=uavvlc
SlurmctldHost=$HOST
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
KillWait=30
MinJobAge=30
NodeName=$HOST CPUs=2 RealMemory=$memory_mb State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
}

running() {  # running <pidfile>
  [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null
}

start_daemon() {  # start_daemon <name>
  local name=$1
  if running "$STATE/$name.pid"; then
    step "$name already runs: left alone"
    return
  fi
  step "starting $name"
  "/usr/sbin/$name" -f "$CONF" || fail "$name did not start (see $STATE/$name.log)"
  for _ in $(seq 1 40); do
    running "$STATE/$name.pid" && { cp "$STATE/$name.pid" "$STATE/$name.started"; return; }
    sleep 0.25
  done
  fail "$name did not write its pid file (see $STATE/$name.log)"
}

wait_idle() {
  for _ in $(seq 1 60); do
    if [ "$(SLURM_CONF=$CONF sinfo -h -o %t 2>/dev/null | head -n 1)" = "idle" ]; then
      step "node $HOST idle in partition debug; export SLURM_CONF=$CONF"
      return
    fi
    sleep 0.5
  done
  fail "the node never became idle: $(SLURM_CONF=$CONF sinfo 2>&1 | tail -n 2 | tr '\n' ' ') (see $STATE/*.log)"
}

stop_started() {  # stop what this script started, newest first
  for name in slurmd slurmctld munged; do
    local marker=$STATE/$name.started
    [ -s "$marker" ] || continue
    local pid
    pid=$(cat "$marker")
    if kill -0 "$pid" 2>/dev/null; then
      step "stopping $name ($pid)"
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 1 40); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
      kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null || true
    fi
    rm -f "$marker"
  done
}

case "${1:-}" in
  start)
    [ "$(id -u)" -eq 0 ] || fail "needs root (SlurmUser=root; munged runs as the munge user)"
    mkdir -p "$STATE"
    install_packages
    start_munge
    write_conf
    start_daemon slurmctld
    start_daemon slurmd
    wait_idle
    ;;
  stop)
    stop_started
    ;;
  status)
    SLURM_CONF=$CONF sinfo || fail "no answer from slurmctld"
    ;;
  *)
    echo "usage: $0 start|stop|status" >&2
    exit 2
    ;;
esac
