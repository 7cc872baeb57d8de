//! Surface landmarks, Gaskell-style: a fixed, seeded set of points on the body's surface (the
//! centres of the maplets a stereophotoclinometry catalogue would hold), for any model, plain
//! or refined. Drawn uniformly over the area of the finished mesh (boulders aside), so the
//! same scenario and seed give the same catalogue.

use glam::DVec3;

use crate::body::craters::SurfaceSampler;
use crate::geometry::mesh::Mesh;
use crate::hash::Rng;
use crate::hash::mix64;

/// One landmark, body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    pub id: u32,
    /// On the mesh surface, km (the f32 mesh point, exactly as landmarks.csv writes it).
    pub position: DVec3,
    /// Unit surface normal there (the interpolated vertex normal: the smooth surface's).
    pub normal: DVec3,
    /// The facet it lies on (its plane is what lines of sight and shadows meet).
    pub face: u32,
    /// Nominal maplet width, km: the spacing of the landmarks, sqrt(area / count).
    pub size_km: f64,
}

/// `count` landmarks on `mesh`, from `seed` (the scenario's).
pub fn generate(mesh: &Mesh, count: u32, seed: u64) -> Vec<Landmark> {
    if count == 0 || mesh.triangles.is_empty() {
        return Vec::new();
    }
    let sampler = SurfaceSampler::new(mesh);
    let mut rng = Rng::new(mix64(seed ^ 0x6c61_6e64_6d61_726b)); // "landmark"
    let size_km = (mesh.area() / count as f64).sqrt();
    (0..count)
        .map(|id| {
            let (p, n, face) = sampler.sample_on_face(mesh, &mut rng);
            Landmark { id, position: p.as_dvec3(), normal: n.as_dvec3(), face: face as u32, size_km }
        })
        .collect()
}

/// landmarks.csv: `id, x, y, z` (km, body frame), `nx, ny, nz` (unit normal), `size_km`.
/// Floats in Rust's shortest round-trip form.
pub fn landmarks_csv(landmarks: &[Landmark]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["id", "x", "y", "z", "nx", "ny", "nz", "size_km"]).expect("memory");
    for l in landmarks {
        let mut r = vec![l.id.to_string()];
        r.extend(l.position.to_array().iter().chain(l.normal.to_array().iter()).map(|v| v.to_string()));
        r.push(l.size_km.to_string());
        w.write_record(&r).expect("memory");
    }
    w.into_inner().expect("memory")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes;

    #[test]
    fn landmarks_lie_on_the_surface_spread_over_it_and_repeat_for_a_seed() {
        let mesh = shapes::icosphere(2.0, 4);
        let a = generate(&mesh, 2000, 7);
        assert_eq!(a, generate(&mesh, 2000, 7));
        assert_ne!(a, generate(&mesh, 2000, 8));
        // On the facets of a radius-2 icosphere: within its chord sag of the sphere.
        for l in &a {
            let r = l.position.length();
            assert!(r <= 2.0 + 1e-6 && r > 2.0 * 0.995, "{r}");
            assert!(l.normal.dot(l.position / r) > 0.99);
        }
        // Uniform over the area: each octant holds an eighth (binomial sigma ~ 2.6 %).
        for oct in 0..8 {
            let n = a
                .iter()
                .filter(|l| {
                    let p = l.position;
                    (p.x > 0.0) == (oct & 1 == 0) && (p.y > 0.0) == (oct & 2 == 0) && (p.z > 0.0) == (oct & 4 == 0)
                })
                .count();
            assert!((n as f64 / 250.0 - 1.0).abs() < 0.15, "octant {oct}: {n}");
        }
        let spacing = (mesh.area() / 2000.0).sqrt();
        assert!((a[0].size_km - spacing).abs() < 1e-12);
        let text = String::from_utf8(landmarks_csv(&a[..2])).unwrap();
        assert!(text.starts_with("id,x,y,z,nx,ny,nz,size_km\n0,"));
        let x: f64 = text.lines().nth(1).unwrap().split(',').nth(1).unwrap().parse().unwrap();
        assert_eq!(x, a[0].position.x, "positions round-trip exactly");
    }
}
