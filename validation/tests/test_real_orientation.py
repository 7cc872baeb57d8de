"""The same view: `regolith import` on each shipped real product, `regolith render` of its
scenario fragment with the body's shape model, and the real frame (as `--image-out` lays it out)
against the render.

Orientation proof: the real frame's silhouette (body against sky; for the NavCam frame, which the
comet fills, the lit surface against shadow) is thresholded by Otsu's rule on a Gaussian-blurred
copy (sigma 2 px), the render's the same way; after translation-only registration (OpenCV phase
correlation of the two masks, Hanning window) the IoU of the chosen orientation must be far above
that of the three other flips (rows, columns, both), and the shift a pointing error's size.
Frames are binned 4 x 4 (MSI 2 x 2) to keep the renders small."""
import csv
import json
import os
import subprocess

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")  # before cv2 is imported
import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from conftest import ROOT, regolith_bin

DATA = ROOT / "data" / "real"
MODELS = ROOT / "models"

PRODUCTS = {
    # name: (files, model, bin, IoU floor of the chosen orientation, largest shift px, binned)
    "navcam-67p": (["ROS_CAM1_20141024T113435F.FIT"], "67p.ply", 4, 0.30, 20.0),
    "msi-eros": (["m0126865998f4_2p_iof.lbl"], "eros.ply", 2, 0.80, 5.0),
    "mapcam-bennu": (["ocams20190314t190123s972_map_iofl2pan_77236.png", "M605862153F5.SUM"], "bennu.ply", 4, 0.90, 5.0),
}


def run(*args):
    done = subprocess.run([str(regolith_bin()), *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, f"regolith {' '.join(map(str, args))}:\n{done.stderr}"
    return done


def mask(img):
    x = cv2.GaussianBlur(img.astype(np.float64), (0, 0), 2)
    x = cv2.normalize(x, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    _, m = cv2.threshold(x, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return m.astype(np.float64)


def registered_iou(real_mask, render_mask):
    """IoU after the translation that phase correlation finds, over the overlap; and the shift."""
    win = cv2.createHanningWindow(real_mask.shape[::-1], cv2.CV_64F)
    (dx, dy), _ = cv2.phaseCorrelate(render_mask, real_mask, win)
    m = np.float64([[1, 0, -dx], [0, 1, -dy]])
    moved = cv2.warpAffine(real_mask, m, real_mask.shape[::-1], flags=cv2.INTER_NEAREST, borderValue=-1)
    valid = moved >= 0
    a, b = (moved > 0.5) & valid, (render_mask > 0.5) & valid
    return (a & b).sum() / max((a | b).sum(), 1), (dx, dy)


FLIPS = {"chosen": lambda a: a, "rows": lambda a: a[::-1], "columns": lambda a: a[:, ::-1],
         "both": lambda a: a[::-1, ::-1]}


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    out = {}
    for name, (files, model, binning, *_rest) in PRODUCTS.items():
        d = tmp_path_factory.mktemp(name)
        csv_path = d / "view.csv"
        run("import", *[DATA / f for f in files], "-o", csv_path, "--image-out", d / "real", "--bin", binning, "-q")
        run("render", csv_path.with_suffix(".toml"), "--model", MODELS / model, "--out", d / "render",
            "--spp", 4, "--set", "sensor.model=ideal", "--quiet")
        out[name] = d
    return out


@pytest.mark.parametrize("name", list(PRODUCTS))
def test_orientation_of_the_real_frame_against_a_render(views, name):
    d = views[name]
    _files, _model, _bin, floor, max_shift = PRODUCTS[name]
    real = cv2.imread(str(d / "real" / "000000.png"), cv2.IMREAD_UNCHANGED)
    render = cv2.imread(str(d / "render" / "images" / "000000.png"), cv2.IMREAD_UNCHANGED)
    # Pixel-comparable: same size; the render's K is the fragment's.
    assert real.shape == render.shape, (real.shape, render.shape)
    manifest = json.loads((d / "render" / "manifest.json").read_text())
    record = json.loads((d / "view.import.json").read_text())["frames"][0]["camera"]
    k = manifest["camera"]["K"]
    assert abs(k[0][0] - record["fx"]) < 1e-6 and abs(k[1][1] - record["fy"]) < 1e-6
    assert abs(k[0][2] - record["cx"]) < 1e-9 and abs(k[1][2] - record["cy"]) < 1e-9
    rm = mask(render)
    scores = {f: registered_iou(mask(flip(real)), rm) for f, flip in FLIPS.items()}
    iou, (dx, dy) = scores["chosen"]
    others = max(v[0] for f, v in scores.items() if f != "chosen")
    print(name, {f: (round(v[0], 3), round(v[1][0], 1), round(v[1][1], 1)) for f, v in scores.items()})
    assert iou > floor, scores
    assert iou > 2.0 * others, scores
    assert abs(dx) < max_shift and abs(dy) < max_shift, scores


def test_real_frames_table(views):
    d = views["msi-eros"]
    rows = list(csv.DictReader(open(d / "real" / "real.csv")))
    assert rows[0]["unit"] == "I/F" and rows[0]["png"] == "000000.png"
    # The PNG is linear in the EXR's values: value = offset + scale * DN16.
    os_ = float(rows[0]["png_offset"]), float(rows[0]["png_scale"])
    exr = cv2.imread(str(d / "real" / "000000.exr"), cv2.IMREAD_UNCHANGED)
    png = cv2.imread(str(d / "real" / "000000.png"), cv2.IMREAD_UNCHANGED).astype(np.float64)
    assert exr is not None
    assert np.nanmax(np.abs(os_[0] + os_[1] * png - exr)) <= os_[1]
