//! PDS3 products: a label ([`odl`]) attached to its data (Rosetta OSIRIS `.IMG`) or detached
//! beside it (NEAR MSI `.lbl` pointing into a FITS file).
//!
//! - Rosetta OSIRIS NAC/WAC: `SC_TARGET_POSITION_VECTOR`, `SC_SUN_POSITION_VECTOR` (EME J2000,
//!   km, at `START_TIME`), boresight `RIGHT_ASCENSION`/`DECLINATION` and `NORTH_AZIMUTH`
//!   (clockwise in the displayed image from the 3 o'clock line to celestial north), sub-spacecraft
//!   point; redundant `TARGET_CENTER_DISTANCE`, `SPACECRAFT_SOLAR_DISTANCE`, `PHASE_ANGLE`,
//!   `SOLAR_ELONGATION`. Pixels: `^IMAGE` records, `PC_REAL`, lines displayed DOWN.
//! - NEAR MSI: `START_TIME`, `EXPOSURE_DURATION`, `RIGHT_ASCENSION`/`DECLINATION` and
//!   `CELESTIAL_NORTH_CLOCK_ANGLE`, `EMECL_SC_QUATERNION` (J2000 to spacecraft, scalar first,
//!   despite its name equatorial: its +x is the boresight), `SUN_SC_POSITION_VECTOR`; the target
//!   position is in the FITS header `^HEADER` points to (`NEAR-027..029`, Sun-centred J2000
//!   km, beside the spacecraft's `NEAR-023..025`). Pixels: `^IMAGE` in that FITS file,
//!   `IEEE_REAL`; the label's lines-UP display is a mirror of the sky, so the rows are used top
//!   down (see the orientation test). Camera: the `near-msi` preset's optics.
//!
//! A pointer to a file that is not there is an input error naming the label and the pointer;
//! file names are matched without regard to case (PDS writes them upper case, archives are
//! often unpacked lower case).

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};

use super::fits::Header;
use super::observation::{Check, Frame, Instrument, Observation, RealImage, angle_deg, camera_from_clock_angle};
use super::odl::{self, Label, Value};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};

/// Whether the bytes start a PDS3 label.
pub fn is_label(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(64)];
    String::from_utf8_lossy(head).trim_start().starts_with("PDS_VERSION_ID")
}

/// NEAR MSI's optics (the `near-msi` preset): 537 x 244 pixels of 95.0 x 161.0 urad
/// (0.005443 x 0.009225 deg, 16 x 27 um; Murchie and Hawkins 1995, APL memo on the MSI field,
/// with Hawkins et al. 1997, Space Sci. Rev. 82, 31: FOV 2.93 x 2.26 deg, 96 x 162 urad).
pub const MSI_IFOV_RAD: [f64; 2] = [0.005443 * std::f64::consts::PI / 180.0, 0.009225 * std::f64::consts::PI / 180.0];
pub const MSI_SIZE: [u32; 2] = [537, 244];

/// Reads a label file (attached or detached) and what it points to.
pub fn read(path: &Path, bytes: &[u8]) -> Result<Observation> {
    let src = path.display().to_string();
    let label = odl::parse(bytes, &src)?;
    let instrument = label.text("INSTRUMENT_ID").or_else(|_| label.text("INSTRUMENT_NAME"))?.to_ascii_uppercase();
    match instrument.as_str() {
        "MSI" | "MULTI-SPECTRAL IMAGER" => near_msi(path, &label),
        i if i.starts_with("OSINAC") || i.starts_with("OSIWAC") => osiris(path, bytes, &label),
        _ => Err(Error::input_at(
            &src,
            "keyword INSTRUMENT_ID",
            format!("expected MSI or OSINAC/OSIWAC, got `{instrument}`"),
        )),
    }
}

fn dvec(a: [f64; 3]) -> DVec3 {
    DVec3::new(a[0], a[1], a[2])
}

/// A file named by a pointer, beside the label, matched case-insensitively.
fn pointed_file(label: &Label, label_path: &Path, pointer: &str, name: &str) -> Result<PathBuf> {
    let dir = label_path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let exact = dir.join(name);
    if exact.is_file() {
        return Ok(exact);
    }
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().eq_ignore_ascii_case(name) {
                return Ok(e.path());
            }
        }
    }
    Err(Error::input_at(
        &label.source,
        format!("keyword {pointer}"),
        format!("points to {name}, which is not in {}", dir.display()),
    ))
}

/// A pointer's file (None: the label's own file) and byte offset.
fn pointer(label: &Label, name: &str) -> Result<(Option<String>, usize)> {
    let v = label.get(name).ok_or_else(|| {
        Error::input_at(&label.source, format!("keyword {name}"), "missing; expected a pointer to the data")
    })?;
    let record_bytes = label.f64("RECORD_BYTES").unwrap_or(0.0) as usize;
    let offset_of = |v: &Value| -> Option<usize> {
        let n = v.as_f64()? as usize;
        match v.unit() {
            Some(u) if u.eq_ignore_ascii_case("BYTES") => Some(n.saturating_sub(1)),
            _ => Some(n.saturating_sub(1) * record_bytes),
        }
    };
    let bad = || {
        Error::input_at(
            &label.source,
            format!("keyword {name}"),
            format!("expected a record number, \"FILE\" or (\"FILE\", record), got {v:?}"),
        )
    };
    match v.bare() {
        Value::Integer(_) => Ok((None, offset_of(v).ok_or_else(bad)?)),
        Value::Text(f) => Ok((Some(f.clone()), 0)),
        Value::Sequence(items) => match items.as_slice() {
            [f, r] => Ok((Some(f.as_str().ok_or_else(bad)?.to_string()), offset_of(r).ok_or_else(bad)?)),
            [f] => Ok((Some(f.as_str().ok_or_else(bad)?.to_string()), 0)),
            _ => Err(bad()),
        },
        _ => Err(bad()),
    }
}

/// An IMAGE object's pixels in display order.
fn image(label: &Label, data: &[u8], offset: usize, unit: &str, display_up: bool) -> Result<RealImage> {
    let src = &label.source;
    let obj = label.object("IMAGE").ok_or_else(|| Error::input_at(src, "OBJECT = IMAGE", "missing"))?;
    let attr = |n: &str| {
        obj.iter().find_map(|s| match s {
            odl::Statement::Attribute { name, value, .. } if name.eq_ignore_ascii_case(n) => Some(value.clone()),
            _ => None,
        })
    };
    let num = |n: &str| -> Result<usize> {
        attr(n)
            .and_then(|v| v.as_f64())
            .filter(|v| *v >= 1.0 && *v <= 65536.0)
            .map(|v| v as usize)
            .ok_or_else(|| Error::input_at(src, format!("IMAGE keyword {n}"), "missing or not a positive integer"))
    };
    let (lines, samples, bits) = (num("LINES")?, num("LINE_SAMPLES")?, num("SAMPLE_BITS")?);
    let kind = attr("SAMPLE_TYPE").and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
    let little = match (kind.as_str(), bits) {
        ("PC_REAL", 32) => true,
        ("IEEE_REAL", 32) => false,
        _ => {
            return Err(Error::input_at(
                src,
                "IMAGE keyword SAMPLE_TYPE",
                format!("expected 32-bit PC_REAL or IEEE_REAL, got {kind} of {bits} bits"),
            ));
        }
    };
    let need = offset + lines * samples * 4;
    if data.len() < need {
        return Err(Error::input_at(
            src,
            "IMAGE",
            format!(
                "truncated: {samples} x {lines} samples at byte {offset} need {need} bytes, the data have {}",
                data.len()
            ),
        ));
    }
    let mut px = Vec::with_capacity(lines * samples);
    for l in 0..lines {
        let row = if display_up { lines - 1 - l } else { l };
        for s in 0..samples {
            let i = offset + (row * samples + s) * 4;
            let b: [u8; 4] = data[i..i + 4].try_into().expect("4 bytes");
            let v = if little { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) };
            px.push(v as f64);
        }
    }
    Ok(RealImage { width: samples, height: lines, data: px, unit: unit.into() })
}

fn display_up(label: &Label) -> bool {
    let find = |st: &[odl::Statement]| {
        st.iter().find_map(|s| match s {
            odl::Statement::Attribute { name, value, .. } if name == "LINE_DISPLAY_DIRECTION" => {
                value.as_str().map(|v| v.eq_ignore_ascii_case("UP"))
            }
            _ => None,
        })
    };
    label.object("IMAGE").and_then(find).or_else(|| find(&label.statements)).unwrap_or(false)
}

fn time_of(label: &Label) -> Result<(String, f64)> {
    let t = label.text("START_TIME")?;
    let et =
        crate::trajectory::parse_iso_utc(&t).map_err(|m| Error::input_at(&label.source, "keyword START_TIME", m))?;
    Ok((t, et))
}

/// Seconds of a duration with a unit (`<ms>`, `<s>`; none: s).
fn seconds(label: &Label, name: &str) -> Result<f64> {
    let v = label
        .get(name)
        .ok_or_else(|| Error::input_at(&label.source, format!("keyword {name}"), "missing; expected a duration"))?;
    let x = v.as_f64().ok_or_else(|| {
        Error::input_at(&label.source, format!("keyword {name}"), format!("expected a number, got {v:?}"))
    })?;
    Ok(match v.unit().map(str::to_ascii_lowercase).as_deref() {
        Some("ms") => x / 1000.0,
        _ => x,
    })
}

fn near_msi(path: &Path, label: &Label) -> Result<Observation> {
    let src = label.source.clone();
    let mut o = Observation::new(&src, Instrument::NearMsi, Frame::J2000);
    o.target = label.text("TARGET_NAME").ok();
    let (t, et) = time_of(label)?;
    o.time_utc = Some(t);
    o.et_s = Some(et);
    o.exposure_s = Some(seconds(label, "EXPOSURE_DURATION")?);

    // The FITS header the label points to holds the positions.
    let (hfile, hoff) = pointer(label, "^HEADER")?;
    let hpath = pointed_file(label, path, "^HEADER", &hfile.unwrap_or_default())?;
    let hbytes = std::fs::read(&hpath).map_err(|e| Error::read(&hpath, e))?;
    let header = Header::parse(&hbytes, hoff, &hpath.display().to_string())?;
    let near = |n: u32| header.f64(&format!("NEAR-{n:03}"));
    let sc = DVec3::new(near(23)?, near(24)?, near(25)?);
    let target = DVec3::new(near(27)?, near(28)?, near(29)?);
    let sun = DVec3::new(near(31)?, near(32)?, near(33)?);
    o.sc_to_target_km = Some(target - sc);
    o.sc_to_sun_km = Some(sun - sc);
    o.sources.push(hpath.display().to_string());

    let (ra, dec) = (label.f64("RIGHT_ASCENSION")?, label.f64("DECLINATION")?);
    let clock = label.f64("CELESTIAL_NORTH_CLOCK_ANGLE")?;
    let q = label.vec4("EMECL_SC_QUATERNION")?;
    // NEAR's quaternion rotates J2000 vectors into the spacecraft frame; +x is the MSI boresight.
    let sc_from_j2000 = DMat3::from_quat(glam::DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize());
    // The MSI frame (Murchie and Hawkins 1995): samples along the spacecraft z axis, lines
    // along y, boresight +x. With the FITS rows top-down the image's right is +z and its down
    // -y: a proper rotation, x_cam x y_cam = +x.
    let cam_from_sc = super::rotation::from_rows(DVec3::Z, -DVec3::Y, DVec3::X);
    let cam_q = cam_from_sc * sc_from_j2000;
    // The label's boresight includes the MSI's alignment: turn the quaternion's boresight onto
    // it by the smallest rotation, keeping the roll.
    let bore = super::rotation::radec_unit(ra, dec);
    let turn = glam::DQuat::from_rotation_arc(cam_q.row(2), bore);
    let cam_from_j2000 = cam_q * DMat3::from_quat(turn).transpose();
    o.cam_from_frame = Some(cam_from_j2000);
    o.camera = Some(Intrinsics {
        width: MSI_SIZE[0],
        height: MSI_SIZE[1],
        fx: 1.0 / MSI_IFOV_RAD[0],
        fy: 1.0 / MSI_IFOV_RAD[1],
        cx: (MSI_SIZE[0] as f64 - 1.0) / 2.0,
        cy: (MSI_SIZE[1] as f64 - 1.0) / 2.0,
        distortion: [0.0; 5],
    });

    // Redundant values.
    let range = label.f64("TARGET_CENTER_DISTANCE")?;
    o.checks.push(Check::new(
        "|target - spacecraft| = TARGET_CENTER_DISTANCE",
        range,
        (target - sc).length(),
        "km",
        0.05,
        "written to 0.1 km",
    ));
    let sun_sc = dvec(label.vec3("SUN_SC_POSITION_VECTOR")?);
    o.checks.push(Check::new(
        "SUN_SC_POSITION_VECTOR = NEAR-023..025 (distance apart)",
        0.0,
        (sun_sc - (sc - sun)).length(),
        "km",
        0.001,
        "",
    ));
    o.checks.push(Check::new(
        "boresight: spacecraft +x (EMECL_SC_QUATERNION) vs RIGHT_ASCENSION/DECLINATION",
        0.0,
        angle_deg(cam_q.row(2), bore),
        "deg",
        0.2,
        "MSI's alignment to the spacecraft +x (about a pixel, Murchie et al. 2002) and the label's own boresight solution",
    ));
    // The label's clock angle against the quaternion's roll: the label measures it in its
    // lines-UP display, the mirror of the camera's view, where it reads 180 - C.
    let (c_clock, _) = clock_angle_deg(&cam_from_j2000);
    o.checks.push(Check::new(
        "roll: 180 - CELESTIAL_NORTH_CLOCK_ANGLE vs the quaternion's",
        180.0 - clock,
        c_clock,
        "deg",
        0.01,
        "the label's clock angle is measured in its lines-UP display, the mirror of the camera's view (the render test shows which)",
    ));
    let h_scale = label.f64("HORIZONTAL_PIXEL_SCALE")? / range * 1e6;
    let v_scale = label.f64("VERTICAL_PIXEL_SCALE")? / range * 1e6;
    o.checks.push(Check::new(
        "sample IFOV: HORIZONTAL_PIXEL_SCALE / range vs preset",
        h_scale,
        MSI_IFOV_RAD[0] * 1e6,
        "urad",
        0.5,
        "label scales are given to 1 m at 363 km",
    ));
    o.checks.push(Check::new(
        "line IFOV: VERTICAL_PIXEL_SCALE / range vs preset",
        v_scale,
        MSI_IFOV_RAD[1] * 1e6,
        "urad",
        0.5,
        "",
    ));
    let phase = angle_deg(sun - target, sc - target);
    o.checks.push(Check::new(
        "phase at the body centre vs PHASE_ANGLE",
        label.f64("PHASE_ANGLE")?,
        phase,
        "deg",
        1.0,
        "the label's phase is averaged over the plates in the field of view, not at a point: it differs from the centre's by the spread over the body (~1 deg at 363 km)",
    ));
    o.notes.push("NEAR MSI: roll from EMECL_SC_QUATERNION (image right = spacecraft +z, down = -y, lines displayed UP), boresight from RIGHT_ASCENSION/DECLINATION".into());

    let (ifile, ioff) = pointer(label, "^IMAGE")?;
    let ipath = match ifile {
        Some(f) => pointed_file(label, path, "^IMAGE", &f)?,
        None => path.to_path_buf(),
    };
    let ibytes = if ipath == hpath { hbytes } else { std::fs::read(&ipath).map_err(|e| Error::read(&ipath, e))? };
    let unit = header.opt_text("BUNIT").unwrap_or_else(|| "DN".into());
    // The label says LINE_DISPLAY_DIRECTION = UP, but that display is the mirror of the sky
    // the quaternion and the clock angle describe (its clock angle is measured in it): the
    // camera's view is the FITS rows top-down. The orientation test renders Eros to show it.
    if display_up(label) {
        o.notes.push(
            "NEAR MSI: LINE_DISPLAY_DIRECTION = UP is a mirrored view; the frame is used first row at the top".into(),
        );
    }
    o.image = Some(image(label, &ibytes, ioff, &unit, false)?);
    Ok(o)
}

/// Clockwise angle in the displayed image from its up direction (-y_cam) to celestial north,
/// and north's tilt out of the image plane (deg).
pub fn clock_angle_deg(cam_from_j2000: &DMat3) -> (f64, f64) {
    let n = *cam_from_j2000 * DVec3::Z;
    ((n.x.atan2(-n.y)).to_degrees().rem_euclid(360.0), n.z.asin().to_degrees())
}

fn osiris(path: &Path, bytes: &[u8], label: &Label) -> Result<Observation> {
    let src = label.source.clone();
    let mut o = Observation::new(&src, Instrument::RosettaOsirisNac, Frame::J2000);
    o.target = label.text("TARGET_NAME").ok();
    let (t, et) = time_of(label)?;
    o.time_utc = Some(t);
    o.et_s = Some(et);
    o.exposure_s = Some(seconds(label, "EXPOSURE_DURATION")?);
    let sc_target = dvec(label.vec3("SC_TARGET_POSITION_VECTOR")?);
    let sc_sun = dvec(label.vec3("SC_SUN_POSITION_VECTOR")?);
    o.sc_to_target_km = Some(sc_target);
    o.sc_to_sun_km = Some(sc_sun);
    let (ra, dec) = (label.f64("RIGHT_ASCENSION")?, label.f64("DECLINATION")?);
    // NORTH_AZIMUTH: clockwise from the 3 o'clock line; the clock angle is from 12 o'clock.
    let clock = (label.f64("NORTH_AZIMUTH")? + 90.0).rem_euclid(360.0);
    o.cam_from_frame = Some(camera_from_clock_angle(ra, dec, clock));
    o.ssp_deg = Some((label.f64("SUB_SPACECRAFT_LATITUDE")?, label.f64("SUB_SPACECRAFT_LONGITUDE")?));
    // "in the standard planetocentric IAU_<TARGET_NAME> frame" of the label's own kernels: for
    // 67P in 2014 that is the pre-arrival RSOC frame (ROS_CGS_RSOC_V03.TPC), not the Cheops
    // frame of the shape models, so it is checked against the model, not used.
    o.ssp_in_model_frame = false;

    // The camera: the full detector's optics, cut to the readout window.
    let pitch_m = label.f64("DETECTOR_PIXEL_WIDTH")? * 1e-6;
    let focal_m = label.f64("TELESCOPE_FOCAL_LENGTH")?;
    let f_px = focal_m / pitch_m;
    let x0 = label.f64("ROSETTA:X_START").unwrap_or(0.0);
    let y0 = label.f64("ROSETTA:Y_START").unwrap_or(0.0);
    let (ioff_file, ioff) = pointer(label, "^IMAGE")?;
    if let Some(f) = &ioff_file {
        pointed_file(label, path, "^IMAGE", f)?;
    }
    let img = image(label, bytes, ioff, "W m^-2 sr^-1 nm^-1", display_up(label))?;
    o.camera = Some(Intrinsics {
        width: img.width as u32,
        height: img.height as u32,
        fx: f_px,
        fy: f_px,
        cx: 1023.5 - x0,
        cy: 1023.5 - y0,
        distortion: [0.0; 5],
    });
    o.image = Some(img);

    let tgt = sc_target;
    o.checks.push(Check::new(
        "|SC_TARGET_POSITION_VECTOR| = TARGET_CENTER_DISTANCE",
        label.f64("TARGET_CENTER_DISTANCE")?,
        tgt.length(),
        "km",
        0.002,
        "components written to 1 m",
    ));
    o.checks.push(Check::new(
        "|SC_SUN_POSITION_VECTOR| = SPACECRAFT_SOLAR_DISTANCE",
        label.f64("SPACECRAFT_SOLAR_DISTANCE")?,
        sc_sun.length(),
        "km",
        0.002,
        "",
    ));
    o.checks.push(Check::new(
        "phase (Sun-target-spacecraft) = PHASE_ANGLE",
        label.f64("PHASE_ANGLE")?,
        angle_deg(sc_sun - tgt, -tgt),
        "deg",
        0.001,
        "written to 1e-4 deg",
    ));
    o.checks.push(Check::new(
        "solar elongation (Sun-spacecraft-target) = SOLAR_ELONGATION",
        label.f64("SOLAR_ELONGATION")?,
        angle_deg(sc_sun, tgt),
        "deg",
        0.001,
        "",
    ));
    o.notes.push("OSIRIS: NORTH_AZIMUTH taken as celestial north, clockwise from the 3 o'clock line of the displayed image; a door-closed frame cannot confirm the roll".into());
    Ok(o)
}
