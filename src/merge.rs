//! `regolith merge OUT DIR...`: shard folders into one folder whose files, frames.csv and
//! manifest.json are byte for byte those of a single unsharded run.
//!
//! Everything is checked before anything is written, and every problem is reported at once:
//! folders of different scenarios or selections, frames still being rendered (a live claim),
//! a frame two folders hold with different bytes, files that no longer match their record, and
//! missing frames, each named with the folder and shard that was to render it. Two folders
//! holding the same frame with the same bytes (a task rerun into another folder) is accepted:
//! the bytes are what a single run writes either way. A failed shard is completed by rerunning
//! that shard alone with `--resume` into its own folder; then the merge goes through.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

use clap::Args;

use crate::error::{Error, Result};
use crate::hash::sha256_hex;
use crate::output::claim;
use crate::output::folder::{self, Tables, Task};
use crate::output::frame_writer::{self, FrameRecord, STATE_DIR};

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The merged folder: new or empty.
    pub out: PathBuf,
    /// Render folders of one scenario (shards, reruns), in any order.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Hard-link the files instead of copying them (one file system). Safe: regolith never
    /// rewrites a file in place, so a later run in a shard folder cannot change the merge.
    #[arg(long)]
    pub link: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// What a merge wrote.
#[derive(Debug, Clone)]
pub struct MergeSummary {
    pub frames: usize,
    pub files: usize,
    pub bytes: u64,
}

pub fn run(args: &MergeArgs) -> Result<()> {
    let s = merge(&args.out, &args.dirs, args.link)?;
    if !args.quiet {
        eprintln!(
            "regolith: merged {} frame(s) from {} folder(s) into {}: {} files, {:.1} MiB",
            s.frames,
            args.dirs.len(),
            args.out.display(),
            s.files,
            s.bytes as f64 / (1024.0 * 1024.0)
        );
    }
    Ok(())
}

/// One input folder, read and verified.
struct Shard {
    dir: PathBuf,
    digest: String,
    tables: Tables,
    tasks: Vec<Task>,
    /// Finished frames: a record whose every file still has its hash.
    records: BTreeMap<u64, FrameRecord>,
    /// Recorded frames whose files no longer match: frame, the first bad file.
    damaged: Vec<(u64, String)>,
}

impl Shard {
    fn read(dir: &Path) -> Result<Shard> {
        let name = dir.display().to_string();
        if !dir.is_dir() {
            return Err(Error::input(name, "no such folder"));
        }
        let digest = folder::run_digest(dir)
            .ok_or_else(|| Error::input(&name, "not a regolith render folder (no readable .regolith/run.json)"))?;
        let tables = Tables::load(dir).map_err(|_| {
            Error::input(
                &name,
                "no .regolith/tables.json (rendered by an older regolith?); finish it with render --resume",
            )
        })?;
        let tasks = folder::tasks(dir)?;
        if tasks.is_empty() {
            return Err(Error::input(&name, "no .regolith/tasks record of what it was asked to render"));
        }
        let (mut records, mut damaged) = (BTreeMap::new(), Vec::new());
        for r in frame_writer::all_records(dir)? {
            match r.files.iter().find(|f| !fs::read(dir.join(&f.path)).is_ok_and(|b| sha256_hex(&b) == f.sha256)) {
                None => {
                    records.insert(r.frame, r);
                }
                Some(bad) => damaged.push((r.frame, bad.path.clone())),
            }
        }
        Ok(Shard { dir: dir.to_path_buf(), digest, tables, tasks, records, damaged })
    }

    fn name(&self) -> String {
        self.dir.display().to_string()
    }

    /// "shard 2/3" (or the shards a shared folder was given).
    fn describe(&self) -> String {
        let d: Vec<String> = self.tasks.iter().map(Task::describe).collect();
        d.join(", ")
    }

    fn assigned(&self) -> BTreeSet<u64> {
        self.tasks.iter().flat_map(|t| t.frames.iter().copied()).collect()
    }
}

/// A list of frame ids for a message: the first few, then how many more.
fn list(frames: &[u64]) -> String {
    let shown: Vec<String> = frames.iter().take(8).map(|f| f.to_string()).collect();
    match frames.len() {
        n if n > 8 => format!("{} and {} more", shown.join(", "), n - 8),
        _ => shown.join(", "),
    }
}

/// Merges `dirs` into `out` (see the module header). Returns what was written.
pub fn merge(out: &Path, dirs: &[PathBuf], link: bool) -> Result<MergeSummary> {
    let lease = claim::lease_from_env()?;
    let out_abs = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    for d in dirs {
        if std::path::absolute(d).is_ok_and(|a| a == out_abs) {
            return Err(Error::input(out.display().to_string(), "the merged folder is also one of the inputs"));
        }
    }
    if fs::read_dir(out).is_ok_and(|mut d| d.next().is_some()) {
        return Err(Error::input(out.display().to_string(), "exists and is not empty; merge writes a new folder"));
    }
    let shards: Vec<Shard> = dirs.iter().map(|d| Shard::read(d)).collect::<Result<_>>()?;
    let refuse =
        |problems: Vec<String>| Error::input("regolith merge", format!("refused:\n  - {}", problems.join("\n  - ")));

    // One scenario, one selection.
    let first = &shards[0];
    let mut problems = Vec::new();
    for s in &shards[1..] {
        if s.digest != first.digest {
            problems.push(format!(
                "{}: rendered from a different scenario (or regolith version) than {} (scenario digests {} and {})",
                s.name(),
                first.name(),
                &s.digest[..12.min(s.digest.len())],
                &first.digest[..12.min(first.digest.len())]
            ));
        } else if s.tables != first.tables {
            problems.push(format!(
                "{}: same scenario as {} but different tables (exposure, header)",
                s.name(),
                first.name()
            ));
        }
    }
    let selection = first.tasks[0].selection.clone();
    for s in &shards {
        if let Some(t) = s.tasks.iter().find(|t| t.selection != selection) {
            problems.push(format!(
                "{}: {} selected {} frame(s) ({}), {} selected {} ({}): runs of different --frames",
                s.name(),
                t.describe(),
                t.selection.len(),
                list(&t.selection),
                first.name(),
                selection.len(),
                list(&selection)
            ));
        }
    }
    if !problems.is_empty() {
        return Err(refuse(problems));
    }

    // Nothing in flight.
    for s in &shards {
        for c in claim::all_claims(&s.dir).iter().filter(|c| !c.is_stale(lease)) {
            let who = c.owner.as_ref().map_or("a writer".into(), |o| o.to_string());
            problems.push(format!(
                "{}: frame {} is being rendered now by {who} (claim renewed {:.0} s ago); wait for it to finish",
                s.name(),
                c.frame,
                c.age.as_secs_f64()
            ));
        }
    }

    // Each frame once, or the same bytes twice; nothing outside the selection.
    let wanted: BTreeSet<u64> = selection.iter().copied().collect();
    let mut finished: BTreeMap<u64, (usize, &FrameRecord)> = BTreeMap::new();
    for (k, s) in shards.iter().enumerate() {
        let outside: Vec<u64> = s.records.keys().filter(|f| !wanted.contains(f)).copied().collect();
        if !outside.is_empty() {
            problems.push(format!("{}: holds frame(s) {} that the selection does not have", s.name(), list(&outside)));
        }
        for (f, r) in s.records.iter().filter(|(f, _)| wanted.contains(f)) {
            match finished.get(f) {
                Some((k0, r0)) if *r0 != r => {
                    let file = r.files.iter().zip(&r0.files).find(|(a, b)| a != b).map(|(a, _)| a.path.clone());
                    problems.push(format!(
                        "frame {f} differs between {} and {}{}",
                        shards[*k0].name(),
                        s.name(),
                        file.map(|p| format!(" ({p})")).unwrap_or_default()
                    ));
                }
                Some(_) => {}
                None => {
                    finished.insert(*f, (k, r));
                }
            }
        }
    }

    // Every frame of the selection, or the shard that failed to render it.
    let missing: Vec<u64> = selection.iter().filter(|f| !finished.contains_key(f)).copied().collect();
    let mut unexplained: BTreeSet<u64> = missing.iter().copied().collect();
    for s in &shards {
        let assigned = s.assigned();
        let theirs: Vec<u64> = missing.iter().filter(|f| assigned.contains(f)).copied().collect();
        if theirs.is_empty() {
            continue;
        }
        theirs.iter().for_each(|f| {
            unexplained.remove(f);
        });
        let damaged: Vec<String> = s
            .damaged
            .iter()
            .filter(|(f, _)| theirs.contains(f))
            .map(|(f, p)| format!("frame {f}: {p} does not match its record"))
            .collect();
        problems.push(format!(
            "{} ({}) is incomplete or failed: {} of its {} frame(s) not finished ({}){}; rerun it with --resume into the same folder",
            s.name(),
            s.describe(),
            theirs.len(),
            assigned.len(),
            list(&theirs),
            if damaged.is_empty() { String::new() } else { format!("; {}", damaged.join("; ")) }
        ));
    }
    if !unexplained.is_empty() {
        // Which shard they belong to, by the sharding the other folders used.
        let n = shards.iter().flat_map(|s| s.tasks.iter()).find_map(|t| t.shard.map(|(_, n)| n));
        let of_shards: BTreeSet<String> = unexplained
            .iter()
            .filter_map(|f| {
                let pos = selection.iter().position(|x| x == f)?;
                n.map(|n| format!("{}/{n}", pos % n as usize + 1))
            })
            .collect();
        let which = if of_shards.is_empty() {
            String::new()
        } else {
            format!(" (frames of shard {})", of_shards.into_iter().collect::<Vec<_>>().join(", "))
        };
        problems.push(format!(
            "frame(s) {} are in none of the folders given{which}; add the folder that holds them, or render them",
            list(&unexplained.into_iter().collect::<Vec<_>>())
        ));
    }
    if !problems.is_empty() {
        return Err(refuse(problems));
    }

    // Write: the bookkeeping of a single run, the catalogue, every frame, then the tables.
    let tables = &first.tables;
    fs::create_dir_all(out.join(STATE_DIR)).map_err(|e| Error::write(out, e))?;
    let run_json = fs::read(first.dir.join(STATE_DIR).join("run.json")).map_err(|e| Error::other(e.to_string()))?;
    frame_writer::write_atomic(&out.join(STATE_DIR).join("run.json"), &run_json)?;
    tables.save(out)?;
    Task { selection: selection.clone(), shard: None, frames: selection.clone() }.save(out)?;
    let (mut files, mut bytes) = (0usize, 0u64);
    for rec in &tables.catalogue {
        let from = shards
            .iter()
            .map(|s| s.dir.join(&rec.path))
            .find(|p| fs::read(p).is_ok_and(|b| sha256_hex(&b) == rec.sha256))
            .ok_or_else(|| refuse(vec![format!("{}: in none of the folders with its recorded SHA-256", rec.path)]))?;
        place(&from, &out.join(&rec.path), link)?;
    }
    for (k, r) in finished.values() {
        for f in &r.files {
            place(&shards[*k].dir.join(&f.path), &out.join(&f.path), link)?;
            files += 1;
            bytes += f.bytes;
        }
        frame_writer::write_record(out, r)?;
    }
    tables.rebuild(out)?;
    Ok(MergeSummary { frames: finished.len(), files, bytes })
}

/// Copies (or hard-links) one file into the merged folder, aside then renamed.
fn place(from: &Path, to: &Path, link: bool) -> Result<()> {
    if link {
        if let Some(dir) = to.parent() {
            fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
        }
        if fs::hard_link(from, to).is_ok() {
            return Ok(());
        }
    }
    let bytes = fs::read(from).map_err(|e| Error::read(from, e))?;
    frame_writer::write_atomic(to, &bytes)
}
