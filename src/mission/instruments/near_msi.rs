//! NEAR MSI products: a detached PDS3 label (`.lbl`) pointing into a FITS file (`^HEADER`,
//! `^IMAGE`). Recognised by the label's `INSTRUMENT_ID` (`MSI`, or `INSTRUMENT_NAME` =
//! `MULTI-SPECTRAL IMAGER`).
//!
//! - Label: `START_TIME`, `EXPOSURE_DURATION`, `RIGHT_ASCENSION`/`DECLINATION` and
//!   `CELESTIAL_NORTH_CLOCK_ANGLE`, `EMECL_SC_QUATERNION` (J2000 to spacecraft, scalar first,
//!   despite its name equatorial: its +x is the boresight), `SUN_SC_POSITION_VECTOR`.
//! - FITS header: the target position (`NEAR-027..029`, Sun-centred J2000 km) beside the
//!   spacecraft's (`NEAR-023..025`) and the Sun's (`NEAR-031..033`).
//! - Pixels: `^IMAGE` in that FITS file, `IEEE_REAL`; the label's lines-UP display is a mirror
//!   of the sky, so the rows are used top down (see the orientation test).
//! - Camera: the `near-msi` preset's optics ([`MSI_SIZE`], [`MSI_IFOV_RAD`]) on the grid the
//!   product stores: the detector's 537 x 244 rectangular pixels, or its lines resampled to
//!   square pixels (537 x 412: fy scaled by 412 / 244), or whole bins.
//! - Redundant values at the boresight's surface point (`PHASE_ANGLE`, `INCIDENCE_ANGLE`,
//!   `EMISSION_ANGLE`, `SLANT_DISTANCE`, `CENTER_LATITUDE/LONGITUDE`): [`SurfaceCheck`]s.

use std::path::Path;

use glam::{DMat3, DVec3};

use super::{Instrument, ProductFile};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::mission::formats::fits::Header;
use crate::mission::formats::odl::{self, Label, Unit};
use crate::mission::formats::pds3::{
    duration_s, instrument_id, lines_display_up, pointed_file, pointer, read_image, start_time,
};
use crate::mission::observation::{
    Check, Frame, InstrumentId, Observation, PixelGrid, RealImage, StoredGrid, SurfaceCheck, SurfaceQuantity,
};
use crate::mission::pointing::{angle_deg, clock_angle_deg};
use crate::mission::rotation::{from_rows, radec_unit};

pub struct NearMsi;

impl Instrument for NearMsi {
    fn name(&self) -> &'static str {
        "NEAR MSI (PDS3 label .lbl, with the FITS file it points to)"
    }

    fn detect(&self, product: &ProductFile) -> bool {
        odl::is_label(&product.bytes)
            && instrument_id(&odl::parse_prefix(&product.bytes, &product.source()))
                .is_ok_and(|i| matches!(i.as_str(), "MSI" | "MULTI-SPECTRAL IMAGER"))
    }

    fn read(&self, product: &ProductFile) -> Result<Observation> {
        from_label(&product.path, &odl::parse(&product.bytes, &product.source())?)
    }
}

/// NEAR MSI's optics (the `near-msi` preset): 537 x 244 pixels of 95.0 x 161.0 urad
/// (0.005443 x 0.009225 deg, 16 x 27 um; Murchie and Hawkins 1995, APL memo on the MSI field,
/// with Hawkins et al. 1997, Space Sci. Rev. 82, 31: FOV 2.93 x 2.26 deg, 96 x 162 urad).
pub const MSI_IFOV_RAD: [f64; 2] = [0.005443 * std::f64::consts::PI / 180.0, 0.009225 * std::f64::consts::PI / 180.0];
pub const MSI_SIZE: [u32; 2] = [537, 244];

fn from_label(path: &Path, label: &Label) -> Result<Observation> {
    let src = label.source.clone();
    let mut o = Observation::new(&src, InstrumentId::NearMsi, Frame::J2000);
    o.target = label.text("TARGET_NAME").ok();
    let (t, et) = start_time(label)?;
    o.time_utc = Some(t);
    o.et_s = Some(et);
    o.exposure_s = Some(duration_s(label, "EXPOSURE_DURATION")?);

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

    let (ra, dec) = (label.f64_in("RIGHT_ASCENSION", Unit::Degrees)?, label.f64_in("DECLINATION", Unit::Degrees)?);
    let clock = label.f64_in("CELESTIAL_NORTH_CLOCK_ANGLE", Unit::Degrees)?;
    let q = label.vec4("EMECL_SC_QUATERNION")?;
    // NEAR's quaternion rotates J2000 vectors into the spacecraft frame; +x is the MSI boresight.
    let sc_from_j2000 = DMat3::from_quat(glam::DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize());
    // The MSI frame (Murchie and Hawkins 1995): samples along the spacecraft z axis, lines
    // along y, boresight +x. With the FITS rows top-down the image's right is +z and its down
    // -y: a proper rotation, x_cam x y_cam = +x.
    let cam_from_sc = from_rows(DVec3::Z, -DVec3::Y, DVec3::X);
    let cam_q = cam_from_sc * sc_from_j2000;
    // The label's boresight includes the MSI's alignment: turn the quaternion's boresight onto
    // it by the smallest rotation, keeping the roll.
    let bore = radec_unit(ra, dec);
    let turn = glam::DQuat::from_rotation_arc(cam_q.row(2), bore);
    let cam_from_j2000 = cam_q * DMat3::from_quat(turn).transpose();
    o.cam_from_frame = Some(cam_from_j2000);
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
    if lines_display_up(label) {
        o.notes.push(
            "NEAR MSI: LINE_DISPLAY_DIRECTION = UP is a mirrored view; the frame is used first row at the top".into(),
        );
    }
    let image = read_image(label, &ibytes, ioff, &unit, false)?;
    let (grid, camera) = stored_grid(label, &header, &image)?;
    o.camera = Some(camera);
    o.grid = Some(grid);
    o.image = Some(image);

    // Redundant values.
    let range = label.f64_in("TARGET_CENTER_DISTANCE", Unit::Kilometres)?;
    o.checks.push(Check::new(
        "|target - spacecraft| = TARGET_CENTER_DISTANCE",
        range,
        (target - sc).length(),
        "km",
        0.05,
        "written to 0.1 km",
    ));
    let sun_sc = DVec3::from_array(label.vec3_in("SUN_SC_POSITION_VECTOR", Unit::Kilometres)?);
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
    // The label's pixel scales (km at TARGET_CENTER_DISTANCE) against the stored grid's.
    let h_scale = label.f64_in("HORIZONTAL_PIXEL_SCALE", Unit::Kilometres)? / range * 1e6;
    let v_scale = label.f64_in("VERTICAL_PIXEL_SCALE", Unit::Kilometres)? / range * 1e6;
    o.checks.push(Check::new(
        "sample IFOV: HORIZONTAL_PIXEL_SCALE / range vs the stored grid's",
        h_scale,
        1e6 / camera.fx,
        "urad",
        0.5,
        "label scales are given to 1 m at 363 km",
    ));
    o.checks.push(Check::new(
        "line IFOV: VERTICAL_PIXEL_SCALE / range vs the stored grid's",
        v_scale,
        1e6 / camera.fy,
        "urad",
        0.5,
        "",
    ));
    if let Some(StoredGrid { kind: PixelGrid::Resampled { .. }, .. }) = &o.grid {
        o.checks.push(Check::new(
            "stored pixel aspect fy / fx = 1 (lines resampled to square pixels)",
            1.0,
            camera.fy / camera.fx,
            "",
            0.005,
            "the detector's 95.0 x 161.0 urad pixels (Hawkins et al. 1997 give 96 x 162) stretched by LINES / 244",
        ));
    }
    // The label's angles and distances are those of the boresight's intersection with the
    // shape model (CENTER_LATITUDE/LONGITUDE, SLANT_DISTANCE name that point): the importer
    // computes them there through `--model`, else the phase at the body centre.
    for (quantity, keyword, tolerance, note) in [
        (SurfaceQuantity::Phase, "PHASE_ANGLE", 0.05, PHASE_NOTE),
        (SurfaceQuantity::Incidence, "INCIDENCE_ANGLE", 6.0, FACET_NOTE),
        (SurfaceQuantity::Emission, "EMISSION_ANGLE", 6.0, FACET_NOTE),
        (SurfaceQuantity::SlantDistance, "SLANT_DISTANCE", 0.05, SLANT_NOTE),
        (SurfaceQuantity::Latitude, "CENTER_LATITUDE", 0.5, POINT_NOTE),
        (SurfaceQuantity::WestLongitude, "CENTER_LONGITUDE", 0.5, POINT_NOTE),
    ] {
        let centre = (quantity == SurfaceQuantity::Phase).then_some((1.0, CENTRE_NOTE));
        let unit = if quantity == SurfaceQuantity::SlantDistance { Unit::Kilometres } else { Unit::Degrees };
        let stated = label.f64_in(keyword, unit)?;
        o.surface_checks.push(SurfaceCheck { quantity, keyword, stated, tolerance, note, centre });
    }
    o.notes.push("NEAR MSI: roll from EMECL_SC_QUATERNION (image right = spacecraft +z, down = -y, lines displayed UP), boresight from RIGHT_ASCENSION/DECLINATION".into());

    Ok(o)
}

const PHASE_NOTE: &str = "written to 0.01 deg; the point moves with the pointing (a few px) and the model";
const FACET_NOTE: &str = "the local normal of this model (about 250 m facets) against the label's plate model: the slope at a point differs by degrees between models";
const SLANT_NOTE: &str = "written to 0.01 km; this model's surface against the label's";
const POINT_NOTE: &str = "written to 0.01 deg; the point's latitude and longitude move by the model's and the rotation's differences (CENTER_LONGITUDE is west longitude)";
const CENTRE_NOTE: &str = "PHASE_ANGLE is the phase at the boresight's surface point; at the body centre it differs by up to the angle the body subtends (give --model to check it where the label defines it)";

/// The grid the product stores against the 537 x 244 detector: the detector's own, whole
/// bins, or resampled in lines to square pixels (the 537 x 412 products); anything else is
/// refused naming LINES / LINE_SAMPLES. The FITS NAXIS1/2 must agree with the label.
fn stored_grid(label: &Label, header: &Header, image: &RealImage) -> Result<(StoredGrid, Intrinsics)> {
    let src = &label.source;
    let (w, h) = (image.width as u32, image.height as u32);
    for (key, n) in [("NAXIS1", w), ("NAXIS2", h)] {
        let v = header.int(key)?;
        if v != n as i64 {
            return Err(Error::input_at(
                &header.source,
                format!("keyword {key}"),
                format!("{v}, but the label's IMAGE object says {w} x {h} (LINE_SAMPLES x LINES)"),
            ));
        }
    }
    let [dw, dh] = MSI_SIZE;
    let detector = Intrinsics {
        width: dw,
        height: dh,
        fx: 1.0 / MSI_IFOV_RAD[0],
        fy: 1.0 / MSI_IFOV_RAD[1],
        cx: (dw as f64 - 1.0) / 2.0,
        cy: (dh as f64 - 1.0) / 2.0,
        distortion: [0.0; 5],
    };
    let kind = if (w, h) == (dw, dh) {
        PixelGrid::Native
    } else if w == dw && h > dh {
        PixelGrid::Resampled { scale: [1.0, h as f64 / dh as f64] }
    } else if dw % w == 0 && dh % h == 0 && dw / w == dh / h {
        PixelGrid::Binned { n: dw / w }
    } else {
        return Err(Error::input_at(
            src,
            "IMAGE keyword LINES / LINE_SAMPLES",
            format!(
                "{w} x {h}: not the MSI's {dw} x {dh} detector, whole bins of it, or its lines resampled to square pixels ({dw} x more than {dh}); a cropped MSI product is not supported"
            ),
        ));
    };
    let camera = kind.camera(&detector, w, h);
    let flag = label.text("PIXEL_GEOMETRY_CORRECTION_FLAG").unwrap_or_else(|_| "absent".into());
    let evidence =
        format!("LINE_SAMPLES x LINES = NAXIS1 x NAXIS2 = {w} x {h}; PIXEL_GEOMETRY_CORRECTION_FLAG = {flag}");
    Ok((StoredGrid { kind, detector: MSI_SIZE, evidence }, camera))
}
