//! Albedo that varies over the surface: a factor `a(x)` on the photometric law's albedo
//! parameter, the product of what the model file carries ([`ModelAlbedo`]), a procedural
//! log-normal field ([`AlbedoField`]) and, on a boulder, that boulder's own draw.
//!
//! The field: `ln a(x) = sigma G(x) / sd(G)`, `G` a sum of [`FIELD_OCTAVES`] octaves of the
//! seeded gradient noise (body frame, km) with frequency ratio 2 and amplitude ratio
//! `g = 2^((slope + 2) / 2)`, so that octave j's variance `g^2j` spread over its area of
//! wavenumbers (`4^j`) makes the power spectrum (2D, per unit area of wavenumber, as the
//! validation measures images) fall as `k^slope` below the coarsest wavelength, and flat above
//! it (one octave's noise is uncorrelated beyond 1.41 of its wavelength). ln a has mean 0 (the
//! median factor is 1: the law's albedo) and standard deviation `sigma` over the 16 octaves,
//! whatever the camera resolves. The coarsest wavelength is set so the autocorrelation of ln a
//! falls to 1/e at the correlation length, from one octave's measured autocorrelation
//! ([`OCTAVE_CORRELATION`]) summed over the octaves. The marginal is near-Gaussian: each
//! octave's noise is bounded (kurtosis 2.67), the sum's kurtosis is about 2.8 (Gaussian 3).
//!
//! Where it is evaluated: the octaves at least four mesh edges long at every vertex of the
//! finished body (once), interpolated barycentrically in ln a at a hit; the finer ones down to
//! half a pixel at the closest approach at the hit itself (as the relief's bump), so the field
//! costs nothing per hit when the mesh carries all of it.

use glam::{Vec3, Vec3A};
use rayon::prelude::*;

use super::config::AlbedoConfig;
use super::noise::Fbm;
use crate::geometry::albedo::ModelAlbedo;
use crate::geometry::mesh::Mesh;
use crate::hash::{GOLDEN_GAMMA, Rng, mix64};

/// Octaves of the field: a band of 4.5 decades below the coarsest wavelength. Its `sigma` and
/// its correlation are those of all of them; octaves under half a pixel are left out of the
/// render (they average out within a pixel), as are those finer than the position's f32
/// precision allows ([`PRECISION_WAVELENGTHS`]).
pub const FIELD_OCTAVES: u32 = 16;
const LACUNARITY: f64 = 2.0;

/// The finest octave's wavelength is at least the bounding radius over this: the noise's
/// lattice coordinates stay below 2^15 and keep 8 bits of fraction in f32.
const PRECISION_WAVELENGTHS: f32 = 32768.0;

/// Standard deviation of one octave of the gradient noise (measured over 2 million points in a
/// volume; the test below measures it again).
const NOISE_SD: f64 = 0.3923;

/// Autocorrelation of one octave of the gradient noise at lags k / 32 of its wavelength,
/// k = 0..=32 (measured over 2 million pairs in random directions, to about 1e-3; the test
/// below measures it again). Beyond one wavelength it is under 2e-3, taken as 0 (exactly 0
/// beyond 1.41, where two points share no lattice corner).
const OCTAVE_CORRELATION: [f64; 33] = [
    1.0, 0.99023, 0.96147, 0.91506, 0.85310, 0.77831, 0.69390, 0.60332, 0.51008, 0.41752, 0.32870, 0.24620, 0.17206,
    0.10770, 0.05393, 0.01096, -0.02155, -0.04437, -0.05862, -0.06564, -0.06687, -0.06378, -0.05774, -0.04997,
    -0.04149, -0.03309, -0.02533, -0.01858, -0.01301, -0.00865, -0.00540, -0.00311, -0.00159,
];

/// One octave's autocorrelation at a lag of `x` wavelengths, linear between the table's lags.
fn octave_correlation(x: f64) -> f64 {
    let t = x.abs() * 32.0;
    if t >= 32.0 {
        return 0.0;
    }
    let k = t as usize;
    let f = t - k as f64;
    OCTAVE_CORRELATION[k] + f * (OCTAVE_CORRELATION[k + 1] - OCTAVE_CORRELATION[k])
}

/// Amplitude ratio of successive octaves for a power-spectrum slope `slope` (2D).
pub fn octave_gain(slope: f64) -> f64 {
    LACUNARITY.powf((slope + 2.0) / 2.0)
}

/// The field's autocorrelation at a lag of `x` coarsest wavelengths: the octaves' own, each at
/// its lag, weighted by their variances.
pub fn autocorrelation(slope: f64, x: f64) -> f64 {
    let g2 = octave_gain(slope).powi(2);
    let (mut sum, mut weights) = (0.0, 0.0);
    for j in 0..FIELD_OCTAVES {
        let w = g2.powi(j as i32);
        sum += w * octave_correlation(x * LACUNARITY.powi(j as i32));
        weights += w;
    }
    sum / weights
}

/// The correlation length (the lag where the autocorrelation first falls to 1/e) in coarsest
/// wavelengths.
pub fn correlation_in_wavelengths(slope: f64) -> f64 {
    let target = (-1.0f64).exp();
    let step = 1e-3;
    let mut x = 0.0;
    while autocorrelation(slope, x + step) > target {
        x += step;
    }
    // The crossing is within (x, x + step]: bisect it.
    let (mut lo, mut hi) = (x, x + step);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if autocorrelation(slope, mid) > target { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// The procedural field of one body, body frame, km.
#[derive(Clone, Debug)]
pub struct AlbedoField {
    fbm: Fbm,
    /// ln(factor) per unit of the octave sum.
    scale: f32,
    /// Octaves 0..split are evaluated at the vertices, split..octaves at each hit.
    pub split: u32,
    pub octaves: u32,
}

impl AlbedoField {
    /// None when `sigma` is 0. `radius_km` scales the correlation length; octaves at least four
    /// `mesh_edge_km` long go to the vertices; octaves finer than `finest_km` (half a pixel at
    /// the closest approach) are left out.
    pub fn new(cfg: &AlbedoConfig, radius_km: f32, mesh_edge_km: f32, finest_km: f32, seed: u64) -> Option<Self> {
        if cfg.sigma <= 0.0 {
            return None;
        }
        let gain = octave_gain(cfg.slope);
        let coarsest_km = cfg.correlation_length * f64::from(radius_km) / correlation_in_wavelengths(cfg.slope);
        let fbm = Fbm::new(seed, (1.0 / coarsest_km) as f32, FIELD_OCTAVES, LACUNARITY as f32, gain as f32);
        let variance: f64 = (0..FIELD_OCTAVES).map(|j| gain.powi(2 * j as i32)).sum();
        let scale = (cfg.sigma / (NOISE_SD * variance.sqrt())) as f32;
        let octaves = fbm.octaves_coarser_than(finest_km.max(radius_km / PRECISION_WAVELENGTHS)).max(1);
        let split = fbm.octaves_coarser_than(4.0 * mesh_edge_km).min(octaves);
        Some(AlbedoField { fbm, scale, split, octaves })
    }

    /// ln(factor) of the octaves `range` at `p` (body frame, km).
    #[inline]
    pub fn log_factor(&self, p: Vec3, range: std::ops::Range<u32>) -> f32 {
        self.scale * self.fbm.value(Vec3A::from(p), range)
    }

    /// The largest |ln(factor)| anywhere (the noise is bounded by 1 in each octave).
    pub fn bound(&self) -> f32 {
        self.scale * self.fbm.bound(0..self.octaves)
    }

    /// Wavelength of the coarsest octave, km.
    pub fn coarsest_km(&self) -> f32 {
        self.fbm.wavelength(0)
    }
}

/// The factor on a boulder's albedo: `exp(sigma z)`, z standard normal, its own stream per
/// boulder (from `seed` and its index), so that the draws do not depend on the placement.
pub fn boulder_factors(count: usize, sigma: f64, seed: u64) -> Vec<f32> {
    (0..count as u64)
        .map(|i| (sigma * Rng::new(mix64(seed ^ i.wrapping_mul(GOLDEN_GAMMA))).normal()).exp() as f32)
        .collect()
}

/// The albedo factor everywhere on one body: what the scene asks at each hit.
#[derive(Clone, Debug, Default)]
pub struct SurfaceAlbedo {
    /// The field and, per body vertex, ln(factor) of its vertex octaves.
    field: Option<(AlbedoField, Vec<f32>)>,
    /// The model file's factors, on the body mesh's faces.
    file: Option<ModelAlbedo>,
    /// Per boulder, in placement order (empty: 1).
    boulders: Vec<f32>,
}

impl SurfaceAlbedo {
    /// The factors on `mesh` (the finished body) from its file's corners, the field and the
    /// boulders' draws.
    pub fn new(mesh: &Mesh, file: Option<ModelAlbedo>, field: Option<AlbedoField>, boulders: Vec<f32>) -> Self {
        let field = field.map(|f| {
            let at_vertices = mesh.positions.par_iter().map(|&p| f.log_factor(p, 0..f.split)).collect();
            (f, at_vertices)
        });
        SurfaceAlbedo { field, file, boulders }
    }

    /// Everywhere 1: the law's albedo.
    pub fn is_uniform(&self) -> bool {
        self.field.is_none() && self.file.is_none() && self.boulders.is_empty()
    }

    /// The factor at barycentric coordinates (b0, b1, b2) of body face `f` with vertices `v`,
    /// at `p` (body frame, km).
    #[inline]
    pub fn body(&self, f: usize, v: [u32; 3], b0: f32, b1: f32, b2: f32, p: Vec3) -> f32 {
        let file = self.file.as_ref().map_or(1.0, |m| m.at(f, b0, b1, b2));
        match &self.field {
            None => file,
            Some((field, at)) => {
                let coarse = at[v[0] as usize] * b0 + at[v[1] as usize] * b1 + at[v[2] as usize] * b2;
                let fine =
                    if field.split < field.octaves { field.log_factor(p, field.split..field.octaves) } else { 0.0 };
                file * (coarse + fine).exp()
            }
        }
    }

    /// The factor on boulder `i` (placement index).
    #[inline]
    pub fn boulder(&self, i: usize) -> f32 {
        self.boulders.get(i).copied().unwrap_or(1.0)
    }

    /// The smallest and largest factor anywhere, for the energy tables.
    pub fn range(&self) -> (f32, f32) {
        let (mut lo, mut hi) = self.file.as_ref().map_or((1.0, 1.0), ModelAlbedo::range);
        if let Some((field, _)) = &self.field {
            let b = field.bound();
            (lo, hi) = (lo * (-b).exp(), hi * b.exp());
        }
        for &f in &self.boulders {
            (lo, hi) = (lo.min(f), hi.max(f));
        }
        (lo, hi)
    }

    /// Memory held, bytes.
    pub fn memory_bytes(&self) -> usize {
        let field = self.field.as_ref().map_or(0, |(_, v)| 4 * v.len());
        field + self.file.as_ref().map_or(0, ModelAlbedo::memory_bytes) + 4 * self.boulders.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustfft::FftPlanner;
    use rustfft::num_complex::Complex;

    fn cfg(sigma: f64, correlation_length: f64, slope: f64) -> AlbedoConfig {
        AlbedoConfig { sigma, correlation_length, slope, boulder_sigma: 0.0 }
    }

    /// Points uniform over the sphere of radius `r` (km).
    fn on_sphere(n: usize, r: f32, seed: u64) -> Vec<Vec3> {
        let mut rng = Rng::new(seed);
        (0..n).map(|_| rng.direction() * r).collect()
    }

    #[test]
    fn the_pinned_noise_statistics_hold() {
        // One octave of the noise, 400k points and pairs (standard error about 2e-3 on a
        // correlation): the table and the standard deviation the field is scaled by.
        let f = Fbm::new(11, 1.0, 1, 2.0, 0.5);
        let mut rng = Rng::new(4);
        let n = 400_000;
        let pts: Vec<Vec3A> = (0..n).map(|_| Vec3A::from(rng.direction() * (200.0 * rng.unit() as f32))).collect();
        let dirs: Vec<Vec3A> = (0..n).map(|_| Vec3A::from(rng.direction())).collect();
        let vals: Vec<f64> = pts.iter().map(|p| f64::from(f.eval(*p, 0..1).0)).collect();
        let mean = vals.iter().sum::<f64>() / n as f64;
        let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        eprintln!("one octave: sd {:.4} (pinned {NOISE_SD})", var.sqrt());
        assert!((var.sqrt() / NOISE_SD - 1.0).abs() < 0.005, "{}", var.sqrt());
        for k in [4, 8, 12, 16, 20, 28] {
            let lag = k as f32 / 32.0;
            let c: f64 = (0..n)
                .map(|i| (vals[i] - mean) * (f64::from(f.eval(pts[i] + dirs[i] * lag, 0..1).0) - mean))
                .sum::<f64>()
                / n as f64
                / var;
            eprintln!("lag {lag}: correlation {c:.4}, pinned {:.4}", OCTAVE_CORRELATION[k]);
            assert!((c - OCTAVE_CORRELATION[k]).abs() < 0.01, "lag {lag}: {c}");
        }
    }

    #[test]
    fn the_octave_sum_reaches_one_over_e_at_the_correlation_length() {
        // The model's own consistency: steeper spectra put more of the variance in the coarsest
        // octave, whose wavelength then sits closer to the correlation length.
        for slope in [-2.0, -3.0, -4.0, -6.0] {
            let x = correlation_in_wavelengths(slope);
            assert!((autocorrelation(slope, x) - (-1.0f64).exp()).abs() < 1e-9);
            eprintln!("slope {slope}: correlation length {x:.4} coarsest wavelengths");
        }
        assert!(correlation_in_wavelengths(-2.0) < correlation_in_wavelengths(-3.0));
        assert!(correlation_in_wavelengths(-3.0) < correlation_in_wavelengths(-6.0));
        assert!((octave_gain(-4.0) - 0.5).abs() < 1e-12 && (octave_gain(-2.0) - 1.0).abs() < 1e-12);
    }

    /// A sphere of radius 4 km, the field at correlation length 0.05 km (1/80 of the radius):
    /// about 10^4 coarsest cells over the sphere.
    const R: f32 = 4.0;

    #[test]
    fn the_field_has_its_mean_sigma_and_correlation_length_over_a_sphere() {
        let (sigma, length) = (0.4, 0.05);
        let field = AlbedoField::new(&cfg(sigma, length / f64::from(R), -3.0), R, 1e-5, 0.0, 7).unwrap();
        // The mean over N_eff independent cells has sd ~ sigma / sqrt(N_eff): N_eff is about
        // the sphere's area over the coarsest wavelength squared.
        let n_eff = 4.0 * std::f64::consts::PI * f64::from(R * R) / f64::from(field.coarsest_km()).powi(2);
        let n = 400_000;
        let pts = on_sphere(n, R, 3);
        let ln: Vec<f64> = pts.par_iter().map(|&p| f64::from(field.log_factor(p, 0..field.octaves))).collect();
        let mean = ln.iter().sum::<f64>() / n as f64;
        let var = ln.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let kurtosis = ln.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        let sd = var.sqrt();
        eprintln!(
            "{} octaves (coarsest {:.4} km), N_eff {n_eff:.0}: ln a mean {mean:.4}, sd {sd:.4} (set {sigma}), kurtosis {kurtosis:.3}",
            field.octaves,
            field.coarsest_km()
        );
        // Four standard errors: the mean's sigma / sqrt(N_eff), the sd's sigma / sqrt(2 N_eff).
        assert!(mean.abs() < 4.0 * sigma / n_eff.sqrt(), "mean {mean}");
        assert!((sd / sigma - 1.0).abs() < 4.0 / (2.0 * n_eff).sqrt(), "sd {sd}");
        // The autocorrelation along the surface at lags around the correlation length (pairs at
        // geodesic distance r in random directions), and where it crosses 1/e.
        let mut rng = Rng::new(9);
        let lags = [0.6, 0.8, 1.0, 1.25, 1.5].map(|k| k * length);
        let corr: Vec<f64> = lags
            .iter()
            .map(|&r| {
                let c: f64 = pts[..200_000]
                    .iter()
                    .zip(&ln)
                    .map(|(p, a)| {
                        let n = p.normalize();
                        let t = rng.direction().cross(n).normalize();
                        let angle = r as f32 / R;
                        let q = (n * angle.cos() + t * angle.sin()) * R;
                        (a - mean) * (f64::from(field.log_factor(q, 0..field.octaves)) - mean)
                    })
                    .sum();
                c / 200_000.0 / var
            })
            .collect();
        let e = (-1.0f64).exp();
        let k = corr.iter().position(|&c| c < e).expect("falls below 1/e");
        assert!(k > 0, "{corr:?}");
        let crossing = lags[k - 1] + (lags[k] - lags[k - 1]) * (corr[k - 1] - e) / (corr[k - 1] - corr[k]);
        eprintln!("autocorrelation at {lags:?} km: {corr:.3?}; 1/e at {crossing:.4} km (set {length})");
        // Standard error of a correlation over N_eff cells about 1 / sqrt(N_eff) = 0.01: at the
        // correlation length within 0.04 of 1/e, where the slope (about 0.5 per correlation
        // length, measured) puts the crossing within 8 %.
        assert!((corr[2] - e).abs() < 0.04, "{corr:?}");
        assert!((crossing / length - 1.0).abs() < 0.08, "{crossing}");
    }

    /// Radially averaged 2D power spectrum of the field on `side` x `side` points `h` km apart
    /// on a patch of the sphere around `centre` (Hann-windowed, mean removed): (k 1/km, power).
    fn patch_spectrum(field: &AlbedoField, centre: Vec3, side: usize, h: f32) -> Vec<(f64, f64)> {
        let n = centre.normalize();
        let e1 = n.any_orthonormal_pair().0;
        let e2 = n.cross(e1);
        let half = side as f32 / 2.0;
        let values: Vec<f64> = (0..side * side)
            .into_par_iter()
            .map(|i| {
                let (x, y) = ((i % side) as f32 - half, (i / side) as f32 - half);
                let p = (n * R + e1 * (x * h) + e2 * (y * h)).normalize() * R;
                f64::from(field.log_factor(p, 0..field.octaves))
            })
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let hann = |i: usize| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / side as f64).cos();
        let mut data: Vec<Complex<f64>> =
            (0..side * side).map(|i| Complex::new((values[i] - mean) * hann(i % side) * hann(i / side), 0.0)).collect();
        let fft = FftPlanner::new().plan_fft_forward(side);
        for row in data.chunks_mut(side) {
            fft.process(row);
        }
        let mut col = vec![Complex::new(0.0, 0.0); side];
        for x in 0..side {
            for y in 0..side {
                col[y] = data[y * side + x];
            }
            fft.process(&mut col);
            for y in 0..side {
                data[y * side + x] = col[y];
            }
        }
        // Rings one frequency step wide.
        let mut rings = vec![(0.0, 0usize); side / 2];
        for y in 0..side {
            for x in 0..side {
                let (fx, fy) = (x.min(side - x), y.min(side - y));
                let r = ((fx * fx + fy * fy) as f64).sqrt().round() as usize;
                if r < side / 2 {
                    rings[r].0 += data[y * side + x].norm_sqr();
                    rings[r].1 += 1;
                }
            }
        }
        let dk = 1.0 / (side as f64 * f64::from(h));
        rings.iter().enumerate().skip(1).map(|(r, (p, c))| (r as f64 * dk, p / *c as f64)).collect()
    }

    #[test]
    fn the_field_power_spectrum_falls_with_its_slope_below_the_correlation_length() {
        for slope in [-2.5, -3.0, -4.0] {
            let length = 0.05;
            let h: f32 = 0.0005;
            // Octaves down to 4 points: none aliased into the fitted band.
            let field = AlbedoField::new(&cfg(0.3, length / f64::from(R), slope), R, 1e-5, 4.0 * h, 5).unwrap();
            let side = 512;
            let centres = [Vec3::X, Vec3::Y, Vec3::Z, Vec3::new(1.0, -1.0, 1.0)];
            let spectra: Vec<Vec<(f64, f64)>> = centres.iter().map(|&c| patch_spectrum(&field, c, side, h)).collect();
            // Log-log least squares over k from 2 / correlation length to 1 / (10 h): wavelengths
            // from half the correlation length down to 10 points, 2.3 octaves of k.
            let (lo, hi) = (2.0 / length, 1.0 / (10.0 * f64::from(h)));
            let pts: Vec<(f64, f64)> = (0..spectra[0].len())
                .map(|i| (spectra[0][i].0, spectra.iter().map(|s| s[i].1).sum::<f64>() / spectra.len() as f64))
                .filter(|(k, _)| *k >= lo && *k <= hi)
                .map(|(k, p)| (k.ln(), p.ln()))
                .collect();
            let n = pts.len() as f64;
            let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
            let fitted = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
                / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
            eprintln!("slope {slope}: fitted {fitted:.3} over {} rings, k {lo:.0} to {hi:.0} /km", pts.len());
            // The octaves' spectra overlap with a ripple of period one octave in k: 2.3 octaves
            // of fit leave about 0.1 of it; a one-dimensional spectrum's slope (one steeper)
            // or a gain off by one step (0.5 in slope) fail.
            assert!((fitted - slope).abs() < 0.25, "slope {slope}: fitted {fitted}");
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_field_and_another_seed_another() {
        let c = cfg(0.5, 0.05, -3.0);
        let (a, b, other) = (
            AlbedoField::new(&c, 1.0, 1e-3, 0.0, 3),
            AlbedoField::new(&c, 1.0, 1e-3, 0.0, 3),
            AlbedoField::new(&c, 1.0, 1e-3, 0.0, 4),
        );
        let (a, b, other) = (a.unwrap(), b.unwrap(), other.unwrap());
        let pts = on_sphere(20_000, 1.0, 1);
        let la: Vec<f32> = pts.iter().map(|&p| a.log_factor(p, 0..a.octaves)).collect();
        let lb: Vec<f32> = pts.iter().map(|&p| b.log_factor(p, 0..b.octaves)).collect();
        let lo: Vec<f32> = pts.iter().map(|&p| other.log_factor(p, 0..other.octaves)).collect();
        assert_eq!(
            la.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            lb.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        let dot: f64 = la.iter().zip(&lo).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum();
        let norm = |v: &[f32]| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
        let corr = dot / (norm(&la) * norm(&lo));
        eprintln!("two seeds: correlation {corr:.4}");
        assert!(corr.abs() < 0.1, "{corr}");
        assert!(AlbedoField::new(&cfg(0.0, 0.05, -3.0), 1.0, 1e-3, 0.0, 3).is_none());
    }

    #[test]
    fn vertices_and_hits_add_up_to_the_whole_field() {
        let mesh = crate::geometry::shapes::icosphere(1.0, 4);
        // Edges of 0.08 km: octaves of wavelength >= 0.32 km at the vertices, the rest at hits.
        let field = AlbedoField::new(&cfg(0.5, 0.1, -3.0), 1.0, 0.08, 1e-3, 2).unwrap();
        assert!(field.split > 0 && field.split < field.octaves, "{} {}", field.split, field.octaves);
        let whole = field.clone();
        let s = SurfaceAlbedo::new(&mesh, None, Some(field), Vec::new());
        assert!(!s.is_uniform() && SurfaceAlbedo::default().is_uniform());
        let (lo, hi) = s.range();
        for (f, t) in mesh.triangles.iter().enumerate().step_by(7) {
            for (k, b) in [(0, [1.0, 0.0, 0.0]), (1, [0.0, 1.0, 0.0]), (2, [0.0, 0.0, 1.0])] {
                let p = mesh.positions[t[k] as usize];
                let got = s.body(f, *t, b[0], b[1], b[2], p);
                let want = whole.log_factor(p, 0..whole.octaves).exp();
                assert!((got / want - 1.0).abs() < 1e-5, "{got} {want}");
                assert!(got >= lo && got <= hi);
            }
        }
    }

    #[test]
    fn boulder_factors_have_the_set_spread_in_log() {
        let n = 100_000;
        let f = boulder_factors(n, 0.3, 8);
        let ln: Vec<f64> = f.iter().map(|x| f64::from(*x).ln()).collect();
        let mean = ln.iter().sum::<f64>() / n as f64;
        let sd = (ln.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        eprintln!("{n} boulders: ln factor mean {mean:.4}, sd {sd:.4} (set 0.3)");
        // Four standard errors: 0.3 / sqrt(n) for the mean, 0.3 / sqrt(2 n) for the sd.
        assert!(mean.abs() < 4.0 * 0.3 / (n as f64).sqrt() && (sd - 0.3).abs() < 4.0 * 0.3 / (2.0 * n as f64).sqrt());
        assert_eq!(boulder_factors(10, 0.3, 8), f[..10]);
        assert_ne!(boulder_factors(10, 0.3, 9), f[..10]);
        assert!(boulder_factors(5, 0.0, 1).iter().all(|&x| x == 1.0));
    }
}
