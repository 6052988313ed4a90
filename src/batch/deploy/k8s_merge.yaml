# After job/exobench-batch completes: the leaderboards from every shard.
apiVersion: batch/v1
kind: Job
metadata:
  name: exobench-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      containers:
        - name: merge
          image: exobench:latest
          command:
            - sh
            - -c
            - exobench merge /data/out --out /data/out || [ $? -eq 3 ]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: exobench-data
