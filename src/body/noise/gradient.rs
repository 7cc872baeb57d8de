//! Seeded 3D gradient noise (simplex, on a hashed lattice) with its analytic gradient: the
//! primitive the fractal sums are made of. Positions, values and gradients are in the units of
//! the lattice (the callers scale positions in km to it); every random choice is a fixed
//! integer hash of (key, lattice point).

use glam::{Mat4, Vec3A, Vec3Swizzles, Vec4};

use crate::hash::mix64;

/// Lattice steps of the hash: a lattice point's input is `key + i*PX + j*PY + k*PZ` (wrapping),
/// distinct for nearby points (the constants are odd and unrelated; tested on a 64^3 block), and
/// the mixer turns that linear structure into independent gradients. (Xor-ing the products
/// instead, a common shortcut, gives 39% of a 64^3 block an input already used.)
const PRIME_X: u64 = 0x9E37_79B9_7F4A_7C15;
const PRIME_Y: u64 = 0xC2B2_AE3D_27D4_EB4F;
const PRIME_Z: u64 = 0x1656_67B1_9E37_79F9;

/// Hash input of lattice point `c` under `key`.
#[inline(always)]
fn lattice_hash(key: u64, c: [i32; 3]) -> u64 {
    let axis = |c: i32, prime: u64| (c as i64 as u64).wrapping_mul(prime);
    key.wrapping_add(axis(c[0], PRIME_X)).wrapping_add(axis(c[1], PRIME_Y)).wrapping_add(axis(c[2], PRIME_Z))
}

/// Perlin's gradient set ("Improving noise", SIGGRAPH 2002): the twelve cube edges, which favour
/// no axis and make each dot product a sum of two coordinates, padded to sixteen (so four hash
/// bits pick one) by four of them that form a regular tetrahedron and so add no bias. w = 0.
const GRADIENTS: [Vec4; 16] = [
    Vec4::new(1.0, 1.0, 0.0, 0.0),
    Vec4::new(-1.0, 1.0, 0.0, 0.0),
    Vec4::new(1.0, -1.0, 0.0, 0.0),
    Vec4::new(-1.0, -1.0, 0.0, 0.0),
    Vec4::new(1.0, 0.0, 1.0, 0.0),
    Vec4::new(-1.0, 0.0, 1.0, 0.0),
    Vec4::new(1.0, 0.0, -1.0, 0.0),
    Vec4::new(-1.0, 0.0, -1.0, 0.0),
    Vec4::new(0.0, 1.0, 1.0, 0.0),
    Vec4::new(0.0, -1.0, 1.0, 0.0),
    Vec4::new(0.0, 1.0, -1.0, 0.0),
    Vec4::new(0.0, -1.0, -1.0, 0.0),
    Vec4::new(1.0, 1.0, 0.0, 0.0),
    Vec4::new(-1.0, 1.0, 0.0, 0.0),
    Vec4::new(0.0, -1.0, 1.0, 0.0),
    Vec4::new(0.0, -1.0, -1.0, 0.0),
];

/// Skew and unskew factors of the 3D simplex lattice: (sqrt(4) - 1) / 3 and (1 - 1/sqrt(4)) / 3.
const F3: f32 = 1.0 / 3.0;
pub(super) const G3: f32 = 1.0 / 6.0;

/// Squared radius of each corner's kernel (r^2 - |d|^2)^4. 0.5 is the largest for which a
/// kernel vanishes before the tetrahedra around its corner end, so the four corners of the
/// containing tetrahedron are all that contribute and the field is smooth (C^3) everywhere;
/// the common 0.6 leaves small jumps at tetrahedron faces, which bump shading would show.
const KERNEL_R2: f32 = 0.5;

/// The six tetrahedra of a skewed cell, by the bitmask of (x >= y, y >= z, z >= x) of the
/// offset d0 from the cell's corner 0: the axes stepped first and second on the way from corner 0
/// to corner 3 = (1, 1, 1), largest coordinate of d0 first. The cyclic masks 0 and 7 (all equal,
/// or NaN) take x then y; ties give adjacent tetrahedra, which agree on their common face.
const ORDER: [[usize; 2]; 8] = [[0, 1], [0, 2], [1, 0], [0, 1], [2, 1], [2, 0], [1, 2], [0, 1]];

/// Per tetrahedron and axis, the four lanes (corners 0..3) to add to d0 for the unskewed offsets
/// of p from the corners: corner n lies `step` cells up and adds n * G3 when unskewed.
const CORNER_OFFSETS: [[Vec4; 3]; 8] = {
    let mut table = [[Vec4::ZERO; 3]; 8];
    let mut m = 0;
    while m < 8 {
        let [first, second] = ORDER[m];
        let mut a = 0;
        while a < 3 {
            let step1 = if a == first { 1.0 } else { 0.0 };
            let step2 = if a == first || a == second { 1.0 } else { 0.0 };
            table[m][a] = Vec4::new(0.0, G3 - step1, 2.0 * G3 - step2, 3.0 * G3 - 1.0);
            a += 1;
        }
        m += 1;
    }
    table
};

/// The supremum of the unscaled sum is 0.013007157 (the four corner gradients turned towards a
/// point such as p = (0.5, 0.667, 0.333); found by maximising sum_c t_c^4 max_g g.d_c over a whole
/// cell). Dividing by it makes the range exactly [-1, 1], so the bounds below are sharp.
const NOISE_SCALE: f32 = 1.0 / 0.013_007_157;

/// Gradient index (0..16) of the lattice point with hash input `h`: the top four bits of the
/// SplitMix64 mix (tested below for uniformity and for independence of neighbouring points and
/// of seeds).
#[inline(always)]
fn gradient_index(h: u64) -> usize {
    (mix64(h) >> 60) as usize
}

/// Seeded 3D gradient noise: simplex noise (Perlin 2001, in Gustavson's formulation) with a
/// hashed lattice instead of a permutation table. Lattice in the units of `p` (vertex spacing
/// 0.87, two vertices per unit volume). Value in [-1, 1] (to f32 rounding), mean 0, standard
/// deviation 0.39, 0 at lattice points. Its correlation falls like that of a single wavelength
/// of 1: 0.97 at a lag of 0.05, 0.5 at 0.25, about 0 from 0.5 on, and exactly 0 beyond
/// 2 sqrt(0.5) = 1.41, where two points share no corner.
///
/// Simplex rather than Perlin's cubic noise: four corners per evaluation instead of eight, which
/// fit the four lanes of a SIMD vector, and a lattice less aligned with the axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GradientNoise {
    key: u64,
}

impl GradientNoise {
    /// Any seed; different seeds give unrelated fields.
    pub fn new(seed: u64) -> Self {
        GradientNoise { key: mix64(seed) }
    }

    /// Value and gradient (d value / d p, per unit of `p`) at `p`.
    #[inline]
    pub fn eval(&self, p: Vec3A) -> (f32, Vec3A) {
        let Corners { dx, dy, dz, gx, gy, gz } = self.corners(p);
        // Each corner adds t^4 (g.d) with t = max(r^2 - |d|^2, 0); its gradient is
        // t^4 g - 8 t^3 (g.d) d, since d(|d|^2)/dp = 2d.
        let t = (Vec4::splat(KERNEL_R2) - (dx * dx + dy * dy + dz * dz)).max(Vec4::ZERO);
        let t2 = t * t;
        let t4 = t2 * t2;
        let gd = gx * dx + gy * dy + gz * dz;
        let a = t2 * t * gd * 8.0;
        // Sum the lanes of the four quantities at once: transpose, add the rows.
        let s = Mat4::from_cols(t4 * gd, t4 * gx - a * dx, t4 * gy - a * dy, t4 * gz - a * dz).transpose();
        let sum = (s.x_axis + s.y_axis + s.z_axis + s.w_axis) * NOISE_SCALE;
        (sum.x, Vec3A::new(sum.y, sum.z, sum.w))
    }

    /// The value of [`Self::eval`] alone, bit for bit (the lanes summed in the same order),
    /// without the gradient's arithmetic.
    #[inline]
    pub fn value(&self, p: Vec3A) -> f32 {
        let Corners { dx, dy, dz, gx, gy, gz } = self.corners(p);
        let t = (Vec4::splat(KERNEL_R2) - (dx * dx + dy * dy + dz * dz)).max(Vec4::ZERO);
        let t2 = t * t;
        let v = t2 * t2 * (gx * dx + gy * dy + gz * dz);
        (v.x + v.y + v.z + v.w) * NOISE_SCALE
    }

    /// The four corners of the tetrahedron holding `p`: their unskewed offsets from `p` and
    /// their gradients, per axis, one corner per lane.
    #[inline(always)]
    fn corners(&self, p: Vec3A) -> Corners {
        // Skewed, the simplex lattice is the integer grid and each unit cube six tetrahedra.
        let cell = (p + (p.x + p.y + p.z) * F3).floor();
        let d0 = p - cell + (cell.x + cell.y + cell.z) * G3;
        // The containing tetrahedron, by a table rather than branches (which mispredict half
        // the time here); lanes are its four corners, d* their unskewed offsets from p per axis.
        let simplex = d0.cmpge(d0.yzx()).bitmask() as usize;
        let [first, second] = ORDER[simplex];
        let offsets = &CORNER_OFFSETS[simplex];
        let (dx, dy, dz) =
            (Vec4::splat(d0.x) + offsets[0], Vec4::splat(d0.y) + offsets[1], Vec4::splat(d0.z) + offsets[2]);

        // Corner hashes: a step along axis a adds that axis's constant to the hash input.
        // Saturating casts: beyond 2^31 the field repeats garbage, but deterministically.
        let primes = [PRIME_X, PRIME_Y, PRIME_Z];
        let h0 = lattice_hash(self.key, [cell.x as i32, cell.y as i32, cell.z as i32]);
        let h1 = h0.wrapping_add(primes[first]);
        let h2 = h1.wrapping_add(primes[second]);
        let h3 = h0.wrapping_add(PRIME_X.wrapping_add(PRIME_Y).wrapping_add(PRIME_Z));
        let g = Mat4::from_cols(
            GRADIENTS[gradient_index(h0)],
            GRADIENTS[gradient_index(h1)],
            GRADIENTS[gradient_index(h2)],
            GRADIENTS[gradient_index(h3)],
        )
        .transpose();
        Corners { dx, dy, dz, gx: g.x_axis, gy: g.y_axis, gz: g.z_axis }
    }
}

/// A point's four lattice corners, one per lane: offsets from the point and gradients by axis.
struct Corners {
    dx: Vec4,
    dy: Vec4,
    dz: Vec4,
    gx: Vec4,
    gy: Vec4,
    gz: Vec4,
}

#[cfg(test)]
mod tests {
    use super::super::tests::{Rng, check_gradient, mean_sd_max};
    use super::*;

    #[test]
    fn noise_gradient_matches_finite_differences() {
        let noise = GradientNoise::new(3);
        let mut rng = Rng::at(1);
        let points: Vec<Vec3A> = (0..5000).map(|_| rng.point(20.0)).collect();
        check_gradient("noise", |p| noise.eval(p), &points, 1e-3);
    }

    #[test]
    fn noise_is_the_integral_of_its_gradient_across_tetrahedron_faces() {
        // Along fine steps the value change must match the trapezoid rule on the gradient: a
        // jump at a face (as a kernel radius^2 of 0.6 gives) or a wrong tetrahedron would not.
        let noise = GradientNoise::new(4);
        let mut rng = Rng::at(7);
        let (step, mut worst, mut steps) = (5e-4f32, 0.0f32, 0);
        for _ in 0..1000 {
            let (mut p, dir) = (rng.point(2.0), rng.direction());
            let (mut v, mut g) = noise.eval(p);
            for _ in 0..1000 {
                let q = p + dir * step;
                let (w, h) = noise.eval(q);
                let err = (w - v - 0.5 * (g + h).dot(q - p)).abs();
                worst = worst.max(err);
                (p, v, g) = (q, w, h);
                steps += 1;
            }
        }
        // Trapezoid error ~ |f'''| step^3 / 12 plus f32 rounding of the values (~1e-7).
        println!("{steps} steps of {step}: worst |dv - mean gradient . dp| {worst:.2e}");
        assert!(worst < 5e-6, "value and gradient disagree along a path: {worst}");
    }

    #[test]
    fn lattice_hash_is_uniform_and_independent_between_neighbours_and_seeds() {
        let index = |key: u64, c: [i32; 3]| gradient_index(lattice_hash(key, c));
        let (key, other) = (GradientNoise::new(77).key, GradientNoise::new(78).key);
        let lattice: Vec<[i32; 3]> =
            (-32..32).flat_map(|i| (-32..32).flat_map(move |j| (-32..32).map(move |k| [i, j, k]))).collect();
        // No two points of the block share a hash input.
        let mut inputs: Vec<u64> = lattice.iter().map(|c| lattice_hash(key, *c)).collect();
        inputs.sort_unstable();
        inputs.dedup();
        assert_eq!(inputs.len(), lattice.len(), "lattice points share hash inputs");
        let chi2 = |counts: &[u32]| {
            let expected = lattice.len() as f64 / counts.len() as f64;
            counts.iter().map(|c| (f64::from(*c) - expected).powi(2) / expected).sum::<f64>()
        };
        let mut single = [0u32; 16];
        lattice.iter().for_each(|c| single[index(key, *c)] += 1);
        // 15 degrees of freedom: mean 15, sd 5.5.
        println!("gradient index chi2 {:.1} (15 dof)", chi2(&single));
        assert!(chi2(&single) < 50.0, "gradient indices not uniform: {single:?}");
        // 255 degrees of freedom: mean 255, sd 22.6. Corner pairs of one tetrahedron or cell, and
        // the same corner under two seeds.
        for (name, shift, key2) in [
            ("x", [1, 0, 0], key),
            ("y", [0, 1, 0], key),
            ("z", [0, 0, 1], key),
            ("xyz", [1, 1, 1], key),
            ("x-y", [1, -1, 0], key),
            ("2x", [2, 0, 0], key),
            ("seed", [0; 3], other),
        ] {
            let mut pairs = [0u32; 256];
            for c in &lattice {
                let d = [c[0] + shift[0], c[1] + shift[1], c[2] + shift[2]];
                pairs[index(key, *c) * 16 + index(key2, d)] += 1;
            }
            println!("neighbour {name} pair chi2 {:.1} (255 dof)", chi2(&pairs));
            assert!(chi2(&pairs) < 400.0, "gradient indices of neighbours {name} correlated");
        }
    }

    #[test]
    fn the_value_alone_is_the_value_of_eval_bit_for_bit() {
        let noise = GradientNoise::new(12);
        let mut rng = Rng::at(3);
        for _ in 0..100_000 {
            let p = rng.point(50.0);
            assert_eq!(noise.value(p).to_bits(), noise.eval(p).0.to_bits(), "at {p}");
        }
    }

    #[test]
    fn noise_statistics() {
        let noise = GradientNoise::new(9);
        let mut rng = Rng::at(6);
        let values: Vec<f32> = (0..100_000).map(|_| noise.eval(rng.point(100.0)).0).collect();
        let (mean, sd, max) = mean_sd_max(&values);
        println!("noise over 100k samples: mean {mean:.5}, sd {sd:.4}, max |value| {max:.4}");
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((0.3..0.5).contains(&sd), "sd {sd}");
        // Within [-1, 1], and the scale is sharp: samples come close to the supremum.
        assert!(max <= 1.0 + 1e-5 && max > 0.95, "max |value| {max}");
        // Zero at the lattice points (unskewed integer points).
        for _ in 0..1000 {
            let c = rng.point(50.0).round();
            let (v, _) = noise.eval(c - (c.x + c.y + c.z) * G3);
            assert!(v.abs() < 1e-4, "value {v} at lattice point {c}");
        }
    }
}
