# A Kubernetes Indexed Job: one shard per index, all writing into one volume.
#   kubectl apply -f src/batch/deploy/k8s_batch.yaml
#   kubectl wait --for=condition=complete --timeout=2h job/exobench-batch
#   kubectl apply -f src/batch/deploy/k8s_merge.yaml
# The shard count in the command must equal `completions`. Trials that
# failed (listed in /data/out/shard_<i>_of_<n>.json) are not a pod failure
# (--ok-with-failures); anything else is. The image has no shell: the
# command is exobench's own, with the index put in by Kubernetes.
apiVersion: batch/v1
kind: Job
metadata:
  name: exobench-batch
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 2
  # A batch that runs past this is stopped (a trial that never ends, say).
  activeDeadlineSeconds: 21600
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: shard
          image: exobench:latest
          # No shell in the image: Kubernetes itself puts the index in $(...).
          command: [exobench, batch, /data/submissions, --out, /data/out, --shard, "$(JOB_COMPLETION_INDEX)/4", -j, "2", --ok-with-failures]
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 4Gi
          volumeMounts:
            # The labs' submissions, read only; the outputs apart.
            - name: submissions
              mountPath: /data/submissions
              readOnly: true
            - name: out
              mountPath: /data/out
      volumes:
        - name: submissions
          persistentVolumeClaim:
            claimName: exobench-submissions
            readOnly: true
        - name: out
          persistentVolumeClaim:
            claimName: exobench-out
