# After the render Job completed: /out/shared into /out/merged, byte for byte what a single run
# writes (hard links, no second copy). regolith merge refuses, exit 2, naming the shard, if a
# frame is missing or damaged or still being rendered; then rerun the render Job (delete it and
# create it again: every finished frame is verified and kept) and this one.
apiVersion: batch/v1
kind: Job
metadata:
  name: regolith-merge
  labels:
    app.kubernetes.io/name: regolith
spec:
  completions: 1
  backoffLimit: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: regolith
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: regolith:0.1.0
          command: ["regolith"]
          args: ["merge", "/out/merged", "/out/shared", "--link"]
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: regolith-out
