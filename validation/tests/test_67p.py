"""Comet 67P (the real shape model the project ships, models/67p.ply) over a short orbit: the suite
runs end to end and writes well-formed outputs. No accuracy bound: the figures are printed.

The body is 67P with the comet-like procedural family (REGOLITH_67P_FAMILY overrides it;
`none` renders the plain model).
"""
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from scenes import AU

MODEL = Path(os.environ.get("REGOLITH_67P_MODEL", Path(__file__).resolve().parents[2] / "models" / "67p.ply"))
FAMILY = os.environ.get("REGOLITH_67P_FAMILY", "comet")
FRAMES = 8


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
