//! Boulders: instances of the rock library placed on the finished (displaced) surface.
//!
//! Each boulder gets a uniformly random spot (by area), a uniformly random orientation, a
//! size from its class, and is sunk into the ground: the ground under its lowest vertices is
//! probed with rays, and the rock is lowered until each of them lies below the ground under
//! it by its sink share of its height, so it never floats on a slope. Medium and
//! large boulders are kept apart (no two of them interpenetrate); small ones may touch.

use glam::{Quat, Vec3, Vec3A};
use rayon::prelude::*;

use super::config::{BoulderClass, BouldersConfig};
use super::craters::SurfaceSampler;
use super::population::{Absolute, Bounds, truncated_power_law};
use super::rocks::{Detail, RockLibrary};
use crate::accel::blas::MeshBvh;
use crate::accel::instances::Placement;
use crate::geometry::mesh::Mesh;
use crate::hash::{Rng, mix64};

/// Size class of a boulder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SizeClass {
    Small,
    Medium,
    Large,
}

impl SizeClass {
    pub fn name(self) -> &'static str {
        match self {
            SizeClass::Small => "small",
            SizeClass::Medium => "medium",
            SizeClass::Large => "large",
        }
    }
}

/// One placed boulder, body frame, km.
#[derive(Debug, Clone, PartialEq)]
pub struct Boulder {
    pub id: u32,
    /// Centre of its base on the surface, km.
    pub base: Vec3,
    /// Local up at the base (unit).
    pub up: Vec3,
    /// Longest extent, km.
    pub size_km: f32,
    pub class: SizeClass,
    pub prototype: u32,
    /// Rotation of the prototype frame into the body frame.
    pub rotation: Quat,
    /// Where the prototype's origin sits, km.
    pub translation: Vec3,
    /// Factor on the law's albedo ([`super::albedo::boulder_factors`]; 1 without a spread).
    pub albedo: f32,
}

impl Boulder {
    pub fn placement(&self) -> Placement {
        Placement {
            prototype: self.prototype,
            rotation: self.rotation,
            scale: self.size_km,
            translation: self.translation,
        }
    }
}

/// How many boulders of which class and size: from the classes, from one power law split
/// into classes by the class size ranges, or from an absolute population (classed the same
/// way by their share of the radius); each thins out across the model's resolution.
fn draws(cfg: &BouldersConfig, bounds: &Bounds, absolute: Option<&Absolute>, rng: &mut Rng) -> Vec<(SizeClass, f32)> {
    let radius_km = bounds.radius_km;
    let mut out = Vec::new();
    let classes = [(SizeClass::Large, &cfg.large), (SizeClass::Medium, &cfg.medium), (SizeClass::Small, &cfg.small)];
    let class_of = |s: f64| {
        if s >= cfg.large.size[0] {
            SizeClass::Large
        } else if s >= cfg.medium.size[0] {
            SizeClass::Medium
        } else {
            SizeClass::Small
        }
    };
    if let Some(a) = absolute {
        let [lo, hi] = a.drawn;
        for _ in 0..a.count {
            let s = truncated_power_law(rng, lo, hi, cfg.power_law_slope);
            out.push((class_of(s / f64::from(radius_km)), s as f32));
        }
        out.sort_by(|a, b| b.1.total_cmp(&a.1));
    } else if cfg.distribution == "power-law" {
        let [lo, hi] = cfg.power_law_size;
        for _ in 0..cfg.power_law_count {
            let s = truncated_power_law(rng, lo, hi, cfg.power_law_slope);
            out.push((class_of(s), s as f32 * radius_km));
        }
        // Largest first: they claim their room before the small ones fill around them.
        out.sort_by(|a, b| b.1.total_cmp(&a.1));
    } else {
        for (class, c) in classes {
            let BoulderClass { count, size } = c;
            for _ in 0..rng.int(count[0], count[1]) {
                out.push((class, truncated_power_law(rng, size[0], size[1], 2.5) as f32 * radius_km));
            }
        }
    }
    if let Some(cut) = bounds.cut {
        let stream = rng.next_u64();
        out = out.into_iter().enumerate().filter(|(k, d)| cut.keeps(d.1, stream, *k as u64)).map(|(_, d)| d).collect();
    }
    out
}

/// Extent of a rotated prototype along `up`: (lowest, highest), prototype units.
fn vertical_extent(points: &[Vec3], rotation: Quat, up: Vec3) -> (f32, f32) {
    points.iter().map(|&p| (rotation * p).dot(up)).fold((f32::MAX, f32::MIN), |(lo, hi), h| (lo.min(h), hi.max(h)))
}

/// A prototype's distinct vertices (its mesh has one per face corner, for split normals).
fn distinct_points(proto: &Mesh) -> Vec<Vec3> {
    let mut pts: Vec<Vec3> = proto.positions.clone();
    pts.sort_unstable_by(|a, b| a.to_array().partial_cmp(&b.to_array()).unwrap_or(std::cmp::Ordering::Equal));
    pts.dedup();
    pts
}

/// Vertices of the rotated prototype probed against the ground: the lowest ones.
const PROBES: usize = 8;

/// How far along `up` the prototype origin may sit above `base` (km) so that each of its
/// lowest vertices is at least `depth` km under the ground right below it (ground found by
/// rays cast down onto the body): the rock is sunk by the worst of them, so it cannot float
/// however the ground slopes under it.
fn seat(body: &MeshBvh, points: &[Vec3], rotation: Quat, size: f32, base: Vec3, up: Vec3, depth: f32) -> f32 {
    let mut low: Vec<Vec3> = points.iter().map(|&p| rotation * p * size).collect();
    let k = PROBES.min(low.len());
    if k < low.len() {
        low.select_nth_unstable_by(k - 1, |a, b| a.dot(up).total_cmp(&b.dot(up)));
    }
    let lift = 4.0 * size + 1e-6;
    let mut seat = f32::INFINITY;
    for v in &low[..k] {
        let h = v.dot(up);
        let beside = *v - up * h;
        let from = base + beside + up * lift;
        // Ground height along up at that spot, relative to the base (0 if no ground found).
        let ground =
            body.intersect(Vec3A::from(from), Vec3A::from(-up), 0.0, 2.0 * lift).map_or(0.0, |g| lift - g.tri.t);
        seat = seat.min(ground - depth - h);
    }
    seat
}

/// Places the boulders of `cfg` on `body` (its final surface and tree). `rocks` is the rock
/// library (prototype frame, longest extent 1); boulders smaller than `coarse_below_km` take
/// their rock's coarse version; `bounds` scale the counted classes (the radius) and bound an
/// `absolute` population. Deterministic for a seed, whatever the threads.
#[allow(clippy::too_many_arguments)]
pub fn place(
    body: &Mesh,
    tree: &MeshBvh,
    rocks: &RockLibrary,
    coarse_below_km: f32,
    cfg: &BouldersConfig,
    bounds: &Bounds,
    absolute: Option<&Absolute>,
    seed: u64,
) -> Vec<Boulder> {
    let mut rng = Rng::new(seed);
    let draws = draws(cfg, bounds, absolute, &mut rng);
    let sampler = SurfaceSampler::new(body);
    let points: Vec<Vec<Vec3>> = rocks.meshes.iter().map(distinct_points).collect();
    let place_one = |k: usize, class: SizeClass, size: f32, attempt: u64| -> Boulder {
        let mut r = Rng::new(mix64(seed ^ (k as u64).wrapping_mul(0xa076_1d64_78bd_642f) ^ attempt << 48));
        let (base, up) = sampler.sample(body, &mut r);
        let shape = r.int(0, rocks.shapes - 1);
        let detail = if size < coarse_below_km { Detail::Coarse } else { Detail::Full };
        let prototype = rocks.prototype(shape, detail);
        let rotation = r.rotation();
        let sink = r.range(cfg.sink[0], cfg.sink[1]) as f32;
        // Seated as the full rock at either detail: the seat probes the lowest few vertices,
        // which on the coarse mesh reach higher up its sides and would sink it deeper.
        let pts = &points[rocks.prototype(shape, Detail::Full) as usize];
        let (lo, hi) = vertical_extent(pts, rotation, up);
        // Its lowest points `sink` of its height under the ground below them.
        let translation = base + up * seat(tree, pts, rotation, size, base, up, sink * (hi - lo) * size);
        Boulder { id: k as u32, base, up, size_km: size, class, prototype, rotation, translation, albedo: 1.0 }
    };
    // Medium and large ones one by one, rejecting overlaps among them (bounding spheres).
    let mut out: Vec<Boulder> = Vec::with_capacity(draws.len());
    let mut kept: Vec<(Vec3, f32)> = Vec::new();
    let big: Vec<usize> = (0..draws.len()).filter(|&k| draws[k].0 != SizeClass::Small).collect();
    for &k in &big {
        let (class, size) = draws[k];
        for attempt in 0..64u64 {
            let b = place_one(k, class, size, attempt);
            let r = 0.5 * size;
            if kept.iter().all(|(c, rc)| c.distance(b.translation) > r + rc) || attempt == 63 {
                kept.push((b.translation, r));
                out.push(b);
                break;
            }
        }
    }
    let small: Vec<Boulder> = (0..draws.len())
        .into_par_iter()
        .filter(|&k| draws[k].0 == SizeClass::Small)
        .map(|k| place_one(k, draws[k].0, draws[k].1, 0))
        .collect();
    out.extend(small);
    out.sort_by_key(|b| b.id);
    for (i, b) in out.iter_mut().enumerate() {
        b.id = i as u32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes;

    fn field(seed: u64) -> (Mesh, Vec<Boulder>, Vec<Mesh>) {
        let body = shapes::icosphere(1.0, 5);
        let tree = MeshBvh::build(&body);
        let rocks = RockLibrary::new(1, 10);
        let cfg = BouldersConfig {
            small: BoulderClass { count: [2000, 2000], size: [0.004, 0.01] },
            medium: BoulderClass { count: [50, 50], size: [0.02, 0.04] },
            large: BoulderClass { count: [3, 3], size: [0.08, 0.12] },
            ..BouldersConfig::default()
        };
        // Boulders under 0.006 km take the coarse rocks.
        let b = place(&body, &tree, &rocks, 0.006, &cfg, &Bounds::new(&body, None, None), None, seed);
        (body, b, rocks.meshes)
    }

    #[test]
    fn boulders_sit_in_the_ground_and_large_ones_keep_apart() {
        let (_, bs, protos) = field(3);
        assert_eq!(bs.len(), 2053);
        for b in &bs {
            assert_eq!(b.prototype >= 10, b.size_km < 0.006, "{} km boulder, prototype {}", b.size_km, b.prototype);
        }
        assert!(
            bs.iter().any(|b| b.prototype >= 10) && bs.iter().any(|b| b.class == SizeClass::Small && b.prototype < 10)
        );
        assert_eq!(bs.iter().filter(|b| b.class == SizeClass::Large).count(), 3);
        for b in &bs {
            // The base is on the unit sphere (its facets), up is radial.
            assert!((b.base.length() - 1.0).abs() < 2e-3, "{}", b.base.length());
            assert!(b.up.dot(b.base.normalize()) > 0.999);
            // The rock's lowest point is under the ground, its highest above it.
            let (lo, hi) = vertical_extent(&protos[b.prototype as usize].positions, b.rotation, b.up);
            let bottom = (b.translation - b.base).dot(b.up) + lo * b.size_km;
            let top = (b.translation - b.base).dot(b.up) + hi * b.size_km;
            assert!(bottom < -0.1 * (hi - lo) * b.size_km * 0.9 && top > 0.0, "bottom {bottom} top {top}");
        }
        let big: Vec<&Boulder> = bs.iter().filter(|b| b.class != SizeClass::Small).collect();
        for (i, a) in big.iter().enumerate() {
            for b in &big[i + 1..] {
                assert!(a.translation.distance(b.translation) > 0.5 * (a.size_km + b.size_km));
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_field_and_another_seed_another() {
        assert_eq!(field(3).1, field(3).1);
        assert_ne!(field(3).1[0], field(4).1[0]);
    }
}
