"""Boulder counts (validation/realframes/boulders.py) against drawn shadows of known sizes, and
the calibration's default parameters."""
import math

import cv2
import numpy as np
import pytest

from validation.realframes import boulders
from validation.realframes.calibrate import CalibrationError, default_parameters, misfits


def disks(shape, diameters_px, seed=0):
    """A mask with disks of the given diameters at spaced places (none touching)."""
    mask = np.zeros(shape, np.uint8)
    step = 48
    for k, d in enumerate(diameters_px):
        v, u = divmod(k, shape[1] // step)
        cv2.circle(mask, (u * step + step // 2, v * step + step // 2), int(round(d / 2)), 1, -1)
    return mask.astype(bool)


def test_counts_per_bin_are_the_drawn_disks():
    # Drawn radii 2, 3, 6, 12 px: equivalent diameters about 4, 6, 12, 24 px, one bin each
    # (a raster disk's area is within ~10 % of pi r^2 at these radii).
    sizes = [4] * 7 + [6] * 5 + [12] * 9 + [24] * 3 + [1] * 6   # 1 px specks: under the first bin
    dark = disks((480, 480), sizes)
    assert boulders.counts(dark) == [7, 5, 9, 3]
    d = boulders.piece_diameters_px(disks((96, 96), [24]))
    assert abs(d[0] - 24.0) < 1.0, d
    body = np.ones_like(dark)
    stats = boulders.densities(dark, dark, body)
    n = body.sum()
    assert stats["boulder_density_5_10px_real"] == pytest.approx(1e4 * 5 / n)
    # Resolved where the real frame has at least MIN_COUNT (5) pieces: not the 3 of 20-40 px.
    assert [stats[f"{boulders.bin_name(lo, hi)}_resolved"] for lo, hi in boulders.BINS_PX] == [1, 1, 1, 0]
    stats["body_px"] = float(n)
    assert boulders.misfit(stats, math.log(1.5)) == 0.0


def test_misfit_counts_the_resolved_bins_only():
    real = disks((480, 480), [4] * 8 + [24] * 2)
    render = disks((480, 480), [4] * 16 + [24] * 9)
    body = np.ones(real.shape, bool)
    stats = {**boulders.densities(real, render, body), "body_px": float(body.sum())}
    # One resolved bin (2.5-5 px: 8 real, 16 render); the 20-40 px bin (2 real) is not scored.
    expected = math.log(16.5 / 8.5) / math.log(1.5)
    assert boulders.misfit(stats, math.log(1.5)) == pytest.approx(expected)
    stats_none = {**boulders.densities(real & False, render, body), "body_px": float(body.sum())}
    assert math.isnan(boulders.misfit(stats_none, math.log(1.5)))


def test_an_unresolved_boulder_population_is_not_a_miss():
    stats = {"psd_slope_real": -2.0, "psd_slope_render": -2.0, "hf_power_ratio": 1.0, "hist_w1_sigma": 0.0,
             "shadow_fraction_real": 0.1, "shadow_fraction_render": 0.1, "keypoint_density_real": 10.0,
             "keypoint_density_render": 10.0, "body_px": 1e4}
    m = misfits(stats)
    assert m["boulder_density"] is None and all(v == 0 for k, v in m.items() if k != "boulder_density")


def test_default_parameters_follow_the_family():
    bennu = {"body": {"family": "bennu", "boulders": {"distribution": "density", "density_km2": 25.0},
                      "craters": {"small": {"density_km2": 138.0}, "large": {"density_km2": 0.0}}},
             "photometry": {"law": "lommel-seeliger"}}
    keys = {p.key: p for p in default_parameters(bennu)}
    assert keys["body.boulders.density_km2"].low == 2.5 and keys["body.boulders.density_km2"].high == 250.0
    assert "body.craters.small.density_km2" in keys and "body.craters.large.density_km2" not in keys
    assert "photometry.theta_bar_deg" not in keys              # Lommel-Seeliger: none to fit
    # The correlation length is searched with a sigma that makes it matter.
    assert keys["body.albedo.correlation_length"].needs == ("body.albedo.sigma", 0.2)
    assert "optics.psf_sigma_px" in keys
    eros = {"body": {"family": "eros", "boulders": {"distribution": "density", "density_km2": 6.0}},
            "photometry": {"law": "hapke"}}
    assert "photometry.theta_bar_deg" in {p.key for p in default_parameters(eros)}
    rocky = {"body": {"family": "rocky", "boulders": {"distribution": "classes"}}}
    assert "body.boulders.density_km2" not in {p.key for p in default_parameters(rocky)}
    with pytest.raises(CalibrationError, match="no family"):
        default_parameters({"body": {"family": "none"}})
