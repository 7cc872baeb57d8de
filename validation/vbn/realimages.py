"""Real frames seen through a render folder's geometry: what `vbn DIR --images REALDIR` and
`gap REALDIR RENDERDIR` run the methods on.

The real frames are paired with the render's frames in order: the real files sorted by name
(realframes.reader.real_paths: a folder of regolith import's output in its real.csv order) to
the render's frame ids in frames.csv order; a different count is refused (SequenceMismatch,
exit 2, naming both folders). Each real frame is read by realframes.reader (grey, top-down),
resampled to the render's size (reader.resample_to: area averaging when shrinking), so its
matches are in the render's pixels (u, v) = (column, row), centre of the top-left pixel at
(0, 0), where K, the flow truth and the masks live; and scaled by one gain per frame that puts
its 99th percentile on the render's (the detectors' thresholds see one exposure: the gap left
is the image content, not the exposure). The prepared frames are written as 16-bit PNGs
(value = DN x 65535 / the render's max_dn) to WORK/real_images/NNNNNN.png, where a user's
cmd: method reads them.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..realframes import reader
from ..render_folder import NotARender, Render

GAIN_QUANTILE = 0.99
PNG_MAX = 65535


class SequenceMismatch(Exception):
    """Real frames that cannot be paired with the render's frames (exit status 2)."""


class RealImages:
    """A render folder whose images are the paired real frames: every attribute is the
    render's (K, poses, truth paths) but image(), image_path() and max_dn."""

    def __init__(self, render: Render, folder: Path, sources: dict[int, Path], gains: dict[int, float]):
        self._render = render
        self.images_dir = folder
        self.sources = sources   # frame id -> the real file
        self.gains = gains       # frame id -> the gain applied
        self.max_dn = PNG_MAX

    def __getattr__(self, name):
        return getattr(self._render, name)

    def image_path(self, frame: int) -> Path:
        return self.images_dir / f"{int(frame):06d}.png"

    def image(self, frame: int) -> np.ndarray | None:
        im = cv2.imread(str(self.image_path(frame)), cv2.IMREAD_UNCHANGED)
        return None if im is None else im.astype(np.float64)


def pair(render: Render, real_dir: str | Path) -> dict[int, Path]:
    """frame id -> real file, in order; SequenceMismatch unless the counts agree."""
    real_dir = Path(real_dir)
    if not real_dir.exists():
        raise SequenceMismatch(f"{real_dir}: no such folder (the real frames)")
    paths = reader.real_paths([str(real_dir)])
    if not paths:
        raise SequenceMismatch(f"{real_dir}: no frames ({', '.join(reader.RASTER_SUFFIXES)})")
    frames = render.frame_ids()
    if len(paths) != len(frames):
        raise SequenceMismatch(f"{real_dir} has {len(paths)} frames but {render.path} has {len(frames)} "
                               f"(frames.csv): the real frames pair with the render's in order, one each")
    return dict(zip(frames, paths))


def prepare(render: Render, real_dir: str | Path, work: Path, orientation: str = "auto") -> RealImages:
    """The real frames paired, resampled to the render's size and gain-matched, written to
    work/real_images/."""
    sources = pair(render, real_dir)
    folder = Path(work) / "real_images"
    folder.mkdir(parents=True, exist_ok=True)
    gains = {}
    for f, p in sources.items():
        im = reader.read(p, orientation).image
        rendered = render.image(f)
        if rendered is None:
            raise NotARender(f"{render.image_path(f)}: image missing or unreadable")
        h, w = rendered.shape
        im = reader.resample_to(np.nan_to_num(im), w, h)
        q_real = float(np.quantile(im, GAIN_QUANTILE))
        q_render = float(np.quantile(rendered, GAIN_QUANTILE))
        gains[f] = q_render / q_real if q_real > 0 else 1.0
        dn = np.clip(im * gains[f] * (PNG_MAX / max(render.max_dn, 1)), 0, PNG_MAX)
        cv2.imwrite(str(folder / f"{f:06d}.png"), np.round(dn).astype(np.uint16))
    return RealImages(render, folder, sources, gains)


def on_body(obs: pd.DataFrame, render: Render) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The observations that land on the body in the render's mask (class > 0 at the nearest
    pixel centre), and a per-frame count of those dropped (frame, observations, off_body).
    Without masks/ every observation is kept."""
    keep = np.ones(len(obs), bool)
    counts = []
    for f, idx in obs.groupby("frame").indices.items():
        m = render.mask(int(f))
        off = 0
        if m is not None:
            h, w = m.shape[:2]
            u = np.clip(np.round(obs["u"].to_numpy()[idx]).astype(int), 0, w - 1)
            v = np.clip(np.round(obs["v"].to_numpy()[idx]).astype(int), 0, h - 1)
            on = m[v, u] > 0
            keep[idx] = on
            off = int((~on).sum())
        counts.append({"frame": int(f), "observations": len(idx), "off_body": off})
    return obs[keep].reset_index(drop=True), pd.DataFrame(counts, columns=["frame", "observations", "off_body"])
