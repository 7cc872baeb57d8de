"""A shape model seen from a pose, quickly and roughly: what acquire's global search scores
before it asks regolith for a real render.

Pinhole projection of the mesh's vertices (geometry.project; pose: cam_from_body, cam_body_km,
OpenCV axes, km), image [v, u] with (u, v) = (column, row) px, the centre of the top-left pixel
at (0, 0). No shadows cast, no multiple scattering:
- `silhouette`: every triangle filled (cv2.fillPoly, 1/16 px vertex positions): the body's
  outline, exact to the raster for a closed mesh;
- `lit_silhouette`: only the triangles facing both the camera and the Sun: what a real frame's
  segmentation sees as body (an unlit limb is sky to it); exact for a convex body, and close for
  one whose cast shadows are small (low phase);
- `shading`: Lommel-Seeliger (mu0 / (mu0 + mu)) of the nearest face centroid in each pixel (a
  z-buffer of points: dense enough where several faces fall in a pixel, as in the search's
  coarse grid);
- `radial_profile`: the outline's distance from its centroid by image angle (from +u towards
  +v), over its sqrt(area / pi): a signature that a roll of the camera shifts and a change of
  range leaves alone, so that roll is found by circular correlation.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..geometry import Pose, project
from ..geometry.mesh import Mesh
from ..truthscore.photometry import reflectance

PROFILE_BINS = 180
SUBPIXEL_BITS = 4


class Projected:
    """A mesh projected once for one pose: vertex pixels, face normals and view cosines."""

    def __init__(self, mesh: Mesh, pose: Pose, k: np.ndarray):
        p_cam = mesh.vertices_km @ pose.cam_from_body.T + pose.cam_from_body @ -pose.cam_body_km
        self.uv = project(k, p_cam)
        self.faces = mesh.faces
        tri = p_cam[mesh.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self.normal_cam = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
        self.centroid_cam = tri.mean(axis=1)
        to_eye = -self.centroid_cam / np.linalg.norm(self.centroid_cam, axis=1, keepdims=True)
        self.mu = np.einsum("ij,ij->i", self.normal_cam, to_eye)
        self.k = k

    def _fill(self, faces: np.ndarray, shape) -> np.ndarray:
        img = np.zeros(shape, np.uint8)
        if len(faces):
            pts = np.round(self.uv[faces] * (1 << SUBPIXEL_BITS)).astype(np.int32)
            cv2.fillPoly(img, pts, 1, lineType=cv2.LINE_8, shift=SUBPIXEL_BITS)
        return img > 0

    def silhouette(self, shape) -> np.ndarray:
        return self._fill(self.faces[self.mu > 0], shape)

    def lit_silhouette(self, sun_dir_cam: np.ndarray, shape) -> np.ndarray:
        mu0 = self.normal_cam @ np.asarray(sun_dir_cam, float)
        return self._fill(self.faces[(self.mu > 0) & (mu0 > 0)], shape)

    def shading(self, sun_dir_cam: np.ndarray, shape) -> np.ndarray:
        """Lommel-Seeliger brightness [v, u] (0 off the body and where unlit)."""
        front = self.mu > 0
        uvc = project(self.k, self.centroid_cam[front])
        u, v = np.round(uvc[:, 0]).astype(int), np.round(uvc[:, 1]).astype(int)
        h, w = shape
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        depth = self.centroid_cam[front][:, 2][inside]
        pix = (v * w + u)[inside]
        mu0 = (self.normal_cam[front] @ np.asarray(sun_dir_cam, float))[inside]
        mu = self.mu[front][inside]
        order = np.lexsort((depth, pix))
        first = np.ones(len(order), bool)
        first[1:] = pix[order][1:] != pix[order][:-1]
        nearest = order[first]
        img = np.zeros(h * w)
        img[pix[nearest]] = reflectance("lommel-seeliger", mu0[nearest], mu[nearest], 0.0)
        img = img.reshape(h, w)
        # Pixels the points missed: the median of their neighbours.
        holes = (img == 0) & self.silhouette(shape)
        if holes.any():
            img = np.where(holes, cv2.medianBlur(img.astype(np.float32), 3), img)
        return img


def radial_profile(mask: np.ndarray, bins: int = PROFILE_BINS) -> tuple[np.ndarray, np.ndarray, float]:
    """(profile, centroid (u, v) px, area px) of a mask's largest outline: the largest distance
    from the centroid in each of `bins` image angles (bin b: angles [b, b + 1) x 360 / bins deg
    from +u towards +v), over sqrt(area / pi). Empty bins are interpolated."""
    m = mask.astype(np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros(bins), np.array([np.nan, np.nan]), 0.0
    c = max(contours, key=cv2.contourArea)
    mom = cv2.moments(m, binaryImage=True)
    area = float(mom["m00"])
    if area <= 0:
        return np.zeros(bins), np.array([np.nan, np.nan]), 0.0
    cu, cv_ = mom["m10"] / area, mom["m01"] / area
    pts = c[:, 0, :].astype(float)
    du, dv = pts[:, 0] - cu, pts[:, 1] - cv_
    ang = np.mod(np.arctan2(dv, du), 2 * np.pi)
    b = np.minimum((ang / (2 * np.pi) * bins).astype(int), bins - 1)
    prof = np.zeros(bins)
    np.maximum.at(prof, b, np.hypot(du, dv))
    empty = prof == 0
    if empty.any() and (~empty).any():
        idx = np.arange(bins)
        prof[empty] = np.interp(idx[empty], idx[~empty], prof[~empty], period=bins)
    return prof / np.sqrt(area / np.pi), np.array([cu, cv_]), area


def best_roll(real_profiles: list[np.ndarray], model_profiles: list[np.ndarray]) -> tuple[float, float]:
    """(roll deg from +u towards +v, rms profile misfit): the one image rotation that best takes
    every model profile onto its real one (the sum of the frames' circular correlations)."""
    bins = len(real_profiles[0])
    corr = np.zeros(bins)
    sq = 0.0
    for r, m in zip(real_profiles, model_profiles):
        corr += np.fft.ifft(np.fft.fft(r) * np.conj(np.fft.fft(m))).real
        sq += float(np.dot(r, r) + np.dot(m, m))
    k = int(np.argmax(corr))
    a, b, c = corr[(k - 1) % bins], corr[k], corr[(k + 1) % bins]
    den = a - 2 * b + c
    frac = 0.5 * (a - c) / den if den < 0 else 0.0
    sse = max(sq - 2 * b, 0.0)
    return float((k + frac) * 360.0 / bins), float(np.sqrt(sse / (bins * len(real_profiles))))
