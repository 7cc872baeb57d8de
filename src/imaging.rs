//! From a rendered film to the image the camera records: the sky behind the body, the optics
//! (PSF, chromatic aberration, glare, vignetting), the stars as point sources through those
//! optics, and the detector (ideal, or a CCD/CMOS with noise).
//!
//! Everything before the detector is radiance (W m^-2 sr^-1, the pixel mean), so a user can
//! reason about exposure with one scale for the body and the stars.
//!
//! Motion blur: the renderer moves the body through the exposure's instants; here the sky moves
//! with the camera's attitude over the same exposure. A star's image is integrated along its
//! path (the attitude at any instant is the slerp between the view's motion slices, the
//! geodesic the trajectory's own slerp follows; the half slices before the first and after the
//! last are extrapolated along it), laid down in sub-steps fine enough for the PSF
//! ([`Optics::streak_step_px`]), each carrying its share of the exposure, so a streak holds the
//! static star's energy. A star is hidden during the slices in which the body (at that slice's
//! pose) is in front of it. The noise sky is averaged over the attitudes the same way, behind
//! the body's mid-exposure outline.

use glam::{DQuat, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::camera::Intrinsics;
use crate::detector::Detector;
use crate::error::{Error, Result};
use crate::light::stars::{self, StarImage};
use crate::optics::Optics;
use crate::render::camera_rays::RayCaster;
use crate::render::{Film, FrameView};
use crate::scenario::{Scenario, StarsConfig};
use crate::scene::Scene;
use crate::sensor::Exposure;

/// How the exposure of the sequence was set (chosen by `exposure`, applied by
/// [`Imaging::expose`], recorded in the manifest).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExposureInfo {
    pub mode: String,
    /// `ideal`, `ccd` or `cmos` (sensor.model).
    pub detector: String,
    /// Camera models: the exposure time of every frame (a row's `exposure_s` overrides it), s.
    pub exposure_s: Option<f64>,
    /// Radiance at the largest DN, W m^-2 sr^-1.
    pub full_scale_radiance_w_m2_sr: f64,
    pub bit_depth: u8,
    pub max_dn: u32,
    /// Auto mode: the radiance put at `exposure.fill` of the range, W m^-2 sr^-1: the
    /// brightest body radiance in the preview or, with no lit body in any previewed frame, the
    /// brightest star's peak pixel through the optics.
    pub preview_peak_radiance_w_m2_sr: Option<f64>,
    /// Auto mode: what the exposure was set for, `body` or `stars`.
    pub exposed_for: Option<String>,
    /// Auto mode: frame ids previewed, preview size (px) and samples.
    pub preview_frames: Vec<u64>,
    pub preview_width: Option<u32>,
    pub preview_height: Option<u32>,
    pub preview_spp: Option<u32>,
}

/// Margin around the image within which stars are drawn (their PSF's wings reach in), px.
const STAR_MARGIN_PX: f64 = 8.0;
/// Most sub-steps a star's streak is laid down in (a longer streak gets coarser steps).
const MAX_STREAK_STEPS: usize = 1 << 16;
/// The noise sky is averaged over the exposure at this spacing of its motion (px), with at
/// least one instant per motion slice and at most `MAX_SKY_INSTANTS`.
const SKY_STEP_PX: f64 = 0.125;
const MAX_SKY_INSTANTS: usize = 256;

/// The optics and detector of a sequence (built once: kernels, FFT plans, fixed patterns).
pub struct Imaging {
    pub optics: Optics,
    /// None: the ideal detector (linear DN from the full-scale radiance).
    pub detector: Option<Detector>,
    stars: StarsConfig,
    solar_1au_w_m2: f64,
    seed: u64,
}

impl Imaging {
    pub fn new(s: &Scenario, k: &Intrinsics) -> Result<Self> {
        let optics = Optics::new(&s.optics, k.width, k.height, k.fx, k.fy, k.cx, k.cy)
            .map_err(|m| Error::input("scenario", format!("optics: {m}")))?;
        let detector = if s.sensor.model == "ideal" {
            None
        } else {
            let k_pinhole = k.pinhole();
            let (f_mm, pitch_um) = s.camera.focal_and_pitch(&k_pinhole);
            Some(
                Detector::new(&s.sensor, k.width, k.height, f_mm, pitch_um)
                    .map_err(|(key, m)| Error::input_at("scenario", key, m))?,
            )
        };
        Ok(Imaging {
            optics,
            detector,
            stars: s.stars.clone(),
            solar_1au_w_m2: s.sun.irradiance_1au_w_m2,
            seed: s.seed,
        })
    }

    /// The radiance reaching the detector for a rendered frame, and the stars drawn into it
    /// (those not hidden by the body or a boulder for the whole exposure).
    /// `full_scale_radiance` is the sequence's exposure (W m^-2 sr^-1; glare's threshold).
    pub fn radiance(
        &self,
        scene: &Scene,
        view: &FrameView,
        film: &Film,
        full_scale_radiance: f64,
    ) -> (Vec<f32>, Vec<StarImage>) {
        let path = AttitudePath::of(view);
        let mut radiance = film.radiance.clone();
        if self.stars.enabled && self.stars.sky == "noise" {
            self.add_noise_sky(view, &path, &film.mask, &mut radiance);
        }
        let mut out = self.optics.apply(&radiance, full_scale_radiance);
        let mut drawn = Vec::new();
        if self.stars.enabled && self.stars.sky == "catalog" {
            let k = &view.intrinsics;
            let extent = path.extent_px(k);
            for mut s in stars::in_view(
                k,
                view.pose.cam_from_w,
                self.stars.magnitude_limit as f32,
                STAR_MARGIN_PX + extent,
                self.solar_1au_w_m2,
            ) {
                // Irradiance over one pixel's solid angle (1 / (fx fy) sr) is the radiance it adds.
                let power = (s.irradiance_w_m2 * k.fx * k.fy) as f32;
                if self.draw_star(scene, view, &path, &mut s, power, &mut out) {
                    drawn.push(s);
                }
            }
        }
        (out, drawn)
    }

    /// Draws one star along its path over the exposure; false when it is hidden throughout or
    /// its path never comes near the image. Sets its start and end positions.
    fn draw_star(
        &self,
        scene: &Scene,
        view: &FrameView,
        path: &AttitudePath,
        s: &mut StarImage,
        power: f32,
        out: &mut [f32],
    ) -> bool {
        let k = &view.intrinsics;
        let hidden_from = |caster: &RayCaster, (u, v): (f64, f64)| {
            caster.ray(u, v).is_some_and(|r| scene.occluded(r.origin, r.dir, 0.0, f32::INFINITY))
        };
        if path.is_static() {
            if hidden_from(&RayCaster::new(scene, view), (s.u, s.v)) {
                return false;
            }
            self.optics.point_source(s.u, s.v, power, out);
            return true;
        }
        let at = |tau: f64| k.project(path.at(tau) * s.dir);
        let (start, end) = (at(0.0), at(1.0));
        let nan = (f64::NAN, f64::NAN);
        (s.uv_start, s.uv_end) = (start.unwrap_or(nan), end.unwrap_or(nan));
        // The path at every half slice: its length and whether it comes near the image.
        let n = path.slices();
        let marks: Vec<Option<(f64, f64)>> = (0..=2 * n).map(|j| at(j as f64 / (2 * n) as f64)).collect();
        let (lo, hi_u, hi_v) =
            (-0.5 - STAR_MARGIN_PX, k.width as f64 - 0.5 + STAR_MARGIN_PX, k.height as f64 - 0.5 + STAR_MARGIN_PX);
        let near = marks.iter().flatten().any(|&(u, v)| (lo..=hi_u).contains(&u) && (lo..=hi_v).contains(&v));
        if !near {
            return false;
        }
        let length: f64 =
            marks.windows(2).map(|m| m[0].zip(m[1]).map_or(0.0, |(a, b)| (b.0 - a.0).hypot(b.1 - a.1))).sum();
        // Hidden or not, slice by slice, from the body's pose at that slice.
        let visible: Vec<bool> = view
            .motion
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let caster = RayCaster::for_pose(scene, k, &m.pose);
                at((i as f64 + 0.5) / n as f64).is_some_and(|uv| !hidden_from(&caster, uv))
            })
            .collect();
        if !visible.iter().any(|&v| v) {
            return false;
        }
        let steps = ((length / self.optics.streak_step_px()).ceil() as usize).clamp(2 * n, MAX_STREAK_STEPS);
        let share = power / steps as f32;
        for i in 0..steps {
            let tau = (i as f64 + 0.5) / steps as f64;
            if !visible[((tau * n as f64) as usize).min(n - 1)] {
                continue;
            }
            if let Some((u, v)) = at(tau) {
                self.optics.point_source(u, v, share, out);
            }
        }
        true
    }

    /// The noise sky behind the body's (mid-exposure) outline, averaged over the exposure.
    fn add_noise_sky(&self, view: &FrameView, path: &AttitudePath, mask: &[u8], radiance: &mut [f32]) {
        let k = &view.intrinsics;
        let cell = self.stars.noise_cell_deg.to_radians();
        let instants = if path.is_static() {
            1
        } else {
            ((path.extent_px(k) / SKY_STEP_PX).ceil() as usize).clamp(path.slices(), MAX_SKY_INSTANTS)
        };
        let w_from_cam: Vec<DQuat> =
            (0..instants).map(|i| path.at((i as f64 + 0.5) / instants as f64).inverse()).collect();
        let st = &self.stars;
        radiance.par_chunks_mut(k.width as usize).enumerate().for_each(|(y, row)| {
            for (x, l) in row.iter_mut().enumerate() {
                if mask[y * k.width as usize + x] != 0 {
                    continue;
                }
                let ray = k.ray_cam(x as f64, y as f64).normalize();
                let sum: f64 = w_from_cam
                    .iter()
                    .map(|q| stars::noise_sky(*q * ray, cell, st.noise_density, st.noise_radiance, self.seed))
                    .sum();
                *l += (sum / instants as f64) as f32;
            }
        });
    }

    /// For automatic exposure: the brightest pixel the stars in view would make through the
    /// optics (the sky's peak radiance for the noise sky), W m^-2 sr^-1, at the view's
    /// mid-exposure attitude (no streaks); 0 when stars are off or none is in view and visible.
    pub fn star_peak_radiance(&self, scene: &Scene, view: &FrameView) -> f64 {
        if !self.stars.enabled {
            return 0.0;
        }
        if self.stars.sky == "noise" {
            return self.stars.noise_radiance;
        }
        let k = &view.intrinsics;
        let caster = RayCaster::new(scene, view);
        let mut peak = 0.0f64;
        let seen = stars::in_view(k, view.pose.cam_from_w, self.stars.magnitude_limit as f32, 0.0, self.solar_1au_w_m2);
        // Brightest first: once a star's whole power is below the peak found, none can beat it.
        for s in seen {
            let power = s.irradiance_w_m2 * k.fx * k.fy;
            if power <= peak {
                break;
            }
            let hidden = caster.ray(s.u, s.v).is_some_and(|r| scene.occluded(r.origin, r.dir, 0.0, f32::INFINITY));
            if !hidden {
                peak = peak.max(self.optics.point_peak(s.u, s.v, power));
            }
        }
        peak
    }

    /// Digital numbers of the frame: `exposure_s` is the row's own exposure time, if it has one.
    pub fn expose(&self, radiance: &[f32], exposure: &ExposureInfo, exposure_s: Option<f64>, frame: u64) -> Vec<u16> {
        match &self.detector {
            None => {
                Exposure { full_scale_radiance: exposure.full_scale_radiance_w_m2_sr, bit_depth: exposure.bit_depth }
                    .quantise(radiance)
            }
            Some(d) => {
                let t = exposure_s.or(exposure.exposure_s).unwrap_or(d.config().exposure_s);
                d.expose(radiance, t, self.seed, frame)
            }
        }
    }
}

/// The camera attitude over one exposure (`cam_from_w` at the view's motion slices, which sit
/// at the middles of equal parts of the exposure), at any fraction tau in [0, 1] of it.
struct AttitudePath {
    /// Empty: the camera holds still at `mid`.
    slices: Vec<DQuat>,
    mid: DQuat,
}

impl AttitudePath {
    fn of(view: &FrameView) -> Self {
        AttitudePath { slices: view.motion.iter().map(|m| m.pose.cam_from_w).collect(), mid: view.pose.cam_from_w }
    }

    /// No motion to draw: no slices, or one (everything then happens at that instant).
    fn is_static(&self) -> bool {
        self.slices.len() < 2
    }

    fn slices(&self) -> usize {
        self.slices.len()
    }

    /// `cam_from_w` at fraction tau of the exposure.
    fn at(&self, tau: f64) -> DQuat {
        let n = self.slices.len();
        if n < 2 {
            return self.slices.first().copied().unwrap_or(self.mid);
        }
        // Slice i sits at tau = (i + 1/2) / n; before the first and after the last the
        // neighbouring segment's geodesic goes on.
        let x = tau * n as f64 - 0.5;
        let i = (x.floor() as i64).clamp(0, n as i64 - 2) as usize;
        geodesic(self.slices[i], self.slices[i + 1], x - i as f64)
    }

    /// Largest image motion over the exposure from the mid attitude, px (at the image centre,
    /// doubled for the field's edge): how far outside the image a star may start and end.
    fn extent_px(&self, k: &Intrinsics) -> f64 {
        if self.is_static() {
            return 0.0;
        }
        let angle = |q: DQuat| (q * self.mid.inverse()).normalize().w.abs().min(1.0).acos() * 2.0;
        let widest = (0..=8).map(|j| angle(self.at(j as f64 / 8.0))).fold(0.0, f64::max);
        2.0 * widest * k.fx.max(k.fy)
    }
}

/// The rotation a fraction s of the way from `a` to `b` along the shorter great circle (s
/// outside [0, 1] goes on along it): (b a^-1)^s a.
fn geodesic(a: DQuat, b: DQuat, s: f64) -> DQuat {
    let mut d = (b * a.inverse()).normalize();
    if d.w < 0.0 {
        d = -d;
    }
    let (axis, angle) = d.to_axis_angle();
    if angle.abs() < 1e-15 {
        return a;
    }
    (DQuat::from_axis_angle(axis, angle * s) * a).normalize()
}

/// stars/NNNNNN.csv: `hip, u, v, v_mag, irradiance_w_m2, dir_x, dir_y, dir_z, u_start,
/// v_start, u_end, v_end` of every star drawn (px through the lens, at mid-exposure and at
/// the exposure's start and end (the same without motion blur); W/m^2 at the camera; unit
/// direction in W = J2000).
pub fn stars_csv(stars: &[StarImage]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "hip",
        "u",
        "v",
        "v_mag",
        "irradiance_w_m2",
        "dir_x",
        "dir_y",
        "dir_z",
        "u_start",
        "v_start",
        "u_end",
        "v_end",
    ])
    .expect("memory");
    for s in stars {
        let mut r = vec![
            s.hip.to_string(),
            s.u.to_string(),
            s.v.to_string(),
            s.v_mag.to_string(),
            s.irradiance_w_m2.to_string(),
        ];
        r.extend(s.dir.to_array().iter().map(|x| x.to_string()));
        r.extend([s.uv_start.0, s.uv_start.1, s.uv_end.0, s.uv_end.1].iter().map(|x| x.to_string()));
        w.write_record(&r).expect("memory");
    }
    w.into_inner().expect("memory")
}

/// Unit direction (W) of image point (u, v) of a view: for checks and the noise sky.
pub fn direction_w(view: &FrameView, u: f64, v: f64) -> DVec3 {
    view.pose.cam_from_w.inverse() * view.intrinsics.ray_cam(u, v).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_geodesic_passes_through_its_ends_and_goes_on_at_a_constant_rate() {
        let a = DQuat::from_rotation_y(0.3) * DQuat::from_rotation_x(-0.2);
        let step = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.01);
        let b = step * a;
        assert!(geodesic(a, b, 0.0).abs_diff_eq(a, 1e-12) && geodesic(a, b, 1.0).abs_diff_eq(b, 1e-12));
        // Beyond the ends, the same rotation rate: s = -0.5 and 2.5.
        let expect = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.025) * a;
        assert!(geodesic(a, b, 2.5).abs_diff_eq(expect, 1e-12));
        let before = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), -0.005) * a;
        assert!(geodesic(a, b, -0.5).abs_diff_eq(before, 1e-12));
        // q and -q are the same rotation: the short way round.
        assert!(geodesic(a, -b, 0.5).abs_diff_eq(geodesic(a, b, 0.5), 1e-12));
    }
}
