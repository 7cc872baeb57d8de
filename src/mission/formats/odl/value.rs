//! What a label says: values with their units, statements, and the [`Label`] with its
//! accessors (an error names the file and the keyword).

use super::units::Unit;
use crate::error::{Error, Result};

/// A value, with the unit written after it (`<km>`), if any.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Integer(i64),
    Real(f64),
    /// Quoted text, quotes removed, line breaks and the blanks around them kept as one space.
    Text(String),
    /// `'symbol'`.
    Symbol(String),
    /// An unquoted identifier or date-time: `NULL`, `UP`, `2014-03-20T20:49:59.690`.
    Literal(String),
    Sequence(Vec<Value>),
    Set(Vec<Value>),
    WithUnit(Box<Value>, String),
}

impl Value {
    /// The value without its unit.
    pub fn bare(&self) -> &Value {
        match self {
            Value::WithUnit(v, _) => v,
            v => v,
        }
    }

    pub fn unit(&self) -> Option<&str> {
        match self {
            Value::WithUnit(_, u) => Some(u),
            _ => None,
        }
    }

    /// A number (integer or real).
    pub fn as_f64(&self) -> Option<f64> {
        match self.bare() {
            Value::Integer(i) => Some(*i as f64),
            Value::Real(r) => Some(*r),
            _ => None,
        }
    }

    /// Text, symbol or literal as a string.
    pub fn as_str(&self) -> Option<&str> {
        match self.bare() {
            Value::Text(s) | Value::Symbol(s) | Value::Literal(s) => Some(s),
            _ => None,
        }
    }

    pub fn as_seq(&self) -> Option<&[Value]> {
        match self.bare() {
            Value::Sequence(v) | Value::Set(v) => Some(v),
            _ => None,
        }
    }

    /// `NULL`, `N/A`, `UNK`: PDS's "no value".
    pub fn is_null(&self) -> bool {
        self.as_str().is_some_and(|s| ["NULL", "N/A", "UNK", "UNKNOWN"].iter().any(|n| s.eq_ignore_ascii_case(n)))
    }
}

/// One `name = value` statement, or a block.
#[derive(Debug, Clone, PartialEq)]
pub enum Statement {
    Attribute {
        name: String,
        value: Value,
        line: usize,
    },
    /// `OBJECT = name` / `GROUP = name` and what they hold.
    Block {
        kind: BlockKind,
        name: String,
        body: Vec<Statement>,
        line: usize,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockKind {
    Object,
    Group,
}

/// A parsed label.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    pub source: String,
    pub statements: Vec<Statement>,
    /// Bytes of the label up to and including its END line.
    pub length: usize,
}

impl Label {
    /// A top-level or group attribute (groups are searched too, and `OBJECT = FILE`
    /// wrappers, which hold a file's whole description; other objects are not, since their
    /// attributes describe the object, e.g. an IMAGE's LINES).
    pub fn get(&self, name: &str) -> Option<&Value> {
        fn find<'a>(st: &'a [Statement], name: &str) -> Option<&'a Value> {
            for s in st {
                match s {
                    Statement::Attribute { name: n, value, .. } if n.eq_ignore_ascii_case(name) => return Some(value),
                    Statement::Block { kind, name: block, body, .. }
                        if *kind == BlockKind::Group || block.eq_ignore_ascii_case("FILE") =>
                    {
                        if let Some(v) = find(body, name) {
                            return Some(v);
                        }
                    }
                    _ => {}
                }
            }
            None
        }
        find(&self.statements, name)
    }

    /// The attributes of the first `OBJECT = name`, at the top level or inside an
    /// `OBJECT = FILE` wrapper.
    pub fn object(&self, name: &str) -> Option<&[Statement]> {
        fn find<'a>(st: &'a [Statement], name: &str) -> Option<&'a [Statement]> {
            st.iter().find_map(|s| match s {
                Statement::Block { kind: BlockKind::Object, name: n, body, .. } if n.eq_ignore_ascii_case(name) => {
                    Some(body.as_slice())
                }
                Statement::Block { kind: BlockKind::Object, name: n, body, .. } if n.eq_ignore_ascii_case("FILE") => {
                    find(body, name)
                }
                _ => None,
            })
        }
        find(&self.statements, name)
    }

    fn missing(&self, name: &str, what: &str) -> Error {
        Error::input_at(&self.source, format!("keyword {name}"), format!("missing; expected {what}"))
    }

    fn bad(&self, name: &str, what: &str, got: &Value) -> Error {
        Error::input_at(&self.source, format!("keyword {name}"), format!("expected {what}, got {got:?}"))
    }

    /// A number; an error names the keyword.
    pub fn f64(&self, name: &str) -> Result<f64> {
        let v = self.get(name).ok_or_else(|| self.missing(name, "a number"))?;
        v.as_f64().ok_or_else(|| self.bad(name, "a number", v))
    }

    /// A vector of three numbers `(x, y, z)`.
    pub fn vec3(&self, name: &str) -> Result<[f64; 3]> {
        let v = self.get(name).ok_or_else(|| self.missing(name, "(x, y, z)"))?;
        match v.as_seq() {
            Some([a, b, c]) => match (a.as_f64(), b.as_f64(), c.as_f64()) {
                (Some(a), Some(b), Some(c)) => Ok([a, b, c]),
                _ => Err(self.bad(name, "three numbers", v)),
            },
            _ => Err(self.bad(name, "(x, y, z)", v)),
        }
    }

    /// A sequence of four numbers.
    pub fn vec4(&self, name: &str) -> Result<[f64; 4]> {
        let v = self.get(name).ok_or_else(|| self.missing(name, "(a, b, c, d)"))?;
        match v.as_seq() {
            Some([a, b, c, d]) => match (a.as_f64(), b.as_f64(), c.as_f64(), d.as_f64()) {
                (Some(a), Some(b), Some(c), Some(d)) => Ok([a, b, c, d]),
                _ => Err(self.bad(name, "four numbers", v)),
            },
            _ => Err(self.bad(name, "(a, b, c, d)", v)),
        }
    }

    /// Text, symbol or literal.
    pub fn text(&self, name: &str) -> Result<String> {
        let v = self.get(name).ok_or_else(|| self.missing(name, "a text value"))?;
        v.as_str().map(str::to_string).ok_or_else(|| self.bad(name, "a text value", v))
    }

    /// A number converted to `unit` from the unit written after it (a bare number is taken
    /// as written in `unit`); a unit of another dimension, or unknown, is refused naming the
    /// keyword and the unit.
    pub fn f64_in(&self, name: &str, unit: Unit) -> Result<f64> {
        let v = self.get(name).ok_or_else(|| self.missing(name, &format!("a number in {}", unit.symbol())))?;
        self.number_in(name, v, unit)
    }

    /// [`Label::vec3`] with each component converted to `unit`, as [`Label::f64_in`].
    pub fn vec3_in(&self, name: &str, unit: Unit) -> Result<[f64; 3]> {
        let v = self.get(name).ok_or_else(|| self.missing(name, "(x, y, z)"))?;
        // A unit after the closing parenthesis applies to every component.
        let outer = v.unit();
        match v.as_seq() {
            Some([a, b, c]) => {
                let one = |x: &Value| match (x.unit(), outer) {
                    (None, Some(u)) => self.number_in(name, &Value::WithUnit(Box::new(x.clone()), u.to_string()), unit),
                    _ => self.number_in(name, x, unit),
                };
                Ok([one(a)?, one(b)?, one(c)?])
            }
            _ => Err(self.bad(name, "(x, y, z)", v)),
        }
    }

    /// `v` (the value of `name`) as a number in `unit`.
    pub fn number_in(&self, name: &str, v: &Value, unit: Unit) -> Result<f64> {
        let x = v.as_f64().ok_or_else(|| self.bad(name, "a number", v))?;
        match v.unit() {
            None => Ok(x),
            Some(u) => unit.factor_from(u).map(|f| convert(x, f)).ok_or_else(|| {
                Error::input_at(
                    &self.source,
                    format!("keyword {name}"),
                    format!("unit <{u}> is not one this reader converts to {}", unit.symbol()),
                )
            }),
        }
    }
}

/// `x * factor`, dividing by the inverse where that is a whole number (`89 <ms>` is
/// `89 / 1000` = 0.089 to the last bit, where `89 * 1e-3` is not).
fn convert(x: f64, factor: f64) -> f64 {
    let inverse = 1.0 / factor;
    if factor < 1.0 && (inverse - inverse.round()).abs() <= 1e-9 * inverse { x / inverse.round() } else { x * factor }
}
