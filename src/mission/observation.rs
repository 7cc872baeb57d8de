//! What one mission product says about its frame, in one shape whatever the format: the
//! camera, its attitude, where the target and the Sun are, when, and the product's own
//! redundant values to check the geometry against.
//!
//! Frames: vectors and attitudes are in the product's frame [`Frame`]: J2000 (EME2000, as
//! SPICE's `J2000`) or the target's body-fixed frame. Camera axes are OpenCV's (x right, y
//! down, z boresight) for the image in display order (row 0 at the top; FITS and PDS rows
//! that run bottom-up are turned over when the image is read), so `cam_from_frame` and the
//! exported image agree pixel for pixel.

use glam::{DMat3, DVec3};

use crate::camera::Intrinsics;
use crate::error::{Error, Result};

use super::rotation::{from_rows, radec_unit};

/// The instrument a product comes from: its sensor preset and display conventions.
#[derive(Debug, Clone, PartialEq)]
pub enum Instrument {
    RosettaNavcam,
    RosettaOsirisNac,
    NearMsi,
    OrexMapcam,
    Other(String),
}

impl Instrument {
    /// The `sensor.preset` with this instrument's optics and detector, if there is one.
    pub fn sensor_preset(&self) -> Option<&'static str> {
        match self {
            Instrument::RosettaNavcam => Some("rosetta-navcam"),
            Instrument::NearMsi => Some("near-msi"),
            Instrument::OrexMapcam => Some("osirisrex-mapcam"),
            Instrument::RosettaOsirisNac | Instrument::Other(_) => None,
        }
    }

    pub fn name(&self) -> String {
        match self {
            Instrument::RosettaNavcam => "Rosetta NavCam".into(),
            Instrument::RosettaOsirisNac => "Rosetta OSIRIS NAC".into(),
            Instrument::NearMsi => "NEAR MSI".into(),
            Instrument::OrexMapcam => "OSIRIS-REx MapCam".into(),
            Instrument::Other(s) => s.clone(),
        }
    }
}

/// The frame a product's vectors are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    J2000,
    Body,
}

/// The camera of a product: [`Intrinsics`] (px, OpenCV) for the image in display order.
pub type Camera = Intrinsics;

/// The same optics binned `n x n` (whole bins only, as [`RealImage::binned`]; pixel edges
/// scale, so the principal point moves with them).
pub fn binned(k: &Camera, n: u32) -> Camera {
    let s = 1.0 / n as f64;
    Intrinsics {
        width: k.width / n,
        height: k.height / n,
        fx: k.fx * s,
        fy: k.fy * s,
        cx: (k.cx + 0.5) * s - 0.5,
        cy: (k.cy + 0.5) * s - 0.5,
        distortion: k.distortion,
    }
}

/// One of a product's own redundant values against the same quantity computed from the
/// geometry the importer uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub name: String,
    /// The value the product states.
    pub stated: f64,
    pub computed: f64,
    /// `deg` or `km`.
    pub unit: &'static str,
    /// The agreement expected: the stated value's rounding, or what the quantity allows.
    pub tolerance: f64,
    /// Why the tolerance is what it is, when it is not the stated value's last digit.
    pub note: String,
}

impl Check {
    pub fn new(name: &str, stated: f64, computed: f64, unit: &'static str, tolerance: f64, note: &str) -> Check {
        Check { name: name.into(), stated, computed, unit, tolerance, note: note.into() }
    }

    /// Difference, computed minus stated (angles wrapped to (-180, 180]).
    pub fn difference(&self) -> f64 {
        let d = self.computed - self.stated;
        if self.unit == "deg" { (d + 180.0).rem_euclid(360.0) - 180.0 } else { d }
    }

    pub fn passes(&self) -> bool {
        self.difference().abs() <= self.tolerance
    }
}

/// The pixels of a real frame in display order (row 0 at the top), physical values (DN,
/// radiance or I/F as `unit` says), NaN where the product has no value.
#[derive(Debug, Clone, PartialEq)]
pub struct RealImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f64>,
    pub unit: String,
}

impl RealImage {
    /// Mean over whole `n x n` bins (a bin with a NaN is NaN).
    pub fn binned(&self, n: usize) -> RealImage {
        let (w, h) = (self.width / n, self.height / n);
        let mut data = vec![0.0; w * h];
        for j in 0..h {
            for i in 0..w {
                let mut s = 0.0;
                for y in 0..n {
                    for x in 0..n {
                        s += self.data[(j * n + y) * self.width + i * n + x];
                    }
                }
                data[j * w + i] = s / (n * n) as f64;
            }
        }
        RealImage { width: w, height: h, data, unit: self.unit.clone() }
    }
}

/// Everything the importer takes from one product (or from a label and its data together).
#[derive(Debug, Clone)]
pub struct Observation {
    /// The files it came from.
    pub sources: Vec<String>,
    pub instrument: Instrument,
    /// The target's name as the product writes it.
    pub target: Option<String>,
    /// Mid-exposure, ISO-8601 UTC as the product writes it (a `Z` is not added).
    pub time_utc: Option<String>,
    /// Mid-exposure, s past J2000 TDB.
    pub et_s: Option<f64>,
    pub exposure_s: Option<f64>,
    pub frame: Frame,
    /// Spacecraft to target centre, `frame`, km.
    pub sc_to_target_km: Option<DVec3>,
    /// Spacecraft to Sun centre, `frame`, km.
    pub sc_to_sun_km: Option<DVec3>,
    /// Rows: the OpenCV camera axes written in `frame` (v_cam = cam_from_frame v_frame).
    pub cam_from_frame: Option<DMat3>,
    pub camera: Option<Camera>,
    /// Sub-spacecraft point, planetocentric latitude and east longitude, deg.
    pub ssp_deg: Option<(f64, f64)>,
    /// Whether `ssp_deg` is in the frame of the rotation presets (and shape models); false: it
    /// is only checked against the model (OSIRIS labels use an older IAU_67P frame).
    pub ssp_in_model_frame: bool,
    /// The body attitude the products themselves imply (a SUMFILE's camera axes with the
    /// image header's J2000 attitude), if known.
    pub body_from_j2000: Option<DMat3>,
    /// Spacecraft to target direction, J2000, where the product gives it without a range.
    pub target_dir_j2000: Option<DVec3>,
    pub checks: Vec<Check>,
    pub image: Option<RealImage>,
    /// Facts about the geometry worth carrying into the output (conventions assumed).
    pub notes: Vec<String>,
}

impl Observation {
    pub fn new(source: &str, instrument: Instrument, frame: Frame) -> Observation {
        Observation {
            sources: vec![source.to_string()],
            instrument,
            target: None,
            time_utc: None,
            et_s: None,
            exposure_s: None,
            frame,
            sc_to_target_km: None,
            sc_to_sun_km: None,
            cam_from_frame: None,
            camera: None,
            ssp_deg: None,
            ssp_in_model_frame: true,
            body_from_j2000: None,
            target_dir_j2000: None,
            checks: Vec::new(),
            image: None,
            notes: Vec::new(),
        }
    }
}

/// The camera of a FITS TAN (gnomonic) WCS, for the image in display order.
///
/// A pixel (p1, p2) (1-based, p2 counted in file order, first row at the bottom) looks along
/// `B + xi E + eta N` with (xi, eta) = CD (p - CRPIX) (deg, turned to rad), B the CRVAL
/// direction and E, N the unit east and north vectors there: the tangent plane of the TAN
/// projection at unit distance (LONPOLE 180, the zenithal default). In display order u = p1 - 1
/// and v = NAXIS2 - p2, so x_cam is along +d/dp1 and y_cam along -d/dp2. A right-handed
/// camera needs det CD < 0 in that order; a WCS with det CD > 0 is a mirror of what a camera
/// sees in display order and is refused (it would mean rows stored top-down).
///
/// Returns `cam_from_j2000`, the camera (principal point at CRPIX) and the skew of the CD
/// columns (deg from perpendicular).
pub fn camera_from_wcs(
    source: &str,
    crval_deg: [f64; 2],
    crpix: [f64; 2],
    cd_deg: [[f64; 2]; 2],
    size: [u32; 2],
) -> Result<(DMat3, Camera, f64)> {
    let b = radec_unit(crval_deg[0], crval_deg[1]);
    let (ra, dec) = (crval_deg[0].to_radians(), crval_deg[1].to_radians());
    let e = DVec3::new(-ra.sin(), ra.cos(), 0.0);
    let n = DVec3::new(-dec.sin() * ra.cos(), -dec.sin() * ra.sin(), dec.cos());
    let deg = std::f64::consts::PI / 180.0;
    let d_p1 = (e * cd_deg[0][0] + n * cd_deg[1][0]) * deg;
    let d_p2 = (e * cd_deg[0][1] + n * cd_deg[1][1]) * deg;
    let det = cd_deg[0][0] * cd_deg[1][1] - cd_deg[0][1] * cd_deg[1][0];
    if det.is_nan() || det >= 0.0 {
        return Err(Error::input_at(
            source,
            "keyword CD1_1..CD2_2",
            format!(
                "det CD = {det:e} >= 0: in display order (first row at the bottom) that is a mirrored sky, which no camera sees"
            ),
        ));
    }
    let (sx, sy) = (d_p1.length(), d_p2.length());
    let x = d_p1 / sx;
    let y = -d_p2 / sy;
    let skew = 90.0 - x.dot(y).clamp(-1.0, 1.0).acos().to_degrees();
    // Orthonormalise the small skew away symmetrically.
    let z = b;
    let x = (x - z * z.dot(x)).normalize();
    let y = z.cross(x);
    let cam = Intrinsics {
        width: size[0],
        height: size[1],
        fx: 1.0 / sx,
        fy: 1.0 / sy,
        cx: crpix[0] - 1.0,
        cy: size[1] as f64 - crpix[1],
        distortion: [0.0; 5],
    };
    Ok((from_rows(x, y, z), cam, skew))
}

/// The camera attitude of a boresight (RA, Dec) and celestial north clock angle: the angle,
/// clockwise in the displayed image, from the image's up direction to celestial north
/// (PDS `CELESTIAL_NORTH_CLOCK_ANGLE`). Returns `cam_from_j2000`.
pub fn camera_from_clock_angle(ra_deg: f64, dec_deg: f64, clock_deg: f64) -> DMat3 {
    let z = radec_unit(ra_deg, dec_deg);
    let north = (DVec3::Z - z * z.z).normalize();
    // z x north is west; a camera sees east to the left of north.
    let west = z.cross(north);
    // North sits at (sin C, -cos C) in (x right, y down) image axes, west at (cos C, sin C).
    let (s, c) = clock_deg.to_radians().sin_cos();
    let x = north * s + west * c;
    let y = -north * c + west * s;
    from_rows(x, y, z)
}

/// Angle between two directions, deg.
pub fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Rotation angle of `a^T b`, deg: how far two attitudes are apart.
pub fn rotation_between_deg(a: &DMat3, b: &DMat3) -> f64 {
    let m = a.transpose() * *b;
    let tr = m.x_axis.x + m.y_axis.y + m.z_axis.z;
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wcs_camera_sends_each_pixel_where_the_wcs_says() {
        // The NavCam header's WCS.
        let cd = [[0.002581354017628267, -0.00414469170697057], [-0.00414469170697057, -0.00258135401762826]];
        let (r, cam, skew) = camera_from_wcs("t", [15.28692, 34.790662], [512.5, 512.5], cd, [1024, 1024]).unwrap();
        assert!(skew.abs() < 1e-6);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        // Pixel p = (100, 900) (1-based, file rows): its TAN direction from the WCS ...
        let (p1, p2) = (100.0, 900.0);
        let xi = (cd[0][0] * (p1 - 512.5) + cd[0][1] * (p2 - 512.5)).to_radians();
        let eta = (cd[1][0] * (p1 - 512.5) + cd[1][1] * (p2 - 512.5)).to_radians();
        let (ra, dec) = (15.28692f64.to_radians(), 34.790662f64.to_radians());
        let e = DVec3::new(-ra.sin(), ra.cos(), 0.0);
        let n = DVec3::new(-dec.sin() * ra.cos(), -dec.sin() * ra.sin(), dec.cos());
        let d = radec_unit(15.28692, 34.790662) + e * xi + n * eta;
        // ... projects through the camera onto (u, v) = (p1 - 1, NAXIS2 - p2).
        let c = r * d;
        let (u, v) = (cam.fx * c.x / c.z + cam.cx, cam.fy * c.y / c.z + cam.cy);
        assert!((u - 99.0).abs() < 1e-6 && (v - 124.0).abs() < 1e-6, "{u} {v}");
        // 0.0048828 deg/px: f = 11734 px (152.5 mm / 13 um = 11731).
        assert!((cam.fx - 11734.0).abs() < 1.0 && (cam.fx - cam.fy).abs() < 1e-6, "{}", cam.fx);
        // A mirrored WCS is refused.
        let flipped = [[cd[0][0], -cd[0][1]], [cd[1][0], -cd[1][1]]];
        let e = camera_from_wcs("m.fit", [15.0, 34.0], [512.5, 512.5], flipped, [1024, 1024]).unwrap_err();
        assert!(e.is_input() && e.to_string().contains("mirror"), "{e}");
    }

    #[test]
    fn clock_angle_puts_north_clockwise_from_up() {
        let r = camera_from_clock_angle(40.0, -20.0, 90.0);
        // Clock angle 90: north points right (+x), so x_cam is the north direction.
        let z = radec_unit(40.0, -20.0);
        let north = (DVec3::Z - z * z.z).normalize();
        assert!((r.row(0) - north).length() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        // Clock angle 0: north is up, i.e. -y.
        let r0 = camera_from_clock_angle(40.0, -20.0, 0.0);
        assert!((r0.row(1) + north).length() < 1e-12);
        // The same sky, a mirror-free camera: east (north x z) lies left when north is up.
        assert!(r0.row(0).dot(north.cross(z)) < -0.999);
    }
}
