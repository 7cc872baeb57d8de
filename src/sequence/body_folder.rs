//! `regolith body`: the refined body alone, written to a folder (body.ply and its .npy arrays, the catalogues,
//! the rock library and body.json). Meshes in binary PLY, km: the body in the body frame, each
//! prototype in its own frame.

use std::path::PathBuf;

use super::{SetupCache, prepare_with};
use crate::body;
use crate::error::{Error, Result};
use crate::hash::sha256_hex;
use crate::output::frame_writer::{self, FileRecord};
use crate::scenario::Resolved;
use crate::truth::landmarks;

/// `regolith body`: the refined body alone. Writes body.ply (the displaced mesh without
/// boulders, binary PLY, km, body frame) and the same as body_vertices_km.npy (f64, n x 3,
/// km, body frame) and body_faces.npy (u32, m x 3, counter-clockwise from outside), craters.csv, boulders.csv, the rock library as
/// prototypes/NN.ply (prototype frame, longest extent 1: p_body = q (size p) q* + t), and
/// body.json (scenario, body summary, SHA-256 of every file).
pub fn write_body(resolved: &Resolved, force: bool, cache: &SetupCache) -> Result<PathBuf> {
    let p = prepare_with(resolved, cache)?;
    let out = PathBuf::from(&p.scenario.output.dir);
    let non_empty = std::fs::read_dir(&out).map(|mut d| d.next().is_some()).unwrap_or(false);
    if non_empty && !force {
        return Err(Error::input(
            out.display().to_string(),
            "output folder exists and is not empty; use --force to overwrite",
        ));
    }
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut ply = Vec::new();
    crate::geometry::load::write_ply(&p.scene.body, &mut ply).map_err(|e| Error::other(e.to_string()))?;
    files.push(("body.ply".into(), ply));
    // The same mesh for numpy (the Python tools read no model file themselves).
    let body = &p.scene.body;
    let vertices = body.positions.iter().map(|v| [f64::from(v.x), f64::from(v.y), f64::from(v.z)]);
    files.push(("body_vertices_km.npy".into(), crate::output::npy::f64_rows3(vertices)));
    files.push(("body_faces.npy".into(), crate::output::npy::u32_rows3(body.triangles.iter().copied())));
    files.push(("craters.csv".into(), body::catalogue::craters_csv(&p.craters)));
    files.push(("boulders.csv".into(), body::catalogue::boulders_csv(&p.boulders)));
    if !p.landmarks.is_empty() {
        files.push(("landmarks.csv".into(), landmarks::landmarks_csv(&p.landmarks)));
    }
    for (k, proto) in p.prototypes.iter().enumerate() {
        let mut ply = Vec::new();
        crate::geometry::load::write_ply(proto, &mut ply).map_err(|e| Error::other(e.to_string()))?;
        files.push((format!("prototypes/{k:02}.ply"), ply));
    }
    let mut records = Vec::new();
    for (path, bytes) in &files {
        frame_writer::write_atomic(&out.join(path), bytes)?;
        records.push(FileRecord { path: path.clone(), sha256: sha256_hex(bytes), bytes: bytes.len() as u64 });
    }
    let mut scenario = p.scenario.clone();
    scenario.output.dir = ".".into();
    let doc = serde_json::json!({
        "software": { "name": "regolith", "version": env!("CARGO_PKG_VERSION") },
        "scenario": scenario,
        "body": p.body,
        "files": records,
    });
    let mut json = serde_json::to_vec_pretty(&doc).expect("serialises");
    json.push(b'\n');
    frame_writer::write_atomic(&out.join("body.json"), &json)?;
    if !resolved.scenario.output.dir.is_empty() {
        eprintln!(
            "regolith: body with {} faces, {} craters, {} boulders in {:.1} s; written to {}",
            p.body.faces,
            p.craters.len(),
            p.boulders.len(),
            p.body_seconds,
            out.display()
        );
    }
    Ok(out)
}
