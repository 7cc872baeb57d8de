//! One trajectory row rendered: its view (the pose and the Sun of the row, and the instants
//! of its exposure under motion blur), the image through optics and detector, and its truth
//! files (depth, normals, masks, shadow, albedo, limbs, stars, features, flow), with its frames.csv
//! cells. Poses as [`crate::geometry::frames::FramePose`] states them (body frame, km).

use super::Prepared;
use crate::error::Result;
use crate::imaging::ExposureInfo;
use crate::output::encode;
use crate::output::frames_csv::FrameRow;
use crate::render::{self, FrameView, MotionSlice, RenderSettings, Stream};
use crate::trajectory::motion;
use crate::truth::features::{self, FrameGeometry};
use crate::truth::flow;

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
        (film.depth_km, film.normal_cam, film.mask, film.shadow, film.albedo) =
            (truth.depth_km, truth.normal_cam, truth.mask, truth.shadow, truth.albedo);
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
    if p.scenario.truth.albedo {
        files.push((format!("albedo/{name}.exr"), encode::exr_y(&film.albedo, w, h)?));
    }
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
