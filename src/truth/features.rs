//! features/NNNNNN.csv: every catalogued crater and boulder and every surface landmark of one
//! frame, with where it projects, how large it looks, how it is lit and seen, and whether the
//! camera sees it at all.
//!
//! - **Point** of a feature, the one projected to (u, v): a crater's catalogue centre (on the
//!   pre-crater surface, the centre of its rim circle), a boulder's prototype origin (the
//!   centre of its bounding box, `tx, ty, tz`), a landmark's position, each exactly as its
//!   catalogue file writes it (f32 values re-read as the decimal text says), through the
//!   camera model with its distortion (cv2.projectPoints of that point gives the same (u, v)).
//! - **Normal**: the crater's local up, the boulder's local up (the ground's), the landmark's
//!   surface normal. Incidence and emission are the angles between it and the directions from
//!   the point to the Sun and to the camera.
//! - **in_view**: in front of the camera and projected onto the detector.
//! - **visible** (in view, and not hidden): a crater when the line of sight to its centre first
//!   meets the surface inside its rim (within D/2 of its axis), a boulder when that line first
//!   meets the boulder itself, a landmark when nothing lies on the line before it and it faces
//!   the camera.
//! - **lit_fraction**: the share of the solar disk seen, averaged over points of the feature as
//!   seen from above along its normal: 24 points spread evenly over a crater's rim disk, 5 over
//!   the top of a boulder (within 0.3 of its size of the axis), the landmark point itself.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::landmarks::Landmark;
use super::{Sight, disk_directions, on_detector, sunlit_share, surface_slack_km};
use crate::accel::SurfaceId;
use crate::body::boulders::Boulder;
use crate::body::craters::Crater;
use crate::camera::Intrinsics;
use crate::geometry::frames::FramePose;
use crate::light::sun::SunDisk;
use crate::scene::Scene;

/// Which catalogue a row comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureKind {
    Crater,
    Boulder,
    Landmark,
}

impl FeatureKind {
    pub fn name(self) -> &'static str {
        match self {
            FeatureKind::Crater => "crater",
            FeatureKind::Boulder => "boulder",
            FeatureKind::Landmark => "landmark",
        }
    }
}

/// One row of features/NNNNNN.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureRow {
    /// The catalogue's id (craters.csv, boulders.csv, landmarks.csv), stable across frames.
    pub id: u32,
    pub kind: FeatureKind,
    /// Image position of the feature's point, px (NaN behind the camera).
    pub u: f64,
    pub v: f64,
    /// Apparent diameter, px ([`apparent_diameter_px`]).
    pub diameter_px: f64,
    /// Camera centre to the feature's point, km.
    pub range_km: f64,
    pub incidence_deg: f64,
    pub emission_deg: f64,
    pub in_view: bool,
    pub visible: bool,
    /// Share of the feature in sunlight, 0..1 (NaN when no point of it was found).
    pub lit_fraction: f64,
}

/// Apparent size of something `size_km` across at `range_km`, px: 2 f tan(asin(size / 2
/// range)) with f the mean focal length (what `apparent_radius_px` is for the whole body).
pub fn apparent_diameter_px(k: &Intrinsics, size_km: f64, range_km: f64) -> f64 {
    2.0 * k.apparent_radius_px(0.5 * size_km, range_km)
}

/// An f32 catalogue value as the catalogue's text gives it back (shortest round-trip digits).
fn as_written(x: f32) -> f64 {
    x.to_string().parse().expect("Rust prints floats it can parse")
}

fn written(v: Vec3) -> DVec3 {
    DVec3::new(as_written(v.x), as_written(v.y), as_written(v.z))
}

/// Disk directions per lit point: craters and boulders average over many points already.
const DISK_FEATURE: u32 = 4;
const DISK_LANDMARK: u32 = 8;

/// Points spread evenly over a unit disk (Vogel's sunflower): `n` offsets (x, y), |.| <= 1.
fn sunflower(n: u32) -> impl Iterator<Item = (f64, f64)> {
    (0..n).map(move |i| {
        let r = ((i as f64 + 0.5) / n as f64).sqrt();
        let a = i as f64 * 2.399_963_229_728_653; // golden angle
        (r * a.cos(), r * a.sin())
    })
}

/// Where a feature's lit fraction is sampled: `points` rays cast down `-normal` from
/// `height_km` above a disk of `radius_km` about `centre` (body frame, km), each at most
/// `reach_km` long.
struct Footprint {
    centre: DVec3,
    normal: DVec3,
    radius_km: f64,
    height_km: f64,
    reach_km: f64,
    points: u32,
}

/// The geometry one frame's features are seen with.
pub struct FrameGeometry<'a> {
    pub scene: &'a Scene,
    pub intrinsics: &'a Intrinsics,
    pub pose: &'a FramePose,
    pub sun: &'a SunDisk,
}

impl FrameGeometry<'_> {
    /// The columns every kind shares, for a point `p` with normal `n` and size `size_km`;
    /// None when it is smaller than `px_min`.
    fn base(&self, id: u32, kind: FeatureKind, p: DVec3, n: DVec3, size_km: f64, px_min: f64) -> Option<FeatureRow> {
        let cam = self.pose.cam_body_km;
        let range_km = (p - cam).length();
        let diameter_px = apparent_diameter_px(self.intrinsics, size_km, range_km);
        if diameter_px < px_min {
            return None;
        }
        let p_cam = self.pose.to_cam(p);
        let (u, v) = self.intrinsics.project(p_cam).unwrap_or((f64::NAN, f64::NAN));
        let in_view = p_cam.z > 0.0 && on_detector(self.intrinsics, p_cam, (u, v));
        let to_sun = self.pose.sun_body_km - p;
        Some(FeatureRow {
            id,
            kind,
            u,
            v,
            diameter_px,
            range_km,
            incidence_deg: n.angle_between(to_sun).to_degrees(),
            emission_deg: n.angle_between(cam - p).to_degrees(),
            in_view,
            visible: false,
            lit_fraction: f64::NAN,
        })
    }

    /// Mean sunlit share over the surface met by rays cast down a footprint's normal, keeping
    /// the hits `keep` accepts (NaN when none is kept).
    fn lit_from_above(&self, f: &Footprint, keep: impl Fn(SurfaceId) -> bool) -> f64 {
        let dirs = disk_directions(self.sun, DISK_FEATURE);
        let (t1, t2) = f.normal.any_orthonormal_pair();
        let down = (-f.normal).as_vec3a();
        let (mut sum, mut hits) = (0.0, 0usize);
        for (x, y) in sunflower(f.points) {
            let origin = f.centre + f.normal * f.height_km + (t1 * x + t2 * y) * f.radius_km;
            let Some((hit, sp)) = self.scene.first_hit(origin.as_vec3a(), down, 0.0, f.reach_km as f32) else {
                continue;
            };
            if keep(hit.surface) {
                sum += sunlit_share(self.scene, sp.p, sp.n_geom, &dirs);
                hits += 1;
            }
        }
        if hits == 0 { f64::NAN } else { sum / hits as f64 }
    }

    pub fn crater(&self, c: &Crater, px_min: f64) -> Option<FeatureRow> {
        let p = written(c.centre);
        let n = written(c.normal).normalize();
        let d = c.diameter_km as f64;
        let mut row = self.base(c.id, FeatureKind::Crater, p, n, d, px_min)?;
        let (depth, rim) = (c.depth_km as f64, c.rim_km as f64);
        if row.in_view && row.emission_deg < 90.0 {
            let sight = Sight::new(self.scene, self.pose.cam_body_km, p);
            row.visible = sight.first_hit(self.scene, (depth + rim + 0.5 * d) as f32).is_some_and(|(hit, _)| {
                let off = sight.at(hit.t) - p;
                (off - n * off.dot(n)).length() <= 0.5 * d
            });
        }
        let height_km = 0.5 * d + rim;
        let rim_disk = Footprint {
            centre: p,
            normal: n,
            radius_km: 0.5 * d,
            height_km,
            reach_km: height_km + depth + 0.5 * d,
            points: 24,
        };
        row.lit_fraction = self.lit_from_above(&rim_disk, |_| true);
        Some(row)
    }

    /// Boulder `index` of the scene's placements (its position in boulders.csv).
    pub fn boulder(&self, index: usize, b: &Boulder, px_min: f64) -> Option<FeatureRow> {
        let p = written(b.translation);
        let up = written(b.up).normalize();
        let size = b.size_km as f64;
        let mut row = self.base(b.id, FeatureKind::Boulder, p, up, size, px_min)?;
        let me = SurfaceId::Boulder(index as u32);
        if row.in_view {
            let sight = Sight::new(self.scene, self.pose.cam_body_km, p);
            row.visible = sight.first_hit(self.scene, 0.0).is_none_or(|(hit, _)| hit.surface == me);
        }
        let top = Footprint {
            centre: p,
            normal: up,
            radius_km: 0.3 * size,
            height_km: size,
            reach_km: 2.0 * size,
            points: 5,
        };
        row.lit_fraction = self.lit_from_above(&top, |s| s == me);
        Some(row)
    }

    pub fn landmark(&self, l: &Landmark, px_min: f64) -> Option<FeatureRow> {
        let mut row = self.base(l.id, FeatureKind::Landmark, l.position, l.normal, l.size_km, px_min)?;
        let cam = self.pose.cam_body_km;
        if row.in_view && l.normal.dot(cam - l.position) > 0.0 {
            let sight = Sight::new(self.scene, cam, l.position);
            row.visible = !sight.blocked(self.scene, surface_slack_km(self.scene));
        }
        let facet = self.scene.body.face_normal(l.face as usize);
        let facet = if facet.dot(l.normal.as_vec3()) < 0.0 { -facet } else { facet };
        let dirs = disk_directions(self.sun, DISK_LANDMARK);
        row.lit_fraction = sunlit_share(self.scene, l.position.as_vec3(), facet, &dirs);
        Some(row)
    }
}

/// Every feature of one frame at least `px_min` across: craters, boulders, landmarks, each
/// in catalogue order.
pub fn frame_features(
    g: &FrameGeometry,
    craters: &[Crater],
    boulders: &[Boulder],
    landmarks: &[Landmark],
    px_min: f64,
) -> Vec<FeatureRow> {
    let mut rows: Vec<FeatureRow> = craters.par_iter().filter_map(|c| g.crater(c, px_min)).collect();
    rows.extend(boulders.par_iter().enumerate().filter_map(|(i, b)| g.boulder(i, b, px_min)).collect::<Vec<_>>());
    rows.extend(landmarks.par_iter().filter_map(|l| g.landmark(l, px_min)).collect::<Vec<_>>());
    rows
}

/// The contract's columns, in its order.
pub const COLUMNS: [&str; 11] = [
    "id",
    "kind",
    "u",
    "v",
    "diameter_px",
    "range_km",
    "incidence_deg",
    "emission_deg",
    "in_view",
    "visible",
    "lit_fraction",
];

fn num(x: f64) -> String {
    if x.is_nan() { "nan".into() } else { format!("{x}") }
}

/// features/NNNNNN.csv: floats in Rust's shortest round-trip form, `nan` where undefined,
/// flags 0/1.
pub fn features_csv(rows: &[FeatureRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS).expect("memory");
    let flag = |b: bool| if b { "1" } else { "0" }.to_string();
    for r in rows {
        w.write_record([
            r.id.to_string(),
            r.kind.name().to_string(),
            num(r.u),
            num(r.v),
            num(r.diameter_px),
            num(r.range_km),
            num(r.incidence_deg),
            num(r.emission_deg),
            flag(r.in_view),
            flag(r.visible),
            num(r.lit_fraction),
        ])
        .expect("memory");
    }
    w.into_inner().expect("memory")
}
