//! Tables of ISIS3 cubes ([`isis`](super::isis)): `Object = Table` (found by its `Name`) with
//! `StartByte` (1-based), `Records`, `Bytes`, `ByteOrder` and a `Group = Field` per field
//! (`Name`, `Type` `Double`/`Integer`/`Real`/`Text`, `Size`); a record is the fields packed in
//! order. And the tables `spiceinit` attaches, as time series (ISIS `SpiceRotation` and
//! `SpicePosition` caches):
//!
//! - rotations (`InstrumentPointing`, `BodyRotation`): `J2000Q0..Q3` (scalar first, SPICE's
//!   `q2m` convention) take J2000 vectors into the first of the table's `TimeDependentFrames`;
//!   `ConstantRotation` (3 x 3, row-major) then takes that frame into the first of its
//!   `ConstantFrames`; `ET` (s past J2000 TDB) per record;
//! - positions (`InstrumentPosition`, `SunPosition`): `J2000X/Y/Z` (km, J2000) and, with
//!   `CacheType = HermiteSpline`, the velocities `J2000XV/YV/ZV` (km/s); `ET` per record.
//!
//! One record is the value at any time (spiceinit's sample of a frame at its exposure centre);
//! several are interpolated (rotations along the great circle between the two records around
//! the time, as ISIS's `raxisa`/`axisar`; positions linearly, or by cubic Hermite with the
//! velocities). A time outside the records is an error: nothing is extrapolated.

use glam::{DMat3, DQuat, DVec3};

use super::isis::{Cube, Section, extent};
use super::odl::{BlockKind, Statement};
use crate::error::{Error, Result};

impl Cube {
    /// A table's records from the cube's bytes.
    pub fn table<'a>(&'a self, bytes: &'a [u8], name: &str) -> Result<Table<'a>> {
        Table::read(self.table_section(name)?, bytes)
    }
}

/// The type of a table field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    Double,
    Integer,
    Real,
    Text,
}

/// One `Group = Field` of a table: `size` values of `kind` at `offset` bytes into a record.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub name: String,
    pub kind: FieldType,
    pub size: usize,
    pub offset: usize,
}

impl Field {
    fn bytes(&self) -> usize {
        self.size
            * match self.kind {
                FieldType::Double => 8,
                FieldType::Integer | FieldType::Real => 4,
                FieldType::Text => 1,
            }
    }
}

/// A table of a cube: its label block (keywords such as `ConstantRotation`) and its records.
#[derive(Debug, Clone)]
pub struct Table<'a> {
    pub section: Section<'a>,
    pub fields: Vec<Field>,
    pub records: usize,
    record_bytes: usize,
    data: &'a [u8],
    msb: bool,
}

impl<'a> Table<'a> {
    fn read(section: Section<'a>, bytes: &'a [u8]) -> Result<Table<'a>> {
        let mut fields = Vec::new();
        let mut offset = 0;
        for g in section.body.iter().filter_map(|s| match s {
            Statement::Block { kind: BlockKind::Group, name, body, .. } if name.eq_ignore_ascii_case("Field") => {
                Some(section.nested(BlockKind::Group, name, body))
            }
            _ => None,
        }) {
            let name = g.text("Name")?;
            let g = Section { path: format!("{} > Group Field {name}", section.path), ..g };
            let kind_name = g.text("Type")?;
            let kind = match kind_name.to_ascii_lowercase().as_str() {
                "double" => FieldType::Double,
                "integer" => FieldType::Integer,
                "real" => FieldType::Real,
                "text" => FieldType::Text,
                _ => {
                    return Err(g.error(
                        "Type",
                        format!("unknown field type `{kind_name}`; expected Double, Integer, Real or Text"),
                    ));
                }
            };
            let size = match g.int("Size")? {
                n if n > 0 => n as usize,
                n => return Err(g.error("Size", format!("expected a positive integer, got {n}"))),
            };
            let f = Field { name, kind, size, offset };
            offset += f.bytes();
            fields.push(f);
        }
        if fields.is_empty() {
            return Err(Error::input_at(
                section.source,
                format!("{} > Group Field", section.path),
                "missing: a table needs its fields",
            ));
        }
        let records = section.int("Records")?;
        if records < 0 {
            return Err(section.error("Records", format!("expected a count, got {records}")));
        }
        let records = records as usize;
        let len = section.int("Bytes")?;
        if len != (records * offset) as i64 {
            return Err(
                section.error("Bytes", format!("{len} is not Records ({records}) x the fields' {offset} bytes"))
            );
        }
        let (a, b) = extent(&section, section.int("StartByte")?, len, bytes.len())?;
        let order = section.text("ByteOrder")?;
        let msb = match order.to_ascii_lowercase().as_str() {
            "lsb" => false,
            "msb" => true,
            _ => return Err(section.error("ByteOrder", format!("expected Lsb or Msb, got `{order}`"))),
        };
        Ok(Table { section, fields, records, record_bytes: offset, data: &bytes[a..b], msb })
    }

    fn field(&self, name: &str) -> Result<&Field> {
        self.fields.iter().find(|f| f.name.eq_ignore_ascii_case(name)).ok_or_else(|| {
            Error::input_at(
                self.section.source,
                format!("{} > Group Field {name}", self.section.path),
                format!(
                    "missing; the table has {}",
                    self.fields.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            )
        })
    }

    /// A numeric field's values, per record (`Size` values each).
    pub fn values(&self, name: &str) -> Result<Vec<Vec<f64>>> {
        let f = self.field(name)?;
        let width = match f.kind {
            FieldType::Double => 8,
            FieldType::Integer | FieldType::Real => 4,
            FieldType::Text => {
                return Err(Error::input_at(
                    self.section.source,
                    format!("{} > Group Field {name}, keyword Type", self.section.path),
                    "expected a number field, got Text",
                ));
            }
        };
        let mut out = Vec::with_capacity(self.records);
        for r in 0..self.records {
            let at = r * self.record_bytes + f.offset;
            out.push(
                (0..f.size)
                    .map(|k| {
                        let b = &self.data[at + k * width..at + (k + 1) * width];
                        let mut a = [0u8; 8];
                        a[..width].copy_from_slice(b);
                        if self.msb {
                            a[..width].reverse();
                        }
                        match f.kind {
                            FieldType::Double => f64::from_le_bytes(a),
                            FieldType::Integer => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
                            _ => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
                        }
                    })
                    .collect(),
            );
        }
        Ok(out)
    }

    /// A numeric field of one value per record, as a column.
    pub fn column(&self, name: &str) -> Result<Vec<f64>> {
        Ok(self.values(name)?.into_iter().map(|v| v[0]).collect())
    }
}

/// A rotation table: J2000 to its frames over time.
#[derive(Debug, Clone)]
pub struct RotationSeries {
    pub et_s: Vec<f64>,
    /// J2000 to the first time-dependent frame, per record (normalised).
    pub frame_from_j2000: Vec<DQuat>,
    /// `ConstantRotation`: that frame to the first constant frame (identity without one).
    pub constant: DMat3,
    pub time_dependent_frames: Vec<i64>,
    pub constant_frames: Vec<i64>,
    /// The largest | |q| - 1 | over the records' quaternions, as stored.
    pub norm_error: f64,
    /// The largest element of |C C^T - I| for `ConstantRotation`, as stored.
    pub constant_orthonormality: f64,
    source: String,
    path: String,
}

/// A position table: J2000 vectors over time (km, km/s).
#[derive(Debug, Clone)]
pub struct PositionSeries {
    pub et_s: Vec<f64>,
    pub km: Vec<DVec3>,
    /// The velocities, where the table interpolates by Hermite (`CacheType = HermiteSpline`).
    pub km_per_s: Option<Vec<DVec3>>,
    source: String,
    path: String,
}

fn frames(s: &Section, key: &str) -> Result<Vec<i64>> {
    match s.get(key) {
        None => Ok(Vec::new()),
        Some(_) => s.f64s(key)?.into_iter().map(|v| Ok(v as i64)).collect(),
    }
}

fn columns3(t: &Table, names: [&str; 3]) -> Result<Vec<DVec3>> {
    let [x, y, z] = names.map(|n| t.column(n));
    let (x, y, z) = (x?, y?, z?);
    Ok((0..x.len()).map(|i| DVec3::new(x[i], y[i], z[i])).collect())
}

/// The record pair around `et` and the fraction between them; None with one record.
fn bracket(et_s: &[f64], et: f64, source: &str, path: &str) -> Result<Option<(usize, f64)>> {
    if et_s.len() == 1 {
        return Ok(None);
    }
    if et_s.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::input_at(source, format!("{path} > Group Field ET"), "the records' times do not increase"));
    }
    let (first, last) = (et_s[0], et_s[et_s.len() - 1]);
    if !(first..=last).contains(&et) {
        return Err(Error::input_at(
            source,
            format!("{path} > Group Field ET"),
            format!("the time {et} s is outside the records' {first} .. {last} s (nothing is extrapolated)"),
        ));
    }
    let i = et_s.partition_point(|&t| t <= et).clamp(1, et_s.len() - 1) - 1;
    Ok(Some((i, (et - et_s[i]) / (et_s[i + 1] - et_s[i]))))
}

impl RotationSeries {
    pub fn read(cube: &Cube, bytes: &[u8], name: &str) -> Result<RotationSeries> {
        let t = cube.table(bytes, name)?;
        let [q0, q1, q2, q3] = ["J2000Q0", "J2000Q1", "J2000Q2", "J2000Q3"].map(|n| t.column(n));
        let (q0, q1, q2, q3) = (q0?, q1?, q2?, q3?);
        let mut norm_error: f64 = 0.0;
        let mut quats = Vec::with_capacity(t.records);
        for (i, &w) in q0.iter().enumerate() {
            let raw = DQuat::from_xyzw(q1[i], q2[i], q3[i], w);
            let n = raw.length();
            if !(n > 0.5 && n < 2.0) {
                return Err(Error::input_at(
                    t.section.source,
                    format!("{} > Group Field J2000Q0", t.section.path),
                    format!("record {}: a quaternion of norm {n}, not a rotation", i + 1),
                ));
            }
            norm_error = norm_error.max((n - 1.0).abs());
            quats.push(raw / n);
        }
        let constant = match t.section.get("ConstantRotation") {
            None => DMat3::IDENTITY,
            Some(_) => {
                let m = t.section.f64s("ConstantRotation")?;
                let m: [f64; 9] = m.try_into().map_err(|m: Vec<f64>| {
                    t.section
                        .error("ConstantRotation", format!("expected 9 numbers (3 x 3, row-major), got {}", m.len()))
                })?;
                DMat3::from_cols_array(&m).transpose()
            }
        };
        let dev = constant * constant.transpose() - DMat3::IDENTITY;
        let constant_orthonormality = dev.to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if constant_orthonormality > 1e-3 {
            return Err(t
                .section
                .error("ConstantRotation", format!("not a rotation (|C C^T - I| = {constant_orthonormality:.3e})")));
        }
        Ok(RotationSeries {
            et_s: t.column("ET")?,
            frame_from_j2000: quats,
            constant,
            time_dependent_frames: frames(&t.section, "TimeDependentFrames")?,
            constant_frames: frames(&t.section, "ConstantFrames")?,
            norm_error,
            constant_orthonormality,
            source: t.section.source.to_string(),
            path: t.section.path.clone(),
        })
    }

    /// J2000 to the first time-dependent frame at `et` (s past J2000 TDB).
    pub fn time_dependent_at(&self, et: f64) -> Result<DMat3> {
        let q = match bracket(&self.et_s, et, &self.source, &self.path)? {
            None => self.frame_from_j2000[0],
            Some((i, f)) => {
                let (a, mut b) = (self.frame_from_j2000[i], self.frame_from_j2000[i + 1]);
                if a.dot(b) < 0.0 {
                    b = -b;
                }
                a.slerp(b, f)
            }
        };
        Ok(DMat3::from_quat(q))
    }

    /// J2000 to the table's last frame (`ConstantRotation` after the time-dependent one).
    pub fn at(&self, et: f64) -> Result<DMat3> {
        Ok(self.constant * self.time_dependent_at(et)?)
    }
}

impl PositionSeries {
    pub fn read(cube: &Cube, bytes: &[u8], name: &str) -> Result<PositionSeries> {
        let t = cube.table(bytes, name)?;
        let hermite = t
            .section
            .get("CacheType")
            .and_then(|v| v.as_str())
            .is_some_and(|c| c.eq_ignore_ascii_case("HermiteSpline"));
        Ok(PositionSeries {
            et_s: t.column("ET")?,
            km: columns3(&t, ["J2000X", "J2000Y", "J2000Z"])?,
            km_per_s: if hermite { Some(columns3(&t, ["J2000XV", "J2000YV", "J2000ZV"])?) } else { None },
            source: t.section.source.to_string(),
            path: t.section.path.clone(),
        })
    }

    /// The position at `et` (s past J2000 TDB), km, J2000.
    pub fn at(&self, et: f64) -> Result<DVec3> {
        let Some((i, f)) = bracket(&self.et_s, et, &self.source, &self.path)? else {
            return Ok(self.km[0]);
        };
        let (p0, p1) = (self.km[i], self.km[i + 1]);
        Ok(match &self.km_per_s {
            None => p0.lerp(p1, f),
            Some(v) => {
                // Cubic Hermite on [t_i, t_i+1], the velocities scaled to the interval.
                let h = self.et_s[i + 1] - self.et_s[i];
                let (f2, f3) = (f * f, f * f * f);
                p0 * (2.0 * f3 - 3.0 * f2 + 1.0)
                    + v[i] * (h * (f3 - 2.0 * f2 + f))
                    + p1 * (-2.0 * f3 + 3.0 * f2)
                    + v[i + 1] * (h * (f3 - f2))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cube label with one rotation and one position table of three records each, and the
    /// records after the label.
    fn series_cube() -> Vec<u8> {
        let field =
            |n: &str| format!("  Group = Field\n    Name = {n}\n    Type = Double\n    Size = 1\n  End_Group\n");
        let mut label = String::from("Object = IsisCube\nEnd_Object\n");
        label += "Object = Table\n  Name = R\n  StartByte = 4097\n  Records = 3\n  Bytes = 120\n  ByteOrder = Lsb\n  \
                  TimeDependentFrames = (-64000, 1)\n  ConstantFrames = (-64081, -64000)\n  ConstantRotation = (0, 1, 0, -1, 0, 0, 0, 0, 1)\n";
        for n in ["J2000Q0", "J2000Q1", "J2000Q2", "J2000Q3", "ET"] {
            label += &field(n);
        }
        label += "End_Object\nObject = Table\n  Name = P\n  StartByte = 4217\n  Records = 3\n  Bytes = 168\n  ByteOrder = Lsb\n  CacheType = HermiteSpline\n";
        for n in ["J2000X", "J2000Y", "J2000Z", "J2000XV", "J2000YV", "J2000ZV", "ET"] {
            label += &field(n);
        }
        label += "End_Object\nEnd\n";
        let mut b = label.into_bytes();
        assert!(b.len() < 4096);
        b.resize(4096, 0);
        // Rotations about z by 0, 10 and 20 deg at t = 0, 1, 2 s.
        for (k, t) in [0.0f64, 1.0, 2.0].iter().enumerate() {
            let q = DQuat::from_rotation_z((10.0 * k as f64).to_radians());
            for v in [q.w, q.x, q.y, q.z, *t] {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        // x = t^3 km (velocity 3 t^2): Hermite is exact for a cubic.
        for t in [0.0f64, 1.0, 2.0] {
            for v in [t * t * t, 0.0, 1.0, 3.0 * t * t, 0.0, 0.0, t] {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b
    }

    #[test]
    fn time_series_interpolate_between_records() {
        let b = series_cube();
        let cube = Cube::parse(&b, "s.cub").unwrap();
        let r = RotationSeries::read(&cube, &b, "R").unwrap();
        assert_eq!((r.time_dependent_frames[0], r.constant_frames[0]), (-64000, -64081));
        let want = DMat3::from_rotation_z(15.0f64.to_radians());
        assert!((r.time_dependent_at(1.5).unwrap() - want).abs_diff_eq(DMat3::ZERO, 1e-12));
        // ConstantRotation is row-major: its first row (0, 1, 0) takes y into x.
        assert!((r.at(0.0).unwrap() * DVec3::Y - DVec3::X).length() < 1e-12);
        assert!(r.norm_error < 1e-15 && r.constant_orthonormality == 0.0);
        let p = PositionSeries::read(&cube, &b, "P").unwrap();
        assert!((p.at(1.5).unwrap() - DVec3::new(3.375, 0.0, 1.0)).length() < 1e-12);
        let e = p.at(2.5).unwrap_err().to_string();
        assert!(e.contains("s.cub: Object Table P > Group Field ET") && e.contains("outside"), "{e}");
    }

    #[test]
    fn the_shipped_cubes_tables() {
        let b = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/data/real/20200303T213031S138_ncm_L0-reduced.cub"))
            .unwrap();
        let cube = Cube::parse(&b, "c.cub").unwrap();
        let ip = RotationSeries::read(&cube, &b, "InstrumentPointing").unwrap();
        assert_eq!(
            (ip.time_dependent_frames.clone(), ip.constant_frames.clone()),
            (vec![-64000, 1], vec![-64081, -64000])
        );
        assert!(
            ip.norm_error < 1e-12 && ip.constant_orthonormality < 1e-13,
            "{} {}",
            ip.norm_error,
            ip.constant_orthonormality
        );
        let br = RotationSeries::read(&cube, &b, "BodyRotation").unwrap();
        assert_eq!(br.time_dependent_frames[0], 10106);
        let pos = PositionSeries::read(&cube, &b, "InstrumentPosition").unwrap();
        // One record: its value at any time.
        assert!((pos.at(0.0).unwrap().length() - 0.470743352).abs() < 1e-9);
        assert!(pos.km_per_s.is_none());
    }
}
