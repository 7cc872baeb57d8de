//! The record `regolith import` writes beside its CSV (same name, `.import.json`): the
//! software, the rows' frame and bin, the SHA-256 of every source file, and per frame its
//! sources, instrument, time (UTC as the product writes it; `et`, s past J2000 TDB), the body
//! attitude used (`body_from_j2000_wxyz`), range (km) and phase (deg), the camera (px,
//! display order), the grid the product stores against its detector's (`grid`: `native`,
//! `window`, `binned` or `resampled`, and how) and every redundant check with its tolerance.

use std::collections::BTreeMap;

use glam::DQuat;

use crate::mission::observation::PixelGrid;

use super::{Attitude, ImportOptions, ImportedFrame, RowFrame, phase_deg};
use crate::hash::sha256_hex;

/// The record as pretty JSON, ending in a newline.
pub fn import_record(frames: &[ImportedFrame], opts: &ImportOptions) -> Vec<u8> {
    let mut sources = BTreeMap::new();
    for f in frames {
        for s in &f.obs.sources {
            if let Ok(b) = std::fs::read(s) {
                sources.insert(s.clone(), sha256_hex(&b));
            }
        }
    }
    let frames_json: Vec<serde_json::Value> = frames
        .iter()
        .map(|f| {
            let (w_deg, preset) = match &f.attitude {
                Attitude::Product | Attitude::ProductRotation => (None, None),
                Attitude::Model { preset, w_deg } | Attitude::SubSpacecraft { preset, w_deg } => {
                    (Some(*w_deg), Some(preset.clone()))
                }
            };
            serde_json::json!({
                "frame": f.row.frame,
                "sources": f.obs.sources,
                "instrument": f.obs.instrument.name(),
                "target": f.obs.target,
                "time": f.obs.time_utc,
                "et": f.obs.et_s,
                "exposure_s": f.obs.exposure_s,
                "attitude": f.attitude.label(),
                "rotation_preset": preset,
                "w_deg": w_deg,
                "body_from_j2000_wxyz": f.body_from_j2000.map(|b| crate::geometry::frames::quat_to_wxyz(DQuat::from_mat3(&b).normalize())),
                "range_km": f.row.cam_w_km.length(),
                "phase_deg": phase_deg(f),
                "camera": {"width": f.camera.width, "height": f.camera.height, "fx": f.camera.fx, "fy": f.camera.fy,
                           "cx": f.camera.cx, "cy": f.camera.cy, "distortion": f.camera.distortion},
                "grid": f.obs.grid.as_ref().map(|g| serde_json::json!({
                    "kind": match g.kind {
                        PixelGrid::Native => "native", PixelGrid::Window { .. } => "window",
                        PixelGrid::Binned { .. } => "binned", PixelGrid::Resampled { .. } => "resampled",
                    },
                    "stored": [f.obs.camera.map(|c| c.width), f.obs.camera.map(|c| c.height)],
                    "detector": g.detector,
                    "relation": g.kind.describe(),
                    "evidence": g.evidence,
                    "import_bin": opts.bin,
                })),
                "checks": f.obs.checks.iter().map(|c| serde_json::json!({
                    "name": c.name, "stated": c.stated, "computed": c.computed, "difference": c.difference(),
                    "unit": c.unit, "tolerance": c.tolerance, "passes": c.passes(), "note": c.note,
                })).collect::<Vec<_>>(),
                "notes": f.obs.notes,
            })
        })
        .collect();
    let v = serde_json::json!({
        "software": format!("regolith {}", env!("CARGO_PKG_VERSION")),
        "rows_frame": match opts.frame { RowFrame::Body => "body", RowFrame::J2000 => "J2000" },
        "bin": opts.bin,
        "sources_sha256": sources,
        "frames": frames_json,
    });
    let mut out = serde_json::to_vec_pretty(&v).expect("JSON of plain values");
    out.push(b'\n');
    out
}
