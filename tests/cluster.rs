//! Clusters without a cluster: several writers on one folder at once (one of them SIGKILLed
//! mid-frame), shard folders merged (and every refusal of a bad merge), and the shard taken from
//! Slurm's and Kubernetes' variables. Each ends with the single run's bytes. The real Slurm
//! test is tests/cluster/slurm.sh (run by ./run-tests; see its header).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;
use regolith::output::claim::Owner;

/// Small and fast: merges and shard mapping. (A small preview keeps each process's set-up short.)
const SMALL: &[&str] = &[
    "--width",
    "64",
    "--height",
    "64",
    "--spp",
    "8",
    "--set",
    "trajectory.frames=6",
    "--set",
    "exposure.preview_size=32",
    "--set",
    "exposure.preview_spp=4",
    "--quiet",
];
/// Frames long enough (~0.5 s each on two cores) to be caught and killed mid-frame.
const SLOW: &[&str] = &[
    "--width",
    "96",
    "--height",
    "96",
    "--spp",
    "48",
    "--set",
    "trajectory.frames=6",
    "--set",
    "exposure.preview_size=32",
    "--set",
    "exposure.preview_spp=4",
    "--quiet",
];

/// The scheduler variables a test must not inherit (the suite may itself run under Slurm).
const SCHEDULER_VARS: &[&str] = &[
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "SLURM_ARRAY_TASK_STEP",
    "JOB_COMPLETION_INDEX",
    "REGOLITH_SHARDS",
    "REGOLITH_CLAIM_LEASE_S",
];

fn command(args: &[&str], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_regolith"));
    c.args(args).env("REGOLITH_CACHE", "off");
    for v in SCHEDULER_VARS {
        c.env_remove(v);
    }
    c.envs(env.iter().copied());
    c
}

fn render_args<'a>(out: &'a Path, size: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["render", "--out", out.to_str().unwrap()];
    a.extend_from_slice(size);
    a.extend_from_slice(extra);
    a
}

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    command(args, env).output().expect("the binary runs")
}

fn spawn(args: &[&str]) -> Child {
    command(args, &[]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("the binary starts")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), stderr(o));
}

fn finish(c: Child) {
    let o = c.wait_with_output().unwrap();
    ok(&o);
}

/// Every file under `dir` (relative path -> bytes), the bookkeeping in `.regolith` included,
/// except the task records when `tasks` is false (sharded runs record their shard there).
fn tree(dir: &Path, tasks: bool) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, tasks: bool, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let rel = e.path().strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
            if e.path().is_dir() {
                if tasks || rel != ".regolith/tasks" {
                    walk(root, &e.path(), tasks, out);
                }
            } else {
                out.insert(rel, std::fs::read(e.path()).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, tasks, &mut out);
    out
}

/// Asserts two folders hold the same files, naming the first difference.
fn same_tree(got: &Path, want: &Path, tasks: bool) {
    let (g, w) = (tree(got, tasks), tree(want, tasks));
    let gk: Vec<&String> = g.keys().collect();
    let wk: Vec<&String> = w.keys().collect();
    assert_eq!(gk, wk, "{} and {} hold different files", got.display(), want.display());
    for (k, v) in &w {
        assert!(g[k] == *v, "{k} differs between {} and {}", got.display(), want.display());
    }
    // Nothing in flight is left: no temporaries, no claims.
    assert!(g.keys().all(|k| !k.ends_with(".partial") && !k.contains("claims/")), "leftovers in {}", got.display());
}

/// Waits until some frame of `out` is claimed by `pid` (the writer is mid-frame); returns it.
fn wait_for_claim(out: &Path, pid: u32) -> u64 {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(120) {
        for e in std::fs::read_dir(out.join(".regolith/claims")).into_iter().flatten().flatten() {
            let owner: Option<Owner> = std::fs::read(e.path()).ok().and_then(|b| serde_json::from_slice(&b).ok());
            if owner.is_some_and(|o| o.pid == pid) {
                return e.file_name().to_string_lossy().parse().unwrap();
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("process {pid} never claimed a frame in {}", out.display());
}

fn reference(root: &Path, size: &[&str]) -> PathBuf {
    let single = root.join("single");
    ok(&run(&render_args(&single, size, &[]), &[]));
    single
}

#[test]
fn two_and_three_writers_on_the_same_frames_give_the_single_runs_bytes() {
    let root = scratch("writers");
    let single = reference(&root, SLOW);

    // Two --resume writers started together on one empty folder.
    let two = root.join("two");
    let a = render_args(&two, SLOW, &["--resume"]);
    let (p, q) = (spawn(&a), spawn(&a));
    finish(p);
    finish(q);
    same_tree(&two, &single, true);

    // A plain run, then two --resume runs started while it is writing the same frames (the
    // case that used to fail with "cannot write" and left temporaries behind).
    let three = root.join("three");
    let first = spawn(&render_args(&three, SLOW, &[]));
    wait_for_claim(&three, first.id());
    let later = render_args(&three, SLOW, &["--resume"]);
    let (p, q) = (spawn(&later), spawn(&later));
    finish(first);
    finish(p);
    finish(q);
    same_tree(&three, &single, true);

    // Three shards of one array into one shared folder, started together.
    let shared = root.join("shared");
    let kids: Vec<Child> =
        ["1/3", "2/3", "3/3"].iter().map(|s| spawn(&render_args(&shared, SLOW, &["--resume", "--shard", s]))).collect();
    kids.into_iter().for_each(finish);
    same_tree(&shared, &single, false);
}

#[test]
fn a_writer_killed_mid_frame_is_taken_over_and_a_resume_completes_the_folder() {
    let root = scratch("killed");
    let single = reference(&root, SLOW);
    let out = root.join("out");
    let a = render_args(&out, SLOW, &["--resume"]);
    let mut victim = spawn(&a);
    let survivor = spawn(&a);
    let frame = wait_for_claim(&out, victim.id());
    victim.kill().unwrap(); // SIGKILL: no chance to clean up
    victim.wait().unwrap();
    assert!(
        out.join(format!(".regolith/claims/{frame:06}")).exists()
            || out.join(format!(".regolith/frames/{frame:06}.json")).exists()
    );
    // A temporary that a writer killed while staging a file would leave (pid of an exited
    // process on this host).
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = Owner { pid: gone.id(), start_ticks: 1, ..Owner::me().clone() };
    gone.wait().unwrap();
    std::fs::create_dir_all(out.join("images")).unwrap();
    std::fs::write(out.join(format!("images/.{frame:06}.png.{}.partial", dead.tag())), b"half a frame").unwrap();
    // The other writer takes the dead writer's claim over and finishes every frame.
    let o = survivor.wait_with_output().unwrap();
    ok(&o);
    // Then a --resume finds everything done and renders nothing.
    let again = run(&render_args(&out, &SLOW[..SLOW.len() - 1], &["--resume"]), &[]);
    ok(&again);
    assert!(stderr(&again).contains("0 frame(s) to render"), "{}", stderr(&again));
    same_tree(&out, &single, true);
}

#[test]
fn merged_shards_are_the_single_run_and_every_bad_merge_is_refused_by_name() {
    let root = scratch("merge");
    let single = reference(&root, SMALL);
    let shard = |name: &str, s: &str, extra: &[&str]| {
        let d = root.join(name);
        let mut x = vec!["--shard", s];
        x.extend_from_slice(extra);
        ok(&run(&render_args(&d, SMALL, &x), &[]));
        d
    };
    let (s1, s2, s3) = (shard("s1", "1/3", &[]), shard("s2", "2/3", &[]), shard("s3", "3/3", &[]));
    let merge = |out: &Path, dirs: &[&Path], extra: &[&str]| {
        let mut a = vec!["merge".to_string(), out.to_str().unwrap().to_string()];
        a.extend(dirs.iter().map(|d| d.to_str().unwrap().to_string()));
        a.extend(extra.iter().map(|s| s.to_string()));
        run(&a.iter().map(String::as_str).collect::<Vec<_>>(), &[])
    };
    let refused = |name: &str, dirs: &[&Path], needles: &[&str]| {
        let out = root.join(name);
        let o = merge(&out, dirs, &[]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        for n in needles {
            assert!(stderr(&o).contains(n), "{name}: expected `{n}` in: {}", stderr(&o));
        }
        assert!(!out.exists(), "{name}: a refused merge wrote {}", out.display());
    };

    // In any order, copied or hard-linked: the single run's folder, bookkeeping and all.
    ok(&merge(&root.join("m"), &[&s3, &s1, &s2], &[]));
    same_tree(&root.join("m"), &single, true);
    ok(&merge(&root.join("m-link"), &[&s1, &s2, &s3], &["--link"]));
    same_tree(&root.join("m-link"), &single, true);
    // The same frame twice with the same bytes (a task rerun into another folder) is fine.
    let s1b = shard("s1b", "1/3", &[]);
    ok(&merge(&root.join("m-dup"), &[&s1, &s1b, &s2, &s3], &[]));
    same_tree(&root.join("m-dup"), &single, true);

    // Refusals, each naming what is wrong and where.
    let s2_name = s2.display().to_string();
    refused("r-missing", &[&s1, &s3], &["none of the folders", "shard 2/3"]);
    let other = shard("seed7", "2/3", &["--seed", "7"]);
    refused("r-scenario", &[&s1, &other, &s3], &["different scenario", &other.display().to_string()]);
    let narrow = shard("narrow", "2/3", &["--frames", "0..3"]);
    refused("r-selection", &[&s1, &narrow, &s3], &["different --frames", &narrow.display().to_string()]);
    std::fs::create_dir_all(root.join("r-not-empty")).unwrap();
    std::fs::write(root.join("r-not-empty/x"), b"").unwrap();
    let o = merge(&root.join("r-not-empty"), &[&s1, &s2, &s3], &[]);
    assert!(o.status.code() == Some(2) && stderr(&o).contains("not empty"), "{}", stderr(&o));

    // Overlapping frames with different bytes: a copy of shard 1 with frame 0's image changed
    // (and its record made to agree, so only the overlap tells).
    let s1x = root.join("s1x");
    copy_dir(&s1, &s1x);
    let png = s1x.join("images/000000.png");
    let mut bytes = std::fs::read(&png).unwrap();
    *bytes.last_mut().unwrap() ^= 1;
    std::fs::write(&png, &bytes).unwrap();
    let rec_path = s1x.join(".regolith/frames/000000.json");
    let old = regolith::hash::sha256_hex(&std::fs::read(s1.join("images/000000.png")).unwrap());
    let rec = std::fs::read_to_string(&rec_path).unwrap().replace(&old, &regolith::hash::sha256_hex(&bytes));
    std::fs::write(&rec_path, rec).unwrap();
    refused("r-overlap", &[&s1, &s1x, &s2, &s3], &["frame 0 differs between", "images/000000.png"]);

    // A damaged file in a shard.
    let s3x = root.join("s3x");
    copy_dir(&s3, &s3x);
    std::fs::write(s3x.join("masks/000002.png"), b"not a png").unwrap();
    refused("r-damaged", &[&s1, &s2, &s3x], &["shard 3/3", "masks/000002.png does not match its record"]);

    // A frame in flight: a live claim (this test process, alive).
    let claim = s3.join(".regolith/claims/000005");
    std::fs::create_dir_all(claim.parent().unwrap()).unwrap();
    std::fs::write(&claim, serde_json::to_vec(Owner::me()).unwrap()).unwrap();
    refused("r-live", &[&s1, &s2, &s3], &["frame 5 is being rendered now", &s3.display().to_string()]);
    std::fs::remove_file(&claim).unwrap();

    // A failed shard: shard 2 killed mid-frame 4 (its record never written, its claim left by
    // a dead process). The merge names it; rerunning that shard alone completes it.
    std::fs::remove_file(s2.join(".regolith/frames/000004.json")).unwrap();
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = Owner { pid: gone.id(), start_ticks: 1, ..Owner::me().clone() };
    gone.wait().unwrap();
    std::fs::create_dir_all(s2.join(".regolith/claims")).unwrap();
    std::fs::write(s2.join(".regolith/claims/000004"), serde_json::to_vec(&dead).unwrap()).unwrap();
    refused("r-failed", &[&s1, &s2, &s3], &[&format!("{s2_name} (shard 2/3) is incomplete"), "not finished (4)"]);
    ok(&run(&render_args(&s2, SMALL, &["--shard", "2/3", "--resume"]), &[]));
    ok(&merge(&root.join("m-rerun"), &[&s1, &s2, &s3], &[]));
    same_tree(&root.join("m-rerun"), &single, true);
}

fn copy_dir(from: &Path, to: &Path) {
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let t = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::create_dir_all(to).unwrap();
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

#[test]
fn the_shard_comes_from_slurm_or_kubernetes_variables() {
    let root = scratch("from-env");
    let by_option = root.join("option");
    ok(&run(&render_args(&by_option, SMALL, &["--shard", "2/3"]), &[]));
    // Slurm: task 1 of an array 0-2; a rerun of that task alone (sbatch --array=1: count 1,
    // min 1) with the count pinned; Kubernetes: completion index 1 of 3.
    let cases: [(&str, &[(&str, &str)]); 3] = [
        (
            "slurm",
            &[
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_MAX", "2"),
            ],
        ),
        (
            "rerun",
            &[
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "1"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("REGOLITH_SHARDS", "3"),
            ],
        ),
        ("k8s", &[("JOB_COMPLETION_INDEX", "1"), ("REGOLITH_SHARDS", "3")]),
    ];
    for (name, vars) in cases {
        let d = root.join(name);
        ok(&run(&render_args(&d, SMALL, &["--shard-from-env"]), vars));
        same_tree(&d, &by_option, true);
    }

    // Missing or inconsistent variables: exit 2, naming them, nothing written.
    for (vars, needle) in [
        (&[][..], "SLURM_ARRAY_TASK_ID"),
        (&[("JOB_COMPLETION_INDEX", "1")][..], "REGOLITH_SHARDS"),
        (&[("JOB_COMPLETION_INDEX", "3"), ("REGOLITH_SHARDS", "3")][..], "not below REGOLITH_SHARDS=3"),
        (&[("SLURM_ARRAY_TASK_ID", "1")][..], "SLURM_ARRAY_TASK_COUNT"),
        (&[("SLURM_ARRAY_TASK_ID", "2"), ("JOB_COMPLETION_INDEX", "2")][..], "both"),
    ] {
        let bad = root.join("bad");
        let o = run(&render_args(&bad, SMALL, &["--shard-from-env"]), vars);
        assert_eq!(o.status.code(), Some(2), "{vars:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{vars:?}: expected `{needle}` in {}", stderr(&o));
        assert!(!bad.exists(), "{vars:?}: a refused run wrote its folder");
    }
    let both = run(&render_args(&root.join("bad"), SMALL, &["--shard-from-env", "--shard", "1/2"]), &[]);
    assert_eq!(both.status.code(), Some(2));
}
