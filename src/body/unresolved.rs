//! The detail of absolute populations too small for the camera to resolve (under the floor of
//! `body::population::Absolute`), folded into the photometry: not geometry, but still a
//! roughness that darkens what it shades, as Hapke's (1984) macroscopic roughness.
//!
//! The fold is Hapke's shadowing function S of a mean slope theta_bar, multiplying the law
//! (`photometry::Photometry::Shadowed`): the law describes the ground between the features, S
//! the shadows they cast on it and hide. Hapke's theta_bar belongs to a Gaussian distribution
//! of facet slopes, whose mean square tangent over the mean plane is pi tan^2(theta_bar);
//! independent parts of a surface add their mean square tangents (variances). So:
//!
//! - a boulder field: each seated rock is a surface of its own Hapke slope, tan(theta_rock) =
//!   (2 / pi) x its mean tan(slope) over its footprint (`rocks::ExposedRock`: the library
//!   measured seated as boulders are placed); its mean square tangent pi tan^2(theta_rock)
//!   weighs by the ground the rocks cover, 1 - exp(-c) for a random (Boolean) field of summed
//!   footprint c;
//! - craters: the integral of tan^2 over each crater's profile, `craters::squared_slope_area`
//!   D^2, summed over the population: its second moment, the integral of D^2 n(D) dD over the
//!   folded diameters, per km^2;
//!
//! and tan^2(theta_bar) = (sum of the mean square tangents) / pi. On a sphere of
//! Lommel-Seeliger ground under rocks 2-6 m across covering 28 % of it, seen at 21 m per pixel,
//! the fold (27.7 deg) holds the disk-integrated brightness of the drawn rocks to 10 % from
//! phase 0.5 to 130 deg, where the bare sphere is off by up to 207 % (tests/fold.rs); no
//! constant mean slope does better, the rest is the form of Hapke's function.

use std::f64::consts::PI;

use super::config::BodyConfig;
use super::craters;
use super::population::{Absolute, Bounds, Cumulative};
use super::rocks::ExposedRock;

/// Most boulders an absolute population draws: past it the camera's floor rises (and the
/// boulders under it fold into the photometry).
pub const MAX_DRAWN_BOULDERS: f64 = 3_000_000.0;

/// What the geometry leaves out, as a roughness.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Unresolved {
    /// Mean square tan(slope) over the plane the folded craters and boulders add.
    pub mean_square_tan: f64,
    /// Share of the ground the folded boulders cover (1 - exp(-summed footprint)).
    pub boulder_cover: f64,
}

impl Unresolved {
    /// The folded detail of `cfg`'s absolute populations on a body `bounds`; `rock` is what a
    /// seated rock of size 1 exposes.
    pub fn of(cfg: &BodyConfig, bounds: &Bounds, rock: &ExposedRock) -> Self {
        let mut mean_square_tan = 0.0;
        for pop in [&cfg.craters.large, &cfg.craters.small] {
            if let Some(a) = craters::absolute(pop, bounds, cfg.refine.crater_min_px) {
                let [lo, hi] = a.folded;
                mean_square_tan +=
                    craters::squared_slope_area(pop.depth_ratio, pop.rim_ratio) * a.law.second_moment(lo, hi);
            }
        }
        let mut boulder_cover = 0.0;
        if let Some(a) = boulders_absolute(cfg, bounds).filter(|_| rock.footprint > 0.0) {
            let [lo, hi] = a.folded;
            boulder_cover = -(-rock.footprint * a.law.second_moment(lo, hi)).exp_m1();
            let tan_rock = 2.0 / PI * rock.tan_area / rock.footprint;
            mean_square_tan += boulder_cover * PI * tan_rock * tan_rock;
        }
        Unresolved { mean_square_tan, boulder_cover }
    }

    /// Hapke's mean slope angle of the folded detail, radians (0: nothing folded).
    pub fn theta_bar(&self) -> f32 {
        (self.mean_square_tan / PI).sqrt().atan() as f32
    }
}

/// The absolute boulder population of `cfg` on a body `bounds` (None unless `distribution =
/// "density"`): boulders under `boulders.min_px` pixels at the closest range are folded.
pub fn boulders_absolute(cfg: &BodyConfig, bounds: &Bounds) -> Option<Absolute> {
    let b = &cfg.boulders;
    (b.distribution == "density" && b.density_km2 > 0.0).then(|| {
        let law = Cumulative {
            density_km2: b.density_km2,
            reference_km: b.reference_size_m * 1e-3,
            slope: b.power_law_slope,
        };
        Absolute::new(law, b.size_m.map(|m| m * 1e-3), bounds, b.min_px, MAX_DRAWN_BOULDERS)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::families::family_table;
    use crate::body::scale::ScaleCut;
    use serde::Deserialize;

    #[test]
    fn a_camera_farther_away_folds_more_and_the_fold_grows_with_the_population() {
        let cfg = BodyConfig::deserialize(family_table("bennu").unwrap()).unwrap();
        let rock = ExposedRock { footprint: 0.5, tan_area: 0.6 };
        let at = |pixel_km: f32| {
            let bounds = Bounds {
                radius_km: 0.29,
                area_km2: 0.782,
                cut: Some(ScaleCut { resolution_km: 0.05 }),
                pixel_km: Some(pixel_km),
            };
            Unresolved::of(&cfg, &bounds, &rock)
        };
        let (near, far) = (at(0.0005), at(0.01));
        println!(
            "Bennu preset folded: at 0.5 m/px {near:?}, {:.1} deg; at 10 m/px {far:?}, {:.1} deg",
            near.theta_bar().to_degrees(),
            far.theta_bar().to_degrees()
        );
        assert!(near.mean_square_tan < far.mean_square_tan && far.boulder_cover < 1.0 && far.boulder_cover > 0.1);
        // Nothing folds when every size is drawn.
        let all = Bounds { radius_km: 0.29, area_km2: 0.782, cut: None, pixel_km: None };
        assert_eq!(Unresolved::of(&cfg, &all, &rock).mean_square_tan, 0.0);
        let mut denser = cfg.clone();
        denser.boulders.density_km2 *= 2.0;
        let bounds = Bounds { radius_km: 0.29, area_km2: 0.782, cut: None, pixel_km: Some(0.01) };
        assert!(
            Unresolved::of(&denser, &bounds, &rock).mean_square_tan
                > Unresolved::of(&cfg, &bounds, &rock).mean_square_tan
        );
    }
}
