//! Power-law populations of craters and boulders: sizes drawn from a truncated power law, and
//! absolute populations, a cumulative density N(>D) = density (D / D_ref)^-b per km^2, their
//! counts over a size range on an area and the moments the photometric fold needs. Sizes in
//! km here (the config states them in m).

use super::scale::{ScaleCut, area_km2};
use crate::geometry::mesh::Mesh;
use crate::hash::Rng;

/// What bounds a body's populations, km.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The unit of the PoliMi recipe's fractions: the bounding radius.
    pub radius_km: f32,
    /// The area absolute densities apply to, km^2.
    pub area_km2: f64,
    /// The shape model's resolution (None: a generated shape, no cut).
    pub cut: Option<ScaleCut>,
    /// A pixel's footprint on the surface at the trajectory's closest approach (None: no
    /// camera, every size drawn).
    pub pixel_km: Option<f32>,
}

impl Bounds {
    /// The bounds of populations on `mesh` (its bounding radius and area).
    pub fn new(mesh: &Mesh, cut: Option<ScaleCut>, pixel_km: Option<f32>) -> Self {
        Bounds { radius_km: mesh.bounding_radius(), area_km2: area_km2(mesh), cut, pixel_km }
    }
}

/// An absolute population on one body: sizes in `drawn` are geometry (`count` of them), sizes
/// in `folded` are under the camera's floor and go into the photometry, sizes over the
/// model's resolution are the model's own; km.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Absolute {
    pub law: Cumulative,
    pub drawn: [f64; 2],
    pub folded: [f64; 2],
    pub count: u32,
}

impl Absolute {
    /// `law` within `range` (km) on a body `bounds`: drawn from `min_px` pixels at the closest
    /// range (or the range's smallest size) up to the model's resolution (or its largest), at
    /// most `cap` of them (past it the floor rises).
    pub fn new(law: Cumulative, range: [f64; 2], bounds: &Bounds, min_px: f64, cap: f64) -> Self {
        let hi = bounds.cut.map_or(range[1], |c| range[1].min(f64::from(c.resolution_km)));
        let floor = bounds.pixel_km.map_or(0.0, |p| min_px * f64::from(p));
        let lo = range[0].max(floor).min(hi);
        let lo = law.floor_for(bounds.area_km2, lo, hi, cap);
        let count = law.count(bounds.area_km2, lo, hi).round() as u32;
        Absolute { law, drawn: [lo, hi], folded: [range[0], lo.max(range[0])], count }
    }
}

/// A size from the power law N(>D) ~ D^-b truncated to [lo, hi], by inverting its CDF.
pub fn truncated_power_law(rng: &mut Rng, lo: f64, hi: f64, b: f64) -> f64 {
    if hi <= lo {
        return lo;
    }
    let (a0, a1) = (lo.powf(-b), hi.powf(-b));
    (a0 - rng.unit() * (a0 - a1)).powf(-1.0 / b)
}

/// N(>D) = density_km2 (D / reference_km)^-slope per km^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cumulative {
    pub density_km2: f64,
    pub reference_km: f64,
    pub slope: f64,
}

impl Cumulative {
    /// N(>d) per km^2.
    pub fn above(&self, d_km: f64) -> f64 {
        self.density_km2 * (d_km / self.reference_km).powf(-self.slope)
    }

    /// Expected number with sizes in [lo, hi] on `area_km2`.
    pub fn count(&self, area_km2: f64, lo: f64, hi: f64) -> f64 {
        if hi <= lo { 0.0 } else { area_km2 * (self.above(lo) - self.above(hi)) }
    }

    /// The smallest size from which at most `n` lie in [lo, hi] on `area_km2` (lo itself when
    /// they already fit): the floor a cap on drawn features moves up.
    pub fn floor_for(&self, area_km2: f64, lo: f64, hi: f64, n: f64) -> f64 {
        if self.count(area_km2, lo, hi) <= n {
            return lo;
        }
        let above = n / area_km2 + self.above(hi);
        (self.reference_km * (above / self.density_km2).powf(-1.0 / self.slope)).clamp(lo, hi)
    }

    /// The sum of D^2 over the sizes in [lo, hi] per km^2 (km^2 per km^2): the integral of D^2
    /// n(D) dD with n = -dN/dD = b N(>D) / D.
    pub fn second_moment(&self, lo: f64, hi: f64) -> f64 {
        if hi <= lo {
            return 0.0;
        }
        let b = self.slope;
        let k = b * self.density_km2 * self.reference_km.powf(b);
        if (b - 2.0).abs() < 1e-9 { k * (hi / lo).ln() } else { k * (hi.powf(2.0 - b) - lo.powf(2.0 - b)) / (2.0 - b) }
    }
}

/// The maximum-likelihood cumulative slope of sizes drawn from a power law truncated to
/// [lo, hi] (bisection on the score), for the tests that hold a catalogue to its preset.
pub fn fitted_slope(sizes: &[f64], lo: f64, hi: f64) -> f64 {
    let n = sizes.len() as f64;
    let mean_log = sizes.iter().map(|d| (d / lo).ln()).sum::<f64>() / n;
    let r = (hi / lo).ln();
    // d/db of the log-likelihood: 1/b - mean ln(d/lo) - r x^b / (1 - x^b) ... with x = lo/hi.
    let score = |b: f64| {
        let t = (-b * r).exp();
        1.0 / b - mean_log - r * t / (1.0 - t)
    };
    let (mut a, mut z) = (1e-3, 20.0);
    for _ in 0..200 {
        let m = 0.5 * (a + z);
        if score(m) > 0.0 { a = m } else { z = m }
    }
    0.5 * (a + z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_moments_and_the_fitted_slope_agree_with_the_law() {
        let c = Cumulative { density_km2: 25.0, reference_km: 0.02, slope: 2.9 };
        assert!((c.above(0.02) - 25.0).abs() < 1e-12);
        assert!((c.count(2.0, 0.02, 1e9) - 50.0).abs() < 1e-9);
        // The floor for a cap leaves exactly that many above it.
        let lo = c.floor_for(2.0, 0.001, 0.1, 1000.0);
        assert!((c.count(2.0, lo, 0.1) - 1000.0).abs() < 1e-6, "{lo}");
        assert_eq!(c.floor_for(2.0, 0.01, 0.1, 1e9), 0.01);
        // The second moment by midpoint quadrature of D^2 n(D).
        let (lo, hi) = (0.001, 0.05);
        let steps = 200_000;
        let dd = (hi - lo) / steps as f64;
        let sum: f64 = (0..steps)
            .map(|k| {
                let d = lo + (k as f64 + 0.5) * dd;
                d * d * c.slope * c.above(d) / d * dd
            })
            .sum();
        assert!((c.second_moment(lo, hi) / sum - 1.0).abs() < 1e-6);
        let two = Cumulative { slope: 2.0, ..c };
        assert!((two.second_moment(0.01, 0.02) - 2.0 * 25.0 * 0.02f64.powi(2) * 2f64.ln()).abs() < 1e-12);
        // Drawn sizes give back their slope.
        let mut rng = Rng::new(3);
        let d: Vec<f64> = (0..20_000).map(|_| truncated_power_law(&mut rng, 1.0, 30.0, 2.9)).collect();
        let b = fitted_slope(&d, 1.0, 30.0);
        assert!((b - 2.9).abs() < 0.05, "{b}");
    }
}
