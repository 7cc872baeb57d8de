//! The face rays leave from, prepared for the bounds: far boxes by their height over their
//! distance, a nearby triangle (clipped to its part above the origins' plane) by a line in the
//! plane that separates it from the face.

use glam::{DVec2, DVec3, Vec3A, Vec4};

use crate::accel::wide::ChildBoxes;

/// The triangle rays leave from, prepared for the bounds (body frame, km, f64).
pub(super) struct Source {
    /// Unit outward facet normal.
    pub(super) n: DVec3,
    /// n . o for every origin o (the triangle lifted by half the ray offset).
    pub(super) plane: f64,
    /// In-plane axes and the triangle's corners in them.
    e1: DVec3,
    e2: DVec3,
    corners: [DVec2; 3],
    /// Outward unit normal of each edge in the plane, and the edge's offset along it.
    edge_axes: [(DVec2, f64); 3],
    /// The same lines in 3D: a point p lies l = m . p - reach beyond edge i (slack included).
    pub(super) edge_lines: [(DVec3, f64); 3],
    /// In-plane rounding allowance, km.
    slack: f64,
    /// The origins' box, widened by the slack (f32, for the tree's boxes).
    pub(super) lo: Vec3A,
    pub(super) hi: Vec3A,
    /// The same box in f64 (the triangles' test).
    lo64: DVec3,
    hi64: DVec3,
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
    pub(super) fn new(v: [DVec3; 3], offset: f64) -> Option<Self> {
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
    pub(super) fn keep(&self, b: &ChildBoxes, floor: f32) -> (u32, Vec4) {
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
    pub(super) fn box_bound(&self, lo: DVec3, hi: DVec3) -> f64 {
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
    pub(super) fn triangle_bound(&self, t: [DVec3; 3], floor: f64) -> f64 {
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
}
