# Merges the shards of batch-job.yaml into /runs/sweep/results.csv (byte-identical to an
# unsharded run) and /runs/sweep/heatmap.png. Apply after
# `kubectl wait --for=condition=complete job/coflyers-batch`; it fails, naming the runs, if a
# shard is missing or duplicated.
apiVersion: batch/v1
kind: Job
metadata:
  name: coflyers-batch-merge
  labels:
    step: merge
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: coflyers:latest
          workingDir: /opt/coflyers
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec coflyers batch merge /runs/sweep/results.csv /runs/sweep/shard-*/results.csv
              --config configs/batch_noise_upper.toml
          volumeMounts:
            - name: runs
              mountPath: /runs
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: coflyers-runs
