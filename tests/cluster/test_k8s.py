"""The Kubernetes manifests of deploy/k8s, without a cluster.

What is tested: every manifest against the Kubernetes OpenAPI schemas of 1.29 (the first with
backoffLimitPerIndex on by default) and of the newest version kubernetes-validate bundles,
strictly (unknown fields are errors), offline (kubectl's --dry-run=client needs an API server
for discovery, so it cannot run here); the index mapping (Indexed, REGOLITH_SHARDS ==
completions, --shard-from-env --resume, volumes that exist and agree between the render and
merge Jobs); and the manifests run as written: each index's container command, with the
environment Kubernetes gives it (JOB_COMPLETION_INDEX, $(VAR) expansion) and its volumes mapped
to local folders, `parallelism` pods at a time, then the merge Job's command, ending with the
single run's bytes. Not tested: a real API server, the scheduler, the image, the storage class.
"""

import filecmp
import os
import re
import subprocess
from pathlib import Path

import kubernetes_validate
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
K8S = REPO / "deploy" / "k8s"
BIN = os.environ.get("REGOLITH_BIN", str(REPO / "target" / "release" / "regolith"))
# The test renders the shipped scenario smaller; the same options go to every pod and the
# single run, so the comparison stands.
SMALLER = ["--width", "64", "--height", "64", "--spp", "4", "--set", "trajectory.frames=12",
           "--set", "exposure.preview_size=32", "--set", "exposure.preview_spp=4"]


def documents():
    docs = {}
    for f in sorted(K8S.glob("*.yaml")):
        for d in yaml.safe_load_all(f.read_text()):
            if d:
                docs[(d["kind"], d["metadata"]["name"])] = d
    return docs


@pytest.mark.parametrize("version", ["1.29.0", kubernetes_validate.latest_version()])
def test_manifests_match_the_kubernetes_schemas(version):
    files = sorted(K8S.glob("*.yaml"))
    assert {f.name for f in files} >= {"render-job.yaml", "merge-job.yaml", "volume.yaml", "scenario.yaml"}
    for f in files:
        for d in yaml.safe_load_all(f.read_text()):
            kubernetes_validate.validate(d, version, strict=True)
    # And a wrong field is caught, so the check checks something.
    bad = documents()[("Job", "regolith-render")]
    bad["spec"]["completionsCount"] = 3
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(bad, version, strict=True)


def container_env(c, index):
    env = {e["name"]: e["value"] for e in c.get("env", [])}
    env["JOB_COMPLETION_INDEX"] = str(index)
    return env


def expand(arg, env):
    """Kubernetes' $(VAR) expansion in command and args ($$ escapes)."""
    return re.sub(r"\$\$|\$\(([A-Za-z_][A-Za-z0-9_]*)\)",
                  lambda m: "$" if m.group(0) == "$$" else env.get(m.group(1), m.group(0)), arg)


def test_the_index_mapping_is_consistent():
    docs = documents()
    render, merge = docs[("Job", "regolith-render")], docs[("Job", "regolith-merge")]
    spec = render["spec"]
    assert spec["completionMode"] == "Indexed"
    pod = spec["template"]["spec"]
    assert pod["restartPolicy"] == "Never"
    (c,) = pod["containers"]
    args = c["command"] + c["args"]
    assert args[:2] == ["regolith", "render"] and "--shard-from-env" in args and "--resume" in args
    assert int(container_env(c, 0)["REGOLITH_SHARDS"]) == spec["completions"]
    assert 1 <= spec["parallelism"] <= spec["completions"]
    # Every mount has a volume; claims and config maps exist among the manifests.
    for job in (render, merge):
        p = job["spec"]["template"]["spec"]
        vols = {v["name"]: v for v in p["volumes"]}
        for cont in p["containers"]:
            for m in cont["volumeMounts"]:
                v = vols[m["name"]]
                if "persistentVolumeClaim" in v:
                    assert ("PersistentVolumeClaim", v["persistentVolumeClaim"]["claimName"]) in docs
                if "configMap" in v:
                    assert ("ConfigMap", v["configMap"]["name"]) in docs
    pvc = docs[("PersistentVolumeClaim", "regolith-out")]
    assert pvc["spec"]["accessModes"] == ["ReadWriteMany"], "every pod writes into one folder"
    # The merge reads the folder the pods write.
    out = args[args.index("--out") + 1]
    (m,) = merge["spec"]["template"]["spec"]["containers"]
    assert m["command"] + m["args"][:1] == ["regolith", "merge"] and out in m["args"]


def mapped(arg, mounts):
    for inside, outside in mounts.items():
        if arg == inside or arg.startswith(inside + "/"):
            return str(outside) + arg[len(inside):]
    return arg


def test_the_jobs_run_as_written_give_the_single_runs_bytes(tmp_path):
    docs = documents()
    render, merge = docs[("Job", "regolith-render")], docs[("Job", "regolith-merge")]
    # Volumes: the claim is a local folder, the config map its files.
    scenario_dir = tmp_path / "scenario"
    scenario_dir.mkdir()
    for name, text in docs[("ConfigMap", "regolith-scenario")]["data"].items():
        (scenario_dir / name).write_text(text)
    claim = tmp_path / "volume"
    claim.mkdir()

    def mounts_of(pod):
        vols = {v["name"]: v for v in pod["volumes"]}
        return {m["mountPath"]: claim if "persistentVolumeClaim" in vols[m["name"]] else scenario_dir
                for c in pod["containers"] for m in c["volumeMounts"]}

    def command(job, index):
        pod = job["spec"]["template"]["spec"]
        (c,) = pod["containers"]
        env = container_env(c, index)
        argv = [mapped(expand(a, env), mounts_of(pod)) for a in c["command"] + c["args"]]
        assert argv[0] == "regolith"
        clean = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "JOB_COMPLETION", "REGOLITH_"))}
        return [BIN] + argv[1:], {**clean, **env}

    spec = render["spec"]
    pending = list(range(spec["completions"]))
    while pending:
        batch, pending = pending[:spec["parallelism"]], pending[spec["parallelism"]:]
        procs = []
        for i in batch:
            argv, env = command(render, i)
            procs.append(subprocess.Popen(argv + SMALLER + ["--quiet"], env=env,
                                          stderr=subprocess.PIPE, text=True))
        for p in procs:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err
    argv, env = command(merge, 0)
    done = subprocess.run(argv + ["--quiet"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr

    single = tmp_path / "single"
    argv, env = command(render, 0)
    argv = [a for a in argv if a not in ("--shard-from-env", "--resume")]
    argv[argv.index("--out") + 1] = str(single)
    ran = subprocess.run(argv + SMALLER + ["--quiet"], env=env, capture_output=True, text=True, timeout=300)
    assert ran.returncode == 0, ran.stderr

    merged = claim / "merged"
    assert_same_tree(merged, single)
    assert not list(claim.rglob("*.partial")) and not list(claim.rglob("claims/*"))


def assert_same_tree(a, b):
    files = lambda root: sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())
    fa, fb = files(a), files(b)
    assert fa == fb
    assert len(fa) > 12 * 4
    for rel in fa:
        assert filecmp.cmp(a / rel, b / rel, shallow=False), rel
