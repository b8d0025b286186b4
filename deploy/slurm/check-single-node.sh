#!/usr/bin/env bash
# Submits deploy/slurm/batch.sbatch to a real single-node Slurm on loopback and checks that the
# merged results.csv equals the unsharded run byte for byte.
#
#   bash deploy/slurm/check-single-node.sh [COFLYERS_BINARY]
#
# Needs root and Debian's slurm-wlm + munge (`apt-get install slurm-wlm munge`). Everything the
# check starts (munged, slurmctld, slurmd) runs from a private directory with its own sockets,
# ports, state and spool, and is stopped on exit; the system's own Slurm/munge set-up is not used.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
COFLYERS=$(realpath "${1:-target/release/coflyers}")
[[ -x "$COFLYERS" ]] || { echo "check-single-node: no coflyers binary at $COFLYERS" >&2; exit 1; }
for tool in munged slurmctld slurmd sbatch squeue sinfo sacct; do
    command -v "$tool" >/dev/null || { echo "check-single-node: $tool missing (apt-get install slurm-wlm munge)" >&2; exit 1; }
done
[[ $(id -u) == 0 ]] || { echo "check-single-node: must run as root (slurmd runs jobs as root here)" >&2; exit 1; }

WORK=$(mktemp -d /tmp/coflyers-slurm.XXXXXX)
PIDS=()
cleanup() {
    for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
    sleep 1
    for pid in "${PIDS[@]}"; do kill -9 "$pid" 2>/dev/null || true; done
    if [[ "${KEEP:-0}" != 1 ]]; then rm -rf "$WORK"; else echo "kept $WORK"; fi
}
trap cleanup EXIT
mkdir -p "$WORK"/{munge,state,spool,log,out}
chmod 700 "$WORK/munge"

# munge: a fresh key and a private socket.
dd if=/dev/urandom of="$WORK/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$WORK/munge/munge.key"
munged --force --key-file="$WORK/munge/munge.key" --socket="$WORK/munge/munge.socket" \
    --pid-file="$WORK/munge/munged.pid" --log-file="$WORK/log/munged.log" --seed-file="$WORK/munge/seed"
PIDS+=("$(cat "$WORK/munge/munged.pid")")

# Ports away from Slurm's defaults so that a system Slurm on this machine is not disturbed.
CPUS=$(nproc)
HOST=$(hostname -s)
cat >"$WORK/slurm.conf" <<EOF
ClusterName=coflyers-check
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$WORK/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/log/slurmctld.log
SlurmdLogFile=$WORK/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
MinJobAge=600
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS State=UNKNOWN
PartitionName=check Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$WORK/slurm.conf

slurmctld -D -i -f "$SLURM_CONF" >"$WORK/log/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" >"$WORK/log/slurmd.out" 2>&1 &
PIDS+=($!)

# Wait (bounded) for the node to be idle.
for _ in $(seq 60); do
    state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
    [[ "$state" == idle ]] && break
    sleep 1
done
if [[ "${state:-}" != idle ]]; then
    echo "check-single-node: the node never became idle (state '${state:-none}')" >&2
    tail -20 "$WORK"/log/*.log >&2 || true
    exit 1
fi

# A small sweep: 3 x 4 points x 2 repeats = 24 runs of a 5 s default scenario.
cat >"$WORK/batch.toml" <<EOF
name = "slurm_check"
scenario = "$ROOT/configs/vasarhelyi.toml"
repeats = 2
seed = 3
set = { time_max = 5, number = 8 }

[[axes]]
name = "noise.velocity_noise"
linspace = [0, 0.2, 3]

[[axes]]
name = "sample_time_control_upper"
linspace = [0.05, 0.2, 4]
EOF

# Unsharded reference run.
"$COFLYERS" batch "$WORK/batch.toml" --quiet --threads 1 --dir "$WORK/unsharded"

# The job array: 4 tasks of 1 CPU each, then the merge job submitted by task 1.
OUT=$WORK/out
t0=$(date +%s)
job=$(cd "$WORK" && COFLYERS="$COFLYERS" OUT="$OUT" sbatch --parsable --array=1-4 --cpus-per-task=1 \
    --export=ALL "$ROOT/deploy/slurm/batch.sbatch" "$WORK/batch.toml")
echo "check-single-node: submitted array job $job"
for _ in $(seq 600); do
    [[ -z "$(squeue -h -o %i 2>/dev/null)" ]] && [[ -f "$OUT/results.csv" ]] && break
    sleep 1
done
t1=$(date +%s)
if [[ -n "$(squeue -h -o %i)" ]] || [[ ! -f "$OUT/results.csv" ]]; then
    echo "check-single-node: the jobs did not finish in 600 s" >&2
    squeue >&2 || true
    cat "$WORK"/coflyers-batch-*.out >&2 2>/dev/null || true
    exit 1
fi
shards=$(ls -d "$OUT"/shard-* | wc -l)
[[ "$shards" == 4 ]] || { echo "check-single-node: expected 4 shard dirs, found $shards" >&2; exit 1; }
if ! cmp "$WORK/unsharded/results.csv" "$OUT/results.csv"; then
    echo "check-single-node: merged results.csv differs from the unsharded run" >&2
    diff "$WORK/unsharded/results.csv" "$OUT/results.csv" | head >&2 || true
    exit 1
fi
[[ -s "$OUT/heatmap.png" ]] || { echo "check-single-node: no heatmap.png from the merge job" >&2; exit 1; }
rows=$(($(wc -l <"$OUT/results.csv") - 1))
echo "check-single-node: OK: $rows runs in 4 array tasks + merge job, merged results.csv equals the unsharded run byte for byte ($((t1 - t0)) s from submit to merged)"
