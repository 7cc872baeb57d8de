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

use glam::{DVec2, DVec3, Vec3A, Vec4};
use rayon::prelude::*;

use super::blas::MeshBvh;
use super::instances::InstanceField;
use super::wide::ChildBoxes;
use crate::geometry::mesh::Mesh;

/// Sine of the elevation when nothing is known: every direction may meet something.
pub const NO_BOUND: f32 = 1.0;
/// Boulder placements gathered for a triangle before it is given no bound.
const GATHER_LIMIT: usize = 4096;
/// The build's own version: raise it whenever a change to the build changes a single bound, so
/// that horizons stored by the set-up cache before the change are never read after it.
pub const BUILD_VERSION: u32 = 1;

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
        let by_slot: Vec<f32> = slots
            .par_iter()
            .map(|&f| {
                let t = mesh.triangles[f as usize];
                let v = t.map(|i| mesh.positions[i as usize].as_dvec3());
                face_horizon(v, tree, boulders, offset_km as f64)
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

/// The triangle rays leave from, prepared for the bounds (body frame, km, f64).
struct Source {
    /// Unit outward facet normal.
    n: DVec3,
    /// n . o for every origin o (the triangle lifted by half the ray offset).
    plane: f64,
    /// In-plane axes and the triangle's corners in them.
    e1: DVec3,
    e2: DVec3,
    corners: [DVec2; 3],
    /// Outward unit normal of each edge in the plane, and the edge's offset along it.
    edge_axes: [(DVec2, f64); 3],
    /// The same lines in 3D: a point p lies l = m . p - reach beyond edge i (slack included).
    edge_lines: [(DVec3, f64); 3],
    /// In-plane rounding allowance, km.
    slack: f64,
    /// The origins' box, widened by the slack (f32, for the tree's boxes).
    lo: Vec3A,
    hi: Vec3A,
    /// The same box in f64 (the triangles' test).
    lo64: DVec3,
    hi64: DVec3,
}

fn face_horizon(v: [DVec3; 3], tree: &MeshBvh, boulders: Option<&InstanceField>, offset: f64) -> f32 {
    let Some(src) = Source::new(v, offset) else { return NO_BOUND };
    // One walk of the tree, nearest boxes first: the neighbours, which set the bound, come in
    // first, and the floor they raise drops every far box that cannot beat it.
    let floor = std::cell::Cell::new(0.0f64);
    tree.tree().visit_nearest(
        |b| src.keep(b, floor.get() as f32),
        |s| {
            let b = src.triangle_bound(tree.slot_triangle(s).map(|p| p.as_dvec3()), floor.get());
            floor.set(floor.get().max(b));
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

/// Outward unit normals of a triangle's edges (in its plane) and their offsets.
fn edge_axes(c: [DVec2; 3]) -> [(DVec2, f64); 3] {
    std::array::from_fn(|i| {
        let (a, b, other) = (c[i], c[(i + 1) % 3], c[(i + 2) % 3]);
        let mut m = (b - a).perp().normalize_or_zero();
        if m.dot(other - a) > 0.0 {
            m = -m;
        }
        (m, m.dot(a))
    })
}

impl Source {
    /// The face `v` (outward by the right-hand rule) whose rays leave `offset` (km) along its
    /// normal; None when it is degenerate.
    fn new(v: [DVec3; 3], offset: f64) -> Option<Self> {
        let cross = (v[1] - v[0]).cross(v[2] - v[0]);
        if cross.length_squared() == 0.0 || !cross.is_finite() {
            return None;
        }
        let n = cross.normalize();
        let lift = 0.5 * offset;
        let e1 = (v[1] - v[0]).normalize();
        let e2 = n.cross(e1);
        let slack = 0.05 * offset;
        let lifted = v.map(|p| p + n * lift);
        let lo = lifted[0].min(lifted[1]).min(lifted[2]) - DVec3::splat(slack);
        let hi = lifted[0].max(lifted[1]).max(lifted[2]) + DVec3::splat(slack);
        let corners = v.map(|p| DVec2::new(e1.dot(p), e2.dot(p)));
        let edge_axes = edge_axes(corners);
        let edge_lines = edge_axes.map(|(m, reach)| (e1 * m.x + e2 * m.y, reach + slack));
        Some(Source {
            n,
            plane: n.dot(v[0]) + lift,
            e1,
            e2,
            corners,
            edge_axes,
            edge_lines,
            slack,
            lo: lo.as_vec3a(),
            hi: hi.as_vec3a(),
            lo64: lo.as_vec3a().as_dvec3(),
            hi64: hi.as_vec3a().as_dvec3(),
        })
    }

    /// Mask of the boxes that may hold a point above the origins' plane seen at a sine of
    /// elevation above `floor`, and each box's distance from the origins (km).
    #[inline]
    fn keep(&self, b: &ChildBoxes, floor: f32) -> (u32, Vec4) {
        let mut top = Vec4::ZERO;
        let mut d2 = Vec4::ZERO;
        for a in 0..3 {
            let na = Vec4::splat(self.n[a] as f32);
            top += (b.min[a] * na).max(b.max[a] * na);
            let gap = (Vec4::splat(self.lo[a]) - b.max[a]).max(b.min[a] - Vec4::splat(self.hi[a])).max(Vec4::ZERO);
            d2 += gap * gap;
        }
        // f32 rounding of the support and distance: widen by a part in 10^5 of the plane value.
        let tol = (self.plane.abs() as f32) * 1e-5 + self.slack as f32;
        let height = top - Vec4::splat(self.plane as f32) + Vec4::splat(tol);
        let dist = (d2.sqrt() - Vec4::splat(tol)).max(Vec4::ZERO);
        let wanted = dist.cmple(Vec4::ZERO) | height.cmpgt(dist * Vec4::splat(floor));
        ((height.cmpgt(Vec4::ZERO) & wanted).bitmask(), dist)
    }

    /// Bound on sin(elevation) of any point of the box [lo, hi] (1 when it touches the origins).
    fn box_bound(&self, lo: DVec3, hi: DVec3) -> f64 {
        let top: f64 = (0..3).map(|a| (lo[a] * self.n[a]).max(hi[a] * self.n[a])).sum();
        let height = top - self.plane;
        if height <= 0.0 {
            return 0.0;
        }
        let (olo, ohi) = (self.lo.as_dvec3(), self.hi.as_dvec3());
        let gap = (olo - hi).max(lo - ohi).max(DVec3::ZERO);
        let d = gap.length();
        if d <= 0.0 { 1.0 } else { (height / d).min(1.0) }
    }

    /// Bound on sin(elevation) of any point of triangle `t` (0 when none lies above the
    /// origins' plane, 1 when its raised part may stand over the triangle), or 0 as soon as it
    /// is clear that the bound cannot exceed `floor`.
    #[inline]
    fn triangle_bound(&self, t: [DVec3; 3], floor: f64) -> f64 {
        let g = t.map(|p| self.n.dot(p) - self.plane);
        let top = g[0].max(g[1]).max(g[2]);
        if top <= 0.0 {
            return 0.0;
        }
        // The triangle's box against the origins' box first: cheap, and enough for most.
        let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
        let d2 = (self.lo64 - hi).max(lo - self.hi64).max(DVec3::ZERO).length_squared();
        // top <= floor d, squared: no root on the path most triangles take.
        if top * top <= floor * floor * d2 {
            return 0.0;
        }
        let floor_tan = floor / (1.0 - floor * floor).max(1e-12).sqrt();
        // Most neighbours lie wholly beyond one of the triangle's own edges: there the clipped
        // part's ratio is the largest over the raised vertices (the cut points have h = 0), and
        // a line that holds it below the floor rejects it without the clip.
        for &(m, reach) in &self.edge_lines {
            let l = t.map(|p| m.dot(p) - reach);
            if l.iter().all(|&l| l > 0.0) && (0..3).all(|i| g[i] <= floor_tan * l[i]) {
                return 0.0;
            }
        }
        self.clipped_bound(t, g, top, d2.sqrt(), floor_tan)
    }

    /// [`Self::triangle_bound`] for the few triangles the cheap tests keep: the part above the
    /// origins' plane against every candidate separating line (out of line, so that the cheap
    /// path stays small).
    #[inline(never)]
    fn clipped_bound(&self, t: [DVec3; 3], g: [f64; 3], top: f64, d: f64, floor_tan: f64) -> f64 {
        // The part with g >= 0 (Sutherland-Hodgman against one plane): at most four corners.
        let mut poly: [(DVec2, f64); 4] = [(DVec2::ZERO, 0.0); 4];
        let mut k = 0;
        for i in 0..3 {
            let (p, q) = (t[i], t[(i + 1) % 3]);
            let (gp, gq) = (g[i], g[(i + 1) % 3]);
            if gp >= 0.0 {
                poly[k] = (self.flat(p), gp);
                k += 1;
            }
            if (gp >= 0.0) != (gq >= 0.0) {
                let s = gp / (gp - gq);
                poly[k] = (self.flat(p + (q - p) * s), 0.0);
                k += 1;
            }
        }
        let poly = &poly[..k];
        // Candidate separating axes: the normals of the triangle's edges and of the part's.
        let mut best = f64::INFINITY;
        // The triangle's own edges (outward) first: they separate most neighbours.
        let own = self.edge_axes.iter().copied();
        let part = (0..k).flat_map(|i| {
            let e = poly[(i + 1) % k].0 - poly[i].0;
            let m = e.perp().normalize_or_zero();
            [m, -m].map(|m| (m, self.corners.iter().map(|c| m.dot(*c)).fold(f64::NEG_INFINITY, f64::max)))
        });
        for (m, reach) in own.chain(part) {
            if m == DVec2::ZERO {
                continue;
            }
            // Distance beyond the line, less the in-plane rounding of hit points.
            let mut ratio = 0.0f64;
            for &(p, h) in poly {
                let l = m.dot(p) - reach - self.slack;
                if l <= 0.0 {
                    ratio = f64::INFINITY;
                    break;
                }
                ratio = ratio.max(h / l);
            }
            if ratio <= floor_tan {
                return 0.0; // this line already holds the triangle below the floor
            }
            best = best.min(ratio);
        }
        // tan(elevation) <= best; the boxes' distance gives sin(elevation) <= top / d as well.
        let by_box = if d > 0.0 { (top / d).min(1.0) } else { 1.0 };
        if !best.is_finite() {
            return by_box;
        }
        (best / (1.0 + best * best).sqrt()).min(by_box)
    }

    #[inline]
    fn flat(&self, p: DVec3) -> DVec2 {
        DVec2::new(self.e1.dot(p), self.e2.dot(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;

    #[test]
    fn a_fold_is_bounded_by_its_slope_and_an_overhang_has_no_bound() {
        let offset = 1e-6;
        let src_tri = [DVec3::ZERO, DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)];
        let source = Source::new(src_tri, offset).expect("a proper triangle");
        let probe = |t: [DVec3; 3]| source.triangle_bound(t, 0.0);
        // A neighbour across the hypotenuse rising at 20 deg: bounded by sin(20 deg) (a hair
        // less: the origins stand half the offset above the plane).
        let rise = 20f64.to_radians();
        let far = DVec3::new(1.0, 1.0, 0.0) + DVec3::new(0.0, 0.0, rise.tan() * 2f64.sqrt() / 2.0);
        let b = probe([DVec3::new(1.0, 0.0, 0.0), far, DVec3::new(0.0, 1.0, 0.0)]);
        assert!((b - rise.sin()).abs() < 1e-3, "{b}");
        // Falling away: nothing above.
        let low = DVec3::new(1.0, 1.0, -0.3);
        assert_eq!(probe([DVec3::new(1.0, 0.0, 0.0), low, DVec3::new(0.0, 1.0, 0.0)]), 0.0);
        // A roof over the triangle: no bound (face_horizon stores >= 0.999 as none).
        let roof = [DVec3::new(-1.0, -1.0, 0.5), DVec3::new(3.0, -1.0, 0.5), DVec3::new(-1.0, 3.0, 0.5)];
        assert!(probe(roof) > 0.999, "{}", probe(roof));
    }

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

    pub(super) fn bennu_mesh() -> Mesh {
        bennu()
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

#[cfg(test)]
mod probe {
    use super::*;
    use std::cell::Cell;

    fn run(v: [DVec3; 3], tree: &MeshBvh, offset: f64, start: f64, stats: &mut [f64; 8]) -> f64 {
        let Some(src) = Source::new(v, offset) else { return 1.0 };
        let floor = Cell::new(start);
        let nodes = Cell::new(0u64);
        let tris = Cell::new(0u64);
        let above = Cell::new(0u64);
        let far = Cell::new(0.0f64);
        let ell = (v[1] - v[0]).length();
        let c = (v[0] + v[1] + v[2]) / 3.0;
        tree.tree().visit_nearest(
            |b| {
                nodes.set(nodes.get() + 1);
                src.keep(b, floor.get() as f32)
            },
            |s| {
                tris.set(tris.get() + 1);
                let t = tree.slot_triangle(s).map(|p| p.as_dvec3());
                let g = t.map(|p| src.n.dot(p) - src.plane);
                if g[0].max(g[1]).max(g[2]) > 0.0 {
                    above.set(above.get() + 1);
                }
                let b = src.triangle_bound(t, floor.get());
                if b > floor.get() {
                    far.set((t[0] - c).length() / ell);
                }
                floor.set(floor.get().max(b));
            },
        );
        stats[0] += nodes.get() as f64;
        stats[1] += tris.get() as f64;
        stats[2] += above.get() as f64;
        stats[3] += far.get();
        floor.get()
    }

    #[test]
    #[ignore = "probe"]
    fn probe_counts() {
        let mesh = super::tests::bennu_mesh();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius() as f64;
        let mut a = [0.0; 8];
        let mut b = [0.0; 8];
        let mut n = 0.0;
        for f in (0..mesh.triangles.len()).step_by(97) {
            let v = mesh.triangles[f].map(|i| mesh.positions[i as usize].as_dvec3());
            let s = run(v, &tree, offset, 0.0, &mut a);
            run(v, &tree, offset, (s - 1e-9).max(0.0), &mut b);
            n += 1.0;
        }
        eprintln!("from 0: nodes {:.1} tris {:.1} above {:.1} last-raise-dist {:.2} ell", a[0] / n, a[1] / n, a[2] / n, a[3] / n);
        eprintln!("oracle: nodes {:.1} tris {:.1} above {:.1}", b[0] / n, b[1] / n, b[2] / n);
    }
}

#[cfg(test)]
mod probe2 {
    use super::*;

    #[test]
    #[ignore = "probe"]
    fn probe_clip_outcomes() {
        // How the full clips end: rejected (<= floor) or raising the floor; and axes used.
        let mesh = super::tests::bennu_mesh();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius() as f64;
        let (mut clips, mut raises, mut sep_all, mut n) = (0.0, 0.0, 0.0, 0.0);
        for f in (0..mesh.triangles.len()).step_by(97) {
            let v = mesh.triangles[f].map(|i| mesh.positions[i as usize].as_dvec3());
            let Some(src) = Source::new(v, offset) else { continue };
            let floor = std::cell::Cell::new(0.0f64);
            n += 1.0;
            tree.tree().visit_nearest(
                |b| src.keep(b, floor.get() as f32),
                |s| {
                    let t = tree.slot_triangle(s).map(|p| p.as_dvec3());
                    let g = t.map(|p| src.n.dot(p) - src.plane);
                    let top = g[0].max(g[1]).max(g[2]);
                    let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
                    let d = (src.lo.as_dvec3() - hi).max(lo - src.hi.as_dvec3()).max(DVec3::ZERO).length();
                    if top > 0.0 && top > floor.get() * d {
                        clips += 1.0;
                        // Does some own edge put all three vertices beyond it?
                        let any = src.edge_axes.iter().any(|&(m, reach)| {
                            t.iter().all(|p| m.dot(src.flat(*p)) - reach - src.slack > 0.0)
                        });
                        if any {
                            sep_all += 1.0;
                        }
                    }
                    let b = src.triangle_bound(t, floor.get());
                    if b > floor.get() {
                        raises += 1.0;
                    }
                    floor.set(floor.get().max(b));
                },
            );
        }
        eprintln!("per face: clips {:.1}, raises {:.1}, own edge separates all vertices {:.1}", clips / n, raises / n, sep_all / n);
    }
}

#[cfg(test)]
mod probe3 {
    use super::*;

    #[test]
    #[ignore = "probe"]
    fn probe_union() {
        let mesh = super::tests::bennu_mesh();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius() as f64;
        let slots = &tree.tree().slots;
        for k in [1usize, 3, 8, 16, 32, 64] {
            let (mut per, mut uni, mut nc) = (0.0, 0.0, 0.0);
            for c in (0..slots.len() / k).step_by(4001 / k.max(1) + 1) {
                let mut set = std::collections::HashSet::new();
                for s in c * k..c * k + k {
                    let f = slots[s] as usize;
                    let v = mesh.triangles[f].map(|i| mesh.positions[i as usize].as_dvec3());
                    let Some(src) = Source::new(v, offset) else { continue };
                    let floor = std::cell::Cell::new(0.0f64);
                    tree.tree().visit_nearest(
                        |b| src.keep(b, floor.get() as f32),
                        |s| {
                            per += 1.0;
                            set.insert(s);
                            let b = src.triangle_bound(tree.slot_triangle(s).map(|p| p.as_dvec3()), floor.get());
                            floor.set(floor.get().max(b));
                        },
                    );
                }
                uni += set.len() as f64;
                nc += 1.0;
            }
            eprintln!("k {k}: triangles per face {:.1}, union per cluster {:.1} ({:.2}x the mean)", per / nc / k as f64, uni / nc, uni / nc / (per / nc / k as f64));
        }
    }
}

#[cfg(test)]
mod probe4 {
    use super::*;

    #[test]
    #[ignore = "probe"]
    fn probe_critical() {
        let mesh = super::tests::bennu_mesh();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius() as f64;
        let (mut n, mut c) = (0.0, [0.0f64; 6]);
        let mut hist = [0.0f64; 8];
        for f in (0..mesh.triangles.len()).step_by(397) {
            let v = mesh.triangles[f].map(|i| mesh.positions[i as usize].as_dvec3());
            let Some(src) = Source::new(v, offset) else { continue };
            let floor = std::cell::Cell::new(0.0f64);
            tree.tree().visit_nearest(|b| src.keep(b, floor.get() as f32), |s| {
                let b = src.triangle_bound(tree.slot_triangle(s).map(|p| p.as_dvec3()), floor.get());
                floor.set(floor.get().max(b));
            });
            let sf = floor.get();
            if sf >= 1.0 { continue; }
            hist[((sf * 8.0) as usize).min(7)] += 1.0;
            n += 1.0;
            // Exact-ish bound of every triangle within the walk at floor 0, all of them.
            let ell = (v[1] - v[0]).length();
            let cen = (v[0] + v[1] + v[2]) / 3.0;
            for s in 0..tree.len() as u32 {
                let t = tree.slot_triangle(s).map(|p| p.as_dvec3());
                if (t[0] - cen).length() > 60.0 * ell { continue; }
                let b = src.triangle_bound(t, 0.0);
                if b > 0.0 { c[0] += 1.0; }
                if b > 0.5 * sf { c[1] += 1.0; }
                if b > 0.8 * sf { c[2] += 1.0; }
                if b > 0.95 * sf { c[3] += 1.0; }
            }
        }
        eprintln!("faces {n}: triangles within 60 ell with b > 0: {:.1}, > 0.5 s: {:.1}, > 0.8 s: {:.1}, > 0.95 s: {:.1}", c[0] / n, c[1] / n, c[2] / n, c[3] / n);
        eprintln!("s histogram by eighths: {:?}", hist.map(|h| (h / n * 1000.0).round() / 1000.0));
    }
}

#[cfg(test)]
mod probe5 {
    use super::*;
    use std::cell::Cell;

    fn keep_lines(src: &Source, b: &ChildBoxes, floor: f32) -> (u32, Vec4) {
        let (mask, dist) = src.keep(b, floor);
        let floor_tan = floor / (1.0 - floor * floor).max(1e-12).sqrt();
        let mut top = Vec4::ZERO;
        for a in 0..3 {
            let na = Vec4::splat(src.n[a] as f32);
            top += (b.min[a] * na).max(b.max[a] * na);
        }
        let tol = (src.plane.abs() as f32) * 1e-5 + src.slack as f32;
        let height = top - Vec4::splat(src.plane as f32) + Vec4::splat(tol);
        let mut l = Vec4::splat(f32::NEG_INFINITY);
        for &(m, reach) in &src.edge_lines {
            let mut s = Vec4::ZERO;
            for a in 0..3 {
                let ma = Vec4::splat(m[a] as f32);
                s += (b.min[a] * ma).min(b.max[a] * ma);
            }
            l = l.max(s - Vec4::splat(reach as f32));
        }
        let l = l - Vec4::splat(tol);
        let held = l.cmpgt(Vec4::ZERO) & height.cmple(l * Vec4::splat(floor_tan));
        (mask & !held.bitmask(), dist)
    }

    #[test]
    #[ignore = "probe"]
    fn probe_lines() {
        let mesh = super::tests::bennu_mesh();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius() as f64;
        for lines in [false, true] {
            let (mut nodes, mut tris, mut n, mut sum) = (0u64, 0u64, 0.0, 0.0);
            for f in (0..mesh.triangles.len()).step_by(97) {
                let v = mesh.triangles[f].map(|i| mesh.positions[i as usize].as_dvec3());
                let Some(src) = Source::new(v, offset) else { continue };
                let floor = Cell::new(0.0f64);
                tree.tree().visit_nearest(
                    |b| {
                        nodes += 1;
                        if lines { keep_lines(&src, b, floor.get() as f32) } else { src.keep(b, floor.get() as f32) }
                    },
                    |s| {
                        tris += 1;
                        let b = src.triangle_bound(tree.slot_triangle(s).map(|p| p.as_dvec3()), floor.get());
                        floor.set(floor.get().max(b));
                    },
                );
                n += 1.0;
                sum += floor.get();
            }
            eprintln!("lines {lines}: nodes {:.1} tris {:.1} (sum {sum})", nodes as f64 / n, tris as f64 / n);
        }
    }
}

#[cfg(test)]
mod probe6 {
    use super::*;
    use std::cell::Cell;

    #[test]
    #[ignore = "probe"]
    fn probe_by_distance() {
        let mesh = super::tests::bennu_mesh();
        let tree = MeshBvh::build(&mesh);
        let offset = 4e-6 * mesh.bounding_radius() as f64;
        let mut vis = [0.0f64; 8];
        let mut crit = [0.0f64; 8];
        let mut raise = [0.0f64; 8];
        let mut n = 0.0;
        for f in (0..mesh.triangles.len()).step_by(197) {
            let v = mesh.triangles[f].map(|i| mesh.positions[i as usize].as_dvec3());
            let Some(src) = Source::new(v, offset) else { continue };
            let ell = ((v[1] - v[0]).length() + (v[2] - v[1]).length() + (v[0] - v[2]).length()) / 3.0;
            let cen = (v[0] + v[1] + v[2]) / 3.0;
            let floor = Cell::new(0.0f64);
            let mut seen = Vec::new();
            tree.tree().visit_nearest(|b| src.keep(b, floor.get() as f32), |s| {
                let t = tree.slot_triangle(s).map(|p| p.as_dvec3());
                let b = src.triangle_bound(t, floor.get());
                let d = ((t[0] + t[1] + t[2]) / 3.0 - cen).length() / ell;
                let bin = (d.max(1.0).log2() as usize).min(7);
                if b > floor.get() { raise[bin] += 1.0; }
                floor.set(floor.get().max(b));
                seen.push((t, bin));
            });
            let sf = floor.get();
            for (t, bin) in seen {
                vis[bin] += 1.0;
                if src.triangle_bound(t, 0.0) > 0.8 * sf { crit[bin] += 1.0; }
            }
            n += 1.0;
        }
        for i in 0..8 {
            eprintln!("distance {:>4}-{:<4} ell: visited {:6.1}, b > 0.8 s {:6.1}, raises {:5.2}", 1 << i, 2 << i, vis[i] / n, crit[i] / n, raise[i] / n);
        }
    }
}
