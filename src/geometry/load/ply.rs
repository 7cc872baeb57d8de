//! PLY shape models: our own reader (`ascii`, `binary_little_endian`, `binary_big_endian`,
//! every PLY scalar type) and writer (binary little-endian). Positions km, body frame.
//!
//! Why our own PLY code: ply-rs is unmaintained (0.1.3); its maintained fork ply-rs-bw
//! (byteorder, indexmap, and the peg parser generator) builds one map of named properties per
//! record by default, which is slow for millions of faces, and its errors cannot say what
//! ours must (header line number, element number, where truncated data ends). The reader
//! below is a few hundred lines with no dependency and covers ASCII and both binary
//! encodings with every PLY scalar type.

use std::io::Write;

use glam::Vec3;

use crate::error::{Error, Result};
use crate::geometry::albedo::grey;
use crate::geometry::mesh::Mesh;

/// Parse a PLY file (`ascii`, `binary_little_endian` or `binary_big_endian`): vertex `x, y, z`
/// (float or double, km, body frame; other vertex properties skipped) and the `face` element's
/// `vertex_indices` (or `vertex_index`) list, polygons fan-triangulated; other elements
/// skipped. Errors are input errors naming `source`.
#[cfg(test)]
pub fn parse_ply(bytes: &[u8], source: &str) -> Result<(Vec<Vec3>, Vec<[u32; 3]>)> {
    parse_ply_albedo(bytes, source, false).map(|(p, t, _)| (p, t))
}

/// Positions (km, body frame), triangles and, when asked for, each vertex's albedo factor.
type RawPly = (Vec<Vec3>, Vec<[u32; 3]>, Option<Vec<f32>>);

/// [`parse_ply`], and with `albedo` each vertex's albedo factor: its `albedo` property
/// (float or double, as stored), else its `red, green, blue` (uchar over 255, ushort over
/// 65535, float or double as stored) through [`grey`]. Errors name the file and the vertex or
/// property (`model.vertex_albedo` asks for them); a factor must be finite and >= 0.
pub fn parse_ply_albedo(bytes: &[u8], source: &str, albedo: bool) -> Result<RawPly> {
    let mut header = parse_header(bytes, source)?;
    if albedo {
        header.albedo = Some(albedo_properties(&header, source)?);
    }
    let data = &bytes[header.data_start..];
    let (p, t, a) = match header.format {
        Format::Ascii => decode(&header, &mut AsciiData { data, pos: 0, line: header.lines + 1 }, data.len(), source),
        Format::BinaryLe => decode(&header, &mut BinaryData { data, pos: 0, big: false }, data.len(), source),
        Format::BinaryBe => decode(&header, &mut BinaryData { data, pos: 0, big: true }, data.len(), source),
    }?;
    Ok((p, t, albedo.then_some(a)))
}

/// Where a vertex's albedo is read from: the `albedo` property, or the three colour ones, with
/// the scale each value is divided by.
#[derive(Debug, Clone, Copy)]
enum AlbedoProps {
    Albedo(usize),
    Colour([(usize, f64); 3]),
}

fn albedo_properties(h: &Header, source: &str) -> Result<AlbedoProps> {
    let props = &h.elements[h.vertex].props;
    let find = |name: &str| props.iter().position(|p| p.name == name);
    let wrong = |name: &str, kind: &Kind, expected: &str| {
        let got = match kind {
            Kind::Scalar(t) => t.name().to_string(),
            Kind::List { .. } => "a list".into(),
        };
        Error::input_at(
            source,
            format!("vertex property `{name}`"),
            format!("model.vertex_albedo: the property is {got}; expected {expected}"),
        )
    };
    if let Some(i) = find("albedo") {
        return match props[i].kind {
            Kind::Scalar(Scalar::F32 | Scalar::F64) => Ok(AlbedoProps::Albedo(i)),
            ref k => Err(wrong("albedo", k, "float or double (a factor on the law's albedo)")),
        };
    }
    let mut colour = [(0, 1.0); 3];
    for (slot, name) in colour.iter_mut().zip(["red", "green", "blue"]) {
        let Some(i) = find(name) else {
            return Err(Error::input(
                source,
                "model.vertex_albedo: the PLY `vertex` element has no `albedo` property and no \
                 `red, green, blue` colour",
            ));
        };
        let scale = match props[i].kind {
            Kind::Scalar(Scalar::U8) => 255.0,
            Kind::Scalar(Scalar::U16) => 65535.0,
            Kind::Scalar(Scalar::F32 | Scalar::F64) => 1.0,
            ref k => return Err(wrong(name, k, "uchar, ushort, float or double")),
        };
        *slot = (i, scale);
    }
    Ok(AlbedoProps::Colour(colour))
}

/// Binary little-endian PLY (float x y z; faces list uchar int), readable by
/// Blender/MeshLab/trimesh and by [`parse_ply`]. Positions km, body frame. Normals are not
/// written: they are recomputed on load.
pub fn write_ply(mesh: &Mesh, out: &mut impl Write) -> std::io::Result<()> {
    if mesh.positions.len() > i32::MAX as usize {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidInput, "too many vertices for int indices"));
    }
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment regolith shape model: km, body-fixed frame\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.triangles.len()
    )?;
    // Buffered in blocks: one write per record would be slow on an unbuffered writer, one
    // buffer for the whole mesh would double a big mesh's memory.
    const BLOCK: usize = 1 << 16;
    let mut buf = Vec::with_capacity(BLOCK * 13);
    for chunk in mesh.positions.chunks(BLOCK) {
        buf.clear();
        for p in chunk {
            for c in p.to_array() {
                buf.extend_from_slice(&c.to_le_bytes());
            }
        }
        out.write_all(&buf)?;
    }
    for chunk in mesh.triangles.chunks(BLOCK) {
        buf.clear();
        for t in chunk {
            buf.push(3);
            for v in t {
                buf.extend_from_slice(&(*v as i32).to_le_bytes());
            }
        }
        out.write_all(&buf)?;
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// The PLY type name.
    fn name(self) -> &'static str {
        match self {
            Scalar::I8 => "char",
            Scalar::U8 => "uchar",
            Scalar::I16 => "short",
            Scalar::U16 => "ushort",
            Scalar::I32 => "int",
            Scalar::U32 => "uint",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Debug)]
struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Byte offset of the first data byte.
    data_start: usize,
    /// Number of header lines, `ply` and `end_header` included.
    lines: usize,
    /// Index of the vertex element and of its x, y, z properties.
    vertex: usize,
    xyz: [usize; 3],
    /// Index of the face element and of its index list.
    face: usize,
    indices: usize,
    /// The vertex properties albedo is read from, when asked for.
    albedo: Option<AlbedoProps>,
}

fn parse_header(bytes: &[u8], source: &str) -> Result<Header> {
    if bytes.is_empty() {
        return Err(Error::input(source, "empty file: not a PLY file"));
    }
    // The magic line, tolerating the trailing blanks and CR some writers leave.
    let first = bytes.split(|&b| b == b'\n').next().unwrap_or_default();
    if first.trim_ascii_end() != b"ply" || first.len() == bytes.len() {
        return Err(Error::input(source, "not a PLY file: it does not start with a `ply` line"));
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut pos = 0;
    let mut number = 0;
    let data_start = loop {
        number += 1;
        let at = || format!("header line {number}");
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(Error::input(source, "the PLY header has no `end_header` line"));
        };
        let raw = &bytes[pos..pos + len];
        pos += len + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let line = std::str::from_utf8(raw).map_err(|_| Error::input_at(source, at(), "not text"))?;
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        let bad = |what: &str| Error::input_at(source, at(), format!("{what}: `{line}`"));
        match words.as_slice() {
            ["ply"] if number == 1 => {}
            ["end_header"] => break pos,
            ["comment" | "obj_info", ..] | [] => {}
            ["format", f, _version] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::BinaryLe,
                    "binary_big_endian" => Format::BinaryBe,
                    _ => {
                        return Err(bad("unknown format (expected ascii, binary_little_endian or binary_big_endian)"));
                    }
                });
            }
            ["element", name, count] => {
                let count = count.parse().map_err(|_| bad("element count is not a non-negative integer"))?;
                if elements.iter().any(|e| e.name == *name) {
                    return Err(bad("element declared twice"));
                }
                elements.push(Element { name: name.to_string(), count, props: Vec::new() });
            }
            ["property", rest @ ..] => {
                let Some(element) = elements.last_mut() else {
                    return Err(bad("property before any element"));
                };
                let (kind, name) = match rest {
                    ["list", c, i, name] => {
                        let (Some(count), Some(item)) = (Scalar::parse(c), Scalar::parse(i)) else {
                            return Err(bad("unknown property type"));
                        };
                        if !count.is_integer() {
                            return Err(bad("a list count must have an integer type"));
                        }
                        (Kind::List { count, item }, name)
                    }
                    [t, name] => (Kind::Scalar(Scalar::parse(t).ok_or_else(|| bad("unknown property type"))?), name),
                    _ => return Err(bad("malformed property line")),
                };
                element.props.push(Property { name: name.to_string(), kind });
            }
            _ => return Err(bad("malformed or unknown header line")),
        }
    };
    let format = format.ok_or_else(|| Error::input(source, "the PLY header has no `format` line"))?;
    let find = |name: &str| elements.iter().position(|e| e.name == name);
    let vertex = find("vertex").ok_or_else(|| Error::input(source, "the PLY header declares no `vertex` element"))?;
    let face = find("face").ok_or_else(|| Error::input(source, "the PLY header declares no `face` element"))?;
    let mut xyz = [0; 3];
    for (slot, axis) in xyz.iter_mut().zip(["x", "y", "z"]) {
        let props = &elements[vertex].props;
        *slot = props
            .iter()
            .position(|p| p.name == axis)
            .ok_or_else(|| Error::input(source, format!("the PLY `vertex` element has no `{axis}` property")))?;
        if !matches!(props[*slot].kind, Kind::Scalar(_)) {
            return Err(Error::input(source, format!("the PLY vertex property `{axis}` is a list, expected a number")));
        }
    }
    let props = &elements[face].props;
    let indices = props
        .iter()
        .position(|p| p.name == "vertex_indices" || p.name == "vertex_index")
        .ok_or_else(|| Error::input(source, "the PLY `face` element has no `vertex_indices` list"))?;
    match props[indices].kind {
        Kind::List { item, .. } if item.is_integer() => {}
        _ => {
            return Err(Error::input(source, "the PLY face property `vertex_indices` must be a list of integers"));
        }
    }
    Ok(Header { format, elements, data_start, lines: number, vertex, xyz, face, indices, albedo: None })
}

/// Where a value could not be read: the data ended, or (ASCII) a token is not a number.
enum Bad {
    End,
    Token { line: usize, token: String },
}

/// One encoding's data reader. Integers come back as i64 (every PLY integer type fits).
trait Data {
    fn float(&mut self, t: Scalar) -> std::result::Result<f64, Bad>;
    fn int(&mut self, t: Scalar) -> std::result::Result<i64, Bad>;
    fn skip(&mut self, t: Scalar) -> std::result::Result<(), Bad>;
}

struct BinaryData<'a> {
    data: &'a [u8],
    pos: usize,
    big: bool,
}

impl BinaryData<'_> {
    #[inline]
    fn take<const N: usize>(&mut self) -> std::result::Result<[u8; N], Bad> {
        let bytes = self.data.get(self.pos..self.pos + N).ok_or(Bad::End)?;
        self.pos += N;
        Ok(bytes.try_into().expect("slice of length N"))
    }
}

macro_rules! number {
    ($self:ident, $ty:ty) => {{
        let b = $self.take()?;
        if $self.big { <$ty>::from_be_bytes(b) } else { <$ty>::from_le_bytes(b) }
    }};
}

impl Data for BinaryData<'_> {
    #[inline]
    fn float(&mut self, t: Scalar) -> std::result::Result<f64, Bad> {
        Ok(match t {
            Scalar::F32 => f64::from(number!(self, f32)),
            Scalar::F64 => number!(self, f64),
            _ => self.int(t)? as f64,
        })
    }

    #[inline]
    fn int(&mut self, t: Scalar) -> std::result::Result<i64, Bad> {
        Ok(match t {
            Scalar::I8 => i64::from(number!(self, i8)),
            Scalar::U8 => i64::from(number!(self, u8)),
            Scalar::I16 => i64::from(number!(self, i16)),
            Scalar::U16 => i64::from(number!(self, u16)),
            Scalar::I32 => i64::from(number!(self, i32)),
            Scalar::U32 => i64::from(number!(self, u32)),
            // Not reachable for validated headers; an index stored as float is read exactly.
            Scalar::F32 | Scalar::F64 => self.float(t)? as i64,
        })
    }

    #[inline]
    fn skip(&mut self, t: Scalar) -> std::result::Result<(), Bad> {
        let size = match t {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        };
        if self.data.len() - self.pos < size {
            return Err(Bad::End);
        }
        self.pos += size;
        Ok(())
    }
}

/// ASCII data: whitespace-separated tokens, line breaks not significant (some writers wrap),
/// but counted for error messages.
struct AsciiData<'a> {
    data: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> AsciiData<'a> {
    fn token(&mut self) -> std::result::Result<(&'a [u8], usize), Bad> {
        while let Some(&b) = self.data.get(self.pos) {
            if !b.is_ascii_whitespace() {
                break;
            }
            self.line += usize::from(b == b'\n');
            self.pos += 1;
        }
        let start = self.pos;
        while self.data.get(self.pos).is_some_and(|b| !b.is_ascii_whitespace()) {
            self.pos += 1;
        }
        if start == self.pos { Err(Bad::End) } else { Ok((&self.data[start..self.pos], self.line)) }
    }
}

impl Data for AsciiData<'_> {
    fn float(&mut self, t: Scalar) -> std::result::Result<f64, Bad> {
        let (tok, line) = self.token()?;
        let text = String::from_utf8_lossy(tok);
        // A `float` property is parsed as f32 directly: going through f64 could round twice.
        let value = if t == Scalar::F32 { text.parse::<f32>().map(f64::from) } else { text.parse::<f64>() };
        value.map_err(|_| Bad::Token { line, token: text.into_owned() })
    }

    fn int(&mut self, _: Scalar) -> std::result::Result<i64, Bad> {
        let (tok, line) = self.token()?;
        let text = String::from_utf8_lossy(tok);
        // Some writers print integers as `3.0`: accept those, refuse fractions.
        text.parse::<i64>()
            .ok()
            .or_else(|| text.parse::<f64>().ok().filter(|x| x.fract() == 0.0 && x.abs() < 9e15).map(|x| x as i64))
            .ok_or(Bad::Token { line, token: text.into_owned() })
    }

    fn skip(&mut self, _: Scalar) -> std::result::Result<(), Bad> {
        self.token().map(|_| ())
    }
}

fn plural(name: &str) -> String {
    if name == "vertex" { "vertices".to_string() } else { format!("{name}s") }
}

/// What the decoder does with one property of one element.
#[derive(Clone, Copy)]
enum Role {
    Axis(usize),
    /// Albedo value `slot` (the albedo, or red, green, blue) over `scale`.
    Albedo(usize, f64),
    Indices,
    Skip,
}

/// The decoded data: positions, triangles, and per vertex the albedo factor (empty unless
/// asked for).
type Decoded = (Vec<Vec3>, Vec<[u32; 3]>, Vec<f32>);

/// Reads every element in header order, keeping vertex x, y, z (and albedo, when asked for)
/// and face index lists.
fn decode<D: Data>(h: &Header, d: &mut D, data_len: usize, source: &str) -> Result<Decoded> {
    let n_vertices = h.elements[h.vertex].count;
    // Every record takes at least 3 bytes: a lying header cannot make us allocate terabytes.
    let cap = |count: usize| count.min(data_len / 3 + 1);
    let mut positions = Vec::with_capacity(cap(n_vertices));
    let mut triangles = Vec::with_capacity(cap(h.elements[h.face].count));
    let mut albedo = Vec::with_capacity(if h.albedo.is_some() { cap(n_vertices) } else { 0 });
    let mut polygon: Vec<u32> = Vec::new();
    let albedo_role = |p: usize| match h.albedo {
        Some(AlbedoProps::Albedo(i)) if i == p => Some(Role::Albedo(0, 1.0)),
        Some(AlbedoProps::Colour(c)) => c.iter().position(|&(i, _)| i == p).map(|slot| Role::Albedo(slot, c[slot].1)),
        _ => None,
    };
    for (e, element) in h.elements.iter().enumerate() {
        if element.props.is_empty() {
            continue; // no data at all, whatever the count
        }
        let roles: Vec<Role> = (0..element.props.len())
            .map(|p| match h.xyz.iter().position(|&k| k == p) {
                Some(axis) if e == h.vertex => Role::Axis(axis),
                _ if e == h.vertex && albedo_role(p).is_some() => albedo_role(p).expect("just seen"),
                _ if e == h.face && p == h.indices => Role::Indices,
                _ => Role::Skip,
            })
            .collect();
        let fail = |i: usize, prop: &str, bad: Bad| match bad {
            Bad::End => Error::input(
                source,
                format!(
                    "truncated: header declares {} {}, data ends in {} {i}",
                    element.count,
                    plural(&element.name),
                    element.name
                ),
            ),
            Bad::Token { line, token } => Error::input_at(
                source,
                format!("line {line}"),
                format!("{} {i}, property `{prop}`: expected a number, got `{token}`", element.name),
            ),
        };
        for i in 0..element.count {
            let mut xyz = [0f64; 3];
            let mut value = [0f64; 3];
            for (prop, &role) in element.props.iter().zip(&roles) {
                let fail = |b| fail(i, &prop.name, b);
                match (prop.kind, role) {
                    (Kind::Scalar(t), Role::Axis(axis)) => xyz[axis] = d.float(t).map_err(fail)?,
                    (Kind::Scalar(t), Role::Albedo(slot, scale)) => value[slot] = d.float(t).map_err(fail)? / scale,
                    (Kind::Scalar(t), _) => d.skip(t).map_err(fail)?,
                    (Kind::List { count, item }, role) => {
                        let k = d.int(count).map_err(fail)?;
                        if !matches!(role, Role::Indices) {
                            if k < 0 {
                                return Err(Error::input_at(
                                    source,
                                    format!("{} {i}", element.name),
                                    format!("negative list length {k} in property `{}`", prop.name),
                                ));
                            }
                            for _ in 0..k {
                                d.skip(item).map_err(fail)?;
                            }
                            continue;
                        }
                        if k < 3 {
                            return Err(Error::input_at(
                                source,
                                format!("face {i}"),
                                format!("{k} vertex indices: a face needs at least 3"),
                            ));
                        }
                        polygon.clear();
                        for _ in 0..k {
                            let v = d.int(item).map_err(fail)?;
                            if v < 0 || v as u64 >= n_vertices as u64 {
                                return Err(Error::input_at(
                                    source,
                                    format!("face {i}"),
                                    format!(
                                        "vertex index {v} out of range: header declares {n_vertices} vertices (numbered from 0)"
                                    ),
                                ));
                            }
                            polygon.push(v as u32);
                        }
                        // Fan from the first corner: exact for the convex polygons PLY writers emit.
                        for w in polygon[1..].windows(2) {
                            triangles.push([polygon[0], w[0], w[1]]);
                        }
                    }
                }
            }
            if e == h.vertex {
                let p = Vec3::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32);
                if !p.is_finite() {
                    let why = if xyz.iter().all(|c| c.is_finite()) {
                        "coordinate beyond f32 range"
                    } else {
                        "non-finite coordinate"
                    };
                    return Err(Error::input_at(
                        source,
                        format!("vertex {i}"),
                        format!("{why} ({}, {}, {})", xyz[0], xyz[1], xyz[2]),
                    ));
                }
                positions.push(p);
                if let Some(props) = h.albedo {
                    let a = match props {
                        AlbedoProps::Albedo(_) => value[0] as f32,
                        AlbedoProps::Colour(_) => grey(value[0] as f32, value[1] as f32, value[2] as f32),
                    };
                    if !(a.is_finite() && a >= 0.0) {
                        return Err(Error::input_at(
                            source,
                            format!("vertex {i}"),
                            format!("model.vertex_albedo: albedo factor {a}; expected a finite factor >= 0"),
                        ));
                    }
                    albedo.push(a);
                }
            }
        }
    }
    Ok((positions, triangles, albedo))
}

#[cfg(test)]
mod tests {
    use super::super::tests::input_message;
    use super::super::{load_mesh, shipped_model};
    use super::*;
    use crate::geometry::mesh::MeshReport;
    use crate::geometry::shapes::icosphere;

    #[test]
    fn write_then_parse_is_bit_identical() {
        let (m, _) = load_mesh(&shipped_model("67p.ply")).unwrap();
        let mut bytes = Vec::new();
        write_ply(&m, &mut bytes).unwrap();
        let (p, t) = parse_ply(&bytes, "copy.ply").unwrap();
        assert!(
            p.iter().zip(&m.positions).all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits))
        );
        assert_eq!((p.len(), &t), (m.positions.len(), &m.triangles));
        // Cleaning a clean mesh changes nothing.
        let (again, report) = Mesh::from_raw(p, t, "copy.ply").unwrap();
        assert_eq!(again, m);
        assert_eq!(report, MeshReport { closed: true, ..Default::default() });
    }

    /// The same mesh in any encoding, with extra properties and elements to skip: vertex
    /// colour and normal between the coordinates, a `material` element with a list before the
    /// faces, a per-face property before the index list, and faces as one polygon per record.
    fn write_variant(m: &Mesh, format: &str, coord: &str, count_t: &str, index_t: &str) -> Vec<u8> {
        let mut out = format!(
            "ply\r\nformat {format} 1.0\r\ncomment test variant\r\nobj_info none\r\n\
             element vertex {}\r\nproperty {coord} x\r\nproperty uchar red\r\nproperty {coord} y\r\n\
             property double nx\r\nproperty {coord} z\r\n\
             element material 2\r\nproperty list ushort short names\r\nproperty float shininess\r\n\
             element face {}\r\nproperty ushort flags\r\nproperty list {count_t} {index_t} vertex_indices\r\n\
             end_header\r\n",
            m.positions.len(),
            m.triangles.len()
        )
        .into_bytes();
        let big = format == "binary_big_endian";
        let put = |out: &mut Vec<u8>, ty: &str, v: f64| {
            if format == "ascii" {
                match ty {
                    "float" => out.extend(format!("{} ", v as f32).bytes()),
                    _ => out.extend(format!("{v} ").bytes()),
                }
                return;
            }
            let bytes: Vec<u8> = match (ty, big) {
                ("float", false) => (v as f32).to_le_bytes().to_vec(),
                ("float", true) => (v as f32).to_be_bytes().to_vec(),
                ("double", false) => v.to_le_bytes().to_vec(),
                ("double", true) => v.to_be_bytes().to_vec(),
                ("uchar", _) => vec![v as u8],
                ("short", false) => (v as i16).to_le_bytes().to_vec(),
                ("short", true) => (v as i16).to_be_bytes().to_vec(),
                ("ushort", false) => (v as u16).to_le_bytes().to_vec(),
                ("ushort", true) => (v as u16).to_be_bytes().to_vec(),
                ("int", false) => (v as i32).to_le_bytes().to_vec(),
                ("int", true) => (v as i32).to_be_bytes().to_vec(),
                ("uint", false) => (v as u32).to_le_bytes().to_vec(),
                ("uint", true) => (v as u32).to_be_bytes().to_vec(),
                _ => unreachable!("{ty}"),
            };
            out.extend(bytes);
        };
        let newline = |out: &mut Vec<u8>| {
            if format == "ascii" {
                out.push(b'\n');
            }
        };
        for (p, n) in m.positions.iter().zip(&m.normals) {
            put(&mut out, coord, f64::from(p.x));
            put(&mut out, "uchar", 200.0);
            put(&mut out, coord, f64::from(p.y));
            put(&mut out, "double", f64::from(n.x));
            put(&mut out, coord, f64::from(p.z));
            newline(&mut out);
        }
        for names in [3.0, 0.0] {
            put(&mut out, "ushort", names);
            for k in 0..names as i32 {
                put(&mut out, "short", f64::from(-k));
            }
            put(&mut out, "float", 0.5);
            newline(&mut out);
        }
        for t in &m.triangles {
            put(&mut out, "ushort", 7.0);
            put(&mut out, count_t, 3.0);
            for &v in t {
                put(&mut out, index_t, f64::from(v));
            }
            newline(&mut out);
        }
        out
    }

    #[test]
    fn ascii_and_both_binary_encodings_give_identical_data() {
        let m = icosphere(0.75, 2);
        let want = (m.positions.clone(), m.triangles.clone());
        let variants = [
            ("ascii", "float", "uchar", "int"),
            ("binary_little_endian", "float", "uchar", "int"),
            ("binary_big_endian", "float", "uchar", "int"),
            ("binary_big_endian", "double", "ushort", "uint"),
            ("binary_little_endian", "double", "int", "ushort"),
            ("ascii", "double", "uint", "uint"),
        ];
        for (format, coord, ct, it) in variants {
            let bytes = write_variant(&m, format, coord, ct, it);
            let got = parse_ply(&bytes, "variant.ply").unwrap_or_else(|e| panic!("{format} {coord}: {e}"));
            assert_eq!(got, want, "{format} {coord} {ct} {it}");
        }
        // Our writer too.
        let mut bytes = Vec::new();
        write_ply(&m, &mut bytes).unwrap();
        assert_eq!(parse_ply(&bytes, "ours.ply").unwrap(), want);
    }

    #[test]
    fn polygons_are_fan_triangulated() {
        // A cube of six quads (ASCII, `vertex_index` naming, LF line ends).
        let text = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
                    element face 6\nproperty list uchar int vertex_index\nend_header\n\
                    0 0 0\n1 0 0\n0 1 0\n1 1 0\n0 0 1\n1 0 1\n0 1 1\n1 1 1\n\
                    4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5\n";
        let (p, t) = parse_ply(text.as_bytes(), "cube.ply").unwrap();
        assert_eq!((p.len(), t.len()), (8, 12));
        assert_eq!(&t[..2], &[[0, 2, 3], [0, 3, 1]]);
        let (m, r) = Mesh::from_raw(p, t, "cube.ply").unwrap();
        assert!(r.closed && !r.flipped);
        assert!((m.signed_volume() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn broken_files_are_input_errors_that_say_what_is_wrong() {
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                      property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let with_data = |coords: [f32; 9], idx: [i32; 3]| {
            let mut b = header.as_bytes().to_vec();
            coords.iter().for_each(|c| b.extend(c.to_le_bytes()));
            b.push(3);
            idx.iter().for_each(|i| b.extend(i.to_le_bytes()));
            b
        };
        let tri = [0., 0., 0., 1., 0., 0., 0., 1., 0.];
        assert!(parse_ply(&with_data(tri, [0, 1, 2]), "ok.ply").is_ok());

        let cases: Vec<(Vec<u8>, &[&str])> = vec![
            (vec![], &["x.ply", "empty file"]),
            (b"solid ascii\nfacet".to_vec(), &["x.ply", "not a PLY file"]),
            (header.as_bytes().to_vec(), &["x.ply", "truncated: header declares 3 vertices, data ends in vertex 0"]),
            (header.replace("end_header\n", "").into_bytes(), &["x.ply", "no `end_header`"]),
            (
                header.replace("float y", "flaot y").into_bytes(),
                &["x.ply: header line 5", "unknown property type", "flaot"],
            ),
            (header.replace("element face 1", "element face one").into_bytes(), &["header line 7", "count"]),
            (
                header.replace("binary_little_endian", "binary_middle_endian").into_bytes(),
                &["header line 2", "unknown format"],
            ),
            (header.replace("property float y\n", "").into_bytes(), &["x.ply", "no `y` property"]),
            (header.replace("vertex_indices", "corners").into_bytes(), &["x.ply", "no `vertex_indices`"]),
            (with_data(tri, [0, 1, 3]), &["x.ply: face 0", "vertex index 3 out of range", "3 vertices"]),
            (with_data(tri, [0, -1, 2]), &["x.ply: face 0", "vertex index -1 out of range"]),
            (with_data([0., 0., 0., 1., f32::NAN, 0., 0., 1., 0.], [0, 1, 2]), &["x.ply: vertex 1", "non-finite"]),
            (
                with_data(tri, [0, 1, 2])[..header.len() + 36 + 3].to_vec(),
                &["truncated: header declares 1 faces, data ends in face 0"],
            ),
            (
                b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                  element face 0\nproperty list uchar int vertex_indices\nend_header\n0 abc 0\n"
                    .to_vec(),
                &["x.ply: line 10", "vertex 0, property `y`", "`abc`"],
            ),
        ];
        for (bytes, wanted) in cases {
            let msg = input_message(parse_ply(&bytes, "x.ply"));
            for w in wanted {
                assert!(msg.contains(w), "`{msg}` lacks `{w}`");
            }
        }

        // Half of Bennu: the cut falls inside the face list.
        let bennu = std::fs::read(shipped_model("bennu.ply")).unwrap();
        let msg = input_message(parse_ply(&bennu[..bennu.len() / 2], "bennu.ply"));
        assert!(msg.starts_with("bennu.ply: truncated: header declares 196608 faces, data ends in face "), "{msg}");
        println!("{msg}");
    }
}
