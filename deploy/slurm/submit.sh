#!/usr/bin/env bash
# submit.sh: submit a sharded `dtras montecarlo` to Slurm — an array job of N tasks
# (montecarlo.sbatch, --array=1-N) and a merge job that runs merge.sh once every task has
# succeeded (--dependency=afterok; cancelled if a task fails). Prints "ARRAY_JOB_ID
# MERGE_JOB_ID" on stdout. The merged CSV is $DTRAS_OUT_DIR/montecarlo.csv, the tasks' logs
# are in $DTRAS_OUT_DIR/logs/.
#
# Environment: DTRAS_BIN, DTRAS_SCENARIO, DTRAS_DRAWS, DTRAS_OUT_DIR, DTRAS_ARGS as in
# montecarlo.sbatch, and
#   DTRAS_SHARDS   number of array tasks N (default 4; at most DTRAS_DRAWS)
#   SBATCH_EXTRA   further sbatch options for both jobs, split on spaces (e.g. "-p short")
# The scenario, the out folder and this folder must be on a filesystem every node sees.
set -euo pipefail

die() { echo "submit.sh: $*" >&2; exit 1; }

here=$(cd "$(dirname "$0")" && pwd)
: "${DTRAS_SCENARIO:?submit.sh: set DTRAS_SCENARIO}"
: "${DTRAS_DRAWS:?submit.sh: set DTRAS_DRAWS}"
: "${DTRAS_OUT_DIR:?submit.sh: set DTRAS_OUT_DIR}"
n=${DTRAS_SHARDS:-4}
[[ $n =~ ^[1-9][0-9]*$ && $DTRAS_DRAWS =~ ^[1-9][0-9]*$ ]] || die "DTRAS_SHARDS and DTRAS_DRAWS must be whole numbers ≥ 1"
((n <= DTRAS_DRAWS)) || die "$n shards for $DTRAS_DRAWS draws: every shard needs at least one draw"
[[ -f $DTRAS_SCENARIO ]] || die "no scenario $DTRAS_SCENARIO"
command -v "${DTRAS_BIN:-dtras}" >/dev/null || die "no dtras binary '${DTRAS_BIN:-dtras}' (set DTRAS_BIN)"

mkdir -p "$DTRAS_OUT_DIR/logs"
out=$(cd "$DTRAS_OUT_DIR" && pwd)
if compgen -G "$out/part_*.csv" >/dev/null || [[ -e $out/montecarlo.csv ]]; then
  die "$out already holds part_*.csv or montecarlo.csv: use a new DTRAS_OUT_DIR or remove them"
fi
DTRAS_SCENARIO=$(realpath "$DTRAS_SCENARIO")
export DTRAS_SCENARIO DTRAS_OUT_DIR=$out DTRAS_SHARDS=$n
if [[ ${DTRAS_BIN:-} == */* ]]; then
  DTRAS_BIN=$(realpath "$DTRAS_BIN")
  export DTRAS_BIN
fi

# shellcheck disable=SC2086 # SBATCH_EXTRA is a list of options
array=$(sbatch --parsable ${SBATCH_EXTRA:-} --array="1-$n" --output="$out/logs/mc_%A_%a.out" \
  "$here/montecarlo.sbatch")
array=${array%%;*} # --parsable prints "id" or "id;cluster"
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_EXTRA:-} --job-name=dtras-mc-merge \
  --dependency="afterok:$array" --kill-on-invalid-dep=yes --output="$out/logs/merge_%j.out" \
  --wrap="'$here/merge.sh' '$out' $n '$out/montecarlo.csv'")
merge=${merge%%;*}
echo "submit.sh: array job $array ($n tasks), merge job $merge -> $out/montecarlo.csv" >&2
echo "$array $merge"
