#!/usr/bin/env bash
# merge.sh DIR N OUT: concatenate the shards' CSVs DIR/part_1.csv … DIR/part_N.csv, in shard
# order (1, 2, …, N — numeric, never the shell's glob order), into OUT. Only shard 1 carries
# the header, so OUT is byte for byte the CSV of the unsharded run (docs/scaling.md).
#
# Refuses, with one line on stderr and exit status 1, when a part is missing or empty (dtras
# writes each part atomically, so a part is there only once its shard has finished; every
# shard must have at least one run) or when DIR holds a part beyond N (a stale earlier run).
# OUT is written through a temporary file and renamed, so it too appears only when complete.
# No environment variables.
set -euo pipefail

die() { echo "merge.sh: $*" >&2; exit 1; }

[[ $# -eq 3 ]] || die "usage: merge.sh DIR N OUT"
dir=$1 n=$2 out=$3
[[ $n =~ ^[1-9][0-9]*$ ]] || die "N must be a whole number ≥ 1, got '$n'"
[[ -d $dir ]] || die "no directory $dir"

parts=()
for ((i = 1; i <= n; i++)); do
  p=$dir/part_$i.csv
  [[ -e $p ]] || die "part $i of $n is missing: $p (did shard $i fail?)"
  [[ -s $p ]] || die "part $i of $n is empty: $p"
  parts+=("$p")
done
[[ ! -e $dir/part_$((n + 1)).csv ]] || die "$dir/part_$((n + 1)).csv exists beyond $n shards: stale parts from another run?"

tmp=$(mktemp "$(dirname "$out")/.merge.XXXXXX")
trap 'rm -f "$tmp"' EXIT
cat "${parts[@]}" > "$tmp"
chmod 0644 "$tmp"
mv "$tmp" "$out"
trap - EXIT
echo "merge.sh: $n parts, $(($(wc -l < "$out") - 1)) rows -> $out" >&2
