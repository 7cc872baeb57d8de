//! Path tracing with next-event estimation towards the solar disk.
//!
//! At every surface vertex the Sun is sampled directly (one shadow ray to a point drawn
//! uniformly over the disk), then the path continues in a cosine-distributed direction about
//! the shading normal. Russian roulette from the first bounce on keeps a path alive with
//! probability min(1, throughput), so on a dark body (albedo ~0.05) most paths stop after
//! two rays while the expected value is unchanged: that, and sky pixels that never touch the
//! tree, is where the speed comes from. The sky is black.

use std::f32::consts::PI;

use glam::{Vec3, Vec3A};

use super::sampler::PixelSampler;
use crate::accel::Candidates;
use crate::light::sun::SunDisk;
use crate::scene::{Scene, SurfacePoint};

/// Sampler dimension pairs per bounce: Sun disk, bounce direction, roulette.
const PAIRS_PER_BOUNCE: u32 = 3;
/// Pair 0 is the position inside the pixel.
pub const PIXEL_PAIR: u32 = 0;

/// A direction about `n` with density cos(theta) / pi.
#[inline]
fn cosine_direction(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
    let (t1, t2) = n.any_orthonormal_pair();
    (t1 * (r * c) + t2 * (r * s) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

/// Radiance (W m^-2 sr^-1) arriving along `-dir` from the first surface hit `first`, which
/// the camera ray with unit direction `dir` met. `sampler` and `index` pick the sample;
/// `rays` counts the shadow and bounce rays traced. The first shadow ray is tested against
/// `first_shadow`, the candidates gathered for all first shadow rays of the pixel.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn path_radiance(
    scene: &Scene,
    sun: &SunDisk,
    first: SurfacePoint,
    first_shadow: &Candidates,
    dir: Vec3,
    sampler: &PixelSampler,
    index: u32,
    max_bounces: u32,
    rays: &mut u64,
) -> f32 {
    let sun_power = sun.radiance * sun.solid_angle_sr;
    let mut radiance = 0.0f32;
    let mut throughput = 1.0f32;
    let mut sp = first;
    let mut wo = -dir;
    for bounce in 0..=max_bounces {
        let pair = 1 + PAIRS_PER_BOUNCE * bounce;
        let mu = sp.n_shade.dot(wo).max(0.0);
        let leave = Vec3A::from(sp.p + sp.n_geom * scene.ray_offset_km);

        let (u1, u2) = sampler.get_2d(index, pair);
        let wi = sun.sample(u1, u2);
        let mu0 = sp.n_shade.dot(wi);
        if mu0 > 0.0 && sp.n_geom.dot(wi) > 0.0 && {
            *rays += 1;
            let blocked = if bounce == 0 {
                scene.occluded_in(first_shadow, leave, wi.into(), 0.0, f32::INFINITY)
            } else {
                scene.occluded(leave, wi.into(), 0.0, f32::INFINITY)
            };
            !blocked
        } {
            radiance += throughput * sun_power * scene.photometry.reflectance(mu0, mu, wi.dot(wo));
        }
        if bounce == max_bounces {
            break;
        }

        let (u3, u4) = sampler.get_2d(index, pair + 1);
        let wi = cosine_direction(sp.n_shade, u3, u4);
        if sp.n_geom.dot(wi) <= 0.0 {
            break;
        }
        // brdf * cos / pdf with pdf = cos / pi; capped where the law would return more light
        // than arrives from wi (photometry::energy).
        let mu_i = sp.n_shade.dot(wi);
        throughput *= PI * scene.photometry.brdf(mu_i, mu, wi.dot(wo)) * scene.bounce_scale.at(mu_i);
        let survive = throughput.min(1.0);
        if survive.is_nan() || survive <= 0.0 || sampler.get_1d(index, pair + 2) >= survive {
            break;
        }
        throughput /= survive;
        *rays += 1;
        match scene.intersect(leave, wi.into(), 0.0, f32::INFINITY) {
            Some((_, next)) => {
                sp = next;
                wo = -wi;
            }
            None => break,
        }
    }
    radiance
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
}
