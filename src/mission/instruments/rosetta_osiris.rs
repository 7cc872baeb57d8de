//! Rosetta OSIRIS NAC products: a PDS3 label attached to its data (`.IMG`). Recognised by
//! the label's `INSTRUMENT_ID` (`OSINAC*`, and `OSIWAC*` to refuse it by name: the WAC is an
//! off-axis, unobstructed design whose distortion, mostly anamorphism, is large (Naletto et
//! al., "Distortion calculation and removal for an off-axis and wide angle camera", on the
//! OSIRIS WAC); the label does not carry it and OpenCV's radial-tangential model is not it, so
//! a WAC frame read as a pinhole camera would put its pixels in the wrong place).
//!
//! - `SC_TARGET_POSITION_VECTOR`, `SC_SUN_POSITION_VECTOR` (EME J2000, km, at `START_TIME`),
//!   `EXPOSURE_DURATION`.
//! - Camera attitude: boresight `RIGHT_ASCENSION`/`DECLINATION` and `NORTH_AZIMUTH` (clockwise
//!   in the displayed image from the 3 o'clock line to celestial north).
//! - Camera: `TELESCOPE_FOCAL_LENGTH` over `DETECTOR_PIXEL_WIDTH`, cut to the readout window
//!   (`ROSETTA:X_START`, `Y_START`, checked against `X_END`) of the 2048 x 2048 detector;
//!   a binned product (`ROSETTA:HARDWARE_BINNING_ID` not `1x1`) is refused.
//! - Sub-spacecraft point: in the label's own older IAU_67P frame, so checked, not used.
//! - Redundant: `TARGET_CENTER_DISTANCE`, `SPACECRAFT_SOLAR_DISTANCE`, `PHASE_ANGLE`,
//!   `SOLAR_ELONGATION`.
//! - Pixels: `^IMAGE` records, `PC_REAL`, lines displayed DOWN.

use std::path::Path;

use glam::DVec3;

use super::{Instrument, ProductFile};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::mission::formats::odl::{self, Label, Unit};
use crate::mission::formats::pds3::{
    duration_s, instrument_id, lines_display_up, pointed_file, pointer, read_image, start_time,
};
use crate::mission::observation::{Check, Frame, InstrumentId, Observation, PixelGrid, StoredGrid};
use crate::mission::pointing::{angle_deg, camera_from_clock_angle};

pub struct RosettaOsiris;

impl Instrument for RosettaOsiris {
    fn name(&self) -> &'static str {
        "Rosetta OSIRIS NAC/WAC (PDS3 .IMG, label attached)"
    }

    fn detect(&self, product: &ProductFile) -> bool {
        odl::is_label(&product.bytes)
            && instrument_id(&odl::parse_prefix(&product.bytes, &product.source()))
                .is_ok_and(|i| i.starts_with("OSINAC") || i.starts_with("OSIWAC"))
    }

    fn read(&self, product: &ProductFile) -> Result<Observation> {
        let src = product.source();
        let id = instrument_id(&odl::parse_prefix(&product.bytes, &src))?;
        if id.starts_with("OSIWAC") {
            return Err(Error::input_at(
                &src,
                "keyword INSTRUMENT_ID",
                format!(
                    "`{id}` (OSIRIS Wide Angle Camera) is not supported: its off-axis optics have a large distortion (mostly anamorphism) that the label does not carry and OpenCV's model does not describe; read as a pinhole camera its pixels would be misplaced. The importer reads OSIRIS NAC products"
                ),
            ));
        }
        from_label(&product.path, &product.bytes, &odl::parse(&product.bytes, &product.source())?)
    }
}

fn from_label(path: &Path, bytes: &[u8], label: &Label) -> Result<Observation> {
    let src = label.source.clone();
    let mut o = Observation::new(&src, InstrumentId::RosettaOsirisNac, Frame::J2000);
    o.target = label.text("TARGET_NAME").ok();
    let (t, et) = start_time(label)?;
    o.time_utc = Some(t);
    o.et_s = Some(et);
    o.exposure_s = Some(duration_s(label, "EXPOSURE_DURATION")?);
    let sc_target = DVec3::from_array(label.vec3_in("SC_TARGET_POSITION_VECTOR", Unit::Kilometres)?);
    let sc_sun = DVec3::from_array(label.vec3_in("SC_SUN_POSITION_VECTOR", Unit::Kilometres)?);
    o.sc_to_target_km = Some(sc_target);
    o.sc_to_sun_km = Some(sc_sun);
    let (ra, dec) = (label.f64_in("RIGHT_ASCENSION", Unit::Degrees)?, label.f64_in("DECLINATION", Unit::Degrees)?);
    // NORTH_AZIMUTH: clockwise from the 3 o'clock line; the clock angle is from 12 o'clock.
    let clock = (label.f64_in("NORTH_AZIMUTH", Unit::Degrees)? + 90.0).rem_euclid(360.0);
    o.cam_from_frame = Some(camera_from_clock_angle(ra, dec, clock));
    o.ssp_deg = Some((
        label.f64_in("SUB_SPACECRAFT_LATITUDE", Unit::Degrees)?,
        label.f64_in("SUB_SPACECRAFT_LONGITUDE", Unit::Degrees)?,
    ));
    // "in the standard planetocentric IAU_<TARGET_NAME> frame" of the label's own kernels: for
    // 67P in 2014 that is the pre-arrival RSOC frame (ROS_CGS_RSOC_V03.TPC), not the Cheops
    // frame of the shape models, so it is checked against the model, not used.
    o.ssp_in_model_frame = false;

    // The camera: the full detector's optics, cut to the readout window.
    let pitch_m = label.f64_in("DETECTOR_PIXEL_WIDTH", Unit::Micrometres)? * 1e-6;
    let focal_m = label.f64_in("TELESCOPE_FOCAL_LENGTH", Unit::Metres)?;
    let f_px = focal_m / pitch_m;
    let x0 = label.f64("ROSETTA:X_START").unwrap_or(0.0);
    let y0 = label.f64("ROSETTA:Y_START").unwrap_or(0.0);
    if let Ok(b) = label.text("ROSETTA:HARDWARE_BINNING_ID")
        && b != "1x1"
    {
        return Err(Error::input_at(
            &src,
            "keyword ROSETTA:HARDWARE_BINNING_ID",
            format!(
                "`{b}`: binned OSIRIS products are not supported (the window keywords' binning is not defined here); expected 1x1"
            ),
        ));
    }
    let (ioff_file, ioff) = pointer(label, "^IMAGE")?;
    if let Some(f) = &ioff_file {
        pointed_file(label, path, "^IMAGE", f)?;
    }
    let img = read_image(label, bytes, ioff, "W m^-2 sr^-1 nm^-1", lines_display_up(label))?;
    if let Ok(x1) = label.f64("ROSETTA:X_END")
        && x1 - x0 != img.width as f64
    {
        return Err(Error::input_at(
            &src,
            "keyword ROSETTA:X_END",
            format!("the window X_START..X_END = {x0}..{x1} is not the image's {} samples", img.width),
        ));
    }
    let detector =
        Intrinsics { width: 2048, height: 2048, fx: f_px, fy: f_px, cx: 1023.5, cy: 1023.5, distortion: [0.0; 5] };
    let kind = if (x0, y0) == (0.0, 0.0) && (img.width, img.height) == (2048, 2048) {
        PixelGrid::Native
    } else {
        PixelGrid::Window { x0, y0 }
    };
    o.camera = Some(kind.camera(&detector, img.width as u32, img.height as u32));
    o.grid = Some(StoredGrid {
        kind,
        detector: [2048, 2048],
        evidence: format!(
            "ROSETTA:X_START, Y_START = {x0}, {y0}; LINE_SAMPLES x LINES = {} x {}",
            img.width, img.height
        ),
    });
    o.image = Some(img);

    let tgt = sc_target;
    o.checks.push(Check::new(
        "|SC_TARGET_POSITION_VECTOR| = TARGET_CENTER_DISTANCE",
        label.f64_in("TARGET_CENTER_DISTANCE", Unit::Kilometres)?,
        tgt.length(),
        "km",
        0.002,
        "components written to 1 m",
    ));
    o.checks.push(Check::new(
        "|SC_SUN_POSITION_VECTOR| = SPACECRAFT_SOLAR_DISTANCE",
        label.f64_in("SPACECRAFT_SOLAR_DISTANCE", Unit::Kilometres)?,
        sc_sun.length(),
        "km",
        0.002,
        "",
    ));
    o.checks.push(Check::new(
        "phase (Sun-target-spacecraft) at the body centre = PHASE_ANGLE",
        label.f64_in("PHASE_ANGLE", Unit::Degrees)?,
        angle_deg(sc_sun - tgt, -tgt),
        "deg",
        0.001,
        "written to 1e-4 deg; defined at the target's centre (67P is 0.0001 deg across from 5e6 km: no point of its surface differs)",
    ));
    o.checks.push(Check::new(
        "solar elongation (Sun-spacecraft-target) = SOLAR_ELONGATION",
        label.f64_in("SOLAR_ELONGATION", Unit::Degrees)?,
        angle_deg(sc_sun, tgt),
        "deg",
        0.001,
        "",
    ));
    o.notes.push("OSIRIS: NORTH_AZIMUTH taken as celestial north, clockwise from the 3 o'clock line of the displayed image; a door-closed frame cannot confirm the roll".into());
    Ok(o)
}
