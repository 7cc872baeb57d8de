//! Impact craters: populations drawn from power-law size-frequency distributions, placed
//! uniformly over the surface, and a profile each (bowl, raised rim, ejecta fading outwards,
//! a slightly irregular outline) that displaces the mesh along its normals.
//!
//! Profile over the pre-crater surface, with rho the distance from the centre in the crater's
//! tangent plane over the local rim radius R(theta) = D/2 (1 + wobble(theta)):
//! inside, a parabolic bowl h = -depth + (depth + rim) rho^2 (floor at -depth, rim at +rim);
//! outside, ejecta h = rim rho^-3 (thickness falling as the inverse cube of distance, as
//! measured around lunar and asteroid craters), tapered smoothly to zero between 2 and 3
//! rim radii. Overlapping craters add; each displaces the surface along its own normal.

use glam::Vec3;

use super::config::{CraterPopulation, CratersConfig};
use super::population::{Absolute, Bounds, Cumulative, truncated_power_law};
use crate::geometry::mesh::{FastMap, Mesh};
use crate::hash::{GOLDEN_GAMMA, Rng};

/// Where the ejecta blanket ends, rim radii.
const REACH: f32 = 3.0;

/// One crater, body frame, km.
#[derive(Debug, Clone, PartialEq)]
pub struct Crater {
    pub id: u32,
    /// `large` or `small`.
    pub population: &'static str,
    /// Centre on the pre-crater surface, km.
    pub centre: Vec3,
    /// Local up at the centre (unit).
    pub normal: Vec3,
    pub diameter_km: f32,
    /// Floor below the pre-crater surface, km.
    pub depth_km: f32,
    /// Rim above the pre-crater surface, km.
    pub rim_km: f32,
    /// Outline wobble: amplitude and phase of harmonics 2..=6 of the azimuth.
    wobble: [(f32, f32); 5],
    /// Tangent basis for the azimuth.
    t1: Vec3,
    t2: Vec3,
}

impl Crater {
    /// Radius within which the crater changes the surface, km.
    pub fn reach_km(&self) -> f32 {
        0.5 * self.diameter_km * REACH * 1.35
    }

    /// Height change at `p` (body frame, km) along the local up, km.
    #[inline]
    pub fn height(&self, p: Vec3) -> f32 {
        let v = p - self.centre;
        let up = v.dot(self.normal);
        let flat = v - self.normal * up;
        let r = flat.length();
        let r0 = 0.5 * self.diameter_km;
        // Only the near side of the surface: a thin lobe's far side is not cratered.
        if r > self.reach_km() || up.abs() > r0 * REACH {
            return 0.0;
        }
        let theta = flat.dot(self.t2).atan2(flat.dot(self.t1));
        let wobble: f32 =
            self.wobble.iter().enumerate().map(|(k, (a, ph))| a * ((k as f32 + 2.0) * theta + ph).cos()).sum();
        let rho = r / (r0 * (1.0 + wobble));
        profile(rho, self.depth_km, self.rim_km)
    }
}

/// The radial profile: height over the pre-crater surface at `rho` rim radii, for a floor
/// `depth` under it and a rim `rim` over it.
#[inline]
fn profile(rho: f32, depth: f32, rim: f32) -> f32 {
    if rho < 1.0 {
        -depth + (depth + rim) * rho * rho
    } else if rho < REACH {
        let s = ((rho - 2.0) / (REACH - 2.0)).clamp(0.0, 1.0);
        let taper = 1.0 - s * s * (3.0 - 2.0 * s);
        rim / (rho * rho * rho) * taper
    } else {
        0.0
    }
}

/// The integral of tan^2(slope) over the area a crater of diameter 1 changes (bowl, rim and
/// ejecta; a round outline), for `depth_ratio` and `rim_ratio`: a crater of diameter D adds
/// this times D^2 to the plane's sum of tan^2, which the photometric fold of craters too small
/// to draw takes (`body::unresolved`). In rim radii (R = 1/2, so tan = 2 dh/drho and dA = pi/2
/// rho drho): 2 pi times the integral of (dh/drho)^2 rho drho. The bowl alone gives
/// 2 pi (depth + rim)^2.
pub fn squared_slope_area(depth_ratio: f64, rim_ratio: f64) -> f64 {
    let steps = 30_000;
    let d = f64::from(REACH) / steps as f64;
    let h = |rho: f64| f64::from(profile(rho as f32, depth_ratio as f32, rim_ratio as f32));
    (0..steps)
        .map(|k| {
            let rho = (k as f64 + 0.5) * d;
            let slope = (h(rho + 0.25 * d) - h(rho - 0.25 * d)) / (0.5 * d);
            slope * slope * rho * d
        })
        .sum::<f64>()
        * 2.0
        * std::f64::consts::PI
}

/// Area-weighted random points on a mesh: the face CDF.
pub struct SurfaceSampler {
    cdf: Vec<f64>,
}

impl SurfaceSampler {
    pub fn new(mesh: &Mesh) -> Self {
        let mut acc = 0.0;
        let cdf = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.positions[i as usize].as_dvec3());
                acc += 0.5 * (b - a).cross(c - a).length();
                acc
            })
            .collect();
        SurfaceSampler { cdf }
    }

    /// A point uniform over the area, and the interpolated unit vertex normal there.
    pub fn sample(&self, mesh: &Mesh, rng: &mut Rng) -> (Vec3, Vec3) {
        let (p, n, _) = self.sample_on_face(mesh, rng);
        (p, n)
    }

    /// [`Self::sample`], and the face the point lies on.
    pub fn sample_on_face(&self, mesh: &Mesh, rng: &mut Rng) -> (Vec3, Vec3, usize) {
        let total = *self.cdf.last().unwrap_or(&0.0);
        let x = rng.unit() * total;
        let f = self.cdf.partition_point(|&c| c <= x).min(self.cdf.len() - 1);
        let t = mesh.triangles[f];
        let (mut u, mut v) = (rng.unit() as f32, rng.unit() as f32);
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        let w = 1.0 - u - v;
        let [a, b, c] = t.map(|i| i as usize);
        let p = mesh.positions[a] * w + mesh.positions[b] * u + mesh.positions[c] * v;
        let n = (mesh.normals[a] * w + mesh.normals[b] * u + mesh.normals[c] * v).normalize_or(mesh.face_normal(f));
        (p, n, f)
    }
}

/// The craters of both populations, largest population first, on the `base` surface (before
/// any displacement): a counted population's sizes are fractions of the bounding radius, an
/// absolute one's follow from its density on the body's area, between its smallest size (or
/// the camera's floor, `refine.crater_min_px` pixels) and its largest (or the model's
/// resolution). Either thins out across the model's resolution (`body::scale`).
pub fn generate(base: &Mesh, cfg: &CratersConfig, bounds: &Bounds, min_px: f64, seed: u64) -> Vec<Crater> {
    let sampler = SurfaceSampler::new(base);
    let mut out = Vec::new();
    for (name, pop, salt) in [("large", &cfg.large, 1u64), ("small", &cfg.small, 2u64)] {
        let stream = seed ^ salt.wrapping_mul(GOLDEN_GAMMA);
        let mut rng = Rng::new(stream);
        let (count, sizes) = match absolute(pop, bounds, min_px) {
            Some(a) => (a.count, Sizes::Absolute(a.drawn)),
            None => (pop.count, Sizes::Fractions(pop.diameter[0], pop.diameter[1], bounds.radius_km)),
        };
        for k in 0..count {
            let d = match sizes {
                Sizes::Fractions(lo, hi, r) => truncated_power_law(&mut rng, lo, hi, pop.slope) as f32 * r,
                Sizes::Absolute([lo, hi]) => truncated_power_law(&mut rng, lo, hi, pop.slope) as f32,
            };
            let crater = one(base, &sampler, &mut rng, name, pop, d, out.len() as u32);
            if bounds.cut.is_none_or(|c| c.keeps(d, stream, u64::from(k))) {
                out.push(crater);
            }
        }
    }
    out
}

/// Where a population's diameters come from: fractions of the radius (lo, hi, radius km), or
/// the absolute range drawn, km.
#[derive(Clone, Copy)]
enum Sizes {
    Fractions(f64, f64, f32),
    Absolute([f64; 2]),
}

/// Most craters an absolute population draws: past it the camera's floor rises (and the
/// craters under it fold into the photometry).
pub const MAX_DRAWN_CRATERS: f64 = 200_000.0;

/// The absolute population of `pop` on the body (None for a counted one): craters under
/// `min_px` pixels at the closest range are not drawn.
pub fn absolute(pop: &CraterPopulation, bounds: &Bounds, min_px: f64) -> Option<Absolute> {
    (pop.density_km2 > 0.0).then(|| {
        let law = Cumulative {
            density_km2: pop.density_km2,
            reference_km: pop.reference_diameter_m * 1e-3,
            slope: pop.slope,
        };
        Absolute::new(law, pop.diameter_m.map(|m| m * 1e-3), bounds, min_px, MAX_DRAWN_CRATERS)
    })
}

fn one(
    base: &Mesh,
    s: &SurfaceSampler,
    rng: &mut Rng,
    name: &'static str,
    pop: &CraterPopulation,
    d: f32,
    id: u32,
) -> Crater {
    let (centre, normal) = s.sample(base, rng);
    let (t1, t2) = normal.any_orthonormal_pair();
    let wobble = std::array::from_fn(|k| {
        // Higher harmonics weaker, so the outline is irregular but still round.
        let a = pop.irregularity as f32 * rng.range(0.3, 1.0) as f32 / (k as f32 + 1.0);
        (a, rng.range(0.0, std::f64::consts::TAU) as f32)
    });
    Crater {
        id,
        population: name,
        centre,
        normal,
        diameter_km: d,
        depth_km: pop.depth_ratio as f32 * d,
        rim_km: pop.rim_ratio as f32 * d,
        wobble,
        t1,
        t2,
    }
}

/// Grid cell -> indices of the craters listed there.
type CellMap = FastMap<(i32, i32, i32), Vec<u32>>;

/// The craters with a spatial index: which craters can touch a point.
pub struct CraterField {
    pub craters: Vec<Crater>,
    /// Per population (cell size, cell -> crater indices); a crater is listed in every cell
    /// its reach box overlaps, so a point looks in one cell per population.
    grids: Vec<(f32, CellMap)>,
}

impl CraterField {
    pub fn new(craters: Vec<Crater>) -> Self {
        let mut grids = Vec::new();
        for pop in ["large", "small"] {
            let members: Vec<u32> =
                (0..craters.len() as u32).filter(|&i| craters[i as usize].population == pop).collect();
            let Some(cell) = members.iter().map(|&i| craters[i as usize].reach_km()).reduce(f32::max) else { continue };
            let cell = 2.0 * cell;
            let mut map = CellMap::default();
            for &i in &members {
                let c = &craters[i as usize];
                let (lo, hi) =
                    (key(c.centre - Vec3::splat(c.reach_km()), cell), key(c.centre + Vec3::splat(c.reach_km()), cell));
                for x in lo.0..=hi.0 {
                    for y in lo.1..=hi.1 {
                        for z in lo.2..=hi.2 {
                            map.entry((x, y, z)).or_default().push(i);
                        }
                    }
                }
            }
            grids.push((cell, map));
        }
        CraterField { craters, grids }
    }

    /// Indices of the craters whose reach may include `p`.
    fn near(&self, p: Vec3) -> impl Iterator<Item = u32> + '_ {
        self.grids.iter().flat_map(move |(cell, map)| map.get(&key(p, *cell)).into_iter().flatten().copied())
    }

    /// Summed height change at `p`, km.
    pub fn height(&self, p: Vec3) -> f32 {
        self.near(p).map(|i| self.craters[i as usize].height(p)).sum()
    }

    /// Summed displacement at `p` (km, body frame): each crater moves the surface along its own
    /// normal, so a crater is a height field over its tangent plane and never folds the mesh
    /// where vertex normals converge (a concave spot pushed down along its normals would).
    pub fn displacement(&self, p: Vec3) -> Vec3 {
        self.near(p).map(|i| &self.craters[i as usize]).map(|c| c.normal * c.height(p)).sum()
    }

    /// Mesh edge length wanted at `p` (km): the finest any crater asks for whose bowl and rim
    /// (1.6 rim radii: beyond, the ejecta is smooth and low) cover `p`, among craters at least
    /// `min_diameter_km` across (smaller ones the camera cannot resolve).
    pub fn target_edge(&self, p: Vec3, min_diameter_km: f32, edges_per_diameter: f32) -> Option<f32> {
        self.near(p)
            .map(|i| &self.craters[i as usize])
            .filter(|c| c.diameter_km >= min_diameter_km && (p - c.centre).length() < 0.8 * c.diameter_km)
            .map(|c| c.diameter_km / edges_per_diameter)
            .reduce(f32::min)
    }
}

fn key(p: Vec3, cell: f32) -> (i32, i32, i32) {
    ((p.x / cell).floor() as i32, (p.y / cell).floor() as i32, (p.z / cell).floor() as i32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes;

    fn flat_crater(d: f32) -> Crater {
        Crater {
            id: 0,
            population: "small",
            centre: Vec3::ZERO,
            normal: Vec3::Z,
            diameter_km: d,
            depth_km: 0.2 * d,
            rim_km: 0.04 * d,
            wobble: [(0.0, 0.0); 5],
            t1: Vec3::X,
            t2: Vec3::Y,
        }
    }

    #[test]
    fn profile_has_floor_rim_and_fading_ejecta() {
        let c = flat_crater(1.0);
        assert!((c.height(Vec3::ZERO) + 0.2).abs() < 1e-6);
        assert!((c.height(Vec3::new(0.5, 0.0, 0.0)) - 0.04).abs() < 1e-6);
        let (e1, e2) = (c.height(Vec3::new(0.75, 0.0, 0.0)), c.height(Vec3::new(1.25, 0.0, 0.0)));
        assert!(e1 > e2 && e2 > 0.0 && e1 < 0.04);
        assert_eq!(c.height(Vec3::new(1.6, 0.0, 0.0)), 0.0);
        // Continuous at the rim and at the end of the blanket.
        assert!((c.height(Vec3::new(0.49999, 0.0, 0.0)) - c.height(Vec3::new(0.50001, 0.0, 0.0))).abs() < 1e-4);
        assert!(c.height(Vec3::new(1.4999, 0.0, 0.0)).abs() < 1e-6);
        // Round without wobble.
        assert!((c.height(Vec3::new(0.2, 0.0, 0.0)) - c.height(Vec3::new(0.0, -0.2, 0.0))).abs() < 1e-6);
    }

    #[test]
    fn the_squared_slope_of_a_crater_is_its_bowls_and_a_little_ejecta() {
        let (q, e) = (0.2, 0.04);
        let bowl = 2.0 * std::f64::consts::PI * (q + e) * (q + e);
        let all = squared_slope_area(q, e);
        println!("crater squared slope area per D^2: {all:.4} (bowl {bowl:.4})");
        assert!(all > bowl && all < 1.1 * bowl, "{all} vs {bowl}");
    }

    #[test]
    fn sizes_follow_the_power_law() {
        let mut rng = Rng::new(11);
        let d: Vec<f64> = (0..100_000).map(|_| truncated_power_law(&mut rng, 1.0, 100.0, 2.0)).collect();
        assert!(d.iter().all(|&x| (1.0..=100.0).contains(&x)));
        // N(>2) / N(>1) = 2^-2 for b = 2 (truncation at 100 changes it by 1e-4).
        let n = |t: f64| d.iter().filter(|&&x| x > t).count() as f64;
        assert!((n(2.0) / n(1.0) - 0.25).abs() < 0.01, "{}", n(2.0) / n(1.0));
        assert!((n(10.0) / n(1.0) - 0.01).abs() < 0.002);
    }

    #[test]
    fn the_field_sums_what_each_crater_gives_and_finds_every_crater() {
        let base = shapes::icosphere(1.0, 5);
        let cfg = CratersConfig {
            large: CraterPopulation { count: 20, diameter: [0.2, 0.5], ..Default::default() },
            small: CraterPopulation { count: 300, diameter: [0.02, 0.05], ..Default::default() },
        };
        let bounds = Bounds::new(&base, None, None);
        let craters = generate(&base, &cfg, &bounds, 6.0, 5);
        assert_eq!(craters.len(), 320);
        assert_eq!(craters, generate(&base, &cfg, &bounds, 6.0, 5));
        assert_ne!(craters, generate(&base, &cfg, &bounds, 6.0, 6));
        let field = CraterField::new(craters.clone());
        for p in base.positions.iter().step_by(7) {
            let brute: f32 = craters.iter().map(|c| c.height(*p)).sum();
            assert!((field.height(*p) - brute).abs() < 1e-6);
        }
        // Centres sit on the unit sphere's facets (within the tessellation's sagitta).
        assert!(craters.iter().all(|c| (c.centre.length() - 1.0).abs() < 2e-3));
    }
}
