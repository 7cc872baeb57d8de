//! The coma's light over one pixel's camera samples ([`ComaPixel`]), from the frame's set-up
//! of the coma under its Sun ([`FrameComa`]).

use super::coma_light::{self, ComaLight, ComaSample, LineOrigin};
use super::integrator;
use super::sampler::PixelSampler;
use super::{CameraBlock, FrameView, PixelResult, PixelScratch, RenderSettings, Stream, TIME_PAIR, irradiance};
use crate::accel::sun_grid::SunGrid;
use crate::coma::{self, Coma};
use crate::light::sun::SunDisk;
use crate::render::camera_rays::RayCaster;
use crate::scene::Scene;

/// Sampler pairs of a camera sample's coma estimate: the point along the ray, and the point on
/// the solar disk its shadow ray aims at (far above every bounce's pairs).
pub(super) const COMA_PAIR: u32 = 0x7ff0;
pub(super) const COMA_SUN_PAIR: u32 = 0x7ff1;
/// Sampler pairs of a camera sample's jets estimate (only drawn when the coma has jets): the
/// point among the jets' stretches of the ray, and the point on the solar disk.
const JET_PAIR: u32 = 0x7ff2;
const JET_SUN_PAIR: u32 = 0x7ff3;
/// Where no camera sample of a pixel meets the body and its rays pass outside the nucleus's
/// shadow and farther than this many pixel footprints from the body centre, the dust's light
/// is smooth over the pixel: its coma is taken at the 2 x 2 midpoint grid of the pixel
/// instead of at every sample (not with jets, whose cones have sharp edges). Linear changes
/// cancel on the grid; what is left of the box filter's mean, h^2 laplacian / 48, is
/// 1 / (48 n^2) of 1 / rho at n footprints: 1e-4 here.
const COMA_GRID_FOOTPRINTS: f64 = 16.0;
/// A still camera's sky pixel that does not take the grid takes its coma along this many lines
/// ([`ComaPixel::shared_lines`]), and its sampler pair for their places in the pixel.
const COMA_LINES: u32 = 4;
const COMA_LINE_PAIR: u32 = 0x7ff4;
/// The shared lines take their control variate within this many pixel footprints of the body
/// centre: 4 stratified lines sample the 1/rho fall over a pixel n footprints out to ~1 / n
/// (without it 3 % at 3 footprints, tests/coma.rs; falling as 1 / n, 0.15 % at 64).
const COMA_VARIATE_FOOTPRINTS: f64 = 64.0;
/// Of a pixel's camera samples that meet the body, one in this many takes the coma's light
/// (weighted up to stand for the rest).
const COMA_BODY_THINNING: u32 = 4;

/// The coma under each Sun of a frame, with the lines from its camera: one entry for a still
/// camera, else one per motion slice (the samples' slice indices).
pub(super) struct FrameComa<'a> {
    lights: Vec<(ComaLight<'a>, LineOrigin)>,
}

impl<'a> FrameComa<'a> {
    /// `grid`: the frame's shadow grid towards `view.sun` (only for a still camera).
    pub(super) fn new(
        scene: &'a Scene,
        coma: &'a Coma,
        view: &'a FrameView,
        caster: &RayCaster,
        motion: &'a [(RayCaster, SunDisk)],
        grid: Option<&'a SunGrid>,
    ) -> Self {
        let set_up = |c: &RayCaster, sun: &'a SunDisk| {
            let mut light = ComaLight::new(scene, coma, sun);
            if motion.is_empty() {
                light = light.with_grid(grid);
            }
            let origin = light.origin(c.cam_body_km);
            (light, origin)
        };
        let lights = if motion.is_empty() {
            vec![set_up(caster, &view.sun)]
        } else {
            motion.iter().map(|(c, sun)| set_up(c, sun)).collect()
        };
        FrameComa { lights }
    }

    /// The coma under the Sun of motion slice `slice` (0 for a still camera), and its camera's lines.
    #[inline]
    pub(super) fn slice(&self, slice: usize) -> &(ComaLight<'a>, LineOrigin) {
        &self.lights[slice]
    }
}

/// What a pixel's coma light is computed from.
pub(super) struct ComaPixel<'a> {
    pub(super) scene: &'a Scene,
    pub(super) coma: &'a Coma,
    pub(super) frame: &'a FrameComa<'a>,
    pub(super) view: &'a FrameView,
    pub(super) caster: &'a RayCaster,
    pub(super) motion: &'a [(RayCaster, SunDisk)],
    pub(super) settings: &'a RenderSettings,
    pub(super) stream: Stream,
    /// What the pixel's camera rays share (its candidates are in the scratch's `camera` list).
    pub(super) block: CameraBlock,
}

impl ComaPixel<'_> {
    /// Adds the coma's light along the camera samples of pixel (x, y) (sky too: each ray is
    /// followed from the camera to its hit in `scratch.hits`, or to infinity) to `result`'s
    /// radiance, and fills its coma truth. The samples take the body pass's positions and
    /// instants (the same sampler pairs), so the two light the same rays.
    ///
    /// Two savings, both measured on 67P (docs/coma.md, "Cost"): where the dust's light is
    /// smooth over the pixel (see [`Self::takes_grid`]) it is taken at the 2 x 2 midpoint grid;
    /// and of the samples that meet the body only one in [`COMA_BODY_THINNING`] (by index, so
    /// a random subset: the sampler permutes its points per pixel) takes the coma, weighted up
    /// to stand for the others. The dust in front of the nucleus is a few per cent of its
    /// light, so its extra noise is small beside the surface's own; the estimate stays exact in
    /// expectation.
    pub(super) fn add(
        &self,
        with_truth: bool,
        x: u32,
        y: u32,
        result: &mut PixelResult,
        rays: &mut u64,
        scratch: &mut PixelScratch,
    ) {
        let (scene, view, settings) = (self.scene, self.view, self.settings);
        let (xf, yf) = (x as f64, y as f64);
        let any_hit = scratch.hits.iter().any(|h| h.is_some());
        let jets = !self.coma.jets.is_empty();
        let grid = settings.spp >= 4 && !any_hit && !jets && self.takes_grid(xf, yf);
        let lines = !grid && !any_hit && !jets && self.motion.is_empty() && settings.spp % COMA_LINES == 0;
        let spp = if grid { 4 } else { settings.spp };
        let (if_sum, radiance_sum) =
            if lines { self.shared_lines(x, y, rays, scratch) } else { self.samples(grid, x, y, rays, scratch) };
        let f_over_pi = irradiance(&view.sun) / std::f64::consts::PI;
        let nucleus_if = result.radiance as f64 / f_over_pi;
        result.radiance = (result.radiance as f64 + radiance_sum / spp as f64) as f32;
        // The centre ray's optical depth, to its truth hit (traced here when the pass has no truth).
        let d = self.caster.direction(xf, yf);
        let t_end = if with_truth {
            if result.depth_km.is_finite() { result.depth_km as f64 } else { f64::INFINITY }
        } else {
            self.caster
                .ray(xf, yf)
                .and_then(|ray| {
                    *rays += 1;
                    scene.intersect(ray.origin, ray.dir, 0.0, f32::INFINITY).map(|(t, _)| ray.t0 + t as f64)
                })
                .unwrap_or(f64::INFINITY)
        };
        let tau = self.coma.optical_depth(self.caster.cam_body_km, d, 0.0, t_end);
        result.coma = [(if_sum / spp as f64) as f32, tau as f32, nucleus_if as f32];
        if jets {
            let sun = view.sun.dir.as_dvec3();
            result.jet =
                coma_light::strongest_jet(self.coma, sun, self.caster.cam_body_km, d, t_end, &mut scratch.jets);
        }
    }

    /// The sums over the pixel's camera samples of the coma's I/F and radiance, each sample's
    /// own estimate (at the 2 x 2 grid's midpoints when `grid`; of the samples that meet the
    /// body one in [`COMA_BODY_THINNING`]).
    fn samples(&self, grid: bool, x: u32, y: u32, rays: &mut u64, scratch: &mut PixelScratch) -> (f64, f64) {
        let (scene, view, settings) = (self.scene, self.view, self.settings);
        let sampler = PixelSampler::new(settings.seed, self.stream as u64, view.frame, x, y, settings.spp);
        let (xf, yf) = (x as f64, y as f64);
        let jets = !self.coma.jets.is_empty();
        let spp = if grid { 4 } else { settings.spp };
        // Samples that meet the body: those with index % thinning == 0 stand for all of them.
        let thinning = if grid { 1 } else { COMA_BODY_THINNING.min(spp) };
        let body_weight = spp as f64 / spp.div_ceil(thinning) as f64;
        let (mut if_sum, mut radiance_sum) = (0.0f64, 0.0f64);
        for s in 0..spp {
            let hit_t = if grid { None } else { scratch.hits.get(s as usize).and_then(|h| h.as_ref()).map(|h| h.3) };
            let weight = match hit_t {
                Some(_) if s % thinning != 0 => continue,
                Some(_) => body_weight,
                None => 1.0,
            };
            let (jx, jy) = if grid {
                (0.25 + 0.5 * (s % 2) as f32, 0.25 + 0.5 * (s / 2) as f32)
            } else {
                sampler.get_2d(s, integrator::PIXEL_PAIR)
            };
            let slice = if self.motion.is_empty() {
                0
            } else {
                let n = self.motion.len();
                ((sampler.get_1d(s, TIME_PAIR) * n as f32) as usize).min(n - 1)
            };
            let c = self.motion.get(slice).map_or(self.caster, |m| &m.0);
            let (light, origin) = self.frame.slice(slice);
            let (u_px, v_px) = (xf + jx as f64 - 0.5, yf + jy as f64 - 0.5);
            let d = c.direction(u_px, v_px);
            // A grid ray was not traced by the body pass: it ends where it meets the body.
            let t_end = match hit_t {
                Some(t) => t,
                None if grid => c
                    .ray(u_px, v_px)
                    .and_then(|ray| {
                        *rays += 1;
                        scene.intersect(ray.origin, ray.dir, 0.0, f32::INFINITY).map(|(t, _)| ray.t0 + t as f64)
                    })
                    .unwrap_or(f64::INFINITY),
                None => f64::INFINITY,
            };
            let (u, _) = sampler.get_2d(s, COMA_PAIR);
            let (u1, u2) = sampler.get_2d(s, COMA_SUN_PAIR);
            let sample = ComaSample { u, u1, u2 };
            let mut i_f = light.ray_if(origin, d, t_end, sample, rays);
            if jets {
                let (u, _) = sampler.get_2d(s, JET_PAIR);
                let (u1, u2) = sampler.get_2d(s, JET_SUN_PAIR);
                let sample = ComaSample { u, u1, u2 };
                i_f += light.jets_ray_if(origin, d, t_end, sample, rays, &mut scratch.jets);
            }
            let i_f = weight * i_f;
            if_sum += i_f;
            radiance_sum += i_f * irradiance(light.sun()) / std::f64::consts::PI;
        }
        (if_sum, radiance_sum)
    }

    /// The sums of [`Self::samples`] for a sky pixel (no camera sample met the body) of a still
    /// camera, from [`COMA_LINES`] lines through it (stratified over the pixel, each traced to
    /// the body in case it meets it) that share their set-up (the cut at the shadow's region,
    /// four atans): each takes spp / [`COMA_LINES`] estimates of its pieces, at points
    /// stratified jointly over the lines ([`coma_light::ComaLine::stratified_sum`]). The
    /// closed-form light without shadow or extinction ([`coma_light::ComaLine::unshadowed`]) is a
    /// control variate: taken out at the lines, put back at the samples' own directions, so
    /// the light's fall over the pixel is sampled as finely as before. Exact in expectation.
    fn shared_lines(&self, x: u32, y: u32, rays: &mut u64, scratch: &mut PixelScratch) -> (f64, f64) {
        let (scene, view, settings) = (self.scene, self.view, self.settings);
        let sampler = PixelSampler::new(settings.seed, self.stream as u64, view.frame, x, y, settings.spp);
        let placer = PixelSampler::new(settings.seed, self.stream as u64, view.frame, x, y, COMA_LINES);
        let (light, origin) = self.frame.slice(0);
        let per_line = settings.spp / COMA_LINES;
        let f_over_pi = irradiance(light.sun()) / std::f64::consts::PI;
        let (mut if_sum, mut radiance_sum) = (0.0f64, 0.0f64);
        // The control variate: the 1/r^2 integral of the whole line to its end, times the I/F
        // per unit of it at the pixel centre's phase angle (one function of the line for both
        // sides; its mean over the pixel's sample directions less its mean over the lines is
        // zero in expectation).
        // Only within COMA_VARIATE_FOOTPRINTS of the body centre, where the 1/rho fall curves
        // enough over a pixel for 4 lines to miss it (elsewhere the factor is 0: no variate).
        let centre = self.caster.direction(x as f64, y as f64);
        let c = origin.p();
        let footprint = 2.0 * self.caster.pixel_spread() * c.length();
        let near = c.dot(centre) < 0.0 && (c - centre * c.dot(centre)).length() < COMA_VARIATE_FOOTPRINTS * footprint;
        let per_integral = if near { light.if_per_integral(centre) } else { 0.0 };
        for j in 0..COMA_LINES {
            let (jx, jy) = placer.get_2d(j, COMA_LINE_PAIR);
            let (u_px, v_px) = (x as f64 + jx as f64 - 0.5, y as f64 + jy as f64 - 0.5);
            let d = self.caster.direction(u_px, v_px);
            // The body pass traced other lines: this one ends where it meets the body (tested
            // against the pixel's candidates, which hold every line through it).
            let t_end = if self.block.may_see_body {
                self.caster
                    .ray(u_px, v_px)
                    .and_then(|ray| {
                        *rays += 1;
                        let hit = scene.accel.intersect_in(&scratch.camera, ray.origin, ray.dir, 0.0, f32::INFINITY);
                        hit.map(|h| ray.t0 + h.t as f64)
                    })
                    .unwrap_or(f64::INFINITY)
            } else {
                f64::INFINITY
            };
            let line = light.line(origin, d, t_end);
            let draw = |k: u32| {
                let s = j * per_line + k;
                let ((u, _), (u1, u2)) = (sampler.get_2d(s, COMA_PAIR), sampler.get_2d(s, COMA_SUN_PAIR));
                ComaSample { u, u1, u2 }
            };
            let sum = line.stratified_sum(j, COMA_LINES, per_line, draw, rays);
            // The line stands for spp / COMA_LINES samples; its unshadowed light is taken out
            // again below at the samples' own directions.
            let i_f = line.if_of(sum) - per_line as f64 * per_integral * line.unshadowed();
            if_sum += i_f;
            radiance_sum += i_f * f_over_pi;
        }
        // The control variate at the body pass's sample directions (each missed the body).
        for s in 0..if near { settings.spp } else { 0 } {
            let (jx, jy) = sampler.get_2d(s, integrator::PIXEL_PAIR);
            let d = self.caster.direction(x as f64 + jx as f64 - 0.5, y as f64 + jy as f64 - 0.5);
            let l = coma::InverseSquareLine::new(origin.p(), d);
            let i_f = per_integral * l.segment(l.angle(0.0), l.angle(f64::INFINITY)).integral();
            if_sum += i_f;
            radiance_sum += i_f * f_over_pi;
        }
        (if_sum, radiance_sum)
    }

    /// Whether pixel (x, y)'s coma may be taken at the 2 x 2 midpoint grid (asked only when no
    /// camera sample of the pixel met the body): the camera stands still (each motion slice
    /// has its own lines), is not near the body, and the centre ray passes farther than
    /// [`COMA_GRID_FOOTPRINTS`] pixel footprints from the body centre (so the light's curvature
    /// over the pixel is small) and farther than the bounding radius plus a footprint from
    /// the axis of the nucleus's shadow, the half-line from the body centre away from the Sun
    /// (so no grid point can be shadowed: the sunlit dust's light is smooth).
    fn takes_grid(&self, x: f64, y: f64) -> bool {
        if !self.motion.is_empty() {
            return false;
        }
        let d = self.caster.direction(x, y);
        let c = self.caster.cam_body_km;
        let axis = -self.view.sun.dir.as_dvec3();
        let r = self.scene.bounding_radius_km as f64 * (1.0 + 1e-3);
        // A pixel's footprint at the body centre's distance, km (its spread bounds half of it).
        let footprint = 2.0 * self.caster.pixel_spread() * c.length();
        let from_centre = (c - d * c.dot(d)).length();
        if c.dot(d) < 0.0 && from_centre < COMA_GRID_FOOTPRINTS * footprint {
            return false;
        }
        if c.length() < r + COMA_GRID_FOOTPRINTS * footprint {
            return false; // the camera is near the body
        }
        let reach = r + footprint;
        // Closest points of the lines c + s d and t axis (both unit).
        let b = d.dot(axis);
        let denom = 1.0 - b * b;
        if denom < 1e-12 {
            return (c - d * c.dot(d)).length() >= reach; // parallel: the distance from the centre
        }
        let (cd, ca) = (c.dot(d), c.dot(axis));
        let s = (b * ca - cd) / denom;
        let t = (ca - b * cd) / denom;
        !(t >= -reach && ((c + d * s) - axis * t).length() < reach)
    }
}
