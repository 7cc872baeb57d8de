//! The detector's random numbers: a counter-based generator and the Poisson and normal
//! deviates drawn from it.
//!
//! Every stream is a pure function of a key (a frame's or a camera's), a pixel and a purpose
//! ([`pixel_rng`]), so images never depend on call order or threads. Generator: SplitMix64
//! (crate::hash; Steele, Lea and Flood 2014), seeded per pixel through its own finaliser. Poisson: exact for every mean, by inversion below 10 and by
//! Hörmann's PTRS from 10 up. Normal: inversion ([`Rng::normal`], Acklam's rational approximation).

use crate::hash::{GOLDEN_GAMMA, Rng, mix64};

/// The stream of pixel (x, y) for one purpose (`domain`) under `key` (a frame's or a camera's).
pub(super) fn pixel_rng(key: u64, x: usize, y: usize, domain: u64) -> Rng {
    let at = ((y as u64) << 32) | x as u64;
    Rng::from_state(mix64(key ^ mix64(at ^ domain.wrapping_mul(GOLDEN_GAMMA))))
}

/// Standard normal, by inversion: one uniform per deviate ([`Rng::normal`]).
pub(super) fn normal(rng: &mut Rng) -> f64 {
    rng.normal()
}

/// A Poisson deviate of mean `mean` (>= 0), as f64; exact for every mean.
pub(super) fn poisson(mean: f64, rng: &mut Rng) -> f64 {
    if mean <= 0.0 {
        return 0.0;
    }
    if mean < 10.0 {
        // Inversion by sequential search: about mean + 1 steps, each a multiply (1/k from a
        // table) and an add. Stopping at k = 63 changes no probability by more than 1e-25.
        const INV_K: [f64; 64] = {
            let mut table = [0.0; 64];
            let mut k = 1;
            while k < 64 {
                table[k] = 1.0 / k as f64;
                k += 1;
            }
            table
        };
        let u = rng.open_unit();
        let mut p = (-mean).exp();
        let mut cdf = p;
        let mut k = 0;
        while u > cdf && k < 63 {
            k += 1;
            p *= mean * INV_K[k];
            cdf += p;
        }
        return k as f64;
    }
    // PTRS (Hörmann 1993), constants as in his paper; about 1.1 iterations, and 86 % of the
    // deviates are accepted by the squeeze before any logarithm is needed.
    let b = 0.931 + 2.53 * mean.sqrt();
    let a = -0.059 + 0.02483 * b;
    let vr = 0.9277 - 3.6224 / (b - 2.0);
    loop {
        let u = rng.open_unit() - 0.5;
        let v = rng.open_unit();
        let us = 0.5 - u.abs();
        let x = (2.0 * a / us + b) * u + mean + 0.43;
        if x < 0.0 {
            continue;
        }
        // floor(x) for x >= 0: truncation (x < 1e15 + small, so it fits an i64).
        let k = x as i64 as f64;
        if us >= 0.07 && v <= vr {
            return k;
        }
        if us < 0.013 && v > us {
            continue;
        }
        let inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
        if (v * inv_alpha / (a / (us * us) + b)).ln() <= -mean + k * mean.ln() - ln_factorial(k) {
            return k;
        }
    }
}

/// ln(k!) for a whole number k >= 0: a table below 10, Stirling's series above (error < 1e-10).
fn ln_factorial(k: f64) -> f64 {
    const TABLE: [f64; 10] = [
        0.0,
        0.0,
        std::f64::consts::LN_2,
        1.791_759_469_228_055,
        3.178_053_830_347_146,
        4.787_491_742_782_046,
        6.579_251_212_010_101,
        8.525_161_361_065_415,
        10.604_602_902_745_25,
        12.801_827_480_081_469,
    ];
    if k < 10.0 {
        return TABLE[k as usize];
    }
    // ln Gamma(x) for x = k + 1.
    let x = k + 1.0;
    let x2 = x * x;
    (x - 0.5) * x.ln() - x + 0.918_938_533_204_672_8 + (1.0 / 12.0 - (1.0 / 360.0 - 1.0 / (1260.0 * x2)) / x2) / x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poisson_sampler_has_the_poisson_distribution() {
        let n = 200_000;
        for (j, mean) in [0.3, 4.0, 9.99, 10.0, 15.0, 150.0, 1e4, 1e6].into_iter().enumerate() {
            let draws: Vec<f64> = (0..n).map(|i| poisson(mean, &mut pixel_rng(j as u64, i, 0, 0x5348_4f54))).collect();
            assert!(draws.iter().all(|&k| k >= 0.0 && k.fract() == 0.0));
            let m = draws.iter().sum::<f64>() / n as f64;
            let v = draws.iter().map(|&k| (k - m).powi(2)).sum::<f64>() / (n as f64 - 1.0);
            assert!((m - mean).abs() < 5.0 * (mean / n as f64).sqrt(), "mean {mean}: {m}");
            assert!((v - mean).abs() < 0.03 * mean, "mean {mean}: variance {v}");
            // The histogram against the probabilities, for the inversion and the PTRS branches.
            if mean == 4.0 || mean == 15.0 {
                let mut p = (-mean).exp();
                for k in 0..40 {
                    if k > 0 {
                        p *= mean / k as f64;
                    }
                    let want = p * n as f64;
                    let got = draws.iter().filter(|&&d| d == k as f64).count() as f64;
                    assert!((got - want).abs() < 5.0 * want.sqrt() + 3.0, "mean {mean}, k {k}: {got} vs {want:.1}");
                }
            }
        }
        assert!((ln_factorial(10.0) - 15.104_412_573_075_516).abs() < 1e-10);
        assert!((ln_factorial(170.0) - 706.573_062_245_787_4).abs() < 1e-10);
    }

    #[test]
    fn normal_deviates_are_standard_normal() {
        let n = 200_000;
        let z: Vec<f64> = (0..n).map(|i| normal(&mut pixel_rng(5, i, 0, 0x5245_4144))).collect();
        let m = z.iter().sum::<f64>() / n as f64;
        let v = z.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
        let kurtosis = z.iter().map(|x| (x - m).powi(4)).sum::<f64>() / n as f64 / (v * v);
        let beyond_2 = z.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!(m.abs() < 0.012 && (v - 1.0).abs() < 0.02 && (kurtosis - 3.0).abs() < 0.06, "{m} {v} {kurtosis}");
        assert!((beyond_2 - 0.0455).abs() < 0.0025, "{beyond_2}");
    }
}
