//! Keys that would do nothing: a value a user sets under a setting that never reads it is an
//! input error naming the key, the layer that set it and the setting that would use it (a dark
//! frame with `sensor.bias_dn = 100` under the `ideal` detector comes out at 0 DN, silently,
//! otherwise).
//!
//! A key counts as set when a user layer (the scenario file, an option, `--set`) gives it a
//! value other than the one the layers beneath give it (built-in defaults, presets, the
//! built-in default body). So a preset may fill keys its user then switches off (the
//! `rosetta-navcam` preset's `optics.psf_sigma_px` under `optics.psf = "kernel"`), a file may
//! spell out every default (the README's reference, a manifest's `scenario` block), and only
//! a change the user made and the run would ignore is refused.
//!
//! Keys under an off switch (`stars.enabled`, `motion.enabled`, `coma.enabled`,
//! `optics.glare_strength = 0`, `body.albedo.sigma = 0`, `sensor.noise`) are refused only while
//! the switch is off by default: a user who set a star, motion or coma key but left the switch
//! alone has most likely forgotten it, while one who turned the switch off themselves is
//! comparing with and without (the keys stay, for the next run). The detector model is no such switch: its keys are refused under `ideal` whoever
//! chose it. Not refused either: the other `[body]` keys (each family reads them all) and keys
//! inert only at a particular value (a halo shape with `halo_fraction = 0`).

use toml::{Table, Value};

use super::{Resolved, Scenario};
use crate::error::Result;

/// Keys only the `ccd` and `cmos` detectors read.
const CAMERA_MODEL_KEYS: &[&str] = &[
    "aperture_mm",
    "f_number",
    "transmission",
    "quantum_efficiency",
    "wavelength_nm",
    "gain_e_per_dn",
    "read_noise_e",
    "bias_dn",
    "dark_current_e_per_s",
    "full_well_e",
    "prnu",
    "dsnu_e_per_s",
    "hot_pixel_fraction",
    "hot_pixel_e_per_s",
    "dead_pixel_fraction",
    "camera_seed",
];

/// The trajectory generators' keys and which generators read them.
const GENERATOR_KEYS: &[(&str, &[&str])] = &[
    ("frames", &["orbit", "flyby", "approach"]),
    ("phase_deg", &["orbit", "flyby", "approach"]),
    ("sun_distance_au", &["orbit", "flyby", "approach"]),
    ("radius_km", &["orbit"]),
    ("radius_bounding_radii", &["orbit"]),
    ("inclination_deg", &["orbit"]),
    ("step_s", &["orbit"]),
    ("closest_approach_km", &["flyby"]),
    ("duration_s", &["flyby"]),
    ("speed_km_s", &["flyby", "approach"]),
    ("from_km", &["approach"]),
    ("to_km", &["approach"]),
    ("spacing", &["approach"]),
];

/// The generated shapes' keys and which shapes read them.
const SHAPE_KEYS: &[(&str, &[&str])] = &[
    ("shape", &["potato", "sphere", "ellipsoid", "square"]),
    ("radius_km", &["potato", "sphere", "square"]),
    ("radii_km", &["ellipsoid"]),
    ("elongation", &["potato"]),
    ("lumpiness", &["potato"]),
    ("subdivisions", &["potato", "sphere", "ellipsoid"]),
];

/// The model file's albedo keys (read from the file, so inert for a generated shape).
const MODEL_ALBEDO_KEYS: &[&str] = &["vertex_albedo", "albedo_texture"];

/// The photometric keys and which laws read them.
const LAW_KEYS: &[(&str, &[&str])] = &[
    ("albedo", &["lambert", "lommel-seeliger", "mcewen"]),
    ("phase_b", &["lommel-seeliger", "mcewen"]),
    ("phase_c", &["lommel-seeliger", "mcewen"]),
    ("phase_d", &["lommel-seeliger", "mcewen"]),
    ("w", &["hapke"]),
    ("hg_b", &["hapke"]),
    ("hg_c", &["hapke"]),
    ("b0_sh", &["hapke"]),
    ("h_sh", &["hapke"]),
    ("b0_cb", &["hapke"]),
    ("h_cb", &["hapke"]),
    ("theta_bar_deg", &["hapke"]),
    ("porosity_k", &["hapke"]),
];

/// `a`, `a or b`, `a, b or c`, each quoted.
fn either(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    match q.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => q.join(""),
    }
}

/// A key the scenario does not read: the key, why and what would read it, the settings that
/// make it inert (`deciders`), and whether the first of them is an on/off switch.
pub struct Inert {
    pub key: String,
    pub why: String,
    pub deciders: &'static [&'static str],
    pub switch: bool,
}

/// The list being made.
struct List(Vec<Inert>);

impl List {
    fn add(&mut self, key: String, deciders: &'static [&'static str], why: String) {
        self.0.push(Inert { key, why, deciders, switch: false });
    }

    /// A key under an on/off switch, `deciders[0]`.
    fn switch(&mut self, key: String, deciders: &'static [&'static str], why: String) {
        self.0.push(Inert { key, why, deciders, switch: true });
    }
}

/// Every key the scenario `s` does not read.
pub fn inert_keys(s: &Scenario) -> Vec<Inert> {
    let mut out = List(Vec::new());

    let sensor = &s.sensor;
    if sensor.model == "ideal" {
        for k in CAMERA_MODEL_KEYS {
            out.add(
                format!("sensor.{k}"),
                &["sensor.model"],
                "has no effect with sensor.model = \"ideal\" (the linear full-scale mapping); it is used by sensor.model = \"ccd\" or \"cmos\"".into(),
            );
        }
        if !s.motion.enabled {
            out.add(
                "sensor.exposure_s".into(),
                &["sensor.model", "motion.enabled"],
                "has no effect with sensor.model = \"ideal\" (exposure.full_scale_radiance sets its scale); it is used by sensor.model = \"ccd\" or \"cmos\", or as the exposure's length with motion.enabled = true".into(),
            );
        }
    } else if s.exposure.mode == "auto" {
        out.add(
            "sensor.exposure_s".into(),
            &["exposure.mode", "sensor.model"],
            "has no effect with exposure.mode = \"auto\" (auto exposure chooses the exposure time); it is used with exposure.mode = \"fixed\"".into(),
        );
    }
    let e = &s.exposure;
    if e.mode == "auto" {
        out.add(
            "exposure.full_scale_radiance".into(),
            &["exposure.mode"],
            "has no effect with exposure.mode = \"auto\"; it is used with exposure.mode = \"fixed\" and sensor.model = \"ideal\"".into(),
        );
    } else {
        if sensor.model != "ideal" {
            out.add(
                "exposure.full_scale_radiance".into(),
                &["sensor.model", "exposure.mode"],
                format!("has no effect with sensor.model = \"{}\" (its scale follows from sensor.exposure_s); it is used with sensor.model = \"ideal\"", sensor.model),
            );
        }
        for k in ["fill", "preview_frames", "preview_size", "preview_spp"] {
            out.add(
                format!("exposure.{k}"),
                &["exposure.mode"],
                "has no effect with exposure.mode = \"fixed\"; it is used by exposure.mode = \"auto\"".into(),
            );
        }
    }

    let o = &s.optics;
    if o.psf != "core-halo" {
        for k in ["halo_profile", "halo_sigma_px", "halo_fraction"] {
            out.add(
                format!("optics.{k}"),
                &["optics.psf"],
                format!("has no effect with optics.psf = \"{}\"; it is used by optics.psf = \"core-halo\"", o.psf),
            );
        }
    }
    if o.psf != "core-halo" || o.halo_profile != "power-law" {
        for k in ["halo_index", "halo_radius_px"] {
            out.add(
                format!("optics.{k}"),
                &["optics.psf", "optics.halo_profile"],
                "is used only by the power-law halo (optics.psf = \"core-halo\" with optics.halo_profile = \"power-law\")".into(),
            );
        }
    }
    if o.psf != "kernel" {
        out.add(
            "optics.kernel".into(),
            &["optics.psf"],
            format!("has no effect with optics.psf = \"{}\"; it is used by optics.psf = \"kernel\"", o.psf),
        );
    } else {
        out.add(
            "optics.psf_sigma_px".into(),
            &["optics.psf"],
            "has no effect with optics.psf = \"kernel\"; it is used by optics.psf = \"gaussian\" or \"core-halo\""
                .into(),
        );
    }
    if o.glare_strength == 0.0 {
        for k in ["glare_threshold", "glare_radius_px"] {
            out.switch(
                format!("optics.{k}"),
                &["optics.glare_strength"],
                "has no effect while optics.glare_strength = 0 (no glare); it is used when glare_strength > 0".into(),
            );
        }
    }
    if o.vignetting != "poly" {
        out.add(
            "optics.vignetting_poly".into(),
            &["optics.vignetting"],
            format!(
                "has no effect with optics.vignetting = \"{}\"; it is used by optics.vignetting = \"poly\"",
                o.vignetting
            ),
        );
    }

    let st = &s.stars;
    let noise_keys = ["noise_cell_deg", "noise_density", "noise_radiance"];
    if !st.enabled {
        for k in ["sky", "magnitude_limit"].iter().chain(&noise_keys) {
            out.switch(format!("stars.{k}"), &["stars.enabled"], "has no effect while stars.enabled = false".into());
        }
    } else if st.sky == "catalog" {
        for k in noise_keys {
            out.add(
                format!("stars.{k}"),
                &["stars.sky"],
                "has no effect with stars.sky = \"catalog\"; it is used by stars.sky = \"noise\"".into(),
            );
        }
    } else {
        out.add(
            "stars.magnitude_limit".into(),
            &["stars.sky"],
            "has no effect with stars.sky = \"noise\"; it is used by stars.sky = \"catalog\"".into(),
        );
    }
    let co = &s.coma;
    if !co.enabled {
        for k in [
            "afrho_m",
            "phase_function",
            "g",
            "single_scattering_albedo",
            "speed_m_s",
            "spin_deg_per_day",
            "night_activity",
            "jets",
            "comet_shine",
        ] {
            out.switch(format!("coma.{k}"), &["coma.enabled"], "has no effect while coma.enabled = false".into());
        }
    } else if co.phase_function != "hg" {
        out.add(
            "coma.g".into(),
            &["coma.phase_function"],
            format!(
                "has no effect with coma.phase_function = \"{}\"; it is used by coma.phase_function = \"hg\"",
                co.phase_function
            ),
        );
    }
    if co.enabled && co.jets.is_empty() {
        for k in ["speed_m_s", "spin_deg_per_day", "night_activity"] {
            out.add(format!("coma.{k}"), &["coma.jets"], "has no effect without coma.jets (it sets the jets)".into());
        }
    }
    if !s.motion.enabled {
        for k in ["slices", "interpolation"] {
            out.switch(format!("motion.{k}"), &["motion.enabled"], "has no effect while motion.enabled = false".into());
        }
    }

    let c = &s.camera;
    if c.focal_px.is_some() {
        out.add(
            "camera.fov_deg".into(),
            &["camera.focal_px"],
            "has no effect while camera.focal_px is set (it gives the focal lengths in pixels)".into(),
        );
    } else if c.focal_length_mm > 0.0 && c.pixel_pitch_um > 0.0 {
        out.add(
            "camera.fov_deg".into(),
            &["camera.focal_length_mm", "camera.pixel_pitch_um"],
            "has no effect while camera.focal_length_mm and camera.pixel_pitch_um are set (they give the focal length); set both to 0 to use a field of view".into(),
        );
    }
    let m = &s.model;
    for (k, shapes) in SHAPE_KEYS {
        if !m.file.is_empty() {
            out.add(
                format!("model.{k}"),
                &["model.file"],
                "has no effect while model.file is set (it shapes a generated body)".into(),
            );
        } else if !shapes.contains(&m.shape.as_str()) {
            out.add(
                format!("model.{k}"),
                &["model.shape"],
                format!(
                    "has no effect with model.shape = \"{}\"; it is used by model.shape = {}",
                    m.shape,
                    either(shapes)
                ),
            );
        }
    }
    if m.file.is_empty() {
        for k in MODEL_ALBEDO_KEYS {
            out.add(
                format!("model.{k}"),
                &["model.file"],
                "has no effect without model.file (it reads the albedo a model file carries)".into(),
            );
        }
    }
    if s.body.albedo.sigma == 0.0 {
        for k in ["correlation_length", "slope"] {
            out.switch(
                format!("body.albedo.{k}"),
                &["body.albedo.sigma"],
                "has no effect while body.albedo.sigma = 0 (uniform albedo); it shapes the field when sigma > 0".into(),
            );
        }
    }
    let t = &s.trajectory;
    for (k, kinds) in GENERATOR_KEYS.iter().copied().chain([("kind", &["orbit", "flyby", "approach"][..])]) {
        if !t.file.is_empty() {
            out.add(
                format!("trajectory.{k}"),
                &["trajectory.file"],
                "has no effect while trajectory.file is set (it shapes a generated trajectory)".into(),
            );
        } else if !kinds.contains(&t.kind.as_str()) {
            out.add(
                format!("trajectory.{k}"),
                &["trajectory.kind"],
                format!(
                    "has no effect with trajectory.kind = \"{}\"; it is used by trajectory.kind = {}",
                    t.kind,
                    either(kinds)
                ),
            );
        }
    }
    if t.file.is_empty() && t.kind == "orbit" && t.radius_km > 0.0 {
        out.add(
            "trajectory.radius_bounding_radii".into(),
            &["trajectory.radius_km"],
            "has no effect while trajectory.radius_km > 0 (it sizes the orbit when radius_km is 0)".into(),
        );
    }
    let p = &s.photometry;
    for (k, laws) in LAW_KEYS {
        if !laws.contains(&p.law.as_str()) {
            out.add(
                format!("photometry.{k}"),
                &["photometry.law"],
                format!(
                    "has no effect with photometry.law = \"{}\"; it is used by photometry.law = {}",
                    p.law,
                    either(laws)
                ),
            );
        }
    }
    out.0
}

/// The value at a dotted key of a table, if any.
fn value_at<'a>(t: &'a Table, key: &str) -> Option<&'a Value> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Refuses the first key a user layer changed (from what the layers beneath give: `base`)
/// that the resolved scenario does not read, unless a later user layer made it inert (an
/// override of the whole setting: `--trajectory` over a file's generated orbit, `--set
/// sensor.model=ideal` over a file's CCD) or the user turned its switch off themselves.
pub fn check(resolved: &Resolved, base: &Scenario) -> Result<()> {
    let inert = inert_keys(&resolved.scenario);
    if inert.is_empty() {
        return Ok(());
    }
    let now = Table::try_from(&resolved.scenario).expect("a scenario serialises");
    let under = Table::try_from(base).expect("a scenario serialises");
    // Position of the user layer that set a key last (None: a preset, the default body or
    // the built-in defaults).
    let layer_of = |key: &str| {
        let label = resolved.provenance.get(key)?;
        resolved.user_layers.iter().position(|l| l == label)
    };
    for Inert { key, why, deciders, switch } in inert {
        if value_at(&now, &key) == value_at(&under, &key) {
            continue;
        }
        let Some(set_at) = layer_of(&key) else { continue };
        if switch && layer_of(deciders[0]).is_some() {
            continue;
        }
        if deciders.iter().any(|d| layer_of(d).is_some_and(|at| at > set_at)) {
            continue;
        }
        let shown = value_at(&now, &key).map(|v| v.to_string()).unwrap_or_default();
        return Err(resolved.bad(&key, format!("{key} = {shown} {why}")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::layers::{Override, resolve};

    fn sets(args: &[&str]) -> std::result::Result<Resolved, String> {
        let o: Vec<Override> = args.iter().map(|a| Override::parse_set(a).unwrap()).collect();
        resolve(None, &o).map_err(|e| {
            assert_eq!(e.exit_code(), 2, "{e}");
            e.to_string()
        })
    }

    #[test]
    fn a_key_the_run_would_ignore_is_refused_naming_it_and_what_uses_it() {
        let m = sets(&["sensor.bias_dn=100"]).unwrap_err();
        assert!(
            m.contains("--set sensor.bias_dn=100") && m.contains("sensor.model = \"ideal\"") && m.contains("\"ccd\""),
            "{m}"
        );
        // Under a camera model it is read.
        assert!(sets(&["sensor.model=ccd", "sensor.bit_depth=12", "sensor.bias_dn=100"]).is_ok());
        for (args, needles) in [
            (&["sensor.read_noise_e=5"][..], &["sensor.read_noise_e", "\"ideal\""][..]),
            (&["sensor.exposure_s=2"], &["sensor.exposure_s", "motion.enabled"]),
            (
                &["sensor.model=ccd", "sensor.bit_depth=12", "sensor.exposure_s=2"],
                &["exposure.mode = \"auto\"", "\"fixed\""],
            ),
            (&["exposure.full_scale_radiance=5"], &["exposure.full_scale_radiance", "\"fixed\""]),
            (
                &["exposure.mode=fixed", "exposure.full_scale_radiance=5", "exposure.fill=0.5"],
                &["exposure.fill", "\"auto\""],
            ),
            (&["optics.halo_fraction=0.1"], &["optics.halo_fraction", "\"core-halo\""]),
            (&["optics.psf=core-halo", "optics.halo_index=2"], &["optics.halo_index", "\"power-law\""]),
            (&["optics.glare_threshold=0.5"], &["optics.glare_threshold", "glare_strength"]),
            (&["optics.vignetting_poly=[0.1, 0]"], &["optics.vignetting_poly", "\"poly\""]),
            (&["stars.magnitude_limit=5"], &["stars.magnitude_limit", "stars.enabled = false"]),
            (&["stars.enabled=true", "stars.noise_density=0.1"], &["stars.noise_density", "\"noise\""]),
            (&["motion.slices=4"], &["motion.slices", "motion.enabled = false"]),
            (&["coma.afrho_m=5"], &["coma.afrho_m", "coma.enabled = false"]),
            (&["coma.enabled=true", "coma.g=0.3"], &["coma.g", "\"hg\""]),
            (
                &["camera.focal_length_mm=50", "camera.pixel_pitch_um=10", "camera.fov_deg=10"],
                &["camera.fov_deg", "focal_length_mm"],
            ),
            (&["model.file=\"x.ply\"", "model.radius_km=2"], &["model.radius_km", "model.file"]),
            (&["model.shape=sphere", "model.elongation=[1, 2, 3]"], &["model.elongation", "\"potato\""]),
            (&["trajectory.kind=flyby", "trajectory.inclination_deg=5"], &["trajectory.inclination_deg", "\"orbit\""]),
            (&["photometry.w=0.3"], &["photometry.w", "\"hapke\"", "\"lambert\""]),
            (&["photometry.law=hapke", "photometry.albedo=0.3"], &["photometry.albedo", "\"lommel-seeliger\""]),
            (&["body.albedo.slope=-2.5"], &["body.albedo.slope", "body.albedo.sigma = 0"]),
            (&["body.albedo.correlation_length=0.2"], &["body.albedo.correlation_length", "sigma"]),
            (&["model.vertex_albedo=true"], &["model.vertex_albedo", "model.file"]),
            (&["model.albedo_texture=\"a.png\""], &["model.albedo_texture", "model.file"]),
        ] {
            let m = sets(args).unwrap_err();
            for n in needles {
                assert!(m.contains(n), "{args:?}: wanted {n:?} in {m}");
            }
        }
    }

    #[test]
    fn presets_and_spelled_out_defaults_are_not_refused() {
        // A camera preset's sensor keys under the ideal detector its user switched to.
        let r = sets(&["sensor.preset=rosetta-navcam", "sensor.model=ideal"]).unwrap();
        assert_eq!(r.scenario.sensor.bias_dn, 100.0);
        // A preset's Hapke keys under another law, and a default set to its own value.
        assert!(sets(&["photometry.preset=67p", "photometry.law=lambert"]).is_ok());
        assert!(sets(&["sensor.bias_dn=20", "stars.magnitude_limit=7"]).is_ok());
        // Motion blur reads the ideal detector's exposure time.
        assert!(sets(&["motion.enabled=true", "sensor.exposure_s=2"]).is_ok());
        // Keys under a switch the user turned off themselves stay (comparing with and without).
        assert!(sets(&["motion.enabled=false", "motion.slices=32"]).is_ok());
        assert!(sets(&["coma.enabled=false", "coma.afrho_m=5"]).is_ok());
        assert!(sets(&["coma.enabled=true", "coma.phase_function=hg", "coma.g=0.3"]).is_ok());
        assert!(sets(&["stars.enabled=false", "stars.magnitude_limit=5"]).is_ok());
        assert!(sets(&["optics.glare_strength=0", "optics.glare_threshold=0.5"]).is_ok());
        assert!(sets(&["body.albedo.sigma=0", "body.albedo.slope=-2.5"]).is_ok());
        assert!(sets(&["body.albedo.sigma=0.3", "body.albedo.slope=-2.5"]).is_ok());
        // A later layer that switches the whole setting overrides quietly: --trajectory over a
        // generated orbit's keys, the ideal detector over a CCD's.
        assert!(sets(&["trajectory.frames=12", "trajectory.file=\"t.csv\""]).is_ok());
        assert!(sets(&["sensor.model=ccd", "sensor.bit_depth=12", "sensor.bias_dn=100", "sensor.model=ideal"]).is_ok());
        assert!(sets(&["sensor.model=ideal", "sensor.bias_dn=100"]).is_err());
        // Fixed exposure of a camera model reads sensor.exposure_s.
        assert!(
            sets(&["sensor.model=ccd", "sensor.bit_depth=12", "exposure.mode=fixed", "sensor.exposure_s=2"]).is_ok()
        );
    }
}
