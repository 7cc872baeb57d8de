"""`python3 -m validation acquire REAL... --model PLY --fov-deg F --times T1,...`: lost-in-space
pose acquisition of frames that carry no geometry (a mission TIFF, an archive without kernels).

Known: the frames, their times, the camera's field (a square-pixel pinhole, principal point at
the centre) and the shape model with its rotation (body frame +z the spin pole; the spin rate of
a rotation preset, or --period-h). Unknown: where the camera looks from, its roll, the range,
where the Sun is.

What ties the frames: a hovering spacecraft's camera and the Sun are fixed in inertial space over
a few spin periods' fraction, and the body turns under them about +z at the preset's rate. So
with W(t) the body's rotation angle, the camera's direction in the body frame at frame k is the
first frame's turned by -(W_k - W_0) about +z; the camera's roll about its boresight relative
to the image of the pole is the same in every frame; the Sun's direction in the camera frame is
the same in every frame. Unknowns shared by all frames: the first frame's camera direction
(latitude, longitude), the roll, the Sun's phase and its azimuth in the image; per frame, the
range and the pointing (where the body centre falls), both solved in closed form from the
silhouette's area and centroid at every trial.

Search (quickview.py: projections of the model in numpy/OpenCV, no regolith):
1. coarse: a Fibonacci sphere of camera directions, the model's silhouette from each (a
   decimated copy of the mesh), its radial profile against the first frame's (segment.py's
   silhouette); the roll in closed form by circular correlation of the profiles;
2. joint: the best directions scored on every frame at once (one roll for all);
3. distinct candidates (attitudes more than DISTINCT_DEG apart), each fitted locally by
   Nelder-Mead on the frames' mean silhouette IoU; then the Sun on a grid of phase x image
   azimuth by the lit silhouette's IoU and the shading's NCC (Lommel-Seeliger), then all five
   unknowns together;
4. the distinct solutions rendered by regolith and scored by evaluate() (compare's and refine's
   NCC and IoU); with two frames or more they are ranked again by the keypoints matched between
   the real frames, carried from one frame to the next through each solution's render depth
   under the spin (sequence.spin_from_pairs: their RMS, px), else by the rendered score; the best
   one's pointing and range matched to the rendered silhouette and rendered again.

Mirror and near-symmetric solutions: the silhouette from the opposite direction is the mirror
image of this one, so a near-symmetric body has two (or more) silhouette solutions; the shading
and the lit side tell them apart, or not, and the surface's motion under the spin does (on the
ONC-T frames of Ryugu: 1.65 px RMS at one solution, 4.28 px at a runner-up 42 deg away whose
rendered silhouette scored better). Every distinct solution is reported with its scores, and a
warning is printed when the runner-up is within KEYPOINT_MARGIN (or AMBIGUITY_MARGIN of the
score) of the best.
"""
from __future__ import annotations

import math
import time as time_mod
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import minimize

from ..geometry import AU_KM, Pose, attitude_difference_deg, axis_angle_matrix, binned_k, look_at_cam_from_w
from ..geometry.mesh import Mesh, decimated
from . import reader, segment, similarity
from .quickview import Projected, best_roll, radial_profile
from .trial import binned

DISTINCT_DEG = 15.0        # solutions whose frame-0 attitudes differ by more are distinct
AMBIGUITY_MARGIN = 0.02    # a runner-up within this of the best score is reported as ambiguous
KEYPOINT_MARGIN = 0.1      # ... or whose keypoint RMS is within this share of the best's
COARSE_PX = 128            # the coarse search's grid
COARSE_CELLS = 20          # decimation of the coarse search's mesh (cells across: ~3,000 faces)
FIT_CELLS = 40             # decimation of the local fit's mesh (~11,000 faces)


def rotation_preset(name: str) -> dict | None:
    """A body rotation preset as the renderer defines it (`regolith rotation NAME`: pole, W0,
    W1 deg/day, source), or None for an unknown name. acquire needs W1, the spin about body +z
    (it fits the phase)."""
    import json
    import subprocess
    from ..renderer import find_binary
    binary = find_binary()
    if binary is None:
        raise RuntimeError("regolith binary not found ($REGOLITH_BIN, target/release/regolith, PATH)")
    done = subprocess.run([str(binary), "rotation", name], capture_output=True, text=True)
    return json.loads(done.stdout) if done.returncode == 0 else None


SHADING_WEIGHT = 0.5       # score = (1 - IoU) + SHADING_WEIGHT (1 - NCC of the shading)


@dataclass
class AcquireOptions:
    fov_deg: float                      # the camera's full field across the image width, deg
    times_s: list[float]                # each frame's time, s past the first frame
    spin_deg_per_s: float               # the body's rotation rate about its +z
    range_km: float | None = None       # given range (every frame); None: from the silhouette's size
    work_px: int = 256                  # the working grid's larger side at most, px
    directions: int = 2000              # camera directions of the coarse search
    candidates: int = 4                 # distinct candidates fitted locally
    solutions: int = 4                  # distinct solutions reported
    render: bool = True                 # score the finalists with regolith renders
    spp: int = 8
    threads: int | None = None
    orientation: str = "auto"


@dataclass
class Frame:
    """One real frame on the working grid."""
    path: Path
    image: np.ndarray           # [v, u], the working grid
    silhouette: np.ndarray      # segment.py's rule
    area_px: float
    centroid_uv: np.ndarray
    profile: np.ndarray


@dataclass
class Camera:
    width: int
    height: int
    k: np.ndarray               # 3 x 3, px

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float) -> "Camera":
        f = width / 2 / math.tan(math.radians(fov_deg) / 2)
        return cls(width, height, np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]]))

    def binned(self, b: int) -> "Camera":
        return Camera(self.width // b, self.height // b, binned_k(self.k, b))


@dataclass
class Solution:
    """The shared unknowns (frame 0's camera direction in the body frame, roll, Sun phase and
    image azimuth) and what they give per frame."""
    lat_deg: float
    lon_deg: float
    roll_deg: float
    phase_deg: float = float("nan")
    sun_azimuth_deg: float = float("nan")
    score: float = float("inf")          # (1 - IoU) + SHADING_WEIGHT (1 - NCC), frames' mean; lower is better
    iou: float = float("nan")
    shading_ncc: float = float("nan")
    profile_rms: float = float("nan")
    poses: list[Pose] = field(default_factory=list)     # per frame, the working grid's camera
    rendered: dict = field(default_factory=dict)        # regolith's scores, when rendered
    notes: list[str] = field(default_factory=list)

    @property
    def x(self) -> np.ndarray:
        return np.array([self.lat_deg, self.lon_deg, self.roll_deg, self.phase_deg, self.sun_azimuth_deg])


# --- geometry of the unknowns ------------------------------------------------------------------
def unit_of(lat_deg: float, lon_deg: float) -> np.ndarray:
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    return np.array([math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo), math.sin(la)])


def lat_lon_of(d: np.ndarray) -> tuple[float, float]:
    d = np.asarray(d, float) / np.linalg.norm(d)
    return math.degrees(math.asin(max(-1.0, min(1.0, d[2])))), math.degrees(math.atan2(d[1], d[0]))


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    a = np.pi * (1 + 5 ** 0.5) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)


def spin_turn(spin_deg: float) -> np.ndarray:
    """body_k_from_body_0 for vectors fixed in space: the body turned by +spin about +z moves
    them by -spin in its frame."""
    return axis_angle_matrix([0, 0, 1], -math.radians(spin_deg))


def sun_in_camera(phase_deg: float, azimuth_deg: float, toward_camera: np.ndarray) -> np.ndarray:
    """The Sun's unit direction (camera frame) at `phase_deg` from `toward_camera` (the body
    centre to the camera), at `azimuth_deg` in the image from +u towards +v."""
    t = np.asarray(toward_camera, float) / np.linalg.norm(toward_camera)
    e1 = np.array([1.0, 0, 0]) - t[0] * t
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(e1, t)
    a, p = math.radians(phase_deg), math.radians(azimuth_deg)
    return math.cos(a) * t + math.sin(a) * (math.cos(p) * e1 + math.sin(p) * e2)


def pose_of(d_body: np.ndarray, roll_deg: float, range_km: float, centre_uv, k: np.ndarray,
            phase_deg: float = float("nan"), azimuth_deg: float = 0.0) -> Pose:
    """The camera at `range_km` along `d_body` (body frame, unit), rolled by `roll_deg` (the
    image turned from +u towards +v) from the look-at attitude (image up towards body +z), then
    turned so that the body centre falls on `centre_uv` (px); the Sun at `phase_deg` and
    `azimuth_deg` (phase nan: along the line of sight)."""
    cam = np.asarray(d_body, float) * range_km
    r = axis_angle_matrix([0, 0, 1], math.radians(roll_deg)) @ look_at_cam_from_w(cam)
    ray = np.linalg.solve(k, np.array([centre_uv[0], centre_uv[1], 1.0]))
    ray /= np.linalg.norm(ray)
    axis = np.cross([0.0, 0.0, 1.0], ray)
    s = np.linalg.norm(axis)
    if s > 1e-12:
        r = axis_angle_matrix(axis, math.atan2(s, ray[2])) @ r
    sun = sun_in_camera(phase_deg if np.isfinite(phase_deg) else 0.0, azimuth_deg, -ray)
    return Pose(r, cam, sun, AU_KM)


# --- the real frames ---------------------------------------------------------------------------
def load_frames(paths: list[Path], opts: AcquireOptions) -> tuple[list[Frame], Camera, Camera, int]:
    """The frames on the working grid; (frames, full camera, working camera, binning)."""
    reals = [reader.read(p, opts.orientation) for p in paths]
    h, w = reals[0].image.shape
    for r in reals[1:]:
        if r.image.shape != (h, w):
            raise reader.BadRealFrame(f"{r.path}: {r.image.shape[1]} x {r.image.shape[0]} px, the first frame "
                                      f"is {w} x {h}: acquire takes frames of one camera")
    full = Camera.from_fov(w, h, opts.fov_deg)
    b = max(1, math.ceil(max(w, h) / opts.work_px))
    cam = full.binned(b)
    frames = []
    for r in reals:
        # A stray-light glow beyond the limb is told from the body at the frame's own size only
        # (segment.py, step 2): set to the sky's level before binning.
        img = binned(segment.glow_free(np.nan_to_num(r.image, nan=float(np.nanmin(r.image)))), b)
        seg = segment.segment(img)
        if not seg.has_sky or seg.silhouette.sum() < 50:
            raise reader.BadRealFrame(f"{r.path}: no body against sky found (segment.py's rule): acquire needs "
                                      "the whole silhouette in the frame")
        prof, c, area = radial_profile(seg.silhouette)
        frames.append(Frame(r.path, img, seg.silhouette, area, c, prof))
    return frames, full, cam, b


# --- scoring one set of unknowns ----------------------------------------------------------------
class Scorer:
    """The quick view's score of the shared unknowns on every frame (module steps 2-3)."""

    def __init__(self, mesh: Mesh, frames: list[Frame], cam: Camera, opts: AcquireOptions):
        self.mesh, self.frames, self.cam, self.opts = mesh, frames, cam, opts
        self.turns = [spin_turn(opts.spin_deg_per_s * t) for t in opts.times_s]
        self.shape = (cam.height, cam.width)
        self.radius = mesh.radius_km
        f = cam.k[0, 0]
        # A first range: the frame's silhouette as large as the model's mean projected disc.
        self.ranges = [opts.range_km or f * self.radius * 0.85 / math.sqrt(fr.area_px / math.pi) for fr in frames]

    def poses(self, x, mesh: Mesh | None = None, lit: bool = True) -> tuple[list[Pose], list[np.ndarray]]:
        """Per frame: the pose whose silhouette has the real one's area (unless --range-km) and
        centroid, and that silhouette."""
        mesh = mesh or self.mesh
        lat, lon, roll, phase, az = x
        d0 = unit_of(lat, lon)
        out, masks = [], []
        for i, fr in enumerate(self.frames):
            d = self.turns[i] @ d0
            c = self.cam.k[:2, 2]
            rng = self.ranges[i]
            p = pose_of(d, roll, rng, c, self.cam.k, phase, az)
            for _ in range(1):
                pv = Projected(mesh, p, self.cam.k)
                m = pv.lit_silhouette(p.sun_dir_cam, self.shape) if lit and np.isfinite(phase) else \
                    pv.silhouette(self.shape)
                area = m.sum()
                if area < 10:
                    break
                mm = np.argwhere(m)
                cen = mm[:, ::-1].mean(axis=0)
                if self.opts.range_km is None:
                    rng = rng * math.sqrt(area / fr.area_px)
                c = c + (fr.centroid_uv - cen)
                p = pose_of(d, roll, rng, c, self.cam.k, phase, az)
            pv = Projected(mesh, p, self.cam.k)
            m = pv.lit_silhouette(p.sun_dir_cam, self.shape) if lit and np.isfinite(phase) else \
                pv.silhouette(self.shape)
            out.append(p)
            masks.append(m)
        return out, masks

    def score(self, x, mesh: Mesh | None = None, shading: bool = True) -> tuple[float, float, float]:
        """(score, mean IoU, mean shading NCC) of the unknowns x = (lat, lon, roll, phase,
        azimuth); phase nan: silhouette alone."""
        poses, masks = self.poses(x, mesh)
        ious, nccs = [], []
        for fr, p, m in zip(self.frames, poses, masks):
            ious.append(segment.iou(fr.silhouette, m))
            if shading and np.isfinite(x[3]):
                sh = Projected(self.mesh, p, self.cam.k).shading(p.sun_dir_cam, self.shape)
                nccs.append(similarity.ncc(fr.image, sh, fr.silhouette & m))
        iou = float(np.mean(ious))
        ncc = float(np.mean(nccs)) if nccs else float("nan")
        s = (1 - iou) + (SHADING_WEIGHT * (1 - ncc) if np.isfinite(ncc) else 0.0)
        return s, iou, ncc


# --- the search ---------------------------------------------------------------------------------
def coarse_search(mesh: Mesh, frames: list[Frame], opts: AcquireOptions, log) -> list[Solution]:
    """Module steps 1-2: directions by the radial profile, roll in closed form."""
    coarse = decimated(mesh, COARSE_CELLS)
    k = Camera.from_fov(COARSE_PX, COARSE_PX, 10.0).k
    rng = k[0, 0] * mesh.radius_km / (0.4 * COARSE_PX)
    shape = (COARSE_PX, COARSE_PX)
    centre = k[:2, 2]
    turns = [spin_turn(opts.spin_deg_per_s * t) for t in opts.times_s]

    def profile(d):
        m = Projected(coarse, pose_of(d, 0.0, rng, centre, k), k).silhouette(shape)
        return radial_profile(m)[0]

    dirs = fibonacci_sphere(opts.directions)
    t0 = time_mod.time()
    first = []
    for d in dirs:
        roll, rms = best_roll([frames[0].profile], [profile(d)])
        first.append(rms)
    order = np.argsort(first)[: max(50, opts.directions // 10)]
    log(f"acquire: coarse search, {len(dirs)} directions x frame 0 ({time_mod.time() - t0:.1f} s, "
        f"{len(coarse.faces)} faces)")
    out = []
    for i in order:
        d0 = dirs[i]
        profs = [profile(turns[j] @ d0) for j in range(len(frames))]
        roll, rms = best_roll([f.profile for f in frames], profs)
        lat, lon = lat_lon_of(d0)
        out.append(Solution(lat, lon, roll, profile_rms=rms))
    out.sort(key=lambda s: s.profile_rms)
    log(f"acquire: joint profiles of the best {len(order)} ({time_mod.time() - t0:.1f} s)")
    return out


def frame0_attitude(s: Solution) -> np.ndarray:
    return pose_of(unit_of(s.lat_deg, s.lon_deg), s.roll_deg, 1.0, (0.0, 0.0), np.eye(3)).cam_from_body


def distinct(solutions: list[Solution], n: int) -> list[Solution]:
    kept: list[Solution] = []
    for s in solutions:
        a = frame0_attitude(s)
        if all(attitude_difference_deg(a, frame0_attitude(t)) > DISTINCT_DEG for t in kept):
            kept.append(s)
        if len(kept) == n:
            break
    return kept


def wrap180(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def fit_candidate(s: Solution, scorer: Scorer, fit_mesh: Mesh) -> Solution:
    """Module step 3 for one candidate: silhouette fit, the Sun's grid, then all five."""
    def sil(x3):
        return scorer.score([*x3, float("nan"), 0.0], fit_mesh, shading=False)[0]

    r = minimize(sil, [s.lat_deg, s.lon_deg, s.roll_deg], method="Nelder-Mead",
                 options=dict(initial_simplex=np.array([s.lat_deg, s.lon_deg, s.roll_deg]) + np.array(
                     [[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4]]), xatol=0.2, fatol=1e-4, maxiter=80))
    lat, lon, roll = r.x
    best = (float("inf"), 0.0, 0.0)
    for phase in np.arange(0.0, 91.0, 15.0):
        for az in np.arange(0.0, 360.0, 30.0) if phase > 0 else [0.0]:
            sc = scorer.score([lat, lon, roll, phase, az], fit_mesh)[0]
            if sc < best[0]:
                best = (sc, phase, az)
    x0 = np.array([lat, lon, roll, best[1], best[2]])
    simplex = x0 + np.array([[0, 0, 0, 0, 0], [2, 0, 0, 0, 0], [0, 2, 0, 0, 0], [0, 0, 2, 0, 0],
                             [0, 0, 0, 6, 0], [0, 0, 0, 0, 15]])
    r = minimize(lambda x: scorer.score(x, fit_mesh)[0], x0, method="Nelder-Mead",
                 options=dict(initial_simplex=simplex, xatol=0.1, fatol=1e-4, maxiter=160))
    x = r.x
    if x[3] < 0:  # a negative phase is the positive one across the image
        x[3], x[4] = -x[3], x[4] + 180.0
    score, iou, ncc = scorer.score(x, fit_mesh)
    return Solution(float(x[0]), wrap180(float(x[1])), wrap180(float(x[2])), float(x[3]),
                    float(x[4]) % 360.0, score, iou, ncc, s.profile_rms)


def search(mesh: Mesh, frames: list[Frame], cam: Camera, opts: AcquireOptions, log) -> list[Solution]:
    """Module steps 1-3: the distinct solutions, best first (quick scores)."""
    t0 = time_mod.time()
    cands = distinct(coarse_search(mesh, frames, opts, log), opts.candidates)
    scorer = Scorer(mesh, frames, cam, opts)
    fit_mesh = decimated(mesh, FIT_CELLS)
    fitted = []
    for i, c in enumerate(cands):
        s = fit_candidate(c, scorer, fit_mesh)
        log(f"acquire: candidate {i}: lat {s.lat_deg:+.2f} lon {s.lon_deg:+.2f} roll {s.roll_deg:+.2f} "
            f"phase {s.phase_deg:.1f} az {s.sun_azimuth_deg:.1f} deg: IoU {s.iou:.4f}, shading NCC "
            f"{s.shading_ncc:.3f}, score {s.score:.4f} ({time_mod.time() - t0:.0f} s)")
        fitted.append(s)
    fitted.sort(key=lambda s: s.score)
    out = distinct(fitted, opts.solutions)
    for s in out:
        s.poses, _ = scorer.poses(s.x)
    return out


# --- the command --------------------------------------------------------------------------------
def run(paths: list[Path], mesh_path: Path, opts: AcquireOptions, out: Path, times_text: list[str] | None,
        rotation: str | None, render_px: int, argv: list[str], log) -> pd.DataFrame:
    """Search, score the finalists with regolith, write CSV, CSV.toml, .report.csv, .summary.md.
    Returns the report (one row per distinct solution, best first)."""
    from . import acquire_output as output
    from .. import markdown
    from ..geometry.mesh import read_mesh
    t0 = time_mod.time()
    mesh = read_mesh(mesh_path)
    frames, full, cam, _ = load_frames(paths, opts)
    sols = search(mesh, frames, cam, opts, log)
    # The finalists rendered on a grid of at most render_px.
    rb = max(1, math.ceil(max(full.width, full.height) / render_px))
    rcam = full.binned(rb)
    reals = [binned(segment.glow_free(np.nan_to_num(reader.read(p, opts.orientation).image)), rb) for p in paths]
    best_poses = sols[0].poses
    scores, key = None, None
    if opts.render:
        # Ranked by the rendered score, not the quick one (the quick view's Lommel-Seeliger
        # shading can prefer a near-mirror solution that regolith's render matches worse); with
        # two frames or more, by how well each carries the keypoints matched between the real
        # frames (sequence.py): the surface's motion under the spin tells apart views whose
        # silhouettes and shading agree.
        from . import sequence
        full_reals = [np.nan_to_num(reader.read(p, opts.orientation).image) for p in paths]
        matches = sequence.real_matches(full_reals, sequence.SequenceOptions()) if len(paths) > 1 else []
        times = np.asarray(opts.times_s, float)
        model = sequence.RotationModel(np.array([0.0, 0.0, 1.0]), math.radians(opts.spin_deg_per_s),
                                       float(np.mean(times)))
        for i, s in enumerate(sols):
            _, table, depths = output.rendered_scores(reals, s.poses, rcam.width, rcam.height, rcam.k, mesh_path,
                                                      rotation, opts.spp, opts.threads, correct=False)
            s.rendered = {"iou": float(table.iou.mean()), "ncc": float(table.ncc.mean())}
            s.rendered["score"] = (1 - s.rendered["iou"]) + SHADING_WEIGHT * (1 - s.rendered["ncc"])
            fit = None
            if matches:
                pairs = sequence.pair_matches(matches, s.poses, depths, rb, full.k)
                fit = sequence.spin_from_pairs(pairs, s.poses, times, model, full.k, "fixed")
            s.rendered["keypoint_rms_px"] = fit.rms_px if fit is not None else float("nan")
            log(f"acquire: solution {i} rendered: IoU {s.rendered['iou']:.4f}, NCC {s.rendered['ncc']:.3f}, "
                f"score {s.rendered['score']:.4f}; keypoints carried to {s.rendered['keypoint_rms_px']:.2f} px RMS")
        key = "keypoint_rms_px" if all(np.isfinite(s.rendered["keypoint_rms_px"]) for s in sols) else "score"
        sols.sort(key=lambda s: s.rendered[key])
        best_poses, scores, _ = output.rendered_scores(reals, sols[0].poses, rcam.width, rcam.height, rcam.k,
                                                       mesh_path, rotation, opts.spp, opts.threads, correct=True)
        corr = scores[scores.stage == "corrected"]
        sols[0].rendered.update(iou_corrected=float(corr.iou.mean()), ncc_corrected=float(corr.ncc.mean()))
    report = pd.DataFrame([dict(rank=i, cam_lat_deg=s.lat_deg, cam_lon_deg=s.lon_deg, roll_deg=s.roll_deg,
                                sun_phase_deg=s.phase_deg, sun_azimuth_deg=s.sun_azimuth_deg,
                                range_km=float(np.linalg.norm(s.poses[0].cam_body_km)), score=s.score,
                                iou_quick=s.iou, shading_ncc_quick=s.shading_ncc, profile_rms=s.profile_rms,
                                iou_rendered=s.rendered.get("iou", np.nan), ncc_rendered=s.rendered.get("ncc", np.nan),
                                score_rendered=s.rendered.get("score", np.nan),
                                keypoint_rms_px=s.rendered.get("keypoint_rms_px", np.nan),
                                attitude_from_best_deg=attitude_difference_deg(frame0_attitude(s),
                                                                               frame0_attitude(sols[0])))
                           for i, s in enumerate(sols)])
    s0, s1 = [(s.rendered[key] if key else s.score) for s in sols[:2]] + [np.inf] * (2 - min(2, len(sols)))
    if key == "keypoint_rms_px":
        ambiguous, margin = len(sols) > 1 and s1 < (1 + KEYPOINT_MARGIN) * s0, f"{100 * KEYPOINT_MARGIN:g} % of"
    else:
        ambiguous, margin = len(sols) > 1 and s1 - s0 < AMBIGUITY_MARGIN, f"{AMBIGUITY_MARGIN} of"
    what = {"keypoint_rms_px": "keypoint RMS", "score": "rendered score", None: "quick score"}[key]
    if ambiguous:
        log(f"acquire: warning: ambiguous: solution 1 ({report.attitude_from_best_deg[1]:.1f} deg away) has a {what} "
            f"of {s1:.4f}, within {margin} the best ({s0:.4f}): see the report")
    sources = [Path(p).name for p in paths]
    csv_header = (f"# written by python3 -m validation {' '.join(argv)}\n"
                  "# W = the body-fixed frame of the shape model (no q_body columns)\n")
    output.write_rows(out, output.rows(best_poses, times_text, sources, "acquire"), csv_header)
    out.with_suffix(".toml").write_text(output.fragment(out.name, full.width, full.height, full.k, rotation,
                                                        "python3 -m validation " + " ".join(argv)))
    report.to_csv(out.with_suffix(".report.csv"), index=False, float_format="%.6g")
    if scores is not None:
        scores.to_csv(out.with_suffix(".frames.csv"), index=False, float_format="%.6g")
    elapsed = time_mod.time() - t0
    lines = [f"# acquire: {len(paths)} frame(s), {mesh_path}", "",
             f"Fitted on a {cam.width} x {cam.height} grid, rendered on {rcam.width} x {rcam.height}; "
             f"{elapsed:.0f} s.", "",
             f"Solutions (distinct attitudes, best first by the {what}; score = (1 - IoU) + 0.5 (1 - shading NCC); "
             "keypoint_rms_px: the keypoints matched between the real frames, carried from frame to frame through "
             "the render's depth under the spin):", "",
             *markdown.table(list(report.columns), [[markdown.cell(v, 4) if not isinstance(v, str) else v for v in r] for r in report.itertuples(index=False)]), ""]
    if ambiguous:
        lines.append(f"**Ambiguous**: the runner-up's {what} is within {margin} the best's.")
    if scores is not None:
        lines += ["", "The best solution per frame (regolith renders; `acquired`: at the acquired pose, "
                  "`corrected`: after one registration step):", "",
                  *markdown.table(list(scores.columns), [[markdown.cell(v, 4) if not isinstance(v, str) else v for v in r] for r in scores.itertuples(index=False)])]
    out.with_suffix(".summary.md").write_text("\n".join(lines) + "\n")
    return report
