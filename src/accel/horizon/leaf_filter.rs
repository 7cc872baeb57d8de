//! A leaf's triangles against one face, four lanes at a time in f32: the cheap tests of
//! [`Source::triangle_bound`] (below the plane; the boxes' distance; wholly beyond one of the
//! face's edges and held below the floor), each widened by a tolerance far above f32's
//! rounding, so that a lane is dropped only where the f64 test would drop it too. The few the
//! filter keeps go to the f64 bound; the bounds are those of the f64 tests alone.

use glam::{DVec3, Vec4};

use super::source::Source;
use crate::accel::blas::MeshBvh;

/// The corners of the triangle in each tree slot, structure of arrays (`c[corner][axis][slot]`,
/// mesh frame, km, f32 as the tree holds them), padded so that four lanes load from any slot.
pub(super) struct SlotCorners {
    c: [[Vec<f32>; 3]; 3],
    /// Largest |coordinate| of any corner (km): the scale of f32 rounding.
    extent: f32,
}

impl SlotCorners {
    pub(super) fn new(tree: &MeshBvh) -> Self {
        let n = tree.len();
        let c: [[Vec<f32>; 3]; 3] = std::array::from_fn(|k| {
            std::array::from_fn(|a| (0..n as u32).map(|s| tree.slot_triangle(s)[k][a]).chain([0.0; 4]).collect())
        });
        let extent = c.iter().flatten().flatten().fold(0.0f32, |e, x| e.max(x.abs()));
        SlotCorners { c, extent }
    }

    /// The corners of slots first..first + 4 in lanes.
    #[inline(always)]
    fn lanes(&self, first: usize) -> [[Vec4; 3]; 3] {
        std::array::from_fn(|k| std::array::from_fn(|a| Vec4::from_slice(&self.c[k][a][first..first + 4])))
    }
}

/// One face's constants for the filter, in f32.
pub(super) struct LeafFilter {
    n: [Vec4; 3],
    plane: Vec4,
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    /// The face's edges as lines in 3D (direction, reach), as in [`Source`].
    lines: [([Vec4; 3], Vec4); 3],
    /// Allowance for f32 rounding, km: 1e-5 of the largest coordinate, some ten times the
    /// worst error of a dot product of a unit vector with a corner, and of a box gap.
    tol: f32,
}

impl LeafFilter {
    pub(super) fn new(src: &Source, corners: &SlotCorners) -> Self {
        let s3 = |v: DVec3| [0, 1, 2].map(|a| Vec4::splat(v[a] as f32));
        let tol = 1e-5 * corners.extent.max(src.plane.abs() as f32);
        LeafFilter {
            n: s3(src.n),
            plane: Vec4::splat(src.plane as f32),
            lo: [0, 1, 2].map(|a| Vec4::splat(src.lo[a])),
            hi: [0, 1, 2].map(|a| Vec4::splat(src.hi[a])),
            lines: src.edge_lines.map(|(m, reach)| (s3(m), Vec4::splat(reach as f32))),
            tol,
        }
    }

    /// Mask of the `count` (1 to 4) triangles from slot `first` that may be seen above `floor`
    /// (sine of elevation): a lane left out is certainly held at or below it.
    #[inline]
    pub(super) fn may_exceed(&self, corners: &SlotCorners, first: u32, count: u32, floor: f64) -> u32 {
        let c = corners.lanes(first as usize);
        let tol = Vec4::splat(self.tol);
        // Heights above the plane, raised by the tolerance: never below the f64 values.
        let g = c.map(|p| p[0] * self.n[0] + p[1] * self.n[1] + p[2] * self.n[2] - self.plane + tol);
        let top = g[0].max(g[1]).max(g[2]);
        let gap = |a: usize| {
            let (lo, hi) = (c[0][a].min(c[1][a]).min(c[2][a]), c[0][a].max(c[1][a]).max(c[2][a]));
            (self.lo[a] - hi).max(lo - self.hi[a]).max(Vec4::ZERO)
        };
        let d2 = (0..3).map(|a| gap(a) * gap(a)).fold(Vec4::ZERO, |s, x| s + x);
        // The distance, lowered by the tolerance: never above the f64 one.
        let d = (d2.sqrt() - tol).max(Vec4::ZERO);
        // f32 floors rounded down (a part in 10^6 is far beyond one rounding).
        let floor32 = Vec4::splat(floor as f32 * (1.0 - 1e-6));
        let mut held = top.cmple(Vec4::ZERO) | top.cmple(floor32 * d);
        // The edges only while tan(floor) is small, so that its product with the tolerance
        // stays below the tolerance's margin.
        if floor < 0.9 {
            let tan = Vec4::splat((floor / (1.0 - floor * floor).sqrt()) as f32 * (1.0 - 1e-6));
            for (m, reach) in &self.lines {
                let l = c.map(|p| p[0] * m[0] + p[1] * m[1] + p[2] * m[2] - *reach - tol);
                let beyond = l[0].cmpgt(Vec4::ZERO) & l[1].cmpgt(Vec4::ZERO) & l[2].cmpgt(Vec4::ZERO);
                let below = g[0].cmple(tan * l[0]) & g[1].cmple(tan * l[1]) & g[2].cmple(tan * l[2]);
                held |= beyond & below;
            }
        }
        !held.bitmask() & ((1 << count) - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;

    /// Brute force: against every face of a bumpy sphere and at floors from 0 to 0.95, the
    /// filter drops no triangle whose f64 bound (with no floor) exceeds the floor; and it drops
    /// most of them, so that a filter keeping everything would fail too.
    #[test]
    fn the_filter_drops_only_triangles_held_below_the_floor() {
        let mut m = icosphere(1.0, 3);
        for p in &mut m.positions {
            *p *= 1.0 + 0.05 * (7.0 * p.x).sin() * (5.0 * p.y).cos() + 0.03 * (11.0 * p.z).sin();
        }
        let tree = MeshBvh::build(&m);
        let corners = SlotCorners::new(&tree);
        let offset = 4e-6 * f64::from(m.bounding_radius());
        let (mut kept, mut total, mut needed) = (0, 0, 0);
        for face in (0..tree.len() as u32).step_by(7) {
            let v = tree.slot_triangle(face).map(|p| p.as_dvec3());
            let src = Source::new(v, offset).expect("a proper face");
            let filter = LeafFilter::new(&src, &corners);
            for floor in [0.0, 0.05, 0.2, 0.4, 0.7, 0.89, 0.95] {
                for first in (0..tree.len() as u32).step_by(3) {
                    let count = (tree.len() as u32 - first).min(3);
                    let mask = filter.may_exceed(&corners, first, count, floor);
                    for k in 0..count {
                        let t = tree.slot_triangle(first + k).map(|p| p.as_dvec3());
                        let exceeds = src.triangle_bound(t, 0.0) > floor;
                        assert!(!exceeds || mask & (1 << k) != 0, "face {face}, slot {}, floor {floor}", first + k);
                        needed += usize::from(exceeds);
                        kept += (mask >> k) as usize & 1;
                        total += 1;
                    }
                }
            }
        }
        eprintln!("kept {kept} of {total} (bound above the floor: {needed})");
        assert!(needed > 100 && kept < total / 4, "{kept} {total} {needed}");
    }
}
