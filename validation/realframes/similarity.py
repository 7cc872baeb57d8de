"""Brightness agreement of a registered pair: linear fit, NCC, SSIM, texture statistics.

Images [v, u] on the real frame's grid; `region` (bool) is where they are compared (the
overlap: inside both frames and inside either silhouette).
- Linear brightness fit: real = gain * render + offset by least squares over the region. With
  the render in I/F (regolith's DN through the manifest's full scale and frames.csv's solar
  irradiance) and the real frame in I/F, `gain` is the I/F scale (1: radiometric agreement); with
  a real frame in DN it is DN per unit I/F.
- NCC: Pearson's correlation of real and render over the region (a linear fit changes nothing).
- SSIM: Wang et al. 2004 (skimage.metrics.structural_similarity: Gaussian window sigma 1.5,
  K1 0.01, K2 0.03, population covariances) of the real frame and the fitted render, over the
  real frame's data range; the mean of the SSIM map over the region.
- Texture: the brightness histogram of both over the region (fitted render), their Wasserstein
  distance in units of the real frame's standard deviation; and the radially averaged power
  spectrum of each (region-masked, Hann-windowed, mean removed), its log-log slope over
  0.02-0.25 cycles/px, and the high-frequency power ratio (real / render, 0.1-0.5 cycles/px,
  each relative to its own total).
- Noise: the white-noise sigma of an image over a region, from its flattest 8 x 8 blocks
  (`noise_sigma`: each block's residual after a fitted plane, its sigma corrected for the three
  fitted parameters; the 10th percentile over the blocks, scaled by the ratio a Gaussian's
  sample sigmas have at that percentile), so texture and edges do not pass for noise; or, when
  that is over twice it, the spread of neighbouring-pixel differences among the region's
  darkest 5 % (shadow, where no texture is lit: `shadow_noise_sigma`), for a surface textured
  everywhere (TAGCAMS's gravel at 1.3 m per pixel has no flat 8 x 8 block). Within a factor 2
  the blocks win: shot noise makes lit pixels noisier than shadow (67P NavCam: 1.4 x).
- Noise matching (`matched_noise`): white Gaussian noise (seeded) added to the fitted render so
  that its noise sigma is the real frame's, before the texture statistics, so that the high
  frequencies compare like with like.
- Keypoint density: the detections per 10^4 region pixels of ORB (FAST threshold 20, no cap on
  their number) and of SIFT (OpenCV's defaults) on each image, both turned into 8-bit by the
  same mapping (the real frame's 0.5 and 99.5 percentiles over the region to 0 and 255: the
  fitted render is on the real frame's scale), counting keypoints inside the region only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Fit:
    gain: float
    offset: float
    rms: float


def linear_fit(real: np.ndarray, render: np.ndarray, region: np.ndarray) -> Fit:
    x, y = render[region], real[region]
    if x.size < 3 or np.ptp(x) == 0:
        return Fit(float("nan"), float("nan"), float("nan"))
    a = np.stack([x, np.ones_like(x)], axis=1)
    (g, o), *_ = np.linalg.lstsq(a, y, rcond=None)
    return Fit(float(g), float(o), float(np.sqrt(np.mean((y - g * x - o) ** 2))))


def ncc(a: np.ndarray, b: np.ndarray, region: np.ndarray) -> float:
    x, y = a[region], b[region]
    if x.size < 3:
        return float("nan")
    x, y = x - x.mean(), y - y.mean()
    d = np.sqrt((x * x).sum() * (y * y).sum())
    return float((x * y).sum() / d) if d > 0 else float("nan")


def ssim(real: np.ndarray, fitted: np.ndarray, region: np.ndarray) -> float:
    from skimage.metrics import structural_similarity
    if region.sum() < 49:
        return float("nan")
    r = np.where(region, real, np.nan)
    lo, hi = np.nanmin(r), np.nanmax(r)
    rng = float(hi - lo) if hi > lo else 1.0
    # Outside the region both are set to the real frame's mean there, so the window straddling
    # the region's edge compares the region's pixels and a flat surround.
    fill = float(np.nanmean(r))
    a = np.where(region, real, fill)
    b = np.where(region, fitted, fill)
    _, smap = structural_similarity(a, b, data_range=rng, gaussian_weights=True, sigma=1.5,
                                    use_sample_covariance=False, full=True)
    return float(smap[region].mean())


def radial_psd(image: np.ndarray, region: np.ndarray):
    """(frequency cycles/px, power) of the radially averaged power spectrum over the region's
    bounding box, the image's mean over the region removed and outside set to 0, Hann-windowed."""
    vv, uu = np.nonzero(region)
    if vv.size < 64:
        return np.zeros(0), np.zeros(0)
    v0, v1, u0, u1 = vv.min(), vv.max() + 1, uu.min(), uu.max() + 1
    sub = image[v0:v1, u0:u1]
    m = region[v0:v1, u0:u1]
    x = np.where(m, sub - sub[m].mean(), 0.0)
    h, w = x.shape
    x = x * np.outer(np.hanning(h), np.hanning(w))
    p = np.abs(np.fft.fftshift(np.fft.fft2(x))) ** 2
    fy = np.fft.fftshift(np.fft.fftfreq(h))
    fx = np.fft.fftshift(np.fft.fftfreq(w))
    fr = np.hypot(*np.meshgrid(fx, fy))
    edges = np.linspace(0, 0.5, 65)
    idx = np.digitize(fr.ravel(), edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    power = np.bincount(idx[ok], p.ravel()[ok], minlength=len(edges) - 1)
    count = np.bincount(idx[ok], minlength=len(edges) - 1)
    f = 0.5 * (edges[1:] + edges[:-1])
    keep = count > 0
    return f[keep], power[keep] / count[keep]


def psd_slope(f: np.ndarray, p: np.ndarray, lo: float = 0.02, hi: float = 0.25) -> float:
    sel = (f >= lo) & (f <= hi) & (p > 0)
    if sel.sum() < 3:
        return float("nan")
    return float(np.polyfit(np.log10(f[sel]), np.log10(p[sel]), 1)[0])


def high_frequency_share(f: np.ndarray, p: np.ndarray, lo: float = 0.1) -> float:
    tot = p.sum()
    return float(p[f >= lo].sum() / tot) if tot > 0 else float("nan")


def texture(real: np.ndarray, fitted: np.ndarray, region: np.ndarray, match_noise: bool = True) -> dict:
    """The texture statistics of the module docstring; with `match_noise` the render's noise is
    first raised to the real frame's (`matched_noise`)."""
    from scipy.stats import wasserstein_distance
    out = {}
    if match_noise:
        fitted, info = matched_noise(real, fitted, region)
        out.update(info)
    x, y = real[region], fitted[region]
    if x.size >= 16 and x.std() > 0:
        out["hist_w1_sigma"] = float(wasserstein_distance(x, y) / x.std())
        out["std_ratio"] = float(y.std() / x.std())
    fr, pr = radial_psd(real, region)
    fs, ps = radial_psd(fitted, region)
    out["psd_slope_real"] = psd_slope(fr, pr)
    out["psd_slope_render"] = psd_slope(fs, ps)
    hr, hs = high_frequency_share(fr, pr), high_frequency_share(fs, ps)
    out["hf_power_ratio"] = float(hr / hs) if hs and hs > 0 else float("nan")
    out.update(keypoint_densities(real, fitted, region))
    out["_psd"] = (fr, pr, fs, ps)
    return out


BLOCK_PX = 8


def noise_sigma(image: np.ndarray, region: np.ndarray) -> float:
    """The white-noise sigma of `image` over `region` (image units; module docstring); NaN with
    fewer than 16 whole blocks inside the region."""
    h, w = image.shape
    hb, wb = h // BLOCK_PX, w // BLOCK_PX
    blocks = image[: hb * BLOCK_PX, : wb * BLOCK_PX].reshape(hb, BLOCK_PX, wb, BLOCK_PX).swapaxes(1, 2)
    inside = region[: hb * BLOCK_PX, : wb * BLOCK_PX].reshape(hb, BLOCK_PX, wb, BLOCK_PX).swapaxes(1, 2).all(axis=(2, 3))
    if inside.sum() < 16:
        return float("nan")
    y, x = np.mgrid[0:BLOCK_PX, 0:BLOCK_PX]
    design = np.stack([np.ones(BLOCK_PX * BLOCK_PX), x.ravel(), y.ravel()], axis=1)
    values = blocks[inside].reshape(-1, BLOCK_PX * BLOCK_PX).T            # [64, blocks]
    residual = values - design @ np.linalg.lstsq(design, values, rcond=None)[0]
    sigmas = np.sqrt((residual ** 2).sum(axis=0) / (BLOCK_PX * BLOCK_PX - 3))
    # For white Gaussian noise a block's residual sum of squares is sigma^2 chi^2 with 61 degrees
    # of freedom: the 10th percentile of the block sigmas is sigma sqrt(chi2_61(0.1) / 61).
    from scipy.stats import chi2
    dof = BLOCK_PX * BLOCK_PX - 3
    blocks_sigma = float(np.percentile(sigmas, 10) / np.sqrt(chi2.ppf(0.1, dof) / dof))
    shadows = shadow_noise_sigma(image, region)
    # Shot noise makes lit blocks noisier than shadow by a factor of 1-2 on these frames (67P
    # NavCam: 1.4); beyond TEXTURED_BLOCKS the flattest blocks are texture, not noise.
    return shadows if blocks_sigma > TEXTURED_BLOCKS * shadows else blocks_sigma


TEXTURED_BLOCKS = 2.0


def shadow_noise_sigma(image: np.ndarray, region: np.ndarray, share: float = 5.0) -> float:
    """The noise sigma from neighbouring-pixel differences among the darkest `share` % of the
    region (shadow, where no texture is lit): 1.4826 MAD / sqrt 2; inf with under 50 pairs."""
    import cv2
    if region.sum() < 100:
        return float("inf")
    # Chosen on a 5 x 5 mean, not on the pixels themselves: the darkest pixels of a noisy image
    # are the noise's own low draws, whose differences are too small.
    smooth = cv2.blur(np.nan_to_num(image.astype(np.float64)), (5, 5))
    dark = region & (smooth <= np.percentile(smooth[region], share))
    d = np.concatenate([(image[:, 1:] - image[:, :-1])[dark[:, 1:] & dark[:, :-1]],
                        (image[1:, :] - image[:-1, :])[dark[1:, :] & dark[:-1, :]]])
    if d.size < 50:
        return float("inf")
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2))


def matched_noise(real: np.ndarray, fitted: np.ndarray, region: np.ndarray, seed: int = 0) -> tuple[np.ndarray, dict]:
    """The fitted render with white noise added to reach the real frame's noise sigma over the
    region, and what was measured: `noise_sigma_real`, `noise_sigma_render` (before), `noise_added`."""
    sr, ss = noise_sigma(real, region), noise_sigma(fitted, region)
    added = float(np.sqrt(sr * sr - ss * ss)) if np.isfinite(sr) and np.isfinite(ss) and sr > ss else 0.0
    info = {"noise_sigma_real": sr, "noise_sigma_render": ss, "noise_added": added}
    if added == 0.0:
        return fitted, info
    return fitted + np.random.default_rng(seed).normal(0.0, added, fitted.shape), info


def keypoint_densities(real: np.ndarray, fitted: np.ndarray, region: np.ndarray) -> dict:
    """`keypoint_density_real`, `keypoint_density_render` (ORB) and `keypoint_density_sift_real`,
    `keypoint_density_sift_render`: detections per 10^4 region px (module docstring)."""
    import cv2
    n = int(region.sum())
    if n < 100:
        return {}
    lo, hi = np.percentile(real[region], [0.5, 99.5])
    if not hi > lo:
        return {}

    def eight_bit(a):
        return np.clip(np.round((np.nan_to_num(a, nan=lo) - lo) / (hi - lo) * 255), 0, 255).astype(np.uint8)
    detectors = {"": cv2.ORB_create(nfeatures=1_000_000, fastThreshold=20), "_sift": cv2.SIFT_create()}
    out = {}
    for name, image in (("real", real), ("render", fitted)):
        img = eight_bit(image)
        for suffix, det in detectors.items():
            pts = det.detect(img, None)
            inside = sum(1 for k in pts if region[min(int(round(k.pt[1])), region.shape[0] - 1),
                                                   min(int(round(k.pt[0])), region.shape[1] - 1)])
            out[f"keypoint_density{suffix}_{name}"] = 1e4 * inside / n
    return out
