//! `regolith bench --scale` and `--faces`: the figures a cluster campaign is planned with.
//!
//! `--scale [FRAMES]` renders a long sequence (1,000 frames of rocky Bennu at 256 x 256, 16 spp)
//! through the real `regolith render` loop into a folder, and reports throughput (frames per
//! hour, per core, per CPU-hour), the per-process set-up a shard pays (body build and exposure
//! preview: not cached across shards, so it is measured against the frame time), and resident
//! memory sampled during the run, to show it stays flat (no growth per frame).
//!
//! `--faces N` subdivides each model (Loop, the same code as `body.subdivision_levels`) until it
//! has at least N faces and benchmarks it like the other scenes: load and build time, peak
//! memory, seconds per frame.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::{BenchArgs, cpu_seconds};
use crate::error::{Error, Result};
use crate::scenario::layers::{Override, resolve};
use crate::sequence::{self, RunOptions};

/// A /proc/self/status field in KiB, as bytes.
fn status_bytes(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

fn mib(b: u64) -> f64 {
    b as f64 / (1024.0 * 1024.0)
}

/// One memory sample during the run.
struct Sample {
    seconds: f64,
    frames: usize,
    rss: u64,
}

fn frames_done(out: &Path) -> usize {
    std::fs::read_dir(out.join(".regolith/frames"))
        .map(|d| d.flatten().filter(|e| e.file_name().to_string_lossy().ends_with(".json")).count())
        .unwrap_or(0)
}

/// `bench --scale FRAMES`.
pub fn run_scale(args: &BenchArgs, frames: u32) -> Result<()> {
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let model = args.models.join("bennu.ply");
    let (out, keep) = match &args.out {
        Some(d) => (d.join("scale"), true),
        None => (std::env::temp_dir().join(format!("regolith-bench-scale-{}", std::process::id())), false),
    };
    let mut sets = vec![
        format!("model.file={:?}", model.display().to_string()),
        "body.family=\"rocky\"".to_string(),
        "camera.width=256".into(),
        "camera.height=256".into(),
        "render.spp=16".into(),
        format!("trajectory.frames={frames}"),
        format!("output.dir={:?}", out.display().to_string()),
    ];
    sets.extend(args.set.iter().cloned());
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse_set(s)).collect::<Result<_>>()?;
    let resolved = resolve(None, &overrides)?;
    let c = &resolved.scenario.camera;
    println!(
        "regolith {} bench --scale: {} frames of rocky Bennu ({}), {}x{} px, {} spp, one orbit at 4 bounding radii, {threads} thread(s), through `regolith render` into {}",
        env!("CARGO_PKG_VERSION"),
        resolved.scenario.trajectory.frames,
        model.display(),
        c.width,
        c.height,
        resolved.scenario.render.spp,
        out.display()
    );
    if !args.set.is_empty() {
        println!("  overrides: {}", args.set.join(" "));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::other(format!("cannot start {threads} threads: {e}")))?;
    let opts = RunOptions { force: true, quiet: true, ..RunOptions::default() };

    // Memory, sampled from beside the run (the loop itself is the real one, untouched).
    let stop = AtomicBool::new(false);
    let t0 = Instant::now();
    let cpu0 = cpu_seconds();
    let (summary, samples) = std::thread::scope(|scope| {
        let monitor = scope.spawn(|| {
            let mut samples = Vec::new();
            let mut last_print = Instant::now() - Duration::from_secs(3600);
            while !stop.load(Ordering::Relaxed) {
                let s = Sample {
                    seconds: t0.elapsed().as_secs_f64(),
                    frames: frames_done(&out),
                    rss: status_bytes("VmRSS:").unwrap_or(0),
                };
                if last_print.elapsed() >= Duration::from_secs(30) {
                    println!(
                        "  t = {:>6.0} s: {:>5} frames done, resident {:.0} MiB, peak so far {:.0} MiB",
                        s.seconds,
                        s.frames,
                        mib(s.rss),
                        mib(status_bytes("VmHWM:").unwrap_or(0))
                    );
                    last_print = Instant::now();
                }
                samples.push(s);
                std::thread::sleep(Duration::from_secs(2));
            }
            samples
        });
        let summary = pool.install(|| sequence::run(&resolved, &opts));
        stop.store(true, Ordering::Relaxed);
        (summary, monitor.join().unwrap_or_default())
    });
    let s = summary?;
    let cpu = cpu_seconds() - cpu0;
    let peak = status_bytes("VmHWM:").unwrap_or(0);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).map_err(|e| Error::read(&out, e))?)
            .map_err(|e| Error::other(e.to_string()))?;
    let body = &manifest["body"];
    let n = s.rendered.len() as f64;
    let render_s = s.seconds - s.setup_seconds;
    let per_frame = render_s / n;
    println!(
        "  set-up once per process: {:.2} s, of which body build {:.2} s ({} faces, {} craters, {} boulders) and exposure preview {:.2} s ({} frames at {} spp); the rest is checks",
        s.setup_seconds,
        s.body_seconds,
        body["faces"],
        body["craters"],
        body["boulders"],
        s.exposure_seconds,
        s.exposure.preview_frames.len(),
        s.exposure.preview_spp.unwrap_or(0)
    );
    println!(
        "  {} frames in {:.1} s after set-up: {:.3} s/frame, {:.0} frames/hour, {:.0} frames/hour/core ({threads} threads); CPU time {:.0} s: {:.0} frames per CPU-hour",
        s.rendered.len(),
        render_s,
        per_frame,
        3600.0 / per_frame,
        3600.0 / per_frame / threads as f64,
        cpu,
        n * 3600.0 / cpu.max(1e-9)
    );
    // Flat memory: the resident set after the first tenth of the frames, its spread and its
    // slope per frame (least squares over the samples).
    let settled: Vec<&Sample> = samples.iter().filter(|x| x.frames as f64 >= 0.1 * n).collect();
    if settled.len() >= 3 {
        let (lo, hi) = settled.iter().fold((u64::MAX, 0), |(lo, hi), x| (lo.min(x.rss), hi.max(x.rss)));
        let m = settled.len() as f64;
        let (mx, my) = settled.iter().fold((0.0, 0.0), |(a, b), x| (a + x.frames as f64 / m, b + x.rss as f64 / m));
        let (sxy, sxx) = settled.iter().fold((0.0, 0.0), |(a, b), x| {
            let dx = x.frames as f64 - mx;
            (a + dx * (x.rss as f64 - my), b + dx * dx)
        });
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        println!(
            "  memory: peak {:.0} MiB; resident from frame {} to the end ({} samples): {:.0} to {:.0} MiB, slope {:+.1} KiB/frame",
            mib(peak),
            settled[0].frames,
            settled.len(),
            mib(lo),
            mib(hi),
            slope / 1024.0
        );
    } else {
        println!("  memory: peak {:.0} MiB (run too short for samples)", mib(peak));
    }
    let frames_per_setup = s.setup_seconds / per_frame;
    println!(
        "  shards: the set-up costs as much as {:.0} frames, so shards of >= {:.0} frames keep it under 10 % (and >= {:.0} under 1 %); the body is rebuilt per process, not cached",
        frames_per_setup,
        (9.0 * frames_per_setup).ceil(),
        (99.0 * frames_per_setup).ceil()
    );
    if !keep {
        let _ = std::fs::remove_dir_all(&out);
    }
    Ok(())
}

/// `bench --faces N`: each scene subdivided to at least N faces, then the usual figures.
pub fn run_faces(args: &BenchArgs, faces: usize) -> Result<()> {
    for name in &args.scenes {
        let path = args.models.join(name);
        let (mesh, _) = crate::geometry::load::load_mesh(&path)?;
        let base = mesh.face_count().max(1);
        let levels = (0..=4u32).find(|l| base * 4usize.pow(*l) >= faces).ok_or_else(|| {
            Error::input(
                "--faces",
                format!("{name} has {base} faces; four levels of subdivision give {}, fewer than {faces}", base * 256),
            )
        })?;
        println!(
            "bench --faces {faces}: {name} has {base} faces; {levels} level(s) of Loop subdivision give {}",
            base * 4usize.pow(levels)
        );
        let mut a = args.clone();
        a.faces = None;
        a.scenes = vec![name.clone()];
        a.set.insert(0, format!("body.subdivision_levels={levels}"));
        a.set.insert(0, "body.subdivide_below_vertices=1000000000".to_string());
        super::run(&a)?;
    }
    Ok(())
}
