//! The one loop: a scenario in, a folder of frames with ground truth out.
//!
//! Order matters for "a bad input never leaves anything written": the body, the trajectory
//! and every row are loaded and checked before the output folder is touched. Then the
//! exposure is fixed for the whole sequence, and frames are rendered one after another (each
//! one in parallel over tiles), written aside and renamed, and recorded so that `--resume`
//! skips what is done and `--shard` runs can be merged.

use std::collections::{BTreeSet, VecDeque};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use sha2::{Digest, Sha256};

use crate::body::boulders::Boulder;
use crate::body::craters::Crater;
use crate::body::{self, Body, BodyInfo};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::exposure::ExposureInputs;
use crate::geometry::mesh::Mesh;
use crate::hash::sha256_hex;
use crate::imaging::{ExposureInfo, Imaging};
use crate::output::claim::{self, Attempt};
use crate::output::encode;
use crate::output::folder::{self, Tables, Task};
use crate::output::frame_writer::{self, FileRecord, STATE_DIR};
use crate::output::frames_csv::{self, FrameRow};
use crate::output::manifest::Manifest;
use crate::render::{self, FrameView, MotionSlice, RenderSettings, Stream};
use crate::scenario::{Resolved, Scenario};
use crate::scene::Scene;
use crate::trajectory::{self, Trajectory, generate, motion};
use crate::truth::features::{self, FrameGeometry};
use crate::truth::flow;
use crate::truth::landmarks::{self, Landmark};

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

/// Everything a run needs, loaded and checked; nothing written yet.
pub struct Prepared {
    pub scenario: Scenario,
    pub scene: Scene,
    pub body: BodyInfo,
    /// The procedural features placed (empty for a plain body).
    pub craters: Vec<Crater>,
    pub boulders: Vec<Boulder>,
    /// The rock library the boulders instance.
    pub prototypes: Vec<Mesh>,
    /// Surface landmarks (when `truth.features` is on).
    pub landmarks: Vec<Landmark>,
    pub trajectory: Trajectory,
    pub intrinsics: Intrinsics,
    pub settings: RenderSettings,
    /// Optics and detector.
    pub imaging: Imaging,
    /// Row times (s), when motion blur needs them.
    pub times: Option<Vec<f64>>,
    /// Wall time of the body build (load, refinement, features, trees), s.
    pub body_seconds: f64,
}

impl Prepared {
    /// Truth maps and limbs through a pinhole while the image is distorted.
    pub fn undistorted_truth(&self) -> bool {
        self.scenario.camera.undistorted_truth && self.intrinsics.distorts()
    }

    /// The one exposure of the whole sequence (all rows, whatever is selected).
    /// Err when auto exposure finds nothing to expose for (see [`crate::exposure`]).
    pub fn choose_exposure(&self) -> Result<ExposureInfo> {
        crate::exposure::choose_exposure(&ExposureInputs {
            scenario: &self.scenario,
            trajectory: &self.trajectory,
            scene: &self.scene,
            intrinsics: &self.intrinsics,
            settings: &self.settings,
            imaging: &self.imaging,
        })
    }
}

/// Footprint of a pixel on the surface at the trajectory's closest approach, km: what the
/// local refinement under craters aims at.
fn closest_pixel_km(traj: &Trajectory, radius_km: f64, k: &Intrinsics) -> f32 {
    let nearest = traj.rows.iter().map(|r| r.pose().range_km() - radius_km).fold(f64::INFINITY, f64::min);
    (nearest.max(1e-3 * radius_km) / k.fx.max(k.fy)) as f32
}

/// Loads the body and the trajectory, builds the procedural features, and checks every row
/// against the finished body.
pub fn prepare(resolved: &Resolved) -> Result<Prepared> {
    let start = Instant::now();
    let s = resolved.scenario.clone();
    let photometry = s.photometry.resolve().map_err(|(k, m)| resolved.bad(&k, m))?;
    let base = body::load(&s.model, &s.body, s.seed)?;
    let trajectory = load_trajectory(resolved, base.info.bounding_radius_km)?;
    let intrinsics = s.camera.intrinsics(s.optics.distortion);
    let pixel_km = closest_pixel_km(&trajectory, base.info.bounding_radius_km, &intrinsics);
    let built = body::refine(base, &s.body, s.seed, Some(pixel_km));
    let field = built.instance_field();
    let Body { mesh, info, relief, craters, boulders, prototypes, tree } = built;
    let landmarks = if s.truth.features { landmarks::generate(&mesh, s.truth.landmarks, s.seed) } else { Vec::new() };
    let scene = Scene::with_tree(mesh, tree, field, photometry).with_relief(relief);
    let samples = trajectory.rows.len() as u64 * intrinsics.width as u64 * intrinsics.height as u64 * s.render.spp as u64;
    let scene = if scene.horizons_pay(&s.render.horizons, s.render.horizon_bands, samples) {
        scene.with_horizons()
    } else {
        scene
    };
    check_against_body(&trajectory, &scene, &s)?;
    let settings = RenderSettings {
        spp: s.render.spp,
        max_bounces: s.render.max_bounces,
        seed: s.seed,
        pixel_culling: s.render.pixel_culling,
        first_bounce_rays: scene.first_bounce_rays(s.render.first_bounce_rays),
        horizon_bands: s.render.horizon_bands,
    };
    let imaging = Imaging::new(&s, &intrinsics)?;
    let times = if s.motion.enabled {
        Some(motion::row_times(&trajectory).ok_or_else(|| {
            resolved.bad("motion.enabled", format!("motion blur needs a time or et column in {}", trajectory.source))
        })?)
    } else {
        None
    };
    let body_seconds = start.elapsed().as_secs_f64();
    Ok(Prepared {
        imaging,
        times,
        scenario: s,
        scene,
        body: info,
        craters,
        boulders,
        prototypes,
        landmarks,
        trajectory,
        intrinsics,
        settings,
        body_seconds,
    })
}

fn load_trajectory(resolved: &Resolved, bounding_radius_km: f64) -> Result<Trajectory> {
    let t = &resolved.scenario.trajectory;
    if !t.file.is_empty() {
        return trajectory::csv::read_csv(Path::new(&t.file));
    }
    let radius = if t.radius_km > 0.0 { t.radius_km } else { t.radius_bounding_radii * bounding_radius_km };
    let blame = |e: Error| match e {
        Error::Input(i) => resolved.bad(
            &format!("trajectory.{}", i.location.unwrap_or_default().trim_start_matches("--").replace('-', "_")),
            i.message,
        ),
        other => other,
    };
    match t.kind.as_str() {
        "flyby" => generate::flyby(&generate::FlybyParams {
            closest_approach_km: t.closest_approach_km,
            speed_km_s: t.speed_km_s,
            duration_s: t.duration_s,
            frames: t.frames,
            phase_deg: t.phase_deg,
            sun_distance_au: t.sun_distance_au,
            start_et_s: 0.0,
        }),
        "approach" => generate::approach(&generate::ApproachParams {
            from_km: t.from_km,
            to_km: t.to_km,
            frames: t.frames,
            phase_deg: t.phase_deg,
            speed_km_s: t.speed_km_s,
            spacing: if t.spacing == "linear" { generate::Spacing::Linear } else { generate::Spacing::Geometric },
            sun_distance_au: t.sun_distance_au,
            start_et_s: 0.0,
        }),
        _ => generate::orbit(&generate::OrbitParams {
            radius_km: radius,
            inclination_deg: t.inclination_deg,
            phase_deg: t.phase_deg,
            frames: t.frames,
            sun_distance_au: t.sun_distance_au,
            start_et_s: 0.0,
            step_s: t.step_s,
        }),
    }
    .map_err(blame)
}

/// Checks that need the body: the camera outside it, the Sun far from it.
fn check_against_body(traj: &Trajectory, scene: &Scene, s: &Scenario) -> Result<()> {
    let r = scene.bounding_radius_km as f64;
    let min_sun = (2.0 * s.sun.radius_km).max(100.0 * r);
    for row in &traj.rows {
        let pose = row.pose();
        let at = |cols: &str| {
            if row.line > 0 {
                format!("line {}, columns {cols}", row.line)
            } else {
                format!("frame {}, {cols}", row.frame)
            }
        };
        if scene.contains(pose.cam_body_km) {
            let p = pose.cam_body_km;
            return Err(Error::input_at(
                traj.source.clone(),
                at("cam_x, cam_y, cam_z"),
                format!(
                    "the camera at ({}, {}, {}) km from the centre is inside the body (bounding radius {r:.4} km); expected a position outside the surface",
                    p.x, p.y, p.z
                ),
            ));
        }
        if pose.sun_range_km() < min_sun {
            return Err(Error::input_at(
                traj.source.clone(),
                at("sun_x, sun_y, sun_z"),
                format!(
                    "the Sun is {} km from the body centre; expected at least {min_sun} km (twice the solar radius and 100 body radii)",
                    pose.sun_range_km()
                ),
            ));
        }
    }
    Ok(())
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

/// Digest of what determines the output bytes; a resumed folder must match it.
fn digest(s: &Scenario) -> String {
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

fn prepare_out_dir(out: &Path, opts: &RunOptions, digest: &str, lease: Duration) -> Result<()> {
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

/// The camera and light of trajectory row `i`, with the instants of its exposure when motion
/// blur is on (the exposure: the row's `exposure_s`, else the auto-chosen or configured one).
pub fn view(p: &Prepared, i: usize) -> FrameView {
    view_with_exposure(p, i, None)
}

fn view_with_exposure(p: &Prepared, i: usize, sequence_exposure_s: Option<f64>) -> FrameView {
    let row = &p.trajectory.rows[i];
    let pose = row.pose();
    let mut view = FrameView {
        intrinsics: p.intrinsics,
        pose,
        sun: p.scenario.sun.disk(pose.sun_body_km),
        frame: row.frame,
        motion: Vec::new(),
    };
    if let Some(times) = &p.times {
        let m = &p.scenario.motion;
        let how =
            if m.interpolation == "linear" { motion::Interpolation::Linear } else { motion::Interpolation::Cubic };
        let t_exp = row.exposure_s.or(sequence_exposure_s).unwrap_or(p.scenario.sensor.exposure_s);
        let n = m.slices.max(1);
        view.motion = (0..n)
            .map(|k| {
                let t = times[i] + ((k as f64 + 0.5) / n as f64 - 0.5) * t_exp;
                let pose = motion::pose_at(&p.trajectory, times, t, how);
                MotionSlice { pose, sun: p.scenario.sun.disk(pose.sun_body_km) }
            })
            .collect();
    }
    view
}

/// A frame's files, relative path and bytes, the image last (it is renamed last).
type FrameFiles = Vec<(String, Vec<u8>)>;

/// Renders one trajectory row into its files and its frames.csv cells; also returns the
/// number of rays traced.
pub fn render_row(
    p: &Prepared,
    i: usize,
    exposure: &ExposureInfo,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<String>, FrameFiles, u64)> {
    let row = &p.trajectory.rows[i];
    let view = view_with_exposure(p, i, exposure.exposure_s);
    let (pose, sun) = (view.pose, view.sun);
    let mut film = render::render_frame(&p.scene, &view, &p.settings, Stream::Image, !p.undistorted_truth(), progress);
    // Truth through a pinhole when asked for (the image stays distorted).
    let truth_view = if p.undistorted_truth() {
        let pinhole = FrameView { intrinsics: p.intrinsics.pinhole(), motion: Vec::new(), ..view.clone() };
        let truth = render::render_frame(
            &p.scene,
            &pinhole,
            &RenderSettings { spp: 0, ..p.settings },
            Stream::Image,
            true,
            &|_| {},
        );
        (film.depth_km, film.normal_cam, film.mask, film.shadow) =
            (truth.depth_km, truth.normal_cam, truth.mask, truth.shadow);
        pinhole
    } else {
        FrameView { motion: Vec::new(), ..view.clone() }
    };
    let (radiance, stars) = p.imaging.radiance(&p.scene, &view, &film, exposure.full_scale_radiance_w_m2_sr);
    let dn = p.imaging.expose(&radiance, exposure, row.exposure_s, row.frame);
    let (w, h) = (film.width, film.height);
    let name = format!("{:06}", row.frame);
    let image = format!("images/{name}.png");
    let limbs = render::limb::outlines(&p.scene, &truth_view);
    let mut files = Vec::new();
    if p.scenario.stars.enabled && p.scenario.stars.sky == "catalog" {
        files.push((format!("stars/{name}.csv"), crate::imaging::stars_csv(&stars)));
    }
    files.extend(truth_files(p, i, &view, &name)?);
    files.extend([
        (format!("limbs/{name}.csv"), render::limb::to_csv(&limbs)),
        (format!("depth/{name}.exr"), encode::exr_y(&film.depth_km, w, h)?),
        (format!("normals/{name}.exr"), encode::exr_rgb(&film.normal_cam, w, h)?),
        (format!("masks/{name}.png"), encode::png_u8(&film.mask, w, h)?),
        (format!("shadow/{name}.png"), encode::png_u8(&film.shadow, w, h)?),
        (image.clone(), encode::png_grey(&dn, w, h, exposure.bit_depth)?),
    ]);
    let cells = FrameRow {
        frame: row.frame,
        time: row.time.as_ref().map(|t| t.as_text()).unwrap_or_default(),
        image,
        pose: &pose,
        intrinsics: &p.intrinsics,
        bounding_radius_km: p.scene.bounding_radius_km as f64,
        solar_irradiance_w_m2: sun.irradiance_w_m2(),
        exposure_s: row.exposure_s.or(exposure.exposure_s),
        extras: &row.extras,
    }
    .cells();
    Ok((cells, files, film.rays))
}

/// The vision-navigation truth of row `i` the scenario's `truth` table asks for:
/// features/NNNNNN.csv, and the flow to the next row (flow/) and to the previous one
/// (flow_back/), from the scene and the rows' poses alone (no other frame's image).
fn truth_files(p: &Prepared, i: usize, view: &FrameView, name: &str) -> Result<FrameFiles> {
    let t = &p.scenario.truth;
    let mut files = Vec::new();
    if t.features {
        let g = FrameGeometry { scene: &p.scene, intrinsics: &p.intrinsics, pose: &view.pose, sun: &view.sun };
        let rows = features::frame_features(&g, &p.craters, &p.boulders, &p.landmarks, t.feature_px_min);
        files.push((format!("features/{name}.csv"), features::features_csv(&rows)));
    }
    let rows = &p.trajectory.rows;
    let next = (t.flow && i + 1 < rows.len()).then(|| (i + 1, "flow"));
    let prev = (t.flow_back && i > 0).then(|| (i - 1, "flow_back"));
    if next.is_some() || prev.is_some() {
        let k = &p.intrinsics;
        let points = flow::surface_points(&p.scene, k, &view.pose);
        for (j, folder) in [next, prev].into_iter().flatten() {
            let f = flow::flow_to(&p.scene, k, &points, &rows[j].pose());
            files.push((format!("{folder}/{name}.exr"), encode::exr_rgb(&f, k.width, k.height)?));
        }
    }
    Ok(files)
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
fn tables(p: &Prepared, exposure: &ExposureInfo, catalogue: &[(String, Vec<u8>)]) -> Tables {
    let manifest = Manifest {
        scenario: &p.scenario,
        intrinsics: &p.intrinsics,
        exposure,
        body: &p.body,
        trajectory_source: &p.trajectory.source,
        undistorted_truth: p.undistorted_truth(),
    };
    Tables {
        header: frames_csv::header(&p.trajectory.extra_columns),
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

/// `regolith render`: the whole run. Safe beside other writers of the same folder (array tasks
/// on a shared file system): each frame is claimed before it is rendered, frames another live
/// writer holds are done last, after waiting for that writer to finish them or to die.
pub fn run(resolved: &Resolved, opts: &RunOptions) -> Result<RunSummary> {
    let start = Instant::now();
    let lease = claim::lease_from_env()?;
    let p = prepare(resolved)?;
    let chosen = select(&p.trajectory, opts)?;
    let selection = select(&p.trajectory, &RunOptions { shard: None, ..opts.clone() })?;
    // Before anything is written: auto exposure may find nothing to expose for.
    let exposure_start = Instant::now();
    let exposure_info = p.choose_exposure()?;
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

/// `regolith body`: the refined body alone. Writes body.ply (the displaced mesh without
/// boulders, binary PLY, km, body frame), craters.csv, boulders.csv, the rock library as
/// prototypes/NN.ply (prototype frame, longest extent 1: p_body = q (size p) q* + t), and
/// body.json (scenario, body summary, SHA-256 of every file).
pub fn write_body(resolved: &Resolved, force: bool) -> Result<PathBuf> {
    let p = prepare(resolved)?;
    let out = PathBuf::from(&p.scenario.output.dir);
    let non_empty = std::fs::read_dir(&out).map(|mut d| d.next().is_some()).unwrap_or(false);
    if non_empty && !force {
        return Err(Error::input(
            out.display().to_string(),
            "output folder exists and is not empty; use --force to overwrite",
        ));
    }
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut ply = Vec::new();
    crate::geometry::load::write_ply(&p.scene.body, &mut ply).map_err(|e| Error::other(e.to_string()))?;
    files.push(("body.ply".into(), ply));
    files.push(("craters.csv".into(), body::catalogue::craters_csv(&p.craters)));
    files.push(("boulders.csv".into(), body::catalogue::boulders_csv(&p.boulders)));
    if !p.landmarks.is_empty() {
        files.push(("landmarks.csv".into(), landmarks::landmarks_csv(&p.landmarks)));
    }
    for (k, proto) in p.prototypes.iter().enumerate() {
        let mut ply = Vec::new();
        crate::geometry::load::write_ply(proto, &mut ply).map_err(|e| Error::other(e.to_string()))?;
        files.push((format!("prototypes/{k:02}.ply"), ply));
    }
    let mut records = Vec::new();
    for (path, bytes) in &files {
        frame_writer::write_atomic(&out.join(path), bytes)?;
        records.push(FileRecord { path: path.clone(), sha256: sha256_hex(bytes), bytes: bytes.len() as u64 });
    }
    let mut scenario = p.scenario.clone();
    scenario.output.dir = ".".into();
    let doc = serde_json::json!({
        "software": { "name": "regolith", "version": env!("CARGO_PKG_VERSION") },
        "scenario": scenario,
        "body": p.body,
        "files": records,
    });
    let mut json = serde_json::to_vec_pretty(&doc).expect("serialises");
    json.push(b'\n');
    frame_writer::write_atomic(&out.join("body.json"), &json)?;
    if !resolved.scenario.output.dir.is_empty() {
        eprintln!(
            "regolith: body with {} faces, {} craters, {} boulders in {:.1} s; written to {}",
            p.body.faces,
            p.craters.len(),
            p.boulders.len(),
            p.body_seconds,
            out.display()
        );
    }
    Ok(out)
}
