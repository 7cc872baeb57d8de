# The output volume every pod of the render Job and the merge Job mounts at /out. It must be
# ReadWriteMany (NFS, CephFS, EFS, Filestore, Azure Files, ...): all shards write into one
# folder at once, which regolith makes safe with per-frame claims (see the README, "Clusters").
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: regolith-out
  labels:
    app.kubernetes.io/name: regolith
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client   # your cluster's ReadWriteMany class
  resources:
    requests:
      storage: 50Gi
