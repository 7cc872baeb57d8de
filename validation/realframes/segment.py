"""Sky, silhouette, lit surface and shadow of an image, by one documented rule applied alike to
a real frame and to a render (so that the comparison is like with like).

Image [v, u], any linear unit (DN or I/F); masks are bool [v, u].

1. Dark level b and noise s, from a 4 px frame along the image border: s from differences of
   neighbouring pixels along it (1.4826 MAD / sqrt 2, which a smooth gradient or a few edges do
   not inflate); b the median of its pixels within max(4 s, 1 % of the range to the image's 99th
   percentile) of its 2nd percentile (the sky where the border shows sky, the shadow floor where
   the body fills the frame).
2. Sky: the pixels at most b + max(5 s, 1 % of (99th percentile - b)) that connect to the image
   border (8-connected). Silhouette: the rest, without specks smaller than max(20 px, 0.5 % of
   the largest piece) (stars, hot pixels, cosmic rays). A body that fills the frame has no sky:
   its whole frame is silhouette. So does a border whose noise s is surface texture, not a sky's
   (5 s at least 25 % of the 99th percentile - b: a real sky's noise is a few DN of thousands);
   its b is then the frame's 0.5th percentile, the shadow floor. Otherwise a shadow at the sky's
   level that reaches the border cannot be told from sky in one frame: it counts as sky (on both
   images alike).
   Glow: a real camera's stray light can spread a glow of a few % of the body's brightness tens
   of px beyond a sharp lit limb (ONC-T's L2a frames of Ryugu: 2-2.4 % of the range 3-6 px out,
   still 1 % at 30 px), and a threshold at 1 % of the range then follows the glow, not the limb
   (the silhouette 7 % too wide). Looked for only where the body lies inside the frame (98 % of
   the border ring sky): where terrain reaches the border, dim terrain beside lit terrain (67P's
   NavCam frame) is no glow. G is the median excess over b of the pixels 3-6 px outside the
   lit limb (the boundary of the pixels above b + 25 % of the range, where a pixel within 3 px
   is above half of it). Where G reaches 1 % of the range, the sky threshold is raised to
   b + 2 G, where the limb's own profile is steep. A render (sky exactly b) and a camera without
   such a glow (Bennu MapCam: G 0.7 %) keep the rule above.
3. Shadow (dark): pixels fainter than b + f (95th percentile of the silhouette - b), with
   f = `shadow_fraction` (0.05 by default). A fraction of the bright end rather than Otsu on a
   log stretch: Otsu needs two modes, and a mostly lit frame has one (it would split the lit
   surface into bright and dim). Surface lit at grazing incidence (below ~5 % of the brightest)
   counts as shadow by this rule; on renders of 67P and of the default body the rule's dark
   pixels within the true silhouette match the shadow truth to IoU 0.95 and 0.87 (the report's
   `rule_shadow_iou_render` gives it for every comparison). `shadow` = silhouette and dark;
   evaluate.py scores the dark pixels within the render's true silhouette instead, because an
   unlit limb is sky to any rule that sees one image.
4. Lit: silhouette and not shadow.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

BORDER_PX = 4
TEXTURED_BORDER = 0.25   # 5 s at least this share of the range: the border is surface (step 2)
GLOW_SHARP = 0.25        # the sharp silhouette the glow is measured outside: b + this share of the range
GLOW_LIT = 0.5           # its lit limb: a pixel within 3 px above this share of the range
GLOW_RING_PX = (3.0, 6.0)  # where outside the lit limb the glow is measured, px
GLOW_MIN = 0.01          # a glow below this share of the range leaves the rule as it is
GLOW_BORDER_SKY = 0.98   # the glow is looked for where this share of the border ring is sky


@dataclass
class Segmentation:
    level: float            # dark level b (sky or shadow floor), image units
    noise: float            # noise sigma of the dark border pixels, image units
    sky_threshold: float
    shadow_threshold: float
    silhouette: np.ndarray
    lit: np.ndarray
    shadow: np.ndarray
    has_sky: bool
    sky: np.ndarray | None = None   # step 2's sky (border-connected, at most sky_threshold)
    glow_raised: bool = False       # step 2's glow raised the sky threshold


def border_ring(image: np.ndarray, px: int = BORDER_PX) -> np.ndarray:
    ring = np.zeros(image.shape, bool)
    ring[:px, :] = ring[-px:, :] = ring[:, :px] = ring[:, -px:] = True
    return ring


def dark_level(image: np.ndarray, valid: np.ndarray | None = None) -> tuple[float, float]:
    """(b, s) of step 1: the dark level and noise sigma, image units."""
    ring = border_ring(image)
    if valid is not None:
        ring &= valid
        if ring.sum() < 16:  # the valid area's own edge
            er = cv2.erode(valid.astype(np.uint8), np.ones((2 * BORDER_PX + 1,) * 2, np.uint8)) > 0
            ring = valid & ~er
    vals = image[ring & np.isfinite(image)]
    if vals.size == 0:
        finite = image[np.isfinite(image)]
        return (float(finite.min()) if finite.size else 0.0), 0.0
    # Noise: neighbouring-pixel differences along the ring, rows and columns (the few that
    # straddle an edge do not move a median).
    diffs = []
    pairs = ((image[:, :-1], image[:, 1:], ring[:, :-1] & ring[:, 1:]),
             (image[:-1, :], image[1:, :], ring[:-1, :] & ring[1:, :]))
    for a, c, r in pairs:
        d = (a - c)[r]
        diffs.append(d[np.isfinite(d)])
    d = np.concatenate(diffs)
    s = float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)) if d.size > 8 else 0.0
    # Level: the median of the dark cluster (within 4 sigma, or 1 % of the image's range, of the
    # 2nd percentile: a noise-free render has s = 0, and resampling rings around its zero sky).
    b0 = float(np.percentile(vals, 2))
    finite = image[np.isfinite(image)] if valid is None else image[valid & np.isfinite(image)]
    span = float(np.percentile(finite, 99)) - b0 if finite.size else 0.0
    b = float(np.median(vals[vals <= b0 + max(4 * s, 0.01 * max(span, 0.0))]))
    return b, s


def _drop_specks(mask: np.ndarray) -> np.ndarray:
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return mask
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep_min = max(20, 0.005 * areas.max())
    keep = np.zeros(n, bool)
    keep[1:] = areas >= keep_min
    return keep[lab]


def _sky(filled: np.ndarray, valid: np.ndarray, sky_thr: float) -> np.ndarray:
    """Step 2's sky: pixels at most `sky_thr` connected to the border or the valid area's edge."""
    dark = (filled <= sky_thr) & valid
    n, lab = cv2.connectedComponents(dark.astype(np.uint8), connectivity=8)
    touching = np.unique(np.concatenate([lab[:BORDER_PX].ravel(), lab[-BORDER_PX:].ravel(),
                                         lab[:, :BORDER_PX].ravel(), lab[:, -BORDER_PX:].ravel()]))
    # The valid area's own edge counts as the border (a registered, shifted pair).
    edge = valid & ~(cv2.erode(valid.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    touching = np.union1d(touching, np.unique(lab[edge]))
    touching = touching[touching > 0]
    return np.isin(lab, touching) & dark


def limb_glow(filled: np.ndarray, valid: np.ndarray, b: float, span: float) -> float:
    """Step 2's glow G: the median excess over b of the valid pixels 3-6 px outside the lit limb
    of the sharp silhouette (image units; 0 where there is no lit limb)."""
    if span <= 0:
        return 0.0
    sharp = _drop_specks(valid & ~_sky(filled, valid, b + GLOW_SHARP * span))
    outside = ~sharp
    if not sharp.any() or not outside.any():
        return 0.0
    dist, lab = cv2.distanceTransformWithLabels(outside.astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    # The brightness of each outside pixel's nearest silhouette pixel, as its 7 x 7 maximum (a
    # limb blurred by a PSF core is lit a few px in).
    lit = cv2.dilate(np.where(sharp, filled, b).astype(np.float32), np.ones((7, 7), np.uint8))
    ys, xs = np.nonzero(sharp)
    by_label = np.zeros(int(lab.max()) + 1, np.float32)
    by_label[lab[ys, xs]] = lit[ys, xs]
    ring = outside & valid & (dist >= GLOW_RING_PX[0]) & (dist <= GLOW_RING_PX[1]) \
        & (by_label[lab] >= b + GLOW_LIT * span)
    return float(np.median(filled[ring]) - b) if ring.any() else 0.0


def segment(image: np.ndarray, shadow_fraction: float = 0.05, valid: np.ndarray | None = None) -> Segmentation:
    """Steps 1-4 of the module rule; `valid` limits everything to a part of the frame (the
    overlap of a registered pair)."""
    img = np.where(np.isfinite(image), image, np.nan)
    valid = np.isfinite(img) if valid is None else (valid & np.isfinite(img))
    b, s = dark_level(np.where(valid, img, np.nan), valid)
    filled = np.where(valid, img, b)
    p99 = float(np.percentile(filled[valid], 99)) if valid.any() else b
    sky_thr = b + max(5 * s, 0.01 * max(p99 - b, 0.0))
    glow_raised = False
    if 5 * s >= TEXTURED_BORDER * max(p99 - b, 0.0) and s > 0:
        # The border's pixel-to-pixel spread is surface texture, not a sky's noise: the body
        # fills the frame, and its dark level is the shadow floor.
        b = float(np.percentile(filled[valid], 0.5)) if valid.any() else b
        sky_thr = b
        sky = np.zeros_like(valid)
        silhouette = valid.copy()
    else:
        sky = _sky(filled, valid, sky_thr)
        # The glow is looked for only around a body wholly inside the frame (its border all sky):
        # where terrain reaches the border, the dim terrain beside lit terrain is no glow.
        ring = border_ring(filled) & valid
        if ring.any() and np.count_nonzero(sky & ring) >= GLOW_BORDER_SKY * np.count_nonzero(ring):
            glow = limb_glow(filled, valid, b, p99 - b)
            if glow >= GLOW_MIN * (p99 - b) and b + 2 * glow > sky_thr:
                sky_thr, glow_raised = b + 2 * glow, True
                sky = _sky(filled, valid, sky_thr)
        silhouette = _drop_specks(valid & ~sky)
    if silhouette.any():
        p95 = float(np.percentile(filled[silhouette], 95))
    else:
        p95 = b
    shadow_thr = b + shadow_fraction * max(p95 - b, 0.0)
    shadow = silhouette & (filled < shadow_thr)
    return Segmentation(b, s, sky_thr, shadow_thr, silhouette, silhouette & ~shadow, shadow, bool(sky.any()),
                        sky, glow_raised)


def glow_free(image: np.ndarray) -> np.ndarray:
    """The frame with its sky set to the dark level b where step 2's glow raised the sky
    threshold, else the frame itself (the same array). For a frame about to be binned or
    resampled: binning spreads the glow into the limb's pixels, where the rule at the smaller
    size can no longer tell it from the body (ONC-T at 256 px: G 0.9 % of the range 3-6 px out)."""
    seg = segment(image)
    return np.where(seg.sky, seg.level, image) if seg.glow_raised else image


def iou(a: np.ndarray, b: np.ndarray, where: np.ndarray | None = None) -> float:
    """Intersection over union of two masks (within `where`); nan when both are empty."""
    if where is not None:
        a, b = a & where, b & where
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else float("nan")
