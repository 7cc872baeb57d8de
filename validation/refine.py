"""`python3 -m validation refine REAL... DIR`: render-and-match refinement of a frame's pose.

From the nominal rows of a render folder (frames.csv: q_cam_body, cam_body, the Sun; the body
frame is W), regolith renders the frame again at trial poses and each render is matched to the
real frame. Seven unknowns per frame:
- camera attitude (3): a small rotation of the camera frame, R' = R(delta) R_cam_body, as
  rotations about the camera's y (moves the image along +u: atan(du / fx)), x (along -v) and z
  (roll, from +u towards +v);
- camera position (3): the range along the line to the body centre, and two lateral offsets
  perpendicular to it (km, body frame). A lateral move changes the view almost as a turn of the
  body does (only the Sun tells them apart), so it is held to the nominal position by a prior:
  the search pays 1e-4 of NCC per (offset / `--position-sigma` x range)^2 (default 1 %);
- the body's rotation phase (1): a turn of the body about its spin axis (`--spin-axis`, body
  frame, default +z), applied as the opposite turn of camera and Sun about that axis.

Coarse to fine (`--levels`, default 4,2,1: the image binned 4 x 4, then 2 x 2, then full size,
or the largest binning that keeps `--max-size` px): at every level,
1. attitude and range in closed form from the registration of render to real (similarity:
   shift, roll, scale; compare.register): the rotation that moves the render onto the real
   frame, the range divided by the scale; repeated until the shift is below 0.02 px;
2. lateral position and phase by Nelder-Mead (scipy) on the agreement after step 1's
   registration: the NCC of the brightness-fitted render (Match.score; the silhouette IoU and
   the shadow IoU, real dark pixels against the render's shadow truth, are computed with it
   and reported), each trial rendered at the level's size;
3. step 1 again at the best point.
The renders use the folder's own scenario (model, family, photometry) with the sensor's random
effects, stars and motion blur off, the exposure fixed at the folder's full scale, `--spp`
samples and `--bounces` bounces.

Writes DIR/refine/: trajectory.csv (the refined rows, the contract's CSV in the body frame:
frame, time, cam_x..z, sun_x..z, q_cam_w..z, exposure_s) and report.csv (per frame: the
correction from nominal to refined: attitude angle, boresight and roll, deg; the image
shift it makes at the principal point, px; position, range and lateral, km; phase, deg; the
body centre's projection moved, px; and the agreement before and after), summary.md.
"""
from __future__ import annotations

import copy
import json
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from . import realframe, register as reg_mod, segment, similarity
from .io import Render
from .pose import Pose, axis_angle_matrix, matrix_to_quat
from .rendered import find_binary, resolve_model


@dataclass
class RefineOptions:
    levels: tuple[int, ...] = (4, 2, 1)
    max_size: int = 512                 # the finest level's larger side at most this, px
    spp: int = 16
    bounces: int = 2
    iterations: int = 40                # Nelder-Mead evaluations per level
    spin_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fit_position: bool = True           # lateral position (the range is always fitted)
    position_sigma: float = 0.01        # the nominal lateral position's uncertainty, fraction of the range
    fit_phase: bool = True
    orientation: str = "auto"
    real_unit: str | None = None
    shadow_fraction: float = 0.05
    threads: int | None = None


# NCC units per sigma^2 of lateral position: a whole sigma costs what a 1e-4 drop of NCC does.
PRIOR_WEIGHT = 1e-4


class RenderFailed(Exception):
    pass


# --- poses ------------------------------------------------------------------------------------
def rot_cam(du_rad: float, dv_rad: float, roll_rad: float) -> np.ndarray:
    """Camera-frame rotation that moves the image by (atan du, atan dv) and rolls it."""
    ry = axis_angle_matrix([0, 1, 0], du_rad)
    rx = axis_angle_matrix([1, 0, 0], -dv_rad)
    rz = axis_angle_matrix([0, 0, 1], roll_rad)
    return rz @ rx @ ry


def lateral_axes(pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (body frame): from the body centre to the camera, and two perpendicular to it
    (camera x and y projected)."""
    d = pose.cam_body_km / np.linalg.norm(pose.cam_body_km)
    x = pose.r_cam_body[0] - np.dot(pose.r_cam_body[0], d) * d
    x /= np.linalg.norm(x)
    return d, x, np.cross(d, x)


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


def with_attitude(pose: Pose, r_cam_body: np.ndarray) -> Pose:
    sun_cam = r_cam_body @ pose.sun_body_km
    return replace(pose, r_cam_body=r_cam_body, sun_cam=sun_cam / np.linalg.norm(sun_cam))


def with_position(pose: Pose, cam_body_km: np.ndarray) -> Pose:
    return replace(pose, cam_body_km=np.asarray(cam_body_km, float))


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = (np.trace(a @ b.T) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


# --- rendering --------------------------------------------------------------------------------
class LevelRenderer:
    """Renders poses of one frame at 1/bin of the folder's camera, by calling regolith."""

    def __init__(self, render: Render, frame: int, binning: int, opts: RefineOptions, scratch: Path):
        self.render, self.frame, self.bin, self.opts = render, frame, binning, opts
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
        k = render.K
        self.width, self.height = render.width // binning, render.height // binning
        cam["width"], cam["height"] = self.width, self.height
        cam["focal_px"] = [k[0, 0] / binning, k[1, 1] / binning]
        cam["principal_point"] = [(k[0, 2] + 0.5) / binning - 0.5, (k[1, 2] + 0.5) / binning - 0.5]
        scn.setdefault("trajectory", {})["file"] = ""
        scn.setdefault("output", {})["dir"] = "out"
        scn.setdefault("render", {}).update({"spp": int(opts.spp), "max_bounces": int(opts.bounces)})
        fs = render.full_scale
        if not fs:
            raise RenderFailed(f"{render.path}/manifest.json: no exposure.full_scale_radiance_w_m2_sr")
        scn.setdefault("exposure", {}).update({"mode": "fixed", "full_scale_radiance": float(fs)})
        scn.setdefault("sensor", {})["bit_depth"] = 16
        if isinstance(scn.get("sensor"), dict):
            scn["sensor"]["noise"] = False
        for key in ("stars", "motion"):
            if isinstance(scn.get(key), dict) and "enabled" in scn[key]:
                scn[key]["enabled"] = False
        self.scratch = scratch
        self.scenario = scratch / f"scenario_{frame}_{binning}.json"
        self.scenario.write_text(json.dumps(scn))
        self.count = 0

    def __call__(self, pose: Pose):
        """(I/F image, class mask, shadow truth) of the frame at `pose`."""
        self.count += 1
        row = self.render.row(self.frame)
        q = matrix_to_quat(pose.r_cam_body)
        cols = {"frame": int(self.frame), "cam_x": pose.cam_body_km[0], "cam_y": pose.cam_body_km[1],
                "cam_z": pose.cam_body_km[2]}
        sun = pose.sun_body_km
        cols.update({"sun_x": sun[0], "sun_y": sun[1], "sun_z": sun[2],
                     "q_cam_w": q[0], "q_cam_x": q[1], "q_cam_y": q[2], "q_cam_z": q[3]})
        if isinstance(row.get("time"), str) and row.get("time"):
            cols["time"] = row["time"]
        traj = self.scratch / "trial.csv"
        pd.DataFrame([cols]).to_csv(traj, index=False, float_format="%.17g")
        out = self.scratch / "trial"
        cmd = [str(self.binary), "render", str(self.scenario), "--trajectory", str(traj), "--out", str(out),
               "--force", "--quiet"]
        if self.opts.threads:
            cmd += ["--threads", str(self.opts.threads)]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            msg = (done.stderr or done.stdout).strip().splitlines()
            raise RenderFailed(f"regolith render failed (exit {done.returncode}): {msg[-1] if msg else ''}")
        r = Render(out)
        f = r.frame_ids()[0]
        sh = r.shadow(f)
        return r.i_over_f(f), r.mask(f) > 0, (sh if sh is not None else np.zeros((self.height, self.width), bool))


# --- matching ---------------------------------------------------------------------------------
def binned(image: np.ndarray, b: int) -> np.ndarray:
    if b == 1:
        return image
    h, w = image.shape
    hb, wb = h // b, w // b
    return image[: hb * b, : wb * b].reshape(hb, b, wb, b).mean(axis=(1, 3))


@dataclass
class Match:
    reg: reg_mod.Registration
    ncc: float
    iou: float
    shadow_iou: float

    @property
    def score(self) -> float:
        """What the search maximises: the image NCC after registration. The silhouette and the
        shadows are the image's strongest structure, so they weigh in it; their IoUs are
        reported but not searched: pixel-centre masks change in whole-pixel steps, which a
        simplex cannot follow."""
        return self.ncc if np.isfinite(self.ncc) else -1.0


def match(real: np.ndarray, image: np.ndarray, mask: np.ndarray, shadow: np.ndarray, k: np.ndarray,
          shadow_fraction: float, motion: str = "similarity") -> Match:
    c = (k[0, 2], k[1, 2])
    reg = reg_mod.register(real, image, c, motion)
    valid = reg_mod.valid_area(image.shape, reg)
    sw = np.nan_to_num(reg_mod.warp_to_real(image, reg))
    mw = reg_mod.warp_to_real(mask.astype(float), reg, nearest=True, fill=0) > 0
    shw = (reg_mod.warp_to_real(shadow.astype(float), reg, nearest=True, fill=0) > 0) & mw
    seg_r = segment.segment(real, shadow_fraction, valid)
    seg_s = segment.segment(np.where(valid, sw, np.nan), shadow_fraction, valid)
    region = valid & (seg_r.silhouette | mw)
    fit = similarity.linear_fit(real, sw, region)
    ncc = similarity.ncc(real, fit.gain * sw + fit.offset, region)
    body = valid & mw
    dark = body & (real < seg_r.shadow_threshold)
    return Match(reg, ncc, segment.iou(seg_r.silhouette, seg_s.silhouette, valid),
                 segment.iou(dark, shw, body) if shw.any() or dark.any() else float("nan"))


def attitude_from(pose: Pose, reg: reg_mod.Registration, k: np.ndarray, with_scale: bool) -> Pose:
    """The pose that moves the render by the registration (shift, roll; scale through range)."""
    r = rot_cam(np.arctan(reg.shift_u_px / k[0, 0]), np.arctan(reg.shift_v_px / k[1, 1]),
                np.radians(reg.rotation_deg))
    out = with_attitude(pose, r @ pose.r_cam_body)
    if with_scale and np.isfinite(reg.scale) and reg.scale > 0:
        out = with_position(out, pose.cam_body_km / reg.scale)
    return out


def settle(real, pose: Pose, renderer: LevelRenderer, k: np.ndarray, opts: RefineOptions, rounds: int = 6):
    """Step 1: attitude (and range) from the registration, until the shift is under 0.02 px."""
    last = None
    for _ in range(rounds):
        image, mask, shadow = renderer(pose)
        m = match(real, image, mask, shadow, k, opts.shadow_fraction)
        last = m
        moved = np.hypot(m.reg.shift_u_px, m.reg.shift_v_px)
        if moved < 0.02 and abs(m.reg.rotation_deg) < 1e-3 and abs(m.reg.scale - 1) < 1e-4:
            break
        pose = attitude_from(pose, m.reg, k, with_scale=True)
    return pose, last


def refine_frame(real_full: np.ndarray, render: Render, frame: int, opts: RefineOptions, scratch: Path, log=print):
    from scipy.optimize import minimize
    nominal = render.pose(frame)
    axis = np.asarray(opts.spin_axis, float)
    axis /= np.linalg.norm(axis)
    pose = nominal
    levels = [b for b in opts.levels if max(render.width, render.height) / b <= opts.max_size] or [max(opts.levels)]
    history = {}
    for b in levels:
        renderer = LevelRenderer(render, frame, b, opts, scratch)
        k = render.K.copy()
        k[0, 0] /= b
        k[1, 1] /= b
        k[0, 2], k[1, 2] = (k[0, 2] + 0.5) / b - 0.5, (k[1, 2] + 0.5) / b - 0.5
        real = binned(real_full, b)[: renderer.height, : renderer.width]
        if b == levels[0]:
            img0, m0, s0 = renderer(nominal)
            history["nominal"] = match(real, img0, m0, s0, k, opts.shadow_fraction)
        pose, m = settle(real, pose, renderer, k, opts)
        log(f"  frame {frame}, 1/{b}: attitude settled, NCC {m.ncc:.4f}, IoU {m.iou:.4f}, shadow IoU {m.shadow_iou:.4f}")
        free = (2 if opts.fit_position else 0) + (1 if opts.fit_phase else 0)
        if free and opts.iterations > 0:
            base = pose
            rng = float(np.linalg.norm(base.cam_body_km))
            d, ex, ey = lateral_axes(base)
            # Steps: a lateral move and a phase that shift the image by ~1 px at this level.
            step_km = rng / k[0, 0]
            step_ph = np.radians(1.0) * b
            best = {"score": -np.inf, "pose": base, "match": m}

            def trial(x):
                p = base
                i = 0
                if opts.fit_position:
                    p = with_position(p, base.cam_body_km + (x[0] * ex + x[1] * ey) * step_km)
                    i = 2
                if opts.fit_phase:
                    p = spun(p, axis, x[i] * step_ph)
                image, mask, shadow = renderer(p)
                mm = match(real, image, mask, shadow, k, opts.shadow_fraction)
                if mm.score - prior(x) > best["score"]:
                    best.update(score=mm.score - prior(x), pose=attitude_from(p, mm.reg, k, with_scale=True),
                                match=mm)
                return -(mm.score - prior(x))

            def prior(x):
                # A lateral move is nearly the same image as a turn of the body: the nominal
                # position's uncertainty keeps it from wandering along that valley.
                if not opts.fit_position:
                    return 0.0
                lat = np.hypot(x[0], x[1]) * step_km
                return PRIOR_WEIGHT * (lat / (opts.position_sigma * rng)) ** 2

            x0 = np.zeros(free)
            simplex = np.vstack([x0] + [x0 + 1.0 * np.eye(free)[i] for i in range(free)])
            minimize(trial, x0, method="Nelder-Mead",
                     options={"maxfev": opts.iterations, "initial_simplex": simplex, "xatol": 0.01, "fatol": 1e-6})
            pose = best["pose"]
            pose, m = settle(real, pose, renderer, k, opts)
            log(f"  frame {frame}, 1/{b}: position/phase searched ({renderer.count} renders), NCC {m.ncc:.4f}, "
                f"IoU {m.iou:.4f}, shadow IoU {m.shadow_iou:.4f}")
        history["final"] = m
        history["k"] = k
    return nominal, pose, history


def phase_between(nominal: Pose, refined: Pose, axis: np.ndarray) -> float:
    """The body phase (deg) that turns the nominal camera position's azimuth about `axis` into the
    refined one (the part of the correction a turn of the body explains)."""
    a = nominal.cam_body_km - np.dot(nominal.cam_body_km, axis) * axis
    b = refined.cam_body_km - np.dot(refined.cam_body_km, axis) * axis
    ang = np.arctan2(np.dot(np.cross(b, a), axis), np.dot(a, b))
    return float(np.degrees(ang))


def report_row(frame: int, render: Render, nominal: Pose, refined: Pose, history: dict, axis) -> dict:
    k = render.K
    dr = refined.r_cam_body @ nominal.r_cam_body.T
    # Boresight and roll of the correction.
    z = dr @ np.array([0, 0, 1.0])
    bore = float(np.degrees(np.arccos(np.clip(z[2], -1, 1))))
    du = k[0, 0] * z[0] / z[2]
    dv = k[1, 1] * z[1] / z[2]
    x = dr @ np.array([1, 0, 0.0])
    roll = float(np.degrees(np.arctan2(x[1], x[0])))
    pc_n, pc_r = nominal.centre_cam_km, refined.centre_cam_km
    com_n = k @ pc_n / pc_n[2]
    com_r = k @ pc_r / pc_r[2]
    n0, n1 = history["nominal"], history["final"]
    return {
        "frame": frame,
        "attitude_deg": rotation_angle_deg(refined.r_cam_body, nominal.r_cam_body),
        "boresight_deg": bore, "roll_deg": roll,
        "shift_u_px": float(-du), "shift_v_px": float(-dv), "shift_px": float(np.hypot(du, dv)),
        "position_km": float(np.linalg.norm(refined.cam_body_km - nominal.cam_body_km)),
        "range_km": float(np.linalg.norm(refined.cam_body_km) - np.linalg.norm(nominal.cam_body_km)),
        "phase_deg": phase_between(nominal, refined, np.asarray(axis, float) / np.linalg.norm(axis)),
        "com_moved_px": float(np.hypot(com_r[0] - com_n[0], com_r[1] - com_n[1])),
        "ncc_nominal": n0.ncc, "iou_nominal": n0.iou, "shadow_iou_nominal": n0.shadow_iou,
        "shift_px_nominal": float(np.hypot(n0.reg.shift_u_px, n0.reg.shift_v_px)),
        "ncc_refined": n1.ncc, "iou_refined": n1.iou, "shadow_iou_refined": n1.shadow_iou,
        "shift_px_refined": float(np.hypot(n1.reg.shift_u_px, n1.reg.shift_v_px)),
    }


def trajectory_rows(render: Render, frame: int, pose: Pose) -> dict:
    row = render.row(frame)
    q = matrix_to_quat(pose.r_cam_body)
    sun = pose.sun_body_km
    out = {"frame": int(frame)}
    if isinstance(row.get("time"), str) and row.get("time"):
        out["time"] = row["time"]
    out.update({"cam_x": pose.cam_body_km[0], "cam_y": pose.cam_body_km[1], "cam_z": pose.cam_body_km[2],
                "sun_x": sun[0], "sun_y": sun[1], "sun_z": sun[2],
                "q_cam_w": q[0], "q_cam_x": q[1], "q_cam_y": q[2], "q_cam_z": q[3]})
    if "exposure_s" in row and np.isfinite(row["exposure_s"]):
        out["exposure_s"] = float(row["exposure_s"])
    return out


def run(reals: list[Path], render: Render, frames: list[int] | None, opts: RefineOptions, out: Path,
        log=print, argv=None) -> pd.DataFrame:
    from .compare import pairs_of
    out.mkdir(parents=True, exist_ok=True)
    # Trial renders are small and many: in memory where there is a tmpfs (regolith syncs every file).
    shm = Path("/dev/shm")
    scratch = Path(tempfile.mkdtemp(prefix="regolith-refine-", dir=shm if shm.is_dir() else None))
    rows, traj = [], []
    try:
        for real_path, f in pairs_of(reals, render, frames):
            rf = realframe.read(real_path, opts.orientation, opts.real_unit)
            img = rf.image
            if img.shape != (render.height, render.width):
                img = realframe.resample_to(img, render.width, render.height)
            img = np.where(np.isfinite(img), img, np.nanmedian(img))
            log(f"refining frame {f} against {real_path.name} ...")
            nominal, refined, hist = refine_frame(img, render, f, opts, scratch, log)
            rows.append({"real": real_path.name, **report_row(f, render, nominal, refined, hist, opts.spin_axis)})
            traj.append(trajectory_rows(render, f, refined))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    rep = pd.DataFrame(rows)
    rep.to_csv(out / "report.csv", index=False, float_format="%.6f")
    tdf = pd.DataFrame(traj)
    with open(out / "trajectory.csv", "w") as fh:
        fh.write(f"# refined by python3 -m validation refine from {render.path} (W = the body frame)\n")
        tdf.to_csv(fh, index=False, float_format="%.17g")
    lines = [f"# Refined poses of {render.path}", ""]
    if argv is not None:
        lines += ["    python3 -m validation " + " ".join(argv), ""]
    cols = ["frame", "attitude_deg", "boresight_deg", "roll_deg", "shift_px", "position_km", "range_km",
            "phase_deg", "ncc_nominal", "ncc_refined", "iou_nominal", "iou_refined", "shadow_iou_nominal",
            "shadow_iou_refined"]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in rep.iterrows():
        lines.append("| " + " | ".join(f"{r[c]:.4f}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    lines += ["", f"Levels 1/{', 1/'.join(map(str, opts.levels))} (at most {opts.max_size} px), {opts.spp} spp, "
              f"{opts.bounces} bounces, {opts.iterations} Nelder-Mead evaluations per level; spin axis "
              f"{tuple(opts.spin_axis)} (body frame).", ""]
    (out / "summary.md").write_text("\n".join(lines))
    return rep


def one_line(rep: pd.DataFrame) -> str:
    def m(c):
        return float(rep[c].mean()) if c in rep and len(rep) else float("nan")
    return (f"refine: {len(rep)} frame(s): correction {m('shift_px'):.2f} px / {m('attitude_deg'):.4f} deg, "
            f"position {m('position_km'):.4g} km, phase {m('phase_deg'):.3f} deg; "
            f"ncc {m('ncc_nominal'):.3f} -> {m('ncc_refined'):.3f}, iou {m('iou_nominal'):.3f} -> {m('iou_refined'):.3f}")
