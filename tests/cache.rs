//! The set-up cache (`--cache DIR`, `REGOLITH_CACHE`): a second process reads what the first
//! built (a procedural body's shaped surface, the body's tree, the per-face horizons, the auto
//! exposure) and renders the same bytes as a run without a cache; concurrent shards racing on
//! an empty cache all succeed alike; a damaged entry of any kind is found, rebuilt and
//! replaced, never used; a changed input misses, a file changed in place too. Every run here
//! has a cache folder of its own under the test's scratch folder (none writes into ~/.cache).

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

/// The kinds of the cache's entries (`v1/KIND/KEY.bin`), one per entry, sorted.
fn kinds(cache: &Path) -> Vec<String> {
    let mut k: Vec<String> = entries(cache)
        .0
        .iter()
        .map(|p| p.parent().unwrap().file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    k.sort();
    k
}

/// Entries of one kind.
fn count_of(cache: &Path, kind: &str) -> usize {
    kinds(cache).iter().filter(|k| *k == kind).count()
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
    assert_eq!(entries(&cache).1, Vec::<PathBuf>::new());
    // A plain model: nothing to shape, so no surface entry.
    assert_eq!(kinds(&cache), ["exposure", "horizons", "tree"]);
    let warm = run(&args, &root.join("warm"), Some(&cache));
    let said = stderr(&warm);
    for what in
        ["body tree read from the cache", "per-face horizons read from the cache", "auto exposure read from the cache"]
    {
        assert!(said.contains(what), "{what}: {said}");
    }
    assert!(!said.contains("built"), "{said}");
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
    // One entry of each kind, complete (the next process reads them all), and no partial file
    // left behind.
    let (_, stray) = entries(&cache);
    assert_eq!(stray, Vec::<PathBuf>::new());
    assert_eq!(kinds(&cache), ["exposure", "horizons", "tree"]);
    let next = run(&args, &root.join("next"), Some(&cache));
    assert!(!stderr(&next).contains("built"), "{}", stderr(&next));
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
    let plain = outputs(&root.join("plain"));
    let all = entries(&cache).0;
    assert_eq!(all.len(), 3, "{all:?}");
    // Each kind in turn: a flipped bit in the middle of the payload (a horizon, a tree box or
    // the exposure changed: images would change if it were used), a truncated file, and an
    // empty one.
    for entry in &all {
        let good = std::fs::read(entry).unwrap();
        let mut flipped = good.clone();
        flipped[good.len() / 2] ^= 0x04;
        let cut = good[..good.len() - good.len().min(100)].to_vec();
        for (name, bytes) in [("flipped", flipped), ("truncated", cut), ("empty", Vec::new())] {
            std::fs::write(entry, &bytes).unwrap();
            let out = root.join(name);
            let o = run(&args, &out, Some(&cache));
            let e = stderr(&o);
            let what = entry.display();
            assert!(e.contains("warning") && e.contains("rebuilding") && e.contains("rebuilt"), "{what} {name}: {e}");
            assert_eq!(plain, outputs(&out), "{what} {name}");
            assert_eq!(std::fs::read(entry).unwrap(), good, "{what} {name}: the entry is replaced by a good one");
        }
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
    let count = || count_of(&cache, "horizons");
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
    // The shaped surfaces: one per seed; the trees: one per mesh (two models, two seeds).
    assert_eq!(count_of(&cache, "surface"), 2);
    assert_eq!(count_of(&cache, "tree"), 4);
    // `--no-cache` and REGOLITH_CACHE=off write nothing; without either the default is
    // $XDG_CACHE_HOME/regolith.
    let xdg = root.join("xdg");
    let args = small("itokawa_768.obj", &[]);
    checked(command(&args, &root.join("g"), None, &[("REGOLITH_CACHE", Path::new("off"))]).output().unwrap());
    checked(command(&args, &root.join("h"), None, &[]).output().unwrap());
    assert!(!xdg.exists() && !root.join("g.home").exists() && !root.join("h.home").exists());
    checked(command(&args, &root.join("i"), None, &[("XDG_CACHE_HOME", &xdg)]).output().unwrap());
    assert_eq!(count_of(&xdg.join("regolith"), "horizons"), 1);
    let via_env = root.join("env");
    checked(command(&args, &root.join("j"), None, &[("REGOLITH_CACHE", &via_env)]).output().unwrap());
    assert_eq!(count_of(&via_env, "horizons"), 1);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_procedural_body_is_shaped_once_and_a_file_changed_in_place_misses() {
    let root = scratch("cache-body");
    let cache = root.join("cache");
    let csv = write_csv(&root, "t.csv", "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,-2.2,0.4,9e7,-1.04e8,4.4e7\n");
    let model = root.join("m.obj");
    std::fs::copy(shipped_model("itokawa_768.obj"), &model).unwrap();
    // Craters (refinement and displacement: the shaped surface), boulders (placed on the
    // surface's tree), relief; small and quick.
    let args: Vec<String> = [
        "--model",
        model.to_str().unwrap(),
        "--trajectory",
        csv.to_str().unwrap(),
        "--family",
        "rocky",
        "--seed",
        "5",
        "--width",
        "40",
        "--height",
        "32",
        "--spp",
        "2",
        "--set",
        "render.max_bounces=1",
        "--set",
        "body.boulders.small.count=[20,20]",
    ]
    .map(String::from)
    .to_vec();
    run(&args, &root.join("plain"), None);
    let cold = run(&args, &root.join("cold"), Some(&cache));
    assert!(stderr(&cold).contains("body surface built and cached"), "{}", stderr(&cold));
    assert_eq!(kinds(&cache), ["exposure", "surface", "tree"], "boulders: no horizons under auto");
    let warm = run(&args, &root.join("warm"), Some(&cache));
    let said = stderr(&warm);
    for what in
        ["body surface read from the cache", "body tree read from the cache", "auto exposure read from the cache"]
    {
        assert!(said.contains(what), "{what}: {said}");
    }
    let plain = outputs(&root.join("plain"));
    assert!(std::fs::read(root.join("plain/boulders.csv")).unwrap().len() > 100, "boulders were placed");
    for run_dir in ["cold", "warm"] {
        assert_eq!(plain, outputs(&root.join(run_dir)), "{run_dir}");
        for f in ["craters.csv", "boulders.csv"] {
            assert_eq!(
                std::fs::read(root.join("plain").join(f)).unwrap(),
                std::fs::read(root.join(run_dir).join(f)).unwrap()
            );
        }
    }
    // The trajectory rewritten under the same name (the camera elsewhere): the exposure misses;
    // the body's pixel footprint changed too, so its surface is shaped anew.
    write_csv(&root, "t.csv", "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,-3.5,0.4,9e7,-1.04e8,4.4e7\n");
    let moved = run(&args, &root.join("moved"), Some(&cache));
    assert!(stderr(&moved).contains("auto exposure built and cached"), "{}", stderr(&moved));
    assert_eq!(count_of(&cache, "exposure"), 2);
    // The model rewritten under the same name (another shape): surface and tree miss.
    std::fs::copy(shipped_model("itokawa_12k.obj"), &model).unwrap();
    let other = run(&args, &root.join("other"), Some(&cache));
    let said = stderr(&other);
    assert!(said.contains("body surface built and cached") && said.contains("body tree built and cached"), "{said}");
    let _ = std::fs::remove_dir_all(&root);
}
