//! Trajectories: where the camera and the Sun are, frame by frame.
//!
//! A trajectory is a list of rows, one per frame, written in a frame **W** (see
//! [`crate::geometry::frames`]): camera and Sun positions relative to the body centre (km, W),
//! optionally the camera attitude `cam_from_w` and the body attitude `body_from_w`. Without body
//! attitude W is the body-fixed frame. Rows come from a CSV file ([`csv`]) or from a generator
//! ([`generate`]); both give the same [`Trajectory`], and [`TrajectoryRow::pose`] turns a row
//! into the body-frame [`FramePose`] the renderer uses.

pub mod csv;
pub mod generate;
pub mod motion;

use glam::{DQuat, DVec3};
use hifitime::{Epoch, TimeScale, Unit};

use crate::geometry::frames::FramePose;

/// When a frame is taken.
#[derive(Debug, Clone, PartialEq)]
pub enum TimeTag {
    /// An ISO-8601 UTC time (`time` column), kept as written (surrounding blanks trimmed) so
    /// frames.csv can repeat it, with its value in seconds past J2000 TDB.
    Iso { text: String, et_s: f64 },
    /// Seconds past J2000 TDB (`et` column, SPICE's ephemeris time).
    Et(f64),
}

impl TimeTag {
    /// An ISO-8601 UTC time; see [`parse_iso_utc`] for the forms accepted.
    pub fn from_iso(text: &str) -> Result<TimeTag, String> {
        let text = text.trim();
        Ok(TimeTag::Iso { text: text.to_string(), et_s: parse_iso_utc(text)? })
    }

    /// Seconds past J2000 TDB.
    pub fn et_s(&self) -> f64 {
        match self {
            TimeTag::Iso { et_s, .. } => *et_s,
            TimeTag::Et(et) => *et,
        }
    }

    /// The ISO text as written, or the et value in Rust's shortest round-trip form.
    pub fn as_text(&self) -> String {
        match self {
            TimeTag::Iso { text, .. } => text.clone(),
            TimeTag::Et(et) => format_f64(*et),
        }
    }
}

/// One frame of a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryRow {
    pub frame: u64,
    /// 1-based line of this row in the source file (0 for generated rows).
    pub line: usize,
    pub time: Option<TimeTag>,
    /// Camera centre relative to the body centre, W, km.
    pub cam_w_km: DVec3,
    /// Sun centre relative to the body centre, W, km.
    pub sun_w_km: DVec3,
    /// v_cam = cam_from_w * v_W; None: look at the body centre. Kept as written (unit within
    /// 1e-6, sign as in the file); [`TrajectoryRow::pose`] normalises it.
    pub cam_from_w: Option<DQuat>,
    /// v_body = body_from_w * v_W; None: W is the body frame. Kept as written, like `cam_from_w`.
    pub body_from_w: Option<DQuat>,
    pub exposure_s: Option<f64>,
    /// Values of the x_ columns, in Trajectory::extra_columns order, as written.
    pub extras: Vec<String>,
}

impl TrajectoryRow {
    /// Where everything is for this frame, in the body frame. Quaternions are normalised first:
    /// a file's are unit only to 1e-6, and rotating the Sun (1 AU away) by a quaternion of norm
    /// 1 + 1e-6 would move it by about 300 km.
    pub fn pose(&self) -> FramePose {
        FramePose::from_w(
            self.cam_w_km,
            self.sun_w_km,
            self.cam_from_w.map(DQuat::normalize),
            self.body_from_w.map(DQuat::normalize),
        )
    }
}

/// How far from 1 a quaternion's norm may be.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// A scalar-first quaternion (Hamilton, `w, x, y, z`) of finite components, unit within
/// [`UNIT_TOLERANCE`], kept as written; Err says what is wrong.
pub fn unit_quaternion(wxyz: [f64; 4]) -> Result<DQuat, String> {
    if wxyz.iter().any(|v| !v.is_finite()) {
        return Err(format!("expected four finite numbers w, x, y, z, got {wxyz:?}"));
    }
    let norm = wxyz.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(format!("quaternion norm {norm:.9} is not 1 (within {UNIT_TOLERANCE:e})"));
    }
    Ok(crate::geometry::frames::quat_from_wxyz(wxyz))
}

/// Which of a row's positions a [`check_positions`] failure is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Positions {
    Camera,
    Sun,
    Both,
}

/// Checks what the renderer derives from a row's positions (W, km, relative to the body
/// centre): the camera's and the Sun's ranges (non-zero) and unit directions, and the length
/// of the camera-to-Sun vector, must all be finite. Every input may be finite while these are not (a
/// camera at 1e308 km has an infinite squared range, one at 1e-200 km a zero one, and so no
/// direction): Err names the position and the quantity.
pub fn check_positions(cam_w_km: DVec3, sun_w_km: DVec3) -> Result<(), (Positions, String)> {
    let derived = |v: DVec3| {
        let r2 = v.length_squared();
        let dir = v / r2.sqrt();
        r2.is_finite() && r2 > 0.0 && dir.is_finite()
    };
    let show = |v: DVec3| format!("({:e}, {:e}, {:e}) km", v.x, v.y, v.z);
    let why = "expected a position whose range and direction are finite (|r| between about 1e-150 and 1e150 km)";
    if !derived(cam_w_km) {
        let m = format!(
            "the camera at {}: its range or direction from the body centre is not a finite number; {why}",
            show(cam_w_km)
        );
        return Err((Positions::Camera, m));
    }
    if !derived(sun_w_km) {
        let m = format!(
            "the Sun at {}: its range or direction from the body centre is not a finite number; {why}",
            show(sun_w_km)
        );
        return Err((Positions::Sun, m));
    }
    if !(sun_w_km - cam_w_km).length_squared().is_finite() {
        let m = format!(
            "the camera at {} and the Sun at {}: the camera-to-Sun vector's length is not a finite number; {why}",
            show(cam_w_km),
            show(sun_w_km)
        );
        return Err((Positions::Both, m));
    }
    Ok(())
}

/// A whole trajectory, as read from `source` (a file name, or `trajectory orbit` and the like
/// for generated ones).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub source: String,
    pub rows: Vec<TrajectoryRow>,
    /// Names of the user's `x_` columns, in the order of the file's header.
    pub extra_columns: Vec<String>,
}

/// A float in Rust's shortest round-trip form (`1.0`, `0.30000000000000004`, `1e-300`):
/// parsing it back gives the same bits.
pub(crate) fn format_f64(v: f64) -> String {
    format!("{v:?}")
}

/// Seconds past J2000 TDB of an ISO-8601 UTC time.
///
/// Accepted: `YYYY-MM-DDThh:mm:ss`, optionally followed by a fraction of a second (`.` and
/// digits; digits past the ninth, below a nanosecond, are ignored) and by `Z`, ` UTC` or an
/// offset `+hh:mm` / `-hh:mm`. `T` may be a space. No zone means UTC. A leap second
/// (`23:59:60`) is accepted on the days that had one, in UTC only. The conversion to TDB is
/// hifitime's SPICE-compatible ET: `2000-01-01T12:00:00Z` is 64.183927284 s (32 leap seconds
/// plus 32.184 s TT-TAI, less TDB-TT's 72.7 µs on that day). The text is parsed here, not by
/// hifitime's `Epoch::from_str`, which also takes JD, MJD and other time scales, shifts a time
/// with a fraction and an offset wrongly, and puts `23:59:60` on `23:59:59`.
pub fn parse_iso_utc(text: &str) -> Result<f64, String> {
    let bad =
        |why: &str| format!("expected an ISO-8601 UTC time like \"2024-05-01T12:00:00.000Z\", got {text:?} ({why})");
    let mut cur = Cursor { s: text.trim().as_bytes(), i: 0 };
    let year = cur.digits(4).ok_or_else(|| bad("year"))?;
    cur.expect(b"-").ok_or_else(|| bad("date"))?;
    let month = cur.digits(2).ok_or_else(|| bad("month"))?;
    cur.expect(b"-").ok_or_else(|| bad("date"))?;
    let day = cur.digits(2).ok_or_else(|| bad("day"))?;
    cur.expect_any(b"Tt ").ok_or_else(|| bad("no time of day"))?;
    let hour = cur.digits(2).ok_or_else(|| bad("hour"))?;
    cur.expect(b":").ok_or_else(|| bad("time"))?;
    let minute = cur.digits(2).ok_or_else(|| bad("minute"))?;
    cur.expect(b":").ok_or_else(|| bad("time"))?;
    let second = cur.digits(2).ok_or_else(|| bad("second"))?;
    let mut nanos = 0u32;
    if cur.expect(b".").is_some() {
        let start = cur.i;
        while cur.peek().is_some_and(|c| c.is_ascii_digit()) {
            if cur.i - start < 9 {
                nanos = nanos * 10 + u32::from(cur.s[cur.i] - b'0');
            }
            cur.i += 1;
        }
        if cur.i == start {
            return Err(bad("no digits after the decimal point"));
        }
        for _ in (cur.i - start)..9 {
            nanos *= 10;
        }
    }
    // Offset of the written time from UTC, in minutes.
    let offset_min: i64 = match cur.rest() {
        b"" | b"Z" | b"z" | b" UTC" => 0,
        &[sign @ (b'+' | b'-'), ..] => {
            cur.i += 1;
            let h = cur.digits(2).ok_or_else(|| bad("zone offset"))?;
            cur.expect(b":").ok_or_else(|| bad("zone offset"))?;
            let m = cur.digits(2).ok_or_else(|| bad("zone offset"))?;
            if !cur.rest().is_empty() || h > 23 || m > 59 {
                return Err(bad("zone offset"));
            }
            let minutes = i64::from(h * 60 + m);
            if sign == b'-' { -minutes } else { minutes }
        }
        _ => return Err(bad("unexpected text after the seconds")),
    };
    if hour > 23 || minute > 59 || second > 60 {
        return Err(bad("time of day out of range"));
    }
    if second == 60 && offset_min != 0 {
        return Err(bad("a leap second is accepted in UTC only"));
    }
    let local = |sec: u32| {
        Epoch::maybe_from_gregorian_utc(year as i32, month as u8, day as u8, hour as u8, minute as u8, sec as u8, nanos)
            .map_err(|_| bad("no such date or time"))
    };
    // hifitime validates 23:59:60 but places it on 23:59:59; it is one TAI second later.
    let epoch = local(second)?;
    let epoch = if second == 60 { local(59)?.to_time_scale(TimeScale::TAI) + Unit::Second * 1 } else { epoch };
    // UTC epochs add in calendar time, so a local time shifts to UTC by the plain offset.
    Ok((epoch - Unit::Minute * offset_min).to_et_seconds())
}

/// A reader over the bytes of an ISO time.
struct Cursor<'a> {
    s: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn rest(&self) -> &[u8] {
        &self.s[self.i..]
    }

    /// Exactly `n` ASCII digits as a number.
    fn digits(&mut self, n: usize) -> Option<u32> {
        let d = self.s.get(self.i..self.i + n)?;
        if !d.iter().all(u8::is_ascii_digit) {
            return None;
        }
        self.i += n;
        Some(d.iter().fold(0, |acc, c| acc * 10 + u32::from(c - b'0')))
    }

    fn expect(&mut self, lit: &[u8]) -> Option<()> {
        self.rest().starts_with(lit).then(|| self.i += lit.len())
    }

    fn expect_any(&mut self, one_of: &[u8]) -> Option<()> {
        let c = self.peek()?;
        one_of.contains(&c).then(|| self.i += 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn j2000_noon_utc_is_64_184_s_less_tdb_tt() {
        // 32 leap seconds + 32.184 s (TT - TAI) = 64.184 s; TDB - TT on 2000-01-01 is about
        // -72.7 microseconds, and hifitime's SPICE ET model gives 64.183927284 s.
        let et = parse_iso_utc("2000-01-01T12:00:00Z").unwrap();
        assert!((et - 64.183_927_284).abs() < 1e-9, "{et}");
        for same in [
            "2000-01-01T12:00:00",
            "2000-01-01 12:00:00",
            "2000-01-01t12:00:00 UTC",
            "2000-01-01T13:30:00+01:30",
            "2000-01-01T11:00:00.000-01:00",
        ] {
            assert_eq!(parse_iso_utc(same).unwrap(), et, "{same}");
        }
    }

    #[test]
    fn fractions_offsets_and_leap_seconds() {
        let base = parse_iso_utc("2000-01-01T12:00:00Z").unwrap();
        let half = parse_iso_utc("2000-01-01T12:00:00.5Z").unwrap();
        assert!((half - base - 0.5).abs() < 1e-9);
        let ns = parse_iso_utc("2000-01-01T12:00:00.1234567891234Z").unwrap();
        assert!((ns - base - 0.123_456_789).abs() < 1e-9);
        // A fraction with an offset (hifitime's own parser gets this one wrong).
        let off = parse_iso_utc("2000-01-01T13:00:00.5+01:00").unwrap();
        assert!((off - half).abs() < 1e-9);
        // The leap second at the end of 2016: 23:59:59, :60 and 00:00:00 are one second apart,
        // also across the offset.
        let s59 = parse_iso_utc("2016-12-31T23:59:59Z").unwrap();
        let s60 = parse_iso_utc("2016-12-31T23:59:60Z").unwrap();
        let s00 = parse_iso_utc("2017-01-01T00:00:00Z").unwrap();
        assert!((s60 - s59 - 1.0).abs() < 1e-6 && (s00 - s60 - 1.0).abs() < 1e-6);
        let local = parse_iso_utc("2017-01-01T00:30:00+01:00").unwrap();
        assert_eq!(local, parse_iso_utc("2016-12-31T23:30:00Z").unwrap());
    }

    #[test]
    fn malformed_times_are_refused() {
        for bad in [
            "",
            "2000-01-01",
            "2000-01-01T12:00",
            "2000-1-01T12:00:00",
            "2000-02-30T00:00:00",
            "2000-01-01T24:00:00",
            "2000-01-01T12:60:00",
            "2000-01-01T12:00:00.",
            "2000-01-01T12:00:00 TDB",
            "2000-01-01T12:00:00+1:00",
            "2001-12-31T23:59:60Z",
            "2016-12-31T23:59:60+00:30",
            "JD 2451545.0 UTC",
            "SEC 0.5 TAI",
        ] {
            assert!(parse_iso_utc(bad).is_err(), "{bad}");
        }
        assert!(parse_iso_utc("2000-01-01T12:00:00.12345678901").is_ok());
        let msg = parse_iso_utc("yesterday").unwrap_err();
        assert!(msg.contains("\"yesterday\""), "{msg}");
    }

    #[test]
    fn time_tags_print_as_written_or_round_trip() {
        let t = TimeTag::from_iso(" 2000-01-01T12:00:00.000Z ").unwrap();
        assert_eq!(t.as_text(), "2000-01-01T12:00:00.000Z");
        assert!((t.et_s() - 64.183_927_284).abs() < 1e-9);
        let v = 0.1 + 0.2;
        assert_eq!(TimeTag::Et(v).as_text().parse::<f64>().unwrap(), v);
        assert_eq!(TimeTag::Et(1e-300).as_text(), "1e-300");
        assert_eq!(TimeTag::Et(v).et_s(), v);
    }

    #[test]
    fn pose_normalises_file_quaternions() {
        let q = DQuat::from_rotation_z(0.4) * (1.0 + 9e-7);
        let row = TrajectoryRow {
            frame: 0,
            line: 0,
            time: None,
            cam_w_km: DVec3::new(10.0, 0.0, 0.0),
            sun_w_km: DVec3::new(crate::geometry::frames::AU_KM, 0.0, 0.0),
            cam_from_w: None,
            body_from_w: Some(q),
            exposure_s: None,
            extras: vec![],
        };
        let p = row.pose();
        assert!((p.sun_range_km() - crate::geometry::frames::AU_KM).abs() < 1e-3);
        assert!((p.range_km() - 10.0).abs() < 1e-12);
    }
}
