//! PDS3 keyword conventions on top of the ODL grammar ([`odl`](super::odl)): pointers to data
//! (`^IMAGE`, `^HEADER`) and the files they name, IMAGE objects to pixels, durations with
//! their units, `START_TIME`, `INSTRUMENT_ID` (PDS Standards Reference v3.8).
//!
//! A pointer is a record number of the label's own file (`^IMAGE = 48`, records of
//! `RECORD_BYTES`, 1-based), a byte offset (`48 <BYTES>`), a file (`"M0.FIT"`) or a file and
//! record (`("M0.FIT", 5)`). A pointed-to file is looked up beside the label without regard to
//! case (PDS writes names upper case, archives are often unpacked lower case); one that is not
//! there is an input error naming the label and the pointer. Pixels come out as
//! [`RealImage`](crate::mission::observation::RealImage): row 0 at the top of the display the caller asks for.

use std::path::{Path, PathBuf};

mod image;

pub use image::{read_band, read_image};

use super::odl::{Label, Statement, Unit, Value};
use super::{file_beside, folder_of};
use crate::error::{Error, Result};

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
///
/// Record numbers count records of `RECORD_BYTES` (1-based); a label without a positive
/// integer `RECORD_BYTES` is refused for them, naming it, rather than read from byte 0. The
/// file may be written "double-quoted", 'single-quoted' or bare (`NAME.IMG`).
pub fn pointer(label: &Label, name: &str) -> Result<(Option<String>, usize)> {
    let src = &label.source;
    let v = label
        .get(name)
        .ok_or_else(|| Error::input_at(src, format!("keyword {name}"), "missing; expected a pointer to the data"))?;
    let bad = || {
        Error::input_at(
            src,
            format!("keyword {name}"),
            format!("expected a record number, n <BYTES>, \"FILE\" or (\"FILE\", record), got {v:?}"),
        )
    };
    let offset_of = |v: &Value| -> Result<usize> {
        let n = match v.bare() {
            Value::Integer(n) if *n >= 1 => *n as usize,
            _ => return Err(bad()),
        };
        match v.unit() {
            Some(u) if u.eq_ignore_ascii_case("BYTES") => Ok(n - 1),
            Some(u) => Err(Error::input_at(
                src,
                format!("keyword {name}"),
                format!("expected a record number or <BYTES>, got the unit <{u}>"),
            )),
            None => {
                let rb = match label.get("RECORD_BYTES").map(Value::bare) {
                    Some(Value::Integer(b)) if *b >= 1 => *b as usize,
                    got => {
                        return Err(Error::input_at(
                            src,
                            "keyword RECORD_BYTES",
                            format!(
                                "{name} counts records, which needs a positive integer RECORD_BYTES; got {}",
                                got.map_or("none".to_string(), |g| format!("{g:?}"))
                            ),
                        ));
                    }
                };
                (n - 1).checked_mul(rb).ok_or_else(bad)
            }
        }
    };
    let file_of = |v: &Value| -> Result<String> {
        match v.bare() {
            Value::Text(f) | Value::Symbol(f) | Value::Literal(f) if !f.is_empty() => Ok(f.clone()),
            _ => Err(bad()),
        }
    };
    match v.bare() {
        Value::Integer(_) => Ok((None, offset_of(v)?)),
        Value::Text(_) | Value::Symbol(_) | Value::Literal(_) => Ok((Some(file_of(v)?), 0)),
        Value::Sequence(items) => match items.as_slice() {
            [f, r] => Ok((Some(file_of(f)?), offset_of(r)?)),
            [f] => Ok((Some(file_of(f)?), 0)),
            _ => Err(bad()),
        },
        _ => Err(bad()),
    }
}

/// Whether `LINE_DISPLAY_DIRECTION` (in the IMAGE object, else the label's) is `UP`: the
/// file's first line is displayed at the bottom.
pub fn lines_display_up(label: &Label) -> bool {
    let find = |st: &[Statement]| {
        st.iter().find_map(|s| match s {
            Statement::Attribute { name, value, .. } if name.eq_ignore_ascii_case("LINE_DISPLAY_DIRECTION") => {
                value.as_str().map(|v| v.eq_ignore_ascii_case("UP"))
            }
            _ => None,
        })
    };
    label.object("IMAGE").and_then(find).or_else(|| find(&label.statements)).unwrap_or(false)
}

/// `START_TIME` as written (ISO-8601 UTC, calendar `2000-02-25T05:16:12` or day-of-year
/// `2000-056T05:16:12`) and as s past J2000 TDB.
pub fn start_time(label: &Label) -> Result<(String, f64)> {
    let t = label.text("START_TIME")?;
    let calendar = calendar_time(&t).map_err(|m| Error::input_at(&label.source, "keyword START_TIME", m))?;
    let et = crate::trajectory::parse_iso_utc(&calendar)
        .map_err(|m| Error::input_at(&label.source, "keyword START_TIME", m))?;
    Ok((t, et))
}

/// An ISO-8601 time with its date as year, month and day: a day-of-year date
/// (`YYYY-DDDThh:mm:ss`, PDS's other form) is turned into one, the rest kept as written.
pub fn calendar_time(t: &str) -> std::result::Result<String, String> {
    let t = t.trim();
    let date = t.split(['T', 't']).next().unwrap_or("");
    let (year, doy) = match date.split_once('-') {
        Some((y, d)) if y.len() == 4 && d.len() == 3 && (y.bytes().chain(d.bytes())).all(|c| c.is_ascii_digit()) => {
            (y, d)
        }
        _ => return Ok(t.to_string()),
    };
    let (y, d): (u32, u32) = (year.parse().expect("4 digits"), doy.parse().expect("3 digits"));
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let lengths = [31, if leap { 29 } else { 28 }, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    if d == 0 || d > lengths.iter().sum() {
        return Err(format!("day of year {d} is not in {y}, got {t:?}"));
    }
    let (mut month, mut day) = (0, d);
    while day > lengths[month] {
        day -= lengths[month];
        month += 1;
    }
    Ok(format!("{y:04}-{:02}-{day:02}{}", month + 1, &t[date.len()..]))
}

/// Seconds of a duration with a unit (`<s>`, `<ms>`, `<msec>`; none: s); another unit is
/// refused naming the keyword and the unit.
pub fn duration_s(label: &Label, name: &str) -> Result<f64> {
    label.f64_in(name, Unit::Seconds)
}
