//! The output folder of a run: taking it (a fresh folder, `--force` over an old one, or
//! `--resume` of the same scenario and version, checked by digest) and what it holds once per
//! folder: the catalogues (craters.csv, boulders.csv, landmarks.csv) and the tables
//! (frames.csv and manifest.json) built from the frame records.

use std::path::Path;
use std::time::Duration;

use sha2::{Digest, Sha256};

use super::{Prepared, RunOptions};
use crate::body;
use crate::error::{Error, Result};
use crate::hash::sha256_hex;
use crate::imaging::ExposureInfo;
use crate::output::folder::{self, Tables};
use crate::output::frame_writer::{self, FileRecord, STATE_DIR};
use crate::output::frames_csv;
use crate::output::manifest::Manifest;
use crate::scenario::Scenario;
use crate::truth::landmarks;

/// Digest of what determines the output bytes; a resumed folder must match it.
pub(super) fn digest(s: &Scenario) -> String {
    let mut s = s.clone();
    s.output.dir.clear();
    let mut h = Sha256::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update(serde_json::to_vec(&s).expect("serialises"));
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Entries regolith writes into an output folder (what --force removes).
const OWN_ENTRIES: &[&str] = &[
    "images",
    "depth",
    "normals",
    "masks",
    "shadow",
    "albedo",
    "coma",
    "jets",
    "nucleus",
    "limbs",
    "stars",
    "frames.csv",
    "manifest.json",
    "craters.csv",
    "boulders.csv",
    "features",
    "flow",
    "flow_back",
    "landmarks.csv",
    "export",
    STATE_DIR,
];

pub(super) fn prepare_out_dir(out: &Path, opts: &RunOptions, digest: &str, lease: Duration) -> Result<()> {
    let non_empty = std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false);
    let run_file = out.join(STATE_DIR).join("run.json");
    let run = serde_json::json!({ "digest": digest, "version": env!("CARGO_PKG_VERSION") });
    let run = serde_json::to_string_pretty(&run).expect("serialises");
    if opts.resume {
        // Several writers may start on one folder at once: the first to publish run.json
        // makes it theirs, the others check that it is the same scenario.
        let foreign = std::fs::read_dir(out).map(|d| d.flatten().any(|e| e.file_name() != STATE_DIR)).unwrap_or(false);
        if !run_file.exists() && foreign {
            return Err(Error::input(
                out.display().to_string(),
                "--resume: not a regolith output folder (no .regolith/run.json); use --force to start over",
            ));
        }
        if !run_file.exists() && frame_writer::publish_once(&run_file, run.as_bytes())? {
            return Ok(());
        }
        if folder::run_digest(out).as_deref() != Some(digest) {
            return Err(Error::input(
                out.display().to_string(),
                "--resume: this folder was rendered from a different scenario or version; use --force to start over",
            ));
        }
        frame_writer::remove_stale_partials(out, lease);
        return Ok(());
    }
    if non_empty && !opts.force {
        return Err(Error::input(
            out.display().to_string(),
            "output folder exists and is not empty; use --force to start over or --resume to finish it",
        ));
    }
    if non_empty {
        for name in OWN_ENTRIES {
            let p = out.join(name);
            let gone = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
            if let Err(e) = gone
                && e.kind() != std::io::ErrorKind::NotFound
            {
                return Err(Error::write(&p, e));
            }
        }
    }
    std::fs::create_dir_all(out.join(STATE_DIR)).map_err(|e| Error::write(out, e))?;
    frame_writer::write_atomic(&run_file, run.as_bytes())
}

/// The catalogues of a prepared body, once per folder: craters.csv and boulders.csv (a
/// procedural body), landmarks.csv (when features are on). Path and bytes.
pub fn catalogue_files(p: &Prepared) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    if !(p.craters.is_empty() && p.boulders.is_empty()) {
        files.push(("craters.csv".into(), body::catalogue::craters_csv(&p.craters)));
        files.push(("boulders.csv".into(), body::catalogue::boulders_csv(&p.boulders)));
    }
    if p.scenario.truth.features && !p.landmarks.is_empty() {
        files.push(("landmarks.csv".into(), landmarks::landmarks_csv(&p.landmarks)));
    }
    files
}

/// What makes frames.csv and manifest.json from the folder's frame records.
pub(super) fn tables(p: &Prepared, exposure: &ExposureInfo, catalogue: &[(String, Vec<u8>)]) -> Tables {
    let manifest = Manifest {
        scenario: &p.scenario,
        intrinsics: &p.intrinsics,
        exposure,
        body: &p.body,
        trajectory_source: &p.trajectory.source,
        undistorted_truth: p.undistorted_truth(),
    };
    Tables {
        header: frames_csv::header(&p.trajectory.extra_columns, p.scene.coma.is_some()),
        manifest_head: manifest.head(),
        catalogue: catalogue
            .iter()
            .map(|(path, bytes)| FileRecord {
                path: path.clone(),
                sha256: sha256_hex(bytes),
                bytes: bytes.len() as u64,
            })
            .collect(),
    }
}
