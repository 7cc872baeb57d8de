"""Boulder counts per size bin: the shadows boulders cast, counted by one rule on both images.

A real frame has no boulder truth, so the count is of what both images show alike: the
connected pieces (8-connected) of the segmentation rule's dark pixels inside the body
(evaluate.py's `real_dark` and `render_dark`: fainter than 5 % of the lit body's bright end).
A piece's size is its equivalent diameter, 2 sqrt(area / pi) px; the bins are octaves from
2.5 px (pieces under 5 px^2 are noise or a pixel's shading, not a resolved boulder) to 40 px
(a larger piece is a terrain shadow: a cliff's, a crater's or the terminator's).

A bin is *resolved* on a frame when the real frame has at least `MIN_COUNT` pieces in it; a
calibration scores only the resolved bins (where the real frame shows boulders at that size).
Counts are given per 10^4 body pixels (`boulder_density_<lo>_<hi>px_real|render`).
"""
from __future__ import annotations

import numpy as np

BINS_PX = [(2.5, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, 40.0)]   # equivalent diameter, px
MIN_COUNT = 5


def bin_name(lo: float, hi: float) -> str:
    return f"boulder_density_{lo:g}_{hi:g}px"


def piece_diameters_px(dark: np.ndarray) -> np.ndarray:
    """The equivalent diameters (px) of the 8-connected pieces of the bool mask `dark`."""
    import cv2
    n, _, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8)
    areas = stats[1:n, cv2.CC_STAT_AREA].astype(float)
    return 2.0 * np.sqrt(areas / np.pi)


def counts(dark: np.ndarray) -> list[int]:
    """The number of pieces of `dark` in each bin of BINS_PX."""
    d = piece_diameters_px(dark)
    return [int(((d >= lo) & (d < hi)).sum()) for lo, hi in BINS_PX]


def densities(real_dark: np.ndarray, render_dark: np.ndarray, body: np.ndarray) -> dict:
    """Per bin: the real and render counts per 10^4 body px (`<bin>_real`, `<bin>_render`), and
    `<bin>_resolved` (1.0 where the real frame has MIN_COUNT pieces or more, else 0.0). Both
    masks are cut to `body` first."""
    n = int(body.sum())
    if n < 100:
        return {}
    out = {}
    real, render = counts(real_dark & body), counts(render_dark & body)
    for (lo, hi), a, b in zip(BINS_PX, real, render):
        name = bin_name(lo, hi)
        out[f"{name}_real"] = 1e4 * a / n
        out[f"{name}_render"] = 1e4 * b / n
        out[f"{name}_resolved"] = 1.0 if a >= MIN_COUNT else 0.0
    return out


def misfit(stats: dict, unit: float) -> float:
    """The RMS over the resolved bins of log(render / real) count density, in units of `unit`
    (NaN when no bin is resolved). Half a piece per bin is added to both so an empty render bin
    is a finite miss."""
    terms = []
    n_body = stats.get("body_px", 0.0)
    pseudo = 0.5 * 1e4 / n_body if n_body > 0 else 0.0
    for lo, hi in BINS_PX:
        name = bin_name(lo, hi)
        if stats.get(f"{name}_resolved", 0.0) == 1.0:
            a, b = stats[f"{name}_real"], stats[f"{name}_render"]
            terms.append(np.log((b + pseudo) / (a + pseudo)) / unit)
    return float(np.sqrt(np.mean(np.square(terms)))) if terms else float("nan")
