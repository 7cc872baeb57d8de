"""The albedo picture of docs/scenario.md: one frame rendered with uniform albedo and with it
varying, and the varying render's albedo truth.

    python3 docs/figures/albedo_panels.py UNIFORM_DIR VARIED_DIR FRAME OUT.png

Panels, left to right: the uniform render's image, the varied render's image (both linear,
each scaled to its brightest pixel), and albedo/NNNNNN.exr of the varied render as
the factor on the law's albedo (its value over the uniform render's albedo truth), on a log
scale; all cropped to the body. Reads the files as a user would (OpenCV).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")  # before cv2 is imported

import cv2  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
import numpy as np  # noqa: E402


def read(folder: Path, sub: str, name: str, ext: str) -> np.ndarray:
    a = cv2.imread(str(folder / sub / f"{name}.{ext}"), cv2.IMREAD_UNCHANGED)
    if a is None:
        raise SystemExit(f"{folder}: no {sub}/{name}.{ext}")
    return a


def main(argv: list[str]) -> int:
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    uniform, varied, frame, out = Path(argv[0]), Path(argv[1]), int(argv[2]), Path(argv[3])
    name = f"{frame:06d}"
    images = [read(d, "images", name, "png").astype(float) for d in (uniform, varied)]
    albedo = read(varied, "albedo", name, "exr")
    reference = read(uniform, "albedo", name, "exr")
    body = np.isfinite(albedo)
    factor = np.where(body, albedo / reference, np.nan)

    rows, cols = np.nonzero(body)
    pad = int(0.06 * max(np.ptp(rows), np.ptp(cols))) + 2
    r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, body.shape[0])
    c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, body.shape[1])
    crop = (slice(r0, r1), slice(c0, c1))

    cmap = matplotlib.colormaps["cividis"].copy()
    cmap.set_bad("black")
    lo, hi = np.nanpercentile(factor, [1, 99])
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.6))
    for ax, img, title in zip(axes[:2], images, ["uniform albedo", "albedo field and boulder spread"]):
        ax.imshow((img / max(img.max(), 1.0))[crop], cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        ax.set_title(title, fontsize=10)
    im = axes[2].imshow(factor[crop], cmap=cmap, norm=LogNorm(vmin=lo, vmax=hi), interpolation="nearest")
    axes[2].set_title("albedo truth: factor on the law's albedo", fontsize=10)
    fig.colorbar(im, ax=axes[2], fraction=0.046, pad=0.02)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
