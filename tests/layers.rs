//! The house rule: data flows down the pipeline, so a module uses only the modules below it in
//! the order written in src/lib.rs's header (and repeated in LAYERS here). Every `crate::` path
//! in every file of src/ (imports, inline paths, `use crate::{..}` groups, unit tests too) is
//! checked; a module missing from the order fails, so a new one has to be placed.
//! (`super::` paths stay inside their own module in this tree and are not followed.)

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Lowest first: a module may use itself and the modules before it, never one after it.
const LAYERS: &[&str] = &[
    "error",
    "hash",
    "geometry",
    "trajectory",
    "accel",
    "body",
    "camera",
    "light",
    "photometry",
    "coma",
    "scene",
    "render",
    "truth",
    "optics",
    "detector",
    "sensor",
    "scenario",
    "imaging",
    "exposure",
    "output",
    "mission",
    "sequence",
    "simulator",
    "export",
    "merge",
    "cluster",
    "serve",
    "bench",
    "cli",
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file of src/ belongs to (`src/body/noise/fractal.rs` -> `body`).
fn module_of(file: &Path) -> String {
    let rel = file.strip_prefix(src()).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().to_string();
    first.trim_end_matches(".rs").to_string()
}

/// Code without comments: `//` to the end of the line (no string in src/ holds `//` before a
/// `crate::` path, and doc links to other modules are not uses).
fn code_of(text: &str) -> String {
    text.lines().map(|l| l.find("//").map_or(l, |i| &l[..i])).collect::<Vec<_>>().join("\n")
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The top-level modules named by `crate::` paths in `code`, with the line of each.
fn uses(code: &str) -> Vec<(String, usize)> {
    let mut found = Vec::new();
    let line_of = |at: usize| code[..at].matches('\n').count() + 1;
    let mut from = 0;
    while let Some(i) = code[from..].find("crate::") {
        let at = from + i;
        from = at + "crate::".len();
        if at > 0 && code[..at].ends_with(|c: char| is_ident(c) || c == ':') {
            continue; // `$crate::` or `foo_crate::`
        }
        let rest = &code[from..];
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a, b::c, d::{e, f}}`: the first segment of each top-level item.
            let (mut depth, mut item_start) = (0, true);
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => item_start = true,
                    c if item_start && is_ident(c) => {
                        let name: String = group[k..].chars().take_while(|&c| is_ident(c)).collect();
                        found.push((name, line_of(from + 1 + k)));
                        item_start = false;
                    }
                    _ => {}
                }
            }
        } else {
            let name: String = rest.chars().take_while(|&c| is_ident(c)).collect();
            found.push((name, line_of(at)));
        }
    }
    found
}

/// What breaks the order in a file of module `module` with source `text`.
fn violations(module: &str, text: &str) -> Vec<String> {
    let rank = |m: &str| LAYERS.iter().position(|&l| l == m);
    let Some(own) = rank(module) else {
        return vec![format!("module `{module}` is not in the order (LAYERS, src/lib.rs)")];
    };
    let mut wrong = Vec::new();
    for (used, line) in uses(&code_of(text)) {
        match rank(&used) {
            None => wrong.push(format!("line {line}: uses `crate::{used}`, not in the order")),
            Some(r) if r > own => {
                wrong.push(format!("line {line}: `{module}` uses `crate::{used}`, which sits above it"))
            }
            _ => {}
        }
    }
    wrong
}

#[test]
fn no_module_uses_one_above_it() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    files.sort();
    let mut wrong = Vec::new();
    for file in &files {
        let name = file.file_name().unwrap().to_string_lossy();
        if file.parent().unwrap() == src() && (name == "lib.rs" || name == "main.rs") {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        wrong.extend(violations(&module_of(file), &text).into_iter().map(|w| format!("{}: {w}", file.display())));
    }
    assert!(wrong.is_empty(), "imports against the layer order:\n{}", wrong.join("\n"));
}

#[test]
fn the_order_is_the_one_lib_rs_declares_and_documents() {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let declared: BTreeSet<&str> =
        lib.lines().filter_map(|l| l.strip_prefix("pub mod ")).map(|l| l.trim_end_matches(';')).collect();
    let listed: BTreeSet<&str> = LAYERS.iter().copied().collect();
    assert_eq!(declared, listed, "src/lib.rs's modules and LAYERS differ");
    let header: String = lib.lines().filter_map(|l| l.strip_prefix("//!")).map(str::trim).collect::<Vec<_>>().join(" ");
    let order = LAYERS.join(" -> ");
    assert!(header.contains(&order), "src/lib.rs's header should state the order\n{order}");
    let page = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/architecture.md")).unwrap();
    assert!(
        page.split_whitespace().collect::<Vec<_>>().join(" ").contains(&order),
        "docs/architecture.md should state it"
    );
}

#[test]
fn the_scanner_sees_every_form_of_path() {
    let code = code_of(
        "use crate::body::x;\nfn f() { crate::sequence::run(); }\nuse crate::{camera::K, light::{a, b}};\n// crate::cli\n",
    );
    let names: Vec<String> = uses(&code).into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["body", "sequence", "camera", "light"]);
    // The checker itself: down is fine, up, unknown and unplaced are not.
    assert!(violations("render", "use crate::scene::Scene;\nuse crate::render::x;").is_empty());
    assert_eq!(violations("body", "use crate::geometry::Mesh;\nlet k = crate::sequence::intrinsics(s);").len(), 1);
    assert!(violations("body", "use crate::{accel::Bvh, scenario::Resolved};")[0].contains("crate::scenario"));
    assert_eq!(violations("camera", "use crate::nowhere::X;").len(), 1);
    assert_eq!(violations("unplaced", "").len(), 1);
}

/// Every identifier in `code`, with its line.
fn idents(code: &str) -> Vec<(&str, usize)> {
    let mut out = Vec::new();
    for (n, line) in code.lines().enumerate() {
        out.extend(line.split(|c: char| !is_ident(c)).filter(|w| !w.is_empty()).map(|w| (w, n + 1)));
    }
    out
}

#[test]
fn mission_formats_know_no_instrument() {
    // src/mission/formats/ turns bytes into values; what they mean for one camera is
    // src/mission/instruments/'s, which uses the formats, never the other way round.
    let mut files = Vec::new();
    rust_files(&src().join("mission/formats"), &mut files);
    assert!(files.len() >= 5, "{files:?}");
    let mut wrong = Vec::new();
    for file in &files {
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        for (word, line) in idents(&code) {
            if matches!(word, "instruments" | "registry") {
                wrong.push(format!("{}: line {line}: names `{word}`", file.display()));
            }
        }
    }
    assert!(wrong.is_empty(), "formats/ must not use instruments/:\n{}", wrong.join("\n"));
    // The checker sees a path, not a comment.
    let code = code_of("use crate::mission::instruments::X; // registry");
    let names: Vec<&str> = idents(&code).into_iter().map(|w| w.0).collect();
    assert!(names.contains(&"instruments") && !names.contains(&"registry"));
}
