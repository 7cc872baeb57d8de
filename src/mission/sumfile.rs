//! Gaskell SUMFILEs (stereophotoclinometry, SPC): one image's geometry in the body-fixed
//! frame, each line a few numbers followed by their names.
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
//! Lines count bottom-up (K22 < 0 with CY up the display), so in display order (row 0 at the
//! top) the OpenCV camera is x = CX, y = CY, z = CZ, with fx = MMFL K11, fy = -MMFL K22,
//! cx = CTR1 - 1 + K13, cy = NLN - CTR2 - K23 (CTR 1-based). The MapCam header's J2000
//! attitude and the Bennu rotation preset agree with that to 0.001 deg (tested). SUMFILEs give
//! the Sun's direction only: its distance comes from the image header when both are imported,
//! else 1 au (said in the notes).

use std::path::Path;

use glam::DVec3;

use super::observation::{Frame, Instrument, Observation};
use super::rotation::from_rows;
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::geometry::frames::AU_KM;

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

pub fn read(path: &Path, bytes: &[u8]) -> Result<Observation> {
    let src = path.display().to_string();
    let text = std::str::from_utf8(bytes).map_err(|_| Error::input(&src, "a SUMFILE is text; this is not UTF-8"))?;
    let lines: Vec<&str> = text.lines().collect();
    let bad = |line: usize, what: &str| Error::input_at(&src, format!("line {line}"), what.to_string());
    if lines.len() < 2 {
        return Err(bad(1, "expected the image name and the time on the first two lines"));
    }
    let name = lines[0].trim().to_string();
    let time = iso_time(lines[1]).ok_or_else(|| {
        bad(2, &format!("expected a UTC time like `2019 MAR 14 19:01:23.961`, got `{}`", lines[1].trim()))
    })?;
    // Numbers of the line whose names end with `label`.
    let field = |label: &str, count: usize| -> Result<Vec<f64>> {
        let (i, l) = lines
            .iter()
            .enumerate()
            .find(|(_, l)| l.trim_end().ends_with(label))
            .ok_or_else(|| Error::input_at(&src, format!("keyword {label}"), "missing"))?;
        let nums: Vec<f64> =
            l.split_whitespace().map_while(|t| t.replace(['D', 'd'], "E").parse::<f64>().ok()).collect();
        if nums.len() < count || nums.iter().any(|v| !v.is_finite()) {
            return Err(Error::input_at(
                &src,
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
    let (npx, nln) = (size[0], size[1]);
    let mmfl_ctr = field("MMFL, CTR", 3)?;
    let scobj = v3("SCOBJ")?;
    let (cx, cy, cz, sz) = (v3("CX")?, v3("CY")?, v3("CZ")?, v3("SZ")?);
    let k = field("K-MATRIX", 6)?;
    let dist = field("DISTORTION", 4).ok();

    let mut o = Observation::new(&src, Instrument::Other(format!("SUMFILE {name}")), Frame::Body);
    if name.starts_with('M') || name.starts_with('P') || name.starts_with('S') {
        // OSIRIS-REx OCAMS image names: M (MapCam), P (PolyCam), S (SamCam).
        if name.starts_with('M') {
            o.instrument = Instrument::OrexMapcam;
        }
    }
    o.et_s = Some(crate::trajectory::parse_iso_utc(&time).map_err(|m| bad(2, &m))?);
    o.time_utc = Some(time);
    o.sc_to_target_km = Some(scobj);
    o.sc_to_sun_km = Some(sz.normalize() * AU_KM + scobj);
    o.notes.push("SUMFILE: Sun distance 1 au (a SUMFILE gives its direction only)".into());
    let axes_ok = [cx, cy, cz].iter().all(|a| (a.length() - 1.0).abs() < 1e-6)
        && cx.dot(cy).abs() < 1e-6
        && (cx.cross(cy) - cz).length() < 1e-6;
    if !axes_ok {
        return Err(Error::input_at(
            &src,
            "keyword CX, CY, CZ",
            "expected a right-handed orthonormal triad (CX x CY = CZ)",
        ));
    }
    o.cam_from_frame = Some(from_rows(cx, cy, cz));
    if k[1] != 0.0 || k[3] != 0.0 {
        return Err(Error::input_at(&src, "keyword K-MATRIX", "a skewed K (K12 or K21 not 0) is not supported"));
    }
    let (mmfl, ctr1, ctr2) = (mmfl_ctr[0], mmfl_ctr[1], mmfl_ctr[2]);
    if !(k[0] > 0.0 && k[4] < 0.0) {
        return Err(Error::input_at(
            &src,
            "keyword K-MATRIX",
            format!("expected K11 > 0 and K22 < 0 (lines counted bottom-up), got {} and {}", k[0], k[4]),
        ));
    }
    let mut camera = Intrinsics {
        width: npx as u32,
        height: nln as u32,
        fx: mmfl * k[0],
        fy: -mmfl * k[4],
        cx: ctr1 - 1.0 + k[2],
        cy: nln - ctr2 - k[5],
        distortion: [0.0; 5],
    };
    if let Some(d) = dist
        && d.iter().any(|v| *v != 0.0)
    {
        // SPC's distortion terms are not OpenCV's; refuse rather than guess.
        return Err(Error::input_at(&src, "keyword DISTORTION", "non-zero SPC distortion is not supported"));
    }
    camera.distortion = [0.0; 5];
    o.camera = Some(camera);
    o.target = None;
    Ok(o)
}
