# A batch sweep as a Kubernetes Indexed Job: pod i runs shard (i+1)/N of the BATCH file into a
# shared volume; batch-merge-job.yaml merges the shards once this Job has completed.
#
#   kubectl apply -f deploy/k8s/batch-job.yaml
#   kubectl wait --for=condition=complete job/coflyers-batch --timeout=24h
#   kubectl apply -f deploy/k8s/batch-merge-job.yaml
#
# The image must contain the `coflyers` binary and the configs/ directory (e.g. built from
# the repository with `cargo build --release -p coflyers`). `completions` is N, the shard
# count; JOB_COMPLETION_INDEX is 0-based, shards are 1-based. The results CSV merged from the
# shards is byte-identical to an unsharded run; wall times stay in each shard's timings.csv.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: coflyers-runs
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: coflyers-batch
  labels:
    step: shards
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: coflyers:latest
          workingDir: /opt/coflyers
          env:
            - name: SHARDS
              value: "8" # keep equal to .spec.completions
          command: ["/bin/sh", "-c"]
          args:
            - >-
              K=$((JOB_COMPLETION_INDEX + 1));
              exec coflyers batch configs/batch_noise_upper.toml --quiet
              --shard "$K/$SHARDS" --threads 2 --dir /runs/sweep/shard-$K
          resources:
            requests:
              cpu: "2"
            limits:
              cpu: "2"
          volumeMounts:
            - name: runs
              mountPath: /runs
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: coflyers-runs
