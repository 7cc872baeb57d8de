"""`python3 -m validation refine REAL... DIR --sequence`: one fit of a real sequence with a shared
rotation model.

From the rows of a render folder (a first guess: `acquire`'s, or an importer's), all frames are
fitted together. Body frame W = the shape model's; poses are geometry.Pose (cam_from_body,
cam_body_km, sun_dir_cam; OpenCV axes, km); times are the rows' `time`, s.

The model: the camera's path in space is the rows'; the body turns under it about `axis` (body
frame, unit) at `rate` (rad/s), so frame i's body-frame pose is the row's with the rows' own turn
since t_ref undone and the model's done (moves.spun), t_ref the mean time:
    P_i = spun(spun(row_i, axis0, -rate0 dt_i), axis, rate dt_i + phase)
Unknowns
- shared: the spin rate; the pole (`--pole free`: two tilts of the axis; `fixed`: held); the
  phase (the body's turn at t_ref); the camera's direction seen from the body (two orbit angles,
  the same for every frame: the aspect); the Sun's direction (its longitude about the pole and
  its elevation, the same in space for every frame);
- per frame: attitude and range (the registration of the render to the real frame, re-solved at
  every trial, as single-frame refine does); the lateral position is the shared aspect's.

What measures what:
- The spin, from the real frames alone. Keypoints matched between the real frames of every
  pair (SIFT, ratio test, a RANSAC fundamental matrix) are placed on the model through the
  render's depth at frame i and projected into frame j: a turn of the body between i and j
  moves them along the spin, a 0.01 deg turn by ~0.04 px on a 400 px body. The rows' own phase
  per frame (and the aspect, the same for all) cancel in a pair: the pairs measure the rate (and
  with a free pole its axis), robustly (a Huber loss, 1 px). A point moves with the camera rig
  under a small turn (exact for a body of revolution about the axis); what that leaves is
  removed by iterating with fresh renders.
  The rate's 1-sigma is the larger of the least squares' and a leave-one-pair-out jackknife's.
  Not separable from the images: a drift of the camera around the body in space, which reads as
  spin (the model takes the camera's path from the rows).
- The phase, the aspect and the Sun, from the shading and the silhouettes against the model:
  Gauss-Newton on all frames' residuals stacked (refine's cost: each frame weighted by its
  independent residuals N_eff / (N s^2); gain, offset, attitude and range re-solved per frame
  through the registration), with priors (--phase-sigma-deg, --aspect-sigma-deg,
  --sun-sigma-deg) holding what the data do not.
Coarse to fine over refine's levels; at each level, rounds of: register every frame, the spin from
the keypoints, the Gauss-Newton step, until the spin moves by less than a tenth of its sigma.

Writes DIR/refine/: trajectory.csv (the fitted rows, the contract's CSV in the body frame, with
the folder's times), report.csv (per frame: the start's and the fit's NCC, IoU and shadow IoU,
the corrections, the matched keypoints and their reprojection RMS; on every row the rotation
model: `spin_deg_per_day`, `spin_sigma_deg_per_day`, the pole, the phase), summary.md.
"""
from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ..geometry import Pose, axis_angle_matrix, binned_k
from ..geometry.moves import orbited, ranged, spun, turned
from ..render_folder import Render
from . import reader
from .evaluate import Evaluation
from .refine import (RefineOptions, body_px, fixed_region, levels_of, match, silhouette_until_identity,
                     weight_of, STEP_PX)
from .trial import RenderFailed, TrialRenderer, binned

__all__ = ["SequenceOptions", "SequenceError", "RenderFailed", "run"]

DAY_S = 86400.0
HUBER_PX = 1.0          # the keypoints' loss turns linear beyond this (full-size px)
ATTITUDE_SIGMA_PX = 3.0  # the keypoints' prior on each frame's pointing, px of image motion
MIN_MATCHES = 12        # a pair with fewer keypoint matches is not used
SUN_STEP_RAD = math.radians(1.0)


class SequenceError(Exception):
    """Bad input for a sequence fit (exit 2)."""


@dataclass
class SequenceOptions:
    refine: RefineOptions = field(default_factory=RefineOptions)
    pole: str = "fixed"                          # fixed | free
    nominal_spin_deg_per_day: float | None = None   # the rows' rate; None: from the rows (hovering camera)
    fit_sun: bool = True
    aspect_sigma_deg: float = 5.0
    sun_sigma_deg: float = 10.0
    rounds: int = 3                              # spin / Gauss-Newton rounds per level
    keypoint_aspect: bool = False                # the shared view first fitted to the keypoints' motion
    features: int = 4000
    ratio: float = 0.8


@dataclass
class RotationModel:
    """The body's spin: about `axis` (body frame, unit) at `rate_rad_s`, times from `t_ref_s`."""
    axis: np.ndarray
    rate_rad_s: float
    t_ref_s: float


# --- the shared unknowns ------------------------------------------------------------------------
def perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def tilted(axis: np.ndarray, a_rad: float, b_rad: float) -> np.ndarray:
    """The axis tilted by small angles towards its two perpendiculars."""
    e1, e2 = perpendicular_basis(axis)
    out = np.asarray(axis, float) + math.tan(a_rad) * e1 + math.tan(b_rad) * e2
    return out / np.linalg.norm(out)


def sun_turned(pose: Pose, axis: np.ndarray, longitude_rad: float, elevation_rad: float) -> Pose:
    """The Sun turned about the pole by `longitude_rad`, then towards the pole by `elevation_rad`:
    the same turn in space for every frame (the pole is fixed in space)."""
    if longitude_rad == 0 and elevation_rad == 0:
        return pose
    s = pose.sun_body_km / np.linalg.norm(pose.sun_body_km)
    s = axis_angle_matrix(axis, longitude_rad) @ s
    e = np.cross(axis, s)
    if np.linalg.norm(e) > 1e-9:
        s = axis_angle_matrix(e / np.linalg.norm(e), -elevation_rad) @ s
    sun_cam = pose.cam_from_body @ s
    return Pose(pose.cam_from_body, pose.cam_body_km, sun_cam / np.linalg.norm(sun_cam), pose.sun_range_km)


def moved(poses: list[Pose], times_s: np.ndarray, model: RotationModel, x: dict) -> tuple[list[Pose], RotationModel]:
    """Every frame's pose under the shared unknowns x (rad; `spin` in rad over one day), and the
    rotation model they give. Missing keys are 0."""
    axis = tilted(model.axis, x.get("pole_a", 0.0), x.get("pole_b", 0.0))
    rate = model.rate_rad_s + x.get("spin", 0.0) / DAY_S
    out = []
    for p, t in zip(poses, times_s):
        dt = t - model.t_ref_s
        q = spun(p, model.axis, -model.rate_rad_s * dt)
        q = spun(q, axis, rate * dt + x.get("phase", 0.0))
        q = orbited(q, x.get("orbit_a", 0.0), x.get("orbit_b", 0.0))
        q = sun_turned(q, axis, x.get("sun_lon", 0.0), x.get("sun_el", 0.0))
        out.append(q)
    return out, RotationModel(axis, rate, model.t_ref_s)


def rate_from_rows(poses: list[Pose], times_s: np.ndarray, axis: np.ndarray) -> float:
    """The rows' own spin, rad/s: the camera's longitude about the axis against time (least
    squares), negated (the body turning by +w moves a camera fixed in space by -w). Right for a
    camera hovering in space (acquire's rows)."""
    e1, e2 = perpendicular_basis(axis)
    lon = np.unwrap([math.atan2(float(p.cam_body_km @ e2), float(p.cam_body_km @ e1)) for p in poses])
    if len(poses) < 2 or np.ptp(times_s) <= 0:
        return 0.0
    return -float(np.polyfit(times_s, lon, 1)[0])


# --- keypoints between real frames ---------------------------------------------------------------
def _u8(image: np.ndarray, body: np.ndarray) -> np.ndarray:
    vals = image[body] if body.any() else image.ravel()
    lo, hi = np.percentile(vals, [0.5, 99.8])
    return np.clip((image - lo) / max(hi - lo, 1e-12) * 255, 0, 255).astype(np.uint8)


@dataclass
class FrameKeypoints:
    points: np.ndarray          # [n, 2] (u, v) px of the level's grid
    descriptors: np.ndarray


def keypoints(image: np.ndarray, body: np.ndarray, n: int) -> FrameKeypoints:
    sift = cv2.SIFT_create(nfeatures=n)
    mask = body.astype(np.uint8) * 255
    kp, des = sift.detectAndCompute(_u8(image, body), mask)
    pts = np.array([k.pt for k in kp], float).reshape(-1, 2)
    return FrameKeypoints(pts, des if des is not None else np.zeros((0, 128), np.float32))


def matched(a: FrameKeypoints, b: FrameKeypoints, ratio: float, ransac_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Ratio-test matches kept by a RANSAC fundamental matrix: ([m, 2] in a, [m, 2] in b)."""
    if len(a.points) < 8 or len(b.points) < 8:
        return np.zeros((0, 2)), np.zeros((0, 2))
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(a.descriptors, b.descriptors, k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < ratio * m[1].distance]
    if len(good) < 8:
        return np.zeros((0, 2)), np.zeros((0, 2))
    pa = a.points[[m.queryIdx for m in good]]
    pb = b.points[[m.trainIdx for m in good]]
    _, inl = cv2.findFundamentalMat(pa, pb, cv2.FM_RANSAC, ransac_px, 0.999)
    if inl is None:
        return np.zeros((0, 2)), np.zeros((0, 2))
    keep = inl.ravel() > 0
    return pa[keep], pb[keep]


def back_projected(pose: Pose, k: np.ndarray, depth: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame points (km) seen at pixels uv through the render's depth (bilinear where all
    four neighbours are on the surface); (points [m, 3], ok [m])."""
    h, w = depth.shape
    u, v = uv[:, 0], uv[:, 1]
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    ok = (u0 >= 0) & (v0 >= 0) & (u0 + 1 < w) & (v0 + 1 < h)
    d = np.full(len(uv), np.nan)
    i = np.where(ok)[0]
    fu, fv = u[i] - u0[i], v[i] - v0[i]
    d[i] = (depth[v0[i], u0[i]] * (1 - fu) * (1 - fv) + depth[v0[i], u0[i] + 1] * fu * (1 - fv)
            + depth[v0[i] + 1, u0[i]] * (1 - fu) * fv + depth[v0[i] + 1, u0[i] + 1] * fu * fv)
    ok = np.isfinite(d)
    rays = np.column_stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones(len(uv))])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    pts = pose.cam_body_km + (rays * np.nan_to_num(d)[:, None]) @ pose.cam_from_body
    return pts, ok


def projected(pose: Pose, k: np.ndarray, pts_body: np.ndarray) -> np.ndarray:
    p = (pts_body - pose.cam_body_km) @ pose.cam_from_body.T
    return np.column_stack([k[0, 0] * p[:, 0] / p[:, 2] + k[0, 2], k[1, 1] * p[:, 1] / p[:, 2] + k[1, 2]])


@dataclass
class PairMatches:
    i: int
    j: int
    points_body: np.ndarray     # [m, 3] km: frame i's keypoints on the model at frame i's pose
    uv_j: np.ndarray            # [m, 2] px: where frame j's real image has them


@dataclass
class SpinFit:
    x: dict                     # the shared unknowns' correction: spin (rad/day), pole_a, pole_b (rad)
    sigma: dict
    rms_px: float
    matches: int
    pairs: int
    per_frame: dict             # frame index -> (matches, rms px)


@dataclass
class RealMatches:
    """Keypoints matched between the real frames of a pair, full-size px (u, v)."""
    i: int
    j: int
    uv_i: np.ndarray
    uv_j: np.ndarray


def real_matches(reals: list[np.ndarray], opts: SequenceOptions) -> list[RealMatches]:
    """Every pair's matches, once: they depend on the real frames only. The body: segment.py's
    silhouette of each frame (keypoints on the sky are noise)."""
    from . import segment
    kps = []
    for r in reals:
        # Off the limb by 3 % of the body's radius: a limb point is not a point of the surface.
        body = segment.segment(r).silhouette
        e = max(3, int(round(0.03 * math.sqrt(body.sum() / math.pi))))
        kps.append(keypoints(r, cv2.erode(body.astype(np.uint8), np.ones((2 * e + 1, 2 * e + 1), np.uint8)) > 0,
                             opts.features))
    out = []
    for i in range(len(reals)):
        for j in range(i + 1, len(reals)):
            a, b = matched(kps[i], kps[j], opts.ratio, 1.5)
            if len(a) >= MIN_MATCHES:
                out.append(RealMatches(i, j, a, b))
    return out


def pair_matches(matches: list[RealMatches], poses: list[Pose], depths: list[np.ndarray], binning: int,
                 k_full: np.ndarray) -> list[PairMatches]:
    """The matches placed on the model through each frame i's render depth (rendered at
    1/binning: full-size px u are at (u + 0.5) / b - 0.5 there)."""
    out = []
    for m in matches:
        lv = (m.uv_i + 0.5) / binning - 0.5
        pts, ok = back_projected(poses[m.i], binned_k(k_full, binning), depths[m.i], lv)
        if ok.sum() >= MIN_MATCHES:
            out.append(PairMatches(m.i, m.j, pts[ok], m.uv_j[ok]))
    return out


def spin_from_pairs(pairs: list[PairMatches], poses: list[Pose], times_s: np.ndarray, model: RotationModel,
                    k: np.ndarray, pole: str, attitude_sigma_px: float = ATTITUDE_SIGMA_PX,
                    aspect_sigma_rad: float = 0.0, jackknife: bool = True) -> SpinFit | None:
    """The spin correction (and the pole's, when free) that best carries each pair's keypoints
    from frame i to frame j; None without pairs. Each frame's attitude is a nuisance here (a
    small turn, prior `attitude_sigma_px` of image motion): the silhouettes hold the pointing,
    and a common shift of a frame's keypoints is not the spin's; what the spin alone moves is
    the surface against the limb, by the depth of each point."""
    if not pairs:
        return None
    names = ["spin"] + (["pole_a", "pole_b"] if pole == "free" else []) + (["orbit_a", "orbit_b"] if aspect_sigma_rad > 0 else [])
    n_frames = len(poses)
    f = 0.5 * (k[0, 0] + k[1, 1])
    # Per frame: two turns, the roll and the log of the range, each a prior of about
    # attitude_sigma_px of image motion at the edge of a body 0.05 rad across.
    att_sigma = np.array([attitude_sigma_px / f] * 2 + [attitude_sigma_px / (0.5 * f * 0.05)] * 2)

    def residual(vec, use=None):
        x = dict(zip(names, vec[: len(names)]))
        att = vec[len(names):].reshape(n_frames, 4)
        new, _ = moved(poses, times_s, model, x)
        new = [ranged(turned(p, *a[:3]), math.exp(a[3])) for p, a in zip(new, att)]
        res = []
        for n, pm in enumerate(pairs):
            if use is not None and n not in use:
                continue
            # A point seen at a pixel moves with the camera rig: X' = c' + R'^T R (X - c).
            a, b = poses[pm.i], new[pm.i]
            pts = b.cam_body_km + (pm.points_body - a.cam_body_km) @ (b.cam_from_body.T @ a.cam_from_body).T
            res.append((projected(new[pm.j], k, pts) - pm.uv_j).ravel())
        res.append((att / att_sigma).ravel())
        if aspect_sigma_rad > 0:
            res.append(np.array([x["orbit_a"], x["orbit_b"]]) / aspect_sigma_rad)
        return np.concatenate(res)

    n_obs = sum(2 * len(p.uv_j) for p in pairs)
    x0 = np.zeros(len(names) + 4 * n_frames)
    scale = np.concatenate([np.full(len(names), 1e-3), np.tile(att_sigma, n_frames)])
    fit = least_squares(residual, x0, loss="huber", f_scale=HUBER_PX, x_scale=scale)
    # Outliers (a RANSAC fundamental matrix keeps wrong matches along their epipolar lines) are
    # cut at 3 robust sigma (2 px at least), then the inliers fitted by plain least squares.
    d = np.hypot(*fit.fun[:n_obs].reshape(-1, 2).T)
    keep = d < max(2.0 * HUBER_PX, 3 * 1.4826 * float(np.median(d)))
    pairs = [PairMatches(p.i, p.j, p.points_body[kp], p.uv_j[kp]) for p, kp in
             zip(pairs, np.split(keep, np.cumsum([len(p.uv_j) for p in pairs])[:-1]))]
    pairs = [p for p in pairs if len(p.uv_j) >= MIN_MATCHES // 2]
    if not pairs:
        return None
    n_obs = sum(2 * len(p.uv_j) for p in pairs)
    fit = least_squares(residual, fit.x, x_scale=scale)
    r = fit.fun[:n_obs].reshape(-1, 2)
    d = np.hypot(r[:, 0], r[:, 1])
    j = fit.jac
    cov = np.linalg.pinv(j.T @ j) * max(float(np.mean(r.ravel() ** 2)), 1e-12) * n_obs / max(n_obs - len(x0), 1)
    sig = np.sqrt(np.clip(np.diag(cov), 0, None))[: len(names)]
    # Leave one pair out: what the pairs' disagreement says (model errors are shared within a pair).
    if jackknife and len(pairs) >= 3:
        jk = []
        for n in range(len(pairs)):
            use = set(range(len(pairs))) - {n}
            jk.append(least_squares(lambda v: residual(v, use), fit.x, x_scale=scale).x[: len(names)])
        jk = np.array(jk)
        m = len(pairs)
        sig = np.maximum(sig, np.sqrt((m - 1) / m * ((jk - jk.mean(0)) ** 2).sum(0)))
    per_frame = {}
    offsets = np.cumsum([0] + [len(p.uv_j) for p in pairs])
    for fr in sorted({p.j for p in pairs} | {p.i for p in pairs}):
        sel = np.concatenate([np.arange(offsets[n], offsets[n + 1]) for n, p in enumerate(pairs) if fr in (p.i, p.j)])
        per_frame[fr] = (len(sel), float(np.sqrt(np.mean(d[sel] ** 2))))
    return SpinFit(dict(zip(names, fit.x[: len(names)])), dict(zip(names, sig)), float(np.sqrt(np.mean(d ** 2))),
                   len(d), len(pairs), per_frame)


def aspect_from_keypoints(matches: list[RealMatches], poses: list[Pose], times_s: np.ndarray, model: RotationModel,
                          renderers: list[TrialRenderer], binning: int, k_full: np.ndarray, pole: str,
                          sigma_rad: float, log) -> tuple[dict, float, float]:
    """The shared view (two orbit angles about the body centre) under which the keypoints the real
    frames share move as the spin moves the model's surface: Nelder-Mead on their RMS (px, after
    the spin and each frame's pointing are fitted), each trial rendered for its depth, within
    3 sigma. The silhouettes and the shading hardly tell a spinning top's aspect; the surface's
    motion does. Returns (x, RMS at the start, RMS at the end)."""
    from scipy.optimize import minimize

    def rms(v):
        if np.any(np.abs(v) > 3 * sigma_rad):
            return 1e9
        x = {"orbit_a": float(v[0]), "orbit_b": float(v[1])}
        trial, _ = moved(poses, times_s, model, x)
        depths = [r(p).depth for r, p in zip(renderers, trial)]
        fit = spin_from_pairs(pair_matches(matches, trial, depths, binning, k_full), trial, times_s, model, k_full,
                              pole, jackknife=False)
        return fit.rms_px if fit is not None else 1e9

    start = rms(np.zeros(2))
    step = min(sigma_rad, math.radians(2.0))
    res = minimize(rms, np.zeros(2), method="Nelder-Mead",
                   options=dict(initial_simplex=np.array([[0, 0], [step, 0], [0, step]]),
                                xatol=math.radians(0.05), fatol=1e-3, maxiter=40))
    log(f"  keypoints' aspect: orbit {math.degrees(res.x[0]):+.3f}, {math.degrees(res.x[1]):+.3f} deg: RMS "
        f"{start:.3f} -> {res.fun:.3f} px ({res.nfev} trials)")
    if not res.fun < start:
        return {}, start, start
    return {"orbit_a": float(res.x[0]), "orbit_b": float(res.x[1])}, start, float(res.fun)


# --- the shading: phase, aspect and Sun ---------------------------------------------------------
def shared_gauss_newton(reals, poses: list[Pose], times_s, model: RotationModel, renderers: list[TrialRenderer],
                        names: list[str], sigmas: np.ndarray, x: np.ndarray, radius_km: float,
                        opts: SequenceOptions, log) -> tuple[np.ndarray, list[Pose], RotationModel, bool]:
    """One damped Gauss-Newton step on the shared unknowns `names` (values so far x, rad, their
    priors' sigmas) over every frame's residual, the per-frame registration re-solving attitude,
    range, gain and offset (variable projection). Returns (x, poses, model, stepped): poses and
    model with the step folded in."""
    ro = opts.refine
    # At the poses as they are (their silhouettes registered): the steps below keep the body
    # centre on its pixel, and the silhouettes are registered again after the step.
    bases = [match(real, r(p), ro, register=False) for real, r, p in zip(reals, renderers, poses)]
    regions = [fixed_region(b.region) for b in bases]

    def residuals_at(images_per_frame):
        return [match(real, im, ro, scores=False, register=False, region=reg).residual
                for real, im, reg in zip(reals, images_per_frame, regions)]

    def render_all(ps):
        return [r(p) for r, p in zip(renderers, ps)]

    r0 = residuals_at(render_all(poses))
    weights = [weight_of(r, reg) for r, reg in zip(r0, regions)]
    px = max(min(body_px(p, renderers[0].k, radius_km) for p in poses), 1.0)
    steps = np.array([SUN_STEP_RAD if n.startswith("sun") else STEP_PX / px for n in names])
    jac = [np.zeros((len(r), len(names))) for r in r0]
    for n, nm in enumerate(names):
        plus, _ = moved(poses, times_s, model, {nm: steps[n]})
        minus, _ = moved(poses, times_s, model, {nm: -steps[n]})
        rp, rm = residuals_at(render_all(plus)), residuals_at(render_all(minus))
        for f in range(len(poses)):
            jac[f][:, n] = (rp[f] - rm[f]) / (2 * steps[n])
    prior = 1.0 / sigmas ** 2
    hess = sum(w * jf.T @ jf for w, jf in zip(weights, jac)) + np.diag(prior)
    grad = sum(w * jf.T @ rf for w, jf, rf in zip(weights, jac, r0)) + prior * x
    cost0 = sum(w * float(rf @ rf) for w, rf in zip(weights, r0)) + float(prior @ x ** 2)
    damping = 1e-3
    for _ in range(5):
        dx = np.linalg.solve(hess + damping * np.diag(np.diag(hess)), -grad)
        cand, cmodel = moved(poses, times_s, model, dict(zip(names, dx)))
        rc = residuals_at(render_all(cand))
        cost = sum(w * float(rf @ rf) for w, rf in zip(weights, rc)) + float(prior @ (x + dx) ** 2)
        if cost < cost0:
            log("    shared Gauss-Newton: " + ", ".join(f"{nm} {math.degrees(v):+.4f} deg"
                                                      for nm, v in zip(names, x + dx)))
            return x + dx, cand, cmodel, bool(np.any(np.abs(dx) > 0.05 * steps))
        damping *= 4
    log("    shared Gauss-Newton: no step lowers the cost")
    return x, poses, model, False


# --- the fit ------------------------------------------------------------------------------------
def frame_times_s(render: Render, frames: list[int]) -> np.ndarray:
    if "time" not in render.frames.columns:
        raise SequenceError(f"{render.path}/frames.csv: no `time` column: a sequence fit needs each frame's time")
    raw = [render.row(f).get("time") for f in frames]
    try:
        t = pd.to_datetime(pd.Series(raw), utc=True, format="ISO8601")
        secs = ((t - t.iloc[0]).dt.total_seconds()).to_numpy(float)
    except (ValueError, TypeError):
        try:
            secs = np.array([float(x) for x in raw]) - float(raw[0])
        except (TypeError, ValueError):
            raise SequenceError(f"{render.path}/frames.csv: `time` {raw[0]!r}: expected ISO-8601 UTC or seconds")
    if not np.all(np.isfinite(secs)) or len(set(secs.tolist())) < len(secs):
        raise SequenceError(f"{render.path}/frames.csv: frames {frames} need distinct, finite times")
    return secs


@dataclass
class SequenceResult:
    frames: list[int]
    names: list[str]
    times_s: np.ndarray
    start_poses: list[Pose]
    poses: list[Pose]
    model: RotationModel
    nominal_rate_rad_s: float
    rate_source: str
    spin: SpinFit | None
    shared: dict
    start_scores: list[Evaluation]
    scores: list[Evaluation]
    level_px: tuple[int, int]
    notes: list[str] = field(default_factory=list)


def register_all(reals, poses, renderers, ro, log, tag) -> tuple[list[Pose], list[Evaluation]]:
    out, evs = [], []
    for f, (real, p, r) in enumerate(zip(reals, poses, renderers)):
        q, ev = silhouette_until_identity(real, p, r, ro)
        out.append(q)
        evs.append(ev)
    log(f"  {tag}: registered: NCC " + ", ".join(f"{e.ncc:.4f}" for e in evs) + "; IoU "
        + ", ".join(f"{e.iou:.4f}" for e in evs))
    return out, evs


def fit(real_images: list[np.ndarray], render: Render, frames: list[int], opts: SequenceOptions, scratch: Path,
        log=print) -> SequenceResult:
    ro = opts.refine
    times = frame_times_s(render, frames)
    start = [render.pose(f) for f in frames]
    axis0 = np.asarray(ro.spin_axis, float)
    axis0 /= np.linalg.norm(axis0)
    row_rate = rate_from_rows(start, times, axis0)
    if opts.nominal_spin_deg_per_day is not None:
        rate0, source = math.radians(opts.nominal_spin_deg_per_day) / DAY_S, "given"
    else:
        rate0, source = row_rate, "the rows (a camera hovering in space)"
    model = RotationModel(axis0, rate0, float(np.mean(times)))
    # The rows turn the body at their own rate: re-express them at the nominal one.
    if opts.nominal_spin_deg_per_day is not None:
        start_model = RotationModel(axis0, row_rate, model.t_ref_s)
        start, _ = moved(start, times, start_model, {"spin": (rate0 - row_rate) * DAY_S})
    radius = render.bounding_radius_km
    if not np.isfinite(radius):
        radius = 0.3 * float(np.linalg.norm(start[0].cam_body_km))
    names = ["phase", "orbit_a", "orbit_b"] + (["sun_lon", "sun_el"] if opts.fit_sun else [])
    sigmas = np.radians([ro.phase_sigma_deg, opts.aspect_sigma_deg, opts.aspect_sigma_deg]
                        + ([opts.sun_sigma_deg] * 2 if opts.fit_sun else []))
    shared = np.zeros(len(names))
    poses = list(start)
    spin = None
    start_scores = None
    renderers = reals = None
    matches = real_matches(real_images, opts)
    first_level, aspect = True, {}
    log(f"  keypoints: {sum(len(m.uv_i) for m in matches)} matches between the real frames in {len(matches)} pairs")
    for b in levels_of(render, ro):
        renderers = [TrialRenderer(render, f, b, ro.spp, ro.bounces, scratch, ro.threads) for f in frames]
        reals = [binned(im, b)[: renderers[0].height, : renderers[0].width] for im in real_images]
        if start_scores is None:
            start_scores = [match(real, r(p), ro, register=False) for real, r, p in zip(reals, renderers, start)]
        poses, evs = register_all(reals, poses, renderers, ro, log, f"1/{b}")
        if first_level and matches and opts.keypoint_aspect:
            x, _, _ = aspect_from_keypoints(matches, poses, times, model, renderers, b, render.K, opts.pole,
                                            math.radians(opts.aspect_sigma_deg), log)
            if x:
                poses, model = moved(poses, times, model, x)
                aspect = {n: aspect.get(n, 0.0) + v for n, v in x.items()}
                poses, evs = register_all(reals, poses, renderers, ro, log, f"1/{b} keypoints' aspect")
        first_level = False
        for rnd in range(opts.rounds):
            images = [r(p) for r, p in zip(renderers, poses)]
            pairs = pair_matches(matches, poses, [im.depth for im in images], b, render.K)
            spin = spin_from_pairs(pairs, poses, times, model, render.K, opts.pole)
            moved_spin = False
            if spin is not None:
                poses, model = moved(poses, times, model, spin.x)
                moved_spin = abs(spin.x["spin"]) > 0.1 * max(spin.sigma["spin"], 1e-12)
                log(f"  1/{b} round {rnd + 1}: spin {math.degrees(model.rate_rad_s) * DAY_S:.3f} "
                    f"+- {math.degrees(spin.sigma['spin']):.3f} deg/day ({spin.matches} keypoints in "
                    f"{spin.pairs} pairs, RMS {spin.rms_px:.3f} px)")
            else:
                log(f"  1/{b} round {rnd + 1}: no pair of frames with {MIN_MATCHES} keypoint matches: spin held")
            shared, poses, model, stepped = shared_gauss_newton(reals, poses, times, model, renderers, names, sigmas,
                                                                shared, radius, opts, log)
            poses, evs = register_all(reals, poses, renderers, ro, log, f"1/{b} round {rnd + 1}")
            if not moved_spin and not stepped:
                break
    scores = [match(real, r(p), ro, register=False) for real, r, p in zip(reals, renderers, poses)]
    totals = dict(zip(names, shared))
    for n, v in aspect.items():
        totals[n] = totals.get(n, 0.0) + v
    return SequenceResult(frames, [], times, start, poses, model, rate0, source, spin, totals,
                          start_scores, scores, (renderers[0].width, renderers[0].height))


def run(reals: list[Path], render: Render, frames: list[int] | None, opts: SequenceOptions, out: Path,
        log=print, argv=None) -> tuple[SequenceResult, pd.DataFrame]:
    """Fits the sequence and writes out/ (sequence_report.py)."""
    from . import sequence_report
    from .compare import pairs_of, real_on_render_grid
    pairs = pairs_of(reals, render, frames)
    if len(pairs) < 2 or len({f for _, f in pairs}) < 2:
        raise SequenceError("a sequence fit needs two frames or more (REAL... DIR, one real frame per render frame)")
    if opts.pole not in ("fixed", "free"):
        raise SequenceError(f"--pole {opts.pole!r}: expected fixed or free")
    images = []
    for p, _ in pairs:
        real = reader.read(p, opts.refine.orientation, opts.refine.real_unit)
        images.append(real_on_render_grid(real.image, render.width, render.height))
    out.mkdir(parents=True, exist_ok=True)
    shm = Path("/dev/shm")
    scratch = Path(tempfile.mkdtemp(prefix="regolith-sequence-", dir=shm if shm.is_dir() else None))
    try:
        result = fit(images, render, [f for _, f in pairs], opts, scratch, log)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    result.names = [p.name for p, _ in pairs]
    return result, sequence_report.write(out, render, result, opts, argv)
