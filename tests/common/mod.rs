//! Helpers shared by the end-to-end tests: scratch folders, scenarios, the binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use regolith::render::{self, Film, Stream};
use regolith::scenario::layers::{Override, resolve};
use regolith::sequence::{self, Prepared};

/// A fresh, empty scratch folder unique to this test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regolith-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A shape model the project ships in `models/` (provenance and licence in models/README.md).
pub fn shipped_model(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(name);
    assert!(p.exists(), "shape model {} not found in the repository's models/", p.display());
    p
}

/// Writes a trajectory CSV into `dir` and returns its path.
pub fn write_csv(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A scenario from `--set` style assignments, loaded and checked.
pub fn prepared(sets: &[String]) -> Prepared {
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse_set(s).unwrap()).collect();
    let resolved = resolve(None, &overrides).unwrap();
    sequence::prepare(&resolved).unwrap()
}

/// Renders trajectory row `i` of a prepared scenario with truth.
pub fn film(p: &Prepared, i: usize) -> Film {
    render::render_frame(&p.scene, &sequence::view(p, i), &p.settings, Stream::Image, true, &|_| {})
}

/// Runs the regolith binary, with the set-up cache off (the suite's default: no test writes
/// into ~/.cache; tests/cache.rs gives its runs a cache folder of their own).
pub fn regolith(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args(args)
        .env("REGOLITH_CACHE", "off")
        .output()
        .expect("the binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Ray-sphere intersection of a ray from `o` along unit `d` with the sphere of radius `r` at
/// the origin: nearest positive distance.
pub fn ray_sphere(o: glam::DVec3, d: glam::DVec3, r: f64) -> Option<f64> {
    let b = o.dot(d);
    let closest = o - d * b;
    let h2 = r * r - closest.length_squared();
    (h2 >= 0.0).then(|| -b - h2.sqrt()).filter(|t| *t > 0.0)
}
