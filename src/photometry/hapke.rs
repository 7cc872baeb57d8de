//! Hapke's law (2012 form, with Hapke 1984 macroscopic roughness): the parameters as a user
//! states them ([`HapkeParams`]) and the law built from them once ([`Hapke`]). Conventions as
//! in the module doc ([`super`]): `r` in 1/sr, `mu0 = cos i`, `mu = cos e`, `cos_g` the phase
//! angle's cosine; angles in radians.

use std::f32::consts::PI;

use super::roughness::{MacroRoughness, tan_half};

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
    /// The Hapke (1984) macroscopic roughness of `theta_bar`.
    roughness: MacroRoughness,
}

impl Hapke {
    /// Builds the law, clamping each parameter into its valid range (see [`HapkeParams`]) so
    /// that evaluation stays finite whatever is passed; [`PhotometryConfig::resolve`] rejects
    /// out-of-range values before they get here. NaN becomes the lower bound.
    ///
    /// [`PhotometryConfig::resolve`]: super::PhotometryConfig::resolve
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
        Hapke {
            params: p,
            w_back: 0.5 * (1.0 + p.hg_c),
            w_fwd: 0.5 * (1.0 - p.hg_c),
            r0: r0_of(p.w),
            roughness: MacroRoughness::new(p.theta_bar),
        }
    }

    /// The parameters in use (after clamping).
    pub fn params(&self) -> &HapkeParams {
        &self.params
    }

    /// `r` for a lit, visible geometry (`mu0`, `mu` in [MU_MIN, 1], `cos_g` in [-1, 1]) with
    /// the single-scattering albedo `w` (in [0, 1]): the law's own, or a surface's whose
    /// albedo varies; the law's own `w` takes the r0 computed once.
    #[inline]
    pub(super) fn eval_with_w(&self, w: f32, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        let p = &self.params;
        let r0 = if w == p.w { self.r0 } else { r0_of(w.clamp(0.0, 1.0)) };
        let t = tan_half(cos_g);
        let (mu0e, mue, s) = self.roughness(mu0, mu, cos_g);
        let k = p.porosity_k;
        let single = self.particle_phase(cos_g) * (1.0 + shadow_hiding(p.b0_sh, p.h_sh, t));
        let multiple = h_function(mu0e / k, w, r0) * h_function(mue / k, w, r0) - 1.0;
        let cb = 1.0 + coherent_backscatter(p.b0_cb, p.h_cb, t);
        k * w / (4.0 * PI) * mu0e / (mu0e + mue) * (single + multiple) * cb * s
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
        self.roughness.effective(mu0, mu, cos_g)
    }
}

/// Hapke's r0 = (1 - gamma) / (1 + gamma), gamma = sqrt(1 - w), the diffusive reflectance.
#[inline]
fn r0_of(w: f32) -> f32 {
    let gamma = (1.0 - w).sqrt();
    (1.0 - gamma) / (1.0 + gamma)
}

/// `x` clamped to [lo, hi]; NaN becomes `lo`.
fn clamp_or_low(x: f32, lo: f32, hi: f32) -> f32 {
    if x.is_nan() { lo } else { x.clamp(lo, hi) }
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

#[cfg(test)]
mod tests {
    use super::super::Photometry;
    use super::super::tests::{geom, hapke, hemispherical, rel};
    use super::*;
    use std::f64::consts::PI as PI64;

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
}
