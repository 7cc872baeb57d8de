//! The scenario fragment `regolith import` writes beside its CSV (same name, `.toml`): the
//! first frame's camera (size, K in display order, row 0 at the top; distortion), the
//! instrument's sensor preset, the target's photometric preset, the trajectory file, and the
//! star field for J2000 rows. `regolith render CSV.toml --model M` renders the same view.

use super::{ImportOptions, ImportedFrame, RowFrame, describe, file_name};
use crate::mission::rotation::RotationModel;

/// The scenario fragment: `regolith render CSV.toml --model M` renders the frames' view.
pub fn scenario_fragment(frames: &[ImportedFrame], opts: &ImportOptions) -> String {
    let f = &frames[0];
    let c = f.camera;
    let csv_name = file_name(&opts.out.display().to_string());
    let mut s = String::new();
    s.push_str(&format!(
        "# Scenario fragment written by regolith import (regolith {}) beside {csv_name}.\n",
        env!("CARGO_PKG_VERSION")
    ));
    s.push_str("# Sources:\n");
    for fr in frames {
        s.push_str(&format!(
            "#   frame {}: {} -- attitude {}\n",
            fr.row.frame,
            fr.obs.sources.join(" + "),
            describe(&fr.attitude)
        ));
    }
    s.push_str("# Render it with the shape model:  regolith render THIS.toml --model MODEL.ply --out DIR\n");
    s.push_str("# The camera is the product's own: size and K in display order (row 0 at the top).\n");
    if let Some(g) = &f.obs.grid {
        s.push_str(&format!("# The product's pixel grid: {}.\n", super::grid_words(g, f, opts.bin)));
    }
    let target = f.obs.target.clone().unwrap_or_default();
    s.push_str(&format!("name = \"import {}\"\n\n", target.replace('"', "'")));
    s.push_str(&format!("[trajectory]\nfile = \"{csv_name}\"\n\n"));
    s.push_str(&format!(
        "[camera]\nwidth = {}\nheight = {}\nfocal_px = [{:?}, {:?}]\nprincipal_point = [{:?}, {:?}]\n\n",
        c.width, c.height, c.fx, c.fy, c.cx, c.cy
    ));
    s.push_str(&format!("[optics]\ndistortion = [{}]\n", c.distortion.map(|v| format!("{v:?}")).join(", ")));
    if let Some(p) = f.obs.instrument.sensor_preset() {
        s.push_str(&format!("\n[sensor]\npreset = \"{p}\"\n"));
    }
    if let Some(m) = RotationModel::for_target(&target)
        && crate::photometry::PhotometryConfig::PRESETS.contains(&m.name.as_str())
    {
        s.push_str(&format!("\n[photometry]\npreset = \"{}\"\n", m.name));
    }
    if opts.frame == RowFrame::J2000 {
        s.push_str("\n# W is J2000: the star field can be drawn.\n[stars]\nenabled = true\n");
    }
    s
}
