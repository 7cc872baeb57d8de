//! ISIS3 cubes (USGS ISIS, "ISIS Cube Format"): the PVL label at byte 0 (read by
//! [`odl`](super::odl) in its PVL dialect), the Core pixels, the objects stored in the file
//! (`OriginalLabel`, `History`) and the `AlphaCube` group of reduced or cropped cubes. Tables
//! (records of packed fields), and the ones `spiceinit` attaches as time series, are in
//! [`isis_tables`](super::isis_tables).
//!
//! Layout, as read here:
//!
//! - `Object = IsisCube` > `Object = Core`: `StartByte` (1-based) of the pixels, `Format`
//!   (`Tile` with `TileSamples`/`TileLines`: tiles across, then down, then bands, each tile
//!   whole, padding included; or `BandSequential`), `Group = Dimensions` (`Samples`, `Lines`,
//!   `Bands`), `Group = Pixels` (`Type` `UnsignedByte`, `SignedWord`, `UnsignedWord` or `Real`,
//!   `ByteOrder` `Lsb`/`Msb`, value = `Base` + `Multiplier` x stored). `^Core` names the data
//!   file of a detached label.
//! - ISIS special pixels (NULL, LRS, LIS, HIS, HRS) are the ends of each type's range (ISIS
//!   `SpecialPixel.h`: below `VALID_MIN2` = -32752 for `SignedWord`, 0..2 and above 65522 for
//!   `UnsignedWord`, 0 and 255 for `UnsignedByte`, below the bit pattern 0xFF7FFFFA for `Real`):
//!   NaN here.
//!
//! Errors name the file, the object or group path and the keyword (`Object IsisCube > Object
//! Core > Group Pixels, keyword Type`).

use super::odl::{self, BlockKind, Dialect, Label, Statement, Value};
use crate::error::{Error, Result};
use crate::mission::observation::RealImage;

/// Whether the bytes start an ISIS cube label (`Object = IsisCube` first).
pub fn is_cube(bytes: &[u8]) -> bool {
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(256)]).to_ascii_lowercase();
    let words: Vec<&str> = head.split_whitespace().take(3).collect();
    matches!(words.as_slice(), ["object", "=", "isiscube", ..])
}

/// One block of a label (or the label itself): its statements, and the path errors name it by.
#[derive(Debug, Clone)]
pub struct Section<'a> {
    pub source: &'a str,
    /// `Object IsisCube > Object Core`; empty for the label's top level.
    pub path: String,
    pub body: &'a [Statement],
}

impl<'a> Section<'a> {
    /// The label's top level.
    pub fn root(label: &'a Label) -> Section<'a> {
        Section { source: &label.source, path: String::new(), body: &label.statements }
    }

    pub(super) fn nested(&self, kind: BlockKind, name: &str, body: &'a [Statement]) -> Section<'a> {
        let what = if kind == BlockKind::Object { "Object" } else { "Group" };
        let path =
            if self.path.is_empty() { format!("{what} {name}") } else { format!("{} > {what} {name}", self.path) };
        Section { source: self.source, path, body }
    }

    fn blocks(&self, want: BlockKind, name: &str) -> impl Iterator<Item = Section<'a>> {
        self.body.iter().filter_map(move |s| match s {
            Statement::Block { kind, name: n, body, .. } if *kind == want && n.eq_ignore_ascii_case(name) => {
                Some(self.nested(want, n, body))
            }
            _ => None,
        })
    }

    /// The first `Object = name` in this block, if any.
    pub fn opt_object(&self, name: &str) -> Option<Section<'a>> {
        self.blocks(BlockKind::Object, name).next()
    }

    /// Every `Object = name` in this block, in order.
    pub fn objects(&self, name: &str) -> Vec<Section<'a>> {
        self.blocks(BlockKind::Object, name).collect()
    }

    pub fn opt_group(&self, name: &str) -> Option<Section<'a>> {
        self.blocks(BlockKind::Group, name).next()
    }

    pub fn object(&self, name: &str) -> Result<Section<'a>> {
        self.opt_object(name).ok_or_else(|| self.missing_block("Object", name))
    }

    pub fn group(&self, name: &str) -> Result<Section<'a>> {
        self.opt_group(name).ok_or_else(|| self.missing_block("Group", name))
    }

    fn missing_block(&self, what: &str, name: &str) -> Error {
        let place = if self.path.is_empty() { "the label".to_string() } else { self.path.clone() };
        Error::input_at(self.source, format!("{what} {name}"), format!("missing from {place}"))
    }

    /// The attributes of this block itself (not of the blocks in it).
    pub fn attributes(&self) -> impl Iterator<Item = (&'a str, &'a Value)> {
        self.body.iter().filter_map(|s| match s {
            Statement::Attribute { name, value, .. } => Some((name.as_str(), value)),
            Statement::Block { .. } => None,
        })
    }

    /// An attribute of this block (keywords case-insensitive, as PVL's).
    pub fn get(&self, key: &str) -> Option<&'a Value> {
        self.attributes().find(|(n, _)| n.eq_ignore_ascii_case(key)).map(|(_, v)| v)
    }

    /// An error about `key` in this block.
    pub fn error(&self, key: &str, message: impl Into<String>) -> Error {
        let at = if self.path.is_empty() { format!("keyword {key}") } else { format!("{}, keyword {key}", self.path) };
        Error::input_at(self.source, at, message)
    }

    pub fn value(&self, key: &str, expected: &str) -> Result<&'a Value> {
        self.get(key).ok_or_else(|| self.error(key, format!("missing; expected {expected}")))
    }

    pub fn f64(&self, key: &str) -> Result<f64> {
        let v = self.value(key, "a number")?;
        v.as_f64().ok_or_else(|| self.error(key, format!("expected a number, got {}", show(v))))
    }

    /// An integer (a real with no fraction, `1.0`, is one too: ISIS writes some so).
    pub fn int(&self, key: &str) -> Result<i64> {
        let v = self.value(key, "an integer")?;
        match v.as_f64() {
            Some(x) if x.fract() == 0.0 && x.abs() < 9e15 => Ok(x as i64),
            _ => Err(self.error(key, format!("expected an integer, got {}", show(v)))),
        }
    }

    pub fn text(&self, key: &str) -> Result<String> {
        let v = self.value(key, "a text value")?;
        v.as_str().map(str::to_string).ok_or_else(|| self.error(key, format!("expected a text value, got {}", show(v))))
    }

    /// Numbers: a sequence `(a, b, ...)` or a single number.
    pub fn f64s(&self, key: &str) -> Result<Vec<f64>> {
        let v = self.value(key, "numbers")?;
        let bad = || self.error(key, format!("expected a number or a list of numbers, got {}", show(v)));
        match v.as_seq() {
            Some(items) => items.iter().map(|x| x.as_f64().ok_or_else(bad)).collect(),
            None => Ok(vec![v.as_f64().ok_or_else(bad)?]),
        }
    }
}

/// A value as a label writes it, for error messages.
fn show(v: &Value) -> String {
    match v.bare() {
        Value::Integer(i) => i.to_string(),
        Value::Real(r) => r.to_string(),
        Value::Text(s) => format!("\"{s}\""),
        Value::Symbol(s) => format!("'{s}'"),
        Value::Literal(s) => format!("`{s}`"),
        Value::Sequence(items) | Value::Set(items) => {
            format!("({})", items.iter().map(show).collect::<Vec<_>>().join(", "))
        }
        Value::WithUnit(..) => unreachable!("bare() removes the unit"),
    }
}

/// A cube's label, parsed.
#[derive(Debug, Clone)]
pub struct Cube {
    pub label: Label,
}

/// How the Core stores its pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    BandSequential,
    Tile { samples: usize, lines: usize },
}

/// The pixel types a cube's Core may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelType {
    UnsignedByte,
    SignedWord,
    UnsignedWord,
    Real,
}

impl PixelType {
    const NAMES: &'static str = "UnsignedByte, SignedWord, UnsignedWord or Real";

    fn named(name: &str) -> Option<PixelType> {
        Some(match name.to_ascii_lowercase().as_str() {
            "unsignedbyte" => PixelType::UnsignedByte,
            "signedword" => PixelType::SignedWord,
            "unsignedword" => PixelType::UnsignedWord,
            "real" => PixelType::Real,
            _ => return None,
        })
    }

    pub fn bytes(self) -> usize {
        match self {
            PixelType::UnsignedByte => 1,
            PixelType::SignedWord | PixelType::UnsignedWord => 2,
            PixelType::Real => 4,
        }
    }

    /// The stored value of one pixel, None for an ISIS special pixel.
    fn stored(self, b: &[u8], msb: bool) -> Option<f64> {
        let w = |b: &[u8]| if msb { [b[0], b[1]] } else { [b[1], b[0]] };
        let d = |b: &[u8]| if msb { [b[0], b[1], b[2], b[3]] } else { [b[3], b[2], b[1], b[0]] };
        match self {
            PixelType::UnsignedByte => (1..=254).contains(&b[0]).then_some(f64::from(b[0])),
            PixelType::SignedWord => {
                let v = i16::from_be_bytes(w(b));
                (v >= -32752).then_some(f64::from(v))
            }
            PixelType::UnsignedWord => {
                let v = u16::from_be_bytes(w(b));
                (3..=65522).contains(&v).then_some(f64::from(v))
            }
            PixelType::Real => {
                let v = f32::from_be_bytes(d(b));
                (v >= f32::from_bits(0xFF7F_FFFA) && v.is_finite()).then_some(f64::from(v))
            }
        }
    }
}

/// Where and how the Core's pixels are stored.
#[derive(Debug, Clone, PartialEq)]
pub struct Core {
    /// Byte offset of the first pixel (0-based; the label's `StartByte` less 1).
    pub offset: usize,
    pub layout: Layout,
    pub samples: usize,
    pub lines: usize,
    pub bands: usize,
    pub pixel: PixelType,
    pub msb: bool,
    pub base: f64,
    pub multiplier: f64,
    /// `^Core`: the data file of a detached label.
    pub data_file: Option<String>,
}

/// `Group = AlphaCube`: how a reduced, cropped or enlarged cube's pixels (beta) lie on the
/// original detector (alpha). Edges in ISIS's 1-based pixel coordinates (0.5 = the outer edge
/// of the first pixel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaCube {
    pub alpha_samples: f64,
    pub alpha_lines: f64,
    pub starting_sample: f64,
    pub starting_line: f64,
    pub ending_sample: f64,
    pub ending_line: f64,
    pub beta_samples: f64,
    pub beta_lines: f64,
}

impl AlphaCube {
    /// Detector coordinates of a stored pixel position, both 0-based at pixel centres
    /// (x_alpha = offset + scale x_beta), for samples and lines: `([scale_s, scale_l],
    /// [offset_s, offset_l])`.
    pub fn detector_from_stored(&self) -> ([f64; 2], [f64; 2]) {
        let s = [
            (self.ending_sample - self.starting_sample) / self.beta_samples,
            (self.ending_line - self.starting_line) / self.beta_lines,
        ];
        // ISIS: alpha = start + (beta - 0.5) s, 1-based; less 1 on both sides.
        ([s[0], s[1]], [self.starting_sample - 1.0 + 0.5 * s[0], self.starting_line - 1.0 + 0.5 * s[1]])
    }
}

impl Cube {
    /// The label at the start of `bytes` (PVL); `source` names the file in errors.
    pub fn parse(bytes: &[u8], source: &str) -> Result<Cube> {
        Ok(Cube { label: odl::parse_dialect(bytes, source, Dialect::Pvl)? })
    }

    /// What a label broken further down still says (for telling products apart).
    pub fn parse_prefix(bytes: &[u8], source: &str) -> Cube {
        Cube { label: odl::parse_prefix_dialect(bytes, source, Dialect::Pvl) }
    }

    pub fn source(&self) -> &str {
        &self.label.source
    }

    /// The label's top level (`Object = IsisCube`, the Tables, `Object = NaifKeywords`, ...).
    pub fn root(&self) -> Section<'_> {
        Section::root(&self.label)
    }

    /// `Object = IsisCube`: the Core and the groups (`Instrument`, `Kernels`, `AlphaCube`).
    pub fn isis_cube(&self) -> Result<Section<'_>> {
        self.root().object("IsisCube")
    }

    /// The Core's layout, checked for what reading it needs.
    pub fn core(&self) -> Result<Core> {
        let cube = self.isis_cube()?;
        let core = cube.object("Core")?;
        let dims = core.group("Dimensions")?;
        let pixels = core.group("Pixels")?;
        let positive = |s: &Section, key: &str| -> Result<usize> {
            match s.int(key)? {
                n if n > 0 => Ok(n as usize),
                n => Err(s.error(key, format!("expected a positive integer, got {n}"))),
            }
        };
        let start = positive(&core, "StartByte")?;
        let format = core.text("Format")?;
        let layout = match format.to_ascii_lowercase().as_str() {
            "bandsequential" => Layout::BandSequential,
            "tile" => Layout::Tile { samples: positive(&core, "TileSamples")?, lines: positive(&core, "TileLines")? },
            _ => return Err(core.error("Format", format!("expected Tile or BandSequential, got `{format}`"))),
        };
        let type_name = pixels.text("Type")?;
        let pixel = PixelType::named(&type_name).ok_or_else(|| {
            pixels.error("Type", format!("unknown pixel type `{type_name}`; expected {}", PixelType::NAMES))
        })?;
        let order = pixels.text("ByteOrder")?;
        let msb = match order.to_ascii_lowercase().as_str() {
            "lsb" => false,
            "msb" => true,
            _ => return Err(pixels.error("ByteOrder", format!("expected Lsb or Msb, got `{order}`"))),
        };
        let data_file = match cube.get("^Core") {
            Some(v) => Some(v.as_str().map(str::to_string).ok_or_else(|| cube.error("^Core", "expected a file name"))?),
            None => None,
        };
        Ok(Core {
            offset: start - 1,
            layout,
            samples: positive(&dims, "Samples")?,
            lines: positive(&dims, "Lines")?,
            bands: positive(&dims, "Bands")?,
            pixel,
            msb,
            base: pixels.f64("Base")?,
            multiplier: pixels.f64("Multiplier")?,
            data_file,
        })
    }

    /// One band (1-based) of the Core from `data` (the cube's bytes, or the `^Core` file's),
    /// in stored order (row 0 = line 1), Base + Multiplier x stored, NaN for special pixels.
    pub fn band(&self, core: &Core, data: &[u8], band: usize, unit: &str) -> Result<RealImage> {
        let at = |key: &str, msg: String| {
            Error::input_at(self.source(), format!("Object IsisCube > Object Core, keyword {key}"), msg)
        };
        if band == 0 || band > core.bands {
            return Err(at("Bands", format!("band {band} asked for; the cube has {}", core.bands)));
        }
        let size = core.pixel.bytes();
        let (w, h) = (core.samples, core.lines);
        let tiles = match core.layout {
            Layout::BandSequential => None,
            Layout::Tile { samples, lines } => Some((samples, lines, w.div_ceil(samples), h.div_ceil(lines))),
        };
        let total = match tiles {
            None => w * h * core.bands * size,
            Some((ts, tl, nx, ny)) => nx * ny * ts * tl * core.bands * size,
        };
        if core.offset + total > data.len() {
            return Err(at(
                "StartByte",
                format!(
                    "the pixels need bytes {}..{} ({} x {} x {} {:?}), the file has {}: truncated, or a wrong StartByte",
                    core.offset + 1,
                    core.offset + total,
                    w,
                    h,
                    core.bands,
                    core.pixel,
                    data.len()
                ),
            ));
        }
        let b = band - 1;
        let index = |s: usize, l: usize| -> usize {
            match tiles {
                None => (b * h + l) * w + s,
                Some((ts, tl, nx, ny)) => {
                    let tile = (b * ny + l / tl) * nx + s / ts;
                    tile * ts * tl + (l % tl) * ts + s % ts
                }
            }
        };
        let mut out = Vec::with_capacity(w * h);
        for l in 0..h {
            for s in 0..w {
                let o = core.offset + index(s, l) * size;
                out.push(match core.pixel.stored(&data[o..o + size], core.msb) {
                    Some(v) => core.base + core.multiplier * v,
                    None => f64::NAN,
                });
            }
        }
        Ok(RealImage { width: w, height: h, data: out, unit: unit.to_string() })
    }

    /// `Group = AlphaCube`, if the cube has one, checked against the Core's size.
    pub fn alpha_cube(&self) -> Result<Option<AlphaCube>> {
        let cube = self.isis_cube()?;
        let Some(g) = cube.opt_group("AlphaCube") else {
            return Ok(None);
        };
        let a = AlphaCube {
            alpha_samples: g.f64("AlphaSamples")?,
            alpha_lines: g.f64("AlphaLines")?,
            starting_sample: g.f64("AlphaStartingSample")?,
            starting_line: g.f64("AlphaStartingLine")?,
            ending_sample: g.f64("AlphaEndingSample")?,
            ending_line: g.f64("AlphaEndingLine")?,
            beta_samples: g.f64("BetaSamples")?,
            beta_lines: g.f64("BetaLines")?,
        };
        let core = self.core()?;
        for (key, beta, stored) in
            [("BetaSamples", a.beta_samples, core.samples), ("BetaLines", a.beta_lines, core.lines)]
        {
            if beta != stored as f64 {
                return Err(g.error(key, format!("{beta} differs from the Core's {stored}")));
            }
        }
        if a.ending_sample <= a.starting_sample || a.ending_line <= a.starting_line {
            return Err(g.error("AlphaEndingSample", "expected the ending edges beyond the starting ones"));
        }
        Ok(Some(a))
    }

    /// `Object = Table` with `Name = name`.
    pub fn table_section(&self, name: &str) -> Result<Section<'_>> {
        let root = self.root();
        let tables = root.objects("Table");
        let named = tables
            .into_iter()
            .find(|t| t.get("Name").and_then(Value::as_str).is_some_and(|n| n.eq_ignore_ascii_case(name)));
        named.map(|t| Section { path: format!("Object Table {name}"), ..t }).ok_or_else(|| {
            Error::input_at(self.source(), format!("Object Table {name}"), "missing: the cube has no such table")
        })
    }

    /// The bytes of a top-level object stored in the file (`OriginalLabel`, `History`), by
    /// its `Name`; None if the cube has no such object.
    pub fn blob<'a>(&self, bytes: &'a [u8], object: &str) -> Result<Option<&'a [u8]>> {
        let Some(o) = self.root().opt_object(object) else {
            return Ok(None);
        };
        let (start, len) = (o.int("StartByte")?, o.int("Bytes")?);
        extent(&o, start, len, bytes.len()).map(|(a, b)| Some(&bytes[a..b]))
    }
}

/// Bytes `StartByte .. StartByte + Bytes` (1-based) as a range, checked against the file.
pub(super) fn extent(s: &Section, start: i64, len: i64, file: usize) -> Result<(usize, usize)> {
    if start < 1 {
        return Err(s.error("StartByte", format!("expected a byte position of at least 1, got {start}")));
    }
    if len < 0 {
        return Err(s.error("Bytes", format!("expected a length, got {len}")));
    }
    let (a, b) = ((start - 1) as usize, (start - 1 + len) as usize);
    if b > file {
        return Err(s.error(
            "StartByte",
            format!("bytes {start}..{b} are past the end of the file ({file} bytes): truncated, or a wrong StartByte"),
        ));
    }
    Ok((a, b))
}

/// A double that ISIS caches in `NaifKeywords` as the hex of its 8 bytes, little-endian
/// (`CLOCK_ET_-64_3/0636542973.02560_COMPUTED = 06f3253e70f8c241`).
pub fn cached_double(hex: &str) -> Option<f64> {
    if hex.len() != 16 || !hex.is_ascii() {
        return None;
    }
    let mut b = [0u8; 8];
    for (k, byte) in b.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * k..2 * k + 2], 16).ok()?;
    }
    Some(f64::from_le_bytes(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Vec<u8> {
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/data/real/20200303T213031S138_ncm_L0-reduced.cub")).unwrap()
    }

    #[test]
    fn the_shipped_cube_label_core_and_tables() {
        let bytes = shipped();
        assert!(is_cube(&bytes) && !is_cube(b"PDS_VERSION_ID = PDS3"));
        let cube = Cube::parse(&bytes, "c.cub").unwrap();
        let core = cube.core().unwrap();
        assert_eq!((core.offset, core.samples, core.lines, core.bands), (65536, 259, 194, 1));
        assert_eq!(
            (core.layout, core.pixel, core.msb, core.base),
            (Layout::Tile { samples: 259, lines: 194 }, PixelType::SignedWord, false, 32768.0)
        );
        let img = cube.band(&core, &bytes, 1, "DN").unwrap();
        // 12-bit data: DN = stored + 32768.
        let (lo, hi) = img.data.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        assert_eq!((lo, hi), (194.0, 4095.0));
        let i16_at = |o: usize| f64::from(i16::from_le_bytes([bytes[o], bytes[o + 1]]));
        assert_eq!(img.data[0], 32768.0 + i16_at(65536));
        assert_eq!(img.data[259 * 3 + 5], 32768.0 + i16_at(65536 + 2 * (259 * 3 + 5)));
        // Groups and continued values.
        let isis = cube.isis_cube().unwrap();
        let k = isis.group("Kernels").unwrap();
        assert_eq!(k.text("InstrumentAddendum").unwrap(), "$osirisrex/kernels/iak/orex_tagcams_addendum_v06.ti");
        let ip = k.value("InstrumentPointing", "").unwrap().as_seq().unwrap();
        assert_eq!(ip[1].as_str(), Some("$osirisrex/kernels/ck/orx_sc_rel_200302_200308_v01.bc"));
        assert_eq!(isis.group("Instrument").unwrap().get("ExposureDuration").unwrap().unit(), Some("Sec"));
        let alpha = cube.alpha_cube().unwrap().unwrap();
        let (s, o) = alpha.detector_from_stored();
        assert!((s[0] - 2592.0 / 259.0).abs() < 1e-12 && (o[1] - (-0.5 + 0.5 * 1944.0 / 194.0)).abs() < 1e-12);
        // The tables spiceinit attached.
        let t = cube.table(&bytes, "InstrumentPointing").unwrap();
        assert_eq!((t.records, t.fields.len()), (1, 8));
        assert_eq!(t.column("ET").unwrap()[0], 636543100.2986277);
        assert_eq!(t.section.f64s("ConstantRotation").unwrap().len(), 9);
        let p = cube.table(&bytes, "InstrumentPosition").unwrap();
        let x = p.column("J2000X").unwrap()[0];
        assert!((x + 0.182324894).abs() < 1e-9, "{x}");
        let naif = cube.root().object("NaifKeywords").unwrap();
        let clock = naif.text("CLOCK_ET_-64_3/0636542973.02560_COMPUTED").unwrap();
        assert!((cached_double(&clock).unwrap() - 636543100.296479).abs() < 1e-6);
        assert_eq!(naif.f64s("INS-64081_OPENCV_OD_K").unwrap().len(), 6);
    }

    #[test]
    fn the_pvl_grammar_on_the_cubes_other_labels() {
        // The cube keeps the original FITS header and its history as PVL (with # comments).
        let bytes = shipped();
        let cube = Cube::parse(&bytes, "c.cub").unwrap();
        let original = cube.blob(&bytes, "OriginalLabel").unwrap().unwrap();
        let l = odl::parse_dialect(original, "orig", Dialect::Pvl).unwrap();
        let fits = Section::root(&l).group("FitsLabels").unwrap();
        assert_eq!(fits.f64("CRPIX1").unwrap(), 1413.083);
        assert_eq!(fits.text("CTYPE1").unwrap(), "RA---TAN");
        assert!(fits.text("COMMENT").unwrap().starts_with("FITS (Flexible"));
        // The history is objects one after the other, without an End: all of it is read.
        let history = cube.blob(&bytes, "History").unwrap().unwrap();
        let h = odl::parse_prefix_dialect(history, "hist", Dialect::Pvl);
        assert_eq!((h.statements.len(), h.length), (4, history.len()));
        let reduce = Section::root(&h).object("reduce").unwrap().group("UserParameters").unwrap();
        assert_eq!(reduce.f64("SSCALE").unwrap(), 10.0);
        // The full-resolution label, as text.
        let pvl =
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/data/real/20200303T213031S138_ncm_L0.pvl")).unwrap();
        let full = Cube::parse(&pvl, "full.pvl").unwrap();
        let core = full.core().unwrap();
        assert_eq!((core.samples, core.lines, core.layout), (2592, 1944, Layout::Tile { samples: 864, lines: 972 }));
        assert_eq!(full.root().object("NaifKeywords").unwrap().f64("INS-64081_FOCAL_LENGTH").unwrap(), 0.00764);
        assert!(full.alpha_cube().unwrap().is_none());
    }

    #[test]
    fn pvl_constructs_and_their_errors() {
        let text = "Object = IsisCube # a comment\n  Group = G\n    A = (1, 2.5 <m>, x-y)\n    B = \"two\n      lines\"\n    \
            C = $a/b-\n        c.ti\n    ins-64081_X = 3\n  End_Group\n  BeginObject = O\n  EndObject\nEnd_Object\nEnd\n\0\0";
        let l = odl::parse_dialect(text.as_bytes(), "t.pvl", Dialect::Pvl).unwrap();
        let g = Section::root(&l).object("isiscube").unwrap().group("g").unwrap();
        assert_eq!(
            g.f64s("a").unwrap_err().to_string(),
            "t.pvl: Object IsisCube > Group G, keyword a: expected a number or a list of numbers, got (1, 2.5, `x-y`)"
        );
        assert_eq!(g.text("B").unwrap(), "two lines");
        assert_eq!(g.text("C").unwrap(), "$a/bc.ti");
        assert_eq!(g.f64("INS-64081_x").unwrap(), 3.0);
        assert!(Section::root(&l).object("IsisCube").unwrap().opt_object("O").is_some());
        for (bad, want) in [
            ("Object = IsisCube\n  A = 1\nEnd_Object\n\0\0\0", "without an END"),
            ("Object = IsisCube\n  A = (1, 2\nEnd_Object\nEnd\n", "expected `,`"),
            ("Object = IsisCube\n  Group = G\n  End_Object\nEnd\n", "other keyword"),
        ] {
            let e = odl::parse_dialect(bad.as_bytes(), "b.pvl", Dialect::Pvl).unwrap_err().to_string();
            assert!(e.contains("b.pvl") && e.contains(want), "{e}");
        }
        // ODL keeps its stricter words.
        assert!(odl::parse(b"A = $x\nEND\n", "o.lbl").is_err());
    }

    /// A minimal cube: a label padded to `label_bytes`, then the pixels.
    fn tiny(format: &str, ty: &str, pixels: &[u8]) -> Vec<u8> {
        let label = format!(
            "Object = IsisCube\n  Object = Core\n    StartByte = 513\n    Format = {format}\n    TileSamples = 2\n    TileLines = 2\n    \
             Group = Dimensions\n      Samples = 3\n      Lines = 2\n      Bands = 1\n    End_Group\n    \
             Group = Pixels\n      Type = {ty}\n      ByteOrder = Msb\n      Base = 10.0\n      Multiplier = 2.0\n    End_Group\n  \
             End_Object\nEnd_Object\nEnd\n"
        );
        let mut b = label.into_bytes();
        b.resize(512, 0);
        b.extend_from_slice(pixels);
        b
    }

    #[test]
    fn layouts_types_and_special_pixels() {
        // Band sequential, big-endian unsigned words: 0 is NULL, 65535 HRS.
        let words: Vec<u8> = [1000u16, 0, 3, 65535, 7, 8].iter().flat_map(|v| v.to_be_bytes()).collect();
        let b = tiny("BandSequential", "UnsignedWord", &words);
        let c = Cube::parse(&b, "t.cub").unwrap();
        let img = c.band(&c.core().unwrap(), &b, 1, "DN").unwrap();
        assert_eq!(img.data[0], 2010.0);
        assert!(img.data[1].is_nan() && img.data[3].is_nan());
        assert_eq!((img.data[2], img.data[5]), (16.0, 26.0));
        // Tiles of 2 x 2 over 3 x 2: two tiles across, the second padded.
        let bytes: Vec<u8> = vec![1, 2, 4, 5, 3, 0, 6, 0];
        let b = tiny("Tile", "UnsignedByte", &bytes);
        let c = Cube::parse(&b, "t.cub").unwrap();
        let img = c.band(&c.core().unwrap(), &b, 1, "DN").unwrap();
        assert_eq!(img.data.iter().map(|v| ((v - 10.0) / 2.0) as u8).collect::<Vec<_>>(), [1, 2, 3, 4, 5, 6]);
        // Real: the NULL bit pattern is NaN.
        let reals: Vec<u8> =
            [1.5f32, f32::from_bits(0xFF7F_FFFB), -2.0, 0.0, 4.0, 5.0].iter().flat_map(|v| v.to_be_bytes()).collect();
        let b = tiny("BandSequential", "Real", &reals);
        let c = Cube::parse(&b, "t.cub").unwrap();
        let img = c.band(&c.core().unwrap(), &b, 1, "DN").unwrap();
        assert_eq!(img.data[0], 13.0);
        assert!(img.data[1].is_nan() && img.data[2] == 6.0);
        // Bad cubes name the block and the keyword.
        let e = Cube::parse(&tiny("Tile", "Double", &[]), "d.cub").unwrap().core().unwrap_err().to_string();
        assert!(
            e.contains(
                "d.cub: Object IsisCube > Object Core > Group Pixels, keyword Type: unknown pixel type `Double`"
            ),
            "{e}"
        );
        let b = tiny("BandSequential", "SignedWord", &[0; 5]);
        let c = Cube::parse(&b, "short.cub").unwrap();
        let e = c.band(&c.core().unwrap(), &b, 1, "DN").unwrap_err().to_string();
        assert!(e.contains("Object Core, keyword StartByte") && e.contains("truncated"), "{e}");
        let e = Cube::parse(&tiny("Lines", "Real", &[]), "f.cub").unwrap().core().unwrap_err().to_string();
        assert!(e.contains("keyword Format: expected Tile or BandSequential"), "{e}");
        let e = Cube::parse(&b, "n.cub").unwrap().table(&b, "SunPosition").unwrap_err().to_string();
        assert!(e.contains("n.cub: Object Table SunPosition: missing"), "{e}");
    }
}
