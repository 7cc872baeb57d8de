"""validation coma-level: the bound on Afrho a frame's shadows give, on synthetic frames whose
coma is known (validation/realframes/coma_level.py)."""
import numpy as np
import pytest

from validation.realframes.coma_level import measure


def synthetic(afrho_true_m, bias=240.0, gain=4.0e5, noise_dn=1.0, seed=1):
    """A 200 x 200 frame: lit terrain on the left (I/F 0.002-0.004), shadow on the right; a coma
    falling as 1/rho from a centre off the frame, rendered at Afrho 1 m; the real frame
    bias + gain (nucleus + coma x Afrho) + Gaussian noise."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:200, 0:200].astype(float)
    shadow = u >= 100
    nucleus = np.where(shadow, 0.0, 0.002 + 0.002 * rng.random((200, 200)))
    rho = np.hypot(u + 300.0, v - 100.0) / 100.0  # km
    coma_1m = 1e-3 / (8.0 * rho)  # I/F of Afrho 1 m (Afrho / (8 rho), Afrho in km)
    real = bias + gain * (nucleus + afrho_true_m * coma_1m) + rng.normal(0.0, noise_dn, (200, 200))
    return real, nucleus, coma_1m, shadow


def test_the_gain_and_the_bound_recover_a_known_coma():
    # All of the shadows' light is coma: the median bound is the true Afrho (to the noise),
    # the 5th percentile below it by about 1.64 noise sigmas; the gain to the lit terrain's.
    real, nucleus, coma, shadow = synthetic(3.0)
    level = measure(real, nucleus, coma, shadow, afrho_m=1.0, bias_dn=240.0)
    assert level.gain_dn_per_if == pytest.approx(4.0e5, rel=0.01)
    per_m = 4.0e5 * np.median(coma[:, 100:])
    assert level.afrho_bound_m_median == pytest.approx(3.0, abs=0.1 * 1.0 / per_m + 0.05)
    assert 3.0 - 3.0 / per_m < level.afrho_bound_m_p5 < 3.0
    assert level.coma_dn_in_shadow == pytest.approx(level.gain_dn_per_if * np.median(coma[:, 103:]), rel=0.02)


def test_a_frame_without_coma_bounds_afrho_near_zero_and_a_wrong_bias_shows():
    real, nucleus, coma, shadow = synthetic(0.0)
    level = measure(real, nucleus, coma, shadow, afrho_m=1.0, bias_dn=240.0)
    assert abs(level.afrho_bound_m_median) < 0.1
    # Assuming a bias 10 DN low reads those 10 DN as coma: the bound rises by 10 / (DN per m).
    low = measure(real, nucleus, coma, shadow, afrho_m=1.0, bias_dn=230.0)
    per_m = low.gain_dn_per_if * np.median(coma[:, 103:])
    assert low.afrho_bound_m_median == pytest.approx(10.0 / per_m, rel=0.05)


def test_bad_input_is_refused():
    real, nucleus, coma, shadow = synthetic(1.0)
    with pytest.raises(ValueError, match="shapes differ"):
        measure(real[:10], nucleus, coma, shadow, afrho_m=1.0, bias_dn=240.0)
    with pytest.raises(ValueError, match="Afrho"):
        measure(real, nucleus, coma, shadow, afrho_m=0.0, bias_dn=240.0)
    with pytest.raises(ValueError, match="too few"):
        measure(real, nucleus, coma, np.zeros_like(shadow), afrho_m=1.0, bias_dn=240.0)


def test_the_command_exits_2_on_a_folder_that_is_not_a_render(tmp_path):
    from validation.cli import main
    real = tmp_path / "real.png"
    import cv2
    cv2.imwrite(str(real), np.zeros((8, 8), np.uint8))
    assert main(["coma-level", str(real), str(tmp_path)]) == 2
