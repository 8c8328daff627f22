#!/usr/bin/env bash
# montecarlo.sbatch: one shard of a `dtras montecarlo` batch per Slurm array task. Task i of
# an array submitted with --array=1-N runs
#   $DTRAS_BIN montecarlo $DTRAS_SCENARIO --draws $DTRAS_DRAWS $DTRAS_ARGS \
#       --shard i/N --jobs $SLURM_CPUS_PER_TASK --out $DTRAS_OUT_DIR/part_i.csv
# and deploy/slurm/merge.sh concatenates the parts. deploy/slurm/submit.sh submits both.
#
# Environment (sbatch passes the submitting shell's environment to the job):
#   DTRAS_BIN       the dtras binary (default: dtras on PATH)
#   DTRAS_SCENARIO  scenario TOML (required; an absolute path on a filesystem the nodes share)
#   DTRAS_DRAWS     number of draws of the whole batch (required)
#   DTRAS_OUT_DIR   folder for part_i.csv (required; shared)
#   DTRAS_SHARDS    number of shards N (default: SLURM_ARRAY_TASK_COUNT). Set it when
#                   re-running single tasks, e.g. DTRAS_SHARDS=4 sbatch --array=3 …
#   DTRAS_ARGS      further montecarlo flags, split on spaces (e.g. "--spread-pct 20 --seed 3")
#SBATCH --job-name=dtras-mc
#SBATCH --cpus-per-task=1
#SBATCH --output=dtras-mc_%A_%a.out
set -euo pipefail

die() { echo "montecarlo.sbatch: $*" >&2; exit 1; }

: "${SLURM_ARRAY_TASK_ID:?montecarlo.sbatch: not an array task (submit with --array=1-N)}"
: "${DTRAS_SCENARIO:?montecarlo.sbatch: set DTRAS_SCENARIO}"
: "${DTRAS_DRAWS:?montecarlo.sbatch: set DTRAS_DRAWS}"
: "${DTRAS_OUT_DIR:?montecarlo.sbatch: set DTRAS_OUT_DIR}"
i=$SLURM_ARRAY_TASK_ID
n=${DTRAS_SHARDS:-${SLURM_ARRAY_TASK_COUNT:-}}
[[ -n $n ]] || die "set DTRAS_SHARDS (no SLURM_ARRAY_TASK_COUNT)"
((i >= 1 && i <= n)) || die "task id $i outside 1..$n: submit with --array=1-$n"

# shellcheck disable=SC2086 # DTRAS_ARGS is a list of flags
exec "${DTRAS_BIN:-dtras}" montecarlo "$DTRAS_SCENARIO" --draws "$DTRAS_DRAWS" ${DTRAS_ARGS:-} \
  --shard "$i/$n" --jobs "${SLURM_CPUS_PER_TASK:-1}" --out "$DTRAS_OUT_DIR/part_$i.csv"
