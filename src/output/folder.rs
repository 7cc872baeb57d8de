//! The bookkeeping of an output folder beside its frames, and the tables built from it.
//!
//! `.regolith/` holds `run.json` (the digest of the scenario: a folder belongs to one scenario
//! and version), `tables.json` (the frames.csv header, the manifest's head and the catalogue
//! files: everything that, with the per-frame records, makes frames.csv and manifest.json),
//! `tasks/` (one file per distinct run selection: the frames the whole run selects before
//! sharding and the ones this shard was given, so `regolith merge` can tell a missing frame
//! from one that was never asked for), `frames/` (the records, see [`super::frame_writer`]) and
//! `claims/` (see [`super::claim`]). Every file is written whole and renamed into place, and
//! what several writers write is the same for all of them, so concurrent writers agree.

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::frame_writer::{self, FileRecord, FrameRecord, STATE_DIR};
use super::{frames_csv, manifest};
use crate::error::{Error, Result};
use crate::hash::sha256_hex;

/// What rebuilds frames.csv and manifest.json from the records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tables {
    /// frames.csv columns.
    pub header: Vec<String>,
    /// manifest.json without `frames` and `files`.
    pub manifest_head: Value,
    /// The feature catalogues written once per folder (craters.csv, boulders.csv).
    pub catalogue: Vec<FileRecord>,
}

/// Path of a folder's tables description.
pub fn tables_path(out: &Path) -> PathBuf {
    out.join(STATE_DIR).join("tables.json")
}

impl Tables {
    pub fn save(&self, out: &Path) -> Result<()> {
        frame_writer::write_atomic(&tables_path(out), &serde_json::to_vec_pretty(self).expect("serialises"))
    }

    pub fn load(out: &Path) -> Result<Tables> {
        let path = tables_path(out);
        let bytes = fs::read(&path).map_err(|e| Error::read(&path, e))?;
        serde_json::from_slice(&bytes).map_err(|e| Error::input(path.display().to_string(), format!("unreadable: {e}")))
    }

    /// frames.csv and manifest.json for these records (sorted by frame).
    pub fn build(&self, records: &[FrameRecord]) -> (Vec<u8>, Vec<u8>) {
        let csv = frames_csv::render(&self.header, records.iter().map(|r| r.row.clone()));
        let mut files: Vec<FileRecord> = records.iter().flat_map(|r| r.files.iter().cloned()).collect();
        files.push(FileRecord { path: "frames.csv".into(), sha256: sha256_hex(&csv), bytes: csv.len() as u64 });
        files.extend(self.catalogue.iter().cloned());
        files.sort_by(|a, b| a.path.cmp(&b.path));
        let frames: Vec<u64> = records.iter().map(|r| r.frame).collect();
        let manifest = manifest::assemble(&self.manifest_head, &frames, &files);
        (csv, manifest)
    }

    /// Rewrites frames.csv and manifest.json from every record in the folder, safely beside
    /// other writers: after its rename a writer reads the records again and rewrites until what
    /// it wrote matches them, so whichever writer renames last leaves tables that hold every
    /// frame recorded before it looked (records are only ever added).
    pub fn rebuild(&self, out: &Path) -> Result<()> {
        let mut tables = self.build(&frame_writer::all_records(out)?);
        for _ in 0..100 {
            frame_writer::write_atomic(&out.join("frames.csv"), &tables.0)?;
            frame_writer::write_atomic(&out.join("manifest.json"), &tables.1)?;
            let now = self.build(&frame_writer::all_records(out)?);
            if now == tables {
                return Ok(());
            }
            tables = now;
        }
        Err(Error::other(format!("{}: the frame records kept changing while the tables were rebuilt", out.display())))
    }
}

/// What one run of a folder was asked to render.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    /// Every frame id of the run before sharding (the trajectory under `--frames`): the frames
    /// a single unsharded run writes.
    pub selection: Vec<u64>,
    /// `[I, N]`, 1-based, when sharded.
    pub shard: Option<(u32, u32)>,
    /// The frame ids this run was given.
    pub frames: Vec<u64>,
}

impl Task {
    /// A file name that is the same for every run with the same selection and shard.
    fn file_name(&self) -> String {
        let range = match (self.selection.first(), self.selection.last()) {
            (Some(a), Some(b)) => format!("frames-{a}-{b}-n{}", self.selection.len()),
            _ => "frames-none".into(),
        };
        match self.shard {
            Some((i, n)) => format!("{range}-shard-{i}-of-{n}.json"),
            None => format!("{range}-all.json"),
        }
    }

    pub fn save(&self, out: &Path) -> Result<()> {
        let path = out.join(STATE_DIR).join("tasks").join(self.file_name());
        frame_writer::write_atomic(&path, &serde_json::to_vec(self).expect("serialises"))
    }

    /// "shard 2/3" or "the unsharded run".
    pub fn describe(&self) -> String {
        match self.shard {
            Some((i, n)) => format!("shard {i}/{n}"),
            None => "the unsharded run".into(),
        }
    }
}

/// Every task recorded in a folder.
pub fn tasks(out: &Path) -> Result<Vec<Task>> {
    let mut tasks: Vec<Task> = frame_writer::read_json_dir(&out.join(STATE_DIR).join("tasks"), "task record")?;
    tasks.sort_by_key(|t: &Task| t.shard);
    Ok(tasks)
}

/// The digest recorded in a folder's run.json.
pub fn run_digest(out: &Path) -> Option<String> {
    let text = fs::read(out.join(STATE_DIR).join("run.json")).ok()?;
    let v: Value = serde_json::from_slice(&text).ok()?;
    v["digest"].as_str().map(String::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_rebuild_from_records_and_survive_a_round_trip() {
        let out = std::env::temp_dir().join(format!("regolith-folder-{}", std::process::id()));
        let _ = fs::remove_dir_all(&out);
        let tables = Tables {
            header: vec!["frame".into(), "x".into()],
            manifest_head: serde_json::json!({ "a": 0.1 + 0.2, "b": [1e-300, 1.0 / 3.0] }),
            catalogue: vec![FileRecord { path: "craters.csv".into(), sha256: "00".into(), bytes: 1 }],
        };
        tables.save(&out).unwrap();
        assert_eq!(Tables::load(&out).unwrap(), tables, "floats survive JSON exactly");
        for f in [2u64, 1] {
            frame_writer::write_frame(
                &out,
                f,
                vec![f.to_string(), "y".into()],
                vec![(format!("images/{f}.png"), vec![f as u8])],
            )
            .unwrap();
        }
        tables.rebuild(&out).unwrap();
        let csv = fs::read_to_string(out.join("frames.csv")).unwrap();
        assert_eq!(csv.lines().collect::<Vec<_>>(), ["frame,x", "1,y", "2,y"]);
        let m: Value = serde_json::from_slice(&fs::read(out.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(m["frames"], serde_json::json!([1, 2]));
        let paths: Vec<&str> = m["files"].as_array().unwrap().iter().map(|f| f["path"].as_str().unwrap()).collect();
        assert_eq!(paths, ["craters.csv", "frames.csv", "images/1.png", "images/2.png"]);
        let task = Task { selection: vec![1, 2], shard: Some((2, 2)), frames: vec![2] };
        task.save(&out).unwrap();
        task.save(&out).unwrap();
        assert_eq!(tasks(&out).unwrap(), vec![task]);
        let _ = fs::remove_dir_all(&out);
    }
}
