//! PDS3 IMAGE objects to pixels (PDS Standards Reference v3.8, appendix A.20 and C): sample
//! types and sizes, `SCALING_FACTOR`/`OFFSET`, line prefix and suffix bytes, bands and their
//! storage, and the special constants that mark no data.
//!
//! Layout, as read here: a line record is `LINE_PREFIX_BYTES`, the samples, then
//! `LINE_SUFFIX_BYTES`. `BAND_SEQUENTIAL` (the default) stores every line of band 1, then of
//! band 2; `LINE_INTERLEAVED` stores line 1 of every band in one record, then line 2;
//! `SAMPLE_INTERLEAVED` stores the bands of each sample together. A physical value is
//! `OFFSET + SCALING_FACTOR * stored`; a stored value equal to one of the special constants
//! (`MISSING_CONSTANT`, `INVALID_CONSTANT`, `NULL`/saturation constants) is NaN.

use super::super::odl::{Label, Statement, Value};
use crate::error::{Error, Result};
use crate::mission::observation::RealImage;

/// Keywords whose value marks a stored sample as no data (with or without `CORE_`).
const SPECIAL_CONSTANTS: &[&str] = &[
    "MISSING_CONSTANT",
    "MISSING",
    "NULL_CONSTANT",
    "INVALID_CONSTANT",
    "SATURATED_CONSTANT",
    "LOW_REPR_SATURATION",
    "HIGH_REPR_SATURATION",
    "LOW_INSTR_SATURATION",
    "HIGH_INSTR_SATURATION",
    "CORE_NULL",
    "CORE_LOW_REPR_SATURATION",
    "CORE_HIGH_REPR_SATURATION",
    "CORE_LOW_INSTR_SATURATION",
    "CORE_HIGH_INSTR_SATURATION",
];

/// How a stored sample is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SampleKind {
    Signed,
    Unsigned,
    Float,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BandStorage {
    BandSequential,
    LineInterleaved,
    SampleInterleaved,
}

/// A sample type and size: kind, little-endian, bytes.
fn sample_format(kind: &str, bits: usize) -> Option<(SampleKind, bool, usize)> {
    let (k, little) = match kind {
        "MSB_INTEGER" | "INTEGER" | "MAC_INTEGER" | "SUN_INTEGER" => (SampleKind::Signed, false),
        "MSB_UNSIGNED_INTEGER" | "UNSIGNED_INTEGER" | "MAC_UNSIGNED_INTEGER" | "SUN_UNSIGNED_INTEGER" => {
            (SampleKind::Unsigned, false)
        }
        "LSB_INTEGER" | "PC_INTEGER" | "VAX_INTEGER" => (SampleKind::Signed, true),
        "LSB_UNSIGNED_INTEGER" | "PC_UNSIGNED_INTEGER" | "VAX_UNSIGNED_INTEGER" => (SampleKind::Unsigned, true),
        "IEEE_REAL" | "MAC_REAL" | "SUN_REAL" | "FLOAT" | "REAL" => (SampleKind::Float, false),
        "PC_REAL" => (SampleKind::Float, true),
        _ => return None,
    };
    let ok = match k {
        SampleKind::Float => matches!(bits, 32 | 64),
        _ => matches!(bits, 8 | 16 | 32),
    };
    ok.then_some((k, little, bits / 8))
}

/// The label's IMAGE object (one band) read from `data` at byte `offset`, values in `unit`.
/// `lines_up`: the file's first line is the bottom of the wanted display, so the lines are
/// turned over; else row 0 is the file's first line. An image of several bands is refused
/// (naming `BANDS`): which band is meant is the caller's to say, with [`read_band`].
pub fn read_image(label: &Label, data: &[u8], offset: usize, unit: &str, lines_up: bool) -> Result<RealImage> {
    read_band(label, data, offset, unit, lines_up, None)
}

/// [`read_image`] of band `band` (0-based; None: the image must have one band).
pub fn read_band(
    label: &Label,
    data: &[u8],
    offset: usize,
    unit: &str,
    lines_up: bool,
    band: Option<usize>,
) -> Result<RealImage> {
    let src = &label.source;
    let obj = label.object("IMAGE").ok_or_else(|| Error::input_at(src, "OBJECT = IMAGE", "missing"))?;
    let attr = |n: &str| {
        obj.iter().find_map(|s| match s {
            Statement::Attribute { name, value, .. } if name.eq_ignore_ascii_case(n) => Some(value),
            _ => None,
        })
    };
    let bad = |n: &str, what: &str| Error::input_at(src, format!("IMAGE keyword {n}"), what.to_string());
    let count = |n: &str, default: Option<usize>, max: usize| -> Result<usize> {
        match attr(n).map(Value::bare) {
            None => default.ok_or_else(|| bad(n, "missing; expected a positive integer")),
            Some(Value::Integer(v)) if (0..=max as i64).contains(v) => Ok(*v as usize),
            Some(v) => Err(bad(n, &format!("expected an integer from 0 to {max}, got {v:?}"))),
        }
    };
    let (lines, samples) = (count("LINES", None, 65536)?, count("LINE_SAMPLES", None, 65536)?);
    if lines == 0 || samples == 0 {
        return Err(bad(if lines == 0 { "LINES" } else { "LINE_SAMPLES" }, "expected a positive integer, got 0"));
    }
    let bits = count("SAMPLE_BITS", None, 64)?;
    let kind = attr("SAMPLE_TYPE").and_then(Value::as_str).unwrap_or("").to_ascii_uppercase();
    let (sample_kind, little, size) = sample_format(&kind, bits).ok_or_else(|| {
        bad(
            "SAMPLE_TYPE",
            &format!(
                "expected MSB/LSB (UNSIGNED) INTEGER of 8, 16 or 32 bits, or IEEE_REAL/PC_REAL of 32 or 64 bits, \
                 got {kind:?} of {bits} bits"
            ),
        )
    })?;
    let prefix = count("LINE_PREFIX_BYTES", Some(0), 1 << 20)?;
    let suffix = count("LINE_SUFFIX_BYTES", Some(0), 1 << 20)?;
    let bands = count("BANDS", Some(1), 4096)?;
    if bands == 0 {
        return Err(bad("BANDS", "expected a positive integer, got 0"));
    }
    let band = match band {
        Some(b) if b < bands => b,
        Some(b) => return Err(bad("BANDS", &format!("band {} asked for, the image has {bands}", b + 1))),
        None if bands == 1 => 0,
        None => return Err(bad("BANDS", &format!("the image has {bands} bands; which one to read is not said"))),
    };
    let storage = match attr("BAND_STORAGE_TYPE").and_then(Value::as_str).map(str::to_ascii_uppercase).as_deref() {
        None | Some("BAND_SEQUENTIAL") => BandStorage::BandSequential,
        Some("LINE_INTERLEAVED") => BandStorage::LineInterleaved,
        Some("SAMPLE_INTERLEAVED") => BandStorage::SampleInterleaved,
        Some(other) => {
            return Err(bad(
                "BAND_STORAGE_TYPE",
                &format!("expected BAND_SEQUENTIAL, LINE_INTERLEAVED or SAMPLE_INTERLEAVED, got {other}"),
            ));
        }
    };
    let scale = number(attr("SCALING_FACTOR"), 1.0).map_err(|m| bad("SCALING_FACTOR", &m))?;
    let add = number(attr("OFFSET"), 0.0).map_err(|m| bad("OFFSET", &m))?;
    let mut specials = Vec::new();
    for k in SPECIAL_CONSTANTS {
        if let Some(v) = attr(k) {
            specials.push(Special::of(v).ok_or_else(|| bad(k, &format!("expected a number, got {v:?}")))?);
        }
    }

    // Bytes of one line record, and where (line, sample) of the band starts.
    let line_samples = match storage {
        BandStorage::BandSequential => samples,
        _ => samples * bands,
    };
    let record = prefix + line_samples * size + suffix;
    let at = |line: usize, s: usize| -> usize {
        match storage {
            BandStorage::BandSequential => offset + (band * lines + line) * record + prefix + s * size,
            BandStorage::LineInterleaved => offset + line * record + prefix + (band * samples + s) * size,
            BandStorage::SampleInterleaved => offset + line * record + prefix + (s * bands + band) * size,
        }
    };
    let records = match storage {
        BandStorage::BandSequential => bands * lines,
        _ => lines,
    };
    let need = records.checked_mul(record).and_then(|b| b.checked_add(offset));
    if need.is_none_or(|n| data.len() < n) {
        return Err(Error::input_at(
            src,
            format!("IMAGE object at byte {offset}"),
            format!(
                "truncated: {bands} band(s) of {samples} x {lines} samples of {bits} bits (records of {record} bytes) \
                 at byte {offset} need {} bytes, the data have {}",
                need.map_or("more than addressable".to_string(), |n| n.to_string()),
                data.len()
            ),
        ));
    }
    let mut px = Vec::with_capacity(lines * samples);
    for l in 0..lines {
        let row = if lines_up { lines - 1 - l } else { l };
        for s in 0..samples {
            let i = at(row, s);
            let raw = Stored::decode(&data[i..i + size], sample_kind, little);
            let v = if specials.iter().any(|c| c.matches(raw)) { f64::NAN } else { add + scale * raw.value() };
            px.push(v);
        }
    }
    Ok(RealImage { width: samples, height: lines, data: px, unit: unit.into() })
}

fn number(v: Option<&Value>, default: f64) -> std::result::Result<f64, String> {
    match v {
        None => Ok(default),
        Some(v) => v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| format!("expected a number, got {v:?}")),
    }
}

/// A stored sample: an integer, or a float with its bit pattern (special constants of
/// float images are often written as radix integers, `16#FF7FFFFB#`) and whether it is
/// 32-bit (a constant written in decimal is compared in the sample's own precision).
#[derive(Debug, Clone, Copy)]
enum Stored {
    Int(i64),
    Float(f64, u64, bool),
}

impl Stored {
    fn decode(b: &[u8], kind: SampleKind, little: bool) -> Stored {
        let mut w = [0u8; 8];
        let n = b.len();
        // Into the low bytes of a big-endian u64.
        if little {
            for (k, &x) in b.iter().enumerate() {
                w[7 - k] = x;
            }
        } else {
            w[8 - n..].copy_from_slice(b);
        }
        let bits = u64::from_be_bytes(w);
        match kind {
            SampleKind::Unsigned => Stored::Int(bits as i64),
            SampleKind::Signed => {
                let shift = 64 - 8 * n as u32;
                Stored::Int(((bits << shift) as i64) >> shift)
            }
            SampleKind::Float if n == 4 => Stored::Float(f32::from_bits(bits as u32) as f64, bits, true),
            SampleKind::Float => Stored::Float(f64::from_bits(bits), bits, false),
        }
    }

    fn value(self) -> f64 {
        match self {
            Stored::Int(i) => i as f64,
            Stored::Float(f, _, _) => f,
        }
    }
}

/// A special constant as written: an integer (also a float's bit pattern) or a real.
#[derive(Debug, Clone, Copy)]
enum Special {
    Int(i64),
    Real(f64),
}

impl Special {
    fn of(v: &Value) -> Option<Special> {
        match v.bare() {
            Value::Integer(i) => Some(Special::Int(*i)),
            Value::Real(r) => Some(Special::Real(*r)),
            _ => None,
        }
    }

    fn matches(self, s: Stored) -> bool {
        match (self, s) {
            (Special::Int(c), Stored::Int(i)) => c == i,
            (Special::Int(c), Stored::Float(f, bits, _)) => c as u64 == bits || c as f64 == f,
            (Special::Real(c), Stored::Int(i)) => c == i as f64,
            (Special::Real(c), Stored::Float(f, _, single)) => {
                if single {
                    (c as f32) as f64 == f
                } else {
                    c == f
                }
            }
        }
    }
}
