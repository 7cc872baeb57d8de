//! Hapke's (1984) macroscopic roughness: a surface whose unresolved facets tilt with a mean
//! slope theta_bar scatters as the smooth law seen at effective cosines, times a shadowing
//! function S: `r_rough(i, e, g) = r(mu0e, mue, g) S(i, e, g)`. Hapke's law carries it
//! ([`super::Hapke`]); [`super::Photometry::Shadowed`] puts S alone on any law, which is how
//! craters and boulders too small for the geometry still darken what they shadow
//! (`crate::body::unresolved`). Conventions as in the module doc ([`super`]); angles in radians.

use std::f32::consts::{FRAC_1_PI, PI};

use super::MU_MIN;

/// The roughness of mean slope theta_bar (radians, in [0, pi/2)), its constants computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MacroRoughness {
    tan_theta: f32,
    /// chi(theta_bar) = 1 / sqrt(1 + pi tan^2 theta_bar).
    chi: f32,
    /// E1(x) = exp(-e1_k cot x), e1_k = 2 / (pi tan theta_bar).
    e1_k: f32,
    /// E2(x) = exp(-e2_k cot^2 x), e2_k = 1 / (pi tan^2 theta_bar).
    e2_k: f32,
}

impl MacroRoughness {
    /// The roughness of mean slope `theta_bar` (radians; the caller clamps it to [0, pi/2)).
    pub fn new(theta_bar: f32) -> Self {
        let tan_theta = theta_bar.tan();
        // Only used when tan_theta > 0 (the smooth case skips the roughness correction).
        let (e1_k, e2_k) =
            if tan_theta > 0.0 { (2.0 / (PI * tan_theta), 1.0 / (PI * tan_theta * tan_theta)) } else { (0.0, 0.0) };
        MacroRoughness { tan_theta, chi: 1.0 / (1.0 + PI * tan_theta * tan_theta).sqrt(), e1_k, e2_k }
    }

    /// The mean slope theta_bar, radians.
    pub fn theta_bar(&self) -> f32 {
        self.tan_theta.atan()
    }

    /// The effective cosines `(mu0e, mue)` and the shadowing `S` of a lit, visible geometry.
    #[inline]
    pub fn effective(&self, mu0: f32, mu: f32, cos_g: f32) -> (f32, f32, f32) {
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

/// The mean slope of two independent roughness scales together, radians: their mean slopes'
/// tangents add in quadrature (the Gaussian slope distributions Hapke assumes add variances:
/// the mean square tangent of Hapke's distribution is pi tan^2 theta_bar).
pub fn combined_theta_bar(a: f32, b: f32) -> f32 {
    a.tan().hypot(b.tan()).atan()
}

/// Hapke (1984) eta(x): the effective cosine at psi = 0, the normaliser of S.
#[inline]
fn eta(chi: f32, tan_t: f32, cos_x: f32, sin_x: f32, e1: f32, e2: f32) -> f32 {
    chi * (cos_x + sin_x * tan_t * e2 / (2.0 - e1))
}

/// `tan(x / 2)` from `cos x`, finite at `x = pi` (where it is about 1.4e15).
#[inline]
pub(super) fn tan_half(cos_x: f32) -> f32 {
    ((1.0 - cos_x) / (1.0 + cos_x).max(1e-30)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slopes_combine_in_quadrature_of_their_tangents() {
        let (a, b) = (20_f32.to_radians(), 30_f32.to_radians());
        let c = combined_theta_bar(a, b);
        assert!((c.tan() - (a.tan().powi(2) + b.tan().powi(2)).sqrt()).abs() < 1e-6);
        assert!((combined_theta_bar(a, 0.0) - a).abs() < 1e-6);
        assert!((MacroRoughness::new(a).theta_bar() - a).abs() < 1e-6);
        assert_eq!(MacroRoughness::new(0.0).effective(0.3, 0.6, 0.5), (0.3, 0.6, 1.0));
    }
}
