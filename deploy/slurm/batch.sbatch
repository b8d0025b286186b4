#!/bin/bash
# A batch sweep as a Slurm job array: one shard per array task, then a merge step that runs
# after every task succeeded.
#
#   sbatch --array=1-8 deploy/slurm/batch.sbatch configs/batch_noise_upper.toml
#
# Each task K of N runs `coflyers batch BATCH --shard K/N` into $OUT/shard-K/; the merge job
# (submitted by task 1 with an afterok dependency on the whole array) writes $OUT/results.csv —
# byte-identical to an unsharded run — and $OUT/heatmap.png. Timings stay per shard
# ($OUT/shard-K/timings.csv). Set COFLYERS (the binary) and OUT in the environment to change them.
#
#SBATCH --job-name=coflyers-batch
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --output=coflyers-batch-%A_%a.out

set -euo pipefail

BATCH=${1:?usage: sbatch --array=1-N batch.sbatch BATCH.toml}
COFLYERS=${COFLYERS:-target/release/coflyers}
OUT=${OUT:-runs/slurm-${SLURM_ARRAY_JOB_ID:-local}}

if [[ "${MERGE:-0}" == 1 ]]; then
    # The merge step: every shard's results.csv, checked complete against the BATCH file.
    shopt -s nullglob
    shards=("$OUT"/shard-*/results.csv)
    "$COFLYERS" batch merge "$OUT/results.csv" "${shards[@]}" --config "$BATCH"
    exit 0
fi

K=${SLURM_ARRAY_TASK_ID:?run as a job array: sbatch --array=1-N}
N=${SLURM_ARRAY_TASK_COUNT:?run as a job array: sbatch --array=1-N}
# Array indices must be 1..N: the shard of task K is the runs with index mod N == K-1.
if (( SLURM_ARRAY_TASK_MIN != 1 || SLURM_ARRAY_TASK_MAX != N )); then
    echo "use --array=1-N (got ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX})" >&2
    exit 2
fi

if (( K == 1 )); then
    sbatch --dependency="afterok:${SLURM_ARRAY_JOB_ID}" --job-name=coflyers-merge \
        --cpus-per-task=1 --export=ALL,MERGE=1,OUT="$OUT",COFLYERS="$COFLYERS" \
        "$0" "$BATCH"
fi

"$COFLYERS" batch "$BATCH" --quiet --shard "$K/$N" --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --dir "$OUT/shard-$K"
