"""Trial poses of one frame and their renders: what `refine` varies and how it sees the result.

Poses are validation.pose.Pose: r_cam_body (body -> camera, OpenCV axes), cam_body_km (camera
position, body frame, km), sun_cam (unit vector to the Sun, camera frame). The Sun is fixed in
the body frame except when the body itself is turned (`spun`). The moves, each small and each
named by what it does to the image:
- `turned(pose, du, dv, roll)`: the camera turned (attitude), rad: the image moves by
  f tan(du) along +u, f tan(dv) along +v, and rolls by `roll` from +u towards +v about the
  principal point. Moves every pixel alike.
- `ranged(pose, factor)`: the camera moved along the line through the body centre (range x
  factor): the image scales about the body centre's projection.
- `orbited(pose, a, b)`: the camera moved around the body centre at constant range by the
  angles a (about the camera's y axis: the camera moves along its -x) and b (about its x axis:
  along +y) with the attitude turned with it, so the body centre stays on the same pixel: a
  lateral move of range x angle km with the attitude that undoes its image shift. What is left
  is the change of view direction: parallax across the body's depth, f a R / r px for a body of
  radius R at range r, and a different aspect of its relief and shadows.
- `spun(pose, axis, phase)`: the body turned by `phase` about its spin axis (body frame): the
  camera (position and attitude) and the Sun turn the other way. The body centre stays put.
  Against an orbit about the same axis it differs only in the Sun: only shading and shadows
  tell a turn of the body from a move of the camera around it.

`LevelRenderer` renders poses with regolith at 1/binning of a render folder's camera (the
folder's own scenario: model, family, photometry; sensor noise, stars and motion blur off, the
exposure fixed at the folder's full scale, 16-bit), each as the folder's own frame id (so all
trials share one sampling pattern), and returns each as (I/F image, body mask, shadow truth).
"""
from __future__ import annotations

import copy
import json
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from .io import Render
from .pose import Pose, axis_angle_matrix, matrix_to_quat
from .rendered import find_binary, resolve_model


class RenderFailed(Exception):
    pass


# --- moves ------------------------------------------------------------------------------------
def rot_cam(du_rad: float, dv_rad: float, roll_rad: float) -> np.ndarray:
    """Camera-frame rotation that moves the image by (atan du, atan dv) and rolls it."""
    ry = axis_angle_matrix([0, 1, 0], du_rad)
    rx = axis_angle_matrix([1, 0, 0], -dv_rad)
    rz = axis_angle_matrix([0, 0, 1], roll_rad)
    return rz @ rx @ ry


def with_attitude(pose: Pose, r_cam_body: np.ndarray) -> Pose:
    """The same camera position and Sun (body frame) under another attitude."""
    sun_cam = r_cam_body @ (pose.r_cam_body.T @ pose.sun_cam)
    return replace(pose, r_cam_body=r_cam_body, sun_cam=sun_cam / np.linalg.norm(sun_cam))


def turned(pose: Pose, du_rad: float, dv_rad: float, roll_rad: float = 0.0) -> Pose:
    return with_attitude(pose, rot_cam(du_rad, dv_rad, roll_rad) @ pose.r_cam_body)


def ranged(pose: Pose, factor: float) -> Pose:
    return replace(pose, cam_body_km=np.asarray(pose.cam_body_km, float) * factor)


def orbited(pose: Pose, a_rad: float, b_rad: float) -> Pose:
    """The camera moved around the body centre (angles about its own y, then x axis)."""
    if a_rad == 0 and b_rad == 0:
        return pose
    r = pose.r_cam_body
    rot = axis_angle_matrix(r.T @ np.array([0.0, 1.0, 0.0]), a_rad)
    rot = axis_angle_matrix(r.T @ np.array([1.0, 0.0, 0.0]), b_rad) @ rot
    # Points: R' (p - rot c) = R rot^T (p - rot c): the body seen as if turned by rot^T, the
    # centre's direction in the camera frame unchanged.
    return with_attitude(replace(pose, cam_body_km=rot @ pose.cam_body_km), r @ rot.T)


def spun(pose: Pose, axis: np.ndarray, phase_rad: float) -> Pose:
    """The body turned by phase about `axis` (body frame): camera and Sun turn the other way."""
    if phase_rad == 0:
        return pose
    r = axis_angle_matrix(axis, -phase_rad)
    sun_body = r @ pose.sun_body_km
    r_cb = pose.r_cam_body @ r.T
    sun_cam = r_cb @ sun_body
    return replace(pose, r_cam_body=r_cb, cam_body_km=r @ pose.cam_body_km,
                   sun_cam=sun_cam / np.linalg.norm(sun_cam))


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = (np.trace(a @ b.T) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def phase_between(nominal: Pose, refined: Pose, axis: np.ndarray) -> float:
    """The turn of the body (deg, about `axis`) between two poses: the change of the Sun's
    longitude about the axis in the body frame (the Sun is fixed in space; only a turn of the
    body moves it in the body frame)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = nominal.sun_body_km - np.dot(nominal.sun_body_km, axis) * axis
    b = refined.sun_body_km - np.dot(refined.sun_body_km, axis) * axis
    return float(np.degrees(np.arctan2(np.dot(np.cross(b, a), axis), np.dot(a, b))))


# --- rendering --------------------------------------------------------------------------------
def binned_k(k: np.ndarray, b: int) -> np.ndarray:
    """K of the camera binned b x b (pixel centres: (u + 0.5) / b - 0.5)."""
    out = np.asarray(k, float).copy()
    out[0, 0] /= b
    out[1, 1] /= b
    out[0, 2], out[1, 2] = (k[0, 2] + 0.5) / b - 0.5, (k[1, 2] + 0.5) / b - 0.5
    return out


def binned(image: np.ndarray, b: int) -> np.ndarray:
    if b == 1:
        return image
    h, w = image.shape
    hb, wb = h // b, w // b
    return image[: hb * b, : wb * b].reshape(hb, b, wb, b).mean(axis=(1, 3))


class LevelRenderer:
    """Renders poses of one frame at 1/bin of the folder's camera, by calling regolith."""

    def __init__(self, render: Render, frame: int, binning: int, spp: int, bounces: int, scratch: Path,
                 threads: int | None = None):
        self.render, self.frame, self.bin, self.threads = render, frame, binning, threads
        binary = find_binary()
        if binary is None:
            raise RenderFailed("regolith binary not found ($REGOLITH_BIN, target/release/regolith, PATH)")
        self.binary = binary
        model_path, note = resolve_model(render)
        if model_path is None:
            raise RenderFailed(note)
        scn = copy.deepcopy(render.scenario)
        if model_path:
            scn.setdefault("model", {})["file"] = model_path
        cam = scn.setdefault("camera", {})
        self.k = binned_k(render.K, binning)
        self.width, self.height = render.width // binning, render.height // binning
        cam["width"], cam["height"] = self.width, self.height
        cam.pop("fov_deg", None)  # focal_px gives the focal lengths; regolith refuses both
        cam["focal_px"] = [self.k[0, 0], self.k[1, 1]]
        cam["principal_point"] = [self.k[0, 2], self.k[1, 2]]
        scn.setdefault("trajectory", {})["file"] = ""
        scn.setdefault("output", {})["dir"] = "out"
        scn.setdefault("render", {}).update({"spp": int(spp), "max_bounces": int(bounces)})
        fs = render.full_scale
        if not fs:
            raise RenderFailed(f"{render.path}/manifest.json: no exposure.full_scale_radiance_w_m2_sr")
        exp = scn.setdefault("exposure", {})
        for key in [k for k in exp if k == "fill" or k.startswith("preview")]:
            del exp[key]  # auto exposure's settings: regolith refuses keys a fixed exposure does not read
        exp["mode"] = "fixed"
        sensor = scn.setdefault("sensor", {})
        if sensor.get("model", "ideal") == "ideal":
            exp["full_scale_radiance"] = float(fs)
        else:  # a detector model's scale follows from its exposure time
            exp.pop("full_scale_radiance", None)
            t = (render.manifest.get("exposure", {}) or {}).get("exposure_s")
            if not t:
                raise RenderFailed(f"{render.path}/manifest.json: no exposure.exposure_s for sensor.model "
                                   f"{sensor.get('model')!r}")
            sensor["exposure_s"] = float(t)
        sensor["bit_depth"] = 16
        sensor["noise"] = False
        for key in ("stars", "motion"):
            if isinstance(scn.get(key), dict) and "enabled" in scn[key]:
                scn[key]["enabled"] = False
        self.scratch = scratch
        self.scenario = scratch / f"scenario_{frame}_{binning}.json"
        self.scenario.write_text(json.dumps(scn))
        self.count = 0
        self._last: tuple[bytes, tuple] | None = None

    def __call__(self, pose: Pose):
        """The render of one pose (the last one is kept: settling and the derivatives ask again)."""
        key = np.concatenate([pose.r_cam_body.ravel(), pose.cam_body_km, pose.sun_cam]).tobytes()
        if self._last is None or self._last[0] != key:
            self._last = (key, self.many([pose])[0])
        return self._last[1]

    def many(self, poses: list[Pose]):
        """[(I/F image, body mask, shadow truth)] of the frame at each pose. One regolith run per
        pose, every one as the folder's frame id: the sampler's pattern is a function of (seed,
        frame, pixel), so all trials share it and differ only by the pose (trials as frames
        0, 1, 2, ... of one run would differ by their sampling noise far more than by a 0.01 px
        move)."""
        return [self._one(p) for p in poses]

    def _one(self, pose: Pose):
        self.count += 1
        row = self.render.row(self.frame)
        q = matrix_to_quat(pose.r_cam_body)
        sun = pose.sun_body_km
        cols = {"frame": int(self.frame), "cam_x": pose.cam_body_km[0], "cam_y": pose.cam_body_km[1],
                "cam_z": pose.cam_body_km[2], "sun_x": sun[0], "sun_y": sun[1], "sun_z": sun[2],
                "q_cam_w": q[0], "q_cam_x": q[1], "q_cam_y": q[2], "q_cam_z": q[3]}
        if isinstance(row.get("time"), str) and row.get("time"):
            cols["time"] = row["time"]
        traj = self.scratch / "trial.csv"
        pd.DataFrame([cols]).to_csv(traj, index=False, float_format="%.17g")
        out = self.scratch / "trial"
        cmd = [str(self.binary), "render", str(self.scenario), "--trajectory", str(traj), "--out", str(out),
               "--force", "--quiet"]
        if self.threads:
            cmd += ["--threads", str(self.threads)]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            msg = (done.stderr or done.stdout).strip().splitlines()
            raise RenderFailed(f"regolith render failed (exit {done.returncode}): {msg[-1] if msg else ''}")
        r = Render(out)
        f = r.frame_ids()[0]
        sh = r.shadow(f)
        return (r.i_over_f(f), r.mask(f) > 0,
                sh if sh is not None else np.zeros((self.height, self.width), bool))
