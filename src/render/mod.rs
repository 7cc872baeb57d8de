//! One frame: camera rays over tiles in parallel, the integrator per sample, truth per pixel.
//!
//! The image is the mean radiance over each pixel's area (a box filter: a detector pixel with
//! full fill factor integrates its square), sampled at `spp` low-discrepancy positions. The
//! ground truth (depth, normal, class, shadow, albedo) is taken from one ray through each pixel
//! centre.
//!
//! Camera rays are set up in f64 and start where they enter the body's bounding sphere, so
//! the f32 part of the renderer only ever sees coordinates of the size of the body: a camera
//! 10^6 km away loses no precision in depth.

pub mod camera_rays;
pub mod coma_light;
mod coma_pixel;
pub mod coma_shadow;
pub mod integrator;
pub mod limb;
pub mod sampler;

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{Vec3, Vec3A};
use rayon::prelude::*;

use crate::accel::Candidates;
use crate::accel::pixel_bins::PixelBins;
use crate::accel::region::ConeSweep;
use crate::accel::sun_grid::SunGrid;
use crate::camera::Intrinsics;
use crate::coma::jets::JetInterval;
use crate::geometry::frames::FramePose;
use crate::light::sun::SunDisk;
use crate::scene::{Scene, Sunlight, SurfacePoint};
use camera_rays::RayCaster;
use coma_pixel::{ComaPixel, FrameComa};
use integrator::Shadow;
use sampler::PixelSampler;

/// Rows of the bands handed to threads, px: short, so that the last bands leave no thread idle
/// for long (a 512 x 512, 4-spp frame takes ~0.1 s), and a multiple of every block side.
const BAND: u32 = 4;
/// Width of the tiles a band is walked in, px (neighbouring pixels share their candidates'
/// cache lines).
const TILE: u32 = 16;

/// Settings of the light transport.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    pub spp: u32,
    /// Surface interactions after the first one (0: direct light only).
    pub max_bounces: u32,
    pub seed: u64,
    /// Gather per pixel the triangles its camera and first shadow rays can meet and test only
    /// those (exact; off only to check that it is).
    pub pixel_culling: bool,
    /// Bounce rays each camera sample sends from its first hit (at least 1).
    pub first_bounce_rays: u32,
}

/// Which independent random stream a render draws from (the frames, the exposure preview).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Image = 0,
    ExposurePreview = 1,
}

/// One frame's camera and light, all in the body frame.
#[derive(Debug, Clone)]
pub struct FrameView {
    pub intrinsics: Intrinsics,
    /// The pose at mid-exposure (the truth's).
    pub pose: FramePose,
    pub sun: SunDisk,
    /// Frame id (seeds the sampler).
    pub frame: u64,
    /// Motion blur: poses spread evenly over the exposure (empty: the camera holds still);
    /// each sample takes one, chosen by its own low-discrepancy dimension.
    pub motion: Vec<MotionSlice>,
}

/// The camera and light at one instant of the exposure.
#[derive(Debug, Clone, Copy)]
pub struct MotionSlice {
    pub pose: FramePose,
    pub sun: SunDisk,
}

/// Sampler pair of the instant within the exposure.
const TIME_PAIR: u32 = 0x7fff;
/// What a frame render produces, row-major, pixel (u, v) at index v * width + u.
pub struct Film {
    pub width: u32,
    pub height: u32,
    /// Mean radiance over the pixel, W m^-2 sr^-1.
    pub radiance: Vec<f32>,
    /// Distance from the camera centre along the pixel-centre ray to the surface, km; NaN: sky.
    pub depth_km: Vec<f32>,
    /// Unit shading normal at the pixel-centre hit, camera axes (OpenCV); zero for sky.
    pub normal_cam: Vec<[f32; 3]>,
    /// Class id at the pixel centre: 0 sky, 1 body, 2 boulder.
    pub mask: Vec<u8>,
    /// 1 where the pixel-centre ray meets the surface and the Sun's centre does not light it
    /// (attached or cast shadow, [`Sunlight`]); 0 for lit surface and sky.
    pub shadow: Vec<u8>,
    /// The photometric law's albedo parameter at the pixel-centre hit (the value the shading
    /// uses there); NaN: sky.
    pub albedo: Vec<f32>,
    /// The coma's truth, when the scene has a coma.
    pub coma: Option<ComaFilm>,
    /// Rays traced (camera, shadow and bounce), for the benchmark.
    pub rays: u64,
}

/// A frame's coma, row-major like the film: I/F = pi L / F, F the solar irradiance at the body.
pub struct ComaFilm {
    /// The coma's own I/F: the mean over the pixel's samples of the light the dust scatters
    /// towards the camera (the body's light excluded).
    pub if_y: Vec<f32>,
    /// Extinction optical depth of the coma along the pixel-centre ray, from the camera to the
    /// surface (for sky, to infinity).
    pub tau: Vec<f32>,
    /// The nucleus's own I/F: its light as it reaches the camera through the coma, the coma's
    /// light along the camera ray left out (the comet shine the nucleus reflects included).
    pub nucleus_if: Vec<f32>,
    /// With jets: the 1-based index of the jet whose dust column along the pixel-centre ray
    /// (up to its hit) is largest, 0 where the ray meets no jet's dust
    /// ([`coma_light::strongest_jet`]).
    pub jets: Option<Vec<u8>>,
}

/// Renders one frame. `progress` is called with the number of samples finished, now and then.
pub fn render_frame(
    scene: &Scene,
    view: &FrameView,
    settings: &RenderSettings,
    stream: Stream,
    with_truth: bool,
    progress: &(dyn Fn(u64) + Sync),
) -> Film {
    let (w, h) = (view.intrinsics.width, view.intrinsics.height);
    let caster = RayCaster::new(scene, view);
    let motion: Vec<(RayCaster, SunDisk)> =
        view.motion.iter().map(|m| (RayCaster::for_pose(scene, &view.intrinsics, &m.pose), m.sun)).collect();
    let culling = settings.pixel_culling && motion.is_empty() && settings.spp > 0;
    // Camera rays: one pass over the triangles bins them by pixel, unless the body has many
    // more faces than pixels (then the pass costs more and the lists overflow anyway: 12.6 M
    // faces at 512 x 512, 16 spp, 6.65 CPU-s per frame with bins and grid, 3.34 without); the
    // fallback walks the tree per block, and a moving camera traces every ray in full.
    // Shadow rays towards the frame's one Sun look up a grid across its direction, but not
    // with boulders, whose boxes face every way and make the cells' lists long (rocky Bennu
    // 512 x 512, 32 spp: 2.61 s per frame with the grid, 2.13 s with per-pixel sweeps).
    let bin = culling && scene.accel.body.len() as u64 <= 16 * u64::from(w) * u64::from(h);
    let (bins, grid) = rayon::join(
        || {
            bin.then(|| caster.pinhole())
                .flatten()
                .and_then(|v| PixelBins::build(&scene.accel, &v, scene.ray_offset_km as f64))
        },
        || {
            let fits = SunGrid::pays(scene.accel.body.len(), view.sun.half_angle_rad() as f64);
            (culling && scene.accel.boulders.is_none() && fits).then(|| {
                let sun = &view.sun;
                let (r, offset) = (scene.bounding_radius_km as f64, scene.ray_offset_km as f64);
                SunGrid::build(&scene.accel, sun.dir.as_dvec3(), sun.half_angle_rad() as f64, r, offset)
            })
        },
    );
    let n = (w * h) as usize;
    let mut film = Film {
        width: w,
        height: h,
        radiance: vec![0.0; n],
        depth_km: vec![f32::NAN; n],
        normal_cam: vec![[0.0; 3]; n],
        mask: vec![0; n],
        shadow: vec![0; n],
        albedo: vec![f32::NAN; n],
        coma: None,
        rays: 0,
    };
    // The coma's shadow rays (towards the frame's Sun from behind the body, 1.8 M of them on
    // 67P at 512 x 512, 16 spp) read the grid even where the body's own do not (boulders): a
    // cell lists the few faces that face away from the Sun across the ray, a lookup where a
    // walk of the trees cost ~300 ns. With the coma off it is not built.
    let coma_grid = match (&scene.coma, &grid) {
        (Some(_), None)
            if motion.is_empty()
                && settings.spp > 0
                && SunGrid::pays(scene.accel.body.len(), view.sun.half_angle_rad() as f64) =>
        {
            let sun = &view.sun;
            let (r, offset) = (scene.bounding_radius_km as f64, scene.ray_offset_km as f64);
            Some(SunGrid::build(&scene.accel, sun.dir.as_dvec3(), sun.half_angle_rad() as f64, r, offset))
        }
        _ => None,
    };
    let shadow_grid = grid.as_ref().or(coma_grid.as_ref());
    let frame_coma = scene.coma.as_ref().map(|coma| FrameComa::new(scene, coma, view, &caster, &motion, shadow_grid));
    let rays = AtomicU64::new(0);
    // Bands of BAND rows in parallel, each in tiles TILE wide, written straight into the film
    // (the coma's truth, when there is a coma, collected band by band).
    let rows = (w * BAND) as usize;
    let with_coma = scene.coma.is_some();
    let coma_bands: Vec<Vec<([f32; 3], u8)>> = film
        .radiance
        .par_chunks_mut(rows)
        .zip(film.depth_km.par_chunks_mut(rows))
        .zip(film.normal_cam.par_chunks_mut(rows))
        .zip(film.mask.par_chunks_mut(rows))
        .zip(film.shadow.par_chunks_mut(rows))
        .zip(film.albedo.par_chunks_mut(rows))
        .enumerate()
        .map(|(band, (((((radiance, depth_km), normal_cam), mask), shadow), albedo))| {
            let band = band as u32;
            let mut coma_band = Vec::with_capacity(if with_coma { radiance.len() } else { 0 });
            if with_coma {
                coma_band.resize(radiance.len(), ([0.0; 3], 0));
            }
            let (y0, th) = (band * BAND, (band * BAND + BAND).min(h) - band * BAND);
            let mut band_rays = 0u64;
            let mut scratch = PixelScratch::default();
            let side = if bins.is_some() { 1 } else { block_side(settings) };
            for x0 in (0..w).step_by(TILE as usize) {
                let tw = (x0 + TILE).min(w) - x0;
                for by in (y0..y0 + th).step_by(side as usize) {
                    for bx in (x0..x0 + tw).step_by(side as usize) {
                        let block = match &bins {
                            Some(bins) => CameraBlock::look_up(scene, &caster, bins, bx, by, &mut scratch),
                            None => CameraBlock::gather(scene, &caster, &motion, settings, bx, by, side, &mut scratch),
                        };
                        for y in by..(by + side).min(y0 + th) {
                            for x in bx..(bx + side).min(x0 + tw) {
                                let p = render_pixel(
                                    scene,
                                    view,
                                    &caster,
                                    &motion,
                                    settings,
                                    stream,
                                    with_truth,
                                    block,
                                    grid.as_ref(),
                                    frame_coma.as_ref(),
                                    x,
                                    y,
                                    &mut band_rays,
                                    &mut scratch,
                                );
                                let i = ((y - y0) * w + x) as usize;
                                radiance[i] = p.radiance;
                                depth_km[i] = p.depth_km;
                                normal_cam[i] = p.normal_cam;
                                mask[i] = p.mask;
                                shadow[i] = p.shadow;
                                albedo[i] = p.albedo;
                                if with_coma {
                                    coma_band[i] = (p.coma, p.jet);
                                }
                            }
                        }
                    }
                }
            }
            rays.fetch_add(band_rays, Ordering::Relaxed);
            progress((w * th) as u64 * settings.spp as u64);
            coma_band
        })
        .collect();
    if with_coma {
        let px = coma_bands.concat();
        let has_jets = scene.coma.as_ref().is_some_and(|c| !c.jets.is_empty());
        film.coma = Some(ComaFilm {
            if_y: px.iter().map(|p| p.0[0]).collect(),
            tau: px.iter().map(|p| p.0[1]).collect(),
            nucleus_if: px.iter().map(|p| p.0[2]).collect(),
            jets: has_jets.then(|| px.iter().map(|p| p.1).collect()),
        });
    }
    film.rays = rays.into_inner();
    film
}

struct PixelResult {
    radiance: f32,
    depth_km: f32,
    normal_cam: [f32; 3],
    mask: u8,
    shadow: u8,
    albedo: f32,
    /// With a coma: its own I/F, the optical depth along the centre ray, the nucleus's own I/F.
    coma: [f32; 3],
    /// With jets: the strongest jet along the centre ray, 1-based (0: none).
    jet: u8,
}

impl PixelResult {
    const SKY: PixelResult = PixelResult {
        radiance: 0.0,
        depth_km: f32::NAN,
        normal_cam: [0.0; 3],
        mask: 0,
        shadow: 0,
        albedo: f32::NAN,
        coma: [0.0; 3],
        jet: 0,
    };
}

/// Side of the square blocks of pixels that share one gathering of camera-ray candidates, px.
/// A 2 x 2 block walks the tree once for four pixels and gives each a longer list (the union
/// of their frusta), which pays while the walk costs as much as the pixel's samples. Measured (`bench --equal-error`,
/// Bennu 512 x 512, CPU s per frame, sides 1 / 2 / 4): 4 spp 0.44 / 0.37 / 0.39, 16 spp 1.06 /
/// 1.03 / 1.12, 64 spp 3.33 / 3.34 / 3.78, 128 spp 6.03 / 6.26.
fn block_side(settings: &RenderSettings) -> u32 {
    if settings.spp < 64 { 2 } else { 1 }
}

/// What the camera rays of a block of pixels share: whether any can see the body, and whether
/// their candidates (in the scratch's `camera` list) were gathered.
#[derive(Clone, Copy)]
struct CameraBlock {
    may_see_body: bool,
    gathered: bool,
}

impl CameraBlock {
    #[allow(clippy::too_many_arguments)]
    fn gather(
        scene: &Scene,
        caster: &RayCaster,
        motion: &[(RayCaster, SunDisk)],
        settings: &RenderSettings,
        x: u32,
        y: u32,
        side: u32,
        scratch: &mut PixelScratch,
    ) -> Self {
        let (cx, cy) = (x as f64 + 0.5 * (side - 1) as f64, y as f64 + 0.5 * (side - 1) as f64);
        let spread = caster.pixel_spread() * side as f64;
        let sees = |c: &RayCaster| c.pixel_may_see_body(cx, cy, spread);
        let may_see_body = settings.spp > 0 && (sees(caster) || motion.iter().any(|(c, _)| sees(c)));
        // Gathering assumes one pose for all samples: a moving camera traces every ray in full.
        let gathered = may_see_body && settings.pixel_culling && motion.is_empty();
        if gathered {
            let frustum = caster.block_frustum(x as f64, y as f64, side, scene.ray_offset_km as f64);
            let centre = (caster.body_from_cam * caster.k.ray_cam(cx, cy)).normalize().as_vec3a();
            let spread = spread as f32 + 1e-4;
            scene.accel.gather(
                |b| frustum.keep(b),
                Some((centre, spread)),
                CANDIDATE_LIMIT * side as usize,
                &mut scratch.camera,
            );
            // A sample ray differs from the centre by at most the block's spread, over at most
            // the bounding sphere's diameter.
            let lead = 2.02 * scene.bounding_radius_km * spread + scene.ray_offset_km;
            scene.accel.sort_along(&mut scratch.camera, centre, lead);
        }
        CameraBlock { may_see_body, gathered }
    }

    /// The candidates of pixel (x, y) from the frame's bins, sorted along its centre ray.
    fn look_up(
        scene: &Scene,
        caster: &RayCaster,
        bins: &PixelBins,
        x: u32,
        y: u32,
        scratch: &mut PixelScratch,
    ) -> Self {
        if bins.fill(x, y, CANDIDATE_LIMIT, &mut scratch.camera) && !scratch.camera.is_empty() {
            let centre = (caster.body_from_cam * caster.k.ray_cam(x as f64, y as f64)).normalize().as_vec3a();
            let lead = 2.02 * scene.bounding_radius_km * (caster.pixel_spread() as f32 + 1e-4) + scene.ray_offset_km;
            scene.accel.sort_along(&mut scratch.camera, centre, lead);
        }
        CameraBlock { may_see_body: true, gathered: true }
    }
}

/// Candidate lists longer than this are not worth it: the rays use the full tree.
const CANDIDATE_LIMIT: usize = 96;

/// Per-thread buffers reused from pixel to pixel.
#[derive(Default)]
struct PixelScratch {
    camera: Candidates,
    shadow: Candidates,
    /// First hit of each sample (None: sky), its unit direction, its motion slice and its
    /// distance from the camera, km.
    hits: Vec<Option<(SurfacePoint, Vec3, usize, f64)>>,
    /// The jets' stretches along one coma estimate's line.
    jets: Vec<JetInterval>,
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn render_pixel(
    scene: &Scene,
    view: &FrameView,
    caster: &RayCaster,
    motion: &[(RayCaster, SunDisk)],
    settings: &RenderSettings,
    stream: Stream,
    with_truth: bool,
    block: CameraBlock,
    grid: Option<&SunGrid>,
    frame_coma: Option<&FrameComa>,
    x: u32,
    y: u32,
    rays: &mut u64,
    scratch: &mut PixelScratch,
) -> PixelResult {
    scratch.hits.clear();
    let mut result = body_pixel(
        scene, view, caster, motion, settings, stream, with_truth, block, grid, frame_coma, x, y, rays, scratch,
    );
    if let (Some(coma), Some(frame)) = (&scene.coma, frame_coma)
        && settings.spp > 0
    {
        let light = ComaPixel { scene, coma, frame, view, caster, motion, settings, stream, block };
        light.add(with_truth, x, y, &mut result, rays, scratch);
    }
    result
}

/// The body's light and truth at pixel (x, y): each sample's first hit is left in the
/// scratch's `hits` (empty when no camera ray of the pixel can meet the body).
#[allow(clippy::too_many_arguments)]
#[inline]
fn body_pixel(
    scene: &Scene,
    view: &FrameView,
    caster: &RayCaster,
    motion: &[(RayCaster, SunDisk)],
    settings: &RenderSettings,
    stream: Stream,
    with_truth: bool,
    block: CameraBlock,
    grid: Option<&SunGrid>,
    frame_coma: Option<&FrameComa>,
    x: u32,
    y: u32,
    rays: &mut u64,
    scratch: &mut PixelScratch,
) -> PixelResult {
    let mut result = PixelResult::SKY;
    if with_truth && let Some(ray) = caster.ray(x as f64, y as f64) {
        *rays += 1;
        // The pixel-centre ray lies inside the block's footprint, so its gathered candidates
        // hold its first hit, and the Sun grid answers its shadow ray as the trees would.
        let hit = if block.gathered {
            scene.intersect_in(&scratch.camera, ray.origin, ray.dir, 0.0, f32::INFINITY)
        } else {
            scene.intersect(ray.origin, ray.dir, 0.0, f32::INFINITY)
        };
        if let Some((t, sp)) = hit {
            result.depth_km = (ray.t0 + t as f64) as f32;
            let n = (caster.cam_from_body * sp.n_shade.as_dvec3()).normalize().as_vec3();
            result.normal_cam = n.to_array();
            result.mask = sp.class as u8;
            let shadow = grid.map_or(Shadow::Trees, Shadow::Grid);
            let sunlight = scene.sunlight_with(&sp, view.sun.dir, |o, d| shadow.occluded(scene, o, d));
            result.shadow = (sunlight != Sunlight::Lit) as u8;
            result.albedo = sp.albedo;
        }
    }
    if settings.spp == 0 {
        return result; // a truth-only pass
    }
    let (xf, yf) = (x as f64, y as f64);
    if !block.may_see_body {
        return result;
    }
    if block.gathered {
        if scratch.camera.is_empty() {
            return result; // no camera ray of this pixel can meet anything: exactly black
        }
    } else {
        scratch.camera.complete = false;
    }
    let culling = block.gathered;
    let sampler = PixelSampler::new(settings.seed, stream as u64, view.frame, x, y, settings.spp);
    let split = settings.first_bounce_rays.max(1);
    let bounce_sampler = PixelSampler::new(settings.seed, stream as u64, view.frame, x, y, settings.spp * split);
    let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
    for s in 0..settings.spp {
        let (jx, jy) = sampler.get_2d(s, integrator::PIXEL_PAIR);
        let slice = if motion.is_empty() {
            0
        } else {
            ((sampler.get_1d(s, TIME_PAIR) * motion.len() as f32) as usize).min(motion.len() - 1)
        };
        let c = motion.get(slice).map_or(caster, |m| &m.0);
        let hit = c.ray(xf + jx as f64 - 0.5, yf + jy as f64 - 0.5).and_then(|ray| {
            *rays += 1;
            let (t, sp) = scene.intersect_in(&scratch.camera, ray.origin, ray.dir, 0.0, f32::INFINITY)?;
            let leave = Vec3A::from(sp.p + sp.n_geom * scene.ray_offset_km);
            lo = lo.min(leave);
            hi = hi.max(leave);
            Some((sp, Vec3::from(ray.dir), slice, ray.t0 + t as f64))
        });
        scratch.hits.push(hit);
    }
    if lo.x > hi.x {
        return result;
    }

    // First shadow rays: the frame's grid, or the candidates swept from the box of hit points
    // towards the solar disk.
    let sun = &view.sun;
    let (first_shadow, shadow) = match grid {
        Some(g) => (Shadow::Grid(g), Shadow::Grid(g)),
        None => {
            if culling {
                let reach = 2.0 * scene.bounding_radius_km * 1.01;
                let sweep = ConeSweep::new(lo, hi, sun.dir, sun.half_angle_rad(), reach, scene.ray_offset_km);
                let sun_spread = sun.half_angle_rad().sin() * 1.001 + 1e-4;
                let facing = Some((sun.dir.into(), sun_spread));
                scene.accel.gather(|b| sweep.keep(b), facing, CANDIDATE_LIMIT, &mut scratch.shadow);
            } else {
                scratch.shadow.complete = false;
            }
            (Shadow::Listed(&scratch.shadow), Shadow::Trees)
        }
    };

    let mut sum = 0.0f64;
    for (s, hit) in scratch.hits.iter().enumerate() {
        let Some((first, dir, slice, t_km)) = hit else { continue };
        let radiance = integrator::path_radiance(
            scene,
            motion.get(*slice).map_or(sun, |m| &m.1),
            *first,
            first_shadow,
            shadow,
            *dir,
            &integrator::PathSamples { camera: &sampler, index: s as u32, bounce: &bounce_sampler, split },
            settings.max_bounces,
            frame_coma.map(|f| &f.slice(*slice).0),
            &mut scratch.jets,
            rays,
        ) as f64;
        sum += match &scene.coma {
            None => radiance,
            // What the coma lets through from the hit to the camera.
            Some(coma) => {
                let cam = motion.get(*slice).map_or(caster, |m| &m.0).cam_body_km;
                radiance * coma.transmittance(cam, dir.as_dvec3(), 0.0, *t_km)
            }
        };
    }
    result.radiance = (sum / settings.spp as f64) as f32;
    result
}

/// The solar irradiance the renderer lights with, W/m^2: the disk's radiance times its solid
/// angle (what a surface facing the Sun receives in [`integrator`]).
#[inline]
pub(super) fn irradiance(sun: &SunDisk) -> f64 {
    sun.radiance as f64 * sun.solid_angle_sr as f64
}
