//! Path tracing with next-event estimation towards the solar disk.
//!
//! At every surface vertex the Sun is sampled directly (one shadow ray to a point drawn
//! uniformly over the disk), then the path continues in a cosine-distributed direction about
//! the shading normal. Without a coma the sky is black. With a coma ([`crate::coma`]) every
//! sunlit vertex gets the sunlight the coma lets through, every bounce segment its
//! transmittance, and a bounce ray that leaves the body (traced to a miss, or above the face's
//! horizon) gathers the coma's radiance along it: comet shine, the night side's only light.
//!
//! Russian roulette: the first bounce is always traced; from the second on a path survives
//! with probability min(1, throughput) (pbrt-v4's rule). Chosen by measured error at equal
//! time (`regolith bench --equal-error`, Lambertian Bennu 512 x 512, 16 bounces): roulette
//! from the first bounce (survival = albedo there, so weights of 1/albedo on the rare bounce
//! rays that find lit terrain) took 3.8 CPU-s to 0.5 % RMS at albedo 0.18, sparing the first
//! bounce 1.2 CPU-s; at albedo 0.05, 1.2 CPU-s against 0.6. Never rouletting, or sparing the
//! first two bounces, measured the same as sparing one (within 5 %). The first bounce is where shadowed terrain lit by its
//! surroundings gets its light, and a camera sample's own rays are cheap (per-pixel culling),
//! so a bounce ray per sample costs less than the noise its roulette made.
//!
//! Adaptive sampling (a per-pixel stop rule on the samples' own variance) was measured and
//! left out: on Bennu at 512 x 512 it reached no error sooner than the same mean sample count
//! everywhere (a 4 % target: 0.30 % RMS in 2.03 CPU-s at 23.6 mean spp; fixed 16 and 32 spp
//! 0.36 % in 1.55 s, 0.22 % in 2.84 s), and tightening the target barely lowered the error
//! (0.30, 0.29, 0.28 % at 4, 2, 1 %): the scattered light is heavy-tailed (rare bounce rays
//! that find sunlit terrain), so a pixel whose first samples missed them looks converged.
use std::f32::consts::PI;

use glam::{Vec3, Vec3A};

use super::coma_light::{ComaLight, ComaSample};
use super::sampler::PixelSampler;
use crate::accel::Candidates;
use crate::accel::sun_grid::SunGrid;
use crate::coma::jets::JetInterval;
use crate::light::sun::SunDisk;
use crate::scene::{Scene, SurfacePoint};

/// Pair 0 is the position inside the pixel, pair 1 the point on the solar disk seen from the
/// first hit (both of the camera sample).
pub const PIXEL_PAIR: u32 = 0;
const FIRST_SUN_PAIR: u32 = 1;
/// Pairs of each bounce in the bounce sampler: direction, roulette, Sun disk at the next hit.
const PAIRS_PER_BOUNCE: u32 = 3;
const FIRST_BOUNCE_PAIR: u32 = 2;
/// Pairs of bounce `b`'s comet-shine estimate, `SHINE_PAIR + 2 b` (the point along the
/// escaping ray) and the next (the point on the solar disk its shadow ray aims at): above
/// every bounce's pairs (1024 bounces reach 0xc02) and below the camera sample's coma pairs.
const SHINE_PAIR: u32 = 0x4000;

/// A direction about `n` with density cos(theta) / pi.
#[inline]
fn cosine_direction(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
    let (t1, t2) = n.any_orthonormal_pair();
    (t1 * (r * c) + t2 * (r * s) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

/// How far above a horizon (in its sine) a ray must point to be known to escape: the rounding
/// of the facet normal and the direction in f32, a few parts in 10^7, with room to spare; the
/// brute-force tests of `accel::horizon` cast their rays from 10^-6 above it.
const ESCAPE_MARGIN: f32 = 2e-6;

/// What a shadow ray is tested against: all its exact, they differ in cost.
#[derive(Clone, Copy)]
pub enum Shadow<'a> {
    /// Candidates gathered for the pixel's first shadow rays.
    Listed(&'a Candidates),
    /// The frame's grid across the Sun's direction (the trees for an origin off it).
    Grid(&'a SunGrid),
    /// The full trees.
    Trees,
}

impl Shadow<'_> {
    #[inline]
    pub(super) fn occluded(self, scene: &Scene, origin: Vec3A, dir: Vec3A) -> bool {
        match self {
            Shadow::Listed(c) => scene.occluded_in(c, origin, dir, 0.0, f32::INFINITY),
            Shadow::Grid(g) => g
                .occluded(&scene.accel, origin, dir, 0.0, f32::INFINITY)
                .unwrap_or_else(|| scene.occluded(origin, dir, 0.0, f32::INFINITY)),
            Shadow::Trees => scene.occluded(origin, dir, 0.0, f32::INFINITY),
        }
    }
}

/// Where a camera sample's paths draw their numbers: the camera sample's own sampler and
/// index (pixel position, first Sun point), and the bounce sampler, which has `split` points
/// per camera sample (`split` x spp in all), so the pixel's first-bounce directions are one
/// stratified set of that many points.
pub struct PathSamples<'a> {
    pub camera: &'a PixelSampler,
    pub index: u32,
    pub bounce: &'a PixelSampler,
    pub split: u32,
}

/// Radiance (W m^-2 sr^-1) arriving along `-dir` from the first surface hit `first`, which
/// the camera ray with unit direction `dir` met. `rays` counts the shadow and bounce rays
/// traced. The first shadow ray is tested against `first_shadow`, later ones against `shadow`
/// (the frame's grid when it has one).
///
/// The first hit sends `samples.split` bounce rays (their mean is the estimate): the direct
/// light of a camera sample is cheap (per-pixel culling) and its noise small, while the light
/// scattered in from the surroundings is what the noise is made of. Measured on Bennu
/// (`bench --equal-error --first-bounce-rays`): 2 or 4 reach 0.2-0.3 % RMS ~20 % sooner, 1 %
/// and 0.5 % no sooner, so the default is 1.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn path_radiance(
    scene: &Scene,
    sun: &SunDisk,
    first: SurfacePoint,
    first_shadow: Shadow,
    shadow: Shadow,
    dir: Vec3,
    samples: &PathSamples,
    max_bounces: u32,
    coma: Option<&ComaLight>,
    jets: &mut Vec<JetInterval>,
    rays: &mut u64,
) -> f32 {
    let wo = -dir;
    let (u1, u2) = samples.camera.get_2d(samples.index, FIRST_SUN_PAIR);
    let mut radiance = direct(scene, sun, &first, wo, u1, u2, first_shadow, rays);
    if max_bounces == 0 {
        return radiance;
    }
    let mut scattered = 0.0f32;
    for j in 0..samples.split {
        let index = samples.index * samples.split + j;
        let bounce = samples.bounce;
        scattered += scattered_path(scene, sun, first, wo, shadow, bounce, index, max_bounces, coma, jets, rays);
    }
    radiance += scattered / samples.split as f32;
    radiance
}

/// Sunlight reflected at `sp` towards `wo` through one shadow ray to the disk point (u1, u2),
/// tested against `shadow`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn direct(
    scene: &Scene,
    sun: &SunDisk,
    sp: &SurfacePoint,
    wo: Vec3,
    u1: f32,
    u2: f32,
    shadow: Shadow,
    rays: &mut u64,
) -> f32 {
    let wi = sun.sample(u1, u2);
    let mu0 = sp.n_shade.dot(wi);
    if !(mu0 > 0.0 && sp.n_geom.dot(wi) > 0.0) {
        return 0.0;
    }
    *rays += 1;
    let leave = Vec3A::from(sp.p + sp.n_geom * scene.ray_offset_km);
    if shadow.occluded(scene, leave, wi.into()) {
        return 0.0;
    }
    let mu = sp.n_shade.dot(wo).max(0.0);
    let reflected =
        sun.radiance * sun.solid_angle_sr * scene.photometry.reflectance_with(sp.albedo, mu0, mu, wi.dot(wo));
    match &scene.coma {
        None => reflected,
        // The sunlight the coma lets through to the point.
        Some(coma) => reflected * coma.transmittance(sp.p.as_dvec3(), wi.as_dvec3(), 0.0, f64::INFINITY) as f32,
    }
}

/// Light scattered at `first` towards `wo` from the surroundings: one path of up to
/// `max_bounces` bounces with next-event estimation at each hit (shadow rays against
/// `shadow`), its numbers from `sampler` at `index`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn scattered_path(
    scene: &Scene,
    sun: &SunDisk,
    first: SurfacePoint,
    wo: Vec3,
    shadow: Shadow,
    sampler: &PixelSampler,
    index: u32,
    max_bounces: u32,
    coma: Option<&ComaLight>,
    jets: &mut Vec<JetInterval>,
    rays: &mut u64,
) -> f32 {
    let shine = coma.filter(|c| c.coma().comet_shine);
    let mut radiance = 0.0f32;
    let mut throughput = 1.0f32;
    let mut sp = first;
    let mut wo = wo;
    for bounce in 0..max_bounces {
        let pair = FIRST_BOUNCE_PAIR + PAIRS_PER_BOUNCE * bounce;
        let (u3, u4) = sampler.get_2d(index, pair);
        let wi = cosine_direction(sp.n_shade, u3, u4);
        // Below the facet, or above the face's horizon where nothing can be met: the ray
        // ends here without a traversal (gathering the coma's light, with comet shine).
        let elevation = sp.n_geom.dot(wi);
        let escapes = elevation > sp.horizon + ESCAPE_MARGIN;
        if elevation <= 0.0 || (escapes && shine.is_none()) {
            break;
        }
        // brdf * cos / pdf with pdf = cos / pi; capped where the law, at this point's albedo,
        // would return more light than arrives from wi (photometry::energy).
        let mu = sp.n_shade.dot(wo).max(0.0);
        let mu_i = sp.n_shade.dot(wi);
        let brdf = scene.photometry.brdf_with(sp.albedo, mu_i, mu, wi.dot(wo));
        throughput *= PI * brdf * scene.bounce_scale.at_albedo(mu_i, sp.albedo);
        let leave = Vec3A::from(sp.p + sp.n_geom * scene.ray_offset_km);
        if escapes && let Some(light) = shine {
            // The path ends whatever roulette would say: no roulette, no added noise.
            radiance += throughput * coma_radiance(light, leave, wi, sampler, index, bounce, jets, rays);
            break;
        }
        let survive = if bounce == 0 { 1.0 } else { throughput.min(1.0) };
        if survive.is_nan() || survive <= 0.0 || (survive < 1.0 && sampler.get_1d(index, pair + 1) >= survive) {
            break;
        }
        throughput /= survive;
        *rays += 1;
        match scene.intersect(leave, wi.into(), 0.0, f32::INFINITY) {
            Some((t, next)) => {
                if let Some(coma) = &scene.coma {
                    throughput *= coma.transmittance(Vec3::from(leave).as_dvec3(), wi.as_dvec3(), 0.0, t as f64) as f32;
                }
                sp = next;
                wo = -wi;
            }
            None => {
                if let Some(light) = shine {
                    radiance += throughput * coma_radiance(light, leave, wi, sampler, index, bounce, jets, rays);
                }
                break;
            }
        }
        let (u1, u2) = sampler.get_2d(index, pair + 2);
        radiance += throughput * direct(scene, sun, &sp, wo, u1, u2, shadow, rays);
    }
    radiance
}

/// The coma's radiance (W m^-2 sr^-1) arriving at `leave` (body frame, km) along `-wi`, from
/// the dust along the ray `leave + s wi` to infinity: [`ComaLight::ray_if`]'s one-sample
/// estimate of its I/F (and [`ComaLight::jets_ray_if`]'s with jets; `jets` is scratch), times
/// F / pi. Its numbers are bounce `bounce`'s shine pairs of
/// `sampler` at `index`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn coma_radiance(
    light: &ComaLight,
    leave: Vec3A,
    wi: Vec3,
    sampler: &PixelSampler,
    index: u32,
    bounce: u32,
    jets: &mut Vec<JetInterval>,
    rays: &mut u64,
) -> f32 {
    let pair = SHINE_PAIR + 2 * bounce;
    let (u, _) = sampler.get_2d(index, pair);
    let (u1, u2) = sampler.get_2d(index, pair + 1);
    let sample = ComaSample { u, u1, u2 };
    let origin = light.origin(Vec3::from(leave).as_dvec3());
    let d = wi.as_dvec3().normalize();
    let mut i_f = light.ray_if(&origin, d, f64::INFINITY, sample, rays);
    if !light.coma().jets.is_empty() {
        // The jets' light too (the same numbers: each estimate is exact in expectation alone).
        i_f += light.jets_ray_if(&origin, d, f64::INFINITY, sample, rays, jets);
    }
    (i_f * super::irradiance(light.sun()) / std::f64::consts::PI) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_directions_have_mean_cosine_two_thirds() {
        let n = Vec3::new(0.2, -0.4, 0.9).normalize();
        let k = 128;
        let mut mean = 0.0f64;
        for i in 0..k {
            for j in 0..k {
                let d = cosine_direction(n, (i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32);
                assert!(d.dot(n) >= 0.0);
                mean += d.dot(n) as f64;
            }
        }
        mean /= (k * k) as f64;
        assert!((mean - 2.0 / 3.0).abs() < 1e-3, "{mean}");
    }

    /// `(cos theta, phi / 2 pi)` of `d` about `n`, azimuth from `n`'s own tangent frame.
    fn polar(n: Vec3, d: Vec3) -> (f64, f64) {
        let (t1, t2) = n.any_orthonormal_pair();
        let phi = f64::from(d.dot(t2)).atan2(f64::from(d.dot(t1))).rem_euclid(std::f64::consts::TAU);
        (f64::from(d.dot(n)), phi / std::f64::consts::TAU)
    }

    #[test]
    fn cosine_directions_follow_the_cosine_density_by_chi_square() {
        // Density cos(theta) / pi per sr is 2 cos(theta) per unit of (cos theta, phi / 2 pi).
        let cosine_density = |c: f64, _: f64| 2.0 * c;
        let n = Vec3::new(0.3, 0.8, -0.52).normalize();
        let samples = 1_000_000;
        let draws = || (0..samples).map(|i| crate::hash::chi_square::uniform_pair(11, i));
        let r = crate::hash::chi_square::test(
            draws().map(|(u1, u2)| polar(n, cosine_direction(n, u1, u2))),
            16,
            32,
            cosine_density,
        );
        eprintln!("cosine_direction against cos / pi: {r:?}");
        assert!(r.p_value > 1e-3, "{r:?}");
        // A uniform-hemisphere sampler (cos theta = u1) put in its place fails.
        let uniform = |u1: f32, u2: f32| {
            let s = (1.0 - u1 * u1).max(0.0).sqrt();
            let (sp, cp) = (std::f32::consts::TAU * u2).sin_cos();
            let (t1, t2) = n.any_orthonormal_pair();
            t1 * (s * cp) + t2 * (s * sp) + n * u1
        };
        let bad =
            crate::hash::chi_square::test(draws().map(|(u1, u2)| polar(n, uniform(u1, u2))), 16, 32, cosine_density);
        eprintln!("uniform hemisphere against cos / pi: {bad:?}");
        assert!(bad.p_value < 1e-12, "{bad:?}");
    }
}
