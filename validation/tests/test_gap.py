"""`python3 -m validation gap REALDIR RENDERDIR` and `vbn DIR --images REALDIR` on "real"
frames made from a render of the same trajectory, where the answer is known:

- identity (a regression test: its truth is the code's own output on the render): the "real"
  frames are the render's own images, so every statistic is the render's and every ratio 1;
- a known perturbation: the "real" frames are the render's images at twice the size (each
  pixel repeated 2 x 2) with every odd frame shifted by 4 real px = 2 render px in u. Every
  match then ends 2 px off the flow truth (a frame pair has one shifted frame), so the inlier
  rate at 1 px falls to about nothing while the one at 3 px stays the render's: a scoring that
  did not bring the real matches into the render's pixels, or did not score them against the
  render's truth, fails it;
- bad input: a count mismatch, a missing folder, a folder that is not a render (exit 2).
"""
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest
from conftest import ROOT
from scenes import AU, rotated_camera, sun_at_phase

from validation.cli import main

SHIFT_RENDER_PX = 2


@pytest.fixture(scope="session")
def orbit(render_seq):
    """67P, comet family, 160 px: the camera 12 km out stepping 1.5 deg around the body."""
    rows = []
    for k in range(3):
        a = np.radians(-90 + 1.5 * k)
        cam = np.array([12 * np.cos(a), 12 * np.sin(a), 2.0])
        sun = sun_at_phase(cam, 40.0, 30.0, AU)
        q = rotated_camera(cam, [0, 0, 1], 0.0)
        rows.append({"frame": k, "et": 60.0 * k, "cam_x": cam[0], "cam_y": cam[1], "cam_z": cam[2],
                     "sun_x": sun[0], "sun_y": sun[1], "sun_z": sun[2],
                     "q_cam_w": q[0], "q_cam_x": q[1], "q_cam_y": q[2], "q_cam_z": q[3]})
    return render_seq("gap-orbit", rows, "--model", ROOT / "models" / "67p.ply", "--family", "comet",
                      "--width", "160", "--height", "160", "--spp", "4", "--set", "truth.landmarks=0")


def gap(real, render, out, *args):
    return main(["gap", str(real), str(render), "--out", str(out), "--quiet", *map(str, args)])


def table(out) -> pd.DataFrame:
    return pd.read_csv(out / "gap.csv").set_index(["method", "statistic"])


def test_identity_real_is_the_render_gives_ratio_one(orbit, tmp_path):
    """Regression: the "real" frames are the render's images; each statistic equals the
    render's exactly (same pixels in, same deterministic methods and scoring)."""
    out = tmp_path / "gap"
    assert gap(orbit / "images", orbit, out, "--method", "all") == 0
    t = table(out)
    assert list(pd.read_csv(out / "gap.csv").columns) == ["method", "statistic", "real", "render", "ratio"]
    assert set(t.index.get_level_values(0)) == {"orb", "sift", "akaze", "klt"}
    print(t)
    for key in ("matches_per_pair", "inlier_1px", "inlier_3px", "track_mean"):
        assert (t.xs(key, level=1)["render"] > 0).all(), key
    assert np.array_equal(t["real"].to_numpy(), t["render"].to_numpy(), equal_nan=True)
    finite = t["ratio"].dropna()
    assert len(finite) >= 16 and (finite == 1.0).all()
    for name in ("summary.md", "gap_tracks_orb.png", "gap_tracks_klt.png", "real/report.csv", "render/report.csv",
                 "real/tracks_sift.csv"):
        assert (out / name).is_file(), name


def shifted_double(src, dst, shift_real_px: int) -> None:
    """The render's images at twice the size (nearest: each pixel 2 x 2, so area averaging gives
    the original back exactly), odd frames shifted right by shift_real_px (black comes in)."""
    dst.mkdir()
    for i, p in enumerate(sorted(src.glob("*.png"))):
        im = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        big = cv2.resize(im, (2 * im.shape[1], 2 * im.shape[0]), interpolation=cv2.INTER_NEAREST)
        if i % 2:
            big = np.concatenate([np.zeros_like(big[:, :shift_real_px]), big[:, :-shift_real_px]], axis=1)
        cv2.imwrite(str(dst / p.name), big)


def test_a_known_shift_moves_the_inliers_by_the_predicted_amount(orbit, tmp_path):
    real = tmp_path / "real"
    shifted_double(orbit / "images", real, 2 * SHIFT_RENDER_PX)
    out = tmp_path / "gap"
    assert gap(real, orbit, out, "--method", "orb,klt", "--no-plots") == 0
    t = table(out)
    print(t)
    matches = pd.read_csv(out / "real" / "matches.csv")
    for m in ("orb", "klt"):
        g = t.loc[m]
        # the render: sub-pixel trackers (most matches within 1 px)
        assert g.loc["inlier_1px", "render"] > 0.6, m
        # every real match is 2 px off: almost none within 1 px, about the render's share within 3 px
        assert g.loc["inlier_1px", "real"] < 0.1, m
        assert 0.85 < g.loc["inlier_3px", "ratio"] < 1.1, m
        assert 0.8 < g.loc["matches_per_pair", "ratio"] < 1.2, m
        e = matches[(matches["method"] == m)]["err_px"].dropna()
        assert abs(float(np.median(e)) - SHIFT_RENDER_PX) < 0.3, (m, float(np.median(e)))


def test_vbn_images_scores_real_frames_against_the_render(orbit, tmp_path):
    """vbn DIR --images REALDIR: the render's own images as the real ones score as vbn does on
    DIR (a regression: the same tracks and the same errors)."""
    assert main(["vbn", str(orbit), "--images", str(orbit / "images"), "--method", "orb", "--quiet",
                 "--no-plots", "--out", str(tmp_path / "real")]) == 0
    real = pd.read_csv(tmp_path / "real" / "report.csv")
    assert "off_body" in real.columns
    assert main(["vbn", str(orbit), "--method", "orb", "--quiet", "--no-plots", "--out", str(tmp_path / "plain")]) == 0
    plain = pd.read_csv(tmp_path / "plain" / "report.csv")
    # the same pixels; --images drops the observations off the body, which a render hardly has
    assert (real["detections"] <= plain["detections"]).all()
    assert np.allclose(real["inlier_3px"], plain["inlier_3px"], atol=0.02, equal_nan=True)


def test_bad_input_exits_2(orbit, tmp_path, capsys):
    two = tmp_path / "two"
    two.mkdir()
    for p in sorted((orbit / "images").glob("*.png"))[:2]:
        shutil.copy(p, two / p.name)
    assert gap(two, orbit, tmp_path / "o1") == 2
    err = capsys.readouterr().err
    assert str(two) in err and str(orbit) in err and "2 frames" in err and "has 3" in err
    assert gap(tmp_path / "nothing", orbit, tmp_path / "o2") == 2
    assert "no such folder" in capsys.readouterr().err
    assert gap(orbit / "images", two, tmp_path / "o3") == 2
    assert "not a regolith render folder" in capsys.readouterr().err
    assert main(["vbn", str(orbit), "--images", str(two), "--quiet", "--out", str(tmp_path / "o4")]) == 2
    assert str(two) in capsys.readouterr().err
