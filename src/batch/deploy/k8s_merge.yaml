# After job/exobench-batch completes: the leaderboards from every shard.
apiVersion: batch/v1
kind: Job
metadata:
  name: exobench-merge
spec:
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
        - name: merge
          image: exobench:latest
          command: [exobench, merge, /data/out, --out, /data/out, --ok-with-failures]
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              cpu: "1"
              memory: 2Gi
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
