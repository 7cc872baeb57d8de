//! PDS3 labels: the Object Description Language (PDS Standards Reference v3.8, chapter 12);
//! and ISIS3 cube labels, in PVL (CCSDS 641.0-B-2), the language ODL is a dialect of: one
//! parser, [`Dialect`] says which rules it reads by.
//!
//! Grammar, as parsed here:
//!
//! ```text
//! label      = { statement } "END"
//! statement  = "OBJECT" "=" name { statement } "END_OBJECT" [ "=" name ]
//!            | "GROUP"  "=" name { statement } "END_GROUP"  [ "=" name ]
//!            | [ "^" ] name "=" value
//! name       = letter { letter | digit | "_" | ":" }          (namespaces: ROSETTA:X_START)
//! value      = scalar [ unit ] | "(" [ value { "," value } ] ")" | "{" [ value { "," value } ] "}"
//! scalar     = integer | real | radix-integer (16#39#) | date-time (unquoted, 2014-03-20T20:49:59.690)
//!            | identifier (NULL, UP, TRUE) | "text" (may span lines) | 'symbol'
//! unit       = "<" characters ">"
//! ```
//!
//! Comments `/* ... */` may stand anywhere between tokens; lines end in CR LF or LF. Errors
//! give the line and column and what was expected. Keywords are case-insensitive (`End_Object`).
//!
//! PVL ([`Dialect::Pvl`], what ISIS writes) adds: names with `-`, `.` and `/`
//! (`INS-64081_FOCAL_LENGTH`); unquoted values of any characters but blanks and `=(){},<>"'`
//! (`$base/kernels/lsk/naif0012.tls`, `3/0636542973.02560`), kept as literals where they are
//! not numbers; an unquoted value ending in `-` at a line end continues on the next line
//! (the `-` dropped); `#` comments to the end of the line; `BEGIN_OBJECT`, `ENDOBJECT` and the
//! like for `OBJECT`, `END_OBJECT`.

use crate::error::{Error, Result};

/// Which rules a label is read by: PDS3's ODL, or the PVL of ISIS cubes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    Odl,
    Pvl,
}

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
        matches!(self.as_str(), Some("NULL" | "N/A" | "UNK" | "UNKNOWN"))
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
    /// A top-level or group attribute (groups are searched too; objects are not, since their
    /// attributes describe the object, e.g. an IMAGE's LINES).
    pub fn get(&self, name: &str) -> Option<&Value> {
        fn find<'a>(st: &'a [Statement], name: &str) -> Option<&'a Value> {
            for s in st {
                match s {
                    Statement::Attribute { name: n, value, .. } if n.eq_ignore_ascii_case(name) => return Some(value),
                    Statement::Block { kind: BlockKind::Group, body, .. } => {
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

    /// The attributes of the first `OBJECT = name`.
    pub fn object(&self, name: &str) -> Option<&[Statement]> {
        self.statements.iter().find_map(|s| match s {
            Statement::Block { kind: BlockKind::Object, name: n, body, .. } if n.eq_ignore_ascii_case(name) => {
                Some(body.as_slice())
            }
            _ => None,
        })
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
}

/// Whether the bytes start a PDS3 label (`PDS_VERSION_ID` first).
pub fn is_label(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(64)];
    String::from_utf8_lossy(head).trim_start().starts_with("PDS_VERSION_ID")
}

/// Parses a label from the start of `bytes` (an attached label stops at its END line; the
/// data after it are not read). `source` names the file in errors.
pub fn parse(bytes: &[u8], source: &str) -> Result<Label> {
    parse_dialect(bytes, source, Dialect::Odl)
}

/// [`parse`] by the rules of `dialect`.
pub fn parse_dialect(bytes: &[u8], source: &str, dialect: Dialect) -> Result<Label> {
    let mut p = Parser { s: bytes, i: 0, line: 1, col: 1, source, dialect };
    let mut statements = Vec::new();
    p.block_into(None, &mut statements)?;
    Ok(Label { source: source.to_string(), statements, length: p.i })
}

/// The top-level statements before the first error (all of them for a good label): what a
/// label broken further down still says about itself, for telling products apart.
pub fn parse_prefix(bytes: &[u8], source: &str) -> Label {
    parse_prefix_dialect(bytes, source, Dialect::Odl)
}

/// [`parse_prefix`] by the rules of `dialect`.
pub fn parse_prefix_dialect(bytes: &[u8], source: &str, dialect: Dialect) -> Label {
    let mut p = Parser { s: bytes, i: 0, line: 1, col: 1, source, dialect };
    let mut statements = Vec::new();
    let _ = p.block_into(None, &mut statements);
    Label { source: source.to_string(), statements, length: p.i }
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
    line: usize,
    col: usize,
    source: &'a str,
    dialect: Dialect,
}

impl Parser<'_> {
    fn err(&self, msg: impl Into<String>) -> Error {
        Error::input_at(self.source, format!("line {}, column {}", self.line, self.col), msg.into())
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn bump(&mut self) -> Option<u8> {
        let c = self.peek()?;
        self.i += 1;
        if c == b'\n' {
            self.line += 1;
            self.col = 1;
        } else {
            self.col += 1;
        }
        Some(c)
    }

    /// Skips blanks, line ends and comments.
    fn skip(&mut self) -> Result<()> {
        loop {
            match self.peek() {
                Some(b' ' | b'\t' | b'\r' | b'\n' | 0x0c) => {
                    self.bump();
                }
                Some(b'#') if self.dialect == Dialect::Pvl => {
                    while self.peek().is_some_and(|c| c != b'\n') {
                        self.bump();
                    }
                }
                Some(b'/') if self.s.get(self.i + 1) == Some(&b'*') => {
                    let (line, col) = (self.line, self.col);
                    self.bump();
                    self.bump();
                    loop {
                        match self.bump() {
                            Some(b'*') if self.peek() == Some(b'/') => {
                                self.bump();
                                break;
                            }
                            Some(_) => {}
                            None => {
                                return Err(Error::input_at(
                                    self.source,
                                    format!("line {line}, column {col}"),
                                    "a comment opened with /* is never closed with */",
                                ));
                            }
                        }
                    }
                }
                _ => return Ok(()),
            }
        }
    }

    fn name(&mut self) -> Result<String> {
        let start = self.i;
        if self.peek() == Some(b'^') {
            self.bump();
        }
        if !self.peek().is_some_and(|c| c.is_ascii_alphabetic()) {
            let got = self.peek().map_or("the end of the file".to_string(), |c| format!("`{}`", c as char));
            return Err(self.err(format!("expected a keyword (a letter first), got {got}")));
        }
        let pvl = self.dialect == Dialect::Pvl;
        while self
            .peek()
            .is_some_and(|c| c.is_ascii_alphanumeric() || b"_:".contains(&c) || (pvl && b"-./".contains(&c)))
        {
            self.bump();
        }
        Ok(String::from_utf8_lossy(&self.s[start..self.i]).into_owned())
    }

    fn expect(&mut self, c: u8) -> Result<()> {
        self.skip()?;
        if self.peek() == Some(c) {
            self.bump();
            Ok(())
        } else {
            let got = self.peek().map_or("the end of the file".to_string(), |g| format!("`{}`", g as char));
            Err(self.err(format!("expected `{}`, got {got}", c as char)))
        }
    }

    /// Statements until END (top level: `end` None) or END_OBJECT/END_GROUP.
    fn block(&mut self, end: Option<(BlockKind, &str)>) -> Result<Vec<Statement>> {
        let mut out = Vec::new();
        self.block_into(end, &mut out)?;
        Ok(out)
    }

    /// [`Parser::block`] into `out`, which keeps the statements read before an error.
    fn block_into(&mut self, end: Option<(BlockKind, &str)>, out: &mut Vec<Statement>) -> Result<()> {
        loop {
            self.skip()?;
            // An ISIS label's space ends in NUL bytes: there, as at the end of the file, the
            // label is over.
            if self.peek().is_none() || (self.dialect == Dialect::Pvl && self.peek() == Some(0)) {
                return Err(match end {
                    None => self.err("the label ends without an END statement"),
                    Some((k, name)) => self.err(format!(
                        "{} = {name} is never closed with {}",
                        if k == BlockKind::Object { "OBJECT" } else { "GROUP" },
                        if k == BlockKind::Object { "END_OBJECT" } else { "END_GROUP" }
                    )),
                });
            }
            let line = self.line;
            let name = self.name()?;
            let upper = self.block_keyword(name.to_ascii_uppercase());
            match upper.as_str() {
                "END" if end.is_none() => {
                    // The rest of the END line belongs to the label.
                    while let Some(c) = self.peek() {
                        self.bump();
                        if c == b'\n' {
                            break;
                        }
                    }
                    return Ok(());
                }
                "END" => return Err(self.err("END inside an OBJECT or GROUP")),
                "END_OBJECT" | "END_GROUP" => {
                    let kind = if upper == "END_OBJECT" { BlockKind::Object } else { BlockKind::Group };
                    let Some((want, open)) = end else {
                        return Err(self.err(format!("{upper} without its OBJECT or GROUP")));
                    };
                    if want != kind {
                        return Err(self.err(format!("{upper} closes a block opened with the other keyword ({open})")));
                    }
                    // Optional `= name`, which must match.
                    let save = (self.i, self.line, self.col);
                    self.skip()?;
                    if self.peek() == Some(b'=') {
                        self.bump();
                        self.skip()?;
                        let closing = self.name()?;
                        if !closing.eq_ignore_ascii_case(open) {
                            return Err(self.err(format!("{upper} = {closing} closes {open}")));
                        }
                    } else {
                        (self.i, self.line, self.col) = save;
                    }
                    return Ok(());
                }
                "OBJECT" | "GROUP" => {
                    let kind = if upper == "OBJECT" { BlockKind::Object } else { BlockKind::Group };
                    self.expect(b'=')?;
                    self.skip()?;
                    let block_name = self.name()?;
                    let body = self.block(Some((kind, &block_name)))?;
                    out.push(Statement::Block { kind, name: block_name, body, line });
                }
                _ => {
                    self.expect(b'=')?;
                    let value = self.value()?;
                    out.push(Statement::Attribute { name, value, line });
                }
            }
        }
    }

    /// PVL's other spellings of the block keywords, as ODL's.
    fn block_keyword(&self, upper: String) -> String {
        if self.dialect == Dialect::Odl {
            return upper;
        }
        match upper.as_str() {
            "BEGIN_OBJECT" | "BEGINOBJECT" => "OBJECT".into(),
            "BEGIN_GROUP" | "BEGINGROUP" => "GROUP".into(),
            "ENDOBJECT" => "END_OBJECT".into(),
            "ENDGROUP" => "END_GROUP".into(),
            _ => upper,
        }
    }

    /// An unquoted PVL value: up to a blank or a reserved character; a `-` at the end of a
    /// line continues it on the next (the `-` and the blanks around the line end dropped).
    fn pvl_word(&mut self) -> String {
        let mut word = Vec::new();
        loop {
            while let Some(c) = self.peek().filter(|&c| !is_pvl_reserved(c)) {
                word.push(c);
                self.bump();
            }
            let rest = &self.s[self.i..];
            let line_end = rest.iter().position(|&c| c != b' ' && c != b'\t' && c != b'\r');
            let continues = word.last() == Some(&b'-') && line_end.is_some_and(|k| rest[k] == b'\n');
            if !continues {
                break;
            }
            word.pop();
            while self.peek().is_some_and(|c| c.is_ascii_whitespace()) {
                self.bump();
            }
        }
        String::from_utf8_lossy(&word).into_owned()
    }

    fn value(&mut self) -> Result<Value> {
        self.skip()?;
        let v = match self.peek() {
            Some(b'(') | Some(b'{') => {
                let open = self.bump().expect("peeked");
                let close = if open == b'(' { b')' } else { b'}' };
                let mut items = Vec::new();
                self.skip()?;
                if self.peek() == Some(close) {
                    self.bump();
                } else {
                    loop {
                        items.push(self.value()?);
                        self.skip()?;
                        match self.bump() {
                            Some(b',') => continue,
                            Some(c) if c == close => break,
                            Some(c) => {
                                return Err(self.err(format!(
                                    "expected `,` or `{}` in a {}, got `{}`",
                                    close as char,
                                    if open == b'(' { "sequence" } else { "set" },
                                    c as char
                                )));
                            }
                            None => {
                                return Err(self.err(format!("expected `{}`, got the end of the file", close as char)));
                            }
                        }
                    }
                }
                if open == b'(' { Value::Sequence(items) } else { Value::Set(items) }
            }
            Some(q @ (b'"' | b'\'')) => {
                let (line, col) = (self.line, self.col);
                self.bump();
                let start = self.i;
                while self.peek().is_some_and(|c| c != q) {
                    self.bump();
                }
                if self.peek().is_none() {
                    return Err(Error::input_at(
                        self.source,
                        format!("line {line}, column {col}"),
                        format!("a value opened with {} is never closed", q as char),
                    ));
                }
                let raw = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
                self.bump();
                let text = raw.split_whitespace().collect::<Vec<_>>().join(" ");
                if q == b'"' { Value::Text(text) } else { Value::Symbol(text) }
            }
            Some(c) if self.dialect == Dialect::Pvl && !is_pvl_reserved(c) => {
                let word = self.pvl_word();
                scalar(&word).unwrap_or(Value::Literal(word))
            }
            Some(c) if c.is_ascii_alphanumeric() || c == b'-' || c == b'+' || c == b'.' => {
                let start = self.i;
                while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || b"-+._:#/".contains(&c)) {
                    self.bump();
                }
                let word = String::from_utf8_lossy(&self.s[start..self.i]).into_owned();
                scalar(&word).ok_or_else(|| {
                    self.err(format!("expected a number, date, identifier or quoted text, got `{word}`"))
                })?
            }
            Some(c) => return Err(self.err(format!("expected a value, got `{}`", c as char))),
            None => return Err(self.err("expected a value, got the end of the file")),
        };
        // A unit may follow.
        let save = (self.i, self.line, self.col);
        self.skip()?;
        if self.peek() == Some(b'<') {
            self.bump();
            let start = self.i;
            while self.peek().is_some_and(|c| c != b'>' && c != b'\n') {
                self.bump();
            }
            if self.peek() != Some(b'>') {
                return Err(self.err("a unit opened with < is never closed with >"));
            }
            let unit = String::from_utf8_lossy(&self.s[start..self.i]).trim().to_string();
            self.bump();
            return Ok(Value::WithUnit(Box::new(v), unit));
        }
        (self.i, self.line, self.col) = save;
        Ok(v)
    }
}

/// Characters that end an unquoted PVL value.
fn is_pvl_reserved(c: u8) -> bool {
    c.is_ascii_whitespace() || c == 0 || b"=(){},<>\"'".contains(&c)
}

/// An unquoted word: number, radix integer, date-time or identifier.
fn scalar(w: &str) -> Option<Value> {
    if let Ok(i) = w.parse::<i64>() {
        return Some(Value::Integer(i));
    }
    if w.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '-' || c == '+' || c == '.')
        && let Ok(r) = w.parse::<f64>()
        && r.is_finite()
    {
        return Some(Value::Real(r));
    }
    // 16#39#: a radix integer.
    if let Some((base, rest)) = w.split_once('#')
        && let (Ok(b), Some(digits)) = (base.parse::<u32>(), rest.strip_suffix('#'))
        && (2..=16).contains(&b)
    {
        return i64::from_str_radix(digits, b).ok().map(Value::Integer);
    }
    let first = w.chars().next()?;
    let date_like = first.is_ascii_digit() && w.contains('-');
    let ident = first.is_ascii_alphabetic() && w.chars().all(|c| c.is_ascii_alphanumeric() || "_/:-.".contains(c));
    (date_like || ident).then(|| Value::Literal(w.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const LABEL: &str = "PDS_VERSION_ID = PDS3\r\n/* a comment */\r\nRECORD_BYTES = 512\r\n^IMAGE = 48\r\n\
        ^HEADER = (\"M0.FIT\", 5)\r\nNOTE = \"two\r\n   lines\"\r\nRA = 247.83928 <DEG>\r\n\
        V = (-87504483.726 <km>, 554270582.091 <km>,\r\n    304712663.722 <km>)\r\nT = 2014-03-20T20:49:59.690\r\n\
        MASK = \"16#39#\"\r\nR = 16#39#\r\nSET = {A, B}\r\nQ = NULL\r\n\
        GROUP = G\r\n  ROSETTA:X_START = 960\r\nEND_GROUP = G\r\n\
        OBJECT = IMAGE\r\n  LINES = 2048\r\nEND_OBJECT = IMAGE\r\nEND\r\nbinary data \x00\x01";

    #[test]
    fn the_grammar_on_a_label_with_every_construct() {
        let l = parse(LABEL.as_bytes(), "t.lbl").unwrap();
        assert_eq!(l.f64("RECORD_BYTES").unwrap(), 512.0);
        assert_eq!(l.get("^IMAGE").unwrap(), &Value::Integer(48));
        let h = l.get("^HEADER").unwrap().as_seq().unwrap();
        assert_eq!((h[0].as_str(), h[1].as_f64()), (Some("M0.FIT"), Some(5.0)));
        assert_eq!(l.text("NOTE").unwrap(), "two lines");
        assert_eq!(l.get("RA").unwrap().unit(), Some("DEG"));
        assert_eq!(l.vec3("V").unwrap(), [-87504483.726, 554270582.091, 304712663.722]);
        assert_eq!(l.text("T").unwrap(), "2014-03-20T20:49:59.690");
        assert_eq!(l.get("R").unwrap(), &Value::Integer(0x39));
        assert_eq!(l.get("SET").unwrap(), &Value::Set(vec![Value::Literal("A".into()), Value::Literal("B".into())]));
        assert!(l.get("Q").unwrap().is_null());
        // Groups are searched, objects are not.
        assert_eq!(l.f64("ROSETTA:X_START").unwrap(), 960.0);
        assert!(l.get("LINES").is_none());
        assert!(l.object("IMAGE").is_some());
        assert_eq!(&LABEL.as_bytes()[l.length..], b"binary data \x00\x01");
    }

    #[test]
    fn broken_labels_say_where_and_what() {
        let cases: &[(&str, &str)] = &[
            ("A = 1\nB = \"open\n", "line 2"),
            ("A = 1\nB = (1, 2\n", "end of the file"),
            ("A = 1\n= 3\nEND\n", "keyword"),
            ("OBJECT = IMAGE\nLINES = 3\nEND\n", "END inside"),
            ("OBJECT = IMAGE\nEND_GROUP\nEND\n", "other keyword"),
            ("OBJECT = IMAGE\nEND_OBJECT = TABLE\nEND\n", "closes IMAGE"),
            ("A = 1\nB = 2\n", "without an END"),
            ("A = 1 /* open\nEND\n", "never closed"),
            ("A = 3 <km\nEND\n", "unit"),
            ("A = (1; 2)\nEND\n", "expected `,`"),
            ("A = 1..2.3\nEND\n", "1..2.3"),
        ];
        for (text, want) in cases {
            let e = parse(text.as_bytes(), "bad.lbl").unwrap_err();
            assert!(e.is_input(), "{text}");
            let m = e.to_string();
            assert!(m.contains("bad.lbl") && m.contains(want), "{text:?}: {m}");
        }
    }

    #[test]
    fn the_shipped_labels_parse() {
        let root = env!("CARGO_MANIFEST_DIR");
        let msi = std::fs::read(format!("{root}/data/real/m0126865998f4_2p_iof.lbl")).unwrap();
        let l = parse(&msi, "msi").unwrap();
        assert_eq!(l.vec4("EMECL_SC_QUATERNION").unwrap()[0], 0.6152713528318168);
        assert_eq!(l.text("LINE_DISPLAY_DIRECTION").unwrap(), "UP");
        assert_eq!(l.get("EXPOSURE_DURATION").unwrap().unit(), Some("ms"));
        let nac = std::fs::read(format!("{root}/data/real/N20140320T204855543ID20F22.IMG")).unwrap();
        let l = parse(&nac, "nac").unwrap();
        assert_eq!(l.f64("RECORD_BYTES").unwrap() * (l.f64("^IMAGE").unwrap() - 1.0), 512.0 * 47.0);
        assert!(l.length <= 40 * 512, "{}", l.length);
        assert_eq!(l.f64("NORTH_AZIMUTH").unwrap(), 303.64237);
        assert!(l.get("ORIGIN_ROTATION_QUATERNION").unwrap().is_null());
    }

    #[test]
    fn a_prefix_keeps_what_comes_before_the_first_error() {
        let text = "PDS_VERSION_ID = PDS3\nINSTRUMENT_ID = MSI\nGROUP = G\n  A = 1\nEND_GROUP\nB = )\nEND\n";
        assert!(is_label(text.as_bytes()) && !is_label(b"SIMPLE  =  T"));
        assert!(parse(text.as_bytes(), "p.lbl").is_err());
        let l = parse_prefix(text.as_bytes(), "p.lbl");
        assert_eq!(l.text("INSTRUMENT_ID").unwrap(), "MSI");
        assert_eq!(l.f64("A").unwrap(), 1.0);
        assert!(l.get("B").is_none());
        assert_eq!(parse_prefix(LABEL.as_bytes(), "t.lbl"), parse(LABEL.as_bytes(), "t.lbl").unwrap());
    }
}
