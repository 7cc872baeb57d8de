//! Bodies the program generates itself, so that the built-in default scenario needs no file.
//!
//! All meshes are in the body-fixed frame, origin at the body centre, km; closed ones have
//! outward (counter-clockwise seen from outside) faces. Everything is computed in f64 with
//! +, *, / and sqrt only (IEEE-exact on every platform) and rounded to f32 at the end, so a
//! generated body is the same on every machine and never changes with a crate update.

use glam::{DVec3, Vec3};

use super::mesh::{FastMap, Mesh};
use crate::hash::{splitmix64, unit_f64};

/// Icosphere of `radius_km` with `subdivisions` levels (20 * 4^n faces), vertices on the
/// sphere, normals exactly radial. Positions km, normals unit, body frame.
///
/// Panics unless `radius_km` is positive and finite and `subdivisions <= 12`
/// (335 M faces, beyond any use).
pub fn icosphere(radius_km: f32, subdivisions: u32) -> Mesh {
    assert!(radius_km > 0.0 && radius_km.is_finite(), "icosphere radius must be positive, got {radius_km}");
    let (dirs, triangles) = unit_icosphere(subdivisions);
    let r = f64::from(radius_km);
    Mesh {
        positions: dirs.iter().map(|u| (*u * r).as_vec3()).collect(),
        normals: dirs.iter().map(|u| u.as_vec3()).collect(),
        triangles,
    }
}

/// Triaxial ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1 (semi-axes `radii_km` = [a, b, c], km,
/// along the body axes), from the icosphere: each unit direction u maps to (a u_x, b u_y, c u_z),
/// exactly on the surface (computed in f64); normals the exact ellipsoid normals
/// normalize(x/a^2, y/b^2, z/c^2), unit, body frame.
///
/// Panics unless every radius is positive and finite and `subdivisions <= 12`.
pub fn ellipsoid(radii_km: [f32; 3], subdivisions: u32) -> Mesh {
    assert!(radii_km.iter().all(|r| *r > 0.0 && r.is_finite()), "ellipsoid radii must be positive, got {radii_km:?}");
    let (dirs, triangles) = unit_icosphere(subdivisions);
    let abc = DVec3::from(radii_km.map(f64::from));
    let points: Vec<DVec3> = dirs.iter().map(|u| *u * abc).collect();
    Mesh {
        positions: points.iter().map(|p| p.as_vec3()).collect(),
        normals: points.iter().map(|p| (*p / (abc * abc)).normalize().as_vec3()).collect(),
        triangles,
    }
}

/// A lumpy asteroid-like body: the icosphere's unit directions u, stretched to the
/// semi-axes `radius_km * elongation` (so `elongation` = [a, b, c] are axis ratios, applied as
/// given) and scaled along the ray by `1 + lumpiness * lumps(u)`, where `lumps` is a smooth
/// value noise of direction in [-1, 1] (three octaves, the coarsest a few lobes across the
/// body) seeded by `seed`. `lumpiness` is the largest relative radial displacement, 0..=0.5.
///
/// The radius along each ray stays positive, so the body is star-shaped about the origin,
/// closed and outward. Same seed and arguments -> bit-identical positions on any machine;
/// another seed -> another body. Normals are angle-weighted ([`Mesh::compute_normals`]; they
/// use atan2, so their last bit may differ between platforms' maths libraries). Positions km,
/// normals unit, body frame.
///
/// Panics unless `radius_km` and the elongation ratios are positive and finite,
/// `0 <= lumpiness <= 0.5` and `subdivisions <= 12`.
pub fn potato(radius_km: f32, elongation: [f32; 3], lumpiness: f32, seed: u64, subdivisions: u32) -> Mesh {
    assert!(radius_km > 0.0 && radius_km.is_finite(), "potato radius must be positive, got {radius_km}");
    assert!(
        elongation.iter().all(|r| *r > 0.0 && r.is_finite()),
        "potato elongation ratios must be positive, got {elongation:?}"
    );
    assert!((0.0..=0.5).contains(&lumpiness), "potato lumpiness must be in 0..=0.5, got {lumpiness}");
    let (dirs, triangles) = unit_icosphere(subdivisions);
    let axes = DVec3::from(elongation.map(f64::from)) * f64::from(radius_km);
    let noise = Lumps::new(seed);
    let amplitude = f64::from(lumpiness);
    let positions = dirs.iter().map(|u| (*u * axes * (1.0 + amplitude * noise.at(*u))).as_vec3()).collect();
    let mut mesh = Mesh { positions, normals: Vec::new(), triangles };
    mesh.compute_normals();
    mesh
}

/// Flat square in the z = 0 plane of the body frame, side 2*half_size_km (km), centred on
/// the origin, normal +z (two triangles, counter-clockwise seen from +z; an open mesh).
pub fn square(half_size_km: f32) -> Mesh {
    let h = half_size_km;
    Mesh {
        positions: vec![Vec3::new(-h, -h, 0.0), Vec3::new(h, -h, 0.0), Vec3::new(h, h, 0.0), Vec3::new(-h, h, 0.0)],
        normals: vec![Vec3::Z; 4],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    }
}

/// Unit directions and faces of the icosphere: the regular icosahedron, each level splitting
/// every triangle into four at its edge midpoints pushed out to the sphere.
fn unit_icosphere(subdivisions: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    assert!(subdivisions <= 12, "at most 12 icosphere subdivisions, got {subdivisions}");
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    #[rustfmt::skip]
    let mut dirs: Vec<DVec3> = [
        [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0],
        [0.0, -1.0, t], [0.0, 1.0, t], [0.0, -1.0, -t], [0.0, 1.0, -t],
        [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|v| DVec3::from(*v).normalize())
    .collect();
    #[rustfmt::skip]
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
        [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
        [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        // V' = V + E = V + 3F/2: reserve exactly.
        dirs.reserve(faces.len() * 3 / 2);
        let mut midpoints: FastMap<u64, u32> =
            FastMap::with_capacity_and_hasher(faces.len() * 3 / 2, Default::default());
        let mut next = Vec::with_capacity(faces.len() * 4);
        // The map is only looked up; new vertices are numbered in face order, so the
        // output is deterministic.
        let mut midpoint = |a: u32, b: u32| -> u32 {
            let key = u64::from(a.min(b)) << 32 | u64::from(a.max(b));
            *midpoints.entry(key).or_insert_with(|| {
                dirs.push((dirs[a as usize] + dirs[b as usize]).normalize());
                (dirs.len() - 1) as u32
            })
        };
        for &[a, b, c] in &faces {
            let (ab, bc, ca) = (midpoint(a, b), midpoint(b, c), midpoint(c, a));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    (dirs, faces)
}

/// Smooth value noise on the unit sphere: trilinear interpolation (quintic fade, so C2) of
/// hashed lattice values, sampled at three frequencies. The lattice is shifted per seed and
/// octave so that different seeds share no structure.
struct Lumps {
    seed: u64,
    offsets: [DVec3; 3],
}

/// (frequency in lattice cells per unit of direction, weight). The coarsest gives a few
/// lobes across the body, the finer ones the smaller bumps of real small bodies.
const OCTAVES: [(f64, f64); 3] = [(1.2, 1.0), (2.5, 0.45), (5.0, 0.2)];

impl Lumps {
    fn new(seed: u64) -> Lumps {
        let unit = |k: u64| unit_f64(splitmix64(seed ^ splitmix64(k)));
        let offsets = [0u64, 1, 2].map(|o| DVec3::new(unit(3 * o), unit(3 * o + 1), unit(3 * o + 2)) * 64.0);
        Lumps { seed, offsets }
    }

    /// In [-1, 1] for any direction: a weighted mean of values in [-1, 1].
    fn at(&self, u: DVec3) -> f64 {
        let total: f64 = OCTAVES.iter().map(|o| o.1).sum();
        let mut sum = 0.0;
        for (k, &(freq, weight)) in OCTAVES.iter().enumerate() {
            sum += weight * self.value_noise(u * freq + self.offsets[k], k as u64);
        }
        sum / total
    }

    fn value_noise(&self, p: DVec3, octave: u64) -> f64 {
        let cell = p.floor();
        let f = p - cell;
        let fade = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
        let base = [cell.x as i64, cell.y as i64, cell.z as i64];
        let lattice = |dx: i64, dy: i64, dz: i64| {
            let mut h = splitmix64(self.seed ^ splitmix64(0x5eed_0000 + octave));
            for c in [base[0] + dx, base[1] + dy, base[2] + dz] {
                h = splitmix64(h ^ c as u64);
            }
            2.0 * unit_f64(h) - 1.0
        };
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let x00 = lerp(lattice(0, 0, 0), lattice(1, 0, 0), fade.x);
        let x10 = lerp(lattice(0, 1, 0), lattice(1, 1, 0), fade.x);
        let x01 = lerp(lattice(0, 0, 1), lattice(1, 0, 1), fade.x);
        let x11 = lerp(lattice(0, 1, 1), lattice(1, 1, 1), fade.x);
        lerp(lerp(x00, x10, fade.y), lerp(x01, x11, fade.y), fade.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Smallest distance from the origin to a face plane. A star-shaped closed mesh with
    /// outward faces contains the cones from the origin over its faces, each at least this
    /// far out, so its volume is at least 4/3 pi h_min^3.
    fn min_plane_distance(m: &Mesh) -> f64 {
        (0..m.face_count())
            .map(|f| f64::from(m.face_normal(f).dot(m.positions[m.triangles[f][0] as usize])))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn icosphere_counts_closedness_volume_and_radial_normals() {
        let r = 2.5f32;
        let sphere = 4.0 / 3.0 * PI * f64::from(r).powi(3);
        let mut last_deficit = f64::NAN;
        for n in 0..=5 {
            let m = icosphere(r, n);
            assert_eq!(m.face_count(), 20 * 4usize.pow(n));
            assert_eq!(m.vertex_count(), 10 * 4usize.pow(n) + 2);
            assert!(m.is_closed(), "level {n}");
            for (p, nrm) in m.positions.iter().zip(&m.normals) {
                assert!((p.length() / r - 1.0).abs() < 1e-6, "vertex off the sphere: {p}");
                assert!((*nrm - p.normalize()).length() < 1e-6, "normal not radial: {nrm} at {p}");
                assert!((nrm.length() - 1.0).abs() < 1e-6);
            }
            let v = m.signed_volume();
            let h_min = min_plane_distance(&m);
            assert!(h_min > 0.0, "a face faces inwards");
            let lower = 4.0 / 3.0 * PI * h_min.powi(3);
            println!("level {n}: volume {v:.6}, bounds [{lower:.6}, {sphere:.6}]");
            assert!(lower <= v && v <= sphere * (1.0 + 1e-6), "level {n}: {v} outside [{lower}, {sphere}]");
            // Each level halves the edges, so the chordal deficit drops about fourfold.
            let deficit = 1.0 - v / sphere;
            if n > 0 {
                let ratio = last_deficit / deficit;
                println!("level {n}: deficit {deficit:.3e}, ratio to the level before {ratio:.3}");
                assert!((3.0..4.5).contains(&ratio), "level {n}: deficit ratio {ratio}");
            }
            last_deficit = deficit;
        }
        // Level 0 is the regular icosahedron: V = 5/12 (3 + sqrt5) a^3, a = 4r / sqrt(10 + 2 sqrt5).
        let s5 = 5f64.sqrt();
        let a = 4.0 * f64::from(r) / (10.0 + 2.0 * s5).sqrt();
        let exact = 5.0 / 12.0 * (3.0 + s5) * a.powi(3);
        assert!((icosphere(r, 0).signed_volume() / exact - 1.0).abs() < 1e-6);
    }

    #[test]
    fn ellipsoid_vertices_on_the_surface_with_analytic_normals() {
        let [a, b, c] = [1.3f32, 0.8, 0.55];
        let (a2, b2, c2) = (f64::from(a * a), f64::from(b * b), f64::from(c * c));
        let m = ellipsoid([a, b, c], 4);
        assert!(m.is_closed());
        for (p, nrm) in m.positions.iter().zip(&m.normals) {
            let q = p.as_dvec3();
            let residual = q.x * q.x / a2 + q.y * q.y / b2 + q.z * q.z / c2 - 1.0;
            assert!(residual.abs() < 1e-6, "{p}: residual {residual}");
            let analytic = DVec3::new(q.x / a2, q.y / b2, q.z / c2).normalize();
            assert!((nrm.as_dvec3() - analytic).length() < 1e-6, "{nrm} vs {analytic}");
        }
        // A linear image of the unit icosphere: volume scales by abc exactly.
        let unit = icosphere(1.0, 4).signed_volume();
        let v = m.signed_volume();
        assert!((v / (unit * f64::from(a * b * c)) - 1.0).abs() < 1e-5, "{v}");
        assert!(v < 4.0 / 3.0 * PI * f64::from(a * b * c));
    }

    #[test]
    fn potato_is_deterministic_closed_star_shaped_and_seeded() {
        let args = (0.6f32, [1.0f32, 0.7, 0.5], 0.3f32, 42u64, 5u32);
        let make = |seed| potato(args.0, args.1, args.2, seed, args.4);
        let m = make(args.3);
        assert_eq!(m, make(args.3), "same seed, same body");
        let other = make(args.3 + 1);
        assert_eq!(other.triangles, m.triangles);
        let moved = m.positions.iter().zip(&other.positions).filter(|(p, q)| p != q).count();
        assert!(moved > m.vertex_count() * 9 / 10, "another seed must change the shape, moved {moved}");

        assert!(m.is_closed());
        assert!(m.signed_volume() > 0.0);
        // Star-shaped about the centre: every face looks away from it.
        assert!(min_plane_distance(&m) > 0.0);
        assert!(m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
        // Radial factor within 1 +- lumpiness of the ellipsoid, and really lumpy.
        let base = ellipsoid([0.6, 0.42, 0.3], 5);
        let factors: Vec<f64> =
            m.positions.iter().zip(&base.positions).map(|(p, e)| f64::from(p.length() / e.length())).collect();
        let (lo, hi) = factors.iter().fold((f64::MAX, f64::MIN), |(l, h), f| (l.min(*f), h.max(*f)));
        println!("potato radial factor range [{lo:.3}, {hi:.3}]");
        assert!(lo >= 0.7 - 1e-6 && hi <= 1.3 + 1e-6, "[{lo}, {hi}]");
        assert!(hi - lo > 0.15, "too smooth: [{lo}, {hi}]");
        // Without lumps it is the ellipsoid.
        let smooth = potato(0.6, [1.0, 0.7, 0.5], 0.0, 7, 5);
        assert!(smooth.positions.iter().zip(&base.positions).all(|(p, q)| (*p - *q).length() < 1e-6));
    }

    #[test]
    fn potato_noise_is_pinned() {
        // The generator must never change silently: scenarios refer to bodies by seed.
        let m = potato(1.0, [1.0, 0.8, 0.6], 0.25, 2024, 1);
        let p = m.positions[17];
        println!("potato vertex 17: {:?} bits {:?}", p, p.to_array().map(f32::to_bits));
        assert_eq!(p.to_array().map(f32::to_bits), PINNED_VERTEX_17);
    }

    const PINNED_VERTEX_17: [u32; 3] = [1049805498, 1058648211, 3197008493];

    #[test]
    fn square_is_flat_open_and_up() {
        let m = square(1.5);
        assert_eq!((m.vertex_count(), m.face_count()), (4, 2));
        assert!(!m.is_closed());
        assert!((m.area() - 9.0).abs() < 1e-12);
        assert_eq!((m.face_normal(0), m.face_normal(1)), (Vec3::Z, Vec3::Z));
        assert!(m.normals.iter().all(|n| *n == Vec3::Z));
        assert!(m.positions.iter().all(|p| p.z == 0.0 && p.x.abs() == 1.5 && p.y.abs() == 1.5));
    }
}
