//! PNGs that keep a FITS header in their text chunks (`fits:keyword` = `value / comment`), as
//! OSIRIS-REx OCAMS (MapCam) products converted for display do. The pixels are the PNG's, in
//! its own row order (top row first: the display the header's `DISPORNT` describes).
//!
//! Read: `MIDOBS` (mid-exposure UTC), `EXPOSEC` (s), the WCS (`CRVAL1/2`, `CRPIX1/2`, `CD*`:
//! the camera attitude in J2000), `SC_QA..QZ` (spacecraft to J2000) with `SUNSCUVX..Z` (unit
//! vector to the Sun, spacecraft frame) and `SUNSCRNG` (km), `BENNURA/DEC` (direction to the
//! target), `INST_QA..QZ` (instrument to J2000, checked against the WCS). The header has no
//! range to the target: import the image with its SUMFILE (or through SPICE).

use std::path::Path;

use glam::{DMat3, DQuat, DVec3};

use super::fits::Header;
use super::observation::{Check, Frame, Instrument, Observation, RealImage, rotation_between_deg};
use super::rotation::{from_rows, radec_unit};
use crate::error::{Error, Result};

/// The `fits:` text chunks of a PNG as (keyword, value field) pairs, and the 16-bit pixels.
fn read_png(path: &Path, bytes: &[u8]) -> Result<(Vec<(String, String)>, RealImage)> {
    let src = path.display().to_string();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().map_err(|e| Error::input(&src, format!("not a readable PNG: {e}")))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf).map_err(|e| Error::input(&src, format!("PNG pixels: {e}")))?;
    // Text chunks may follow the image data: read to the end first.
    reader.finish().map_err(|e| Error::input(&src, format!("PNG after the pixels: {e}")))?;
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
        (c, b) => return Err(Error::input(&src, format!("expected a grey PNG, got {c:?} at {b:?}"))),
    };
    Ok((pairs, RealImage { width: w, height: h, data, unit: "PNG DN".into() }))
}

/// Whether a PNG carries FITS text chunks.
pub fn has_fits_text(bytes: &[u8]) -> bool {
    bytes.starts_with(b"\x89PNG") && bytes.windows(5).any(|w| w == b"fits:")
}

pub fn read(path: &Path, bytes: &[u8]) -> Result<Observation> {
    let src = path.display().to_string();
    let (pairs, image) = read_png(path, bytes)?;
    let h = Header::from_pairs(&src, &pairs)?;
    let instrument = match h.opt_text("INSTRUME").map(|s| s.to_ascii_uppercase()) {
        Some(i) if i.contains("OCAMS") && h.f64("CAMERAID").ok() == Some(0.0) => Instrument::OrexMapcam,
        Some(i) => Instrument::Other(i),
        None => return Err(Error::input_at(&src, "keyword INSTRUME", "missing; expected the instrument")),
    };
    let mut o = Observation::new(&src, instrument, Frame::J2000);
    o.target = h.opt_text("TARGET").or_else(|| h.opt_text("OBJECT"));
    let time = h.text("MIDOBS")?;
    o.et_s = Some(crate::trajectory::parse_iso_utc(&time).map_err(|m| Error::input_at(&src, "keyword MIDOBS", m))?);
    o.time_utc = Some(time);
    o.exposure_s = Some(h.f64("EXPOSEC")?);
    let (w, hgt) = (h.int("NAXIS1")?, h.int("NAXIS2")?);
    if (w as usize, hgt as usize) != (image.width, image.height) {
        return Err(Error::input_at(
            &src,
            "keyword NAXIS1",
            format!("the header says {w} x {hgt}, the PNG is {} x {}", image.width, image.height),
        ));
    }
    let (cam_from_j2000, camera, skew) = h.wcs_camera()?;
    o.cam_from_frame = Some(cam_from_j2000);
    o.camera = Some(camera);
    o.checks.push(Check::new("WCS skew (CD columns from perpendicular)", 0.0, skew, "deg", 0.01, ""));
    let q = |p: &str| -> Result<DQuat> {
        Ok(DQuat::from_xyzw(
            h.f64(&format!("{p}X"))?,
            h.f64(&format!("{p}Y"))?,
            h.f64(&format!("{p}Z"))?,
            h.f64(&format!("{p}A"))?,
        )
        .normalize())
    };
    // INST_Q rotates instrument vectors into J2000; the instrument's +z is the boresight, its
    // +y the image's right and its -x the image's down (display order).
    let j2000_from_inst = DMat3::from_quat(q("INST_Q")?);
    let cam_from_inst = from_rows(DVec3::Y, -DVec3::X, DVec3::Z);
    o.checks.push(Check::new(
        "INST_QA..QZ vs the WCS attitude",
        0.0,
        rotation_between_deg(&(cam_from_inst * j2000_from_inst.transpose()), &cam_from_j2000),
        "deg",
        0.01,
        "",
    ));
    let j2000_from_sc = DMat3::from_quat(q("SC_Q")?);
    let sun_dir = j2000_from_sc * DVec3::new(h.f64("SUNSCUVX")?, h.f64("SUNSCUVY")?, h.f64("SUNSCUVZ")?).normalize();
    o.sc_to_sun_km = Some(sun_dir * h.f64("SUNSCRNG")?);
    o.target_dir_j2000 = Some(radec_unit(h.f64("BENNURA")?, h.f64("BENNUDEC")?));
    if let Some(d) = h.opt_text("DISPORNT") {
        o.notes.push(format!("MapCam: DISPORNT '{d}': the PNG rows are the display's (top row first)"));
    }
    o.image = Some(image);
    Ok(o)
}
