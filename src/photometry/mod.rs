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
//!
//! Files: this one holds the enum and its dispatch; `empirical` the Lambert, Lommel-Seeliger
//! and McEwen laws and their phase function; `hapke` Hapke's law; `roughness` Hapke's (1984)
//! macroscopic roughness, which Hapke's law carries and whose shadowing function
//! [`Photometry::Shadowed`] puts on any law; `config` the `[photometry]` table and its mission
//! presets; `energy` the cap that keeps interreflection from creating light.

mod config;
mod empirical;
mod energy;
mod hapke;
mod roughness;

pub use config::PhotometryConfig;
pub use empirical::ExpPhase;
pub use energy::BounceScale;
pub use hapke::{Hapke, HapkeParams};
pub use roughness::MacroRoughness;

/// Smallest `mu0`, `mu` used once a geometry is known to be lit and visible: keeps every
/// quotient finite at grazing angles while changing `r` there by less than `1e-6 A`.
const MU_MIN: f32 = 1e-6;

/// The photometric law of a surface.
#[derive(Debug, Clone, PartialEq)]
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
    /// A law shadowed by relief the geometry leaves out: `law` times Hapke's (1984) shadowing
    /// function S of the relief's mean slope ([`MacroRoughness`]); the law keeps its own
    /// cosines (it describes the ground between the features, its own roughness included).
    /// Built by [`Photometry::with_shadowing`], never named in a scenario.
    Shadowed { law: Box<Photometry>, shadowing: MacroRoughness },
}

impl Photometry {
    /// Bidirectional reflectance `r` (1/sr). `cos_g` is the cosine of the phase angle between
    /// the directions to the light and to the viewer. 0 when `mu0 <= 0` or `mu <= 0`.
    #[inline]
    pub fn reflectance(&self, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        self.reflectance_with(self.albedo(), mu0, mu, cos_g)
    }

    /// `r / mu0`, the BRDF (1/sr); 0 when `mu0 <= 0` or `mu <= 0`.
    #[inline]
    pub fn brdf(&self, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        self.brdf_with(self.albedo(), mu0, mu, cos_g)
    }

    /// The law's albedo parameter: `A` of Lambert, Lommel-Seeliger and McEwen, Hapke's `w`.
    #[inline]
    pub fn albedo(&self) -> f32 {
        match self {
            Photometry::Lambert { albedo }
            | Photometry::LommelSeeliger { albedo, .. }
            | Photometry::McEwen { albedo, .. } => *albedo,
            Photometry::Hapke(h) => h.params().w,
            Photometry::Shadowed { law, .. } => law.albedo(),
        }
    }

    /// The law without the shadowing of unresolved relief ([`Photometry::Shadowed`]).
    #[inline]
    pub fn unshadowed(&self) -> &Photometry {
        match self {
            Photometry::Shadowed { law, .. } => law.unshadowed(),
            law => law,
        }
    }

    /// The albedo parameter of a surface whose albedo is `factor` (>= 0) times the law's:
    /// `A factor`, at most 1 (the range of `photometry.albedo`), for the empirical laws; for
    /// Hapke the odds `w / (1 - w)` times `factor`, which is `w factor` for a dark surface and
    /// stays inside (0, 1) for any factor. Exactly the law's own parameter at `factor` = 1.
    #[inline]
    pub fn albedo_at(&self, factor: f32) -> f32 {
        let own = self.albedo();
        if factor == 1.0 {
            return own;
        }
        let factor = factor.max(0.0);
        match self.unshadowed() {
            Photometry::Hapke(_) => {
                let odds = own * factor;
                let w = odds / (1.0 - own + odds);
                if w.is_finite() { w } else { own.min(1.0) }
            }
            _ => (own * factor).min(1.0),
        }
    }

    /// [`Self::reflectance`] of the surface whose albedo parameter is `albedo` (from
    /// [`Self::albedo_at`]) in place of the law's own; bit for bit the same at the law's own.
    #[inline]
    pub fn reflectance_with(&self, albedo: f32, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        // Also false for NaN inputs.
        if !(mu0 > 0.0 && mu > 0.0) {
            return 0.0;
        }
        let mu0 = mu0.clamp(MU_MIN, 1.0);
        let mu = mu.clamp(MU_MIN, 1.0);
        let cos_g = cos_g.clamp(-1.0, 1.0);
        let r = match self {
            Photometry::Lambert { .. } => empirical::lambert(albedo, mu0),
            Photometry::LommelSeeliger { phase, .. } => empirical::lommel_seeliger(albedo, phase, mu0, mu, cos_g),
            Photometry::McEwen { phase, .. } => empirical::mcewen(albedo, phase, mu0, mu, cos_g),
            Photometry::Hapke(h) => h.eval_with_w(albedo, mu0, mu, cos_g),
            Photometry::Shadowed { law, shadowing } => {
                let (_, _, s) = shadowing.effective(mu0, mu, cos_g);
                law.reflectance_with(albedo, mu0, mu, cos_g) * s
            }
        };
        // A parameter set built by hand with a negative albedo must not emit negative light;
        // `max` also maps a NaN to 0.
        r.max(0.0)
    }

    /// This law shadowed by unresolved relief of mean slope `theta_bar` (radians): a second
    /// shadowing combines with an earlier one ([`roughness::combined_theta_bar`]). 0 (or NaN)
    /// leaves the law as it is.
    pub fn with_shadowing(self, theta_bar: f32) -> Photometry {
        if theta_bar.is_nan() || theta_bar <= 0.0 {
            return self;
        }
        let limit = 89.9_f32.to_radians();
        match self {
            Photometry::Shadowed { law, shadowing } => {
                let theta = roughness::combined_theta_bar(shadowing.theta_bar(), theta_bar).min(limit);
                Photometry::Shadowed { law, shadowing: MacroRoughness::new(theta) }
            }
            law => Photometry::Shadowed { law: Box::new(law), shadowing: MacroRoughness::new(theta_bar.min(limit)) },
        }
    }

    /// [`Self::brdf`] with the albedo parameter `albedo` (see [`Self::reflectance_with`]).
    #[inline]
    pub fn brdf_with(&self, albedo: f32, mu0: f32, mu: f32, cos_g: f32) -> f32 {
        if !(mu0 > 0.0 && mu > 0.0) {
            return 0.0;
        }
        self.reflectance_with(albedo, mu0, mu, cos_g) / mu0.clamp(MU_MIN, 1.0)
    }

    /// The law with its albedo parameter set to `albedo` (a [`Self::albedo_at`] value): what
    /// [`Self::reflectance_with`] evaluates, as a law of its own (for the energy tables).
    pub fn with_albedo(&self, albedo: f32) -> Photometry {
        match self {
            Photometry::Lambert { .. } => Photometry::Lambert { albedo },
            Photometry::LommelSeeliger { phase, .. } => Photometry::LommelSeeliger { albedo, phase: *phase },
            Photometry::McEwen { phase, .. } => Photometry::McEwen { albedo, phase: *phase },
            Photometry::Hapke(h) => Photometry::Hapke(Hapke::new(HapkeParams { w: albedo, ..*h.params() })),
            Photometry::Shadowed { law, shadowing } => {
                Photometry::Shadowed { law: Box::new(law.with_albedo(albedo)), shadowing: *shadowing }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    //! The helpers here serve the tests of every law's file.
    use super::*;
    use std::f32::consts::PI;
    use std::f64::consts::PI as PI64;

    /// `(mu0, mu, cos g)` of a geometry given by i, e and the azimuth psi, in degrees.
    pub(super) fn geom(i_deg: f64, e_deg: f64, psi_deg: f64) -> (f32, f32, f32) {
        let (i, e, psi) = (i_deg.to_radians(), e_deg.to_radians(), psi_deg.to_radians());
        let cos_g = i.cos() * e.cos() + i.sin() * e.sin() * psi.cos();
        (i.cos() as f32, e.cos() as f32, cos_g as f32)
    }

    /// Directional-hemispherical reflectance at incidence `i_deg`: the integral of brdf * mu
    /// over the outgoing hemisphere (midpoint rule in mu and azimuth, g from the geometry).
    pub(super) fn hemispherical(law: &Photometry, i_deg: f64) -> f64 {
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

    pub(super) fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-30)
    }

    pub(super) fn hapke(p: HapkeParams) -> Photometry {
        Photometry::Hapke(Hapke::new(p))
    }

    pub(super) fn preset_67p() -> Photometry {
        merged("67p", "").resolve().unwrap()
    }

    /// The preset table under the user's keys, deserialized onto the defaults.
    pub(super) fn merged(preset: &str, user: &str) -> PhotometryConfig {
        let mut table = PhotometryConfig::preset_table(preset).expect("known preset");
        for (k, v) in user.parse::<toml::Table>().unwrap() {
            table.insert(k, v);
        }
        table.insert("preset".into(), preset.into());
        table.try_into().expect("preset deserializes")
    }

    /// Lambert, Lommel-Seeliger (Bennu), McEwen and Hapke (67P, Itokawa) at ordinary values.
    fn one_of_each_law() -> Vec<Photometry> {
        vec![
            Photometry::Lambert { albedo: 0.18 },
            merged("bennu", "").resolve().unwrap(),
            Photometry::McEwen { albedo: 0.5, phase: ExpPhase { b: -0.03, c: 2e-4, d: -1e-6 } },
            preset_67p(),
            merged("itokawa", "").resolve().unwrap(),
        ]
    }

    #[test]
    fn a_surface_albedo_factor_scales_the_albedo_parameter() {
        for law in &one_of_each_law() {
            let own = law.albedo();
            // Factor 1 is the law itself, bit for bit, in every geometry.
            assert_eq!(law.albedo_at(1.0).to_bits(), own.to_bits());
            for (mu0, mu, cg) in [(1.0, 1.0, 1.0), (0.3, 0.8, 0.2), (0.05, 0.9, -0.5)] {
                assert_eq!(law.reflectance_with(own, mu0, mu, cg).to_bits(), law.reflectance(mu0, mu, cg).to_bits());
                assert_eq!(law.brdf_with(own, mu0, mu, cg).to_bits(), law.brdf(mu0, mu, cg).to_bits());
                // Another albedo is the law built with it.
                let a = law.albedo_at(1.7);
                let (x, y) = (law.reflectance_with(a, mu0, mu, cg), law.with_albedo(a).reflectance(mu0, mu, cg));
                assert!(rel(f64::from(x), f64::from(y)) < 1e-6, "{law:?}: {x} {y}");
            }
            let grows = [0.0, 0.1, 0.5, 2.0, 10.0, 1e6].map(|f| law.albedo_at(f));
            assert!(
                grows.windows(2).all(|w| w[1] >= w[0]) && grows.iter().all(|a| (0.0..=1.0).contains(a)),
                "{grows:?}"
            );
        }
        // The empirical laws: A factor, at most 1; the r they give is linear in it.
        let l = Photometry::Lambert { albedo: 0.18 };
        assert_eq!((l.albedo_at(2.0), l.albedo_at(10.0), l.albedo_at(0.0)), (0.36, 1.0, 0.0));
        assert!(
            rel(f64::from(l.reflectance_with(0.36, 0.5, 0.5, 0.5)), 2.0 * f64::from(l.reflectance(0.5, 0.5, 0.5)))
                < 1e-6
        );
        // Hapke: the odds w / (1 - w) times the factor: w factor while w is small, inside (0, 1).
        let h = preset_67p();
        let w = f64::from(h.albedo());
        for f in [0.5_f64, 2.0, 4.0] {
            let got = f64::from(h.albedo_at(f as f32));
            assert!(rel(got / (1.0 - got), f * w / (1.0 - w)) < 1e-5, "{got}");
            assert!((got / (w * f) - 1.0).abs() < 0.11, "dark surface: about w factor, {got} vs {}", w * f);
        }
        assert!(h.albedo_at(1e4) < 1.0 && h.albedo_at(1e4) > 0.99);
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
        let mut laws = one_of_each_law();
        laws.extend([
            hapke(extreme),
            hapke(HapkeParams { w: 1e-6, theta_bar: 60_f32.to_radians(), hg_c: -1.0, hg_b: 0.9, ..extreme }),
            hapke(HapkeParams { w: 1.0, ..HapkeParams::default() }),
            Photometry::Lambert { albedo: 0.18 }.with_shadowing(60_f32.to_radians()),
            preset_67p().with_shadowing(89.9_f32.to_radians()),
        ]);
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
    fn shadowing_darkens_a_law_and_leaves_it_where_nothing_is_hidden() {
        let law = merged("bennu", "").resolve().unwrap();
        let shadowed = law.clone().with_shadowing(25_f32.to_radians());
        assert_eq!(law.clone().with_shadowing(0.0), law);
        // Nothing hidden at opposition (i = e, psi = 0): S = 1; elsewhere S < 1, most at
        // grazing light and large phase.
        let (mu0, mu, cg) = geom(50.0, 50.0, 0.0);
        assert!(rel(f64::from(shadowed.reflectance(mu0, mu, cg)), f64::from(law.reflectance(mu0, mu, cg))) < 1e-5);
        let mut last = 1.0;
        for i in [0.0, 30.0, 60.0, 80.0] {
            let (mu0, mu, cg) = geom(i, 0.0, 0.0);
            let ratio = shadowed.reflectance(mu0, mu, cg) / law.reflectance(mu0, mu, cg);
            eprintln!("theta_bar 25 deg, e = 0, i = {i} deg: shadowed / bare = {ratio:.4}");
            assert!(ratio <= last + 1e-6 && ratio <= 1.0 + 1e-6, "{ratio}");
            last = ratio;
        }
        assert!(last < 0.9);
        // A second fold combines with the first in quadrature of the tangents.
        let twice = shadowed.with_shadowing(25_f32.to_radians());
        let Photometry::Shadowed { shadowing, .. } = &twice else { panic!("{twice:?}") };
        assert!((shadowing.theta_bar().tan() - 2f32.sqrt() * 25_f32.to_radians().tan()).abs() < 1e-5);
    }
}
