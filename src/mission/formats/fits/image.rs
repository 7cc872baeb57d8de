//! FITS image arrays: the primary array, or the first IMAGE extension of a file whose primary
//! HDU has none.

use super::{BLOCK, Header, Value};
use crate::error::{Error, Result};

/// The array of a 2-D image HDU, physical values (`BZERO + BSCALE * stored`), in
/// file order (first row first).
#[derive(Debug, Clone)]
pub struct FitsImage {
    pub width: usize,
    pub height: usize,
    /// `width * height` values, row `j` (0-based, file order) at `j * width`; NaN for a
    /// float NaN or an integer BLANK.
    pub data: Vec<f64>,
}

impl FitsImage {
    /// Reads the image of a file whose primary header is `header` from `bytes` (BITPIX 8,
    /// 16, 32, 64, -32, -64): the primary array, or, when the primary HDU has none
    /// (`NAXIS = 0`), the first IMAGE extension, with that extension's own keywords. Extensions
    /// after a primary image are not read. A tile-compressed image (a BINTABLE with
    /// `ZIMAGE = T`) is refused, saying how to decompress it.
    pub fn read(header: &Header, bytes: &[u8]) -> Result<FitsImage> {
        if header.int("NAXIS")? != 0 {
            return FitsImage::read_hdu(header, bytes);
        }
        let src = &header.source;
        let mut pos = header.data_offset;
        let mut hdu = 1;
        while pos < bytes.len() {
            hdu += 1;
            let ext = Header::parse(bytes, pos, src).map_err(|e| {
                Error::input_at(src, format!("HDU {hdu} at byte {pos}"), format!("extension header: {e}"))
            })?;
            let kind = ext.text("XTENSION").map_err(|e| {
                Error::input_at(src, format!("HDU {hdu} at byte {pos}"), format!("expected an extension: {e}"))
            })?;
            let compressed = matches!(ext.get("ZIMAGE"), Some(Value::Logical(true)));
            match kind.trim() {
                "IMAGE" if ext.int("NAXIS")? != 0 => return FitsImage::read_hdu(&ext, bytes),
                "BINTABLE" if compressed => {
                    let how = ext.opt_text("ZCMPTYPE").unwrap_or_else(|| "unknown".into());
                    return Err(Error::input_at(
                        src,
                        format!("HDU {hdu}, keyword ZIMAGE"),
                        format!(
                            "a tile-compressed image (ZCMPTYPE = '{how}'), which this reader does not decompress: \
                             decompress it first with `funpack FILE` (cfitsio), then import the .fits it writes"
                        ),
                    ));
                }
                _ => {}
            }
            let size = ext.data_bytes()?;
            pos = size
                .div_ceil(BLOCK)
                .checked_mul(BLOCK)
                .and_then(|b| b.checked_add(ext.data_offset))
                .unwrap_or(usize::MAX);
        }
        Err(Error::input_at(
            src,
            "keyword NAXIS",
            "the primary HDU has no image (NAXIS = 0) and no IMAGE extension follows it",
        ))
    }

    /// The image of one HDU, described by its own header.
    fn read_hdu(header: &Header, bytes: &[u8]) -> Result<FitsImage> {
        let src = &header.source;
        let bitpix = header.int("BITPIX")?;
        let naxis = header.int("NAXIS")?;
        if naxis != 2 {
            return Err(Error::input_at(
                src,
                "keyword NAXIS",
                format!("expected a 2-D image (NAXIS = 2), got {naxis}"),
            ));
        }
        let dim = |k: &str| -> Result<usize> {
            let v = header.int(k)?;
            if v <= 0 || v > 1 << 16 {
                return Err(Error::input_at(src, format!("keyword {k}"), format!("expected 1 to 65536 px, got {v}")));
            }
            Ok(v as usize)
        };
        let (width, height) = (dim("NAXIS1")?, dim("NAXIS2")?);
        let bytes_per = match bitpix {
            8 => 1,
            16 => 2,
            32 | -32 => 4,
            64 | -64 => 8,
            _ => {
                return Err(Error::input_at(
                    src,
                    "keyword BITPIX",
                    format!("expected 8, 16, 32, 64, -32 or -64, got {bitpix}"),
                ));
            }
        };
        let n = width * height;
        let start = header.data_offset;
        let need = start.saturating_add(n * bytes_per);
        if bytes.len() < need {
            return Err(Error::input_at(
                src,
                format!("data at byte {start}"),
                format!(
                    "truncated: {width} x {height} pixels of BITPIX {bitpix} need {need} bytes, the file has {}",
                    bytes.len()
                ),
            ));
        }
        let bzero = header.opt_f64("BZERO")?.unwrap_or(0.0);
        let bscale = header.opt_f64("BSCALE")?.unwrap_or(1.0);
        let blank = if bitpix > 0 {
            header.get("BLANK").and_then(|v| if let Value::Integer(b) = v { Some(*b) } else { None })
        } else {
            None
        };
        let raw = &bytes[start..need];
        let data = (0..n)
            .map(|i| {
                let b = &raw[i * bytes_per..(i + 1) * bytes_per];
                let stored: Option<f64> = match bitpix {
                    8 => Some(b[0] as f64).filter(|_| blank != Some(b[0] as i64)),
                    16 => {
                        let v = i16::from_be_bytes([b[0], b[1]]) as i64;
                        (blank != Some(v)).then_some(v as f64)
                    }
                    32 => {
                        let v = i32::from_be_bytes(b.try_into().expect("4 bytes")) as i64;
                        (blank != Some(v)).then_some(v as f64)
                    }
                    64 => {
                        let v = i64::from_be_bytes(b.try_into().expect("8 bytes"));
                        (blank != Some(v)).then_some(v as f64)
                    }
                    -32 => Some(f32::from_be_bytes(b.try_into().expect("4 bytes")) as f64),
                    _ => Some(f64::from_be_bytes(b.try_into().expect("8 bytes"))),
                };
                stored.map_or(f64::NAN, |s| bzero + bscale * s)
            })
            .collect();
        Ok(FitsImage { width, height, data })
    }

    /// The rows in display order: FITS's first row is the bottom one, so it becomes the last.
    pub fn rows_top_down(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.data.len());
        for j in (0..self.height).rev() {
            out.extend_from_slice(&self.data[j * self.width..(j + 1) * self.width]);
        }
        out
    }
}
