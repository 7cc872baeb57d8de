//! 2-D convolution with zero padding: direct for small kernels, FFT for large ones, with the
//! same result to f32 round-off.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlannerScalar};

use super::psf::Kernel;

/// One FFT "point x log2" costs about as much as this many direct-convolution taps per pixel
/// (3 ns against 0.14 ns, measured in release: 31 x 31 on 1024^2 is 137 ms direct, 73 ms FFT).
const FFT_COST_PER_POINT_LOG: f64 = 20.0;

/// A 2-D convolution with zero padding: direct for small kernels, FFT for large ones.
pub(super) struct Conv2d {
    kw: usize,
    kh: usize,
    ox: usize,
    oy: usize,
    k: Vec<f32>,
    fft: Option<FftConv>,
}

impl Conv2d {
    /// `force_fft`: None chooses the cheaper path for a w x h image.
    pub(super) fn new(kernel: Kernel, w: usize, h: usize, force_fft: Option<bool>) -> Self {
        let Kernel { w: kw, h: kh, ox, oy, v } = kernel;
        let mut c = Conv2d { kw, kh, ox, oy, k: v.iter().map(|&x| x as f32).collect(), fft: None };
        let (p, q) = (good_size(w + ox.max(kw - 1 - ox)), good_size(h + oy.max(kh - 1 - oy)));
        let taps = c.k.iter().filter(|&&x| x != 0.0).count() as f64;
        let fft_cost = FFT_COST_PER_POINT_LOG * (p * q) as f64 * ((p * q) as f64).log2() / (w * h) as f64;
        if force_fft.unwrap_or(taps > fft_cost) {
            c.fft = Some(FftConv::new(&c, p, q));
        }
        c
    }

    pub(super) fn apply(&self, img: &[f32], w: usize, h: usize) -> Vec<f32> {
        match &self.fft {
            Some(f) => f.apply(self, img, w, h),
            None => self.direct(img, w, h),
        }
    }

    /// out(p) = sum over kernel pixels m of K(m) in(p - (m - o)), row slices at a time.
    fn direct(&self, img: &[f32], w: usize, h: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; w * h];
        for (y, o) in out.chunks_exact_mut(w).enumerate() {
            for j in 0..self.kh {
                let sy = y as i64 - (j as i64 - self.oy as i64);
                if sy < 0 || sy >= h as i64 {
                    continue;
                }
                let src = &img[sy as usize * w..][..w];
                for (i, &k) in self.k[j * self.kw..][..self.kw].iter().enumerate() {
                    if k != 0.0 {
                        axpy(o, src, i as i64 - self.ox as i64, k);
                    }
                }
            }
        }
        out
    }

    #[cfg(test)]
    pub(super) fn uses_fft(&self) -> bool {
        self.fft.is_some()
    }

    /// Share of a point's energy in its own pixel.
    pub(super) fn centre(&self) -> f64 {
        self.k[self.oy * self.kw + self.ox] as f64
    }

    /// Farthest pixel of the kernel from its centre, along either axis.
    pub(super) fn reach(&self) -> usize {
        self.ox.max(self.kw - 1 - self.ox).max(self.oy).max(self.kh - 1 - self.oy)
    }

    /// Adds e times the kernel centred on pixel (x, y).
    pub(super) fn splat(&self, x: i64, y: i64, e: f64, out: &mut [f32], w: usize, h: usize) {
        for (m, &k) in self.k.iter().enumerate() {
            let px = x + (m % self.kw) as i64 - self.ox as i64;
            let py = y + (m / self.kw) as i64 - self.oy as i64;
            if k != 0.0 && px >= 0 && py >= 0 && (px as usize) < w && (py as usize) < h {
                out[py as usize * w + px as usize] += (e * k as f64) as f32;
            }
        }
    }
}

/// Smallest 2^a 3^b 5^c >= n (sizes rustfft transforms fastest).
fn good_size(n: usize) -> usize {
    (n.max(1)..)
        .find(|&m| {
            let mut m = m;
            for f in [2, 3, 5] {
                while m % f == 0 {
                    m /= f;
                }
            }
            m == 1
        })
        .expect("a 5-smooth number exists")
}

/// FFT convolution on a p x q grid, large enough that nothing wraps onto the image.
struct FftConv {
    p: usize,
    q: usize,
    plans: [Arc<dyn Fft<f32>>; 4],
    /// The kernel's transform, transposed (p rows of q), scaled by 1 / (p q).
    spectrum: Vec<Complex<f32>>,
}

impl FftConv {
    fn new(c: &Conv2d, p: usize, q: usize) -> Self {
        let mut planner = FftPlannerScalar::new();
        let plans = [
            planner.plan_fft_forward(p),
            planner.plan_fft_inverse(p),
            planner.plan_fft_forward(q),
            planner.plan_fft_inverse(q),
        ];
        let mut f = FftConv { p, q, plans, spectrum: Vec::new() };
        let mut a = vec![Complex::new(0.0f32, 0.0); p * q];
        for (m, &k) in c.k.iter().enumerate() {
            // The kernel's centre at index (0, 0), negative offsets wrapped.
            let x = ((m % c.kw) as i64 - c.ox as i64).rem_euclid(p as i64) as usize;
            let y = ((m / c.kw) as i64 - c.oy as i64).rem_euclid(q as i64) as usize;
            a[y * p + x] = Complex::new(k, 0.0);
        }
        let mut t = f.forward(a, q);
        let scale = 1.0 / (p * q) as f32;
        t.iter_mut().for_each(|z| *z *= scale);
        f.spectrum = t;
        f
    }

    /// Row transforms of the first `rows` rows (the rest are zero), then column transforms;
    /// returns the transposed spectrum.
    fn forward(&self, mut a: Vec<Complex<f32>>, rows: usize) -> Vec<Complex<f32>> {
        let (p, q) = (self.p, self.q);
        run(&self.plans[0], &mut a[..rows * p]);
        let mut t = vec![Complex::new(0.0, 0.0); p * q];
        transpose(&a, q, p, &mut t);
        run(&self.plans[2], &mut t);
        t
    }

    fn apply(&self, c: &Conv2d, img: &[f32], w: usize, h: usize) -> Vec<f32> {
        let (p, q) = (self.p, self.q);
        let mut out = vec![0.0f32; w * h];
        // Where the exact result is non-zero: the lit pixels' box grown by the kernel's reach.
        // Outside it the FFT would leave round-off only; inside, negative round-off is clipped.
        let Some((x0, x1, y0, y1)) = lit_box(img, w, h) else { return out };
        let (x0, x1) = (x0.saturating_sub(c.ox), (x1 + c.kw - 1 - c.ox).min(w - 1));
        let (y0, y1) = (y0.saturating_sub(c.oy), (y1 + c.kh - 1 - c.oy).min(h - 1));
        let mut a = vec![Complex::new(0.0f32, 0.0); p * q];
        for (row, src) in a.chunks_exact_mut(p).zip(img.chunks_exact(w)) {
            row.iter_mut().zip(src).for_each(|(z, &l)| z.re = l);
        }
        let mut t = self.forward(a, h);
        t.iter_mut().zip(&self.spectrum).for_each(|(z, k)| *z *= k);
        run(&self.plans[3], &mut t);
        let mut a = vec![Complex::new(0.0, 0.0); p * q];
        transpose(&t, p, q, &mut a);
        run(&self.plans[1], &mut a[..h * p]);
        for y in y0..=y1 {
            for x in x0..=x1 {
                out[y * w + x] = a[y * p + x].re.max(0.0);
            }
        }
        out
    }
}

/// In-place transforms of every consecutive plan-length chunk of `buf`.
fn run(plan: &Arc<dyn Fft<f32>>, buf: &mut [Complex<f32>]) {
    if !buf.is_empty() {
        let mut scratch = vec![Complex::new(0.0, 0.0); plan.get_inplace_scratch_len()];
        plan.process_with_scratch(buf, &mut scratch);
    }
}

/// dst (cols x rows) = transpose of src (rows x cols), in cache-sized tiles.
fn transpose(src: &[Complex<f32>], rows: usize, cols: usize, dst: &mut [Complex<f32>]) {
    const B: usize = 32;
    for r0 in (0..rows).step_by(B) {
        for c0 in (0..cols).step_by(B) {
            for r in r0..(r0 + B).min(rows) {
                for c in c0..(c0 + B).min(cols) {
                    dst[c * rows + r] = src[r * cols + c];
                }
            }
        }
    }
}

/// Bounding box (x0, x1, y0, y1), inclusive, of the non-zero pixels.
fn lit_box(img: &[f32], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let mut b: Option<(usize, usize, usize, usize)> = None;
    for y in 0..h {
        let row = &img[y * w..][..w];
        if let (Some(a), Some(z)) = (row.iter().position(|&l| l != 0.0), row.iter().rposition(|&l| l != 0.0)) {
            b = Some(b.map_or((a, z, y, y), |(x0, x1, y0, _)| (x0.min(a), x1.max(z), y0, y)));
        }
    }
    b
}

/// out[x] += k * src[x - dx] wherever both are inside the row (zero padding).
pub(super) fn axpy(out: &mut [f32], src: &[f32], dx: i64, k: f32) {
    let n = out.len();
    let d = dx.unsigned_abs() as usize;
    if d >= n {
        return;
    }
    let (o, s) = if dx >= 0 { (&mut out[d..], &src[..n - d]) } else { (&mut out[..n - d], &src[d..]) };
    o.iter_mut().zip(s).for_each(|(o, s)| *o += k * s);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_and_direct_convolution_agree() {
        let (w, h) = (64, 48);
        // An asymmetric 9 x 7 kernel, off-centre.
        let (kw, kh) = (9, 7);
        let v: Vec<f64> =
            (0..kw * kh).map(|i| (1 + (i * 37) % 11) as f64 * if i % kw > 5 { 3.0 } else { 1.0 }).collect();
        let img: Vec<f32> =
            (0..w * h).map(|i| if (i * 7919) % 13 < 3 { ((i * 31) % 17) as f32 } else { 0.0 }).collect();
        let direct = Conv2d::new(Kernel::centred(kw, kh, v.clone()), w, h, Some(false));
        let fft = Conv2d::new(Kernel::centred(kw, kh, v), w, h, Some(true));
        assert!(!direct.uses_fft() && fft.uses_fft());
        let (a, b) = (direct.apply(&img, w, h), fft.apply(&img, w, h));
        let err = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(err < 1e-5 * 16.0, "{err}");
        // A lone star: the FFT leaves exact zeros away from it, and keeps its energy.
        let mut star = vec![0.0f32; w * h];
        star[20 * w + 20] = 1.0;
        let out = fft.apply(&star, w, h);
        assert_eq!(out[40 * w + 50], 0.0);
        assert!((out.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert_eq!(out, fft.apply(&star, w, h));
        // The star lands where the direct path and splat put it.
        let mut splat = vec![0.0f32; w * h];
        direct.splat(20, 20, 1.0, &mut splat, w, h);
        assert!(out.iter().zip(&splat).all(|(a, b)| (a - b).abs() < 1e-6));
    }

    /// The README's "FFT from 23 x 23 px kernels on a 1024 x 1024 image".
    #[test]
    fn a_1024_image_switches_to_the_fft_at_23_px_kernels() {
        let uses_fft = |k: usize| {
            let kernel = Kernel { w: k, h: k, ox: k / 2, oy: k / 2, v: vec![1.0 / (k * k) as f64; k * k] };
            Conv2d::new(kernel, 1024, 1024, None).uses_fft()
        };
        let first = (1..40).step_by(2).find(|&k| uses_fft(k)).unwrap();
        assert_eq!(first, 23, "first odd kernel convolved by FFT");
    }

    #[test]
    fn good_sizes_are_5_smooth() {
        assert_eq!([good_size(1), good_size(7), good_size(1039), good_size(1152)], [1, 8, 1080, 1152]);
    }
}
