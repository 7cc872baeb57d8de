//! An ellipsoid that holds a set of points (body frame, km), and the part of a line that runs
//! inside its shadow: the elliptic cylinder it sweeps away from the Sun. A tighter stand-in for
//! the bounding sphere where a shadow can fall (the coma's estimator, src/render/coma_light.rs):
//! an elongated nucleus's shadow is much narrower than its sphere's.

use glam::{DMat3, DVec3};

/// An ellipsoid `|D^-1 R^T (x - centre)| <= 1`, body frame, km: `axes` the columns of R (unit,
/// orthogonal), `semi_axes` the diagonal of D.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingEllipsoid {
    pub centre: DVec3,
    pub axes: DMat3,
    pub semi_axes: DVec3,
}

impl BoundingEllipsoid {
    /// An ellipsoid about the points' mean along their principal axes, its semi-axes the points'
    /// extents along them scaled by the one factor that brings the farthest point inside; None
    /// for no points.
    pub fn holding(points: &[DVec3]) -> Option<Self> {
        if points.is_empty() {
            return None;
        }
        let n = points.len() as f64;
        let centre = points.iter().copied().sum::<DVec3>() / n;
        let mut cov = DMat3::ZERO;
        for p in points {
            let q = *p - centre;
            cov += DMat3::from_cols(q * q.x, q * q.y, q * q.z);
        }
        let axes = symmetric_eigenvectors(cov / n);
        let local = |p: DVec3| axes.transpose() * (p - centre);
        let extent = points.iter().fold(DVec3::ZERO, |m, p| m.max(local(*p).abs()));
        let scale_size = extent.max_element().max(f64::MIN_POSITIVE);
        let extent = extent.max(DVec3::splat(1e-6 * scale_size));
        let reach = points.iter().map(|p| (local(*p) / extent).length_squared()).fold(0.0, f64::max).sqrt();
        let semi_axes = extent * reach * (1.0 + 1e-9) + DVec3::splat(1e-12 * scale_size);
        Some(BoundingEllipsoid { centre, axes, semi_axes })
    }

    /// The ellipsoid's point farthest along unit `v` from its centre: the support distance, km.
    pub fn support(&self, v: DVec3) -> f64 {
        (self.semi_axes * (self.axes.transpose() * v)).length()
    }

    /// The parameters s in [lo, hi] of `cam + s d` (`d` unit) inside the cylinder that this
    /// ellipsoid grown by `grow` km (scaled about its centre so that it holds every point within
    /// `grow` of it) sweeps along unit `w`, and not on the `w` side of it (the shadow of light
    /// travelling along -w); None where the line misses it. ([`CylinderShadow`] holds what
    /// lines under one Sun share.)
    pub fn shadow_span(&self, cam: DVec3, d: DVec3, w: DVec3, grow: f64) -> Option<(f64, f64)> {
        let shadow = CylinderShadow::new(self, w, grow);
        shadow.span(&shadow.origin(cam), d)
    }

    /// Whether the half-line `x + t v`, t > 0 (body frame, km; `v` need not be unit), meets this
    /// ellipsoid scaled by `scale` about its centre.
    #[inline]
    pub fn meets_half_line(&self, x: DVec3, v: DVec3, scale: f64) -> bool {
        let to = |u: DVec3| self.axes.transpose() * u / (self.semi_axes * scale);
        let (p, q) = (to(x - self.centre), to(v));
        let (a, b, c) = (q.length_squared(), p.dot(q), p.length_squared() - 1.0);
        let disc = b * b - a * c;
        // Roots (-b -+ sqrt(disc)) / a: the larger is positive when b < 0 or c < 0.
        disc > 0.0 && (c < 0.0 || b < 0.0)
    }
}

/// The cylinder a [`BoundingEllipsoid`] grown by `grow` km sweeps away from the Sun (along -`w`,
/// `w` the unit sunward direction, body frame), set up once for the many lines of one frame:
/// [`BoundingEllipsoid::shadow_span`] on lines from one origin ([`Self::origin`]).
#[derive(Debug, Clone, Copy)]
pub struct CylinderShadow {
    centre: DVec3,
    /// The ellipsoid's axes transposed (body frame to its own), and its semi-axes grown.
    to_axes: DMat3,
    grown: DVec3,
    w: DVec3,
    /// `w` in the grown ellipsoid's unit frame, unit; the support of the grown ellipsoid along w.
    wz: DVec3,
    h: f64,
}

/// What the lines from one origin share in a [`CylinderShadow`].
#[derive(Debug, Clone, Copy)]
pub struct CylinderOrigin {
    /// The origin in the unit frame projected across `wz`, and its squared length less 1.
    pc: DVec3,
    c: f64,
    /// The origin's height along w above the centre.
    t0: f64,
}

impl CylinderShadow {
    pub fn new(e: &BoundingEllipsoid, w: DVec3, grow: f64) -> Self {
        // Scaling by 1 + grow / (smallest semi-axis) holds the grown set: the support grows by
        // at least `grow` in every direction.
        let f = 1.0 + grow / e.semi_axes.min_element();
        let (to_axes, grown) = (e.axes.transpose(), e.semi_axes * f);
        let wz = ((to_axes * w) / grown).normalize();
        CylinderShadow { centre: e.centre, to_axes, grown, w, wz, h: e.support(w) * f }
    }

    #[inline]
    fn in_unit_frame(&self, v: DVec3) -> DVec3 {
        (self.to_axes * v) / self.grown
    }

    #[inline]
    fn project(&self, v: DVec3) -> DVec3 {
        v - self.wz * v.dot(self.wz)
    }

    /// The lines from `cam` (body frame, km).
    pub fn origin(&self, cam: DVec3) -> CylinderOrigin {
        let pc = self.project(self.in_unit_frame(cam - self.centre));
        CylinderOrigin { pc, c: pc.length_squared() - 1.0, t0: (cam - self.centre).dot(self.w) }
    }

    /// The span of `cam + s d` (`d` unit, `cam` the origin of `o`) in the cylinder, behind the
    /// grown ellipsoid's sunward tangent plane ([`BoundingEllipsoid::shadow_span`]).
    #[inline]
    pub fn span(&self, o: &CylinderOrigin, d: DVec3) -> Option<(f64, f64)> {
        let pd = self.project(self.in_unit_frame(d));
        let (a, b, c) = (pd.length_squared(), o.pc.dot(pd), o.c);
        let (mut lo, mut hi) = if a <= 1e-18 {
            if c > 0.0 {
                return None;
            }
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let disc = b * b - a * c;
            if disc <= 0.0 {
                return None;
            }
            let root = disc.sqrt();
            ((-b - root) / a, (-b + root) / a)
        };
        // Behind the plane that touches the grown ellipsoid on its sunward side.
        let (h, t0, dt) = (self.h, o.t0, d.dot(self.w));
        if dt > 0.0 {
            hi = hi.min((h - t0) / dt);
        } else if dt < 0.0 {
            lo = lo.max((h - t0) / dt);
        } else if t0 > h {
            return None;
        }
        (lo < hi).then_some((lo, hi))
    }
}

/// The eigenvectors of a symmetric 3 x 3 matrix as the columns of an orthonormal matrix (cyclic
/// Jacobi rotations: a handful of sweeps reach f64 precision for 3 x 3; the order of the
/// columns is not sorted, which no caller needs). Indexed loops: they read as the rotation's
/// formulas.
#[allow(clippy::needless_range_loop)]
fn symmetric_eigenvectors(m: DMat3) -> DMat3 {
    let mut a = m.to_cols_array_2d(); // a[col][row]; symmetric, so a[i][j] = a[j][i]
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let diag = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * diag.max(f64::MIN_POSITIVE) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() <= f64::MIN_POSITIVE {
                continue;
            }
            let theta = 0.5 * (2.0 * a[p][q]).atan2(a[q][q] - a[p][p]);
            let (s, c) = theta.sin_cos();
            // a <- J^T a J with J the rotation in the (p, q) plane.
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // v[row][col]: column j is an eigenvector.
    DMat3::from_cols(
        DVec3::new(v[0][0], v[1][0], v[2][0]),
        DVec3::new(v[0][1], v[1][1], v[2][1]),
        DVec3::new(v[0][2], v[1][2], v[2][2]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn the_eigenvectors_diagonalise_a_symmetric_matrix() {
        let r = DMat3::from_rotation_y(0.7) * DMat3::from_rotation_x(-0.4);
        let m = r * DMat3::from_diagonal(DVec3::new(9.0, 4.0, 0.25)) * r.transpose();
        let v = symmetric_eigenvectors(m);
        let d = v.transpose() * m * v;
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            assert!(d.col(j)[i].abs() < 1e-12, "{d:?}");
        }
        assert!((v.transpose() * v - DMat3::IDENTITY).to_cols_array().iter().all(|x| x.abs() < 1e-12));
    }

    #[test]
    fn it_holds_its_points_and_is_tight_on_an_ellipsoid() {
        // Points on a rotated ellipsoid of semi-axes 3, 1.5, 0.8: all held, and the volume
        // within 20 % of the ellipsoid's (the bounding sphere's would be 7.5 times it).
        let r = DMat3::from_rotation_z(0.5) * DMat3::from_rotation_x(0.3);
        let mut next = rng(7);
        let points: Vec<DVec3> = (0..5000)
            .map(|_| {
                let v = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
                DVec3::new(0.2, -0.1, 0.05) + r * (v * DVec3::new(3.0, 1.5, 0.8))
            })
            .collect();
        let e = BoundingEllipsoid::holding(&points).unwrap();
        for p in &points {
            assert!((e.axes.transpose() * (*p - e.centre) / e.semi_axes).length() <= 1.0 + 1e-9);
        }
        let volume = e.semi_axes.x * e.semi_axes.y * e.semi_axes.z;
        assert!((volume / (3.0 * 1.5 * 0.8) - 1.0).abs() < 0.2, "{:?}", e.semi_axes);
    }

    #[test]
    fn the_shadow_span_holds_every_point_whose_sunward_line_meets_the_grown_ellipsoid() {
        let e = BoundingEllipsoid {
            centre: DVec3::new(0.3, 0.0, -0.2),
            axes: DMat3::from_rotation_z(0.4) * DMat3::from_rotation_y(0.2),
            semi_axes: DVec3::new(2.5, 1.2, 0.7),
        };
        let w = DVec3::new(0.2, -0.9, 0.4).normalize();
        let grow = 0.05;
        let mut next = rng(11);
        // Whether the line from x towards the Sun (along w, s > 0) comes within `grow` of the
        // ellipsoid, tested on a fine grid of s by the point's distance from the surface's
        // inside (the ellipsoid scaled by 1 + grow / min semi-axis holds that).
        let inside = |x: DVec3, f: f64| (e.axes.transpose() * (x - e.centre) / (e.semi_axes * f)).length() <= 1.0;
        let (mut outside_checked, mut cut) = (0, 0);
        for _ in 0..300 {
            let cam = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize() * (4.0 + 20.0 * next());
            let d = (DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 8.0 - cam).normalize();
            let span = e.shadow_span(cam, d, w, grow);
            if span.is_some() {
                cut += 1;
            }
            for i in 0..300 {
                let s = 40.0 * (i as f64 + 0.5) / 300.0;
                if span.is_some_and(|(lo, hi)| (lo..=hi).contains(&s)) {
                    continue;
                }
                let x = cam + d * s;
                outside_checked += 1;
                // The grown set is held by the scaled ellipsoid; the span must hold every point
                // whose sunward line meets the plain one grown by `grow` (tested with the exact
                // scaled ellipsoid minus a margin, a subset of what the span covers).
                let f = 1.0 + grow / e.semi_axes.min_element();
                let meets = (0..2000).any(|k| inside(x + w * (k as f64 * 0.02), f * (1.0 - 1e-6)));
                assert!(!meets, "s = {s} outside {span:?} but its sunward line meets the ellipsoid");
            }
        }
        assert!(outside_checked > 50_000 && cut > 30, "{outside_checked}, {cut}");
    }
}
