//! An optically thin dust coma about the nucleus: a steady isotropic outflow, so the dust's
//! number density falls as 1/r^2 from the body centre (body frame, km), lit by parallel
//! sunlight and scattering it once.
//!
//! Its activity is A'Hearn et al.'s (1984) Afrho at phase 0. A full line of sight at projected
//! distance rho through such a coma has I/F(rho) = Afrho Phi(alpha) / (8 rho) (so the mean in
//! an aperture of radius rho is Afrho / (4 rho): Afrho = 4 rho <I/F>). Since the integral of
//! ds / (rho^2 + s^2) over the whole line is pi / rho, the I/F scattered per km of path at
//! distance r is
//!
//! ```text
//! d(I/F)/ds = Afrho Phi(alpha) / (8 pi r^2)
//! ```
//!
//! Energy: radiance scattered per km of path is F sigma_s p(theta) with p the phase function
//! normalised over the sphere, so d(I/F)/ds = pi sigma_s p. With Phi normalised at phase 0,
//! p = Phi / (4 pi <Phi>) (<Phi> its mean over the sphere), so the scattering coefficient is
//! sigma_s = Afrho <Phi> / (2 pi r^2) and the extinction coefficient sigma_s / omega, omega the
//! grains' single-scattering albedo. Radiation pressure (the sunward asymmetry) is left out.

pub mod config;
pub mod jets;
pub mod phase;

use std::f64::consts::PI;

use glam::DVec3;

pub use config::ComaConfig;
use jets::Jet;
use phase::DustPhase;

/// The coma of one run, body frame, km.
#[derive(Debug, Clone, PartialEq)]
pub struct Coma {
    /// A'Hearn's Afrho at phase 0, km.
    pub afrho_km: f64,
    pub phase: DustPhase,
    /// Single-scattering albedo of the grains, (0, 1].
    pub single_scattering_albedo: f64,
    /// Mean of the phase function over the sphere (`phase.sphere_mean()`).
    phase_mean: f64,
    /// Whether the coma's light lights the nucleus (comet shine; on unless switched off).
    pub comet_shine: bool,
    /// The isotropic outflow's angular density, in units of a coma without jets (1 without
    /// jets): its light is this times [`Self::if_coefficient_km`]'s.
    pub background: f64,
    /// The jets ([`jets`]), whose densities are in the same units.
    pub jets: Vec<Jet>,
    /// The jets' activity while their source is dark, a share of the day's.
    pub night_activity: f64,
}

impl Coma {
    pub fn new(afrho_km: f64, phase: DustPhase, single_scattering_albedo: f64) -> Self {
        Coma {
            afrho_km,
            phase,
            single_scattering_albedo,
            phase_mean: phase.sphere_mean(),
            comet_shine: true,
            background: 1.0,
            jets: Vec::new(),
            night_activity: 0.0,
        }
    }

    /// The coma with comet shine on or off.
    pub fn with_comet_shine(mut self, on: bool) -> Self {
        self.comet_shine = on;
        self
    }

    /// The coma with `jets`, the isotropic part's angular density `background` and the jets'
    /// night activity `night_activity` ([`jets::densities`]). The extinction stays the
    /// isotropic closed form of the whole coma: the jets' dust dims light as if it were
    /// spread evenly over the directions (their optical depth is taken to be small).
    pub fn with_jets(mut self, background: f64, jets: Vec<Jet>, night_activity: f64) -> Self {
        self.background = background;
        self.jets = jets;
        self.night_activity = night_activity;
        self
    }

    /// I/F scattered per km of path at distance `r_km` from the body centre at phase angle 0,
    /// km^-1: the coefficient times 1 / r^2 of [`Self::if_per_km`].
    #[inline]
    pub fn if_coefficient_km(&self) -> f64 {
        self.afrho_km / (8.0 * PI)
    }

    /// I/F scattered towards the observer per km of path at `r_km` from the body centre and
    /// phase angle `alpha_rad`, km^-1 (no shadow, no extinction).
    pub fn if_per_km(&self, r_km: f64, alpha_rad: f64) -> f64 {
        self.if_coefficient_km() * self.phase.at(alpha_rad) / (r_km * r_km)
    }

    /// Scattering coefficient at `r_km`, km^-1: Afrho <Phi> / (2 pi r^2).
    pub fn scattering_per_km(&self, r_km: f64) -> f64 {
        self.afrho_km * self.phase_mean / (2.0 * PI * r_km * r_km)
    }

    /// Extinction coefficient at `r_km`, km^-1: the scattering over the single-scattering albedo.
    pub fn extinction_per_km(&self, r_km: f64) -> f64 {
        self.scattering_per_km(r_km) / self.single_scattering_albedo
    }

    /// Extinction optical depth along `p + s d` (body frame, km; `d` unit) for s in [a, b]
    /// (b may be infinite).
    #[inline]
    pub fn optical_depth(&self, p: DVec3, d: DVec3, a: f64, b: f64) -> f64 {
        self.extinction_per_km(1.0) * inverse_square_integral(p, d, a, b)
    }

    /// The share of light that crosses `p + s d`, s in [a, b], unscattered and unabsorbed.
    #[inline]
    pub fn transmittance(&self, p: DVec3, d: DVec3, a: f64, b: f64) -> f64 {
        (-self.optical_depth(p, d, a, b)).exp()
    }
}

/// A line `p + s d` (body frame, km; `d` unit) set up once for the 1/r^2 integrals along it:
/// its closest approach to the origin, from which the angle atan((s - s_c) / rho) of any
/// parameter follows; segments between two such angles share them.
#[derive(Debug, Clone, Copy)]
pub struct InverseSquareLine {
    sc: f64,
    rho: f64,
}

impl InverseSquareLine {
    pub fn new(p: DVec3, d: DVec3) -> Self {
        let (sc, rho) = closest(p, d);
        InverseSquareLine { sc, rho }
    }

    /// The angle atan((s - s_c) / rho) of parameter `s` (infinite: pi/2), rad.
    #[inline]
    pub fn angle(&self, s: f64) -> f64 {
        angle(s, self.sc, self.rho)
    }

    /// The segment between the parameters whose angles are `t0` <= `t1` ([`Self::angle`]).
    #[inline]
    pub fn segment(&self, t0: f64, t1: f64) -> InverseSquareSegment {
        InverseSquareSegment { sc: self.sc, rho: self.rho, t0, t1 }
    }
}

/// A line `p + s d` (body frame, km; `d` unit) over [a, b] set up once for the 1/r^2 integrals
/// along it: the integral, a point drawn from it and the integral up to that point share the
/// two angles atan((s - s_c) / rho) of its ends.
#[derive(Debug, Clone, Copy)]
pub struct InverseSquareSegment {
    sc: f64,
    rho: f64,
    t0: f64,
    t1: f64,
}

impl InverseSquareSegment {
    pub fn new(p: DVec3, d: DVec3, a: f64, b: f64) -> Self {
        let line = InverseSquareLine::new(p, d);
        line.segment(line.angle(a), line.angle(b))
    }

    /// The integral of ds / |p + s d|^2 over the segment, km^-1.
    #[inline]
    pub fn integral(&self) -> f64 {
        ((self.t1 - self.t0) / self.rho).max(0.0)
    }

    /// A point of the segment drawn with density proportional to 1 / r^2 from `u` in [0, 1):
    /// its parameter s, and the integral from the segment's start to it.
    #[inline]
    pub fn sample(&self, u: f64) -> (f64, f64) {
        let t = self.t0 + u * (self.t1 - self.t0);
        (self.sc + self.rho * t.tan(), (t - self.t0) / self.rho)
    }
}

/// Closest approach of the line `p + s d` (unit `d`) to the origin: (s there, its distance).
/// The distance is kept from falling to zero (a line through the centre) at 1e-9 of |p|.
#[inline]
fn closest(p: DVec3, d: DVec3) -> (f64, f64) {
    let sc = -p.dot(d);
    let rho = (p + d * sc).length().max(1e-9 * p.length()).max(f64::MIN_POSITIVE);
    (sc, rho)
}

/// The angle atan((s - s_c) / rho) of parameter `s` on the line, in [-pi/2, pi/2].
#[inline]
fn angle(s: f64, sc: f64, rho: f64) -> f64 {
    if s == f64::INFINITY { 0.5 * PI } else { ((s - sc) / rho).atan() }
}

/// The integral of ds / |p + s d|^2 over [a, b] (unit `d`; b may be infinite), km^-1:
/// (atan((b - s_c) / rho) - atan((a - s_c) / rho)) / rho, taken as one atan2 of the difference
/// so that a segment far from the closest approach (both angles near pi/2) keeps its digits.
pub fn inverse_square_integral(p: DVec3, d: DVec3, a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() || b <= a {
        return 0.0;
    }
    let (sc, rho) = closest(p, d);
    let (x0, x1) = (a - sc, b - sc);
    let diff = if b == f64::INFINITY {
        rho.atan2(x0) // pi/2 - atan(x0 / rho)
    } else {
        (rho * (x1 - x0)).atan2(rho * rho + x0 * x1)
    };
    diff / rho
}

/// A parameter in [a, b] drawn with density proportional to 1 / |p + s d|^2 from `u` in
/// [0, 1): uniform in the angle atan((s - s_c) / rho), so s = s_c + rho tan(angle).
pub fn sample_inverse_square(p: DVec3, d: DVec3, a: f64, b: f64, u: f64) -> f64 {
    let (sc, rho) = closest(p, d);
    let (t0, t1) = (angle(a, sc, rho), angle(b, sc, rho));
    let t = t0 + u * (t1 - t0);
    (sc + rho * t.tan()).clamp(a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integral of 1/|p + s d|^2 over [a, b] by the midpoint rule on `n` steps.
    fn numeric(p: DVec3, d: DVec3, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        (0..n).map(|i| 1.0 / (p + d * (a + (i as f64 + 0.5) * h)).length_squared()).sum::<f64>() * h
    }

    #[test]
    fn the_line_integral_matches_quadrature_and_the_full_line_is_pi_over_rho() {
        let p = DVec3::new(-40.0, 3.0, 1.0);
        let d = DVec3::new(1.0, 0.1, -0.05).normalize();
        for (a, b) in [(0.0, 20.0), (10.0, 80.0), (60.0, 300.0), (0.0, 1.0)] {
            let (closed, quad) = (inverse_square_integral(p, d, a, b), numeric(p, d, a, b, 200_000));
            assert!((closed / quad - 1.0).abs() < 1e-8, "[{a}, {b}]: {closed} vs {quad}");
        }
        // The whole line at rho: pi / rho; a half line from the closest point: pi / (2 rho).
        let (sc, rho) = closest(p, d);
        let full = inverse_square_integral(p, d, -1e12, f64::INFINITY);
        assert!((full * rho / PI - 1.0).abs() < 1e-9, "{full}");
        assert!((inverse_square_integral(p, d, sc, f64::INFINITY) * rho / (0.5 * PI) - 1.0).abs() < 1e-12);
        // Far out along the line, where the angles are both near pi/2: 1/x0 - 1/x1 holds.
        let far = inverse_square_integral(DVec3::new(0.0, 1e-3, 0.0), DVec3::X, 1e4, 2e4);
        assert!((far / (1e-4 - 0.5e-4) - 1.0).abs() < 1e-9, "{far}");
    }

    #[test]
    fn a_segment_agrees_with_the_line_integral() {
        let p = DVec3::new(-30.0, 2.0, 0.5);
        let d = DVec3::new(1.0, 0.05, 0.0).normalize();
        for (a, b) in [(0.0, 50.0), (0.0, f64::INFINITY), (5.0, 28.0)] {
            let seg = InverseSquareSegment::new(p, d, a, b);
            assert!((seg.integral() / inverse_square_integral(p, d, a, b) - 1.0).abs() < 1e-10);
            for u in [0.1, 0.5, 0.93] {
                let (s, part) = seg.sample(u);
                assert!((s - sample_inverse_square(p, d, a, b, u)).abs() < 1e-9 * (1.0 + s.abs()));
                assert!((part / inverse_square_integral(p, d, a, s) - 1.0).abs() < 1e-9, "{u}");
            }
        }
    }

    #[test]
    fn samples_follow_the_inverse_square_density() {
        // The share of samples in [a, m] equals the integral's share, for any m.
        let p = DVec3::new(-30.0, 2.0, 0.0);
        let d = DVec3::X;
        let (a, b) = (0.0, 50.0);
        let n = 100_000;
        let s: Vec<f64> = (0..n).map(|i| sample_inverse_square(p, d, a, b, (i as f64 + 0.5) / n as f64)).collect();
        assert!(s.iter().all(|x| (a..=b).contains(x)));
        for m in [10.0, 28.0, 30.0, 33.0, 45.0] {
            let share = s.iter().filter(|x| **x < m).count() as f64 / n as f64;
            let want = inverse_square_integral(p, d, a, m) / inverse_square_integral(p, d, a, b);
            assert!((share - want).abs() < 2e-5, "{m}: {share} vs {want}");
        }
        // To infinity as well.
        let far = sample_inverse_square(p, d, 0.0, f64::INFINITY, 0.999_999);
        assert!(far > 1e4, "{far}");
    }

    #[test]
    fn the_local_if_gives_afrho_over_eight_rho_on_a_full_line() {
        // Afrho 100 m; line at rho = 5 km: I/F = Afrho / (8 rho) = 0.1 / 40 at phase 0.
        let coma = Coma::new(0.1, DustPhase::Isotropic, 1.0);
        let p = DVec3::new(-1e9, 5.0, 0.0);
        let column = coma.if_coefficient_km() * inverse_square_integral(p, DVec3::X, 0.0, f64::INFINITY);
        assert!((column / (0.1 / 40.0) - 1.0).abs() < 1e-7, "{column}");
        // And at 60 deg through Henyey-Greenstein, times Phi(60 deg).
        let hg = Coma::new(0.1, DustPhase::HenyeyGreenstein { g: 0.3 }, 1.0);
        assert!((hg.if_per_km(5.0, 1.0) / coma.if_per_km(5.0, 1.0) - hg.phase.at(1.0)).abs() < 1e-12);
    }

    #[test]
    fn scattered_light_over_the_sphere_is_the_scattering_coefficient_times_omega_over_extinction() {
        // Energy at a point: the radiance scattered per km into all directions, integrated
        // over the sphere, is F sigma_s = F omega sigma_ext. In I/F units (L = F (I/F) / pi):
        // (1 / pi) integral of d(I/F)/ds dOmega = omega sigma_ext. Each phase function, on a
        // 2000 x 1 (the phase angle is the polar angle about the Sun) midpoint grid.
        for (phase, omega) in [
            (DustPhase::Isotropic, 1.0),
            (DustPhase::HenyeyGreenstein { g: 0.7 }, 0.3),
            (DustPhase::HenyeyGreenstein { g: -0.4 }, 0.5),
            (DustPhase::SchleicherMarcus, 0.1),
        ] {
            let coma = Coma::new(0.05, phase, omega);
            let r = 3.0;
            let n = 200_000;
            let h = PI / n as f64;
            let scattered: f64 = (0..n)
                .map(|i| {
                    let alpha = (i as f64 + 0.5) * h;
                    coma.if_per_km(r, alpha) * 2.0 * PI * alpha.sin() * h
                })
                .sum::<f64>()
                / PI;
            let removed = coma.extinction_per_km(r);
            assert!((scattered / (omega * removed) - 1.0).abs() < 1e-4, "{phase:?}: {scattered} vs {removed}");
        }
    }
}
