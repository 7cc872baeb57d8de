//! Energy conservation of the photometric laws: the directional-hemispherical reflectance,
//! and the cap that keeps interreflection from creating light.
//!
//! `rho(mu0)` is the fraction of a collimated beam arriving at `cos i = mu0` that a law sends
//! back into the hemisphere: the integral of `brdf * mu` over the outgoing directions. A
//! physical surface has `rho <= 1` at every incidence. The empirical laws do not by
//! construction: Lommel-Seeliger with f(g) = 1 has `rho = 2 pi A [1 - mu0 ln(1 + 1/mu0)]`,
//! which tends to `2 pi A` at grazing incidence, so it creates light above `A = 1/(2 pi)`
//! (0.159; the default 0.18 reflects 1.13 times the light at grazing incidence); McEwen with
//! f(g) = 1 tends to 1.84 A (its Lommel-Seeliger part fades with phase, L = exp(-g / 60 deg),
//! so the often-quoted 4 A of L = 1 overstates it), so above A = 0.543; a phase function
//! falling with g raises both limits (Bennu's: Lommel-Seeliger up to 0.97). Hapke at w = 1
//! reflects 0.994 (its H-function approximation), but its opposition surges, porosity and
//! anisotropic single scattering on top of isotropic multiple scattering can pass 1 at high w.
//! The presets reflect at most 0.014 (67P), 0.028 (Bennu) and 0.20 (Itokawa).
//!
//! What regolith does with a law that passes 1 somewhere: the law is rendered as published
//! wherever it describes single scattering (sunlight scattered once towards the camera, at
//! every vertex of a path), and each bounce, which carries light that arrived at a vertex
//! from another surface along `wi`, is weighted by `brdf * 1 / max(1, rho(wi))`
//! ([`BounceScale`]). Light arriving from any direction then leaves with at most all of its
//! power, so a concave body can no longer gain energy by interreflection; laws with
//! `rho <= 1` everywhere (Lambert, the presets) are untouched, bit for bit.
//!
//! The integral is a midpoint rule in `t = sqrt(mu)` (points crowd towards grazing emission,
//! where `1 / (mu0 + mu)` is steep at small `mu0`) and in azimuth over [0, pi] (g, hence
//! every law, is even in azimuth), in f64: about 1e-5 of `rho` against the closed forms
//! (tested). Hand-written: it is a few lines, and no crate offers a reflectance integral.

use super::Photometry;

/// Points in `sqrt(mu)` and in azimuth on [0, pi].
const N_MU: usize = 160;
const N_PHI: usize = 72;

/// The incidences the largest `rho` is searched at: `mu0` from 1 to 1e-5, denser towards
/// grazing (where every law here has its largest `rho` unless its phase function rises).
fn incidence_grid() -> impl Iterator<Item = f64> {
    let linear = (0..10).map(|k| 1.0 - k as f64 / 10.0);
    let geometric = (0..=16).map(|k| 0.1 * 10f64.powf(-(k as f64) / 4.0));
    linear.chain(geometric)
}

impl Photometry {
    /// Directional-hemispherical reflectance at incidence `cos i = mu0` (in (0, 1]):
    /// `rho = integral over the outgoing hemisphere of brdf(mu0, mu, g) mu dOmega`. 1 means
    /// all the light that falls is sent back; Lambert gives its albedo at every `mu0`.
    pub fn directional_hemispherical(&self, mu0: f64) -> f64 {
        let sin_i = (1.0 - mu0 * mu0).max(0.0).sqrt();
        let mut sum = 0.0;
        for a in 0..N_MU {
            let t = (a as f64 + 0.5) / N_MU as f64;
            let mu = t * t;
            let sin_e = (1.0 - mu * mu).max(0.0).sqrt();
            let mut ring = 0.0;
            for b in 0..N_PHI {
                let phi = (b as f64 + 0.5) * std::f64::consts::PI / N_PHI as f64;
                let cos_g = mu0 * mu + sin_i * sin_e * phi.cos();
                ring += f64::from(self.brdf(mu0 as f32, mu as f32, cos_g as f32));
            }
            // d mu = 2 t dt; the azimuth integral is twice that over [0, pi].
            sum += ring * mu * 2.0 * t;
        }
        sum / N_MU as f64 * 2.0 * std::f64::consts::PI / N_PHI as f64
    }

    /// The largest directional-hemispherical reflectance over the incidences from normal to
    /// 89.9994 deg (`mu0` 1e-5), and the `mu0` where it occurs.
    pub fn max_directional_hemispherical(&self) -> (f64, f64) {
        incidence_grid()
            .map(|mu0| (self.directional_hemispherical(mu0), mu0))
            .fold((f64::NEG_INFINITY, 1.0), |best, x| if x.0 > best.0 { x } else { best })
    }
}

/// Knots of the [`BounceScale`] table, uniform in `sqrt(mu)` on [0, 1].
const SCALE_KNOTS: usize = 129;

/// How far above 1 a computed `rho` may be before the bounce weight is capped: the
/// quadrature's accuracy, so that Lambert at albedo 1 is never touched.
const QUADRATURE_TOLERANCE: f64 = 1e-4;

/// What a bounce weight is multiplied by so that no interreflection creates light:
/// `1 / max(1, rho(mu_i))`, `mu_i` the cosine of the direction the light arrives from (see
/// the module header). Exactly 1 for a law whose `rho` stays within 1 (no table then).
#[derive(Debug, Clone, PartialEq)]
pub struct BounceScale {
    /// `1 / max(1, rho)` at `mu = (k / (SCALE_KNOTS - 1))^2`; None: 1 everywhere.
    table: Option<Box<[f32]>>,
    /// The law's largest `rho` and the `mu0` where it occurs.
    pub max_reflectance: (f64, f64),
    /// The law's own albedo parameter: bounces at it take `table`.
    own: f32,
    /// `rho` at the other albedo parameters a surface has ([`Self::with_albedo_range`]).
    varied: Varied,
}

/// `rho` of a surface whose albedo parameter is not the law's own.
#[derive(Debug, Clone, PartialEq)]
enum Varied {
    /// No such surface, or none whose `rho` passes 1 (Lambert's is its albedo): weight 1.
    Unit,
    /// The empirical laws are linear in their albedo: `rho = A rho_1`, with `rho_1` (the law
    /// at albedo 1) at the [`SCALE_KNOTS`] knots.
    Linear(Box<[f32]>),
    /// Hapke is not: `rho` at [`W_KNOTS`] values of w evenly from `lo` by `step`, each at the
    /// [`GRID_KNOTS`] knots in `sqrt(mu)`.
    Grid { lo: f32, step: f32, rows: Vec<Box<[f32]>> },
}

/// Knots of the Hapke grid in w and in `sqrt(mu)`: 1,105 reflectance integrals (about 0.5 CPU-s),
/// built only when some albedo on the surface reflects more than it receives.
const W_KNOTS: usize = 17;
const GRID_KNOTS: usize = 65;

/// `f(mu)` at `n` knots uniform in `sqrt(mu)` on [0, 1] (rho is continuous at grazing
/// incidence: its value at 1e-6 stands for 0).
fn knots(n: usize, f: impl Fn(f64) -> f64) -> Box<[f32]> {
    (0..n)
        .map(|k| {
            let t = k as f64 / (n - 1) as f64;
            f((t * t).max(1e-6)) as f32
        })
        .collect()
}

/// `table` (knots uniform in `sqrt(mu)`) at `mu`, linear between the knots.
#[inline]
fn lookup(table: &[f32], mu: f32) -> f32 {
    let n = table.len();
    let x = mu.clamp(0.0, 1.0).sqrt() * (n - 1) as f32;
    let k = (x as usize).min(n - 2);
    let f = x - k as f32;
    table[k] + f * (table[k + 1] - table[k])
}

impl BounceScale {
    /// The scale for `law` (a few ms for a law with a table, nothing for Lambert).
    pub fn new(law: &Photometry) -> Self {
        let (own, varied) = (law.albedo(), Varied::Unit);
        if let Photometry::Lambert { albedo } = law {
            // rho = A exactly, and A <= 1 is checked when the law is resolved.
            return BounceScale { table: None, max_reflectance: (f64::from(*albedo), 1.0), own, varied };
        }
        let max_reflectance = law.max_directional_hemispherical();
        if max_reflectance.0 <= 1.0 + QUADRATURE_TOLERANCE {
            return BounceScale { table: None, max_reflectance, own, varied };
        }
        let table = knots(SCALE_KNOTS, |mu| 1.0 / law.directional_hemispherical(mu).max(1.0));
        BounceScale { table: Some(table), max_reflectance, own, varied }
    }

    /// The scale for a surface whose albedo parameter ([`Photometry::albedo_at`]) ranges over
    /// [`lo`, `hi`] around the law's own: tables of `rho` at those albedos when the brightest
    /// passes 1 somewhere (`rho` grows with the albedo, under Hapke as under the linear laws).
    pub fn with_albedo_range(mut self, law: &Photometry, lo: f32, hi: f32) -> Self {
        let passes = |l: &Photometry| l.max_directional_hemispherical().0 > 1.0 + QUADRATURE_TOLERANCE;
        self.varied = match law {
            Photometry::Lambert { .. } => Varied::Unit,
            _ if lo == self.own && hi == self.own => Varied::Unit,
            Photometry::Hapke(_) if !passes(&law.with_albedo(hi)) => Varied::Unit,
            Photometry::Hapke(_) => {
                use rayon::prelude::*;
                let step = (hi - lo) / (W_KNOTS - 1) as f32;
                let rows = (0..W_KNOTS)
                    .into_par_iter()
                    .map(|j| {
                        let at = law.with_albedo(lo + step * j as f32);
                        knots(GRID_KNOTS, |mu| at.directional_hemispherical(mu))
                    })
                    .collect();
                Varied::Grid { lo, step, rows }
            }
            _ => {
                let unit = law.with_albedo(1.0);
                let max_unit = unit.max_directional_hemispherical().0;
                if f64::from(hi) * max_unit <= 1.0 + QUADRATURE_TOLERANCE {
                    Varied::Unit
                } else {
                    Varied::Linear(knots(SCALE_KNOTS, |mu| unit.directional_hemispherical(mu)))
                }
            }
        };
        self
    }

    /// Whether any bounce is scaled (the law passes `rho = 1` somewhere).
    pub fn caps(&self) -> bool {
        self.table.is_some()
    }

    /// `1 / max(1, rho(mu_i))` for light arriving at `cos = mu_i` to the (shading) normal,
    /// linear in `sqrt(mu_i)` between the knots.
    #[inline]
    pub fn at(&self, mu_i: f32) -> f32 {
        let Some(table) = &self.table else { return 1.0 };
        lookup(table, mu_i)
    }

    /// [`Self::at`] for a surface whose albedo parameter is `albedo` ([`Photometry::albedo_at`]):
    /// `1 / max(1, rho(mu_i))` with that surface's `rho`; exactly [`Self::at`] at the law's own.
    #[inline]
    pub fn at_albedo(&self, mu_i: f32, albedo: f32) -> f32 {
        if albedo == self.own {
            return self.at(mu_i);
        }
        let rho = match &self.varied {
            Varied::Unit => return 1.0,
            Varied::Linear(unit) => albedo * lookup(unit, mu_i),
            Varied::Grid { lo, step, rows } => {
                let x = if *step > 0.0 { ((albedo - lo) / step).clamp(0.0, (W_KNOTS - 1) as f32) } else { 0.0 };
                let j = (x as usize).min(W_KNOTS - 2);
                let f = x - j as f32;
                let (a, b) = (lookup(&rows[j], mu_i), lookup(&rows[j + 1], mu_i));
                a + f * (b - a)
            }
        };
        1.0 / rho.max(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{ExpPhase, Hapke, HapkeParams, PhotometryConfig};
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn lambert_reflects_its_albedo_at_every_incidence() {
        let law = Photometry::Lambert { albedo: 0.7 };
        for mu0 in incidence_grid() {
            let rho = law.directional_hemispherical(mu0);
            assert!((rho / 0.7 - 1.0).abs() < 2e-5, "mu0 {mu0}: {rho}");
        }
        assert!(!BounceScale::new(&Photometry::Lambert { albedo: 1.0 }).caps());
    }

    #[test]
    fn lommel_seeliger_matches_its_closed_form_and_passes_one_above_1_over_2_pi() {
        let a = 0.1;
        let law = Photometry::LommelSeeliger { albedo: a as f32, phase: ExpPhase::default() };
        for mu0 in [1.0_f64, 0.5, 0.1, 0.01, 1e-3, 1e-5] {
            let closed = 2.0 * PI * a * (1.0 - mu0 * (1.0 + 1.0 / mu0).ln());
            let rho = law.directional_hemispherical(mu0);
            eprintln!("Lommel-Seeliger A = {a}, mu0 {mu0}: rho {rho:.6}, closed form {closed:.6}");
            assert!((rho / closed - 1.0).abs() < 2e-5, "mu0 {mu0}: {rho} vs {closed}");
        }
        // Its supremum is 2 pi A at grazing incidence: the largest physical A is 1/(2 pi).
        let (max, at) = law.max_directional_hemispherical();
        assert!(at <= 1e-5 && (max / (2.0 * PI * a) - 1.0).abs() < 1e-3, "{max} at {at}");
        let limit = |a: f32| BounceScale::new(&Photometry::LommelSeeliger { albedo: a, phase: ExpPhase::default() });
        assert!(!limit(0.159).caps() && limit(0.16).caps());
        // Bennu's phase function darkens the large phases that grazing incidence sees.
        let bennu = ExpPhase { b: -3.395e-2, c: 2.577e-4, d: -1.579e-6 };
        let (max, _) = Photometry::LommelSeeliger { albedo: 1.0, phase: bennu }.max_directional_hemispherical();
        eprintln!("Lommel-Seeliger with Bennu's phase function: rho <= 1 up to A = {:.3}", 1.0 / max);
        assert!((1.0 / max - 0.97).abs() < 0.005, "{max}");
    }

    #[test]
    fn mcewen_passes_one_above_0_543() {
        // At grazing incidence rho -> (A / pi) integral of [(1 - L) mu + 2 L] dOmega with
        // L = exp(-g / 60 deg), g = acos(sin e cos phi): by a fine f64 quadrature here, 1.8402 A.
        let (n_e, n_phi) = (2000, 2000);
        let mut by_hand = 0.0;
        for a in 0..n_e {
            let mu = (a as f64 + 0.5) / n_e as f64;
            let sin_e = (1.0 - mu * mu).sqrt();
            for b in 0..n_phi {
                let phi = (b as f64 + 0.5) * PI / n_phi as f64;
                let l = (-(sin_e * phi.cos()).acos().to_degrees() / 60.0).exp();
                by_hand += ((1.0 - l) * mu + 2.0 * l) / PI;
            }
        }
        by_hand *= 2.0 * PI / (n_e * n_phi) as f64;
        let law = Photometry::McEwen { albedo: 1.0, phase: ExpPhase::default() };
        let (max, at) = law.max_directional_hemispherical();
        eprintln!("McEwen A = 1: max rho {max:.4} at mu0 {at:.0e} (grazing limit by hand {by_hand:.4})");
        assert!((max / by_hand - 1.0).abs() < 2e-3, "{max} vs {by_hand}");
        assert!((1.0 / max - 0.543).abs() < 0.001, "largest physical albedo {}", 1.0 / max);
    }

    #[test]
    fn hapke_white_isotropic_is_conservative_to_its_h_function() {
        let law = Photometry::Hapke(Hapke::new(HapkeParams { w: 1.0, ..HapkeParams::default() }));
        let (max, at) = law.max_directional_hemispherical();
        eprintln!("Hapke w = 1, smooth, isotropic: max rho {max:.4} at mu0 {at:.0e}");
        assert!((max - 1.0).abs() < 0.01, "{max}");
        // A wide strong shadow-hiding surge on top of w = 1 passes 1.
        let surge = HapkeParams { w: 1.0, b0_sh: 5.0, h_sh: 1.0, ..HapkeParams::default() };
        let (max, _) = Photometry::Hapke(Hapke::new(surge)).max_directional_hemispherical();
        assert!(max > 2.0, "{max}");
    }

    #[test]
    fn the_presets_reflect_far_less_than_they_receive() {
        for (preset, most) in [("67p", 0.02), ("bennu", 0.03), ("itokawa", 0.21)] {
            let mut t = PhotometryConfig::preset_table(preset).unwrap();
            t.insert("preset".into(), preset.into());
            let law = t.try_into::<PhotometryConfig>().unwrap().resolve().unwrap();
            let scale = BounceScale::new(&law);
            let (max, at) = scale.max_reflectance;
            eprintln!("preset {preset}: largest directional-hemispherical reflectance {max:.4} at mu0 {at:.0e}");
            assert!(max < most && !scale.caps(), "{preset}: {max}");
        }
    }

    /// Total power leaving per unit power arriving from `mu_i`, with the bounce weight as the
    /// integrator applies it: `integral of brdf(wi, wo) scale(mu_i) mu_o dOmega_o`.
    fn scattered_fraction(law: &Photometry, scale: &BounceScale, mu_i: f64) -> f64 {
        law.directional_hemispherical(mu_i) * f64::from(scale.at(mu_i as f32))
    }

    #[test]
    fn bounces_at_every_albedo_a_surface_has_return_no_more_light_than_arrives() {
        // (law, the smallest and largest factor on its albedo over the surface).
        let surge = HapkeParams { w: 0.5, b0_sh: 5.0, h_sh: 1.0, ..HapkeParams::default() };
        let cases = [
            (Photometry::LommelSeeliger { albedo: 0.1, phase: ExpPhase::default() }, 0.2, 4.0),
            (Photometry::McEwen { albedo: 0.3, phase: ExpPhase::default() }, 0.5, 3.0),
            (Photometry::Hapke(Hapke::new(surge)), 0.1, 20.0),
            (Photometry::Lambert { albedo: 0.18 }, 0.1, 10.0),
        ];
        for (law, lo, hi) in &cases {
            let scale = BounceScale::new(law).with_albedo_range(law, law.albedo_at(*lo), law.albedo_at(*hi));
            let mut worst = 0.0f64;
            for j in 0..9 {
                // Factors spread geometrically over the range, between the Hapke grid's knots too.
                let factor = lo * (hi / lo).powf((j as f32 + 0.37) / 8.37);
                let albedo = law.albedo_at(factor);
                let at = law.with_albedo(albedo);
                for k in 0..64 {
                    let t = (k as f64 + 0.5) / 64.0;
                    let mu_i = (t * t).max(1e-6);
                    let rho = at.directional_hemispherical(mu_i);
                    let weight = scale.at_albedo(mu_i as f32, albedo);
                    worst = worst.max(rho * f64::from(weight));
                    if rho < 0.99 {
                        assert_eq!(weight, 1.0, "{law:?} at factor {factor}, mu_i {mu_i}: rho {rho}");
                    }
                }
            }
            eprintln!("{law:?}, factors {lo} to {hi}: a bounce returns at most {worst:.5}");
            assert!(worst <= 1.0 + 2e-3, "{law:?}: {worst}");
            if !matches!(law, Photometry::Lambert { .. }) {
                assert!(worst > 0.99, "{law:?}: the cap should bind at the brightest albedo: {worst}");
            }
            // The law's own albedo takes the law's own table, bit for bit.
            for mu in [0.0, 0.01, 0.3, 1.0] {
                assert_eq!(scale.at_albedo(mu, law.albedo()).to_bits(), BounceScale::new(law).at(mu).to_bits());
            }
        }
    }

    #[test]
    fn hapke_reflects_more_as_its_single_scattering_albedo_grows() {
        // What the bounce tables of a varying albedo rely on: rho at the brightest is the largest.
        for base in [
            HapkeParams { w: 0.5, b0_sh: 5.0, h_sh: 1.0, ..HapkeParams::default() },
            HapkeParams { w: 0.5, hg_b: 0.4, hg_c: 0.6, theta_bar: 0.4, porosity_k: 1.8, ..HapkeParams::default() },
        ] {
            for mu0 in [1.0, 0.3, 0.01] {
                let rho: Vec<f64> = (1..=10)
                    .map(|k| Photometry::Hapke(Hapke::new(HapkeParams { w: k as f32 / 10.0, ..base })))
                    .map(|l| l.directional_hemispherical(mu0))
                    .collect();
                assert!(rho.windows(2).all(|w| w[1] > w[0]), "{base:?} at mu0 {mu0}: {rho:?}");
            }
        }
    }

    #[test]
    fn capped_bounces_never_return_more_light_than_arrives() {
        let laws = [
            Photometry::LommelSeeliger { albedo: 0.18, phase: ExpPhase::default() },
            Photometry::LommelSeeliger { albedo: 0.5, phase: ExpPhase::default() },
            Photometry::McEwen { albedo: 1.0, phase: ExpPhase::default() },
            Photometry::Hapke(Hapke::new(HapkeParams { w: 1.0, b0_sh: 5.0, h_sh: 1.0, ..HapkeParams::default() })),
            Photometry::Hapke(Hapke::new(HapkeParams { w: 1.0, porosity_k: 2.0, ..HapkeParams::default() })),
        ];
        for law in &laws {
            let scale = BounceScale::new(law);
            assert!(scale.caps(), "{law:?}");
            let mut worst = 0.0f64;
            // Between the knots too (odd multiples of half a knot step in sqrt(mu)).
            for k in 0..128 {
                let t = (k as f64 + 0.5) / 128.0;
                let mu_i = (t * t).max(1e-6);
                let rho = law.directional_hemispherical(mu_i);
                let got = scattered_fraction(law, &scale, mu_i);
                worst = worst.max(got);
                // Where the law conserves energy, the bounce is the law's own weight.
                if rho < 0.99 {
                    assert_eq!(scale.at(mu_i as f32), 1.0, "{law:?} at mu_i {mu_i}: rho {rho}");
                }
            }
            eprintln!("{law:?}: largest rho {:.4}, capped bounce returns at most {worst:.5}", scale.max_reflectance.0);
            assert!(worst <= 1.0 + 2e-3, "{law:?}: {worst}");
            assert!(worst > 0.99, "the cap should leave the bounce at rho = 1 where it binds: {worst}");
        }
    }
}
