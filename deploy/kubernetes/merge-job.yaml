# The merge step of detect-job.yaml: one pod that checks every shard's header and trailer and
# writes /data/peaks.csv, byte-identical to one unsharded `laserprof-peak detect` run. Apply it
# after `kubectl wait --for=condition=complete job/laserprof-detect`.
apiVersion: batch/v1
kind: Job
metadata:
  name: laserprof-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.invalid/laserprof:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec laserprof-peak merge /data/shards/shard-*.csv -o /data/peaks.csv
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: laserprof-data
