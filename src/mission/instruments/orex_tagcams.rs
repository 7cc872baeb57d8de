//! OSIRIS-REx TAGCAMS (NavCam, NFTCam, StowCam) as ISIS3 cubes ([`isis`]) with the tables
//! `spiceinit` attaches ([`isis_tables`]) and the TAGCAMS instrument kernel ([`spice_kernel`]).
//! Recognised by the cube's `InstrumentName = TAGCAMS`; the camera by `NaifFrameCode`
//! (-64081 NavCam, -64082 NFTCam, -64071 StowCam).
//!
//! Geometry, at the exposure middle: the spacecraft clock's start (`NaifKeywords`' cached
//! `CLOCK_ET_-64_<SpacecraftClockStartCount>_COMPUTED`) plus half the `ExposureDuration`, as
//! ISIS's TAGCAMS camera model sets it (else the label's `EphemerisTime`, the SPOC's
//! mid-observation ET):
//!
//! - the camera: `InstrumentPointing` (J2000 to the spacecraft frame -64000) then its
//!   `ConstantRotation` (to the camera frame, `NaifFrameCode`);
//! - positions: `InstrumentPosition` (the spacecraft from Bennu's centre, J2000, km),
//!   `SunPosition` (the Sun from Bennu's centre);
//! - the body's attitude: `BodyRotation` (J2000 to the body-fixed frame): the product's own.
//!
//! Display order: ISIS's TAGCAMS model maps the camera frame's +x to increasing samples and its
//! +y to *decreasing* lines (the kernel's `TRANSY = (0, 0, -0.0022)`), so the cube as stored
//! (line 1 at the top) is the mirror of the sky. Its lines are turned over (they are the raw
//! FITS rows, bottom-up): then the camera frame's x, y, z are OpenCV's, and the original FITS
//! header's WCS (det CD < 0, rows bottom-up) agrees with the tables (to < 1e-6 deg).
//!
//! Camera (the kernel's `OPENCV` model, as ISIS's `OsirisRexTagcamsDistortionMap` applies it):
//! pixel = F (1 + A T) distort(x, y) + C, with (x, y) the camera frame's direction over its z,
//! OpenCV's radial-tangential model (`OPENCV_OD_K` k1..k3, `OPENCV_OD_P` p1, p2; k4..k6 must be
//! 0), `OPENCV_OD_F` the focal lengths (px), `OPENCV_OD_A` their change per degree of the
//! `CameraHeadTemperature` T, and `OPENCV_OD_C` the centre in ISIS's 1-based detector pixels
//! (as ISIS reads it; the NavCam IK's `CCD_CENTER`, in the cube's `NaifKeywords`, is the same
//! point 0-based). That detector K is carried to the stored grid through `AlphaCube`, then to
//! the turned-over rows (cy mirrored, p1 negated). `NONE`: `FOCAL_LENGTH` / `PIXEL_SIZE` and
//! `BORESIGHT` (0-based), no distortion. ISIS's `OCAMS` alternative is refused.
//!
//! The kernel is not in the cube: it is looked up beside the cube by the name the label's
//! `Kernels` group gives (`InstrumentAddendum`), or given with `--kernel`.

use std::path::PathBuf;

use glam::{DMat3, DQuat, DVec3};

use super::{Instrument, ProductFile};
use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::mission::formats::isis::{self, AlphaCube, Cube, Section};
use crate::mission::formats::isis_tables::{PositionSeries, RotationSeries};
use crate::mission::formats::odl::{self, Dialect};
use crate::mission::formats::spice_kernel::{KernelValue, TextKernel};
use crate::mission::formats::{file_beside, folder_of};
use crate::mission::observation::{Check, Frame, InstrumentId, Observation, RealImage};
use crate::mission::pointing::{angle_deg, camera_from_wcs, rotation_between_deg};
use crate::mission::rotation::{RotationModel, iau_body_from_j2000, radec_unit};

pub struct OrexTagcams;

/// The TAGCAMS cameras by NAIF frame (and instrument) code.
const CAMERAS: [(i64, &str); 3] = [(-64081, "NavCam"), (-64082, "NFTCam"), (-64071, "StowCam")];

/// The TAGCAMS detector, px (2592 x 1944 pixels of 2.2 um; Bos et al. 2018, Space Sci. Rev.
/// 214, 37).
const DETECTOR: [f64; 2] = [2592.0, 1944.0];

impl Instrument for OrexTagcams {
    fn name(&self) -> &'static str {
        "OSIRIS-REx TAGCAMS (ISIS3 cube .cub with spiceinit's tables; its instrument kernel beside it or --kernel)"
    }

    fn detect(&self, product: &ProductFile) -> bool {
        if !isis::is_cube(&product.bytes) {
            return false;
        }
        let cube = Cube::parse_prefix(&product.bytes, &product.source());
        let named = cube
            .isis_cube()
            .ok()
            .and_then(|c| c.opt_group("Instrument"))
            .and_then(|g| g.get("InstrumentName")?.as_str().map(str::to_string));
        match named {
            Some(n) => n.eq_ignore_ascii_case("TAGCAMS"),
            // A label broken before its Instrument group: its text still names the camera.
            None => String::from_utf8_lossy(&product.bytes[..product.bytes.len().min(65536)]).lines().any(|l| {
                let l = l.trim().to_ascii_lowercase();
                l.starts_with("instrumentname") && l.contains("tagcams")
            }),
        }
    }

    fn read(&self, product: &ProductFile) -> Result<Observation> {
        let src = product.source();
        let cube = Cube::parse(&product.bytes, &src)?;
        from_cube(product, &cube)
    }
}

fn from_cube(product: &ProductFile, cube: &Cube) -> Result<Observation> {
    let src = product.source();
    let bytes = &product.bytes;
    let isis_cube = cube.isis_cube()?;
    let inst = isis_cube.group("Instrument")?;
    let kernels_group = isis_cube.group("Kernels")?;
    let code = kernels_group.int("NaifFrameCode")?;
    let Some(&(_, camera_name)) = CAMERAS.iter().find(|(c, _)| *c == code) else {
        let known = CAMERAS.map(|(c, n)| format!("{c} ({n})")).join(", ");
        return Err(kernels_group.error("NaifFrameCode", format!("{code} is no TAGCAMS camera; expected {known}")));
    };
    let mut o = Observation::new(&src, InstrumentId::Other(format!("OSIRIS-REx TAGCAMS {camera_name}")), Frame::J2000);
    o.target = inst.text("TargetName").ok();
    let exposure = seconds(&inst, "ExposureDuration")?;
    o.exposure_s = Some(exposure);
    let binning = inst.get("Binning").and_then(odl::Value::as_f64).unwrap_or(0.0);
    if binning != 0.0 {
        return Err(inst.error("Binning", format!("{binning}: binned TAGCAMS readouts are not read (only full-resolution frames, possibly reduced by ISIS)")));
    }

    // The instrument kernel.
    let kernel = instrument_kernel(product, &kernels_group)?;
    o.sources.extend(kernel.sources.iter().cloned());

    // The exposure middle.
    let naif = cube.root().opt_object("NaifKeywords");
    let sclk = inst.text("SpacecraftClockStartCount")?;
    let clock_key = format!("CLOCK_ET_{}_{}_COMPUTED", code / 1000, sclk);
    let clock_start =
        naif.as_ref().and_then(|n| n.get(&clock_key)).and_then(|v| v.as_str()).and_then(isis::cached_double);
    let label_et = inst.get("EphemerisTime").and_then(odl::Value::as_f64);
    let et = match (clock_start, label_et) {
        (Some(start), _) => start + exposure / 2.0,
        (None, Some(et)) => {
            o.notes.push(format!("TAGCAMS: no cached {clock_key} in NaifKeywords: the time is the label's EphemerisTime (the SPOC's mid-observation ET)"));
            et
        }
        (None, None) => {
            return Err(inst.error(
                "EphemerisTime",
                format!("missing, and NaifKeywords has no {clock_key}: the cube gives no time"),
            ));
        }
    };
    o.et_s = Some(et);

    // The tables.
    let pointing = RotationSeries::read(cube, bytes, "InstrumentPointing")?;
    let frame_of = |r: &RotationSeries| r.constant_frames.first().or(r.time_dependent_frames.first()).copied();
    if frame_of(&pointing) != Some(code) {
        return Err(Error::input_at(
            &src,
            "Object Table InstrumentPointing, keyword ConstantFrames",
            format!(
                "the table turns J2000 into frame {:?}, not the camera's {code} (NaifFrameCode)",
                frame_of(&pointing)
            ),
        ));
    }
    let cam_from_j2000 = pointing.at(et)?;
    let sc_from_target = PositionSeries::read(cube, bytes, "InstrumentPosition")?.at(et)?;
    let sun_from_target = PositionSeries::read(cube, bytes, "SunPosition")?.at(et)?;
    let body = RotationSeries::read(cube, bytes, "BodyRotation")?;
    let body_from_j2000 = body.at(et)?;
    o.cam_from_frame = Some(cam_from_j2000);
    o.sc_to_target_km = Some(-sc_from_target);
    o.sc_to_sun_km = Some(sun_from_target - sc_from_target);
    o.body_from_j2000 = Some(body_from_j2000);

    // The camera, and the pixels with their lines turned over.
    let core = cube.core()?;
    let alpha = cube.alpha_cube()?;
    let temperature = inst.get("CameraHeadTemperature").and_then(odl::Value::as_f64).unwrap_or(0.0);
    let detector = detector_camera(&kernel, code, temperature, &mut o.notes)?;
    check_detector(cube, &core, alpha.as_ref())?;
    o.camera = Some(stored_camera(&detector, alpha.as_ref(), core.samples, core.lines));
    let data_owned;
    let data: &[u8] = match &core.data_file {
        None => bytes,
        Some(name) => {
            let dir = folder_of(&product.path);
            let path = file_beside(dir, name).ok_or_else(|| {
                isis_cube.error("^Core", format!("points to {name}, which is not in {}", dir.display()))
            })?;
            data_owned = std::fs::read(&path).map_err(|e| Error::read(&path, e))?;
            o.sources.push(path.display().to_string());
            &data_owned
        }
    };
    let stored = cube.band(&core, data, 1, "DN")?;
    if core.bands > 1 {
        o.notes.push(format!("TAGCAMS: the cube has {} bands; band 1 is read", core.bands));
    }
    o.image = Some(rows_turned_over(stored));
    o.notes.push(
        "TAGCAMS: the cube's lines are turned over (line 1 at the bottom): the camera frame's +y runs up the stored lines (TRANSY), the FITS rows bottom-up"
            .into(),
    );

    // Redundant values.
    table_checks(&mut o.checks, &inst, &pointing, &body, &Time { et, exposure, clock_start });
    attitude_checks(&mut o, cube, et)?;
    kernel_checks(&mut o.checks, cube, &kernel, code, &detector);
    original_label_checks(&mut o, cube, bytes, &pointing.time_dependent_at(et)?)?;
    Ok(o)
}

/// The exposure middle (s past J2000 TDB), the exposure (s) and the clock's start, if cached.
struct Time {
    et: f64,
    exposure: f64,
    clock_start: Option<f64>,
}

/// A duration keyword in seconds (`<Sec>`, or `<ms>`).
fn seconds(s: &Section, key: &str) -> Result<f64> {
    let v = s.f64(key)?;
    match s.get(key).and_then(odl::Value::unit).map(str::to_ascii_lowercase).as_deref() {
        None | Some("sec" | "s" | "seconds") => Ok(v),
        Some("ms" | "msec" | "milliseconds") => Ok(v / 1000.0),
        Some(u) => Err(s.error(key, format!("expected a duration in <Sec> or <ms>, got <{u}>"))),
    }
}

/// The kernels given with `--kernel`, else the label's `InstrumentAddendum` beside the cube.
fn instrument_kernel(product: &ProductFile, kernels_group: &Section) -> Result<TextKernel> {
    let files: Vec<PathBuf> = if product.kernels.is_empty() {
        let name = kernels_group.text("InstrumentAddendum")?;
        let base = name.rsplit(['/', '\\']).next().unwrap_or(&name).to_string();
        let dir = folder_of(&product.path);
        match file_beside(dir, &base) {
            Some(p) => vec![p],
            None => {
                return Err(kernels_group.error(
                    "InstrumentAddendum",
                    format!(
                        "the cube needs the instrument kernel {base} (the TAGCAMS focal lengths and distortion), which is not in {}: put it beside the cube or give it with --kernel FILE.ti",
                        dir.display()
                    ),
                ));
            }
        }
    } else {
        product.kernels.clone()
    };
    let mut pool: Option<TextKernel> = None;
    for f in &files {
        let b = std::fs::read(f).map_err(|e| Error::read(f, e))?;
        let k = TextKernel::parse(&b, &f.display().to_string())?;
        match &mut pool {
            None => pool = Some(k),
            Some(p) => p.extend(k),
        }
    }
    Ok(pool.expect("at least one kernel file"))
}

/// The camera on the full detector as stored (0-based pixel centres, the cube's line order),
/// and the kernel's nominal focal length, px.
#[derive(Debug, Clone, Copy)]
struct DetectorCamera {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    /// k1, k2, p1, p2, k3 (OpenCV), for the stored line order.
    distortion: [f64; 5],
    nominal_focal_px: f64,
}

fn detector_camera(k: &TextKernel, code: i64, temperature_c: f64, notes: &mut Vec<String>) -> Result<DetectorCamera> {
    let key = |s: &str| format!("INS{code}_{s}");
    let nominal_focal_px = k.number(&key("FOCAL_LENGTH"))? / (k.number(&key("PIXEL_SIZE"))? * 1e-6);
    let model = k.text(&key("DISTORTION_MODEL"))?.to_ascii_uppercase();
    match model.as_str() {
        "OPENCV" => {
            let kk = k.numbers_n(&key("OPENCV_OD_K"), 6)?;
            if kk[3..].iter().any(|&v| v != 0.0) {
                return Err(Error::input_at(
                    k.sources.join(" + "),
                    format!("keyword {}", key("OPENCV_OD_K")),
                    "k4..k6 (OpenCV's rational model) are not zero: the renderer's model is k1, k2, p1, p2, k3",
                ));
            }
            let p = k.numbers_n(&key("OPENCV_OD_P"), 2)?;
            let f = k.numbers_n(&key("OPENCV_OD_F"), 2)?;
            let c = k.numbers_n(&key("OPENCV_OD_C"), 2)?;
            let scale = 1.0 + k.number(&key("OPENCV_OD_A"))? * temperature_c;
            notes.push(format!(
                "TAGCAMS: OPENCV model at CameraHeadTemperature {temperature_c} C: focal {:.3} x {:.3} px (OPENCV_OD_F x {scale:.7}); centre OPENCV_OD_C read 1-based, as ISIS's camera model reads it",
                f[0] * scale,
                f[1] * scale
            ));
            Ok(DetectorCamera {
                fx: f[0] * scale,
                fy: f[1] * scale,
                cx: c[0] - 1.0,
                cy: c[1] - 1.0,
                distortion: [kk[0], kk[1], p[0], p[1], kk[2]],
                nominal_focal_px,
            })
        }
        "NONE" => {
            let b = k.numbers_n(&key("BORESIGHT"), 2)?;
            Ok(DetectorCamera {
                fx: nominal_focal_px,
                fy: nominal_focal_px,
                cx: b[0],
                cy: b[1],
                distortion: [0.0; 5],
                nominal_focal_px,
            })
        }
        other => Err(Error::input_at(
            k.sources.join(" + "),
            format!("keyword {}", key("DISTORTION_MODEL")),
            format!(
                "`{other}`: only the OPENCV and NONE models are read (ISIS's OCAMS form has no OpenCV equivalent here)"
            ),
        )),
    }
}

/// The full detector (or the AlphaCube's original) must be TAGCAMS's.
fn check_detector(cube: &Cube, core: &isis::Core, alpha: Option<&AlphaCube>) -> Result<()> {
    let (size, key) = match alpha {
        Some(a) => ([a.alpha_samples, a.alpha_lines], "Object IsisCube > Group AlphaCube, keyword AlphaSamples"),
        None => (
            [core.samples as f64, core.lines as f64],
            "Object IsisCube > Object Core > Group Dimensions, keyword Samples",
        ),
    };
    if size != DETECTOR {
        return Err(Error::input_at(
            cube.source(),
            key,
            format!(
                "{} x {}: the TAGCAMS detector is {} x {} (a cropped or reduced cube needs its AlphaCube)",
                size[0], size[1], DETECTOR[0], DETECTOR[1]
            ),
        ));
    }
    Ok(())
}

/// The detector camera on the cube's stored grid (through AlphaCube), then for the lines
/// turned over (row 0 at the top of the display).
fn stored_camera(d: &DetectorCamera, alpha: Option<&AlphaCube>, samples: usize, lines: usize) -> Intrinsics {
    let (s, off) = alpha.map_or(([1.0, 1.0], [0.0, 0.0]), AlphaCube::detector_from_stored);
    let cy_stored = (d.cy - off[1]) / s[1];
    let [k1, k2, p1, p2, k3] = d.distortion;
    Intrinsics {
        width: samples as u32,
        height: lines as u32,
        fx: d.fx / s[0],
        fy: d.fy / s[1],
        cx: (d.cx - off[0]) / s[0],
        cy: (lines as f64 - 1.0) - cy_stored,
        // y -> -y: p1 (the y-tangential term's coefficient) changes sign, the rest stay.
        distortion: [k1, k2, -p1, p2, k3],
    }
}

fn rows_turned_over(img: RealImage) -> RealImage {
    let w = img.width;
    let data = img.data.chunks(w).rev().flatten().copied().collect();
    RealImage { data, ..img }
}

/// The tables' quaternions and times against the clock's and the SPOC's.
fn table_checks(c: &mut Vec<Check>, inst: &Section, pointing: &RotationSeries, body: &RotationSeries, time: &Time) {
    for (table, r) in [("InstrumentPointing", pointing), ("BodyRotation", body)] {
        c.push(Check::new(
            &format!("|J2000Q| of {table}"),
            1.0,
            1.0 + r.norm_error,
            "",
            1e-6,
            "the stored quaternions' norms (normalised for use)",
        ));
    }
    c.push(Check::new(
        "ConstantRotation of InstrumentPointing: |C C^T - I|",
        0.0,
        pointing.constant_orthonormality,
        "",
        1e-9,
        "",
    ));
    if let (Some(start), [record]) = (time.clock_start, pointing.et_s.as_slice()) {
        c.push(Check::new(
            "tables' ET vs CLOCK_ET + ExposureDuration/2",
            start + time.exposure / 2.0,
            *record,
            "s",
            1e-5,
            "spiceinit samples the exposure middle of the spacecraft clock",
        ));
    }
    if let Some(label_et) = inst.get("EphemerisTime").and_then(odl::Value::as_f64) {
        c.push(Check::new(
            "exposure middle vs EphemerisTime (the SPOC's)",
            label_et,
            time.et,
            "s",
            0.05,
            "the SPOC's mid-observation ET comes from UTC, ISIS's from the spacecraft clock",
        ));
        if let Ok(mid) = inst.text("MidObservationTime")
            && let Ok(mid_et) = crate::trajectory::parse_iso_utc(&mid)
        {
            c.push(Check::new(
                "MidObservationTime (UTC) vs EphemerisTime",
                label_et,
                mid_et,
                "s",
                0.002,
                "UTC to TDB here and at the SPOC; MidObservationTime is written to 1 ms",
            ));
        }
    }
}

/// The camera's boresight against the label's pointing; the body's attitude against the
/// table's own PCK numbers and against the rotation preset.
fn attitude_checks(o: &mut Observation, cube: &Cube, et: f64) -> Result<()> {
    let cam = o.cam_from_frame.expect("set before the checks");
    let body_from_j2000 = o.body_from_j2000.expect("set before the checks");
    let c = &mut o.checks;
    if let Some(a) = cube.isis_cube()?.opt_group("Archive")
        && let (Ok(ra), Ok(dec)) = (a.f64("RAAtReferencePixel"), a.f64("DecAtReferencePixel"))
    {
        c.push(Check::new(
            "camera +z vs RAAtReferencePixel/DecAtReferencePixel",
            0.0,
            angle_deg(cam.row(2), radec_unit(ra, dec)),
            "deg",
            0.001,
            "the reference pixel is the optical centre",
        ));
    }
    let body_table = cube.table_section("BodyRotation")?;
    let nutation = body_table.attributes().any(|(n, _)| n.to_ascii_lowercase().contains("nutprec"));
    if let (false, Some(ra), Some(dec), Some(pm)) = (
        nutation,
        polynomial(&body_table, "PoleRa"),
        polynomial(&body_table, "PoleDec"),
        polynomial(&body_table, "PrimeMeridian"),
    ) {
        let (t, d) = (et / (86400.0 * 36525.0), et / 86400.0);
        let m = iau_body_from_j2000(
            ra[0] + ra[1] * t + ra[2] * t * t,
            dec[0] + dec[1] * t + dec[2] * t * t,
            pm[0] + pm[1] * d + pm[2] * d * d,
        );
        c.push(Check::new(
            "BodyRotation vs its PoleRa/PoleDec/PrimeMeridian",
            0.0,
            rotation_between_deg(&m, &body_from_j2000),
            "deg",
            1e-5,
            "",
        ));
    }
    if let Some(model) = o.target.as_deref().and_then(RotationModel::for_target) {
        c.push(Check::new(
            &format!("BodyRotation vs the {} rotation preset", model.name),
            0.0,
            rotation_between_deg(&model.body_from_j2000(et), &body_from_j2000),
            "deg",
            0.5,
            "the preset's numbers against the PCK the cube was made with (its PoleRa/PoleDec/PrimeMeridian)",
        ));
    }
    Ok(())
}

/// The kernel against what spiceinit copied of it into the cube, the centre against the IK's,
/// the nominal focal length against the calibrated one.
fn kernel_checks(c: &mut Vec<Check>, cube: &Cube, kernel: &TextKernel, code: i64, detector: &DetectorCamera) {
    let prefix = format!("INS{code}_");
    if let Some(naif) = cube.root().opt_object("NaifKeywords") {
        let mut compared = 0;
        let mut differ = Vec::new();
        for (name, value) in naif.attributes().filter(|(n, _)| n.to_ascii_uppercase().starts_with(&prefix)) {
            if let Some(kv) = kernel.get(&name.to_ascii_uppercase()) {
                compared += 1;
                if !same_value(value, kv) {
                    differ.push(name.to_string());
                }
            }
        }
        if compared > 0 {
            c.push(Check::new(
                &format!("kernel vs the cube's NaifKeywords ({compared} {prefix}*)"),
                0.0,
                differ.len() as f64,
                "keywords",
                0.0,
                &if differ.is_empty() { String::new() } else { format!("differ: {}", differ.join(", ")) },
            ));
        }
        if let Ok(ccd) = naif.f64s(&format!("{prefix}CCD_CENTER"))
            && let [x, y] = ccd[..]
        {
            c.push(Check::new(
                "principal point vs NaifKeywords CCD_CENTER (the IK's, 0-based)",
                0.0,
                DVec3::new(detector.cx - x, detector.cy - y, 0.0).length(),
                "px",
                0.01,
                "detector px; OPENCV_OD_C read 1-based as ISIS reads it (0-based it would be 1.41 px off)",
            ));
        }
    }
    c.push(Check::new(
        "FOCAL_LENGTH / PIXEL_SIZE vs the calibrated focal length",
        detector.nominal_focal_px,
        detector.fx,
        "px",
        5.0,
        "the nominal focal length against OPENCV_OD_F at the head temperature",
    ));
}

/// The original FITS header (the cube's `OriginalLabel`), where the cube keeps it.
fn original_label_checks(o: &mut Observation, cube: &Cube, bytes: &[u8], sc_from_j2000: &DMat3) -> Result<()> {
    let cam = o.cam_from_frame.expect("set before the checks");
    if let Some(blob) = cube.blob(bytes, "OriginalLabel")? {
        match odl::parse_dialect(blob, &format!("{} (OriginalLabel)", cube.source()), Dialect::Pvl) {
            Ok(l) => {
                if let Some(fits) = isis::Section::root(&l).opt_group("FitsLabels") {
                    original_header_checks(&mut o.checks, &fits, &cam, sc_from_j2000);
                }
            }
            Err(e) => o.notes.push(format!("TAGCAMS: the OriginalLabel does not parse ({e}); its checks are skipped")),
        }
    }
    Ok(())
}

/// A BodyRotation polynomial keyword (`PoleRa = (a0, a1, a2)`: deg, per century or per day),
/// missing terms 0.
fn polynomial(table: &Section, key: &str) -> Option<[f64; 3]> {
    let v = table.f64s(key).ok()?;
    (!v.is_empty() && v.len() <= 3).then(|| [0, 1, 2].map(|i| v.get(i).copied().unwrap_or(0.0)))
}

fn same_value(label: &odl::Value, kernel: &[KernelValue]) -> bool {
    let items: Vec<&odl::Value> = match label.as_seq() {
        Some(s) => s.iter().collect(),
        None => vec![label],
    };
    items.len() == kernel.len()
        && items.iter().zip(kernel).all(|(a, b)| match b {
            KernelValue::Number(n) => a.as_f64().is_some_and(|x| (x - n).abs() <= 1e-12 * n.abs().max(1.0)),
            KernelValue::Text(t) | KernelValue::Date(t) => a.as_str().is_some_and(|s| s.eq_ignore_ascii_case(t)),
        })
}

/// The original FITS header's WCS (for the raw frame, rows bottom-up) and its quaternions
/// against the tables.
fn original_header_checks(c: &mut Vec<Check>, fits: &Section, cam: &DMat3, sc_from_j2000: &DMat3) {
    let n = |k: &str| fits.f64(k).ok();
    if let (Some(ra), Some(dec), Some(p1), Some(p2), Some(c11), Some(c12), Some(c21), Some(c22), Some(w), Some(h)) = (
        n("CRVAL1"),
        n("CRVAL2"),
        n("CRPIX1"),
        n("CRPIX2"),
        n("CD1_1"),
        n("CD1_2"),
        n("CD2_1"),
        n("CD2_2"),
        n("NAXIS1"),
        n("NAXIS2"),
    ) && let Ok((wcs, _, _)) =
        camera_from_wcs(fits.source, [ra, dec], [p1, p2], [[c11, c12], [c21, c22]], [w as u32, h as u32])
    {
        c.push(Check::new(
            "the original FITS WCS vs the tables' attitude",
            0.0,
            rotation_between_deg(&wcs, cam),
            "deg",
            0.001,
            "the SPOC's WCS of the raw frame (rows bottom-up, det CD < 0): the same display as the turned-over lines",
        ));
    }
    let q = |p: &str| -> Option<DMat3> {
        Some(DMat3::from_quat(
            DQuat::from_xyzw(n(&format!("{p}X"))?, n(&format!("{p}Y"))?, n(&format!("{p}Z"))?, n(&format!("{p}A"))?)
                .normalize(),
        ))
    };
    // INST_Q and SC_Q take instrument and spacecraft vectors into J2000.
    if let Some(j2000_from_inst) = q("INST_Q") {
        c.push(Check::new(
            "INST_QA..QZ (original header) vs the tables",
            0.0,
            rotation_between_deg(&j2000_from_inst.transpose(), cam),
            "deg",
            0.001,
            "",
        ));
    }
    if let Some(j2000_from_sc) = q("SC_Q") {
        c.push(Check::new(
            "SC_QA..QZ (original header) vs InstrumentPointing",
            0.0,
            rotation_between_deg(&j2000_from_sc.transpose(), sc_from_j2000),
            "deg",
            0.001,
            "",
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stored_camera_sees_what_the_detector_camera_sees_with_the_lines_turned_over() {
        // ISIS's model on the detector, in the cube's line order: (u, v) from distort(x, -y).
        let d = DetectorCamera {
            fx: 3471.0,
            fy: 3471.1,
            cx: 1268.083,
            cy: 949.747,
            distortion: [-0.53766, 0.37526, 2.3432e-4, 9.0875e-4, -0.18368],
            nominal_focal_px: 3472.7,
        };
        let alpha = AlphaCube {
            alpha_samples: 2592.0,
            alpha_lines: 1944.0,
            starting_sample: 0.5,
            starting_line: 0.5,
            ending_sample: 2592.5,
            ending_line: 1944.5,
            beta_samples: 259.0,
            beta_lines: 194.0,
        };
        let k = stored_camera(&d, Some(&alpha), 259, 194);
        let iso =
            Intrinsics { width: 2592, height: 1944, fx: d.fx, fy: d.fy, cx: d.cx, cy: d.cy, distortion: d.distortion };
        let (scale, off) = alpha.detector_from_stored();
        for p in [DVec3::new(0.1, -0.2, 1.0), DVec3::new(-0.3, 0.25, 1.0), DVec3::Z] {
            let (u_det, v_det) = iso.project(DVec3::new(p.x, -p.y, p.z)).unwrap();
            let (u_b, v_b) = ((u_det - off[0]) / scale[0], (v_det - off[1]) / scale[1]);
            let (u, v) = k.project(p).unwrap();
            assert!(
                (u - u_b).abs() < 1e-9 && (v - (193.0 - v_b)).abs() < 1e-9,
                "{p}: ({u}, {v}) vs ({u_b}, {})",
                193.0 - v_b
            );
        }
        // The turned-over image: row 0 is the last stored line.
        let img = RealImage { width: 2, height: 3, data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0], unit: "DN".into() };
        assert_eq!(rows_turned_over(img).data, [5.0, 6.0, 3.0, 4.0, 1.0, 2.0]);
    }

    #[test]
    fn label_values_against_kernel_values() {
        let seq = odl::Value::Sequence(vec![odl::Value::Real(0.0), odl::Value::Real(0.0022)]);
        assert!(same_value(&seq, &[KernelValue::Number(0.0), KernelValue::Number(0.00220)]));
        assert!(!same_value(&seq, &[KernelValue::Number(0.0)]));
        assert!(same_value(&odl::Value::Literal("OPENCV".into()), &[KernelValue::Text("OpenCV".into())]));
    }
}
