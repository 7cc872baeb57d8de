//! manifest.json: what was rendered, how, and the SHA-256 of every file. Keys are sorted and
//! nothing depends on the clock, the thread count or the sharding, so the same scenario and
//! seed give the same manifest.

use serde_json::{Value, json};

use super::frame_writer::FileRecord;
use crate::body::BodyInfo;
use crate::camera::Intrinsics;
use crate::imaging::ExposureInfo;
use crate::scenario::Scenario;

pub struct Manifest<'a> {
    pub scenario: &'a Scenario,
    pub intrinsics: &'a Intrinsics,
    pub exposure: &'a ExposureInfo,
    pub body: &'a BodyInfo,
    pub trajectory_source: &'a str,
    /// Truth maps and limbs rendered through a pinhole although the lens distorts.
    pub undistorted_truth: bool,
}

fn conventions(scenario: &Scenario) -> Value {
    let mut c = json!({
        "units": "lengths km, angles deg unless the key says rad, radiance W m^-2 sr^-1",
        "quaternions": "Hamilton, scalar first (w, x, y, z); q_a_b rotates vectors from b into a: v_a = q v_b q*",
        "camera_frame": "OpenCV: x right, y down, z along the boresight",
        "pixels": "(u, v) = (column, row); the centre of the top-left pixel is (0, 0)",
        "body_frame": "body-fixed frame of the shape model, origin at the body centre",
        "image": "linear DN = round(clip(L / full_scale_radiance, 0, 1) * max_dn); L = mean radiance over the pixel area (box filter); I/F = pi L / solar_irradiance_w_m2",
        "depth": "depth/NNNNNN.exr channel Y: distance from the camera centre along the pixel-centre ray to the surface, km; NaN for sky",
        "normals": "normals/NNNNNN.exr channels R, G, B = x, y, z of the unit shading normal in the camera frame; 0 for sky",
        "masks": "masks/NNNNNN.png: 0 sky, 1 body surface, 2 boulder; at the pixel centre",
        "shadow": "shadow/NNNNNN.png: 1 where the pixel-centre ray meets the surface but the Sun's centre does not light it (attached: mu0 <= 0; cast: the ray to the Sun's centre is blocked), 0 lit surface or sky",
        "albedo": "albedo/NNNNNN.exr channel Y (with truth.albedo): the photometric law's albedo parameter (photometry.albedo, or Hapke's w) with the surface's albedo factor applied, at the pixel-centre ray's first hit: the value the shading used; NaN for sky",
        "truth": "ground truth at pixel centres; through the lens distortion unless camera.truth_distorted is false",
        "stars": "stars/NNNNNN.csv (with stars on): Hipparcos number, image position u, v (px, through the lens), V magnitude, irradiance W/m^2 of every star drawn",
        "apparent_radius_px": "f * tan(asin(bounding_radius_km / range_km)), the bounding sphere seen on the boresight",
        "features": "features/NNNNNN.csv: id, kind (crater|boulder|landmark), u, v (px, through the lens), diameter_px, range_km, incidence_deg, emission_deg, in_view, visible, lit_fraction; ids those of craters.csv, boulders.csv, landmarks.csv",
        "landmarks": "landmarks.csv: id, x, y, z (km, body frame), nx, ny, nz (unit normal), size_km (maplet width)",
        "flow": "flow/NNNNNN.exr (flow_back/): from each pixel centre of frame NNNNNN to the next (previous) trajectory row, on the image's pixel grid: R = du, G = dv (px), B = 1 valid / 0 occluded or out of view (du, dv NaN there)",
    });
    // Only runs that write them describe them, so a run without them keeps its bytes.
    if scenario.coma.enabled {
        c["coma"] = json!(
            "coma/NNNNNN.exr (with coma.enabled): Y = the coma's own I/F (pi L / F, the body's light excluded), the mean over the pixel's samples; tau = the coma's extinction optical depth along the pixel-centre ray from the camera to the surface (sky: to infinity)"
        );
    }
    if scenario.coma.enabled && !scenario.coma.jets.is_empty() {
        c["jets"] = json!(
            "jets/NNNNNN.png (with coma.jets): 8-bit, the 1-based index in coma.jets of the jet whose dust column (the emission at the time the dust left, no shadow) along the pixel-centre ray up to the surface is largest; 0 where the ray meets no jet's dust"
        );
    }
    if scenario.truth.nucleus_only {
        c["nucleus"] = json!(
            "nucleus/NNNNNN.exr (with truth.nucleus_only): Y = the nucleus's own I/F (pi L / F) as it reaches the camera through the coma, the coma's light left out"
        );
    }
    c
}

impl Manifest<'_> {
    /// Everything but the frames and the files: the same for every run and shard of a scenario.
    pub fn head(&self) -> Value {
        let k = self.intrinsics;
        // The folder is where this manifest sits; leaving its path out keeps manifests of the
        // same scenario identical wherever they were rendered.
        let mut scenario = self.scenario.clone();
        scenario.output.dir = ".".into();
        json!({
            "software": { "name": "regolith", "version": env!("CARGO_PKG_VERSION") },
            "scenario": serde_json::to_value(&scenario).expect("scenario serialises"),
            "camera": {
                "width": k.width,
                "height": k.height,
                "K": k.k(),
                "fov_x_deg": k.fov_x_deg(),
                "distortion": {
                    "model": if k.distorts() { "opencv-radial-tangential" } else { "none" },
                    "coefficients_k1_k2_p1_p2_k3": k.distortion,
                },
                "truth_distorted": k.distorts() && !self.undistorted_truth,
            },
            "exposure": serde_json::to_value(self.exposure).expect("serialises"),
            "body": serde_json::to_value(self.body).expect("serialises"),
            "trajectory": self.trajectory_source,
            "conventions": conventions(self.scenario),
        })
    }
}

/// manifest.json: `head` with the frame ids and every file of the folder but the manifest
/// itself (sorted by path).
pub fn assemble(head: &Value, frames: &[u64], files: &[FileRecord]) -> Vec<u8> {
    let mut doc = head.clone();
    doc["frames"] = json!(frames);
    doc["files"] = json!(files);
    let mut bytes = serde_json::to_vec_pretty(&doc).expect("serialises");
    bytes.push(b'\n');
    bytes
}
