//! The boulder library: procedural rock shapes, irregular and faceted, like the rock
//! generator the PoliMi tool uses in Blender.
//!
//! Each rock starts as an icosphere, is stretched to random axis ratios (as the peer set-up
//! does: 1 : 0.5-1 : 0.4-0.9), made lumpy by low-order radial noise, and then cut by a few
//! random planes (vertices beyond a plane are pressed onto it), which gives the flat facets
//! and sharp edges of broken rock. Normals are smooth within a facet and split across edges
//! sharper than 35 degrees (Blender's "auto smooth"). The prototype frame: origin at the
//! bounding-box centre, longest extent (the largest distance between two vertices) 1. Each rock
//! exists at two [`Detail`]s; small boulders use the coarse one.

use glam::Vec3;

use crate::geometry::mesh::Mesh;
use crate::geometry::shapes;
use crate::hash::{Rng, mix64};

/// Creases sharper than this get split normals.
const CREASE_COS: f32 = 0.819; // cos 35 deg

/// How finely a rock is tessellated: the icosphere level it starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detail {
    /// 320 faces: boulders a camera sees many pixels across.
    Full,
    /// 80 faces, the same shape drawn from the same numbers and scaled to the full rock's
    /// area (its longest extent is then a few % over 1): boulders a few pixels across, which
    /// cost less to trace and look the same.
    Coarse,
}

/// `count` rock prototypes, the same for the same seed; shape k is the same rock at either
/// detail.
pub fn library(seed: u64, count: u32, detail: Detail) -> Vec<Mesh> {
    (0..count).map(|k| rock(mix64(seed ^ (k as u64).wrapping_mul(0xd6e8_feb8_6659_fd93)), detail)).collect()
}

/// The rock library as the boulders instance it: `shapes` rocks at full detail (prototypes
/// 0..shapes) and the same rocks coarse (prototypes shapes..2 shapes).
#[derive(Debug, Clone)]
pub struct RockLibrary {
    pub meshes: Vec<Mesh>,
    pub shapes: u32,
}

impl RockLibrary {
    pub fn new(seed: u64, shapes: u32) -> Self {
        let mut meshes = library(seed, shapes, Detail::Full);
        meshes.extend(library(seed, shapes, Detail::Coarse));
        RockLibrary { meshes, shapes }
    }

    /// Prototype index of rock `shape` at `detail`.
    pub fn prototype(&self, shape: u32, detail: Detail) -> u32 {
        match detail {
            Detail::Full => shape,
            Detail::Coarse => self.shapes + shape,
        }
    }
}

/// What a seated rock shows a camera looking down at the ground it sits in, per unit of its
/// size (longest extent) squared: the ground it covers (`footprint`), and the sum over its
/// exposed, upward-facing surface of area x sin(slope), i.e. its footprint times its mean
/// tan(slope) (`tan_area`). Downward faces lie under overhangs, hidden from above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExposedRock {
    pub footprint: f64,
    pub tan_area: f64,
}

impl RockLibrary {
    /// [`ExposedRock`] averaged over the full-detail rocks, each in 32 random orientations
    /// (from `seed`) and sunk a share of its height drawn in `sink`, as boulders are placed.
    pub fn exposed(&self, sink: [f64; 2], seed: u64) -> ExposedRock {
        let mut rng = Rng::new(seed);
        let (mut footprint, mut tan_area, mut n) = (0.0, 0.0, 0);
        for mesh in &self.meshes[..self.shapes as usize] {
            for _ in 0..32 {
                let rotation = rng.rotation();
                let sunk = rng.range(sink[0], sink[1]) as f32;
                let p: Vec<Vec3> = mesh.positions.iter().map(|v| rotation * *v).collect();
                let (lo, hi) = p.iter().fold((f32::MAX, f32::MIN), |(l, h), v| (l.min(v.z), h.max(v.z)));
                let ground = lo + sunk * (hi - lo);
                for t in &mesh.triangles {
                    let [a, b, c] = t.map(|i| p[i as usize]);
                    let normal = (b - a).cross(c - a).normalize_or_zero();
                    if normal.z <= 0.0 {
                        continue;
                    }
                    let exposed = area_above(a, b, c, ground);
                    footprint += f64::from(exposed * normal.z);
                    tan_area += f64::from(exposed * (1.0 - normal.z * normal.z).max(0.0).sqrt());
                }
                n += 1;
            }
        }
        let n = f64::from(n.max(1));
        ExposedRock { footprint: footprint / n, tan_area: tan_area / n }
    }
}

/// Area of the part of triangle abc above the plane z = `ground` (the triangle clipped to it).
fn area_above(a: Vec3, b: Vec3, c: Vec3, ground: f32) -> f32 {
    let corners = [a, b, c];
    let mut clipped: Vec<Vec3> = Vec::with_capacity(4);
    for k in 0..3 {
        let (p, q) = (corners[k], corners[(k + 1) % 3]);
        let (dp, dq) = (p.z - ground, q.z - ground);
        if dp >= 0.0 {
            clipped.push(p);
        }
        if (dp >= 0.0) != (dq >= 0.0) {
            clipped.push(p + (q - p) * (dp / (dp - dq)));
        }
    }
    (1..clipped.len().saturating_sub(1))
        .map(|k| 0.5 * (clipped[k] - clipped[0]).cross(clipped[k + 1] - clipped[0]).length())
        .sum()
}

/// One rock (prototype frame, longest extent 1). The shape is drawn once on the full
/// icosphere; a coarse rock puts the coarse icosphere's vertices through the same stretch,
/// lumps, cuts and framing, so they are full-rock vertices and it is the same rock, inscribed.
pub fn rock(seed: u64, detail: Detail) -> Mesh {
    let mut rng = Rng::new(seed);
    let full = shapes::icosphere(1.0, 2);
    let coarse = (detail == Detail::Coarse).then(|| shapes::icosphere(1.0, 1));
    let axes = Vec3::new(1.0, rng.range(0.5, 1.0) as f32, rng.range(0.4, 0.9) as f32);
    // Lumps: a few random low-order "bumps" on the sphere of directions.
    let lumps: Vec<(Vec3, f32)> = (0..5).map(|_| (rng.direction(), rng.range(-0.12, 0.12) as f32)).collect();
    let shape = |p: &Vec3| {
        let d = p.normalize();
        let r = 1.0 + lumps.iter().map(|(c, a)| a * d.dot(*c).max(0.0).powi(3)).sum::<f32>();
        d * r * axes
    };
    let mut points: Vec<Vec3> = full.positions.iter().map(shape).collect();
    let mut coarse_points: Vec<Vec3> = coarse.iter().flat_map(|c| c.positions.iter().map(shape)).collect();
    // Cuts: planes at 55-85 % of the extent along random directions.
    for _ in 0..rng.int(3, 8) {
        let n = rng.direction();
        let extent = points.iter().map(|p| p.dot(n)).fold(f32::MIN, f32::max);
        let d = extent * rng.range(0.55, 0.85) as f32;
        for p in points.iter_mut().chain(coarse_points.iter_mut()) {
            let over = p.dot(n) - d;
            if over > 0.0 {
                *p -= n * over;
            }
        }
    }
    // Frame: centre the box, scale the longest extent to 1.
    let (lo, hi) =
        points.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(l, h), p| (l.min(*p), h.max(*p)));
    let centre = 0.5 * (lo + hi);
    let mut longest = 0.0f32;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            longest = longest.max(a.distance(*b));
        }
    }
    let frame = |p: &Vec3| (*p - centre) / longest;
    let full_mesh = faceted(&points.iter().map(frame).collect::<Vec<_>>(), &full.triangles);
    let Some(coarse) = coarse else { return full_mesh };
    let mut coarse_points: Vec<Vec3> = coarse_points.iter().map(frame).collect();
    // Inscribed, the coarse rock has 2-10 % less area: scale it up to the full rock's, so that
    // a boulder covers as many pixels on average (a convex body's mean projected area is a
    // quarter of its surface) at either detail.
    let scale = (full_mesh.area() / faceted(&coarse_points, &coarse.triangles).area()).sqrt() as f32;
    coarse_points.iter_mut().for_each(|p| *p *= scale);
    faceted(&coarse_points, &coarse.triangles)
}

/// A mesh with one vertex per face corner, so that normals can split across sharp edges:
/// each corner averages the (area-weighted) normals of the faces around its vertex that lie
/// within the crease angle of its own face.
fn faceted(points: &[Vec3], triangles: &[[u32; 3]]) -> Mesh {
    let face_n: Vec<Vec3> = triangles
        .iter()
        .map(|t| (points[t[1] as usize] - points[t[0] as usize]).cross(points[t[2] as usize] - points[t[0] as usize]))
        .collect();
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); points.len()];
    for (f, t) in triangles.iter().enumerate() {
        for &v in t {
            around[v as usize].push(f);
        }
    }
    let mut positions = Vec::with_capacity(triangles.len() * 3);
    let mut normals = Vec::with_capacity(triangles.len() * 3);
    let mut tris = Vec::with_capacity(triangles.len());
    for (f, t) in triangles.iter().enumerate() {
        let own = face_n[f].normalize_or_zero();
        let base = positions.len() as u32;
        for &v in t {
            let n: Vec3 = around[v as usize]
                .iter()
                .filter(|&&g| face_n[g].normalize_or_zero().dot(own) >= CREASE_COS)
                .map(|&g| face_n[g])
                .sum();
            positions.push(points[v as usize]);
            normals.push(n.normalize_or(own));
        }
        tris.push([base, base + 1, base + 2]);
    }
    Mesh { positions, normals, triangles: tris }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rocks_are_unit_sized_closed_in_shape_varied_and_deterministic() {
        let lib = library(7, 50, Detail::Full);
        assert_eq!(lib.len(), 50);
        assert_eq!(library(7, 3, Detail::Full)[2], lib[2]);
        assert_ne!(lib[0], lib[1]);
        let coarse = library(7, 50, Detail::Coarse);
        assert_eq!((lib[0].face_count(), coarse[0].face_count()), (320, 80));
        for (k, r) in lib.iter().chain(&coarse).enumerate() {
            let mut longest = 0.0f32;
            for (i, a) in r.positions.iter().enumerate() {
                for b in &r.positions[i + 1..] {
                    longest = longest.max(a.distance(*b));
                }
            }
            if k < 50 {
                assert!((longest - 1.0).abs() < 1e-5, "longest extent {longest}");
            } else {
                assert!((0.95..1.08).contains(&longest), "coarse longest extent {longest}");
                assert!((r.area() / lib[k - 50].area() - 1.0).abs() < 1e-5);
            }
            // Outward and not flat: positive volume of a sensible size.
            let v = r.signed_volume();
            assert!(v > 0.02 && v < 0.52, "volume {v}");
            assert!(r.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
        }
        // Faceted: some corners of one vertex carry different normals (split creases).
        let r = &lib[0];
        let split = r.triangles.iter().flatten().filter(|&&i| {
            r.positions
                .iter()
                .zip(&r.normals)
                .any(|(p, n)| *p == r.positions[i as usize] && n.dot(r.normals[i as usize]) < 0.95)
        });
        assert!(split.count() > 10);
    }

    #[test]
    fn a_coarse_rock_is_the_same_rock() {
        // Same axes, lumps and cuts: the coarse rock's vertices lie close to the full rock's
        // surface, within a small share of its size.
        let (full, coarse) = (rock(11, Detail::Full), rock(11, Detail::Coarse));
        let field = crate::accel::blas::MeshBvh::build(&full);
        let far = coarse
            .positions
            .iter()
            .map(|p| {
                // Distance to the full rock along the ray from the centre through the vertex.
                let d = glam::Vec3A::from(p.normalize());
                field.intersect(glam::Vec3A::ZERO, d, 0.0, 2.0).map_or(1.0, |h| (h.tri.t - p.length()).abs())
            })
            .fold(0.0f32, f32::max);
        assert!(far < 0.06, "coarse vertex {far} off the full rock");
        let lib = RockLibrary::new(7, 4);
        assert_eq!(lib.meshes.len(), 8);
        assert_eq!(lib.meshes[lib.prototype(2, Detail::Coarse) as usize], rock_of(7, 2, Detail::Coarse));
        assert_eq!(lib.meshes[lib.prototype(2, Detail::Full) as usize], rock_of(7, 2, Detail::Full));
    }

    #[test]
    fn a_seated_rock_covers_a_share_of_its_size_squared_with_steep_sides() {
        let lib = RockLibrary::new(7, 50);
        let e = lib.exposed([0.15, 0.4], 3);
        // A sphere of diameter 1 half buried covers pi / 4 and has footprint x mean tan = pi^2 / 8.
        println!(
            "seated rock per size^2: footprint {:.3}, tan area {:.3} (mean tan {:.2})",
            e.footprint,
            e.tan_area,
            e.tan_area / e.footprint
        );
        assert!(e.footprint > 0.2 && e.footprint < 0.785, "{e:?}");
        assert!(e.tan_area / e.footprint > 0.5 && e.tan_area / e.footprint < 3.0, "{e:?}");
        assert!((area_above(Vec3::ZERO, Vec3::X, Vec3::Y, -1.0) - 0.5).abs() < 1e-6);
        // Clipped at half its height, a triangle keeps 1 - 1/4 of its area (1.5 in all).
        let clipped = area_above(Vec3::new(0.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 1.0), 0.0);
        assert!((clipped - 1.125).abs() < 1e-5, "{clipped}");
    }

    fn rock_of(seed: u64, k: u32, detail: Detail) -> Mesh {
        library(seed, k + 1, detail).pop().unwrap()
    }
}
