//! The SPC product: a Gaskell SUMFILE ([`sumfile`]) describes one image of any camera in the
//! body-fixed frame (stereophotoclinometry's solution). Recognised by its `SCOBJ` line.
//!
//! Lines count bottom-up (K22 < 0 with CY up the display), so in display order (row 0 at the
//! top) the OpenCV camera is x = CX, y = CY, z = CZ, with fx = MMFL K11, fy = -MMFL K22,
//! cx = CTR1 - 1 + K13, cy = NLN - CTR2 - K23 (CTR 1-based). The MapCam header's J2000
//! attitude and the Bennu rotation preset agree with that to 0.001 deg (tested). SUMFILEs give
//! the Sun's direction only: its distance comes from the image header when both are imported
//! ([`companions`](crate::mission::companions)), else 1 au (said in the notes). The image
//! name tells the camera where it can: OSIRIS-REx OCAMS SPC names are a letter, M (MapCam), P
//! (PolyCam) or S (SamCam), and the image's whole seconds past J2000 (`M605862153F5`); a name
//! of that form whose seconds are not the SUMFILE's time is another mission's (NEAR MSI's
//! `M0126865998F4` are 10 digits) and is carried as given. An OCAMS camera pairs with its
//! image header of the same camera (`CAMERAID`), and its MMFL is checked against the camera's
//! nominal focal length (SPC's own OCAMS set-up, make_sumfiles.txt in the Stereophotoclinometry
//! wiki, ericepalmer/Stereophotoclinometry-wiki: MapCam 125.0, SamCam 24.0, PolyCam 611.0 mm,
//! all 117.647 px/mm; PolyCam focuses, so its focal length moves with the focus position, one
//! per position in the OCAMS IK orx_ocams_v05.ti).

use super::{Instrument, ProductFile};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::geometry::frames::AU_KM;
use crate::mission::formats::sumfile;
use crate::mission::observation::{Check, Frame, InstrumentId, Observation};
use crate::mission::rotation::from_rows;

pub struct SpcSumfile;

impl Instrument for SpcSumfile {
    fn name(&self) -> &'static str {
        "SPC geometry of any image (Gaskell SUMFILE)"
    }

    fn detect(&self, product: &ProductFile) -> bool {
        sumfile::is_sumfile(&product.bytes)
    }

    fn read(&self, product: &ProductFile) -> Result<Observation> {
        let src = product.source();
        from_sumfile(&src, &sumfile::parse(&src, &product.bytes)?)
    }
}

fn from_sumfile(src: &str, s: &sumfile::Sumfile) -> Result<Observation> {
    let name = &s.image_name;
    let mut o = Observation::new(src, InstrumentId::Other(format!("SUMFILE {name}")), Frame::Body);
    let et = crate::trajectory::parse_iso_utc(&s.time_utc).map_err(|m| Error::input_at(src, "line 2", m))?;
    o.et_s = Some(et);
    if let Some((camera, focal_mm, tolerance_mm)) = ocams_camera(name, et) {
        o.instrument = camera;
        let note = if o.instrument == InstrumentId::OrexPolycam {
            "PolyCam focuses: its focal length moves with the focus position (orx_ocams_v05.ti)"
        } else {
            "SPC's OCAMS set-up (make_sumfiles.txt)"
        };
        o.checks.push(Check::new(
            &format!("MMFL vs the {} nominal focal length", o.instrument.name()),
            focal_mm,
            s.mmfl_mm,
            "mm",
            tolerance_mm,
            note,
        ));
    }
    o.time_utc = Some(s.time_utc.clone());
    let (scobj, sz) = (s.scobj_km, s.sz);
    o.sc_to_target_km = Some(scobj);
    o.sc_to_sun_km = Some(sz.normalize() * AU_KM + scobj);
    o.notes.push("SUMFILE: Sun distance 1 au (a SUMFILE gives its direction only)".into());
    let (cx, cy, cz) = (s.cx, s.cy, s.cz);
    let axes_ok = [cx, cy, cz].iter().all(|a| (a.length() - 1.0).abs() < 1e-6)
        && cx.dot(cy).abs() < 1e-6
        && (cx.cross(cy) - cz).length() < 1e-6;
    if !axes_ok {
        return Err(Error::input_at(
            src,
            "keyword CX, CY, CZ",
            "expected a right-handed orthonormal triad (CX x CY = CZ)",
        ));
    }
    o.cam_from_frame = Some(from_rows(cx, cy, cz));
    let k = s.k;
    if k[1] != 0.0 || k[3] != 0.0 {
        return Err(Error::input_at(src, "keyword K-MATRIX", "a skewed K (K12 or K21 not 0) is not supported"));
    }
    let (mmfl, [ctr1, ctr2], [npx, nln]) = (s.mmfl_mm, s.ctr, s.size);
    if !(k[0] > 0.0 && k[4] < 0.0) {
        return Err(Error::input_at(
            src,
            "keyword K-MATRIX",
            format!("expected K11 > 0 and K22 < 0 (lines counted bottom-up), got {} and {}", k[0], k[4]),
        ));
    }
    if let Some(d) = &s.distortion
        && d.iter().any(|v| *v != 0.0)
    {
        // SPC's distortion terms are not OpenCV's; refuse rather than guess.
        return Err(Error::input_at(src, "keyword DISTORTION", "non-zero SPC distortion is not supported"));
    }
    o.camera = Some(Intrinsics {
        width: npx as u32,
        height: nln as u32,
        fx: mmfl * k[0],
        fy: -mmfl * k[4],
        cx: ctr1 - 1.0 + k[2],
        cy: nln - ctr2 - k[5],
        distortion: [0.0; 5],
    });
    o.target = None;
    Ok(o)
}

/// The OCAMS camera an SPC image name gives (letter, then the image's whole seconds past
/// J2000 within 2 s of `et`), with its nominal focal length and the agreement expected, mm.
fn ocams_camera(name: &str, et: f64) -> Option<(InstrumentId, f64, f64)> {
    let digits = name.get(1..10)?;
    let next = name.get(10..)?.chars().next();
    if !digits.bytes().all(|b| b.is_ascii_digit()) || next.is_none_or(|c| c.is_ascii_digit()) {
        return None;
    }
    if (digits.parse::<f64>().ok()? - et).abs() > 2.0 {
        return None;
    }
    match name.as_bytes()[0] {
        b'M' => Some((InstrumentId::OrexMapcam, 125.0, 1.0)),
        b'S' => Some((InstrumentId::OrexSamcam, 24.0, 0.5)),
        b'P' => Some((InstrumentId::OrexPolycam, 611.0, 25.0)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ocams_names_carry_the_camera_and_the_time() {
        let et = 605862153.15;
        assert_eq!(ocams_camera("M605862153F5", et).map(|c| c.0), Some(InstrumentId::OrexMapcam));
        assert_eq!(ocams_camera("P605862153F5", et).map(|c| c.0), Some(InstrumentId::OrexPolycam));
        assert_eq!(ocams_camera("S605862154J3", et).map(|c| c.0), Some(InstrumentId::OrexSamcam));
        // Another time, another letter, a NEAR MSI name (10 digits): not OCAMS.
        assert!(ocams_camera("M605862190F5", et).is_none());
        assert!(ocams_camera("X605862153F5", et).is_none());
        assert!(ocams_camera("M0126865998F4", 6.6e6).is_none());
        assert!(ocams_camera("M60586", et).is_none());
    }
}
