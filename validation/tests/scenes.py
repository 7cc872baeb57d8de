"""Scene builders for the tests: trajectories written as regolith reads them (km, W = body)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from validation.geometry import AU_KM, axis_angle_matrix, look_at_cam_from_w, matrix_to_quat, sun_at_phase  # noqa: F401

AU = AU_KM
# Ryugu's spin (the `ryugu` preset: Watanabe et al. 2019, 7.63262 h), deg/s.
RYUGU_SPIN_DEG_PER_S = 360.0 / (7.63262 * 3600.0)
# The potato's view compare and refine are tested on (km, body frame).
POTATO_CAM = np.array([0.3, -3.0, 0.8])


def write_trajectory(path, rows: list[dict]) -> None:
    pd.DataFrame(rows).to_csv(path, index=False, float_format="%.17g")


def rotated_camera(cam_w, axis_cam, angle_deg: float) -> np.ndarray:
    """q_cam (w, x, y, z) of the look-at camera turned by angle_deg about a camera-frame axis."""
    r = axis_angle_matrix(axis_cam, np.radians(angle_deg)) @ look_at_cam_from_w(cam_w)
    return matrix_to_quat(r)


def focal_px(width: int, fov_deg: float) -> float:
    return width / 2 / np.tan(np.radians(fov_deg) / 2)


def fov_for_radius(width: int, radius_px: float, radius_km: float, range_km: float) -> float:
    """Full horizontal FOV (deg) that gives the sphere an apparent radius of radius_px."""
    f = radius_px / np.tan(np.arcsin(radius_km / range_km))
    return float(2 * np.degrees(np.arctan(width / 2 / f)))


def row_of(cam, r, sun):
    q = matrix_to_quat(r)
    return dict(frame=0, cam_x=cam[0], cam_y=cam[1], cam_z=cam[2], sun_x=sun[0], sun_y=sun[1], sun_z=sun[2],
                q_cam_w=q[0], q_cam_x=q[1], q_cam_y=q[2], q_cam_z=q[3])


def synthetic(render, warp, gain=1.7, offset=0.004, noise=0.0, seed=0):
    """A "real" frame from a render folder's frame 0 (render_folder.Render): its I/F image moved
    by the 2 x 3 warp through exact B-spline resampling, times gain, plus offset and noise."""
    from validation.realframes import register as reg_mod
    s = render.i_over_f(0)
    real, _ = reg_mod.resample(s, reg_mod.inverse(np.asarray(warp, float)))
    real = gain * real + offset
    if noise:
        real = real + np.random.default_rng(seed).normal(0, noise, real.shape)
    return real


def spun_view(lat, lon, roll, phase, az, range_km, t_s, spin_deg_per_s=RYUGU_SPIN_DEG_PER_S) -> dict:
    """Trajectory row fields (body frame) of a camera hovering in space at (lat, lon, range_km) at
    t = 0, the Sun at `phase` and azimuth `az`, seen t_s later on a body spinning about +z."""
    import math
    d0 = np.array([math.cos(math.radians(lat)) * math.cos(math.radians(lon)),
                   math.cos(math.radians(lat)) * math.sin(math.radians(lon)), math.sin(math.radians(lat))])
    cam0 = d0 * range_km
    sun0 = sun_at_phase(cam0, phase, az, AU)
    turn = axis_angle_matrix([0, 0, 1], -math.radians(spin_deg_per_s * t_s))
    cam, sun = turn @ cam0, turn @ sun0
    q = rotated_camera(cam, [0, 0, 1], roll)
    return dict(cam_x=cam[0], cam_y=cam[1], cam_z=cam[2], sun_x=sun[0], sun_y=sun[1], sun_z=sun[2],
                q_cam_w=q[0], q_cam_x=q[1], q_cam_y=q[2], q_cam_z=q[3])
