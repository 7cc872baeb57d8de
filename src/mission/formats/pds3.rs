//! PDS3 keyword conventions on top of the ODL grammar ([`odl`](super::odl)): pointers to data
//! (`^IMAGE`, `^HEADER`) and the files they name, IMAGE objects to pixels, durations with
//! their units, `START_TIME`, `INSTRUMENT_ID` (PDS Standards Reference v3.8).
//!
//! A pointer is a record number of the label's own file (`^IMAGE = 48`, records of
//! `RECORD_BYTES`, 1-based), a byte offset (`48 <BYTES>`), a file (`"M0.FIT"`) or a file and
//! record (`("M0.FIT", 5)`). A pointed-to file is looked up beside the label without regard to
//! case (PDS writes names upper case, archives are often unpacked lower case); one that is not
//! there is an input error naming the label and the pointer. Pixels come out as
//! [`RealImage`]: row 0 at the top of the display the caller asks for.

use std::path::{Path, PathBuf};

use super::odl::{Label, Statement, Value};
use super::{file_beside, folder_of};
use crate::error::{Error, Result};
use crate::mission::observation::RealImage;

/// The instrument a label names: `INSTRUMENT_ID`, else `INSTRUMENT_NAME`, upper case.
pub fn instrument_id(label: &Label) -> Result<String> {
    Ok(label.text("INSTRUMENT_ID").or_else(|_| label.text("INSTRUMENT_NAME"))?.to_ascii_uppercase())
}

/// A file named by a pointer, beside the label, matched case-insensitively.
pub fn pointed_file(label: &Label, label_path: &Path, pointer: &str, name: &str) -> Result<PathBuf> {
    let dir = folder_of(label_path);
    if let Some(found) = file_beside(dir, name) {
        return Ok(found);
    }
    Err(Error::input_at(
        &label.source,
        format!("keyword {pointer}"),
        format!("points to {name}, which is not in {}", dir.display()),
    ))
}

/// A pointer's file (None: the label's own file) and byte offset.
pub fn pointer(label: &Label, name: &str) -> Result<(Option<String>, usize)> {
    let v = label.get(name).ok_or_else(|| {
        Error::input_at(&label.source, format!("keyword {name}"), "missing; expected a pointer to the data")
    })?;
    let record_bytes = label.f64("RECORD_BYTES").unwrap_or(0.0) as usize;
    let offset_of = |v: &Value| -> Option<usize> {
        let n = v.as_f64()? as usize;
        match v.unit() {
            Some(u) if u.eq_ignore_ascii_case("BYTES") => Some(n.saturating_sub(1)),
            _ => Some(n.saturating_sub(1) * record_bytes),
        }
    };
    let bad = || {
        Error::input_at(
            &label.source,
            format!("keyword {name}"),
            format!("expected a record number, \"FILE\" or (\"FILE\", record), got {v:?}"),
        )
    };
    match v.bare() {
        Value::Integer(_) => Ok((None, offset_of(v).ok_or_else(bad)?)),
        Value::Text(f) => Ok((Some(f.clone()), 0)),
        Value::Sequence(items) => match items.as_slice() {
            [f, r] => Ok((Some(f.as_str().ok_or_else(bad)?.to_string()), offset_of(r).ok_or_else(bad)?)),
            [f] => Ok((Some(f.as_str().ok_or_else(bad)?.to_string()), 0)),
            _ => Err(bad()),
        },
        _ => Err(bad()),
    }
}

/// The label's IMAGE object read from `data` at byte `offset` (32-bit `PC_REAL` or
/// `IEEE_REAL` samples), values in `unit`. `lines_up`: the file's first line is the bottom of
/// the wanted display, so the lines are turned over; else row 0 is the file's first line.
pub fn read_image(label: &Label, data: &[u8], offset: usize, unit: &str, lines_up: bool) -> Result<RealImage> {
    let src = &label.source;
    let obj = label.object("IMAGE").ok_or_else(|| Error::input_at(src, "OBJECT = IMAGE", "missing"))?;
    let attr = |n: &str| {
        obj.iter().find_map(|s| match s {
            Statement::Attribute { name, value, .. } if name.eq_ignore_ascii_case(n) => Some(value.clone()),
            _ => None,
        })
    };
    let num = |n: &str| -> Result<usize> {
        attr(n)
            .and_then(|v| v.as_f64())
            .filter(|v| *v >= 1.0 && *v <= 65536.0)
            .map(|v| v as usize)
            .ok_or_else(|| Error::input_at(src, format!("IMAGE keyword {n}"), "missing or not a positive integer"))
    };
    let (lines, samples, bits) = (num("LINES")?, num("LINE_SAMPLES")?, num("SAMPLE_BITS")?);
    let kind = attr("SAMPLE_TYPE").and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
    let little = match (kind.as_str(), bits) {
        ("PC_REAL", 32) => true,
        ("IEEE_REAL", 32) => false,
        _ => {
            return Err(Error::input_at(
                src,
                "IMAGE keyword SAMPLE_TYPE",
                format!("expected 32-bit PC_REAL or IEEE_REAL, got {kind} of {bits} bits"),
            ));
        }
    };
    let need = offset + lines * samples * 4;
    if data.len() < need {
        return Err(Error::input_at(
            src,
            "IMAGE",
            format!(
                "truncated: {samples} x {lines} samples at byte {offset} need {need} bytes, the data have {}",
                data.len()
            ),
        ));
    }
    let mut px = Vec::with_capacity(lines * samples);
    for l in 0..lines {
        let row = if lines_up { lines - 1 - l } else { l };
        for s in 0..samples {
            let i = offset + (row * samples + s) * 4;
            let b: [u8; 4] = data[i..i + 4].try_into().expect("4 bytes");
            let v = if little { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) };
            px.push(v as f64);
        }
    }
    Ok(RealImage { width: samples, height: lines, data: px, unit: unit.into() })
}

/// Whether `LINE_DISPLAY_DIRECTION` (in the IMAGE object, else the label's) is `UP`: the
/// file's first line is displayed at the bottom.
pub fn lines_display_up(label: &Label) -> bool {
    let find = |st: &[Statement]| {
        st.iter().find_map(|s| match s {
            Statement::Attribute { name, value, .. } if name == "LINE_DISPLAY_DIRECTION" => {
                value.as_str().map(|v| v.eq_ignore_ascii_case("UP"))
            }
            _ => None,
        })
    };
    label.object("IMAGE").and_then(find).or_else(|| find(&label.statements)).unwrap_or(false)
}

/// `START_TIME` as written (ISO-8601 UTC) and as s past J2000 TDB.
pub fn start_time(label: &Label) -> Result<(String, f64)> {
    let t = label.text("START_TIME")?;
    let et =
        crate::trajectory::parse_iso_utc(&t).map_err(|m| Error::input_at(&label.source, "keyword START_TIME", m))?;
    Ok((t, et))
}

/// Seconds of a duration with a unit (`<ms>`, `<s>`; none: s).
pub fn duration_s(label: &Label, name: &str) -> Result<f64> {
    let v = label
        .get(name)
        .ok_or_else(|| Error::input_at(&label.source, format!("keyword {name}"), "missing; expected a duration"))?;
    let x = v.as_f64().ok_or_else(|| {
        Error::input_at(&label.source, format!("keyword {name}"), format!("expected a number, got {v:?}"))
    })?;
    Ok(match v.unit().map(str::to_ascii_lowercase).as_deref() {
        Some("ms") => x / 1000.0,
        _ => x,
    })
}
