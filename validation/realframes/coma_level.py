"""`python3 -m validation coma-level REAL DIR`: how much dust coma a real frame can hold.

A frame that the nucleus fills (67P's NavCam frames from 10 km) has no sky: the coma shows only
as light in front of the nucleus, strongest against its shadows. DIR is a regolith render of the
frame's view with a coma of a known Afrho (`coma.enabled`, `coma.afrho_m`, `truth.nucleus_only`):
its coma/NNNNNN.exr is the coma's I/F per pixel, which scales with Afrho, and nucleus/NNNNNN.exr
the nucleus's own I/F.

The real frame in DN is taken as bias + gain (nucleus + coma). The gain (DN per I/F) comes from
the lit terrain (median of (DN - bias) / I/F over lit pixels away from shadow edges, the coma in
front of them counted at the bound found, a few rounds); in the
deep shadows (the render's shadow truth, eroded) the nucleus's own light is nearly nothing, so
the light above the bias there bounds the coma: Afrho <= (DN - bias) / (gain x coma I/F per m
of Afrho), pixel by pixel. Reported at the shadows' 5th percentile and median: all of that
excess could also be light scattered by the terrain, stray light or a bias error, so it is an
upper bound on Afrho, not a measurement.

Writes OUT/coma_level.md (the table) and OUT/coma_level.png (real | render without the coma |
with it, then real | render with it on a stretch of the shadows' few DN).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..render_folder import Render
from . import reader

DESCRIPTION = __doc__.split("\n\n", 1)[1]


@dataclass
class ComaLevel:
    """What a frame says about the coma in front of its nucleus (module docstring)."""
    gain_dn_per_if: float
    bias_dn: float
    lit_px: int
    shadow_px: int
    afrho_rendered_m: float
    # The coma's I/F and DN in front of the deep shadows at the rendered Afrho (median).
    coma_if_in_shadow: float
    coma_dn_in_shadow: float
    # The real shadows' excess over the bias, DN (5th percentile and median).
    shadow_excess_dn_p5: float
    shadow_excess_dn_median: float
    # Afrho that would explain all of that excess, m (5th percentile and median of the ratio).
    afrho_bound_m_p5: float
    afrho_bound_m_median: float


def measure(real_dn: np.ndarray, nucleus_if: np.ndarray, coma_if: np.ndarray, shadow: np.ndarray,
            afrho_m: float, bias_dn: float, edge_px: int = 3, min_if: float = 1e-3) -> ComaLevel:
    """The coma bound of one frame; arrays [v, u] of one shape. `shadow` is the render's shadow
    truth (bool); lit and shadow pixels closer than `edge_px` to the other kind are left out
    (registration and penumbrae move them); lit pixels need a rendered I/F above `min_if`."""
    if not (real_dn.shape == nucleus_if.shape == coma_if.shape == shadow.shape):
        raise ValueError(f"shapes differ: real {real_dn.shape}, nucleus {nucleus_if.shape}, "
                         f"coma {coma_if.shape}, shadow {shadow.shape}")
    if not afrho_m > 0:
        raise ValueError(f"the render's Afrho must be > 0 m, got {afrho_m}")
    kernel = np.ones((2 * edge_px + 1, 2 * edge_px + 1), np.uint8)
    deep = cv2.erode(shadow.astype(np.uint8), kernel) > 0
    lit = (cv2.erode((~shadow).astype(np.uint8), kernel) > 0) & (nucleus_if > min_if)
    finite = np.isfinite(real_dn) & np.isfinite(coma_if)
    deep &= finite & (coma_if > 0)
    lit &= finite
    if lit.sum() < 10 or deep.sum() < 10:
        raise ValueError(f"too few pixels to measure: {lit.sum()} lit, {deep.sum()} in deep shadow")
    excess = real_dn[deep] - bias_dn
    # The lit terrain's light holds the coma in front of it too: the gain and the bound are
    # taken together (a few rounds; the coma is a small share of the lit light).
    bound = 0.0
    for _ in range(4):
        gain = float(np.median((real_dn[lit] - bias_dn) / (nucleus_if[lit] + bound / afrho_m * coma_if[lit])))
        per_m = gain * coma_if[deep] / afrho_m  # DN per m of Afrho at each shadow pixel
        ratio = excess / per_m
        bound = max(float(np.median(ratio)), 0.0)
    return ComaLevel(
        gain_dn_per_if=gain, bias_dn=bias_dn, lit_px=int(lit.sum()), shadow_px=int(deep.sum()),
        afrho_rendered_m=afrho_m,
        coma_if_in_shadow=float(np.median(coma_if[deep])),
        coma_dn_in_shadow=float(np.median(gain * coma_if[deep])),
        shadow_excess_dn_p5=float(np.percentile(excess, 5)),
        shadow_excess_dn_median=float(np.median(excess)),
        afrho_bound_m_p5=float(np.percentile(ratio, 5)),
        afrho_bound_m_median=float(np.median(ratio)),
    )


def table(level: ComaLevel, real_name: str) -> str:
    """The markdown table of one frame's ComaLevel."""
    rows = [
        ("frame", real_name),
        ("bias assumed, DN", f"{level.bias_dn:.2f}"),
        ("gain from the lit terrain, DN per I/F", f"{level.gain_dn_per_if:.4g} ({level.lit_px} px)"),
        (f"coma in front of the deep shadows at Afrho {level.afrho_rendered_m:g} m, I/F (median)",
         f"{level.coma_if_in_shadow:.3g}"),
        ("the same in DN", f"{level.coma_dn_in_shadow:.3g}"),
        ("real deep shadows above the bias, DN: 5th percentile / median",
         f"{level.shadow_excess_dn_p5:.3g} / {level.shadow_excess_dn_median:.3g} ({level.shadow_px} px)"),
        ("Afrho that all of it would take, m: 5th percentile / median",
         f"{level.afrho_bound_m_p5:.3g} / {level.afrho_bound_m_median:.3g}"),
    ]
    return "| quantity | value |\n|---|---|\n" + "".join(f"| {a} | {b} |\n" for a, b in rows)


def _stretch(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (np.clip((a - lo) / max(hi - lo, 1e-30), 0.0, 1.0) * 255.0).astype(np.uint8)


def figure(real_dn, nucleus_if, coma_if, level: ComaLevel) -> np.ndarray:
    """Five panels side by side: real | render without the coma | with it (the renders in the
    real frame's DN through the gain and bias; these three on the real frame's stretch) | real
    | render with the coma (these two on a shadow stretch: the bias to 4x the real shadows'
    median excess), so the coma's level shows against the real shadows'."""
    off = level.bias_dn + level.gain_dn_per_if * nucleus_if
    on = off + level.gain_dn_per_if * coma_if
    lo, hi = np.percentile(real_dn, 1), np.percentile(real_dn, 99.5)
    dark_hi = level.bias_dn + 4.0 * max(level.shadow_excess_dn_median, 1.0)
    panels = [_stretch(real_dn, lo, hi), _stretch(off, lo, hi), _stretch(on, lo, hi),
              _stretch(real_dn, level.bias_dn, dark_hi), _stretch(on, level.bias_dn, dark_hi)]
    gap = np.full((real_dn.shape[0], 4), 255, np.uint8)
    return np.hstack(sum(([p, gap] for p in panels), [])[:-1])


def add_parser(sub) -> None:
    p = sub.add_parser("coma-level", help="how much coma a real frame can hold (a bound on Afrho)",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("real", help="the real frame: DIR/NNNNNN.exr of `regolith import FILE -o VIEW.csv --image-out DIR`")
    p.add_argument("render", help="a regolith render of the frame's view with coma.enabled, coma.afrho_m and "
                                  "truth.nucleus_only")
    p.add_argument("--frame", type=int, default=None, help="the render's frame id (default: its first)")
    p.add_argument("--bias-dn", type=float, default=None,
                   help="the detector's bias in the real frame's DN (default: the frame's 0.1th percentile)")
    p.add_argument("-o", "--out", default=None, help="output folder (default: RENDER/coma_level)")


def _fail(message: str) -> int:
    print(f"python3 -m validation coma-level: error: {message}", file=sys.stderr)
    return 2


def run(args) -> int:
    """Bad input (not a render folder, no coma truth, too few pixels) exits 2."""
    render = Render(args.render)  # NotARender: exit 2 in cli.main
    frame = args.frame if args.frame is not None else render.frame_ids()[0]
    coma, nucleus, shadow = render.coma_if(frame), render.nucleus_if(frame), render.shadow(frame)
    if coma is None or nucleus is None or shadow is None:
        missing = [n for n, a in (("coma/", coma), ("nucleus/", nucleus), ("shadow/", shadow)) if a is None]
        return _fail(f"{args.render} frame {frame} has no {', '.join(missing)}: render with "
                     "--set coma.enabled=true --set coma.afrho_m=A --set truth.nucleus_only=true")
    afrho = float(render.row(frame).get("coma_afrho_m", np.nan))
    real = reader.read(args.real).image
    bias = args.bias_dn if args.bias_dn is not None else float(np.percentile(real[np.isfinite(real)], 0.1))
    try:
        level = measure(real, nucleus, coma, shadow, afrho, bias)
    except ValueError as e:
        return _fail(str(e))
    out = Path(args.out) if args.out else render.path / "coma_level"
    out.mkdir(parents=True, exist_ok=True)
    text = table(level, Path(args.real).name)
    (out / "coma_level.md").write_text(text)
    cv2.imwrite(str(out / "coma_level.png"), figure(real, nucleus, coma, level))
    print(text, end="")
    return 0
