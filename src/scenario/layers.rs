//! Layering scenario TOML: defaults, presets, the file, options, `--set`. Each user layer is
//! checked against the schema on its own, so an unknown key or a wrong type is reported
//! against the layer that wrote it (file and line, or the option), not against the merge.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use toml::{Table, Value};

use super::{Resolved, Scenario};
use crate::body::families::{FAMILIES, family_photometry, family_table};
use crate::detector::DetectorConfig;
use crate::error::{Error, Result};
use crate::photometry::PhotometryConfig;

/// One value set from the command line: `label` says where (`--spp`, `--set render.spp=64`).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub label: String,
    /// Dotted TOML path, e.g. `camera.fov_deg`.
    pub key: String,
    pub value: Value,
}

/// Keys that hold paths: relative values in a scenario file are relative to the file.
const PATH_KEYS: &[&str] = &["model.file", "model.albedo_texture", "trajectory.file", "optics.kernel"];

impl Override {
    /// `--set key=value`: the value is read as TOML (`64`, `true`, `[1, 2]`, `"text"`), and a
    /// bare word that is not TOML is taken as a string, so `--set photometry.law=hapke` works.
    pub fn parse_set(arg: &str) -> Result<Self> {
        let label = format!("--set {arg}");
        let Some((key, raw)) = arg.split_once('=') else {
            return Err(Error::input(label, "expected key=value, e.g. render.spp=64"));
        };
        let key = key.trim();
        if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
            return Err(Error::input(label, format!("`{key}` is not a dotted key such as camera.width")));
        }
        let raw = raw.trim();
        let value = match toml::from_str::<Table>(&format!("v = {raw}")) {
            Ok(mut t) => t.remove("v").expect("the key just parsed"),
            Err(_) => Value::String(raw.to_string()),
        };
        Ok(Override { label, key: key.to_string(), value })
    }

    /// An option that maps onto a scenario key (`--spp 64` -> render.spp).
    pub fn option(flag: &str, key: &str, value: Value) -> Self {
        Override { label: flag.to_string(), key: key.to_string(), value }
    }
}

/// A preset source: the key naming it, its lookup (a table of top-level sections), the valid names.
type Preset = (&'static str, fn(&str) -> Option<Table>, &'static [&'static str]);

/// `{name: table}`.
fn section(name: &str, table: Table) -> Table {
    let mut t = Table::new();
    t.insert(name.into(), Value::Table(table));
    t
}

/// Label of the built-in default body's layer, in messages and provenance.
pub const DEFAULT_BODY: &str = "built-in default body";

/// The built-in default body: the generated potato refined by the `rocky` family with 10,000
/// small boulders instead of 300,000 (they are under a pixel at this range), seen from five
/// bounding radii rather than four, so that the default 8-frame run renders in under a minute
/// on 2 cores, under Bennu's photometry. It sits under the user's layers, and only where they
/// leave it alone: choosing a model (`model.file` or `model.shape`) replaces all of it,
/// `body.family` its refinement (and the distance), any `photometry` key its photometry. Its
/// other keys the user may change one by one, as under a family.
const DEFAULT_BODY_REFINEMENT: &str = r#"
[body]
family = "rocky"
boulders.small = { count = [10000, 10000] }
[trajectory]
radius_bounding_radii = 5.0
"#;
const DEFAULT_BODY_PHOTOMETRY: &str = r#"
[photometry]
preset = "bennu"
"#;

/// Whether the user's layers (whose keys `user_keys` holds) set `prefix` or a key under it.
fn touches(user_keys: &BTreeMap<String, String>, prefix: &str) -> bool {
    user_keys.keys().any(|k| k == prefix || k.starts_with(&format!("{prefix}.")))
}

/// The parts of the built-in default body the user's layers (whose keys `user_keys` holds,
/// with the layer that set each) leave alone, as one layer; `family_photometry`: the user's
/// family names the photometry instead.
fn default_body_layer(user_keys: &BTreeMap<String, String>, family_photometry: bool) -> Table {
    let touches = |prefix: &str| touches(user_keys, prefix);
    let own_model = touches("model.file") || touches("model.shape");
    let mut layer = Table::new();
    let mut add = |text: &str| {
        let t: Table = text.parse().expect("the built-in default body is valid TOML");
        merge(&mut layer, t, "", "", &mut BTreeMap::new());
    };
    if !own_model && !touches("body.family") {
        add(DEFAULT_BODY_REFINEMENT);
    }
    if !own_model && !touches("photometry") && !family_photometry {
        add(DEFAULT_BODY_PHOTOMETRY);
    }
    layer
}

/// Builds the scenario from an optional file and the command-line overrides, in order.
pub fn resolve(file: Option<&Path>, overrides: &[Override]) -> Result<Resolved> {
    let first = file.map(|path| Ok::<_, Error>((path.display().to_string(), read_file_layer(path)?))).transpose()?;
    resolve_layers(first, overrides)
}

/// Builds the scenario from a JSON object (a scenario as a file would hold it, e.g. a Python
/// dict; `source` names it in errors; relative paths are relative to the working folder) and
/// the overrides, in order.
pub fn resolve_json(json: &str, source: &str, overrides: &[Override]) -> Result<Resolved> {
    resolve_layers(Some((source.to_string(), json_layer(json, source)?)), overrides)
}

fn resolve_layers(first: Option<(String, Table)>, overrides: &[Override]) -> Result<Resolved> {
    let mut user = Table::new();
    let mut provenance = BTreeMap::new();
    let mut user_layers = Vec::new();
    if let Some((label, table)) = first {
        user_layers.push(label.clone());
        merge(&mut user, table, &label, "", &mut provenance);
    }
    for o in overrides {
        let table = nest(&o.key, o.value.clone());
        check_layer(&table).map_err(|m| Error::input(o.label.clone(), m))?;
        user_layers.push(o.label.clone());
        merge(&mut user, table, &o.label, "", &mut provenance);
    }
    // A body preset names its body's photometric preset, where the user's layers set no
    // photometry key.
    let family = lookup(&user, "body.family").and_then(Value::as_str).unwrap_or("").to_string();
    let family_layer = family_photometry(&family).filter(|_| !touches(&provenance, "photometry")).map(|name| {
        let mut t = Table::new();
        t.insert("preset".into(), Value::String(name.into()));
        section("photometry", t)
    });
    let default_body = default_body_layer(&provenance, family_layer.is_some());
    // Preset names come from the user's layers, over the default body's and the family's.
    let mut named = default_body.clone();
    if let Some(layer) = &family_layer {
        merge(&mut named, layer.clone(), "", "", &mut BTreeMap::new());
    }
    merge(&mut named, user.clone(), "", "", &mut BTreeMap::new());

    let mut merged = Table::try_from(Scenario::default()).expect("defaults serialise");
    // Presets named by the user's layers sit between the defaults and those layers. A preset
    // fills its own table, or (a camera's) several.
    let presets: [Preset; 3] = [
        (
            "photometry.preset",
            |n| PhotometryConfig::preset_table(n).map(|t| section("photometry", t)),
            PhotometryConfig::PRESETS,
        ),
        ("body.family", |n| family_table(n).map(|t| section("body", t)), FAMILIES),
        ("sensor.preset", DetectorConfig::preset_table, DetectorConfig::PRESETS),
    ];
    for (key, lookup_preset, names) in presets {
        let Some(name) = lookup(&named, key).and_then(Value::as_str).filter(|n| !n.is_empty()) else { continue };
        let Some(layer) = lookup_preset(name) else {
            let source = provenance.get(key).cloned().unwrap_or_default();
            return Err(Error::input_at(
                source,
                key,
                format!("unknown preset `{name}`; expected one of: {}", names.join(", ")),
            ));
        };
        let mut preset_prov = BTreeMap::new();
        merge(&mut merged, layer, &format!("preset `{name}` of {key}"), "", &mut preset_prov);
        for (k, v) in preset_prov {
            provenance.entry(k).or_insert(v);
        }
    }
    let mut default_prov = BTreeMap::new();
    merge(&mut merged, default_body, DEFAULT_BODY, "", &mut default_prov);
    if let Some(layer) = family_layer {
        merge(&mut merged, layer, &format!("preset `{family}` of body.family"), "", &mut default_prov);
    }
    for (k, v) in default_prov {
        provenance.entry(k).or_insert(v);
    }
    // What the layers beneath the user's give: a user's key that would do nothing is refused
    // only where it changes that.
    let base = absolute_paths(merged.clone());
    merge(&mut merged, user, "", "", &mut BTreeMap::new());
    let merged = absolute_paths(merged);
    let typed = |t: Table| {
        Scenario::deserialize(t).map_err(|e| Error::other(format!("scenario layers do not combine (a bug): {e}")))
    };
    let resolved = Resolved { scenario: typed(merged)?, provenance, user_layers };
    resolved.validate()?;
    super::inert::check(&resolved, &typed(base)?)?;
    Ok(resolved)
}

/// Paths made absolute, so a manifest's scenario works from any folder.
fn absolute_paths(mut t: Table) -> Table {
    for key in PATH_KEYS {
        if let Some(Value::String(p)) = lookup_mut(&mut t, key)
            && !p.is_empty()
            && let Ok(abs) = std::path::absolute(p.as_str())
        {
            *p = abs.display().to_string();
        }
    }
    t
}

/// A scenario file as a TOML table: syntax and schema checked with line and column, paths
/// made relative to the file's folder.
fn read_file_layer(path: &Path) -> Result<Table> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        return json_layer(&text, &source);
    }
    // Line and column of a span, and the line itself (serde's messages do not name the key).
    let at = |span: Option<std::ops::Range<usize>>| {
        span.map(|s| {
            let before = &text[..s.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            let content = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line}, column {col} (`{content}`)")
        })
    };
    let mut table: Table = toml::from_str(&text).map_err(|e| match at(e.span()) {
        Some(loc) => Error::input_at(source.clone(), loc, e.message().to_string()),
        None => Error::input(source.clone(), e.message().to_string()),
    })?;
    if let Err(e) = toml::from_str::<Scenario>(&text) {
        return Err(match at(e.span()) {
            Some(loc) => Error::input_at(source, loc, e.message().to_string()),
            None => Error::input(source, e.message().to_string()),
        });
    }
    let dir = path.parent().unwrap_or(Path::new(""));
    for key in PATH_KEYS {
        if let Some(Value::String(p)) = lookup_mut(&mut table, key)
            && !p.is_empty()
            && Path::new(p.as_str()).is_relative()
        {
            *p = dir.join(p.as_str()).display().to_string();
        }
    }
    Ok(table)
}

/// A JSON scenario, or a manifest.json whose `scenario` block is one (re-rendering a folder):
/// nulls (unset options) are dropped, as TOML has none.
fn json_layer(text: &str, source: &str) -> Result<Table> {
    let mut v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| Error::input_at(source, format!("line {}, column {}", e.line(), e.column()), e.to_string()))?;
    if let Some(s) = v.get("scenario").cloned() {
        v = s;
    }
    fn drop_nulls(v: &mut serde_json::Value) {
        if let serde_json::Value::Object(m) = v {
            m.retain(|_, x| !x.is_null());
            m.values_mut().for_each(drop_nulls);
        }
    }
    drop_nulls(&mut v);
    let table = Table::try_from(v).map_err(|e| Error::input(source, format!("not a scenario: {e}")))?;
    check_layer(&table).map_err(|m| Error::input(source, m))?;
    Ok(table)
}

/// Schema check of one layer on its own; the message names the offending key.
fn check_layer(table: &Table) -> std::result::Result<(), String> {
    Scenario::deserialize(table.clone()).map(|_| ()).map_err(|e| e.message().to_string())
}

/// `a.b.c = v` as nested tables.
fn nest(key: &str, value: Value) -> Table {
    let mut parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let last = parts.pop().expect("split yields at least one part");
    let mut table = Table::new();
    table.insert(last.to_string(), value);
    for p in parts.into_iter().rev() {
        let mut outer = Table::new();
        outer.insert(p.to_string(), Value::Table(table));
        table = outer;
    }
    table
}

/// Deep merge of `top` onto `base`; tables merge, everything else (arrays too) replaces.
/// Records the layer `label` for every leaf key written (when the label is not empty).
fn merge(base: &mut Table, top: Table, label: &str, prefix: &str, provenance: &mut BTreeMap<String, String>) {
    for (k, v) in top {
        let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(t)) => merge(b, t, label, &path, provenance),
            (_, v) => {
                if !label.is_empty() {
                    record_leaves(&v, &path, label, provenance);
                }
                base.insert(k, v);
            }
        }
    }
}

fn record_leaves(v: &Value, path: &str, label: &str, provenance: &mut BTreeMap<String, String>) {
    match v {
        Value::Table(t) => {
            for (k, v) in t {
                record_leaves(v, &format!("{path}.{k}"), label, provenance);
            }
        }
        _ => {
            provenance.insert(path.to_string(), label.to_string());
        }
    }
}

fn lookup<'a>(table: &'a Table, key: &str) -> Option<&'a Value> {
    let mut parts = key.split('.');
    let mut v = table.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

fn lookup_mut<'a>(table: &'a mut Table, key: &str) -> Option<&'a mut Value> {
    let mut parts = key.split('.');
    let mut v = table.get_mut(parts.next()?)?;
    for p in parts {
        v = v.as_table_mut()?.get_mut(p)?;
    }
    Some(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::config::BodyConfig;
    use crate::body::families::family_photometry;

    fn family(name: &str) -> BodyConfig {
        resolve(None, &[Override::parse_set(&format!("body.family={name}")).unwrap()]).unwrap().scenario.body
    }

    #[test]
    fn body_families_layer_onto_the_defaults_and_pass_their_own_checks() {
        for name in FAMILIES {
            let c = family(name);
            c.check().unwrap();
            assert_eq!(c.is_plain(), *name == "none");
            assert!(BodyConfig::deserialize(family_table(name).unwrap()).is_ok());
        }
        let rocky = family("rocky");
        assert_eq!(rocky.boulders.small.count, [300_000, 300_000]);
        assert_eq!(rocky.boulders.small.size, BodyConfig::default().boulders.small.size);
        assert_eq!(rocky.boulders.large.count, [1, 8]);
        assert_eq!(rocky.boulders.medium.count, [800, 800]);
        let comet = family("comet");
        assert_eq!(comet.craters.large.count, 0);
        assert_eq!(comet.roughness.style, "ridged");
        assert_eq!((comet.boulders.medium.count, comet.boulders.large.count), ([100, 100], [0, 1]));
        assert_eq!(comet.boulders.small.count, [1000, 1000]);
        assert!(family_table("asteroid").is_none());
    }

    #[test]
    fn a_body_preset_names_its_photometry_unless_the_user_sets_one() {
        for name in ["bennu", "ryugu", "eros", "67p"] {
            let r = resolve(None, &[Override::parse_set(&format!("body.family={name}")).unwrap()]).unwrap();
            assert_eq!(r.scenario.photometry.preset, family_photometry(name).unwrap(), "{name}");
            assert!(
                r.provenance["photometry.preset"].contains("body.family"),
                "{:?}",
                r.provenance.get("photometry.preset")
            );
            let law = PhotometryConfig::preset_table(family_photometry(name).unwrap()).unwrap()["law"].clone();
            assert_eq!(Value::String(r.scenario.photometry.law.clone()), law);
            // The default body keeps its own photometry; a user's key drops the family's.
            let own = [
                Override::parse_set(&format!("body.family={name}")).unwrap(),
                Override::parse_set("photometry.law=lambert").unwrap(),
            ];
            let r = resolve(None, &own).unwrap();
            assert_eq!((r.scenario.photometry.preset.as_str(), r.scenario.photometry.law.as_str()), ("", "lambert"));
        }
        let rocky = resolve(None, &[Override::parse_set("body.family=rocky").unwrap()]).unwrap();
        assert_eq!(rocky.scenario.photometry.preset, "bennu");
        let e = resolve(None, &[Override::parse_set("body.family=vesta").unwrap()]).unwrap_err();
        assert!(e.to_string().contains("67p") && e.exit_code() == 2, "{e}");
    }

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("regolith-layers-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("scenario.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn layers_apply_in_order_and_remember_who_set_what() {
        let p = write("order", "seed = 5\n[render]\nspp = 16\n[model]\nfile = \"bennu.ply\"\n");
        let o = [
            Override::option("--spp", "render.spp", Value::Integer(32)),
            Override::parse_set("camera.fov_deg=12.5").unwrap(),
            Override::parse_set("photometry.law=hapke").unwrap(),
        ];
        let r = resolve(Some(&p), &o).unwrap();
        assert_eq!(r.scenario.seed, 5);
        assert_eq!(r.scenario.render.spp, 32);
        assert_eq!(r.scenario.camera.fov_deg, 12.5);
        assert_eq!(r.scenario.photometry.law, "hapke");
        assert_eq!(r.provenance["render.spp"], "--spp");
        assert_eq!(r.provenance["seed"], p.display().to_string());
        // The model path is taken relative to the scenario file.
        assert_eq!(r.scenario.model.file, p.parent().unwrap().join("bennu.ply").display().to_string());
        // Untouched keys keep their defaults.
        assert_eq!(r.scenario.camera.width, 1024);
    }

    #[test]
    fn presets_sit_under_the_users_keys() {
        let o =
            [Override::parse_set("photometry.preset=67p").unwrap(), Override::parse_set("photometry.w=0.05").unwrap()];
        let r = resolve(None, &o).unwrap();
        assert_eq!(r.scenario.photometry.law, "hapke");
        assert_eq!(r.scenario.photometry.w, 0.05);
        assert!(r.provenance["photometry.law"].contains("67p"));
        let bad = resolve(None, &[Override::parse_set("photometry.preset=vesta").unwrap()]).unwrap_err();
        assert!(bad.to_string().contains("vesta") && bad.to_string().contains("67p"), "{bad}");
    }

    #[test]
    fn bad_keys_and_values_name_their_layer() {
        let p = write("badkey", "[camera]\nwidth = 64\nfovv = 3\n");
        let e = resolve(Some(&p), &[]).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let m = e.to_string();
        assert!(m.contains("scenario.toml") && m.contains("line 3") && m.contains("fovv"), "{m}");

        let p = write("badtype", "[render]\nspp = \"many\"\n");
        let m = resolve(Some(&p), &[]).unwrap_err().to_string();
        assert!(m.contains("line 2") && m.contains("spp"), "{m}");

        let p = write("syntax", "[render\nspp = 3\n");
        assert!(resolve(Some(&p), &[]).unwrap_err().to_string().contains("line 1"));

        let e = resolve(None, &[Override::parse_set("camera.widht=3").unwrap()]).unwrap_err();
        assert!(e.to_string().contains("--set camera.widht=3") && e.to_string().contains("widht"), "{e}");

        let e = resolve(None, &[Override::parse_set("render.spp=0").unwrap()]).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("--set render.spp=0") && m.contains("render.spp") && m.contains("got 0"), "{m}");

        assert!(Override::parse_set("novalue").is_err());
        let missing = resolve(Some(Path::new("/nonexistent/regolith.toml")), &[]).unwrap_err();
        assert_eq!(missing.exit_code(), 2);
    }
}
