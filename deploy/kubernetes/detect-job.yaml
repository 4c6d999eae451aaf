# Peak detection over a folder of images as a Kubernetes Indexed Job: completion K runs
# `laserprof-peak detect --shard auto/N`, which reads K from JOB_COMPLETION_INDEX (set by
# Kubernetes for Indexed Jobs); N must equal `completions` (the environment does not carry it).
# Each pod writes /data/shards/shard-KKKKK.csv; when the Job has succeeded, merge-job.yaml (or
# the command in deploy/README.md) puts them together, byte-identical to one unsharded run.
#
#   kubectl apply -f deploy/kubernetes/detect-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/laserprof-detect
#   kubectl apply -f deploy/kubernetes/merge-job.yaml
#
# (`$$(...)` is `$(...)` for the shell: Kubernetes itself expands `$(NAME)` in args.)
# Replace the image and the volume with yours: the image needs laserprof-peak on its PATH, the
# volume the images under /data/images (read-only is enough) and room for /data/shards.
apiVersion: batch/v1
kind: Job
metadata:
  name: laserprof-detect
spec:
  completionMode: Indexed
  completions: 16          # N shards; keep equal to SHARDS below
  parallelism: 16          # pods at once
  backoffLimitPerIndex: 2  # retries of one shard (Kubernetes 1.29+; else backoffLimit)
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: detect
          image: registry.example.invalid/laserprof:latest
          env:
            - name: SHARDS
              value: "16"
          command: ["/bin/sh", "-c"]
          args:
            - >-
              mkdir -p /data/shards &&
              exec laserprof-peak detect --shard "auto/$SHARDS" --jobs 1 --quiet
              -o "/data/shards/shard-$$(printf %05d "$JOB_COMPLETION_INDEX").csv" /data/images
          resources:
            requests: { cpu: "1", memory: 256Mi }
            limits: { memory: 1Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: laserprof-data
