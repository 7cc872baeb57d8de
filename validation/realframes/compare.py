"""`python3 -m validation compare REAL... DIR`: real frames against the frames of a render folder.

Per pair (REAL k against the k-th selected frame of DIR, or `--frames`), on the real frame's
pixel grid, (u, v) = (column, row) px:
1. The real frame is read (reader.py: a raster, e.g. the DIR/NNNNNN.exr of `regolith import
   --image-out`) and, if its size differs, resampled to the render's, which is printed and
   recorded (`real_size`, `resampled` in the report, a note in the summary). A resampling
   that changes the aspect ratio (the two axes scaled by factors more than a pixel apart, as
   a render of another camera's grid) is refused (exit 2) unless `--allow-aspect-change`:
   `regolith import` writes the camera of the grid the product stores, so a render of its
   fragment has the real frame's size. The render is taken in I/F (render_folder.Render.i_over_f).
2. evaluate() (evaluate.py, the same as refine's): registration, the segmentation rule on both
   images, the one region, the brightness fit and the scores. Report columns:
   - `shift_u_px`, `shift_v_px`, `shift_px`, `shift_deg` (and per axis), `rotation_deg`, `scale`:
     where the real content lies relative to the render (register.py);
   - `iou`: silhouette IoU, the rule on both images; `iou_truth`: the real rule against the
     render's true silhouette (masks/); `lit_iou`: the real rule's lit surface against the
     render's truly lit surface (masks/ and not shadow/);
   - `shadow_iou`: within the render's true silhouette (masks/, registered), the real frame's
     dark pixels (the rule's shadow threshold) against the render's shadow truth (shadow/);
     `shadow_iou_rule`: the same with the rule on the render's image; the shadow fraction of
     each; `rule_shadow_iou_render` and `rule_silhouette_iou_render`: the rule on the render
     against its own truth (how far the rule itself errs);
   - `gain`, `offset`, `fit_rms`, `ncc`, `ssim` over evaluate()'s region (inside either
     silhouette, within the overlap) after real = gain x render + offset;
   - limb: the real lit limb extracted by the validation's own limb code (truthscore.limb:
     Sun-ward scan lines, Zernike edges) against the render's limbs/ truth moved through W:
     `limb_points`, `limb_matched` (within `match_px`), `limb_bias_px`, `limb_sigma_px`,
     `limb_dist_px` (median distance of every extracted point to the true lit limb);
     empty where the real frame shows no sky;
   - texture, after white noise is added to the render to match the real frame's noise sigma
     (`noise_sigma_real`, `noise_sigma_render` before, `noise_added`; `--no-noise-match`
     keeps the render as it is): `hist_w1_sigma`, `std_ratio`, `psd_slope_real`, `psd_slope_render`,
     `hf_power_ratio`, `keypoint_density_real`, `keypoint_density_render` (ORB detections per
     10^4 body px) and the same for SIFT (similarity.texture);
   - boulder counts: `boulder_density_<lo>_<hi>px_real|render` (shadow pieces per 10^4 body px
     by size, the same rule on both images) and `..._resolved` (boulders.py).
3. Figures: real | render | difference, a blink GIF, an overlay of the outlines, histograms
   and power spectra (compare_plots.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..geometry import sun_image_direction
from ..render_folder import Render
from ..truthscore import limb as limb_mod
from ..truthscore.outline import Outline
from ..truthscore.score import score_limb
from . import boulders, reader, register as reg_mod, segment, similarity
from .evaluate import Evaluation, EvaluationOptions, RenderImages, evaluate


@dataclass
class CompareOptions:
    motion: str = "translation"         # translation | euclidean | similarity
    register: bool = True               # False: compare at the nominal pose
    shadow_fraction: float = 0.05
    orientation: str = "auto"
    real_unit: str | None = None
    match_px: float = 2.0
    figures: bool = True
    match_noise: bool = True            # raise the render's noise to the real frame's for the texture
    allow_aspect_change: bool = False   # resample a real frame of another aspect ratio to the render's

    def evaluation(self) -> EvaluationOptions:
        return EvaluationOptions(motion=self.motion, register=self.register, shadow_fraction=self.shadow_fraction)


@dataclass
class FrameComparison:
    """Everything one comparison computed, for the report row and the figures (real grid)."""
    row: dict
    real: np.ndarray
    evaluation: Evaluation
    limb_points: limb_mod.LimbPoints | None = None
    truth: pd.DataFrame | None = None
    psd: tuple | None = None
    notes: list[str] = field(default_factory=list)


def render_images(render: Render, frame: int, notes: list[str]) -> RenderImages:
    """The render's frame in I/F (DN where it gives no full scale), its silhouette and shadow
    truth, as evaluate() takes them."""
    image = render.i_over_f(frame)
    if image is None:
        image = render.image(frame)
        notes.append("the render gives no full scale: compared in its DN, gain is real units per DN")
    if image is None:
        raise reader.BadRealFrame(f"{render.path}: frame {frame} has no image")
    classes = render.mask(frame)
    shadow = render.shadow(frame)
    if shadow is None:
        notes.append("no shadow/ folder in the render: shadow truth scores skipped")
    return RenderImages(image, (render.K[0, 2], render.K[1, 2]), None if classes is None else classes > 0, shadow)


def aspect_changes(shape: tuple[int, int], width: int, height: int) -> bool:
    """Whether resampling a (rows, columns) image to width x height scales its two axes by
    factors more than a pixel apart (whole bins, 537 x 244 to 268 x 122, do not)."""
    sx, sy = width / shape[1], height / shape[0]
    return abs(sx / sy - 1.0) > 1.0 / min(width, height, shape[0], shape[1]) + 1e-12


def real_on_render_grid(real: np.ndarray, width: int, height: int, notes: list[str] | None = None,
                        allow_aspect_change: bool = True, what: str = "real frame") -> np.ndarray:
    """The real frame at the render's size, its non-finite pixels set to its median. A
    resampling is said in `notes`; one that changes the aspect ratio raises BadRealFrame
    unless `allow_aspect_change`. A stray-light glow beyond the limb is set to the sky's level
    first (segment.glow_free): fits bin the frame, and binning hides the glow from the rule."""
    real = segment.glow_free(real)
    if real.shape != (height, width):
        change = aspect_changes(real.shape, width, height)
        if change and not allow_aspect_change:
            raise reader.BadRealFrame(
                f"{what} is {real.shape[1]} x {real.shape[0]} px, the render {width} x {height}: resampling it "
                f"would change the aspect ratio ({real.shape[1] / real.shape[0]:.4f} to {width / height:.4f}), "
                "i.e. compare it on another camera's grid. Render the camera of the grid the frame stores "
                "(the fragment regolith import writes beside its CSV), or give --allow-aspect-change")
        if notes is not None:
            notes.append(f"{what} {real.shape[1]} x {real.shape[0]} resampled to the render's {width} x {height}"
                         + (" (aspect ratio changed: --allow-aspect-change)" if change else ""))
        real = reader.resample_to(real, width, height)
    return np.where(np.isfinite(real), real, np.nanmedian(real))


def compare_frame(real: reader.RealFrame, render: Render, frame: int, opts: CompareOptions) -> FrameComparison:
    notes = list(real.notes)
    images = render_images(render, frame, notes)
    height, width = images.image.shape
    real_image = real_on_render_grid(real.image, width, height, notes, opts.allow_aspect_change,
                                     f"real frame {real.path.name}")
    resampled = real.image.shape != (height, width)
    ev = evaluate(real_image, images, opts.evaluation())
    reg = ev.registration
    if reg.note:
        notes.append(reg.note)
    shift_u_deg, shift_v_deg, shift_deg = reg_mod.shift_deg(render.K, reg.shift_u_px, reg.shift_v_px)
    frame_row = render.row(frame)
    row = {
        "frame": int(frame), "real": real.path.name, "real_unit": real.unit, "orientation": real.orientation,
        "real_size": f"{real.image.shape[1]}x{real.image.shape[0]}", "resampled": bool(resampled),
        "phase_deg": float(frame_row["phase_deg"]), "range_km": float(frame_row["range_km"]),
        "shift_u_px": reg.shift_u_px, "shift_v_px": reg.shift_v_px,
        "shift_px": float(np.hypot(reg.shift_u_px, reg.shift_v_px)),
        "shift_u_deg": shift_u_deg, "shift_v_deg": shift_v_deg, "shift_deg": shift_deg,
        "rotation_deg": reg.rotation_deg, "scale": reg.scale, "motion": reg.motion,
        "ecc": reg.ecc, "phase_response": reg.phase_response,
        "iou": ev.iou, "iou_truth": ev.iou_truth, "ncc": ev.ncc, "ssim": ev.ssim,
        "gain": ev.fit.gain, "offset": ev.fit.offset, "fit_rms": ev.fit.rms,
        "overlap_px": int(ev.region.sum()), "real_has_sky": ev.seg_real.has_sky,
        "real_dark_level": ev.seg_real.level, "real_noise": ev.seg_real.noise,
        "rule_silhouette_iou_render": ev.rule_silhouette_iou_render,
        "shadow_iou_rule": ev.shadow_iou_rule,
        "shadow_fraction_real": ev.fraction_of_body(ev.real_dark),
        "shadow_fraction_render_rule": ev.fraction_of_body(ev.render_dark),
    }
    if ev.shadow is not None:
        row["shadow_iou"] = ev.shadow_iou
        row["lit_iou"] = ev.lit_iou
        row["shadow_fraction_render"] = ev.fraction_of_body(ev.shadow)
        row["rule_shadow_iou_render"] = ev.rule_shadow_iou_render
    tex = similarity.texture(real_image, ev.fitted, ev.region & ev.seg_real.silhouette, opts.match_noise)
    psd = tex.pop("_psd")
    row.update(tex)
    row.update(boulders.densities(ev.real_dark, ev.render_dark, ev.body))
    comparison = FrameComparison(row, real_image, ev, psd=psd, notes=notes)
    _limb(comparison, render, frame, opts)
    return comparison


def _limb(comparison: FrameComparison, render: Render, frame: int, opts: CompareOptions):
    """The real lit limb (the validation's own extraction: Sun-ward scan lines, Zernike edges)
    against the render's limbs/ truth moved through the registration."""
    row, ev = comparison.row, comparison.evaluation
    reg, seg = ev.registration, ev.seg_real
    truth = render.limb_truth(frame)
    if truth is None or not len(truth) or not seg.has_sky:
        row["limb_points"] = 0
        return
    tu, tv = reg.apply(truth["u"].to_numpy(float), truth["v"].to_numpy(float))
    truth = truth.copy()
    truth["u"], truth["v"] = tu, tv
    comparison.truth = truth
    pose = render.pose(frame)
    cu, cv_ = reg.apply(float(render.row(frame)["com_u"]), float(render.row(frame)["com_v"]))
    sun_dir, _ = sun_image_direction(render.K, pose.centre_cam_km, pose.sun_dir_cam)
    if sun_dir is not None:
        d = reg.warp[:, :2] @ sun_dir
        sun_dir = d / np.linalg.norm(d)
    pts = limb_mod.extract(comparison.real, seg.silhouette, (float(cu), float(cv_)), sun_dir, seg.level,
                           max(seg.noise, 1e-12), limb_mod.LimbOptions(refine="zernike"))
    comparison.limb_points = pts
    row["limb_points"] = len(pts)
    if not len(pts):
        return
    stats, _, _ = score_limb(pts, truth, row["phase_deg"], opts.match_px)
    for k in ("limb_matched", "limb_bias_px", "limb_sigma_px"):
        if k in stats:
            row[k] = stats[k]
    outline = Outline.from_truth(truth)
    dist, _ = outline.nearest(np.stack([pts.u, pts.v], axis=1), outline.lit & ~outline.border)
    if np.isfinite(dist).any():
        row["limb_dist_px"] = float(np.median(np.abs(dist[np.isfinite(dist)])))


COLUMNS = ["frame", "real", "real_size", "resampled", "shift_u_px", "shift_v_px", "shift_px", "shift_u_deg", "shift_v_deg", "shift_deg",
           "rotation_deg", "scale", "iou", "iou_truth", "lit_iou", "shadow_iou", "shadow_iou_rule", "ncc", "ssim",
           "gain", "offset", "fit_rms", "limb_points", "limb_matched", "limb_bias_px", "limb_sigma_px",
           "limb_dist_px", "shadow_fraction_real", "shadow_fraction_render", "shadow_fraction_render_rule",
           "rule_silhouette_iou_render", "rule_shadow_iou_render", "hist_w1_sigma", "std_ratio",
           "psd_slope_real", "psd_slope_render", "hf_power_ratio", "noise_sigma_real", "noise_sigma_render",
           "noise_added", "keypoint_density_real",
           "keypoint_density_render", "keypoint_density_sift_real", "keypoint_density_sift_render"] + [
               f"{boulders.bin_name(lo, hi)}_{side}" for lo, hi in boulders.BINS_PX
               for side in ("real", "render", "resolved")]


def ordered(df: pd.DataFrame) -> pd.DataFrame:
    first = [c for c in COLUMNS if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]


def pairs_of(reals: list[Path], render: Render, frames: list[int] | None) -> list[tuple[Path, int]]:
    """REAL k against frame k of the selection (all frames, or `frames`); one real frame against
    several frames is allowed (the same real image each time)."""
    ids = render.frame_ids() if frames is None else frames
    missing = [f for f in ids if f not in set(render.frame_ids())]
    if missing:
        raise reader.BadRealFrame(f"{render.path}: frames {missing[:10]} not in frames.csv")
    if len(reals) == 1:
        return [(reals[0], f) for f in (ids if frames is not None else ids[:1])]
    if len(reals) != len(ids):
        raise reader.BadRealFrame(f"{len(reals)} real frames for {len(ids)} render frames: give as many "
                                     "of each, or --frames")
    return list(zip(reals, ids))


def one_line(df: pd.DataFrame) -> str:
    def mean(c):
        return float(df[c].mean()) if c in df and df[c].notna().any() else float("nan")
    return (f"compare: {len(df)} frame(s): iou {mean('iou'):.3f}, ncc {mean('ncc'):.3f}, ssim {mean('ssim'):.3f}, "
            f"shadow_iou {mean('shadow_iou'):.3f}, gain {mean('gain'):.4g}, "
            f"shift ({mean('shift_u_px'):.2f}, {mean('shift_v_px'):.2f}) px = {mean('shift_deg'):.4f} deg")


def summary_markdown(render: Render, df: pd.DataFrame, notes: list[str], figures: list[Path],
                     opts: CompareOptions, argv: list[str] | None) -> str:
    def fmt(x, nd=3):
        if isinstance(x, (float, np.floating)):
            return "" if not np.isfinite(x) else f"{x:.{nd}f}"
        return str(x)
    lines = [f"# Real frames against {render.path}", ""]
    if argv is not None:
        lines += ["    python3 -m validation " + " ".join(argv), ""]
    cols = [c for c in ("frame", "real", "shift_u_px", "shift_v_px", "shift_deg", "rotation_deg", "iou",
                        "iou_truth", "shadow_iou", "ncc", "ssim", "gain", "limb_dist_px") if c in df]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(fmt(r[c], 4 if c in ("shift_deg", "rotation_deg") else 3) for c in cols) + " |")
    tex = [c for c in ("shadow_fraction_real", "shadow_fraction_render", "rule_shadow_iou_render",
                       "rule_silhouette_iou_render", "hist_w1_sigma", "std_ratio", "psd_slope_real",
                       "psd_slope_render", "hf_power_ratio", "keypoint_density_real",
                       "keypoint_density_render") if c in df]
    lines += ["", "Shadows, the rule's own error on the render, and texture:", "",
              "| frame | " + " | ".join(tex) + " |", "|" + "---|" * (len(tex) + 1)]
    for _, r in df.iterrows():
        lines.append(f"| {r['frame']} | " + " | ".join(fmt(r[c]) for c in tex) + " |")
    lines += ["", "## How", "",
              f"- Registration: phase correlation then ECC, motion `{opts.motion}`" if opts.register
              else "- Not registered (nominal pose): shifts are 0 by construction",
              "  (shift = where the real content lies relative to the render, at the principal point; "
              "deg = atan(shift / f)).",
              f"- Segmentation (both images alike): dark level = 2nd percentile of a 4 px border frame; "
              f"sky = border-connected pixels below it + max(5 sigma, 1 % of the range); dark = "
              f"below {opts.shadow_fraction:g} of the silhouette's 95th percentile (above the dark level).",
              "- `iou`: rule on both; `iou_truth`: real rule vs the render's masks/; `shadow_iou`: the real "
              "frame's dark pixels within the render's true silhouette vs its shadow/ truth.",
              "- NCC and SSIM (skimage, Gaussian sigma 1.5) over the overlap after real = gain x render + offset;"
              " the render in I/F, so `gain` is the I/F scale when the real frame is in I/F.", ""]
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in dict.fromkeys(notes)] + [""]
    if figures:
        lines += ["## Figures", ""] + [f"![{p.name}]({p.name})" if p.suffix != ".gif" else f"- [{p.name}]({p.name})"
                                      for p in figures] + [""]
    return "\n".join(lines)


def run(reals: list[Path], render: Render, frames: list[int] | None, opts: CompareOptions, out: Path,
        log=print, argv: list[str] | None = None, peers: list[Path] | None = None) -> pd.DataFrame:
    """Compares every pair, writes out/report.csv, summary.md and the figures (and, with peers,
    peer.csv); returns the report."""
    from . import compare_plots
    out.mkdir(parents=True, exist_ok=True)
    rows, notes, figures = [], [], []
    cache: dict[Path, reader.RealFrame] = {}
    for real_path, f in pairs_of(reals, render, frames):
        if real_path not in cache:
            cache[real_path] = reader.read(real_path, opts.orientation, opts.real_unit)
        log(f"comparing {real_path.name} with frame {f} ...")
        comparison = compare_frame(cache[real_path], render, f, opts)
        for n in comparison.notes:
            if " resampled to the render's " in n:
                log(f"  {n}")
        rows.append(comparison.row)
        notes.extend(comparison.notes)
        if opts.figures:
            figures.extend(compare_plots.all_figures(comparison, out))
    df = ordered(pd.DataFrame(rows))
    df.to_csv(out / "report.csv", index=False, float_format="%.6f")
    text = summary_markdown(render, df, notes, figures, opts, argv)
    if peers:
        pr = peer_rows(reals, peers, render, frames, opts)
        pr.to_csv(out / "peer.csv", index=False, float_format="%.6f")
        cols = ["peer", "against", "shift_u_px", "shift_v_px", "iou", "ncc", "ssim", "shadow_iou_rule", "gain"]
        text += "\n".join(["## A peer's render of the same view (peer.csv)", "",
                           "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
                          + ["| " + " | ".join(f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in cols)
                             + " |" for _, r in pr.iterrows()]
                          + ["", "Scores as above; `shadow_iou_rule`: the rule's dark pixels of both images "
                             "within the union of their silhouettes (a peer gives no shadow truth).", ""])
    (out / "summary.md").write_text(text)
    return df


# --- a peer's render of the same view -------------------------------------------------------------
def compare_images(real: np.ndarray, other: np.ndarray, centre_uv, opts: CompareOptions,
                   what: str = "peer image") -> dict:
    """Two images with no truth behind either (a peer's render against the real frame):
    evaluate() as for compare_frame, with the shadows scored by the rule on both images
    (`shadow_iou_rule`) within the union of the two silhouettes."""
    height, width = real.shape
    real = np.where(np.isfinite(real), real, np.nanmedian(real))
    other = real_on_render_grid(other, width, height, None, opts.allow_aspect_change, what)
    ev = evaluate(real, RenderImages(other, tuple(centre_uv)), opts.evaluation())
    reg = ev.registration
    return {"shift_u_px": reg.shift_u_px, "shift_v_px": reg.shift_v_px,
            "shift_px": float(np.hypot(reg.shift_u_px, reg.shift_v_px)),
            "iou": ev.iou, "ncc": ev.ncc, "ssim": ev.ssim, "shadow_iou_rule": ev.shadow_iou_rule,
            "gain": ev.fit.gain, "overlap_px": int(ev.region.sum())}


def peer_rows(reals: list[Path], peers: list[Path], render: Render, frames: list[int] | None,
              opts: CompareOptions) -> pd.DataFrame:
    """Each peer image against the real frame of the first pair and against the render's frame:
    rows (peer, against, scores), written as DIR/compare/peer.csv."""
    real_path, f = pairs_of(reals, render, frames)[0]
    real = reader.read(real_path, opts.orientation, opts.real_unit).image
    render_image = render.i_over_f(f)
    render_image = render.image(f) if render_image is None else render_image
    height, width = render_image.shape
    centre = (render.K[0, 2], render.K[1, 2])
    real = real_on_render_grid(real, width, height, None, opts.allow_aspect_change, f"real frame {real_path.name}")
    rows = []
    for p in peers:
        peer = reader.read(p, opts.orientation).image
        rows.append({"peer": p.name, "against": real_path.name,
                     **compare_images(real, peer, centre, opts, f"peer {p.name}")})
        peer = real_on_render_grid(peer, width, height, None, opts.allow_aspect_change, f"peer {p.name}")
        rows.append({"peer": p.name, "against": f"render frame {f}", **compare_images(peer, render_image, centre, opts)})
    return pd.DataFrame(rows)
