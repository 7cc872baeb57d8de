//! The coma's light along camera rays, and what it takes from the body's light.
//!
//! Along a camera ray `cam + s d` (body frame, km) up to its first hit (or to infinity), the
//! I/F scattered towards the camera is the integral of Afrho Phi(alpha) / (8 pi r^2) V(s)
//! T(s) ds, with V whether the Sun lights the dust at s (the nucleus shadows what is behind
//! it) and T the coma's transmittance from the Sun to s and from s to the camera. Sunlight is
//! parallel, so alpha is the same along the ray, and the unshadowed integral of 1/r^2 is
//! closed (an atan). The estimate is that integral times V T at one point drawn with density
//! proportional to 1/r^2 (the atan inverted): exact in expectation, and without noise where
//! no shadow can fall, which one bounding-sphere test tells before any shadow ray.
//!
//! Jets ([`crate::coma::jets`]) add their dust's light along the same ray: each jet's
//! stretches of the ray inside its cone (and the day/night switches) are found by a march in
//! the angle about its source, the 1/|x - p|^2 integral over each is closed, and one point
//! drawn over all the stretches (density: the integrand without shadow and extinction) takes
//! one shadow ray and the transmittance.

use glam::{DVec3, Vec3A};

use crate::coma::jets::JetInterval;
use crate::coma::{self, Coma};
use crate::light::sun::SunDisk;
use crate::scene::Scene;

/// The numbers one camera sample draws for the coma: `u` places the point along the ray,
/// (`u1`, `u2`) the point on the solar disk its shadow ray aims at.
#[derive(Debug, Clone, Copy)]
pub struct ComaSample {
    pub u: f32,
    pub u1: f32,
    pub u2: f32,
}

/// One camera sample's estimate of the coma's I/F along `cam + s d` for s in [0, `t_end`]
/// (`t_end` infinite for a ray that meets nothing), body frame, km; `d` unit. `rays` counts
/// the shadow rays traced.
#[allow(clippy::too_many_arguments)]
pub fn ray_if(
    scene: &Scene,
    coma: &Coma,
    sun: &SunDisk,
    cam: DVec3,
    d: DVec3,
    t_end: f64,
    sample: ComaSample,
    rays: &mut u64,
) -> f64 {
    let segment = coma::InverseSquareSegment::new(cam, d, 0.0, t_end);
    let integral = segment.integral();
    if integral.is_nan() || integral <= 0.0 {
        return 0.0;
    }
    let w = sun.dir.as_dvec3();
    let (s, to_camera) = segment.sample(sample.u as f64);
    let x = cam + d * s;
    if sun_blocked(scene, x, sun.sample(sample.u1, sample.u2).as_dvec3(), rays) {
        return 0.0;
    }
    // Extinction from the Sun to x and from x to the camera, in one exponential.
    let from_sun = coma::inverse_square_integral(x, w, 0.0, f64::INFINITY);
    let transmitted = (-coma.extinction_per_km(1.0) * (to_camera + from_sun)).exp();
    let alpha = (-w.dot(d)).clamp(-1.0, 1.0).acos();
    coma.if_coefficient_km() * coma.background * coma.phase.at(alpha) * integral * transmitted
}

/// One camera sample's estimate of the jets' I/F along `cam + s d`, s in [0, `t_end`] (as
/// [`ray_if`]); `buf` is scratch. `sample.u` picks the point among the jets' stretches,
/// (`u1`, `u2`) the point on the solar disk its shadow ray aims at.
#[allow(clippy::too_many_arguments)]
pub fn jets_ray_if(
    scene: &Scene,
    coma: &Coma,
    sun: &SunDisk,
    cam: DVec3,
    d: DVec3,
    t_end: f64,
    sample: ComaSample,
    rays: &mut u64,
    buf: &mut Vec<JetInterval>,
) -> f64 {
    let w = sun.dir.as_dvec3();
    buf.clear();
    for (i, jet) in coma.jets.iter().enumerate() {
        jet.intervals(i, cam, d, t_end, w, coma.night_activity, buf);
    }
    let total: f64 = buf.iter().map(|v| v.column()).sum();
    if total.is_nan() || total <= 0.0 {
        return 0.0;
    }
    // The stretch and the point in it, drawn with density proportional to the column.
    let mut left = sample.u as f64 * total;
    let mut chosen = buf[buf.len() - 1];
    let mut f = 1.0;
    for v in buf.iter() {
        let c = v.column();
        if left < c {
            (chosen, f) = (*v, left / c);
            break;
        }
        left -= c;
    }
    let s = chosen.at(f.clamp(0.0, 1.0)).clamp(0.0, t_end.min(1e12));
    let x = cam + d * s;
    if sun_blocked(scene, x, sun.sample(sample.u1, sample.u2).as_dvec3(), rays) {
        return 0.0;
    }
    let tau = coma.extinction_per_km(1.0)
        * (coma::inverse_square_integral(cam, d, 0.0, s) + coma::inverse_square_integral(x, w, 0.0, f64::INFINITY));
    let alpha = (-w.dot(d)).clamp(-1.0, 1.0).acos();
    coma.if_coefficient_km() * coma.phase.at(alpha) * total * (-tau).exp()
}

/// The jet whose dust column (emission-weighted, no shadow) along `cam + s d`, s in
/// [0, `t_end`], is largest, 1-based; 0 where the line meets no jet's dust. `sun` the unit
/// direction towards the Sun, body frame; `buf` is scratch.
pub fn strongest_jet(coma: &Coma, sun: DVec3, cam: DVec3, d: DVec3, t_end: f64, buf: &mut Vec<JetInterval>) -> u8 {
    buf.clear();
    for (i, jet) in coma.jets.iter().enumerate() {
        jet.intervals(i, cam, d, t_end, sun, coma.night_activity, buf);
    }
    let mut columns = vec![0.0f64; coma.jets.len()];
    for v in buf.iter() {
        columns[v.jet] += v.column();
    }
    let (mut best, mut value) = (0usize, 0.0);
    for (i, c) in columns.iter().enumerate() {
        if *c > value {
            (best, value) = (i + 1, *c);
        }
    }
    best.min(255) as u8
}

/// Whether the ray from `x` towards the Sun along unit `wi` (body frame, km) meets the body.
/// Only a ray that crosses the bounding sphere is traced, from where it enters it, so the
/// f32 tracer sees coordinates of the body's size from any distance.
#[inline]
fn sun_blocked(scene: &Scene, x: DVec3, wi: DVec3, rays: &mut u64) -> bool {
    let r = scene.bounding_radius_km as f64 * (1.0 + 1e-4) + 1e-9;
    let b = x.dot(wi);
    let h2 = r * r - (x - wi * b).length_squared();
    if h2 <= 0.0 || -b + h2.sqrt() <= 0.0 {
        return false;
    }
    let t0 = (-b - h2.sqrt()).max(0.0);
    *rays += 1;
    scene.occluded(Vec3A::from((x + wi * t0).as_vec3()), wi.as_vec3a(), 0.0, f32::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coma::phase::DustPhase;
    use crate::geometry::frames::AU_KM;
    use crate::geometry::shapes;
    use crate::photometry::Photometry;

    fn sphere_scene() -> Scene {
        Scene::new(shapes::icosphere(1.0, 5), None, Photometry::Lambert { albedo: 0.1 })
    }

    #[test]
    fn a_ray_the_shadow_cannot_reach_gives_the_closed_form_without_noise() {
        // Camera 100 km out on -y, looking along +y past the sphere at 3 km, the Sun on +y
        // (phase 0 seen from the dust between camera and body): nothing shadows that dust.
        let scene = sphere_scene();
        // Afrho 1 mm: the coma's optical depth (~1e-7) is below the tolerance.
        let coma = Coma::new(1e-6, DustPhase::Isotropic, 1.0);
        let sun = SunDisk::new(DVec3::new(0.0, AU_KM, 0.0), 695_700.0, 1361.0);
        let cam = DVec3::new(3.0, -100.0, 0.0);
        let mut rays = 0;
        let mut values = Vec::new();
        for i in 0..16 {
            let u = (i as f32 + 0.5) / 16.0;
            values.push(ray_if(
                &scene,
                &coma,
                &sun,
                cam,
                DVec3::Y,
                50.0,
                ComaSample { u, u1: 0.3, u2: 0.7 },
                &mut rays,
            ));
        }
        // Closed form to s = 50: (atan(150/3) - atan(100/3)... ) over rho, transmittance ~1.
        let rho = 3.0f64;
        let integral = ((50.0 - 100.0) / rho).atan() - (-100.0 / rho).atan();
        let want = 1e-6 / (8.0 * std::f64::consts::PI) * integral / rho;
        for v in &values {
            assert!((v / want - 1.0).abs() < 1e-4, "{v} vs {want}");
        }
        assert_eq!(rays, 0, "no shadow ray where the Sun's rays miss the body");
    }
}
