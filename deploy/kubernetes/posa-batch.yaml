# posa batch as a Kubernetes Indexed Job: N pods, pod K runs shard K/N of the manifest.
# Edit `image`, the volume's claim and N (completions = parallelism = the N in --shard).
apiVersion: batch/v1
kind: Job
metadata:
  name: posa-batch
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  # a failed pod is retried; --resume skips the scenes it already wrote
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: posa
          image: registry.example.com/posa:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              posa batch /data/manifest.jsonl --out /data/out
              --shard "${JOB_COMPLETION_INDEX}/4" --resume
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
          volumeMounts:
            - name: posa-data
              mountPath: /data
      volumes:
        - name: posa-data
          persistentVolumeClaim:
            claimName: posa-data
