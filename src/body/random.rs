//! Deterministic random numbers for the procedural body: a pure function of the seed, never of
//! a crate version or of thread scheduling.

use glam::{Quat, Vec3};

use crate::hash::mix64;

/// A small deterministic generator (SplitMix64): the body must not change with a crate update.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(mix64(seed ^ 0x2545_f491_4f6c_dd1d))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.0)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in lo..=hi.
    pub fn int(&mut self, lo: u32, hi: u32) -> u32 {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as u32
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
}
