# deploy/k8s/merge-job.yaml: after every pod of montecarlo-indexed-job.yaml has succeeded,
# concatenate /data/part_1.csv … part_SHARDS.csv in shard order into /data/montecarlo.csv
# (dtras-merge is deploy/slurm/merge.sh; it refuses a missing, empty or stale part). Apply it
# only once the Indexed Job is Complete, as deploy/k8s/run.sh does.
apiVersion: batch/v1
kind: Job
metadata:
  name: dtras-mc-merge
  labels: {app: dtras-mc}
spec:
  backoffLimit: 0
  template:
    metadata:
      labels: {app: dtras-mc}
    spec:
      restartPolicy: Never
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001}
      containers:
        - name: merge
          image: dtras-studio:latest
          imagePullPolicy: IfNotPresent
          env:
            - {name: SHARDS, value: "4"} # = the Indexed Job's completions
            - {name: DATA, value: /data}
          command: ["/bin/sh", "-c"]
          args:
            - exec dtras-merge "$DATA" "$SHARDS" "$DATA/montecarlo.csv"
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: dtras-data}
