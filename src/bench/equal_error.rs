//! `regolith bench --equal-error`: how long each renderer takes to reach a given noise level.
//!
//! The scene is the bench's peer scene (default: Lambertian Bennu, 512 x 512, 16 bounces).
//! Each renderer is measured against its own high-sample reference (default 2048 spp),
//! rendered as two independent halves: their mean is the reference, and half the mean
//! squared difference of the halves, /2, is the reference's own noise, which is taken out of
//! every error (the test images and the reference are independent, so the squared errors
//! add). The error is the relative RMS over the body interior (the body mask eroded by 2 px,
//! so that the limb, where the two renderers' silhouettes differ by a fraction of a pixel,
//! counts for neither): `sqrt(mean((x - ref)^2) - noise_ref^2) / mean(ref)`. The time to 1 %
//! and 0.5 % is interpolated between the measured sample counts in log-log (where the
//! error falls as a power of the time), extrapolated from the last two when a target lies
//! outside them (marked `*`).
//!
//! Cycles (`--blender`) runs the project's peer script with a Lambert surface (`--bsdf
//! diffuse`) writing linear EXR; its time is its own render time (RENDER_S, without Blender's
//! start-up and scene set-up). Two peer settings ([`CyclesPeer`]): matched to regolith (a
//! 1-pixel box filter, regolith's pixel, every sample taken) and, with `--peer-defaults`, as
//! Blender ships it (adaptive sampling on, a 1.5-px Gaussian filter); each is scored against
//! its own reference rendered with its own filter and every sample taken. `--albedo A,B`
//! measures each albedo in the same run, and the run ends with one table of them all.
//!
//! References are cached in `--reference-cache` (default `target/bench-reference`), keyed by
//! everything they depend on: the scene, size, bounces, sample count, overrides, and for
//! regolith the executable itself (size and modification time), for Cycles the peer script's
//! bytes and `blender --version`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use super::{BenchArgs, PeerScene, cpu_seconds, peer_scene, wait_with_peak_memory};
use crate::error::{Error, Result};
use crate::render::{self, RenderSettings, Stream};

/// Seeds: the measured images, and the two halves of the reference (independent streams).
const IMAGE_SEED: u64 = 1;
const REFERENCE_SEEDS: [u64; 2] = [1_000_001, 1_000_002];
/// Pixels of the body mask this close to its border are not scored.
const ERODE_PX: i64 = 2;
/// The error levels whose time is reported.
const TARGETS: [f64; 2] = [0.01, 0.005];

/// One measured render.
#[derive(Debug, Clone, Copy)]
struct Point {
    spp: u32,
    seconds: f64,
    /// Rays traced (None: the renderer does not say).
    rays: Option<u64>,
    /// CPU time of the render summed over threads, s (None: not measured).
    cpu: Option<f64>,
    /// Relative RMS error against the reference, noise of the reference removed.
    error: f64,
}

/// A reference image: the two halves' mean and its own noise variance per pixel (mean over
/// the scored pixels, in radiance^2).
struct Reference {
    mean: Vec<f32>,
    noise_var: f64,
    scale: f64,
}

/// How Cycles is set up for the comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
enum CyclesPeer {
    /// regolith's pixel (a 1-px box filter), a fixed sample count.
    Matched,
    /// Blender 3.4's defaults: adaptive sampling (threshold 0.01, automatic minimum), a 1.5-px
    /// Gaussian filter; the sample count is the adaptive sampler's maximum.
    BlenderDefaults,
}

impl CyclesPeer {
    fn label(self) -> &'static str {
        match self {
            CyclesPeer::Matched => "Cycles (Lambert, 1 px box filter, adaptive sampling off)",
            CyclesPeer::BlenderDefaults => {
                "Cycles as Blender ships it (Lambert, 1.5 px Gaussian, adaptive sampling on)"
            }
        }
    }

    fn short(self) -> &'static str {
        match self {
            CyclesPeer::Matched => "matched",
            CyclesPeer::BlenderDefaults => "Blender defaults",
        }
    }

    /// The peer script's options; `reference`: every sample taken (no adaptive stopping).
    fn options(self, reference: bool) -> Vec<String> {
        let (filter, width) = match self {
            CyclesPeer::Matched => ("box", "1"),
            CyclesPeer::BlenderDefaults => ("gaussian", "1.5"),
        };
        let mut o: Vec<String> =
            ["--bsdf", "diffuse", "--filter", filter, "--filter-width", width].map(String::from).to_vec();
        if self == CyclesPeer::BlenderDefaults && !reference {
            o.push("--adaptive".into());
        }
        o
    }
}

/// One line of the closing table: the times to each target error.
struct Comparison {
    albedo: f32,
    peer: CyclesPeer,
    ours: [(f64, bool); 2],
    ours_cpu: [(f64, bool); 2],
    theirs: Option<[(f64, bool); 2]>,
    /// A whole one-frame `regolith render` process reaching 1 %, start to exit, s.
    process: Option<ProcessRun>,
}

/// A one-frame `regolith render` of the bench's view, timed from its start to its exit with a
/// warm set-up cache.
#[derive(Debug, Clone, Copy)]
struct ProcessRun {
    spp: u32,
    /// The bench's own render at these settings measured this error.
    error: f64,
    seconds: f64,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::other(format!("cannot start {threads} threads: {e}")))?;
    if args.error_albedo.is_empty() || args.error_albedo.iter().any(|a| !(a.is_finite() && *a > 0.0 && *a <= 1.0)) {
        return Err(Error::other(format!("--albedo {:?}: expected values in (0, 1]", args.error_albedo)));
    }
    let peers: &[CyclesPeer] =
        if args.peer_defaults { &[CyclesPeer::Matched, CyclesPeer::BlenderDefaults] } else { &[CyclesPeer::Matched] };
    let mut table = Vec::new();
    for &albedo in &args.error_albedo {
        table.extend(run_albedo(args, albedo, peers, &pool, threads)?);
    }
    if table.len() > 1 {
        println!("  summary (wall time to error; x = Cycles' time / regolith's):");
        println!(
            "  | albedo | Cycles | regolith 1 % | Cycles 1 % | x at 1 % | regolith 0.5 % | Cycles 0.5 % | x at 0.5 % | one frame from process start | x from start |"
        );
        println!("  |---|---|---|---|---|---|---|---|---|---|");
        for c in &table {
            let theirs = |i: usize| c.theirs.map_or("-".to_string(), |t| show_time(t[i]));
            let ratio = |i: usize| c.theirs.map_or("-".to_string(), |t| format!("{:.2}x", t[i].0 / c.ours[i].0));
            let start = c.process.map_or("-".to_string(), |p| format!("{:.3} s ({} spp)", p.seconds, p.spp));
            let x_start = match (c.theirs, c.process) {
                (Some(t), Some(p)) => format!("{:.2}x", t[0].0 / p.seconds),
                _ => "-".to_string(),
            };
            println!(
                "  | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                c.albedo,
                c.peer.short(),
                show_time(c.ours[0]),
                theirs(0),
                ratio(0),
                show_time(c.ours[1]),
                theirs(1),
                ratio(1),
                start,
                x_start
            );
        }
        let cpu: Vec<String> = table
            .iter()
            .filter(|c| c.peer == CyclesPeer::Matched)
            .map(|c| format!("albedo {}: {} / {}", c.albedo, show_time(c.ours_cpu[0]), show_time(c.ours_cpu[1])))
            .collect();
        println!("  regolith's CPU time to 1 % / 0.5 %: {}", cpu.join(", "));
    }
    Ok(())
}

/// The bench at one albedo: regolith, then each Cycles setting.
fn run_albedo(
    args: &BenchArgs,
    albedo: f32,
    peers: &[CyclesPeer],
    pool: &rayon::ThreadPool,
    threads: usize,
) -> Result<Vec<Comparison>> {
    let size = args.error_size;
    let model = args.models.join(&args.error_model);
    // Its renders: the reference and every measured point.
    let spp: u64 = u64::from(args.reference_spp)
        + args.error_spp.iter().map(|&s| u64::from(s)).sum::<u64>() * args.repeat.max(1) as u64;
    let peer = peer_scene(&model, "none", &args.set, size, albedo, u64::from(size).pow(2) * spp)?;
    let interior = erode(&mask_of(&peer, args.max_bounces), size as usize);
    let scored = interior.iter().filter(|&&m| m).count();
    println!(
        "regolith {} bench --equal-error: {} (Lambert {albedo}), {size} x {size} px, {} bounces, {} first-bounce ray(s) per sample, {threads} thread(s); error = relative RMS over {scored} body-interior pixels against each renderer's own {}-spp reference (its own noise removed); time to error interpolated in log-log",
        env!("CARGO_PKG_VERSION"),
        args.error_model,
        args.max_bounces,
        peer.scene.first_bounce_rays(args.first_bounce_rays),
        args.reference_spp,
    );
    if !args.set.is_empty() {
        println!("  overrides: {}", args.set.join(" "));
    }
    let horizons = if peer.scene.horizons.memory_bytes() > 0 {
        let (bounded, band) = peer.scene.horizons.summary();
        format!(", with per-face horizons ({:.1} % of faces bounded, mean band {:.3})", 100.0 * bounded, band)
    } else {
        String::new()
    };
    println!("  body set-up (once per body, not in the times below): {:.2} s{horizons}", peer.body_s);
    let cache = &args.reference_cache;
    std::fs::create_dir_all(cache).map_err(|e| Error::other(format!("cannot create {}: {e}", cache.display())))?;

    let (ours, our_reference) = pool.install(|| measure_regolith(&peer, &interior, albedo, args))?;
    print_table("regolith", &ours);
    let process = match measure_process(&peer, &ours, albedo, args, threads) {
        Ok(p) => {
            if let Some(p) = p {
                println!(
                    "  a whole `regolith render` process of this view at {} spp (the row above: {:.2} % error), warm set-up cache, start to exit with every output written: {:.3} s (fastest of {PROCESS_REPEATS})",
                    p.spp,
                    100.0 * p.error,
                    p.seconds
                );
            }
            p
        }
        Err(e) => {
            println!("  the one-frame process was not measured: {e}");
            None
        }
    };
    let by_cpu: Vec<Point> = ours.iter().filter_map(|p| Some(Point { seconds: p.cpu?, ..*p })).collect();
    let times = |points: &[Point]| TARGETS.map(|t| time_to(points, t));
    let (t_ours, t_cpu) = (times(&ours), times(&by_cpu));
    let mut out = Vec::new();
    for &setting in peers {
        let cycles = match &args.blender {
            Some(script) => match measure_cycles(script, &model, &interior, &our_reference, albedo, setting, args) {
                Ok(points) => {
                    print_table(setting.label(), &points);
                    Some(points)
                }
                Err(e) => {
                    println!("  {} not run: {e}", setting.label());
                    None
                }
            },
            None => None,
        };
        let t_cycles = cycles.as_deref().map(times);
        for (i, target) in TARGETS.iter().enumerate() {
            let line = match t_cycles {
                Some(t) => format!(
                    "  time to {:.1} % RMS: regolith {}, {} {}: regolith is {:.2}x Cycles at equal error",
                    100.0 * target,
                    show_time(t_ours[i]),
                    setting.short(),
                    show_time(t[i]),
                    t[i].0 / t_ours[i].0
                ),
                None => format!("  time to {:.1} % RMS: regolith {}", 100.0 * target, show_time(t_ours[i])),
            };
            println!("{line} (regolith's CPU time: {})", show_time(t_cpu[i]));
        }
        if let (Some(t), Some(p)) = (t_cycles, process) {
            println!(
                "  one frame from process start: regolith {:.3} s at {:.2} %, {} {} to 1 %: {:.2}x (Cycles' render time alone, Blender's start-up not counted)",
                p.seconds,
                100.0 * p.error,
                setting.short(),
                show_time(t[0]),
                t[0].0 / p.seconds
            );
        }
        out.push(Comparison { albedo, peer: setting, ours: t_ours, ours_cpu: t_cpu, theirs: t_cycles, process });
        if args.blender.is_none() {
            break;
        }
    }
    Ok(out)
}

/// Timed runs of the one-frame process (after one that fills the cache).
const PROCESS_REPEATS: usize = 3;

/// Times a whole `regolith render` process of the peer view (this executable, one trajectory
/// row, the same model, size, law, bounces, horizons and first-bounce rays) at the fewest
/// measured samples that reached 1 %, with a set-up cache of its own filled by a first run:
/// what a user's single frame costs from the command to the files. None when no row reached 1 %.
fn measure_process(
    peer: &PeerScene,
    ours: &[Point],
    albedo: f32,
    args: &BenchArgs,
    threads: usize,
) -> std::result::Result<Option<ProcessRun>, String> {
    let Some(point) = ours.iter().filter(|p| p.error <= TARGETS[0]).min_by_key(|p| p.spp) else { return Ok(None) };
    let dir = args.reference_cache.join("one-frame-process");
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let pose = &peer.view.pose;
    let (c, sun) = (pose.cam_body_km, pose.sun_body_km);
    let csv = dir.join("row.csv");
    std::fs::write(
        &csv,
        format!(
            "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n{:e},{:e},{:e},{:e},{:e},{:e}\n",
            c.x, c.y, c.z, sun.x, sun.y, sun.z
        ),
    )
    .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    let model = args.models.join(&args.error_model);
    let size = args.error_size.to_string();
    let mut sets = vec![
        format!("render.max_bounces={}", args.max_bounces),
        format!("render.first_bounce_rays={}", peer.scene.first_bounce_rays(args.first_bounce_rays)),
        format!("render.horizons={}", if peer.scene.horizons.memory_bytes() > 0 { "on" } else { "off" }),
    ];
    sets.extend(args.set.iter().cloned());
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this executable: {e}"))?;
    let run = || -> std::result::Result<f64, String> {
        let mut cmd = Command::new(&exe);
        cmd.arg("render").arg("--model").arg(&model).arg("--family").arg("none").arg("--trajectory").arg(&csv);
        cmd.args(["--width", &size, "--height", &size, "--fov-deg", "39.6", "--photometry", "lambert"]);
        cmd.args(["--albedo", &albedo.to_string(), "--spp", &point.spp.to_string()]);
        cmd.args(["--threads", &threads.to_string(), "--force", "--quiet"]);
        cmd.arg("--out").arg(dir.join("out")).arg("--cache").arg(dir.join("cache"));
        for s in &sets {
            cmd.arg("--set").arg(s);
        }
        let t = Instant::now();
        let out = cmd.stdout(Stdio::null()).output().map_err(|e| format!("cannot run {}: {e}", exe.display()))?;
        let seconds = t.elapsed().as_secs_f64();
        if !out.status.success() {
            return Err(format!("regolith render failed: {}", String::from_utf8_lossy(&out.stderr).trim()));
        }
        Ok(seconds)
    };
    run()?;
    let mut best = f64::INFINITY;
    for _ in 0..PROCESS_REPEATS {
        best = best.min(run()?);
    }
    Ok(Some(ProcessRun { spp: point.spp, error: point.error, seconds: best }))
}

/// The body mask (class > 0) at the pixel centres.
fn mask_of(peer: &PeerScene, max_bounces: u32) -> Vec<bool> {
    let settings = RenderSettings { spp: 0, max_bounces, seed: IMAGE_SEED, pixel_culling: true, first_bounce_rays: 1 };
    let film = render::render_frame(&peer.scene, &peer.view, &settings, Stream::Image, true, &|_| {});
    film.mask.iter().map(|&m| m > 0).collect()
}

/// Pixels whose (2 ERODE_PX + 1)^2 neighbourhood lies wholly in the mask.
fn erode(mask: &[bool], w: usize) -> Vec<bool> {
    let h = mask.len() / w;
    let inside =
        |x: i64, y: i64| x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && mask[y as usize * w + x as usize];
    (0..mask.len())
        .map(|i| {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            (-ERODE_PX..=ERODE_PX).all(|dy| (-ERODE_PX..=ERODE_PX).all(|dx| inside(x + dx, y + dy)))
        })
        .collect()
}

/// Relative RMS error of `img` against `reference` over `interior`, the reference's noise removed.
fn error_against(img: &[f32], reference: &Reference, interior: &[bool]) -> f64 {
    let (mut sq, mut n) = (0.0f64, 0usize);
    for ((&x, &r), _) in img.iter().zip(&reference.mean).zip(interior).filter(|(_, m)| **m) {
        sq += (f64::from(x) - f64::from(r)).powi(2);
        n += 1;
    }
    ((sq / n as f64 - reference.noise_var).max(0.0)).sqrt() / reference.scale
}

/// Builds a reference from its two halves.
fn reference_of(a: &[f32], b: &[f32], interior: &[bool]) -> Reference {
    let mean: Vec<f32> = a.iter().zip(b).map(|(x, y)| 0.5 * (x + y)).collect();
    let (mut diff, mut sum, mut n) = (0.0f64, 0.0f64, 0usize);
    for (i, _) in interior.iter().enumerate().filter(|(_, m)| **m) {
        diff += (f64::from(a[i]) - f64::from(b[i])).powi(2);
        sum += f64::from(mean[i]);
        n += 1;
    }
    // var(mean of two) = var(one) / 2 = var(a - b) / 4.
    Reference { mean, noise_var: diff / n as f64 / 4.0, scale: sum / n as f64 }
}

/// The measured points and the reference image.
fn measure_regolith(
    peer: &PeerScene,
    interior: &[bool],
    albedo: f32,
    args: &BenchArgs,
) -> Result<(Vec<Point>, Vec<f32>)> {
    let render = |spp: u32, seed: u64| {
        let settings = RenderSettings {
            spp,
            max_bounces: args.max_bounces,
            seed,
            pixel_culling: true,
            first_bounce_rays: peer.scene.first_bounce_rays(args.first_bounce_rays),
        };
        let (t, cpu) = (Instant::now(), cpu_seconds());
        let film = render::render_frame(&peer.scene, &peer.view, &settings, Stream::Image, false, &|_| {});
        (film, t.elapsed().as_secs_f64(), cpu_seconds() - cpu)
    };
    let key = cache_key(&[
        "regolith".into(),
        executable_identity(),
        args.error_model.clone(),
        format!("{} {}", args.error_size, albedo),
        format!("{}", args.max_bounces),
        format!("{}", args.reference_spp),
        args.set.join(" "),
    ]);
    let path = args.reference_cache.join(format!("regolith-{key:016x}.f32"));
    let n = (args.error_size * args.error_size) as usize;
    let halves = match read_halves(&path, n) {
        Some(h) => {
            println!("  regolith reference: cached ({})", path.display());
            h
        }
        None => {
            let t = Instant::now();
            let h: Vec<Vec<f32>> =
                REFERENCE_SEEDS.iter().map(|&s| render(args.reference_spp / 2, s).0.radiance).collect();
            println!("  regolith reference: {} spp in {:.1} s", args.reference_spp, t.elapsed().as_secs_f64());
            write_halves(&path, &h[0], &h[1])?;
            [h[0].clone(), h[1].clone()]
        }
    };
    let reference = reference_of(&halves[0], &halves[1], interior);
    println!("  regolith reference's own error: {:.3} %", 100.0 * reference.noise_var.sqrt() / reference.scale);
    let mut points = Vec::new();
    for &spp in &args.error_spp {
        let mut best: Option<(render::Film, f64, f64)> = None;
        for _ in 0..args.repeat.max(1) {
            let (film, s, cpu) = render(spp, IMAGE_SEED);
            if best.as_ref().is_none_or(|b| s < b.1) {
                best = Some((film, s, cpu));
            }
        }
        let (film, seconds, cpu) = best.expect("at least one render");
        let error = error_against(&film.radiance, &reference, interior);
        points.push(Point { spp, seconds, rays: Some(film.rays), cpu: Some(cpu), error });
    }
    Ok((points, reference.mean))
}

/// `ours`: regolith's reference, to check that Cycles saw the same view.
fn measure_cycles(
    script: &Path,
    model: &Path,
    interior: &[bool],
    ours: &[f32],
    albedo: f32,
    setting: CyclesPeer,
    args: &BenchArgs,
) -> std::result::Result<Vec<Point>, String> {
    if !script.is_file() {
        return Err(format!("no peer script at {} (run from the repository root)", script.display()));
    }
    let version = Command::new("blender")
        .arg("--version")
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run blender: {e}"))?;
    let version = String::from_utf8_lossy(&version.stdout).lines().next().unwrap_or("").to_string();
    let script_bytes = std::fs::read(script).map_err(|e| format!("cannot read {}: {e}", script.display()))?;
    let size = args.error_size;
    let n = (size * size) as usize;
    let tmp = std::env::temp_dir().join(format!("regolith-equal-error-{}.exr", std::process::id()));
    let render = |spp: u32, seed: u64, reference: bool| -> std::result::Result<(Vec<f32>, f64), String> {
        let mut extra = [
            "--res".to_string(),
            size.to_string(),
            "--spp".into(),
            spp.to_string(),
            "--seed".into(),
            seed.to_string(),
            "--bounces".into(),
            args.max_bounces.to_string(),
            "--albedo".into(),
            albedo.to_string(),
        ]
        .to_vec();
        extra.extend(setting.options(reference));
        let run = run_peer(script, model, &tmp, &extra).map_err(|e| format!("blender: {e}"))?;
        if !run.success {
            return Err(format!("the peer script failed: {}", run.stderr.lines().last().unwrap_or("")));
        }
        let seconds: f64 = run
            .stdout
            .lines()
            .find_map(|l| l.strip_prefix("RENDER_S "))
            .and_then(|s| s.trim().parse().ok())
            .ok_or("the peer script printed no RENDER_S")?;
        let img = read_exr_grey(&tmp, size as usize)?;
        let _ = std::fs::remove_file(&tmp);
        Ok((img, seconds))
    };
    let key = cache_key(
        &[
            "cycles".into(),
            version.clone(),
            format!("{:x}", crate::hash::hash_words(&script_bytes.iter().map(|&b| b as u64).collect::<Vec<_>>())),
            model.display().to_string(),
            format!("{size}"),
            format!("{}", args.max_bounces),
            format!("{}", args.reference_spp),
        ]
        .into_iter()
        .chain((albedo != 0.18).then(|| format!("albedo {albedo}")))
        // The matched peer's key is as it was, so its cached references stay valid.
        .chain((setting != CyclesPeer::Matched).then(|| setting.options(true).join(" ")))
        .collect::<Vec<_>>(),
    );
    let path = args.reference_cache.join(format!("cycles-{key:016x}.f32"));
    let halves = match read_halves(&path, n) {
        Some(h) => {
            println!("  {} reference: cached ({})", setting.short(), path.display());
            h
        }
        None => {
            let t = Instant::now();
            let a = render(args.reference_spp / 2, REFERENCE_SEEDS[0], true)?.0;
            let b = render(args.reference_spp / 2, REFERENCE_SEEDS[1], true)?.0;
            println!(
                "  {} reference ({version}): {} spp in {:.1} s",
                setting.short(),
                args.reference_spp,
                t.elapsed().as_secs_f64()
            );
            write_halves(&path, &a, &b).map_err(|e| e.to_string())?;
            [a, b]
        }
    };
    // Sunlit (above 2 % of the mean) in one image and not in the other: a different view (the
    // night side is dark in both, the limb is not scored).
    let mean_of = |img: &[f32]| {
        (0..n).filter(|&i| interior[i]).map(|i| f64::from(img[i])).sum::<f64>()
            / interior.iter().filter(|&&m| m).count() as f64
    };
    let (theirs_lit, ours_lit) = (0.02 * mean_of(&halves[0]), 0.02 * mean_of(ours));
    let disagree = (0..n)
        .filter(|&i| interior[i] && ((f64::from(halves[0][i]) > theirs_lit) != (f64::from(ours[i]) > ours_lit)))
        .count();
    if disagree * 100 > interior.iter().filter(|&&m| m).count() {
        return Err(format!(
            "Cycles' image and regolith's disagree on which pixels are lit ({disagree}): not the same view"
        ));
    }
    let reference = reference_of(&halves[0], &halves[1], interior);
    println!(
        "  {} reference's own error: {:.3} %",
        setting.short(),
        100.0 * reference.noise_var.sqrt() / reference.scale
    );
    let mut points = Vec::new();
    for &spp in &args.error_spp {
        let mut best: Option<(Vec<f32>, f64)> = None;
        for _ in 0..args.repeat.max(1) {
            let (img, s) = render(spp, IMAGE_SEED, false)?;
            if best.as_ref().is_none_or(|b| s < b.1) {
                best = Some((img, s));
            }
        }
        let (img, seconds) = best.expect("at least one render");
        points.push(Point { spp, seconds, rays: None, cpu: None, error: error_against(&img, &reference, interior) });
    }
    Ok(points)
}

/// Runs the peer script under Blender: `blender -b --factory-startup --python SCRIPT -- MODEL OUT EXTRA...`.
fn run_peer(script: &Path, model: &Path, out: &Path, extra: &[String]) -> std::io::Result<super::PeerRun> {
    let child = Command::new("blender")
        .args(["-b", "--factory-startup", "--python"])
        .arg(script)
        .arg("--")
        .arg(model)
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    wait_with_peak_memory(child)
}

/// The mean of R, G, B of a linear EXR (Cycles' grey render), row-major from the top row.
fn read_exr_grey(path: &Path, size: usize) -> std::result::Result<Vec<f32>, String> {
    use exr::prelude::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let dims = img.layer_data.size;
    if (dims.width(), dims.height()) != (size, size) {
        return Err(format!("{} is {} x {}, expected {size} x {size}", path.display(), dims.width(), dims.height()));
    }
    let channels: Vec<Vec<f32>> = img
        .layer_data
        .channel_data
        .list
        .iter()
        .filter(|c| ["R", "G", "B"].iter().any(|n| c.name.eq(n)))
        .map(|c| c.sample_data.values_as_f32().collect())
        .collect();
    if channels.is_empty() {
        return Err(format!("{} has no R, G or B channel", path.display()));
    }
    Ok((0..size * size).map(|i| channels.iter().map(|c| c[i]).sum::<f32>() / channels.len() as f32).collect())
}

/// The running executable, as its size and modification time: a rebuilt renderer gets a new
/// reference.
fn executable_identity() -> String {
    std::env::current_exe()
        .and_then(std::fs::metadata)
        .map(|m| format!("{} {:?}", m.len(), m.modified().ok()))
        .unwrap_or_default()
}

fn cache_key(parts: &[String]) -> u64 {
    let words: Vec<u64> = parts.join("\u{1f}").bytes().map(u64::from).collect();
    crate::hash::hash_words(&words)
}

/// Two f32 images of `n` pixels, little-endian, one after the other.
fn read_halves(path: &PathBuf, n: usize) -> Option<[Vec<f32>; 2]> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.len() != 8 * n {
        return None;
    }
    let all: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Some([all[..n].to_vec(), all[n..].to_vec()])
}

fn write_halves(path: &Path, a: &[f32], b: &[f32]) -> Result<()> {
    let bytes: Vec<u8> = a.iter().chain(b).flat_map(|x| x.to_le_bytes()).collect();
    crate::output::frame_writer::write_atomic(path, &bytes)
}

/// Time to reach `target`, interpolated in log-log between the bracketing points, or
/// extrapolated from the two nearest ends (flag true).
fn time_to(points: &[Point], target: f64) -> (f64, bool) {
    let usable: Vec<&Point> = points.iter().filter(|p| p.error > 0.0 && p.seconds > 0.0).collect();
    if usable.len() < 2 {
        return (f64::NAN, true);
    }
    let at = |a: &Point, b: &Point| {
        let slope = (b.seconds.ln() - a.seconds.ln()) / (b.error.ln() - a.error.ln());
        (a.seconds.ln() + slope * (target.ln() - a.error.ln())).exp()
    };
    for w in usable.windows(2) {
        if (w[0].error >= target) == (target >= w[1].error) {
            return (at(w[0], w[1]), false);
        }
    }
    let (a, b) = if usable[0].error < target {
        (usable[0], usable[1])
    } else {
        (usable[usable.len() - 2], usable[usable.len() - 1])
    };
    (at(a, b), true)
}

fn show_time((t, extrapolated): (f64, bool)) -> String {
    format!("{t:.2} s{}", if extrapolated { "*" } else { "" })
}

fn print_table(name: &str, points: &[Point]) {
    println!("  {name}:");
    println!("  | spp | seconds | CPU s | error | M rays | M rays/s | M rays/CPU-s | error at 10^8 rays |");
    println!("  |---|---|---|---|---|---|---|---|");
    let show = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("-".to_string(), f);
    for p in points {
        let rays = p.rays.map(|r| r as f64);
        println!(
            "  | {} | {:.2} | {} | {:.2} % | {} | {} | {} | {} |",
            p.spp,
            p.seconds,
            show(p.cpu, &|c| format!("{c:.2}")),
            100.0 * p.error,
            show(rays, &|r| format!("{:.1}", r / 1e6)),
            show(rays, &|r| format!("{:.2}", r / p.seconds / 1e6)),
            show(rays.zip(p.cpu).map(|(r, c)| r / c), &|r| format!("{:.2}", r / 1e6)),
            show(rays, &|r| format!("{:.3} %", 100.0 * p.error * (r / 1e8).sqrt())),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(spp: u32, seconds: f64, error: f64) -> Point {
        Point { spp, seconds, rays: None, cpu: None, error }
    }

    #[test]
    fn blender_defaults_sample_adaptively_but_their_reference_takes_every_sample() {
        let defaults = CyclesPeer::BlenderDefaults.options(false).join(" ");
        assert_eq!(defaults, "--bsdf diffuse --filter gaussian --filter-width 1.5 --adaptive");
        assert!(!CyclesPeer::BlenderDefaults.options(true).contains(&"--adaptive".to_string()));
        // The matched peer never samples adaptively and keeps regolith's 1-px box.
        assert_eq!(CyclesPeer::Matched.options(false), CyclesPeer::Matched.options(true));
        assert_eq!(CyclesPeer::Matched.options(false).join(" "), "--bsdf diffuse --filter box --filter-width 1");
    }

    #[test]
    fn time_to_error_is_interpolated_in_log_log() {
        // error = 0.1 / sqrt(t): t = (0.1 / e)^2, exact for any pair.
        let pts: Vec<Point> = [1.0, 4.0, 16.0].iter().map(|&t| point(8, t, 0.1 / f64::sqrt(t))).collect();
        let (t, extrapolated) = time_to(&pts, 0.04);
        assert!((t - 6.25).abs() < 1e-9 && !extrapolated, "{t}");
        let (t, extrapolated) = time_to(&pts, 0.01);
        assert!((t - 100.0).abs() < 1e-6 && extrapolated, "{t}");
        let (t, extrapolated) = time_to(&pts, 0.2);
        assert!((t - 0.25).abs() < 1e-9 && extrapolated, "{t}");
    }

    #[test]
    fn the_reference_noise_is_taken_out_of_the_error() {
        // Truth 1; the halves off it by (+s, -s, +s, -s) and (+s, +s, -s, -s), so their mean
        // is off by (s, 0, 0, -s) (mean square s^2 / 2, what the halves' difference says); an
        // image off the truth by e (+1, -1, -1, +1), uncorrelated with that: error e.
        let (s, e, n) = (0.02f32, 0.01f32, 4000);
        let interior = vec![true; n];
        let a: Vec<f32> = (0..n).map(|i| 1.0 + [s, -s, s, -s][i % 4]).collect();
        let b: Vec<f32> = (0..n).map(|i| 1.0 + [s, s, -s, -s][i % 4]).collect();
        let img: Vec<f32> = (0..n).map(|i| 1.0 + [e, -e, -e, e][i % 4]).collect();
        let reference = reference_of(&a, &b, &interior);
        assert!((reference.noise_var - f64::from(s * s) / 2.0).abs() < 1e-9);
        let got = error_against(&img, &reference, &interior);
        assert!((got - f64::from(e)).abs() < 1e-6, "{got}");
    }

    #[test]
    fn erosion_drops_the_border_of_the_mask() {
        let w = 9;
        let mask: Vec<bool> = (0..w * w).map(|i| (1..8).contains(&(i % w)) && (1..8).contains(&(i / w))).collect();
        let inner = erode(&mask, w);
        assert_eq!(inner.iter().filter(|&&m| m).count(), 9);
        assert!(inner[4 * w + 4] && !inner[3 * w + 2]);
    }
}
