//! The sky behind the body: the Hipparcos stars (from the `star-catalog` crate, the catalogue's
//! 41,013 stars of magnitude 8 or brighter), or the PoliMi tool's noise-texture sky.
//!
//! Directions are the catalogue's right ascension and declination (ICRS, epoch J1991.25; no
//! proper motion is applied, which moves the fastest bright stars by a few arcseconds by
//! 2025, nor stellar aberration, up to 20 arcseconds for a spacecraft at 30 km/s), taken in
//! W, which is J2000 when stars are on.
//!
//! Flux is on the renderer's own radiometric scale: the Sun, V = -26.74 at 1 au, gives the
//! solar constant, so a star of magnitude V gives E = E_sun(1 au) * 10^(-0.4 (V + 26.74))
//! W/m^2 (a solar-type spectrum through the same band; B-V colours are not used). In the image
//! a star is a point source of that irradiance spread by the optics' PSF: the sum over pixels
//! of its radiance is E / Omega_px, the pixel solid angle being 1 / (fx fy) sr.

use std::sync::OnceLock;

use glam::{DQuat, DVec3};

use crate::camera::Intrinsics;
use crate::hash::mix64;

/// Apparent V magnitude of the Sun at 1 au.
pub const SUN_V_MAG: f64 = -26.74;

/// A catalogue star.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatalogStar {
    /// Hipparcos number.
    pub hip: u32,
    /// Unit direction, J2000 (= W).
    pub dir: DVec3,
    /// Visual magnitude.
    pub v_mag: f32,
}

/// A star as the camera sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarImage {
    pub hip: u32,
    /// Image position at mid-exposure, px (through the lens model).
    pub u: f64,
    pub v: f64,
    /// Image positions at the exposure's start and end, px (the same as (u, v) unless the
    /// camera turns during the exposure; NaN where the star is then behind the camera).
    pub uv_start: (f64, f64),
    pub uv_end: (f64, f64),
    pub v_mag: f32,
    /// Irradiance at the camera, W/m^2.
    pub irradiance_w_m2: f64,
    /// Unit direction, J2000 (= W).
    pub dir: DVec3,
}

/// Every Hipparcos star of the embedded catalogue, brightest first.
pub fn hipparcos() -> &'static [CatalogStar] {
    static STARS: OnceLock<Vec<CatalogStar>> = OnceLock::new();
    STARS.get_or_init(|| {
        let catalog: star_catalog::Catalog = postcard_catalog();
        let mut stars: Vec<CatalogStar> = catalog
            .iter_stars()
            .map(|s| {
                let v = s.vector();
                CatalogStar { hip: s.id() as u32, dir: DVec3::new(v[0], v[1], v[2]).normalize(), v_mag: s.magnitude() }
            })
            .collect();
        stars.sort_by(|a, b| a.v_mag.total_cmp(&b.v_mag).then(a.hip.cmp(&b.hip)));
        stars
    })
}

fn postcard_catalog() -> star_catalog::Catalog {
    star_catalog::Catalog::load_catalog("hipp_bright", 99.0).expect("the Hipparcos catalogue is embedded in the binary")
}

/// Irradiance of a star of visual magnitude `v_mag`, W/m^2, with `solar_1au` the solar constant.
pub fn irradiance_w_m2(v_mag: f64, solar_1au_w_m2: f64) -> f64 {
    solar_1au_w_m2 * 10f64.powf(-0.4 * (v_mag - SUN_V_MAG))
}

/// The catalogue stars up to `mag_limit` that fall on the image (and a margin of `margin_px`
/// around it, for the PSF's wings), brightest first.
pub fn in_view(k: &Intrinsics, cam_from_w: DQuat, mag_limit: f32, margin_px: f64, solar_1au: f64) -> Vec<StarImage> {
    // Cone that holds the image: the angle of the farthest corner, plus the margin.
    let corners = [(0.0, 0.0), (k.width as f64, 0.0), (0.0, k.height as f64), (k.width as f64, k.height as f64)];
    let half = corners.iter().map(|&(u, v)| k.ray_cam(u - 0.5, v - 0.5).normalize().z.acos()).fold(0.0f64, f64::max)
        + margin_px / k.fx.min(k.fy);
    let cos_half = half.min(std::f64::consts::PI).cos();
    let boresight_w = cam_from_w.inverse() * DVec3::Z;
    let (lo_u, hi_u) = (-0.5 - margin_px, k.width as f64 - 0.5 + margin_px);
    let (lo_v, hi_v) = (-0.5 - margin_px, k.height as f64 - 0.5 + margin_px);
    hipparcos()
        .iter()
        .take_while(|s| s.v_mag <= mag_limit)
        .filter(|s| s.dir.dot(boresight_w) >= cos_half)
        .filter_map(|s| {
            let (u, v) = k.project(cam_from_w * s.dir)?;
            ((lo_u..=hi_u).contains(&u) && (lo_v..=hi_v).contains(&v)).then(|| StarImage {
                hip: s.hip,
                u,
                v,
                uv_start: (u, v),
                uv_end: (u, v),
                v_mag: s.v_mag,
                irradiance_w_m2: irradiance_w_m2(s.v_mag as f64, solar_1au),
                dir: s.dir,
            })
        })
        .collect()
}

/// The PoliMi tool's sky: a noise texture through a colour ramp, so sparse bright specks of
/// random brightness. Radiance (W m^-2 sr^-1) of the sky in direction `dir_w` (unit, W): a
/// hash of the direction quantised to cells of `cell_rad` picks `density` of the cells, each
/// lit at `radiance` times a uniform factor. Deterministic, fixed to the sky (not the image).
pub fn noise_sky(dir_w: DVec3, cell_rad: f64, density: f64, radiance: f64, seed: u64) -> f64 {
    let q = (dir_w / cell_rad).floor();
    let h = mix64(seed ^ mix64((q.x as i64 as u64) ^ mix64((q.y as i64 as u64) ^ mix64(q.z as i64 as u64))));
    let x = (h >> 11) as f64 / (1u64 << 53) as f64;
    if x < density { radiance * (x / density) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::frames::look_at_cam_from_w;

    fn radec(ra_deg: f64, dec_deg: f64) -> DVec3 {
        let (ra, de) = (ra_deg.to_radians(), dec_deg.to_radians());
        DVec3::new(de.cos() * ra.cos(), de.cos() * ra.sin(), de.sin())
    }

    #[test]
    fn the_catalogue_holds_the_bright_stars_where_they_are() {
        let stars = hipparcos();
        // The README's count, and the faintest: V = 8 (to the catalogue's 0.01 mag).
        assert_eq!(stars.len(), 41_013);
        assert_eq!(stars.last().map(|s| s.v_mag), Some(7.99));
        // Sirius (HIP 32349, V -1.44) is the brightest; Betelgeuse (HIP 27989) near RA 88.79,
        // Dec +7.41 (J2000).
        assert_eq!(stars[0].hip, 32349);
        let betelgeuse = stars.iter().find(|s| s.hip == 27989).unwrap();
        assert!(betelgeuse.dir.angle_between(radec(88.7929, 7.4071)).to_degrees() < 0.01);
        assert!((0.3..0.7).contains(&betelgeuse.v_mag));
    }

    #[test]
    fn magnitudes_map_to_irradiance_on_the_solar_scale() {
        assert!((irradiance_w_m2(SUN_V_MAG, 1361.0) - 1361.0).abs() < 1e-9);
        // Five magnitudes are a factor of 100.
        let r = irradiance_w_m2(1.0, 1361.0) / irradiance_w_m2(6.0, 1361.0);
        assert!((r - 100.0).abs() < 1e-9);
        // V = 0: 2.7e-8 W/m^2.
        assert!((irradiance_w_m2(0.0, 1361.0) / 2.74e-8 - 1.0).abs() < 0.01);
    }

    #[test]
    fn stars_in_view_project_where_the_camera_looks() {
        // Looking at Orion's belt (Alnilam, HIP 26311, RA 84.05, Dec -1.20) with a 20 deg field.
        let k = Intrinsics::from_fov(512, 512, 20.0);
        let q = look_at_cam_from_w(-radec(84.0534, -1.2019));
        let seen = in_view(&k, q, 4.0, 0.0, 1361.0);
        let alnilam = seen.iter().find(|s| s.hip == 26311).expect("Alnilam in view");
        assert!((alnilam.u - k.cx).abs() < 0.5 && (alnilam.v - k.cy).abs() < 0.5);
        for hip in [26727, 25930] {
            assert!(seen.iter().any(|s| s.hip == hip), "belt star HIP {hip} missing");
        }
        assert!(seen.iter().all(|s| s.v_mag <= 4.0 && (-0.5..511.5).contains(&s.u)));
        assert!(!seen.iter().any(|s| s.hip == 32349), "Sirius is 27 deg away");
    }
}
