//! Dense optical flow truth: where the surface seen at each pixel centre of one frame appears
//! in another frame of the trajectory.
//!
//! The point is the first hit of the pixel-centre ray (the depth truth's point), body frame,
//! so the body's attitude between the two rows is already in the two poses. It is projected
//! through the other frame's camera (with the lens distortion: flow lives on the image's pixel
//! grid), and it counts as seen there when it lands on the detector, faces that camera, and the
//! line of sight from that camera reaches it with nothing in front: the depth comparison
//! against the other frame's geometry, done by a ray instead of a rendered depth map so that
//! the flow of frame k needs only the pose of frame k + 1, not its image.

use glam::DVec3;
use rayon::prelude::*;

use super::{Sight, on_detector, surface_slack_km};
use crate::camera::Intrinsics;
use crate::geometry::frames::FramePose;
use crate::render::camera_rays::RayCaster;
use crate::scene::Scene;

/// The surface point (body frame, km) and its facet normal under each pixel centre of a frame,
/// row-major; None where the pixel sees the sky.
pub fn surface_points(scene: &Scene, k: &Intrinsics, pose: &FramePose) -> Vec<Option<(DVec3, DVec3)>> {
    let caster = RayCaster::for_pose(scene, k, pose);
    (0..k.height)
        .into_par_iter()
        .flat_map_iter(|y| {
            let caster = &caster;
            (0..k.width).map(move |x| {
                let ray = caster.ray(x as f64, y as f64)?;
                let (t, sp) = scene.intersect(ray.origin, ray.dir, 0.0, f32::INFINITY)?;
                let p = ray.origin.as_dvec3() + ray.dir.as_dvec3() * t as f64;
                Some((p, sp.n_geom.as_dvec3()))
            })
        })
        .collect()
}

/// Flow of one frame, row-major per pixel centre: `[du, dv, valid]` (px, px, 1 or 0), du and
/// dv NaN where not valid; the layout of flow/NNNNNN.exr's R, G, B.
pub fn flow_to(scene: &Scene, k: &Intrinsics, points: &[Option<(DVec3, DVec3)>], to: &FramePose) -> Vec<[f32; 3]> {
    const INVALID: [f32; 3] = [f32::NAN, f32::NAN, 0.0];
    let slack = surface_slack_km(scene);
    let w = k.width as usize;
    points
        .par_iter()
        .enumerate()
        .map(|(i, hit)| {
            let Some((p, n)) = *hit else { return INVALID };
            let p_cam = to.to_cam(p);
            let Some((u, v)) = k.project(p_cam) else { return INVALID };
            if !on_detector(k, p_cam, (u, v)) || n.dot(to.cam_body_km - p) <= 0.0 {
                return INVALID;
            }
            if Sight::new(scene, to.cam_body_km, p).blocked(scene, slack) {
                return INVALID;
            }
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            [(u - x) as f32, (v - y) as f32, 1.0]
        })
        .collect()
}
