//! Trajectory CSV files: reading, with every row checked, and writing.
//!
//! The format (users' scripts rely on it):
//! - Lines starting with `#` are comments, anywhere (also after the header); blank lines are
//!   skipped. The first other line is the header. Line numbers in errors count every line of
//!   the file, comments and blanks included.
//! - Columns are found by name, in any order. Unknown columns are an error unless they start
//!   with `x_` (user extras, carried through as text).
//! - Lengths in km; quaternions Hamilton, scalar first (`w, x, y, z`), unit within 1e-6.
//! - `cam_x cam_y cam_z` (required): camera centre relative to the body centre, W, km.
//! - `sun_x sun_y sun_z` (required): Sun centre relative to the body centre, W, km.
//! - `frame` (optional): integer id, strictly increasing; default the row index from 0.
//! - `time` (ISO-8601 UTC) or `et` (seconds past J2000 TDB): optional, not both.
//! - `q_cam_w .. q_cam_z` (optional): `cam_from_w`; absent: look at the body centre.
//! - `q_body_w .. q_body_z` (optional): `body_from_w`; absent: W is the body frame.
//! - `exposure_s` (optional, > 0).
//!
//! Fields are separated by commas; blanks around a field are trimmed. A field may be quoted
//! (`"a, b"`, `""` for a quote inside), and then it is taken exactly and may span lines. That
//! record syntax, both ways, is in `records`; this file holds the columns and their checks.

mod records;

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::{self, Write};
use std::path::Path;

use glam::{DQuat, DVec3};

use super::{TimeTag, Trajectory, TrajectoryRow, format_f64};
use crate::error::{Error, Result};
use records::{Record, Records, write_record};

const FRAME: &str = "frame";
const TIME: &str = "time";
const ET: &str = "et";
const CAM: [&str; 3] = ["cam_x", "cam_y", "cam_z"];
const SUN: [&str; 3] = ["sun_x", "sun_y", "sun_z"];
const Q_CAM: [&str; 4] = ["q_cam_w", "q_cam_x", "q_cam_y", "q_cam_z"];
const Q_BODY: [&str; 4] = ["q_body_w", "q_body_x", "q_body_y", "q_body_z"];
const EXPOSURE: &str = "exposure_s";
/// User columns start with this and are carried through untouched.
const EXTRA_PREFIX: &str = "x_";

/// Every column name the format knows, in the order [`write_csv`] writes them.
fn known_columns() -> impl Iterator<Item = &'static str> {
    [FRAME, TIME, ET].into_iter().chain(CAM).chain(SUN).chain(Q_CAM).chain(Q_BODY).chain([EXPOSURE])
}

/// Reads and checks a trajectory file. A missing or unreadable file is an input error naming it;
/// errors inside it name the file as `path` was given.
pub fn read_csv(path: &Path) -> Result<Trajectory> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let bad_at = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..bad_at].iter().filter(|&&b| b == b'\n').count();
        Error::input_at(&source, format!("line {line}"), "not UTF-8 text")
    })?;
    parse_csv(&text, &source)
}

/// Parses and checks a trajectory file's text; `source` names it in errors.
pub fn parse_csv(text: &str, source: &str) -> Result<Trajectory> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut records = Records::new(text, source);
    let header = records
        .next()
        .transpose()?
        .ok_or_else(|| Error::input(source, "no header line: the file is empty or holds only comments"))?;
    let layout = Layout::from_header(&header, source)?;

    let mut rows: Vec<TrajectoryRow> = Vec::new();
    for record in records {
        let row = layout.row(&record?, rows.len(), source)?;
        if let Some(prev) = rows.last()
            && row.frame <= prev.frame
        {
            return Err(Error::input_at(
                source,
                format!("line {}, column {FRAME}", row.line),
                format!(
                    "frame {} is not greater than frame {} on line {}; frame ids must be unique and increasing",
                    row.frame, prev.frame, prev.line
                ),
            ));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(Error::input_at(source, format!("line {}", header.line), "a header but no data rows"));
    }
    let extra_columns = layout.extras.iter().map(|&c| layout.names[c].clone()).collect();
    Ok(Trajectory { source: source.to_string(), rows, extra_columns })
}

/// Where each column sits in the file's records.
struct Layout {
    header_line: usize,
    names: Vec<String>,
    frame: Option<usize>,
    time: Option<usize>,
    et: Option<usize>,
    cam: [usize; 3],
    sun: [usize; 3],
    q_cam: Option<[usize; 4]>,
    q_body: Option<[usize; 4]>,
    exposure: Option<usize>,
    extras: Vec<usize>,
}

impl Layout {
    /// Checks the header: no empty, unknown or duplicate names, the required columns present,
    /// not both `time` and `et`, quaternions complete.
    fn from_header(header: &Record, source: &str) -> Result<Layout> {
        let line = header.line;
        let at = |column: &str| format!("line {line}, column {column}");
        let mut index: HashMap<&str, usize> = HashMap::new();
        for (i, name) in header.fields.iter().enumerate() {
            if name.is_empty() {
                return Err(Error::input_at(source, format!("line {line}"), format!("column {} has no name", i + 1)));
            }
            if let Some(first) = index.insert(name, i) {
                return Err(Error::input_at(
                    source,
                    at(name),
                    format!("duplicate column (columns {} and {} of the header)", first + 1, i + 1),
                ));
            }
            if !name.starts_with(EXTRA_PREFIX) && !known_columns().any(|k| k == name) {
                let known: Vec<_> = known_columns().collect();
                return Err(Error::input_at(
                    source,
                    at(name),
                    format!(
                        "unknown column; known columns are {}, and user columns must start with {EXTRA_PREFIX}",
                        known.join(", ")
                    ),
                ));
            }
        }
        let find = |name: &str| index.get(name).copied();
        let required = |name: &str| {
            find(name).ok_or_else(|| {
                Error::input_at(
                    source,
                    format!("line {line}"),
                    format!("missing required column {name} (header found: {})", header.fields.join(", ")),
                )
            })
        };
        let group = |names: [&str; 4]| -> Result<Option<[usize; 4]>> {
            let found = names.map(find);
            match (found.iter().position(Option::is_some), found.iter().position(Option::is_none)) {
                (Some(given), Some(missing)) => Err(Error::input_at(
                    source,
                    at(names[missing]),
                    format!(
                        "{} is given but {} is not; a quaternion needs all of {}",
                        names[given],
                        names[missing],
                        names.join(", ")
                    ),
                )),
                (Some(_), None) => Ok(Some(found.map(Option::unwrap))),
                (None, _) => Ok(None),
            }
        };
        let (time, et) = (find(TIME), find(ET));
        if time.is_some() && et.is_some() {
            return Err(Error::input_at(source, at(ET), format!("both {TIME} and {ET} given; use one")));
        }
        Ok(Layout {
            header_line: line,
            names: header.fields.clone(),
            frame: find(FRAME),
            time,
            et,
            cam: [required(CAM[0])?, required(CAM[1])?, required(CAM[2])?],
            sun: [required(SUN[0])?, required(SUN[1])?, required(SUN[2])?],
            q_cam: group(Q_CAM)?,
            q_body: group(Q_BODY)?,
            exposure: find(EXPOSURE),
            extras: (0..header.fields.len()).filter(|&i| header.fields[i].starts_with(EXTRA_PREFIX)).collect(),
        })
    }

    /// Reads and checks one data record; `index` is its 0-based position among the rows.
    fn row(&self, record: &Record, index: usize, source: &str) -> Result<TrajectoryRow> {
        let line = record.line;
        let got = record.fields.len();
        if got != self.names.len() {
            let (location, what) = match self.names.get(got) {
                Some(missing) => (format!("line {line}, column {missing}"), "missing fields"),
                None => (format!("line {line}"), "too many fields"),
            };
            return Err(Error::input_at(
                source,
                location,
                format!("{what}: {got} fields, but the header (line {}) has {}", self.header_line, self.names.len()),
            ));
        }
        let f = Fields { record, names: &self.names, source };

        let frame = self.frame.map_or(Ok(index as u64), |c| f.frame(c))?;
        let time = match (self.time, self.et) {
            (Some(c), _) => Some(TimeTag::from_iso(f.text(c)).map_err(|m| f.err(c, m))?),
            (None, Some(c)) => Some(TimeTag::Et(f.number(c)?)),
            (None, None) => None,
        };
        let cam_w_km = f.position(self.cam, "the camera")?;
        let sun_w_km = f.position(self.sun, "the Sun")?;
        super::check_positions(cam_w_km, sun_w_km).map_err(|(which, m)| {
            let cols = match which {
                super::Positions::Camera => self.cam.to_vec(),
                super::Positions::Sun => self.sun.to_vec(),
                super::Positions::Both => self.cam.iter().chain(&self.sun).copied().collect(),
            };
            f.group_err(&cols, m)
        })?;
        let cam_from_w = self.q_cam.map(|c| f.quaternion(c)).transpose()?;
        let body_from_w = self.q_body.map(|c| f.quaternion(c)).transpose()?;
        let exposure_s = match self.exposure {
            Some(c) => {
                let v = f.number(c)?;
                if v <= 0.0 {
                    return Err(f.err(c, format!("expected an exposure > 0 s, got {:?}", f.text(c))));
                }
                Some(v)
            }
            None => None,
        };
        let extras = self.extras.iter().map(|&c| f.text(c).to_string()).collect();
        Ok(TrajectoryRow { frame, line, time, cam_w_km, sun_w_km, cam_from_w, body_from_w, exposure_s, extras })
    }
}

/// The fields of one data record, read with errors that name file, line and column.
struct Fields<'a> {
    record: &'a Record,
    names: &'a [String],
    source: &'a str,
}

impl Fields<'_> {
    fn text(&self, c: usize) -> &str {
        &self.record.fields[c]
    }

    fn err(&self, c: usize, message: impl Into<String>) -> Error {
        Error::input_at(self.source, format!("line {}, column {}", self.record.line, self.names[c]), message)
    }

    /// An error about a group of columns (a vector or a quaternion).
    fn group_err(&self, cs: &[usize], message: impl Into<String>) -> Error {
        let names: Vec<&str> = cs.iter().map(|&c| self.names[c].as_str()).collect();
        Error::input_at(self.source, format!("line {}, columns {}", self.record.line, names.join(", ")), message)
    }

    fn number(&self, c: usize) -> Result<f64> {
        let s = self.text(c);
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(c, format!("expected a finite number, got {s:?}"))),
        }
    }

    fn frame(&self, c: usize) -> Result<u64> {
        let s = self.text(c);
        s.parse::<u64>().map_err(|_| self.err(c, format!("expected a non-negative integer frame id, got {s:?}")))
    }

    /// A position relative to the body centre (W, km) that must not be the centre itself.
    fn position(&self, cs: [usize; 3], what: &str) -> Result<DVec3> {
        let v = DVec3::new(self.number(cs[0])?, self.number(cs[1])?, self.number(cs[2])?);
        if v == DVec3::ZERO {
            return Err(self.group_err(&cs, format!("{what} is at the body centre (0, 0, 0 km)")));
        }
        Ok(v)
    }

    /// A scalar-first quaternion, unit within [`super::UNIT_TOLERANCE`], kept as written.
    fn quaternion(&self, cs: [usize; 4]) -> Result<DQuat> {
        let wxyz = [self.number(cs[0])?, self.number(cs[1])?, self.number(cs[2])?, self.number(cs[3])?];
        super::unit_quaternion(wxyz).map_err(|m| self.group_err(&cs, m))
    }
}

/// Writes every column the trajectory uses: `frame`, `time` or `et`, `cam_*`, `sun_*`, each
/// quaternion group if any row has it (then all rows must), `exposure_s` likewise, and the
/// extras. Floats are in Rust's shortest round-trip form and quaternions are written as stored
/// (sign included), so `parse_csv` of the output equals `traj` exactly, except `line`, which
/// becomes the row's line in the written file (header on line 1). Rows that cannot be written
/// as one file (a column in some rows only, times of both kinds, an extras count that does not
/// match `extra_columns`) give an `InvalidInput` error before anything is written.
pub fn write_csv(traj: &Trajectory, out: &mut impl Write) -> io::Result<()> {
    let rows = &traj.rows;
    let time = all_or_none(rows, TIME, |r| matches!(r.time, Some(TimeTag::Iso { .. })))?;
    let et = all_or_none(rows, ET, |r| matches!(r.time, Some(TimeTag::Et(_))))?;
    if time && et {
        return Err(invalid(format!("rows mix {TIME} and {ET}")));
    }
    let q_cam = all_or_none(rows, "q_cam_*", |r| r.cam_from_w.is_some())?;
    let q_body = all_or_none(rows, "q_body_*", |r| r.body_from_w.is_some())?;
    let exposure = all_or_none(rows, EXPOSURE, |r| r.exposure_s.is_some())?;
    if let Some(name) = traj.extra_columns.iter().find(|n| !n.starts_with(EXTRA_PREFIX)) {
        return Err(invalid(format!("extra column {name:?} does not start with {EXTRA_PREFIX}")));
    }
    if let Some(r) = rows.iter().find(|r| r.extras.len() != traj.extra_columns.len()) {
        return Err(invalid(format!(
            "frame {} has {} extras for {} extra columns",
            r.frame,
            r.extras.len(),
            traj.extra_columns.len()
        )));
    }

    let mut header: Vec<&str> = vec![FRAME];
    header.extend(time.then_some(TIME).into_iter().chain(et.then_some(ET)));
    header.extend(CAM.into_iter().chain(SUN));
    if q_cam {
        header.extend(Q_CAM);
    }
    if q_body {
        header.extend(Q_BODY);
    }
    header.extend(exposure.then_some(EXPOSURE));
    header.extend(traj.extra_columns.iter().map(String::as_str));
    write_record(out, header.into_iter().map(Cow::Borrowed))?;

    for r in rows {
        let mut fields: Vec<Cow<str>> = vec![r.frame.to_string().into()];
        fields.extend(r.time.as_ref().map(|t| t.as_text().into()));
        let vectors = [r.cam_w_km, r.sun_w_km];
        fields.extend(vectors.iter().flat_map(|v| v.to_array()).map(|v| format_f64(v).into()));
        for q in [r.cam_from_w, r.body_from_w].into_iter().flatten() {
            fields.extend([q.w, q.x, q.y, q.z].map(|v| format_f64(v).into()));
        }
        fields.extend(r.exposure_s.map(|v| format_f64(v).into()));
        fields.extend(r.extras.iter().map(|s| Cow::Borrowed(s.as_str())));
        write_record(out, fields.into_iter())?;
    }
    Ok(())
}

/// Whether every row has the column, after checking that it is all rows or none.
fn all_or_none(rows: &[TrajectoryRow], column: &str, has: impl Fn(&TrajectoryRow) -> bool) -> io::Result<bool> {
    let count = rows.iter().filter(|r| has(r)).count();
    if count != 0 && count != rows.len() {
        return Err(invalid(format!("{column} is given in {count} of {} rows; it must be all or none", rows.len())));
    }
    Ok(count != 0)
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::frames::quat_to_wxyz;

    const FULL: &str = "\
# regolith trajectory, written by hand
#   with two comment lines before the header
x_note, q_cam_x,sun_y, time ,cam_z,frame,q_body_w,cam_x,q_cam_w,sun_x,exposure_s,q_body_z,cam_y,q_cam_y,sun_z,q_cam_z,q_body_x,q_body_y,x_id
# a comment after the header

first, 0.2, 2e7, 2000-01-01T12:00:00Z, 3.5, 10, 0.6, 1.5, 0.1, 1.5e8, 0.01, 0.8, -2.5, 0.4, -3e6, 0.8888194417, 0, 0, a7
# between rows
\"second, quoted\", 0.2, 2e7, 2000-01-01T12:00:10.5Z, 3.5, 12, 0.6, 1.5, 0.1, 1.5e8, 0.02, 0.8, -2.5, 0.4, -3e6, 0.8888194417, 0, 0, \"\"
";

    #[test]
    fn a_full_featured_file_parses_to_its_values() {
        let t = parse_csv(FULL, "full.csv").unwrap();
        assert_eq!(t.source, "full.csv");
        assert_eq!(t.extra_columns, ["x_note", "x_id"]);
        assert_eq!(t.rows.len(), 2);
        let r = &t.rows[0];
        assert_eq!((r.frame, r.line), (10, 6));
        assert_eq!(t.rows[1].frame, 12);
        assert_eq!(t.rows[1].line, 8);
        assert_eq!(r.cam_w_km, DVec3::new(1.5, -2.5, 3.5));
        assert_eq!(r.sun_w_km, DVec3::new(1.5e8, 2e7, -3e6));
        assert_eq!(quat_to_wxyz(r.cam_from_w.unwrap()), [0.1, 0.2, 0.4, 0.8888194417]);
        assert_eq!(quat_to_wxyz(r.body_from_w.unwrap()), [0.6, 0.0, 0.0, 0.8]);
        assert_eq!(r.exposure_s, Some(0.01));
        assert_eq!(t.rows[1].exposure_s, Some(0.02));
        assert_eq!(r.extras, ["first", "a7"]);
        assert_eq!(t.rows[1].extras, ["second, quoted", ""]);
        // 2000-01-01T12:00:00 UTC is 64.184 s (32 leap s + 32.184 s) past J2000 TT; TDB-TT
        // is -72.7 us that day, and hifitime's SPICE ET gives 64.183927284 s.
        match &r.time {
            Some(TimeTag::Iso { text, et_s }) => {
                assert_eq!(text, "2000-01-01T12:00:00Z");
                assert!((et_s - 64.183_927_284).abs() < 1e-9, "{et_s}");
            }
            other => panic!("{other:?}"),
        }
        // 10.5 s later; TDB-TT drifts by ~3e-10 s/s, hence the looser tolerance.
        assert!((t.rows[1].time.as_ref().unwrap().et_s() - 74.683_927_284).abs() < 1e-8);
    }

    #[test]
    fn minimal_file_defaults_frames_to_row_index_and_leaves_the_rest_unset() {
        let text = "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\r\n10,0,0,1e8,0,0\r\n\r\n   \n0,10,0,1e8,0,0";
        let t = parse_csv(text, "min.csv").unwrap();
        assert_eq!(t.rows.iter().map(|r| (r.frame, r.line)).collect::<Vec<_>>(), [(0, 2), (1, 5)]);
        let r = &t.rows[1];
        assert_eq!(r.cam_w_km, DVec3::new(0.0, 10.0, 0.0));
        assert!(r.time.is_none() && r.cam_from_w.is_none() && r.body_from_w.is_none());
        assert!(r.exposure_s.is_none() && r.extras.is_empty() && t.extra_columns.is_empty());
        let et = parse_csv("et,cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n-12.5,1,0,0,1,1,0\n", "e.csv").unwrap();
        assert_eq!(et.rows[0].time, Some(TimeTag::Et(-12.5)));
    }

    #[test]
    fn quoted_fields_spanning_lines_keep_the_line_count() {
        let text = "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z,x_note\n\
                    1,0,0,1,0,0,\"two\nlines, \"\"quoted\"\"\"\n\
                    # \"an unbalanced quote in a comment\n\
                    2,0,0,1,0,0,  \"  kept  \"  \n\
                    3,0,0,1,0,0,#not a comment\n\
                    0,0,0,1,0,0,x\n";
        let err = parse_csv(text, "q.csv").unwrap_err().to_string();
        assert!(err.starts_with("q.csv: line 7, columns cam_x, cam_y, cam_z:"), "{err}");
        let t = parse_csv(&text.replace("0,0,0,1,0,0,x", "4,0,0,1,0,0,x"), "q.csv").unwrap();
        let got: Vec<_> = t.rows.iter().map(|r| (r.line, r.extras[0].as_str())).collect();
        assert_eq!(got, [(2, "two\nlines, \"quoted\""), (5, "  kept  "), (6, "#not a comment"), (7, "x")]);
    }

    /// A file with a comment on line 1, `header` on line 2, a comment on line 3 and `rows`
    /// from line 4.
    fn file(header: &str, rows: &[&str]) -> String {
        format!("# test\n{header}\n# data follows\n{}\n", rows.join("\n"))
    }

    const H: &str = "frame,cam_x,cam_y,cam_z,sun_x,sun_y,sun_z";
    const OK: &str = "0,10,0,0,1e8,0,0";

    /// The error is an input error naming orbit.csv, the line and every one of `needles`.
    fn expect_err(text: &str, line: usize, needles: &[&str]) -> String {
        let err = parse_csv(text, "orbit.csv").expect_err(text);
        assert!(err.is_input(), "{err}");
        let msg = err.to_string();
        let prefix = format!("orbit.csv: line {line}");
        assert!(
            msg.starts_with(&prefix) && matches!(msg.as_bytes()[prefix.len()], b',' | b':'),
            "wanted line {line}: {msg}"
        );
        for n in needles {
            assert!(msg.contains(n), "wanted {n:?} in: {msg}");
        }
        msg
    }

    #[test]
    fn header_errors_name_the_header_line_and_column() {
        let msg = expect_err(&file("frame,cam_x,cam_z,sun_x,sun_y,sun_z", &[OK]), 2, &["cam_y"]);
        assert!(msg.contains("header found: frame, cam_x, cam_z, sun_x, sun_y, sun_z"), "{msg}");
        expect_err(&file("cam_x,cam_y,cam_z,sun_x,sun_y", &["1,0,0,1,0"]), 2, &["missing", "sun_z"]);
        expect_err(&file(&format!("{H},colour"), &["0,10,0,0,1e8,0,0,red"]), 2, &["column colour", "unknown", "x_"]);
        expect_err(&file(&format!("{H},cam_x"), &["0,10,0,0,1e8,0,0,1"]), 2, &["column cam_x", "duplicate"]);
        expect_err(&file(&format!("{H},q_cam_w"), &["0,10,0,0,1e8,0,0,1"]), 2, &["q_cam_w", "q_cam_x"]);
        expect_err(
            &file(&format!("{H},q_body_w,q_body_x,q_body_z"), &["0,10,0,0,1e8,0,0,1,0,0"]),
            2,
            &["column q_body_y", "q_body_w"],
        );
        expect_err(&file(&format!("{H},time,et"), &["0,10,0,0,1e8,0,0,2000-01-01T00:00:00,0"]), 2, &["time", "et"]);
        expect_err(&file(&format!("{H},"), &["0,10,0,0,1e8,0,0,"]), 2, &["column 8", "no name"]);
    }

    #[test]
    fn row_errors_name_the_line_and_column() {
        let two = |bad: &str| file(H, &[OK, bad]);
        expect_err(&two("1,10,0,0,1e8,0"), 5, &["column sun_z", "6 fields", "line 2", "has 7"]);
        expect_err(&two("1,10,0,0,1e8,0,0,9"), 5, &["too many fields", "8 fields"]);
        let msg = expect_err(&two("1,10,nan,0,1e8,0,0"), 5, &[]);
        assert_eq!(msg, "orbit.csv: line 5, column cam_y: expected a finite number, got \"nan\"");
        expect_err(&two("1,10,0,0,1e8,abc,0"), 5, &["column sun_y", "\"abc\""]);
        expect_err(&two("1,10,0,0,inf,0,0"), 5, &["column sun_x", "\"inf\""]);
        expect_err(&two("1,10,0,-Infinity,1e8,0,0"), 5, &["column cam_z", "finite"]);
        expect_err(&two("1,,0,0,1e8,0,0"), 5, &["column cam_x", "got \"\""]);
        expect_err(&two("1.5,10,0,0,1e8,0,0"), 5, &["column frame", "\"1.5\""]);
        expect_err(&file(H, &["-1,10,0,0,1e8,0,0"]), 4, &["column frame", "non-negative", "\"-1\""]);
        expect_err(&two("0,10,0,0,1e8,0,0"), 5, &["column frame", "frame 0", "line 4", "increasing"]);
        expect_err(&file(H, &["5,10,0,0,1e8,0,0", "7,10,0,0,1e8,0,0", "6,1,0,0,1e8,0,0"]), 6, &["line 5", "frame 7"]);
        expect_err(&two("1,0,0,-0,1e8,0,0"), 5, &["columns cam_x, cam_y, cam_z", "camera", "body centre"]);
        expect_err(&two("1,10,0,0,0,0,0.0"), 5, &["columns sun_x, sun_y, sun_z", "Sun", "body centre"]);
        // Finite numbers whose range or direction is not: refused, naming the columns.
        expect_err(&two("1,1e308,0,0,1e8,0,0"), 5, &["columns cam_x, cam_y, cam_z", "camera", "range", "finite"]);
        expect_err(&two("1,1e-200,0,0,1e8,0,0"), 5, &["columns cam_x, cam_y, cam_z", "direction"]);
        expect_err(&two("1,10,0,0,1e200,1e200,0"), 5, &["columns sun_x, sun_y, sun_z", "Sun"]);
        expect_err(
            &two("1,1.2e154,0,0,-1.2e154,0,0"),
            5,
            &["columns cam_x, cam_y, cam_z, sun_x, sun_y, sun_z", "camera-to-Sun"],
        );
    }

    #[test]
    fn optional_column_errors_name_the_line_and_column() {
        let q = format!("{H},q_cam_w,q_cam_x,q_cam_y,q_cam_z");
        let ok = "0,10,0,0,1e8,0,0,1,0,0,0";
        expect_err(&file(&q, &[ok, "1,10,0,0,1e8,0,0,1.1,0,0,0"]), 5, &["q_cam_w, q_cam_x", "norm 1.100000000"]);
        expect_err(&file(&q, &[ok, "1,10,0,0,1e8,0,0,0,0,0,0"]), 5, &["q_cam_z", "norm 0.000000000"]);
        // Within 1e-6 passes, just outside fails.
        assert!(parse_csv(&file(&q, &["0,10,0,0,1e8,0,0,1.0000009,0,0,0"]), "o").is_ok());
        expect_err(&file(&q, &["0,10,0,0,1e8,0,0,0,0,0.9999989,0"]), 4, &["q_cam_y", "0.999998900"]);
        let b = format!("{H},q_body_w,q_body_x,q_body_y,q_body_z");
        expect_err(&file(&b, &["0,10,0,0,1e8,0,0,0,0.5,0.5,0.5"]), 4, &["q_body_x", "norm 0.866"]);
        let t = format!("{H},time");
        expect_err(
            &file(&t, &["0,10,0,0,1e8,0,0,2000-13-01T00:00:00Z"]),
            4,
            &["column time", "ISO-8601", "2000-13-01"],
        );
        expect_err(&file(&t, &["0,10,0,0,1e8,0,0,"]), 4, &["column time"]);
        let e = format!("{H},exposure_s");
        expect_err(&file(&e, &["0,10,0,0,1e8,0,0,0.1", "1,10,0,0,1e8,0,0,0"]), 5, &["column exposure_s", "> 0"]);
        expect_err(&file(&e, &["0,10,0,0,1e8,0,0,-1e-3"]), 4, &["column exposure_s", "\"-1e-3\""]);
        expect_err(&file(&format!("{H},et"), &["0,10,0,0,1e8,0,0,NaN"]), 4, &["column et", "\"NaN\""]);
    }

    #[test]
    fn files_without_rows_or_with_broken_quotes_are_refused() {
        expect_err(&file(H, &["# only comments"]), 2, &["no data rows"]);
        for empty in ["", "# nothing\n\n  \n"] {
            let err = parse_csv(empty, "orbit.csv").unwrap_err();
            assert!(err.is_input() && err.to_string().starts_with("orbit.csv: no header"), "{err}");
        }
        let ok = "0,10,0,0,1e8,0,0,a";
        expect_err(
            &file(&format!("{H},x_a"), &[ok, "1,10,0,0,1e8,0,0,\"open", "2,1,1,1,1,1,1,b"]),
            5,
            &["never closed"],
        );
        expect_err(&file(&format!("{H},x_a"), &["0,10,0,0,1e8,0,0,\"a\"b"]), 4, &["after the closing quote"]);
    }

    #[test]
    fn read_csv_names_missing_and_non_utf8_files() {
        let dir = std::env::temp_dir().join(format!("regolith_traj_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = dir.join("nope.csv");
        let err = read_csv(&missing).unwrap_err();
        assert!(err.is_input() && err.to_string().contains("nope.csv"), "{err}");
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, b"# fine\ncam_x,cam_y,cam_z,sun_x,sun_y,sun_z,x_a\n1,0,0,1,0,0,\xff\n").unwrap();
        let err = read_csv(&bad).unwrap_err();
        assert!(err.is_input() && err.to_string().contains("bad.csv: line 3"), "{err}");
        let good = dir.join("good.csv");
        std::fs::write(&good, FULL).unwrap();
        let t = read_csv(&good).unwrap();
        assert_eq!(t.source, good.display().to_string());
        assert_eq!(t.rows, parse_csv(FULL, "x").unwrap().rows);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn written(t: &Trajectory) -> String {
        let mut out = Vec::new();
        write_csv(t, &mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    /// `t` with every row's line set to 0, for comparisons across files.
    fn lines_cleared(mut t: Trajectory) -> Trajectory {
        t.rows.iter_mut().for_each(|r| r.line = 0);
        t
    }

    fn ugly_row(frame: u64, time: Option<TimeTag>, extras: Vec<String>) -> TrajectoryRow {
        TrajectoryRow {
            frame,
            line: 0,
            time,
            cam_w_km: DVec3::new(0.1 + 0.2, 1e-300, 123456.789e10),
            // Ugly but usable: a range whose square stays finite (f64::MAX's would not).
            sun_w_km: DVec3::new(-1.0 / 3.0, 1.797_693_134_862_315_7e150, -f64::MIN_POSITIVE * 3.0),
            cam_from_w: Some(DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 2.9)),
            // Negative w kept as is (not flipped to the canonical sign).
            body_from_w: Some(DQuat::from_xyzw(0.1, 0.2, 0.3, -(1.0f64 - 0.14).sqrt())),
            exposure_s: Some(1.0 / 7.0),
            extras,
        }
    }

    #[test]
    fn write_then_parse_gives_the_trajectory_back_exactly() {
        let extras = |a: &str, b: &str| vec![a.to_string(), b.to_string()];
        let iso = Trajectory {
            source: "round.csv".into(),
            extra_columns: vec!["x_note".into(), "x_n".into()],
            rows: vec![
                ugly_row(3, Some(TimeTag::from_iso("2020-02-29T23:59:59.999999999Z").unwrap()), extras("a, \"b\"", "")),
                ugly_row(4, Some(TimeTag::from_iso("2016-12-31T23:59:60Z").unwrap()), extras("two\nlines", "  pad ")),
                ugly_row(u64::MAX, Some(TimeTag::from_iso("2030-01-01 00:00:00+05:30").unwrap()), extras("#hash", "x")),
            ],
        };
        let text = written(&iso);
        assert!(text.starts_with("frame,time,cam_x,cam_y,cam_z,sun_x,sun_y,sun_z,q_cam_w,"), "{text}");
        assert!(text.contains("0.30000000000000004,1e-300,1234567890000000.0,"), "{text}");
        let back = parse_csv(&text, "round.csv").unwrap();
        assert_eq!(back.rows.iter().map(|r| r.line).collect::<Vec<_>>(), [2, 3, 5]);
        assert_eq!(lines_cleared(back.clone()), iso);
        // And a parsed file survives a second trip, line numbers aside.
        assert_eq!(lines_cleared(parse_csv(&written(&back), "round.csv").unwrap()), iso);

        let mut et = Trajectory { source: "et.csv".into(), rows: vec![], extra_columns: vec![] };
        for (k, v) in [-0.0, 1e-300, 0.1 + 0.2, 123456.789e10, 8.0e8 + 1.0 / 3.0].into_iter().enumerate() {
            let mut r = ugly_row(k as u64, Some(TimeTag::Et(v)), vec![]);
            (r.cam_from_w, r.body_from_w, r.exposure_s) = (None, None, None);
            et.rows.push(r);
        }
        let text = written(&et);
        assert_eq!(text.lines().next().unwrap(), "frame,et,cam_x,cam_y,cam_z,sun_x,sun_y,sun_z");
        assert_eq!(lines_cleared(parse_csv(&text, "et.csv").unwrap()), et);
    }

    #[test]
    fn rows_that_cannot_share_a_header_are_not_written() {
        let mut t = Trajectory {
            source: "t".into(),
            extra_columns: vec![],
            rows: vec![ugly_row(0, None, vec![]), ugly_row(1, None, vec![])],
        };
        t.rows[1].cam_from_w = None;
        let mut out = Vec::new();
        assert_eq!(write_csv(&t, &mut out).unwrap_err().kind(), io::ErrorKind::InvalidInput);
        t.rows[1] = ugly_row(1, Some(TimeTag::Et(1.0)), vec![]);
        assert!(write_csv(&t, &mut out).is_err());
        t.rows[1] = ugly_row(1, None, vec!["extra".into()]);
        assert!(write_csv(&t, &mut out).is_err());
        assert!(out.is_empty());
    }
}
