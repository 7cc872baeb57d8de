"""Trial renders of one frame: what `refine` sees of a pose (the moves are geometry/moves.py).

`TrialRenderer` renders poses with regolith at 1/binning of a render folder's camera (the
folder's own scenario: model, family, photometry; sensor noise, stars and motion blur off, the
exposure fixed at the folder's full scale, 16-bit), each as the folder's own frame id (so all
trials share one sampling pattern), and returns each as evaluate()'s RenderImages (I/F image,
true silhouette, shadow and depth truth; the binned camera's principal point).
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..geometry import Pose, binned_k
from ..render_folder import Render
from ..renderer import find_binary, resolve_model, run_render, trajectory_row
from .evaluate import RenderImages


class RenderFailed(Exception):
    pass


def binned(image: np.ndarray, binning: int) -> np.ndarray:
    """The image binned `binning` x `binning` (the mean of each block; a partial last block dropped)."""
    if binning == 1:
        return image
    h, w = image.shape
    hb, wb = h // binning, w // binning
    return image[: hb * binning, : wb * binning].reshape(hb, binning, wb, binning).mean(axis=(1, 3))


class TrialRenderer:
    """Renders poses of one frame at 1/binning of the folder's camera, by calling regolith."""

    def __init__(self, render: Render, frame: int, binning: int, spp: int, bounces: int, scratch: Path,
                 threads: int | None = None):
        self.render, self.frame, self.binning, self.threads = render, frame, binning, threads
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
        self._last: tuple[bytes, RenderImages] | None = None

    def __call__(self, pose: Pose) -> RenderImages:
        """The render of one pose (the last one is kept: settling and the derivatives ask again)."""
        key = np.concatenate([pose.cam_from_body.ravel(), pose.cam_body_km, pose.sun_dir_cam]).tobytes()
        if self._last is None or self._last[0] != key:
            self._last = (key, self.many([pose])[0])
        return self._last[1]

    def many(self, poses: list[Pose]) -> list[RenderImages]:
        """The frame rendered at each pose. One regolith run per pose, every one as the folder's
        frame id: the sampler's pattern is a function of (seed, frame, pixel), so all trials
        share it and differ only by the pose (trials as frames 0, 1, 2, ... of one run would
        differ by their sampling noise far more than by a 0.01 px move)."""
        return [self._one(p) for p in poses]

    def _one(self, pose: Pose) -> RenderImages:
        self.count += 1
        traj = self.scratch / "trial.csv"
        pd.DataFrame([trajectory_row(self.frame, pose, self.render.row(self.frame).get("time"))]).to_csv(
            traj, index=False, float_format="%.17g")
        out = self.scratch / "trial"
        failure = run_render(self.binary, self.scenario, traj, out, self.threads)
        if failure:
            raise RenderFailed(f"regolith render failed ({failure})")
        trial = Render(out)
        f = trial.frame_ids()[0]
        return RenderImages(trial.i_over_f(f), (self.k[0, 2], self.k[1, 2]), trial.mask(f) > 0, trial.shadow(f),
                            trial.depth(f))
