"""`python3 -m validation calibrate` on a frame whose answer is known: a regolith render of the
potato with a relief amplitude the starting scenario does not have.

A regression, not a validation: the "real" frame comes from the renderer under test, so this
shows that the search finds a parameter back from the texture statistics it fits and that the
cross-validated half improves too, not that the statistics make a render realistic (that is
measured on the real frames: docs/real-images.md, "Calibrate").
"""
import cv2
import numpy as np
import pandas as pd

from scenes import POTATO_CAM, look_at_cam_from_w, row_of, sun_at_phase
from validation.cli import main
from validation.render_folder import Render

VIEW = ["--width", 128, "--height", 128, "--fov-deg", 30, "--family", "none", "--spp", 8,
        "--set", "sensor.bit_depth=16", "--set", "sensor.noise=false"]


def test_calibrate_finds_a_known_relief_amplitude_back(render_seq, tmp_path):
    rows = [row_of(POTATO_CAM, look_at_cam_from_w(POTATO_CAM), sun_at_phase(POTATO_CAM, 60, 30))]
    truth = render_seq("cal-truth", rows, *VIEW, "--set", "body.roughness.amplitude=0.012")
    start = render_seq("cal-start", rows, *VIEW, "--set", "body.roughness.amplitude=0.002")
    real = tmp_path / "real.tif"
    cv2.imwrite(str(real), Render(truth).i_over_f(0).astype(np.float32))
    out = tmp_path / "cal"
    assert main(["calibrate", str(real), str(start), "--param", "body.roughness.amplitude=0.001:0.05:log",
                 "--sweeps", "1", "--max-renders", "14", "--out", str(out), "-q"]) == 0
    params = pd.read_csv(out / "params.csv").iloc[0]
    report = pd.read_csv(out / "report.csv")
    print(params.to_dict())
    print(report.to_string())
    # Found within 25 % (measured 0.0112: 7 % low, the search's resolution after one sweep).
    assert 0.012 / 1.25 < params.fitted < 0.012 * 1.25, params.fitted
    # Fitted on the body's left half, scored on its right half: the PSD slope, the keypoint
    # density and the shadow fraction move towards the truth's there too.
    score = report[report["part"] == "score"].set_index("statistic")
    for stat in ("psd_slope", "keypoint_density", "shadow_fraction"):
        r = score.loc[stat]
        assert abs(r.after - r.real) < abs(r.before - r.real), (stat, r.to_dict())
    text = (out / "scenario.toml").read_text()
    assert "amplitude = " in text and (out / "trajectory.csv").is_file()
    # The scenario it writes renders (a complete scenario, with its trajectory beside it).
    from conftest import regolith_bin
    import subprocess
    done = subprocess.run([str(regolith_bin()), "render", str(out / "scenario.toml"), "--out", str(tmp_path / "again"),
                           "--quiet"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_calibrate_refuses_bad_parameters(body, tmp_path):
    png = str(body / "images" / "000000.png")
    for bad in ("body.roughness.amplitude=0.1:0.01", "no.such.key=0:1", "body.roughness.amplitude=0:1:log",
                "body.roughness.amplitude"):
        assert main(["calibrate", png, str(body), "--param", bad, "--out", str(tmp_path / "c"), "-q"]) == 2, bad
    assert not (tmp_path / "c" / "report.csv").exists()


def test_every_candidate_is_measured_on_the_same_real_pixels(render_seq, tmp_path):
    """The real side of the statistics does not move with the candidate (calibrate.RealPixels):
    two candidates far apart in relief give the same real PSD slope, keypoint density and
    shadow fraction on every part, and different render ones."""
    import tempfile
    from pathlib import Path
    from validation.realframes import calibrate, reader
    rows = [row_of(POTATO_CAM, look_at_cam_from_w(POTATO_CAM), sun_at_phase(POTATO_CAM, 60, 30))]
    truth = render_seq("cal-truth", rows, *VIEW, "--set", "body.roughness.amplitude=0.012")
    start = render_seq("cal-start", rows, *VIEW, "--set", "body.roughness.amplitude=0.002")
    real = tmp_path / "real.tif"
    cv2.imwrite(str(real), Render(truth).i_over_f(0).astype(np.float32))
    cal = calibrate.Calibration(Render(start), [(reader.read(real), 0)], [], Path(tempfile.mkdtemp()))
    a = cal.evaluate({"body.roughness.amplitude": 0.001})
    b = cal.evaluate({"body.roughness.amplitude": 0.04})
    for part in ("all", "left", "right"):
        for stat in ("psd_slope_real", "keypoint_density_real", "shadow_fraction_real", "body_px"):
            assert a[(0, part)][stat] == b[(0, part)][stat], (part, stat)
        assert a[(0, part)]["psd_slope_render"] != b[(0, part)]["psd_slope_render"]
    assert a[(0, "left")]["body_px"] + a[(0, "right")]["body_px"] == a[(0, "all")]["body_px"]
