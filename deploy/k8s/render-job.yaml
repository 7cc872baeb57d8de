# One shard per index of an Indexed Job: Kubernetes sets JOB_COMPLETION_INDEX (0..completions-1)
# in every pod and regolith's --shard-from-env takes shard index+1 of REGOLITH_SHARDS from it,
# so REGOLITH_SHARDS must equal spec.completions. All pods write into /out/shared on the
# ReadWriteMany volume of volume.yaml (safe: per-frame claims; a dead pod's claims are taken
# over after REGOLITH_CLAIM_LEASE_S, 60 s, since its replacement runs under another host name).
# Every pod runs with --resume, so a retried index keeps the frames already finished.
#
#   kubectl apply -f deploy/k8s/volume.yaml -f deploy/k8s/scenario.yaml
#   kubectl create -f deploy/k8s/render-job.yaml
#   kubectl wait --for=condition=complete job/regolith-render --timeout=24h
#   kubectl create -f deploy/k8s/merge-job.yaml
#
# The image is yours to build: any image with the regolith binary on the PATH (cargo install
# --path . in a Rust image, then copy ~/.cargo/bin/regolith into a slim one).
apiVersion: batch/v1
kind: Job
metadata:
  name: regolith-render
  labels:
    app.kubernetes.io/name: regolith
spec:
  completionMode: Indexed
  completions: 8            # the number of shards; keep REGOLITH_SHARDS below equal to it
  parallelism: 4            # pods at once
  backoffLimitPerIndex: 2   # each shard retried on its own (Kubernetes >= 1.29)
  template:
    metadata:
      labels:
        app.kubernetes.io/name: regolith
    spec:
      restartPolicy: Never
      containers:
        - name: render
          image: regolith:0.1.0
          command: ["regolith"]
          args: ["render", "/scenario/scenario.toml", "--shard-from-env", "--resume",
                 "--threads", "2", "--out", "/out/shared"]
          env:
            - name: REGOLITH_SHARDS
              value: "8"
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 8Gi
          volumeMounts:
            - name: out
              mountPath: /out
            - name: scenario
              mountPath: /scenario
              readOnly: true
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: regolith-out
        - name: scenario
          configMap:
            name: regolith-scenario
