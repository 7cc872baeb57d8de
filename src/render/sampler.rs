//! Low-discrepancy samples that are a pure function of (seed, frame, pixel, sample, dimension).
//!
//! Padded Owen-scrambled Sobol (as pbrt-v4's PaddedSobolSampler): every pair of dimensions
//! takes the first two Sobol dimensions, a (0,2)-sequence, so any power-of-two run of samples
//! is stratified in every elementary interval of the pair; each pixel and each pair gets its
//! own nested-uniform (Owen) scramble and its own shuffle of the sample index so pairs do not
//! correlate. Nothing depends on thread scheduling: that is what makes frames bit-identical
//! for any thread count and any sharding.
//!
//! Why not the `sobol_burley` crate (the same design: Burley 2020's hash-based Owen scramble
//! and nested-uniform index shuffle, with Vegdahl's better hash): measured on Bennu, it costs
//! more and gains nothing. Its shuffle spreads a pixel's 64 indices over all 2^16, so building
//! each point walks 16 index bits instead of 6 (and its 4-wide path emulates 32-bit multiplies
//! without SSE4.1). `regolith bench --size 512 --spp 64 --scenes bennu.ply --repeat 3`, CPU time
//! of the process (load, tree and 3 frames), 4 runs each (1 and 2 threads) on a shared 2-core
//! machine: 9.01 to 9.43 s (mean 9.18) with `sample_4d` against 7.82 to 8.25 s (mean 7.98) with
//! this sampler, +15 %; in isolation a 2D point costs 1.6 times as much. RMS error against
//! a 4096-spp reference (Bennu, 128 x 128, 16-bit, 3 seeds): sobol_burley / this sampler =
//! 1.043, 1.028, 1.029, 1.023, 0.983 at 4, 5, 16, 24, 64 spp, equal within the seeds' scatter.

use crate::hash::{GOLDEN_GAMMA, hash_words, mix64};

/// Second Sobol dimension (generator matrix: Pascal's triangle mod 2), as a 0.32 fixed-point value.
#[inline]
fn sobol_dim1(mut i: u32) -> u32 {
    let mut v = 1u32 << 31;
    let mut r = 0u32;
    while i != 0 {
        if i & 1 != 0 {
            r ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    r
}

/// Nested uniform scramble of a 0.32 fixed-point value (hash-based Owen scrambling after
/// Laine and Karras 2011, with the constants of Burley 2020 / Vegdahl).
#[inline]
fn owen_scramble(v: u32, seed: u32) -> u32 {
    let mut x = v.reverse_bits();
    x ^= x.wrapping_mul(0x3d20_adea);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6c56);
    x ^= x.wrapping_mul(0x53a2_2864);
    x.reverse_bits()
}

/// Element `i` of a pseudo-random permutation of 0..n chosen by `p` (Kensler 2013).
#[inline]
fn permute(mut i: u32, n: u32, p: u32) -> u32 {
    if n <= 1 {
        return 0;
    }
    let mut w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170_893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | (p >> 27));
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    (i.wrapping_add(p)) % n
}

/// 0.32 fixed point to [0, 1): the largest value stays below 1 in f32.
#[inline]
fn to_unit(v: u32) -> f32 {
    const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;
    ((v >> 8) as f32 * (1.0 / (1u32 << 24) as f32)).min(ONE_MINUS_EPS)
}

/// The samples of one pixel of one frame.
#[derive(Debug, Clone, Copy)]
pub struct PixelSampler {
    pixel_hash: u64,
    spp: u32,
}

impl PixelSampler {
    /// `stream` separates independent uses of the same pixel (the image, the exposure preview).
    pub fn new(seed: u64, stream: u64, frame: u64, px: u32, py: u32, spp: u32) -> Self {
        let pixel_hash = hash_words(&[seed, stream, frame, ((py as u64) << 32) | px as u64]);
        PixelSampler { pixel_hash, spp }
    }

    /// The 2D point of pair `pair` (dimensions 2*pair, 2*pair + 1) for sample `index` < spp.
    #[inline]
    pub fn get_2d(&self, index: u32, pair: u32) -> (f32, f32) {
        let h = mix64(self.pixel_hash ^ (pair as u64).wrapping_mul(GOLDEN_GAMMA));
        let i = permute(index, self.spp, h as u32);
        let x = owen_scramble(i.reverse_bits(), (h >> 32) as u32);
        let y = owen_scramble(sobol_dim1(i), (h >> 16) as u32 ^ 0x68bc_21eb);
        (to_unit(x), to_unit(y))
    }

    /// A 1D value: the first coordinate of the pair.
    #[inline]
    pub fn get_1d(&self, index: u32, pair: u32) -> f32 {
        self.get_2d(index, pair).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_sobol_points_are_the_textbook_ones() {
        let d0: Vec<f32> = (0..8u32).map(|i| to_unit(i.reverse_bits())).collect();
        let d1: Vec<f32> = (0..8u32).map(|i| to_unit(sobol_dim1(i))).collect();
        assert_eq!(d0, [0.0, 0.5, 0.25, 0.75, 0.125, 0.625, 0.375, 0.875]);
        // Direction numbers 1/2, 3/4, 5/8 (m = 1, 3, 5), in natural (not Gray code) order.
        assert_eq!(d1, [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875]);
    }

    #[test]
    fn permutation_is_a_bijection_for_any_count() {
        for n in [1u32, 2, 3, 7, 64, 100, 128] {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let j = permute(i, n, 0xdead_beef);
                assert!(!seen[j as usize], "n={n}: {j} twice");
                seen[j as usize] = true;
            }
        }
    }

    #[test]
    fn scrambled_points_stay_stratified_in_every_elementary_interval() {
        // A (0,2)-sequence: 64 points have exactly one point in each of the 64 cells of every
        // 2^a x 2^b grid with a + b = 6. Owen scrambling and index shuffling keep this.
        let s = PixelSampler::new(7, 0, 3, 10, 20, 64);
        for pair in 0..4 {
            let pts: Vec<(f32, f32)> = (0..64).map(|i| s.get_2d(i, pair)).collect();
            for a in 0..=6u32 {
                let (nx, ny) = (1u32 << a, 1u32 << (6 - a));
                let mut cells = vec![0u32; 64];
                for &(x, y) in &pts {
                    let cx = ((x * nx as f32) as u32).min(nx - 1);
                    let cy = ((y * ny as f32) as u32).min(ny - 1);
                    cells[(cy * nx + cx) as usize] += 1;
                }
                assert!(cells.iter().all(|&c| c == 1), "pair {pair}, grid {nx}x{ny}");
            }
        }
    }

    #[test]
    fn pixels_and_pairs_are_decorrelated_and_deterministic() {
        let a = PixelSampler::new(1, 0, 0, 5, 5, 16);
        let b = PixelSampler::new(1, 0, 0, 6, 5, 16);
        assert_ne!(a.get_2d(0, 0), b.get_2d(0, 0));
        assert_ne!(a.get_2d(3, 0), a.get_2d(3, 1));
        assert_eq!(a.get_2d(3, 2), PixelSampler::new(1, 0, 0, 5, 5, 16).get_2d(3, 2));
        // Means of many scrambled points are unbiased.
        let mut sum = 0.0f64;
        for p in 0..256u32 {
            let s = PixelSampler::new(9, 0, 0, p, 0, 4);
            for i in 0..4 {
                sum += s.get_1d(i, 3) as f64;
            }
        }
        assert!((sum / 1024.0 - 0.5).abs() < 0.02);
    }
}
