"""compare and refine on synthetic pairs with a known answer, the real-frame reader, bad input.

The synthetic "real" frames are regolith renders moved by a known warp through exact B-spline
resampling (scipy), scaled by a known gain, offset and noise: the registration must give the
warp back (exact data to 1e-5 px; with noise within twice the Cramér-Rao bound), the fit the
gain, and the scores their ideal values.
"""
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from scenes import POTATO_CAM as CAM, row_of, sun_at_phase, synthetic
from validation.geometry import look_at_cam_from_w
from validation.realframes import reader, register as reg_mod, segment
from validation.render_folder import Render

ROOT = Path(__file__).resolve().parents[2]
def shift_cramer_rao_px(render: np.ndarray, gain: float, noise: float) -> np.ndarray:
    """The Cramér-Rao bound (1-sigma, px) of (shift u, shift v) from a frame gain x render +
    offset + white noise, with gain and offset unknown too: the best any registration can do."""
    gv, gu = np.gradient(render)
    jac = np.stack([gain * gu.ravel(), gain * gv.ravel(), render.ravel(), np.ones(render.size)], axis=1)
    return np.sqrt(np.diag(np.linalg.inv(jac.T @ jac / noise ** 2)))[:2]


def test_translation_and_gain_are_recovered(body):
    r = Render(body)
    c = (r.K[0, 2], r.K[1, 2])
    bound = shift_cramer_rao_px(r.i_over_f(0), 1.7, 0.002)
    for du, dv in [(3.3, -2.15), (0.27, 0.61), (-17.8, 9.4)]:
        # Exact data: the shift comes back to 1e-5 px (measured 5e-6 px at most).
        reg = reg_mod.register(synthetic(r, [[1, 0, du], [0, 1, dv]]), r.i_over_f(0), c)
        assert reg.converged
        assert abs(reg.shift_u_px - du) < 1e-5 and abs(reg.shift_v_px - dv) < 1e-5, (du, dv, reg)
        # Noise of 0.002 I/F (a tenth of the body's brightest pixel): over 16 noise draws the
        # error's RMS stays within twice the Cramér-Rao bound (0.015, 0.011 px; measured 1.1 to
        # 1.5 times it) and its mean within 3 sigma of zero: efficient and unbiased.
        err = []
        for seed in range(16):
            reg = reg_mod.register(synthetic(r, [[1, 0, du], [0, 1, dv]], noise=0.002, seed=seed),
                                   r.i_over_f(0), c)
            assert reg.converged
            err.append((reg.shift_u_px - du, reg.shift_v_px - dv))
        err = np.array(err)
        rms = np.sqrt(np.mean(err ** 2, axis=0))
        assert np.all(rms < 2 * bound), (du, dv, rms, bound)
        assert np.all(np.abs(err.mean(axis=0)) < 3 * bound / np.sqrt(len(err))), (du, dv, err.mean(axis=0))


def test_rotation_and_scale_are_recovered(body):
    r = Render(body)
    c = np.array([r.K[0, 2], r.K[1, 2]])
    a = cv2.getRotationMatrix2D(tuple(c), -2.0, 1.02)  # 2 deg from +u towards +v, 2 % larger
    a[:, 2] += [1.3, -0.7]
    real = synthetic(r, a)
    reg = reg_mod.register(real, r.i_over_f(0), c, "similarity")
    # Measured: 0.0009 deg, 2e-5 and 0.0008 px; held at about twice.
    assert abs(reg.rotation_deg - 2.0) < 0.002, reg
    assert abs(reg.scale - 1.02) < 5e-5, reg
    true_shift = a[:, :2] @ c + a[:, 2] - c
    assert abs(reg.shift_u_px - true_shift[0]) < 0.002 and abs(reg.shift_v_px - true_shift[1]) < 0.002


def test_compare_cli_writes_the_report_and_figures(body, tmp_path):
    r = Render(body)
    real = synthetic(r, [[1, 0, 2.4], [0, 1, -1.1]], gain=1.3, offset=0.0)
    path = tmp_path / "real.tif"
    cv2.imwrite(str(path), real.astype(np.float32))
    out = tmp_path / "cmp"
    done = subprocess.run([sys.executable, "-m", "validation", "compare", str(path), str(body), "--real-unit", "I/F",
                           "--out", str(out), "-q"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    last = done.stdout.strip().splitlines()[-1]
    assert "iou" in last and "ncc" in last, last
    rep = pd.read_csv(out / "report.csv")
    for col in ("shift_u_px", "shift_v_px", "iou", "ncc", "ssim", "shadow_iou", "gain"):
        assert col in rep.columns
    row = rep.iloc[0]
    assert abs(row.shift_u_px - 2.4) < 0.05 and abs(row.shift_v_px + 1.1) < 0.05
    assert abs(row.gain - 1.3) < 0.01
    assert row.iou > 0.99 and row.ncc > 0.999 and row.ssim > 0.99
    # The real frame is the render: its dark pixels are the render's, so the shadow IoU is the
    # rule's own (on this body at phase 50: 0.8 and up), and the rule on both agrees exactly.
    assert row.shadow_iou_rule > 0.99 and row.shadow_iou > 0.75
    assert row.limb_points > 20 and abs(row.limb_bias_px) < 0.3
    for name in ("panels_000000.png", "overlay_000000.png", "texture_000000.png", "summary.md"):
        assert (out / name).is_file(), name
    from PIL import Image
    assert Image.open(out / "blink_000000.gif").n_frames == 2
    assert "shadow_iou" in (out / "summary.md").read_text()


def test_a_wrong_sun_lowers_the_shadow_agreement(render_seq, body):
    """The shadow IoU sees the Sun direction: the same body lit from 25 deg elsewhere."""
    from validation.realframes.compare import CompareOptions, compare_frame
    other = render_seq("cmp-sun", [row_of(CAM, look_at_cam_from_w(CAM), sun_at_phase(CAM, 50, 55))],
                       "--width", 128, "--height", 128, "--fov-deg", 30, "--family", "none", "--spp", 16,
                      "--set", "sensor.bit_depth=16")
    r, o = Render(body), Render(other)
    real = reader.RealFrame(Path("real"), r.i_over_f(0), "I/F", "as-stored")
    same = compare_frame(real, r, 0, CompareOptions()).row
    wrong = compare_frame(real, o, 0, CompareOptions(register=False)).row
    assert same["shadow_iou"] > wrong["shadow_iou"] + 0.1, (same["shadow_iou"], wrong["shadow_iou"])
    assert same["ncc"] > wrong["ncc"]


def test_segmentation_of_a_disk_on_sky():
    yy, xx = np.mgrid[0:100, 0:100]
    img = np.where((xx - 50) ** 2 + (yy - 50) ** 2 < 30 ** 2, 1.0, 0.0) + 0.01
    img[:, :40] = np.where(img[:, :40] > 0.5, 0.04, img[:, :40])  # the left part dark: shadow
    img += np.random.default_rng(0).normal(0, 0.001, img.shape)
    seg = segment.segment(img)
    disk = (xx - 50) ** 2 + (yy - 50) ** 2 < 30 ** 2
    assert seg.has_sky and abs(seg.level - 0.01) < 0.005 and 0.0005 < seg.noise < 0.002
    # The dark part of the disk touches no border: it stays in the silhouette, as shadow.
    assert segment.iou(seg.silhouette, disk) > 0.98
    assert segment.iou(seg.shadow, disk & (xx < 40)) > 0.95


def _glowing_disk(halo_share: float):
    """A lit disk (radius 80 px, 250 DN on a 1 DN sky) seen through a PSF whose halo carries
    `halo_share` of the light in an exponential wing (scale 15 px) around a 0.7 px Gaussian core,
    quantised to 8 bits: ONC-T's L2a frames of Ryugu in miniature (their glow 2-2.4 % of the range
    3-6 px outside the limb)."""
    yy, xx = np.mgrid[0:320, 0:320]
    disk = (xx - 160.0) ** 2 + (yy - 160.0) ** 2 < 80.0 ** 2
    core = cv2.GaussianBlur(disk * 249.0, (0, 0), 0.7)
    r = np.hypot(*np.mgrid[-60:61, -60:61])
    wing = np.exp(-r / 15.0)
    halo = cv2.filter2D(disk * 249.0, -1, (wing / wing.sum()).astype(np.float64), borderType=cv2.BORDER_CONSTANT)
    return np.round(1.0 + (1 - halo_share) * core + halo_share * halo), disk


def test_a_stray_light_glow_beyond_the_limb_is_not_silhouette():
    img, disk = _glowing_disk(0.07)
    sharp, _ = _glowing_disk(0.0)
    seg, seg0 = segment.segment(img), segment.segment(sharp)
    b, span = seg.level, float(np.percentile(img, 99)) - seg.level
    glow = segment.limb_glow(img, np.ones(img.shape, bool), b, span)
    # The glow 3-6 px out is 2-3 % of the range, as on ONC-T's frames.
    assert 0.02 < glow / span < 0.03, glow / span
    # The same rule on the same disk without the glow: the threshold stays at 1 % of the range
    # (no glow, no change), and the silhouette is the disk out to its core-blurred edge pixel.
    assert seg0.sky_threshold == seg0.level + max(5 * seg0.noise, 0.01 * (float(np.percentile(sharp, 99)) - seg0.level))
    assert segment.iou(seg0.silhouette, disk) > 0.96
    # Without the glow step the rule follows the glow: the silhouette several px too wide.
    old = segment._drop_specks(~segment._sky(img, np.ones(img.shape, bool), b + 0.01 * span))
    assert segment.iou(old, seg0.silhouette) < 0.8, segment.iou(old, seg0.silhouette)
    # With it the glowing disk's silhouette is the sharp disk's (a 1 px band would be 0.975).
    assert segment.iou(seg.silhouette, seg0.silhouette) > 0.99, segment.iou(seg.silhouette, seg0.silhouette)
    # Binned by 4 the glow is spread into the limb's pixels and the rule sees only part of it; the
    # frame with its glow set to the sky's level first (glow_free) bins to the sharp disk's.
    from validation.realframes.trial import binned
    sharp4 = segment.segment(binned(sharp, 4)).silhouette
    plain4 = segment.segment(binned(img, 4)).silhouette
    free4 = segment.segment(binned(segment.glow_free(img), 4)).silhouette
    assert segment.iou(plain4, sharp4) < 0.95, segment.iou(plain4, sharp4)  # measured 0.927
    assert segment.iou(free4, sharp4) > 0.99, segment.iou(free4, sharp4)  # measured 1.000
    assert segment.glow_free(sharp) is sharp


MISSION_PRODUCTS = ["ROS_CAM1_20141024T113435F.FIT", "N20140320T204855543ID20F22.IMG", "m0126865998f4_2p_iof.lbl",
                    "m0126865998f4_2p_iof.fit"]


@pytest.mark.parametrize("command", ["compare", "refine"])
def test_mission_products_are_refused_with_the_import_command(body, command):
    """FITS and PDS3 have one reader, `regolith import`: given to compare or refine they exit 2
    naming the file and the command that reads them."""
    for name in MISSION_PRODUCTS:
        product = ROOT / "data" / "real" / name
        assert product.is_file(), product
        done = subprocess.run([sys.executable, "-m", "validation", command, str(product), str(body), "-q"],
                              capture_output=True, text=True, cwd=ROOT)
        assert done.returncode == 2, (name, done.stderr)
        assert name in done.stderr and "regolith import" in done.stderr and "--image-out" in done.stderr, done.stderr
        assert "NNNNNN.exr" in done.stderr or "000000.exr" in done.stderr, done.stderr
    assert not (Path(body) / "refine" / "report.csv").exists()


def test_the_importers_frames_are_read_with_their_unit_and_values(regolith, tmp_path):
    """DIR/NNNNNN.exr as written (the product's values), the 16-bit PNG through real.csv's
    mapping to the same values, the unit from real.csv; a folder means its real.csv rows."""
    real = ROOT / "data" / "real"
    regolith("import", real / "m0126865998f4_2p_iof.lbl", "-o", tmp_path / "eros.csv", "--image-out",
             tmp_path / "real", "--bin", 2, "-q")
    exr = reader.read(tmp_path / "real" / "000000.exr")
    png = reader.read(tmp_path / "real" / "000000.png")
    assert exr.unit == "I/F" and png.unit == "I/F" and exr.orientation == "as-stored"
    step = float(next(iter(pd.read_csv(tmp_path / "real" / "real.csv")["png_scale"])))
    assert exr.image.shape == png.image.shape and np.nanmax(np.abs(exr.image - png.image)) <= step
    assert reader.real_paths([str(tmp_path / "real")]) == [tmp_path / "real" / "000000.exr"]
    flipped = reader.read(tmp_path / "real" / "000000.exr", "flip-rows")
    assert np.array_equal(flipped.image, exr.image[::-1], equal_nan=True)


def test_bad_real_frames_exit_2_naming_the_file(body, tmp_path):
    for args, needle in [(["nope.fits"], "nope.fits"), ([str(tmp_path / "x.xyz")], "x.xyz"),
                         (["nope.png"], "nope.png")]:
        (tmp_path / "x.xyz").write_text("?")
        done = subprocess.run([sys.executable, "-m", "validation", "compare", *args, str(body), "-q"],
                              capture_output=True, text=True, cwd=ROOT)
        assert done.returncode == 2 and needle in done.stderr, done.stderr
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG not really" + b" " * 50)
    done = subprocess.run([sys.executable, "-m", "validation", "compare", str(bad), str(body), "-q"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "bad.png" in done.stderr, done.stderr


def test_compare_and_refine_report_the_same_scores_at_the_nominal_pose(body8, tmp_path):
    """One evaluate(): refine's scores of the nominal pose (its trial render at the folder's own
    sampling is the folder's image) are compare's for the same real frame and render, with
    compare's registration as refine's (similarity). The real frame: the render moved by
    (1.7, -0.8) px, scaled and offset, with noise, so the two silhouettes differ and the region
    matters."""
    from validation.cli import main
    r = Render(body8)
    real = synthetic(r, [[1, 0, 1.7], [0, 1, -0.8]], gain=1.3, offset=0.002, noise=0.0005)
    path = tmp_path / "real.tif"
    cv2.imwrite(str(path), real.astype(np.float32))
    assert main(["compare", str(path), str(body8), "--motion", "similarity", "--no-figures",
                 "--out", str(tmp_path / "compare"), "-q"]) == 0
    assert main(["refine", str(path), str(body8), "--levels", "1", "--iterations", "0", "--spp", "8",
                 "--bounces", "2", "--no-covariance", "--out", str(tmp_path / "refine"), "-q"]) == 0
    cmp = pd.read_csv(tmp_path / "compare" / "report.csv").iloc[0]
    ref = pd.read_csv(tmp_path / "refine" / "report.csv").iloc[0]
    print({k: (cmp[k], ref[f"{k}_nominal"]) for k in ("ncc", "iou", "ssim", "shadow_iou", "shadow_iou_rule")})
    assert abs(cmp.shift_u_px - 1.7) < 0.05 and abs(cmp.shift_v_px + 0.8) < 0.05
    for k in ("ncc", "iou", "ssim", "shadow_iou", "shadow_iou_rule"):
        assert abs(cmp[k] - ref[f"{k}_nominal"]) < 2e-6, (k, cmp[k], ref[f"{k}_nominal"])


def test_keypoint_density_counts_detections_per_body_pixel():
    """ORB and SIFT detections per 10^4 region px (similarity.keypoint_densities): 0 on a flat
    patch, the same on both sides for the same image, proportional to the textured area (a
    checkerboard of 16 px squares over the whole region against one over its left half only),
    and only inside the region (texture outside it counts for nothing)."""
    from validation.realframes.similarity import keypoint_densities
    v, u = np.mgrid[0:256, 0:256]
    checker = (((u // 16) + (v // 16)) % 2).astype(float) * 0.8 + 0.1
    region = np.zeros((256, 256), bool)
    region[32:224, 32:224] = True
    flat = np.full_like(checker, 0.5)
    flat[0, 0], flat[-1, -1] = 0.1, 0.9   # a range for the 8-bit mapping, outside the region
    d = keypoint_densities(checker, flat, region)
    assert d["keypoint_density_render"] == 0 and d["keypoint_density_sift_render"] == 0
    assert d["keypoint_density_real"] > 10 and d["keypoint_density_sift_real"] > 1, d
    same = keypoint_densities(checker, checker, region)
    assert same["keypoint_density_real"] == same["keypoint_density_render"]
    half = np.where(u < 128, checker, 0.5)
    h = keypoint_densities(checker, half, region)
    ratio = h["keypoint_density_render"] / h["keypoint_density_real"]
    print(d, h)
    assert 0.35 < ratio < 0.65, ratio
    outside = np.where(region, 0.5, checker)
    outside[0, 0], outside[-1, -1] = 0.1, 0.9
    assert keypoint_densities(checker, outside, region)["keypoint_density_render"] < 0.05 * d["keypoint_density_real"]


def test_noise_is_measured_on_flat_blocks_and_matched_on_the_render():
    """similarity.noise_sigma on white Gaussian noise over a smooth ramp and over a checkerboard
    of 16 px squares (edges in a quarter of the blocks): within 5 % of the sigma drawn (measured
    on 4,096 blocks: within 0.4 %); a noiseless render matched to a real frame's noise gets the
    difference added, and then measures as the real frame does."""
    from validation.realframes.similarity import matched_noise, noise_sigma
    rng = np.random.default_rng(3)
    v, u = np.mgrid[0:512, 0:512]
    ramp = 0.2 + 0.3 * u / 512 + 0.1 * v / 512
    checker = 0.2 + 0.5 * (((u // 16) + (v // 16)) % 2)
    region = np.ones((512, 512), bool)
    for clean in (ramp, checker):
        for sigma in (0.002, 0.01):
            got = noise_sigma(clean + rng.normal(0, sigma, clean.shape), region)
            print(f"sigma {sigma}: measured {got:.5f}")
            assert abs(got / sigma - 1) < 0.05, (sigma, got)
    real = checker + rng.normal(0, 0.01, checker.shape)
    matched, info = matched_noise(real, checker, region)
    assert abs(info["noise_added"] / 0.01 - 1) < 0.05 and info["noise_sigma_render"] < 0.001
    assert abs(noise_sigma(matched, region) / info["noise_sigma_real"] - 1) < 0.05
    # A render already noisier than the real frame is left as it is.
    same, info = matched_noise(checker, real, region)
    assert info["noise_added"] == 0.0 and same is real
