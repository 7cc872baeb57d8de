//! From a rendered film to the image the camera records: the sky behind the body, the optics
//! (PSF, chromatic aberration, glare, vignetting), the stars as point sources through those
//! optics, and the detector (ideal, or a CCD/CMOS with noise).
//!
//! Everything before the detector is radiance (W m^-2 sr^-1, the pixel mean), so a user can
//! reason about exposure with one scale for the body and the stars.

use glam::DVec3;
use serde::Serialize;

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
#[derive(Debug, Clone, Serialize)]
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
    /// Auto mode: the brightest body radiance in the preview, W m^-2 sr^-1.
    pub preview_peak_radiance_w_m2_sr: Option<f64>,
    /// Auto mode: frame ids previewed, preview size (px) and samples.
    pub preview_frames: Vec<u64>,
    pub preview_width: Option<u32>,
    pub preview_height: Option<u32>,
    pub preview_spp: Option<u32>,
}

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
    /// (those not hidden by the body or a boulder).
    pub fn radiance(&self, scene: &Scene, view: &FrameView, film: &Film) -> (Vec<f32>, Vec<StarImage>) {
        let k = &view.intrinsics;
        let mut radiance = film.radiance.clone();
        if self.stars.enabled && self.stars.sky == "noise" {
            let cell = self.stars.noise_cell_deg.to_radians();
            for (i, l) in radiance.iter_mut().enumerate() {
                if film.mask[i] != 0 {
                    continue;
                }
                let (u, v) = ((i as u32 % k.width) as f64, (i as u32 / k.width) as f64);
                *l += stars::noise_sky(
                    direction_w(view, u, v),
                    cell,
                    self.stars.noise_density,
                    self.stars.noise_radiance,
                    self.seed,
                ) as f32;
            }
        }
        let mut out = self.optics.apply(&radiance);
        let mut drawn = Vec::new();
        if self.stars.enabled && self.stars.sky == "catalog" {
            let caster = RayCaster::new(scene, view);
            let margin = 8.0;
            for s in
                stars::in_view(k, view.pose.cam_from_w, self.stars.magnitude_limit as f32, margin, self.solar_1au_w_m2)
            {
                // Behind the body (or a boulder) a star is hidden.
                let hidden = caster.ray(s.u, s.v).is_some_and(|r| scene.occluded(r.origin, r.dir, 0.0, f32::INFINITY));
                if hidden {
                    continue;
                }
                // Irradiance over one pixel's solid angle (1 / (fx fy) sr) is the radiance it adds.
                let power = (s.irradiance_w_m2 * k.fx * k.fy) as f32;
                self.optics.point_source(s.u, s.v, power, &mut out);
                drawn.push(s);
            }
        }
        (out, drawn)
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

/// stars/NNNNNN.csv: `hip, u, v, v_mag, irradiance_w_m2, dir_x, dir_y, dir_z` of every star
/// drawn (px through the lens; W/m^2 at the camera; unit direction in W = J2000).
pub fn stars_csv(stars: &[StarImage]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["hip", "u", "v", "v_mag", "irradiance_w_m2", "dir_x", "dir_y", "dir_z"]).expect("memory");
    for s in stars {
        let mut r = vec![
            s.hip.to_string(),
            s.u.to_string(),
            s.v.to_string(),
            s.v_mag.to_string(),
            s.irradiance_w_m2.to_string(),
        ];
        r.extend(s.dir.to_array().iter().map(|x| x.to_string()));
        w.write_record(&r).expect("memory");
    }
    w.into_inner().expect("memory")
}

/// Unit direction (W) of image point (u, v) of a view: for checks and the noise sky.
pub fn direction_w(view: &FrameView, u: f64, v: f64) -> DVec3 {
    view.pose.cam_from_w.inverse() * view.intrinsics.ray_cam(u, v).normalize()
}
