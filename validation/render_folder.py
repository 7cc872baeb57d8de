"""A regolith render folder: frames.csv, manifest.json, images, masks, shadow and limb truth.

Images are linear DN (8-bit PNG, or 16-bit PNG for sensor.bit_depth 12 or 16), returned as
float64 arrays indexed [v, u] (row, column). Radiance L = DN * full_scale / max_dn (W m^-2 sr^-1).
Limb truth (limbs/NNNNNN.csv): columns u, v (px), lit, border, contour; absent folder -> None.
Shadow truth (shadow/NNNNNN.png): 1 where the pixel sees surface not lit by the Sun's centre.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")  # before cv2 is imported

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .geometry import Pose  # noqa: E402

REQUIRED_COLUMNS = [
    "frame", "image", "q_cam_body_w", "q_cam_body_x", "q_cam_body_y", "q_cam_body_z",
    "cam_body_x", "cam_body_y", "cam_body_z", "sun_cam_x", "sun_cam_y", "sun_cam_z",
    "phase_deg", "range_km", "com_u", "com_v", "apparent_radius_px",
]


class NotARender(Exception):
    """The folder is not a regolith render folder (the CLI exits with status 2)."""


class Render:
    """A render folder. `frames` is frames.csv as a DataFrame indexed by frame id."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise NotARender(f"{self.path}: not a folder")
        frames_csv, manifest_json = self.path / "frames.csv", self.path / "manifest.json"
        missing = [p.name for p in (frames_csv, manifest_json) if not p.is_file()]
        if missing:
            raise NotARender(f"{self.path}: not a regolith render folder (no {' and no '.join(missing)})")
        try:
            self.manifest = json.loads(manifest_json.read_text())
        except (OSError, ValueError) as e:
            raise NotARender(f"{manifest_json}: not readable JSON ({e})") from e
        if not isinstance(self.manifest, dict) or "camera" not in self.manifest:
            raise NotARender(f"{manifest_json}: not a regolith manifest (no camera block)")
        try:
            frames = pd.read_csv(frames_csv)
        except (OSError, ValueError) as e:
            raise NotARender(f"{frames_csv}: not readable CSV ({e})") from e
        absent = [c for c in REQUIRED_COLUMNS if c not in frames.columns]
        if absent:
            raise NotARender(f"{frames_csv}: not a regolith frames.csv (missing columns {', '.join(absent)})")
        self.frames = frames.set_index("frame", drop=False).sort_index()
        try:
            self.K = np.array(self.manifest["camera"]["K"], float).reshape(3, 3)
        except (KeyError, TypeError, ValueError) as e:
            raise NotARender(f"{manifest_json}: camera.K missing or not 3x3") from e
        cam = self.manifest["camera"]
        self.width = int(cam.get("width", 0))
        self.height = int(cam.get("height", 0))
        dist = cam.get("distortion", {}) or {}
        coeffs = dist.get("coefficients_k1_k2_p1_p2_k3", [0.0] * 5)
        self.distortion = np.array(coeffs, float)
        # Images distorted, truth not (the manifest's camera.truth_distorted): measurements are
        # undistorted before they are scored.
        self.distorted = bool(dist.get("model", "none") not in ("none", None) and np.any(self.distortion != 0)
                              and not cam.get("truth_distorted", False))
        exposure = self.manifest.get("exposure", {}) or {}
        self.bit_depth = int(exposure.get("bit_depth", 8))
        self.max_dn = int(exposure.get("max_dn", 2 ** self.bit_depth - 1))
        self.full_scale = exposure.get("full_scale_radiance_w_m2_sr")
        self.scenario = self.manifest.get("scenario", {}) or {}
        self.law = str(self.scenario.get("photometry", {}).get("law", "unknown"))
        self.bounding_radius_km = float(self.manifest.get("body", {}).get("bounding_radius_km", np.nan))
        self.has_limbs = (self.path / "limbs").is_dir()

    # -- per frame ---------------------------------------------------------------------------
    def frame_ids(self) -> list[int]:
        return [int(f) for f in self.frames.index]

    def row(self, frame: int) -> pd.Series:
        return self.frames.loc[frame]

    def pose(self, frame: int) -> Pose:
        return Pose.from_row(self.row(frame))

    def image_path(self, frame: int) -> Path:
        name = self.row(frame).get("image")
        if isinstance(name, str) and name:
            return self.path / name
        return self.path / "images" / f"{frame:06d}.png"

    def image(self, frame: int) -> np.ndarray | None:
        """The frame as float64 DN [v, u]; None if the file is missing or unreadable."""
        p = self.image_path(frame)
        if not p.is_file():
            return None
        im = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if im is None:
            return None
        if im.ndim == 3:  # not expected: the renderer writes grey; take the luminance
            im = cv2.cvtColor(im, cv2.COLOR_BGR2GRAY)
        return im.astype(np.float64)

    def mask(self, frame: int) -> np.ndarray | None:
        """Class ids [v, u]: 0 sky, 1 body, 2 boulder; None if absent."""
        p = self.path / "masks" / f"{frame:06d}.png"
        if not p.is_file():
            return None
        return cv2.imread(str(p), cv2.IMREAD_UNCHANGED)

    def shadow(self, frame: int) -> np.ndarray | None:
        """shadow/NNNNNN.png as bool [v, u]: surface in view that the Sun's centre does not
        light (attached or cast shadow); None if absent (a render older than the shadow truth)."""
        p = self.path / "shadow" / f"{frame:06d}.png"
        if not p.is_file():
            return None
        im = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        return None if im is None else im > 0

    def depth(self, frame: int) -> np.ndarray | None:
        """depth/NNNNNN.exr as float64 [v, u]: km from the camera centre along each pixel's ray
        to the surface, NaN where the ray sees sky; None if absent."""
        p = self.path / "depth" / f"{frame:06d}.exr"
        im = cv2.imread(str(p), cv2.IMREAD_UNCHANGED) if p.is_file() else None
        if im is None:
            return None
        return (im[..., 0] if im.ndim == 3 else im).astype(np.float64)

    def _exr_y(self, folder: str, frame: int) -> np.ndarray | None:
        p = self.path / folder / f"{frame:06d}.exr"
        im = cv2.imread(str(p), cv2.IMREAD_UNCHANGED) if p.is_file() else None
        if im is None:
            return None
        # OpenCV reads a Y-only EXR as one channel; with more channels, Y is not guaranteed
        # first, so such files are refused rather than guessed.
        return im.astype(np.float64) if im.ndim == 2 else None

    def coma_if(self, frame: int) -> np.ndarray | None:
        """coma/NNNNNN.exr `Y` as float64 [v, u]: the coma's own I/F per pixel (docs/coma.md);
        None without a coma."""
        return self._exr_y("coma", frame)

    def nucleus_if(self, frame: int) -> np.ndarray | None:
        """nucleus/NNNNNN.exr `Y` as float64 [v, u]: the nucleus's own I/F as it reaches the
        camera through the coma (`truth.nucleus_only`); None if absent."""
        return self._exr_y("nucleus", frame)

    def i_over_f(self, frame: int) -> np.ndarray | None:
        """The frame in I/F: DN * full_scale / max_dn is the radiance (W m^-2 sr^-1), times
        pi / solar_irradiance_w_m2 (frames.csv). None without an image or a full scale."""
        im = self.image(frame)
        row = self.row(frame)
        if im is None or not self.full_scale or "solar_irradiance_w_m2" not in row:
            return None
        return im * float(self.full_scale) / self.max_dn * np.pi / float(row["solar_irradiance_w_m2"])

    def limb_truth(self, frame: int) -> pd.DataFrame | None:
        """limbs/NNNNNN.csv (u, v, lit, border, contour); None if the folder or file is absent.

        An empty outline (the body not in view) is an empty DataFrame with those columns.
        """
        if not self.has_limbs:
            return None
        p = self.path / "limbs" / f"{frame:06d}.csv"
        if not p.is_file():
            return None
        try:
            df = pd.read_csv(p)
        except pd.errors.EmptyDataError:
            df = pd.DataFrame(columns=["u", "v", "lit", "border", "contour"])
        for c in ("lit", "border", "contour"):
            if c not in df.columns:
                df[c] = 0
        return df

    def undistort(self, u, v):
        """Image points (px) of a distorted image mapped to the undistorted pinhole image of K
        (cv2.undistortPoints with P = K), where the truth lives; identity without distortion."""
        u = np.atleast_1d(np.asarray(u, float))
        v = np.atleast_1d(np.asarray(v, float))
        if not self.distorted or len(u) == 0:
            return u, v
        pts = np.stack([u, v], axis=1).reshape(-1, 1, 2)
        out = cv2.undistortPoints(pts, self.K, self.distortion, P=self.K).reshape(-1, 2)
        return out[:, 0], out[:, 1]
