//! frames.csv: one row per finished frame, the pose and geometry a user scores against.
//! Floats in Rust's shortest round-trip form (pandas and numpy read them back exactly);
//! a value that does not exist (the centre behind the camera) is `nan`.

use glam::DVec3;

use crate::camera::Intrinsics;
use crate::geometry::frames::{FramePose, quat_to_wxyz};

/// The contract's columns, then ours, then the trajectory's `x_` columns.
pub const COLUMNS: &[&str] = &[
    "frame",
    "time",
    "image",
    "q_cam_body_w",
    "q_cam_body_x",
    "q_cam_body_y",
    "q_cam_body_z",
    "cam_body_x",
    "cam_body_y",
    "cam_body_z",
    "sun_cam_x",
    "sun_cam_y",
    "sun_cam_z",
    "phase_deg",
    "range_km",
    "com_u",
    "com_v",
    "apparent_radius_px",
    "sun_range_km",
    "solar_irradiance_w_m2",
    "exposure_s",
];

/// Columns written only when the scenario's coma is on, after [`COLUMNS`]: the coma's Afrho at
/// phase 0 (m) and the coma's share of the light of the body's pixels (mask != 0).
pub const COMA_COLUMNS: &[&str] = &["coma_afrho_m", "coma_share_body"];

pub fn header(extra_columns: &[String], coma: bool) -> Vec<String> {
    let coma_columns = if coma { COMA_COLUMNS } else { &[] };
    COLUMNS.iter().chain(coma_columns).map(|c| c.to_string()).chain(extra_columns.iter().cloned()).collect()
}

/// A frame's coma cells: Afrho at phase 0, m, and the coma's share of the summed I/F (coma
/// plus nucleus) over the body's pixels (nan when no pixel shows the body).
#[derive(Debug, Clone, Copy)]
pub struct ComaCells {
    pub afrho_m: f64,
    pub share_body: f64,
}

/// Everything frames.csv says about one frame.
pub struct FrameRow<'a> {
    pub frame: u64,
    pub time: String,
    pub image: String,
    pub pose: &'a FramePose,
    pub intrinsics: &'a Intrinsics,
    /// Radius of the sphere about the body centre that holds the body, km.
    pub bounding_radius_km: f64,
    pub solar_irradiance_w_m2: f64,
    pub exposure_s: Option<f64>,
    /// With the coma on.
    pub coma: Option<ComaCells>,
    pub extras: &'a [String],
}

fn num(x: f64) -> String {
    if x.is_nan() { "nan".into() } else { format!("{x}") }
}

impl FrameRow<'_> {
    /// The cells in [`header`] order.
    pub fn cells(&self) -> Vec<String> {
        let p = self.pose;
        let q = quat_to_wxyz(p.cam_from_body);
        let sun = p.sun_dir_cam();
        let centre_cam: DVec3 = p.to_cam(DVec3::ZERO);
        let (u, v) = self.intrinsics.project(centre_cam).unwrap_or((f64::NAN, f64::NAN));
        let radius_px = self.intrinsics.apparent_radius_px(self.bounding_radius_km, p.range_km());
        let mut cells = vec![self.frame.to_string(), self.time.clone(), self.image.clone()];
        cells.extend(q.iter().map(|&x| num(x)));
        cells.extend(p.cam_body_km.to_array().iter().map(|&x| num(x)));
        cells.extend(sun.to_array().iter().map(|&x| num(x)));
        cells.extend([
            num(p.phase_deg()),
            num(p.range_km()),
            num(u),
            num(v),
            num(radius_px),
            num(p.sun_range_km()),
            num(self.solar_irradiance_w_m2),
            self.exposure_s.map(num).unwrap_or_default(),
        ]);
        if let Some(c) = self.coma {
            cells.extend([num(c.afrho_m), num(c.share_body)]);
        }
        cells.extend(self.extras.iter().cloned());
        cells
    }
}

/// The whole table from rows of cells.
pub fn render(header: &[String], rows: impl Iterator<Item = Vec<String>>) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header).expect("writing to memory");
    for row in rows {
        w.write_record(&row).expect("writing to memory");
    }
    w.into_inner().expect("writing to memory")
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn a_row_has_every_column_and_the_centre_projects_where_k_says() {
        let pose =
            FramePose::from_w(DVec3::new(0.0, -10.0, 0.5), DVec3::new(1.5e8, 0.0, 0.0), None, Some(DQuat::IDENTITY));
        let k = Intrinsics::from_fov(64, 48, 30.0);
        let names = vec!["x_note".to_string()];
        let extras = vec!["7".to_string()];
        let row = FrameRow {
            frame: 3,
            time: "".into(),
            image: "images/000003.png".into(),
            pose: &pose,
            intrinsics: &k,
            bounding_radius_km: 1.0,
            solar_irradiance_w_m2: 1361.0,
            exposure_s: None,
            coma: None,
            extras: &extras,
        };
        let cells = row.cells();
        let head = header(&names, false);
        assert_eq!(cells.len(), head.len());
        let get = |c: &str| cells[head.iter().position(|h| h == c).unwrap()].clone();
        // Look-at: the centre lands on the principal point.
        assert!((get("com_u").parse::<f64>().unwrap() - 31.5).abs() < 1e-9);
        assert!((get("com_v").parse::<f64>().unwrap() - 23.5).abs() < 1e-9);
        assert_eq!(get("x_note"), "7");
        assert_eq!(get("exposure_s"), "");
        let bytes = render(&head, std::iter::once(cells));
        assert!(String::from_utf8(bytes).unwrap().starts_with("frame,time,image,q_cam_body_w"));
    }
}
