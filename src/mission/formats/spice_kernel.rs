//! SPICE text kernels (instrument kernels `.ti`, frame and constants kernels): the variables
//! their `\begindata` sections assign, as values (NAIF, "Kernel Required Reading"). A small
//! reader, so that what an importer needs from a kernel does not need the SPICE toolkit.
//!
//! Grammar, as read here: lines between `\begindata` and `\begintext` (each alone on its line)
//! are data, everything else is comment. Data are assignments `NAME = value` or `NAME +=
//! value` (appends); a value is a number (`-5.3766E-01`, `1.0D-3`, integers), a quoted string
//! (`'OPENCV'`, with `''` for a quote), a date-time (`@2019-JAN-01`), or a list of them in
//! parentheses (commas optional, lines may break anywhere between items). Later kernels
//! override earlier ones, as SPICE's kernel pool does ([`TextKernel::extend`]). Errors name the
//! file, the line and what was expected, or the variable.

use std::collections::BTreeMap;

use crate::error::{Error, Result};

/// One value of a kernel variable.
#[derive(Debug, Clone, PartialEq)]
pub enum KernelValue {
    Number(f64),
    Text(String),
    /// `@...`, kept as written.
    Date(String),
}

/// The variables of one or more text kernels.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TextKernel {
    /// The files read, in order (`a.ti + b.ti` in errors).
    pub sources: Vec<String>,
    pub variables: BTreeMap<String, Vec<KernelValue>>,
}

/// Whether the bytes look like a SPICE text kernel (`KPL/` first, or a `\begindata` line).
pub fn is_text_kernel(bytes: &[u8]) -> bool {
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(65536)]);
    text.trim_start().starts_with("KPL/") || text.lines().any(|l| l.trim() == "\\begindata")
}

impl TextKernel {
    /// Reads the assignments of a kernel's data sections; `source` names the file in errors.
    pub fn parse(bytes: &[u8], source: &str) -> Result<TextKernel> {
        let text = std::str::from_utf8(bytes).map_err(|e| Error::input(source, format!("not a text kernel: {e}")))?;
        let mut tokens = Vec::new();
        let mut data = false;
        for (n, line) in text.lines().enumerate() {
            match line.trim() {
                "\\begindata" => data = true,
                "\\begintext" => data = false,
                _ if data => tokenize(line, n + 1, source, &mut tokens)?,
                _ => {}
            }
        }
        let mut k = TextKernel { sources: vec![source.to_string()], variables: BTreeMap::new() };
        let mut it = tokens.into_iter().peekable();
        let err = |line: usize, msg: String| Error::input_at(source, format!("line {line}"), msg);
        while let Some((line, tok)) = it.next() {
            let Token::Word(name) = tok else {
                return Err(err(line, format!("expected a variable name, got {}", tok.describe())));
            };
            let append = match it.next() {
                Some((_, Token::Assign)) => false,
                Some((_, Token::Append)) => true,
                Some((l, t)) => return Err(err(l, format!("expected `=` or `+=` after {name}, got {}", t.describe()))),
                None => return Err(err(line, format!("expected `=` after {name}, got the end of the data"))),
            };
            let mut values = Vec::new();
            match it.next() {
                Some((_, Token::Open)) => loop {
                    match it.next() {
                        Some((_, Token::Close)) => break,
                        Some((_, Token::Comma)) => {}
                        Some((l, t)) => values.push(t.clone().value().ok_or_else(|| {
                            err(l, format!("expected a value in {name}'s list, got {}", t.describe()))
                        })?),
                        None => return Err(err(line, format!("{name}: a list opened with ( is never closed"))),
                    }
                },
                Some((l, t)) => values.push(
                    t.clone()
                        .value()
                        .ok_or_else(|| err(l, format!("expected a value for {name}, got {}", t.describe())))?,
                ),
                None => return Err(err(line, format!("expected a value for {name}, got the end of the data"))),
            }
            let slot = k.variables.entry(name).or_default();
            if !append {
                slot.clear();
            }
            slot.extend(values);
        }
        Ok(k)
    }

    /// `later`'s variables over these (as SPICE loads kernels: the last assignment wins).
    pub fn extend(&mut self, later: TextKernel) {
        self.sources.extend(later.sources);
        self.variables.extend(later.variables);
    }

    fn source(&self) -> String {
        self.sources.join(" + ")
    }

    fn error(&self, name: &str, message: impl Into<String>) -> Error {
        Error::input_at(self.source(), format!("keyword {name}"), message)
    }

    pub fn get(&self, name: &str) -> Option<&[KernelValue]> {
        self.variables.get(name).map(Vec::as_slice)
    }

    /// A variable's numbers (all of its values).
    pub fn numbers(&self, name: &str) -> Result<Vec<f64>> {
        let v = self.get(name).ok_or_else(|| self.error(name, "missing; expected numbers"))?;
        v.iter()
            .map(|x| match x {
                KernelValue::Number(n) => Ok(*n),
                other => Err(self.error(name, format!("expected numbers, got {other:?}"))),
            })
            .collect()
    }

    /// A variable of exactly `n` numbers.
    pub fn numbers_n(&self, name: &str, n: usize) -> Result<Vec<f64>> {
        let v = self.numbers(name)?;
        if v.len() != n {
            return Err(self.error(name, format!("expected {n} number(s), got {}", v.len())));
        }
        Ok(v)
    }

    pub fn number(&self, name: &str) -> Result<f64> {
        Ok(self.numbers_n(name, 1)?[0])
    }

    pub fn text(&self, name: &str) -> Result<String> {
        match self.get(name) {
            Some([KernelValue::Text(s)]) => Ok(s.clone()),
            Some(other) => Err(self.error(name, format!("expected one quoted string, got {other:?}"))),
            None => Err(self.error(name, "missing; expected a quoted string")),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Word(String),
    Number(f64),
    Text(String),
    Assign,
    Append,
    Open,
    Close,
    Comma,
}

impl Token {
    fn value(self) -> Option<KernelValue> {
        match self {
            Token::Number(n) => Some(KernelValue::Number(n)),
            Token::Text(s) => Some(KernelValue::Text(s)),
            Token::Word(w) if w.starts_with('@') => Some(KernelValue::Date(w)),
            _ => None,
        }
    }

    fn describe(&self) -> String {
        match self {
            Token::Word(w) => format!("`{w}`"),
            Token::Number(n) => format!("the number {n}"),
            Token::Text(s) => format!("'{s}'"),
            Token::Assign => "`=`".into(),
            Token::Append => "`+=`".into(),
            Token::Open => "`(`".into(),
            Token::Close => "`)`".into(),
            Token::Comma => "`,`".into(),
        }
    }
}

/// A data line's tokens, each with its line number.
fn tokenize(line: &str, n: usize, source: &str, out: &mut Vec<(usize, Token)>) -> Result<()> {
    let b = line.as_bytes();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        match c {
            b' ' | b'\t' | b'\r' => i += 1,
            b'=' => {
                out.push((n, Token::Assign));
                i += 1;
            }
            b'+' if b.get(i + 1) == Some(&b'=') => {
                out.push((n, Token::Append));
                i += 2;
            }
            b'(' | b')' | b',' => {
                out.push((
                    n,
                    [Token::Open, Token::Close, Token::Comma][b"(),".iter().position(|&x| x == c).unwrap()].clone(),
                ));
                i += 1;
            }
            b'\'' => {
                let mut s = String::new();
                i += 1;
                loop {
                    match b.get(i) {
                        Some(b'\'') if b.get(i + 1) == Some(&b'\'') => {
                            s.push('\'');
                            i += 2;
                        }
                        Some(b'\'') => {
                            i += 1;
                            break;
                        }
                        Some(_) => {
                            let ch = line[i..].chars().next().expect("inside the line");
                            s.push(ch);
                            i += ch.len_utf8();
                        }
                        None => {
                            return Err(Error::input_at(
                                source,
                                format!("line {n}"),
                                "a string opened with ' is not closed on its line",
                            ));
                        }
                    }
                }
                out.push((n, Token::Text(s)));
            }
            _ => {
                let start = i;
                while i < b.len() && !b" \t\r=(),'".contains(&b[i]) && !(b[i] == b'+' && b.get(i + 1) == Some(&b'=')) {
                    i += 1;
                }
                let w = &line[start..i];
                let first = w.as_bytes()[0];
                let numeric = first.is_ascii_digit() || (b"+-.".contains(&first) && w.len() > 1);
                if numeric {
                    let v =
                        w.replace(['D', 'd'], "E").parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                            Error::input_at(source, format!("line {n}"), format!("expected a number, got `{w}`"))
                        })?;
                    out.push((n, Token::Number(v)));
                } else {
                    out.push((n, Token::Word(w.to_string())));
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_tagcams_kernel() {
        let bytes =
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/data/real/orex_tagcams_addendum_v06.ti")).unwrap();
        assert!(is_text_kernel(&bytes));
        let k = TextKernel::parse(&bytes, "k.ti").unwrap();
        assert_eq!(k.number("INS-64081_FOCAL_LENGTH").unwrap(), 0.00764);
        assert_eq!(k.number("INS-64082_FOCAL_LENGTH").unwrap(), 0.00761);
        assert_eq!(k.number("INS-64071_FOCAL_LENGTH").unwrap(), 0.00778);
        assert_eq!(k.numbers_n("INS-64081_OPENCV_OD_K", 6).unwrap()[..3], [-0.53766, 0.37526, -0.18368]);
        assert_eq!(k.numbers_n("INS-64081_OPENCV_OD_F", 2).unwrap(), [3473.260, 3473.321]);
        assert_eq!(k.text("INS-64081_DISTORTION_MODEL").unwrap(), "OPENCV");
        assert_eq!(k.text("INS-64071_DISTORTION_MODEL").unwrap(), "NONE");
        // Comment text (outside \begindata) is not read, though it has `=` in it.
        assert!(k.get("v01").is_none() && k.variables.len() == 20 + 20 + 18, "{}", k.variables.len());
    }

    #[test]
    fn the_grammar_and_its_errors() {
        let text =
            "KPL/IK\n\\begindata\nA = ( 1, 2.5D-1\n  -3 )\nB = 'it''s'\nA += 4\nC = @2019-JAN-01\n\\begintext\nD = 1\n";
        let mut k = TextKernel::parse(text.as_bytes(), "t.ti").unwrap();
        assert_eq!(k.numbers("A").unwrap(), [1.0, 0.25, -3.0, 4.0]);
        assert_eq!(k.text("B").unwrap(), "it's");
        assert_eq!(k.get("C").unwrap(), [KernelValue::Date("@2019-JAN-01".into())]);
        assert!(k.get("D").is_none());
        k.extend(TextKernel::parse(b"\\begindata\nB = 'later'\n", "u.ti").unwrap());
        assert_eq!(k.text("B").unwrap(), "later");
        let e = k.number("A").unwrap_err().to_string();
        assert_eq!(e, "t.ti + u.ti: keyword A: expected 1 number(s), got 4");
        for (bad, want) in [
            ("\\begindata\nA = (1, 2\n", "never closed"),
            ("\\begindata\nA = 1.2.3\n", "line 2: expected a number, got `1.2.3`"),
            ("\\begindata\nA 1\n", "expected `=` or `+=` after A"),
            ("\\begindata\nA = 'open\n", "not closed"),
            ("\\begindata\n= 1\n", "expected a variable name"),
        ] {
            let e = TextKernel::parse(bad.as_bytes(), "b.ti").unwrap_err().to_string();
            assert!(e.starts_with("b.ti: ") && e.contains(want), "{bad:?}: {e}");
        }
    }
}
