//! Camera rays of one frame in the body frame: set up in f64, started where they enter the
//! body's bounding sphere so the f32 tracer only sees coordinates of the body's size.

use glam::{DMat3, DVec3, Vec3A};

use super::FrameView;
use crate::accel::pixel_bins::PinholeView;
use crate::accel::region::PixelFrustum;
use crate::camera::Intrinsics;
use crate::geometry::frames::FramePose;
use crate::scene::Scene;

/// Camera rays of one frame, body frame.
pub struct RayCaster {
    pub k: Intrinsics,
    pub body_from_cam: DMat3,
    pub cam_from_body: DMat3,
    pub cam_body_km: DVec3,
    /// Bounding sphere radius, km, a hair larger than the body's.
    pub r_bound: f64,
}

/// A camera ray that reaches the bounding sphere: f32 origin on the sphere (or the camera when
/// it is inside), unit direction, and the f64 distance already travelled from the camera.
pub struct CameraRay {
    pub origin: Vec3A,
    pub dir: Vec3A,
    pub t0: f64,
}

impl RayCaster {
    pub fn new(scene: &Scene, view: &FrameView) -> Self {
        Self::for_pose(scene, &view.intrinsics, &view.pose)
    }

    /// The rays of camera `k` at `pose`.
    pub fn for_pose(scene: &Scene, k: &Intrinsics, pose: &FramePose) -> Self {
        let cam_from_body = DMat3::from_quat(pose.cam_from_body);
        RayCaster {
            k: *k,
            body_from_cam: cam_from_body.transpose(),
            cam_from_body,
            cam_body_km: pose.cam_body_km,
            r_bound: scene.bounding_radius_km as f64 * (1.0 + 1e-4) + 1e-9,
        }
    }

    /// Unit direction of the ray through image point (u, v), px, body frame (the one [`Self::ray`]
    /// follows, whether or not it reaches the bounding sphere).
    #[inline]
    pub fn direction(&self, u: f64, v: f64) -> DVec3 {
        (self.body_from_cam * self.k.ray_cam(u, v)).normalize()
    }

    /// The ray through image point (u, v), px; None when it misses the bounding sphere.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> Option<CameraRay> {
        let d = self.direction(u, v);
        let c = self.cam_body_km;
        // |c + t d|^2 = r^2, written for small discriminants relative to |c|^2.
        let b = c.dot(d);
        let closest = c - d * b;
        let h2 = self.r_bound * self.r_bound - closest.length_squared();
        if h2 <= 0.0 {
            return None;
        }
        let t_exit = -b + h2.sqrt();
        if t_exit <= 0.0 {
            return None;
        }
        let t0 = (-b - h2.sqrt()).max(0.0);
        Some(CameraRay { origin: (c + d * t0).as_vec3a(), dir: d.as_vec3a(), t0 })
    }

    /// Whether any ray through pixel (x, y) can reach the bounding sphere: the angle between
    /// the pixel's centre ray and the sphere's centre is at most the sphere's angular radius
    /// plus `spread`, the rays' angle about the centre ray ([`Self::pixel_spread`] for one pixel). A
    /// cheap exit for sky pixels.
    #[inline]
    pub fn pixel_may_see_body(&self, x: f64, y: f64, spread: f64) -> bool {
        let range = self.cam_body_km.length();
        if range <= self.r_bound {
            return true;
        }
        let d = (self.body_from_cam * self.k.ray_cam(x, y)).normalize();
        let to_centre = -self.cam_body_km / range;
        let angle = d.cross(to_centre).length().atan2(d.dot(to_centre));
        angle <= (self.r_bound / range).asin() + spread
    }

    /// The camera as a pinhole for binning ([`crate::accel::pixel_bins`]); None through a distorting
    /// lens, whose rays do not project straight edges to straight edges.
    pub fn pinhole(&self) -> Option<PinholeView> {
        (!self.k.distorts()).then_some(PinholeView {
            cam_body_km: self.cam_body_km,
            cam_from_body: self.cam_from_body,
            fx: self.k.fx,
            fy: self.k.fy,
            cx: self.k.cx,
            cy: self.k.cy,
            width: self.k.width,
            height: self.k.height,
        })
    }

    /// An upper bound on the angle between a pixel's centre ray and any ray through the pixel, rad.
    /// (A distorting lens changes the local scale: then the bound is doubled.)
    pub fn pixel_spread(&self) -> f64 {
        let lens = if self.k.distorts() { 2.0 } else { 1.0 };
        lens * 0.75 * (1.0 / self.k.fx + 1.0 / self.k.fy)
    }

    /// The frustum of the `side` x `side` pixels whose first (top-left) centre is (x, y), body
    /// frame. Through a distorting lens a pixel's edges are slightly curved rays; the corners are
    /// then taken a tenth of a pixel out, far beyond that curvature, so the frustum still holds
    /// every ray of the block.
    pub fn block_frustum(&self, x: f64, y: f64, side: u32, margin_km: f64) -> PixelFrustum {
        let corner = |u: f64, v: f64| self.body_from_cam * self.k.ray_cam(u, v);
        let h = if self.k.distorts() { 0.6 } else { 0.5 };
        let (x1, y1) = (x + (side - 1) as f64, y + (side - 1) as f64);
        let (cx, cy) = (0.5 * (x + x1), 0.5 * (y + y1));
        PixelFrustum::new(
            self.cam_body_km,
            [corner(x - h, y - h), corner(x1 + h, y - h), corner(x1 + h, y1 + h), corner(x - h, y1 + h)],
            corner(cx, cy),
            margin_km,
        )
    }
}
