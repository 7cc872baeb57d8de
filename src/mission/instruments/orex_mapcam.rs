//! OSIRIS-REx OCAMS (MapCam, SamCam, PolyCam) products converted for display: PNGs that keep
//! the FITS header in their text chunks ([`png_text`]). The pixels are the PNG's, in its own
//! row order (top row first: the display the header's `DISPORNT` describes). Recognised by
//! the `fits:` text chunks (OCAMS's are the only such PNGs the importer knows); `INSTRUME`
//! (OCAMS) with `CAMERAID` names the camera as the header's own comment defines it ("0- Map,
//! 1-Sam, 2-Poly"); another `CAMERAID` is refused, another `INSTRUME` carried as given. The
//! camera (K) is the WCS's, so each of the three gets its own.
//!
//! Read: `MIDOBS` (mid-exposure UTC), `EXPOSEC` (s), the WCS (`CRVAL1/2`, `CRPIX1/2`, `CD*`:
//! the camera attitude in J2000), `SC_QA..QZ` (spacecraft to J2000) with `SUNSCUVX..Z` (unit
//! vector to the Sun, spacecraft frame) and `SUNSCRNG` (km), `BENNURA/DEC` (direction to the
//! target), `INST_QA..QZ` (instrument to J2000, checked against the WCS). The header has no
//! range to the target: import the image with its SUMFILE (or through SPICE).

use glam::{DMat3, DQuat, DVec3};

use super::{Instrument, ProductFile};
use crate::error::{Error, Result};
use crate::mission::formats::png_text;
use crate::mission::observation::{Check, Frame, InstrumentId, Observation};
use crate::mission::pointing::{camera_from_fits_wcs, rotation_between_deg};
use crate::mission::rotation::{from_rows, radec_unit};

pub struct OrexMapcam;

impl Instrument for OrexMapcam {
    fn name(&self) -> &'static str {
        "OSIRIS-REx MapCam, SamCam, PolyCam (PNG with FITS text chunks; with its SUMFILE for the range)"
    }

    fn detect(&self, product: &ProductFile) -> bool {
        png_text::has_fits_text(&product.bytes)
    }

    fn read(&self, product: &ProductFile) -> Result<Observation> {
        from_png(&product.source(), &product.bytes)
    }
}

fn from_png(src: &str, bytes: &[u8]) -> Result<Observation> {
    let (h, image) = png_text::read(src, bytes)?;
    let instrument = match h.opt_text("INSTRUME").map(|s| s.to_ascii_uppercase()) {
        Some(i) if i.contains("OCAMS") => match h.f64("CAMERAID") {
            Ok(0.0) => InstrumentId::OrexMapcam,
            Ok(1.0) => InstrumentId::OrexSamcam,
            Ok(2.0) => InstrumentId::OrexPolycam,
            Ok(v) => {
                return Err(Error::input_at(
                    src,
                    "keyword CAMERAID",
                    format!("{v}: expected 0 (MapCam), 1 (SamCam) or 2 (PolyCam)"),
                ));
            }
            Err(e) => return Err(e),
        },
        Some(i) => InstrumentId::Other(i),
        None => return Err(Error::input_at(src, "keyword INSTRUME", "missing; expected the instrument")),
    };
    let mut o = Observation::new(src, instrument, Frame::J2000);
    o.target = h.opt_text("TARGET").or_else(|| h.opt_text("OBJECT"));
    let time = h.text("MIDOBS")?;
    o.et_s = Some(crate::trajectory::parse_iso_utc(&time).map_err(|m| Error::input_at(src, "keyword MIDOBS", m))?);
    o.time_utc = Some(time);
    o.exposure_s = Some(h.f64("EXPOSEC")?);
    let (w, hgt) = (h.int("NAXIS1")?, h.int("NAXIS2")?);
    if (w as usize, hgt as usize) != (image.width, image.height) {
        return Err(Error::input_at(
            src,
            "keyword NAXIS1",
            format!("the header says {w} x {hgt}, the PNG is {} x {}", image.width, image.height),
        ));
    }
    let (cam_from_j2000, camera, skew) = camera_from_fits_wcs(&h)?;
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
        o.notes.push(format!("OCAMS: DISPORNT '{d}': the PNG rows are the display's (top row first)"));
    }
    o.image = Some(image);
    Ok(o)
}
