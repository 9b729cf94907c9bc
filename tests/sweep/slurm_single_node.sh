#!/usr/bin/env bash
# slurm_single_node.sh WORKDIR COMMAND [ARGS...]
# Runs COMMAND against a private single-node Slurm cluster that lives in WORKDIR and exists only for
# the command's duration: munged (its own key and socket), slurmctld and slurmd, all started here
# in the foreground as children of this script and stopped by their process ids at the end (never by
# name: other people's daemons may run on the machine). COMMAND sees SLURM_CONF and can use sbatch.
# Exit status: COMMAND's; 77 with a "lander-test-skip:" line when this machine cannot run Slurm at
# all (not root, packages missing); 1 with the daemons' logs when the cluster does not come up.
set -uo pipefail
[ $# -ge 2 ] || { echo "usage: $0 WORKDIR COMMAND [ARGS...]" >&2; exit 2; }
work=$1
shift

skip() { echo "lander-test-skip: $*"; exit 77; }
[ "$(id -u)" -eq 0 ] || skip "a private Slurm cluster needs root (slurmd starts each job as its user)"
for c in munged slurmctld slurmd sbatch sinfo scontrol; do
  command -v "$c" >/dev/null 2>&1 || skip "$c is not installed (Debian packages: slurm-wlm munge)"
done

mkdir -p "$work" || exit 1
work=$(cd "$work" && pwd)
chmod 700 "$work"  # munged refuses a key or socket in a directory others can write
mkdir -p "$work/state" "$work/spool" "$work/munge"
chmod 700 "$work/munge"

pids=()
cleanup() {
  local p
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive -eq 0 ] && break
    sleep 0.2
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
  wait 2>/dev/null
}
trap cleanup EXIT
trap 'exit 130' INT TERM

fail() {
  echo "slurm_single_node: $*" >&2
  local f
  for f in "$work"/munge/munged.log "$work"/slurmctld.log "$work"/slurmd.log; do
    [ -f "$f" ] && { echo "---- $f (last lines)" >&2; tail -n 25 "$f" >&2; }
  done
  exit 1
}

# A TCP port nothing listens on (bash connects through /dev/tcp).
free_port() {
  local p
  for _ in $(seq 200); do
    p=$((20000 + RANDOM % 40000))
    (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null || { echo "$p"; return 0; }
  done
  return 1
}

# munged with its own key and socket, in the foreground.
head -c 1024 /dev/urandom >"$work/munge/munge.key" && chmod 400 "$work/munge/munge.key" || fail "cannot write a munge key"
socket=$work/munge/munge.socket
munged --foreground --force --socket="$socket" --key-file="$work/munge/munge.key" \
  --log-file="$work/munge/munged.log" --pid-file="$work/munge/munged.pid" \
  --seed-file="$work/munge/munged.seed" >/dev/null 2>&1 &
pids+=($!)
for _ in $(seq 100); do [ -S "$socket" ] && break; sleep 0.1; done
[ -S "$socket" ] || fail "munged did not open its socket"

node=$(hostname -s)
cpus=$(nproc)
mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
ctld_port=$(free_port) || fail "no free port"
slurmd_port=$(free_port) || fail "no free port"
cat >"$work/slurm.conf" <<CONF
ClusterName=landertest
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
InactiveLimit=0
KillWait=5
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=lander Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$work/slurm.conf

slurmctld -D -i -f "$SLURM_CONF" >"$work/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -N "$node" -f "$SLURM_CONF" >"$work/slurmd.out" 2>&1 &
pids+=($!)

# Wait until the node takes jobs.
state=""
for _ in $(seq 150); do
  state=$(sinfo -h -N -n "$node" -o %t 2>/dev/null || true)
  [ "$state" = "idle" ] && break
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || fail "a daemon (pid $p) exited"; done
  sleep 0.2
done
[ "$state" = "idle" ] || fail "node $node did not become idle (state '$state')"

"$@"
status=$?
exit $status
