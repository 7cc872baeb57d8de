"""One real frame against one render of its view: the scores compare and refine both report.

Both images [v, u] on the real frame's grid once registered, (u, v) = (column, row) px:
1. Registration (register.py, `motion`; or none): W maps render pixels to real ones. The render,
   its true silhouette (masks/ > 0) and its shadow truth (shadow/, within the silhouette) are
   resampled through it (cubic B-spline for the image, nearest for the masks). `valid`: the
   real pixels whose source lies inside the render (one pixel margin); the render is 0 outside.
2. The same rule segments both images within `valid` (segment.py: sky, silhouette, dark).
3. The region, the one over which every brightness score is taken:
       region = valid & (real rule silhouette | render rule silhouette | render true silhouette)
   (without truth, the two rule silhouettes): the overlap of the body in either image, plus a
   margin of sky only where one image shows body and the other does not.
4. Over the region: real = gain x render + offset by least squares (similarity.linear_fit);
   `ncc`: Pearson's correlation of the real frame and the registered render (a linear fit
   changes nothing, so an anticorrelated pair stays negative); `ssim` of the real frame and the
   fitted render; `residual`: real - gain render - offset at the region's pixels (refine's cost).
5. Silhouettes, over `valid`: `iou` the rule on both images; `iou_truth` the real rule against
   the true silhouette; `rule_silhouette_iou_render` the rule on the render against its truth.
6. Shadows, within `body`: the registered true silhouette (an unlit limb looks like sky in any
   one image, so the render's truth says where the body is), or without truth the union of the
   two rule silhouettes. `real_dark` / `render_dark`: pixels of `body` below each image's rule
   shadow threshold. `shadow_iou_rule`: real_dark against render_dark; with shadow truth,
   `shadow_iou`: real_dark against it, `lit_iou`: the complements,
   `rule_shadow_iou_render`: render_dark against it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import register as reg_mod
from . import segment, similarity


@dataclass
class RenderImages:
    """A render of the view on its own grid [v, u]: its image (I/F, or DN) and, where the render
    has them, its truth masks."""
    image: np.ndarray
    principal_point_px: tuple[float, float]    # (cx, cy): the registration's centre
    mask: np.ndarray | None = None              # bool: the body's true silhouette (masks/ > 0)
    shadow: np.ndarray | None = None            # bool: shadow/ truth (surface in view, unlit)
    depth: np.ndarray | None = None             # float: depth/ truth, km along each pixel's ray (NaN: sky)


@dataclass(frozen=True)
class EvaluationOptions:
    motion: str = "translation"         # translation | euclidean | similarity (register.py)
    register: bool = True               # False: the identity warp (the nominal pose as it is)
    shadow_fraction: float = 0.05       # the segmentation rule's shadow threshold (segment.py)
    scores: bool = True                 # False: registration, fit, NCC and residual only (fast)


@dataclass
class Evaluation:
    """Everything one evaluation computed, on the real frame's grid (module steps 1-6)."""
    registration: reg_mod.Registration
    valid: np.ndarray
    region: np.ndarray
    render_warped: np.ndarray           # the registered render, 0 outside `valid`
    mask: np.ndarray                    # the registered true silhouette (all False without truth)
    shadow: np.ndarray | None           # the registered shadow truth within `mask`; None without
    fit: similarity.Fit
    fitted: np.ndarray                  # gain x render_warped + offset
    residual: np.ndarray                # real - fitted at the region's pixels
    ncc: float
    seg_real: segment.Segmentation | None = None
    seg_render: segment.Segmentation | None = None
    body: np.ndarray | None = None
    real_dark: np.ndarray | None = None
    render_dark: np.ndarray | None = None
    ssim: float = float("nan")
    iou: float = float("nan")
    iou_truth: float = float("nan")
    rule_silhouette_iou_render: float = float("nan")
    shadow_iou: float = float("nan")
    shadow_iou_rule: float = float("nan")
    lit_iou: float = float("nan")
    rule_shadow_iou_render: float = float("nan")

    @property
    def misfit(self) -> float:
        """1 - NCC (2 where there is none): what refine lowers."""
        return 1.0 - self.ncc if np.isfinite(self.ncc) else 2.0

    def fraction_of_body(self, pixels: np.ndarray) -> float:
        """The share of `body` that `pixels` cover."""
        return float((pixels & self.body).sum() / max(self.body.sum(), 1))


def _to_real_grid(image: np.ndarray, reg: reg_mod.Registration, nearest: bool = False, fill=0.0) -> np.ndarray:
    if reg.motion == "none":
        return np.nan_to_num(np.asarray(image, np.float64))
    return reg_mod.warp_to_real(image, reg, nearest=nearest, fill=fill)


def evaluate(real: np.ndarray, render: RenderImages, opts: EvaluationOptions, region: np.ndarray | None = None,
             initial: np.ndarray | None = None) -> Evaluation:
    """The module's steps 1-6 for `real` (float [v, u], no NaN, the render's size) against
    `render`. `region` fixes the region (refine's derivatives: the same pixels across trials);
    `initial` starts the registration from a warp."""
    if real.shape != render.image.shape:
        raise ValueError(f"real {real.shape} and render {render.image.shape} differ in size")
    if opts.register:
        reg = reg_mod.register(real, render.image, render.principal_point_px, opts.motion, initial=initial)
    else:
        reg = reg_mod.identity_registration()
    valid = reg_mod.valid_area(real.shape, reg)
    warped = np.where(valid, _to_real_grid(render.image, reg), 0.0)
    has_truth = render.mask is not None
    mask = (_to_real_grid(render.mask.astype(np.float32), reg, nearest=True) > 0) if has_truth \
        else np.zeros(real.shape, bool)
    shadow = (_to_real_grid(render.shadow.astype(np.float32), reg, nearest=True) > 0) & mask \
        if render.shadow is not None else None
    seg_real = seg_render = None
    if opts.scores or region is None:
        seg_real = segment.segment(real, opts.shadow_fraction, valid)
        seg_render = segment.segment(np.where(valid, warped, np.nan), opts.shadow_fraction, valid)
    if region is None:
        region = valid & (seg_real.silhouette | seg_render.silhouette | mask)
    fit = similarity.linear_fit(real, warped, region)
    fitted = fit.gain * warped + fit.offset
    residual = real[region] - fitted[region] if np.isfinite(fit.gain) else real[region] * 0 + 1e9
    ev = Evaluation(reg, valid, region, warped, mask, shadow, fit, fitted, residual,
                    similarity.ncc(real, warped, region), seg_real, seg_render)
    if opts.scores:
        _silhouettes_and_shadows(ev, real, has_truth)
    return ev


def _silhouettes_and_shadows(ev: Evaluation, real: np.ndarray, has_truth: bool):
    valid, seg_real, seg_render = ev.valid, ev.seg_real, ev.seg_render
    ev.ssim = similarity.ssim(real, ev.fitted, ev.region)
    ev.iou = segment.iou(seg_real.silhouette, seg_render.silhouette, valid)
    ev.iou_truth = segment.iou(seg_real.silhouette, ev.mask, valid)
    ev.rule_silhouette_iou_render = segment.iou(seg_render.silhouette, ev.mask, valid)
    ev.body = valid & (ev.mask if has_truth else (seg_real.silhouette | seg_render.silhouette))
    ev.real_dark = ev.body & (real < seg_real.shadow_threshold)
    ev.render_dark = ev.body & (ev.render_warped < seg_render.shadow_threshold)
    ev.shadow_iou_rule = segment.iou(ev.real_dark, ev.render_dark, ev.body)
    if ev.shadow is not None:
        ev.shadow_iou = segment.iou(ev.real_dark, ev.shadow, ev.body)
        ev.lit_iou = segment.iou(ev.body & ~ev.real_dark, ev.body & ~ev.shadow, ev.body)
        ev.rule_shadow_iou_render = segment.iou(ev.render_dark, ev.shadow, ev.body)
