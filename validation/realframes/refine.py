"""`python3 -m validation refine REAL... DIR`: render-and-match refinement of a frame's pose.

From the nominal rows of a render folder (frames.csv: q_cam_body, cam_body, the Sun; W = the body
frame), regolith renders the frame again at trial poses (geometry/moves.py: the moves; trial.py:
the renders) and each render is matched to the real frame by evaluate() (evaluate.py: the same
registration, region and scores as compare's). Seven unknowns: camera attitude (3), camera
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
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..geometry import Pose
from ..geometry.moves import orbited, ranged, spun, turned
from ..render_folder import Render
from . import reader, register as reg_mod
from .evaluate import Evaluation, EvaluationOptions, RenderImages, evaluate
from .trial import RenderFailed, TrialRenderer, binned

__all__ = ["RefineOptions", "RenderFailed", "run"]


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
SILHOUETTE_FIRST_IOU = 0.8   # under this silhouette IoU at the start, the silhouettes are registered first
SOLUTIONS = ("pointed", "registered", "full")
UNKNOWNS = ["att_u_deg", "att_v_deg", "roll_deg", "range_pct", "lateral_a_km", "lateral_b_km", "phase_deg"]


# --- matching ---------------------------------------------------------------------------------
def match(real: np.ndarray, images: RenderImages, opts: RefineOptions, motion: str = "similarity",
          scores: bool = True, register: bool = True, region: np.ndarray | None = None,
          initial: np.ndarray | None = None) -> Evaluation:
    """evaluate() of one trial render. `scores=False`: registration, fit, NCC and residual only
    (the derivatives); `register=False`: the identity warp (the covariance's raw derivatives)."""
    return evaluate(real, images, EvaluationOptions(motion=motion, register=register,
                                                    shadow_fraction=opts.shadow_fraction, scores=scores),
                    region=region, initial=initial)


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
    autocorrelation = np.fft.irfft2(np.abs(np.fft.rfft2(img, s=shape)) ** 2, s=shape)
    overlap = np.fft.irfft2(np.abs(np.fft.rfft2(region.astype(float), s=shape)) ** 2, s=shape)
    if autocorrelation[0, 0] <= 0:
        return float(region.sum())
    rho = np.fft.fftshift(np.where(overlap > 0.5, autocorrelation / np.maximum(overlap, 1), 0)
                          / (autocorrelation[0, 0] / overlap[0, 0]))
    cy, cx = h, w
    lim = max(2, min(h, w) // 4)
    sub = rho[cy - lim: cy + lim + 1, cx - lim: cx + lim + 1]
    _, labels = cv2.connectedComponents((sub > 0.05).astype(np.uint8), connectivity=4)
    lobe = labels == labels[lim, lim]
    area = float(sub[lobe].sum())
    return float(region.sum()) / max(area, 1.0)


def weight_of(residual: np.ndarray, region: np.ndarray) -> float:
    """N_eff / (N s^2): the weight of the squared residual in the cost (module step 2)."""
    return effective_pixels(residual, region) / (residual.size * max(float(np.mean(residual ** 2)), 1e-30))


# --- the registered solution: attitude and range ------------------------------------------------
def attitude_from(pose: Pose, reg: reg_mod.Registration, k: np.ndarray) -> Pose:
    """The pose that moves the render by the registration: shift and roll by turning the camera,
    scale by the range."""
    out = turned(pose, np.arctan(reg.shift_u_px / k[0, 0]), np.arctan(reg.shift_v_px / k[1, 1]),
                 np.radians(reg.rotation_deg))
    if np.isfinite(reg.scale) and reg.scale > 0:
        out = ranged(out, 1.0 / reg.scale)
    return out


def registration_is_identity(reg: reg_mod.Registration) -> bool:
    """Shift under 0.02 px, roll under 0.001 deg, scale within 1e-4 of 1."""
    return np.hypot(reg.shift_u_px, reg.shift_v_px) < 0.02 and abs(reg.rotation_deg) < 1e-3 \
        and abs(reg.scale - 1) < 1e-4


def register_until_identity(real, pose: Pose, renderer: TrialRenderer, opts: RefineOptions, rounds: int = 6,
                            motion: str = "similarity") -> tuple[Pose, Evaluation]:
    """Step 1: attitude and range from the registration until it is the identity; returns the
    pose and its (full) evaluation. A round that loses silhouette IoU (0.02) is undone: the
    registration's NCC can rise on a shrinking overlap (a runaway scale) while the pose worsens."""
    previous = None
    for i in range(rounds + 1):
        ev = match(real, renderer(pose), opts, motion)
        if previous is not None and np.isfinite(previous[1].iou) and not ev.iou >= previous[1].iou - IOU_LOSS:
            return previous
        if registration_is_identity(ev.registration) or i == rounds:
            return pose, ev
        previous = (pose, ev)
        pose = attitude_from(pose, ev.registration, renderer.k)
    raise AssertionError("unreachable")


def silhouette_registration(real: np.ndarray, images: RenderImages, opts: RefineOptions,
                            motion: str = "similarity") -> tuple[reg_mod.Registration, Evaluation]:
    """The registration of the render's silhouette to the real one (segment.py's rule on both,
    at the pose, each blurred by 2 px): where the body is, its roll and size, whatever the
    shading. Phase correlation finds it from any offset that leaves the body in view; the
    intensity registration does not where the body lies half a frame away, nor where the
    real surface's texture is not the model's."""
    ev = match(real, images, opts, register=False)
    a = cv2.GaussianBlur(ev.seg_real.silhouette.astype(np.float64), (0, 0), 2.0)
    b = cv2.GaussianBlur(ev.seg_render.silhouette.astype(np.float64), (0, 0), 2.0)
    return reg_mod.register(a, b, images.principal_point_px, motion), ev


def silhouette_until_identity(real, pose: Pose, renderer: TrialRenderer, opts: RefineOptions, rounds: int = 8,
                              motion: str = "similarity") -> tuple[Pose, Evaluation]:
    """Attitude and range from the silhouettes' registration until it is the identity; returns
    the pose and the evaluation at it, unregistered."""
    ev = None
    for _ in range(rounds):
        reg, ev = silhouette_registration(real, renderer(pose), opts, motion)
        if ev.seg_real.silhouette.sum() < 10 or ev.seg_render.silhouette.sum() < 10:
            break
        if np.hypot(reg.shift_u_px, reg.shift_v_px) < 0.02 and abs(reg.rotation_deg) < 1e-3 and abs(reg.scale - 1) < 1e-4:
            break
        pose = attitude_from(pose, reg, renderer.k)
    return pose, match(real, renderer(pose), opts, register=False)


# --- the full solution: phase and lateral position with priors ---------------------------------
@dataclass
class WeakUnknowns:
    """The weakly observed unknowns (the phase; the lateral position when it has a prior): their
    names, prior sigmas (rad) and values so far (rad)."""
    names: list[str]
    sigma: np.ndarray
    x: np.ndarray

    @classmethod
    def from_options(cls, opts: RefineOptions, range_km: float) -> "WeakUnknowns":
        names, sig = [], []
        if opts.fit_phase:
            names.append("phase")
            sig.append(np.radians(opts.phase_sigma_deg))
        if opts.position_sigma_km > 0:
            names += ["orbit_a", "orbit_b"]
            sig += [opts.position_sigma_km / range_km] * 2
        return cls(names, np.array(sig, float), np.zeros(len(names)))


def moved_by_weak_unknowns(pose: Pose, names: list[str], steps: np.ndarray, axis: np.ndarray) -> Pose:
    """The pose moved by `steps` (rad) of the named weak unknowns: an orbit, then the spin."""
    by_name = dict(zip(names, steps))
    p = orbited(pose, by_name.get("orbit_a", 0.0), by_name.get("orbit_b", 0.0))
    return spun(p, axis, by_name.get("phase", 0.0))


def body_px(pose: Pose, k: np.ndarray, radius_km: float) -> float:
    """The body's radius in the image, px (from the bounding radius)."""
    return 0.5 * (k[0, 0] + k[1, 1]) * radius_km / max(np.linalg.norm(pose.cam_body_km), 1e-9)


def gauss_newton(real, pose: Pose, weak: WeakUnknowns, renderer: TrialRenderer, opts: RefineOptions,
                 radius_km: float, log=print, motion: str = "similarity") -> tuple[Pose, Evaluation]:
    """Levenberg-Marquardt on weak.x (in place) from a registered pose; returns (pose, evaluation)."""
    axis = np.asarray(opts.spin_axis, float)
    axis /= np.linalg.norm(axis)
    n = len(weak.names)
    steps = np.full(n, STEP_PX / max(body_px(pose, renderer.k, radius_km), 1.0))
    prior_weight = 1.0 / weak.sigma ** 2
    base = match(real, renderer(pose), opts, motion)
    damping = 1e-3
    for it in range(opts.iterations):
        region = fixed_region(base.region)

        def residual_at(images: RenderImages) -> np.ndarray:
            return match(real, images, opts, motion, scores=False, region=region,
                         initial=base.registration.warp).residual
        residual0 = residual_at(renderer(pose))
        trials = [moved_by_weak_unknowns(pose, weak.names, sign * steps[i] * np.eye(n)[i], axis)
                  for i in range(n) for sign in (1, -1)]
        residuals = [residual_at(t) for t in renderer.many(trials)]
        jac = np.stack([(residuals[2 * i] - residuals[2 * i + 1]) / (2 * steps[i]) for i in range(n)], axis=1)
        weight = weight_of(residual0, region)
        hess = weight * jac.T @ jac + np.diag(prior_weight)
        grad = weight * jac.T @ residual0 + prior_weight * weak.x
        cost0 = weight * float(residual0 @ residual0) + float(prior_weight @ weak.x ** 2)
        accepted = False
        for _ in range(5):
            dx = np.linalg.solve(hess + damping * np.diag(np.diag(hess)), -grad)
            candidate = moved_by_weak_unknowns(pose, weak.names, dx, axis)
            residual = residual_at(renderer(candidate))
            cost = weight * float(residual @ residual) + float(prior_weight @ (weak.x + dx) ** 2)
            if cost < cost0:
                accepted = True
                damping = max(damping / 3, 1e-6)
                break
            damping *= 4
        if not accepted:
            log(f"    Gauss-Newton: no step lowers the cost (iteration {it + 1}); stopped")
            break
        new_pose, new_base = register_until_identity(real, candidate, renderer, opts, motion=motion)
        if not new_base.iou >= base.iou - IOU_LOSS:
            log(f"    Gauss-Newton: the step loses silhouette IoU ({base.iou:.3f} -> {new_base.iou:.3f}); stopped")
            break
        weak.x = weak.x + dx
        pose, base = new_pose, new_base
        log("    Gauss-Newton " + ", ".join(f"{nm} {np.degrees(v):+.4f} deg" for nm, v in zip(weak.names, weak.x))
            + f": NCC {base.ncc:.5f}")
        if np.all(np.abs(dx) < 0.05 * steps):
            break
    return pose, base


# --- observability --------------------------------------------------------------------------------
@dataclass
class UnknownsJacobian:
    """The raw residual's derivatives in all seven unknowns at one pose (module step 5): central
    differences of trial renders, with no registration (gain and offset refitted per trial)."""
    jacobian: np.ndarray        # [region pixels, 7]: per unit of each move's own variable
    steps: np.ndarray           # the central-difference steps, in the moves' own variables
    units: np.ndarray           # one move variable in the unit UNKNOWNS reports (deg, %, km)
    residual: np.ndarray        # at the pose, over the region
    region: np.ndarray          # bool [v, u]: the pixels of the residual
    at: Evaluation              # the evaluation at the pose (identity warp)
    weight: float               # N_eff / (N s^2), module step 2


def jacobian_of_unknowns(real, pose: Pose, renderer: TrialRenderer, opts: RefineOptions, radius_km: float,
                         step_px: float = STEP_PX) -> UnknownsJacobian:
    """The moves, in UNKNOWNS' order: turns of the camera about its y and x axes and its
    boresight (rad), log of the range, orbits about the body centre (rad) and the body's spin
    (rad); each step moves the body's points by about `step_px`."""
    k = renderer.k
    axis = np.asarray(opts.spin_axis, float)
    axis /= np.linalg.norm(axis)
    range_km = float(np.linalg.norm(pose.cam_body_km))
    radius_px = max(body_px(pose, k, radius_km), 1.0)
    f = 0.5 * (k[0, 0] + k[1, 1])
    # (move, step in the move's own variable, that variable in the reported unit)
    moves = [
        (lambda p, s: turned(p, s, 0, 0), step_px / f, np.degrees(1)),
        (lambda p, s: turned(p, 0, s, 0), step_px / f, np.degrees(1)),
        (lambda p, s: turned(p, 0, 0, s), step_px / radius_px, np.degrees(1)),
        (lambda p, s: ranged(p, np.exp(s)), step_px / radius_px, 100.0),
        (lambda p, s: orbited(p, s, 0), step_px / radius_px, range_km),
        (lambda p, s: orbited(p, 0, s), step_px / radius_px, range_km),
        (lambda p, s: spun(p, axis, s), step_px / radius_px, np.degrees(1)),
    ]
    images = renderer(pose)
    region = fixed_region(match(real, images, opts, scores=False, register=False).region)
    at = match(real, images, opts, scores=False, register=False, region=region)
    trials = [move(pose, sign * step) for move, step, _ in moves for sign in (1, -1)]
    residuals = [match(real, t, opts, scores=False, register=False, region=region).residual
                 for t in renderer.many(trials)]
    steps = np.array([step for _, step, _ in moves])
    jac = np.stack([(residuals[2 * i] - residuals[2 * i + 1]) / (2 * steps[i]) for i in range(len(moves))], axis=1)
    return UnknownsJacobian(jac, steps, np.array([unit for _, _, unit in moves]), at.residual, region, at,
                            weight_of(at.residual, region))


def observability(real, pose: Pose, renderer: TrialRenderer, opts: RefineOptions, radius_km: float):
    """(sigma per unknown in UNKNOWNS' units, correlation matrix) from the information matrix
    weight J^T J of the Jacobian at `pose`."""
    j = jacobian_of_unknowns(real, pose, renderer, opts, radius_km)
    info = j.weight * j.jacobian.T @ j.jacobian / np.outer(j.units, j.units)   # in the reported units
    cov = np.linalg.pinv(info)
    sig = np.sqrt(np.clip(np.diag(cov), 0, None))
    corr = cov / np.where(np.outer(sig, sig) > 0, np.outer(sig, sig), 1)
    return sig, corr


# --- one frame -----------------------------------------------------------------------------------
@dataclass
class FrameRefinement:
    """What refine_frame found for one frame: the nominal pose's scores, the three solutions
    (pose, evaluation at the finest level), which one was kept and why."""
    nominal_pose: Pose
    nominal_coarse: Evaluation          # at the coarsest level: the nominal offset
    nominal_coarse_k: np.ndarray        # that level's K
    nominal: Evaluation                 # at the finest level: the nominal pose's scores
    solutions: dict[str, tuple[Pose, Evaluation]]
    weak: WeakUnknowns
    accepted: str = "registered"
    why: str = ""
    observability: tuple[np.ndarray, np.ndarray] | None = None   # (sigma per UNKNOWNS, correlations)
    notes: list[str] = field(default_factory=list)

    @property
    def accepted_pose(self) -> Pose:
        return self.solutions[self.accepted][0]


def levels_of(render: Render, opts: RefineOptions) -> list[int]:
    return [b for b in opts.levels if max(render.width, render.height) / b <= opts.max_size] or [max(opts.levels)]


def refine_frame(real_full: np.ndarray, render: Render, frame: int, opts: RefineOptions, scratch: Path,
                 log=print) -> FrameRefinement:
    nominal = render.pose(frame)
    radius = render.bounding_radius_km
    if not np.isfinite(radius):
        radius = 0.3 * float(np.linalg.norm(nominal.cam_body_km))
    weak = WeakUnknowns.from_options(opts, float(np.linalg.norm(nominal.cam_body_km)))
    reg_pose = full_pose = pointing_start = nominal
    nominal_coarse = nominal_coarse_k = renderer = real = None
    # A roll of the camera is a rotation of the image only where pixels are square: with unequal
    # focal lengths (NEAR MSI: 10527 x 6211 px) the registration is a translation (pointing).
    k = render.K
    motion = "similarity" if abs(k[0, 0] / k[1, 1] - 1) < 0.01 else "translation"
    if motion == "translation":
        log(f"  frame {frame}: non-square pixels (fx/fy {k[0, 0] / k[1, 1]:.3f}): roll and range not registered")
    for b in levels_of(render, opts):
        renderer = TrialRenderer(render, frame, b, opts.spp, opts.bounces, scratch, opts.threads)
        real = binned(real_full, b)[: renderer.height, : renderer.width]
        if nominal_coarse is None:
            nominal_coarse, nominal_coarse_k = match(real, renderer(nominal), opts), renderer.k
            # Far from the start (half a frame off, a few degrees of roll) the intensity
            # registration has too little overlap to find its way: the silhouettes bring the
            # render onto the real body first.
            at_nominal = match(real, renderer(nominal), opts, register=False)
            if not at_nominal.iou >= SILHOUETTE_FIRST_IOU:
                reg_pose, sil_ev = silhouette_until_identity(real, nominal, renderer, opts, motion=motion)
                pointing_start = reg_pose
                log(f"  frame {frame}, 1/{b}: silhouette IoU {at_nominal.iou:.3f} at the start: silhouettes "
                    f"registered first (IoU {sil_ev.iou:.3f})")
        reg_pose, reg_ev = register_until_identity(real, reg_pose, renderer, opts, motion=motion)
        log(f"  frame {frame}, 1/{b}: registered: NCC {reg_ev.ncc:.4f}, IoU {reg_ev.iou:.4f}, "
            f"shadow IoU {reg_ev.shadow_iou:.4f}")
        if weak.names and opts.iterations > 0:
            start = reg_pose if full_pose is nominal else full_pose
            full_pose, full_ev = register_until_identity(real, start, renderer, opts, motion=motion)
            full_pose, full_ev = gauss_newton(real, full_pose, weak, renderer, opts, radius, log, motion)
            log(f"  frame {frame}, 1/{b}: full: NCC {full_ev.ncc:.4f}, IoU {full_ev.iou:.4f}, "
                f"shadow IoU {full_ev.shadow_iou:.4f} ({renderer.count} renders)")
        else:
            full_pose, full_ev = reg_pose, reg_ev
    # The nominal offset from the coarsest level (where a large one is still caught); its scores
    # at the finest, where the solutions' are taken.
    result = FrameRefinement(nominal, nominal_coarse, nominal_coarse_k, match(real, renderer(nominal), opts),
                             {"registered": (reg_pose, reg_ev), "full": (full_pose, full_ev)}, weak)
    # The pointing alone (translation: the camera turned, nothing else) at the finest level: the
    # roll and scale the similarity registration finds are kept only if they match better.
    # From a far start, the pointing is taken from the silhouettes' pose (their roll and scale
    # included): the nominal's own roll would otherwise stay in it.
    result.solutions["pointed"] = register_until_identity(real, pointing_start, renderer, opts, motion="translation")
    pointed_ev = result.solutions["pointed"][1]
    base = "registered" if reg_ev.misfit <= pointed_ev.misfit and not reg_ev.iou < pointed_ev.iou - IOU_LOSS \
        else "pointed"
    log(f"  frame {frame}: pointed: NCC {pointed_ev.ncc:.4f}; registered: NCC {reg_ev.ncc:.4f}: {base} is the base")
    accept, why = acceptance(result.solutions[base][1], full_ev, weak, opts.min_gain)
    if base == "pointed" and not accept:
        why += "; roll and scale of the registration do not match better than the pointing alone"
    result.accepted, result.why = ("full" if accept else base), why
    if opts.covariance:
        result.observability = observability(real, result.accepted_pose, renderer, opts, radius)
    log(f"  frame {frame}: {result.accepted} solution kept ({why})")
    return result


def acceptance(base: Evaluation, full: Evaluation, weak: WeakUnknowns, min_gain: float) -> tuple[bool, str]:
    """Whether the full solution is kept over the base (module step 4), and why."""
    if not weak.names:
        return False, "nothing beyond attitude and range fitted"
    z = np.abs(weak.x) / weak.sigma
    gain = (base.misfit - full.misfit) / max(base.misfit, 1e-12)
    if np.any(z > PRIOR_LIMIT):
        return False, f"{weak.names[int(np.argmax(z))]} {z.max():.1f} sigma from its prior"
    if gain < min_gain:
        return False, f"misfit reduced by {100 * gain:.1f} % only"
    if np.isfinite(base.iou) and full.iou < base.iou - 0.01:
        return False, f"silhouette IoU lowered {base.iou:.3f} -> {full.iou:.3f}"
    # Shadows by the same rule on both images: the truth-based shadow IoU is bounded by how well
    # the rule finds the truth (0.82 for a render against itself at phase 50), so it cannot judge.
    a, b = base.shadow_iou_rule, full.shadow_iou_rule
    if np.isfinite(a) and np.isfinite(b) and b < a - 0.01:
        return False, f"shadow IoU (rule on both) lowered {a:.3f} -> {b:.3f}"
    return True, f"misfit reduced by {100 * gain:.1f} %, priors within {z.max():.1f} sigma"


# --- every frame ---------------------------------------------------------------------------------
def run(reals: list[Path], render: Render, frames: list[int] | None, opts: RefineOptions, out: Path,
        log=print, argv=None) -> pd.DataFrame:
    """Refines every pair and writes out/ (refine_report.py); returns the report."""
    from . import refine_report
    from .compare import pairs_of, real_on_render_grid
    out.mkdir(parents=True, exist_ok=True)
    # Trial renders are small and many: in memory where there is a tmpfs (regolith syncs every file).
    shm = Path("/dev/shm")
    scratch = Path(tempfile.mkdtemp(prefix="regolith-refine-", dir=shm if shm.is_dir() else None))
    results: list[tuple[str, int, FrameRefinement]] = []
    try:
        for real_path, f in pairs_of(reals, render, frames):
            real = reader.read(real_path, opts.orientation, opts.real_unit)
            image = real_on_render_grid(real.image, render.width, render.height)
            log(f"refining frame {f} against {real_path.name} ...")
            results.append((real_path.name, f, refine_frame(image, render, f, opts, scratch, log)))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return refine_report.write(out, render, results, opts, argv)
