#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, for the SLURM test (tests/test_slurm.py).
#
#   tests/slurm/cluster.sh start DIR    # munged, slurmctld and slurmd, all state under DIR
#   tests/slurm/cluster.sh stop DIR     # stop the three daemons started for DIR
#
# DIR/slurm.conf is linked from /etc/slurm/slurm.conf, the path every SLURM command reads
# (inside a job too: the executor's job step drops SLURM_CONF before it calls srun), so
# the script refuses to start where another slurm.conf is installed, and stop removes
# the link again.
#
# Debian's slurm-wlm (22.05) and munge, started directly (no systemd): one node with this
# machine's CPUs and memory as `slurmd -C` reports them, one default partition, no
# accounting database (so `sacct` has nothing to report: query job states with squeue).
# Every finished job is written to DIR/jobcomp.log (SLURM's job completion log). The ports
# are free ones picked at start, so several clusters (and a real one) do not collide.
# Run as root (slurmd starts the jobs as their users).
set -euo pipefail

usage() { echo "usage: $0 start|stop DIR" >&2; exit 2; }
[[ $# -eq 2 ]] || usage
action=$1
dir=$(mkdir -p "$2" && cd "$2" && pwd)
SYSTEM_CONF=/etc/slurm/slurm.conf

# Stop the daemon whose pid file is $1: TERM, then KILL after 10 s.
stop_daemon() {
  local pidfile=$1 pid
  [[ -s $pidfile ]] || return 0
  pid=$(cat "$pidfile")
  if kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$pidfile"
}

stop() {
  # Jobs still queued or running are cancelled first (slurmd kills their processes), then
  # the daemons go in reverse order.
  if [[ -s $dir/slurmctld.pid ]] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
    local jobs
    jobs=$(SLURM_CONF=$dir/slurm.conf squeue --noheader --states=PENDING,RUNNING,SUSPENDED,COMPLETING \
      --format=%i 2>/dev/null || true)
    if [[ -n $jobs ]]; then
      # shellcheck disable=SC2086
      SLURM_CONF=$dir/slurm.conf scancel $jobs 2>/dev/null || true
      for _ in $(seq 150); do
        [[ -z $(SLURM_CONF=$dir/slurm.conf squeue --noheader --states=RUNNING,COMPLETING --format=%i 2>/dev/null) ]] && break
        sleep 0.2
      done
    fi
  fi
  stop_daemon "$dir/slurmd.pid"
  stop_daemon "$dir/slurmctld.pid"
  stop_daemon "$dir/munge/munged.pid"
  if [[ $(readlink "$SYSTEM_CONF" 2>/dev/null) == "$dir/slurm.conf" ]]; then rm -f "$SYSTEM_CONF"; fi
}

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

start() {
  for tool in munged mungekey slurmctld slurmd sbatch squeue; do
    command -v "$tool" >/dev/null || { echo "$0: $tool not found (apt-get install slurm-wlm munge)" >&2; exit 1; }
  done
  [[ $(id -u) -eq 0 ]] || { echo "$0: run as root (slurmd starts jobs as their users)" >&2; exit 1; }
  stop  # a cluster left over in DIR from an interrupted run
  if [[ -e $SYSTEM_CONF || -L $SYSTEM_CONF ]]; then
    echo "$0: $SYSTEM_CONF exists ($(readlink -f "$SYSTEM_CONF")): another cluster is configured here" >&2
    exit 1
  fi
  mkdir -p "$dir/munge" "$dir/state" "$dir/spool"
  chmod 700 "$dir/munge"

  # munge: a fresh key and its own socket, so a system munged (if any) is left alone.
  rm -f "$dir/munge/munge.key"
  mungekey --create --keyfile="$dir/munge/munge.key"
  chmod 600 "$dir/munge/munge.key"
  # --force: munged refuses a socket under a world-writable /tmp without it.
  munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed"

  local host node cpus memory ctld_port slurmd_port
  host=$(hostname -s)
  node=$(slurmd -C | head -1)
  cpus=$(sed -n 's/.* CPUs=\([0-9]*\).*/\1/p' <<<"$node")
  memory=$(sed -n 's/.* RealMemory=\([0-9]*\).*/\1/p' <<<"$node")
  ctld_port=$(free_port)
  slurmd_port=$(free_port)
  cat >"$dir/slurm.conf" <<EOF
# Written by tests/slurm/cluster.sh: a one-node cluster on $host.
ClusterName=capture4d
SlurmctldHost=$host
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: plain process tracking, no task containment.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
# No slurmdbd: no accounting, but a completion log of every job.
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.log
# Finished jobs stay visible to squeue for 10 minutes (the executor's status queries).
MinJobAge=600
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
  mkdir -p "$(dirname "$SYSTEM_CONF")"
  ln -s "$dir/slurm.conf" "$SYSTEM_CONF"
  slurmctld
  slurmd
  # Up when the node accepts jobs.
  for _ in $(seq 300); do
    if sinfo --noheader --format=%t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
      echo "$0: cluster up: node $host, $cpus CPUs, $memory MB, logs in $dir" >&2
      return 0
    fi
    sleep 0.2
  done
  echo "$0: the node did not come up in 60 s; see $dir/slurmctld.log and $dir/slurmd.log" >&2
  tail -5 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
  stop
  exit 1
}

case $action in
  start) start ;;
  stop) stop ;;
  *) usage ;;
esac
