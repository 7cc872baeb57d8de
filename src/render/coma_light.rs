//! The coma's light along camera rays, and what it takes from the body's light.
//!
//! Along a camera ray `cam + s d` (body frame, km) up to its first hit (or to infinity), the
//! I/F scattered towards the camera is the integral of Afrho Phi(alpha) / (8 pi r^2) V(s)
//! T(s) ds, with V whether the Sun lights the dust at s (the nucleus shadows what is behind
//! it) and T the coma's transmittance from the Sun to s and from s to the camera. Sunlight is
//! parallel, so alpha is the same along the ray, and the unshadowed integral of 1/r^2 is
//! closed (an atan). The ray is cut where it crosses the cone behind the body in which a
//! shadow can fall: outside, the closed-form integral times T at one point drawn with density
//! proportional to 1/r^2 (the atan inverted); inside, the same with V from one shadow ray.
//! Exact in expectation, and without noise but the smooth transmittance's where no shadow can
//! fall.

use glam::{DVec3, Vec3A};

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
///
/// The segment is cut where it crosses the region the nucleus can shadow ([`shadow_span`]):
/// outside it the dust is sunlit for sure, so that part is its closed-form integral times the
/// transmittance at one point (no shadow ray, and no noise but the transmittance's, which is
/// smooth); inside it, the integral times visibility and transmittance at another point.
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
    let w = sun.dir.as_dvec3();
    let r_shadow = scene.bounding_radius_km as f64 * (1.0 + 1e-4) + 1e-9;
    let span = shadow_span(cam, d, w, r_shadow, sun.half_angle_rad() as f64, t_end);
    let u = sample.u as f64;
    // Extinction from the Sun to x and from x to the camera (`to_camera` the 1/r^2 integral
    // from the camera to x), in one exponential.
    let transmitted = |x: DVec3, to_camera: f64| {
        let from_sun = coma::inverse_square_integral(x, w, 0.0, f64::INFINITY);
        (-coma.extinction_per_km(1.0) * (to_camera + from_sun)).exp()
    };
    // The angles of the cuts on the line, shared by the three pieces (two atans, or four).
    let line = coma::InverseSquareLine::new(cam, d);
    let (a0, a_end) = (line.angle(0.0), line.angle(t_end));
    let (a_lo, a_hi) = span.map_or((a_end, a_end), |(lo, hi)| (line.angle(lo), line.angle(hi)));
    // The sunlit pieces [0, lo] and [hi, t_end]: one point drawn over both by 1/r^2.
    let near = line.segment(a0, a_lo);
    let far = line.segment(a_hi, a_end);
    let (i_near, i_far) = (near.integral(), far.integral());
    let mut sum = 0.0;
    if i_near + i_far > 0.0 {
        let share = i_near / (i_near + i_far);
        let (s, to_camera) = if u < share || i_far == 0.0 {
            near.sample((u / share).min(1.0))
        } else {
            let (s, part) = far.sample(((u - share) / (1.0 - share)).clamp(0.0, 1.0));
            (s, part + line.segment(a0, a_hi).integral())
        };
        sum += (i_near + i_far) * transmitted(cam + d * s, to_camera);
    }
    if span.is_some() {
        let inside = line.segment(a_lo, a_hi);
        let i_in = inside.integral();
        if i_in > 0.0 {
            let (s, part) = inside.sample(u);
            let x = cam + d * s;
            if !sun_blocked(scene, x, sun.sample(sample.u1, sample.u2).as_dvec3(), rays) {
                sum += i_in * transmitted(x, part + i_near);
            }
        }
    }
    if !(sum > 0.0) {
        return 0.0;
    }
    let alpha = (-w.dot(d)).clamp(-1.0, 1.0).acos();
    coma.if_coefficient_km() * coma.phase.at(alpha) * sum
}

/// The part [lo, hi] of `cam + s d`, s in [0, `t_end`] (body frame, km; `d` unit), outside
/// which no ray from the point towards the solar disk (half-angle `sun_half_angle` rad about
/// the unit sunward `w`) can meet the sphere of radius `r` about the body centre; None when
/// the segment never enters that region. The region is bounded by a cone about the anti-Sun
/// axis: axial distance t >= -r, radial distance rho <= r / cos(theta) + (t + r) tan(theta)
/// (a ray tilted by theta towards the axis passes the centre at rho cos - t sin). Where the
/// line runs within the cone's angle of the axis the whole segment is returned.
pub fn shadow_span(cam: DVec3, d: DVec3, w: DVec3, r: f64, sun_half_angle: f64, t_end: f64) -> Option<(f64, f64)> {
    let a = -w;
    let k = sun_half_angle.tan() * (1.0 + 1e-6) + 1e-12;
    let r0 = r / sun_half_angle.cos() * (1.0 + 1e-6);
    let (t0, ta) = (cam.dot(a), d.dot(a));
    // rho(s)^2 <= (m + n s)^2 with m + n s >= 0, as A s^2 + 2 B s + C <= 0.
    let (m, n) = (r0 + k * (t0 + r), k * ta);
    let qa = 1.0 - ta * ta - n * n;
    let qb = cam.dot(d) - t0 * ta - m * n;
    let qc = cam.length_squared() - t0 * t0 - m * m;
    let (mut lo, mut hi) = (0.0f64, t_end);
    if qa <= 1e-9 {
        // Near the axis's direction: the region's edge is no longer a finite chord.
        return Some((lo, hi));
    }
    let disc = qb * qb - qa * qc;
    if disc <= 0.0 {
        return None;
    }
    let root = disc.sqrt();
    lo = lo.max((-qb - root) / qa);
    hi = hi.min((-qb + root) / qa);
    // Behind the plane t = -r only (the mirror nappe of the cone is not shadow).
    if ta > 0.0 {
        lo = lo.max((-r - t0) / ta);
    } else if ta < 0.0 {
        hi = hi.min((-r - t0) / ta);
    } else if t0 < -r {
        return None;
    }
    (lo < hi).then_some((lo, hi))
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

    /// Whether a ray from `x` along unit `v` meets the sphere of radius `r` about the origin.
    fn meets_sphere(x: DVec3, v: DVec3, r: f64) -> bool {
        let b = x.dot(v);
        let h2 = r * r - (x - v * b).length_squared();
        h2 > 0.0 && -b + h2.sqrt() > 0.0
    }

    #[test]
    fn no_point_outside_the_shadow_span_can_be_shadowed() {
        // Random lines about a unit sphere and a Sun of 5 deg half-angle (a large disk, so the
        // penumbra's cone matters): every point of the segment outside the span sees the whole
        // disk (its centre and 48 edge points) clear of the sphere. And the span is not the
        // whole segment for most lines that pass the sphere's side.
        let (r, theta) = (1.0, 5f64.to_radians());
        let w = DVec3::new(0.3, 0.9, -0.2).normalize();
        let (e1, e2) = w.any_orthonormal_pair();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut checked, mut cut) = (0, 0);
        for _ in 0..400 {
            let cam = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize() * (3.0 + 30.0 * next());
            let target = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 6.0;
            let d = (target - cam).normalize();
            let t_end = if next() < 0.5 { f64::INFINITY } else { 60.0 * next() };
            let span = shadow_span(cam, d, w, r, theta, t_end);
            let end = t_end.min(200.0);
            if span.is_none_or(|(lo, hi)| hi - lo < end) {
                cut += 1;
            }
            for i in 0..400 {
                let s = end * (i as f64 + 0.5) / 400.0;
                if span.is_some_and(|(lo, hi)| (lo..=hi).contains(&s)) {
                    continue;
                }
                let x = cam + d * s;
                checked += 1;
                let mut dirs = vec![w];
                for j in 0..48 {
                    let phi = j as f64 * std::f64::consts::TAU / 48.0;
                    dirs.push((w * theta.cos() + (e1 * phi.cos() + e2 * phi.sin()) * theta.sin()).normalize());
                }
                assert!(dirs.iter().all(|v| !meets_sphere(x, *v, r)), "{cam} {d} s = {s}: {span:?}");
            }
        }
        assert!(checked > 40_000 && cut > 300, "{checked} points, {cut} lines cut");
    }
}
