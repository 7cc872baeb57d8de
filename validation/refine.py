"""`python3 -m validation refine REAL... DIR`: render-and-match refinement of a frame's pose.

From the nominal rows of a render folder (frames.csv: q_cam_body, cam_body, the Sun; W = the body
frame), regolith renders the frame again at trial poses (trial.py: the moves and the renders)
and each render is matched to the real frame. Seven unknowns: camera attitude (3), camera
position (3: range and two lateral), the body's rotation phase (1).

What one frame can tell apart (the covariance this command reports measures it per frame):
- attitude (image shift, roll) and range (image scale) are seen directly and strongly: the
  registration of render to real (register.py, similarity) measures them to a few thousandths
  of a pixel, so they are solved in closed form from it, without a prior;
- a lateral move of the camera is, to first order, a turn of the camera by offset / range:
  only the parallax across the body's depth (f offset R / r^2 px) and the change of aspect tell
  them apart, so the two are correlated to 0.9 and more and the lateral position is held on the
  nominal ray (range only) unless `--position-sigma-km` gives its prior;
- a turn of the body about its spin axis is a move of the camera around it plus a turn of the
  Sun in the body frame: the phase is seen through the shading and the shadows (and the aspect),
  weakly; it is fitted with a prior (`--phase-sigma-deg`, 1 deg).

Estimation, coarse to fine (`--levels`, default 4,2,1: binned 4 x 4, 2 x 2, full size, or the
binnings that keep `--max-size` px):
1. "registered" solution (nominal + registration): at each level, attitude and range from the
   registration (shift, roll, scale), re-rendered until the shift is under 0.02 px;
2. "full" solution: from there, Gauss-Newton (Levenberg-Marquardt damped) on the phase (and the
   lateral position when it has a prior), variable projection: for every trial pose, attitude,
   range, gain and offset are re-solved by the registration, and the cost is
       N_eff / (N s^2) sum (real - gain render - offset)^2  +  sum (x_i / sigma_i)^2
   over the overlap, with s^2 the residual's mean square at the current pose and N_eff the
   number of independent residuals (N over the area of its autocorrelation's central lobe:
   model errors are correlated over many pixels, so they weigh as the few samples they are).
   Derivatives by central differences of renders (steps that move the body's points by ~1 px);
   then step 1 again at the new pose. On a synthetic frame (s -> 0) the priors fade and the pose
   is recovered; on a real one the model error sets s and the priors hold what the data do not.
3. "pointed" solution, at the finest level: the nominal attitude turned by a translation-only
   registration (the pointing alone). The base is whichever of pointed and registered matches
   better (roll and scale from a frame's registration can follow model error, not the pose).
4. Acceptance: the full solution is kept only if it removes at least `--min-gain` (10 %) of the
   base's misfit (1 - NCC), does not lower the silhouette or shadow IoU by more than 0.01 (the
   shadows by the same rule on both images), and each prior parameter stays within 3 sigma;
   else the base is kept. All three are reported.
5. Observability (`--no-covariance` to skip): at the finest level, the Jacobian of the residual
   in all seven unknowns (14 renders), its information matrix (the weight above), and from its
   inverse the 1-sigma of each unknown the frame alone gives and their correlations.

Renders: the folder's own scenario (model, family, photometry) with the sensor's random
effects, stars and motion blur off, the exposure fixed at the folder's full scale, `--spp`
samples and `--bounces` bounces.

Writes DIR/refine/: trajectory.csv (the accepted rows: the contract's CSV in the body frame:
frame, time, cam_x..z, sun_x..z, q_cam_w..z, exposure_s), trajectory_pointed.csv,
trajectory_registered.csv and trajectory_full.csv (the three solutions), report.csv (per frame:
the nominal offset; for each solution the correction from nominal: attitude angle, boresight
and roll, deg; image shift at the principal point, px; range and lateral position, km; phase,
deg; and NCC, SSIM, IoU, shadow IoU; which one was accepted and why; the observability),
summary.md.
"""
from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from . import realframe, register as reg_mod, segment, similarity
from .io import Render
from .pose import Pose, matrix_to_quat
from .trial import (LevelRenderer, RenderFailed, binned, orbited, phase_between, ranged, rotation_angle_deg,
                    spun, turned)

__all__ = ["RefineOptions", "RenderFailed", "run", "one_line"]


@dataclass
class RefineOptions:
    levels: tuple[int, ...] = (4, 2, 1)
    max_size: int = 512                 # the finest level's larger side at most this, px
    spp: int = 16
    bounces: int = 2
    iterations: int = 6                 # Gauss-Newton iterations per level
    spin_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fit_phase: bool = True
    phase_sigma_deg: float = 1.0        # prior: the rotation model's uncertainty
    position_sigma_km: float = 0.0      # prior on the lateral position; 0: held on the nominal ray
    min_gain: float = 0.1               # share of the registered misfit the full solution must remove
    covariance: bool = True
    orientation: str = "auto"
    real_unit: str | None = None
    shadow_fraction: float = 0.05
    threads: int | None = None


STEP_PX = 1.0          # finite-difference steps move the body's points by about this much
PRIOR_LIMIT = 3.0      # a full solution beyond this many sigma of its prior is refused
IOU_LOSS = 0.02        # a step that lowers the silhouette IoU by more is refused


# --- matching ---------------------------------------------------------------------------------
@dataclass
class Eval:
    """A trial render matched to the real frame (after registration)."""
    reg: reg_mod.Registration
    ncc: float
    residual: np.ndarray            # real - gain x render - offset over `region`, real grid
    region: np.ndarray
    ssim: float = float("nan")
    iou: float = float("nan")
    shadow_iou: float = float("nan")        # real dark pixels vs the render's shadow truth (compare's)
    shadow_iou_rule: float = float("nan")   # the rule's dark pixels of both images (no truth involved)

    @property
    def misfit(self) -> float:
        return 1.0 - self.ncc if np.isfinite(self.ncc) else 2.0


def evaluate(real: np.ndarray, trial, k: np.ndarray, shadow_fraction: float, region: np.ndarray | None = None,
             initial: np.ndarray | None = None, full: bool = True, register: bool = True,
             motion: str = "similarity") -> Eval:
    """Registers the render (similarity) and measures it against the real frame. With `region`
    the residual is taken there (fixed across the trials of one derivative); `full` adds SSIM and
    the IoUs; `register=False` keeps the identity warp (the covariance's raw derivatives)."""
    image, mask, shadow = trial
    c = (k[0, 2], k[1, 2])
    if register:
        reg = reg_mod.register(real, image, c, motion, initial=initial)
    else:
        reg = reg_mod.Registration(np.array([[1.0, 0, 0], [0, 1.0, 0]]), "none", 0.0, 0.0, 0.0, 1.0, (0.0, 0.0),
                                   float("nan"), float("nan"), True)
    valid = reg_mod.valid_area(image.shape, reg)
    sw = np.nan_to_num(reg_mod.warp_to_real(image, reg)) if register else image
    mw = reg_mod.warp_to_real(mask.astype(float), reg, nearest=True, fill=0) > 0 if register else mask
    seg_r = segment.segment(real, shadow_fraction, valid) if (full or region is None) else None
    if region is None:
        region = valid & (seg_r.silhouette | mw)
    fit = similarity.linear_fit(real, sw, region)
    resid = real[region] - fit.gain * sw[region] - fit.offset if np.isfinite(fit.gain) else real[region] * 0 + 1e9
    ev = Eval(reg, similarity.ncc(real, sw, region), resid, region)
    if full:
        shw = (reg_mod.warp_to_real(shadow.astype(float), reg, nearest=True, fill=0) > 0) & mw
        seg_s = segment.segment(np.where(valid, sw, np.nan), shadow_fraction, valid)
        ev.ssim = similarity.ssim(real, fit.gain * sw + fit.offset, region)
        ev.iou = segment.iou(seg_r.silhouette, seg_s.silhouette, valid)
        body = valid & mw
        dark = body & (real < seg_r.shadow_threshold)
        ev.shadow_iou = segment.iou(dark, shw, body) if (shw.any() or dark.any()) else float("nan")
        dark_s = body & (np.nan_to_num(sw) < seg_s.shadow_threshold)
        ev.shadow_iou_rule = segment.iou(dark, dark_s, body) if (dark_s.any() or dark.any()) else float("nan")
    return ev


def fixed_region(region: np.ndarray, margin: int = 6) -> np.ndarray:
    """The region of one derivative: eroded, and `margin` px inside the frame, so that the small
    moves of the trials never take a pixel of it outside a render (where the warp has no data)."""
    out = cv2.erode(region.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    inner = np.zeros_like(out)
    inner[margin:-margin, margin:-margin] = True
    return out & inner


def effective_pixels(residual: np.ndarray, region: np.ndarray) -> float:
    """N / A, A = the area (px) under the central lobe (above 0.05) of the residual's normalised
    autocorrelation over the region: the number of independent samples in a correlated misfit."""
    img = np.zeros(region.shape)
    img[region] = residual - residual.mean()
    h, w = img.shape
    shape = (2 * h, 2 * w)
    ac = np.fft.irfft2(np.abs(np.fft.rfft2(img, s=shape)) ** 2, s=shape)
    cnt = np.fft.irfft2(np.abs(np.fft.rfft2(region.astype(float), s=shape)) ** 2, s=shape)
    if ac[0, 0] <= 0:
        return float(region.sum())
    rho = np.fft.fftshift(np.where(cnt > 0.5, ac / np.maximum(cnt, 1), 0) / (ac[0, 0] / cnt[0, 0]))
    cy, cx = h, w
    lim = max(2, min(h, w) // 4)
    sub = rho[cy - lim: cy + lim + 1, cx - lim: cx + lim + 1]
    n, lab = cv2.connectedComponents((sub > 0.05).astype(np.uint8), connectivity=4)
    lobe = lab == lab[lim, lim]
    area = float(sub[lobe].sum())
    return float(region.sum()) / max(area, 1.0)


# --- the registered solution: attitude and range ------------------------------------------------
def attitude_from(pose: Pose, reg: reg_mod.Registration, k: np.ndarray) -> Pose:
    """The pose that moves the render by the registration: shift and roll by turning the camera,
    scale by the range."""
    out = turned(pose, np.arctan(reg.shift_u_px / k[0, 0]), np.arctan(reg.shift_v_px / k[1, 1]),
                 np.radians(reg.rotation_deg))
    if np.isfinite(reg.scale) and reg.scale > 0:
        out = ranged(out, 1.0 / reg.scale)
    return out


def settled(reg: reg_mod.Registration) -> bool:
    return np.hypot(reg.shift_u_px, reg.shift_v_px) < 0.02 and abs(reg.rotation_deg) < 1e-3 \
        and abs(reg.scale - 1) < 1e-4


def settle(real, pose: Pose, renderer: LevelRenderer, opts: RefineOptions, rounds: int = 6,
           motion: str = "similarity"):
    """Step 1: attitude and range from the registration until it is the identity; returns the
    pose and its (full) evaluation. A round that loses silhouette IoU (0.02) is undone: the
    registration's NCC can rise on a shrinking overlap (a runaway scale) while the pose worsens."""
    prev = None
    for i in range(rounds + 1):
        ev = evaluate(real, renderer(pose), renderer.k, opts.shadow_fraction, motion=motion)
        if prev is not None and np.isfinite(prev[1].iou) and not ev.iou >= prev[1].iou - IOU_LOSS:
            return prev
        if settled(ev.reg) or i == rounds:
            return pose, ev
        prev = (pose, ev)
        pose = attitude_from(pose, ev.reg, renderer.k)
    raise AssertionError("unreachable")


# --- the full solution: phase and lateral position with priors ---------------------------------
@dataclass
class Outer:
    """The weakly observed unknowns: their names, steps, prior sigmas (rad) and values so far."""
    names: list[str]
    sigma: np.ndarray
    x: np.ndarray

    @classmethod
    def of(cls, opts: RefineOptions, range_km: float) -> "Outer":
        names, sig = [], []
        if opts.fit_phase:
            names.append("phase")
            sig.append(np.radians(opts.phase_sigma_deg))
        if opts.position_sigma_km > 0:
            names += ["orbit_a", "orbit_b"]
            sig += [opts.position_sigma_km / range_km] * 2
        return cls(names, np.array(sig, float), np.zeros(len(names)))


def moved(pose: Pose, names: list[str], dx: np.ndarray, axis: np.ndarray) -> Pose:
    d = dict(zip(names, dx))
    p = orbited(pose, d.get("orbit_a", 0.0), d.get("orbit_b", 0.0))
    return spun(p, axis, d.get("phase", 0.0))


def body_px(pose: Pose, k: np.ndarray, radius_km: float) -> float:
    """The body's radius in the image, px (from the bounding radius)."""
    return 0.5 * (k[0, 0] + k[1, 1]) * radius_km / max(np.linalg.norm(pose.cam_body_km), 1e-9)


def gauss_newton(real, pose: Pose, outer: Outer, renderer: LevelRenderer, opts: RefineOptions, radius_km: float,
                 log=print, motion: str = "similarity"):
    """Levenberg-Marquardt on outer.x (in place) from a settled pose; returns (pose, evaluation)."""
    axis = np.asarray(opts.spin_axis, float)
    axis /= np.linalg.norm(axis)
    k, sf = renderer.k, opts.shadow_fraction
    n = len(outer.names)
    h = np.full(n, STEP_PX / max(body_px(pose, k, radius_km), 1.0))
    lam_prior = 1.0 / outer.sigma ** 2
    base = evaluate(real, renderer(pose), k, sf, motion=motion)
    mu = 1e-3
    for it in range(opts.iterations):
        region = fixed_region(base.region)
        b0 = evaluate(real, renderer(pose), k, sf, region=region, initial=base.reg.warp, full=False, motion=motion)
        r0 = b0.residual
        trials = []
        for i in range(n):
            for s in (1, -1):
                trials.append(moved(pose, outer.names, s * h[i] * np.eye(n)[i], axis))
        evs = [evaluate(real, t, k, sf, region=region, initial=base.reg.warp, full=False, motion=motion)
               for t in renderer.many(trials)]
        jac = np.stack([(evs[2 * i].residual - evs[2 * i + 1].residual) / (2 * h[i]) for i in range(n)], axis=1)
        s2 = float(np.mean(r0 ** 2))
        w = effective_pixels(r0, region) / (r0.size * max(s2, 1e-30))
        hess = w * jac.T @ jac + np.diag(lam_prior)
        grad = w * jac.T @ r0 + lam_prior * outer.x
        cost0 = w * float(r0 @ r0) + float(lam_prior @ outer.x ** 2)
        accepted = False
        for _ in range(5):
            dx = np.linalg.solve(hess + mu * np.diag(np.diag(hess)), -grad)
            cand = moved(pose, outer.names, dx, axis)
            ce = evaluate(real, renderer(cand), k, sf, region=region, initial=base.reg.warp, full=False, motion=motion)
            cost = w * float(ce.residual @ ce.residual) + float(lam_prior @ (outer.x + dx) ** 2)
            if cost < cost0:
                accepted = True
                mu = max(mu / 3, 1e-6)
                break
            mu *= 4
        if not accepted:
            log(f"    Gauss-Newton: no step lowers the cost (iteration {it + 1}); stopped")
            break
        new_pose, new_base = settle(real, cand, renderer, opts, motion=motion)
        if not new_base.iou >= base.iou - IOU_LOSS:
            log(f"    Gauss-Newton: the step loses silhouette IoU ({base.iou:.3f} -> {new_base.iou:.3f}); stopped")
            break
        outer.x = outer.x + dx
        pose, base = new_pose, new_base
        log("    Gauss-Newton " + ", ".join(f"{nm} {np.degrees(v):+.4f} deg" for nm, v in zip(outer.names, outer.x))
            + f": NCC {base.ncc:.5f}")
        if np.all(np.abs(dx) < 0.05 * h):
            break
    return pose, base


# --- observability --------------------------------------------------------------------------------
SOLUTIONS = ("pointed", "registered", "full")
UNKNOWNS = ["att_u_deg", "att_v_deg", "roll_deg", "range_pct", "lateral_a_km", "lateral_b_km", "phase_deg"]


def observability(real, pose: Pose, renderer: LevelRenderer, opts: RefineOptions, radius_km: float):
    """(sigma per unknown in UNKNOWNS' units, correlation matrix): from the Jacobian of the raw
    residual (no registration; gain and offset refitted) in all seven unknowns at `pose`."""
    k, sf = renderer.k, opts.shadow_fraction
    axis = np.asarray(opts.spin_axis, float)
    axis /= np.linalg.norm(axis)
    rng = float(np.linalg.norm(pose.cam_body_km))
    rp = max(body_px(pose, k, radius_km), 1.0)
    f = 0.5 * (k[0, 0] + k[1, 1])
    # (move, step in the move's own unit, that unit in the reported one)
    moves = [
        (lambda p, s: turned(p, s, 0, 0), STEP_PX / f, np.degrees(1)),
        (lambda p, s: turned(p, 0, s, 0), STEP_PX / f, np.degrees(1)),
        (lambda p, s: turned(p, 0, 0, s), STEP_PX / rp, np.degrees(1)),
        (lambda p, s: ranged(p, np.exp(s)), STEP_PX / rp, 100.0),
        (lambda p, s: orbited(p, s, 0), STEP_PX / rp, rng),
        (lambda p, s: orbited(p, 0, s), STEP_PX / rp, rng),
        (lambda p, s: spun(p, axis, s), STEP_PX / rp, np.degrees(1)),
    ]
    at = renderer(pose)
    base = evaluate(real, at, k, sf, full=False, register=False)
    region = fixed_region(base.region)
    r0 = evaluate(real, at, k, sf, region=region, full=False, register=False).residual
    trials = [m(pose, s * h) for m, h, _ in moves for s in (1, -1)]
    evs = [evaluate(real, t, k, sf, region=region, full=False, register=False) for t in renderer.many(trials)]
    jac = np.stack([(evs[2 * i].residual - evs[2 * i + 1].residual) / (2 * moves[i][1]) for i in range(len(moves))],
                   axis=1)
    w = effective_pixels(r0, region) / (r0.size * max(float(np.mean(r0 ** 2)), 1e-30))
    scale = np.array([u for _, _, u in moves])
    info = w * jac.T @ jac / np.outer(scale, scale)   # in the reported units
    cov = np.linalg.pinv(info)
    sig = np.sqrt(np.clip(np.diag(cov), 0, None))
    corr = cov / np.where(np.outer(sig, sig) > 0, np.outer(sig, sig), 1)
    return sig, corr


# --- one frame -----------------------------------------------------------------------------------
def levels_of(render: Render, opts: RefineOptions) -> list[int]:
    return [b for b in opts.levels if max(render.width, render.height) / b <= opts.max_size] or [max(opts.levels)]


def refine_frame(real_full: np.ndarray, render: Render, frame: int, opts: RefineOptions, scratch: Path, log=print):
    nominal = render.pose(frame)
    radius = render.bounding_radius_km
    if not np.isfinite(radius):
        radius = 0.3 * float(np.linalg.norm(nominal.cam_body_km))
    outer = Outer.of(opts, float(np.linalg.norm(nominal.cam_body_km)))
    reg_pose = full_pose = nominal
    out = {"nominal": None}
    # A roll of the camera is a rotation of the image only where pixels are square: with unequal
    # focal lengths (NEAR MSI: 10527 x 6211 px) the registration is a translation (pointing).
    k = render.K
    motion = "similarity" if abs(k[0, 0] / k[1, 1] - 1) < 0.01 else "translation"
    if motion == "translation":
        log(f"  frame {frame}: non-square pixels (fx/fy {k[0, 0] / k[1, 1]:.3f}): roll and range not registered")
    for b in levels_of(render, opts):
        renderer = LevelRenderer(render, frame, b, opts.spp, opts.bounces, scratch, opts.threads)
        real = binned(real_full, b)[: renderer.height, : renderer.width]
        if out["nominal"] is None:
            out["nominal"] = evaluate(real, renderer(nominal), renderer.k, opts.shadow_fraction)
            out["nominal_k"] = renderer.k
        reg_pose, reg_ev = settle(real, reg_pose, renderer, opts, motion=motion)
        log(f"  frame {frame}, 1/{b}: registered: NCC {reg_ev.ncc:.4f}, IoU {reg_ev.iou:.4f}, "
            f"shadow IoU {reg_ev.shadow_iou:.4f}")
        if outer.names and opts.iterations > 0:
            start = reg_pose if full_pose is nominal else full_pose
            full_pose, full_ev = settle(real, start, renderer, opts, motion=motion)
            full_pose, full_ev = gauss_newton(real, full_pose, outer, renderer, opts, radius, log, motion)
            log(f"  frame {frame}, 1/{b}: full: NCC {full_ev.ncc:.4f}, IoU {full_ev.iou:.4f}, "
                f"shadow IoU {full_ev.shadow_iou:.4f} ({renderer.count} renders)")
        else:
            full_pose, full_ev = reg_pose, reg_ev
        out.update(registered=(reg_pose, reg_ev), full=(full_pose, full_ev), renderer=renderer, real=real)
    # The nominal offset from the coarsest level (where a large one is still caught); its scores
    # at the finest, where the solutions' are taken.
    last = out["renderer"]
    fine = evaluate(out["real"], last(nominal), last.k, opts.shadow_fraction)
    out["nominal_scores"] = fine
    # The pointing alone (translation: the camera turned, nothing else) at the finest level: the
    # roll and scale the similarity registration finds are kept only if they match better.
    out["pointed"] = settle(out["real"], nominal, last, opts, motion="translation")
    pe, re_ = out["pointed"][1], out["registered"][1]
    base = "registered" if re_.misfit <= pe.misfit and not re_.iou < pe.iou - IOU_LOSS else "pointed"
    log(f"  frame {frame}: pointed: NCC {pe.ncc:.4f}; registered: NCC {re_.ncc:.4f}: {base} is the base")
    accept, why = acceptance(out[base][1], out["full"][1], outer, opts.min_gain)
    if base == "pointed" and not accept:
        why += "; roll and scale of the registration do not match better than the pointing alone"
    out["accepted"], out["why"] = ("full" if accept else base), why
    out["outer"] = outer
    if opts.covariance:
        p = out[out["accepted"]][0]
        out["observability"] = observability(out["real"], p, out["renderer"], opts, radius)
    log(f"  frame {frame}: {out['accepted']} solution kept ({why})")
    return nominal, out


def acceptance(reg: Eval, full: Eval, outer: Outer, min_gain: float) -> tuple[bool, str]:
    if not outer.names:
        return False, "nothing beyond attitude and range fitted"
    z = np.abs(outer.x) / outer.sigma
    gain = (reg.misfit - full.misfit) / max(reg.misfit, 1e-12)
    if np.any(z > PRIOR_LIMIT):
        return False, f"{outer.names[int(np.argmax(z))]} {z.max():.1f} sigma from its prior"
    if gain < min_gain:
        return False, f"misfit reduced by {100 * gain:.1f} % only"
    if np.isfinite(reg.iou) and full.iou < reg.iou - 0.01:
        return False, f"silhouette IoU lowered {reg.iou:.3f} -> {full.iou:.3f}"
    # Shadows by the same rule on both images: the truth-based shadow IoU is bounded by how well
    # the rule finds the truth (0.82 for a render against itself at phase 50), so it cannot judge.
    a, b = reg.shadow_iou_rule, full.shadow_iou_rule
    if np.isfinite(a) and np.isfinite(b) and b < a - 0.01:
        return False, f"shadow IoU (rule on both) lowered {a:.3f} -> {b:.3f}"
    return True, f"misfit reduced by {100 * gain:.1f} %, priors within {z.max():.1f} sigma"


# --- outputs -------------------------------------------------------------------------------------
def correction(render: Render, nominal: Pose, refined: Pose, axis) -> dict:
    """From nominal to refined: the body's turn (phase), then with it undone the camera's
    attitude in space (angle, boresight, roll; the image shift it makes at the principal point)
    and its position (range, lateral), so that a turn of the body is not counted as a turn or a
    move of the camera."""
    k = render.K
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    phase = phase_between(nominal, refined, axis)
    cam = spun(refined, axis, -np.radians(phase))
    dr = cam.r_cam_body @ nominal.r_cam_body.T
    z = dr @ np.array([0, 0, 1.0])
    x = dr @ np.array([1, 0, 0.0])
    cn, cr = nominal.cam_body_km, cam.cam_body_km
    d = cn / np.linalg.norm(cn)
    delta = cr - cn
    return {
        "attitude_deg": rotation_angle_deg(cam.r_cam_body, nominal.r_cam_body),
        "boresight_deg": float(np.degrees(np.arccos(np.clip(z[2], -1, 1)))),
        "roll_deg": float(np.degrees(np.arctan2(x[1], x[0]))),
        "shift_u_px": float(k[0, 0] * z[0] / z[2]), "shift_v_px": float(k[1, 1] * z[1] / z[2]),
        "range_km": float(np.linalg.norm(cr) - np.linalg.norm(cn)),
        "lateral_km": float(np.linalg.norm(delta - np.dot(delta, d) * d)),
        "phase_deg": phase,
    }


def report_row(render: Render, frame: int, nominal: Pose, out: dict, opts: RefineOptions) -> dict:
    n0, n1 = out["nominal"], out["nominal_scores"]
    scale = render.K[0, 0] / out["nominal_k"][0, 0]   # the coarsest level's px -> the folder's px
    row = {"frame": frame, "solution": out["accepted"], "why": out["why"],
           "nominal_shift_u_px": n0.reg.shift_u_px * scale, "nominal_shift_v_px": n0.reg.shift_v_px * scale,
           "nominal_shift_deg": float(np.degrees(np.arctan(np.hypot(n0.reg.shift_u_px, n0.reg.shift_v_px)
                                                            / out["nominal_k"][0, 0]))),
           "nominal_rotation_deg": n0.reg.rotation_deg, "nominal_scale": n0.reg.scale,
           "ncc_nominal": n1.ncc, "ssim_nominal": n1.ssim, "iou_nominal": n1.iou, "shadow_iou_nominal": n1.shadow_iou,
           "shadow_iou_rule_nominal": n1.shadow_iou_rule}
    for name in SOLUTIONS:
        pose, ev = out[name]
        for key, v in correction(render, nominal, pose, opts.spin_axis).items():
            row[f"{name}_{key}"] = v
        row.update({f"ncc_{name}": ev.ncc, f"ssim_{name}": ev.ssim, f"iou_{name}": ev.iou,
                    f"shadow_iou_{name}": ev.shadow_iou, f"shadow_iou_rule_{name}": ev.shadow_iou_rule})
    outer = out["outer"]
    for nm, v, s in zip(outer.names, outer.x, outer.sigma):
        row[f"full_{nm}_sigmas"] = float(v / s)
    if "observability" in out:
        sig, corr = out["observability"]
        for nm, s in zip(UNKNOWNS, sig):
            row[f"sigma_{nm}"] = float(s)
        att, lat = [0, 1], [4, 5]
        row["corr_lateral_attitude"] = float(np.max(np.abs(corr[np.ix_(lat, att)])))
        row["corr_phase_lateral"] = float(np.max(np.abs(corr[6, lat])))
        row["corr_phase_attitude"] = float(np.max(np.abs(corr[6, att + [2]])))
        out["_corr"] = corr
    return row


def trajectory_row(render: Render, frame: int, pose: Pose) -> dict:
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


def write_trajectory(path: Path, render: Render, rows: list[dict], what: str):
    with open(path, "w") as fh:
        fh.write(f"# {what}: python3 -m validation refine from {render.path} (W = the body frame)\n")
        pd.DataFrame(rows).to_csv(fh, index=False, float_format="%.17g")


def summary(render: Render, rep: pd.DataFrame, corrs: list, opts: RefineOptions, argv) -> str:
    def f(x, nd=4):
        return f"{x:.{nd}f}" if isinstance(x, (float, np.floating)) and np.isfinite(x) else str(x)
    lines = [f"# Refined poses of {render.path}", ""]
    if argv is not None:
        lines += ["    python3 -m validation " + " ".join(argv), ""]
    lines += ["| frame | pose | shift u, v px | attitude deg | roll deg | range km | lateral km | phase deg | "
              "NCC | SSIM | IoU | shadow IoU |", "|" + "---|" * 12]
    for _, r in rep.iterrows():
        lines.append(f"| {r.frame} | nominal | {f(r.nominal_shift_u_px, 2)}, {f(r.nominal_shift_v_px, 2)} (offset) "
                     f"| | | | | | {f(r.ncc_nominal)} | {f(r.ssim_nominal)} | {f(r.iou_nominal)} | "
                     f"{f(r.shadow_iou_nominal)} |")
        for s in SOLUTIONS:
            mark = " (kept)" if r.solution == s else ""
            lines.append(f"| {r.frame} | {s}{mark} | {f(r[f'{s}_shift_u_px'], 2)}, {f(r[f'{s}_shift_v_px'], 2)} | "
                         f"{f(r[f'{s}_attitude_deg'])} | {f(r[f'{s}_roll_deg'])} | {f(r[f'{s}_range_km'])} | "
                         f"{f(r[f'{s}_lateral_km'])} | {f(r[f'{s}_phase_deg'])} | {f(r[f'ncc_{s}'])} | "
                         f"{f(r[f'ssim_{s}'])} | {f(r[f'iou_{s}'])} | {f(r[f'shadow_iou_{s}'])} |")
        lines.append(f"|  | kept: {r.solution} | {r.why} |" + " |" * 9)
    lines += ["", "Corrections are from the nominal rows; the nominal offset is where the real content lies "
              "relative to the nominal render (px of the folder's camera), from the coarsest level. Metrics "
              "after registration, at the finest level (the trial renders: --spp, --bounces).", ""]
    for (_, r), corr in zip(rep.iterrows(), corrs):
        if corr is None:
            continue
        lines += [f"What frame {r.frame} alone observes (1-sigma from its information matrix at the kept pose; "
                  "model errors weighed by their correlation area):", "",
                  "| unknown | sigma | " + " | ".join(UNKNOWNS) + " |", "|" + "---|" * (len(UNKNOWNS) + 2)]
        for i, nm in enumerate(UNKNOWNS):
            lines.append(f"| {nm} | {r[f'sigma_{nm}']:.3g} | " + " | ".join(f"{c:+.2f}" for c in corr[i]) + " |")
        lines.append("")
    lines += [f"Levels 1/{', 1/'.join(map(str, opts.levels))} (at most {opts.max_size} px), {opts.spp} spp, "
              f"{opts.bounces} bounces, {opts.iterations} Gauss-Newton iterations per level; phase "
              + (f"fitted, prior {opts.phase_sigma_deg:g} deg" if opts.fit_phase else "held")
              + "; lateral position " + (f"fitted, prior {opts.position_sigma_km:g} km" if opts.position_sigma_km > 0
                                         else "held on the nominal ray")
              + f"; spin axis {tuple(opts.spin_axis)} (body frame); the full solution kept if it removes "
              f"{100 * opts.min_gain:g} % of the registered misfit.", ""]
    return "\n".join(lines)


def run(reals: list[Path], render: Render, frames: list[int] | None, opts: RefineOptions, out: Path,
        log=print, argv=None) -> pd.DataFrame:
    from .compare import pairs_of
    out.mkdir(parents=True, exist_ok=True)
    # Trial renders are small and many: in memory where there is a tmpfs (regolith syncs every file).
    shm = Path("/dev/shm")
    scratch = Path(tempfile.mkdtemp(prefix="regolith-refine-", dir=shm if shm.is_dir() else None))
    rows, corrs, traj = [], [], {"": [], **{f"_{s}": [] for s in SOLUTIONS}}
    try:
        for real_path, f in pairs_of(reals, render, frames):
            rf = realframe.read(real_path, opts.orientation, opts.real_unit)
            img = rf.image
            if img.shape != (render.height, render.width):
                img = realframe.resample_to(img, render.width, render.height)
            img = np.where(np.isfinite(img), img, np.nanmedian(img))
            log(f"refining frame {f} against {real_path.name} ...")
            nominal, res = refine_frame(img, render, f, opts, scratch, log)
            rows.append({"real": real_path.name, **report_row(render, f, nominal, res, opts)})
            corrs.append(res.get("_corr"))
            traj[""].append(trajectory_row(render, f, res[res["accepted"]][0]))
            for s in SOLUTIONS:
                traj[f"_{s}"].append(trajectory_row(render, f, res[s][0]))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    rep = pd.DataFrame(rows)
    rep.to_csv(out / "report.csv", index=False, float_format="%.6f")
    for suffix, what in (("", "accepted poses"), ("_pointed", "pointed poses (attitude from the translation)"),
                         ("_registered", "registered poses (attitude and range)"), ("_full", "full solutions")):
        write_trajectory(out / f"trajectory{suffix}.csv", render, traj[suffix], what)
    (out / "summary.md").write_text(summary(render, rep, corrs, opts, argv))
    return rep


def one_line(rep: pd.DataFrame) -> str:
    def m(c):
        return float(rep[c].mean()) if c in rep and len(rep) else float("nan")
    kept = ", ".join(rep["solution"]) if "solution" in rep else ""
    s = rep["solution"].iloc[0] if kept else "registered"
    return (f"refine: {len(rep)} frame(s), kept {kept}: nominal offset ({m('nominal_shift_u_px'):.2f}, "
            f"{m('nominal_shift_v_px'):.2f}) px; correction {m(f'{s}_attitude_deg'):.4f} deg, range "
            f"{m(f'{s}_range_km'):+.4g} km, phase {m(f'{s}_phase_deg'):+.3f} deg; ncc {m('ncc_nominal'):.3f} -> "
            f"{m(f'ncc_{s}'):.3f}, iou {m('iou_nominal'):.3f} -> {m(f'iou_{s}'):.3f}")
