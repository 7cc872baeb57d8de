//! The Sun as a disk of its true angular size at its distance.
//!
//! The disk has the Sun's constant radiance; its irradiance then falls as 1/r^2 by geometry
//! alone: a uniform disk of radiance L and angular radius theta gives pi L sin^2(theta) on a
//! plane facing it, and sin(theta) = R_sun / r. L is chosen so that this is the solar constant
//! at 1 au. The direction is taken from the body centre for every surface point: the parallax
//! across a 10 km body at 0.01 au is 7e-6 rad, a thousandth of the disk's angular radius.

use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};

use crate::geometry::frames::AU_KM;

/// Nominal solar radius (IAU 2015 Resolution B3), km.
pub const SUN_RADIUS_KM: f64 = 695_700.0;
/// Total solar irradiance at 1 au, W/m^2.
pub const SOLAR_CONSTANT_W_M2: f64 = 1361.0;

/// The Sun seen from the body for one frame.
#[derive(Debug, Clone, Copy)]
pub struct SunDisk {
    /// Unit vector from the body centre to the Sun centre, body frame.
    pub dir: Vec3,
    /// Two unit vectors completing `dir` to a right-handed frame (for sampling the cone).
    t1: Vec3,
    t2: Vec3,
    /// 1 - cos(angular radius), kept apart from cos because it is ~1e-5 at 1 au.
    one_minus_cos: f32,
    /// Solid angle of the disk, sr.
    pub solid_angle_sr: f32,
    /// Radiance of the disk, W m^-2 sr^-1 (band-integrated, the same everywhere on the disk).
    pub radiance: f32,
    /// Distance body centre -> Sun centre, km.
    pub distance_km: f64,
    /// Radius of the Sun, km.
    pub radius_km: f64,
}

impl SunDisk {
    /// The Sun at `sun_body_km` (body frame, km) with `irradiance_1au_w_m2` at 1 au.
    pub fn new(sun_body_km: DVec3, radius_km: f64, irradiance_1au_w_m2: f64) -> Self {
        let distance_km = sun_body_km.length();
        let dir = sun_body_km / distance_km;
        let sin_1au = radius_km / AU_KM;
        let radiance = irradiance_1au_w_m2 / (std::f64::consts::PI * sin_1au * sin_1au);
        let half_angle = (radius_km / distance_km).min(1.0).asin();
        // 1 - cos(x) = 2 sin^2(x/2): no cancellation for the tiny disk.
        let one_minus_cos = 2.0 * (0.5 * half_angle).sin().powi(2);
        let dir32 = dir.as_vec3();
        let (t1, t2) = dir32.any_orthonormal_pair();
        SunDisk {
            dir: dir32,
            t1,
            t2,
            one_minus_cos: one_minus_cos as f32,
            solid_angle_sr: (2.0 * std::f64::consts::PI * one_minus_cos) as f32,
            radiance: radiance as f32,
            distance_km,
            radius_km,
        }
    }

    /// Irradiance on a plane facing the Sun at the body, W/m^2 (= solar constant * (1 au / r)^2).
    pub fn irradiance_w_m2(&self) -> f64 {
        let sin = self.radius_km / self.distance_km;
        // Exact for a uniform disk; written through sin^2 as in the module comment.
        std::f64::consts::PI * self.radiance as f64 * sin * sin
    }

    /// Angular radius of the disk, rad.
    pub fn half_angle_rad(&self) -> f32 {
        (self.radius_km / self.distance_km).min(1.0).asin() as f32
    }

    /// A direction drawn uniformly (in solid angle) over the disk from (u1, u2) in [0, 1)^2;
    /// the estimator of the incident light is then `radiance * solid_angle_sr` per sample.
    #[inline]
    pub fn sample(&self, u1: f32, u2: f32) -> Vec3 {
        let x = u1 * self.one_minus_cos; // 1 - cos(theta), uniform in solid angle
        let cos_t = 1.0 - x;
        let sin_t = (x * (2.0 - x)).max(0.0).sqrt();
        let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
        (self.dir * cos_t + self.t1 * (sin_t * c) + self.t2 * (sin_t * s)).normalize()
    }
}

/// The scenario's `sun` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SunConfig {
    /// Radius of the Sun, km.
    pub radius_km: f64,
    /// Irradiance at 1 au, W/m^2.
    pub irradiance_1au_w_m2: f64,
}

impl Default for SunConfig {
    fn default() -> Self {
        SunConfig { radius_km: SUN_RADIUS_KM, irradiance_1au_w_m2: SOLAR_CONSTANT_W_M2 }
    }
}

impl SunConfig {
    /// The Sun of a frame, at `sun_body_km` (body frame, km).
    pub fn disk(&self, sun_body_km: DVec3) -> SunDisk {
        SunDisk::new(sun_body_km, self.radius_km, self.irradiance_1au_w_m2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn irradiance_falls_as_inverse_square_from_the_solar_constant() {
        let at_1au = SunDisk::new(DVec3::new(AU_KM, 0.0, 0.0), SUN_RADIUS_KM, SOLAR_CONSTANT_W_M2);
        assert!((at_1au.irradiance_w_m2() / 1361.0 - 1.0).abs() < 1e-6);
        let at_3au = SunDisk::new(DVec3::new(0.0, 3.0 * AU_KM, 0.0), SUN_RADIUS_KM, SOLAR_CONSTANT_W_M2);
        assert!((at_3au.irradiance_w_m2() * 9.0 / 1361.0 - 1.0).abs() < 1e-6);
        // Angular radius 0.2665 deg at 1 au: solid angle 2 pi (1 - cos) = 6.7943e-5 sr.
        assert!((at_1au.solid_angle_sr / 6.7943e-5 - 1.0).abs() < 1e-4, "{}", at_1au.solid_angle_sr);
    }

    #[test]
    fn the_sampled_estimate_of_normal_irradiance_matches() {
        // Monte Carlo of E = integral of L cos over the disk, on a plane facing the Sun.
        let sun =
            SunDisk::new(DVec3::new(0.3, -0.5, 0.8).normalize() * 0.5 * AU_KM, SUN_RADIUS_KM, SOLAR_CONSTANT_W_M2);
        let n = 64;
        let mut e = 0.0f64;
        let mut max_angle = 0.0f32;
        for i in 0..n {
            for j in 0..n {
                let d = sun.sample((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                e += (sun.radiance * sun.solid_angle_sr * d.dot(sun.dir)) as f64;
                max_angle = max_angle.max(d.angle_between(sun.dir));
            }
        }
        e /= (n * n) as f64;
        assert!((e / (1361.0 * 4.0) - 1.0).abs() < 1e-4, "{e}");
        // Samples stay within the disk (0.533 deg at 0.5 au) and reach its edge.
        let radius = (SUN_RADIUS_KM / (0.5 * AU_KM)).asin() as f32;
        assert!(max_angle <= radius * 1.001 && max_angle > radius * 0.98, "{max_angle} vs {radius}");
    }

    /// `((1 - cos theta) / (1 - cos theta_sun), phi / 2 pi)` of `d` about the Sun's centre:
    /// uniform on the unit square for a sampler uniform over the disk in solid angle. The
    /// angle comes from atan2(|d x dir|, d . dir), exact near the centre in f32 where
    /// 1 - d . dir would be rounding noise.
    fn disk_coordinates(sun: &SunDisk, d: Vec3) -> (f64, f64) {
        let theta = f64::from(d.cross(sun.dir).length()).atan2(f64::from(d.dot(sun.dir)));
        let radius = f64::from(sun.half_angle_rad());
        let x = (0.5 * theta).sin().powi(2) / (0.5 * radius).sin().powi(2);
        // f32 directions put the disk's edge ~1e-4 (in x) off: fold that back, keep real misses.
        let x = if (1.0..1.001).contains(&x) { 1.0 - 1e-9 } else { x };
        let phi = f64::from(d.dot(sun.t2)).atan2(f64::from(d.dot(sun.t1))).rem_euclid(std::f64::consts::TAU);
        (x, phi / std::f64::consts::TAU)
    }

    #[test]
    fn disk_samples_are_uniform_in_solid_angle_by_chi_square() {
        // At 1 au (0.27 deg) and from 2 solar radii (30 deg), where f32 rounding hides nothing.
        for distance_km in [AU_KM, 2.0 * SUN_RADIUS_KM] {
            let sun = SunDisk::new(DVec3::new(0.3, -0.5, 0.8).normalize() * distance_km, SUN_RADIUS_KM, 1361.0);
            let draws = || (0..400_000).map(|i| crate::hash::chi_square::uniform_pair(5, i));
            let points = draws().map(|(u1, u2)| disk_coordinates(&sun, sun.sample(u1, u2)));
            let r = crate::hash::chi_square::test(points, 16, 16, |_, _| 1.0);
            eprintln!("solar disk at {distance_km:.3e} km: {r:?}");
            assert!(r.p_value > 1e-3, "{r:?}");
            // Uniform in angle instead of in 1 - cos: crowds the centre, fails.
            let by_angle = |u1: f32, u2: f32| {
                let t = u1 * sun.half_angle_rad();
                let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
                (sun.dir * t.cos() + sun.t1 * (t.sin() * c) + sun.t2 * (t.sin() * s)).normalize()
            };
            let bad = crate::hash::chi_square::test(
                draws().map(|(u1, u2)| disk_coordinates(&sun, by_angle(u1, u2))),
                16,
                16,
                |_, _| 1.0,
            );
            assert!(bad.p_value < 1e-12, "{bad:?}");
        }
    }
}
