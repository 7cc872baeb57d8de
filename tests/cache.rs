//! The set-up cache (`--cache DIR`, `REGOLITH_CACHE`): a second process reads what the first
//! built and renders the same bytes as a run without a cache; concurrent shards racing on an
//! empty cache all succeed alike; a damaged entry is found, rebuilt and replaced, never used; a
//! changed input misses. Every run here has a cache folder of its own under the test's scratch
//! folder (none writes into ~/.cache).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::*;

/// One frame of plain Bennu, small: `auto` takes the horizons only because of the cache.
fn bennu_args(dir: &Path) -> Vec<String> {
    let csv = write_csv(dir, "t.csv", "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0.1,-0.95,0.25,9e7,-1.04e8,4.4e7\n");
    let model = shipped_model("bennu.ply");
    [
        "--model",
        model.to_str().unwrap(),
        "--trajectory",
        csv.to_str().unwrap(),
        "--width",
        "48",
        "--height",
        "40",
        "--spp",
        "2",
        "--threads",
        "2",
        "--set",
        "render.max_bounces=2",
    ]
    .map(String::from)
    .to_vec()
}

/// `regolith render ARGS --out OUT` with `cache` as `--cache` (None: `--no-cache`), and
/// REGOLITH_CACHE, HOME and XDG_CACHE_HOME out of the way unless `env` sets them.
fn command(args: &[String], out: &Path, cache: Option<&Path>, env: &[(&str, &Path)]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_regolith"));
    c.arg("render").args(args).arg("--out").arg(out).arg("--force");
    match cache {
        Some(dir) => c.arg("--cache").arg(dir),
        None if env.is_empty() => c.arg("--no-cache"),
        None => &mut c,
    };
    c.env_remove("REGOLITH_CACHE").env_remove("XDG_CACHE_HOME").env("HOME", out.with_extension("home"));
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

fn run(args: &[String], out: &Path, cache: Option<&Path>) -> Output {
    checked(command(args, out, cache, &[]).output().expect("the binary runs"))
}

fn checked(o: Output) -> Output {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), stderr(&o));
    o
}

/// Every output file but the ones that differ by nature (claims, the task's own record).
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    for sub in ["images", "depth", "normals", "masks", "limbs"] {
        for e in std::fs::read_dir(dir.join(sub)).into_iter().flatten().flatten() {
            files.insert(format!("{sub}/{}", e.file_name().to_string_lossy()), std::fs::read(e.path()).unwrap());
        }
    }
    for f in ["frames.csv", "manifest.json"] {
        files.insert(f.into(), std::fs::read(dir.join(f)).unwrap());
    }
    assert!(files.keys().any(|k| k.starts_with("images/")), "no image in {}", dir.display());
    files
}

/// The cache's entries (path, bytes), and any file that is not one.
fn entries(cache: &Path) -> (Vec<PathBuf>, Vec<PathBuf>) {
    let (mut good, mut other) = (Vec::new(), Vec::new());
    let mut stack = vec![cache.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "bin") {
                good.push(p);
            } else {
                other.push(p);
            }
        }
    }
    good.sort();
    (good, other)
}

#[test]
fn a_second_process_reads_the_cache_and_renders_the_bytes_of_a_run_without_one() {
    let root = scratch("cache-second");
    let args = bennu_args(&root);
    let cache = root.join("cache");
    run(&args, &root.join("plain"), None);
    assert!(!cache.exists());
    let cold = run(&args, &root.join("cold"), Some(&cache));
    assert!(stderr(&cold).contains("built and cached"), "{}", stderr(&cold));
    let (found, stray) = entries(&cache);
    assert_eq!((found.len(), stray.len()), (1, 0), "{found:?} {stray:?}");
    assert!(found[0].starts_with(cache.join("v1/horizons")), "{found:?}");
    let warm = run(&args, &root.join("warm"), Some(&cache));
    assert!(stderr(&warm).contains("read from the cache"), "{}", stderr(&warm));
    let plain = outputs(&root.join("plain"));
    assert_eq!(plain, outputs(&root.join("cold")));
    assert_eq!(plain, outputs(&root.join("warm")));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn concurrent_shards_on_an_empty_cache_all_succeed_with_the_same_outputs() {
    let root = scratch("cache-race");
    let args = bennu_args(&root);
    let cache = root.join("cache");
    let outs: Vec<PathBuf> = (0..4).map(|i| root.join(format!("shard{i}"))).collect();
    let children: Vec<_> = outs.iter().map(|o| command(&args, o, Some(&cache), &[]).spawn().unwrap()).collect();
    for c in children {
        checked(c.wait_with_output().unwrap());
    }
    let first = outputs(&outs[0]);
    for o in &outs[1..] {
        assert_eq!(first, outputs(o), "{}", o.display());
    }
    // One entry, complete (the next process reads it), and no partial file left behind.
    let (found, stray) = entries(&cache);
    assert_eq!((found.len(), stray.len()), (1, 0), "{found:?} {stray:?}");
    let next = run(&args, &root.join("next"), Some(&cache));
    assert!(stderr(&next).contains("read from the cache"), "{}", stderr(&next));
    assert_eq!(first, outputs(&root.join("next")));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_damaged_entry_is_rebuilt_and_replaced_never_used() {
    let root = scratch("cache-damage");
    let args = bennu_args(&root);
    let cache = root.join("cache");
    run(&args, &root.join("plain"), None);
    run(&args, &root.join("first"), Some(&cache));
    let entry = entries(&cache).0.remove(0);
    let good = std::fs::read(&entry).unwrap();
    let plain = outputs(&root.join("plain"));
    // A flipped bit in the middle of the payload (a horizon changed: images would change if it
    // were used), a truncated file, and an empty one.
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x04;
    for (name, bytes) in [("flipped", flipped), ("truncated", good[..good.len() - 100].to_vec()), ("empty", Vec::new())]
    {
        std::fs::write(&entry, &bytes).unwrap();
        let out = root.join(name);
        let o = run(&args, &out, Some(&cache));
        let e = stderr(&o);
        assert!(e.contains("warning") && e.contains("rebuilding") && e.contains("rebuilt"), "{name}: {e}");
        assert_eq!(plain, outputs(&out), "{name}");
        assert_eq!(std::fs::read(&entry).unwrap(), good, "{name}: the entry is replaced by a good one");
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_changed_input_misses_and_the_default_folder_follows_xdg() {
    let root = scratch("cache-keys");
    let cache = root.join("cache");
    let csv = write_csv(&root, "t.csv", "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,-3,0.5,9e7,-1.04e8,4.4e7\n");
    let small = |model: &str, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> =
            ["--model", shipped_model(model).to_str().unwrap(), "--trajectory"].map(String::from).to_vec();
        a.push(csv.to_str().unwrap().into());
        a.extend(["--width", "24", "--height", "24", "--spp", "1"].map(String::from));
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let count = || entries(&cache).0.len();
    // The same input twice: one entry. Another model: a second. The same model under another
    // subdivision: a third (the key is the mesh as refined).
    run(&small("itokawa_768.obj", &[]), &root.join("a"), Some(&cache));
    run(&small("itokawa_768.obj", &[]), &root.join("b"), Some(&cache));
    assert_eq!(count(), 1);
    run(&small("itokawa_12k.obj", &[]), &root.join("c"), Some(&cache));
    assert_eq!(count(), 2);
    // A procedural family on it (without boulders, beside which auto leaves the horizons out):
    // another entry per seed; the same seed again: none.
    let family = |seed: &str| {
        let none = ["small", "medium", "large"].map(|c| format!("body.boulders.{c}.count=[0,0]"));
        let mut extra = vec!["--family", "rocky", "--seed", seed];
        for set in &none {
            extra.extend(["--set", set.as_str()]);
        }
        small("itokawa_768.obj", &extra)
    };
    run(&family("1"), &root.join("d"), Some(&cache));
    assert_eq!(count(), 3);
    run(&family("2"), &root.join("e"), Some(&cache));
    assert_eq!(count(), 4);
    run(&family("1"), &root.join("f"), Some(&cache));
    assert_eq!(count(), 4);
    assert_eq!(outputs(&root.join("d")), outputs(&root.join("f")));
    // `--no-cache` and REGOLITH_CACHE=off write nothing; without either the default is
    // $XDG_CACHE_HOME/regolith.
    let xdg = root.join("xdg");
    let args = small("itokawa_768.obj", &[]);
    checked(command(&args, &root.join("g"), None, &[("REGOLITH_CACHE", Path::new("off"))]).output().unwrap());
    checked(command(&args, &root.join("h"), None, &[]).output().unwrap());
    assert!(!xdg.exists() && !root.join("g.home").exists() && !root.join("h.home").exists());
    checked(command(&args, &root.join("i"), None, &[("XDG_CACHE_HOME", &xdg)]).output().unwrap());
    assert_eq!(entries(&xdg.join("regolith")).0.len(), 1);
    let via_env = root.join("env");
    checked(command(&args, &root.join("j"), None, &[("REGOLITH_CACHE", &via_env)]).output().unwrap());
    assert_eq!(entries(&via_env).0.len(), 1);
    let _ = std::fs::remove_dir_all(&root);
}
