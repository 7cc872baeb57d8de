//! The exposure of a sequence, fixed before any frame is rendered: one setting for every
//! frame, so brightness stays comparable across the sequence.
//!
//! `fixed`: the full-scale radiance as given (ideal detector) or the detector's exposure time
//! (`sensor.exposure_s`; a row's `exposure_s` overrides it for that frame). `auto`: up to
//! `exposure.preview_frames` frames spread over the whole trajectory (not only the selected
//! ones, so shards and reruns agree) are previewed, and the brightest body radiance seen lands
//! at `exposure.fill` of the range; a camera model gets the exposure time that does that.
//! When no previewed frame shows any lit body (a star field), the brightest star's peak pixel
//! through the optics (PSF, vignetting, lateral colour; at mid-exposure, no streak) lands there
//! instead: a navigation camera is exposed for the body when it is there and for the stars when
//! it is not. With neither, auto exposure has nothing to go by and the run is refused (exit 2)
//! with a message naming `exposure.mode = "fixed"`.

use glam::DVec3;

use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::imaging::{ExposureInfo, Imaging};
use crate::render::{self, FrameView, RenderSettings, Stream};
use crate::scenario::Scenario;
use crate::scene::Scene;
use crate::sensor;
use crate::trajectory::Trajectory;

/// What the exposure is chosen from: the whole sequence as the run set it up.
pub struct ExposureInputs<'a> {
    pub scenario: &'a Scenario,
    pub trajectory: &'a Trajectory,
    pub scene: &'a Scene,
    pub intrinsics: &'a Intrinsics,
    pub settings: &'a RenderSettings,
    pub imaging: &'a Imaging,
}

/// Preview camera for the exposure: a window centred on the body's projection, no finer than
/// the real detector (a small body keeps its real pixel footprint, so its peak pixel is what
/// the real image will show) and no coarser than `size` pixels across the body.
fn preview_intrinsics(k: &Intrinsics, radius_px: f64, centre: (f64, f64), size: u32) -> Intrinsics {
    let diameter = (2.2 * radius_px).max(1.0);
    let scale = (size as f64 / diameter).min(1.0);
    let side = ((diameter * scale).ceil() as u32 + 4).min(size.max(8));
    let half = (side as f64 - 1.0) / 2.0;
    let (mut sx, mut sy) = ((centre.0 - k.cx) * scale, (centre.1 - k.cy) * scale);
    if scale == 1.0 {
        // Keep the preview's pixels on the real pixel grid.
        sx = (centre.0 - half).round() + half - k.cx;
        sy = (centre.1 - half).round() + half - k.cy;
    }
    // A pinhole: the preview is about the body's radiance, and a window off the image centre
    // would carry the lens' distortion to the wrong place.
    Intrinsics {
        width: side,
        height: side,
        fx: k.fx * scale,
        fy: k.fy * scale,
        cx: half - sx,
        cy: half - sy,
        distortion: [0.0; 5],
    }
}

/// Fixes the exposure of the whole sequence (all rows, whatever is selected, so that shards
/// and `--frames` runs agree).
pub fn choose_exposure(p: &ExposureInputs) -> Result<ExposureInfo> {
    let e = &p.scenario.exposure;
    let bits = p.scenario.sensor.bit_depth;
    let max_dn = (1u32 << bits) - 1;
    let detector = p.imaging.detector.as_ref();
    if e.mode == "fixed" {
        // Ideal detector: the full scale as given. A camera model: its exposure time.
        let exposure_s = detector.map(|_| p.scenario.sensor.exposure_s);
        return Ok(ExposureInfo {
            mode: "fixed".into(),
            detector: p.scenario.sensor.model.clone(),
            full_scale_radiance_w_m2_sr: match (detector, exposure_s) {
                (Some(d), Some(t)) => d.full_scale_radiance(t),
                _ => e.full_scale_radiance,
            },
            exposure_s,
            bit_depth: bits,
            max_dn,
            preview_peak_radiance_w_m2_sr: None,
            exposed_for: None,
            preview_frames: vec![],
            preview_width: None,
            preview_height: None,
            preview_spp: None,
        });
    }
    let n = p.trajectory.rows.len();
    let count = e.preview_frames.min(n);
    let picks: Vec<usize> = if count <= 1 {
        vec![0]
    } else {
        let mut v: Vec<usize> =
            (0..count).map(|k| ((k * (n - 1)) as f64 / (count - 1) as f64).round() as usize).collect();
        v.dedup();
        v
    };
    let settings = RenderSettings { spp: e.preview_spp, ..*p.settings };
    let (mut peak, mut star_peak) = (0.0f64, 0.0f64);
    let mut size = (0, 0);
    let mut previewed = Vec::new();
    for &i in &picks {
        let row = &p.trajectory.rows[i];
        let pose = row.pose();
        let sun = p.scenario.sun.disk(pose.sun_body_km);
        let full = FrameView { intrinsics: *p.intrinsics, pose, sun, frame: row.frame, motion: Vec::new() };
        star_peak = star_peak.max(p.imaging.star_peak_radiance(p.scene, &full));
        previewed.push(row.frame);
        let Some(centre) = p.intrinsics.project(pose.to_cam(DVec3::ZERO)) else { continue };
        let radius_px = p.intrinsics.apparent_radius_px(p.scene.bounding_radius_km as f64, pose.range_km());
        let k = preview_intrinsics(p.intrinsics, radius_px, centre, e.preview_size);
        let view = FrameView { intrinsics: k, ..full };
        let film = render::render_frame(p.scene, &view, &settings, Stream::ExposurePreview, false, &|_| {});
        peak = film.radiance.iter().fold(peak, |m, &l| m.max(l as f64));
        size = (k.width, k.height);
    }
    let (basis, exposed_for) = if peak > 0.0 {
        (peak, "body")
    } else if star_peak > 0.0 {
        (star_peak, "stars")
    } else {
        let stars = if p.scenario.stars.enabled { "no star in view" } else { "stars.enabled = false" };
        return Err(Error::input_at(
            "scenario",
            "exposure.mode",
            format!(
                "auto exposure has nothing to expose for: no lit body in the {} previewed frame(s) and {stars}; set exposure.mode = \"fixed\" with {}",
                previewed.len(),
                if detector.is_some() { "sensor.exposure_s" } else { "exposure.full_scale_radiance (W m^-2 sr^-1)" }
            ),
        ));
    };
    let full_scale = sensor::auto_full_scale(basis, e.fill);
    // A camera model reaches that full scale by its exposure time.
    let exposure_s = detector.map(|d| d.exposure_for_full_scale(full_scale));
    Ok(ExposureInfo {
        mode: "auto".into(),
        detector: p.scenario.sensor.model.clone(),
        exposure_s,
        full_scale_radiance_w_m2_sr: full_scale,
        bit_depth: bits,
        max_dn,
        preview_peak_radiance_w_m2_sr: Some(basis),
        exposed_for: Some(exposed_for.into()),
        preview_frames: previewed,
        preview_width: (size.0 > 0).then_some(size.0),
        preview_height: (size.1 > 0).then_some(size.1),
        preview_spp: Some(e.preview_spp),
    })
}
