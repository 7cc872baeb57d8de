//! Fractal sums of gradient noise over a range of octaves `k0..k1`, so that the geometry's
//! octaves and the bump's add up to exactly the whole: the band-limited fBm ([`Fbm`]) and
//! Musgrave's ridged multifractal ([`RidgedMultifractal`]), on one octave ladder. Positions in
//! km (body frame), frequencies in 1/km, wavelengths in km; values dimensionless, gradients in
//! 1/km.

use std::ops::Range;

use glam::Vec3A;

use super::gradient::GradientNoise;
use crate::hash::{mix64, unit_f32};

/// A key for the sub-stream `tag` of `seed` (octave k, offset component, ...).
const fn derive(seed: u64, tag: u64) -> u64 {
    mix64(seed.wrapping_add(mix64(tag ^ 0x9E6C_63D0_676A_9A99)))
}

/// Stream tags, so an Fbm and a ridged multifractal built from the same seed are unrelated.
const FBM_TAG: u64 = 0xF0B1;
const RIDGED_TAG: u64 = 0x121D;

/// One octave: its own noise stream, lattice scale (1/km), offset (lattice units) and weight.
#[derive(Clone, Debug)]
struct Octave {
    noise: GradientNoise,
    scale: f32,
    offset: Vec3A,
    amp: f32,
}

impl Octave {
    /// Value and gradient (1/km) of the unweighted octave noise at `p` (km).
    #[inline(always)]
    fn noise(&self, p: Vec3A) -> (f32, Vec3A) {
        let (n, dn) = self.noise.eval(p * self.scale + self.offset);
        (n, dn * self.scale)
    }
}

/// The octave ladder: octave k has wavelength (lattice unit) 1 / (frequency * lacunarity^k).
/// Octave k's stream, scale and offset depend only on (seed, tag, k, frequency, lacunarity), so
/// adding octaves never changes the coarser ones, and precomputing them makes each octave's
/// term bit-identical whichever range it is evaluated in.
#[derive(Clone, Debug)]
struct Ladder {
    frequency: f32,
    lacunarity: f32,
    table: Vec<Octave>,
}

impl Ladder {
    fn new(seed: u64, tag: u64, frequency: f32, octaves: u32, lacunarity: f32, amp: impl Fn(u32) -> f32) -> Self {
        assert!(frequency > 0.0 && frequency.is_finite(), "noise frequency must be positive, got {frequency}");
        assert!(lacunarity > 1.0 && lacunarity.is_finite(), "noise lacunarity must exceed 1, got {lacunarity}");
        assert!(octaves <= 32, "at most 32 noise octaves, got {octaves}");
        let stream = derive(seed, tag);
        let table = (0..octaves)
            .map(|k| {
                let key = derive(stream, u64::from(k));
                // A random sub-cell offset per octave: with lacunarity 2 every lattice point of
                // octave k is one of octave k+1, and all octaves would vanish there together.
                let offset = Vec3A::new(unit_f32(mix64(key ^ 1)), unit_f32(mix64(key ^ 2)), unit_f32(mix64(key ^ 3)));
                Octave {
                    noise: GradientNoise::new(key),
                    scale: Self::scale(frequency, lacunarity, k),
                    offset,
                    amp: amp(k),
                }
            })
            .collect();
        Ladder { frequency, lacunarity, table }
    }

    fn scale(frequency: f32, lacunarity: f32, k: u32) -> f32 {
        frequency * lacunarity.powi(k as i32)
    }

    fn wavelength(&self, k: u32) -> f32 {
        1.0 / Self::scale(self.frequency, self.lacunarity, k)
    }

    /// Octaves of wavelength >= `wavelength_km` (the coarse ones, indices 0..returned).
    fn coarser_than(&self, wavelength_km: f32) -> u32 {
        (0..self.table.len() as u32).take_while(|k| self.wavelength(*k) >= wavelength_km).count() as u32
    }

    /// `range` as table indices: the end is clamped to the octave count, and an inverted range is
    /// empty, so `m..octaves` is valid (and empty) when the mesh resolves every octave.
    fn indices(&self, range: Range<u32>) -> Range<usize> {
        let end = (range.end as usize).min(self.table.len());
        (range.start as usize).min(end)..end
    }

    fn amp_sum(&self, range: Range<u32>) -> f32 {
        self.table[self.indices(range)].iter().map(|o| o.amp).sum()
    }
}

/// Fractal sum of gradient noise: `sum over k in [k0, k1) of gain^k * noise(frequency *
/// lacunarity^k * p + offset_k)`, each octave with its own hash stream and sub-cell offset (from
/// the seed) so octaves are uncorrelated. Value in [-bound(range), bound(range)], mean 0;
/// octave k carries its energy at wavelength `wavelength(k)` (km).
#[derive(Clone, Debug)]
pub struct Fbm {
    gain: f32,
    ladder: Ladder,
}

impl Fbm {
    /// `frequency` of octave 0 in 1/km (> 0), `octaves` <= 32, `lacunarity` > 1 (frequency ratio
    /// of successive octaves, usually ~2), `gain` >= 0 (amplitude ratio, usually 0.5: 1/f noise).
    pub fn new(seed: u64, frequency: f32, octaves: u32, lacunarity: f32, gain: f32) -> Self {
        Self::tapered(seed, frequency, octaves, lacunarity, gain, |_| 1.0)
    }

    /// [`Self::new`] with octave k's amplitude times `taper(wavelength_k)` (km): a smooth cut of
    /// the spectrum (`body::scale`). The octaves' streams are those of the untapered sum.
    pub fn tapered(
        seed: u64,
        frequency: f32,
        octaves: u32,
        lacunarity: f32,
        gain: f32,
        taper: impl Fn(f32) -> f32,
    ) -> Self {
        assert!(gain >= 0.0 && gain.is_finite(), "fBm gain must be non-negative, got {gain}");
        let amp = |k: u32| {
            let w = taper(1.0 / Ladder::scale(frequency, lacunarity, k));
            if w == 1.0 { gain.powi(k as i32) } else { gain.powi(k as i32) * w }
        };
        Fbm { gain, ladder: Ladder::new(seed, FBM_TAG, frequency, octaves, lacunarity, amp) }
    }

    /// Value and gradient (1/km) at `p` (km, body frame) of the octaves in `range` (e.g. 0..m for
    /// the geometry, m..octaves for the bump). The end is clamped to `octaves()`; an empty range
    /// gives (0, 0).
    #[inline]
    pub fn eval(&self, p: Vec3A, range: Range<u32>) -> (f32, Vec3A) {
        let mut value = 0.0;
        let mut grad = Vec3A::ZERO;
        for o in &self.ladder.table[self.ladder.indices(range)] {
            let (n, dn) = o.noise(p);
            value += o.amp * n;
            grad += o.amp * dn;
        }
        (value, grad)
    }

    /// The value of [`Self::eval`] alone, bit for bit, without the gradients (the albedo
    /// field's use: it needs no normal).
    #[inline]
    pub fn value(&self, p: Vec3A, range: Range<u32>) -> f32 {
        let mut value = 0.0;
        for o in &self.ladder.table[self.ladder.indices(range)] {
            value += o.amp * o.noise.value(p * o.scale + o.offset);
        }
        value
    }

    /// Wavelength of octave k, km: 1 / (frequency * lacunarity^k), the lattice unit of its noise
    /// (whose correlation is 1/2 at a quarter of it and ~0 from half of it on).
    pub fn wavelength(&self, k: u32) -> f32 {
        self.ladder.wavelength(k)
    }

    /// Sharp bound of |value| over `range`: sum of gain^k (noise reaches +-1).
    pub fn bound(&self, range: Range<u32>) -> f32 {
        self.ladder.amp_sum(range)
    }

    /// Number of leading octaves whose wavelength is at least `wavelength_km`: with
    /// `wavelength_km` a few mesh edges (>= 2 for Nyquist), 0..that goes to the geometry.
    pub fn octaves_coarser_than(&self, wavelength_km: f32) -> u32 {
        self.ladder.coarser_than(wavelength_km)
    }

    pub fn octaves(&self) -> u32 {
        self.ladder.table.len() as u32
    }

    /// Octave-0 frequency, 1/km.
    pub fn frequency(&self) -> f32 {
        self.ladder.frequency
    }

    pub fn lacunarity(&self) -> f32 {
        self.ladder.lacunarity
    }

    pub fn gain(&self) -> f32 {
        self.gain
    }
}

/// Musgrave's ridged multifractal (Texturing & Modeling, 3rd ed., ch. 16; Blender's musgrave
/// texture, type "ridged multifractal"). Per octave k:
///
/// ```text
/// signal_k = (offset - |noise_k(p)|)^2 * weight_k,   weight_0 = 1,
/// weight_k = clamp(gain * signal_{k-1}, 0, 1),
/// value    = sum over k in range of lacunarity^(-k H) * signal_k / norm,
/// ```
///
/// Folding the noise at its zero crossings makes sharp ridges; weighting each octave by the
/// previous signal keeps the fine octaves on the ridges and leaves the valleys smooth, so the
/// field is rough in places and smooth in others. `norm` makes the full range lie in [0, 1]
/// (`bound(0..octaves) = 1`); the mean is ~0.44 with Musgrave's parameters (offset 1, gain 2),
/// ~0.35 with offset 0.9, gain 1.5.
///
/// How patchy: with offset 1, gain 2 a weight is below 1 only where |noise| > 0.29, and the
/// 90th / 10th percentile ratio of the local variance of the fine octaves is ~2.3 (fBm: 1.4);
/// offset 0.9, gain 1.5 keep the weights below 1 nearly everywhere and give ~55, i.e. smooth
/// plains between rough ridges. Multiplying by a low-frequency noise in [0, 1] raises these to
/// ~7 and ~80 (the comet-like family of the PoliMi generator).
///
/// Octave k's term depends on octaves 0..k through the weights, so evaluating `m..n` still
/// computes the noise of octaves 0..m (not added): the bump evaluation costs the geometry
/// octaves too, but the split stays exact. The gradient is differentiated through |.| (the
/// ridge crease takes the one-sided slope of the sign of the noise there) and through the
/// weights (zero where the clamp is active).
#[derive(Clone, Debug)]
pub struct RidgedMultifractal {
    h: f32,
    offset: f32,
    gain: f32,
    /// Largest signal of one octave: max(offset, |1 - offset|)^2.
    peak: f32,
    ladder: Ladder,
}

impl RidgedMultifractal {
    /// `frequency` of octave 0 in 1/km, `octaves` <= 32, `lacunarity` > 1, `h` >= 0 (fractal
    /// increment: octave k weighs lacunarity^(-k h)), `offset` >= 0 (the crest signal is
    /// offset^2), `gain` >= 0 (weight = gain * previous signal). Musgrave's choice: lacunarity 2,
    /// h 1, offset 1, gain 2.
    pub fn new(seed: u64, frequency: f32, octaves: u32, lacunarity: f32, h: f32, offset: f32, gain: f32) -> Self {
        Self::tapered(seed, frequency, octaves, lacunarity, h, offset, gain, |_| 1.0)
    }

    /// [`Self::new`] with octave k's contribution times `taper(wavelength_k)` (km); the weights
    /// that make the field multifractal still run through every octave, so the coarse octaves
    /// a taper removes still decide where the fine ones are rough. `norm` stays that of the
    /// untapered sum.
    #[allow(clippy::too_many_arguments)]
    pub fn tapered(
        seed: u64,
        frequency: f32,
        octaves: u32,
        lacunarity: f32,
        h: f32,
        offset: f32,
        gain: f32,
        taper: impl Fn(f32) -> f32,
    ) -> Self {
        assert!(h >= 0.0 && h.is_finite(), "ridged H must be non-negative, got {h}");
        assert!(offset >= 0.0 && offset.is_finite(), "ridged offset must be non-negative, got {offset}");
        assert!(gain >= 0.0 && gain.is_finite(), "ridged gain must be non-negative, got {gain}");
        // With |noise| <= 1 and weights <= 1, signal_k <= max(offset, |1 - offset|)^2.
        let peak = offset.max((1.0 - offset).abs()).powi(2);
        let weight = |k: u32| lacunarity.powf(-(k as f32) * h);
        let norm = peak * (0..octaves).map(weight).sum::<f32>();
        let norm = if norm > 0.0 { norm } else { 1.0 };
        RidgedMultifractal {
            h,
            offset,
            gain,
            peak,
            ladder: Ladder::new(seed, RIDGED_TAG, frequency, octaves, lacunarity, |k| {
                let w = taper(1.0 / Ladder::scale(frequency, lacunarity, k));
                if w == 1.0 { weight(k) / norm } else { weight(k) / norm * w }
            }),
        }
    }

    /// Value and gradient (1/km) at `p` (km, body frame) of the octaves in `range`. The end is
    /// clamped to `octaves()`; an empty range gives (0, 0).
    #[inline]
    pub fn eval(&self, p: Vec3A, range: Range<u32>) -> (f32, Vec3A) {
        let idx = self.ladder.indices(range);
        let (mut value, mut grad) = (0.0, Vec3A::ZERO);
        let (mut weight, mut d_weight) = (1.0, Vec3A::ZERO);
        for (k, o) in self.ladder.table[..idx.end].iter().enumerate() {
            let (n, dn) = o.noise(p);
            let ridge = self.offset - n.abs();
            // d|n| = sign(n) dn; at n = 0 exactly, signum(+0) = 1 picks one side of the crease.
            let d_ridge = dn * -n.signum();
            let raw = ridge * ridge;
            let signal = raw * weight;
            let d_signal = d_ridge * (2.0 * ridge * weight) + d_weight * raw;
            if k >= idx.start {
                value += o.amp * signal;
                grad += o.amp * d_signal;
            }
            // The next octave's weight, clamped to [0, 1]; its gradient vanishes where clamped.
            // (Arithmetic rather than branches: the clamp is hit at random.)
            let w = self.gain * signal;
            let free = f32::from(u8::from(w > 0.0 && w < 1.0));
            weight = w.clamp(0.0, 1.0);
            d_weight = d_signal * (self.gain * free);
        }
        (value, grad)
    }

    /// Wavelength of octave k, km: 1 / (frequency * lacunarity^k), as for [`Fbm::wavelength`].
    pub fn wavelength(&self, k: u32) -> f32 {
        self.ladder.wavelength(k)
    }

    /// Upper bound of the value over `range` (the value is >= 0); 1 for the full range.
    pub fn bound(&self, range: Range<u32>) -> f32 {
        self.peak * self.ladder.amp_sum(range)
    }

    /// Number of leading octaves whose wavelength is at least `wavelength_km`.
    pub fn octaves_coarser_than(&self, wavelength_km: f32) -> u32 {
        self.ladder.coarser_than(wavelength_km)
    }

    pub fn octaves(&self) -> u32 {
        self.ladder.table.len() as u32
    }

    /// Octave-0 frequency, 1/km.
    pub fn frequency(&self) -> f32 {
        self.ladder.frequency
    }

    pub fn lacunarity(&self) -> f32 {
        self.ladder.lacunarity
    }

    pub fn h(&self) -> f32 {
        self.h
    }

    pub fn offset(&self) -> f32 {
        self.offset
    }

    pub fn gain(&self) -> f32 {
        self.gain
    }
}

#[cfg(test)]
mod tests {
    use super::super::gradient::G3;
    use super::super::tests::{Rng, check_gradient, mean_sd_max};
    use super::*;

    #[test]
    fn fbm_value_alone_is_its_eval_value_bit_for_bit() {
        let f = Fbm::new(5, 0.7, 9, 2.0, 0.6);
        let mut rng = Rng::at(8);
        for k in 0..20_000 {
            let p = rng.point(30.0);
            let range = (k % 4) as u32..(5 + k % 5) as u32;
            assert_eq!(f.value(p, range.clone()).to_bits(), f.eval(p, range).0.to_bits());
        }
    }

    #[test]
    fn fbm_gradient_matches_finite_differences_in_each_band() {
        let fbm = Fbm::new(11, 0.9, 7, 2.1, 0.55);
        let mut rng = Rng::at(2);
        let points: Vec<Vec3A> = (0..2000).map(|_| rng.point(1.5)).collect();
        for range in [0..7, 0..1, 0..3, 3..7, 6..7, 2..5] {
            // Step a small fraction of the finest wavelength in the band.
            let h = 3e-3 * fbm.wavelength(range.end - 1);
            check_gradient(&format!("fbm {range:?}"), |p| fbm.eval(p, range.clone()), &points, h);
        }
    }

    /// Distance (km, first order) from `p` to the nearest crease of octaves 0..end of the ridged
    /// field: a zero of an octave's noise (the |.| fold) or a weight meeting its clamp.
    fn ridged_crease_distance(r: &RidgedMultifractal, p: Vec3A, end: u32) -> f32 {
        let mut dist = f32::INFINITY;
        let (mut weight, mut d_weight) = (1.0, Vec3A::ZERO);
        for o in &r.ladder.table[..end as usize] {
            let (n, dn) = o.noise(p);
            dist = dist.min(n.abs() / dn.length());
            let ridge = r.offset - n.abs();
            let signal = ridge * ridge * weight;
            let d_signal = dn * (-n.signum() * 2.0 * ridge * weight) + d_weight * ridge * ridge;
            let (w, dw) = (r.gain * signal, d_signal * r.gain);
            dist = dist.min((w - 1.0).abs() / dw.length()).min(w.abs() / dw.length());
            (weight, d_weight) = if w >= 1.0 || w <= 0.0 { (w.clamp(0.0, 1.0), Vec3A::ZERO) } else { (w, dw) };
        }
        dist
    }

    #[test]
    fn ridged_gradient_matches_finite_differences_off_the_creases() {
        let mut rng = Rng::at(3);
        let all: Vec<Vec3A> = (0..4000).map(|_| rng.point(1.5)).collect();
        let fields = [
            RidgedMultifractal::new(5, 1.1, 6, 2.0, 1.0, 1.0, 2.0),
            RidgedMultifractal::new(6, 0.7, 5, 2.3, 0.7, 0.8, 3.0),
        ];
        for (i, r) in fields.iter().enumerate() {
            for range in [0..r.octaves(), 0..2, 2..r.octaves(), 4..5] {
                let h = 3e-3 * r.wavelength(range.end - 1);
                let points: Vec<Vec3A> =
                    all.iter().copied().filter(|p| ridged_crease_distance(r, *p, range.end) > 4.0 * h).collect();
                assert!(points.len() > all.len() / 2, "too few points off the creases: {}", points.len());
                check_gradient(&format!("ridged #{i} {range:?}"), |p| r.eval(p, range.clone()), &points, h);
            }
        }
    }

    #[test]
    fn bands_add_up_to_the_whole() {
        let fbm = Fbm::new(21, 1.3, 8, 2.0, 0.5);
        let ridged = RidgedMultifractal::new(22, 1.3, 8, 2.0, 1.0, 1.0, 2.0);
        let eps = 4.0 * f32::EPSILON;
        let mut rng = Rng::at(4);
        let mut worst = (0.0f32, 0.0f32);
        for _ in 0..2000 {
            let p = rng.point(2.0);
            type Band<'a> = &'a dyn Fn(Range<u32>) -> (f32, Vec3A);
            // Gradient scale: the sum over octaves of amplitude times lattice frequency.
            for (name, f, gscale) in [
                ("fbm", &(|r| fbm.eval(p, r)) as Band, 8.0 * 1.3 * 4.0),
                ("ridged", &(|r| ridged.eval(p, r)) as Band, 8.0 * 1.3 * 8.0),
            ] {
                let (v, g) = f(0..8);
                for m in [0, 1, 3, 5, 7, 8] {
                    let (v0, g0) = f(0..m);
                    let (v1, g1) = f(m..8);
                    let (dv, dg) = ((v0 + v1 - v).abs(), (g0 + g1 - g).length());
                    assert!(dv <= eps, "{name} value split at {m}: {v0} + {v1} != {v}");
                    assert!(dg <= eps * gscale, "{name} gradient split at {m}: {g0} + {g1} != {g}");
                    worst = (worst.0.max(dv), worst.1.max(dg / gscale));
                }
                let (a, b, c) = (f(0..2), f(2..5), f(5..8));
                assert!((a.0 + b.0 + c.0 - v).abs() <= eps, "{name} three-way split");
                // Empty, inverted and over-long ranges.
                assert_eq!(f(3..3), (0.0, Vec3A::ZERO));
                #[allow(clippy::reversed_empty_ranges)]
                let inverted = f(6..2);
                assert_eq!(inverted, (0.0, Vec3A::ZERO));
                assert_eq!(f(0..99), (v, g));
                assert_eq!(f(5..99), f(5..8));
            }
        }
        println!("band split: worst value error {:.1e}, worst gradient error / scale {:.1e}", worst.0, worst.1);
    }

    #[test]
    fn same_seed_same_field_any_order_other_seed_other_field() {
        let mut rng = Rng::at(5);
        let points: Vec<Vec3A> = (0..2000).map(|_| rng.point(10.0)).collect();
        let bits = |(v, g): (f32, Vec3A)| [v.to_bits(), g.x.to_bits(), g.y.to_bits(), g.z.to_bits()];
        let fields = |seed: u64| {
            let n = GradientNoise::new(seed);
            let f = Fbm::new(seed, 0.8, 6, 2.0, 0.5);
            let r = RidgedMultifractal::new(seed, 0.8, 6, 2.0, 1.0, 1.0, 2.0);
            move |p: Vec3A| [bits(n.eval(p)), bits(f.eval(p, 0..6)), bits(r.eval(p, 0..6))]
        };
        let a = fields(42);
        let forward: Vec<_> = points.iter().map(|p| a(*p)).collect();
        // A second instance, in reverse order, interleaved with another seed's evaluations.
        let (b, c) = (fields(42), fields(43));
        for (p, expected) in points.iter().zip(&forward).rev() {
            let _ = c(*p);
            assert_eq!(b(*p), *expected, "same seed, same bits at {p}");
        }
        for field in 0..3 {
            let differ = points.iter().zip(&forward).filter(|(p, e)| c(**p)[field][0] != e[field][0]).count();
            assert!(differ > points.len() * 99 / 100, "field {field}: another seed changed only {differ} values");
        }
        // Adding octaves leaves the coarse ones as they were.
        let (f6, f9) = (Fbm::new(7, 0.8, 6, 2.0, 0.5), Fbm::new(7, 0.8, 9, 2.0, 0.5));
        assert!(points.iter().all(|p| f6.eval(*p, 0..6) == f9.eval(*p, 0..6)));
        // An fBm and a ridged field of the same seed use unrelated streams.
        let r = RidgedMultifractal::new(7, 0.8, 6, 2.0, 1.0, 1.0, 2.0);
        assert_ne!(f6.ladder.table[0].noise, r.ladder.table[0].noise);
    }

    #[test]
    fn octaves_do_not_vanish_together() {
        // With lacunarity 2 every lattice point of octave 0 is one of each finer octave: without
        // the per-octave offsets all octaves would be zero there together.
        let fbm = Fbm::new(17, 1.0, 6, 2.0, 0.5);
        let first = &fbm.ladder.table[0];
        let mut rng = Rng::at(13);
        let mut mean_abs = 0.0;
        for _ in 0..1000 {
            let c = rng.point(20.0).round();
            let p = (c - (c.x + c.y + c.z) * G3 - first.offset) / first.scale;
            assert!(fbm.eval(p, 0..1).0.abs() < 1e-4, "octave 0 should vanish at its lattice point {p}");
            mean_abs += fbm.eval(p, 1..6).0.abs() / 1000.0;
        }
        println!("mean |octaves 1..6| at octave-0 lattice points: {mean_abs:.3} (bound {:.3})", fbm.bound(1..6));
        assert!(mean_abs > 0.1 * fbm.bound(1..6), "finer octaves vanish with octave 0: {mean_abs}");
    }

    #[test]
    fn fbm_bound_is_sharp_and_amplitudes_follow_the_gain() {
        let fbm = Fbm::new(12, 0.7, 6, 2.1, 0.5);
        let mut rng = Rng::at(8);
        assert!((fbm.bound(0..6) - (0..6).map(|k| 0.5f32.powi(k)).sum::<f32>()).abs() < 1e-6);
        for range in [0..6, 0..1, 2..5, 5..6] {
            let bound = fbm.bound(range.clone());
            let values: Vec<f32> = (0..100_000).map(|_| fbm.eval(rng.point(20.0), range.clone()).0).collect();
            let (_, sd, max) = mean_sd_max(&values);
            println!("fbm {range:?}: bound {bound:.5}, max |value| {max:.5} ({:.3} of it), sd {sd:.4}", max / bound);
            assert!(max <= bound * (1.0 + 1e-5), "{range:?}: {max} exceeds {bound}");
            if range.len() == 1 {
                assert!(max > 0.95 * bound, "{range:?}: single octave reaches only {max} of {bound}");
            }
        }
    }

    #[test]
    fn ridged_values_lie_in_zero_to_bound() {
        let mut rng = Rng::at(10);
        for r in [
            RidgedMultifractal::new(13, 1.0, 6, 2.0, 1.0, 1.0, 2.0),
            RidgedMultifractal::new(14, 1.0, 6, 2.0, 1.0, 0.9, 1.5),
        ] {
            assert!((r.bound(0..6) - 1.0).abs() < 1e-6);
            for range in [0..6, 0..2, 3..6] {
                let bound = r.bound(range.clone());
                let values: Vec<f32> = (0..100_000).map(|_| r.eval(rng.point(20.0), range.clone()).0).collect();
                let (lo, hi) = values.iter().fold((f32::MAX, f32::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
                let (mean, _, _) = mean_sd_max(&values);
                println!(
                    "ridged offset {} gain {} {range:?}: [{lo:.4}, {hi:.4}] mean {mean:.4}, bound {bound:.4}",
                    r.offset, r.gain
                );
                assert!(lo >= 0.0 && hi <= bound * (1.0 + 1e-5), "{range:?}: [{lo}, {hi}] outside [0, {bound}]");
                assert!(hi > 0.5 * bound, "{range:?}: bound {bound} far from the maximum {hi}");
            }
        }
    }

    /// Correlation of f between points `lag` apart in random directions, over a box of half-size
    /// `half`.
    fn autocorrelation(f: impl Fn(Vec3A) -> f32, lag: f32, half: f32, rng: &mut Rng) -> f32 {
        let (mut sab, mut saa, mut sbb) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..40_000 {
            let p = rng.point(half);
            let (a, b) = (f64::from(f(p)), f64::from(f(p + rng.direction() * lag)));
            (sab, saa, sbb) = (sab + a * b, saa + a * a, sbb + b * b);
        }
        (sab / (saa * sbb).sqrt()) as f32
    }

    #[test]
    fn each_octave_has_its_energy_at_its_wavelength() {
        let noise = GradientNoise::new(15);
        let fbm = Fbm::new(16, 0.7, 6, 2.1, 0.5);
        let mut rng = Rng::at(11);
        let lags = [0.05f32, 0.25, 0.5, 1.0, 2.0];
        let unit: Vec<f32> = lags.iter().map(|l| autocorrelation(|p| noise.eval(p).0, *l, 50.0, &mut rng)).collect();
        println!("noise autocorrelation at lags {lags:?} lattice units: {unit:.3?}");
        // Like a shell spectrum at wavelength 1 (sin(2 pi r) / (2 pi r)): near 1 at small lags, a
        // half at a quarter wavelength, zero from half a wavelength on.
        assert!(unit[0] > 0.95 && (0.35..0.65).contains(&unit[1]), "{unit:?}");
        assert!(unit[2..].iter().all(|c| c.abs() < 0.1), "{unit:?}");
        for k in [0, 3, 5] {
            let l = fbm.wavelength(k);
            assert!((l - 1.0 / (0.7 * 2.1f32.powi(k as i32))).abs() < 1e-6 * l);
            let corr: Vec<f32> =
                lags.iter().map(|x| autocorrelation(|p| fbm.eval(p, k..k + 1).0, x * l, 30.0 * l, &mut rng)).collect();
            println!("octave {k} (wavelength {l:.4} km) at lags {lags:?} wavelengths: {corr:.3?}");
            assert!(corr[0] > 0.95 && corr[4].abs() < 0.05, "octave {k}: {corr:?}");
            for (c, u) in corr.iter().zip(&unit) {
                assert!((c - u).abs() < 0.05, "octave {k} does not scale with its wavelength: {corr:?} vs {unit:?}");
            }
        }
    }

    /// Ratio of the 90th to the 10th percentile, over 500 places on a 1 km sphere, of the
    /// variance of f over a 9 x 9 patch 96 m wide (the local roughness).
    fn roughness_contrast(f: impl Fn(Vec3A) -> f32) -> f32 {
        let n = 500;
        let mut variances: Vec<f32> = (0..n)
            .map(|i| {
                // Fibonacci sphere: even coverage.
                let z = 1.0 - (2 * i + 1) as f32 / n as f32;
                let phi = i as f32 * 2.399_963;
                let c = Vec3A::new((1.0 - z * z).sqrt() * phi.cos(), (1.0 - z * z).sqrt() * phi.sin(), z);
                let (t1, t2) = (c.any_orthonormal_vector(), c.cross(c.any_orthonormal_vector()));
                let v: Vec<f32> = (-4..=4)
                    .flat_map(|a| {
                        (-4..=4).map(move |b| (c + t1 * (a as f32 * 0.012) + t2 * (b as f32 * 0.012)).normalize())
                    })
                    .map(&f)
                    .collect();
                let (_, sd, _) = mean_sd_max(&v);
                sd * sd
            })
            .collect();
        variances.sort_by(f32::total_cmp);
        variances[n * 9 / 10] / variances[n / 10]
    }

    #[test]
    fn ridged_times_low_frequency_noise_alternates_rough_and_smooth() {
        // Relief of wavelength 500 m down to 8 m; roughness from the bump band 4..7 (<= 31 m).
        let ridged = RidgedMultifractal::new(31, 2.0, 7, 2.0, 1.0, 1.0, 2.0);
        // With a huge gain every weight is 1: the ridges without the multifractal weighting.
        let unweighted = RidgedMultifractal::new(31, 2.0, 7, 2.0, 1.0, 1.0, 1e9);
        let patchy = RidgedMultifractal::new(31, 2.0, 7, 2.0, 1.0, 0.9, 1.5);
        let mask = Fbm::new(32, 1.0, 2, 2.0, 0.5);
        let m = |p: Vec3A| 0.5 + 0.5 * mask.eval(p, 0..2).0 / mask.bound(0..2);
        let fbm = Fbm::new(33, 2.0, 7, 2.0, 0.5);

        let product = roughness_contrast(|p| ridged.eval(p, 4..7).0 * m(p));
        let alone = roughness_contrast(|p| ridged.eval(p, 4..7).0);
        let flat = roughness_contrast(|p| unweighted.eval(p, 4..7).0);
        let homogeneous = roughness_contrast(|p| fbm.eval(p, 4..7).0);
        let patchy = roughness_contrast(|p| patchy.eval(p, 4..7).0 * m(p));
        println!(
            "roughness p90/p10: ridged x noise {product:.2}, ridged {alone:.2}, unweighted ridged {flat:.2}, \
             fBm {homogeneous:.2}, ridged (offset 0.9, gain 1.5) x noise {patchy:.1}"
        );
        assert!(product > 5.0, "ridged x noise does not alternate rough and smooth: {product}");
        // The measure is not just sampling scatter, and the weighting itself makes the patches.
        assert!(homogeneous < 2.0 && flat < 2.0, "homogeneous fields read as patchy: {homogeneous}, {flat}");
        assert!(alone > 1.5 * flat, "the weights do not modulate the roughness: {alone} vs {flat}");
        assert!(patchy > 20.0, "{patchy}");
    }
}
