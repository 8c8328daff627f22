# deploy/k8s/montecarlo-indexed-job.yaml: a sharded `dtras montecarlo` as a Kubernetes Indexed
# Job. Pod k (JOB_COMPLETION_INDEX = k, from 0) runs shard k+1 of SHARDS and writes
# /data/part_<k+1>.csv on the shared volume; merge-job.yaml then concatenates the parts into
# /data/montecarlo.csv, byte for byte the unsharded CSV. deploy/k8s/run.sh applies both in turn.
#
# To change the batch, edit DRAWS/SCENARIO, and SHARDS together with `completions` (they must
# be equal; simulate-locally.py checks). The image is deploy/k8s/Dockerfile's.
# Checked here only by parsing and by running the pods' command lines locally
# (simulate-locally.py); not run on a cluster (docs/scaling.md).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: dtras-data
spec:
  # ReadWriteMany: the pods may run on different nodes. On a one-node cluster (kind, minikube)
  # ReadWriteOnce will do.
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: dtras-mc
  labels: {app: dtras-mc}
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 4
  template:
    metadata:
      labels: {app: dtras-mc}
    spec:
      restartPolicy: Never
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: shard
          image: dtras-studio:latest
          imagePullPolicy: IfNotPresent
          env:
            - {name: SHARDS, value: "4"} # = completions
            - {name: DRAWS, value: "1000"}
            - {name: SCENARIO, value: /opt/dtras/assets/scenarios/step_cfsf.toml}
            - {name: DATA, value: /data}
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              i=$((JOB_COMPLETION_INDEX + 1))
              exec dtras montecarlo "$SCENARIO" --draws "$DRAWS" --shard "$i/$SHARDS" --jobs 1 --out "$DATA/part_$i.csv"
          resources:
            requests: {cpu: "1", memory: 256Mi}
            limits: {memory: 1Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: dtras-data}
