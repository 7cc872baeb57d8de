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
//!
//! Jets ([`crate::coma::jets`]) add their dust's light along the same ray: each jet's
//! stretches of the ray inside its cone (and the day/night switches) are found by a march in
//! the angle about its source, the 1/|x - p|^2 integral over each is closed, and one point
//! drawn over all the stretches (density: the integrand without shadow and extinction) takes
//! one shadow ray and the transmittance.

use glam::{DVec3, Vec3A};

use crate::coma::jets::JetInterval;
use crate::coma::{self, Coma};
use crate::geometry::bounding_ellipsoid::BoundingEllipsoid;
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
    let theta = sun.half_angle_rad() as f64;
    let span = shadow_span(scene.shadow_bound.as_ref(), cam, d, w, r_shadow, theta, t_end);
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
    if sum.is_nan() || sum <= 0.0 {
        return 0.0;
    }
    let alpha = (-w.dot(d)).clamp(-1.0, 1.0).acos();
    coma.if_coefficient_km() * coma.background * coma.phase.at(alpha) * sum
}

/// The part [lo, hi] of `cam + s d`, s in [0, `t_end`] (body frame, km; `d` unit), outside which
/// no ray from the point towards the solar disk (half-angle `theta` rad about the unit sunward
/// `w`) can meet the body: the sphere of radius `r` about the body centre's cone
/// ([`sphere_shadow_span`]), narrowed by `bound`, an ellipsoid holding the body, where it can.
/// Up to `cap` behind the ellipsoid's centre its sunward cylinder, grown by theta times the
/// longest path from such a point to the body, holds the penumbra; farther, the sphere's cone
/// alone. The span returned holds both parts (one interval: a few points more take a shadow
/// ray, none fewer).
pub fn shadow_span(
    bound: Option<&BoundingEllipsoid>,
    cam: DVec3,
    d: DVec3,
    w: DVec3,
    r: f64,
    theta: f64,
    t_end: f64,
) -> Option<(f64, f64)> {
    let (lo, hi) = sphere_shadow_span(cam, d, w, r, theta, t_end)?;
    let Some(e) = bound else { return Some((lo, hi)) };
    let a_max = e.semi_axes.max_element();
    // Where the growth stays a twentieth of the ellipsoid's smallest semi-axis.
    let cap = (0.05 * e.semi_axes.min_element() / theta.max(1e-12)).max(a_max);
    let grow = 1.01 * theta * (cap + 3.0 * a_max);
    // The axial distance behind the centre, tau(s) = tau0 + s dtau; the plane tau = cap.
    let (tau0, dtau) = ((cam - e.centre).dot(-w), d.dot(-w));
    let (mut near, mut far) = ((lo, hi), (lo, hi));
    if dtau > 0.0 {
        let s_cap = (cap - tau0) / dtau;
        near.1 = near.1.min(s_cap);
        far.0 = far.0.max(s_cap);
    } else if dtau < 0.0 {
        let s_cap = (cap - tau0) / dtau;
        near.0 = near.0.max(s_cap);
        far.1 = far.1.min(s_cap);
    } else if tau0 <= cap {
        far = (1.0, 0.0);
    } else {
        near = (1.0, 0.0);
    }
    let near = e.shadow_span(cam, d, w, grow).map(|(a, b)| (a.max(near.0), b.min(near.1))).filter(|(a, b)| a < b);
    let far = (far.0 < far.1).then_some(far);
    match (near, far) {
        (Some(n), Some(f)) => Some((n.0.min(f.0), n.1.max(f.1))),
        (n, f) => n.or(f),
    }
}

/// The part [lo, hi] of `cam + s d`, s in [0, `t_end`] (body frame, km; `d` unit), outside
/// which no ray from the point towards the solar disk (half-angle `sun_half_angle` rad about
/// the unit sunward `w`) can meet the sphere of radius `r` about the body centre; None when
/// the segment never enters that region. The region is bounded by a cone about the anti-Sun
/// axis: axial distance t >= -r, radial distance rho <= r / cos(theta) + (t + r) tan(theta)
/// (a ray tilted by theta towards the axis passes the centre at rho cos - t sin). Where the
/// line runs within the cone's angle of the axis the whole segment is returned.
pub fn sphere_shadow_span(
    cam: DVec3,
    d: DVec3,
    w: DVec3,
    r: f64,
    sun_half_angle: f64,
    t_end: f64,
) -> Option<(f64, f64)> {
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

    /// A xorshift stream of numbers in [0, 1) (the brute-force tests' lines).
    fn uniform_stream(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The solar disk's centre and 48 points of its edge: unit directions `theta` rad about `w`.
    fn disk_directions(w: DVec3, theta: f64) -> Vec<DVec3> {
        let (e1, e2) = w.any_orthonormal_pair();
        std::iter::once(w)
            .chain((0..48).map(|j| {
                let phi = j as f64 * std::f64::consts::TAU / 48.0;
                (w * theta.cos() + (e1 * phi.cos() + e2 * phi.sin()) * theta.sin()).normalize()
            }))
            .collect()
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
        let mut next = uniform_stream(0x9e37_79b9_7f4a_7c15);
        let dirs = disk_directions(w, theta);
        let (mut checked, mut cut) = (0, 0);
        for _ in 0..400 {
            let cam = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize() * (3.0 + 30.0 * next());
            let target = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 6.0;
            let d = (target - cam).normalize();
            let t_end = if next() < 0.5 { f64::INFINITY } else { 60.0 * next() };
            let span = sphere_shadow_span(cam, d, w, r, theta, t_end);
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
                assert!(dirs.iter().all(|v| !meets_sphere(x, *v, r)), "{cam} {d} s = {s}: {span:?}");
            }
        }
        assert!(checked > 40_000 && cut > 300, "{checked} points, {cut} lines cut");
    }

    #[test]
    fn no_point_outside_the_span_narrowed_by_an_ellipsoid_can_be_shadowed_by_it() {
        // An elongated body (an ellipsoid of semi-axes 3, 1.2, 0.6, tilted, off centre) and its
        // bounding sphere; Suns of 2 and 0.3 deg half-angle (the cap on the ellipsoid's part
        // falls inside and beyond the lines' reach): every point of the segment outside the
        // span sees the disk (centre and 48 edge points) clear of the ellipsoid, and the span
        // is shorter than the sphere's alone on many lines.
        let body = BoundingEllipsoid {
            centre: DVec3::new(0.2, -0.1, 0.1),
            axes: glam::DMat3::from_rotation_z(0.6) * glam::DMat3::from_rotation_x(0.3),
            semi_axes: DVec3::new(3.0, 1.2, 0.6),
        };
        let meets = |x: DVec3, v: DVec3| {
            // |M (x + t v - c)|^2 = 1 with M = D^-1 R^T: a quadratic in t with a root t > 0.
            let to = |u: DVec3| body.axes.transpose() * u / body.semi_axes;
            let (p, q) = (to(x - body.centre), to(v));
            let (a, b, c) = (q.length_squared(), p.dot(q), p.length_squared() - 1.0);
            let disc = b * b - a * c;
            disc > 0.0 && (-b + disc.sqrt()) / a > 0.0
        };
        let r = 3.3 + 0.3; // the sphere about the origin holding the ellipsoid
        let w = DVec3::new(-0.4, 0.8, 0.45).normalize();
        let mut next = uniform_stream(0x2545_f491_4f6c_dd1d);
        for theta_deg in [2.0f64, 0.3] {
            let theta = theta_deg.to_radians();
            let dirs = disk_directions(w, theta);
            let (mut checked, mut narrower) = (0, 0);
            for _ in 0..300 {
                let cam = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize() * (5.0 + 30.0 * next());
                let d = ((DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 8.0) - cam).normalize();
                let t_end = 80.0;
                let sphere = sphere_shadow_span(cam, d, w, r, theta, t_end);
                let span = shadow_span(Some(&body), cam, d, w, r, theta, t_end);
                let len = |s: Option<(f64, f64)>| s.map_or(0.0, |(a, b)| b - a);
                if len(span) < len(sphere) - 1e-9 {
                    narrower += 1;
                }
                for i in 0..400 {
                    let s = t_end * (i as f64 + 0.5) / 400.0;
                    if span.is_some_and(|(lo, hi)| (lo..=hi).contains(&s)) {
                        continue;
                    }
                    let x = cam + d * s;
                    checked += 1;
                    let blocked = dirs.iter().any(|v| meets(x, *v));
                    assert!(!blocked, "theta {theta_deg}: {cam} {d} s = {s} outside {span:?}");
                }
            }
            assert!(checked > 50_000 && narrower > 50, "theta {theta_deg}: {checked} points, {narrower} narrower");
        }
    }
}
