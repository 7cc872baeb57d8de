//! Surface roughness: multi-octave noise displaced along the normal. The octaves the mesh can
//! carry (wavelength at least four edges) move its vertices; the finer ones tilt the shading
//! normal at every ray hit (a bump map evaluated exactly, not a texture), and the normals
//! truth is that same shading normal, so the image and the truth agree.
//!
//! On a shape model the octaves fade out at the model's resolution (`body::scale`): the relief
//! adds only what the model cannot hold, and the model's own surface stays where it is.
//!
//! `fbm` (rocky): fractional Brownian motion of gradient noise. `ridged` (comet): a ridged
//! multifractal times a low-frequency mask, as the PoliMi comet family multiplies a musgrave
//! texture by noise, so rough terrain and smooth terrain alternate.

use glam::{Vec3, Vec3A};

use super::config::RoughnessConfig;
use super::noise::{Fbm, RidgedMultifractal};
use super::scale::ScaleCut;
use crate::hash::{Rng, mix64};

/// Mean of the ridged multifractal with the settings below (measured: 0.353), taken off so
/// the relief has no net lift.
const RIDGED_MEAN: f32 = 0.353;

#[derive(Clone, Debug)]
enum Field {
    Fbm(Fbm),
    Ridged { ridged: RidgedMultifractal, mask: Fbm },
}

/// The roughness of one body, body frame, km.
#[derive(Clone, Debug)]
pub struct Relief {
    field: Field,
    /// Displacement per unit of the normalised field, km.
    amplitude_km: f32,
    /// Mean of the ridged field as tapered (RIDGED_MEAN without a cut), taken off.
    ridged_mean: f32,
    /// Octaves 0..split are geometry, split..octaves the shading normal.
    pub split: u32,
    pub octaves: u32,
}

/// Smoothstep mask in [0, 1] of the low-frequency noise and its gradient.
#[inline]
fn mask(m: &Fbm, p: Vec3A) -> (f32, Vec3A) {
    let (v, g) = m.eval(p, 0..m.octaves());
    let b = m.bound(0..m.octaves());
    // Rough where the mask noise is above ~0, smooth where below: half the surface each.
    let (lo, hi) = (-0.15 * b, 0.25 * b);
    let x = ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
    let s = x * x * (3.0 - 2.0 * x);
    let ds = if x > 0.0 && x < 1.0 { 6.0 * x * (1.0 - x) / (hi - lo) } else { 0.0 };
    (s, g * ds)
}

impl Relief {
    /// None when the amplitude is zero. `radius_km` scales the fractions of the config;
    /// `mesh_edge_km` (the typical edge length) decides which octaves are geometry;
    /// octaves finer than `finest_km` (half a pixel at the closest approach: they average out
    /// within a pixel) are left out of the bump; `cut` (a shape model's resolution) fades out
    /// the octaves the model already holds.
    pub fn new(
        cfg: &RoughnessConfig,
        radius_km: f32,
        mesh_edge_km: f32,
        finest_km: f32,
        seed: u64,
        cut: Option<ScaleCut>,
    ) -> Option<Self> {
        if cfg.amplitude <= 0.0 {
            return None;
        }
        let freq = 1.0 / (cfg.wavelength as f32 * radius_km);
        let (lac, gain) = (cfg.lacunarity as f32, cfg.gain as f32);
        let taper = |wavelength_km: f32| cut.map_or(1.0, |c| c.weight(wavelength_km));
        let field = match cfg.style.as_str() {
            "ridged" => Field::Ridged {
                // H 1 (Musgrave's), offset 0.9 and gain 1.5: ridged plains and rough ridges then
                // alternate strongly (local-variance contrast ~55, against ~2 for offset 1, gain 2).
                ridged: RidgedMultifractal::tapered(mix64(seed ^ 1), freq, cfg.octaves, lac, 1.0, 0.9, 1.5, taper),
                mask: Fbm::new(mix64(seed ^ 2), 1.0 / (cfg.region_wavelength as f32 * radius_km), 2, 2.0, 0.5),
            },
            _ => Field::Fbm(Fbm::tapered(mix64(seed ^ 3), freq, cfg.octaves, lac, gain, taper)),
        };
        // The amplitude stays normalised to all octaves, untapered: leaving octaves out (fine
        // ones under a pixel, coarse ones the model holds) does not rescale the others.
        let (split, kept, norm) = match &field {
            Field::Fbm(f) => (
                f.octaves_coarser_than(4.0 * mesh_edge_km),
                f.octaves_coarser_than(finest_km),
                (0..cfg.octaves).map(|k| gain.powi(k as i32)).sum::<f32>(),
            ),
            Field::Ridged { ridged, .. } => (
                ridged.octaves_coarser_than(4.0 * mesh_edge_km),
                ridged.octaves_coarser_than(finest_km),
                1.0 - RIDGED_MEAN,
            ),
        };
        let ridged_mean = match (&field, cut) {
            (Field::Ridged { ridged, .. }, Some(_)) => sampled_mean(ridged, freq),
            _ => RIDGED_MEAN,
        };
        let octaves = kept.max(split).min(cfg.octaves);
        Some(Relief {
            field,
            amplitude_km: cfg.amplitude as f32 * radius_km / norm,
            ridged_mean,
            split: split.min(octaves),
            octaves,
        })
    }

    /// Height (km along the normal) and gradient of the octaves in `range`.
    #[inline]
    fn eval(&self, p: Vec3A, range: std::ops::Range<u32>, with_mean: bool) -> (f32, Vec3A) {
        match &self.field {
            Field::Fbm(f) => {
                let (v, g) = f.eval(p, range);
                (self.amplitude_km * v, g * self.amplitude_km)
            }
            Field::Ridged { ridged, mask: m } => {
                let (r, dr) = ridged.eval(p, range);
                let r = if with_mean { r - self.ridged_mean } else { r };
                let (s, ds) = mask(m, p);
                (self.amplitude_km * r * s, (dr * s + ds * r) * self.amplitude_km)
            }
        }
    }

    /// Displacement of the geometry octaves at `p` (body frame), km along the normal.
    pub fn geometry_height(&self, p: Vec3) -> f32 {
        self.eval(p.into(), 0..self.split, true).0
    }

    /// The displacement of all octaves (what geometry plus bump add up to), km.
    pub fn full_height(&self, p: Vec3) -> f32 {
        self.eval(p.into(), 0..self.octaves, true).0
    }

    /// Whether any octave is left for the shading normal.
    pub fn has_bump(&self) -> bool {
        self.split < self.octaves
    }

    /// The shading normal `n` (unit) tilted by the bump octaves' slope at `p`: a surface
    /// lifted by h along n has normal n - grad_t h.
    #[inline]
    pub fn bump(&self, p: Vec3, n: Vec3) -> Vec3 {
        let (_, g) = self.eval(p.into(), self.split..self.octaves, false);
        let g = Vec3::from(g);
        (n - (g - n * g.dot(n))).normalize_or(n)
    }
}

/// Mean of a (tapered) ridged field over 20,000 fixed points spread over 16 coarsest
/// wavelengths: without the coarse octaves a taper removes, its mean is not RIDGED_MEAN.
fn sampled_mean(ridged: &RidgedMultifractal, frequency: f32) -> f32 {
    let mut rng = Rng::new(0x51DE_6E0F);
    let half = 8.0 / frequency as f64;
    let n = 20_000;
    let sum: f64 = (0..n)
        .map(|_| {
            let p =
                Vec3A::new(rng.range(-half, half) as f32, rng.range(-half, half) as f32, rng.range(-half, half) as f32);
            f64::from(ridged.eval(p, 0..ridged.octaves()).0)
        })
        .sum();
    (sum / n as f64) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(style: &str) -> RoughnessConfig {
        RoughnessConfig {
            amplitude: 0.01,
            wavelength: 0.1,
            octaves: 8,
            style: style.into(),
            ..RoughnessConfig::default()
        }
    }

    #[test]
    fn geometry_and_bump_split_the_octaves_at_four_edges() {
        let r = Relief::new(&cfg("fbm"), 1.0, 0.004, 0.0, 9, None).unwrap();
        // Octave wavelengths 0.1, 0.05, 0.025, 0.0125 km: three are at least four edges (0.016).
        assert_eq!(r.split, 3);
        assert!(r.has_bump());
        // Octaves finer than the cut are left out: wavelengths below 0.01 km here.
        assert_eq!(Relief::new(&cfg("fbm"), 1.0, 0.004, 0.01, 9, None).unwrap().octaves, 4);
        assert!(Relief::new(&RoughnessConfig { amplitude: 0.0, ..cfg("fbm") }, 1.0, 0.01, 0.0, 1, None).is_none());
        // Heights stay within the amplitude.
        for k in 0..2000 {
            let p = Vec3::new((k as f32 * 0.37).sin(), (k as f32 * 0.11).cos(), k as f32 * 1e-3);
            assert!(r.full_height(p).abs() <= 0.0100001);
        }
    }

    #[test]
    fn the_bump_normal_tilts_along_the_slope_of_the_fine_octaves() {
        for style in ["fbm", "ridged"] {
            let r = Relief::new(&cfg(style), 1.0, 0.004, 0.0, 2, None).unwrap();
            let n = Vec3::Z;
            let mut tilted = 0;
            for k in 0..500 {
                let p = Vec3::new(k as f32 * 0.013, (k as f32 * 0.7).sin() * 0.2, 1.0);
                let b = r.bump(p, n);
                assert!((b.length() - 1.0).abs() < 1e-5);
                // Finite difference of the bump height in x predicts the tilt's x component
                // (away from the ridged field's creases, where one-sided slopes disagree).
                let e = 2e-5;
                let h = |q: Vec3| r.eval(q.into(), r.split..r.octaves, false).0;
                let (fwd, back) = ((h(p + Vec3::X * e) - h(p)) / e, (h(p) - h(p - Vec3::X * e)) / e);
                let dx = 0.5 * (fwd + back);
                if dx.abs() > 0.05 && (fwd - back).abs() < 0.1 * dx.abs() {
                    tilted += 1;
                    assert!((b.x / b.z + dx).abs() < 0.05 * dx.abs() + 0.01, "{style}: {} vs {}", b.x / b.z, -dx);
                }
            }
            assert!(tilted > 20, "{style}: {tilted}");
        }
    }

    #[test]
    fn ridged_relief_alternates_rough_and_smooth_regions() {
        let r = Relief::new(&cfg("ridged"), 1.0, 0.002, 0.0, 4, None).unwrap();
        // Local roughness (spread of heights in small patches) over the unit sphere.
        let mut spreads: Vec<f32> = (0..400)
            .map(|k| {
                let z = 1.0 - 2.0 * (k as f32 + 0.5) / 400.0;
                let phi = k as f32 * 2.399_963;
                let c = Vec3::new((1.0 - z * z).sqrt() * phi.cos(), (1.0 - z * z).sqrt() * phi.sin(), z);
                let hs: Vec<f32> = (0..16).map(|j| r.full_height(c + Vec3::new(j as f32 * 0.003, 0.0, 0.0))).collect();
                let m = hs.iter().sum::<f32>() / 16.0;
                hs.iter().map(|h| (h - m).abs()).sum::<f32>()
            })
            .collect();
        spreads.sort_by(f32::total_cmp);
        assert!(spreads[40] < 0.1 * spreads[360], "p10 {} p90 {}", spreads[40], spreads[360]);
    }
}
