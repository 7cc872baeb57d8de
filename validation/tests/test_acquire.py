"""acquire: lost-in-space pose from frames, times, a field and a shape model.

The synthetic case renders models/ryugu.ply with regolith from a known pose (two frames 448 s
apart, the body spinning at the `ryugu` preset's rate) and asks acquire for the pose from
nothing but the field and the times; the truth is built with the look-at and Sun helpers of
validation/geometry, not with acquire's own pose code. The real case runs it on the four
Hayabusa2 ONC-T frames of Ryugu (data/real/ryugu_onc/) and holds the silhouette IoU of the
regolith render of the fitted pose against the frame's own segmentation.
"""
import math
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from scenes import RYUGU_SPIN_DEG_PER_S, spun_view
from validation.cli import main
from validation.geometry import angle_between_deg, attitude_difference_deg, quat_to_matrix
from validation.realframes import acquire
from validation.realframes.quickview import best_roll, radial_profile

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "ryugu.ply"
ONC = sorted((ROOT / "data" / "real" / "ryugu_onc").glob("hyb2_onc_*_tvf_l2a.tif"))
ONC_TIMES = "2018-07-10T06:05:08Z,2018-07-10T06:12:36Z,2018-07-10T06:20:04Z,2018-07-10T06:27:32Z"
SPIN_DEG_PER_S = RYUGU_SPIN_DEG_PER_S


def test_roll_from_the_radial_profile_of_a_turned_ellipse():
    """An ellipse with a notch, drawn at 0 and at 37 deg (from +u towards +v): the profiles'
    circular correlation gives the turn (a sign error gives -37, a wrong bin scale another)."""
    def drawn(angle):
        m = np.zeros((200, 200), np.uint8)
        cv2.ellipse(m, (100, 100), (70, 35), angle, 0, 360, 1, -1)
        cv2.circle(m, (100 + int(70 * math.cos(math.radians(angle))), 100 + int(70 * math.sin(math.radians(angle)))),
                   20, 0, -1)
        return m > 0
    roll, rms = best_roll([radial_profile(drawn(37))[0]], [radial_profile(drawn(0))[0]])
    assert abs(roll - 37) < 1.5, roll
    assert rms < 0.03


def test_spin_rates_come_from_the_renderer():
    """acquire takes the spin from `regolith rotation` (one definition of the presets): Ryugu's
    W1 is 360 deg per 7.63262 h (Watanabe et al. 2019), and an unknown name is None."""
    ryugu = acquire.rotation_preset("ryugu")
    assert abs(ryugu["w1_deg_per_day"] - 360.0 * 24.0 / 7.63262) < 1e-9
    assert (ryugu["pole_ra_deg"], ryugu["pole_dec_deg"]) == (96.4, -66.4)
    assert acquire.rotation_preset("vesta") is None


def _rows(path):
    df = pd.read_csv(path, comment="#")
    return df


@pytest.fixture(scope="module")
def synthetic(render_seq, tmp_path_factory):
    truth = [dict(frame=i, **spun_view(-20.0, 40.0, 25.0, 30.0, 200.0, 19.0, t)) for i, t in enumerate([0.0, 448.0])]
    folder = render_seq("acq-syn", truth, "--model", MODEL, "--width", 256, "--height", 256, "--fov-deg", 6.27,
                        "--spp", 4, "--set", "photometry.preset=ryugu", "--set", "sensor.noise=false",
                        "--threads", 1)
    out = tmp_path_factory.mktemp("acq-syn-out") / "view.csv"
    frames = sorted((folder / "images").glob("*.png"))
    rc = main(["acquire", *map(str, frames), "--model", str(MODEL), "--fov-deg", "6.27", "--times", "0,448",
               "--work-px", "128", "--render-px", "128", "--directions", "800", "--candidates", "3", "--spp", "4",
               "--threads", "2", "-o", str(out), "-q"])
    assert rc == 0
    return truth, out


def test_synthetic_view_is_recovered(synthetic):
    """Camera direction, attitude (roll) and Sun direction from nothing but the field and the
    times. Measured (128 px search and renders, 800 directions): camera direction 2.99 deg,
    attitude 3.02 deg, Sun 3.18 deg, range 0.2 % in both frames; the tolerances are about twice
    that, and a mirror solution (the opposite side) or a wrong roll sign is tens of degrees off."""
    truth, out = synthetic
    got = _rows(out)
    for i, t in enumerate(truth):
        g = got.iloc[i]
        cam_t = np.array([t["cam_x"], t["cam_y"], t["cam_z"]])
        cam_g = np.array([g.cam_x, g.cam_y, g.cam_z])
        att_t = quat_to_matrix(t["q_cam_w"], t["q_cam_x"], t["q_cam_y"], t["q_cam_z"])
        att_g = quat_to_matrix(g.q_cam_w, g.q_cam_x, g.q_cam_y, g.q_cam_z)
        sun_t = np.array([t["sun_x"], t["sun_y"], t["sun_z"]])
        sun_g = np.array([g.sun_x, g.sun_y, g.sun_z])
        dir_err = angle_between_deg(cam_t, cam_g)
        att_err = attitude_difference_deg(att_t, att_g)
        sun_err = angle_between_deg(sun_t, sun_g)
        range_err = abs(np.linalg.norm(cam_g) / np.linalg.norm(cam_t) - 1)
        print(f"frame {i}: direction {dir_err:.2f} deg, attitude {att_err:.2f} deg, Sun {sun_err:.2f} deg, "
              f"range {100 * range_err:.2f} %")
        assert dir_err < 6.0
        assert att_err < 6.0
        assert sun_err < 8.0
        assert range_err < 0.03


def test_report_lists_distinct_solutions(synthetic):
    _, out = synthetic
    rep = pd.read_csv(out.with_suffix(".report.csv"))
    assert rep["rank"].iloc[0] == 0 and (rep["score"].diff().dropna() >= 0).all()
    assert (rep["attitude_from_best_deg"].iloc[1:] > acquire.DISTINCT_DEG).all()
    assert out.with_suffix(".toml").read_text().count("[camera]") == 1


@pytest.mark.parametrize("args, message", [
    (["missing.png", "--times", "0"], "missing.png"),
    ([str(ONC[0]), str(ONC[1]), "--times", "0"], "--times gives 1 time(s) for 2 frame(s)"),
    ([str(ONC[0]), "--times", "0", "--fov-deg", "0"], "--fov-deg"),
    ([str(ONC[0]), "--times", "yesterday"], "--times"),
])
def test_bad_input_exits_2(args, message, tmp_path, capsys):
    if "--fov-deg" not in args:
        args = args + ["--fov-deg", "6.27"]
    rc = main(["acquire", *args, "--model", str(MODEL), "-o", str(tmp_path / "x.csv")])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_onc_t_frames_of_ryugu(tmp_path):
    """The four ONC-T frames, acquired on a 128 px grid, rendered at 256 px: the silhouette IoU
    of each frame's render against the frame's own segmentation (the rule on both), and the
    geometry against what is known independently of the frames. Ryugu's obliquity is 171.64 deg
    (Watanabe et al. 2019), so the Sun never stands more than 8.4 deg from its equator; the
    spacecraft at the home position sits near the Earth's direction, within the obliquity and
    Ryugu's few degrees of geocentric latitude (12 deg) of it. Before the frames' stray-light glow
    was told from the body (segment.py) acquire put the Sun at latitude -25.8 deg (IoU 0.94-0.95);
    now (defaults: 2000 directions, 4 candidates) the Sun at -5.5 deg, the camera at -3.3 deg, IoU
    0.961-0.967; this test's reduced search: the Sun at -9.0 deg, IoU 0.954-0.971."""
    out = tmp_path / "ryugu.csv"
    rc = main(["acquire", *map(str, ONC), "--model", str(MODEL), "--fov-deg", "6.27", "--times", ONC_TIMES,
               "--directions", "600", "--candidates", "2", "--threads", "2", "-o", str(out), "-q"])
    assert rc == 0
    frames = pd.read_csv(out.with_suffix(".frames.csv"))
    final = frames[frames.stage == "corrected"]
    print(final.to_string())
    assert len(final) == 4
    assert (final.iou > 0.95).all(), final.iou.tolist()
    rows = _rows(out)
    assert len(rows) == 4 and rows.time.iloc[0].startswith("2018-07-10T06:05:08")
    cam = rows[["cam_x", "cam_y", "cam_z"]].to_numpy()
    sun = rows[["sun_x", "sun_y", "sun_z"]].to_numpy()
    rng = np.linalg.norm(cam, axis=1)
    assert (abs(rng - 20.0) < 1.5).all(), rng  # "from about 20 km"
    sun_lat = np.degrees(np.arcsin(sun[:, 2] / np.linalg.norm(sun, axis=1)))
    cam_lat = np.degrees(np.arcsin(cam[:, 2] / rng))
    # The bound plus the spread of this test's reduced search (600 directions, 2 candidates: -9.0
    # deg; the defaults: -5.5 deg); the glow taken for body put it at -25.8.
    assert (abs(sun_lat) < 8.4 + 3.0).all(), sun_lat
    assert (abs(cam_lat) < 12.0).all(), cam_lat


def test_a_bad_model_exits_2_naming_it(tmp_path, capsys):
    """The model is read by regolith (`regolith body`): its refusal comes back as exit 2."""
    bad = tmp_path / "broken.ply"
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 3\n")
    for model in (bad, tmp_path / "none.ply"):
        rc = main(["acquire", str(ONC[0]), "--times", "0", "--fov-deg", "6.27", "--model", str(model),
                   "-o", str(tmp_path / "x.csv")])
        assert rc == 2
        assert model.name in capsys.readouterr().err
