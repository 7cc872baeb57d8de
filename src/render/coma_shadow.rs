//! Where on a line the nucleus can shadow the coma's dust: the cone behind the body's bounding
//! sphere in which a shadow can fall (the penumbra included), narrowed by an ellipsoid that
//! holds the body. Outside that part of a line the dust is sunlit for sure, so the coma's
//! estimator ([`super::coma_light`]) takes it in closed form, without a shadow ray.
//!
//! [`ShadowRegion`] holds what every line under one Sun shares, [`RegionOrigin`] what the
//! lines from one point share (the camera's, for a frame's camera rays): the spans of a frame's
//! 2.4 M camera-ray estimates then cost a few products each.

use glam::DVec3;

use crate::geometry::bounding_ellipsoid::{BoundingEllipsoid, CylinderOrigin, CylinderShadow};

/// The part [lo, hi] of `cam + s d`, s in [0, `t_end`] (body frame, km; `d` unit), outside which
/// no ray from the point towards the solar disk (half-angle `theta` rad about the unit sunward
/// `w`) can meet the body: the sphere of radius `r` about the body centre's cone
/// ([`sphere_shadow_span`]), narrowed by `bound`, an ellipsoid holding the body, where it can.
/// Up to `cap` behind the ellipsoid's centre its sunward cylinder, grown by theta times the
/// longest path from such a point to the body, holds the penumbra; farther, the sphere's cone
/// alone. The span returned holds both parts (one interval: a few points more take a shadow
/// ray, none fewer). ([`ShadowRegion::span`] with the set-up shared.)
pub fn shadow_span(
    bound: Option<&BoundingEllipsoid>,
    cam: DVec3,
    d: DVec3,
    w: DVec3,
    r: f64,
    theta: f64,
    t_end: f64,
) -> Option<(f64, f64)> {
    let region = ShadowRegion::new(bound, w, r, theta);
    region.span(&region.origin(cam), d, t_end)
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
    let cone = SphereCone::new(w, r, sun_half_angle);
    cone.span(&cone.origin(cam), d, t_end)
}

/// The cone behind a sphere of radius `r` about the body centre ([`sphere_shadow_span`]) under
/// one Sun.
#[derive(Debug, Clone, Copy)]
struct SphereCone {
    /// The anti-Sun axis (unit), the sphere's radius, km, the cone's slope and its radius at
    /// the plane t = -r.
    axis: DVec3,
    r: f64,
    k: f64,
    r0: f64,
}

/// What the lines from one point share in a [`SphereCone`].
#[derive(Debug, Clone, Copy)]
struct ConeOrigin {
    cam: DVec3,
    /// The point's axial distance, the cone's radius there, and |cam|^2 - t0^2 - m^2.
    t0: f64,
    m: f64,
    qc: f64,
}

impl SphereCone {
    fn new(w: DVec3, r: f64, sun_half_angle: f64) -> Self {
        let k = sun_half_angle.tan() * (1.0 + 1e-6) + 1e-12;
        let r0 = r / sun_half_angle.cos() * (1.0 + 1e-6);
        SphereCone { axis: -w, r, k, r0 }
    }

    fn origin(&self, cam: DVec3) -> ConeOrigin {
        let t0 = cam.dot(self.axis);
        let m = self.r0 + self.k * (t0 + self.r);
        ConeOrigin { cam, t0, m, qc: cam.length_squared() - t0 * t0 - m * m }
    }

    #[inline]
    fn span(&self, o: &ConeOrigin, d: DVec3, t_end: f64) -> Option<(f64, f64)> {
        let (r, t0, ta) = (self.r, o.t0, d.dot(self.axis));
        // rho(s)^2 <= (m + n s)^2 with m + n s >= 0, as A s^2 + 2 B s + C <= 0.
        let (m, n) = (o.m, self.k * ta);
        let qa = 1.0 - ta * ta - n * n;
        let qb = o.cam.dot(d) - t0 * ta - m * n;
        let qc = o.qc;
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
}

/// The region a body's shadow can reach under one Sun ([`shadow_span`]), body frame, km.
#[derive(Debug, Clone, Copy)]
pub struct ShadowRegion {
    cone: SphereCone,
    bound: Option<BoundCylinder>,
}

/// The ellipsoid's grown cylinder, up to the plane `cap` km behind its centre.
#[derive(Debug, Clone, Copy)]
struct BoundCylinder {
    cylinder: CylinderShadow,
    centre: DVec3,
    cap: f64,
}

/// What the lines from one point share in a [`ShadowRegion`].
#[derive(Debug, Clone, Copy)]
pub struct RegionOrigin {
    cone: ConeOrigin,
    cylinder: Option<CylinderOrigin>,
    /// The point's axial distance behind the ellipsoid's centre.
    tau0: f64,
}

impl ShadowRegion {
    /// The region for the unit sunward `w`, a sphere of radius `r` about the body centre, the
    /// solar disk's half-angle `theta` rad, and `bound` an ellipsoid holding the body.
    pub fn new(bound: Option<&BoundingEllipsoid>, w: DVec3, r: f64, theta: f64) -> Self {
        let bound = bound.map(|e| {
            let a_max = e.semi_axes.max_element();
            // Where the growth stays a twentieth of the ellipsoid's smallest semi-axis.
            let cap = (0.05 * e.semi_axes.min_element() / theta.max(1e-12)).max(a_max);
            let grow = 1.01 * theta * (cap + 3.0 * a_max);
            BoundCylinder { cylinder: CylinderShadow::new(e, w, grow), centre: e.centre, cap }
        });
        ShadowRegion { cone: SphereCone::new(w, r, theta), bound }
    }

    /// The lines from `cam` (body frame, km).
    pub fn origin(&self, cam: DVec3) -> RegionOrigin {
        RegionOrigin {
            cone: self.cone.origin(cam),
            cylinder: self.bound.map(|b| b.cylinder.origin(cam)),
            tau0: self.bound.map_or(0.0, |b| (cam - b.centre).dot(self.cone.axis)),
        }
    }

    /// [`shadow_span`] of `cam + s d`, s in [0, `t_end`], `cam` the origin of `o`.
    #[inline]
    pub fn span(&self, o: &RegionOrigin, d: DVec3, t_end: f64) -> Option<(f64, f64)> {
        let (lo, hi) = self.cone.span(&o.cone, d, t_end)?;
        let (Some(b), Some(cylinder)) = (&self.bound, &o.cylinder) else { return Some((lo, hi)) };
        // The axial distance behind the centre, tau(s) = tau0 + s dtau; the plane tau = cap.
        let (tau0, dtau, cap) = (o.tau0, d.dot(self.cone.axis), b.cap);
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
        let near = b.cylinder.span(cylinder, d).map(|(a, b)| (a.max(near.0), b.min(near.1))).filter(|(a, b)| a < b);
        let far = (far.0 < far.1).then_some(far);
        match (near, far) {
            (Some(n), Some(f)) => Some((n.0.min(f.0), n.1.max(f.1))),
            (n, f) => n.or(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
