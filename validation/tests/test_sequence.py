"""refine --sequence: the spin from keypoints matched between frames, and the command.

The frames are regolith renders of models/ryugu.ply with an albedo field (surface-fixed texture,
as a real surface has), four frames 448 s apart, the body spinning at the `ryugu` preset's rate
(7.63262 h); the truth poses are built with the look-at and Sun helpers of validation/geometry.
The start rows are the truth with the spin 3 % fast, the phase 1 deg and the view 1.5 deg off
(sequence.moved, the model under test: what it moves is held by the identity case).
"""
import math

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT
from scenes import RYUGU_SPIN_DEG_PER_S, spun_view
from validation.cli import main
from validation.realframes import sequence as sq
from validation.renderer import trajectory_row
from validation.render_folder import Render

MODEL = ROOT / "models" / "ryugu.ply"
SPIN_DEG_PER_S = RYUGU_SPIN_DEG_PER_S
TIMES = [0.0, 448.0, 896.0, 1344.0]
ISO = ["2018-07-10T06:05:08Z", "2018-07-10T06:12:36Z", "2018-07-10T06:20:04Z", "2018-07-10T06:27:32Z"]
TEXTURED = ["--model", MODEL, "--fov-deg", 6.27, "--spp", 4, "--set", "photometry.preset=ryugu",
            "--set", "body.albedo.sigma=0.4", "--set", "body.albedo.correlation_length=0.02",
            "--set", "sensor.noise=false", "--set", "sensor.bit_depth=16", "--threads", 2]


def _truth_row(i, t, lat=-5.0, lon=-60.0, roll=4.0, phase=17.0, az=90.0, range_km=20.0):
    return dict(frame=i, time=ISO[i], **spun_view(lat, lon, roll, phase, az, range_km, t))


@pytest.fixture(scope="module")
def sequence(render_seq):
    """(truth folder, start folder) at 512 px (at 384 px the truth's own fit is 0.7 % +- 0.3 % off)."""
    size = ["--width", 512, "--height", 512]
    truth = render_seq("seq-truth", [_truth_row(i, t) for i, t in enumerate(TIMES)], *size, *TEXTURED)
    r = Render(truth)
    poses = [r.pose(f) for f in r.frame_ids()]
    model = sq.RotationModel(np.array([0, 0, 1.0]), math.radians(SPIN_DEG_PER_S), float(np.mean(TIMES)))
    start, _ = sq.moved(poses, np.array(TIMES), model, dict(spin=0.03 * math.radians(SPIN_DEG_PER_S) * sq.DAY_S,
                                                           phase=math.radians(1.0), orbit_a=math.radians(1.5)))
    rows = [trajectory_row(i, p, ISO[i]) for i, p in enumerate(start)]
    return truth, render_seq("seq-start", rows, *size, *TEXTURED)


def _spin_fit(images_from: Render, geometry: Render):
    fs = geometry.frame_ids()
    matches = sq.real_matches([images_from.i_over_f(f) for f in fs], sq.SequenceOptions())
    poses = [geometry.pose(f) for f in fs]
    pairs = sq.pair_matches(matches, poses, [geometry.depth(f) for f in fs], 1, geometry.K)
    times = sq.frame_times_s(geometry, fs)
    rate = sq.rate_from_rows(poses, times, np.array([0, 0, 1.0]))
    model = sq.RotationModel(np.array([0, 0, 1.0]), rate, float(np.mean(times)))
    fit = sq.spin_from_pairs(pairs, poses, times, model, geometry.K, "fixed")
    return math.degrees(rate) * sq.DAY_S, math.degrees(rate) * sq.DAY_S + math.degrees(fit.x["spin"]), fit


def test_the_rows_rate_of_a_hovering_camera_is_the_spin(sequence):
    """rate_from_rows reads the preset's spin off the truth rows (the camera fixed in space,
    the body turning under it), to 1e-6: a sign error gives -1132 deg/day."""
    truth, _ = sequence
    r = Render(truth)
    poses = [r.pose(f) for f in r.frame_ids()]
    rate = sq.rate_from_rows(poses, sq.frame_times_s(r, r.frame_ids()), np.array([0, 0, 1.0]))
    assert abs(rate / math.radians(SPIN_DEG_PER_S) - 1) < 1e-6


def test_keypoints_at_the_true_poses_give_the_true_spin(sequence):
    """At the truth's own poses and depth the keypoints carry no spin correction: measured
    -0.12 % +- 0.12 % (2,664 matches in 6 pairs, RMS 0.30 px); held at 0.5 %."""
    truth, _ = sequence
    rows_rate, spin, fit = _spin_fit(Render(truth), Render(truth))
    print(f"truth: spin {spin:.3f} +- {math.degrees(fit.sigma['spin']):.3f} deg/day ({fit.matches} keypoints, "
          f"RMS {fit.rms_px:.3f} px)")
    assert fit.pairs == 6 and fit.matches > 500
    assert abs(spin / (SPIN_DEG_PER_S * 86400) - 1) < 0.005


def test_keypoints_recover_the_spin_from_a_start_3_percent_fast(sequence):
    """From the start's rows (3 % fast, phase and view off) and depth, one fit brings the spin
    to -0.4 % of the truth (measured: 1127.7 for 1132.0 deg/day); held at 1 %, a
    third of the start's error, and the sigma it reports covers the truth within 4 sigma."""
    truth, start = sequence
    rows_rate, spin, fit = _spin_fit(Render(truth), Render(start))
    true = SPIN_DEG_PER_S * 86400
    sigma = math.degrees(fit.sigma["spin"])
    print(f"start {rows_rate:.3f} -> {spin:.3f} +- {sigma:.3f} deg/day (truth {true:.3f})")
    assert abs(rows_rate / true - 1.03) < 1e-3
    assert abs(spin / true - 1) < 0.01
    assert abs(spin - true) < 4 * sigma + 0.002 * true


def test_refine_sequence_writes_the_rotation_model(sequence, tmp_path):
    """The command end to end at 1/4 size (one level, one round): trajectory.csv, report.csv with
    the contract's spin_deg_per_day and its sigma on every frame's row, summary.md; the spin
    moves from the start's 3 % towards the truth, and the silhouettes stay on the body."""
    truth, start = sequence
    out = tmp_path / "refine"
    images = sorted((truth / "images").glob("*.png"))
    rc = main(["refine", *map(str, images), str(start), "--sequence", "--levels", "4", "--rounds", "1",
               "--spp", "2", "--no-sun", "--out", str(out), "-q"])
    assert rc == 0
    rep = pd.read_csv(out / "report.csv")
    traj = pd.read_csv(out / "trajectory.csv", comment="#")
    assert len(rep) == 4 and len(traj) == 4 and list(traj.time) == ISO
    assert {"spin_deg_per_day", "spin_sigma_deg_per_day"} <= set(rep.columns)
    true = SPIN_DEG_PER_S * 86400
    print(rep[["frame", "iou_start", "iou", "ncc", "spin_deg_per_day", "spin_sigma_deg_per_day"]])
    assert abs(rep.spin_deg_per_day.iloc[0] / true - 1) < 0.02
    assert rep.iou.min() > 0.9
    assert "deg/day" in (out / "summary.md").read_text()


def test_refine_sequence_refuses_rows_without_times(body, tmp_path, capsys):
    """A folder without a time column: exit 2, naming frames.csv and `time`."""
    rc = main(["refine", str(body / "images" / "000000.png"), str(body / "images" / "000000.png"), str(body),
               "--sequence", "--frames", "0,0", "--out", str(tmp_path / "r"), "-q"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "sequence" in err or "time" in err
