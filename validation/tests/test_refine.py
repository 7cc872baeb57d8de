"""refine: against an independent renderer, its Jacobian against the image motion it must be,
its acceptance rule, and (a regression) on the renderer's own frames.

- The validation: the "real" frame is Blender Cycles' render of Bennu (bench/cycles_peer.py, the
  PoliMi set-up: Lambert albedo 0.18, a 1-pixel box filter) at a known pose; refine starts from
  a pose off in attitude, range, lateral position and the body's phase, and must recover the
  known one. Needs Blender (`apt-get install blender`): CI installs it and sets
  REGOLITH_REQUIRE_BLENDER=1, which turns a missing Blender into a failure; elsewhere the test is
  skipped with that reason.
- The observability step's Jacobian (central differences of renders) against the image motion
  each move causes (camera turns and range: the image gradient times the analytic motion field).
- The acceptance rule: a full solution that loses silhouette or shadow IoU, leaves its prior or
  gains too little is refused.
"""
import os
import shutil
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from scipy import ndimage

from conftest import ROOT
from scenes import POTATO_CAM as CAM, row_of, sun_at_phase
from validation.geometry import (AU_KM, Pose, attitude_difference_deg, axis_angle_matrix, look_at_cam_from_w,
                                 quat_to_matrix)
from validation.geometry.moves import orbited, phase_between, spun
from validation.realframes import refine
from validation.realframes.trial import TrialRenderer
from validation.render_folder import Render

# --- against an independent renderer: Blender Cycles ------------------------------------------
FOV_DEG = float(np.degrees(2 * np.arctan(18 / 50)))   # Blender's 50 mm lens on a 36 mm sensor
SUN_DIR = np.array([-0.4330127018922193, -0.75, 0.5])  # the peer script's Sun, Euler XYZ (60, 0, -30) deg
BENNU = ROOT / "models" / "bennu.ply"
LAMBERT = ["--model", BENNU, "--width", 128, "--height", 128, "--fov-deg", repr(FOV_DEG), "--photometry", "lambert",
           "--albedo", 0.18, "--spp", 16, "--set", "sensor.bit_depth=16", "--set", "sensor.noise=false"]


def blender_or_skip() -> str:
    blender = shutil.which("blender")
    if blender is None:
        if os.environ.get("REGOLITH_REQUIRE_BLENDER") == "1":
            pytest.fail("REGOLITH_REQUIRE_BLENDER=1 but `blender` is not on the PATH (apt-get install blender)")
        pytest.skip("needs Blender (apt-get install blender); CI installs it and runs this test")
    return blender


@pytest.fixture(scope="module")
def cycles_bennu(render_seq, tmp_path_factory):
    """Cycles' render of Bennu at the peer script's pose (the camera 4 bounding radii out on -y,
    looking at the centre with +z up; the Sun at 41.4 deg phase), 128 x 128, 256 samples, a
    1-pixel box filter, Lambert albedo 0.18; and that pose in km, the body frame regolith uses."""
    blender = blender_or_skip()
    out = tmp_path_factory.mktemp("cycles") / "bennu.exr"
    done = subprocess.run([blender, "-b", "--factory-startup", "--python", str(ROOT / "bench" / "cycles_peer.py"), "--",
                           str(BENNU), str(out), "--res", "128", "--spp", "256", "--bsdf", "diffuse", "--filter", "box",
                           "--filter-width", "1", "--albedo", "0.18", "--threads", "2"], capture_output=True, text=True)
    assert done.returncode == 0 and out.is_file(), done.stdout[-2000:] + done.stderr[-2000:]
    # The script inscribes the model in a unit sphere: its bounding radius (regolith's, the same
    # largest vertex distance from the origin) is Blender's unit.
    probe = render_seq("cycles-probe", [dict(frame=0, cam_x=0, cam_y=-2, cam_z=0, sun_x=0, sun_y=-AU_KM, sun_z=0)],
                       "--model", BENNU, "--width", 16, "--height", 16, "--spp", 1)
    radius = Render(probe).bounding_radius_km
    cam = np.array([0.0, -4.0 * radius, 0.0])
    r = look_at_cam_from_w(cam)
    sun = SUN_DIR * AU_KM
    return out, Pose(r, cam, r @ SUN_DIR, float(np.linalg.norm(sun))), radius


def body_points_px(k, a: Pose, b: Pose, radius_km: float) -> float:
    """The largest image distance (px) between where two poses put points spread over the body."""
    pts = 0.8 * radius_km * np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0]])
    worst = 0.0
    for p in pts:
        pa, pb = a.cam_from_body @ (p - a.cam_body_km), b.cam_from_body @ (p - b.cam_body_km)
        worst = max(worst, float(np.hypot(*((k @ pa / pa[2]) - (k @ pb / pb[2]))[:2])))
    return worst


def test_refine_recovers_the_pose_of_a_frame_cycles_rendered(cycles_bennu, render_seq, tmp_path):
    """The validation: Cycles' frame at a known pose, refine from a pose 3.2 px off (the body
    turned 2 deg, the camera 0.35 and 0.23 deg around it and 2 % further, the attitude 0.5 deg
    off), lateral position and phase fitted under weak priors (1 km, 30 deg).

    What the two renderers' differences allow, at the true pose (compare, similarity): shift
    (0.003, 0.004) px, roll 0.0045 deg, scale 1.00014, NCC 0.9998 (Cycles' 256 samples and the
    renderers' own sampling); held at 0.01 px, 0.01 deg, 3e-4 and 0.9995. refine then brings
    every body point to 0.0145 px of the known pose, the attitude to 0.018 deg, the phase to
    0.029 deg and the camera to 0.38 m (at 1.16 km), and keeps the full solution; held at about
    twice: 0.03 px, 0.04 deg, 0.06 deg, 0.8 m."""
    from validation.cli import main
    real, truth, radius = cycles_bennu
    at_truth = render_seq("cycles-truth", [row_of(truth.cam_body_km, truth.cam_from_body, truth.sun_body_km)], *LAMBERT)
    assert main(["compare", str(real), str(at_truth), "--motion", "similarity", "--no-figures",
                 "--out", str(tmp_path / "at-truth"), "-q"]) == 0
    floor = pd.read_csv(tmp_path / "at-truth" / "report.csv").iloc[0]
    print(f"at the true pose: shift ({floor.shift_u_px:.4f}, {floor.shift_v_px:.4f}) px, roll "
          f"{floor.rotation_deg:.4f} deg, scale {floor.scale:.5f}, NCC {floor.ncc:.5f}")
    assert np.hypot(floor.shift_u_px, floor.shift_v_px) < 0.01 and abs(floor.rotation_deg) < 0.01
    assert abs(floor.scale - 1) < 3e-4 and floor.ncc > 0.9995

    moved = orbited(spun(truth, np.array([0, 0, 1.0]), np.radians(2.0)), 0.006, -0.004)
    r_nom = axis_angle_matrix([0.3, 1, 0.2], np.radians(0.5)) @ moved.cam_from_body
    nominal_pose = Pose(r_nom, moved.cam_body_km * 1.02, r_nom @ moved.sun_body_km / np.linalg.norm(moved.sun_body_km),
                        truth.sun_range_km)
    nominal = render_seq("cycles-nominal", [row_of(nominal_pose.cam_body_km, r_nom, moved.sun_body_km)], *LAMBERT)
    k = Render(nominal).K
    assert body_points_px(k, nominal_pose, truth, radius) > 3.0
    out = tmp_path / "refine"
    assert main(["refine", str(real), str(nominal), "--levels", "2,1", "--iterations", "10", "--position-sigma-km", "1.0",
                 "--phase-sigma-deg", "30", "--spp", "16", "--no-covariance", "--out", str(out), "-q"]) == 0
    rep = pd.read_csv(out / "report.csv").iloc[0]
    refined = _pose(pd.read_csv(out / "trajectory.csv", comment="#").iloc[0])
    px = body_points_px(k, refined, truth, radius)
    attitude = attitude_difference_deg(refined.cam_from_body, truth.cam_from_body)
    phase = phase_between(truth, refined, np.array([0, 0, 1.0]))
    position_m = 1000 * float(np.linalg.norm(refined.cam_body_km - truth.cam_body_km))
    print(f"refined: {rep.solution} ({rep.why}); body points {px:.4f} px, attitude {attitude:.4f} deg, "
          f"phase {phase:+.4f} deg, position {position_m:.2f} m")
    assert rep.solution == "full", rep.why
    assert px < 0.03 and attitude < 0.04 and abs(phase) < 0.06 and position_m < 0.8


# --- a regression: refine on the renderer's own frames -----------------------------------------
def _pose(df_row) -> Pose:
    r = quat_to_matrix(df_row.q_cam_w, df_row.q_cam_x, df_row.q_cam_y, df_row.q_cam_z)
    s = np.array([df_row.sun_x, df_row.sun_y, df_row.sun_z])
    return Pose(r, np.array([df_row.cam_x, df_row.cam_y, df_row.cam_z]), r @ s / np.linalg.norm(s),
                np.linalg.norm(s))


def test_regression_refine_recovers_its_own_renders_known_error_in_all_seven_unknowns(render_seq, body8, tmp_path):
    """A regression, not a validation: the "real" frame is rendered by the renderer under test
    with the trial renders' own samples, bounces and seed, so this shows that the optimiser
    converges, not that the pose is right (that is the Cycles test above).

    The nominal pose off in every unknown: the body turned by 1 deg about its spin axis, the
    camera moved 0.031 km sideways (orbit 0.57 and 0.34 deg about the body centre) and 1 % in
    range, the attitude turned 0.4 deg: about 2 px at points 0.8 of the bounding radius out.
    refine (levels 1/2, 1/1, lateral position and phase fitted under weak priors, 1 km and 30
    deg) brings every such point back to 0.005 px, the attitude to 0.007 deg, the phase to 0.001
    deg and the position to 0.4 m, and keeps the full solution. Measured: 0.0029 px, 0.0035 deg,
    0.0003 deg, 0.18 m, final NCC 1.000000 (a trial render at the true pose is the synthetic
    frame bit for bit). Priors as tight as the error itself (0.1 km and 3 deg) pull the estimate
    towards the nominal pose: 0.026 px, 0.042 deg, 0.024 deg, 2.0 m, NCC 0.99987;
    the attitude is what a lateral error trades against (2.0 m at 3.1 km is 0.037 deg)."""
    from validation.cli import main
    truth_r = look_at_cam_from_w(CAM)
    sun = sun_at_phase(CAM, 50, 30)
    truth = Pose(truth_r, CAM, truth_r @ sun / np.linalg.norm(sun), float(np.linalg.norm(sun)))
    p = orbited(spun(truth, np.array([0, 0, 1.0]), np.radians(-1.0)), 0.01, -0.006)
    r_nom = axis_angle_matrix([0.3, 1, 0.2], np.radians(0.4)) @ p.cam_from_body
    cam_nom = p.cam_body_km * 1.01
    nominal = render_seq("cmp-nominal7", [row_of(cam_nom, r_nom, p.sun_body_km)], "--width", 128, "--height", 128,
                         "--family", "none", "--fov-deg", 30, "--spp", 8, "--set", "sensor.bit_depth=16",
                         "--set", "render.max_bounces=2", "--set", "sensor.noise=false")
    k = Render(nominal).K
    nom = Pose(r_nom, cam_nom, r_nom @ p.sun_body_km / np.linalg.norm(p.sun_body_km), 1.0)
    assert body_points_px(k, nom, truth, Render(nominal).bounding_radius_km) > 1.5
    out = tmp_path / "refine"
    rc = main(["refine", str(Path(body8) / "images" / "000000.png"), str(nominal), "--levels", "2,1",
               "--iterations", "10", "--position-sigma-km", "1.0", "--phase-sigma-deg", "30", "--spp", "8",
               "--no-covariance", "--out", str(out), "-q"])
    assert rc == 0
    rep = pd.read_csv(out / "report.csv").iloc[0]
    assert rep.solution == "full", rep.why
    refined = _pose(pd.read_csv(out / "trajectory.csv", comment="#").iloc[0])
    err = attitude_difference_deg(refined.cam_from_body, truth.cam_from_body)
    ph = phase_between(truth, refined, np.array([0, 0, 1.0]))
    dpos = float(np.linalg.norm(refined.cam_body_km - CAM))
    px = body_points_px(k, refined, truth, Render(nominal).bounding_radius_km)
    print(f"reprojection {px:.4f} px, attitude {err:.5f} deg, phase {ph:+.5f} deg, position {1000 * dpos:.2f} m; "
          f"NCC {rep.ncc_nominal:.5f} -> {rep.ncc_full:.6f}")
    assert px < 0.005 and err < 0.007 and abs(ph) < 0.001 and dpos < 0.0004
    assert rep.ncc_full > rep.ncc_registered > rep.ncc_nominal


def test_refine_rejects_bad_options(body, tmp_path):
    from validation.cli import main
    png = str(Path(body) / "images" / "000000.png")
    assert main(["refine", png, str(body), "--phase-sigma-deg", "0", "--out", str(tmp_path / "r"), "-q"]) == 2
    assert not (tmp_path / "r" / "report.csv").exists()




# --- the observability step's Jacobian --------------------------------------------------------
def motion_fields(k: np.ndarray, shape, pose: Pose, depth_km: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The image motion (du, dv px per unit of the move's variable, first order) of the moves
    whose effect on the image is known in closed form: the camera turned about its y and x
    axes and its boresight (rad), and the range scaled by e^s (s), from the depth truth."""
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    x, y = (u - cx) / fx, (v - cy) / fy
    # A turn about the camera's y axis moves a ray at (x, y) to (x + (1 + x^2) a, y + x y a).
    fields = {"att_u": (fx * (1 + x * x), fy * x * y),
              "att_v": (fx * x * y, fy * (1 + y * y)),
              "roll": (-fx * y, fy * x)}
    # The camera moved by s times its position from the body centre: a point at depth Z moves
    # by s (b - (x, y, 1) b_z) / Z, b the body centre in the camera frame.
    b = pose.centre_cam_km
    z = depth_km / np.sqrt(1 + x * x + y * y)
    fields["range"] = (fx * (b[0] - x * b[2]) / z, fy * (b[1] - y * b[2]) / z)
    return fields


def test_the_covariance_jacobian_is_the_image_motion(body8, tmp_path):
    """The Jacobian the covariance is built from (central differences of 14 renders) against
    the analytic image motion of the four moves whose motion field is known: d residual / ds =
    (1 - P) gain grad(render) . field, P the projection on the refitted gain and offset. On the
    potato at 128 px (the real frame the render at the pose itself) each column agrees with its
    field to a correlation above 0.95 and a norm within 10 %, and far better than with any other
    move's field. Measured (correlation, norm ratio): turns about y and x 0.997, 0.995 and 0.999,
    0.990; roll 0.971, 1.061; range 0.989, 1.069: the renders' Monte Carlo noise and the sampling
    of the silhouette keep the differences of 8-spp renders from closer agreement (half-pixel
    steps are noisier, 2-pixel ones non-linear). A step or unit off by a factor, a sign, or a
    column for another move fails."""
    import cv2
    folder = Render(body8)
    pose = folder.pose(0)
    real = folder.i_over_f(0)
    depth = cv2.imread(str(Path(body8) / "depth" / "000000.exr"), cv2.IMREAD_UNCHANGED)
    # Sky pixels take the depth of the nearest surface: the silhouette's edge pixels move with it.
    nearest = ndimage.distance_transform_edt(~np.isfinite(depth), return_distances=False, return_indices=True)
    depth = depth[tuple(nearest)].astype(float)
    opts = refine.RefineOptions(spp=8, bounces=2)
    renderer = TrialRenderer(folder, 0, 1, opts.spp, opts.bounces, tmp_path)
    j = refine.jacobian_of_unknowns(real, pose, renderer, opts, folder.bounding_radius_km)
    image = renderer(pose).image
    gv, gu = np.gradient(image)
    region = j.region
    basis = np.stack([image[region], np.ones(region.sum())], axis=1)

    def projected_out(a):
        return a - basis @ np.linalg.lstsq(basis, a, rcond=None)[0]
    gain = j.at.fit.gain
    fields = motion_fields(renderer.k, image.shape, pose, depth)
    expected = {name: projected_out(gain * (gu * du + gv * dv)[region]) for name, (du, dv) in fields.items()}
    column_of = {"att_u": "att_u_deg", "att_v": "att_v_deg", "roll": "roll_deg", "range": "range_pct"}
    for name, want in expected.items():
        column = j.jacobian[:, refine.UNKNOWNS.index(column_of[name])]
        corr = float(np.corrcoef(column, want)[0, 1])
        ratio = float(np.linalg.norm(column) / np.linalg.norm(want))
        others = {o: float(np.corrcoef(column, e)[0, 1]) for o, e in expected.items() if o != name}
        print(f"{name}: correlation {corr:.4f}, norm ratio {ratio:.4f}; with the other fields "
              + ", ".join(f"{o} {c:+.3f}" for o, c in others.items()))
        assert corr > 0.95 and abs(ratio - 1) < 0.1, (name, corr, ratio)
        # The column is its own move's: every other field explains it far less.
        assert max(abs(c) for c in others.values()) < corr - 0.3, (name, others)


# --- the acceptance rule ----------------------------------------------------------------------
def scores(misfit, iou=0.95, shadow_iou_rule=0.80):
    return SimpleNamespace(misfit=misfit, iou=iou, shadow_iou_rule=shadow_iou_rule)


@pytest.mark.parametrize("full, phase_sigmas, kept, why", [
    (scores(0.05), 1.0, True, "misfit reduced by 50.0 %"),
    (scores(0.05, iou=0.945), 1.0, True, "misfit reduced"),                # within the 0.01 allowed
    (scores(0.05, iou=0.93), 1.0, False, "silhouette IoU lowered 0.950 -> 0.930"),
    (scores(0.05, shadow_iou_rule=0.78), 1.0, False, "shadow IoU (rule on both) lowered 0.800 -> 0.780"),
    (scores(0.095), 1.0, False, "misfit reduced by 5.0 % only"),
    (scores(0.05), 3.5, False, "phase 3.5 sigma from its prior"),
])
def test_the_full_solution_is_kept_only_when_it_gains_and_loses_nothing(full, phase_sigmas, kept, why):
    """Module step 4, on its own: the base has misfit 0.10, IoU 0.95 and shadow IoU 0.80; the full
    solution is refused when it loses silhouette or shadow IoU (more than 0.01), removes less
    than 10 % of the misfit, or leaves its prior by more than 3 sigma."""
    weak = refine.WeakUnknowns(["phase"], np.array([np.radians(1.0)]), np.array([np.radians(phase_sigmas)]))
    accepted, reason = refine.acceptance(scores(0.10), full, weak, min_gain=0.1)
    assert accepted == kept and why in reason, reason


def test_nothing_but_attitude_and_range_leaves_the_base():
    accepted, reason = refine.acceptance(scores(0.10), scores(0.01), refine.WeakUnknowns([], np.zeros(0), np.zeros(0)),
                                         0.1)
    assert not accepted and "nothing beyond attitude and range" in reason


@pytest.mark.parametrize("case", ["offset", "phase"])
def test_regression_refine_converges_from_far_starts(render_seq, body8, tmp_path, case):
    """A regression (the "real" frame is the renderer's own, body8): refine's basin. `offset`:
    the camera turned 12.5 deg (the body's centre 53 px off in a 128 px frame, the body partly
    out of it) and rolled 5 deg; `phase`: the body turned 5 deg about its spin axis and the
    camera 5 deg off in attitude (3.5 deg on each image axis). The intensity registration alone
    does not find the body from there (the issue's report: an offset of 497 px in a 1024 px
    frame kept at 0 correction); the silhouettes' registration brings the render onto it first
    (refine.silhouette_until_identity), then refine goes on as from a near start. Held: every
    body point within 0.02 px of the truth, the attitude within 0.01 deg, the phase within
    0.01 deg (the priors as wide as the start's errors: --phase-sigma-deg 30)."""
    from validation.cli import main
    from validation.geometry.moves import turned
    truth_r = look_at_cam_from_w(CAM)
    sun = sun_at_phase(CAM, 50, 30)
    truth = Pose(truth_r, CAM, truth_r @ sun / np.linalg.norm(sun), float(np.linalg.norm(sun)))
    if case == "offset":
        start = turned(truth, np.radians(11.0), np.radians(-6.0), np.radians(5.0))
    else:
        start = turned(spun(truth, np.array([0, 0, 1.0]), np.radians(5.0)), np.radians(3.5), np.radians(3.5))
    nominal = render_seq(f"far-{case}", [row_of(start.cam_body_km, start.cam_from_body, start.sun_body_km)],
                         "--width", 128, "--height", 128, "--family", "none", "--fov-deg", 30, "--spp", 8,
                         "--set", "sensor.bit_depth=16", "--set", "render.max_bounces=2", "--set", "sensor.noise=false")
    render = Render(nominal)
    centre = render.K @ (start.cam_from_body @ -start.cam_body_km)
    offset_px = float(np.hypot(*(centre[:2] / centre[2] - render.K[:2, 2])))
    print(f"start: the body's centre {offset_px:.1f} px off centre")
    if case == "offset":
        assert offset_px > 50
    out = tmp_path / "refine"
    assert main(["refine", str(Path(body8) / "images" / "000000.png"), str(nominal), "--levels", "4,2,1",
                 "--iterations", "10", "--phase-sigma-deg", "30", "--spp", "8", "--no-covariance",
                 "--out", str(out), "-q"]) == 0
    rep = pd.read_csv(out / "report.csv").iloc[0]
    refined = _pose(pd.read_csv(out / "trajectory.csv", comment="#").iloc[0])
    px = body_points_px(render.K, refined, truth, render.bounding_radius_km)
    err = attitude_difference_deg(refined.cam_from_body, truth.cam_from_body)
    ph = phase_between(truth, refined, np.array([0, 0, 1.0]))
    print(f"{case}: {rep.solution} ({rep.why}); body points {px:.4f} px, attitude {err:.5f} deg, phase {ph:+.5f} deg")
    assert px < 0.02 and err < 0.01 and abs(ph) < 0.01


ONC = ROOT / "data" / "real" / "ryugu_onc"


def _onc_folder(render_seq, name, pose: Pose, time: str):
    """A 256 px render folder of one ONC-T view (the fitted camera binned 4 x 4: f = 9348.06 / 4
    px, the Ryugu photometric preset), for refine to start from."""
    from validation.renderer import trajectory_row
    row = trajectory_row(0, pose, time)
    f = 9348.056771543945 / 4
    return render_seq(name, [row], "--model", ROOT / "models" / "ryugu.ply", "--width", 256, "--height", 256,
                      "--set", f"camera.focal_px=[{f!r}, {f!r}]", "--set", "camera.principal_point=[127.5, 127.5]",
                      "--set", "photometry.preset=ryugu", "--spp", 4, "--set", "sensor.noise=false",
                      "--set", "sensor.bit_depth=16")


def test_refine_converges_on_a_real_frame_from_far_starts(render_seq, tmp_path):
    """The basin on a real frame: Hayabusa2 ONC-T's frame of Ryugu of 06:05:08 (data/real/ryugu_onc/,
    at 256 px), refined from the view acquire found (acquired.csv: acquire on the four frames) and
    from that view with the body turned 3 deg about its axis and the camera's attitude held (the
    issue's case: the body's centre half the frame off, partly out of it) and rolled 5 deg. A 5 deg
    attitude error does not leave the body in ONC-T's 6.27 deg field. Both runs must put the body
    where the other puts it: the silhouette IoU within 0.01, the body centre within 1 px (of
    256), the image of the spin axis within 0.5 deg (the roll), and the body's phase within 1 deg
    of the 3 (the far run's full solution turns it back). Measured: IoU 0.968 and 0.968, centres
    0.09 px and the roll 0.015 deg apart, the far end's phase 0.36 deg from the near end's. Before
    the frame's stray-light glow was told from the body (segment.py) the silhouettes were 7 %
    too wide: IoU 0.897 and 0.901, and the full solution, turning the body back by 1.0 deg only,
    was refused, so the start's phase error stayed."""
    from validation.cli import main
    from validation.geometry.moves import phase_between, turned
    rows = pd.read_csv(ONC / "acquired.csv", comment="#")
    fitted = _pose(rows.iloc[0])
    time = rows.time.iloc[0]
    turn = axis_angle_matrix([0, 0, 1], np.radians(3.0))
    far = Pose(fitted.cam_from_body, turn @ fitted.cam_body_km, np.zeros(3), fitted.sun_range_km)
    sun_cam = fitted.cam_from_body @ (turn @ fitted.sun_body_km)
    far = turned(Pose(far.cam_from_body, far.cam_body_km, sun_cam / np.linalg.norm(sun_cam), fitted.sun_range_km),
                 0.0, 0.0, np.radians(5.0))
    real = sorted(ONC.glob("hyb2_onc_*_tvf_l2a.tif"))[0]
    ends = {}
    for name, start in (("near", fitted), ("far", far)):
        folder = _onc_folder(render_seq, f"onc-{name}", start, time)
        k = Render(folder).K
        c = k @ (start.cam_from_body @ -start.cam_body_km)
        print(f"{name}: the body's centre {np.hypot(*(c[:2] / c[2] - k[:2, 2])):.1f} px off centre")
        out = tmp_path / name
        assert main(["refine", str(real), str(folder), "--levels", "2,1", "--phase-sigma-deg", "5", "--spp", "4",
                     "--no-covariance", "--out", str(out), "-q"]) == 0
        rep = pd.read_csv(out / "report.csv").iloc[0]
        ends[name] = (_pose(pd.read_csv(out / "trajectory.csv", comment="#").iloc[0]), rep, k,
                      Render(folder).bounding_radius_km)
    (a, ra, k, radius), (b, rb, _, _) = ends["near"], ends["far"]
    iou_a, iou_b = ra[f"iou_{ra.solution}"], rb[f"iou_{rb.solution}"]

    def centre_and_pole(p: Pose):
        """The body centre's pixel and the image angle (deg) of the spin axis's projection."""
        c = k @ (p.cam_from_body @ -p.cam_body_km)
        t = k @ (p.cam_from_body @ (np.array([0, 0, 0.3]) - p.cam_body_km))
        c, t = c[:2] / c[2], t[:2] / t[2]
        return c, np.degrees(np.arctan2(*(t - c)[::-1]))
    (ca, pa), (cb, pb) = centre_and_pole(a), centre_and_pole(b)
    centre_px, pole_deg = float(np.hypot(*(ca - cb))), float(abs((pa - pb + 180) % 360 - 180))
    phase_deg = abs(phase_between(a, b, [0, 0, 1]))
    print(f"near: {ra.solution}, IoU {iou_a:.4f}; far: {rb.solution}, IoU {iou_b:.4f}; centres {centre_px:.3f} px "
          f"apart, the pole's image angle {pole_deg:.3f} deg apart; the ends' phases {phase_deg:.3f} deg apart "
          f"(the far start 3 deg off; its full solution's phase {rb.full_phase_deg:+.3f} deg: {rb.why})")
    assert abs(iou_a - iou_b) < 0.01 and centre_px < 1.0 and pole_deg < 0.5
    assert phase_deg < 1.0, phase_deg
