//! Dust phase functions of the coma, each normalised to 1 at phase angle 0 (the convention of
//! Afrho, A'Hearn et al. 1984), with the mean over the sphere of directions that turns the
//! scattered I/F into a scattering cross-section (energy: [`super::Coma`]).
//!
//! The phase angle alpha is the angle Sun - dust - observer; the scattering angle is
//! pi - alpha, so forward scattering (g > 0) brightens the coma at large phase.

use std::f64::consts::PI;

/// The scenario's `coma.phase_function`, closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DustPhase {
    /// The same in every direction: Phi = 1.
    Isotropic,
    /// Henyey and Greenstein (1941) with asymmetry `g` (> 0 forward), divided by its value at
    /// phase 0: Phi(alpha) = (1 + g)^3 / (1 + g^2 + 2 g cos alpha)^(3/2).
    HenyeyGreenstein { g: f64 },
    /// The Halley-Marcus composite of Schleicher and Marcus (Lowell Observatory, 2010; used by
    /// Schleicher and Bair 2011, AJ 141, 177): Schleicher et al.'s (1998, Icarus 132, 397)
    /// Halley curve at small phase joined to Marcus's (2007, ICQ 29, 39) Henyey-Greenstein fit
    /// at mid and large phase. Taken as their table at every degree, 0 to 180 (values as
    /// published on Schleicher's page and carried by sbpy's `phase_HalleyMarcus`), linear in
    /// between.
    SchleicherMarcus,
}

/// The Halley-Marcus composite at phase 0, 1, ..., 180 deg (normalised to 1 at 0).
const HALLEY_MARCUS: [f64; 181] = [
    1.0000, 0.9596, 0.9217, 0.8859, 0.8522, 0.8205, 0.7906, 0.7624, 0.7358, 0.7107, 0.6871, 0.6647, 0.6436, 0.6237,
    0.6049, 0.5872, 0.5704, 0.5546, 0.5396, 0.5255, 0.5122, 0.4996, 0.4877, 0.4765, 0.4659, 0.4559, 0.4465, 0.4377,
    0.4293, 0.4215, 0.4142, 0.4073, 0.4009, 0.3949, 0.3893, 0.3840, 0.3792, 0.3747, 0.3706, 0.3668, 0.3634, 0.3603,
    0.3575, 0.3540, 0.3509, 0.3482, 0.3458, 0.3438, 0.3421, 0.3407, 0.3397, 0.3389, 0.3385, 0.3383, 0.3385, 0.3389,
    0.3396, 0.3405, 0.3418, 0.3432, 0.3450, 0.3470, 0.3493, 0.3518, 0.3546, 0.3576, 0.3609, 0.3645, 0.3683, 0.3724,
    0.3768, 0.3815, 0.3865, 0.3917, 0.3973, 0.4032, 0.4094, 0.4159, 0.4228, 0.4300, 0.4376, 0.4456, 0.4540, 0.4627,
    0.4720, 0.4816, 0.4918, 0.5024, 0.5136, 0.5253, 0.5375, 0.5504, 0.5638, 0.5780, 0.5928, 0.6084, 0.6247, 0.6419,
    0.6599, 0.6788, 0.6987, 0.7196, 0.7416, 0.7648, 0.7892, 0.8149, 0.8420, 0.8706, 0.9008, 0.9327, 0.9664, 1.0021,
    1.0399, 1.0799, 1.1223, 1.1673, 1.2151, 1.2659, 1.3200, 1.3776, 1.4389, 1.5045, 1.5744, 1.6493, 1.7294, 1.8153,
    1.9075, 2.0066, 2.1132, 2.2281, 2.3521, 2.4861, 2.6312, 2.7884, 2.9592, 3.1450, 3.3474, 3.5685, 3.8104, 4.0755,
    4.3669, 4.6877, 5.0418, 5.4336, 5.8682, 6.3518, 6.8912, 7.4948, 8.1724, 8.9355, 9.7981, 10.777, 11.891, 13.166,
    14.631, 16.322, 18.283, 20.570, 23.252, 26.418, 30.177, 34.672, 40.086, 46.659, 54.704, 64.637, 77.015, 92.587,
    112.37, 137.75, 170.60, 213.48, 269.73, 343.59, 439.89, 562.92, 713.63, 884.48, 1053.3, 1182.2, 1231.2,
];

impl DustPhase {
    /// The scenario's name (`isotropic`, `hg`, `schleicher-marcus`) and `coma.g`; None for an
    /// unknown name.
    pub fn from_name(name: &str, g: f64) -> Option<Self> {
        match name {
            "isotropic" => Some(DustPhase::Isotropic),
            "hg" => Some(DustPhase::HenyeyGreenstein { g }),
            "schleicher-marcus" => Some(DustPhase::SchleicherMarcus),
            _ => None,
        }
    }

    /// Phi at phase angle `alpha_rad` in [0, pi], 1 at 0.
    #[inline]
    pub fn at(&self, alpha_rad: f64) -> f64 {
        match *self {
            DustPhase::Isotropic => 1.0,
            DustPhase::HenyeyGreenstein { g } => {
                (1.0 + g).powi(3) / (1.0 + g * g + 2.0 * g * alpha_rad.cos()).max(0.0).powf(1.5)
            }
            DustPhase::SchleicherMarcus => {
                let deg = alpha_rad.to_degrees().clamp(0.0, 180.0);
                let i = (deg as usize).min(179);
                let f = deg - i as f64;
                HALLEY_MARCUS[i] * (1.0 - f) + HALLEY_MARCUS[i + 1] * f
            }
        }
    }

    /// The mean of Phi over the sphere of directions, (1 / 4 pi) integral of Phi dOmega =
    /// (1/2) integral_0^pi Phi(alpha) sin(alpha) dalpha: exact for each form (the table's
    /// segments are linear in alpha, integrated in closed form).
    pub fn sphere_mean(&self) -> f64 {
        match *self {
            DustPhase::Isotropic => 1.0,
            // 1 / (4 pi p_HG(pi)) with p_HG(pi) = (1 - g^2) / (4 pi (1 + g)^3).
            DustPhase::HenyeyGreenstein { g } => (1.0 + g).powi(2) / (1.0 - g),
            DustPhase::SchleicherMarcus => {
                // integral of (a + b x) sin x = -(a + b x) cos x + b sin x.
                let step = PI / 180.0;
                let mut sum = 0.0;
                for i in 0..180 {
                    let (x0, x1) = (i as f64 * step, (i + 1) as f64 * step);
                    let b = (HALLEY_MARCUS[i + 1] - HALLEY_MARCUS[i]) / step;
                    let a = HALLEY_MARCUS[i] - b * x0;
                    let prim = |x: f64| -(a + b * x) * x.cos() + b * x.sin();
                    sum += prim(x1) - prim(x0);
                }
                0.5 * sum
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (1/2) integral of Phi sin over [0, pi] by Simpson's rule on `n` intervals.
    fn simpson_mean(p: &DustPhase, n: usize) -> f64 {
        let h = PI / n as f64;
        let f = |x: f64| p.at(x) * x.sin();
        let mut s = f(0.0) + f(PI);
        for i in 1..n {
            s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        0.5 * s * h / 3.0
    }

    #[test]
    fn every_form_is_one_at_phase_zero() {
        for p in [
            DustPhase::Isotropic,
            DustPhase::HenyeyGreenstein { g: 0.6 },
            DustPhase::HenyeyGreenstein { g: -0.3 },
            DustPhase::SchleicherMarcus,
        ] {
            assert!((p.at(0.0) - 1.0).abs() < 1e-12, "{p:?}");
        }
    }

    #[test]
    fn the_sphere_means_match_quadrature() {
        // Simpson on 3600 intervals (20 per table segment) against the closed forms.
        for p in [
            DustPhase::Isotropic,
            DustPhase::HenyeyGreenstein { g: 0.6 },
            DustPhase::HenyeyGreenstein { g: -0.3 },
            DustPhase::SchleicherMarcus,
        ] {
            let (closed, quad) = (p.sphere_mean(), simpson_mean(&p, 3600));
            assert!((closed / quad - 1.0).abs() < 1e-5, "{p:?}: {closed} vs {quad}");
        }
        // HG normalised over the sphere would have mean 1; normalised at phase 0 it is not.
        assert!((DustPhase::HenyeyGreenstein { g: 0.6 }.sphere_mean() - 6.4).abs() < 1e-12);
    }

    #[test]
    fn schleicher_marcus_at_published_points() {
        // The table's own values (Schleicher's page): 15 deg 0.5872 (sbpy's documented
        // example), 90 deg 0.5375, the minimum 0.3383 at 53 deg, 1231.2 at 180 deg; midway
        // between degrees, the mean of the two.
        let p = DustPhase::SchleicherMarcus;
        let at = |d: f64| p.at(d.to_radians());
        assert!((at(15.0) - 0.5872).abs() < 1e-9);
        assert!((at(90.0) - 0.5375).abs() < 1e-9);
        assert!((0..=180).all(|d| at(d as f64) >= 0.3383 - 1e-12));
        assert!((at(53.0) - 0.3383).abs() < 1e-9);
        assert!((at(180.0) - 1231.2).abs() < 1e-9);
        assert!((at(15.5) - 0.5 * (0.5872 + 0.5704)).abs() < 1e-9);
    }

    #[test]
    fn henyey_greenstein_follows_its_definition() {
        // Against p_HG(theta) = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos theta)^1.5), theta = pi - alpha.
        let g = 0.45;
        let p_hg = |theta: f64| (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * theta.cos()).powf(1.5));
        let p = DustPhase::HenyeyGreenstein { g };
        for deg in [0.0, 30.0, 90.0, 150.0, 180.0] {
            let a = f64::to_radians(deg);
            assert!((p.at(a) - p_hg(PI - a) / p_hg(PI)).abs() < 1e-12, "{deg}");
        }
        assert!((p.at(PI) - (1.45f64 / 0.55).powi(3)).abs() < 1e-9, "forward scattering at g > 0");
    }
}
