//! FITS headers and primary arrays (NASA/Science Office of Standards and Technology, FITS
//! Standard 4.0): 2880-byte blocks of 80-character cards `KEYWORD = value / comment`, ended by
//! an `END` card, then the data, big-endian, first row first.
//!
//! Hand-written rather than `fitsrs` because what the importer needs is small and exact: every
//! card kept verbatim with its keyword as written (`SC-COM_X`, `NEAR-019`), the same value
//! parser for headers that arrive as PNG text chunks ([`parse_value`]), errors that name the
//! file, the card number and the keyword (a truncated file, a header with no `END`, a value
//! that does not parse) rather than a library's generic message, and `BZERO`/`BSCALE`
//! applied to the pixels (fitsrs leaves them to the caller).
//!
//! Pixel order: FITS stores the first row (NAXIS2 index 1) first, and by convention that row
//! is displayed at the bottom. [`FitsImage::rows_top_down`] turns the array into the display
//! (and renderer) order: row 0 at the top.

use std::path::Path;

mod image;

pub use image::FitsImage;

use crate::error::{Error, Result};

const BLOCK: usize = 2880;
const CARD: usize = 80;

/// A header value as FITS writes it.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Logical(bool),
    Integer(i64),
    Real(f64),
    /// A quoted string, quotes removed, `''` unescaped, trailing blanks dropped (they are not
    /// significant in FITS).
    Text(String),
    /// A keyword with no value (`COMMENT`, `HISTORY`, blank value field).
    None,
    /// A value field that does not parse, kept out of the way: only an accessor that asks for
    /// the keyword refuses it, naming `place` (`card 12`).
    Malformed {
        place: String,
        problem: String,
    },
}

/// One card: keyword, value and comment as written.
#[derive(Debug, Clone, PartialEq)]
pub struct Card {
    pub keyword: String,
    pub value: Value,
    pub comment: String,
}

/// A parsed header: cards in file order, and where the data starts.
#[derive(Debug, Clone)]
pub struct Header {
    /// The file (or PNG, or label) the cards came from, for error messages.
    pub source: String,
    pub cards: Vec<Card>,
    /// Byte offset of the first data block after the header.
    pub data_offset: usize,
}

/// A TAN (gnomonic) world coordinate system as a header writes it (FITS WCS paper II,
/// Calabretta and Greisen 2002): RA/Dec in deg, pixels 1-based in file order (first row at
/// the bottom).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TanWcs {
    /// `CRVAL1/2`: RA and Dec of the reference pixel, deg.
    pub crval_deg: [f64; 2],
    /// `CRPIX1/2`: the reference pixel, 1-based.
    pub crpix: [f64; 2],
    /// `CD1_1..CD2_2`: deg per pixel, rows (RA, Dec), columns (axis 1, axis 2).
    pub cd_deg: [[f64; 2]; 2],
    /// `NAXIS1/2`: width and height, px.
    pub size: [u32; 2],
}

/// Whether the bytes start a FITS file (its first card `SIMPLE  =`).
pub fn is_fits(bytes: &[u8]) -> bool {
    bytes.starts_with(b"SIMPLE  =")
}

/// The text value of `keyword` in the primary header, looked up card by card without parsing
/// the others: a header broken elsewhere still says what it is (for telling products apart).
pub fn peek_text(bytes: &[u8], keyword: &str) -> Option<String> {
    let cards = bytes.chunks_exact(CARD).map_while(|c| std::str::from_utf8(c).ok().filter(|t| t.is_ascii()));
    for text in cards {
        let k = text[..8].trim_end();
        if k == "END" {
            break;
        }
        if k.eq_ignore_ascii_case(keyword) {
            return match (&text[8..10] == "= ").then(|| parse_value(&text[10..])) {
                Some(Ok((Value::Text(t), _))) => Some(t),
                _ => None,
            };
        }
    }
    None
}

/// Parses a card's value field (after `= `) into a value and the comment after `/`.
/// `Err` says what was expected.
pub fn parse_value(field: &str) -> std::result::Result<(Value, String), String> {
    let s = field.trim_start();
    if let Some(rest) = s.strip_prefix('\'') {
        // A string: '' is a quote inside it; it ends at the first lone quote.
        let mut text = String::new();
        let mut chars = rest.char_indices().peekable();
        let mut end = None;
        while let Some((i, c)) = chars.next() {
            if c == '\'' {
                if chars.peek().map(|&(_, c)| c) == Some('\'') {
                    text.push('\'');
                    chars.next();
                } else {
                    end = Some(i + 1);
                    break;
                }
            } else {
                text.push(c);
            }
        }
        let Some(end) = end else { return Err("a string value closed by a quote".into()) };
        let comment = comment_of(&rest[end..])?;
        return Ok((Value::Text(text.trim_end().to_string()), comment));
    }
    let (raw, comment) = match s.find('/') {
        Some(i) => (s[..i].trim(), s[i + 1..].trim().to_string()),
        None => (s.trim(), String::new()),
    };
    let value = match raw {
        "" => Value::None,
        "T" => Value::Logical(true),
        "F" => Value::Logical(false),
        _ => {
            if let Ok(i) = raw.parse::<i64>() {
                Value::Integer(i)
            } else {
                // FITS allows a D exponent (Fortran double).
                let r = raw.replace(['D', 'd'], "E");
                match r.parse::<f64>() {
                    Ok(v) if v.is_finite() => Value::Real(v),
                    _ => return Err(format!("a number, T, F or a quoted string, got `{raw}`")),
                }
            }
        }
    };
    Ok((value, comment))
}

fn comment_of(after: &str) -> std::result::Result<String, String> {
    let t = after.trim();
    if t.is_empty() {
        return Ok(String::new());
    }
    t.strip_prefix('/').map(|c| c.trim().to_string()).ok_or_else(|| format!("a comment after `/`, got `{t}`"))
}

impl Header {
    /// Reads the primary header of a FITS file.
    pub fn read(path: &Path) -> Result<(Header, Vec<u8>)> {
        let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
        let header = Header::parse(&bytes, 0, &path.display().to_string())?;
        Ok((header, bytes))
    }

    /// Parses the header that starts at `offset` of `bytes` (a FITS file, or a PDS product
    /// whose label points into one; an extension's header starts `XTENSION`).
    ///
    /// `COMMENT`, `HISTORY` and blank keywords are free text whatever follows them; `CONTINUE`
    /// cards extend a string that ends in `&` (FITS 4.0 section 4.2.1.2); a `HIERARCH` card's
    /// keyword is the words before its `=` (`ESO DET CHIP`). A card whose value does not parse
    /// is kept as [`Value::Malformed`]: it aborts nothing unless it is asked for.
    pub fn parse(bytes: &[u8], offset: usize, source: &str) -> Result<Header> {
        let mut cards: Vec<Card> = Vec::new();
        let mut pos = offset;
        let mut index = 0;
        loop {
            index += 1;
            let Some(raw) = pos.checked_add(CARD).and_then(|end| bytes.get(pos..end)) else {
                return Err(Error::input_at(
                    source,
                    format!("card {index}"),
                    format!("the header ends at byte {} without an END card (truncated, or not FITS)", bytes.len()),
                ));
            };
            pos += CARD;
            let text = std::str::from_utf8(raw).ok().filter(|t| t.is_ascii());
            if index == 1 {
                let first = text.map(|t| t[..8].trim_end());
                if !matches!(first, Some("SIMPLE" | "XTENSION")) {
                    return Err(Error::input_at(
                        source,
                        "card 1",
                        format!("expected SIMPLE = T, got `{}`", String::from_utf8_lossy(raw).trim_end()),
                    ));
                }
            }
            let place = format!("card {index}");
            let Some(text) = text else {
                let keyword = String::from_utf8_lossy(&raw[..8]).trim_end().to_string();
                let problem = "not ASCII text".to_string();
                cards.push(Card { keyword, value: Value::Malformed { place, problem }, comment: String::new() });
                continue;
            };
            let keyword = text[..8].trim_end().to_string();
            if keyword == "END" {
                break;
            }
            let field = |v: &str| {
                parse_value(v).unwrap_or_else(|m| {
                    let problem = format!("expected {m}");
                    (Value::Malformed { place: place.clone(), problem }, String::new())
                })
            };
            let card = match keyword.as_str() {
                "COMMENT" | "HISTORY" | "" => {
                    Card { keyword, value: Value::None, comment: text[8..].trim().to_string() }
                }
                "CONTINUE" => {
                    if let Some(Card { value: Value::Text(t), comment, .. }) = cards.last_mut()
                        && t.ends_with('&')
                        && let Ok((Value::Text(more), c)) = parse_value(&text[10..])
                    {
                        t.pop();
                        t.push_str(&more);
                        if !c.is_empty() {
                            comment.push_str(&c);
                        }
                        continue;
                    }
                    // A CONTINUE that continues nothing is commentary (the standard's reading).
                    Card { keyword, value: Value::None, comment: text[8..].trim().to_string() }
                }
                "HIERARCH" => match text[8..].split_once('=') {
                    Some((name, v)) if !name.trim().is_empty() => {
                        let (value, comment) = field(v);
                        Card { keyword: name.split_whitespace().collect::<Vec<_>>().join(" "), value, comment }
                    }
                    _ => Card { keyword, value: Value::None, comment: text[8..].trim().to_string() },
                },
                _ if &text[8..10] == "= " => {
                    let (value, comment) = field(&text[10..]);
                    Card { keyword, value, comment }
                }
                _ => Card { keyword, value: Value::None, comment: text[8..].trim_end().to_string() },
            };
            cards.push(card);
        }
        // The data start at the next block boundary.
        let rel = pos - offset;
        let data_offset = offset + rel.div_ceil(BLOCK) * BLOCK;
        Ok(Header { source: source.to_string(), cards, data_offset })
    }

    /// A header from `(keyword, value field)` pairs, as a PNG's `fits:` text chunks keep them.
    pub fn from_pairs(source: &str, pairs: &[(String, String)]) -> Result<Header> {
        let mut cards = Vec::new();
        for (k, field) in pairs {
            let keyword = k.to_ascii_uppercase();
            if matches!(keyword.as_str(), "COMMENT" | "HISTORY" | "") {
                cards.push(Card { keyword, value: Value::None, comment: field.trim().to_string() });
                continue;
            }
            let (value, comment) = parse_value(field).unwrap_or_else(|m| {
                let place = format!("text chunk fits:{k}");
                (Value::Malformed { place, problem: format!("expected {m}") }, String::new())
            });
            cards.push(Card { keyword, value, comment });
        }
        Ok(Header { source: source.to_string(), cards, data_offset: 0 })
    }

    /// Bytes of the HDU's data (`|BITPIX| / 8 * GCOUNT * (PCOUNT + NAXIS1 * ... * NAXISn)`),
    /// without the padding to a block.
    pub fn data_bytes(&self) -> Result<usize> {
        let bad = |k: &str, v: i64| {
            Error::input_at(&self.source, format!("keyword {k}"), format!("expected a size, got {v}"))
        };
        let naxis = self.int("NAXIS")?;
        if !(0..=999).contains(&naxis) {
            return Err(bad("NAXIS", naxis));
        }
        let count = |k: &str, default: i64| -> Result<u64> {
            let v = if self.get(k).is_some() { self.int(k)? } else { default };
            u64::try_from(v).map_err(|_| bad(k, v))
        };
        let mut n: u64 = if naxis == 0 { 0 } else { 1 };
        for i in 1..=naxis {
            n = n.saturating_mul(count(&format!("NAXIS{i}"), -1)?);
        }
        let bitpix = self.int("BITPIX")?;
        let total = (n.saturating_add(count("PCOUNT", 0)?))
            .saturating_mul(count("GCOUNT", 1)?)
            .saturating_mul(bitpix.unsigned_abs() / 8);
        usize::try_from(total).map_err(|_| bad("NAXIS", naxis))
    }

    /// The first card with this keyword.
    pub fn get(&self, keyword: &str) -> Option<&Value> {
        self.cards.iter().find(|c| c.keyword.eq_ignore_ascii_case(keyword)).map(|c| &c.value)
    }

    /// The refusal of a malformed card that was asked for, naming it and where it is.
    fn malformed(&self, keyword: &str, value: &Value) -> Option<Error> {
        match value {
            Value::Malformed { place, problem } => {
                Some(Error::input_at(&self.source, format!("{place}, keyword {keyword}"), problem.clone()))
            }
            _ => None,
        }
    }

    fn missing(&self, keyword: &str, what: &str) -> Error {
        Error::input_at(&self.source, format!("keyword {keyword}"), format!("missing; expected {what}"))
    }

    /// A numeric keyword (integer or real) as f64; an error names the keyword.
    pub fn f64(&self, keyword: &str) -> Result<f64> {
        if let Some(e) = self.get(keyword).and_then(|v| self.malformed(keyword, v)) {
            return Err(e);
        }
        match self.get(keyword) {
            Some(Value::Real(v)) => Ok(*v),
            Some(Value::Integer(v)) => Ok(*v as f64),
            // Some writers quote numbers ('2  ').
            Some(Value::Text(t)) => t.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                Error::input_at(&self.source, format!("keyword {keyword}"), format!("expected a number, got '{t}'"))
            }),
            Some(v) => Err(Error::input_at(
                &self.source,
                format!("keyword {keyword}"),
                format!("expected a number, got {v:?}"),
            )),
            None => Err(self.missing(keyword, "a number")),
        }
    }

    pub fn opt_f64(&self, keyword: &str) -> Result<Option<f64>> {
        if self.get(keyword).is_none() { Ok(None) } else { self.f64(keyword).map(Some) }
    }

    /// An integer keyword.
    pub fn int(&self, keyword: &str) -> Result<i64> {
        if let Some(e) = self.get(keyword).and_then(|v| self.malformed(keyword, v)) {
            return Err(e);
        }
        match self.get(keyword) {
            Some(Value::Integer(v)) => Ok(*v),
            Some(v) => Err(Error::input_at(
                &self.source,
                format!("keyword {keyword}"),
                format!("expected an integer, got {v:?}"),
            )),
            None => Err(self.missing(keyword, "an integer")),
        }
    }

    /// A string keyword.
    pub fn text(&self, keyword: &str) -> Result<String> {
        if let Some(e) = self.get(keyword).and_then(|v| self.malformed(keyword, v)) {
            return Err(e);
        }
        match self.get(keyword) {
            Some(Value::Text(t)) => Ok(t.clone()),
            Some(v) => Err(Error::input_at(
                &self.source,
                format!("keyword {keyword}"),
                format!("expected a quoted string, got {v:?}"),
            )),
            None => Err(self.missing(keyword, "a quoted string")),
        }
    }

    /// The header's TAN WCS (`CTYPE`, `CRVAL`, `CRPIX`, `CD`, `NAXIS1/2`), checked to be one:
    /// the numbers, which [`camera_from_fits_wcs`](crate::mission::pointing::camera_from_fits_wcs)
    /// turns into a camera.
    pub fn tan_wcs(&self) -> Result<TanWcs> {
        for (k, want) in [("CTYPE1", "RA---TAN"), ("CTYPE2", "DEC--TAN")] {
            let t = self.text(k)?;
            if t != want {
                return Err(Error::input_at(
                    &self.source,
                    format!("keyword {k}"),
                    format!("expected '{want}', got '{t}'"),
                ));
            }
        }
        let (w, h) = (self.int("NAXIS1")?, self.int("NAXIS2")?);
        if !(1..=65536).contains(&w) || !(1..=65536).contains(&h) {
            return Err(Error::input_at(
                &self.source,
                "keyword NAXIS1",
                format!("expected an image size, got {w} x {h}"),
            ));
        }
        let cd_deg = [[self.f64("CD1_1")?, self.f64("CD1_2")?], [self.f64("CD2_1")?, self.f64("CD2_2")?]];
        Ok(TanWcs {
            crval_deg: [self.f64("CRVAL1")?, self.f64("CRVAL2")?],
            crpix: [self.f64("CRPIX1")?, self.f64("CRPIX2")?],
            cd_deg,
            size: [w as u32, h as u32],
        })
    }

    /// A string keyword if the header has it; a malformed or non-string one is refused.
    pub fn text_if_present(&self, keyword: &str) -> Result<Option<String>> {
        if self.get(keyword).is_none() { Ok(None) } else { self.text(keyword).map(Some) }
    }

    /// A string keyword if there is one that is a string (anything else, malformed included,
    /// is none: for keywords a reader can do without; [`Header::text_if_present`] refuses).
    pub fn opt_text(&self, keyword: &str) -> Option<String> {
        match self.get(keyword) {
            Some(Value::Text(t)) => Some(t.clone()),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests;
