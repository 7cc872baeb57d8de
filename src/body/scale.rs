//! Scale separation: a family adds detail only below the shape model's own resolution, so the
//! model's large-scale surface stays where the model puts it. The resolution is
//! `body.model_resolution_m`, or (0) the median edge of a model file as loaded, before any
//! subdivision (which adds faces, not information); a generated shape is exact and has none.
//! Around the cut, detail fades out smoothly over one octave: an octave of the relief, a
//! crater or a boulder of size L keeps the weight [`ScaleCut::weight`], 1 up to half the cut
//! and 0 from the cut on (a smoothstep in log2 L between), so moving the cut never switches a
//! whole octave on or off at once and the relief's spectrum has no step to ring. Lengths in km.

use crate::geometry::mesh::Mesh;
use crate::hash::{mix64, unit_f64};

/// The cut at the model's resolution, km.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleCut {
    pub resolution_km: f32,
}

impl ScaleCut {
    /// Weight of detail of size (or wavelength) `len_km`: 1 at or under half the resolution, 0
    /// at or over it, a smoothstep in log2(len) between.
    pub fn weight(&self, len_km: f32) -> f32 {
        let x = (self.resolution_km / len_km).log2().clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    }

    /// Whether a feature of size `len_km` drawn as the `index`th of stream `seed` is kept: with
    /// probability [`Self::weight`], so a population thins out smoothly across the cut.
    pub fn keeps(&self, len_km: f32, seed: u64, index: u64) -> bool {
        let w = self.weight(len_km);
        w >= 1.0 || (w > 0.0 && unit_f64(mix64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15))) < f64::from(w))
    }
}

/// Median edge length of a mesh, km: every triangle side once per triangle (an interior edge
/// twice, which leaves the median as it is).
pub fn median_edge_km(mesh: &Mesh) -> f32 {
    let mut lengths: Vec<f32> = mesh
        .triangles
        .iter()
        .flat_map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            [a.distance(b), b.distance(c), c.distance(a)]
        })
        .collect();
    if lengths.is_empty() {
        return 0.0;
    }
    let mid = lengths.len() / 2;
    *lengths.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// Surface area of a mesh, km^2.
pub fn area_km2(mesh: &Mesh) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize].as_dvec3());
            0.5 * (b - a).cross(c - a).length()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes;

    #[test]
    fn the_weight_falls_smoothly_from_half_the_resolution_to_it() {
        let cut = ScaleCut { resolution_km: 0.04 };
        assert_eq!(cut.weight(0.01), 1.0);
        assert_eq!(cut.weight(0.02), 1.0);
        assert_eq!(cut.weight(0.04), 0.0);
        assert_eq!(cut.weight(0.5), 0.0);
        assert!((cut.weight(0.04 / 2f32.sqrt()) - 0.5).abs() < 1e-6);
        let mut last = 1.0;
        for k in 0..100 {
            let w = cut.weight(0.02 * 2f32.powf(k as f32 / 99.0));
            assert!(w <= last + 1e-6);
            last = w;
        }
        // Thinning keeps about the weight's share.
        let kept = (0..10_000).filter(|&i| cut.keeps(0.04 / 2f32.sqrt(), 5, i)).count();
        assert!((kept as f64 / 1e4 - 0.5).abs() < 0.02, "{kept}");
        let sphere = shapes::icosphere(1.0, 4);
        let e = median_edge_km(&sphere);
        assert!(e > 0.05 && e < 0.08, "{e}");
        assert!((area_km2(&sphere) / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.01);
    }
}
