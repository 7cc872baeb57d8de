//! The camera: intrinsics, lens distortion, pixel <-> ray, projection. OpenCV conventions
//! throughout: camera axes x right, y down, z along the boresight; pixel (u, v) = (column, row),
//! the centre of the top-left pixel is (0, 0), so pixel (i, j) covers [i - 0.5, i + 0.5] x
//! [j - 0.5, j + 0.5].
//!
//! Distortion is OpenCV's radial-tangential model (k1, k2, p1, p2, k3) applied to the normalised
//! image coordinates, as cv2.projectPoints does; rays are traced through it (each pixel
//! position is undistorted into a ray direction), so image, truth maps and limbs all come out
//! distorted together and `project` is cv2.projectPoints.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics, px. `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    /// Focal lengths, px.
    pub fx: f64,
    pub fy: f64,
    /// Principal point, px (default ((W-1)/2, (H-1)/2): the centre of the image).
    pub cx: f64,
    pub cy: f64,
    /// OpenCV distortion coefficients k1, k2, p1, p2, k3 (all zero: a pinhole).
    pub distortion: [f64; 5],
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre, `fov_x_deg` the full horizontal
    /// field of view across the W pixel widths (edge to edge of the detector).
    pub fn from_fov(width: u32, height: u32, fov_x_deg: f64) -> Self {
        let fx = 0.5 * width as f64 / (0.5 * fov_x_deg.to_radians()).tan();
        Self::centred(width, height, fx)
    }

    /// Square pixels from the optics: focal length (mm) over pixel pitch (um).
    pub fn from_focal(width: u32, height: u32, focal_mm: f64, pixel_pitch_um: f64) -> Self {
        Self::centred(width, height, focal_mm * 1000.0 / pixel_pitch_um)
    }

    fn centred(width: u32, height: u32, f_px: f64) -> Self {
        Intrinsics {
            width,
            height,
            fx: f_px,
            fy: f_px,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            distortion: [0.0; 5],
        }
    }

    /// The same optics on a detector resampled by `scale` (0.25 = a quarter of the pixels per
    /// side), keeping the field of view: what the exposure preview renders.
    pub fn scaled(&self, scale: f64) -> Self {
        let w = ((self.width as f64 * scale).round() as u32).max(1);
        let h = ((self.height as f64 * scale).round() as u32).max(1);
        let sx = w as f64 / self.width as f64;
        let sy = h as f64 / self.height as f64;
        Intrinsics {
            width: w,
            height: h,
            fx: self.fx * sx,
            fy: self.fy * sy,
            // Pixel centres sit at integers, so the edges (at -0.5) scale, not the centres.
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            distortion: self.distortion,
        }
    }

    /// The 3 x 3 camera matrix, row major, as OpenCV takes it.
    pub fn k(&self) -> [[f64; 3]; 3] {
        [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]
    }

    /// Horizontal field of view, degrees, edge to edge.
    pub fn fov_x_deg(&self) -> f64 {
        2.0 * (0.5 * self.width as f64 / self.fx).atan().to_degrees()
    }

    /// Whether the lens distorts.
    pub fn distorts(&self) -> bool {
        self.distortion.iter().any(|&c| c != 0.0)
    }

    /// The same camera without distortion (a pinhole).
    pub fn pinhole(&self) -> Self {
        Intrinsics { distortion: [0.0; 5], ..*self }
    }

    /// Normalised undistorted coordinates -> distorted ones (OpenCV's model).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Distorted normalised coordinates -> undistorted ones: Newton's method on the model (to
    /// 1e-15, where cv2.undistortPoints stops after a few fixed-point steps by default).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-15 && ey.abs() < 1e-15 {
                break;
            }
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let d_radial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2); // d radial / d r2
            let j11 = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x;
            let j12 = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
            let j22 = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x;
            let det = j11 * j22 - j12 * j12;
            if det.abs() < 1e-300 {
                break;
            }
            x -= (j22 * ex - j12 * ey) / det;
            y -= (j11 * ey - j12 * ex) / det;
        }
        (x, y)
    }

    /// Direction (camera axes, not normalised, z = 1) of the ray through image point (u, v), px.
    #[inline]
    pub fn ray_cam(&self, u: f64, v: f64) -> DVec3 {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let (x, y) = if self.distorts() { self.undistort(xd, yd) } else { (xd, yd) };
        DVec3::new(x, y, 1.0)
    }

    /// Image point (u, v), px, of a point in camera axes (cv2.projectPoints); None behind the
    /// camera.
    pub fn project(&self, p_cam: DVec3) -> Option<(f64, f64)> {
        if p_cam.z <= 0.0 {
            return None;
        }
        let (x, y) = self.distort(p_cam.x / p_cam.z, p_cam.y / p_cam.z);
        Some((self.fx * x + self.cx, self.fy * y + self.cy))
    }

    /// Apparent radius, px, of a sphere of `radius_km` whose centre is `range_km` away, seen
    /// on the boresight: f * tan(asin(R / d)). The projection of a sphere off the boresight is
    /// an ellipse; this is its size at the principal point.
    pub fn apparent_radius_px(&self, radius_km: f64, range_km: f64) -> f64 {
        if range_km <= radius_km {
            return f64::INFINITY;
        }
        let half_angle = (radius_km / range_km).asin();
        0.5 * (self.fx + self.fy) * half_angle.tan()
    }
}

/// The scenario's `camera` table: the pinhole camera (OpenCV axes; pixel centres at integer coordinates).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    pub width: u32,
    pub height: u32,
    /// Full horizontal field of view, deg (used unless focal length and pitch are both set).
    pub fov_deg: f64,
    pub focal_length_mm: f64,
    pub pixel_pitch_um: f64,
    /// K's focal lengths (fx, fy), px, used instead of `fov_deg` or the focal length over the
    /// pitch: a product's own optics (non-square pixels included), as `regolith import` writes.
    pub focal_px: Option<[f64; 2]>,
    /// Principal point (cx, cy), px; absent: ((W-1)/2, (H-1)/2).
    pub principal_point: Option<[f64; 2]>,
    /// With a distorting lens, render the truth maps and limbs through a pinhole instead (the
    /// manifest says so); the image stays distorted.
    pub undistorted_truth: bool,
}

impl Default for CameraConfig {
    fn default() -> Self {
        // 1024 x 1024 and Blender's default 50 mm lens on a 36 mm sensor (39.6 deg): the
        // PoliMi tool's camera.
        CameraConfig {
            width: 1024,
            height: 1024,
            fov_deg: 39.6,
            focal_length_mm: 0.0,
            pixel_pitch_um: 0.0,
            focal_px: None,
            principal_point: None,
            undistorted_truth: false,
        }
    }
}

impl CameraConfig {
    /// The intrinsics of this camera behind a lens with OpenCV `distortion` (k1, k2, p1, p2, k3):
    /// from the focal length and pixel pitch when both are set, else from the field of view.
    pub fn intrinsics(&self, distortion: [f64; 5]) -> Intrinsics {
        let mut k = if let Some([fx, fy]) = self.focal_px {
            Intrinsics { fx, fy, ..Intrinsics::from_focal(self.width, self.height, 1.0, 1000.0) }
        } else if self.focal_length_mm > 0.0 && self.pixel_pitch_um > 0.0 {
            Intrinsics::from_focal(self.width, self.height, self.focal_length_mm, self.pixel_pitch_um)
        } else {
            Intrinsics::from_fov(self.width, self.height, self.fov_deg)
        };
        if let Some([cx, cy]) = self.principal_point {
            k.cx = cx;
            k.cy = cy;
        }
        k.distortion = distortion;
        k
    }

    /// Focal length (mm) and pixel pitch (um): as given, else a pitch of 10 um and the focal
    /// length the field of view of `k` (this camera's intrinsics) then implies.
    pub fn focal_and_pitch(&self, k: &Intrinsics) -> (f64, f64) {
        if self.focal_length_mm > 0.0 && self.pixel_pitch_um > 0.0 {
            (self.focal_length_mm, self.pixel_pitch_um)
        } else {
            let pitch = if self.pixel_pitch_um > 0.0 { self.pixel_pitch_um } else { 10.0 };
            (k.fx * pitch / 1000.0, pitch)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fov_and_focal_agree_for_rosetta_navcam() {
        // NavCam: f 152.5 mm, 13 um pixels, 1024 px: 5 deg field of view (REFERENCE.md).
        let k = Intrinsics::from_focal(1024, 1024, 152.5, 13.0);
        assert!((k.fov_x_deg() - 4.99).abs() < 0.02, "{}", k.fov_x_deg());
        let k2 = Intrinsics::from_fov(1024, 1024, k.fov_x_deg());
        assert!((k2.fx - k.fx).abs() < 1e-9);
        assert_eq!((k.cx, k.cy), (511.5, 511.5));
    }

    #[test]
    fn project_inverts_ray_cam_and_edges_span_the_fov() {
        let k = Intrinsics::from_fov(640, 480, 39.6);
        let (u, v) = k.project(k.ray_cam(12.25, 400.5) * 7.0).unwrap();
        assert!((u - 12.25).abs() < 1e-9 && (v - 400.5).abs() < 1e-9);
        // The left edge of the first pixel (u = -0.5) lies at half the FOV.
        let d = k.ray_cam(-0.5, k.cy);
        assert!((d.x.atan().to_degrees() + 19.8).abs() < 1e-9);
        assert!(k.project(DVec3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn scaling_keeps_the_field_of_view() {
        let k = Intrinsics::from_fov(1024, 768, 20.0);
        let s = k.scaled(0.125);
        assert_eq!((s.width, s.height), (128, 96));
        assert!((s.fov_x_deg() - 20.0).abs() < 1e-9);
        // The image centre maps to the image centre.
        assert!((s.cx - 63.5).abs() < 1e-12 && (s.cy - 47.5).abs() < 1e-12);
    }

    #[test]
    fn distortion_round_trips_and_matches_opencvs_formula() {
        let mut k = Intrinsics::from_fov(1024, 1024, 40.0);
        k.distortion = [-0.25, 0.08, 1e-3, -5e-4, -0.01];
        // A hand evaluation of OpenCV's model at one point.
        let (x, y) = (0.3, -0.2);
        let r2: f64 = 0.13;
        let radial = 1.0 - 0.25 * r2 + 0.08 * r2 * r2 - 0.01 * r2.powi(3);
        let xd = x * radial + 2.0 * 1e-3 * x * y + -5e-4 * (r2 + 2.0 * x * x);
        let yd = y * radial + 1e-3 * (r2 + 2.0 * y * y) + 2.0 * -5e-4 * x * y;
        let (gx, gy) = k.distort(x, y);
        assert!((gx - xd).abs() < 1e-15 && (gy - yd).abs() < 1e-15);
        // Newton's inverse (README: to 1e-15): distort(undistort(p)) = p to 2e-15 in
        // normalised coordinates, out to the corners of a 1024 px image.
        for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.36, 0.36), (0.1, 0.05), (0.36, 0.0)] {
            let (ux, uy) = k.undistort(x, y);
            let (dx, dy) = k.distort(ux, uy);
            assert!((dx - x).abs() < 2e-15 && (dy - y).abs() < 2e-15, "({x}, {y}): ({dx}, {dy})");
        }
        // Project then trace back: the same direction, over the whole image.
        for (u, v) in [(0.0, 0.0), (1023.0, 0.0), (511.5, 511.5), (100.25, 900.75), (1023.0, 1023.0)] {
            let d = k.ray_cam(u, v);
            let (pu, pv) = k.project(d * 3.0).unwrap();
            assert!((pu - u).abs() < 1e-9 && (pv - v).abs() < 1e-9, "({u}, {v}) -> ({pu}, {pv})");
        }
        assert!(k.distorts() && !k.pinhole().distorts());
    }

    #[test]
    fn apparent_radius_of_a_sphere() {
        let k = Intrinsics::from_fov(256, 256, 30.0);
        let r = k.apparent_radius_px(1.0, 4.0);
        let expect = k.fx * (0.25f64.asin()).tan();
        assert!((r - expect).abs() < 1e-12);
        // Edge rays of the disk are tangent to the sphere: angle = asin(R/d).
        let ray = k.ray_cam(k.cx + r, k.cy).normalize();
        assert!((ray.z.acos() - 0.25f64.asin()).abs() < 1e-12);
    }
}
