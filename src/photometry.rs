//! Photometric laws: how much of the sunlight falling on a surface element is scattered
//! towards the camera.
//!
//! # Conventions
//!
//! - `i` is the incidence angle, `e` the emission angle, `g` the phase angle (between the
//!   directions to the light and to the viewer); `mu0 = cos i` and `mu = cos e` are taken
//!   relative to the (shading) surface normal.
//! - The central quantity is the **bidirectional reflectance** `r(i, e, g)` in 1/sr, with
//!   Hapke's definition: the radiance scattered towards the viewer divided by the solar
//!   irradiance `J` on a plane perpendicular to the incident beam. Hence
//!   - radiance `L = J r`,
//!   - radiance factor `I/F = pi r`,
//!   - BRDF `= r / mu0` (the quantity a path tracer multiplies by `mu0` itself).
//! - A geometry that is unlit (`mu0 <= 0`) or faces away from the viewer (`mu <= 0`) scatters
//!   nothing: both [`Photometry::reflectance`] and [`Photometry::brdf`] return 0 there.
//! - Every law returns a finite value `>= 0` for any input, including `mu0` or `mu` = 0,
//!   `g` = 0 or pi and inconsistent triples (`cos_g` is clamped to [-1, 1]).
//!
//! The laws form one closed enum evaluated by one `match`, in `f32`, without allocation: it
//! runs at every path vertex. The scenario's `[photometry]` table ([`PhotometryConfig`]) is
//! checked once and turned into a [`Photometry`] by [`PhotometryConfig::resolve`].

use serde::{Deserialize, Serialize};
use std::f32::consts::{FRAC_1_PI, PI};

mod energy;
pub use energy::BounceScale;

/// Smallest `mu0`, `mu` used once a geometry is known to be lit and visible: keeps every
/// quotient finite at grazing angles while changing `r` there by less than `1e-6 A`.
const MU_MIN: f32 = 1e-6;

/// The photometric law of a surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Photometry {
    /// `r = A mu0 / pi` (A = Lambert albedo, which here is also the normal albedo;
    /// `I/F = A mu0`).
    Lambert { albedo: f32 },
    /// `r = A f(g) mu0 / (mu0 + mu)`, A = Lommel-Seeliger albedo `A_LS` as in Golish et al.
    /// (2021, Icarus); `I/F = pi r`, so the normal albedo is `pi A / 2`.
    LommelSeeliger { albedo: f32, phase: ExpPhase },
    /// Lunar-Lambert (McEwen 1991; NASA GIANT's default):
    /// `r = (A / pi) f(g) [ (1 - L) mu0 + 2 L mu0 / (mu0 + mu) ]`, `L = exp(-g / 60 deg)`.
    /// A is the normal albedo; `L = 0` is Lambert with albedo A, `L = 1` Lommel-Seeliger with
    /// `A_LS = 2 A / pi`.
    McEwen { albedo: f32, phase: ExpPhase },
    /// Hapke (2012) with Hapke (1984) macroscopic roughness; see [`Hapke`].
    Hapke(Hapke),
}

impl Photometry {
    /// Bidirectional reflectance `r` (1/sr). `cos_g` is the cosine of the phase angle between
    /// the directions to the light and to the viewer. 0 when `mu0 <= 0` or `mu <= 0`.
    #[inline]
    pub fn reflectance(&self, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        // Also false for NaN inputs.
        if !(mu0 > 0.0 && mu > 0.0) {
            return 0.0;
        }
        let mu0 = mu0.clamp(MU_MIN, 1.0);
        let mu = mu.clamp(MU_MIN, 1.0);
        let cos_g = cos_g.clamp(-1.0, 1.0);
        let r = match self {
            Photometry::Lambert { albedo } => albedo * FRAC_1_PI * mu0,
            Photometry::LommelSeeliger { albedo, phase } => albedo * phase.eval(phase_deg(cos_g)) * mu0 / (mu0 + mu),
            Photometry::McEwen { albedo, phase } => {
                let g = phase_deg(cos_g);
                let l = (-g / 60.0).exp();
                albedo * FRAC_1_PI * phase.eval(g) * mu0 * ((1.0 - l) + 2.0 * l / (mu0 + mu))
            }
            Photometry::Hapke(h) => h.eval(mu0, mu, cos_g),
        };
        // A parameter set built by hand with a negative albedo must not emit negative light;
        // `max` also maps a NaN to 0.
        r.max(0.0)
    }

    /// `r / mu0`, the BRDF (1/sr); 0 when `mu0 <= 0` or `mu <= 0`.
    #[inline]
    pub fn brdf(&self, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        if !(mu0 > 0.0 && mu > 0.0) {
            return 0.0;
        }
        self.reflectance(mu0, mu, cos_g) / mu0.clamp(MU_MIN, 1.0)
    }
}

/// The phase angle in degrees, from its cosine (already clamped to [-1, 1]).
#[inline]
fn phase_deg(cos_g: f32) -> f32 {
    cos_g.acos().to_degrees()
}

/// `tan(x / 2)` from `cos x`, finite at `x = pi` (where it is about 1.4e15).
#[inline]
fn tan_half(cos_x: f32) -> f32 {
    ((1.0 - cos_x) / (1.0 + cos_x).max(1e-30)).sqrt()
}

/// Empirical phase function `f(g) = exp(b g + c g^2 + d g^3)`, `g` in DEGREES (the form of
/// Takir et al. 2015 and Golish et al. 2021); all coefficients zero gives `f = 1`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExpPhase {
    pub b: f32,
    pub c: f32,
    pub d: f32,
}

impl ExpPhase {
    /// `f(g)` for `g` in degrees. The exponent is capped at 16 (f <= 9e6) so that coefficients
    /// set by hand cannot overflow; [`PhotometryConfig::resolve`] rejects f > 1000 anyway.
    #[inline]
    pub fn eval(&self, g_deg: f32) -> f32 {
        let g = g_deg;
        (g * (self.b + g * (self.c + g * self.d))).min(16.0).exp()
    }
}

/// The parameters of a [`Hapke`] law, as a user states them.
///
/// Particle phase function: the double Henyey-Greenstein function of Hapke (2012, eq. 6.18),
/// in the phase-angle convention (g = 0 is backscatter),
///
/// `p(g) = (1 + c)/2 (1 - b^2) / (1 - 2 b cos g + b^2)^1.5 + (1 - c)/2 (1 - b^2) / (1 + 2 b cos g + b^2)^1.5`
///
/// with `0 <= b < 1` (lobe width) and `-1 <= c <= 1` (c > 0: mostly backscattering).
/// `b = 0` is isotropic (`p = 1`). A single-term HG with asymmetry `xi`,
/// `p = (1 - xi^2) / (1 + 2 xi cos g + xi^2)^1.5` (xi < 0 backscattering), is the case
/// `b = |xi|`, `c = +1` for `xi < 0` or `c = -1` for `xi > 0`: the other lobe has weight 0 and
/// `c` is not otherwise used ([`HapkeParams::single_hg`] does the conversion).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HapkeParams {
    /// Single-scattering albedo w, in (0, 1].
    pub w: f32,
    /// Double-HG lobe width b, in [0, 1).
    pub hg_b: f32,
    /// Double-HG backscatter fraction c, in [-1, 1].
    pub hg_c: f32,
    /// Shadow-hiding opposition amplitude B0_SH >= 0 (fits may exceed 1).
    pub b0_sh: f32,
    /// Shadow-hiding opposition width h_SH > 0.
    pub h_sh: f32,
    /// Coherent-backscatter opposition amplitude B_C0 >= 0 (0: off).
    pub b0_cb: f32,
    /// Coherent-backscatter opposition width h_C > 0.
    pub h_cb: f32,
    /// Mean slope angle theta_bar of the macroscopic roughness, radians, in [0, pi/2).
    pub theta_bar: f32,
    /// Porosity factor K >= 1 (Hapke 2008); 1 is no porosity correction.
    pub porosity_k: f32,
}

impl HapkeParams {
    /// `(hg_b, hg_c)` of a single-term Henyey-Greenstein function with asymmetry `xi`
    /// (`xi < 0`: backscattering).
    pub fn single_hg(xi: f32) -> (f32, f32) {
        (xi.abs(), if xi < 0.0 { 1.0 } else { -1.0 })
    }
}

impl Default for HapkeParams {
    /// A smooth, isotropic, non-porous surface without opposition effect and with w = 0.7,
    /// whose `I/F` at `i = e = g = 0` is 0.181, about the default Lambert albedo 0.18.
    fn default() -> Self {
        HapkeParams {
            w: 0.7,
            hg_b: 0.0,
            hg_c: 0.0,
            b0_sh: 0.0,
            h_sh: 0.06,
            b0_cb: 0.0,
            h_cb: 0.06,
            theta_bar: 0.0,
            porosity_k: 1.0,
        }
    }
}

/// Hapke's bidirectional reflectance, 2012 form (Hapke, *Theory of Reflectance and Emittance
/// Spectroscopy*, 2nd ed., eq. 12.55; as used for 67P by Fornasier et al. 2015):
///
/// `r = K (w / 4 pi) mu0e / (mu0e + mue) [ p(g) (1 + B_SH(g)) + M(mu0e/K, mue/K) ] [1 + B_CB(g)] S(i, e, g)`
///
/// - `B_SH = B0_SH / (1 + tan(g/2) / h_SH)` (shadow hiding);
/// - `B_CB = B_C0 [1 + (1 - exp(-t)) / t] / [2 (1 + t)^2]`, `t = tan(g/2) / h_C` (coherent
///   backscatter, 1 at g = 0 when B_C0 = 1);
/// - `M = H(mu0e/K) H(mue/K) - 1` (isotropic multiple scattering), with Hapke's (2002)
///   `H(x) = 1 / (1 - w x [r0 + (1 - 2 r0 x)/2 ln((1 + x)/x)])`, `r0 = (1 - gamma)/(1 + gamma)`,
///   `gamma = sqrt(1 - w)`;
/// - `p(g)`: see [`HapkeParams`];
/// - `mu0e`, `mue`, `S`: Hapke (1984) effective cosines and shadowing for the mean slope
///   theta_bar, both branches (`i <= e`, `i >= e`); theta_bar = 0 gives exactly `mu0e = mu0`,
///   `mue = mu`, `S = 1`.
///
/// Everything constant (chi, tan theta_bar, r0, the HG lobe weights) is computed once, here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hapke {
    params: HapkeParams,
    /// Weights of the backward and forward HG lobes, (1 + c)/2 and (1 - c)/2.
    w_back: f32,
    w_fwd: f32,
    r0: f32,
    tan_theta: f32,
    /// chi(theta_bar) = 1 / sqrt(1 + pi tan^2 theta_bar).
    chi: f32,
    /// E1(x) = exp(-e1_k cot x), e1_k = 2 / (pi tan theta_bar).
    e1_k: f32,
    /// E2(x) = exp(-e2_k cot^2 x), e2_k = 1 / (pi tan^2 theta_bar).
    e2_k: f32,
}

impl Hapke {
    /// Builds the law, clamping each parameter into its valid range (see [`HapkeParams`]) so
    /// that evaluation stays finite whatever is passed; [`PhotometryConfig::resolve`] rejects
    /// out-of-range values before they get here. NaN becomes the lower bound.
    pub fn new(params: HapkeParams) -> Self {
        let p = HapkeParams {
            w: clamp_or_low(params.w, 0.0, 1.0),
            hg_b: clamp_or_low(params.hg_b, 0.0, 0.999),
            hg_c: clamp_or_low(params.hg_c, -1.0, 1.0),
            b0_sh: params.b0_sh.max(0.0),
            h_sh: params.h_sh.max(1e-6),
            b0_cb: params.b0_cb.max(0.0),
            h_cb: params.h_cb.max(1e-6),
            theta_bar: clamp_or_low(params.theta_bar, 0.0, 89.9_f32.to_radians()),
            porosity_k: params.porosity_k.max(1.0),
        };
        let gamma = (1.0 - p.w).sqrt();
        let tan_theta = p.theta_bar.tan();
        // Only used when tan_theta > 0 (the smooth case skips the roughness correction).
        let (e1_k, e2_k) =
            if tan_theta > 0.0 { (2.0 / (PI * tan_theta), 1.0 / (PI * tan_theta * tan_theta)) } else { (0.0, 0.0) };
        Hapke {
            params: p,
            w_back: 0.5 * (1.0 + p.hg_c),
            w_fwd: 0.5 * (1.0 - p.hg_c),
            r0: (1.0 - gamma) / (1.0 + gamma),
            tan_theta,
            chi: 1.0 / (1.0 + PI * tan_theta * tan_theta).sqrt(),
            e1_k,
            e2_k,
        }
    }

    /// The parameters in use (after clamping).
    pub fn params(&self) -> &HapkeParams {
        &self.params
    }

    /// `r` for a lit, visible geometry (`mu0`, `mu` in [MU_MIN, 1], `cos_g` in [-1, 1]).
    #[inline]
    fn eval(&self, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        let p = &self.params;
        let t = tan_half(cos_g);
        let (mu0e, mue, s) = self.roughness(mu0, mu, cos_g);
        let k = p.porosity_k;
        let single = self.particle_phase(cos_g) * (1.0 + shadow_hiding(p.b0_sh, p.h_sh, t));
        let multiple = h_function(mu0e / k, p.w, self.r0) * h_function(mue / k, p.w, self.r0) - 1.0;
        let cb = 1.0 + coherent_backscatter(p.b0_cb, p.h_cb, t);
        k * p.w / (4.0 * PI) * mu0e / (mu0e + mue) * (single + multiple) * cb * s
    }

    /// Double Henyey-Greenstein particle phase function, normalised to a mean of 1 over the sphere.
    #[inline]
    fn particle_phase(&self, cos_g: f32) -> f32 {
        let b = self.params.hg_b;
        let num = 1.0 - b * b;
        // The backward lobe peaks at g = 0 (backscatter), the forward one at g = pi.
        let back = 1.0 + b * b - 2.0 * b * cos_g;
        let fwd = 1.0 + b * b + 2.0 * b * cos_g;
        num * (self.w_back / (back * back.sqrt()) + self.w_fwd / (fwd * fwd.sqrt()))
    }

    /// Hapke (1984) roughness: the effective cosines `(mu0e, mue)` and the shadowing `S`.
    #[inline]
    fn roughness(&self, mu0: f32, mu: f32, cos_g: f32) -> (f32, f32, f32) {
        // Exactly the smooth form; also avoids 0 * inf in E1, E2 when theta_bar = 0.
        if self.tan_theta == 0.0 {
            return (mu0, mu, 1.0);
        }
        let (chi, tan_t) = (self.chi, self.tan_theta);
        let sin_i = (1.0 - mu0 * mu0).max(0.0).sqrt();
        let sin_e = (1.0 - mu * mu).max(0.0).sqrt();
        // Azimuth between the planes of incidence and emission, from cos g = mu0 mu + sin i
        // sin e cos psi; arbitrary (and irrelevant: S = 1 there) when i or e is 0.
        let cos_psi = ((cos_g - mu0 * mu) / (sin_i * sin_e).max(1e-12)).clamp(-1.0, 1.0);
        let psi = cos_psi.acos();
        let sin2_half_psi = 0.5 * (1.0 - cos_psi);
        // Fraction of the illumination shadow hidden in the visibility shadow.
        let f = (-2.0 * tan_half(cos_psi)).exp();
        let (e1_i, e2_i) = self.e12(mu0, sin_i);
        let (e1_e, e2_e) = self.e12(mu, sin_e);
        let eta_i = eta(chi, tan_t, mu0, sin_i, e1_i, e2_i);
        let eta_e = eta(chi, tan_t, mu, sin_e, e1_e, e2_e);
        // The two branches of Hapke (1984) are one formula in the smaller (s) and larger (l)
        // of the two angles; i <= e means the incidence angle is the smaller one.
        let i_smaller = mu0 >= mu;
        let (c_s, s_s, e1_s, e2_s, eta_s) =
            if i_smaller { (mu0, sin_i, e1_i, e2_i, eta_i) } else { (mu, sin_e, e1_e, e2_e, eta_e) };
        let (c_l, s_l, e1_l, e2_l) = if i_smaller { (mu, sin_e, e1_e, e2_e) } else { (mu0, sin_i, e1_i, e2_i) };
        // Vanishes only when both angles graze and psi = pi, where r -> 0 anyway.
        let den = (2.0 - e1_l - psi * FRAC_1_PI * e1_s).max(1e-6);
        let mu_s = chi * (c_s + s_s * tan_t * (cos_psi * e2_l + sin2_half_psi * e2_s) / den);
        let mu_l = chi * (c_l + s_l * tan_t * (e2_l - sin2_half_psi * e2_s) / den);
        let (mu0e, mue) = if i_smaller { (mu_s, mu_l) } else { (mu_l, mu_s) };
        let (mu0e, mue) = (mu0e.max(MU_MIN), mue.max(MU_MIN));
        let s = (mue / eta_e) * (mu0 / eta_i) * chi / (1.0 - f + f * chi * (c_s / eta_s));
        (mu0e, mue, s)
    }

    /// Hapke's E1(x), E2(x) from cos x and sin x (both 0 at x = 0, both 1 at x = pi/2).
    #[inline]
    fn e12(&self, cos_x: f32, sin_x: f32) -> (f32, f32) {
        let cot = cos_x / sin_x.max(1e-30);
        ((-self.e1_k * cot).exp(), (-self.e2_k * cot * cot).exp())
    }
}

/// `x` clamped to [lo, hi]; NaN becomes `lo`.
fn clamp_or_low(x: f32, lo: f32, hi: f32) -> f32 {
    if x.is_nan() { lo } else { x.clamp(lo, hi) }
}

/// Hapke (1984) eta(x): the effective cosine at psi = 0, the normaliser of S.
#[inline]
fn eta(chi: f32, tan_t: f32, cos_x: f32, sin_x: f32, e1: f32, e2: f32) -> f32 {
    chi * (cos_x + sin_x * tan_t * e2 / (2.0 - e1))
}

/// Hapke (2002) approximation of Chandrasekhar's H function for isotropic scatterers,
/// written as `1 / (1 - w [r0 x (1 - L) + L/2])`, `L = x ln(1 + 1/x)`, which is the same
/// formula but stays finite at x -> 0 and for large x.
#[inline]
fn h_function(x: f32, w: f32, r0: f32) -> f32 {
    let x = x.max(1e-30);
    let l = x * (1.0 / x).ln_1p();
    1.0 / (1.0 - w * (r0 * x * (1.0 - l) + 0.5 * l))
}

/// Shadow-hiding opposition surge B_SH(g); `t = tan(g/2)`.
#[inline]
fn shadow_hiding(b0: f32, h: f32, t: f32) -> f32 {
    b0 / (1.0 + t / h)
}

/// Coherent-backscatter opposition surge B_CB(g) (Hapke 2002, 2012); `t = tan(g/2)`. The
/// `max` keeps `(1 - exp(-x)) / x` finite at g = 0, where it tends to 1.
#[inline]
fn coherent_backscatter(b0: f32, h: f32, t: f32) -> f32 {
    let x = (t / h).max(1e-6);
    let onemexp_over_x = -(-x).exp_m1() / x;
    let opx = 1.0 + x;
    b0 * (1.0 + onemexp_over_x) / (2.0 * opx * opx)
}

// ---------------------------------------------------------------------------------------
// Scenario configuration
// ---------------------------------------------------------------------------------------

/// The scenario's `[photometry]` table.
///
/// Which keys each law uses:
/// - `lambert`: `albedo` (Lambert albedo);
/// - `lommel-seeliger`: `albedo` (A_LS), `phase_b`, `phase_c`, `phase_d`;
/// - `mcewen`: `albedo` (normal albedo), `phase_b`, `phase_c`, `phase_d`;
/// - `hapke`: `w`, `hg_b`, `hg_c`, `b0_sh`, `h_sh`, `b0_cb`, `h_cb`, `theta_bar_deg`,
///   `porosity_k` (`albedo` is NOT used).
///
/// Every value is range-checked whatever the law. A `preset` is not applied here: the scenario
/// layer merges [`PhotometryConfig::preset_table`] under the user's own keys before
/// deserializing; [`PhotometryConfig::resolve`] only checks that the name is known.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhotometryConfig {
    /// `"lambert"` | `"lommel-seeliger"` | `"mcewen"` | `"hapke"`; default `"lambert"`.
    pub law: String,
    /// `""` (none) | `"67p"` | `"bennu"` | `"itokawa"`; default `""`.
    pub preset: String,
    /// Lambert albedo, Lommel-Seeliger A_LS or McEwen normal albedo, in [0, 1]; default 0.18
    /// (the PoliMi Blender set-up's base colour).
    pub albedo: f64,
    /// [`ExpPhase`] coefficients b (1/deg), c (1/deg^2), d (1/deg^3); default 0 (f = 1).
    pub phase_b: f64,
    pub phase_c: f64,
    pub phase_d: f64,
    /// Hapke single-scattering albedo, in (0, 1]; default 0.7 (see [`HapkeParams::default`]).
    pub w: f64,
    /// Hapke double-HG b in [0, 1) and c in [-1, 1]; default 0, 0 (isotropic). Single-term HG
    /// with asymmetry xi: `hg_b = |xi|`, `hg_c = 1` for xi < 0, -1 for xi > 0.
    pub hg_b: f64,
    pub hg_c: f64,
    /// Shadow-hiding amplitude (>= 0, default 0: off) and width (in [1e-6, 1], default 0.06).
    pub b0_sh: f64,
    pub h_sh: f64,
    /// Coherent-backscatter amplitude (>= 0, default 0: off) and width (in [1e-6, 1],
    /// default 0.06).
    pub b0_cb: f64,
    pub h_cb: f64,
    /// Mean slope angle of the macroscopic roughness, degrees, in [0, 90); default 0 (smooth).
    pub theta_bar_deg: f64,
    /// Porosity factor K >= 1; default 1 (none).
    pub porosity_k: f64,
}

impl Default for PhotometryConfig {
    fn default() -> Self {
        let h = HapkeParams::default();
        PhotometryConfig {
            law: "lambert".to_string(),
            preset: String::new(),
            albedo: 0.18,
            phase_b: 0.0,
            phase_c: 0.0,
            phase_d: 0.0,
            w: f64::from(h.w),
            hg_b: f64::from(h.hg_b),
            hg_c: f64::from(h.hg_c),
            b0_sh: f64::from(h.b0_sh),
            h_sh: f64::from(h.h_sh),
            b0_cb: f64::from(h.b0_cb),
            h_cb: f64::from(h.h_cb),
            theta_bar_deg: f64::from(h.theta_bar).to_degrees(),
            porosity_k: f64::from(h.porosity_k),
        }
    }
}

const LAWS: &[&str] = &["lambert", "lommel-seeliger", "mcewen", "hapke"];

/// Comet 67P/Churyumov-Gerasimenko: Fornasier et al. (2015), A&A 583, A30, Hapke (2012) fit
/// to OSIRIS NAC images at 649 nm (single-term HG xi = -0.42, no coherent backscatter). The
/// paper quotes a geometric albedo of about 6.5 %; these values give 5.8 % (numerically and by
/// Hapke's closed form), so the 6.5 % may belong to another of its fits.
const PRESET_67P: &str = r#"
law = "hapke"
w = 0.034
hg_b = 0.42
hg_c = 1.0
b0_sh = 2.25
h_sh = 0.061
b0_cb = 0.0
theta_bar_deg = 15.0
porosity_k = 1.0
"#;

/// Asteroid (101955) Bennu: Golish et al. (2021), Icarus, Lommel-Seeliger with exponential
/// phase function at 646 nm (geometric albedo about 0.044; `pi A / 2` = 0.042).
const PRESET_BENNU: &str = r#"
law = "lommel-seeliger"
albedo = 0.0270
phase_b = -3.395e-2
phase_c = 2.577e-4
phase_d = -1.579e-6
"#;

/// Asteroid (25143) Itokawa: w = 0.57 and theta_bar = 26 deg after Tatsumi et al. (2018) and
/// Kitazato et al. (2008). The phase function (single-term HG xi = -0.35) and the opposition
/// values (B0_SH = 0.87, h_SH = 0.01) are assumptions after Kitazato et al. (2008), not
/// checked against that source here.
const PRESET_ITOKAWA: &str = r#"
law = "hapke"
w = 0.57
hg_b = 0.35
hg_c = 1.0
b0_sh = 0.87
h_sh = 0.01
b0_cb = 0.0
theta_bar_deg = 26.0
porosity_k = 1.0
"#;

/// Asteroid (433) Eros from NEAR MSI: Hapke after Clark et al. (1999, Icarus 140, 53) and
/// Li et al. (2004, Icarus 172, 415), 760 nm: w = 0.33, single-term HG asymmetry -0.25,
/// shadow-hiding B0 = 1.4 and h = 0.022, roughness 28 deg. Taken as those papers are usually
/// quoted, not re-derived here (the import test renders Eros with it; the brightness scale is
/// fitted there, not asserted).
const PRESET_EROS: &str = r#"
law = "hapke"
w = 0.33
hg_b = 0.25
hg_c = 1.0
b0_sh = 1.4
h_sh = 0.022
b0_cb = 0.0
theta_bar_deg = 28.0
porosity_k = 1.0
"#;

/// Asteroid (162173) Ryugu from Hayabusa2 ONC-T v band: Hapke after Tatsumi et al. (2020,
/// A&A 639, A83): w = 0.040, single-term HG asymmetry -0.35, B0 = 0.98, h = 0.11, roughness
/// 28 deg (geometric albedo about 0.04). As usually quoted, not re-derived here.
const PRESET_RYUGU: &str = r#"
law = "hapke"
w = 0.040
hg_b = 0.35
hg_c = 1.0
b0_sh = 0.98
h_sh = 0.11
b0_cb = 0.0
theta_bar_deg = 28.0
porosity_k = 1.0
"#;

impl PhotometryConfig {
    /// Names of the presets, for error messages.
    pub const PRESETS: &'static [&'static str] = &["67p", "bennu", "itokawa", "eros", "ryugu"];

    /// The preset as a TOML table of `[photometry]` keys (e.g. `{"law": "hapke", "w": 0.034,
    /// ...}`); None for an unknown name. The scenario layer puts it UNDER the user's own keys,
    /// so any key the user sets wins.
    pub fn preset_table(name: &str) -> Option<toml::Table> {
        let src = match name {
            "67p" => PRESET_67P,
            "bennu" => PRESET_BENNU,
            "itokawa" => PRESET_ITOKAWA,
            "eros" => PRESET_EROS,
            "ryugu" => PRESET_RYUGU,
            _ => return None,
        };
        // The sources are constants of this file; a test parses every one of them.
        src.parse::<toml::Table>().ok()
    }

    /// Check every value and build the law. Errors: `Err((key, message))` where key is the
    /// dotted key, e.g. `("photometry.w", "expected a single-scattering albedo in (0, 1], got
    /// 1.5")`; unknown law or preset names list the valid ones.
    pub fn resolve(&self) -> std::result::Result<Photometry, (String, String)> {
        if !LAWS.contains(&self.law.as_str()) {
            return Err(err("law", format!("unknown law `{}`; expected one of: {}", self.law, LAWS.join(", "))));
        }
        if !self.preset.is_empty() && !Self::PRESETS.contains(&self.preset.as_str()) {
            let msg = format!(
                "unknown preset `{}`; expected one of: {} (or \"\" for none)",
                self.preset,
                Self::PRESETS.join(", ")
            );
            return Err(err("preset", msg));
        }
        check("albedo", self.albedo, (0.0..=1.0).contains(&self.albedo), "an albedo in [0, 1]")?;
        let phase = self.exp_phase()?;
        let hapke = self.hapke_params()?;
        Ok(match self.law.as_str() {
            "lambert" => Photometry::Lambert { albedo: self.albedo as f32 },
            "lommel-seeliger" => Photometry::LommelSeeliger { albedo: self.albedo as f32, phase },
            "mcewen" => Photometry::McEwen { albedo: self.albedo as f32, phase },
            _ => Photometry::Hapke(Hapke::new(hapke)),
        })
    }

    /// The checked [`ExpPhase`]: finite coefficients and f(g) <= 1000 on [0, 180] deg (a
    /// larger value means coefficients that are not per degree, or a sign slip).
    fn exp_phase(&self) -> std::result::Result<ExpPhase, (String, String)> {
        let coeffs = [("phase_b", self.phase_b), ("phase_c", self.phase_c), ("phase_d", self.phase_d)];
        for (key, v) in coeffs {
            check(key, v, v.is_finite(), "a finite coefficient (per degree)")?;
        }
        for g in (0..=180).map(f64::from) {
            let terms = [self.phase_b * g, self.phase_c * g * g, self.phase_d * g * g * g];
            if terms.iter().sum::<f64>() > 1000f64.ln() {
                // Blame the coefficient whose term is largest there.
                let worst = (0..3).max_by(|&a, &b| terms[a].total_cmp(&terms[b])).unwrap_or(0);
                let (key, v) = coeffs[worst];
                let msg = format!(
                    "the phase function exp(b g + c g^2 + d g^3) (g in degrees) exceeds 1000 at g = {g} deg; got {key} = {v}"
                );
                return Err(err(key, msg));
            }
        }
        Ok(ExpPhase { b: self.phase_b as f32, c: self.phase_c as f32, d: self.phase_d as f32 })
    }

    /// The checked Hapke parameters.
    fn hapke_params(&self) -> std::result::Result<HapkeParams, (String, String)> {
        let width = |v: f64| (1e-6..=1.0).contains(&v);
        let amplitude = |v: f64| v >= 0.0 && v.is_finite();
        check("w", self.w, self.w > 0.0 && self.w <= 1.0, "a single-scattering albedo in (0, 1]")?;
        check(
            "hg_b",
            self.hg_b,
            (0.0..1.0).contains(&self.hg_b),
            "a double Henyey-Greenstein b in [0, 1) (for a single-term HG with asymmetry xi, set \
             hg_b = |xi| and hg_c = 1 if xi < 0, -1 if xi > 0)",
        )?;
        check("hg_c", self.hg_c, (-1.0..=1.0).contains(&self.hg_c), "a double Henyey-Greenstein c in [-1, 1]")?;
        check("b0_sh", self.b0_sh, amplitude(self.b0_sh), "an opposition amplitude >= 0")?;
        check("h_sh", self.h_sh, width(self.h_sh), "an opposition width in [1e-6, 1]")?;
        check("b0_cb", self.b0_cb, amplitude(self.b0_cb), "an opposition amplitude >= 0")?;
        check("h_cb", self.h_cb, width(self.h_cb), "an opposition width in [1e-6, 1]")?;
        check(
            "theta_bar_deg",
            self.theta_bar_deg,
            (0.0..90.0).contains(&self.theta_bar_deg),
            "a mean slope angle in [0, 90) degrees",
        )?;
        check(
            "porosity_k",
            self.porosity_k,
            self.porosity_k >= 1.0 && self.porosity_k.is_finite(),
            "a porosity factor K >= 1 (1: no porosity correction)",
        )?;
        Ok(HapkeParams {
            w: self.w as f32,
            hg_b: self.hg_b as f32,
            hg_c: self.hg_c as f32,
            b0_sh: self.b0_sh as f32,
            h_sh: self.h_sh as f32,
            b0_cb: self.b0_cb as f32,
            h_cb: self.h_cb as f32,
            theta_bar: self.theta_bar_deg.to_radians() as f32,
            porosity_k: self.porosity_k as f32,
        })
    }
}

/// `(photometry.<key>, message)`.
fn err(key: &str, message: String) -> (String, String) {
    (format!("photometry.{key}"), message)
}

/// Ok when `ok` (which must be false for NaN), else "expected <what>, got <v>".
fn check(key: &str, v: f64, ok: bool, what: &str) -> std::result::Result<(), (String, String)> {
    if ok { Ok(()) } else { Err(err(key, format!("expected {what}, got {v}"))) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI as PI64;

    /// `(mu0, mu, cos g)` of a geometry given by i, e and the azimuth psi, in degrees.
    fn geom(i_deg: f64, e_deg: f64, psi_deg: f64) -> (f32, f32, f32) {
        let (i, e, psi) = (i_deg.to_radians(), e_deg.to_radians(), psi_deg.to_radians());
        let cos_g = i.cos() * e.cos() + i.sin() * e.sin() * psi.cos();
        (i.cos() as f32, e.cos() as f32, cos_g as f32)
    }

    /// Directional-hemispherical reflectance at incidence `i_deg`: the integral of brdf * mu
    /// over the outgoing hemisphere (midpoint rule in mu and azimuth, g from the geometry).
    fn hemispherical(law: &Photometry, i_deg: f64) -> f64 {
        let (n_mu, n_phi) = (400, 360);
        let (mu0, sin_i) = (i_deg.to_radians().cos(), i_deg.to_radians().sin());
        let mut sum = 0.0;
        for a in 0..n_mu {
            let mu = (a as f64 + 0.5) / n_mu as f64;
            let sin_e = (1.0 - mu * mu).sqrt();
            for b in 0..n_phi {
                let phi = (b as f64 + 0.5) * 2.0 * PI64 / n_phi as f64;
                let cos_g = mu0 * mu + sin_i * sin_e * phi.cos();
                sum += f64::from(law.brdf(mu0 as f32, mu as f32, cos_g as f32)) * mu;
            }
        }
        sum / n_mu as f64 * 2.0 * PI64 / n_phi as f64
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-30)
    }

    fn hapke(p: HapkeParams) -> Photometry {
        Photometry::Hapke(Hapke::new(p))
    }

    /// Textbook smooth Hapke (theta_bar = 0, single-term HG xi), in f64 with ln((1+x)/x).
    fn smooth_by_hand(p: &HapkeParams, xi: f64, mu0: f64, mu: f64, cos_g: f64) -> f64 {
        let w = f64::from(p.w);
        let k = f64::from(p.porosity_k);
        let gamma = (1.0 - w).sqrt();
        let r0 = (1.0 - gamma) / (1.0 + gamma);
        let h = |x: f64| 1.0 / (1.0 - w * x * (r0 + (1.0 - 2.0 * r0 * x) / 2.0 * ((1.0 + x) / x).ln()));
        let t = ((1.0 - cos_g) / (1.0 + cos_g)).sqrt();
        let b_sh = f64::from(p.b0_sh) / (1.0 + t / f64::from(p.h_sh));
        let x = t / f64::from(p.h_cb);
        let one_m_exp_over_x = if x > 0.0 { (1.0 - (-x).exp()) / x } else { 1.0 };
        let b_cb = f64::from(p.b0_cb) * (1.0 + one_m_exp_over_x) / (2.0 * (1.0 + x).powi(2));
        let pg = (1.0 - xi * xi) / (1.0 + 2.0 * xi * cos_g + xi * xi).powf(1.5);
        k * w / (4.0 * PI64) * mu0 / (mu0 + mu) * (pg * (1.0 + b_sh) + h(mu0 / k) * h(mu / k) - 1.0) * (1.0 + b_cb)
    }

    fn preset_67p() -> Photometry {
        merged("67p", "").resolve().unwrap()
    }

    /// The preset table under the user's keys, deserialized onto the defaults.
    fn merged(preset: &str, user: &str) -> PhotometryConfig {
        let mut table = PhotometryConfig::preset_table(preset).expect("known preset");
        for (k, v) in user.parse::<toml::Table>().unwrap() {
            table.insert(k, v);
        }
        table.insert("preset".into(), preset.into());
        table.try_into().expect("preset deserializes")
    }

    #[test]
    fn lambert_hemispherical_reflectance_is_the_albedo() {
        let a = 0.3;
        let law = Photometry::Lambert { albedo: a };
        for i in [0.0, 30.0, 60.0] {
            let rho = hemispherical(&law, i);
            eprintln!("Lambert A = {a}: hemispherical reflectance at i = {i} deg: {rho:.6}");
            assert!(rel(rho, f64::from(a)) < 0.005, "{rho}");
        }
        let r = law.reflectance(1.0, 1.0, 1.0);
        assert!(rel(f64::from(r), f64::from(a) / PI64) < 1e-6, "{r}");
        // r scales with mu0 and not with mu.
        assert!(rel(f64::from(law.reflectance(0.5, 0.2, 0.3)), 0.5 * f64::from(a) / PI64) < 1e-6);
    }

    #[test]
    fn lommel_seeliger_is_a_flat_disk_at_zero_phase() {
        let a = 0.027;
        let phase = ExpPhase { b: -3.395e-2, c: 2.577e-4, d: -1.579e-6 };
        let law = Photometry::LommelSeeliger { albedo: a, phase };
        for mu in [1.0, 0.8, 0.5, 0.2, 0.05, 0.001] {
            let r = law.reflectance(mu, mu, 1.0);
            assert!(rel(f64::from(r), f64::from(a) / 2.0) < 1e-6, "mu = {mu}: {r}");
        }
        // Off opposition the numerator is mu0: swapping mu0 and mu scales r by mu0 / mu.
        let (r1, r2) = (law.reflectance(0.8, 0.2, 0.5), law.reflectance(0.2, 0.8, 0.5));
        assert!(rel(f64::from(r1 / r2), 4.0) < 1e-5);
        let expect = f64::from(a) * f64::from(phase.eval(60.0)) * 0.8;
        assert!(rel(f64::from(r1), expect) < 1e-5, "{r1} vs {expect}");
    }

    #[test]
    fn mcewen_is_lommel_seeliger_at_zero_phase_and_tends_to_lambert() {
        let a = 0.2_f32;
        let phase = ExpPhase { b: -0.01, c: 0.0, d: 0.0 };
        let mc = Photometry::McEwen { albedo: a, phase };
        let ls = Photometry::LommelSeeliger { albedo: 2.0 * a / PI, phase };
        for mu in [1.0, 0.6, 0.3, 0.05] {
            let (x, y) = (mc.reflectance(mu, mu, 1.0), ls.reflectance(mu, mu, 1.0));
            assert!(rel(f64::from(x), f64::from(y)) < 1e-6, "{x} {y}");
        }
        assert!(rel(f64::from(mc.reflectance(1.0, 1.0, 1.0)), f64::from(a) / PI64) < 1e-6);
        // i = e = 70 deg: g from 0 to 140 deg. The excess over Lambert (same phase function)
        // is L (2 / (mu0 + mu) - 1), with L = exp(-g / 60 deg).
        let lambert = Photometry::Lambert { albedo: a };
        let mut last = f64::INFINITY;
        for psi in [0.0, 60.0, 120.0, 180.0] {
            let (mu0, mu, cg) = geom(70.0, 70.0, psi);
            let g = f64::from(cg).acos().to_degrees();
            let ratio = f64::from(mc.reflectance(mu0, mu, cg))
                / (f64::from(lambert.reflectance(mu0, mu, cg)) * f64::from(phase.eval(g as f32)));
            let expect = (-g / 60.0).exp() * (2.0 / f64::from(mu0 + mu) - 1.0);
            eprintln!("McEwen/Lambert - 1 at g = {g:.1} deg: {:.4}", ratio - 1.0);
            assert!(((ratio - 1.0) - expect).abs() < 1e-5, "g = {g}: {ratio}");
            assert!(ratio - 1.0 < last);
            last = ratio - 1.0;
        }
        assert!(last < 0.2, "at g = 140 deg McEwen should be within 20 % of Lambert: {last}");
    }

    #[test]
    fn exp_phase_bennu_at_30_deg() {
        let f = ExpPhase { b: -3.395e-2, c: 2.577e-4, d: -1.579e-6 };
        // -1.0185 + 0.23193 - 0.042633 = -0.829203; exp(-0.829203) = 0.436397
        let by_hand = (-3.395e-2_f64 * 30.0 + 2.577e-4 * 900.0 - 1.579e-6 * 27000.0).exp();
        assert!((by_hand - 0.436_397).abs() < 1e-6);
        assert!(rel(f64::from(f.eval(30.0)), by_hand) < 1e-6, "{}", f.eval(30.0));
        assert_eq!(f.eval(0.0), 1.0);
        assert_eq!(ExpPhase::default().eval(123.0), 1.0);
    }

    #[test]
    fn hapke_smooth_limit_is_exact() {
        let (b, c) = HapkeParams::single_hg(-0.3);
        let p = HapkeParams {
            w: 0.4,
            hg_b: b,
            hg_c: c,
            b0_sh: 1.2,
            h_sh: 0.05,
            b0_cb: 0.4,
            h_cb: 0.08,
            theta_bar: 0.0,
            porosity_k: 1.3,
        };
        let h = Hapke::new(p);
        let law = Photometry::Hapke(h);
        for (i, e, psi) in
            [(0.0, 0.0, 0.0), (30.0, 60.0, 40.0), (70.0, 10.0, 170.0), (85.0, 85.0, 90.0), (45.0, 45.0, 0.0)]
        {
            let (mu0, mu, cg) = geom(i, e, psi);
            assert_eq!(h.roughness(mu0, mu, cg), (mu0, mu, 1.0));
            let r = f64::from(law.reflectance(mu0, mu, cg));
            let expect = smooth_by_hand(&p, -0.3, f64::from(mu0), f64::from(mu), f64::from(cg));
            assert!(rel(r, expect) < 2e-5, "i {i} e {e} psi {psi}: {r} vs {expect}");
        }
    }

    #[test]
    fn hapke_roughness_is_continuous_at_zero_slope() {
        let base = HapkeParams { w: 0.5, hg_b: 0.3, hg_c: 0.5, b0_sh: 1.0, ..HapkeParams::default() };
        let smooth = hapke(base);
        let rough = hapke(HapkeParams { theta_bar: 0.01_f32.to_radians(), ..base });
        for i in [0.0, 20.0, 50.0, 80.0] {
            for e in [0.0, 25.0, 60.0, 85.0] {
                for psi in [0.0, 90.0, 180.0] {
                    let (mu0, mu, cg) = geom(i, e, psi);
                    let (a, b) = (smooth.reflectance(mu0, mu, cg), rough.reflectance(mu0, mu, cg));
                    assert!(rel(f64::from(b), f64::from(a)) < 1e-3, "i {i} e {e} psi {psi}: {b} vs {a}");
                }
            }
        }
    }

    /// Hapke (1984) roughness in f64, written branch by branch with angles as in the paper
    /// (eqs. 46-52), as an independent check of the one-formula f32 version.
    fn roughness_by_hand(theta: f64, i: f64, e: f64, psi: f64) -> (f64, f64, f64) {
        let tt = theta.tan();
        let chi = 1.0 / (1.0 + PI64 * tt * tt).sqrt();
        let e1 = |x: f64| (-2.0 / (PI64 * tt * x.tan())).exp();
        let e2 = |x: f64| (-1.0 / (PI64 * tt * tt * x.tan() * x.tan())).exp();
        let eta = |x: f64| chi * (x.cos() + x.sin() * tt * e2(x) / (2.0 - e1(x)));
        let f = (-2.0 * (psi / 2.0).tan()).exp();
        let s2 = (psi / 2.0).sin().powi(2);
        if i <= e {
            let den = 2.0 - e1(e) - psi / PI64 * e1(i);
            let mu0e = chi * (i.cos() + i.sin() * tt * (psi.cos() * e2(e) + s2 * e2(i)) / den);
            let mue = chi * (e.cos() + e.sin() * tt * (e2(e) - s2 * e2(i)) / den);
            let s = mue / eta(e) * i.cos() / eta(i) * chi / (1.0 - f + f * chi * i.cos() / eta(i));
            (mu0e, mue, s)
        } else {
            let den = 2.0 - e1(i) - psi / PI64 * e1(e);
            let mu0e = chi * (i.cos() + i.sin() * tt * (e2(i) - s2 * e2(e)) / den);
            let mue = chi * (e.cos() + e.sin() * tt * (psi.cos() * e2(i) + s2 * e2(e)) / den);
            let s = mue / eta(e) * i.cos() / eta(i) * chi / (1.0 - f + f * chi * e.cos() / eta(e));
            (mu0e, mue, s)
        }
    }

    #[test]
    fn hapke_roughness_matches_the_two_branch_form() {
        let theta = 20_f64.to_radians();
        let h = Hapke::new(HapkeParams { theta_bar: theta as f32, ..HapkeParams::default() });
        let mut worst = 0.0_f64;
        for i in [0.0, 10.0, 30.0, 50.0, 70.0, 85.0] {
            for e in [0.0, 5.0, 30.0, 55.0, 70.0, 88.0] {
                for psi in [0.0, 30.0, 90.0, 150.0, 180.0] {
                    let (mu0, mu, cg) = geom(i, e, psi);
                    let got = h.roughness(mu0, mu, cg);
                    // The reference takes the angles the f32 cosines stand for. Near psi = 0 at
                    // grazing angles psi is only known to ~5e-4 rad from f32 cosines, and S is
                    // steep there (f = 1 - psi): hence 1e-3 and not 1e-5.
                    let (mu0_, mu_, cg_) = (f64::from(mu0), f64::from(mu), f64::from(cg));
                    let sines = ((1.0 - mu0_ * mu0_) * (1.0 - mu_ * mu_)).sqrt().max(1e-12);
                    let psi_ = ((cg_ - mu0_ * mu_) / sines).clamp(-1.0, 1.0).acos();
                    let want = roughness_by_hand(theta, mu0_.acos(), mu_.acos(), psi_);
                    for (g, w) in [(got.0, want.0), (got.1, want.1), (got.2, want.2)] {
                        worst = worst.max(rel(f64::from(g), w));
                    }
                }
            }
        }
        eprintln!("roughness vs two-branch f64 form: worst relative difference {worst:.2e}");
        assert!(worst < 1e-3);
    }

    #[test]
    fn hapke_brdf_is_reciprocal_with_roughness() {
        let p = HapkeParams {
            w: 0.6,
            hg_b: 0.4,
            hg_c: 0.3,
            b0_sh: 1.5,
            h_sh: 0.05,
            b0_cb: 0.5,
            h_cb: 0.03,
            theta_bar: 25_f32.to_radians(),
            porosity_k: 1.5,
        };
        let law = hapke(p);
        let mut worst = 0.0_f64;
        let mut n = 0;
        for i in (0..=88).step_by(8).map(f64::from) {
            for e in (0..=88).step_by(8).map(f64::from) {
                for psi in (0..=180).step_by(30).map(f64::from) {
                    let (mu0, mu, cg) = geom(i, e, psi);
                    let (a, b) = (law.brdf(mu0, mu, cg), law.brdf(mu, mu0, cg));
                    assert!(a > 0.0);
                    worst = worst.max(rel(f64::from(a), f64::from(b)));
                    n += 1;
                }
            }
        }
        eprintln!("Hapke brdf reciprocity over {n} geometries (both branches): worst relative difference {worst:.2e}");
        assert!(worst < 1e-5);
        // r itself is not reciprocal: it carries the factor mu0.
        let (mu0, mu, cg) = geom(20.0, 70.0, 30.0);
        assert!(
            rel(f64::from(law.reflectance(mu0, mu, cg) / law.reflectance(mu, mu0, cg)), f64::from(mu0 / mu)) < 1e-5
        );
    }

    #[test]
    fn hapke_conserves_energy_for_white_isotropic_scatterers() {
        let law = hapke(HapkeParams { w: 1.0, ..HapkeParams::default() });
        for i in [0.0, 30.0, 60.0] {
            let rho = hemispherical(&law, i);
            eprintln!("Hapke w = 1, p = 1, smooth: hemispherical reflectance at i = {i} deg: {rho:.4}");
            assert!((rho - 1.0).abs() < 0.02, "i = {i}: {rho}");
        }
    }

    #[test]
    fn h_function_matches_chandrasekhar() {
        let h1 = h_function(1.0, 1.0, 1.0);
        eprintln!("H(1), w = 1: {h1:.4} (Chandrasekhar 2.9078)");
        assert!(rel(f64::from(h1), 2.9078) < 0.01, "{h1}");
        assert!((h_function(0.0, 1.0, 1.0) - 1.0).abs() < 1e-6);
        // w = 0.5: r0 = (1 - sqrt 0.5) / (1 + sqrt 0.5), textbook form at x = 0.5.
        let g = 0.5_f64.sqrt();
        let r0 = (1.0 - g) / (1.0 + g);
        let by_hand = 1.0 / (1.0 - 0.5 * 0.5 * (r0 + (1.0 - r0) / 2.0 * 3.0_f64.ln()));
        assert!(rel(f64::from(h_function(0.5, 0.5, r0 as f32)), by_hand) < 1e-6);
    }

    #[test]
    fn hapke_opposition_surges() {
        let (b, c) = HapkeParams::single_hg(-0.3);
        let base = HapkeParams { w: 0.3, hg_b: b, hg_c: c, h_sh: 0.05, ..HapkeParams::default() };
        let off = hapke(base);
        let on = hapke(HapkeParams { b0_sh: 1.0, ..base });
        let on2 = hapke(HapkeParams { b0_sh: 2.0, ..base });
        // Single-scattering term K w/(4 pi) mu0/(mu0+mu) p(g), single-term HG xi = -0.3.
        let single = |mu0: f64, mu: f64, cg: f64| {
            0.3 / (4.0 * PI64) * mu0 / (mu0 + mu) * (1.0 - 0.09) / (1.0 - 0.6 * cg + 0.09).powf(1.5)
        };
        // At g = 0 the surge multiplies the single-scattering term by 1 + B0.
        let d1 = f64::from(on.reflectance(0.8, 0.8, 1.0) - off.reflectance(0.8, 0.8, 1.0));
        let d2 = f64::from(on2.reflectance(0.8, 0.8, 1.0) - off.reflectance(0.8, 0.8, 1.0));
        assert!(rel(d1, single(0.8, 0.8, 1.0)) < 1e-4, "{d1} vs {}", single(0.8, 0.8, 1.0));
        assert!(rel(d2, 2.0 * single(0.8, 0.8, 1.0)) < 1e-4);
        // ... and its half-width is h: at g = 2 atan(h) (i = 36.9 deg, e = i + g) it is B0 / 2.
        let g = 2.0 * 0.05_f64.atan();
        let (mu0, mu, cg) = (0.8_f64, (0.8_f64.acos() + g).cos(), g.cos());
        let d = f64::from(
            on.reflectance(mu0 as f32, mu as f32, cg as f32) - off.reflectance(mu0 as f32, mu as f32, cg as f32),
        );
        assert!(rel(d, 0.5 * single(mu0, mu, cg)) < 1e-3, "{d} vs {}", 0.5 * single(mu0, mu, cg));
        // Coherent backscatter multiplies everything by 1 + B_C0 at g = 0.
        let cb = hapke(HapkeParams { b0_cb: 0.5, h_cb: 0.02, ..base });
        let ratio = cb.reflectance(0.6, 0.6, 1.0) / off.reflectance(0.6, 0.6, 1.0);
        assert!(rel(f64::from(ratio), 1.5) < 1e-5, "{ratio}");
        // and by 1 + B_CB(g) elsewhere: g = 3 deg, t / h = tan(1.5 deg) / 0.02.
        let x = 1.5_f64.to_radians().tan() / 0.02;
        let b_cb = 0.5 * (1.0 + (1.0 - (-x).exp()) / x) / (2.0 * (1.0 + x).powi(2));
        let cg = 3.0_f64.to_radians().cos() as f32;
        let ratio = cb.reflectance(0.6, 0.6, cg) / off.reflectance(0.6, 0.6, cg);
        assert!(rel(f64::from(ratio), 1.0 + b_cb) < 1e-5, "{ratio} vs {}", 1.0 + b_cb);
    }

    #[test]
    fn hapke_roughness_darkens_the_limb_at_large_phase() {
        let base = HapkeParams { w: 0.1, hg_b: 0.3, hg_c: 1.0, ..HapkeParams::default() };
        let smooth = hapke(base);
        // Along the photometric equator at g = 90 deg; e towards the bright limb.
        for theta in [15.0_f32, 30.0] {
            let rough = hapke(HapkeParams { theta_bar: theta.to_radians(), ..base });
            for e in [75.0, 80.0, 85.0] {
                let (mu0, mu, cg) = geom(e - 90.0, e, 0.0);
                let ratio = rough.reflectance(mu0, mu, cg) / smooth.reflectance(mu0, mu, cg);
                eprintln!("theta_bar {theta} deg, g = 90 deg, e = {e} deg: rough / smooth = {ratio:.3}");
                assert!(ratio < 0.9, "{ratio}");
            }
        }
    }

    #[test]
    fn every_law_is_finite_and_non_negative_everywhere() {
        let extreme = HapkeParams {
            w: 1.0,
            hg_b: 0.999,
            hg_c: 1.0,
            b0_sh: 5.0,
            h_sh: 1e-6,
            b0_cb: 2.0,
            h_cb: 1e-6,
            theta_bar: 89.9_f32.to_radians(),
            porosity_k: 10.0,
        };
        let laws = [
            Photometry::Lambert { albedo: 0.18 },
            merged("bennu", "").resolve().unwrap(),
            Photometry::McEwen { albedo: 0.5, phase: ExpPhase { b: -0.03, c: 2e-4, d: -1e-6 } },
            preset_67p(),
            merged("itokawa", "").resolve().unwrap(),
            hapke(extreme),
            hapke(HapkeParams { w: 1e-6, theta_bar: 60_f32.to_radians(), hg_c: -1.0, hg_b: 0.9, ..extreme }),
            hapke(HapkeParams { w: 1.0, ..HapkeParams::default() }),
        ];
        let mus = [-1.0, -0.0, 0.0, 1e-30, 1e-6, 1e-3, 0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.999, 1.0, 1.000_001, f32::NAN];
        let mut cgs: Vec<f32> = (0..=80).map(|k| -1.0 + k as f32 / 40.0).collect();
        cgs.extend([-1.000_001, 1.000_001, (1.0_f32).cos(), (PI - 1e-4).cos(), (1e-4_f32).cos(), f32::NAN]);
        let mut n = 0;
        for law in &laws {
            for &mu0 in &mus {
                for &mu in &mus {
                    for &cg in &cgs {
                        let (r, f) = (law.reflectance(mu0, mu, cg), law.brdf(mu0, mu, cg));
                        assert!(r.is_finite() && r >= 0.0, "{law:?} r({mu0}, {mu}, {cg}) = {r}");
                        assert!(f.is_finite() && f >= 0.0, "{law:?} brdf({mu0}, {mu}, {cg}) = {f}");
                        if !(mu0 > 0.0 && mu > 0.0) {
                            assert_eq!((r, f), (0.0, 0.0));
                        }
                        n += 1;
                    }
                }
            }
        }
        // Dense physically consistent grid near grazing for the rough laws.
        for law in &laws[3..] {
            for i in (0..=900).step_by(15).map(|k| f64::from(k) / 10.0) {
                for e in (0..=900).step_by(15).map(|k| f64::from(k) / 10.0) {
                    for psi in (0..=180).step_by(10).map(f64::from) {
                        let (mu0, mu, cg) = geom(i, e, psi);
                        let f = law.brdf(mu0, mu, cg);
                        assert!(f.is_finite() && f >= 0.0, "{law:?} i {i} e {e} psi {psi}: {f}");
                        n += 1;
                    }
                }
            }
        }
        eprintln!("{n} evaluations, all finite and >= 0");
    }

    #[test]
    fn preset_67p_geometric_albedo_matches_hapkes_closed_form() {
        // p = integral over the disk of I/F at g = 0, / pi R^2 = 2 int_0^1 pi r(mu, mu, 0) mu dmu.
        let law = preset_67p();
        let n = 2000;
        let p: f64 = (0..n)
            .map(|k| {
                let mu = (k as f64 + 0.5) / n as f64;
                2.0 * PI64 * f64::from(law.reflectance(mu as f32, mu as f32, 1.0)) * mu / n as f64
            })
            .sum();
        // Hapke (2012): p = w/8 [(1 + B0) p(0) - 1] + r0/2 (1 + r0/3) (K = 1, no B_CB; at
        // g = 0 the roughness correction is 1).
        let (w, xi, b0) = (0.034_f64, -0.42_f64, 2.25_f64);
        let p0 = (1.0 - xi * xi) / (1.0 + xi).powi(3);
        let r0 = (1.0 - (1.0 - w).sqrt()) / (1.0 + (1.0 - w).sqrt());
        let closed = w / 8.0 * ((1.0 + b0) * p0 - 1.0) + r0 / 2.0 * (1.0 + r0 / 3.0);
        eprintln!("67P preset: geometric albedo {p:.4}, Hapke's closed form {closed:.4}");
        assert!(rel(p, closed) < 0.01, "{p} vs {closed}");
    }

    #[test]
    fn defaults_resolve_to_lambert_0_18() {
        let cfg = PhotometryConfig::default();
        assert_eq!(cfg.resolve(), Ok(Photometry::Lambert { albedo: 0.18 }));
        // An empty [photometry] table is the default too.
        let empty: PhotometryConfig = toml::Table::new().try_into().unwrap();
        assert_eq!(empty, cfg);
        // law = "hapke" alone gives the documented Hapke defaults, I/F(0,0,0) about 0.18.
        let h = PhotometryConfig { law: "hapke".into(), ..cfg }.resolve().unwrap();
        assert_eq!(h, hapke(HapkeParams::default()));
        let i_over_f = PI * h.reflectance(1.0, 1.0, 1.0);
        assert!((i_over_f - 0.181).abs() < 0.001, "{i_over_f}");
    }

    #[test]
    fn eros_and_ryugu_presets_hold_the_published_values_the_readme_quotes() {
        // (w, hg_b, hg_c, b0_sh, h_sh, theta_bar_deg): single-term HG asymmetry xi < 0 is
        // hg_b = |xi| with hg_c = 1.
        for (name, want) in [("eros", [0.33, 0.25, 1.0, 1.4, 0.022, 28.0]), ("ryugu", [0.040, 0.35, 1.0, 0.98, 0.11, 28.0])] {
            let t = PhotometryConfig::preset_table(name).unwrap();
            assert_eq!(t["law"].as_str(), Some("hapke"), "{name}");
            let got: Vec<f64> = ["w", "hg_b", "hg_c", "b0_sh", "h_sh", "theta_bar_deg"]
                .iter()
                .map(|k| t[*k].as_float().unwrap())
                .collect();
            assert_eq!(got, want, "{name}");
        }
    }

    #[test]
    fn presets_deserialize_and_resolve_to_their_laws() {
        assert_eq!(PhotometryConfig::PRESETS, ["67p", "bennu", "itokawa", "eros", "ryugu"]);
        for name in PhotometryConfig::PRESETS {
            assert!(merged(name, "").resolve().is_ok(), "{name}");
        }
        assert_eq!(PhotometryConfig::preset_table("ceres"), None);

        let Photometry::Hapke(h) = preset_67p() else { panic!("67p is hapke") };
        let p = h.params();
        assert_eq!((p.w, p.hg_b, p.hg_c, p.b0_sh, p.h_sh, p.b0_cb), (0.034, 0.42, 1.0, 2.25, 0.061, 0.0));
        assert!((p.theta_bar - 15_f32.to_radians()).abs() < 1e-7 && p.porosity_k == 1.0);

        let bennu = merged("bennu", "").resolve().unwrap();
        let phase = ExpPhase { b: -3.395e-2, c: 2.577e-4, d: -1.579e-6 };
        assert_eq!(bennu, Photometry::LommelSeeliger { albedo: 0.027, phase });
        // Normal albedo pi A_LS / 2.
        assert!((PI * bennu.reflectance(1.0, 1.0, 1.0) - 0.0424).abs() < 1e-4);

        let Photometry::Hapke(h) = merged("itokawa", "").resolve().unwrap() else { panic!("itokawa is hapke") };
        let p = h.params();
        assert_eq!((p.w, p.hg_b, p.hg_c, p.b0_sh, p.h_sh), (0.57, 0.35, 1.0, 0.87, 0.01));
        assert!((p.theta_bar - 26_f32.to_radians()).abs() < 1e-7);

        // The user's keys win over the preset's.
        let Photometry::Hapke(h) = merged("67p", "w = 0.05\ntheta_bar_deg = 0.0").resolve().unwrap() else { panic!() };
        assert_eq!((h.params().w, h.params().theta_bar, h.params().b0_sh), (0.05, 0.0, 2.25));
        let ls = merged("bennu", "law = \"mcewen\"").resolve().unwrap();
        assert_eq!(ls, Photometry::McEwen { albedo: 0.027, phase });
    }

    #[test]
    fn bad_values_name_their_key() {
        let d = PhotometryConfig::default;
        let key = |c: PhotometryConfig| c.resolve().unwrap_err();
        let cases: Vec<(PhotometryConfig, &str)> = vec![
            (PhotometryConfig { albedo: -0.1, ..d() }, "photometry.albedo"),
            (PhotometryConfig { albedo: f64::NAN, ..d() }, "photometry.albedo"),
            (PhotometryConfig { w: 0.0, ..d() }, "photometry.w"),
            (PhotometryConfig { w: 1.5, ..d() }, "photometry.w"),
            (PhotometryConfig { theta_bar_deg: 90.0, ..d() }, "photometry.theta_bar_deg"),
            (PhotometryConfig { theta_bar_deg: -1.0, ..d() }, "photometry.theta_bar_deg"),
            (PhotometryConfig { h_sh: 0.0, ..d() }, "photometry.h_sh"),
            (PhotometryConfig { h_cb: -0.1, ..d() }, "photometry.h_cb"),
            (PhotometryConfig { b0_sh: -1.0, ..d() }, "photometry.b0_sh"),
            (PhotometryConfig { hg_b: -0.42, ..d() }, "photometry.hg_b"),
            (PhotometryConfig { hg_c: 1.5, ..d() }, "photometry.hg_c"),
            (PhotometryConfig { porosity_k: 0.5, ..d() }, "photometry.porosity_k"),
            (PhotometryConfig { phase_c: 0.1, ..d() }, "photometry.phase_c"),
            (PhotometryConfig { phase_b: f64::INFINITY, ..d() }, "photometry.phase_b"),
            (PhotometryConfig { law: "phong".into(), ..d() }, "photometry.law"),
            (PhotometryConfig { preset: "ceres".into(), ..d() }, "photometry.preset"),
        ];
        for (cfg, want) in cases {
            let (k, msg) = key(cfg.clone());
            assert_eq!(k, want, "{cfg:?}: {msg}");
            assert!(msg.starts_with("expected") || msg.starts_with("unknown") || msg.starts_with("the phase"), "{msg}");
        }
        let (_, msg) = key(PhotometryConfig { w: 1.5, ..d() });
        assert_eq!(msg, "expected a single-scattering albedo in (0, 1], got 1.5");
        let (_, msg) = key(PhotometryConfig { law: "phong".into(), ..d() });
        assert!(msg.contains("lambert, lommel-seeliger, mcewen, hapke"), "{msg}");
        let (_, msg) = key(PhotometryConfig { preset: "ceres".into(), ..d() });
        assert!(msg.contains("67p, bennu, itokawa"), "{msg}");
        let (_, msg) = key(PhotometryConfig { hg_b: -0.42, ..d() });
        assert!(msg.contains("single-term"), "{msg}");
        // Unknown keys are rejected by serde.
        let bad = "law = \"lambert\"\ncolour = 0.3".parse::<toml::Table>().unwrap();
        assert!(bad.try_into::<PhotometryConfig>().is_err());
    }
}
