#!/usr/bin/env bash
# run.sh: run the sharded Monte-Carlo on the cluster of the current kubectl context: apply
# montecarlo-indexed-job.yaml (the volume and the Indexed Job), wait until the Job is Complete
# (or stop at Failed), then apply merge-job.yaml and wait for it. The merged CSV is
# /data/montecarlo.csv on the PersistentVolumeClaim dtras-data; the merge job's log says how
# many rows it has. Earlier runs' Jobs are deleted first (a Job's pod template is immutable).
#
# Environment: NAMESPACE (default: the context's), TIMEOUT_S (per Job, default 3600).
# Needs kubectl and an image dtras-studio:latest the nodes can pull (deploy/k8s/Dockerfile).
# Not run here: there was no cluster (docs/scaling.md).
set -euo pipefail

die() { echo "run.sh: $*" >&2; exit 1; }

here=$(cd "$(dirname "$0")" && pwd)
timeout=${TIMEOUT_S:-3600}
k() { kubectl ${NAMESPACE:+--namespace "$NAMESPACE"} "$@"; }
command -v kubectl >/dev/null || die "no kubectl on PATH"

# Wait for a Job's Complete condition; stop at Failed. (`kubectl wait` would sit out the
# whole timeout on a failed Job.)
wait_job() {
  local job=$1 end=$((SECONDS + timeout)) conds
  while ((SECONDS < end)); do
    conds=" $(k get job "$job" -o jsonpath='{range .status.conditions[?(@.status=="True")]}{.type} {end}') "
    [[ $conds == *" Complete "* ]] && return 0
    [[ $conds == *" Failed "* ]] && die "job $job failed (kubectl describe job $job; kubectl logs job/$job)"
    sleep 5
  done
  die "job $job not complete after $timeout s"
}

k delete job dtras-mc dtras-mc-merge --ignore-not-found --wait=true
k apply -f "$here/montecarlo-indexed-job.yaml"
wait_job dtras-mc
k apply -f "$here/merge-job.yaml"
wait_job dtras-mc-merge
k logs job/dtras-mc-merge
echo "run.sh: merged CSV at /data/montecarlo.csv on PVC dtras-data"
