//! The `[body]` table of a scenario: refinement, relief, craters, boulders, and the family
//! presets that fill it. Two ways to state a population: the PoliMi recipe (`rocky`, `comet`),
//! counts per body and sizes as fractions of the bounding radius (the PoliMi generator
//! inscribes every model in a unit sphere, so its settings carry over); and absolute
//! populations (the body presets `bennu`, `ryugu`, `eros`, `67p`, from the literature), a
//! cumulative density N(>D) per km^2 at a reference size, a cumulative slope and a size range
//! in m. The presets themselves are in `families.rs`.

use serde::{Deserialize, Serialize};

use super::families::FAMILIES;

/// Everything the procedural body does. `family` names the preset under the user's keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BodyConfig {
    /// `none` (the model as it is), `rocky` (Bennu-like), `comet` (67P-like), or a body preset
    /// (`bennu`, `ryugu`, `eros`, `67p`).
    pub family: String,
    /// The shape model's resolution, m: the families add relief, craters and boulders only
    /// below it. 0: the median edge of a model file as loaded (before subdivision); a
    /// generated shape has none (no cut).
    pub model_resolution_m: f64,
    /// Models with fewer vertices than this are subdivided `subdivision_levels` times (Loop).
    pub subdivide_below_vertices: usize,
    pub subdivision_levels: u32,
    pub roughness: RoughnessConfig,
    pub craters: CratersConfig,
    pub boulders: BouldersConfig,
    pub refine: RefineConfig,
    pub albedo: AlbedoConfig,
}

/// Procedural albedo variegation ([`super::albedo`]): a log-normal field over the surface and
/// a log-normal spread between boulders, both factors on the photometric law's albedo.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlbedoConfig {
    /// Standard deviation of ln(factor) over the surface (0: uniform).
    pub sigma: f64,
    /// Lag at which the autocorrelation of ln(factor) falls to 1/e, fraction of the bounding
    /// radius.
    pub correlation_length: f64,
    /// Log-log slope of the field's power spectrum (2D, per unit area of wavenumber) at
    /// wavelengths below the correlation length; -2 is scale-invariant.
    pub slope: f64,
    /// Standard deviation of ln(factor) between boulders (0: every boulder at the law's albedo).
    pub boulder_sigma: f64,
}

/// Multi-octave noise displacement along the normal; octaves the mesh cannot carry go into
/// the shading normal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoughnessConfig {
    /// Peak displacement, fraction of the bounding radius (0: off).
    pub amplitude: f64,
    /// Wavelength of the coarsest octave, fraction of the bounding radius.
    pub wavelength: f64,
    pub octaves: u32,
    /// Frequency ratio and amplitude ratio between octaves.
    pub lacunarity: f64,
    pub gain: f64,
    /// `fbm` (rocky) or `ridged` (comet: a ridged multifractal times a low-frequency noise, so
    /// rough and smooth regions alternate).
    pub style: String,
    /// Size of the rough and smooth regions of the `ridged` style, fraction of the radius.
    pub region_wavelength: f64,
}

/// Crater populations at two scales.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CratersConfig {
    pub large: CraterPopulation,
    pub small: CraterPopulation,
}

/// One crater population: a power-law size-frequency distribution between two diameters,
/// either `count` craters within `diameter` (fractions of the radius) or, when `density_km2`
/// is above 0, N(>D) = density_km2 (D / reference_diameter_m)^-slope per km^2 within
/// `diameter_m`, those too small for the camera folded into the photometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CraterPopulation {
    pub count: u32,
    /// Smallest and largest diameter, fractions of the bounding radius.
    pub diameter: [f64; 2],
    /// Cumulative density N(>reference_diameter_m) per km^2; above 0 it replaces `count`.
    pub density_km2: f64,
    /// Diameter at which `density_km2` is stated, m.
    pub reference_diameter_m: f64,
    /// Smallest and largest diameter of the absolute population, m.
    pub diameter_m: [f64; 2],
    /// Cumulative slope b of N(>D) ~ D^-b (about 2 for small bodies).
    pub slope: f64,
    /// Bowl depth below the surrounding surface over diameter (about 0.2 for fresh craters).
    pub depth_ratio: f64,
    /// Rim height over diameter.
    pub rim_ratio: f64,
    /// Relative amplitude of the outline's wobble.
    pub irregularity: f64,
}

/// Boulders in three size classes (the PoliMi counts), one power-law population (a count), or
/// one absolute population (`density`: N(>d) per km^2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BouldersConfig {
    /// `classes`, `power-law` or `density`.
    pub distribution: String,
    /// Procedural rock shapes in the library (each also kept coarse: prototypes/ holds twice as many).
    pub prototypes: u32,
    pub small: BoulderClass,
    pub medium: BoulderClass,
    pub large: BoulderClass,
    /// `power-law`: number of boulders, size range (fractions of the radius) and the
    /// cumulative slope of N(>d) ~ d^-slope; classes then follow from the class size ranges.
    pub power_law_count: u32,
    pub power_law_size: [f64; 2],
    pub power_law_slope: f64,
    /// `density`: N(>reference_size_m) per km^2 (the cumulative slope is `power_law_slope`)
    /// within `size_m`, m; boulders under `min_px` pixels at the trajectory's closest range
    /// are folded into the photometry instead of drawn (2: a boulder is resolved from two
    /// pixels across, Nyquist's rate).
    pub density_km2: f64,
    pub reference_size_m: f64,
    pub size_m: [f64; 2],
    pub min_px: f64,
    /// Share of a boulder's height below the ground, drawn uniformly in this range.
    pub sink: [f64; 2],
    /// Boulders spanning fewer pixels than this at the trajectory's closest range use the
    /// coarse version of their rock (80 faces instead of 320); 0: all at full detail.
    pub coarse_below_px: f64,
}

/// One size class: how many (drawn uniformly in the inclusive range) and how big (longest
/// axis, fractions of the radius; sizes follow a power law of slope 2.5 within the range).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoulderClass {
    pub count: [u32; 2],
    pub size: [f64; 2],
}

/// Local mesh refinement under craters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineConfig {
    /// Craters spanning at least this many pixels at the trajectory's closest range get mesh
    /// fine enough to carry their profile.
    pub crater_min_px: f64,
    /// Mesh edges across a crater's diameter wanted there.
    pub edges_per_diameter: f64,
    /// Upper bound on the refined body's faces.
    pub max_faces: usize,
}

impl Default for BodyConfig {
    fn default() -> Self {
        BodyConfig {
            family: "none".into(),
            model_resolution_m: 0.0,
            subdivide_below_vertices: 10_000,
            subdivision_levels: 0,
            roughness: RoughnessConfig::default(),
            craters: CratersConfig::default(),
            boulders: BouldersConfig::default(),
            refine: RefineConfig::default(),
            albedo: AlbedoConfig::default(),
        }
    }
}

impl Default for AlbedoConfig {
    fn default() -> Self {
        AlbedoConfig { sigma: 0.0, correlation_length: 0.05, slope: -3.0, boulder_sigma: 0.0 }
    }
}

impl Default for RoughnessConfig {
    fn default() -> Self {
        RoughnessConfig {
            amplitude: 0.0,
            wavelength: 0.1,
            octaves: 8,
            lacunarity: 2.0,
            gain: 0.5,
            style: "fbm".into(),
            region_wavelength: 0.4,
        }
    }
}

impl Default for CratersConfig {
    fn default() -> Self {
        CratersConfig {
            large: CraterPopulation { count: 0, diameter: [0.1, 0.4], ..CraterPopulation::default() },
            small: CraterPopulation { count: 0, diameter: [0.01, 0.06], ..CraterPopulation::default() },
        }
    }
}

impl Default for CraterPopulation {
    fn default() -> Self {
        CraterPopulation {
            count: 0,
            diameter: [0.02, 0.1],
            density_km2: 0.0,
            reference_diameter_m: 10.0,
            diameter_m: [1.0, 1000.0],
            slope: 2.0,
            depth_ratio: 0.2,
            rim_ratio: 0.04,
            irregularity: 0.08,
        }
    }
}

impl Default for BouldersConfig {
    fn default() -> Self {
        BouldersConfig {
            distribution: "classes".into(),
            prototypes: 50,
            small: BoulderClass { count: [0, 0], size: [0.0015, 0.004] },
            medium: BoulderClass { count: [0, 0], size: [0.008, 0.015] },
            large: BoulderClass { count: [0, 0], size: [0.03, 0.06] },
            power_law_count: 0,
            power_law_size: [0.0015, 0.06],
            power_law_slope: 2.5,
            density_km2: 0.0,
            reference_size_m: 10.0,
            size_m: [1.0, 100.0],
            min_px: 2.0,
            sink: [0.15, 0.4],
            coarse_below_px: 8.0,
        }
    }
}

impl Default for RefineConfig {
    fn default() -> Self {
        RefineConfig { crater_min_px: 6.0, edges_per_diameter: 8.0, max_faces: 4_000_000 }
    }
}

impl BodyConfig {
    /// Range checks; Err((dotted key, message)).
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: String| Err((format!("body.{k}"), m));
        let metres = |r: [f64; 2]| r[0] > 0.0 && r[0] <= r[1] && r[1] <= 1e6;
        if !FAMILIES.contains(&self.family.as_str()) {
            return bad(
                "family",
                format!("unknown family `{}`; expected one of: {}", self.family, FAMILIES.join(", ")),
            );
        }
        if self.subdivision_levels > 4 {
            return bad(
                "subdivision_levels",
                format!("expected 0 to 4 (each level quadruples the faces), got {}", self.subdivision_levels),
            );
        }
        let frac = |x: f64| x.is_finite() && x >= 0.0;
        if !(frac(self.model_resolution_m) && self.model_resolution_m <= 1e6) {
            return bad(
                "model_resolution_m",
                format!("expected 0 (from the model) or a resolution in m up to 1e6, got {}", self.model_resolution_m),
            );
        }
        let r = &self.roughness;
        if !frac(r.amplitude) || r.amplitude > 0.2 {
            return bad("roughness.amplitude", format!("expected 0 to 0.2 of the radius, got {}", r.amplitude));
        }
        if !(r.wavelength > 0.0 && r.wavelength <= 2.0) {
            return bad("roughness.wavelength", format!("expected (0, 2] of the radius, got {}", r.wavelength));
        }
        if r.octaves == 0 || r.octaves > 16 {
            return bad("roughness.octaves", format!("expected 1 to 16, got {}", r.octaves));
        }
        if !(r.lacunarity > 1.0 && r.lacunarity <= 4.0) {
            return bad("roughness.lacunarity", format!("expected (1, 4], got {}", r.lacunarity));
        }
        if !(r.gain > 0.0 && r.gain < 1.0) {
            return bad("roughness.gain", format!("expected (0, 1), got {}", r.gain));
        }
        if !["fbm", "ridged"].contains(&r.style.as_str()) {
            return bad("roughness.style", format!("expected fbm or ridged, got `{}`", r.style));
        }
        if r.region_wavelength.is_nan() || r.region_wavelength <= 0.0 {
            return bad("roughness.region_wavelength", format!("expected > 0, got {}", r.region_wavelength));
        }
        for (name, p) in [("large", &self.craters.large), ("small", &self.craters.small)] {
            let key = |k: &str| format!("craters.{name}.{k}");
            if !(p.diameter[0] > 0.0 && p.diameter[0] <= p.diameter[1] && p.diameter[1] <= 2.0) {
                return bad(&key("diameter"), format!("expected 0 < min <= max <= 2 radii, got {:?}", p.diameter));
            }
            if !(p.slope > 0.0 && p.slope <= 6.0) {
                return bad(&key("slope"), format!("expected a cumulative slope in (0, 6], got {}", p.slope));
            }
            if !(p.depth_ratio > 0.0 && p.depth_ratio <= 0.5) {
                return bad(&key("depth_ratio"), format!("expected (0, 0.5], got {}", p.depth_ratio));
            }
            if !(frac(p.rim_ratio) && p.rim_ratio <= 0.2) {
                return bad(&key("rim_ratio"), format!("expected 0 to 0.2, got {}", p.rim_ratio));
            }
            if !(frac(p.irregularity) && p.irregularity <= 0.3) {
                return bad(&key("irregularity"), format!("expected 0 to 0.3, got {}", p.irregularity));
            }
            if !(frac(p.density_km2) && p.density_km2 <= 1e9) {
                return bad(&key("density_km2"), format!("expected 0 (off) to 1e9 per km^2, got {}", p.density_km2));
            }
            if p.density_km2 > 0.0 && p.count > 0 {
                return bad(
                    &key("count"),
                    format!(
                        "expected 0 beside density_km2 = {} (an absolute population replaces the count), got {}",
                        p.density_km2, p.count
                    ),
                );
            }
            if !(p.reference_diameter_m > 0.0 && p.reference_diameter_m <= 1e6) {
                return bad(
                    &key("reference_diameter_m"),
                    format!("expected (0, 1e6] m, got {}", p.reference_diameter_m),
                );
            }
            if !metres(p.diameter_m) {
                return bad(&key("diameter_m"), format!("expected 0 < min <= max <= 1e6 m, got {:?}", p.diameter_m));
            }
        }
        let b = &self.boulders;
        if !["classes", "power-law", "density"].contains(&b.distribution.as_str()) {
            return bad(
                "boulders.distribution",
                format!("expected classes, power-law or density, got `{}`", b.distribution),
            );
        }
        if !(frac(b.density_km2) && b.density_km2 <= 1e9) {
            return bad("boulders.density_km2", format!("expected 0 (none) to 1e9 per km^2, got {}", b.density_km2));
        }
        if !(b.reference_size_m > 0.0 && b.reference_size_m <= 1e6) {
            return bad("boulders.reference_size_m", format!("expected (0, 1e6] m, got {}", b.reference_size_m));
        }
        if !metres(b.size_m) {
            return bad("boulders.size_m", format!("expected 0 < min <= max <= 1e6 m, got {:?}", b.size_m));
        }
        if !(frac(b.min_px) && b.min_px <= 1e4) {
            return bad("boulders.min_px", format!("expected 0 (draw all) to 10000 pixels, got {}", b.min_px));
        }
        if b.prototypes == 0 || b.prototypes > 1000 {
            return bad("boulders.prototypes", format!("expected 1 to 1000, got {}", b.prototypes));
        }
        if !(frac(b.coarse_below_px) && b.coarse_below_px <= 1e4) {
            return bad(
                "boulders.coarse_below_px",
                format!("expected 0 (off) to 10000 pixels, got {}", b.coarse_below_px),
            );
        }
        for (name, c) in [("small", &b.small), ("medium", &b.medium), ("large", &b.large)] {
            if c.count[0] > c.count[1] {
                return bad(
                    &format!("boulders.{name}.count"),
                    format!("expected [min, max] with min <= max, got {:?}", c.count),
                );
            }
            if !(c.size[0] > 0.0 && c.size[0] <= c.size[1] && c.size[1] <= 1.0) {
                return bad(
                    &format!("boulders.{name}.size"),
                    format!("expected 0 < min <= max <= 1 radius, got {:?}", c.size),
                );
            }
        }
        if !(b.power_law_size[0] > 0.0 && b.power_law_size[0] <= b.power_law_size[1] && b.power_law_size[1] <= 1.0) {
            return bad(
                "boulders.power_law_size",
                format!("expected 0 < min <= max <= 1 radius, got {:?}", b.power_law_size),
            );
        }
        if !(b.power_law_slope > 0.0 && b.power_law_slope <= 6.0) {
            return bad(
                "boulders.power_law_slope",
                format!("expected a cumulative slope in (0, 6], got {}", b.power_law_slope),
            );
        }
        if !(b.sink[0] >= 0.0 && b.sink[0] <= b.sink[1] && b.sink[1] < 1.0) {
            return bad("boulders.sink", format!("expected 0 <= min <= max < 1 of the height, got {:?}", b.sink));
        }
        let a = &self.albedo;
        if !(a.sigma >= 0.0 && a.sigma <= 2.0) {
            return bad("albedo.sigma", format!("expected 0 (uniform) to 2 (ln of the factor), got {}", a.sigma));
        }
        if !(a.correlation_length > 0.0 && a.correlation_length <= 2.0) {
            return bad(
                "albedo.correlation_length",
                format!("expected (0, 2] of the bounding radius, got {}", a.correlation_length),
            );
        }
        if !(a.slope >= -6.0 && a.slope <= -2.0) {
            return bad(
                "albedo.slope",
                format!("expected a power-spectrum slope in [-6, -2] (-2: scale-invariant), got {}", a.slope),
            );
        }
        if !(a.boulder_sigma >= 0.0 && a.boulder_sigma <= 2.0) {
            return bad(
                "albedo.boulder_sigma",
                format!("expected 0 (alike) to 2 (ln of the factor), got {}", a.boulder_sigma),
            );
        }
        let f = &self.refine;
        if f.crater_min_px.is_nan() || f.crater_min_px <= 0.0 {
            return bad("refine.crater_min_px", format!("expected > 0 px, got {}", f.crater_min_px));
        }
        if !(f.edges_per_diameter >= 2.0 && f.edges_per_diameter <= 64.0) {
            return bad("refine.edges_per_diameter", format!("expected 2 to 64, got {}", f.edges_per_diameter));
        }
        if f.max_faces < 1000 {
            return bad("refine.max_faces", format!("expected at least 1000, got {}", f.max_faces));
        }
        Ok(())
    }

    /// Whether the family adds anything to the model.
    pub fn is_plain(&self) -> bool {
        let b = &self.boulders;
        let boulders = match b.distribution.as_str() {
            "power-law" => b.power_law_count > 0,
            "density" => b.density_km2 > 0.0,
            _ => b.small.count[1] + b.medium.count[1] + b.large.count[1] > 0,
        };
        let craters = |p: &CraterPopulation| p.count > 0 || p.density_km2 > 0.0;
        self.subdivision_levels == 0
            && self.roughness.amplitude == 0.0
            && !craters(&self.craters.large)
            && !craters(&self.craters.small)
            && !boulders
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_name_their_key() {
        let mut c = BodyConfig::default();
        c.craters.small.slope = 9.0;
        assert_eq!(c.check().unwrap_err().0, "body.craters.small.slope");
        let c = BodyConfig { family: "asteroid".into(), ..BodyConfig::default() };
        let (k, m) = c.check().unwrap_err();
        assert!(k == "body.family" && m.contains("rocky"));
        let mut c = BodyConfig::default();
        c.boulders.large.count = [5, 2];
        assert_eq!(c.check().unwrap_err().0, "body.boulders.large.count");
    }
}
