//! The redundant values a product states at a point of the surface ([`SurfaceCheck`]: the
//! boresight's intersection with the shape model, as NEAR MSI labels define them), checked
//! once the importer has the body-frame geometry: through the shape model given with
//! `--model`, else (the phase only) at the body centre, each check naming where it was
//! computed.

use std::path::Path;

use glam::{DMat3, DVec3, Vec3A};

use crate::accel::blas::MeshBvh;
use crate::error::Result;
use crate::geometry::load::load_mesh;
use crate::geometry::mesh::Mesh;
use crate::mission::observation::{Check, Observation, SurfaceCheck, SurfaceQuantity};
use crate::mission::pointing::angle_deg;
use crate::mission::rotation::lat_lon_deg;

/// A shape model (body frame, km) with its ray tree, for the boresight's surface point.
pub struct ShapeModel {
    pub source: String,
    mesh: Mesh,
    tree: MeshBvh,
}

impl ShapeModel {
    pub fn load(path: &Path) -> Result<ShapeModel> {
        let (mesh, _) = load_mesh(path)?;
        let tree = MeshBvh::build(&mesh);
        Ok(ShapeModel { source: path.display().to_string(), mesh, tree })
    }

    /// The first surface point along the ray from `origin` along unit `dir` (body frame, km):
    /// (distance km, point, outward normal: the vertex normals interpolated, as the renderer
    /// shades, which follows the surface better than one facet's).
    pub fn first_hit(&self, origin: DVec3, dir: DVec3) -> Option<(f64, DVec3, DVec3)> {
        let hit = self.tree.intersect(Vec3A::from(origin.as_vec3()), Vec3A::from(dir.as_vec3()), 0.0, f32::INFINITY)?;
        let t = hit.tri.t as f64;
        let [a, b, c] = self.mesh.triangles[hit.face as usize].map(|i| self.mesh.normals[i as usize].as_dvec3());
        let (b1, b2) = (hit.tri.b1 as f64, hit.tri.b2 as f64);
        let smooth = a * (1.0 - b1 - b2) + b * b1 + c * b2;
        let n = if smooth.length() > 0.0 {
            smooth.normalize()
        } else {
            self.mesh.face_normal(hit.face as usize).as_dvec3().normalize()
        };
        Some((t, origin + dir * t, n))
    }
}

/// The geometry of one frame in the body frame: camera centre and Sun (km), camera axes.
pub struct BodyView {
    pub cam_km: DVec3,
    pub sun_km: DVec3,
    /// Rows: the OpenCV camera axes in the body frame.
    pub cam_from_body: DMat3,
}

/// Turns the observation's surface checks into checks, named by where they were computed.
pub fn check_surface(obs: &mut Observation, view: &BodyView, model: Option<&ShapeModel>) {
    let pending = std::mem::take(&mut obs.surface_checks);
    if pending.is_empty() {
        return;
    }
    let boresight = view.cam_from_body.row(2).normalize();
    let hit = model.map(|m| (m, m.first_hit(view.cam_km, boresight)));
    match hit {
        Some((m, Some((t, p, n)))) => {
            for c in &pending {
                let computed = value_at(c.quantity, view, t, p, n);
                obs.checks.push(Check::new(
                    &format!("{} at the boresight's surface point (shape model) = {}", c.quantity.name(), c.keyword),
                    c.stated,
                    computed,
                    c.quantity.unit(),
                    c.tolerance,
                    c.note,
                ));
            }
            obs.notes.push(format!(
                "surface checks: {} computed where the boresight meets {} ({} km from the camera), as the product defines them",
                names(&pending),
                m.source,
                fmt_km(t)
            ));
        }
        Some((m, None)) => obs.notes.push(format!(
            "surface checks: the boresight misses {}: {} not checked (the product states them at the boresight's surface point)",
            m.source,
            names(&pending)
        )),
        None => {
            let (mut centre, mut unchecked) = (Vec::new(), Vec::new());
            for c in &pending {
                match c.centre {
                    Some((tolerance, note)) if c.quantity == SurfaceQuantity::Phase => {
                        centre.push(c.keyword);
                        obs.checks.push(Check::new(
                            &format!(
                                "phase at the body centre (no --model; {} is at the boresight's surface point)",
                                c.keyword
                            ),
                            c.stated,
                            angle_deg(view.sun_km, view.cam_km),
                            "deg",
                            tolerance,
                            note,
                        ))
                    }
                    _ => unchecked.push(c.keyword),
                }
            }
            let mut said = vec![format!(
                "surface checks: no shape model (--model): the product states {} at the boresight's surface point",
                names(&pending)
            )];
            if !centre.is_empty() {
                said.push(format!("{} checked at the body centre instead", centre.join(", ")));
            }
            if !unchecked.is_empty() {
                said.push(format!("{} not checked", unchecked.join(", ")));
            }
            obs.notes.push(said.join("; "));
        }
    }
}

fn value_at(q: SurfaceQuantity, view: &BodyView, t: f64, p: DVec3, n: DVec3) -> f64 {
    let (to_sun, to_cam) = (view.sun_km - p, view.cam_km - p);
    match q {
        SurfaceQuantity::Phase => angle_deg(to_sun, to_cam),
        SurfaceQuantity::Incidence => angle_deg(n, to_sun),
        SurfaceQuantity::Emission => angle_deg(n, to_cam),
        SurfaceQuantity::SlantDistance => t,
        SurfaceQuantity::Latitude => lat_lon_deg(p).0,
        SurfaceQuantity::WestLongitude => (-lat_lon_deg(p).1).rem_euclid(360.0),
    }
}

fn names(checks: &[SurfaceCheck]) -> String {
    checks.iter().map(|c| c.keyword).collect::<Vec<_>>().join(", ")
}

fn fmt_km(t: f64) -> String {
    format!("{t:.3}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere of radius 1 km (octahedron subdivided and pushed out: facets are not the
    /// sphere's normals, so the test holds only angles a few degrees apart).
    fn sphere() -> ShapeModel {
        let mut verts: Vec<glam::Vec3> =
            vec![glam::Vec3::X, -glam::Vec3::X, glam::Vec3::Y, -glam::Vec3::Y, glam::Vec3::Z, -glam::Vec3::Z];
        let mut faces: Vec<[u32; 3]> =
            vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        for _ in 0..5 {
            let mut next = Vec::new();
            let mut mid = std::collections::HashMap::new();
            let mut m = |a: u32, b: u32, v: &mut Vec<glam::Vec3>| {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    v.len() as u32 - 1
                })
            };
            for [a, b, c] in faces {
                let (ab, bc, ca) = (m(a, b, &mut verts), m(b, c, &mut verts), m(c, a, &mut verts));
                next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            faces = next;
        }
        let (mesh, _) = Mesh::from_raw(verts, faces, "sphere").unwrap();
        let tree = MeshBvh::build(&mesh);
        ShapeModel { source: "sphere".into(), mesh, tree }
    }

    #[test]
    fn boresight_point_on_a_sphere_against_the_analytic_one() {
        // Camera 10 km out on +x looking 3 deg off the centre towards +y: the ray meets the
        // unit sphere at distance d = 10 cos a - sqrt(1 - 100 sin^2 a).
        let a = 3f64.to_radians();
        let dir = DVec3::new(-a.cos(), a.sin(), 0.0);
        let cam = DVec3::new(10.0, 0.0, 0.0);
        let d = 10.0 * a.cos() - (1.0 - 100.0 * a.sin().powi(2)).sqrt();
        let p = cam + dir * d;
        let sun = DVec3::new(0.0, 1.0e8, 0.0);
        let down = DVec3::Z;
        let right = down.cross(dir);
        let view = BodyView { cam_km: cam, sun_km: sun, cam_from_body: DMat3::from_cols(right, down, dir).transpose() };
        let model = sphere();
        let (t, q, _) = model.first_hit(cam, dir).unwrap();
        // The polyhedron lies inside the sphere by at most ~1e-3 km at this subdivision.
        assert!((t - d).abs() < 3e-3 && (q - p).length() < 3e-3, "{t} {d}");
        let phase = angle_deg(sun - p, cam - p);
        let mut obs = Observation::new(
            "x",
            crate::mission::observation::InstrumentId::NearMsi,
            crate::mission::observation::Frame::Body,
        );
        obs.surface_checks.push(SurfaceCheck {
            quantity: SurfaceQuantity::Phase,
            keyword: "PHASE_ANGLE",
            stated: phase,
            tolerance: 1e-3,
            note: "",
            centre: Some((5.0, "")),
        });
        obs.surface_checks.push(SurfaceCheck {
            quantity: SurfaceQuantity::SlantDistance,
            keyword: "SLANT_DISTANCE",
            stated: d,
            tolerance: 3e-3,
            note: "",
            centre: None,
        });
        let mut without = obs.clone();
        check_surface(&mut obs, &view, Some(&model));
        assert!(
            obs.checks.iter().all(|c| c.passes() && c.name.contains("boresight's surface point")),
            "{:?}",
            obs.checks
        );
        // Without a model: the phase at the centre (90 deg here), named so; the slant unchecked.
        check_surface(&mut without, &view, None);
        assert_eq!(without.checks.len(), 1);
        let c = &without.checks[0];
        assert!(c.name.starts_with("phase at the body centre") && (c.computed - 90.0).abs() < 1e-9, "{c:?}");
        assert!(without.notes[0].contains("SLANT_DISTANCE not checked"), "{:?}", without.notes);
    }
}
