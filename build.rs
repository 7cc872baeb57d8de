//! Fingerprints the program's source and locked dependencies at build time
//! (`REGOLITH_SOURCE_DIGEST`): the set-up cache keys its entries on it, so that a build from
//! other code never reads what this one stored, even under the same version number.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let mut paths = vec![PathBuf::from("Cargo.lock"), PathBuf::from("Cargo.toml")];
    files(Path::new("src"), &mut paths);
    files(Path::new("vendor"), &mut paths);
    paths.sort();
    let mut h = DefaultHasher::new();
    for p in &paths {
        p.hash(&mut h);
        std::fs::read(p).unwrap_or_default().hash(&mut h);
    }
    println!("cargo:rustc-env=REGOLITH_SOURCE_DIGEST={:016x}", h.finish());
    for p in ["src", "vendor", "Cargo.lock", "Cargo.toml"] {
        println!("cargo:rerun-if-changed={p}");
    }
}
