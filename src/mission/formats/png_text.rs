//! PNGs that keep a FITS header in their text chunks: one `tEXt`, `zTXt` or `iTXt` chunk per
//! card, keyword `fits:KEYWORD`, text the card's value field (`value / comment`), parsed by
//! the FITS value parser ([`Header::from_pairs`]).
//!
//! The pixels are the PNG's (8- or 16-bit grey, unit `PNG DN`) in its own row order: top row
//! first, which is the display (no FITS bottom-up turn applies).

use super::fits::Header;
use crate::error::{Error, Result};
use crate::mission::observation::RealImage;

/// Whether a PNG carries FITS text chunks.
pub fn has_fits_text(bytes: &[u8]) -> bool {
    bytes.starts_with(b"\x89PNG") && bytes.windows(5).any(|w| w == b"fits:")
}

/// The FITS header of a PNG's `fits:` text chunks and its grey pixels; `src` names the file
/// in errors.
pub fn read(src: &str, bytes: &[u8]) -> Result<(Header, RealImage)> {
    // The decoder's errors say what, not where: the chunk walk finds the place.
    let at = |what: &str, e: png::DecodingError| Error::input_at(src, broken_chunk(bytes), format!("{what}: {e}"));
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().map_err(|e| at("not a readable PNG", e))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf).map_err(|e| at("PNG pixels", e))?;
    // Text chunks may follow the image data: read to the end first.
    reader.finish().map_err(|e| at("PNG after the pixels", e))?;
    let mut pairs = Vec::new();
    let meta = reader.info();
    for t in &meta.uncompressed_latin1_text {
        pairs.push((t.keyword.clone(), t.text.clone()));
    }
    for t in &meta.compressed_latin1_text {
        if let Ok(text) = t.get_text() {
            pairs.push((t.keyword.clone(), text));
        }
    }
    for t in &meta.utf8_text {
        if let Ok(text) = t.get_text() {
            pairs.push((t.keyword.clone(), text));
        }
    }
    let pairs: Vec<(String, String)> =
        pairs.into_iter().filter_map(|(k, v)| k.strip_prefix("fits:").map(|k| (k.to_string(), v))).collect();
    let (w, h) = (info.width as usize, info.height as usize);
    let data: Vec<f64> = match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => {
            buf[..w * h * 2].chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]]) as f64).collect()
        }
        (png::ColorType::Grayscale, png::BitDepth::Eight) => buf[..w * h].iter().map(|&v| v as f64).collect(),
        (c, b) => return Err(Error::input_at(src, "chunk IHDR", format!("expected a grey PNG, got {c:?} at {b:?}"))),
    };
    let header = Header::from_pairs(src, &pairs)?;
    Ok((header, RealImage { width: w, height: h, data, unit: "PNG DN".into() }))
}

/// Where a PNG's chunk structure first breaks (a length past the end, a CRC that does not
/// match), else the image data: the place a decoder error is reported at.
fn broken_chunk(bytes: &[u8]) -> String {
    let mut pos = 8;
    let mut first_idat = None;
    let mut index = 0;
    while pos + 12 <= bytes.len() {
        index += 1;
        let len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().expect("4 bytes")) as usize;
        let kind = String::from_utf8_lossy(&bytes[pos + 4..pos + 8]).into_owned();
        let Some(end) = (pos + 12).checked_add(len).filter(|&e| e <= bytes.len()) else {
            return format!("chunk {index} (`{kind}`) at byte {pos}: its length {len} runs past the end of the file");
        };
        let crc = u32::from_be_bytes(bytes[end - 4..end].try_into().expect("4 bytes"));
        if crc32(&bytes[pos + 4..end - 4]) != crc {
            return format!("chunk {index} (`{kind}`) at byte {pos}: its CRC does not match");
        }
        if kind == "IDAT" && first_idat.is_none() {
            first_idat = Some(pos);
        }
        if kind == "IEND" {
            break;
        }
        pos = end;
    }
    match first_idat {
        Some(p) => format!("the image data (IDAT chunks from byte {p})"),
        None => format!("byte {pos} (no IDAT chunk before it)"),
    }
}

/// The CRC-32 of PNG chunks (ISO 3309, reflected polynomial 0xEDB88320).
fn crc32(data: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (n, t) in table.iter_mut().enumerate() {
        let mut c = n as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
        *t = c;
    }
    !data.iter().fold(!0u32, |c, &b| table[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_of_the_standard_check_string() {
        // The check value of CRC-32 (ISO 3309) for "123456789".
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        // The IEND chunk's CRC, as every PNG writes it.
        assert_eq!(crc32(b"IEND"), 0xAE42_6082);
    }
}
