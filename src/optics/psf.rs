//! PSF components: the pixel-integrated Gaussian (separable) and kernels on the pixel grid
//! (files, the power-law halo, the glare's fog glow), all of unit sum.

use std::path::Path;

use super::conv::{Conv2d, axpy};

/// Gaussians are cut at this many sigma plus one pixel and renormalised (the cut tail holds
/// < 1e-6 of the energy).
const GAUSS_CUT_SIGMA: f64 = 5.0;
/// Largest kernel image accepted, px on a side.
const MAX_KERNEL_PX: usize = 1025;

pub(super) enum Psf {
    Gauss(Gauss),
    Kernel(Conv2d),
}

/// A pixel-integrated Gaussian, applied separably.
pub(super) struct Gauss {
    sigma: f64,
    /// Weight at offsets +-d px (sum over -r..=r is 1): the Gaussian integrated over the box
    /// [d - 1/2, d + 1/2].
    taps: Vec<f32>,
}

impl Gauss {
    pub(super) fn new(sigma: f64) -> Self {
        if sigma == 0.0 {
            return Gauss { sigma, taps: vec![1.0] };
        }
        let r = (GAUSS_CUT_SIGMA * sigma).ceil() as usize + 1;
        let t: Vec<f64> = (0..=r).map(|d| box_gauss(d as f64, sigma)).collect();
        let sum = t[0] + 2.0 * t[1..].iter().sum::<f64>();
        Gauss { sigma, taps: t.iter().map(|x| (x / sum) as f32).collect() }
    }

    /// Share of a point's energy in its own pixel.
    pub(super) fn centre(&self) -> f64 {
        (self.taps[0] as f64).powi(2)
    }

    pub(super) fn radius(&self) -> usize {
        self.taps.len() - 1
    }

    pub(super) fn sigma(&self) -> f64 {
        self.sigma
    }

    pub(super) fn apply(&self, img: &[f32], w: usize, h: usize) -> Vec<f32> {
        if self.taps.len() == 1 {
            return img.to_vec();
        }
        let t = &self.taps;
        let mut rows = vec![0.0f32; w * h];
        for (o, s) in rows.chunks_exact_mut(w).zip(img.chunks_exact(w)) {
            axpy(o, s, 0, t[0]);
            for (d, &k) in t.iter().enumerate().skip(1) {
                axpy(o, s, d as i64, k);
                axpy(o, s, -(d as i64), k);
            }
        }
        let mut out = vec![0.0f32; w * h];
        for (y, o) in out.chunks_exact_mut(w).enumerate() {
            axpy(o, &rows[y * w..][..w], 0, t[0]);
            for (d, &k) in t.iter().enumerate().skip(1) {
                if y + d < h {
                    axpy(o, &rows[(y + d) * w..][..w], 0, k);
                }
                if y >= d {
                    axpy(o, &rows[(y - d) * w..][..w], 0, k);
                }
            }
        }
        out
    }

    /// 1-D weights of a point at u over pixels (first pixel, weights), clipped to [0, n);
    /// normalised over the uncut window so that inside the image they sum to 1.
    fn weights(&self, u: f64, n: usize) -> (usize, Vec<f64>) {
        let r = self.radius() as i64;
        let (k0, k1) = if self.sigma == 0.0 {
            let k = (u + 0.5).floor() as i64;
            (k, k)
        } else {
            (u.floor() as i64 - r, u.ceil() as i64 + r)
        };
        let (a, b) = (k0.max(0), k1.min(n as i64 - 1));
        if a > b {
            return (0, Vec::new());
        }
        if self.sigma == 0.0 {
            return (a as usize, vec![1.0]);
        }
        let s = self.sigma * std::f64::consts::SQRT_2;
        let total = 0.5 * (libm::erf((k1 as f64 + 0.5 - u) / s) - libm::erf((k0 as f64 - 0.5 - u) / s));
        (a as usize, (a..=b).map(|k| box_gauss(k as f64 - u, self.sigma) / total).collect())
    }

    pub(super) fn splat(&self, u: f64, v: f64, e: f64, out: &mut [f32], w: usize, h: usize) {
        let ((x0, wx), (y0, wy)) = (self.weights(u, w), self.weights(v, h));
        for (j, fy) in wy.iter().enumerate() {
            let row = &mut out[(y0 + j) * w + x0..][..wx.len()];
            row.iter_mut().zip(&wx).for_each(|(o, fx)| *o += (e * fy * fx) as f32);
        }
    }
}

/// The unit Gaussian of `sigma` integrated over the pixel box centred at offset c.
fn box_gauss(c: f64, sigma: f64) -> f64 {
    let s = sigma * std::f64::consts::SQRT_2;
    0.5 * (libm::erf((c + 0.5) / s) - libm::erf((c - 0.5) / s))
}

/// A kernel of unit sum on the pixel grid, its centre (ox, oy) a pixel.
pub(super) struct Kernel {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) ox: usize,
    pub(super) oy: usize,
    pub(super) v: Vec<f64>,
}

impl Kernel {
    /// Normalised and centred on its centre of mass, so that the PSF moves no centroid (the
    /// camera model alone decides where things are imaged). A centre of mass between pixels is
    /// brought onto one by a bilinear shift of the kernel, which keeps its energy and centre
    /// exactly and widens it by f (1 - f) px^2 along an axis with fractional centre f (none
    /// for a kernel symmetric about a pixel; 1/4 px^2 for a symmetric even-sized kernel).
    pub(super) fn centred(w: usize, h: usize, v: Vec<f64>) -> Self {
        let sum: f64 = v.iter().sum();
        let moment = |axis: fn(usize, usize) -> usize| {
            v.iter().enumerate().map(|(i, x)| axis(i, w) as f64 * x).sum::<f64>() / sum
        };
        let split = |c: f64| if (c - c.round()).abs() < 1e-6 { (c.round(), 0.0) } else { (c.floor(), c - c.floor()) };
        let (cx, fx) = split(moment(|i, w| i % w));
        let (cy, fy) = split(moment(|i, w| i / w));
        let (sx, sy) = ((fx > 0.0) as usize, (fy > 0.0) as usize);
        let nw = w + sx;
        let mut out = vec![0.0; nw * (h + sy)];
        // A sample at i moves to i - f: (1 - f) of it stays at i, f goes to i - 1 (indices
        // shifted by one when f > 0 so that i - 1 exists).
        for (i, &x) in v.iter().enumerate() {
            let (px, py) = (i % w + sx, i / w + sy);
            for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
                for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
                    if wx * wy > 0.0 {
                        out[(py - dy) * nw + px - dx] += x / sum * wx * wy;
                    }
                }
            }
        }
        Kernel { w: nw, h: h + sy, ox: cx as usize + sx, oy: cy as usize + sy, v: out }
    }
}

/// Power-law halo (1 + (r / r0)^2)^(-index / 2), cut at `radius`, each pixel integrated with
/// 4 x 4 samples.
pub(super) fn power_law_kernel(r0: f64, index: f64, radius: f64) -> Kernel {
    let r = radius.ceil() as usize;
    let n = 2 * r + 1;
    let mut v = vec![0.0; n * n];
    for (i, x) in v.iter_mut().enumerate() {
        let (cx, cy) = ((i % n) as f64 - r as f64, (i / n) as f64 - r as f64);
        for s in 0..16 {
            let (dx, dy) = (cx + ((s % 4) as f64 + 0.5) / 4.0 - 0.5, cy + ((s / 4) as f64 + 0.5) / 4.0 - 0.5);
            let d2 = dx * dx + dy * dy;
            if d2 <= radius * radius {
                *x += (1.0 + d2 / (r0 * r0)).powf(-index / 2.0);
            }
        }
    }
    Kernel::centred(n, n, v)
}

/// Blender's fog-glow shape (its glare node): exp(-9 s^(1/8)) with s = (u^2 + v^2) n / 4 for
/// u, v in [-1, 1] across the kernel of n = 2 r + 1 px, under a Hann window; unit sum.
pub(super) fn fog_glow_kernel(radius: f64) -> Kernel {
    let r = radius.round().max(1.0) as usize;
    let n = 2 * r + 1;
    let hann = |t: f64| 0.5 + 0.5 * (std::f64::consts::PI * t).cos();
    let v = (0..n * n)
        .map(|i| {
            let (u, v) = (((i % n) as f64 - r as f64) / r as f64, ((i / n) as f64 - r as f64) / r as f64);
            (-9.0 * ((u * u + v * v) * n as f64 / 4.0).powf(0.125)).exp() * hann(u) * hann(v)
        })
        .collect();
    Kernel::centred(n, n, v)
}

/// Reads a kernel image: (width, height, values), checked (finite, >= 0, positive sum).
pub(super) fn load_kernel(path: &str) -> Result<(usize, usize, Vec<f64>), String> {
    if path.is_empty() {
        return Err("psf = \"kernel\" needs a kernel image file (PNG or float EXR)".into());
    }
    let p = Path::new(path);
    let exr = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let (w, h, v) = if exr {
        use exr::prelude::*;
        let img = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .non_parallel()
            .from_file(p)
            .map_err(|e| format!("cannot read kernel `{path}`: {e}"))?;
        let size = img.layer_data.size;
        let list = &img.layer_data.channel_data.list;
        let ch =
            list.iter().find(|c| c.name.eq("Y")).or(list.first()).ok_or(format!("kernel `{path}` has no channel"))?;
        (size.width(), size.height(), ch.sample_data.values_as_f32().map(f64::from).collect::<Vec<_>>())
    } else {
        let img = image::open(p).map_err(|e| format!("cannot read kernel `{path}`: {e}"))?.to_luma32f();
        (img.width() as usize, img.height() as usize, img.into_raw().into_iter().map(f64::from).collect())
    };
    if w == 0 || h == 0 || w > MAX_KERNEL_PX || h > MAX_KERNEL_PX {
        return Err(format!("kernel `{path}` is {w} x {h} px; expected 1 to {MAX_KERNEL_PX} px a side"));
    }
    if !v.iter().all(|x| x.is_finite() && *x >= 0.0) || v.iter().sum::<f64>() <= 0.0 {
        return Err(format!("kernel `{path}`: expected finite values >= 0 with a positive sum"));
    }
    Ok((w, h, v))
}

/// Calls `add(x, y, weight)` for the four pixels sharing a point at (u, v) bilinearly (weights
/// of 0 skipped, so an integer position touches one pixel).
pub(super) fn bilinear(u: f64, v: f64, mut add: impl FnMut(i64, i64, f64)) {
    let (x0, y0) = (u.floor(), v.floor());
    let (fx, fy) = (u - x0, v - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
        for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
            if wx * wy > 0.0 {
                add(x0 + dx, y0 + dy, wx * wy);
            }
        }
    }
}
