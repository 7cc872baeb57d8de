//! Gaskell SUMFILEs (stereophotoclinometry, SPC): one image's geometry in the body-fixed
//! frame as text, each line a few numbers followed by their names.
//!
//! ```text
//! M605862153F5                                     image name
//! 2019 MAR 14 19:01:23.961                         UTC
//!   1024  1024  3000 65535        NPX, NLN, THRSH  samples, lines
//!   125.196  513.0  513.0         MMFL, CTR        focal length (mm), optical centre (sample, line)
//!   x y z                         SCOBJ            spacecraft to body centre, body frame, km
//!   x y z                         CX / CY / CZ     camera axes in the body frame (CZ the boresight)
//!   x y z                         SZ               unit vector to the Sun, body frame
//!   k11 k12 k13 k21 k22 k23       K-MATRIX         mm to px: sample = K11 x + K12 y + K13 + CTR1
//!   d1 d2 d3 d4                   DISTORTION
//! ```
//!
//! Numbers may carry Fortran `D` exponents. Lines are counted bottom-up (K22 < 0 with CY up
//! the display); [`Sumfile`] keeps the numbers as written, the camera they make is the SPC
//! product's (`instruments::spc_sumfile`).

use glam::DVec3;

use crate::error::{Error, Result};

/// A SUMFILE's numbers as written: body frame, km, mm, pixels 1-based.
#[derive(Debug, Clone, PartialEq)]
pub struct Sumfile {
    /// Line 1: the image's name (`M605862153F5`).
    pub image_name: String,
    /// Line 2 as ISO-8601 UTC (`2019-03-14T19:01:23.961`).
    pub time_utc: String,
    /// `NPX, NLN`: samples and lines.
    pub size: [f64; 2],
    /// `MMFL`: focal length, mm.
    pub mmfl_mm: f64,
    /// `CTR`: optical centre, (sample, line), 1-based, lines bottom-up.
    pub ctr: [f64; 2],
    /// `SCOBJ`: spacecraft to body centre, body frame, km.
    pub scobj_km: DVec3,
    /// `CX`, `CY`, `CZ`: the camera axes in the body frame (CZ the boresight).
    pub cx: DVec3,
    pub cy: DVec3,
    pub cz: DVec3,
    /// `SZ`: towards the Sun, body frame (unit as written).
    pub sz: DVec3,
    /// `K-MATRIX`: K11 K12 K13 K21 K22 K23, mm to px.
    pub k: [f64; 6],
    /// `DISTORTION`, where the file has the line.
    pub distortion: Option<Vec<f64>>,
}

/// Whether the text looks like a SUMFILE (a `SCOBJ` line among the first ten).
pub fn is_sumfile(bytes: &[u8]) -> bool {
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(2048)]);
    head.lines().take(10).any(|l| l.trim_end().ends_with("SCOBJ"))
}

const MONTHS: [&str; 12] = ["JAN", "FEB", "MAR", "APR", "MAY", "JUN", "JUL", "AUG", "SEP", "OCT", "NOV", "DEC"];

/// `2019 MAR 14 19:01:23.961` as ISO-8601.
fn iso_time(s: &str) -> Option<String> {
    let p: Vec<&str> = s.split_whitespace().collect();
    let [y, m, d, t] = p.as_slice() else { return None };
    let month = MONTHS.iter().position(|n| n.eq_ignore_ascii_case(m))? + 1;
    let (y, d): (u32, u32) = (y.parse().ok()?, d.parse().ok()?);
    Some(format!("{y:04}-{month:02}-{d:02}T{t}"))
}

/// Parses a SUMFILE; `src` names it in errors, which give the line or keyword.
pub fn parse(src: &str, bytes: &[u8]) -> Result<Sumfile> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let at = e.valid_up_to();
        let line = bytes[..at].iter().filter(|&&c| c == b'\n').count() + 1;
        Error::input_at(src, format!("line {line}, byte {at}"), "a SUMFILE is text; this is not UTF-8")
    })?;
    let lines: Vec<&str> = text.lines().collect();
    let bad = |line: usize, what: &str| Error::input_at(src, format!("line {line}"), what.to_string());
    if lines.len() < 2 {
        return Err(bad(1, "expected the image name and the time on the first two lines"));
    }
    let image_name = lines[0].trim().to_string();
    let time_utc = iso_time(lines[1]).ok_or_else(|| {
        bad(2, &format!("expected a UTC time like `2019 MAR 14 19:01:23.961`, got `{}`", lines[1].trim()))
    })?;
    // Numbers of the line whose names end with `label`.
    let field = |label: &str, count: usize| -> Result<Vec<f64>> {
        let (i, l) = lines
            .iter()
            .enumerate()
            .find(|(_, l)| l.trim_end().ends_with(label))
            .ok_or_else(|| Error::input_at(src, format!("keyword {label}"), "missing"))?;
        let nums: Vec<f64> =
            l.split_whitespace().map_while(|t| t.replace(['D', 'd'], "E").parse::<f64>().ok()).collect();
        if nums.len() < count || nums.iter().any(|v| !v.is_finite()) {
            return Err(Error::input_at(
                src,
                format!("line {}, keyword {label}", i + 1),
                format!("expected {count} numbers before `{label}`, got `{}`", l.trim()),
            ));
        }
        Ok(nums)
    };
    let v3 = |label: &str| -> Result<DVec3> {
        let n = field(label, 3)?;
        Ok(DVec3::new(n[0], n[1], n[2]))
    };
    let size = field("NPX, NLN, THRSH", 2)?;
    let mmfl_ctr = field("MMFL, CTR", 3)?;
    let scobj_km = v3("SCOBJ")?;
    let (cx, cy, cz, sz) = (v3("CX")?, v3("CY")?, v3("CZ")?, v3("SZ")?);
    let k = field("K-MATRIX", 6)?;
    let distortion = field("DISTORTION", 4).ok();
    Ok(Sumfile {
        image_name,
        time_utc,
        size: [size[0], size[1]],
        mmfl_mm: mmfl_ctr[0],
        ctr: [mmfl_ctr[1], mmfl_ctr[2]],
        scobj_km,
        cx,
        cy,
        cz,
        sz,
        k: [k[0], k[1], k[2], k[3], k[4], k[5]],
        distortion,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_sumfile_parses_as_written() {
        let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/data/real/M605862153F5.SUM")).unwrap();
        assert!(is_sumfile(&bytes));
        let s = parse("M605862153F5.SUM", &bytes).unwrap();
        assert_eq!(s.image_name, "M605862153F5");
        assert_eq!(s.time_utc, "2019-03-14T19:01:23.961");
        assert_eq!(s.size, [1024.0, 1024.0]);
        assert!(s.k[4] < 0.0, "lines count bottom-up");
        assert!((s.cx.cross(s.cy) - s.cz).length() < 1e-6);
    }
}
