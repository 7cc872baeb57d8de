//! The families: presets of the `[body]` table, put under the user's own keys by the scenario
//! layers. `rocky` and `comet` are the PoliMi minor-body generator's recipes (counts per body,
//! sizes as fractions of the bounding radius). `bennu`, `ryugu`, `eros` and `67p` are body
//! presets of absolute populations, each value from the literature with its source beside it,
//! or marked as an assumption where none was found: literature values, not yet calibrated
//! against real frames. A body preset also names the body's photometric preset, used when the
//! user's layers set no `photometry` key.

/// Family names, for error messages.
pub const FAMILIES: &[&str] = &["none", "rocky", "comet", "bennu", "ryugu", "eros", "67p"];

/// Bennu's surface area, 0.782 km^2 (Barnouin et al. 2019, Nat. Geosci. 12, 247), divides
/// the counts below. The counts of one body's preset are its own global counts over its area.
const BENNU: &str = r#"
[craters.small]
# N(>10 m): 108 craters >= 10 m measured by OLA (Daly et al. 2020, GRL 47, e2020GL089672) over 0.782 km^2
density_km2 = 138.0
reference_diameter_m = 10.0
# assumed (no published global slope found): the equilibrium slope 2 of small craters; it
# extends the 108 craters >= 10 m to ~1,700 >= 2.5 m, near the ~1,500 of Bierhaus et al. (2022, Nat. Geosci. 15, 440)
slope = 2.0
# craters under 2-3 m are rare, boulders armour the surface (Bierhaus et al. 2022); 250 m: assumed, above the largest
diameter_m = [3.0, 250.0]
# mean d/D 0.10 +- 0.03 of craters >= 10 m (Daly et al. 2020)
depth_ratio = 0.10
[boulders]
distribution = "density"
# N(>20 m): ~25 km^-2, half Ryugu's ~50 km^-2 (Michikami et al. 2019, Icarus 331, 179)
density_km2 = 25.0
reference_size_m = 20.0
# boulders >= 8 m: cumulative slope -2.9 +- 0.3 (DellaGiustina et al. 2019, Nat. Astron. 3, 341)
power_law_slope = 2.9
# assumed: the >= 8 m law extended down to 1 m (seated rocks then cover ~20 % of the ground) and up to 100 m
size_m = [1.0, 100.0]
"#;

/// Ryugu's surface area, ~2.7 km^2 (Michikami et al. 2019), divides the counts below.
const RYUGU: &str = r#"
[craters.small]
# N(>20 m): 77 craters >= 20 m in the global catalogue (Hirata et al. 2020, Icarus 338, 113527) over 2.7 km^2
density_km2 = 28.5
reference_diameter_m = 20.0
# assumed (no published global slope found): the equilibrium slope 2 of small craters
slope = 2.0
# assumed floor (the catalogue is complete from 20 m); Urashima, the largest, is ~290 m (Sugita et al. 2019, Science 364, eaaw0422)
diameter_m = [10.0, 300.0]
# assumed (no published mean found): between Bennu's 0.10 and a fresh bowl's 0.2
depth_ratio = 0.14
[boulders]
distribution = "density"
# N(>5 m): nearly 4,400 boulders >= 5 m over ~2.7 km^2 (Michikami et al. 2019)
density_km2 = 1630.0
reference_size_m = 5.0
# cumulative slope -2.65 +- 0.05 (Michikami et al. 2019)
power_law_slope = 2.65
# assumed floor of 1 m (seated rocks then cover ~20 % of the ground); Otohime Saxum, the largest, ~160 m (Sugita et al. 2019)
size_m = [1.0, 160.0]
"#;

/// Eros's surface area, 1,125 km^2 (Thomas et al. 2001), divides the counts below.
const EROS: &str = r#"
[craters.small]
# N(>200 m): craters 0.1-1 km near empirical saturation (Chapman et al. 2002, Icarus 155, 104), R ~ 0.08 under
# 200 m in Himeros (Berthoud et al. 2001, DPS 33, 59.04): N(>D) = R / (2 D^2) = 1.0 km^-2 at 200 m
density_km2 = 1.0
reference_diameter_m = 200.0
# derived: from 1.0 km^-2 at 200 m to the ~40 km^-2 at 20 m of the small-crater deficit (Chapman et al. 2002, as quoted)
slope = 1.6
# craters under ~10 m are extremely rare (Chapman et al. 2002); 5.3 km, the largest crater (Thomas et al. 2002, Icarus 155, 18)
diameter_m = [20.0, 5300.0]
# assumed (no published mean found): between Bennu's 0.10 and a fresh bowl's 0.2
depth_ratio = 0.13
[boulders]
distribution = "density"
# N(>15 m): 6,760 boulders > 15 m over Eros's 1,125 km^2 (Thomas et al. 2001, Nature 413, 394)
density_km2 = 6.0
reference_size_m = 15.0
# cumulative slope ~ -3.2 (Thomas et al. 2001); -3.25 +- 0.14 remeasured (Michikami & Hagermann 2021, Icarus 357, 114282)
power_law_slope = 3.2
# assumed floor of 1 m (seated rocks then cover ~4 % of the ground); boulders up to ~100 m in Shoemaker Regio (Robinson et al. 2001, Nature 413, 396)
size_m = [1.0, 100.0]
"#;

/// 67P's surface area, 46.9 km^2 (Jorda et al. 2016, Icarus 277, 257), divides the counts below.
const COMET_67P: &str = r#"
# No crater population: 67P's round depressions are collapse pits 100-300 m across, which the
# shape model holds (Vincent et al. 2015, Nature 523, 63), not impact craters.
[boulders]
distribution = "density"
# N(>7 m): 3,546 boulders >= 7 m over the 70 % of the surface lit in August 2014 (Pajola et al. 2015, A&A 583, A37), 0.7 x 46.9 km^2
density_km2 = 108.0
reference_size_m = 7.0
# cumulative slope -3.6 +0.2/-0.3 (Pajola et al. 2015)
power_law_slope = 3.6
# assumed floor of 1 m (seated rocks then cover ~12 % of the ground); Cheops, the largest, ~45 m (Pajola et al. 2015)
size_m = [1.0, 50.0]
"#;

/// The preset of a family as a `[body]` TOML table (None for an unknown name). The scenario
/// layers put it under the user's keys, so any key can be overridden.
pub fn family_table(name: &str) -> Option<toml::Table> {
    let text = match name {
        "none" => "",
        // Bennu-like (PoliMi "rocky"): noise roughness, small and large craters, boulders
        // 300,000 / 800 / 1-8.
        "rocky" => {
            r#"
            subdivision_levels = 2
            [roughness]
            amplitude = 0.006
            wavelength = 0.08
            octaves = 9
            style = "fbm"
            [craters.large]
            count = 40
            diameter = [0.08, 0.35]
            [craters.small]
            count = 1500
            diameter = [0.01, 0.06]
            [boulders]
            small = { count = [300000, 300000] }
            medium = { count = [800, 800] }
            large = { count = [1, 8] }
            "#
        }
        // 67P-like (PoliMi "comet"): ridged multifractal times noise (rough and smooth regions
        // alternate), small craters only, boulders 1,000 / 100 / 0-1.
        "comet" => {
            r#"
            subdivision_levels = 2
            [roughness]
            amplitude = 0.02
            wavelength = 0.12
            octaves = 9
            style = "ridged"
            region_wavelength = 0.4
            [craters.small]
            count = 800
            diameter = [0.008, 0.04]
            [boulders]
            small = { count = [1000, 1000] }
            medium = { count = [100, 100] }
            large = { count = [0, 1] }
            "#
        }
        "bennu" => BENNU,
        "ryugu" => RYUGU,
        "eros" => EROS,
        "67p" => COMET_67P,
        _ => return None,
    };
    Some(toml::from_str(text).expect("family presets are valid TOML"))
}

/// The photometric preset (`photometry.preset`) a family names for its body, if any.
pub fn family_photometry(name: &str) -> Option<&'static str> {
    match name {
        "bennu" => Some("bennu"),
        "ryugu" => Some("ryugu"),
        "eros" => Some("eros"),
        "67p" => Some("67p"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::config::BodyConfig;
    use serde::Deserialize;

    /// That the photometric presets named exist is checked above, in scenario::layers.
    #[test]
    fn every_body_preset_parses_and_passes_its_checks() {
        // The body presets state whole tables (rocky and comet are checked layered, in
        // scenario::layers).
        for name in FAMILIES.iter().filter(|n| family_photometry(n).is_some()) {
            let mut c = BodyConfig::deserialize(family_table(name).unwrap()).unwrap();
            c.family = name.to_string();
            c.check().unwrap();
            assert_eq!(c.boulders.distribution, "density", "{name}");
            assert!(!c.is_plain());
        }
        assert!(family_table("vesta").is_none() && family_photometry("rocky").is_none());
    }
}
