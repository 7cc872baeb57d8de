"""Floors on the real frames: `regolith import` of each shipped product, `regolith render` of its
view from the body's shape model, plain, with the PoliMi family and with the body preset, and
`compare` of the real frame against each render (registered, translation). The IoU, NCC, SSIM
and shadow IoU measured here (docs/real-*.md) are held as floors a little under them: a
regression in the importers, the camera presets, the photometry, the families or the comparison
fails. For Bennu, Terrasaur's own render of the same view is held to its measured agreement with
regolith's render.

Small renders to stay cheap: binned 4 x 4 (256 x 256) for NavCam and MapCam, MSI at 268 x 122
(binned 2 x 2), 16 spp."""
import pytest

from conftest import ROOT
from validation.realframes import reader
from validation.realframes.compare import CompareOptions, compare_frame, compare_images
from validation.render_folder import Render

REAL = ROOT / "data" / "real"
MODELS = ROOT / "models"

# name: (files, model, bin, sensor setting, {family: floors}). Measured (16 spp, this test):
# NavCam plain IoU 0.878, NCC 0.846, SSIM 0.657, shadow IoU 0.907; comet 0.879, 0.841, 0.654, 0.906
# (0.654, 0.676, 0.598, 0.845 before the families stayed under the model's resolution); 67p 0.888,
# 0.844, 0.660, 0.898;
# MapCam plain 0.988, 0.654, 0.288, 0.438; rocky 0.989, 0.659, 0.281, 0.244; bennu 0.989, 0.663,
# 0.286, 0.379;
# MSI plain 0.728, 0.974, 0.645, 0.870; rocky 0.745, 0.947, 0.434, 0.631; eros 0.713, 0.964, 0.582, 0.869.
PRODUCTS = {
    "navcam-67p": (["ROS_CAM1_20141024T113435F.FIT"], "67p.ply", 4, "sensor.noise=false",
                   {"none": {"iou": 0.85, "ncc": 0.82, "ssim": 0.63, "shadow_iou": 0.88},
                    "comet": {"iou": 0.85, "ncc": 0.81, "ssim": 0.62, "shadow_iou": 0.88},
                    "67p": {"iou": 0.86, "ncc": 0.81, "ssim": 0.63, "shadow_iou": 0.87}}),
    "mapcam-bennu": (["ocams20190314t190123s972_map_iofl2pan_77236.png", "M605862153F5.SUM"], "bennu.ply", 4,
                     "sensor.model=ideal",
                     {"none": {"iou": 0.97, "ncc": 0.62, "ssim": 0.26, "shadow_iou": 0.40},
                      "rocky": {"iou": 0.97, "ncc": 0.63, "ssim": 0.25, "shadow_iou": 0.21},
                      "bennu": {"iou": 0.97, "ncc": 0.63, "ssim": 0.26, "shadow_iou": 0.35}}),
    "msi-eros": (["m0126865998f4_2p_iof.lbl"], "eros.ply", 2, "sensor.model=ideal",
                 {"none": {"iou": 0.70, "ncc": 0.95, "ssim": 0.62, "shadow_iou": 0.84},
                  "rocky": {"iou": 0.71, "ncc": 0.92, "ssim": 0.40, "shadow_iou": 0.60},
                  "eros": {"iou": 0.68, "ncc": 0.94, "ssim": 0.55, "shadow_iou": 0.84}}),
}
# Terrasaur's render (12.57 m model) against regolith's plain render and against the real frame.
# Measured: IoU 0.982, NCC 0.617 against the render; 0.974, 0.523 against the real frame.
PEER = REAL / "M605862153F5_12570.png"
PEER_FLOORS = {"render": {"iou": 0.96, "ncc": 0.59}, "real": {"iou": 0.95, "ncc": 0.49}}


@pytest.fixture(scope="module")
def views(tmp_path_factory, regolith):
    out = {}
    for name, (files, model, binning, sensor, families) in PRODUCTS.items():
        base = tmp_path_factory.mktemp(name)
        for f in files:
            if not (REAL / f).is_file():
                pytest.fail(f"{REAL / f} missing: the real frames ship in data/real/")
        regolith("import", *[REAL / f for f in files], "-o", base / "view.csv", "--image-out", base / "real",
                 "--bin", binning, "-q")
        for family in families:
            regolith("render", base / "view.toml", "--model", MODELS / model, "--family", family,
                     "--out", base / family, "--spp", 16, "--set", sensor, "--quiet")
        out[name] = base
    return out


CASES = [(name, fam) for name, p in PRODUCTS.items() for fam in p[4]]


@pytest.mark.parametrize("name,family", CASES, ids=[f"{n}-{f}" for n, f in CASES])
def test_the_real_frame_agrees_with_its_render_at_least_as_well_as_measured(views, name, family):
    base = views[name]
    real = reader.read(base / "real" / "000000.exr")
    row = compare_frame(real, Render(base / family), 0, CompareOptions(figures=False)).row
    print(name, family, {k: round(row[k], 4) for k in ("shift_u_px", "shift_v_px", "iou", "ncc", "ssim",
                                                        "shadow_iou", "gain")})
    for k, floor in PRODUCTS[name][4][family].items():
        assert row[k] >= floor, (name, family, k, row[k], floor)


def test_terrasaur_render_agrees_with_regolith_and_the_real_frame_as_measured(views):
    base = views["mapcam-bennu"]
    render = Render(base / "none")
    real = reader.read(base / "real" / "000000.exr").image
    peer = reader.read(PEER).image
    peer = reader.resample_to(peer, render.width, render.height)
    c = (render.K[0, 2], render.K[1, 2])
    scores = {"render": compare_images(peer, render.i_over_f(0), c, CompareOptions()),
              "real": compare_images(real, peer, c, CompareOptions())}
    print({k: {m: round(v[m], 4) for m in ("shift_u_px", "shift_v_px", "iou", "ncc", "ssim", "shadow_iou_rule")}
           for k, v in scores.items()})
    for k, floors in PEER_FLOORS.items():
        for m, floor in floors.items():
            assert scores[k][m] >= floor, (k, m, scores[k][m], floor)
