//! Real mission products in: the geometry of a spacecraft frame read from its own files, as
//! trajectory rows and a camera the renderer uses to render the same view.
//!
//! One file per format: [`fits`] (FITS headers and arrays), [`navcam`] (Rosetta NavCam FITS), [`odl`] (PDS3
//! labels) and [`pds3`] (OSIRIS, NEAR MSI), [`sumfile`] (Gaskell SUMFILEs), [`mapcam`] (PNGs
//! with FITS text chunks); [`spice`] is `regolith trajectory spice`.
//! [`observation`] is what every product becomes, [`rotation`] the body attitude (rotation
//! presets, sub-spacecraft point), [`import`] the `regolith import` command.

pub mod fits;
pub mod import;
pub mod mapcam;
pub mod navcam;
pub mod observation;
pub mod odl;
pub mod pds3;
pub mod rotation;
pub mod spice;
pub mod sumfile;

use observation::{Frame, Observation};

/// Two observations of one image: the body-frame one's geometry (a SUMFILE's), the other's
/// time, exposure, pixels and J2000 attitude checks, and both sets of checks and sources.
pub fn merge(a: Observation, b: Observation) -> Observation {
    let (mut body, other) = if a.frame == Frame::Body { (a, b) } else { (b, a) };
    // The two camera attitudes give the body attitude: body_from_j2000 = body_from_cam cam_from_j2000.
    if let (Some(cb), Some(cj)) = (body.cam_from_frame, other.cam_from_frame) {
        let b = cb.transpose() * cj;
        body.body_from_j2000 = Some(b);
        if let (Some(et), Some(m)) = (other.et_s, other.target.as_deref().and_then(rotation::RotationModel::for_target))
        {
            body.checks.push(observation::Check::new(
                &format!("body attitude (SUMFILE axes + header WCS) vs the `{}` preset", m.name),
                0.0,
                observation::rotation_between_deg(&b, &m.body_from_j2000(et)),
                "deg",
                0.01,
                "the rotation preset against the products' own attitude",
            ));
        }
        if let (Some(dir), Some(sc_t)) = (other.target_dir_j2000, body.sc_to_target_km) {
            body.checks.push(observation::Check::new(
                "SCOBJ direction vs the header's target RA/Dec",
                0.0,
                observation::angle_deg(b * dir, sc_t),
                "deg",
                0.01,
                "",
            ));
        }
        if let (Some(sun_j), Some(sc_t), Some(sun_b)) = (other.sc_to_sun_km, body.sc_to_target_km, body.sc_to_sun_km) {
            body.checks.push(observation::Check::new(
                "SZ vs the header's Sun direction (SUNSCUV)",
                0.0,
                observation::angle_deg(b * sun_j, sun_b - sc_t),
                "deg",
                0.01,
                "",
            ));
            // The Sun's distance from the header.
            body.sc_to_sun_km = Some((sun_b - sc_t).normalize() * sun_j.length() + sc_t);
            body.notes.retain(|n| !n.contains("Sun distance 1 au"));
        }
    }
    body.sources.extend(other.sources);
    body.time_utc = other.time_utc.or(body.time_utc);
    body.et_s = other.et_s.or(body.et_s);
    body.exposure_s = other.exposure_s.or(body.exposure_s);
    body.target = body.target.or(other.target);
    body.image = other.image.or(body.image);
    body.checks.extend(other.checks);
    body.notes.extend(other.notes);
    body
}
