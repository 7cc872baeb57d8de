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
//! Comments `/* ... */` may stand anywhere between tokens, glued to a value too
//! (`1024/* px */`); lines end in CR LF or LF. Errors give the line and column and what was
//! expected. Keywords are case-insensitive (`End_Object`, `lines`). A label may open with
//! comments or an SFDU line (`CCSD3ZF0000100000001NJPL3IF0PDS200000001 = SFDU_LABEL`), and
//! may wrap a file's description in `OBJECT = FILE`, which [`Label::get`] and
//! [`Label::object`] look inside. Numbers with units are read through [`Label::f64_in`]
//! ([`units`]: known units converted, others refused).
//!
//! PVL ([`Dialect::Pvl`], what ISIS writes) adds: names with `-`, `.` and `/`
//! (`INS-64081_FOCAL_LENGTH`); unquoted values of any characters but blanks and `=(){},<>"'`
//! (`$base/kernels/lsk/naif0012.tls`, `3/0636542973.02560`), kept as literals where they are
//! not numbers; an unquoted value ending in `-` at a line end continues on the next line
//! (the `-` dropped); `#` comments to the end of the line; `BEGIN_OBJECT`, `ENDOBJECT` and the
//! like for `OBJECT`, `END_OBJECT`.

pub mod units;
mod value;

pub use units::Unit;
pub use value::{BlockKind, Label, Statement, Value};

use crate::error::{Error, Result};

/// Which rules a label is read by: PDS3's ODL, or the PVL of ISIS cubes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    Odl,
    Pvl,
}

/// Whether the bytes start a PDS3 label: `PDS_VERSION_ID` (any case) is the first keyword,
/// after blanks and comments, and after an SFDU label line
/// (`CCSD3ZF0000100000001NJPL3IF0PDS200000001 = SFDU_LABEL`) if there is one.
pub fn is_label(bytes: &[u8]) -> bool {
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]);
    let mut rest = head.as_ref();
    loop {
        rest = rest.trim_start();
        if let Some(after) = rest.strip_prefix("/*") {
            match after.find("*/") {
                Some(k) => rest = &after[k + 2..],
                None => return false,
            }
        } else if rest.get(..4).is_some_and(|p| p.eq_ignore_ascii_case("CCSD")) {
            match rest.find('\n') {
                Some(k) if rest[..k].to_ascii_uppercase().contains("SFDU_LABEL") => rest = &rest[k + 1..],
                _ => return false,
            }
        } else {
            return rest.get(..14).is_some_and(|p| p.eq_ignore_ascii_case("PDS_VERSION_ID"));
        }
    }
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

    /// Whether `/*` starts here.
    fn comment_opens(&self) -> bool {
        self.peek() == Some(b'/') && self.s.get(self.i + 1) == Some(&b'*')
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
            while let Some(c) = self.peek().filter(|&c| !is_pvl_reserved(c) && !self.comment_opens()) {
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
                // A comment may follow a value with no blank between (`1024/* px */`).
                while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || b"-+._:#/".contains(&c))
                    && !self.comment_opens()
                {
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
mod tests;
