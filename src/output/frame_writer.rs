//! Files of a frame appear all together or not at all, and a rerun knows which frames are done.
//!
//! Every file is written under a hidden temporary name in its final folder, flushed to disk,
//! and then renamed (a rename within a folder is atomic on POSIX file systems); the image is
//! renamed last. Only then is the frame's record written (also aside, then renamed) into
//! `.regolith/frames/NNNNNN.json` with the SHA-256 of each file. A frame counts as finished
//! when its record exists and every file still has the recorded hash: `--resume` re-renders
//! everything else, so a kill at any instant loses at most the frame in flight.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::hash::sha256_hex;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Folder of the run's own bookkeeping inside the output folder.
pub const STATE_DIR: &str = ".regolith";
const PARTIAL_SUFFIX: &str = ".partial";

/// A written file: path relative to the output folder (with `/`), SHA-256 hex, size.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileRecord {
    pub path: String,
    pub sha256: String,
    pub bytes: u64,
}

/// What the run remembers of a finished frame: its frames.csv cells and its files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    pub frame: u64,
    /// frames.csv cells in column order.
    pub row: Vec<String>,
    pub files: Vec<FileRecord>,
}

/// Writes `bytes` to `path` atomically: aside, flushed, renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
    let tmp = partial_name(path);
    let mut f = fs::File::create(&tmp).map_err(|e| Error::write(&tmp, e))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(|e| Error::write(&tmp, e))?;
    fs::rename(&tmp, path).map_err(|e| Error::write(path, e))
}

fn partial_name(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}{PARTIAL_SUFFIX}"))
}

/// Path of a frame's record.
pub fn record_path(out: &Path, frame: u64) -> PathBuf {
    out.join(STATE_DIR).join("frames").join(format!("{frame:06}.json"))
}

/// Writes a frame's files (relative path, bytes; the last one is renamed last) and then its
/// record. Returns the record.
pub fn write_frame(out: &Path, frame: u64, row: Vec<String>, files: Vec<(String, Vec<u8>)>) -> Result<FrameRecord> {
    let mut staged = Vec::with_capacity(files.len());
    let mut records = Vec::with_capacity(files.len());
    for (rel, bytes) in &files {
        let path = out.join(rel);
        let dir = path.parent().unwrap_or(out);
        fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
        let tmp = partial_name(&path);
        let mut f = fs::File::create(&tmp).map_err(|e| Error::write(&tmp, e))?;
        f.write_all(bytes).and_then(|_| f.sync_all()).map_err(|e| Error::write(&tmp, e))?;
        staged.push((tmp, path));
        records.push(FileRecord { path: rel.clone(), sha256: sha256_hex(bytes), bytes: bytes.len() as u64 });
    }
    for (tmp, path) in staged {
        fs::rename(&tmp, &path).map_err(|e| Error::write(&path, e))?;
    }
    let record = FrameRecord { frame, row, files: records };
    let json = serde_json::to_vec_pretty(&record).expect("records serialise");
    write_atomic(&record_path(out, frame), &json)?;
    Ok(record)
}

/// The record of `frame` if it exists and every file it lists still has its hash.
pub fn verified_record(out: &Path, frame: u64) -> Option<FrameRecord> {
    let text = fs::read(record_path(out, frame)).ok()?;
    let record: FrameRecord = serde_json::from_slice(&text).ok()?;
    let intact = record.frame == frame
        && record.files.iter().all(|f| fs::read(out.join(&f.path)).is_ok_and(|b| sha256_hex(&b) == f.sha256));
    intact.then_some(record)
}

/// Every record in the output folder, by frame id (unverified: for rebuilding the tables).
pub fn all_records(out: &Path) -> Result<Vec<FrameRecord>> {
    let dir = out.join(STATE_DIR).join("frames");
    let Ok(entries) = fs::read_dir(&dir) else { return Ok(Vec::new()) };
    let mut records = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !name.ends_with(".json") {
            continue;
        }
        let text = fs::read(entry.path()).map_err(|e| Error::other(format!("{}: {e}", entry.path().display())))?;
        let record: FrameRecord = serde_json::from_slice(&text)
            .map_err(|e| Error::other(format!("{}: unreadable frame record: {e}", entry.path().display())))?;
        records.push(record);
    }
    records.sort_by_key(|r| r.frame);
    Ok(records)
}

/// Removes temporaries a killed run left behind (anything named `.*.partial`), recursively.
pub fn remove_partials(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            remove_partials(&path);
        } else if name.starts_with('.') && name.ends_with(PARTIAL_SUFFIX) {
            let _ = fs::remove_file(&path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_recorded_verified_and_damage_is_noticed() {
        let out = std::env::temp_dir().join(format!("regolith-fw-{}", std::process::id()));
        let _ = fs::remove_dir_all(&out);
        let files =
            vec![("depth/000007.exr".to_string(), vec![1u8, 2, 3]), ("images/000007.png".to_string(), b"png".to_vec())];
        let rec = write_frame(&out, 7, vec!["7".into()], files).unwrap();
        assert_eq!(rec.files[1].sha256, sha256_hex(b"png"));
        assert_eq!(verified_record(&out, 7).unwrap(), rec);
        assert!(!out.join("images/.000007.png.partial").exists());
        assert_eq!(all_records(&out).unwrap().len(), 1);
        // A damaged file makes the frame unfinished.
        fs::write(out.join("images/000007.png"), b"PNG").unwrap();
        assert!(verified_record(&out, 7).is_none());
        assert!(verified_record(&out, 8).is_none());
        fs::write(out.join("images/.000009.png.partial"), b"half").unwrap();
        remove_partials(&out);
        assert!(!out.join("images/.000009.png.partial").exists());
        let _ = fs::remove_dir_all(&out);
    }
}
