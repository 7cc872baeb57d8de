"""Comet 67P (the real shape model the project ships, models/67p.ply) over a short orbit (8
frames, 192 x 192, 32 spp, Hapke preset 67p, the comet-like procedural family, fixed seeds):
the suite runs end to end, writes well-formed outputs, and measures what the README's 67P table
states, within a factor of 2 (README, "Validation"; docs/67p-validation-summary.md is this
test's summary). The truth surface carries the comet family, under the model's 34 m facets;
the rendered correction renders the plain model, so a residual of a tenth of a pixel remains.

REGOLITH_67P_FAMILY overrides the family (`none`: the plain model) and REGOLITH_67P_MODEL the
model; the README's figures are then not asserted (they belong to the default scene).
"""
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from scenes import AU

DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "models" / "67p.ply"
MODEL = Path(os.environ.get("REGOLITH_67P_MODEL", DEFAULT_MODEL))
FAMILY = os.environ.get("REGOLITH_67P_FAMILY", "comet")
FRAMES = 8
# README "Validation", the 67P table: mean / median / max centroid errors (px) over the frames,
# and the pooled lit-limb figures.
README = {"cob_mean_px": 24.5, "cob_median_px": 28.4, "cob_max_px": 41.0,
          "table_mean_px": 22.5, "table_median_px": 21.2, "table_max_px": 43.1,
          "rendered_mean_px": 0.14, "rendered_median_px": 0.023, "rendered_max_px": 0.78,
          "ellipse_mean_px": 29.0, "ellipse_median_px": 35.1, "ellipse_max_px": 44.5,
          "limb_bias_px": -0.002, "limb_sigma_px": 0.123, "terminator_rate": 0.018,
          "matched_fraction": 591 / 593, "ellipse_frames": 8}


def test_67p_orbit_is_scored_end_to_end(render_seq, score_dir):
    assert MODEL.is_file(), f"{MODEL} not found: the repository ships it in models/ (or set REGOLITH_67P_MODEL)"
    rows = []
    inc = np.radians(30)
    sun_dir = np.array([np.cos(np.radians(40)), 0.0, np.sin(np.radians(40))])
    for k in range(FRAMES):
        t = 2 * np.pi * k / FRAMES
        cam = 12.0 * np.array([np.cos(t), np.sin(t) * np.cos(inc), np.sin(t) * np.sin(inc)])
        s = sun_dir * AU
        rows.append(dict(frame=k, cam_x=cam[0], cam_y=cam[1], cam_z=cam[2], sun_x=s[0], sun_y=s[1], sun_z=s[2]))
    options = ["--model", MODEL, "--width", 192, "--height", 192, "--fov-deg", 30, "--spp", 32,
               "--set", "photometry.preset=67p"]
    if FAMILY and FAMILY != "none":
        options += ["--family", FAMILY]
    folder = render_seq("comet-67p", rows, *options)
    r, summary = score_dir(folder, "--plots", 4, "--render-spp", 16)
    out = folder / "validation"
    print("\n" + summary)
    # Well-formed: one row per frame, the contract's columns, numbers where they must be.
    assert list(r["frame"]) == list(range(FRAMES))
    for col in ["frame", "phase_deg", "cob_err_px", "centroid_err_px", "limb_bias_px", "limb_sigma_px",
                "limb_points", "terminator_rate", "status"]:
        assert col in r.columns, col
    assert r["status"].notna().all()
    assert r["cob_err_px"].notna().all() and r["centroid_err_px"].notna().all()
    assert (r["centroid_method"] == "rendered").all()
    # High-phase crescents of 67P leave few limb points; most frames must have some.
    assert (r["limb_points"] > 0).sum() >= FRAMES - 2 and r["limb_bias_px"].notna().sum() >= FRAMES - 2
    assert ((r["terminator_rate"] >= 0) & (r["terminator_rate"] <= 1)).all()
    assert (r["table_law"] == "lommel-seeliger").all()  # Hapke falls back, and says so
    assert "hapke approximated by lommel-seeliger" in summary
    for name in ["summary.md", "report.csv", "centroid_errors.png", "limb_vs_phase.png"]:
        assert (out / name).stat().st_size > 0, name
    overlays = sorted(out.glob("overlay_*.png"))
    assert 3 <= len(overlays) <= 4
    for p in [out / "centroid_errors.png", out / "limb_vs_phase.png", *overlays]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for k in range(FRAMES):
        pts = pd.read_csv(out / f"limb_{k:06d}.csv")
        assert {"u", "v"} <= set(pts.columns) and len(pts) == r.loc[k, "limb_points"]
        assert pts[["u", "v"]].notna().all().all()
    for section in ["## Centroids", "## Lit limb", "## Per frame", "## What was run"]:
        assert section in summary
    # The README's figures (the default scene only).
    ok = r[r["status"] == "ok"]
    pts = pd.concat([pd.read_csv(out / f"limb_{k:06d}.csv") for k in ok["frame"]])
    lit = pts[pts["class"] == "lit"]["err_px"]
    got = {}
    for method in ("cob", "table", "rendered", "ellipse"):
        err = ok[f"{method}_err_px"].dropna()
        got.update({f"{method}_mean_px": err.mean(), f"{method}_median_px": err.median(),
                    f"{method}_max_px": err.max()})
    got.update({"limb_bias_px": lit.mean(), "limb_sigma_px": lit.std(ddof=1),
                "terminator_rate": ok["terminator_rate"].mean(), "matched_fraction": len(lit) / len(pts)})
    print("\nREADME figure: measured", {k: f"{README[k]}: {v:.4g}" for k, v in got.items()})
    if FAMILY != "comet" or MODEL != DEFAULT_MODEL:
        print(f"(family {FAMILY}, model {MODEL}: not the README's scene, figures not asserted)")
        return
    assert len(ok) == FRAMES
    assert ok["ellipse_err_px"].notna().sum() == README["ellipse_frames"]
    # The model-based correction: within twice the README's errors.
    for stat in ("mean", "median", "max"):
        assert got[f"rendered_{stat}_px"] <= 2 * README[f"rendered_{stat}_px"], stat
    # The sphere tables and the ellipse fail on 67P by tens of pixels: within a factor 2 either way.
    for method in ("cob", "table", "ellipse"):
        for stat in ("mean", "median", "max"):
            key = f"{method}_{stat}_px"
            assert README[key] / 2 <= got[key] <= 2 * README[key], (key, got[key])
    assert abs(got["limb_bias_px"]) <= 2 * abs(README["limb_bias_px"])
    assert got["limb_sigma_px"] <= 2 * README["limb_sigma_px"]
    assert got["terminator_rate"] <= 2 * README["terminator_rate"]
    assert got["matched_fraction"] >= 1 - 2 * (1 - README["matched_fraction"])
