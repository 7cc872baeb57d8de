//! `regolith bench`: the benchmark scenes and what they print.
//!
//! The scene is the PoliMi Blender set-up as the project's peer script bench/cycles_peer.py builds it,
//! so the figures sit beside Cycles' on the same machine: camera at four bounding radii on
//! -y looking at the centre with +z up, Blender's default 39.6 deg lens, the Sun from Blender
//! Euler angles (60, 0, -30) deg (phase 41.4 deg), grey albedo 0.18 (Lambert here, a rough
//! non-specular Principled BSDF there), black sky.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use clap::Args;
use glam::{DQuat, DVec3};

use crate::body;
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::geometry::frames::{AU_KM, FramePose};
use crate::light::sun::{SOLAR_CONSTANT_W_M2, SUN_RADIUS_KM, SunDisk};
use crate::photometry::Photometry;
use crate::render::{self, FrameView, RenderSettings, Stream};
use crate::scenario::layers::{Override, resolve};
use crate::scene::Scene;

mod equal_error;
pub mod scale;
mod serve_latency;

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Folder of the shape models (the repository's own `models/`, see models/README.md).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// Models to run, by file name.
    #[arg(long, value_delimiter = ',', default_value = "67p.ply,bennu.ply")]
    pub scenes: Vec<String>,
    #[arg(long, default_value_t = 1024)]
    pub size: u32,
    #[arg(long, default_value_t = 128)]
    pub spp: u32,
    #[arg(long, default_value_t = 16)]
    pub max_bounces: u32,
    /// Bounce rays per camera sample from its first hit (`render.first_bounce_rays`; 0: auto,
    /// as `render` chooses).
    #[arg(long, default_value_t = 0)]
    pub first_bounce_rays: u32,
    /// Procedural family of the bodies (none, rocky, comet); Blender then runs the peer
    /// script with --procedural.
    #[arg(long, default_value = "none", value_parser = ["none", "rocky", "comet"])]
    pub family: String,
    /// Scenario overrides applied to every scene, as `render --set` takes them (for example
    /// `body.refine.crater_min_px=8`); printed with the figures.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Frames rendered per scene (the figure is their mean; the fastest is printed too, since
    /// a shared machine's noise only ever adds time).
    #[arg(long, default_value_t = 1)]
    pub repeat: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also time Blender Cycles on the same scenes (needs `blender`), with the project's peer
    /// script bench/cycles_peer.py or the one given.
    #[arg(long, value_name = "SCRIPT", num_args = 0..=1, default_missing_value = "bench/cycles_peer.py")]
    pub blender: Option<PathBuf>,
    /// Measure the time each renderer needs to reach 1 % and 0.5 % relative RMS error on
    /// the `--error-model` scene (see `src/bench/equal_error.rs`), instead of the scenes.
    #[arg(long)]
    pub equal_error: bool,
    /// --equal-error: the model (in --models), image size, sample counts and reference.
    #[arg(long, default_value = "bennu.ply")]
    pub error_model: String,
    #[arg(long, default_value_t = 512)]
    pub error_size: u32,
    #[arg(long, value_delimiter = ',', default_value = "4,8,16,32,64,128,256")]
    pub error_spp: Vec<u32>,
    #[arg(long, default_value_t = 2048)]
    pub reference_spp: u32,
    /// --equal-error: the Lambert albedo of the body (both renderers); a list measures each in
    /// the same run.
    #[arg(long, alias = "albedo", value_delimiter = ',', default_value = "0.18")]
    pub error_albedo: Vec<f32>,
    /// --equal-error --blender: also measure Cycles as Blender ships it (adaptive sampling on at
    /// its default threshold, 1.5 px Gaussian filter), against its own reference with that
    /// filter, beside the bench's matched peer (1 px box filter, every sample taken).
    #[arg(long)]
    pub peer_defaults: bool,
    /// --equal-error: where the references are kept between runs.
    #[arg(long, default_value = "target/bench-reference")]
    pub reference_cache: PathBuf,
    /// Keep the images (ours as NAME.png scaled so the brightest pixel is white, Cycles' as
    /// NAME-cycles.png) in this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead: render a long sequence (default 1,000 frames of rocky Bennu, 256 x 256, 16 spp)
    /// through `regolith render`; throughput, per-process set-up and memory over the run.
    #[arg(long, value_name = "FRAMES", num_args = 0..=1, default_missing_value = "1000")]
    pub scale: Option<u32>,
    /// Instead: request latency of `regolith serve` for the preview tier and for 1 % RMS path
    /// tracing on `--error-model` (plain), and the preview's error (`src/bench/serve_latency.rs`).
    #[arg(long)]
    pub serve: bool,
    /// --serve: image sizes (square, px) and requests per tier.
    #[arg(long, value_delimiter = ',', default_value = "256,512")]
    pub serve_sizes: Vec<u32>,
    #[arg(long, default_value_t = 50)]
    pub serve_requests: usize,
    /// Subdivide each model (Loop) to at least this many faces first (geometry scale).
    #[arg(long, value_name = "N")]
    pub faces: Option<usize>,
}

/// CPU time of this process so far (user and system, all threads), s; 0 off Linux.
pub(crate) fn cpu_seconds() -> f64 {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: rusage is plain data that getrusage fills.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } == 0 {
            let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            return s(usage.ru_utime) + s(usage.ru_stime);
        }
    }
    0.0
}

/// Peak resident memory of this process since the last reset, bytes (Linux).
fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Resets the peak-RSS mark (Linux >= 4.0), so each scene reports its own peak.
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The Sun direction of the peer script: Blender Euler XYZ (60, 0, -30) deg applied to +z.
pub fn peer_sun_dir() -> DVec3 {
    let r = DQuat::from_rotation_z((-30f64).to_radians()) * DQuat::from_rotation_x(60f64.to_radians());
    r * DVec3::Z
}

pub fn run(args: &BenchArgs) -> Result<()> {
    if args.equal_error {
        return equal_error::run(args);
    }
    if args.serve {
        return serve_latency::run(args);
    }
    if let Some(frames) = args.scale {
        return scale::run_scale(args, frames);
    }
    if let Some(faces) = args.faces {
        return scale::run_faces(args, faces);
    }
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::other(format!("cannot start {threads} threads: {e}")))?;
    println!(
        "regolith {} bench: {}x{} px, {} spp, max bounces {} (Russian roulette), {} thread(s), Lambert albedo 0.18, camera at 4 bounding radii, FOV 39.6 deg, Sun at 1 au, phase {:.1} deg",
        env!("CARGO_PKG_VERSION"),
        args.size,
        args.size,
        args.spp,
        args.max_bounces,
        threads,
        peer_sun_dir().angle_between(-DVec3::Y).to_degrees()
    );
    if !args.set.is_empty() {
        println!("  overrides: {}", args.set.join(" "));
    }
    for name in &args.scenes {
        let path = args.models.join(name);
        pool.install(|| bench_scene(&path, args))?;
        if let Some(script) = &args.blender {
            bench_blender(script, &path, args);
        }
    }
    Ok(())
}

/// A benchmark scene as the peer script sets it up: the model at `path` with the procedural
/// `family` and the `--set` overrides, Lambert of `albedo` (0.18), camera at four bounding radii on -y
/// at `size` x `size` px, the Sun at 1 au from [`peer_sun_dir`].
pub(crate) struct PeerScene {
    pub scene: Scene,
    pub view: FrameView,
    /// Model load, body build (refinement, boulders, trees) and body tree build, s.
    pub load_s: f64,
    pub body_s: f64,
    pub build_s: f64,
    /// CPU time of the body build (all threads), s.
    pub body_cpu_s: f64,
    pub faces: usize,
    pub craters: usize,
    pub boulders: usize,
    /// The catalogues and the scenario's `truth` table, for timing features/ and flow/.
    pub features: BenchFeatures,
    pub truth: crate::truth::TruthConfig,
}

/// `samples`: the camera samples the bench will render of it (frames x pixels x spp), which
/// `render.horizons = "auto"` weighs as `regolith render` does.
pub(crate) fn peer_scene(
    path: &Path,
    family: &str,
    set: &[String],
    size: u32,
    albedo: f32,
    samples: u64,
) -> Result<PeerScene> {
    let t_load = Instant::now();
    let mut sets = vec![format!("model.file={:?}", path.display().to_string()), format!("body.family={family:?}")];
    sets.extend(set.iter().cloned());
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse_set(s)).collect::<Result<_>>()?;
    let resolved = resolve(None, &overrides)?;
    let s = &resolved.scenario;
    let base = body::load(&s.model, &s.body, s.seed)?;
    let load_s = t_load.elapsed().as_secs_f64();
    let r = base.info.bounding_radius_km;
    let k = Intrinsics::from_fov(size, size, 39.6);
    let (t_body, cpu_body) = (Instant::now(), cpu_seconds());
    let built = body::refine(base, &resolved.scenario.body, resolved.scenario.seed, Some((3.0 * r / k.fx) as f32));
    let field = built.instance_field();
    let (faces, craters, boulders) = (built.mesh.face_count(), built.craters.len(), built.boulders.len());
    let features = BenchFeatures {
        landmarks: crate::truth::landmarks::generate(&built.mesh, s.truth.landmarks, s.seed),
        craters: built.craters.clone(),
        boulders: built.boulders.clone(),
    };
    let scene = Scene::with_tree(built.mesh, built.tree, field, Photometry::Lambert { albedo })
        .with_relief(built.relief)
        .with_albedo(built.albedo);
    // The horizons are part of the body's set-up.
    let scene = if scene.horizons_pay(&s.render.horizons, samples) { scene.with_horizons() } else { scene };
    let body_s = t_body.elapsed().as_secs_f64();
    let body_cpu_s = cpu_seconds() - cpu_body;
    let build_s = scene.accel.body.build_time.as_secs_f64();
    let pose = FramePose::from_w(DVec3::new(0.0, -4.0 * r, 0.0), peer_sun_dir() * AU_KM, None, None);
    let view = FrameView {
        intrinsics: k,
        pose,
        sun: SunDisk::new(pose.sun_body_km, SUN_RADIUS_KM, SOLAR_CONSTANT_W_M2),
        frame: 0,
        motion: Vec::new(),
    };
    let truth = s.truth.clone();
    Ok(PeerScene { scene, view, load_s, body_s, build_s, body_cpu_s, faces, craters, boulders, features, truth })
}

fn bench_scene(path: &Path, args: &BenchArgs) -> Result<()> {
    reset_peak_rss();
    let PeerScene { scene, view, load_s, body_s, build_s, body_cpu_s, faces, craters, boulders, features, truth } =
        peer_scene(
            path,
            &args.family,
            &args.set,
            args.size,
            0.18,
            u64::from(args.size).pow(2) * u64::from(args.spp) * args.repeat.max(1) as u64,
        )?;
    let settings = RenderSettings {
        spp: args.spp,
        max_bounces: args.max_bounces,
        seed: 1,
        pixel_culling: true,
        first_bounce_rays: scene.first_bounce_rays(args.first_bounce_rays),
    };
    let mut seconds = 0.0;
    let mut cpu = 0.0;
    let mut fastest = f64::INFINITY;
    let mut rays = 0u64;
    let mut lit = 0usize;
    for k in 0..args.repeat.max(1) {
        let v = FrameView { frame: k as u64, ..view.clone() };
        let (t, cpu0) = (Instant::now(), cpu_seconds());
        let film = render::render_frame(&scene, &v, &settings, Stream::Image, true, &|_| {});
        let s = t.elapsed().as_secs_f64();
        cpu += cpu_seconds() - cpu0;
        seconds += s;
        fastest = fastest.min(s);
        rays += film.rays;
        lit = film.mask.iter().filter(|&&m| m > 0).count();
        if let (Some(dir), 0) = (&args.out, k) {
            let peak = film.radiance.iter().cloned().fold(0.0f32, f32::max).max(f32::MIN_POSITIVE);
            let exposure = crate::sensor::Exposure { full_scale_radiance: peak as f64, bit_depth: 8 };
            let png = crate::output::encode::png_grey(&exposure.quantise(&film.radiance), args.size, args.size, 8)?;
            let name = path.file_stem().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
            crate::output::frame_writer::write_atomic(&dir.join(format!("{name}.png")), &png)?;
        }
    }
    let n = args.repeat.max(1) as f64;
    let truth = bench_truth(&scene, &features, &view, &truth);
    println!(
        "  {} ({} family): {faces} faces, {craters} craters, {boulders} boulders; load {load_s:.3} s, body build {body_s:.2} s (CPU {body_cpu_s:.2} s; body tree {build_s:.3} s); {:.2} s/frame{} (CPU {:.2} s/frame), {:.2} M rays/s, {:.2} M rays per CPU-s ({:.1} M rays/frame), body covers {:.1} % of the image, peak memory {:.0} MiB",
        path.file_name().map(|f| f.to_string_lossy()).unwrap_or_default(),
        args.family,
        seconds / n,
        if n > 1.0 { format!(" (mean of {n}; fastest {fastest:.2} s)") } else { String::new() },
        cpu / n,
        rays as f64 / seconds / 1e6,
        rays as f64 / cpu.max(1e-9) / 1e6,
        rays as f64 / n / 1e6,
        100.0 * lit as f64 / (args.size as f64 * args.size as f64),
        peak_rss_bytes().unwrap_or(0) as f64 / (1024.0 * 1024.0)
    );
    println!("    {truth} (render {:.2} s/frame)", seconds / n);
    Ok(())
}

/// The catalogues the vision-navigation truth needs.
pub(crate) struct BenchFeatures {
    craters: Vec<crate::body::craters::Crater>,
    boulders: Vec<crate::body::boulders::Boulder>,
    landmarks: Vec<crate::truth::landmarks::Landmark>,
}

/// Times one frame's features/ and flow/ (to the camera turned 1 deg about the body's z).
fn bench_truth(scene: &Scene, f: &BenchFeatures, view: &FrameView, cfg: &crate::truth::TruthConfig) -> String {
    use crate::truth::features::{FrameGeometry, frame_features};
    let t = Instant::now();
    let g = FrameGeometry { scene, intrinsics: &view.intrinsics, pose: &view.pose, sun: &view.sun };
    let rows = frame_features(&g, &f.craters, &f.boulders, &f.landmarks, cfg.feature_px_min);
    let features_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let cam = glam::DQuat::from_rotation_z(1f64.to_radians()) * view.pose.cam_body_km;
    let next = FramePose::from_w(cam, view.pose.sun_body_km, None, None);
    let points = crate::truth::flow::surface_points(scene, &view.intrinsics, &view.pose);
    let flow = crate::truth::flow::flow_to(scene, &view.intrinsics, &points, &next);
    let flow_s = t.elapsed().as_secs_f64();
    let valid = flow.iter().filter(|p| p[2] > 0.0).count();
    format!(
        "truth: features {} rows (>= {} px) in {features_s:.3} s, flow ({valid} valid px) in {flow_s:.3} s",
        rows.len(),
        cfg.feature_px_min
    )
}

/// Times the peer script under Blender; prints its RENDER_S or why it could not run.
fn bench_blender(script: &Path, model: &Path, args: &BenchArgs) {
    let keep = args.out.as_ref().map(|d| {
        let name = model.file_stem().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        std::path::absolute(d.join(format!("{name}-cycles.png")))
            .unwrap_or_else(|_| d.join(format!("{name}-cycles.png")))
    });
    let out = keep
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("regolith-bench-cycles-{}.png", std::process::id())));
    let t = Instant::now();
    if !script.is_file() {
        println!("  Blender Cycles not run: no peer script at {} (run from the repository root)", script.display());
        return;
    }
    let child = Command::new("blender")
        .arg("-b")
        .arg("--factory-startup")
        .arg("--python")
        .arg(script)
        .arg("--")
        .arg(model)
        .arg(&out)
        .args(["--res", &args.size.to_string(), "--spp", &args.spp.to_string()])
        .args(match args.family.as_str() {
            "rocky" => &["--procedural"][..],
            "comet" => &["--procedural", "--small", "1000", "--medium", "100", "--large", "1"][..],
            _ => &[][..],
        })
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    match child.map(wait_with_peak_memory) {
        Ok(Ok(run)) if run.success => {
            let render_s = run.stdout.lines().find_map(|l| l.strip_prefix("RENDER_S ")).unwrap_or("?");
            let memory = run.peak_bytes.map(|b| format!(", peak memory {:.0} MiB", b as f64 / (1024.0 * 1024.0)));
            println!(
                "  {} in Blender Cycles (CPU, same run): render {render_s} s, {:.1} s with start-up{}",
                model.file_name().map(|f| f.to_string_lossy()).unwrap_or_default(),
                t.elapsed().as_secs_f64(),
                memory.unwrap_or_default()
            );
        }
        Ok(Ok(run)) => println!("  Blender Cycles failed: {}", run.stderr.lines().last().unwrap_or("")),
        Ok(Err(e)) | Err(e) => println!("  Blender Cycles not run: {e}"),
    }
    if keep.is_none() {
        let _ = std::fs::remove_file(out);
    }
}

/// What a finished peer process left: its output and its own peak resident memory.
struct PeerRun {
    success: bool,
    stdout: String,
    stderr: String,
    /// Peak resident set of the child itself (not of this process), bytes; None off Unix.
    peak_bytes: Option<u64>,
}

/// Drains the child's pipes (stderr on a thread, so neither pipe can fill and stall it), then
/// reaps it with `wait4`, which, unlike `Child::wait`, reports that child's own peak memory.
fn wait_with_peak_memory(mut child: Child) -> std::io::Result<PeerRun> {
    let mut stderr_pipe = child.stderr.take();
    let stderr_thread = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(pipe) = stderr_pipe.as_mut() {
            let _ = pipe.read_to_string(&mut text);
        }
        text
    });
    let mut stdout = String::new();
    if let Some(pipe) = child.stdout.as_mut() {
        pipe.read_to_string(&mut stdout)?;
    }
    let stderr = stderr_thread.join().unwrap_or_default();
    let (success, peak_bytes) = reap(child)?;
    Ok(PeerRun { success, stdout, stderr, peak_bytes })
}

#[cfg(target_os = "linux")]
fn reap(child: Child) -> std::io::Result<(bool, Option<u64>)> {
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain data that wait4 fills; pid is our own unreaped child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    if r < 0 {
        return Err(std::io::Error::last_os_error());
    }
    let success = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    // Linux reports ru_maxrss in KiB.
    Ok((success, Some(usage.ru_maxrss as u64 * 1024)))
}

#[cfg(not(target_os = "linux"))]
fn reap(mut child: Child) -> std::io::Result<(bool, Option<u64>)> {
    Ok((child.wait()?.success(), None))
}
