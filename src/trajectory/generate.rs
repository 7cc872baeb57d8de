//! Trajectories made from a few numbers: a circular orbit, a straight flyby, a radial approach.
//!
//! All of them point the camera at the body (no quaternions: the look-at default of
//! [`crate::geometry::frames::look_at_cam_from_w`]), are written in W = the body-fixed frame
//! (no body attitude), put the Sun `sun_distance_au` from the body centre and tag each row with
//! `et` = `start_et_s` + elapsed seconds. Frames are numbered from 0. Parameter errors are input
//! errors whose source is `trajectory orbit` (or `flyby`, `approach`) and whose location is the
//! command-line flag (`--radius-km`, ...).

use std::f64::consts::TAU;
use std::str::FromStr;

use glam::{DQuat, DVec3};

use super::{TimeTag, Trajectory, TrajectoryRow};
use crate::error::{Error, Result};
use crate::geometry::frames::AU_KM;

/// The Sun's distance when none is given, astronomical units.
pub const DEFAULT_SUN_DISTANCE_AU: f64 = 1.0;

/// A circular orbit about the body centre.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitParams {
    /// Orbit radius, km.
    pub radius_km: f64,
    /// Tilt of the orbit plane from W's x-y plane, degrees, in [-180, 180].
    pub inclination_deg: f64,
    /// Phase angle at frame 0 (the orbit's minimum when below 90), degrees, in [0, 180).
    pub phase_deg: f64,
    pub frames: usize,
    pub sun_distance_au: f64,
    /// et of frame 0, seconds past J2000 TDB.
    pub start_et_s: f64,
    /// Time between frames, s.
    pub step_s: f64,
}

/// The trajectory seen by a body that turns at `deg_per_day` about W's +z (the IAU body frames'
/// pole) from the first row's time: W becomes the inertial frame that is the body frame at
/// that time, and every row gets `body_from_w`, the rotation by -W1 (et - et0) about +z (so a
/// point fixed on the body, at longitude lambda, is at lambda + W1 (et - et0) in W: the
/// body turns prograde). 0 returns the rows as they are. The rows keep their positions in W,
/// so the Sun and camera turn the other way about the body.
pub fn with_spin(mut traj: Trajectory, deg_per_day: f64) -> Result<Trajectory> {
    let check = Check("trajectory");
    check.finite("--spin-deg-per-day", deg_per_day)?;
    if deg_per_day == 0.0 {
        return Ok(traj);
    }
    let rate_rad_s = deg_per_day.to_radians() / 86_400.0;
    let et0 = traj.rows.first().and_then(|r| r.time.as_ref()).map_or(0.0, |t| t.et_s());
    for r in &mut traj.rows {
        let et = r.time.as_ref().map(|t| t.et_s()).ok_or_else(|| {
            Error::input_at(check.0, format!("frame {}", r.frame), "a spinning body needs every row's time")
        })?;
        r.body_from_w = Some(DQuat::from_rotation_z(-rate_rad_s * (et - et0)));
    }
    Ok(traj)
}

/// A straight-line flyby.
#[derive(Debug, Clone, PartialEq)]
pub struct FlybyParams {
    /// Distance of closest approach, km.
    pub closest_approach_km: f64,
    pub speed_km_s: f64,
    /// Time covered, centred on closest approach, s.
    pub duration_s: f64,
    pub frames: usize,
    /// Phase angle at closest approach, degrees, in [0, 180).
    pub phase_deg: f64,
    pub sun_distance_au: f64,
    /// et at the start of the flyby window (closest approach minus duration/2), seconds past
    /// J2000 TDB.
    pub start_et_s: f64,
}

/// A radial approach (or retreat) along +x of W.
#[derive(Debug, Clone, PartialEq)]
pub struct ApproachParams {
    /// Range of the first frame, km.
    pub from_km: f64,
    /// Range of the last frame, km.
    pub to_km: f64,
    pub frames: usize,
    /// Phase angle, constant, degrees, in [0, 180).
    pub phase_deg: f64,
    /// Radial speed that sets the frame times, km/s.
    pub speed_km_s: f64,
    pub spacing: Spacing,
    pub sun_distance_au: f64,
    /// et of frame 0, seconds past J2000 TDB.
    pub start_et_s: f64,
}

/// How the ranges of an approach are spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Spacing {
    /// Equal steps in range.
    Linear,
    /// Equal ratios between successive ranges: the body grows in the image by the same factor
    /// from frame to frame.
    #[default]
    Geometric,
}

impl FromStr for Spacing {
    type Err = String;

    /// `linear` or `geometric`.
    fn from_str(s: &str) -> Result<Spacing, String> {
        match s {
            "linear" => Ok(Spacing::Linear),
            "geometric" => Ok(Spacing::Geometric),
            _ => Err(format!("expected linear or geometric, got {s:?}")),
        }
    }
}

/// A circular orbit of radius r about the body centre.
///
/// The orbit plane is inclined by `inclination` from W's x-y plane about +x_W, the ascending
/// node: the position at argument of latitude theta is
/// `r (cos theta x_hat + sin theta (cos i y_hat + sin i z_hat))` (W, km), and the orbit normal
/// (W) is `n_hat = (0, -sin i, cos i)`, which makes the angle |i| with +z_W. Frame k is at
/// theta_k = 360 deg * k / frames: prograde (counter-clockwise about n_hat), starting at the
/// node, one revolution, endpoint excluded; et = `start_et_s` + k `step_s`.
///
/// The Sun lies along `s_hat = cos(phase) p0_hat + sin(phase) n_hat` (p0_hat = x_hat, the unit
/// position at frame 0), so the phase angle is `phase` at frame 0: along the orbit
/// phase(theta) = acos(cos(phase) cos(theta)), which ranges over [phase, 180 - phase]. So frame
/// 0 has the minimum phase for `phase` < 90 deg (and the maximum for `phase` > 90 deg, since
/// half a revolution on the camera is on the other side); phase = 90 deg is a terminator orbit
/// with the phase angle 90 deg throughout.
pub fn orbit(p: &OrbitParams) -> Result<Trajectory> {
    let check = Check("trajectory orbit");
    check.positive("--radius-km", p.radius_km)?;
    check.in_range("--inclination-deg", p.inclination_deg, -180.0, 180.0, true)?;
    check.phase(p.phase_deg)?;
    check.frames(p.frames)?;
    check.positive("--sun-distance-au", p.sun_distance_au)?;
    check.finite("--start-et-s", p.start_et_s)?;
    check.positive("--step-s", p.step_s)?;

    let (sin_i, cos_i) = p.inclination_deg.to_radians().sin_cos();
    // Unit positions at theta = 0 (the ascending node) and theta = 90 deg, and the normal; W.
    let node = DVec3::X;
    let quarter = DVec3::new(0.0, cos_i, sin_i);
    let normal = DVec3::new(0.0, -sin_i, cos_i);
    let sun_w_km = sun_at(p.sun_distance_au, p.phase_deg, node, normal);
    let rows = (0..p.frames)
        .map(|k| {
            let theta = TAU * k as f64 / p.frames as f64;
            let (sin_t, cos_t) = theta.sin_cos();
            let cam_w_km = p.radius_km * (cos_t * node + sin_t * quarter);
            row(k, p.start_et_s + k as f64 * p.step_s, cam_w_km, sun_w_km)
        })
        .collect();
    generated(check.0, rows)
}

/// A straight-line flyby.
///
/// The camera moves along +y_W at `speed_km_s` on the line x = `closest_approach_km`, z = 0
/// (W, km): position `(d, v t, 0)`, closest approach on +x_W at t = 0. Frames are spread evenly
/// over t in [-duration/2, +duration/2], endpoints included (a single frame sits at t = 0), and
/// symmetric about t = 0; et = `start_et_s` + duration/2 + t. The Sun lies along
/// `cos(phase) x_hat + sin(phase) z_hat`, so the phase angle at closest approach is `phase`.
pub fn flyby(p: &FlybyParams) -> Result<Trajectory> {
    let check = Check("trajectory flyby");
    check.positive("--closest-approach-km", p.closest_approach_km)?;
    check.positive("--speed-km-s", p.speed_km_s)?;
    check.positive("--duration-s", p.duration_s)?;
    check.frames(p.frames)?;
    check.phase(p.phase_deg)?;
    check.positive("--sun-distance-au", p.sun_distance_au)?;
    check.finite("--start-et-s", p.start_et_s)?;

    let sun_w_km = sun_at(p.sun_distance_au, p.phase_deg, DVec3::X, DVec3::Z);
    let half = p.duration_s / 2.0;
    let last = p.frames as f64 - 1.0;
    let rows = (0..p.frames)
        .map(|k| {
            // (2k - last) / last is exactly antisymmetric in k, so the ranges are symmetric.
            let t = if p.frames == 1 { 0.0 } else { half * (2.0 * k as f64 - last) / last };
            let cam_w_km = DVec3::new(p.closest_approach_km, p.speed_km_s * t, 0.0);
            row(k, p.start_et_s + (half + t), cam_w_km, sun_w_km)
        })
        .collect();
    generated(check.0, rows)
}

/// A radial approach along +x_W.
///
/// The camera sits on +x_W (W, km) at ranges from `from_km` (frame 0) to `to_km` (the last
/// frame), both endpoints exact, spaced linearly or geometrically (constant ratio); a single
/// frame sits at `from_km`. The Sun lies along `cos(phase) x_hat + sin(phase) z_hat`, so the
/// phase angle is `phase` in every frame. et = `start_et_s` + |range - from_km| / `speed_km_s`:
/// the time to travel the range at that speed.
pub fn approach(p: &ApproachParams) -> Result<Trajectory> {
    let check = Check("trajectory approach");
    check.positive("--from-km", p.from_km)?;
    check.positive("--to-km", p.to_km)?;
    check.frames(p.frames)?;
    check.phase(p.phase_deg)?;
    check.positive("--speed-km-s", p.speed_km_s)?;
    check.positive("--sun-distance-au", p.sun_distance_au)?;
    check.finite("--start-et-s", p.start_et_s)?;

    let sun_w_km = sun_at(p.sun_distance_au, p.phase_deg, DVec3::X, DVec3::Z);
    let last = p.frames - 1;
    let rows = (0..p.frames)
        .map(|k| {
            let f = if last == 0 { 0.0 } else { k as f64 / last as f64 };
            let range_km = match (k, p.spacing) {
                (0, _) => p.from_km,
                (k, _) if k == last => p.to_km,
                (_, Spacing::Linear) => p.from_km + (p.to_km - p.from_km) * f,
                (_, Spacing::Geometric) => p.from_km * (p.to_km / p.from_km).powf(f),
            };
            let et = p.start_et_s + (range_km - p.from_km).abs() / p.speed_km_s;
            row(k, et, DVec3::new(range_km, 0.0, 0.0), sun_w_km)
        })
        .collect();
    generated(check.0, rows)
}

/// The Sun `au` from the body centre along `cos(phase) a + sin(phase) b` (a, b unit and
/// perpendicular, W); W, km.
fn sun_at(au: f64, phase_deg: f64, a: DVec3, b: DVec3) -> DVec3 {
    let (sin_p, cos_p) = phase_deg.to_radians().sin_cos();
    au * AU_KM * (cos_p * a + sin_p * b)
}

/// A generated row: frame `k`, camera and Sun in W (= body frame), km, look-at attitude.
fn row(k: usize, et_s: f64, cam_w_km: DVec3, sun_w_km: DVec3) -> TrajectoryRow {
    TrajectoryRow {
        frame: k as u64,
        line: 0,
        time: Some(TimeTag::Et(et_s)),
        cam_w_km,
        sun_w_km,
        cam_from_w: None,
        body_from_w: None,
        exposure_s: None,
        extras: Vec::new(),
    }
}

/// The trajectory of generated `rows`, once every row's positions have finite ranges and
/// directions (parameters in range can still overflow them: a radius of 1e300 km).
fn generated(source: &'static str, rows: Vec<TrajectoryRow>) -> Result<Trajectory> {
    for r in &rows {
        super::check_positions(r.cam_w_km, r.sun_w_km).map_err(|(_, m)| {
            Error::input_at(source, format!("frame {}", r.frame), format!("{m} (check the distances given)"))
        })?;
    }
    Ok(Trajectory { source: source.to_string(), rows, extra_columns: Vec::new() })
}

/// Parameter checks; the source names the command.
struct Check(&'static str);

impl Check {
    fn err(&self, flag: &str, message: String) -> Error {
        Error::input_at(self.0, flag, message)
    }

    fn finite(&self, flag: &str, v: f64) -> Result<()> {
        if v.is_finite() { Ok(()) } else { Err(self.err(flag, format!("expected a finite number, got {v}"))) }
    }

    fn positive(&self, flag: &str, v: f64) -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.err(flag, format!("expected a finite number > 0, got {v}")))
        }
    }

    /// `lo <= v <= hi`, or `lo <= v < hi` when `hi_included` is false.
    fn in_range(&self, flag: &str, v: f64, lo: f64, hi: f64, hi_included: bool) -> Result<()> {
        let ok = v >= lo && (v < hi || (hi_included && v == hi));
        if ok {
            Ok(())
        } else {
            let close = if hi_included { ']' } else { ')' };
            Err(self.err(flag, format!("expected a number in [{lo}, {hi}{close}, got {v}")))
        }
    }

    fn phase(&self, v: f64) -> Result<()> {
        self.in_range("--phase-deg", v, 0.0, 180.0, false)
    }

    fn frames(&self, n: usize) -> Result<()> {
        if n >= 1 { Ok(()) } else { Err(self.err("--frames", "expected at least 1 frame, got 0".into())) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::csv::{parse_csv, write_csv};

    /// Angle between two vectors, degrees, accurate also near 0 and 180.
    fn angle_deg(a: DVec3, b: DVec3) -> f64 {
        a.cross(b).length().atan2(a.dot(b)).to_degrees()
    }

    fn phase_deg(r: &TrajectoryRow) -> f64 {
        angle_deg(r.sun_w_km, r.cam_w_km)
    }

    fn orbit_params() -> OrbitParams {
        OrbitParams {
            radius_km: 7.5,
            inclination_deg: 30.0,
            phase_deg: 40.0,
            frames: 36,
            sun_distance_au: 1.3,
            start_et_s: 1000.0,
            step_s: 60.0,
        }
    }

    #[test]
    fn distances_that_overflow_the_derived_geometry_are_refused() {
        let e = orbit(&OrbitParams { radius_km: 1e300, ..orbit_params() }).unwrap_err();
        assert!(e.is_input() && e.to_string().contains("frame 0") && e.to_string().contains("camera"), "{e}");
        let e = orbit(&OrbitParams { sun_distance_au: 1e300, ..orbit_params() }).unwrap_err();
        assert!(e.to_string().contains("the Sun"), "{e}");
    }

    /// Writes and re-reads a generated trajectory: it passes every check a file gets.
    fn through_a_file(t: &Trajectory) -> Trajectory {
        let mut out = Vec::new();
        write_csv(t, &mut out).unwrap();
        let mut back = parse_csv(std::str::from_utf8(&out).unwrap(), &t.source).unwrap();
        back.rows.iter_mut().for_each(|r| r.line = 0);
        back
    }

    #[test]
    fn a_spinning_body_turns_prograde_and_the_sun_turns_back_about_it() {
        // 360 deg/day: after 6 h a point fixed on the body at longitude 0 is at +90 deg in W,
        // and the Sun's body-frame direction has turned by -90 deg (its sub-solar longitude
        // falls); frame 0 keeps W as the body frame; no spin leaves the rows alone.
        let traj = orbit(&OrbitParams { frames: 4, step_s: 21_600.0, ..orbit_params() }).unwrap();
        let plain = traj.clone();
        let spun = with_spin(traj, 360.0).unwrap();
        let q1 = spun.rows[1].body_from_w.unwrap();
        assert!((q1.inverse() * DVec3::X - DVec3::Y).length() < 1e-12);
        let sun_w = spun.rows[1].sun_w_km.normalize();
        let sun_body = q1 * sun_w;
        let lon = |v: DVec3| v.y.atan2(v.x).to_degrees();
        let turned = (lon(sun_body) - lon(sun_w) + 540.0).rem_euclid(360.0) - 180.0;
        assert!((turned + 90.0).abs() < 1e-9, "{turned}");
        assert!(spun.rows[0].body_from_w.unwrap().angle_between(DQuat::IDENTITY) < 1e-12);
        assert_eq!(with_spin(plain.clone(), 0.0).unwrap().rows[1].body_from_w, None);
        assert!(with_spin(plain, f64::NAN).is_err());
    }

    #[test]
    fn orbit_is_a_circle_with_the_phase_law() {
        for (inc, phase, frames) in [(30.0, 40.0, 36), (-60.0, 0.0, 7), (120.0, 150.0, 10), (180.0, 5.0, 1)] {
            let p = OrbitParams { inclination_deg: inc, phase_deg: phase, frames, ..orbit_params() };
            let t = orbit(&p).unwrap();
            assert_eq!(t.rows.len(), frames);
            assert_eq!(t.source, "trajectory orbit");
            let phase0 = phase_deg(&t.rows[0]);
            assert!((phase0 - phase).abs() < 1e-9, "{phase0} vs {phase}");
            for (k, r) in t.rows.iter().enumerate() {
                assert_eq!(r.frame, k as u64);
                assert!((r.cam_w_km.length() / 7.5 - 1.0).abs() < 1e-9);
                assert!((r.sun_w_km.length() / (1.3 * AU_KM) - 1.0).abs() < 1e-12);
                let theta = TAU * k as f64 / frames as f64;
                let expect = (phase.to_radians().cos() * theta.cos()).acos().to_degrees();
                assert!((phase_deg(r) - expect).abs() < 1e-9, "frame {k}: {} vs {expect}", phase_deg(r));
                // Frame 0 is the extreme: the minimum up to 90 deg, the maximum beyond.
                if phase <= 90.0 {
                    assert!(phase_deg(r) >= phase0 - 1e-9);
                } else {
                    assert!(phase_deg(r) <= phase0 + 1e-9);
                }
                assert_eq!(r.time, Some(TimeTag::Et(1000.0 + 60.0 * k as f64)));
                assert!(r.cam_from_w.is_none() && r.body_from_w.is_none());
            }
            assert_eq!(through_a_file(&t), t);
        }
    }

    #[test]
    fn orbit_starts_at_the_node_and_tilts_by_the_inclination() {
        for inc in [0.0, 30.0, -45.0, 90.0, 135.0, -180.0] {
            let t = orbit(&OrbitParams { inclination_deg: inc, frames: 8, ..orbit_params() }).unwrap();
            let (p0, p1, p2) = (t.rows[0].cam_w_km, t.rows[1].cam_w_km, t.rows[2].cam_w_km);
            assert!((p0 - DVec3::new(7.5, 0.0, 0.0)).length() < 1e-12);
            // Prograde about the normal: p0 x p1 is along n_hat; a quarter turn on is (0, cos i, sin i).
            let normal = p0.cross(p1).normalize();
            // The Sun along cos(phase) p0_hat + sin(phase) n_hat (phase 40 deg here).
            let (sp, cp) = 40f64.to_radians().sin_cos();
            let sun_hat = t.rows[0].sun_w_km / (1.3 * AU_KM);
            assert!((sun_hat - (cp * DVec3::X + sp * normal)).length() < 1e-12, "{inc}");
            assert!((angle_deg(normal, DVec3::Z) - f64::abs(inc)).abs() < 1e-9, "{inc}");
            let (s, c) = f64::to_radians(inc).sin_cos();
            assert!((p2 / 7.5 - DVec3::new(0.0, c, s)).length() < 1e-12, "{inc}");
        }
    }

    #[test]
    fn terminator_orbit_keeps_the_phase_at_90() {
        let t = orbit(&OrbitParams { phase_deg: 90.0, inclination_deg: 70.0, frames: 25, ..orbit_params() }).unwrap();
        for r in &t.rows {
            assert!((phase_deg(r) - 90.0).abs() < 1e-9);
        }
    }

    #[test]
    fn flyby_closest_in_the_middle_and_symmetric() {
        let p = FlybyParams {
            closest_approach_km: 12.0,
            speed_km_s: 3.7,
            duration_s: 100.0,
            frames: 11,
            phase_deg: 65.0,
            sun_distance_au: 2.0,
            start_et_s: -50.0,
        };
        let t = flyby(&p).unwrap();
        let r: Vec<f64> = t.rows.iter().map(|r| r.cam_w_km.length()).collect();
        assert_eq!(r[5], 12.0);
        assert!((phase_deg(&t.rows[5]) - 65.0).abs() < 1e-9);
        for k in 0..11 {
            assert_eq!(r[k], r[10 - k]);
            assert!(r[k] >= 12.0);
        }
        // Endpoints at +-duration/2: range sqrt(d^2 + (v T/2)^2); et from the window start.
        assert!((r[0] - (12.0f64.powi(2) + (3.7f64 * 50.0).powi(2)).sqrt()).abs() < 1e-9);
        assert!(t.rows[0].cam_w_km.y < 0.0 && t.rows[10].cam_w_km.y > 0.0);
        let (sp, cp) = 65f64.to_radians().sin_cos();
        for row in &t.rows {
            assert!((row.sun_w_km / (2.0 * AU_KM) - DVec3::new(cp, 0.0, sp)).length() < 1e-12);
        }
        assert_eq!(t.rows[0].time.as_ref().unwrap().et_s(), -50.0);
        assert_eq!(t.rows[5].time.as_ref().unwrap().et_s(), 0.0);
        assert_eq!(t.rows[10].time.as_ref().unwrap().et_s(), 50.0);
        assert_eq!(through_a_file(&t), t);
        let one = flyby(&FlybyParams { frames: 1, ..p }).unwrap();
        assert_eq!(one.rows[0].cam_w_km, DVec3::new(12.0, 0.0, 0.0));
    }

    fn approach_params(spacing: Spacing) -> ApproachParams {
        ApproachParams {
            from_km: 1000.0,
            to_km: 10.0,
            frames: 9,
            phase_deg: 25.0,
            speed_km_s: 0.5,
            spacing,
            sun_distance_au: 1.0,
            start_et_s: 5.0,
        }
    }

    #[test]
    fn approach_ranges_are_exact_at_the_ends_and_evenly_spaced() {
        for spacing in [Spacing::Geometric, Spacing::Linear] {
            let t = approach(&approach_params(spacing)).unwrap();
            let r: Vec<f64> = t.rows.iter().map(|r| r.cam_w_km.length()).collect();
            assert_eq!((r[0], r[8]), (1000.0, 10.0));
            for k in 1..8 {
                match spacing {
                    Spacing::Geometric => assert!((r[k + 1] / r[k] - r[1] / r[0]).abs() < 1e-12),
                    Spacing::Linear => assert!(((r[k + 1] - r[k]) - (r[1] - r[0])).abs() < 1e-9),
                }
            }
            let (sp, cp) = 25f64.to_radians().sin_cos();
            for (row, range) in t.rows.iter().zip(&r) {
                assert!((row.sun_w_km / AU_KM - DVec3::new(cp, 0.0, sp)).length() < 1e-12);
                assert!((phase_deg(row) - 25.0).abs() < 1e-9);
                assert_eq!(row.cam_w_km.y, 0.0);
                assert_eq!(row.time.as_ref().unwrap().et_s(), 5.0 + (1000.0 - range) / 0.5);
            }
            assert_eq!(through_a_file(&t), t);
        }
        let second = approach(&approach_params(Spacing::Geometric)).unwrap().rows[1].cam_w_km.x;
        assert!((second - 1000.0 * 0.01f64.powf(1.0 / 8.0)).abs() < 1e-9);
        let one = approach(&ApproachParams { frames: 1, ..approach_params(Spacing::Geometric) }).unwrap();
        assert_eq!(one.rows.len(), 1);
        assert_eq!(one.rows[0].cam_w_km.x, 1000.0);
        assert_eq!("linear".parse::<Spacing>(), Ok(Spacing::Linear));
        assert_eq!(Spacing::default(), Spacing::Geometric);
        assert!("log".parse::<Spacing>().is_err());
    }

    /// The error is an input error from `source` at `flag`.
    fn expect_err(r: Result<Trajectory>, source: &str, flag: &str) {
        let err = r.unwrap_err();
        assert!(err.is_input(), "{err}");
        let msg = err.to_string();
        assert!(msg.starts_with(&format!("{source}: {flag}: ")), "wanted {flag}: {msg}");
    }

    #[test]
    fn bad_parameters_are_input_errors_naming_the_flag() {
        let o = orbit_params();
        let src = "trajectory orbit";
        expect_err(orbit(&OrbitParams { radius_km: 0.0, ..o.clone() }), src, "--radius-km");
        expect_err(orbit(&OrbitParams { radius_km: f64::NAN, ..o.clone() }), src, "--radius-km");
        expect_err(orbit(&OrbitParams { inclination_deg: 180.5, ..o.clone() }), src, "--inclination-deg");
        expect_err(orbit(&OrbitParams { inclination_deg: -181.0, ..o.clone() }), src, "--inclination-deg");
        assert!(orbit(&OrbitParams { inclination_deg: -180.0, ..o.clone() }).is_ok());
        expect_err(orbit(&OrbitParams { phase_deg: 180.0, ..o.clone() }), src, "--phase-deg");
        expect_err(orbit(&OrbitParams { phase_deg: -1.0, ..o.clone() }), src, "--phase-deg");
        expect_err(orbit(&OrbitParams { frames: 0, ..o.clone() }), src, "--frames");
        expect_err(orbit(&OrbitParams { sun_distance_au: 0.0, ..o.clone() }), src, "--sun-distance-au");
        expect_err(orbit(&OrbitParams { step_s: -1.0, ..o.clone() }), src, "--step-s");
        expect_err(orbit(&OrbitParams { start_et_s: f64::INFINITY, ..o }), src, "--start-et-s");

        let f = FlybyParams {
            closest_approach_km: 1.0,
            speed_km_s: 1.0,
            duration_s: 1.0,
            frames: 3,
            phase_deg: 0.0,
            sun_distance_au: 1.0,
            start_et_s: 0.0,
        };
        let src = "trajectory flyby";
        expect_err(flyby(&FlybyParams { closest_approach_km: -1.0, ..f.clone() }), src, "--closest-approach-km");
        expect_err(flyby(&FlybyParams { speed_km_s: 0.0, ..f.clone() }), src, "--speed-km-s");
        expect_err(flyby(&FlybyParams { duration_s: 0.0, ..f.clone() }), src, "--duration-s");
        expect_err(flyby(&FlybyParams { frames: 0, ..f.clone() }), src, "--frames");
        expect_err(flyby(&FlybyParams { phase_deg: 200.0, ..f.clone() }), src, "--phase-deg");
        expect_err(flyby(&FlybyParams { sun_distance_au: -2.0, ..f }), src, "--sun-distance-au");

        let a = approach_params(Spacing::Linear);
        let src = "trajectory approach";
        expect_err(approach(&ApproachParams { from_km: 0.0, ..a.clone() }), src, "--from-km");
        expect_err(approach(&ApproachParams { to_km: -5.0, ..a.clone() }), src, "--to-km");
        expect_err(approach(&ApproachParams { frames: 0, ..a.clone() }), src, "--frames");
        expect_err(approach(&ApproachParams { speed_km_s: f64::INFINITY, ..a.clone() }), src, "--speed-km-s");
        expect_err(approach(&ApproachParams { phase_deg: f64::NAN, ..a.clone() }), src, "--phase-deg");
        expect_err(approach(&ApproachParams { sun_distance_au: 0.0, ..a }), src, "--sun-distance-au");
    }
}
