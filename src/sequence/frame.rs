//! One trajectory row rendered: its view (the pose and the Sun of the row, and the instants
//! of its exposure under motion blur), the image through optics and detector, and its truth
//! files (depth, normals, masks, shadow, albedo, limbs, stars, features, flow), with its frames.csv
//! cells. Poses as [`crate::geometry::frames::FramePose`] states them (body frame, km).

use super::Prepared;
use crate::error::Result;
use crate::imaging::ExposureInfo;
use crate::output::encode;
use crate::output::frames_csv::{self, ComaCells, FrameRow};
use crate::render::{self, FrameView, MotionSlice, RenderSettings, Stream};
use crate::trajectory::{Trajectory, motion};
use crate::truth::features::{self, FrameGeometry};
use crate::truth::flow;

/// The camera and light of trajectory row `i`, with the instants of its exposure when motion
/// blur is on (the exposure: the row's `exposure_s`, else the auto-chosen or configured one).
pub fn view(p: &Prepared, i: usize) -> FrameView {
    view_with_exposure(p, &Rows::of(p), i, None)
}

/// The rows a frame is taken from: the run's trajectory, or another one (a Python caller's,
/// a render server's single pose), with the row times motion blur needs.
pub struct Rows<'a> {
    pub trajectory: &'a Trajectory,
    /// Row times (s), when motion blur needs them.
    pub times: Option<&'a [f64]>,
}

impl<'a> Rows<'a> {
    /// The run's own trajectory.
    pub fn of(p: &'a Prepared) -> Self {
        Rows { trajectory: &p.trajectory, times: p.times.as_deref() }
    }
}

fn view_with_exposure(p: &Prepared, rows: &Rows, i: usize, sequence_exposure_s: Option<f64>) -> FrameView {
    let row = &rows.trajectory.rows[i];
    let pose = row.pose();
    let mut view = FrameView {
        intrinsics: p.intrinsics,
        pose,
        sun: p.scenario.sun.disk(pose.sun_body_km),
        frame: row.frame,
        motion: Vec::new(),
    };
    if let Some(times) = rows.times {
        let m = &p.scenario.motion;
        let how =
            if m.interpolation == "linear" { motion::Interpolation::Linear } else { motion::Interpolation::Cubic };
        let t_exp = row.exposure_s.or(sequence_exposure_s).unwrap_or(p.scenario.sensor.exposure_s);
        let n = m.slices.max(1);
        view.motion = (0..n)
            .map(|k| {
                let t = times[i] + ((k as f64 + 0.5) / n as f64 - 0.5) * t_exp;
                let pose = motion::pose_at(rows.trajectory, times, t, how);
                MotionSlice { pose, sun: p.scenario.sun.disk(pose.sun_body_km) }
            })
            .collect();
    }
    view
}

/// A frame's files, relative path and bytes, the image last (it is renamed last).
type FrameFiles = Vec<(String, Vec<u8>)>;

/// Which of the truth beyond the per-pixel maps a frame computes (the per-pixel maps, depth,
/// normals, mask, shadow and albedo, come with every render).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TruthWanted {
    pub limbs: bool,
    /// Features and landmarks (only when the scenario's `truth.features` is on).
    pub features: bool,
    /// Flow to the next row and from the previous one (as the scenario's `truth.flow` and
    /// `truth.flow_back` ask).
    pub flow: bool,
}

impl TruthWanted {
    pub const ALL: TruthWanted = TruthWanted { limbs: true, features: true, flow: true };
}

/// One rendered frame in memory, row-major (pixel (u, v) at v * width + u): what the run's
/// writers encode into its files, and what the Python package and the render server hand out.
pub struct FrameData {
    /// The row's frame id.
    pub frame: u64,
    pub width: u32,
    pub height: u32,
    /// The image's DN (the PNG's values; 8-bit images hold 0..255).
    pub dn: Vec<u16>,
    pub bit_depth: u8,
    /// Radiance reaching the detector (after the sky, optics and stars), W m^-2 sr^-1.
    pub radiance: Vec<f32>,
    /// Camera centre to the surface along the pixel-centre ray, km; NaN: sky.
    pub depth_km: Vec<f32>,
    /// Unit shading normal, camera axes (OpenCV); zero for sky.
    pub normal_cam: Vec<[f32; 3]>,
    /// 0 sky, 1 body, 2 boulder.
    pub mask: Vec<u8>,
    /// 1 where the surface is not lit by the Sun's centre.
    pub shadow: Vec<u8>,
    /// Albedo at the pixel-centre hit (when the scenario's `truth.albedo` is on).
    pub albedo: Option<Vec<f32>>,
    /// With a coma: its own I/F over each pixel, and its optical depth along the pixel-centre
    /// ray ([`render::ComaFilm`]).
    pub coma: Option<(Vec<f32>, Vec<f32>)>,
    /// With jets: the strongest jet at each pixel centre, 1-based, 0 none ([`render::ComaFilm`]).
    pub jets: Option<Vec<u8>>,
    /// The nucleus's own I/F (when the scenario's `truth.nucleus_only` is on).
    pub nucleus_if: Option<Vec<f32>>,
    /// limbs/NNNNNN.csv's bytes (when asked for).
    pub limbs_csv: Option<Vec<u8>>,
    /// features/NNNNNN.csv's bytes (when asked for and `truth.features` is on).
    pub features_csv: Option<Vec<u8>>,
    /// stars/NNNNNN.csv's bytes (with the catalogue sky).
    pub stars_csv: Option<Vec<u8>>,
    /// Flow to the next row (camera axes px: du, dv, visible), when there is one.
    pub flow: Option<Vec<[f32; 3]>>,
    /// Flow to the previous row, when there is one.
    pub flow_back: Option<Vec<[f32; 3]>>,
    /// frames.csv's header and this frame's cells.
    pub header: Vec<String>,
    pub cells: Vec<String>,
    pub rays: u64,
}

impl FrameData {
    /// The frame's files as the run writes them, relative path and bytes, the image last.
    pub fn files(&self) -> Result<FrameFiles> {
        let (w, h) = (self.width, self.height);
        let name = format!("{:06}", self.frame);
        let mut files = Vec::new();
        if let Some(b) = &self.stars_csv {
            files.push((format!("stars/{name}.csv"), b.clone()));
        }
        if let Some(b) = &self.features_csv {
            files.push((format!("features/{name}.csv"), b.clone()));
        }
        for (folder, f) in [("flow", &self.flow), ("flow_back", &self.flow_back)] {
            if let Some(f) = f {
                files.push((format!("{folder}/{name}.exr"), encode::exr_rgb(f, w, h)?));
            }
        }
        if let Some(a) = &self.albedo {
            files.push((format!("albedo/{name}.exr"), encode::exr_y(a, w, h)?));
        }
        if let Some((i_f, tau)) = &self.coma {
            files.push((format!("coma/{name}.exr"), encode::exr_two(("Y", i_f), ("tau", tau), w, h)?));
        }
        if let Some(j) = &self.jets {
            files.push((format!("jets/{name}.png"), encode::png_u8(j, w, h)?));
        }
        if let Some(n) = &self.nucleus_if {
            files.push((format!("nucleus/{name}.exr"), encode::exr_y(n, w, h)?));
        }
        if let Some(b) = &self.limbs_csv {
            files.push((format!("limbs/{name}.csv"), b.clone()));
        }
        files.extend([
            (format!("depth/{name}.exr"), encode::exr_y(&self.depth_km, w, h)?),
            (format!("normals/{name}.exr"), encode::exr_rgb(&self.normal_cam, w, h)?),
            (format!("masks/{name}.png"), encode::png_u8(&self.mask, w, h)?),
            (format!("shadow/{name}.png"), encode::png_u8(&self.shadow, w, h)?),
            (format!("images/{name}.png"), encode::png_grey(&self.dn, w, h, self.bit_depth)?),
        ]);
        Ok(files)
    }
}

/// Renders one trajectory row into its files and its frames.csv cells; also returns the
/// number of rays traced.
pub fn render_row(
    p: &Prepared,
    i: usize,
    exposure: &ExposureInfo,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Vec<String>, FrameFiles, u64)> {
    let frame = render_frame_data(p, &Rows::of(p), i, exposure, TruthWanted::ALL, progress);
    let files = frame.files()?;
    Ok((frame.cells, files, frame.rays))
}

/// Renders row `i` of `rows` in memory: the image, its radiance and its truth (the one
/// frame function the run, the Python package and the render server share).
pub fn render_frame_data(
    p: &Prepared,
    rows: &Rows,
    i: usize,
    exposure: &ExposureInfo,
    wanted: TruthWanted,
    progress: &(dyn Fn(u64) + Sync),
) -> FrameData {
    let row = &rows.trajectory.rows[i];
    let view = view_with_exposure(p, rows, i, exposure.exposure_s);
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
    let name = format!("{:06}", row.frame);
    let t = &p.scenario.truth;
    let stars_csv =
        (p.scenario.stars.enabled && p.scenario.stars.sky == "catalog").then(|| crate::imaging::stars_csv(&stars));
    let features_csv = (wanted.features && t.features).then(|| {
        let g = FrameGeometry { scene: &p.scene, intrinsics: &p.intrinsics, pose: &view.pose, sun: &view.sun };
        let rows = features::frame_features(&g, &p.craters, &p.boulders, &p.landmarks, t.feature_px_min);
        features::features_csv(&rows)
    });
    let all = &rows.trajectory.rows;
    let next = (wanted.flow && t.flow && i + 1 < all.len()).then(|| i + 1);
    let prev = (wanted.flow && t.flow_back && i > 0).then(|| i - 1);
    let (mut flow, mut flow_back) = (None, None);
    if next.is_some() || prev.is_some() {
        let k = &p.intrinsics;
        let points = flow::surface_points(&p.scene, k, &view.pose);
        flow = next.map(|j| flow::flow_to(&p.scene, k, &points, &all[j].pose()));
        flow_back = prev.map(|j| flow::flow_to(&p.scene, k, &points, &all[j].pose()));
    }
    // The nucleus's own I/F: the film's body light (all of the film without a coma).
    let f_over_pi = sun.radiance as f64 * sun.solid_angle_sr as f64 / std::f64::consts::PI;
    let nucleus_if = t.nucleus_only.then(|| match &film.coma {
        Some(c) => c.nucleus_if.clone(),
        None => film.radiance.iter().map(|l| (*l as f64 / f_over_pi) as f32).collect(),
    });
    let coma_cells = film.coma.as_ref().map(|c| {
        let (mut coma, mut all) = (0.0f64, 0.0f64);
        for (i, m) in film.mask.iter().enumerate() {
            if *m != 0 {
                coma += c.if_y[i] as f64;
                all += c.if_y[i] as f64 + c.nucleus_if[i] as f64;
            }
        }
        ComaCells { afrho_m: p.scenario.coma.afrho_m, share_body: if all > 0.0 { coma / all } else { f64::NAN } }
    });
    let limbs_csv = wanted.limbs.then(|| render::limb::to_csv(&render::limb::outlines(&p.scene, &truth_view)));
    let cells = FrameRow {
        frame: row.frame,
        time: row.time.as_ref().map(|t| t.as_text()).unwrap_or_default(),
        image: format!("images/{name}.png"),
        pose: &pose,
        intrinsics: &p.intrinsics,
        bounding_radius_km: p.scene.bounding_radius_km as f64,
        solar_irradiance_w_m2: sun.irradiance_w_m2(),
        exposure_s: row.exposure_s.or(exposure.exposure_s),
        coma: coma_cells,
        extras: &row.extras,
    }
    .cells();
    FrameData {
        frame: row.frame,
        width: film.width,
        height: film.height,
        dn,
        bit_depth: exposure.bit_depth,
        radiance,
        depth_km: film.depth_km,
        normal_cam: film.normal_cam,
        mask: film.mask,
        shadow: film.shadow,
        albedo: t.albedo.then_some(film.albedo),
        jets: film.coma.as_mut().and_then(|c| c.jets.take()),
        coma: film.coma.map(|c| (c.if_y, c.tau)),
        nucleus_if,
        limbs_csv,
        features_csv,
        stars_csv,
        flow,
        flow_back,
        header: frames_csv::header(&rows.trajectory.extra_columns, p.scene.coma.is_some()),
        cells,
        rays: film.rays,
    }
}
