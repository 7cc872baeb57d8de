//! The detector: radiance -> photo-electrons -> noise -> digital numbers, as a navigation
//! camera's CCD or CMOS does it.
//!
//! # The signal chain of one pixel, in this order
//!
//! 1. Photo-electrons (mean): `S = L * k * t * g`, with `L` the pixel's mean radiance after
//!    the optics (W m^-2 sr^-1, band-integrated over the solar spectrum: the renderer's scale
//!    is 1361 W/m^2 at 1 au), `t` the exposure time (s), `g` the pixel's relative response
//!    (PRNU; 1 without it, 0 for a dead pixel) and
//!
//!    ```text
//!    k = A * Omega_px * tau * QE * lambda_eff / (h c)      [e- per (W m^-2 sr^-1) per s]
//!    A        = pi (D / 2)^2     aperture area, m^2; D = aperture_mm, or focal length / f_number
//!    Omega_px = (pitch / f)^2    solid angle of one pixel, sr (pixel pitch and focal length)
//!    tau      = transmission     of the optics (and filter), 0..1
//!    QE       = quantum_efficiency, electrons per photon, 0..1
//!    lambda_eff / (h c)          photons per joule at the effective wavelength (650 nm: 3.272e18)
//!    ```
//!
//!    `A * Omega_px` is the etendue of one pixel, so `L * A * Omega_px` is the power (W) it
//!    collects. The renderer's radiance holds the power of the whole solar spectrum, so a band
//!    that passes only part of it (a filter, or the silicon's own cut-off near 1 um) belongs in
//!    `tau * QE`: their product is "electrons per photon of the full solar spectrum".
//! 2. Dark signal (mean): `D = d * t`, with `d` the pixel's dark current (e-/s): the sensor's
//!    mean plus its DSNU offset plus, for a hot pixel, the hot-pixel current.
//! 3. Shot noise: `N ~ Poisson(S + D)` electrons.
//! 4. Full well: a CCD pixel holds `full_well_e`; the charge above it blooms up and down the
//!    column into the neighbours (and is conserved until the whole column is full). A CMOS
//!    pixel clips at the full well (its own anti-blooming drain).
//! 5. Read noise: `N + Normal(0, read_noise_e)`.
//! 6. Digitisation: `DN = clip(round(bias_dn + N / gain_e_per_dn), 0, 2^bits - 1)`, rounding
//!    half up.
//!
//! # Inverting it
//!
//! Below saturation the mean is `DN = bias + (L k t + d t) / gain`, so
//! `L = ((DN - bias) * gain - d t) / (k t)` ([`Detector::radiance_from_dn`]; `k` is
//! [`Detector::electrons_per_radiance_second`]) and `I/F = pi L / F` with `F` the solar
//! irradiance at the body. Worked example: the `rosetta-navcam` preset has `A = 3.8485e-3 m^2`,
//! `Omega_px = 7.2669e-9 sr`, `tau = 1/580`, `QE = 0.25` and 650 nm, so `k = 39 444 e-` per
//! W m^-2 sr^-1 per second: 1 W m^-2 sr^-1 for 1 s gives 39 444 e-, i.e. 100 + 39 444 / 25 =
//! 1677.8 -> 1678 DN.
//!
//! # The `ideal` model
//!
//! The default keeps the renderer's original mapping: a unit detector (1 e- per
//! W m^-2 sr^-1 per second, 1 e-/DN, no bias, dark current, full well or noise), so that
//! `DN = round(clip(L * t, 0, 2^bits - 1))`. Exposing it for `t = (2^bits - 1) / L_fs`
//! ([`Detector::exposure_for_full_scale`]) gives `round(clip(L / L_fs, 0, 1) (2^bits - 1))`,
//! the full-scale-radiance mapping of `sensor::Exposure` (the two agree to f64 rounding: a DN
//! can differ only where `L / L_fs (2^bits - 1)` lies within 1e-15 of a half).
//!
//! # Randomness
//!
//! Every random number is a pure function of its inputs, never of the call order or of
//! threads: temporal noise (shot, read) of (scenario seed, frame id, pixel column and row), the
//! fixed pattern (PRNU, DSNU, hot and dead pixels) of (`camera_seed`, column, row), so a camera
//! has the same blemishes in every frame and in any window. Generator: SplitMix64 (Steele, Lea
//! and Flood 2014) seeded per pixel by its finaliser. Poisson: exact everywhere, by inversion
//! (sequential search) below a mean of 10 and by Hörmann's transformed rejection with squeeze
//! (PTRS, Hörmann 1993, "The transformed rejection method for generating Poisson random
//! variables") from 10 up. Gaussian: inversion of the normal distribution function (Acklam's
//! rational approximation, relative error < 1.2e-9).
//!
//! `noise = false` turns every random effect off (shot, read, PRNU, DSNU, hot, dead): the image
//! is then a deterministic function of the scene (truth-exact), with the mean dark current,
//! bias, full well, blooming and quantisation still applied. Not modelled: frame-transfer
//! smear, non-linearity, cosmic rays, stray light, vignetting (the radiance is after the
//! optics).

mod noise;

use serde::{Deserialize, Serialize};

use crate::hash::mix64;
use noise::{normal, pixel_rng, poisson};

/// Planck constant, J s (exact, SI 2019).
const H_PLANCK: f64 = 6.626_070_15e-34;
/// Speed of light, m/s (exact).
const C_LIGHT: f64 = 299_792_458.0;

const MODELS: &[&str] = &["ideal", "ccd", "cmos"];

/// The sensor: the scenario's `[sensor]` table. Every key is range-checked whatever the model;
/// `ideal` uses only `bit_depth`. The defaults of the `ccd`/`cmos` keys describe a generic
/// 12-bit navigation CCD (they are assumptions, not from a mission document): with the default
/// `bit_depth = 8` its DN range ends at (255 - 20) * 16 = 3760 e-, so set `bit_depth = 12` or
/// use a preset. A `preset` is not applied here: the scenario layers put
/// [`DetectorConfig::preset_table`] under the user's own keys before deserializing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// `"ideal"` (default: linear full-scale-radiance mapping, no noise) | `"ccd"` | `"cmos"`
    /// (as `ccd` without blooming).
    pub model: String,
    /// `""` (none, default) | `"rosetta-navcam"` | `"hayabusa2-onc-t"` | `"osirisrex-mapcam"` |
    /// `"near-msi"`.
    pub preset: String,
    /// 8 (default), 12 or 16 bits; 12 is stored in a 16-bit PNG, unscaled.
    pub bit_depth: u8,
    /// Exposure time, s, when neither the trajectory nor automatic exposure gives one;
    /// default 0.1.
    pub exposure_s: f64,
    /// Entrance pupil diameter, mm; 0 (default): focal length / `f_number`.
    pub aperture_mm: f64,
    /// Focal ratio, used when `aperture_mm` is 0; default 4.
    pub f_number: f64,
    /// Optics (and filter) transmission, (0, 1]; default 0.8.
    pub transmission: f64,
    /// Electrons per photon over the band, (0, 1]; default 0.5. See the module doc: the share
    /// of the solar spectrum the band passes belongs in `transmission * quantum_efficiency`.
    pub quantum_efficiency: f64,
    /// Effective wavelength turning band power into photons, nm; default 650.
    pub wavelength_nm: f64,
    /// Conversion gain, e-/DN, > 0; default 16.
    pub gain_e_per_dn: f64,
    /// Read noise, e- rms (Gaussian); default 20.
    pub read_noise_e: f64,
    /// Offset added before digitisation, DN, in [0, 2^bits - 1]; default 20 (enough that the
    /// read noise of a dark pixel is not clipped at 0).
    pub bias_dn: f64,
    /// Mean dark current, e-/s per pixel; default 10.
    pub dark_current_e_per_s: f64,
    /// Charge a pixel holds, e-; default 60 000.
    pub full_well_e: f64,
    /// Photo-response non-uniformity: relative sigma of the per-pixel gain; default 0.01.
    pub prnu: f64,
    /// Dark-signal non-uniformity: sigma of the per-pixel dark current, e-/s; default 1.
    pub dsnu_e_per_s: f64,
    /// Share of pixels that are hot, [0, 1]; default 1e-4.
    pub hot_pixel_fraction: f64,
    /// Extra dark current of a hot pixel, e-/s; default 2000.
    pub hot_pixel_e_per_s: f64,
    /// Share of pixels with no response (neither signal nor dark current: they read the bias),
    /// [0, 1]; default 1e-5.
    pub dead_pixel_fraction: f64,
    /// `false`: no random effect at all (shot, read, PRNU, DSNU, hot, dead); default true.
    pub noise: bool,
    /// Seeds the fixed pattern (PRNU, DSNU, hot and dead pixels): one camera, one pattern, in
    /// every frame; default 0 (TOML holds integers up to 2^63 - 1).
    pub camera_seed: u64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            model: "ideal".into(),
            preset: String::new(),
            bit_depth: 8,
            exposure_s: 0.1,
            aperture_mm: 0.0,
            f_number: 4.0,
            transmission: 0.8,
            quantum_efficiency: 0.5,
            wavelength_nm: 650.0,
            gain_e_per_dn: 16.0,
            read_noise_e: 20.0,
            bias_dn: 20.0,
            dark_current_e_per_s: 10.0,
            full_well_e: 60_000.0,
            prnu: 0.01,
            dsnu_e_per_s: 1.0,
            hot_pixel_fraction: 1e-4,
            hot_pixel_e_per_s: 2000.0,
            dead_pixel_fraction: 1e-5,
            noise: true,
            camera_seed: 0,
        }
    }
}

/// Rosetta NavCam (CAM1), attenuated mode. From REFERENCE.md and the NSSDC/PDS instrument
/// descriptions: CCD 1024 x 1024, 13 um pixels, f 152.5 mm, 70 mm aperture, transmission
/// reduced by the 30 mm stop and the attenuation coating together by a factor of 580
/// (`transmission = 1/580`, the unattenuated optics counted as 1), 12-bit ADC.
///
/// Suggested optics: `optics.psf_sigma_px = 0.37`. A focused NavCam puts 65-70 % of a point
/// source centred on a pixel into that pixel; a Gaussian of sigma s puts erf(0.5 / (s
/// sqrt 2))^2 there: 67.8 % at 0.37 px (65.9 % at 0.38, 70 % at 0.358, 65 % at 0.385).
///
/// Assumed, not from a mission document: `quantum_efficiency` 0.25 (a front-illuminated CCD's
/// ~0.4 over ~400-1000 nm, times the ~60 % of the solar power in that band), 650 nm,
/// gain 25 e-/DN and full well 100 ke- (so the full well just fills the 12-bit range above
/// the bias), read noise 30 e- (1.25 MHz readout), bias 100 DN, dark current 10 e-/s, PRNU 1 %,
/// DSNU 2 e-/s, hot pixels 1e-4 at 2000 e-/s, dead pixels 1e-5.
const PRESET_ROSETTA_NAVCAM: &str = r#"
[sensor]
model = "ccd"
bit_depth = 12
aperture_mm = 70.0
f_number = 0.0
transmission = 0.0017241379310344827
quantum_efficiency = 0.25
wavelength_nm = 650.0
gain_e_per_dn = 25.0
read_noise_e = 30.0
bias_dn = 100.0
dark_current_e_per_s = 10.0
full_well_e = 100000.0
prnu = 0.01
dsnu_e_per_s = 2.0
hot_pixel_fraction = 1e-4
hot_pixel_e_per_s = 2000.0
dead_pixel_fraction = 1e-5

[camera]
width = 1024
height = 1024
focal_length_mm = 152.5
pixel_pitch_um = 13.0

[optics]
psf_sigma_px = 0.37
"#;

/// Hayabusa2 ONC-T through its v filter (549 nm). From REFERENCE.md (NAIF hyb2_onc_v00.ti):
/// CCD 1024 x 1024, 13 um pixels, f 121.1 mm, f/8; 12-bit as far as known (the archive's raw
/// images are 16-bit integers).
///
/// From the ONC team's calibration database (hyb2_onc_c_elec_20190131.db and
/// hyb2_onc_c_radc_20190131.db in the PDS/SBN Hayabusa2 archive, after Suzuki et al. 2018 and
/// Tatsumi et al. 2019): gain 20.95 e-/DN; dark signal exp(0.52 + 0.10 T_CCD) DN/s, 1.75 e-/s
/// at -30 C; bias about 260-300 DN depending on the electronics' temperatures (300 taken);
/// v-band sensitivity 1175 DN/s per W m^-2 sr^-1 um^-1 before the touchdowns, solar irradiance
/// 1859.7 W m^-2 um^-1 and width 0.0279 um in the band. So the band passes 3.812 % of the
/// solar power (`transmission = 0.038123`) and the in-band optics x filter x QE product is
/// 0.15396 (`quantum_efficiency`), which makes k = 1175 * 20.95 * 1859.7 / 1361 = 33 636 e-
/// per W m^-2 sr^-1 (of the full solar spectrum) per second.
///
/// Assumed, not from a mission document: read noise 20 e- (about 1 DN), full well 100 ke-
/// (the e2v CCD47-20 datasheet's peak signal, if that is the ONC-T's CCD; the 12-bit range
/// above the bias ends first, at 79.5 ke-), PRNU 1 %, DSNU 0.5 e-/s, hot pixels 5e-4 at
/// 500 e-/s, dead pixels 1e-5. No PSF is suggested.
const PRESET_HAYABUSA2_ONC_T: &str = r#"
[sensor]
model = "ccd"
bit_depth = 12
aperture_mm = 0.0
f_number = 8.0
transmission = 0.038123
quantum_efficiency = 0.15396
wavelength_nm = 548.9
gain_e_per_dn = 20.95
read_noise_e = 20.0
bias_dn = 300.0
dark_current_e_per_s = 1.75
full_well_e = 100000.0
prnu = 0.01
dsnu_e_per_s = 0.5
hot_pixel_fraction = 5e-4
hot_pixel_e_per_s = 500.0
dead_pixel_fraction = 1e-5

[camera]
width = 1024
height = 1024
focal_length_mm = 121.1
pixel_pitch_um = 13.0
"#;

/// OSIRIS-REx MapCam (OCAMS), panchromatic. Optics from the product itself (Gaskell SUMFILE
/// M605862153F5: MMFL 125.196 mm, K-MATRIX 117.647 / 117.636 px/mm, i.e. 8.5 um pixels and
/// f 14,729 px; REFERENCE.md: 1024 x 1024, 8.5 um, f 125.2 mm, 67.7 urad/px) and Rizk et al.
/// 2018 (Space Sci. Rev. 214, 26): f/3.3, so a 37.9 mm aperture.
///
/// Assumed, not from a mission document: 16-bit storage of the 14-bit data, gain 10 e-/DN,
/// read noise 15 e-, bias 200 DN, full well 100 ke-, QE 0.3 (the solar-spectrum share of a
/// front-illuminated CCD), transmission 0.8, dark current 5 e-/s.
const PRESET_OSIRISREX_MAPCAM: &str = r#"
[sensor]
model = "ccd"
bit_depth = 16
aperture_mm = 37.9
f_number = 0.0
transmission = 0.8
quantum_efficiency = 0.3
wavelength_nm = 650.0
gain_e_per_dn = 10.0
read_noise_e = 15.0
bias_dn = 200.0
dark_current_e_per_s = 5.0
full_well_e = 100000.0

[camera]
width = 1024
height = 1024
focal_length_mm = 125.196
pixel_pitch_um = 8.5
focal_px = [14728.9, 14727.6]
"#;

/// NEAR MSI. 537 x 244 rectangular pixels, 16 um along a line and 27 um across (5:3 in
/// angle): 0.005443 x 0.009225 deg per pixel (95.0 x 161.0 urad; Murchie and Hawkins 1995,
/// APL memo on the MSI field; Hawkins et al. 1997, Space Sci. Rev. 82, 31: FOV 2.93 x 2.26
/// deg, 96 x 162 urad), so K has fx = 10,526 px and fy = 6,211 px and the frame is rendered at
/// its own 537 x 244 with non-square pixels (never resampled). f/3.4 with f = 168.4 mm (16 um
/// over 95.0 urad): a 49.5 mm aperture; the pixel's solid angle is the product of the two
/// IFOVs, so the pitch given is their geometric mean, 20.78 um. 12-bit ADC (Hawkins 1997).
///
/// Assumed: gain 30 e-/DN, read noise 100 e- (the NSSDC figure: "noise less than 150 e-"),
/// bias 50 DN, full well 120 ke-, QE 0.25, dark current 100 e-/s (a warm CCD at -30 C). The
/// transmission (0.00202, filter and optics: a narrow band passes a few per mille of the solar
/// power) is set so that the shipped filter-4 frame's peak I/F, 0.0578 at 1.52 au in 89 ms,
/// gives its raw peak, 1733 DN (header NEAR-053): other filters differ.
const PRESET_NEAR_MSI: &str = r#"
[sensor]
model = "ccd"
bit_depth = 12
aperture_mm = 49.5
f_number = 0.0
transmission = 0.00202
quantum_efficiency = 0.25
wavelength_nm = 700.0
gain_e_per_dn = 30.0
read_noise_e = 100.0
bias_dn = 50.0
dark_current_e_per_s = 100.0
full_well_e = 120000.0

[camera]
width = 537
height = 244
focal_length_mm = 168.4
pixel_pitch_um = 20.785
focal_px = [10526.5, 6210.9]
"#;

type CheckResult = Result<(), (String, String)>;

/// `Ok` if `ok`, else the error for `sensor.<key>` with "expected <what>, got <value>".
fn need(ok: bool, key: &str, what: &str, value: f64) -> CheckResult {
    if ok { Ok(()) } else { Err((format!("sensor.{key}"), format!("expected {what}, got {value}"))) }
}

impl DetectorConfig {
    pub const PRESETS: &'static [&'static str] = &["rosetta-navcam", "hayabusa2-onc-t", "osirisrex-mapcam", "near-msi"];

    /// A preset as a TOML table of the top-level sections it fills: `sensor`, `camera` (width,
    /// height, focal length, pixel pitch) and, where known, `optics` (`psf_sigma_px`). The
    /// scenario layers put it under the user's keys. `None` for an unknown name.
    pub fn preset_table(name: &str) -> Option<toml::Table> {
        let src = match name {
            "rosetta-navcam" => PRESET_ROSETTA_NAVCAM,
            "hayabusa2-onc-t" => PRESET_HAYABUSA2_ONC_T,
            "osirisrex-mapcam" => PRESET_OSIRISREX_MAPCAM,
            "near-msi" => PRESET_NEAR_MSI,
            _ => return None,
        };
        // The sources are constants of this file; a test parses every one of them.
        src.parse::<toml::Table>().ok()
    }

    /// The largest DN, 2^bits - 1.
    pub fn max_dn(&self) -> u32 {
        (1u32 << self.bit_depth.min(16)) - 1
    }

    /// Range checks of every key. Errors: `Err((dotted key, message))`, e.g.
    /// `("sensor.bit_depth", "expected 8, 12 or 16, got 11")`; unknown model or preset names
    /// list the valid ones.
    pub fn check(&self) -> Result<(), (String, String)> {
        if !MODELS.contains(&self.model.as_str()) {
            let msg = format!("unknown model `{}`; expected one of: {}", self.model, MODELS.join(", "));
            return Err(("sensor.model".into(), msg));
        }
        if !self.preset.is_empty() && !Self::PRESETS.contains(&self.preset.as_str()) {
            let msg = format!(
                "unknown preset `{}`; expected one of: {} (or \"\" for none)",
                self.preset,
                Self::PRESETS.join(", ")
            );
            return Err(("sensor.preset".into(), msg));
        }
        if ![8, 12, 16].contains(&self.bit_depth) {
            return Err(("sensor.bit_depth".into(), format!("expected 8, 12 or 16, got {}", self.bit_depth)));
        }
        let ge0 = |v: f64| v.is_finite() && v >= 0.0;
        let gt0 = |v: f64| v.is_finite() && v > 0.0;
        let share = |v: f64| (0.0..=1.0).contains(&v);
        need(ge0(self.exposure_s), "exposure_s", "an exposure time >= 0 s", self.exposure_s)?;
        need(ge0(self.aperture_mm), "aperture_mm", "an aperture >= 0 mm (0: from f_number)", self.aperture_mm)?;
        need(ge0(self.f_number), "f_number", "a focal ratio >= 0", self.f_number)?;
        if self.model != "ideal" && self.aperture_mm == 0.0 && self.f_number == 0.0 {
            return Err((
                "sensor.aperture_mm".into(),
                "a ccd or cmos sensor needs aperture_mm > 0 or f_number > 0, got both 0".into(),
            ));
        }
        let t = self.transmission;
        need(t > 0.0 && t <= 1.0, "transmission", "a transmission in (0, 1]", t)?;
        let qe = self.quantum_efficiency;
        need(qe > 0.0 && qe <= 1.0, "quantum_efficiency", "a quantum efficiency in (0, 1]", qe)?;
        need(gt0(self.wavelength_nm), "wavelength_nm", "a wavelength > 0 nm", self.wavelength_nm)?;
        need(gt0(self.gain_e_per_dn), "gain_e_per_dn", "a gain > 0 e-/DN", self.gain_e_per_dn)?;
        need(ge0(self.read_noise_e), "read_noise_e", "a read noise >= 0 e-", self.read_noise_e)?;
        let max = self.max_dn() as f64;
        let what = format!("a bias in [0, {max}] DN for {} bits", self.bit_depth);
        need(ge0(self.bias_dn) && self.bias_dn <= max, "bias_dn", &what, self.bias_dn)?;
        let dark = self.dark_current_e_per_s;
        need(ge0(dark), "dark_current_e_per_s", "a dark current >= 0 e-/s", dark)?;
        need(gt0(self.full_well_e), "full_well_e", "a full well > 0 e-", self.full_well_e)?;
        need(ge0(self.prnu), "prnu", "a relative sigma >= 0", self.prnu)?;
        need(ge0(self.dsnu_e_per_s), "dsnu_e_per_s", "a sigma >= 0 e-/s", self.dsnu_e_per_s)?;
        let hot = self.hot_pixel_fraction;
        need(share(hot), "hot_pixel_fraction", "a fraction in [0, 1]", hot)?;
        need(ge0(self.hot_pixel_e_per_s), "hot_pixel_e_per_s", "a dark current >= 0 e-/s", self.hot_pixel_e_per_s)?;
        let dead = self.dead_pixel_fraction;
        need(share(dead), "dead_pixel_fraction", "a fraction in [0, 1]", dead)
    }

    /// The camera geometry a `ccd` or `cmos` sensor needs: the pixel's solid angle comes from
    /// the pixel pitch and the focal length (and the aperture, with `f_number`, from the focal
    /// length). Errors name `camera.focal_length_mm` or `camera.pixel_pitch_um`.
    pub fn check_camera(&self, focal_length_mm: f64, pixel_pitch_um: f64) -> Result<(), (String, String)> {
        if self.model == "ideal" {
            return Ok(());
        }
        let why = "a ccd or cmos sensor needs the focal length and the pixel pitch (the pixel's solid angle)";
        if !(focal_length_mm.is_finite() && focal_length_mm > 0.0) {
            return Err(("camera.focal_length_mm".into(), format!("{why}: expected > 0 mm, got {focal_length_mm}")));
        }
        if !(pixel_pitch_um.is_finite() && pixel_pitch_um > 0.0) {
            return Err(("camera.pixel_pitch_um".into(), format!("{why}: expected > 0 um, got {pixel_pitch_um}")));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Model {
    Ideal,
    Ccd,
    Cmos,
}

/// The fixed pattern of one camera, per pixel, row-major.
#[derive(Clone)]
struct FixedPattern {
    /// Relative response: 1 + PRNU, 0 for a dead pixel.
    gain: Vec<f32>,
    /// Dark current, e-/s: mean + DSNU (clipped at 0) + hot-pixel current; 0 for a dead pixel.
    dark_e_per_s: Vec<f32>,
}

/// A detector ready to expose: the checked config, the camera geometry it needs and its
/// fixed-pattern maps, built once per sequence.
#[derive(Clone)]
pub struct Detector {
    cfg: DetectorConfig,
    model: Model,
    width: usize,
    height: usize,
    /// e- per (W m^-2 sr^-1) per s.
    k: f64,
    /// `None` when there is no fixed pattern (noise off, or every pattern effect 0).
    pattern: Option<FixedPattern>,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("cfg", &self.cfg)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("electrons_per_radiance_second", &self.k)
            .field("fixed_pattern", &self.pattern.is_some())
            .finish()
    }
}

// Stream domains: the random numbers of one purpose never depend on how many another used.
const DOMAIN_PATTERN: u64 = 0x5041_5454; // "PATT"
const DOMAIN_SHOT: u64 = 0x5348_4f54; // "SHOT"
const DOMAIN_READ: u64 = 0x5245_4144; // "READ"
const DOMAIN_FRAME: u64 = 0x4652_414d; // "FRAM"
const DOMAIN_CAMERA: u64 = 0x4341_4d45; // "CAME"

impl Detector {
    /// Checks the config ([`DetectorConfig::check`] and [`DetectorConfig::check_camera`]) and
    /// builds the fixed-pattern maps for a `width` x `height` image. `focal_length_mm` and
    /// `pixel_pitch_um` are the camera's (unused by `ideal`).
    pub fn new(
        cfg: &DetectorConfig,
        width: u32,
        height: u32,
        focal_length_mm: f64,
        pixel_pitch_um: f64,
    ) -> Result<Self, (String, String)> {
        cfg.check()?;
        cfg.check_camera(focal_length_mm, pixel_pitch_um)?;
        let model = match cfg.model.as_str() {
            "ccd" => Model::Ccd,
            "cmos" => Model::Cmos,
            _ => Model::Ideal,
        };
        let (width, height) = (width as usize, height as usize);
        let k = if model == Model::Ideal {
            1.0
        } else {
            let f_m = focal_length_mm * 1e-3;
            let d_m = if cfg.aperture_mm > 0.0 { cfg.aperture_mm * 1e-3 } else { f_m / cfg.f_number };
            let area = std::f64::consts::PI * (0.5 * d_m).powi(2);
            let omega = (pixel_pitch_um * 1e-6 / f_m).powi(2);
            let photons_per_joule = cfg.wavelength_nm * 1e-9 / (H_PLANCK * C_LIGHT);
            area * omega * cfg.transmission * cfg.quantum_efficiency * photons_per_joule
        };
        let has_pattern =
            cfg.prnu > 0.0 || cfg.dsnu_e_per_s > 0.0 || cfg.hot_pixel_fraction > 0.0 || cfg.dead_pixel_fraction > 0.0;
        let pattern = (model != Model::Ideal && cfg.noise && has_pattern).then(|| fixed_pattern(cfg, width, height));
        Ok(Detector { cfg: cfg.clone(), model, width, height, k, pattern })
    }

    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    pub fn max_dn(&self) -> u32 {
        self.cfg.max_dn()
    }

    /// Mean photo-electrons per unit radiance per second of exposure (e- per W m^-2 sr^-1 s):
    /// `k` of the module doc (1 for `ideal`), without PRNU (whose mean is 1).
    pub fn electrons_per_radiance_second(&self) -> f64 {
        self.k
    }

    /// The charge at which a pixel reads the top of its range, e-: the full well, or the DN
    /// range above the bias if that ends first (`ideal`: 2^bits - 1).
    pub fn saturation_electrons(&self) -> f64 {
        let range = (self.max_dn() as f64 - self.cfg.bias_dn) * self.cfg.gain_e_per_dn;
        match self.model {
            Model::Ideal => self.max_dn() as f64,
            _ => range.min(self.cfg.full_well_e),
        }
    }

    fn dark_e_per_s(&self) -> f64 {
        if self.model == Model::Ideal { 0.0 } else { self.cfg.dark_current_e_per_s }
    }

    /// The radiance (W m^-2 sr^-1) whose mean signal plus the mean dark signal just reaches
    /// [`Detector::saturation_electrons`] in an exposure of `exposure_s`; 0 if the dark signal
    /// alone fills it.
    pub fn full_scale_radiance(&self, exposure_s: f64) -> f64 {
        let t = exposure_s;
        ((self.saturation_electrons() - self.dark_e_per_s() * t) / (self.k * t)).max(0.0)
    }

    /// The exposure time (s) that puts radiance `radiance` at saturation: the inverse of
    /// [`Detector::full_scale_radiance`]. Automatic exposure passes `peak / fill`.
    pub fn exposure_for_full_scale(&self, radiance: f64) -> f64 {
        self.saturation_electrons() / (radiance * self.k + self.dark_e_per_s())
    }

    /// The radiance (W m^-2 sr^-1) whose mean reads `dn` in an exposure of `exposure_s`, below
    /// saturation: `((DN - bias) gain - dark t) / (k t)` (`ideal`: `DN / t`).
    pub fn radiance_from_dn(&self, dn: f64, exposure_s: f64) -> f64 {
        let t = exposure_s;
        match self.model {
            Model::Ideal => dn / t,
            _ => ((dn - self.cfg.bias_dn) * self.cfg.gain_e_per_dn - self.cfg.dark_current_e_per_s * t) / (self.k * t),
        }
    }

    /// Exposes one frame: `radiance` (W m^-2 sr^-1, row-major, width x height) -> DN.
    /// `exposure_s` is the exposure time (the config's `exposure_s` unless the trajectory or
    /// automatic exposure sets one); `seed` (the scenario's) and `frame` (the frame id) seed
    /// the temporal noise. The same arguments give the same image, bit for bit.
    pub fn expose(&self, radiance: &[f32], exposure_s: f64, seed: u64, frame: u64) -> Vec<u16> {
        assert_eq!(radiance.len(), self.width * self.height, "radiance image is not width x height");
        let max = self.max_dn() as f64;
        let t = exposure_s.max(0.0);
        if radiance.is_empty() {
            return Vec::new();
        }
        if self.model == Model::Ideal {
            return radiance.iter().map(|&l| round_dn(l as f64 * t, max)).collect();
        }
        let cfg = &self.cfg;
        let noise = cfg.noise;
        let key = mix64(mix64(seed ^ DOMAIN_FRAME).wrapping_add(frame));
        let signal_scale = self.k * t;

        // Charge collected during the exposure, e-. By rows, so the pixel's (x, y) come free.
        let w = self.width;
        let mut charge = vec![0.0f64; radiance.len()];
        for (y, (row, l_row)) in charge.chunks_exact_mut(w).zip(radiance.chunks_exact(w)).enumerate() {
            for (x, (q, &l)) in row.iter_mut().zip(l_row).enumerate() {
                let (gain, dark) = match &self.pattern {
                    Some(p) => (p.gain[y * w + x] as f64, p.dark_e_per_s[y * w + x] as f64),
                    None => (1.0, cfg.dark_current_e_per_s),
                };
                // max() also maps NaN to 0; the cap keeps an infinite radiance finite (such a
                // pixel saturates anyway).
                let mean = (l.max(0.0) as f64 * signal_scale * gain + dark * t).min(1e15);
                *q = if noise { poisson(mean, &mut pixel_rng(key, x, y, DOMAIN_SHOT)) } else { mean };
            }
        }

        let full_well = cfg.full_well_e;
        if charge.iter().any(|&q| q > full_well) {
            match self.model {
                Model::Ccd => bloom(&mut charge, w, full_well),
                _ => charge.iter_mut().for_each(|q| *q = q.min(full_well)),
            }
        }

        // Readout: read noise, gain, bias, quantisation (half up) and clipping.
        let read = if noise { cfg.read_noise_e } else { 0.0 };
        let (bias, inv_gain) = (cfg.bias_dn, 1.0 / cfg.gain_e_per_dn);
        let mut dn = Vec::with_capacity(charge.len());
        for (y, row) in charge.chunks_exact(w).enumerate() {
            for (x, &q) in row.iter().enumerate() {
                let e = if read > 0.0 { q + read * normal(&mut pixel_rng(key, x, y, DOMAIN_READ)) } else { q };
                dn.push(round_dn(bias + e * inv_gain, max));
            }
        }
        dn
    }
}

/// `v` clipped to [0, max] and rounded half up. The clip makes it >= 0, where the cast's
/// truncation is the floor (and cheaper than `floor()`, a libm call on baseline x86-64); NaN
/// reads 0.
fn round_dn(v: f64, max: f64) -> u16 {
    (v.clamp(0.0, max) + 0.5) as u16
}

/// The fixed pattern of `cfg.camera_seed`. Every pixel draws the same four numbers in the same
/// order whatever the settings, so changing one effect's size does not move another's pixels.
fn fixed_pattern(cfg: &DetectorConfig, width: usize, height: usize) -> FixedPattern {
    let key = mix64(cfg.camera_seed ^ DOMAIN_CAMERA);
    let n = width * height;
    let mut pattern = FixedPattern { gain: Vec::with_capacity(n), dark_e_per_s: Vec::with_capacity(n) };
    for y in 0..height {
        for x in 0..width {
            let mut rng = pixel_rng(key, x, y, DOMAIN_PATTERN);
            let dead = rng.open_unit() < cfg.dead_pixel_fraction;
            let hot = rng.open_unit() < cfg.hot_pixel_fraction;
            let prnu = normal(&mut rng);
            let dsnu = normal(&mut rng);
            let (gain, dark) = if dead {
                (0.0, 0.0)
            } else {
                let dark = (cfg.dark_current_e_per_s + cfg.dsnu_e_per_s * dsnu).max(0.0);
                let hot = if hot { cfg.hot_pixel_e_per_s } else { 0.0 };
                ((1.0 + cfg.prnu * prnu).max(0.0), dark + hot)
            };
            pattern.gain.push(gain as f32);
            pattern.dark_e_per_s.push(dark as f32);
        }
    }
    pattern
}

/// CCD blooming. A CCD column has no barrier along it, only between columns (the channel
/// stops), so charge above the full well leaves a pixel up and down its column, half each
/// way, and fills the nearest pixels with room; full pixels pass it on. Charge that reaches an
/// end of the column turns back; only when the whole column is full is any lost (to the
/// drain). Three sweeps over the rows do it for every column at once, in O(pixels):
/// down with the downward halves, up with the upward halves plus what left the bottom, down
/// again with what left the top.
fn bloom(charge: &mut [f64], width: usize, full_well: f64) {
    let mut half = vec![0.0f64; charge.len()];
    for (q, h) in charge.iter_mut().zip(half.iter_mut()) {
        if *q > full_well {
            *h = 0.5 * (*q - full_well);
            *q = full_well;
        }
    }
    // Moves each column's travelling charge into this row where there is room.
    let sweep_row = |row: &mut [f64], carry: &mut [f64], add: Option<&[f64]>| {
        if let Some(add) = add {
            carry.iter_mut().zip(add).for_each(|(c, a)| *c += a);
        }
        for (q, c) in row.iter_mut().zip(carry.iter_mut()) {
            if *c > 0.0 {
                let take = (full_well - *q).min(*c);
                *q += take;
                *c -= take;
            }
        }
    };
    let mut carry = vec![0.0f64; width];
    for (row, add) in charge.chunks_exact_mut(width).zip(half.chunks_exact(width)) {
        sweep_row(row, &mut carry, Some(add));
    }
    for (row, add) in charge.chunks_exact_mut(width).zip(half.chunks_exact(width)).rev() {
        sweep_row(row, &mut carry, Some(add));
    }
    if carry.iter().any(|&c| c > 0.0) {
        for row in charge.chunks_exact_mut(width) {
            sweep_row(row, &mut carry, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CCD with every effect off and unit constants: tests turn on what they measure.
    fn base(model: &str) -> DetectorConfig {
        DetectorConfig {
            model: model.into(),
            bit_depth: 16,
            exposure_s: 1.0,
            aperture_mm: 10.0,
            f_number: 0.0,
            transmission: 1.0,
            quantum_efficiency: 1.0,
            gain_e_per_dn: 1.0,
            read_noise_e: 0.0,
            bias_dn: 0.0,
            dark_current_e_per_s: 0.0,
            full_well_e: 1e6,
            prnu: 0.0,
            dsnu_e_per_s: 0.0,
            hot_pixel_fraction: 0.0,
            hot_pixel_e_per_s: 0.0,
            dead_pixel_fraction: 0.0,
            ..DetectorConfig::default()
        }
    }

    fn detector(cfg: &DetectorConfig, width: u32, height: u32) -> Detector {
        Detector::new(cfg, width, height, 100.0, 10.0).unwrap()
    }

    /// The radiance that gives `electrons` mean photo-electrons in `t`.
    fn radiance_for(d: &Detector, electrons: f64, t: f64) -> f32 {
        (electrons / (d.electrons_per_radiance_second() * t)) as f32
    }

    fn flat(d: &Detector, electrons: f64, t: f64) -> Vec<f32> {
        vec![radiance_for(d, electrons, t); d.width * d.height]
    }

    fn mean_var(dn: &[u16]) -> (f64, f64) {
        let n = dn.len() as f64;
        let mean = dn.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = dn.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var)
    }

    fn correlation(a: &[u16], b: &[u16]) -> f64 {
        let (ma, va) = mean_var(a);
        let (mb, vb) = mean_var(b);
        let cov =
            a.iter().zip(b).map(|(&x, &y)| (x as f64 - ma) * (y as f64 - mb)).sum::<f64>() / (a.len() as f64 - 1.0);
        cov / (va * vb).sqrt()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Quantisation adds the variance of a uniform step, 1/12 DN^2.
    const QUANT_VAR: f64 = 1.0 / 12.0;

    #[test]
    fn dark_frame_mean_is_bias_plus_dark_signal_and_noise_is_read_plus_dark_shot() {
        // (read e-, dark e-/s, t s): read noise dominating, then dark shot noise dominating.
        for (read, dark, t) in [(20.0, 5.0, 2.0), (3.0, 200.0, 2.0)] {
            let cfg = DetectorConfig {
                read_noise_e: read,
                dark_current_e_per_s: dark,
                gain_e_per_dn: 2.0,
                bias_dn: 200.0,
                ..base("ccd")
            };
            let d = detector(&cfg, 512, 512);
            let (mean, var) = mean_var(&d.expose(&vec![0.0; 512 * 512], t, 7, 3));
            let want_signal = dark * t / 2.0;
            let want_sd = ((read * read + dark * t) / 4.0 + QUANT_VAR).sqrt();
            println!(
                "dark: read {read} dark {dark} t {t}: mean-bias {:.4} (want {want_signal}), sd {:.4} (want {want_sd:.4})",
                mean - 200.0,
                var.sqrt()
            );
            assert!(rel(mean - 200.0, want_signal) < 0.05, "dark signal {} vs {want_signal}", mean - 200.0);
            assert!(rel(var.sqrt(), want_sd) < 0.05, "dark noise {} vs {want_sd}", var.sqrt());
        }
    }

    #[test]
    fn photon_transfer_curve_gives_the_set_gain() {
        let (gain, read, full_well, bias) = (4.0, 8.0, 100_000.0, 500.0);
        let cfg = DetectorConfig {
            gain_e_per_dn: gain,
            read_noise_e: read,
            full_well_e: full_well,
            bias_dn: bias,
            ..base("ccd")
        };
        let d = detector(&cfg, 256, 256);
        let mut points = vec![];
        for (frame, share) in [0.01, 0.10, 0.50].into_iter().enumerate() {
            let (mean, var) = mean_var(&d.expose(&flat(&d, share * full_well, 1.0), 1.0, 1, frame as u64));
            let signal = mean - bias;
            let want = signal / gain + read * read / (gain * gain) + QUANT_VAR;
            println!(
                "ptc: {:>4.0} % of full well: {signal:.1} DN, variance {var:.2} DN^2 (want {want:.2})",
                share * 100.0
            );
            assert!(rel(signal, share * full_well / gain) < 0.01);
            assert!(rel(var, want) < 0.05, "variance {var} vs {want}");
            points.push((signal, var));
        }
        // Least-squares slope of variance against mean: 1 / gain.
        let n = points.len() as f64;
        let (sx, sy) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
        let (mx, my) = (sx / n, sy / n);
        let slope = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / points.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        println!("ptc: measured gain {:.4} e-/DN (set {gain})", 1.0 / slope);
        assert!(rel(1.0 / slope, gain) < 0.05);
    }

    #[test]
    fn saturation_clips_at_the_full_well_and_at_the_dn_range() {
        for model in ["ccd", "cmos"] {
            let cfg = DetectorConfig {
                full_well_e: 20_000.0,
                gain_e_per_dn: 10.0,
                bias_dn: 100.0,
                bit_depth: 12,
                ..base(model)
            };
            let quiet = detector(&DetectorConfig { noise: false, ..cfg.clone() }, 64, 64);
            assert!(quiet.expose(&flat(&quiet, 60_000.0, 1.0), 1.0, 1, 0).iter().all(|&v| v == 2100));
            let noisy = detector(&DetectorConfig { read_noise_e: 10.0, ..cfg.clone() }, 64, 64);
            let dn = noisy.expose(&flat(&noisy, 60_000.0, 1.0), 1.0, 1, 0);
            let (mean, _) = mean_var(&dn);
            assert!((mean - 2100.0).abs() < 0.05, "{model}: mean {mean}");
            assert!(dn.iter().all(|&v| (2095..=2105).contains(&v)));
            // Gain 2: the full well would be 10 100 DN, beyond 4095.
            let small_gain = detector(&DetectorConfig { gain_e_per_dn: 2.0, ..cfg }, 64, 64);
            assert!(small_gain.expose(&flat(&small_gain, 60_000.0, 1.0), 1.0, 1, 0).iter().all(|&v| v == 4095));
            assert_eq!(small_gain.saturation_electrons(), (4095.0 - 100.0) * 2.0);
        }
    }

    /// The column `x` of an image `width` wide, as e- (gain 1, bias 0).
    fn column(dn: &[u16], width: usize, x: usize) -> Vec<u16> {
        dn.chunks_exact(width).map(|row| row[x]).collect()
    }

    #[test]
    fn ccd_blooms_along_its_column_conserving_charge_and_cmos_does_not() {
        let (w, h, full) = (9usize, 64usize, 1000.0);
        let cfg = DetectorConfig { full_well_e: full, noise: false, ..base("ccd") };
        let d = detector(&cfg, w as u32, h as u32);
        let bright = |row: usize, wells: f64| {
            let mut l = vec![0.0f32; w * h];
            l[row * w + 4] = radiance_for(&d, wells * full, 1.0);
            l
        };
        // 10 full wells: the pixel keeps one, 4.5 go each way.
        let dn = d.expose(&bright(20, 10.0), 1.0, 1, 0);
        let col = column(&dn, w, 4);
        for (row, &v) in col.iter().enumerate() {
            let want = match row {
                16..=24 => 1000,
                15 | 25 => 500,
                _ => 0,
            };
            assert_eq!(v, want, "row {row}");
        }
        assert_eq!(col.iter().map(|&v| v as u32).sum::<u32>(), 10_000);
        for x in [3, 5] {
            assert!(column(&dn, w, x).iter().all(|&v| v == 0), "column {x} must stay dark");
        }
        // Near the top, what cannot go up turns back down: still conserved.
        let col = column(&d.expose(&bright(1, 10.0), 1.0, 1, 0), w, 4);
        assert!(col[..10].iter().all(|&v| v == 1000) && col[10..].iter().all(|&v| v == 0), "{col:?}");
        // More than the column holds: the column is full, the rest is lost, the row stays dark.
        let dn = d.expose(&bright(30, 1000.0), 1.0, 1, 0);
        assert!(column(&dn, w, 4).iter().all(|&v| v == 1000));
        assert_eq!(dn.iter().map(|&v| v as u32).sum::<u32>(), 64_000);
        // CMOS: the pixel clips, nothing spills.
        let cmos = detector(&DetectorConfig { model: "cmos".into(), ..cfg }, w as u32, h as u32);
        let dn = cmos.expose(&bright(20, 10.0), 1.0, 1, 0);
        assert_eq!(dn[20 * w + 4], 1000);
        assert_eq!(dn.iter().map(|&v| v as u32).sum::<u32>(), 1000);
    }

    #[test]
    fn rosetta_navcam_radiometry_matches_the_hand_computed_count() {
        let table = DetectorConfig::preset_table("rosetta-navcam").unwrap();
        let mut cfg: DetectorConfig = table["sensor"].clone().try_into().unwrap();
        cfg.noise = false;
        let d = Detector::new(&cfg, 8, 8, 152.5, 13.0).unwrap();
        // A = pi 0.035^2 = 3.848451e-3 m^2, Omega = (13e-6 / 0.1525)^2 = 7.266864e-9 sr,
        // tau = 1/580, QE = 0.25, lambda / (h c) = 650e-9 / 1.98644586e-25 = 3.272181e18 /J:
        // 39 444.06 e- for 1 W m^-2 sr^-1 over 1 s.
        assert!(rel(d.electrons_per_radiance_second(), 39_444.06) < 1e-6, "{}", d.electrons_per_radiance_second());
        // Plus 10 e- of dark current: 100 + 39 454.06 / 25 = 1678.16 DN.
        assert!(d.expose(&[1.0; 64], 1.0, 1, 0).iter().all(|&v| v == 1678));
        assert!(rel(d.radiance_from_dn(1678.16, 1.0), 1.0) < 1e-5);
    }

    #[test]
    fn response_is_linear_over_decades_and_inverts() {
        let cfg = DetectorConfig { noise: false, bias_dn: 3.0, dark_current_e_per_s: 2.0, ..base("ccd") };
        let d = detector(&cfg, 1, 1);
        for (i, electrons) in [1.3, 13.0, 130.0, 1300.0, 13_000.0].into_iter().enumerate() {
            let t = [0.5, 1.0, 2.0][i % 3];
            let l = radiance_for(&d, electrons, t);
            let dn = d.expose(&[l], t, 1, 0)[0];
            assert_eq!(dn as f64, (3.0 + electrons + 2.0 * t + 0.5).floor(), "{electrons} e-");
            // Back to radiance to within half a DN.
            let half_dn_radiance = 0.5 / (d.electrons_per_radiance_second() * t);
            assert!((d.radiance_from_dn(dn as f64, t) - l as f64).abs() <= half_dn_radiance * 1.001);
        }
    }

    #[test]
    fn quantisation_rounds_half_up_and_clips() {
        let cfg = DetectorConfig { noise: false, bias_dn: 10.0, bit_depth: 8, ..base("ccd") };
        let d = detector(&cfg, 5, 1);
        let l: Vec<f32> = [0.0, 2.4, 2.6, 244.0, 300.0].iter().map(|&e| radiance_for(&d, e, 1.0)).collect();
        assert_eq!(d.expose(&l, 1.0, 1, 0), vec![10, 12, 13, 254, 255]);
        // Bias 0 and 2 e- of read noise: every reading below 0.5 DN is 0, P = Phi(0.25).
        let cfg = DetectorConfig { read_noise_e: 2.0, ..base("ccd") };
        let d = detector(&cfg, 256, 256);
        let dn = d.expose(&vec![0.0; 256 * 256], 1.0, 1, 0);
        let zeros = dn.iter().filter(|&&v| v == 0).count() as f64 / dn.len() as f64;
        assert!((zeros - 0.598_706).abs() < 0.01, "{zeros}");
    }

    #[test]
    fn ideal_is_the_full_scale_radiance_mapping() {
        let d = detector(&DetectorConfig::default(), 7, 1);
        let t = d.exposure_for_full_scale(100.0);
        assert_eq!(t, 2.55);
        assert!(rel(d.full_scale_radiance(t), 100.0) < 1e-15);
        let dn = d.expose(&[-1.0, 0.0, 50.2, 99.9, 100.0, 250.0, 0.196], t, 1, 0);
        assert_eq!(dn, vec![0, 0, 128, 255, 255, 255, 0]);
        assert_eq!(d.expose(&[50.2; 7], t, 2, 9), vec![128; 7]);
    }

    #[test]
    fn full_scale_radiance_and_exposure_invert_each_other() {
        let table = DetectorConfig::preset_table("hayabusa2-onc-t").unwrap();
        let cfg: DetectorConfig = table["sensor"].clone().try_into().unwrap();
        let d = Detector::new(&DetectorConfig { noise: false, ..cfg }, 4, 4, 121.1, 13.0).unwrap();
        let t = d.exposure_for_full_scale(9.0);
        assert!(rel(d.full_scale_radiance(t), 9.0) < 1e-12);
        // At the full-scale radiance the pixel reads the top of the range (within a DN).
        let dn = d.expose(&[9.0; 16], t, 1, 0)[0];
        assert!(dn >= 4094, "{dn}");
        let dn = d.expose(&[8.9; 16], t, 1, 0)[0];
        assert!(dn < 4095, "{dn}");
    }

    #[test]
    fn fixed_pattern_belongs_to_the_camera_temporal_noise_to_the_frame() {
        let prnu = DetectorConfig { prnu: 0.05, ..base("ccd") };
        let dsnu = DetectorConfig { dsnu_e_per_s: 50.0, dark_current_e_per_s: 500.0, ..base("ccd") };
        for (cfg, electrons, t) in [(prnu, 40_000.0, 1.0), (dsnu, 0.0, 10.0)] {
            let d = detector(&cfg, 128, 128);
            let l = flat(&d, electrons, t);
            let (f0, f1) = (d.expose(&l, t, 1, 0), d.expose(&l, t, 1, 1));
            let other = detector(&DetectorConfig { camera_seed: 99, ..cfg.clone() }, 128, 128).expose(&l, t, 1, 1);
            let (same, across) = (correlation(&f0, &f1), correlation(&f0, &other));
            println!("fixed pattern: frame-to-frame correlation {same:.4}, camera-to-camera {across:.4}");
            assert!(same > 0.9, "{same}");
            assert!(across.abs() < 0.05, "{across}");
            // Temporal noise: a new frame (or seed) differs, the same (seed, frame) repeats.
            assert_ne!(f0, f1);
            assert_ne!(f1, d.expose(&l, t, 2, 1));
            assert_eq!(f1, d.expose(&l, t, 1, 1));
        }
    }

    #[test]
    fn noise_off_is_a_deterministic_function_of_the_scene() {
        let cfg = DetectorConfig {
            noise: false,
            ..DetectorConfig::preset_table("rosetta-navcam").unwrap()["sensor"].clone().try_into().unwrap()
        };
        let d = Detector::new(&cfg, 64, 64, 152.5, 13.0).unwrap();
        let l: Vec<f32> = (0..64 * 64).map(|i| (i % 97) as f32 * 0.03).collect();
        let a = d.expose(&l, 1.0, 1, 0);
        assert_eq!(a, d.expose(&l, 1.0, 2, 5));
        // With noise the same scene differs between frames.
        let noisy = Detector::new(&DetectorConfig { noise: true, ..cfg }, 64, 64, 152.5, 13.0).unwrap();
        assert_ne!(noisy.expose(&l, 1.0, 1, 0), noisy.expose(&l, 1.0, 1, 1));
    }

    #[test]
    fn a_pixel_reads_the_same_in_any_window() {
        let cfg = DetectorConfig {
            read_noise_e: 5.0,
            prnu: 0.02,
            dsnu_e_per_s: 3.0,
            dark_current_e_per_s: 20.0,
            bias_dn: 50.0,
            ..base("ccd")
        };
        let small = detector(&cfg, 32, 16);
        let large = detector(&cfg, 64, 48);
        let (a, b) =
            (small.expose(&flat(&small, 500.0, 1.0), 1.0, 3, 4), large.expose(&flat(&large, 500.0, 1.0), 1.0, 3, 4));
        for y in 0..16 {
            assert_eq!(a[y * 32..(y + 1) * 32], b[y * 64..y * 64 + 32]);
        }
    }

    #[test]
    fn hot_and_dead_pixel_fractions_are_as_set() {
        let cfg = DetectorConfig {
            hot_pixel_fraction: 0.01,
            hot_pixel_e_per_s: 5000.0,
            dead_pixel_fraction: 0.005,
            dark_current_e_per_s: 10.0,
            read_noise_e: 5.0,
            bias_dn: 100.0,
            ..base("ccd")
        };
        let d = detector(&cfg, 512, 512);
        let dn = d.expose(&flat(&d, 20_000.0, 1.0), 1.0, 1, 0);
        let n = dn.len() as f64;
        let hot = dn.iter().filter(|&&v| v > 22_600).count() as f64;
        let dead = dn.iter().filter(|&&v| v < 1000).count() as f64;
        // Dead overrides hot. Five binomial sigmas.
        let (want_hot, want_dead) = (n * 0.01 * (1.0 - 0.005), n * 0.005);
        println!("defects: {hot} hot (want {want_hot:.0}), {dead} dead (want {want_dead:.0}) of {n}");
        assert!((hot - want_hot).abs() < 5.0 * want_hot.sqrt());
        assert!((dead - want_dead).abs() < 5.0 * want_dead.sqrt());
    }

    #[test]
    fn presets_parse_and_pass_their_checks() {
        assert_eq!(DetectorConfig::PRESETS, ["rosetta-navcam", "hayabusa2-onc-t", "osirisrex-mapcam", "near-msi"]);
        for name in ["osirisrex-mapcam", "near-msi"] {
            let table = DetectorConfig::preset_table(name).unwrap();
            let cfg: DetectorConfig = table["sensor"].clone().try_into().unwrap();
            DetectorConfig { preset: name.into(), ..cfg }.check().unwrap();
            assert_eq!(table["camera"]["focal_px"].as_array().unwrap().len(), 2);
        }
        for (name, focal, k) in [("rosetta-navcam", 152.5, 39_444.06), ("hayabusa2-onc-t", 121.1, 33_636.2)] {
            let table = DetectorConfig::preset_table(name).unwrap();
            let cfg: DetectorConfig = table["sensor"].clone().try_into().unwrap();
            let cfg = DetectorConfig { preset: name.into(), ..cfg };
            cfg.check().unwrap();
            assert_eq!((cfg.model.as_str(), cfg.bit_depth), ("ccd", 12));
            let camera = table["camera"].as_table().unwrap();
            assert_eq!(camera["width"].as_integer(), Some(1024));
            assert_eq!(camera["height"].as_integer(), Some(1024));
            assert_eq!(camera["focal_length_mm"].as_float(), Some(focal));
            assert_eq!(camera["pixel_pitch_um"].as_float(), Some(13.0));
            let d = Detector::new(&cfg, 16, 16, focal, 13.0).unwrap();
            assert!(rel(d.electrons_per_radiance_second(), k) < 1e-3, "{name}: {}", d.electrons_per_radiance_second());
        }
        // Rosetta's suggested PSF puts 65-70 % of a centred point source in its pixel.
        let sigma =
            DetectorConfig::preset_table("rosetta-navcam").unwrap()["optics"]["psf_sigma_px"].as_float().unwrap();
        let central = libm::erf(0.5 / (sigma * std::f64::consts::SQRT_2)).powi(2);
        assert!((0.65..=0.70).contains(&central), "{central}");
        // The README's 68 % (67.8 % at 0.37 px).
        assert!((central - 0.678).abs() < 5e-4, "{central}");
        assert!(DetectorConfig::preset_table("vesta").is_none());
        // The defaults serialise and come back, and check.
        let text = toml::to_string(&DetectorConfig::default()).unwrap();
        assert_eq!(toml::from_str::<DetectorConfig>(&text).unwrap(), DetectorConfig::default());
        DetectorConfig::default().check().unwrap();
        assert!(toml::from_str::<DetectorConfig>("gain = 3.0").is_err(), "unknown keys are refused");
    }

    #[test]
    fn bad_values_name_their_key() {
        let err = |cfg: DetectorConfig| cfg.check().unwrap_err();
        let e = err(DetectorConfig { bit_depth: 11, ..Default::default() });
        assert_eq!(e, ("sensor.bit_depth".to_string(), "expected 8, 12 or 16, got 11".to_string()));
        assert_eq!(err(DetectorConfig { read_noise_e: -1.0, ..Default::default() }).0, "sensor.read_noise_e");
        let e = err(DetectorConfig { preset: "vesta".into(), ..Default::default() });
        assert_eq!(e.0, "sensor.preset");
        assert!(e.1.contains("rosetta-navcam, hayabusa2-onc-t, osirisrex-mapcam, near-msi"), "{}", e.1);
        let e = err(DetectorConfig { model: "eye".into(), ..Default::default() });
        assert_eq!(e.0, "sensor.model");
        assert!(e.1.contains("ideal, ccd, cmos"));
        assert_eq!(err(DetectorConfig { gain_e_per_dn: 0.0, ..Default::default() }).0, "sensor.gain_e_per_dn");
        assert_eq!(
            err(DetectorConfig { hot_pixel_fraction: 1.5, ..Default::default() }).0,
            "sensor.hot_pixel_fraction"
        );
        assert_eq!(err(DetectorConfig { prnu: f64::NAN, ..Default::default() }).0, "sensor.prnu");
        assert_eq!(err(DetectorConfig { bias_dn: 300.0, ..Default::default() }).0, "sensor.bias_dn");
        let no_pupil = DetectorConfig { model: "ccd".into(), f_number: 0.0, ..Default::default() };
        assert_eq!(err(no_pupil).0, "sensor.aperture_mm");
        let e = Detector::new(&base("ccd"), 4, 4, 0.0, 10.0).unwrap_err();
        assert_eq!(e.0, "camera.focal_length_mm");
        assert_eq!(Detector::new(&base("cmos"), 4, 4, 50.0, -1.0).unwrap_err().0, "camera.pixel_pitch_um");
        // The ideal model needs no camera geometry.
        assert!(Detector::new(&DetectorConfig::default(), 4, 4, 0.0, 0.0).is_ok());
    }
}
