//! The one loop: a scenario in, a folder of frames with ground truth out.
//!
//! Order matters for "a bad input never leaves anything written": the body, the trajectory
//! and every row are loaded and checked before the output folder is touched. Then the
//! exposure is fixed for the whole sequence, and frames are rendered one after another (each
//! one in parallel over tiles), written aside and renamed, and recorded so that `--resume`
//! skips what is done and `--shard` runs can be merged.
//!
//! Files: this one holds the run ([`run`]); `prepare` loads and checks everything before
//! anything is written, `out_dir` takes the output folder and writes what it holds once,
//! `frame` renders one trajectory row into its files, `body_folder` writes the body alone
//! (`regolith body`).

mod body_folder;
mod frame;
mod out_dir;
mod prepare;
pub mod setup_cache;

pub use body_folder::write_body;
pub use frame::{FrameData, Rows, TruthWanted, render_frame_data, view};
pub use prepare::{Prepared, check_against_body, horizons_key, prepare, prepare_with};
pub use setup_cache::SetupCache;

use std::collections::{BTreeSet, VecDeque};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use crate::error::{Error, Result};
use crate::imaging::ExposureInfo;
use crate::output::claim::{self, Attempt};
use crate::output::folder::Task;
use crate::output::frame_writer;
use crate::scenario::Resolved;
use crate::trajectory::Trajectory;
use frame::render_row;
use out_dir::{catalogue_files, digest, prepare_out_dir, tables};

/// How a run goes, beyond the scenario (none of this changes a single output byte).
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Inclusive range of frame ids.
    pub frames: Option<(u64, u64)>,
    /// Shard I of N (1-based): rows whose index in the trajectory is I-1 modulo N.
    pub shard: Option<(u32, u32)>,
    pub force: bool,
    pub resume: bool,
    /// Print nothing but errors.
    pub quiet: bool,
    /// The set-up cache (default: none).
    pub cache: SetupCache,
}

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub out: PathBuf,
    pub rendered: Vec<u64>,
    pub skipped: Vec<u64>,
    pub seconds: f64,
    pub rays: u64,
    pub exposure: ExposureInfo,
    /// Wall time of the body build (load, refinement, features, trees), s.
    pub body_seconds: f64,
    /// Wall time before the first frame (body, checks, folder, exposure preview), s.
    pub setup_seconds: f64,
    /// Wall time of the exposure preview (part of the set-up), s.
    pub exposure_seconds: f64,
}

/// Trajectory row indices a run renders: `--frames` then `--shard`.
pub fn select(traj: &Trajectory, opts: &RunOptions) -> Result<Vec<usize>> {
    let mut chosen: Vec<usize> = (0..traj.rows.len()).collect();
    if let Some((a, b)) = opts.frames {
        if a > b {
            return Err(Error::input("--frames", format!("{a}..{b}: the first id is after the last")));
        }
        chosen.retain(|&i| (a..=b).contains(&traj.rows[i].frame));
        if chosen.is_empty() {
            let ids = traj.rows.iter().map(|r| r.frame);
            let (lo, hi) = (ids.clone().min().unwrap_or(0), ids.max().unwrap_or(0));
            return Err(Error::input(
                "--frames",
                format!("{a}..{b} selects no frame; the trajectory has ids {lo}..{hi}"),
            ));
        }
    }
    if let Some((i, n)) = opts.shard {
        chosen.retain(|&k| k % n as usize == (i - 1) as usize);
    }
    Ok(chosen)
}

/// `regolith render`: the whole run. Safe beside other writers of the same folder (array tasks
/// on a shared file system): each frame is claimed before it is rendered, frames another live
/// writer holds are done last, after waiting for that writer to finish them or to die.
pub fn run(resolved: &Resolved, opts: &RunOptions) -> Result<RunSummary> {
    let start = Instant::now();
    let lease = claim::lease_from_env()?;
    let p = prepare_with(resolved, &opts.cache)?;
    let chosen = select(&p.trajectory, opts)?;
    let selection = select(&p.trajectory, &RunOptions { shard: None, ..opts.clone() })?;
    // Before anything is written: auto exposure may find nothing to expose for.
    let exposure_start = Instant::now();
    let (exposure_info, exposure_use) = p.choose_exposure_cached()?;
    let exposure_seconds = exposure_start.elapsed().as_secs_f64();
    let out = PathBuf::from(&p.scenario.output.dir);
    prepare_out_dir(&out, opts, &digest(&p.scenario), lease)?;
    let ids = |rows: &[usize]| rows.iter().map(|&i| p.trajectory.rows[i].frame).collect::<Vec<u64>>();
    Task { selection: ids(&selection), shard: opts.shard, frames: ids(&chosen) }.save(&out)?;
    let catalogue = catalogue_files(&p);
    for (path, bytes) in &catalogue {
        frame_writer::write_atomic(&out.join(path), bytes)?;
    }

    let tables = tables(&p, &exposure_info, &catalogue);
    tables.save(&out)?;
    let setup_seconds = start.elapsed().as_secs_f64();

    let (mut todo, mut skipped) = (Vec::new(), Vec::new());
    for &i in &chosen {
        let frame = p.trajectory.rows[i].frame;
        if opts.resume && frame_writer::verified_record(&out, frame).is_some() {
            skipped.push(frame);
        } else {
            todo.push(i);
        }
    }

    let per_frame = p.intrinsics.width as u64 * p.intrinsics.height as u64 * p.settings.spp as u64;
    let bar = if !opts.quiet && std::io::stderr().is_terminal() {
        let b = ProgressBar::new(per_frame * todo.len() as u64);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {percent}% samples, {elapsed} elapsed, ETA {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let log = |msg: String| {
        if !opts.quiet && bar.is_none() {
            eprintln!("{msg}");
        }
    };
    let mut cached = Vec::new();
    if p.cache.is_on() {
        for (what, used) in [("body surface", &p.surface), ("body tree", &p.tree)] {
            if *used != setup_cache::CacheUse::NotNeeded {
                cached.push(format!("{what} {}", used.describe()));
            }
        }
    }
    if p.horizons != setup_cache::CacheUse::NotNeeded {
        cached.push(format!("per-face horizons {}", p.horizons.describe()));
    }
    if exposure_use != setup_cache::CacheUse::NotNeeded {
        cached.push(format!("auto exposure {}", exposure_use.describe()));
    }
    if !cached.is_empty() {
        log(format!("regolith: set-up {setup_seconds:.2} s; {}", cached.join("; ")));
    }
    log(format!(
        "regolith: {} frame(s) to render into {} ({} already done), {}x{} px, {} spp, exposure {} full scale {:.6e} W m^-2 sr^-1",
        todo.len(),
        out.display(),
        skipped.len(),
        p.intrinsics.width,
        p.intrinsics.height,
        p.settings.spp,
        exposure_info.mode,
        exposure_info.full_scale_radiance_w_m2_sr
    ));

    let mut rendered = Vec::new();
    let mut rays = 0u64;
    let mut last_tables = Instant::now();
    let total = todo.len();
    let mut queue: VecDeque<usize> = todo.into();
    let (mut busy_in_a_row, mut waited_for) = (0, BTreeSet::new());
    while let Some(i) = queue.pop_front() {
        let frame = p.trajectory.rows[i].frame;
        let _claim = match claim::try_claim(&out, frame, lease)? {
            Attempt::Owned(c) => c,
            Attempt::Busy(owner) => {
                if waited_for.insert(frame) {
                    let who = owner.map_or("another writer".to_string(), |o| o.to_string());
                    log(format!(
                        "frame {frame:06} is being rendered by {who}; rendering it later if that writer stops"
                    ));
                }
                queue.push_back(i);
                busy_in_a_row += 1;
                if busy_in_a_row >= queue.len() {
                    // Every frame left is held by others: wait for them to finish or to die.
                    std::thread::sleep(CLAIM_POLL.min(lease / 4));
                    busy_in_a_row = 0;
                }
                continue;
            }
        };
        busy_in_a_row = 0;
        if frame_writer::verified_record(&out, frame).is_some() {
            skipped.push(frame); // another writer finished it meanwhile
            continue;
        }
        let t0 = Instant::now();
        let n = rendered.len() + 1;
        if let Some(b) = &bar {
            b.set_message(format!("frame {frame:06} ({n}/{total})"));
        }
        let inc = |k: u64| {
            if let Some(b) = &bar {
                b.inc(k)
            }
        };
        let (cells, files, frame_rays) = render_row(&p, i, &exposure_info, &inc)?;
        frame_writer::write_frame(&out, frame, cells, files)?;
        rays += frame_rays;
        rendered.push(frame);
        let dt = t0.elapsed().as_secs_f64();
        log(format!("frame {frame:06} ({n}/{total}): {dt:.2} s, {:.2} M rays/s", frame_rays as f64 / dt / 1e6));
        if last_tables.elapsed() > Duration::from_secs(15) {
            tables.rebuild(&out)?;
            last_tables = Instant::now();
        }
    }
    tables.rebuild(&out)?;
    claim::sweep(&out, lease, |f| frame_writer::verified_record(&out, f).is_some());
    frame_writer::remove_stale_partials(&out, lease);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let seconds = start.elapsed().as_secs_f64();
    log(format!("regolith: {} frame(s) in {seconds:.1} s; outputs in {}", rendered.len(), out.display()));
    let body_seconds = p.body_seconds;
    Ok(RunSummary {
        out,
        rendered,
        skipped,
        seconds,
        rays,
        exposure: exposure_info,
        body_seconds,
        setup_seconds,
        exposure_seconds,
    })
}

/// How often a writer whose remaining frames are all claimed by others looks again.
const CLAIM_POLL: Duration = Duration::from_millis(500);
