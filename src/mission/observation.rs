//! What one mission product says about its frame, in one shape whatever the format or the
//! instrument: the camera, its attitude, where the target and the Sun are, when, the pixels,
//! and the product's own redundant values ([`Check`]) to check the geometry against. Every
//! [`Instrument`](super::instruments::Instrument) reads its product into an [`Observation`].
//!
//! Frames: vectors and attitudes are in the product's frame [`Frame`]: J2000 (EME2000, as
//! SPICE's `J2000`) or the target's body-fixed frame. Camera axes are OpenCV's (x right, y
//! down, z boresight) for the image in display order (row 0 at the top; FITS and PDS rows
//! that run bottom-up are turned over when the image is read), so `cam_from_frame` and the
//! exported image agree pixel for pixel.

use glam::{DMat3, DVec3};

use crate::camera::Intrinsics;

/// Which camera took a product's image: its sensor preset and its name in the outputs (not
/// the reader: that is an [`Instrument`](super::instruments::Instrument)).
#[derive(Debug, Clone, PartialEq)]
pub enum InstrumentId {
    RosettaNavcam,
    RosettaOsirisNac,
    NearMsi,
    OrexMapcam,
    OrexPolycam,
    OrexSamcam,
    Other(String),
}

impl InstrumentId {
    /// The `sensor.preset` with this instrument's optics and detector, if there is one.
    pub fn sensor_preset(&self) -> Option<&'static str> {
        match self {
            InstrumentId::RosettaNavcam => Some("rosetta-navcam"),
            InstrumentId::NearMsi => Some("near-msi"),
            InstrumentId::OrexMapcam => Some("osirisrex-mapcam"),
            InstrumentId::RosettaOsirisNac
            | InstrumentId::OrexPolycam
            | InstrumentId::OrexSamcam
            | InstrumentId::Other(_) => None,
        }
    }

    pub fn name(&self) -> String {
        match self {
            InstrumentId::RosettaNavcam => "Rosetta NavCam".into(),
            InstrumentId::RosettaOsirisNac => "Rosetta OSIRIS NAC".into(),
            InstrumentId::NearMsi => "NEAR MSI".into(),
            InstrumentId::OrexMapcam => "OSIRIS-REx MapCam".into(),
            InstrumentId::OrexPolycam => "OSIRIS-REx PolyCam".into(),
            InstrumentId::OrexSamcam => "OSIRIS-REx SamCam".into(),
            InstrumentId::Other(s) => s.clone(),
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
    PixelGrid::Binned { n }.camera(k, k.width / n, k.height / n)
}

/// How the pixel grid a product stores relates to its detector's (px, display order): the
/// camera of the stored grid is the detector's camera through [`PixelGrid::camera`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PixelGrid {
    /// The detector's own pixels.
    Native,
    /// A window of the detector whose first pixel is detector pixel (x0, y0).
    Window { x0: f64, y0: f64 },
    /// Whole `n x n` bins of the detector.
    Binned { n: u32 },
    /// Resampled: stored px per detector px along (samples, lines), e.g. NEAR MSI's
    /// square-pixel products (537 x 412 from the 537 x 244 detector).
    Resampled { scale: [f64; 2] },
}

impl PixelGrid {
    /// The camera of a `width x height` stored grid from the detector's camera `detector`
    /// (pixel edges scale, so the principal point moves with them).
    pub fn camera(&self, detector: &Camera, width: u32, height: u32) -> Camera {
        let (sx, sy, x0, y0) = match *self {
            PixelGrid::Native => (1.0, 1.0, 0.0, 0.0),
            PixelGrid::Window { x0, y0 } => (1.0, 1.0, x0, y0),
            PixelGrid::Binned { n } => (1.0 / n as f64, 1.0 / n as f64, 0.0, 0.0),
            PixelGrid::Resampled { scale } => (scale[0], scale[1], 0.0, 0.0),
        };
        Intrinsics {
            width,
            height,
            fx: detector.fx * sx,
            fy: detector.fy * sy,
            cx: (detector.cx - x0 + 0.5) * sx - 0.5,
            cy: (detector.cy - y0 + 0.5) * sy - 0.5,
            distortion: detector.distortion,
        }
    }

    /// The grid in words, for the record.
    pub fn describe(&self) -> String {
        match *self {
            PixelGrid::Native => "the detector's own pixels".into(),
            PixelGrid::Window { x0, y0 } => format!("a window of the detector from detector pixel ({x0}, {y0})"),
            PixelGrid::Binned { n } => format!("{n} x {n} bins of the detector"),
            PixelGrid::Resampled { scale } => format!(
                "resampled from the detector: {} x {} stored px per detector px (samples x lines)",
                scale[0], scale[1]
            ),
        }
    }
}

/// The grid of a product's pixels: its size, the detector's, and how they relate.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredGrid {
    pub kind: PixelGrid,
    /// The detector, px (samples, lines).
    pub detector: [u32; 2],
    /// The keywords that tell it.
    pub evidence: String,
}

/// What a [`SurfaceCheck`] compares, at a point of the surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurfaceQuantity {
    /// Sun - point - spacecraft, deg.
    Phase,
    /// Sun from the surface normal, deg.
    Incidence,
    /// Spacecraft from the surface normal, deg.
    Emission,
    /// Spacecraft to the point, km.
    SlantDistance,
    /// Planetocentric latitude of the point, deg.
    Latitude,
    /// West longitude of the point (360 - east), deg: NEAR's `CENTER_LONGITUDE`.
    WestLongitude,
}

impl SurfaceQuantity {
    pub fn name(&self) -> &'static str {
        match self {
            SurfaceQuantity::Phase => "phase",
            SurfaceQuantity::Incidence => "incidence",
            SurfaceQuantity::Emission => "emission",
            SurfaceQuantity::SlantDistance => "slant distance",
            SurfaceQuantity::Latitude => "latitude",
            SurfaceQuantity::WestLongitude => "west longitude",
        }
    }

    pub fn unit(&self) -> &'static str {
        if *self == SurfaceQuantity::SlantDistance { "km" } else { "deg" }
    }
}

/// A redundant value a product states at the boresight's intersection with the surface (as
/// its own definition says): computed by the importer once the body-frame geometry is known,
/// through the shape model given with `--model`; without one, only what the body centre
/// approximates (the phase) is checked there, and said so.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceCheck {
    pub quantity: SurfaceQuantity,
    /// The product's keyword.
    pub keyword: &'static str,
    pub stated: f64,
    /// The agreement expected through the shape model, and why.
    pub tolerance: f64,
    pub note: &'static str,
    /// The tolerance at the body centre (no model), and why; None: not checked without a model.
    pub centre: Option<(f64, &'static str)>,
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
    pub instrument: InstrumentId,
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
    /// Redundant values stated at the boresight's surface point, checked by the importer.
    pub surface_checks: Vec<SurfaceCheck>,
    /// The stored pixel grid against the detector's, where the instrument knows it.
    pub grid: Option<StoredGrid>,
    pub image: Option<RealImage>,
    /// Facts about the geometry worth carrying into the output (conventions assumed).
    pub notes: Vec<String>,
}

impl Observation {
    pub fn new(source: &str, instrument: InstrumentId, frame: Frame) -> Observation {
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
            surface_checks: Vec::new(),
            grid: None,
            image: None,
            notes: Vec::new(),
        }
    }
}
