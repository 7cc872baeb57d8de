//! `regolith trajectory spice`: trajectory rows from SPICE kernels, offline, through the
//! pure-Rust SPICELIB port `rsspice` (0.1.0, N0067; default-on `spice` feature).
//!
//! For each time from `--start` to `--stop` every `--step-s` seconds (UTC, or any time string
//! SPICE's `str2et` reads), in the body-fixed frame `--body-frame` (W = body):
//! - `cam` = `spkpos(observer, et, body_frame, abcorr, target)`;
//! - `sun` = `spkpos("SUN", et, body_frame, abcorr, target)`;
//! - `q_cam` = `m2q(pxform(body_frame, camera_frame, et))`, the camera frame's axes taken as
//!   OpenCV's (x right, y down, z boresight) after `--camera-roll-deg` (a turn about the
//!   boresight, for instrument frames whose +y points elsewhere); no `--camera-frame`: no
//!   q_cam columns (the camera looks at the body centre).
//!
//! Rows carry `et` (s past J2000 TDB). Kernels: any mix of LSK, SPK, PCK, FK, CK, SCLK or a
//! meta-kernel, loaded in the order given.

use std::path::PathBuf;

use crate::error::{Error, Result};
use crate::trajectory::Trajectory;

/// The options of `regolith trajectory spice`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SpiceArgs {
    /// SPICE kernels or meta-kernels (spice), loaded in order.
    #[arg(long, num_args = 1..)]
    pub kernels: Vec<PathBuf>,
    /// Observer (spacecraft) name or NAIF id (spice).
    #[arg(long)]
    pub observer: Option<String>,
    /// Target body name or NAIF id (spice).
    #[arg(long)]
    pub target: Option<String>,
    /// Body-fixed frame of the target, e.g. IAU_EROS (spice).
    #[arg(long = "body-frame")]
    pub body_frame: Option<String>,
    /// Camera frame, +z the boresight (spice); absent: look at the body centre.
    #[arg(long = "camera-frame")]
    pub camera_frame: Option<String>,
    /// Turn of the image about the boresight from the camera frame's x/y, deg: 0, 90, 180, 270 (spice).
    #[arg(long = "camera-roll-deg", default_value_t = 0.0)]
    pub camera_roll_deg: f64,
    /// First and last time (spice), e.g. 2000-02-25T05:16:12.656.
    #[arg(long)]
    pub start: Option<String>,
    #[arg(long)]
    pub stop: Option<String>,
    /// Aberration correction for the positions (spice): NONE, LT, LT+S, CN, CN+S.
    #[arg(long, default_value = "NONE")]
    pub abcorr: String,
}

#[cfg(feature = "spice")]
fn need<'a>(v: &'a Option<String>, flag: &str) -> Result<&'a str> {
    v.as_deref().ok_or_else(|| Error::input(flag, "required by `regolith trajectory spice`"))
}

/// The rows the kernels give, `step_s` apart.
#[cfg(feature = "spice")]
pub fn trajectory(a: &SpiceArgs, step_s: f64) -> Result<Trajectory> {
    use glam::{DMat3, DQuat, DVec3};

    use crate::trajectory::{TimeTag, TrajectoryRow};

    let observer = need(&a.observer, "--observer")?;
    let target = need(&a.target, "--target")?;
    let body_frame = need(&a.body_frame, "--body-frame")?;
    let (start, stop) = (need(&a.start, "--start")?, need(&a.stop, "--stop")?);
    if a.kernels.is_empty() {
        return Err(Error::input("--kernels", "expected at least one kernel or meta-kernel"));
    }
    if !(step_s > 0.0 && step_s.is_finite()) {
        return Err(Error::input("--step-s", format!("expected a step > 0 s, got {step_s}")));
    }
    let roll = a.camera_roll_deg;
    if ![0.0, 90.0, 180.0, 270.0].contains(&roll) {
        return Err(Error::input("--camera-roll-deg", format!("expected 0, 90, 180 or 270, got {roll}")));
    }
    let mut spice = rsspice::SpiceContext::new();
    for k in &a.kernels {
        if !k.is_file() {
            return Err(Error::input(k.display().to_string(), "no such kernel file"));
        }
        spice
            .furnsh(&k.display().to_string())
            .map_err(|e| Error::input(k.display().to_string(), format!("SPICE cannot load it: {e}")))?;
    }
    let et0 = spice.str2et(start).map_err(|e| Error::input("--start", format!("SPICE: {e}")))?;
    let et1 = spice.str2et(stop).map_err(|e| Error::input("--stop", format!("SPICE: {e}")))?;
    if et1 < et0 {
        return Err(Error::input("--stop", "is before --start"));
    }
    let n = ((et1 - et0) / step_s + 1e-9).floor() as u64 + 1;
    if n > 1_000_000 {
        return Err(Error::input("--step-s", format!("{n} rows: expected at most 1,000,000")));
    }
    let v = |p: [f64; 3]| DVec3::new(p[0], p[1], p[2]);
    // OpenCV camera = the camera frame turned by `roll` about its +z.
    let turn = DQuat::from_rotation_z(-roll.to_radians());
    let mut rows = Vec::new();
    for i in 0..n {
        let et = et0 + i as f64 * step_s;
        let at = |what: &str| format!("{what} at et {et}");
        let (cam, _) = spice
            .spkpos(observer, et, body_frame, &a.abcorr, target)
            .map_err(|e| Error::input("--observer", format!("{}: SPICE: {e}", at(observer))))?;
        let (sun, _) = spice
            .spkpos("SUN", et, body_frame, &a.abcorr, target)
            .map_err(|e| Error::input("--target", format!("{}: SPICE: {e}", at("the Sun"))))?;
        let cam_from_w = match &a.camera_frame {
            Some(cf) => {
                let m = spice
                    .pxform(body_frame, cf, et)
                    .map_err(|e| Error::input("--camera-frame", format!("{}: SPICE: {e}", at(cf))))?;
                // rsspice keeps Fortran's layout: m[j] is column j of the matrix.
                let r = DMat3::from_cols(v(m[0]), v(m[1]), v(m[2]));
                Some((turn * DQuat::from_mat3(&r)).normalize())
            }
            None => None,
        };
        rows.push(TrajectoryRow {
            frame: i,
            line: 0,
            time: Some(TimeTag::Et(et)),
            cam_w_km: v(cam),
            sun_w_km: v(sun),
            cam_from_w,
            body_from_w: None,
            exposure_s: None,
            extras: Vec::new(),
        });
    }
    Ok(Trajectory { source: "trajectory spice".into(), rows, extra_columns: Vec::new() })
}

#[cfg(not(feature = "spice"))]
pub fn trajectory(_a: &SpiceArgs, _step_s: f64) -> Result<Trajectory> {
    Err(Error::input("trajectory spice", "this regolith was built without the `spice` feature"))
}
