//! Files of a frame appear all together or not at all, and a rerun knows which frames are done.
//!
//! Every file is written under a hidden temporary name in its final folder, flushed to disk,
//! and then renamed (a rename within a folder is atomic on POSIX file systems); the image is
//! renamed last. Only then is the frame's record written (also aside, then renamed) into
//! `.regolith/frames/NNNNNN.json` with the SHA-256 of each file. A frame counts as finished
//! when its record exists and every file still has the recorded hash: `--resume` re-renders
//! everything else, so a kill at any instant loses at most the frame in flight.
//!
//! Several writers may share a folder (see [`super::claim`]): temporaries carry the writer's
//! [`Owner::tag`], so no two writers ever stage under the same name, and only temporaries of
//! writers that are dead (or silent for a whole lease) are swept.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::hash::sha256_hex;
use serde::{Deserialize, Serialize};

use super::claim::{Liveness, Owner};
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

/// `.NAME.TAG.partial`: hidden, and this process's own.
fn partial_name(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}{PARTIAL_SUFFIX}", Owner::me().tag()))
}

/// Puts `bytes` at `path` unless something is already there (then leaves it alone and returns
/// false): staged aside, then hard-linked into place, which fails atomically if the name exists,
/// on NFS too. File systems without hard links fall back to a rename (last writer wins).
pub fn publish_once(path: &Path, bytes: &[u8]) -> Result<bool> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
    let tmp = partial_name(path);
    let mut f = fs::File::create(&tmp).map_err(|e| Error::write(&tmp, e))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(|e| Error::write(&tmp, e))?;
    let placed = match fs::hard_link(&tmp, path) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(_) if !path.exists() => fs::rename(&tmp, path).map(|_| true).map_err(|e| Error::write(path, e)),
        Err(_) => Ok(false),
    };
    let _ = fs::remove_file(&tmp);
    placed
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
    write_record(out, &record)?;
    Ok(record)
}

/// Writes a frame's record (its files must be in place).
pub fn write_record(out: &Path, record: &FrameRecord) -> Result<()> {
    let json = serde_json::to_vec_pretty(record).expect("records serialise");
    write_atomic(&record_path(out, record.frame), &json)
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
    let mut records: Vec<FrameRecord> = read_json_dir(&out.join(STATE_DIR).join("frames"), "frame record")?;
    records.sort_by_key(|r| r.frame);
    Ok(records)
}

/// Every `*.json` file of a bookkeeping folder (none if it does not exist), skipping hidden
/// temporaries; `what` names them in errors.
pub fn read_json_dir<T: serde::de::DeserializeOwned>(dir: &Path, what: &str) -> Result<Vec<T>> {
    let Ok(entries) = fs::read_dir(dir) else { return Ok(Vec::new()) };
    let mut items = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !name.ends_with(".json") {
            continue;
        }
        let text = fs::read(entry.path()).map_err(|e| Error::other(format!("{}: {e}", entry.path().display())))?;
        let item = serde_json::from_slice(&text)
            .map_err(|e| Error::other(format!("{}: unreadable {what}: {e}", entry.path().display())))?;
        items.push(item);
    }
    Ok(items)
}

/// Removes, recursively, the temporaries (`.*.partial`) that writers which are gone left
/// behind: those of dead processes on this host, those untouched for longer than `lease`
/// (another host's), and untagged ones (older versions of regolith). A live writer's are kept.
pub fn remove_stale_partials(dir: &Path, lease: std::time::Duration) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            remove_stale_partials(&path, lease);
        } else if name.starts_with('.') && name.ends_with(PARTIAL_SUFFIX) && partial_is_stale(&entry, lease) {
            let _ = fs::remove_file(&path);
        }
    }
}

fn partial_is_stale(entry: &fs::DirEntry, lease: std::time::Duration) -> bool {
    let name = entry.file_name().to_string_lossy().into_owned();
    let stem = &name[..name.len() - PARTIAL_SUFFIX.len()];
    // The tag is the last dot-separated part: `<host key>-<pid>-<start>`.
    let tag = stem.rsplit('.').next().unwrap_or("");
    if tag.split('-').count() != 3 {
        return true;
    }
    let old = entry.metadata().and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().unwrap_or_default() > lease);
    Owner::liveness_of_tag(tag) == Liveness::Dead || old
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
        assert!(!out.join(format!("images/.000007.png.{}.partial", Owner::me().tag())).exists());
        assert_eq!(all_records(&out).unwrap().len(), 1);
        // A damaged file makes the frame unfinished.
        fs::write(out.join("images/000007.png"), b"PNG").unwrap();
        assert!(verified_record(&out, 7).is_none());
        assert!(verified_record(&out, 8).is_none());
        // Temporaries: an old untagged one and a dead writer's go; a live writer's stays.
        let lease = std::time::Duration::from_secs(60);
        let dead = Owner { start_ticks: Owner::me().start_ticks + 1, ..Owner::me().clone() };
        let names = [
            ".000009.png.partial".to_string(),
            format!(".000009.exr.{}.partial", dead.tag()),
            format!(".000010.png.{}.partial", Owner::me().tag()),
        ];
        for n in &names {
            fs::write(out.join("images").join(n), b"half").unwrap();
        }
        remove_stale_partials(&out, lease);
        let left: Vec<bool> = names.iter().map(|n| out.join("images").join(n).exists()).collect();
        assert_eq!(left, [false, false, true]);
        // Publishing once: the first bytes stay.
        assert!(publish_once(&out.join("run.json"), b"first").unwrap());
        assert!(!publish_once(&out.join("run.json"), b"second").unwrap());
        assert_eq!(fs::read(out.join("run.json")).unwrap(), b"first");
        let _ = fs::remove_dir_all(&out);
    }
}
