#!/usr/bin/env bash
# single-node.sh: bring up a one-node Slurm on this host from Debian bookworm's packages
# (slurm-wlm, munge), run a sharded `dtras montecarlo` through it with submit.sh (an array of
# DTRAS_SHARDS tasks and the afterok merge job), compare the merged CSV with an unsharded run of
# the same arguments (cmp), print PASS or FAIL, and stop the daemons it started. Exits 0 only
# on PASS.
#
# Needs root (apt-get; it starts munged, slurmctld and slurmd itself, without systemd or
# cgroups, so it also runs in a container or a bare VM). Everything it writes — slurm.conf, the
# munge key and socket, the state and spool folders, the daemons' logs, the CSVs — is under
# WORK; nothing in /etc is changed. It needs the Slurm ports 6817/6818 free.
#
# Environment:
#   DTRAS_BIN       the dtras binary (default: dtras on PATH)
#   DTRAS_SCENARIO  scenario TOML (default: assets/scenarios/step_cfsf.toml of this checkout)
#   DTRAS_DRAWS     draws (default 40)
#   DTRAS_SHARDS    array tasks (default 4)
#   DTRAS_ARGS      further montecarlo flags, for both runs (default none)
#   WORK            work folder (default: a new mktemp -d folder under /tmp; kept afterwards)
#   TIMEOUT_S       how long to wait for the jobs (default 1800)
set -euo pipefail

die() { echo "single-node.sh: $*" >&2; exit 1; }
say() { echo "[$(date +%T)] $*"; }

here=$(cd "$(dirname "$0")" && pwd)
[[ $(id -u) -eq 0 ]] || die "run as root (it installs packages and starts daemons)"
DTRAS_BIN=${DTRAS_BIN:-$(command -v dtras || true)}
[[ -x $DTRAS_BIN ]] || die "no dtras binary: set DTRAS_BIN"
DTRAS_BIN=$(realpath "$DTRAS_BIN")
scenario=$(realpath "${DTRAS_SCENARIO:-$here/../../assets/scenarios/step_cfsf.toml}")
draws=${DTRAS_DRAWS:-40}
shards=${DTRAS_SHARDS:-4}
timeout=${TIMEOUT_S:-1800}
work=${WORK:-$(mktemp -d /tmp/dtras-slurm.XXXXXX)}
mkdir -p "$work"/{munge,state,spool,out}
work=$(cd "$work" && pwd)
chmod 711 "$work" "$work/munge" # munged wants its socket folder searchable by all

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi
say "$(slurmctld -V), $(munged -V 2>&1 | awk '{print $1; exit}')"

started=() # pid files of the daemons started here, stopped on exit
cleanup() {
  local status=$? f pid k t
  if ((status != 0)); then
    for f in "$work"/slurmctld.log "$work"/slurmd.log "$work"/out/logs/*; do
      if [[ -s $f ]]; then echo "--- tail of $f" >&2; tail -n 15 "$f" >&2; fi
    done
  fi
  if [[ -n ${array:-} ]]; then scancel "$array" "${merge:-}" 2>/dev/null || true; fi
  for ((k = ${#started[@]} - 1; k >= 0; k--)); do # slurmd, slurmctld, then munged
    [[ -s ${started[k]} ]] || continue
    pid=$(cat "${started[k]}")
    kill "$pid" 2>/dev/null || continue
    for ((t = 0; t < 50; t++)); do # up to 10 s for it to exit
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.2
    done
  done
  say "daemons stopped; everything is in $work"
}
trap cleanup EXIT

# munge: a key, a socket and a daemon of our own, so the system's munge (if any) is untouched.
sock=$work/munge/munge.sock
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
munged --key-file="$work/munge/munge.key" --socket="$sock" --pid-file="$work/munge/munged.pid" \
  --log-file="$work/munge/munged.log" --seed-file="$work/munge/munged.seed"
started+=("$work/munge/munged.pid")
munge --socket="$sock" -n | unmunge --socket="$sock" >/dev/null || die "munge does not work (see $work/munge/munged.log)"

# slurm.conf for this host only: no cgroups, no accounting, CPUs and memory as the OS reports.
node=$(hostname -s)
cpus=$(nproc)
mem=$(free -m | awk '/^Mem:/ {print $2}')
export SLURM_CONF=$work/slurm.conf
cat > "$SLURM_CONF" <<EOF
ClusterName=dtras-single
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MailProg=/bin/true
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -f "$SLURM_CONF"
started+=("$work/slurmctld.pid")
slurmd -f "$SLURM_CONF" -N "$node"
started+=("$work/slurmd.pid")

say "waiting for node $node ($cpus CPUs, $mem MB) to be idle"
for ((s = 0; ; s++)); do
  state=$(sinfo -h -n "$node" -o %T 2>/dev/null || true)
  [[ $state == idle ]] && break
  ((s < 60)) || die "node $node is '$state' after 60 s"
  if [[ $state == drain* || $state == down* ]]; then
    scontrol update nodename="$node" state=resume || true
  fi
  sleep 1
done
sinfo

say "submitting $shards tasks of dtras montecarlo $(basename "$scenario") --draws $draws ${DTRAS_ARGS:-}"
t_submit=$(date +%s.%N)
ids=$(DTRAS_BIN=$DTRAS_BIN DTRAS_SCENARIO=$scenario DTRAS_DRAWS=$draws DTRAS_SHARDS=$shards \
  DTRAS_OUT_DIR=$work/out "$here/submit.sh")
read -r array merge <<< "$ids"
squeue
# Without accounting, finished jobs stay visible to scontrol for MinJobAge (300 s): enough.
job_state() { scontrol -o show job "$1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2 | sort -u | paste -sd,; }
until [[ -z $(squeue -h -j "$array,$merge" -t PD,R,CG,CF -o %i) ]]; do
  (($(date +%s) - ${t_submit%.*} < timeout)) || die "jobs still queued or running after $timeout s"
  sleep 2
done
t_done=$(date +%s.%N)
for id in "$array" "$merge"; do
  scontrol -o show job "$id" | awk '{ for (f = 1; f <= NF; f++)
    if ($f ~ /^(JobId|ArrayTaskId|JobName|JobState|RunTime|ExitCode)=/) printf "%s ", $f; print "" }'
done
[[ $(job_state "$merge") == COMPLETED ]] || die "merge job $merge ended $(job_state "$merge"); array job: $(job_state "$array")"

say "unsharded run of the same arguments"
t_one=$(date +%s.%N)
# shellcheck disable=SC2086 # DTRAS_ARGS is a list of flags
"$DTRAS_BIN" montecarlo "$scenario" --draws "$draws" ${DTRAS_ARGS:-} --out "$work/unsharded.csv"
t_end=$(date +%s.%N)

awk -v a="$t_submit" -v b="$t_done" -v c="$t_one" -v d="$t_end" \
  'BEGIN { printf "timings: Slurm array + merge %.1f s (submit to last job done), unsharded %.1f s\n", b - a, d - c }'
merged=$work/out/montecarlo.csv
echo "merged $(wc -l < "$merged") lines, $(wc -c < "$merged") bytes; unsharded $(wc -l < "$work/unsharded.csv") lines, $(wc -c < "$work/unsharded.csv") bytes"
if cmp "$merged" "$work/unsharded.csv"; then
  echo "PASS: $shards Slurm array tasks merged = unsharded run, byte for byte"
else
  echo "FAIL: merged CSV differs from the unsharded run"
  exit 1
fi
