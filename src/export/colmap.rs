//! The COLMAP text model (colmap.github.io/format.html): `cameras.txt`, `images.txt`,
//! `points3D.txt`, the truth of a render folder as if COLMAP had reconstructed it.
//!
//! - One camera: `PINHOLE` (fx, fy, cx, cy), `OPENCV` (+ k1, k2, p1, p2) when the lens
//!   distorts, `FULL_OPENCV` (+ k3, and k4 = k5 = k6 = 0, the same model) when k3 is set.
//!   COLMAP puts the centre of the top-left pixel at (0.5, 0.5), regolith at (0, 0): principal
//!   points and image points are written plus 0.5 px.
//! - Images: `IMAGE_ID` = frame id + 1; `QW QX QY QZ` = cam_from_world (world = the body
//!   frame: frames.csv's q_cam_body), `TX TY TZ` = -R C in the export unit; `NAME` relative
//!   to the render's `images/` folder (COLMAP's `--image_path DIR/images`).
//! - Points: the landmarks, `POINT3D_ID` = landmark id + 1, at their landmarks.csv position,
//!   with every exported image they are visible in (features/: in view and not hidden, lit
//!   at least `--lit-min`) as their track; grey level = 255 x their mean lit fraction;
//!   error 0 (exact).

use std::collections::BTreeMap;

use glam::{DMat3, DVec3};

use super::{ExportOptions, Folder, Frame, num};
use crate::error::Result;
use crate::geometry::frames::quat_to_wxyz;

struct Image {
    id: u64,
    /// cam_from_world, scalar first.
    q: [f64; 4],
    /// -R C, export unit.
    t: DVec3,
    name: String,
    /// (u, v) in COLMAP's pixel convention, POINT3D_ID.
    points: Vec<(f64, f64, u64)>,
}

struct Point {
    id: u64,
    /// Export unit, body frame.
    xyz: DVec3,
    grey: u8,
    /// (IMAGE_ID, POINT2D_IDX).
    track: Vec<(u64, usize)>,
}

pub struct Model {
    camera: String,
    images: Vec<Image>,
    points: Vec<Point>,
}

/// The camera line of cameras.txt (after CAMERA_ID).
fn camera_line(f: &Folder) -> String {
    let c = &f.camera;
    let [k1, k2, p1, p2, k3] = c.distortion;
    let mut params = vec![c.fx, c.fy, c.cx + 0.5, c.cy + 0.5];
    let model = if c.distortion.iter().all(|&d| d == 0.0) {
        "PINHOLE"
    } else if k3 == 0.0 {
        params.extend([k1, k2, p1, p2]);
        "OPENCV"
    } else {
        params.extend([k1, k2, p1, p2, k3, 0.0, 0.0, 0.0]);
        "FULL_OPENCV"
    };
    let params: Vec<String> = params.into_iter().map(num).collect();
    format!("{model} {} {} {}", c.width, c.height, params.join(" "))
}

impl Model {
    pub fn build(folder: &Folder, frames: &[&Frame], opts: &ExportOptions) -> Result<Model> {
        let catalogue = folder.landmarks()?;
        let scale = opts.unit.per_km();
        // Every usable sighting, per frame.
        let mut seen: Vec<Vec<super::Sighting>> = Vec::with_capacity(frames.len());
        let mut count: BTreeMap<u32, usize> = BTreeMap::new();
        for f in frames {
            let s: Vec<_> = folder
                .sightings(f.frame)?
                .into_iter()
                // an empty lit fraction (NaN) is not below any --lit-min
                .filter(|s| {
                    catalogue.contains_key(&s.id) && (s.lit_fraction.is_nan() || s.lit_fraction >= opts.lit_min)
                })
                .collect();
            for x in &s {
                *count.entry(x.id).or_default() += 1;
            }
            seen.push(s);
        }
        let min_track = if frames.len() > 1 { opts.min_track.max(1) } else { 1 };
        let kept = |id: u32| count.get(&id).is_some_and(|&n| n >= min_track);
        let mut points: BTreeMap<u32, Point> = BTreeMap::new();
        let mut lit_sum: BTreeMap<u32, f64> = BTreeMap::new();
        let mut images = Vec::with_capacity(frames.len());
        for (f, sightings) in frames.iter().zip(seen) {
            let id = f.frame + 1;
            let r = DMat3::from_quat(f.cam_from_body);
            let name = f.image.strip_prefix("images/").unwrap_or(&f.image).to_string();
            let mut image = Image {
                id,
                q: quat_to_wxyz(f.cam_from_body),
                t: -(r * f.cam_body_km) * scale,
                name,
                points: Vec::new(),
            };
            for s in sightings.into_iter().filter(|s| kept(s.id)) {
                let p = points.entry(s.id).or_insert_with(|| Point {
                    id: s.id as u64 + 1,
                    xyz: catalogue[&s.id] * scale,
                    grey: 0,
                    track: Vec::new(),
                });
                p.track.push((id, image.points.len()));
                *lit_sum.entry(s.id).or_default() += if s.lit_fraction.is_nan() { 0.0 } else { s.lit_fraction };
                image.points.push((s.u + 0.5, s.v + 0.5, s.id as u64 + 1));
            }
            images.push(image);
        }
        for (id, p) in points.iter_mut() {
            p.grey = (255.0 * lit_sum[id] / p.track.len() as f64).round().clamp(0.0, 255.0) as u8;
        }
        Ok(Model { camera: camera_line(folder), images, points: points.into_values().collect() })
    }

    pub fn cameras_txt(&self) -> Vec<u8> {
        format!(
            "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: 1\n1 {}\n",
            self.camera
        )
        .into_bytes()
    }

    pub fn images_txt(&self) -> Vec<u8> {
        let observations: usize = self.images.iter().map(|i| i.points.len()).sum();
        let mut s = format!(
            "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n# Number of images: {}, mean observations per image: {}\n",
            self.images.len(),
            num(observations as f64 / self.images.len().max(1) as f64)
        );
        for im in &self.images {
            let [w, x, y, z] = im.q;
            s += &format!(
                "{} {} {} {} {} {} {} {} 1 {}\n",
                im.id,
                num(w),
                num(x),
                num(y),
                num(z),
                num(im.t.x),
                num(im.t.y),
                num(im.t.z),
                im.name
            );
            let pts: Vec<String> = im.points.iter().map(|(u, v, p)| format!("{} {} {p}", num(*u), num(*v))).collect();
            s += &pts.join(" ");
            s.push('\n');
        }
        s.into_bytes()
    }

    pub fn points3d_txt(&self) -> Vec<u8> {
        let obs: usize = self.points.iter().map(|p| p.track.len()).sum();
        let mut s = format!(
            "# 3D point list with one line of data per point:\n#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n# Number of points: {}, mean track length: {}\n",
            self.points.len(),
            num(obs as f64 / self.points.len().max(1) as f64)
        );
        for p in &self.points {
            let track: Vec<String> = p.track.iter().map(|(i, k)| format!("{i} {k}")).collect();
            s += &format!(
                "{} {} {} {} {g} {g} {g} 0 {}\n",
                p.id,
                num(p.xyz.x),
                num(p.xyz.y),
                num(p.xyz.z),
                track.join(" "),
                g = p.grey
            );
        }
        s.into_bytes()
    }
}
