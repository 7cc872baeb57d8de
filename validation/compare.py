"""`python3 -m validation compare REAL... DIR`: real frames against the frames of a render folder.

Per pair (REAL k against the k-th selected frame of DIR, or `--frames`), on the real frame's
pixel grid, (u, v) = (column, row) px:
1. The real frame is read top-down (realframe.py) and, if its size differs, resampled to the
   render's. The render is taken in I/F (io.Render.i_over_f).
2. Registration (register.py): W maps render pixels to real ones; the render, its class mask and
   its shadow truth are resampled through it (cubic for the image, nearest for the masks), and
   only pixels whose source lies inside the render ("valid") are compared.
3. The same rule segments both images (segment.py: sky, silhouette, shadow, lit).
4. Scores (report.csv columns):
   - `shift_u_px`, `shift_v_px`, `shift_px`, `shift_deg` (and per axis), `rotation_deg`, `scale`:
     where the real content lies relative to the render (register.py);
   - `iou`: silhouette IoU, the rule on both images; `iou_truth`: the real rule against the
     render's true silhouette (masks/); `lit_iou`: the real rule's lit surface against the
     render's truly lit surface (masks/ and not shadow/);
   - `shadow_iou`: within the render's true silhouette (masks/, registered), the real frame's
     dark pixels (the rule's shadow threshold) against the render's shadow truth (shadow/); an
     unlit limb looks like sky in any one image, so the render's silhouette says where the body
     is; `shadow_iou_rule`: the same with the rule on the render's image; `lit_iou`: the
     complements; the shadow fraction of each; `rule_shadow_iou_render` and
     `rule_silhouette_iou_render`: the rule on the render against its own truth (how far the
     rule itself errs);
   - `gain`, `offset`, `fit_rms`, `ncc`, `ssim` over the overlap (valid, inside either
     silhouette) after real = gain x render + offset (similarity.py);
   - limb: the real lit limb extracted by the validation's own limb code (limb.extract: Sun-ward
     scan lines, Zernike edges) against the render's limbs/ truth moved through W:
     `limb_points`, `limb_matched` (within `match_px`), `limb_bias_px`, `limb_sigma_px`,
     `limb_dist_px` (median distance of every extracted point to the true lit limb);
     empty where the real frame shows no sky;
   - texture: `hist_w1_sigma`, `std_ratio`, `psd_slope_real`, `psd_slope_render`,
     `hf_power_ratio` (similarity.texture).
5. Figures: real | render | difference, a blink GIF, an overlay of the outlines, histograms
   and power spectra (compare_plots.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import limb as limb_mod
from . import realframe, register as reg_mod, segment, similarity
from .io import Render
from .outline import Outline
from .pose import sun_image_direction
from .score import score_limb


@dataclass
class CompareOptions:
    motion: str = "translation"         # translation | euclidean | similarity
    register: bool = True               # False: compare at the nominal pose
    shadow_fraction: float = 0.05
    orientation: str = "auto"
    real_unit: str | None = None
    match_px: float = 2.0
    figures: bool = True


@dataclass
class Pair:
    """Everything one comparison computed, for the figures (real grid)."""
    row: dict
    real: np.ndarray
    fitted: np.ndarray
    valid: np.ndarray
    region: np.ndarray
    seg_real: segment.Segmentation
    mask: np.ndarray
    shadow: np.ndarray | None
    real_dark: np.ndarray               # the real frame's dark pixels within the render's silhouette
    limb_points: limb_mod.LimbPoints | None = None
    truth: pd.DataFrame | None = None
    psd: tuple | None = None
    notes: list[str] = field(default_factory=list)


def _identity(centre) -> reg_mod.Registration:
    return reg_mod.Registration(np.array([[1.0, 0, 0], [0, 1.0, 0]]), "none", 0.0, 0.0, 0.0, 1.0,
                                (0.0, 0.0), float("nan"), float("nan"), True, "not registered")


def compare_frame(real: realframe.RealFrame, render: Render, frame: int, opts: CompareOptions) -> Pair:
    notes = list(real.notes)
    S = render.i_over_f(frame)
    if S is None:
        S = render.image(frame)
        notes.append("the render gives no full scale: compared in its DN, gain is real units per DN")
    if S is None:
        raise realframe.BadRealFrame(f"{render.path}: frame {frame} has no image")
    h, w = S.shape
    R = real.image
    if R.shape != S.shape:
        notes.append(f"real frame {R.shape[1]} x {R.shape[0]} resampled to the render's {w} x {h}")
        R = realframe.resample_to(R, w, h)
    R = np.where(np.isfinite(R), R, np.nanmedian(R))
    K = render.K
    c = (K[0, 2], K[1, 2])
    reg = reg_mod.register(R, S, c, opts.motion) if opts.register else _identity(c)
    if reg.note:
        notes.append(reg.note)
    valid = reg_mod.valid_area(S.shape, reg)
    Sw = reg_mod.warp_to_real(S, reg)
    mask0 = render.mask(frame)
    mask = (reg_mod.warp_to_real(mask0.astype(np.float32), reg, nearest=True, fill=0) > 0) if mask0 is not None \
        else np.zeros(S.shape, bool)
    sh0 = render.shadow(frame)
    shadow = (reg_mod.warp_to_real(sh0.astype(np.float32), reg, nearest=True, fill=0) > 0) & mask \
        if sh0 is not None else None
    if sh0 is None:
        notes.append("no shadow/ folder in the render: shadow truth scores skipped")
    Sw = np.where(valid, Sw, np.nan)
    seg_r = segment.segment(R, opts.shadow_fraction, valid)
    seg_s = segment.segment(Sw, opts.shadow_fraction, valid)
    region = valid & (seg_r.silhouette | mask | seg_s.silhouette)
    fit = similarity.linear_fit(R, np.nan_to_num(Sw), region)
    fitted = fit.gain * np.nan_to_num(Sw) + fit.offset
    au, av, at = reg_mod.shift_deg(K, reg.shift_u_px, reg.shift_v_px)
    prow = render.row(frame)
    row = {
        "frame": int(frame), "real": real.path.name, "real_unit": real.unit, "orientation": real.orientation,
        "phase_deg": float(prow["phase_deg"]), "range_km": float(prow["range_km"]),
        "shift_u_px": reg.shift_u_px, "shift_v_px": reg.shift_v_px,
        "shift_px": float(np.hypot(reg.shift_u_px, reg.shift_v_px)),
        "shift_u_deg": au, "shift_v_deg": av, "shift_deg": at,
        "rotation_deg": reg.rotation_deg, "scale": reg.scale, "motion": reg.motion,
        "ecc": reg.ecc, "phase_response": reg.phase_response,
        "iou": segment.iou(seg_r.silhouette, seg_s.silhouette, valid),
        "iou_truth": segment.iou(seg_r.silhouette, mask, valid),
        "ncc": similarity.ncc(R, fitted, region),
        "ssim": similarity.ssim(R, fitted, region),
        "gain": fit.gain, "offset": fit.offset, "fit_rms": fit.rms,
        "overlap_px": int(region.sum()), "real_has_sky": seg_r.has_sky,
        "real_dark_level": seg_r.level, "real_noise": seg_r.noise,
        "rule_silhouette_iou_render": segment.iou(seg_s.silhouette, mask, valid),
    }
    # Shadows within the render's true silhouette: the real frame's dark pixels there (the rule's
    # threshold) against the shadow truth.
    body = valid & mask
    real_dark = body & (R < seg_r.shadow_threshold)
    render_dark = body & (np.nan_to_num(Sw) < seg_s.shadow_threshold)
    row["shadow_iou_rule"] = segment.iou(real_dark, render_dark, body)
    row["shadow_fraction_real"] = float(real_dark.sum() / max(body.sum(), 1))
    row["shadow_fraction_render_rule"] = float(render_dark.sum() / max(body.sum(), 1))
    if shadow is not None:
        row["shadow_iou"] = segment.iou(real_dark, shadow, body)
        row["lit_iou"] = segment.iou(body & ~real_dark, body & ~shadow, body)
        row["shadow_fraction_render"] = float((shadow & body).sum() / max(body.sum(), 1))
        row["rule_shadow_iou_render"] = segment.iou(render_dark, shadow, body)
    tex = similarity.texture(R, fitted, region & seg_r.silhouette)
    psd = tex.pop("_psd")
    row.update(tex)
    pair = Pair(row, R, fitted, valid, region, seg_r, mask, shadow, real_dark, psd=psd, notes=notes)
    _limb(pair, render, frame, reg, opts)
    return pair


def _limb(pair: Pair, render: Render, frame: int, reg: reg_mod.Registration, opts: CompareOptions):
    row = pair.row
    truth = render.limb_truth(frame)
    if truth is None or not len(truth) or not pair.seg_real.has_sky:
        row["limb_points"] = 0
        return
    tu, tv = reg.apply(truth["u"].to_numpy(float), truth["v"].to_numpy(float))
    truth = truth.copy()
    truth["u"], truth["v"] = tu, tv
    pair.truth = truth
    pose = render.pose(frame)
    cu, cv_ = reg.apply(float(render.row(frame)["com_u"]), float(render.row(frame)["com_v"]))
    sun_dir, _ = sun_image_direction(render.K, pose.centre_cam_km, pose.sun_cam)
    if sun_dir is not None:
        d = reg.warp[:, :2] @ sun_dir
        sun_dir = d / np.linalg.norm(d)
    seg = pair.seg_real
    pts = limb_mod.extract(pair.real, seg.silhouette, (float(cu), float(cv_)), sun_dir, seg.level,
                           max(seg.noise, 1e-12), limb_mod.LimbOptions(refine="zernike"))
    pair.limb_points = pts
    row["limb_points"] = len(pts)
    if not len(pts):
        return
    st, _, _ = score_limb(pts, truth, row["phase_deg"], opts.match_px)
    for k in ("limb_matched", "limb_bias_px", "limb_sigma_px"):
        if k in st:
            row[k] = st[k]
    out = Outline.from_truth(truth)
    d, _ = out.nearest(np.stack([pts.u, pts.v], axis=1), out.lit & ~out.border)
    if np.isfinite(d).any():
        row["limb_dist_px"] = float(np.median(np.abs(d[np.isfinite(d)])))


COLUMNS = ["frame", "real", "shift_u_px", "shift_v_px", "shift_px", "shift_u_deg", "shift_v_deg", "shift_deg",
           "rotation_deg", "scale", "iou", "iou_truth", "lit_iou", "shadow_iou", "shadow_iou_rule", "ncc", "ssim",
           "gain", "offset", "fit_rms", "limb_points", "limb_matched", "limb_bias_px", "limb_sigma_px",
           "limb_dist_px", "shadow_fraction_real", "shadow_fraction_render", "shadow_fraction_render_rule",
           "rule_silhouette_iou_render", "rule_shadow_iou_render", "hist_w1_sigma", "std_ratio",
           "psd_slope_real", "psd_slope_render", "hf_power_ratio"]


def ordered(df: pd.DataFrame) -> pd.DataFrame:
    first = [c for c in COLUMNS if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]


def pairs_of(reals: list[Path], render: Render, frames: list[int] | None) -> list[tuple[Path, int]]:
    """REAL k against frame k of the selection (all frames, or `frames`); one real frame against
    several frames is allowed (the same real image each time)."""
    ids = render.frame_ids() if frames is None else frames
    missing = [f for f in ids if f not in set(render.frame_ids())]
    if missing:
        raise realframe.BadRealFrame(f"{render.path}: frames {missing[:10]} not in frames.csv")
    if len(reals) == 1:
        return [(reals[0], f) for f in (ids if frames is not None else ids[:1])]
    if len(reals) != len(ids):
        raise realframe.BadRealFrame(f"{len(reals)} real frames for {len(ids)} render frames: give as many "
                                     "of each, or --frames")
    return list(zip(reals, ids))


def one_line(df: pd.DataFrame) -> str:
    def m(c):
        return float(df[c].mean()) if c in df and df[c].notna().any() else float("nan")
    return (f"compare: {len(df)} frame(s): iou {m('iou'):.3f}, ncc {m('ncc'):.3f}, ssim {m('ssim'):.3f}, "
            f"shadow_iou {m('shadow_iou'):.3f}, gain {m('gain'):.4g}, "
            f"shift ({m('shift_u_px'):.2f}, {m('shift_v_px'):.2f}) px = {m('shift_deg'):.4f} deg")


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
                       "psd_slope_render", "hf_power_ratio") if c in df]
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
    cache: dict[Path, realframe.RealFrame] = {}
    for real_path, f in pairs_of(reals, render, frames):
        if real_path not in cache:
            cache[real_path] = realframe.read(real_path, opts.orientation, opts.real_unit)
        log(f"comparing {real_path.name} with frame {f} ...")
        pair = compare_frame(cache[real_path], render, f, opts)
        rows.append(pair.row)
        notes.extend(pair.notes)
        if opts.figures:
            figures.extend(compare_plots.all_figures(pair, out))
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
def compare_images(real: np.ndarray, other: np.ndarray, centre_uv, opts: CompareOptions) -> dict:
    """Two images with no truth behind either (a peer's render against the real frame): the same
    registration, segmentation rule and scores as compare_frame, with the shadow IoU taken by the
    rule on both images (`shadow_iou_rule`) within the union of the two silhouettes."""
    if other.shape != real.shape:
        other = realframe.resample_to(other, real.shape[1], real.shape[0])
    R = np.where(np.isfinite(real), real, np.nanmedian(real))
    S = np.where(np.isfinite(other), other, np.nanmedian(other))
    reg = reg_mod.register(R, S, centre_uv, opts.motion) if opts.register else _identity(centre_uv)
    valid = reg_mod.valid_area(S.shape, reg)
    Sw = np.where(valid, reg_mod.warp_to_real(S, reg), np.nan)
    seg_r = segment.segment(R, opts.shadow_fraction, valid)
    seg_s = segment.segment(Sw, opts.shadow_fraction, valid)
    region = valid & (seg_r.silhouette | seg_s.silhouette)
    fit = similarity.linear_fit(R, np.nan_to_num(Sw), region)
    fitted = fit.gain * np.nan_to_num(Sw) + fit.offset
    body = valid & (seg_r.silhouette | seg_s.silhouette)
    real_dark = body & (R < seg_r.shadow_threshold)
    other_dark = body & (np.nan_to_num(Sw) < seg_s.shadow_threshold)
    return {"shift_u_px": reg.shift_u_px, "shift_v_px": reg.shift_v_px,
            "shift_px": float(np.hypot(reg.shift_u_px, reg.shift_v_px)),
            "iou": segment.iou(seg_r.silhouette, seg_s.silhouette, valid),
            "ncc": similarity.ncc(R, fitted, region), "ssim": similarity.ssim(R, fitted, region),
            "shadow_iou_rule": segment.iou(real_dark, other_dark, body), "gain": fit.gain,
            "overlap_px": int(region.sum())}


def peer_rows(reals: list[Path], peers: list[Path], render: Render, frames: list[int] | None,
              opts: CompareOptions) -> pd.DataFrame:
    """Each peer image against the real frame of the first pair and against the render's frame:
    rows (peer, against, scores), written as DIR/compare/peer.csv."""
    real_path, f = pairs_of(reals, render, frames)[0]
    real = realframe.read(real_path, opts.orientation, opts.real_unit).image
    S = render.i_over_f(f)
    S = render.image(f) if S is None else S
    c = (render.K[0, 2], render.K[1, 2])
    if real.shape != S.shape:
        real = realframe.resample_to(real, S.shape[1], S.shape[0])
    rows = []
    for p in peers:
        img = realframe.read(p, opts.orientation).image
        rows.append({"peer": p.name, "against": real_path.name, **compare_images(real, img, c, opts)})
        rows.append({"peer": p.name, "against": f"render frame {f}", **compare_images(img if img.shape == S.shape
                     else realframe.resample_to(img, S.shape[1], S.shape[0]), S, c, opts)})
    return pd.DataFrame(rows)
