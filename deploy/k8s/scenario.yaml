# The scenario the pods render, mounted at /scenario. Any scenario TOML works; relative paths in
# it (trajectory.file, model.file) are relative to /scenario, so a trajectory CSV can go in
# here too (ConfigMaps hold up to 1 MiB), or put large inputs on the output volume.
apiVersion: v1
kind: ConfigMap
metadata:
  name: regolith-scenario
  labels:
    app.kubernetes.io/name: regolith
data:
  scenario.toml: |
    name = "k8s-example"
    seed = 1
    [trajectory]
    kind = "orbit"
    frames = 64
    [camera]
    width = 512
    height = 512
    [render]
    spp = 64
