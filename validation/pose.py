"""Poses and projections of one frame, from a frames.csv row.

Conventions (README, CONTRACT): quaternions Hamilton, scalar first; q_cam_body rotates vectors
from the body frame into the camera frame (v_cam = R v_body); camera frame OpenCV (x right, y
down, z along the boresight); lengths km; image (u, v) = (column, row) px, the centre of the
top-left pixel at (0, 0); no distortion unless the manifest says otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


def quat_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Hamilton, scalar first: R with v' = R v (normalised first)."""
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Inverse of quat_to_matrix: (w, x, y, z) with w >= 0."""
    m = np.asarray(r, float)
    t = np.trace(m)
    if t > 0:
        s = 2 * np.sqrt(1 + t)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q if q[0] >= 0 else -q


def axis_angle_matrix(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * kx + (1 - np.cos(angle_rad)) * kx @ kx


@dataclass
class Pose:
    """One frame's geometry.

    r_cam_body: 3x3, body -> camera. cam_body_km: camera position in the body frame.
    sun_cam: unit vector to the Sun, camera frame. sun_range_km: Sun distance from the body.
    """
    r_cam_body: np.ndarray
    cam_body_km: np.ndarray
    sun_cam: np.ndarray
    sun_range_km: float

    @classmethod
    def from_row(cls, row) -> "Pose":
        r = quat_to_matrix(row["q_cam_body_w"], row["q_cam_body_x"], row["q_cam_body_y"],
                           row["q_cam_body_z"])
        cam = np.array([row["cam_body_x"], row["cam_body_y"], row["cam_body_z"]], float)
        sun = np.array([row["sun_cam_x"], row["sun_cam_y"], row["sun_cam_z"]], float)
        sun_range = float(row["sun_range_km"]) if "sun_range_km" in row and np.isfinite(
            row["sun_range_km"]) else 1.495978707e8
        return cls(r, cam, sun / np.linalg.norm(sun), sun_range)

    @property
    def centre_cam_km(self) -> np.ndarray:
        """The body centre in the camera frame, km."""
        return -self.r_cam_body @ self.cam_body_km

    @property
    def sun_body_km(self) -> np.ndarray:
        """The Sun's position relative to the body centre, body frame, km."""
        return self.r_cam_body.T @ self.sun_cam * self.sun_range_km

    def perturbed(self, rng: np.random.Generator, position_km: float, attitude_deg: float) -> "Pose":
        """A pose with Gaussian errors: position (km, per axis) and attitude (deg, per axis)."""
        if position_km <= 0 and attitude_deg <= 0:
            return self
        cam = self.cam_body_km + rng.normal(0, position_km, 3) if position_km > 0 else self.cam_body_km
        r = self.r_cam_body
        if attitude_deg > 0:
            rot = rng.normal(0, np.radians(attitude_deg), 3)
            ang = np.linalg.norm(rot)
            if ang > 0:
                r = axis_angle_matrix(rot, ang) @ r
        # The Sun is far: its camera-frame direction turns with the camera.
        sun = r @ (self.r_cam_body.T @ self.sun_cam)
        return replace(self, r_cam_body=r, cam_body_km=cam, sun_cam=sun)


def project(k: np.ndarray, p_cam: np.ndarray) -> np.ndarray:
    """Pinhole projection of camera-frame points (..., 3) to (..., 2) px (u, v)."""
    p = np.asarray(p_cam, float)
    uvw = p @ np.asarray(k, float).T
    return uvw[..., :2] / uvw[..., 2:3]


def sun_image_direction(k: np.ndarray, centre_cam: np.ndarray, sun_cam: np.ndarray):
    """Direction in the image (unit (du, dv)) in which the Sun lies, seen from the body centre.

    The derivative of the projection of centre + t * sun at t = 0. Returns (direction, size)
    with size = |d(x/z, y/z)/dt| * |centre|, which is sin(phase) for a body on the boresight;
    direction is None when size < 1e-6 (Sun on the line of sight: phase 0 or 180).
    """
    x, y, z = centre_cam
    sx, sy, sz = sun_cam
    dx = sx / z - x * sz / z ** 2
    dy = sy / z - y * sz / z ** 2
    fx, fy = k[0, 0], k[1, 1]
    du, dv = fx * dx, fy * dy
    size = np.hypot(dx, dy) * np.linalg.norm(centre_cam)
    n = np.hypot(du, dv)
    if size < 1e-6 or n == 0:
        return None, float(size)
    return np.array([du / n, dv / n]), float(size)


def apparent_radius_px(k: np.ndarray, range_km: float, radius_km: float) -> float:
    """f tan(asin(R / d)) with f the mean focal length, px (the renderer's definition)."""
    f = 0.5 * (k[0, 0] + k[1, 1])
    return float(f * np.tan(np.arcsin(min(1.0, radius_km / range_km))))


def look_at(cam_w) -> np.ndarray:
    """R (W -> camera, rows: the camera's OpenCV axes in W) of a camera at cam_w (km) looking at
    the origin, image up towards +z_W: the renderer's default when a trajectory row has no q_cam
    columns."""
    z = -np.asarray(cam_w, float) / np.linalg.norm(cam_w)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    y = -(up - np.dot(up, z) * z)
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.stack([x, y, z])


def sun_at_phase(cam_w, phase_deg: float, image_angle_deg: float, distance_km: float = 1.495978707e8):
    """Sun position (km, W) at `phase_deg` from the camera direction (seen from the body centre at
    the origin), lying in the look_at camera's image at `image_angle_deg` from +u towards +v."""
    r = look_at(cam_w)
    c = np.asarray(cam_w, float) / np.linalg.norm(cam_w)
    a, p = np.radians(phase_deg), np.radians(image_angle_deg)
    return distance_km * (np.cos(a) * c + np.sin(a) * (np.cos(p) * r[0] + np.sin(p) * r[1]))

