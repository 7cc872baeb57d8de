//! Real mission products in: the geometry of a spacecraft frame read from its own files, as
//! trajectory rows and a camera the renderer uses to render the same view.
//!
//! One file per format: [`fits`] (FITS headers and arrays), [`navcam`] (Rosetta NavCam FITS);
//! [`observation`] is what every product becomes, [`rotation`] the body attitude (rotation
//! presets, sub-spacecraft point), [`import`] the `regolith import` command.

pub mod fits;
pub mod import;
pub mod navcam;
pub mod observation;
pub mod rotation;

use observation::{Frame, Observation};

/// Two observations of one image: the body-frame one's geometry (a SUMFILE's), the other's
/// time, exposure, pixels and J2000 attitude checks, and both sets of checks and sources.
pub fn merge(a: Observation, b: Observation) -> Observation {
    let (mut body, other) = if a.frame == Frame::Body { (a, b) } else { (b, a) };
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
