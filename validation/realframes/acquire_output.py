"""What acquire writes, and the regolith renders that score its finalists.

- CSV: the contract's trajectory rows in the body frame, as `regolith import` writes them
  (renderer.trajectory_row: frame, [time], cam_x..z km, sun_x..z km, q_cam_w..z = q_cam_body,
  scalar first, OpenCV camera axes; then the `x_source` and `x_attitude` columns);
- CSV with .toml: the scenario fragment (the camera's size, focal length and principal point,
  no distortion; the photometric preset of the rotation preset's body; the trajectory file), so
  that `regolith render CSV.toml --model PLY --out DIR` renders the fitted views;
- CSV with .report.csv: every distinct solution (rank, the shared unknowns, quick and rendered
  scores) and CSV with .summary.md.
"""
from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ..geometry import Pose
from ..render_folder import Render
from ..renderer import find_binary, run_render, trajectory_row
from .evaluate import EvaluationOptions, RenderImages, evaluate
from ..geometry.moves import ranged, turned
from . import segment
from .trial import RenderFailed



def rows(poses: list[Pose], times: list[str] | None, sources: list[str], note: str) -> pd.DataFrame:
    out = []
    for i, p in enumerate(poses):
        r = trajectory_row(i, p, times[i] if times else None)
        r["x_source"] = sources[i]
        r["x_attitude"] = note
        out.append(r)
    return pd.DataFrame(out)


def fragment(csv_name: str, width: int, height: int, k: np.ndarray, rotation: str | None, command: str) -> str:
    s = [f"# Scenario fragment written by python3 -m validation acquire beside {csv_name}.",
         f"#   {command}",
         "# Render it with the shape model:  regolith render THIS.toml --model MODEL.ply --out DIR",
         "# The camera: the given field, square pixels, principal point at the centre, no distortion.",
         'name = "acquire"', "",
         f'[trajectory]\nfile = "{csv_name}"', "",
         f"[camera]\nwidth = {width}\nheight = {height}\nfocal_px = [{float(k[0, 0])!r}, {float(k[1, 1])!r}]\n"
         f"principal_point = [{float(k[0, 2])!r}, {float(k[1, 2])!r}]"]
    if rotation:  # every rotation preset names its body's photometric preset (src/mission/rotation.rs tests it)
        s += ["", f'[photometry]\npreset = "{rotation}"']
    return "\n".join(s) + "\n"


def write_rows(path: Path, df: pd.DataFrame, header: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        f.write(header)
        df.to_csv(f, index=False, float_format="%.17g")


def render_poses(poses: list[Pose], width: int, height: int, k: np.ndarray, model: Path, rotation: str | None,
                 spp: int, threads: int | None, scratch: Path) -> Render:
    """The poses rendered by regolith on the (width, height, k) camera: ideal detector, no noise."""
    binary = find_binary()
    if binary is None:
        raise RenderFailed("regolith binary not found ($REGOLITH_BIN, target/release/regolith, PATH)")
    scratch.mkdir(parents=True, exist_ok=True)
    csv = scratch / "trial.csv"
    write_rows(csv, rows(poses, None, ["trial"] * len(poses), "acquire trial"), "")
    toml = scratch / "trial.toml"
    text = fragment(csv.name, width, height, k, rotation, "trial")
    text += (f'\n[model]\nfile = "{Path(model).resolve()}"\n\n[render]\nspp = {int(spp)}\nmax_bounces = 1\n\n'
             '[sensor]\nmodel = "ideal"\nnoise = false\nbit_depth = 16\n')
    toml.write_text(text)
    out = scratch / "render"
    failure = run_render(binary, toml, csv, out, threads)
    if failure:
        raise RenderFailed(f"regolith render failed ({failure})")
    return Render(out)


def silhouette_matched(pose: Pose, ev, k: np.ndarray) -> Pose:
    """The pose turned and ranged so that the render's rule silhouette takes the real one's
    centroid and area (evaluate()'s segmentations, unregistered)."""
    a, b = ev.seg_real.silhouette, ev.seg_render.silhouette
    if a.sum() < 10 or b.sum() < 10:
        return pose
    ca, cb = np.argwhere(a)[:, ::-1].mean(0), np.argwhere(b)[:, ::-1].mean(0)
    out = turned(pose, math.atan((ca[0] - cb[0]) / k[0, 0]), math.atan((ca[1] - cb[1]) / k[1, 1]))
    return ranged(out, math.sqrt(b.sum() / a.sum()))


def rendered_scores(reals: list[np.ndarray], poses: list[Pose], width: int, height: int, k: np.ndarray,
                    model: Path, rotation: str | None, spp: int, threads: int | None, correct: bool,
                    ) -> tuple[list[Pose], pd.DataFrame, list[np.ndarray]]:
    """evaluate() of each frame against a regolith render of its pose (at the pose, and after a
    similarity registration); with `correct`, each pose turned and ranged so that the render's
    silhouette (segment.py's rule) takes the real one's centroid and area, rendered and scored
    again. The silhouette, not the registration, moves the pose: the NCC's registration follows
    the shading the model gets wrong. (poses, per-frame scores, the depth truth of the first
    pass's renders: km along each pixel's ray, NaN on the sky)."""
    scratch = Path(tempfile.mkdtemp(prefix="regolith-acquire-"))
    try:
        passes = 2 if correct else 1
        table, depths = [], []
        for n in range(passes):
            render = render_poses(poses, width, height, k, model, rotation, spp, threads, scratch)
            if n == 0:
                depths = [render.depth(f) for f in render.frame_ids()]
            new = []
            for i, (real, pose) in enumerate(zip(reals, poses)):
                f = render.frame_ids()[i]
                img = RenderImages(render.i_over_f(f), (k[0, 2], k[1, 2]), render.mask(f) > 0, render.shadow(f))
                ev = evaluate(real, img, EvaluationOptions(motion="similarity"))
                ev0 = evaluate(real, img, EvaluationOptions(register=False))
                table.append(dict(stage="corrected" if n else "acquired", frame=i, iou=ev0.iou, ncc=ev0.ncc,
                                  iou_registered=ev.iou, ncc_registered=ev.ncc,
                                  shift_u_px=ev.registration.shift_u_px, shift_v_px=ev.registration.shift_v_px,
                                  rotation_deg=ev.registration.rotation_deg, scale=ev.registration.scale))
                new.append(silhouette_matched(pose, ev0, k))
            if n + 1 < passes:
                poses = new
        return poses, pd.DataFrame(table), depths
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
