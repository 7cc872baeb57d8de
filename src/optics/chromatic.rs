//! Lateral colour seen by a grey detector.

use super::psf::bilinear;

/// Wavelengths averaged by the chromatic blur, equally weighted (a flat spectrum times the
/// detector's response, for a grey image).
const WAVELENGTHS: usize = 5;

/// Lateral colour: the grey image is the mean of copies at magnifications 1 + c t about the
/// principal point, t evenly spread over [-1/2, 1/2] (mean magnification 1, so centroids stay).
///
/// A pixel at radius vector d from the principal point has its copies displaced by c t d: a
/// line along d with mean 0 and covariance k d d^T, k = c^2 mean(t^2). Moving each copy and
/// splatting it bilinearly would blur by up to |c t d| px^2 (30 times the true spread at
/// c = 1e-4), so while the copies stay within about a pixel (k d^2 <= 1 on both axes) the
/// pixel's light is spread by the non-negative 3 x 3 stencil with exactly that mean and
/// covariance instead: a pair along the nearer axis and a pair along the nearer diagonal (the
/// tangential variance it adds is at most 0.21 of the radial one, and none on the axes and
/// diagonals). Farther out the copies are splatted bilinearly. Energy is kept exactly and the
/// principal point is untouched.
pub(super) struct Chromatic {
    pub(super) mags: [f64; WAVELENGTHS],
    /// Magnification spread between the extreme wavelengths.
    pub(super) spread: f64,
    /// c^2 mean(t^2), px^2 per px^2 of radius.
    k: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
}

impl Chromatic {
    pub(super) fn new(spread: f64, cx: f64, cy: f64) -> Self {
        let mags = std::array::from_fn(|k| 1.0 + spread * (k as f64 / (WAVELENGTHS - 1) as f64 - 0.5));
        let k = mags.iter().map(|m| (m - 1.0).powi(2)).sum::<f64>() / WAVELENGTHS as f64;
        Chromatic { mags, spread, k, cx, cy }
    }

    /// Where (u, v) lands at magnification m (as a displacement, so m = 1 is exact).
    pub(super) fn magnify(&self, m: f64, u: f64, v: f64) -> (f64, f64) {
        (u + (m - 1.0) * (u - self.cx), v + (m - 1.0) * (v - self.cy))
    }

    pub(super) fn apply(&self, img: &[f32], w: usize, h: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; w * h];
        let mut add = |x: i64, y: i64, e: f64| {
            if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                out[y as usize * w + x as usize] += e as f32;
            }
        };
        for (i, &l) in img.iter().enumerate() {
            if l == 0.0 {
                continue;
            }
            let (x, y, l) = ((i % w) as i64, (i / w) as i64, l as f64);
            let (dx, dy) = (x as f64 - self.cx, y as f64 - self.cy);
            let (vx, vy, vxy) = (self.k * dx * dx, self.k * dy * dy, self.k * (dx * dy).abs());
            if vx.max(vy) <= 1.0 {
                // Axis pair (a/2 each side) plus diagonal pair (vxy/2): var = a + vxy on the
                // nearer axis, vxy on the other, covariance +-vxy.
                let ((ax, ay), a) = if vx >= vy { ((1, 0), vx - vxy) } else { ((0, 1), vy - vxy) };
                let sy = if dx * dy >= 0.0 { 1 } else { -1 };
                add(x, y, l * (1.0 - a - vxy));
                for s in [-1, 1] {
                    add(x + s * ax, y + s * ay, l * a / 2.0);
                    add(x + s, y + s * sy, l * vxy / 2.0);
                }
            } else {
                for m in self.mags {
                    let (u, v) = self.magnify(m, x as f64, y as f64);
                    bilinear(u, v, |px, py, f| add(px, py, l * f / WAVELENGTHS as f64));
                }
            }
        }
        out
    }
}
