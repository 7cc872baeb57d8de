//! Every hash of the program, in one place: SHA-256 for file identity, and the SplitMix64
//! mixer from which every seeded stream derives (samples, the procedural body, the detector's
//! noise), so a stream is a pure function of its inputs, never of a crate version, a thread or
//! a call order.

use glam::{Quat, Vec3};
use sha2::{Digest, Sha256};

#[cfg(test)]
pub mod chi_square;

/// SHA-256 of `bytes`, as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// SHA-256 of `bytes`.
pub fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

/// Lowercase hex digits of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of a sequence of fields, each fed little-endian and length-prefixed where its length
/// varies, so that no two different sequences feed the same bytes (the set-up cache's keys).
#[derive(Clone, Default)]
pub struct ContentHash(Sha256);

impl ContentHash {
    pub fn new() -> Self {
        Self::default()
    }

    /// A byte string, prefixed by its length.
    pub fn bytes(mut self, b: &[u8]) -> Self {
        self.0.update((b.len() as u64).to_le_bytes());
        self.0.update(b);
        self
    }

    pub fn str(self, s: &str) -> Self {
        self.bytes(s.as_bytes())
    }

    pub fn u64(mut self, v: u64) -> Self {
        self.0.update(v.to_le_bytes());
        self
    }

    /// f32s by their bits (so -0 and 0, or two NaNs, differ as their bytes do).
    pub fn f32s(self, v: &[f32]) -> Self {
        self.words(v.len(), v.iter().map(|x| x.to_le_bytes()))
    }

    pub fn u32s(self, v: &[u32]) -> Self {
        self.words(v.len(), v.iter().map(|x| x.to_le_bytes()))
    }

    /// `n` little-endian 4-byte words after their count, hashed in chunks (no whole copy).
    fn words(mut self, n: usize, words: impl Iterator<Item = [u8; 4]>) -> Self {
        self.0.update((n as u64).to_le_bytes());
        let mut buf = Vec::with_capacity(4 * 4096);
        for w in words {
            buf.extend_from_slice(&w);
            if buf.len() == buf.capacity() {
                self.0.update(&buf);
                buf.clear();
            }
        }
        self.0.update(&buf);
        self
    }

    pub fn finish(self) -> [u8; 32] {
        self.0.finalize().into()
    }
}

/// SplitMix64's increment, 2^64 / golden ratio (odd): also the multiplier that spreads a small
/// salt over all 64 bits before it is mixed in.
pub const GOLDEN_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's finaliser (Steele, Lea and Flood 2014; Stafford's mix 13): a bijection of u64
/// in which every input bit changes about half of the output bits, so structured inputs (a
/// seed plus small steps) give unrelated outputs.
#[inline(always)]
pub const fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash of several words, order-sensitive.
#[inline]
pub fn hash_words(words: &[u64]) -> u64 {
    words.iter().fold(0x51_7cc1_b727_220a_u64, |h, &w| mix64(h ^ mix64(w)))
}

/// One SplitMix64 step from state `x`: the output the generator gives after `x`.
#[inline]
pub const fn splitmix64(x: u64) -> u64 {
    mix64(x.wrapping_add(GOLDEN_GAMMA))
}

/// Uniform in [0, 1) from the top 24 bits of a hash (every f32 step of 2^-24 equally likely).
#[inline]
pub fn unit_f32(h: u64) -> f32 {
    (h >> 40) as f32 * (1.0 / 16_777_216.0)
}

/// Uniform in [0, 1) from the top 53 bits of a hash.
#[inline]
pub fn unit_f64(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform in (0, 1), never 0 or 1 (so that its logarithm is finite), from the top 53 bits.
#[inline]
pub fn open_unit_f64(h: u64) -> f64 {
    // Through i64: 53 bits fit, and x86-64 converts signed integers in one instruction. The
    // top value, 2^53 - 1/2, rounds up to 2^53 (1.0 after the scale): keep it below 1.
    const BELOW_ONE: f64 = 1.0 - f64::EPSILON / 2.0;
    ((((h >> 11) as i64) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)).min(BELOW_ONE)
}

/// SplitMix64: a small sequential generator whose stream is a pure function of its starting
/// state (never of a crate update).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// The stream of `seed` (the procedural body's seeding).
    pub fn new(seed: u64) -> Self {
        Rng(mix64(seed ^ 0x2545_f491_4f6c_dd1d))
    }

    /// The stream that starts from `state` as it is (the caller has mixed its key).
    pub const fn from_state(state: u64) -> Self {
        Rng(state)
    }

    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN_GAMMA);
        mix64(self.0)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }

    /// Uniform in (0, 1).
    #[inline]
    pub fn open_unit(&mut self) -> f64 {
        open_unit_f64(self.next_u64())
    }

    /// Uniform in [0, 1), f32 (24 bits).
    pub fn unit_f32(&mut self) -> f32 {
        unit_f32(self.next_u64())
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in lo..=hi.
    pub fn int(&mut self, lo: u32, hi: u32) -> u32 {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as u32
    }

    /// A standard normal deviate, by inversion ([`inverse_normal_cdf`]): one uniform each.
    pub fn normal(&mut self) -> f64 {
        inverse_normal_cdf(self.open_unit())
    }

    /// A uniformly distributed unit vector.
    pub fn direction(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
    }

    /// A uniformly distributed rotation (Shoemake 1992).
    pub fn rotation(&mut self) -> Quat {
        let (u1, u2, u3) = (self.unit(), self.unit(), self.unit());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let (t2, t3) = (std::f64::consts::TAU * u2, std::f64::consts::TAU * u3);
        Quat::from_xyzw((a * t2.sin()) as f32, (a * t2.cos()) as f32, (b * t3.sin()) as f32, (b * t3.cos()) as f32)
            .normalize()
    }
}

/// The standard normal quantile of p in (0, 1): Acklam's rational approximation (relative
/// error below 1.2e-9), with no logarithm for 95 % of the p.
pub fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] =
        [7.784_695_709_041_462e-3, 3.224_671_290_700_398e-1, 2.445_134_137_142_996, 3.754_408_661_907_416];
    const P_LOW: f64 = 0.02425;
    let tail = |p: f64| {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail(p)
    } else if p > 1.0 - P_LOW {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_uniform_and_repeatable() {
        let mut rng = Rng::new(3);
        let mut mean = Vec3::ZERO;
        let mut unit = 0.0;
        for _ in 0..20_000 {
            mean += rng.rotation() * Vec3::Z;
            unit += rng.unit();
        }
        assert!((mean / 20_000.0).length() < 0.02);
        assert!((unit / 20_000.0 - 0.5).abs() < 0.01);
        assert_eq!(Rng::new(5).next_u64(), Rng::new(5).next_u64());
        assert!((0..1000).all(|_| (2..=4).contains(&rng.int(2, 4))));
    }

    #[test]
    fn pinned_values_never_change() {
        // SplitMix64's published first output from state 0 (Vigna's reference splitmix64.c),
        // and the ends of the unit intervals.
        assert_eq!(splitmix64(0), 0xe220_a839_7b1d_cdaf);
        assert_eq!(Rng::from_state(0).next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(hash_words(&[1, 2, 3]), hash_words(&[1, 2, 3]));
        assert_ne!(hash_words(&[1, 2, 3]), hash_words(&[3, 2, 1]));
        assert_eq!((unit_f32(0), unit_f64(0)), (0.0, 0.0));
        assert!(unit_f32(u64::MAX) < 1.0 && unit_f64(u64::MAX) < 1.0);
        assert!(open_unit_f64(0) > 0.0 && open_unit_f64(u64::MAX) < 1.0);
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        // Fields are length-prefixed: moving a byte between two fields changes the hash.
        let a = ContentHash::new().bytes(b"ab").bytes(b"c").finish();
        assert_ne!(a, ContentHash::new().bytes(b"a").bytes(b"bc").finish());
        assert_eq!(a, ContentHash::new().bytes(b"ab").bytes(b"c").finish());
        assert_eq!(hex(&sha256(b"abc")), sha256_hex(b"abc"));
    }

    #[test]
    fn the_normal_quantile_inverts_the_distribution_function() {
        // The quantile function inverts the distribution function (libm's erfc, exact to the
        // last bits, on the nearer tail): Acklam's 1.15e-9 relative error in x moves the tail
        // probability by |x| phi(x) / tail * 1.15e-9 * |x|, under 6e-8 of it out to p = 1e-12.
        for p in [1e-12, 1e-6, 0.001, 0.02, 0.024, 0.03, 0.2, 0.5, 0.7, 0.976, 0.99, 1.0 - 1e-9] {
            let x = inverse_normal_cdf(p);
            let tail = 0.5 * libm::erfc(x.abs() / std::f64::consts::SQRT_2);
            let want = p.min(1.0 - p);
            assert!((tail - want).abs() <= 1e-7 * want, "p {p}: x {x}, tail {tail:e}, {:e}", tail / want - 1.0);
        }
    }
}
