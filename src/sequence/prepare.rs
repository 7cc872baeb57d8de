//! A run's inputs, loaded and checked before anything is written ([`Prepared`]): the body
//! (refined, with its features and trees), the trajectory (a file or generated), every row
//! checked against the finished body, the render settings, the optics and detector. Body
//! frame, km; trajectory rows in W, km.

use std::path::Path;
use std::time::Instant;

use super::setup_cache::{self, CacheUse, EntryKind, SetupCache};
use crate::accel::blas::MeshBvh;
use crate::accel::horizon::{self, Horizons};
use crate::body::boulders::Boulder;
use crate::body::craters::Crater;
use crate::body::{self, Body, BodyInfo};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::exposure::ExposureInputs;
use crate::geometry::mesh::Mesh;
use crate::imaging::{ExposureInfo, Imaging};
use crate::render::RenderSettings;
use crate::scenario::{Resolved, Scenario};
use crate::scene::Scene;
use crate::trajectory::{self, Trajectory, generate, motion};
use crate::truth::landmarks::{self, Landmark};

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
    /// Wall time of the body build (load, refinement, features, trees, horizons), s.
    pub body_seconds: f64,
    /// Where the per-face horizons came from.
    pub horizons: CacheUse,
    /// Where the procedural body's shaped surface came from ([`body::Shaped`]).
    pub surface: CacheUse,
    /// Where the body's tree came from.
    pub tree: CacheUse,
    /// The set-up cache the run reads and fills.
    pub cache: SetupCache,
}

impl Prepared {
    /// Truth maps and limbs through a pinhole while the image is distorted.
    pub fn undistorted_truth(&self) -> bool {
        self.scenario.camera.undistorted_truth && self.intrinsics.distorts()
    }

    /// The one exposure of the whole sequence (all rows, whatever is selected).
    /// Err when auto exposure finds nothing to expose for (see [`crate::exposure`]).
    pub fn choose_exposure(&self) -> Result<ExposureInfo> {
        self.choose_exposure_over(&self.scenario, &self.trajectory)
    }

    /// [`Self::choose_exposure`] through the set-up cache: an auto exposure is previewed once
    /// for all the processes of a run (its shards), and read back by the others; a fixed one
    /// costs nothing and is not stored.
    pub fn choose_exposure_cached(&self) -> Result<(ExposureInfo, CacheUse)> {
        if self.scenario.exposure.mode == "fixed" || !self.cache.is_on() {
            return Ok((self.choose_exposure()?, CacheUse::NotNeeded));
        }
        let key = exposure_key(&self.scenario, &self.body)?;
        self.cache.get_or_try_build(
            EntryKind::Exposure,
            &key,
            |b| serde_json::from_slice::<ExposureInfo>(b).ok(),
            || self.choose_exposure(),
            |e| serde_json::to_vec(e).expect("serialises"),
        )
    }

    /// The exposure `scenario` (this run's, or one with another exposure table) gives over
    /// the rows of `trajectory` (checked against the body by [`check_against_body`]).
    pub fn choose_exposure_over(&self, scenario: &Scenario, trajectory: &Trajectory) -> Result<ExposureInfo> {
        crate::exposure::choose_exposure(&ExposureInputs {
            scenario,
            trajectory,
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
/// against the finished body; no set-up cache ([`prepare_with`]).
pub fn prepare(resolved: &Resolved) -> Result<Prepared> {
    prepare_with(resolved, &SetupCache::Off)
}

/// [`prepare`], reading what `cache` holds of the set-up and storing what it builds.
pub fn prepare_with(resolved: &Resolved, cache: &SetupCache) -> Result<Prepared> {
    let start = Instant::now();
    let s = resolved.scenario.clone();
    let photometry = s.photometry.resolve().map_err(|(k, m)| resolved.bad(&k, m))?;
    let base = body::load(&s.model, &s.body, s.seed)?;
    let trajectory = load_trajectory(resolved, base.info.bounding_radius_km)?;
    let intrinsics = s.camera.intrinsics(s.optics.distortion);
    let pixel_km = closest_pixel_km(&trajectory, base.info.bounding_radius_km, &intrinsics);
    let surface_key = surface_key(&s, &base.info, pixel_km);
    let (mut surface, mut tree_use) = (CacheUse::NotNeeded, CacheUse::NotNeeded);
    // The finished surface's digest, taken once for the tree's key and the horizons' (cache on).
    let mut digest = None;
    let built = body::refine_with(
        base,
        &s.body,
        s.seed,
        Some(pixel_km),
        |build| {
            let (shaped, used) =
                cache.get_or_build(EntryKind::Surface, &surface_key, decode_surface, build, encode_surface);
            surface = used;
            shaped
        },
        |mesh| {
            let (tree, used, d) = cached_tree(cache, mesh);
            (tree_use, digest) = (used, d);
            tree
        },
    );
    let field = built.instance_field();
    let Body { mesh, info, relief, craters, boulders, prototypes, tree, unresolved, albedo } = built;
    // What the geometry leaves out still shadows what it stands on.
    let photometry = photometry.with_shadowing(unresolved.theta_bar());
    let landmarks = if s.truth.features { landmarks::generate(&mesh, s.truth.landmarks, s.seed) } else { Vec::new() };
    let tree = match tree {
        Some(t) => t,
        None => {
            let (t, used, d) = cached_tree(cache, &mesh);
            (tree_use, digest) = (used, d);
            t
        }
    };
    let scene = Scene::with_tree(mesh, Some(tree), field, photometry).with_relief(relief).with_albedo(albedo);
    let coma = s.coma.coma(|dir| outermost_surface_along(&scene, dir));
    let scene = scene.with_coma(coma);
    // The preview tier: direct light at one sample per pixel (no bounce for horizons to speed).
    let preview = s.render.quality == "preview";
    let samples =
        trajectory.rows.len() as u64 * intrinsics.width as u64 * intrinsics.height as u64 * s.render.spp as u64;
    let pays = !preview && scene.horizons_pay(&s.render.horizons, samples);
    // With a cache the build is paid once, so `auto` takes them for a short run as well (they
    // change no pixel; the first-bounce rays below follow `pays` alone, as without a cache).
    let cheap = !preview && cache.is_on() && scene.horizons_pay(&s.render.horizons, u64::MAX);
    let (scene, horizons) =
        if pays || cheap { attach_horizons(scene, cache, digest) } else { (scene, CacheUse::NotNeeded) };
    check_against_body(&trajectory, &scene, &s)?;
    let settings = RenderSettings {
        spp: if preview { 1 } else { s.render.spp },
        max_bounces: if preview { 0 } else { s.render.max_bounces },
        seed: s.seed,
        pixel_culling: s.render.pixel_culling,
        first_bounce_rays: Scene::first_bounce_rays_with(s.render.first_bounce_rays, pays),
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
        horizons,
        surface,
        tree: tree_use,
        cache: cache.clone(),
    })
}

/// The scene with its per-face horizons, read from `cache` when it holds them for this very
/// body (mesh, boulders, ray offset and the build's version: [`horizons_key`]), else built.
fn attach_horizons(scene: Scene, cache: &SetupCache, digest: Option<[u8; 32]>) -> (Scene, CacheUse) {
    if !cache.is_on() {
        let h = scene.build_horizons();
        return (scene.with_built_horizons(h), CacheUse::Built);
    }
    let key = horizons_key(&scene, &digest.unwrap_or_else(|| surface_digest(&scene.body)));
    let faces = scene.body.face_count();
    let decode = |b: &[u8]| {
        (b.len() == 4 * faces).then(|| {
            Horizons::from_sines(b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect())
        })
    };
    let encode = |h: &Horizons| h.sines().iter().flat_map(|x| x.to_le_bytes()).collect();
    let (h, used) = cache.get_or_build(EntryKind::Horizons, &key, decode, || scene.build_horizons(), encode);
    (scene.with_built_horizons(h), used)
}

/// Every input of the horizon build: the body mesh as refined (`surface`, its
/// [`surface_digest`]: so the model file, the family, its seed and subdivision are all in it),
/// the boulders' boxes, the ray offset, and the build's version ([`horizon::BUILD_VERSION`]);
/// with the program's version.
pub fn horizons_key(scene: &Scene, surface: &[u8; 32]) -> [u8; 32] {
    let boxes: Vec<f32> = scene.accel.boulders.as_ref().map_or_else(Vec::new, |f| {
        (0..f.len() as u32)
            .flat_map(|i| {
                let (lo, hi) = f.placement_box(i);
                [lo, hi]
            })
            .flat_map(|v| v.to_array())
            .collect()
    });
    setup_cache::key(EntryKind::Horizons, |h| {
        h.u64(horizon::BUILD_VERSION as u64)
            .u64(scene.ray_offset_km.to_bits() as u64)
            .bytes(surface)
            .u64(scene.accel.boulders.is_some() as u64)
            .f32s(&boxes)
    })
}

/// Every input of a body's shaping: the model (its file's digest as loaded, or the generated
/// shape's table), the body table, the seed, the pixel footprint the refinement aims at, and
/// the program's version.
fn surface_key(s: &Scenario, base: &BodyInfo, pixel_km: f32) -> [u8; 32] {
    let tables = serde_json::to_vec(&(&s.model, &s.body)).expect("serialises");
    setup_cache::key(EntryKind::Surface, |h| {
        h.str(base.source_sha256.as_deref().unwrap_or("generated"))
            .bytes(&tables)
            .u64(s.seed)
            .u64(u64::from(pixel_km.to_bits()))
    })
}

/// The SHA-256 of a surface's vertex positions and faces: what the tree and the horizons are
/// built from.
fn surface_digest(mesh: &Mesh) -> [u8; 32] {
    let positions: Vec<f32> = mesh.positions.iter().flat_map(|p| p.to_array()).collect();
    let faces: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    crate::hash::ContentHash::new().f32s(&positions).u32s(&faces).finish()
}

/// The tree over `mesh`, read from `cache` when it holds one for this very mesh (its
/// [`surface_digest`], returned for the horizons' key, and the program), else built.
fn cached_tree(cache: &SetupCache, mesh: &Mesh) -> (MeshBvh, CacheUse, Option<[u8; 32]>) {
    if !cache.is_on() {
        return (MeshBvh::build(mesh), CacheUse::Built, None);
    }
    let digest = surface_digest(mesh);
    let key = setup_cache::key(EntryKind::Tree, |h| h.bytes(&digest));
    let (tree, used) = cache.get_or_build(
        EntryKind::Tree,
        &key,
        |b| MeshBvh::from_tree_bytes(mesh, b),
        || MeshBvh::build(mesh),
        MeshBvh::tree_bytes,
    );
    (tree, used, Some(digest))
}

/// A shaped surface as stored: splits (u64), capped (u64), vertex count, face count (u64 each),
/// then positions and normals (3 f32 each per vertex) and faces (3 u32 each), little-endian.
fn encode_surface(s: &body::Shaped) -> Vec<u8> {
    let m = &s.mesh;
    let mut b = Vec::with_capacity(32 + 24 * m.positions.len() + 12 * m.triangles.len());
    for n in [s.refine_splits as u64, s.refine_capped as u64, m.positions.len() as u64, m.triangles.len() as u64] {
        b.extend_from_slice(&n.to_le_bytes());
    }
    for v in m.positions.iter().chain(&m.normals) {
        for x in v.to_array() {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    for t in &m.triangles {
        for i in t {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
    b
}

/// [`encode_surface`]'s inverse; None when the bytes are not a surface (wrong lengths, an index
/// out of range, a coordinate not finite).
fn decode_surface(b: &[u8]) -> Option<body::Shaped> {
    let word = |i: usize| b.get(8 * i..8 * i + 8).map(|w| u64::from_le_bytes(w.try_into().unwrap()));
    let (splits, capped, nv, nf) =
        (word(0)?, word(1)?, usize::try_from(word(2)?).ok()?, usize::try_from(word(3)?).ok()?);
    let body = &b[32..];
    if capped > 1 || body.len() != nv.checked_mul(24)?.checked_add(nf.checked_mul(12)?)? {
        return None;
    }
    let f32s: Vec<f32> = body[..24 * nv].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    if !f32s.iter().all(|x| x.is_finite()) {
        return None;
    }
    let vec3 = |c: &[f32]| glam::Vec3::new(c[0], c[1], c[2]);
    let positions = f32s[..3 * nv].chunks_exact(3).map(vec3).collect();
    let normals = f32s[3 * nv..].chunks_exact(3).map(vec3).collect();
    let idx: Vec<u32> = body[24 * nv..].chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
    if idx.iter().any(|&i| i as usize >= nv) {
        return None;
    }
    let triangles = idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    Some(body::Shaped {
        mesh: Mesh { positions, normals, triangles },
        refine_splits: usize::try_from(splits).ok()?,
        refine_capped: capped == 1,
    })
}

/// Every input of the auto exposure: the scenario whole (but its output folder), the bytes of
/// each file it names (model, albedo texture, trajectory, PSF kernel; the model's through the
/// digest its loader took), and the program's version. The preview renders the body the
/// scenario builds from these along the trajectory they give, so nothing else can change it.
pub fn exposure_key(s: &Scenario, body: &BodyInfo) -> Result<[u8; 32]> {
    let mut named = s.clone();
    named.output.dir.clear();
    let json = serde_json::to_vec(&named).expect("serialises");
    let mut files = Vec::new();
    for path in [&s.model.albedo_texture, &s.trajectory.file, &s.optics.kernel] {
        if !path.is_empty() {
            let bytes = std::fs::read(path).map_err(|e| Error::read(Path::new(path), e))?;
            files.push(crate::hash::sha256(&bytes));
        }
    }
    Ok(setup_cache::key(EntryKind::Exposure, |h| {
        let h = h.bytes(&json).str(body.source_sha256.as_deref().unwrap_or("generated")).u64(files.len() as u64);
        files.iter().fold(h, |h, f| h.bytes(f))
    }))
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
pub fn check_against_body(traj: &Trajectory, scene: &Scene, s: &Scenario) -> Result<()> {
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

/// Where the half-line from the body centre along unit `dir` (body frame) leaves the surface
/// for the last time, km: the first hit of a ray from outside the bounding sphere towards the
/// centre (the jets' sources). The bounding sphere's point when the ray meets nothing.
fn outermost_surface_along(scene: &Scene, dir: glam::DVec3) -> glam::DVec3 {
    let r = scene.bounding_radius_km as f64 * 1.01 + 1e-6;
    let origin = dir * r;
    let hit = scene.intersect(origin.as_vec3a(), (-dir).as_vec3a(), 0.0, f32::INFINITY);
    hit.map_or(dir * scene.bounding_radius_km as f64, |(t, _)| origin - dir * t as f64)
}
