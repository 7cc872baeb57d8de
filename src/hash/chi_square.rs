//! Chi-square goodness-of-fit tests of sampling routines against their densities (tests only;
//! here because its draws come from this module's hashes).
//!
//! As pbrt-v4 tests its BSDF and light samplers (after Jakob's Mitsuba tests): map each
//! sample to a point of the unit square by the routine's own parametrisation (e.g.
//! `(cos theta, phi / 2 pi)`), count samples in a grid of cells, integrate the density over
//! each cell numerically (Simpson's rule: the test does not trust a closed form of the
//! density it checks), pool the cells expected to hold fewer than 5 samples into one, and
//! compare counts with expectations by Pearson's statistic. The p-value comes from the
//! chi-square distribution of statrs. Samples come from a hash of their index, not from the
//! renderer's stratified Sobol points: the test needs independent draws.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Cells expected to hold fewer samples than this are pooled (the chi-square approximation
/// needs about 5 per cell).
const MIN_EXPECTED: f64 = 5.0;
/// Simpson nodes per cell side (odd).
const SIMPSON_NODES: usize = 9;

/// The i-th of a stream of independent uniform pairs in [0, 1)^2 (SplitMix64 of the index).
pub fn uniform_pair(seed: u64, i: u64) -> (f32, f32) {
    let h = super::hash_words(&[seed, i]);
    (super::unit_f32(h), super::unit_f32(h << 24))
}

/// The outcome of a test: Pearson's statistic, its degrees of freedom and the p-value (the
/// chance that a correct sampler gives a statistic at least this large).
#[derive(Debug, Clone, Copy)]
pub struct ChiSquare {
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
}

/// Tests `points` (each in [0, 1)^2; others are counted as outside every cell and make the
/// test fail) against `density` (on the unit square, integrating to 1) on an `nx` x `ny` grid.
pub fn test(
    points: impl Iterator<Item = (f64, f64)>,
    nx: usize,
    ny: usize,
    density: impl Fn(f64, f64) -> f64,
) -> ChiSquare {
    let mut counts = vec![0u64; nx * ny];
    let mut total = 0u64;
    let mut outside = 0u64;
    for (x, y) in points {
        total += 1;
        if !((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y)) {
            outside += 1;
            continue;
        }
        counts[((y * ny as f64) as usize).min(ny - 1) * nx + ((x * nx as f64) as usize).min(nx - 1)] += 1;
    }
    let expected: Vec<f64> = (0..nx * ny)
        .map(|c| {
            let (x0, y0) = ((c % nx) as f64 / nx as f64, (c / nx) as f64 / ny as f64);
            total as f64 * simpson(&density, x0, x0 + 1.0 / nx as f64, y0, y0 + 1.0 / ny as f64)
        })
        .collect();
    // Pearson's statistic over the well-filled cells, plus one pooled cell for the rest and
    // one for samples outside the square (expected: what the density leaves outside, ~0).
    let (mut statistic, mut cells) = (0.0, 0usize);
    let (mut pooled_count, mut pooled_expected) = (0.0, 0.0);
    for (&n, &e) in counts.iter().zip(&expected) {
        if e < MIN_EXPECTED {
            pooled_count += n as f64;
            pooled_expected += e;
        } else {
            statistic += (n as f64 - e).powi(2) / e;
            cells += 1;
        }
    }
    let rest = (total as f64 - expected.iter().sum::<f64>()).max(0.0);
    pooled_count += outside as f64;
    pooled_expected += rest;
    if pooled_expected > 0.0 {
        statistic += (pooled_count - pooled_expected).powi(2) / pooled_expected;
        cells += 1;
    } else if pooled_count > 0.0 {
        statistic = f64::INFINITY; // samples where the density says none can be
    }
    let dof = cells.saturating_sub(1).max(1);
    let p_value =
        if statistic.is_finite() { ChiSquared::new(dof as f64).map_or(0.0, |d| d.sf(statistic)) } else { 0.0 };
    ChiSquare { statistic, dof, p_value }
}

/// Composite Simpson's rule of `f` over [x0, x1] x [y0, y1].
fn simpson(f: &impl Fn(f64, f64) -> f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let n = SIMPSON_NODES - 1;
    let w = |i: usize| {
        if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        }
    };
    let (hx, hy) = ((x1 - x0) / n as f64, (y1 - y0) / n as f64);
    let mut sum = 0.0;
    for j in 0..=n {
        for i in 0..=n {
            sum += w(i) * w(j) * f(x0 + i as f64 * hx, y0 + j as f64 * hy);
        }
    }
    sum * hx * hy / 9.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_points_pass_and_skewed_ones_fail() {
        let n = 200_000;
        let uniform = (0..n).map(|i| uniform_pair(7, i)).map(|(a, b)| (f64::from(a), f64::from(b)));
        let r = test(uniform, 20, 20, |_, _| 1.0);
        eprintln!("uniform against uniform: {r:?}");
        assert!(r.p_value > 1e-3 && r.dof == 399 && r.statistic.is_finite(), "{r:?}");
        // sqrt(u) has density 2x: it fails against the uniform density, passes against 2x.
        let skewed = || (0..n).map(|i| uniform_pair(7, i)).map(|(a, b)| (f64::from(a).sqrt(), f64::from(b)));
        assert!(test(skewed(), 20, 20, |_, _| 1.0).p_value < 1e-12);
        let r = test(skewed(), 20, 20, |x, _| 2.0 * x);
        assert!(r.p_value > 1e-3, "{r:?}");
        // Points outside the square, where the density has no mass, fail.
        let outside = (0..1000).map(|i| (i as f64 / 1000.0, if i == 0 { 1.5 } else { 0.5 }));
        assert_eq!(test(outside, 4, 4, |_, _| 1.0).p_value, 0.0);
    }
}
