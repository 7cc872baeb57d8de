//! Natural vignetting (cos^4 of the field angle for extended sources, cos for point
//! sources; see the module doc of [`super`]) times the pupil's polynomial.

/// Natural vignetting (times the polynomial): the extended-source factor per pixel centre.
pub(super) struct Vignette {
    k: [f64; 4],
    poly: Option<[f64; 2]>,
    /// The extended-source factor per pixel centre, row-major.
    pub(super) factor: Vec<f32>,
}

impl Vignette {
    pub(super) fn new(k: [f64; 4], poly: Option<[f64; 2]>, w: usize, h: usize) -> Result<Self, String> {
        let mut v = Vignette { k, poly, factor: Vec::with_capacity(w * h) };
        for y in 0..h {
            for x in 0..w {
                let f = v.at(x as f64, y as f64);
                if f < 0.0 {
                    return Err(format!("optics.vignetting_poly: the factor is negative ({f:.3}) at pixel ({x}, {y})"));
                }
                v.factor.push(f as f32);
            }
        }
        Ok(v)
    }

    /// The factor of an extended source at image position (u, v): cos^4 = 1 / (1 + tan^2)^2,
    /// times the polynomial.
    fn at(&self, u: f64, v: f64) -> f64 {
        let (t2, poly) = self.tan2_poly(u, v);
        poly / (1.0 + t2).powi(2)
    }

    /// The factor of a point source at (u, v): the pupil's share alone, cos = 1 / sqrt(1 +
    /// tan^2), times the polynomial.
    pub(super) fn point_at(&self, u: f64, v: f64) -> f64 {
        let (t2, poly) = self.tan2_poly(u, v);
        poly / (1.0 + t2).sqrt()
    }

    /// tan^2 of the field angle at (u, v), and the polynomial there.
    fn tan2_poly(&self, u: f64, v: f64) -> (f64, f64) {
        let [fx, fy, cx, cy] = self.k;
        let t2 = ((u - cx) / fx).powi(2) + ((v - cy) / fy).powi(2);
        (t2, self.poly.map_or(1.0, |[a, b]| 1.0 + a * t2 + b * t2 * t2))
    }
}
