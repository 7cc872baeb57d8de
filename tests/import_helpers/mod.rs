//! Helpers of the `regolith import` end-to-end tests (tests/import.rs,
//! tests/import_instruments.rs): run an import, read its record and first row, or expect a
//! refusal.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use crate::common::{regolith, scratch, stderr};

pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/real").join(name)
}

/// Imports `files` into `dir/t.csv`; returns the record (import.json) and the first data row.
pub fn import(dir: &Path, files: &[PathBuf], extra: &[&str]) -> (serde_json::Value, Vec<(String, String)>) {
    let out = dir.join("t.csv");
    let mut args: Vec<String> = vec!["import".into()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    args.extend(["-o".into(), out.display().to_string(), "-q".into()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    let o = regolith(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let record: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("t.import.json")).unwrap()).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let row: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    (record, header.into_iter().zip(row).collect())
}

pub fn field(row: &[(String, String)], k: &str) -> String {
    row.iter().find(|(h, _)| h == k).unwrap_or_else(|| panic!("no column {k}")).1.clone()
}

pub fn num(row: &[(String, String)], k: &str) -> f64 {
    field(row, k).parse().unwrap()
}

/// The check named (prefix) in a record: (difference, passes).
pub fn check(record: &serde_json::Value, prefix: &str) -> (f64, bool) {
    let c = record["frames"][0]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"].as_str().unwrap().starts_with(prefix))
        .unwrap_or_else(|| panic!("no check {prefix}: {record}"));
    (c["difference"].as_f64().unwrap(), c["passes"].as_bool().unwrap())
}

pub fn range(row: &[(String, String)]) -> f64 {
    (num(row, "cam_x").powi(2) + num(row, "cam_y").powi(2) + num(row, "cam_z").powi(2)).sqrt()
}

/// Runs an import expected to fail on bad input: exit 2, every `needles` in the message,
/// nothing written.
pub fn refused(name: &str, files: &[PathBuf], needles: &[&str]) {
    let dir = scratch(name);
    let out = dir.join("t.csv");
    let mut args: Vec<String> = vec!["import".into()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    args.extend(["-o".into(), out.display().to_string(), "--image-out".into(), dir.join("real").display().to_string()]);
    let o = regolith(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {msg}");
    for n in needles {
        assert!(msg.contains(n), "{name}: `{n}` not in: {msg}");
    }
    assert!(
        !out.exists() && !dir.join("t.toml").exists() && !dir.join("real").exists(),
        "{name}: something was written"
    );
}
