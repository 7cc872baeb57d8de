//! Truth for vision-based navigation, beyond the per-pixel maps the renderer writes: where
//! every catalogued feature and surface landmark is in each frame (`features`), and how every
//! pixel moves to the next frame (`flow`).
//!
//! Both are computed from the scene and the trajectory's poses, never from a rendered image,
//! so a frame's truth needs only its own row and its neighbours' poses: shards stay
//! independent and the files bit-identical. Lines of sight and shadow tests are rays against
//! the same geometry the image is traced from (body, boulders), in the body frame, km.

pub mod features;
pub mod flow;
pub mod landmarks;

use glam::{DVec3, Vec3A};
use serde::{Deserialize, Serialize};

use crate::accel::Hit;
use crate::camera::Intrinsics;
use crate::light::sun::SunDisk;
use crate::scene::{Scene, SurfacePoint};

/// The scenario's `truth` table: which vision-navigation truth a render writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TruthConfig {
    /// `features/NNNNNN.csv` per frame (craters, boulders, landmarks) and `landmarks.csv`
    /// once per folder.
    pub features: bool,
    /// Features under this apparent diameter (px, see [`features::apparent_diameter_px`]) are
    /// left out of `features/` (0: every one).
    pub feature_px_min: f64,
    /// Surface landmarks drawn uniformly over the body's area, seeded (0: none).
    pub landmarks: u32,
    /// `flow/NNNNNN.exr`: optical flow from each frame to the next trajectory row.
    pub flow: bool,
    /// `flow_back/NNNNNN.exr`: optical flow from each frame to the previous trajectory row.
    pub flow_back: bool,
    /// `albedo/NNNNNN.exr`: the photometric law's albedo parameter at each pixel centre's hit.
    pub albedo: bool,
    /// `nucleus/NNNNNN.exr`: the nucleus's own I/F at each pixel (the image without the coma's
    /// light; the nucleus as dimmed by the coma).
    pub nucleus_only: bool,
}

impl Default for TruthConfig {
    fn default() -> Self {
        TruthConfig {
            features: true,
            feature_px_min: 1.0,
            landmarks: 1000,
            flow: true,
            flow_back: false,
            albedo: false,
            nucleus_only: false,
        }
    }
}

impl TruthConfig {
    /// Range checks: the key and what was expected.
    pub fn check(&self) -> Result<(), (String, String)> {
        if !(self.feature_px_min >= 0.0 && self.feature_px_min.is_finite()) {
            return Err(("truth.feature_px_min".into(), format!("expected >= 0 px, got {}", self.feature_px_min)));
        }
        if self.landmarks > 1_000_000 {
            return Err(("truth.landmarks".into(), format!("expected 0 to 1000000, got {}", self.landmarks)));
        }
        Ok(())
    }
}

/// A straight line of sight from `from` to `to` (body frame, km), set up like a camera ray:
/// the f32 origin where it enters the body's bounding sphere (or `from` inside it), so the f32
/// tracer sees coordinates of the body's size from any range.
#[derive(Debug, Clone, Copy)]
pub struct Sight {
    pub origin: Vec3A,
    pub dir: Vec3A,
    /// Distance from the sphere entry (the origin) to `to`, km.
    pub length: f32,
}

impl Sight {
    pub fn new(scene: &Scene, from: DVec3, to: DVec3) -> Self {
        let span = to - from;
        let dist = span.length();
        let d = span / dist;
        let r = scene.bounding_radius_km as f64 * (1.0 + 1e-4) + 1e-9;
        let b = from.dot(d);
        let h2 = r * r - (from - d * b).length_squared();
        let t0 = if h2 > 0.0 { (-b - h2.sqrt()).max(0.0) } else { 0.0 }.min(dist);
        Sight { origin: (from + d * t0).as_vec3a(), dir: d.as_vec3a(), length: (dist - t0) as f32 }
    }

    /// Whether anything (body or boulder) lies on the line before `to`, short of it by `slack` km.
    pub fn blocked(&self, scene: &Scene, slack: f32) -> bool {
        self.length > slack && scene.occluded(self.origin, self.dir, 0.0, self.length - slack)
    }

    /// The first surface on the line up to `extra` km beyond `to`.
    pub fn first_hit(&self, scene: &Scene, extra: f32) -> Option<(Hit, SurfacePoint)> {
        scene.first_hit(self.origin, self.dir, 0.0, self.length + extra)
    }

    /// Body-frame point at `t` km from the origin.
    pub fn at(&self, t: f32) -> DVec3 {
        (self.origin + self.dir * t).as_dvec3()
    }
}

/// How far short of a surface point a line of sight may stop and still count as reaching it,
/// km: well above the f32 rounding of positions on the body (~1e-7 of its radius) and the
/// renderer's own ray offset, far below any relief a camera resolves.
pub fn surface_slack_km(scene: &Scene) -> f32 {
    4.0 * scene.ray_offset_km
}

/// `n` directions to the solar disk for lit fractions, evenly spread in solid angle (equal
/// steps of 1 - cos, golden-ratio turns): fixed, so the fractions are deterministic.
pub fn disk_directions(sun: &SunDisk, n: u32) -> Vec<glam::Vec3> {
    (0..n)
        .map(|i| {
            let u1 = (i as f32 + 0.5) / n as f32;
            let u2 = (i as f32 * 0.618_034).fract();
            sun.sample(u1, u2)
        })
        .collect()
}

/// Share of the solar disk (over `dirs`) seen from a surface point `p` with facet normal
/// `n_geom` (turned to the side the point is seen from): 0 when the facet faces away.
pub fn sunlit_share(scene: &Scene, p: glam::Vec3, n_geom: glam::Vec3, dirs: &[glam::Vec3]) -> f64 {
    let reach = 2.02 * scene.bounding_radius_km;
    let origin = Vec3A::from(p + n_geom * scene.ray_offset_km);
    let lit =
        dirs.iter().filter(|d| n_geom.dot(**d) > 0.0 && !scene.occluded(origin, Vec3A::from(**d), 0.0, reach)).count();
    lit as f64 / dirs.len().max(1) as f64
}

/// Whether a projected point (px) lies on the detector, and the projection really is of that
/// direction (a strong lens model can fold points far outside the field back into the image).
pub fn on_detector(k: &Intrinsics, p_cam: DVec3, uv: (f64, f64)) -> bool {
    let (u, v) = uv;
    let inside = u >= -0.5 && v >= -0.5 && u < k.width as f64 - 0.5 && v < k.height as f64 - 0.5;
    inside && (!k.distorts() || k.ray_cam(u, v).normalize().angle_between(p_cam.normalize()) < 1e-6)
}
