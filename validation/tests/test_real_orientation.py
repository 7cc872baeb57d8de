"""The same view: `regolith import` on each shipped real product, `regolith render` of its
scenario fragment with the body's shape model, and the real frame (as `--image-out` lays it out)
against the render.

Orientation proof, for the chosen orientation and the three other flips of the real frame (rows,
columns, both): both images are blurred (Gaussian, sigma 1 px) and scaled by their maximum, the
translation between them found by an exhaustive NCC search (within 12 binned px), and over the overlap
the silhouette IoU (Otsu's threshold on each blurred image: body against sky, or for the NavCam
and TAGCAMS frames, which the body fills, lit surface against shadow) and the NCC of the blurred
images are measured. The chosen orientation must clear the floors, beat every other flip's NCC by a
margin and its IoU, with a shift of a pointing error's size. Frames are binned 4 x 4 (MSI and the
TAGCAMS cube, already reduced 10 x by ISIS, 2 x 2) to keep the renders small."""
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
    # name: (files, model, bin, IoU floor, NCC floor, NCC margin over every other flip, largest
    # shift in binned px). Floors, margins and shifts are about half (twice) the measured ones
    # (README, "Real images"): the comet fills the NavCam frame, so its mirror image is a fair
    # fit too (NCC 0.791 against 0.896); the Eros and Bennu flips are far off. The TAGCAMS cube
    # sees Bennu's boulder field from 0.47 km, which no shipped model resolves: the render
    # matches its slopes and shading (models/bennu.ply, NCC 0.75; Terrasaur's 12.57 m model
    # fits worse, 0.63, shifted 4 px), and every flip of it is far off.
    "navcam-67p": (["ROS_CAM1_20141024T113435F.FIT"], "67p.ply", 4, 0.65, 0.85, 0.05, 4.0),
    "msi-eros": (["m0126865998f4_2p_iof.lbl"], "eros.ply", 2, 0.85, 0.95, 0.4, 2.0),
    "mapcam-bennu": (["ocams20190314t190123s972_map_iofl2pan_77236.png", "M605862153F5.SUM"], "bennu.ply", 4, 0.93, 0.93, 0.3, 1.5),
    "tagcams-bennu": (["20200303T213031S138_ncm_L0-reduced.cub"], "bennu.ply", 2, 0.45, 0.65, 0.3, 1.5),
}


def run(*args):
    done = subprocess.run([str(regolith_bin()), *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, f"regolith {' '.join(map(str, args))}:\n{done.stderr}"
    return done


SIGMA = 1.0


def smooth(img):
    x = img.astype(np.float64)
    return cv2.GaussianBlur(x / max(x.max(), 1e-12), (0, 0), SIGMA)


def mask(img):
    x = cv2.normalize(smooth(img), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    _, m = cv2.threshold(x, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return m.astype(np.float64)


SEARCH = 12  # binned px: the translations searched, larger than any product's pointing error


def registered(real, render):
    """(IoU, NCC, (du, dv)) of the real frame against the render at the integer translation of
    the real frame, within +-SEARCH px, that maximises the NCC of the blurred images (OpenCV
    matchTemplate, TM_CCOEFF_NORMED: an exhaustive search, so a flip gets the same freedom as
    the chosen orientation and no false peak of a phase correlation can be picked), over the
    render's central window (the frame less SEARCH px on each side)."""
    a, b = smooth(real).astype(np.float32), smooth(render).astype(np.float32)
    s = SEARCH
    window = b[s:-s, s:-s]
    scores = cv2.matchTemplate(a, window, cv2.TM_CCOEFF_NORMED)
    _, ncc, _, (x, y) = cv2.minMaxLoc(scores)
    # The real frame's pixel (u + dx, v + dy) lies on the render's (u, v).
    dx, dy = x - s, y - s
    h, w = window.shape
    p = mask(real)[y:y + h, x:x + w] > 0.5
    q = mask(render)[s:-s, s:-s] > 0.5
    return (p & q).sum() / max((p | q).sum(), 1), float(ncc), (float(dx), float(dy))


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
    _files, _model, _bin, iou_floor, ncc_floor, margin, max_shift = PRODUCTS[name]
    real = cv2.imread(str(d / "real" / "000000.png"), cv2.IMREAD_UNCHANGED)
    render = cv2.imread(str(d / "render" / "images" / "000000.png"), cv2.IMREAD_UNCHANGED)
    # Pixel-comparable: same size; the render's K is the fragment's.
    assert real.shape == render.shape, (real.shape, render.shape)
    manifest = json.loads((d / "render" / "manifest.json").read_text())
    record = json.loads((d / "view.import.json").read_text())["frames"][0]["camera"]
    k = manifest["camera"]["K"]
    assert abs(k[0][0] - record["fx"]) < 1e-6 and abs(k[1][1] - record["fy"]) < 1e-6
    assert abs(k[0][2] - record["cx"]) < 1e-9 and abs(k[1][2] - record["cy"]) < 1e-9
    scores = {f: registered(np.ascontiguousarray(flip(real)), render) for f, flip in FLIPS.items()}
    iou, ncc, (dx, dy) = scores["chosen"]
    print(name, {f: (round(v[0], 3), round(v[1], 3), round(v[2][0], 1), round(v[2][1], 1)) for f, v in scores.items()})
    others = [v for f, v in scores.items() if f != "chosen"]
    assert iou > iou_floor and ncc > ncc_floor, scores
    assert all(ncc > o[1] + margin and iou > o[0] for o in others), scores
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
