# A Kubernetes Indexed Job: one shard per index, all writing into one volume.
#   kubectl apply -f src/batch/deploy/k8s_batch.yaml
#   kubectl wait --for=condition=complete --timeout=2h job/exobench-batch
#   kubectl apply -f src/batch/deploy/k8s_merge.yaml
# The shard count in the command must equal `completions`. Exit status 3
# (some trials failed, listed in /data/out/shard_<i>_of_<n>.json) is not a
# pod failure; anything else is.
apiVersion: batch/v1
kind: Job
metadata:
  name: exobench-batch
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: shard
          image: exobench:latest
          command:
            - sh
            - -c
            - exobench batch /data/submissions --out /data/out --shard "$JOB_COMPLETION_INDEX/4" -j 2 || [ $? -eq 3 ]
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: exobench-data
