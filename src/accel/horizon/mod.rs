//! Per-triangle horizons of the body: the sine of an elevation above each triangle's own plane
//! that no ray leaving the triangle can exceed and still meet a surface. A bounce ray above it
//! is known to leave the scene, so it ends without a walk of the tree (`render::integrator`,
//! `render.horizons`), which changes no pixel.
//!
//! The bound is conservative, never optimistic. Rays leave a hit at p + offset n (the facet
//! normal n outward); the origins are taken as the triangle lifted by half the offset (f32
//! rounding of p is ~1e-7 of the radius, the offset 4e-6), and a point q is seen from an
//! origin o at sin(elevation) = n . (q - o) / |q - o|. Far geometry is bounded box by box down
//! the tree (height above the origins' plane over the boxes' distance); a nearby triangle,
//! clipped to the part above the origins' plane, by a line in the plane that separates its
//! projection from the triangle's: its height over its distance from that line is a ratio of
//! affine functions, largest at a vertex, and bounds tan(elevation). A boulder placement is
//! bounded by its box (touching the triangle's: no bound).

mod leaf_filter;
mod source;

use glam::DVec3;
use rayon::prelude::*;

use super::blas::MeshBvh;
use super::instances::InstanceField;
use crate::geometry::mesh::Mesh;
use leaf_filter::{LeafFilter, SlotCorners};
use source::Source;

/// Sine of the elevation when nothing is known: every direction may meet something.
pub const NO_BOUND: f32 = 1.0;
/// Boulder placements gathered for a triangle before it is given no bound.
const GATHER_LIMIT: usize = 4096;
/// The build's own version: raise it whenever a change to the build changes a single bound, so
/// that horizons stored by the set-up cache before the change are never read after it.
/// 2: the f32 leaf filter and the own-edge rejection (Bennu's bounds are the same bits as
/// version 1's; a tie in rounding elsewhere could differ).
pub const BUILD_VERSION: u32 = 2;

/// The horizon of each body face, by face index (sine of the elevation above the outward facet
/// plane; [`NO_BOUND`] where there is none).
#[derive(Debug, Clone)]
pub struct Horizons {
    sin: Vec<f32>,
}

impl Horizons {
    /// Bounds every face of `mesh` (whose tree is `tree`) against the mesh and the boulders;
    /// `offset_km`: how far rays leave a surface along its facet normal.
    pub fn build(mesh: &Mesh, tree: &MeshBvh, boulders: Option<&InstanceField>, offset_km: f32) -> Self {
        // In the tree's slot order, so that neighbours, which walk much the same triangles,
        // run one after another on a core and find them in its cache.
        let slots = &tree.tree().slots;
        let corners = SlotCorners::new(tree);
        let by_slot: Vec<f32> = slots
            .par_iter()
            .map(|&f| {
                let t = mesh.triangles[f as usize];
                let v = t.map(|i| mesh.positions[i as usize].as_dvec3());
                face_horizon(v, tree, &corners, boulders, offset_km as f64)
            })
            .collect();
        let mut sin = vec![NO_BOUND; mesh.triangles.len()];
        for (&f, s) in slots.iter().zip(by_slot) {
            sin[f as usize] = s;
        }
        Horizons { sin }
    }

    /// No bound anywhere (the horizons switched off); holds nothing.
    pub fn none() -> Self {
        Horizons { sin: Vec::new() }
    }

    /// Horizons built before (the set-up cache's), by face index.
    pub fn from_sines(sin: Vec<f32>) -> Self {
        Horizons { sin }
    }

    /// The sine of each face's horizon, by face index (empty when none were built).
    pub fn sines(&self) -> &[f32] {
        &self.sin
    }

    #[inline]
    pub fn sin(&self, face: u32) -> f32 {
        self.sin.get(face as usize).copied().unwrap_or(NO_BOUND)
    }

    /// Share of faces with a bound below 1, and the mean cosine-weighted probability of the
    /// band below each horizon (1 - sin^2 of the escape cap's angle: the bounce directions
    /// still traced), for reports.
    pub fn summary(&self) -> (f64, f64) {
        let n = self.sin.len().max(1) as f64;
        let bounded = self.sin.iter().filter(|&&s| s < NO_BOUND).count() as f64 / n;
        // Directions within acos(s) of the normal escape: cosine-weighted they are 1 - s^2.
        let band = self.sin.iter().map(|&s| f64::from(s).powi(2)).sum::<f64>() / n;
        (bounded, band)
    }

    pub fn memory_bytes(&self) -> usize {
        self.sin.len() * 4
    }
}

fn face_horizon(
    v: [DVec3; 3],
    tree: &MeshBvh,
    corners: &SlotCorners,
    boulders: Option<&InstanceField>,
    offset: f64,
) -> f32 {
    let Some(src) = Source::new(v, offset) else { return NO_BOUND };
    let filter = LeafFilter::new(&src, corners);
    // One walk of the tree, nearest boxes first: the neighbours, which set the bound, come in
    // first, and the floor they raise drops every far box that cannot beat it. A leaf's
    // triangles go through the f32 filter together; the few it keeps get the f64 bound.
    let floor = std::cell::Cell::new(0.0f64);
    tree.tree().visit_nearest(
        |b| src.keep(b, floor.get() as f32),
        |first, count| {
            for lane in (0..count).step_by(4) {
                let n = (count - lane).min(4);
                let mut mask = filter.may_exceed(corners, first + lane, n, floor.get());
                while mask != 0 {
                    let s = first + lane + mask.trailing_zeros();
                    mask &= mask - 1;
                    let b = src.triangle_bound(tree.slot_triangle(s).map(|p| p.as_dvec3()), floor.get());
                    floor.set(floor.get().max(b));
                }
            }
        },
    );
    let mut best = floor.get();
    if best >= 1.0 {
        return NO_BOUND;
    }
    let mut slots = Vec::new();
    if let Some(field) = boulders {
        slots.clear();
        let floor = best as f32;
        if !field.gather(|b| src.keep(b, floor).0, &mut slots, GATHER_LIMIT) {
            return NO_BOUND;
        }
        for &i in &slots {
            let (lo, hi) = field.placement_box(i);
            best = best.max(src.box_bound(lo.as_dvec3(), hi.as_dvec3()));
        }
    }
    // Round up into f32 so the stored bound is never below the computed one.
    let s = (best + 1e-6) as f32;
    if s >= 0.999 { NO_BOUND } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;
    use glam::Vec3A;

    /// Brute force: from random points of random faces, lifted by the offset, rays at random
    /// directions above each face's horizon meet nothing, and the horizons are not all 1.
    fn escapes_above_every_horizon(mesh: &Mesh, boulders: Option<&InstanceField>) -> (f64, f64) {
        let tree = MeshBvh::build(mesh);
        let offset = 4e-6 * mesh.bounding_radius();
        let h = Horizons::build(mesh, &tree, boulders, offset);
        let (bounded, band) = h.summary();
        eprintln!("bounded {bounded:.4}, mean band {band:.4}");
        let mut rng = crate::hash::Rng::new(99);
        let mut tested = 0;
        for _ in 0..200_000 {
            let f = (rng.unit_f32() * mesh.triangles.len() as f32) as usize % mesh.triangles.len();
            let s = h.sin(f as u32);
            if s >= NO_BOUND {
                continue;
            }
            let t = mesh.triangles[f].map(|i| Vec3A::from(mesh.positions[i as usize]));
            let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
            let (mut a, mut b) = (rng.unit_f32(), rng.unit_f32());
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            let p = t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b + n * offset;
            // A direction in the cap above the horizon, leaning as far out as it may.
            let (t1, t2) = n.any_orthonormal_pair();
            let z = s + (1.0 - s) * rng.unit_f32().powi(4) + 1e-6;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = std::f32::consts::TAU * rng.unit_f32();
            let d = (t1 * r * phi.cos() + t2 * r * phi.sin() + n * z).normalize();
            assert!(tree.intersect(p, d, 0.0, f32::INFINITY).is_none(), "face {f}: horizon {s}, ray {d:?} hits");
            if let Some(field) = boulders {
                let hit = field.intersect(p, d, 0.0, f32::INFINITY);
                assert!(hit.is_none(), "face {f}: horizon {s}, ray {d:?} hits a boulder");
            }
            tested += 1;
        }
        assert!(tested > 10_000, "{tested}");
        (bounded, band)
    }

    #[test]
    fn no_ray_above_a_horizon_meets_the_bumpy_sphere() {
        // An icosphere with radial bumps on the scale of a few faces: folds of every slope.
        let mut m = icosphere(1.0, 4);
        for p in &mut m.positions {
            let k = 1.0 + 0.03 * (7.0 * p.x).sin() * (5.0 * p.y).cos() + 0.02 * (11.0 * p.z).sin();
            *p *= k;
        }
        let (bounded, band) = escapes_above_every_horizon(&m, None);
        // Measured: every face bounded, mean band 0.004.
        assert!(bounded > 0.99 && band < 0.01, "{bounded} {band}");
    }

    #[test]
    fn the_horizons_are_the_same_bits_on_any_number_of_threads() {
        let mut m = icosphere(1.0, 4);
        for p in &mut m.positions {
            *p *= 1.0 + 0.03 * (7.0 * p.x).sin() * (5.0 * p.y).cos();
        }
        let tree = MeshBvh::build(&m);
        let offset = 4e-6 * m.bounding_radius();
        let on = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let h = pool.install(|| Horizons::build(&m, &tree, None, offset));
            h.sines().iter().map(|s| s.to_bits()).collect::<Vec<_>>()
        };
        let one = on(1);
        assert_eq!(one.len(), m.triangles.len());
        assert!(one.iter().any(|&s| f32::from_bits(s) < NO_BOUND));
        assert_eq!(one, on(2));
        assert_eq!(one, on(3));
    }

    #[test]
    fn no_ray_above_a_horizon_meets_a_boulder() {
        // The bumpy sphere with 400 boulders half sunk into it, 1 to 5 % of its radius.
        let mut m = icosphere(1.0, 4);
        for p in &mut m.positions {
            *p *= 1.0 + 0.03 * (7.0 * p.x).sin() * (5.0 * p.y).cos();
        }
        let mut rng = crate::hash::Rng::new(7);
        let field = super::super::instances::scattered_on_unit_sphere(400, 0.01, 0.05, &mut rng);
        let (bounded, band) = escapes_above_every_horizon(&m, Some(&field));
        // A boulder is bounded by its box, and a face whose origins' box it touches gets no
        // bound: measured 17.9 % of faces keep one (mean band 0.891), against all of them
        // without boulders.
        eprintln!("with boulders: bounded {bounded:.3}, band {band:.3}");
        assert!(bounded > 0.09 && bounded < 0.99, "{bounded}");
    }

    fn bennu() -> Mesh {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/bennu.ply");
        crate::geometry::load::load_mesh(&path).expect("models/bennu.ply").0
    }

    /// CPU seconds of this process (user and system), for the timing below.
    fn cpu_seconds() -> f64 {
        // SAFETY: rusage is plain data that getrusage fills.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
        let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        s(usage.ru_utime) + s(usage.ru_stime)
    }

    #[test]
    #[ignore = "a timing, not a check: cargo test --release --lib horizon_build_time -- --ignored --nocapture"]
    fn horizon_build_time_on_bennu() {
        // REGOLITH_HORIZON_DUMP=path writes the sines (f32, little-endian) for comparing builds.
        let mesh = bennu();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius();
        for threads in [2, 1] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            for _ in 0..3 {
                let (t, cpu) = (std::time::Instant::now(), cpu_seconds());
                let h = pool.install(|| Horizons::build(&mesh, &tree, None, offset));
                let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu);
                let (bounded, band) = h.summary();
                eprintln!(
                    "horizons of {} faces on {threads} threads: {wall:.3} s, {cpu:.3} CPU-s (bounded {bounded:.6}, \
                     band {band:.6})",
                    mesh.face_count()
                );
                if let Some(path) = std::env::var_os("REGOLITH_HORIZON_DUMP") {
                    let bytes: Vec<u8> = h.sines().iter().flat_map(|s| s.to_le_bytes()).collect();
                    std::fs::write(path, bytes).unwrap();
                }
            }
        }
    }

    #[test]
    fn no_ray_above_a_horizon_meets_bennu() {
        let (bounded, band) = escapes_above_every_horizon(&bennu(), None);
        // The README's figures: every face bounded (to 1e-4), mean band 0.090 (held at 2x).
        assert!(bounded > 0.95 && band < 0.18, "{bounded} {band}");
    }
}
