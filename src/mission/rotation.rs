//! Body attitude: an IAU-style rotation model (pole right ascension and declination, prime
//! meridian W = W0 + W1 d + W2 d^2, d in days past an epoch, TDB), or the phase fixed by a
//! product's own sub-spacecraft point given the pole.
//!
//! The IAU convention (Archinal et al. 2011, Celest. Mech. Dyn. Astr. 109, 101):
//! `body_from_j2000 = R3(W) R1(90 deg - dec) R3(90 deg + ra)`, with R1/R3 the frame rotations
//! about x/z. J2000 here is the ICRF-aligned EME2000 frame, as SPICE's `J2000`.

use glam::{DMat3, DVec3};

/// Seconds per day.
const DAY_S: f64 = 86_400.0;

/// A rotation model (a closed set of presets, or the user's own numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct RotationModel {
    pub name: String,
    /// Pole, J2000, deg (constant: the presets' bodies precess too slowly to matter here).
    pub pole_ra_deg: f64,
    pub pole_dec_deg: f64,
    /// Prime meridian at the epoch, deg; rate, deg/day; quadratic term, deg/day^2.
    pub w0_deg: f64,
    pub w1_deg_per_day: f64,
    pub w2_deg_per_day2: f64,
    /// Epoch of W0, seconds past J2000 TDB.
    pub epoch_et_s: f64,
    /// Where the numbers come from.
    pub source: &'static str,
}

/// The presets, by body: `67p`, `eros`, `bennu`, `ryugu`, `itokawa`.
pub const PRESETS: &[&str] = &["67p", "eros", "bennu", "ryugu", "itokawa"];

impl RotationModel {
    /// A preset by name (case-insensitive; `67p`, `eros`, `bennu`, `ryugu`, `itokawa`).
    pub fn preset(name: &str) -> Option<RotationModel> {
        let m = |name: &str, ra, dec, w0, w1, w2, epoch, source| RotationModel {
            name: name.into(),
            pole_ra_deg: ra,
            pole_dec_deg: dec,
            w0_deg: w0,
            w1_deg_per_day: w1,
            w2_deg_per_day2: w2,
            epoch_et_s: epoch,
            source,
        };
        Some(match name.to_ascii_lowercase().as_str() {
            // Pole: Preusker et al. 2015 (A&A 583, A33), SHAP4S; rate 696.5326540 deg/day
            // (12.4043 h, Mottola et al. 2014, A&A 569, L2). No published W0 holds over the
            // ~10,000 rotations since J2000, so W0 is the phase that the NavCam frame
            // ROS_CAM1_20141024T113435F's own sub-spacecraft point gives at its mid-exposure
            // (Cheops frame, as models/67p.ply): W = 285.011832 deg at et 467422543.106 s.
            "67p" => m(
                "67p",
                69.54,
                64.11,
                FITTED_67P_W0_DEG,
                696.5326540,
                0.0,
                FITTED_67P_EPOCH_ET_S,
                "pole Preusker et al. 2015 (A&A 583 A33); period 12.4043 h Mottola et al. 2014; W0 fitted to the NavCam frame of 2014-10-24T11:34:35 (its SSP_LAT/LON)",
            ),
            // IAU WGCCRE 2009 (Archinal et al. 2011, Table 4): W = 326.07 + 1639.38864745 d.
            "eros" => m(
                "eros",
                11.35,
                17.22,
                326.07,
                1639.38864745,
                0.0,
                0.0,
                "IAU WGCCRE 2009 (Archinal et al. 2011, CMDA 109, 101)",
            ),
            // The OSIRIS-REx project PCK (bennu_v17.tpc): pole and period after Lauretta et
            // al. 2019 (Nature 568, 55) and Barnouin et al. 2019 (Nat. Geosci. 12, 247),
            // W2 the YORP spin-up of Nolan et al. 2019 (GRL 46, 1956). A test checks it
            // against the MapCam header and its SUMFILE to 0.001 deg.
            "bennu" => m(
                "bennu",
                85.4567,
                -60.3574,
                135.8156,
                2011.14645095,
                1.815e-6,
                0.0,
                "OSIRIS-REx PCK bennu_v17 (Lauretta et al. 2019; Barnouin et al. 2019; YORP term Nolan et al. 2019)",
            ),
            // Watanabe et al. 2019 (Science 364, 268): pole (96.4, -66.4), period 7.63262 h.
            // No prime-meridian epoch value is published with it: W0 = 0 at J2000 is a
            // placeholder; fix the phase from a product's sub-spacecraft point or SPICE.
            "ryugu" => m(
                "ryugu",
                96.4,
                -66.4,
                0.0,
                360.0 * 24.0 / 7.63262,
                0.0,
                0.0,
                "Watanabe et al. 2019 (Science 364, 268): pole and period; W0 not published (0 here)",
            ),
            // IAU WGCCRE 2009 (Archinal et al. 2011): W = 0 + 712.143 d.
            "itokawa" => m(
                "itokawa",
                90.53,
                -66.30,
                0.0,
                712.143,
                0.0,
                0.0,
                "IAU WGCCRE 2009 (Archinal et al. 2011, CMDA 109, 101)",
            ),
            _ => return None,
        })
    }

    /// The preset for a product's target name (`67P/CHURYUMOV-GERASIMENKO 1 (1969 R1)`,
    /// `EROS`, `BENNU`, ...).
    pub fn for_target(target: &str) -> Option<RotationModel> {
        let t = target.to_ascii_uppercase();
        let name = if t.contains("67P") || t.contains("CHURYUMOV") {
            "67p"
        } else if t.contains("EROS") {
            "eros"
        } else if t.contains("BENNU") {
            "bennu"
        } else if t.contains("RYUGU") {
            "ryugu"
        } else if t.contains("ITOKAWA") {
            "itokawa"
        } else {
            return None;
        };
        Self::preset(name)
    }

    /// The pole, a unit vector in J2000.
    pub fn pole(&self) -> DVec3 {
        radec_unit(self.pole_ra_deg, self.pole_dec_deg)
    }

    /// Prime meridian angle at `et_s` (s past J2000 TDB), deg, in [0, 360).
    pub fn w_deg(&self, et_s: f64) -> f64 {
        let d = (et_s - self.epoch_et_s) / DAY_S;
        (self.w0_deg + self.w1_deg_per_day * d + self.w2_deg_per_day2 * d * d).rem_euclid(360.0)
    }

    /// `body_from_j2000` at `et_s`.
    pub fn body_from_j2000(&self, et_s: f64) -> DMat3 {
        iau_body_from_j2000(self.pole_ra_deg, self.pole_dec_deg, self.w_deg(et_s))
    }
}

/// J2000 unit vector of a right ascension and declination, deg.
pub fn radec_unit(ra_deg: f64, dec_deg: f64) -> DVec3 {
    let (ra, dec) = (ra_deg.to_radians(), dec_deg.to_radians());
    DVec3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin())
}

/// A matrix from its rows.
pub fn from_rows(a: DVec3, b: DVec3, c: DVec3) -> DMat3 {
    DMat3::from_cols(a, b, c).transpose()
}

/// Frame rotation about z by `a` rad (vectors keep their place, axes turn).
fn r3(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    from_rows(DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z)
}

fn r1(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    from_rows(DVec3::X, DVec3::new(0.0, c, s), DVec3::new(0.0, -s, c))
}

/// `R3(W) R1(90 - dec) R3(90 + ra)`, angles in deg.
pub fn iau_body_from_j2000(ra_deg: f64, dec_deg: f64, w_deg: f64) -> DMat3 {
    let half_pi = std::f64::consts::FRAC_PI_2;
    r3(w_deg.to_radians()) * r1(half_pi - dec_deg.to_radians()) * r3(half_pi + ra_deg.to_radians())
}

/// The body attitude that puts the spacecraft (direction `to_sc_j2000` from the body centre)
/// over planetocentric east longitude `ssp_lon_deg`, given the pole: returns the prime
/// meridian W (deg) and the latitude the pole implies for the spacecraft (deg), which a
/// product's own `SSP_LAT` checks.
pub fn w_from_subspacecraft(ra_deg: f64, dec_deg: f64, to_sc_j2000: DVec3, ssp_lon_deg: f64) -> (f64, f64) {
    let s = iau_body_from_j2000(ra_deg, dec_deg, 0.0) * to_sc_j2000.normalize();
    let lon0 = s.y.atan2(s.x).to_degrees();
    let lat = s.z.clamp(-1.0, 1.0).asin().to_degrees();
    // R3(W) lowers every longitude by W.
    ((lon0 - ssp_lon_deg).rem_euclid(360.0), lat)
}

/// Planetocentric latitude and east longitude (deg) of a body-frame direction.
pub fn lat_lon_deg(v: DVec3) -> (f64, f64) {
    let v = v.normalize();
    (v.z.clamp(-1.0, 1.0).asin().to_degrees(), v.y.atan2(v.x).to_degrees())
}

/// The 67P preset's W0 and its epoch (see [`RotationModel::preset`]).
const FITTED_67P_W0_DEG: f64 = 285.011_832;
const FITTED_67P_EPOCH_ET_S: f64 = 467_422_543.106;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iau_matrix_puts_the_pole_on_z_and_w_on_the_node() {
        let m = RotationModel::preset("eros").unwrap();
        let b = m.body_from_j2000(0.0);
        assert!((b * m.pole() - DVec3::Z).length() < 1e-12);
        // The ascending node of the equator on the J2000 equator (ra + 90 deg) is at
        // longitude -W in the body frame.
        let node = radec_unit(m.pole_ra_deg + 90.0, 0.0);
        let (lat, lon) = lat_lon_deg(b * node);
        assert!(lat.abs() < 1e-9 && ((lon + 326.07).rem_euclid(360.0)).abs() < 1e-9, "{lat} {lon}");
        assert!((b.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn subspacecraft_point_inverts_the_model() {
        let m = RotationModel::preset("bennu").unwrap();
        let et = 605_862_153.157;
        let to_sc = DVec3::new(0.3, -0.8, 0.5).normalize();
        let (lat, lon) = lat_lon_deg(m.body_from_j2000(et) * to_sc);
        let (w, lat_implied) = w_from_subspacecraft(m.pole_ra_deg, m.pole_dec_deg, to_sc, lon);
        assert!((w - m.w_deg(et)).abs() < 1e-9 || (w - m.w_deg(et)).abs() > 360.0 - 1e-9);
        assert!((lat - lat_implied).abs() < 1e-12);
    }

    #[test]
    fn presets_and_targets() {
        for p in PRESETS {
            let m = RotationModel::preset(p).unwrap();
            assert!(m.w1_deg_per_day > 300.0 && !m.source.is_empty());
            // acquire's scenario fragment names the body's photometry by its rotation preset.
            assert!(crate::photometry::PhotometryConfig::preset_table(p).is_some(), "{p}");
        }
        assert_eq!(RotationModel::for_target("67P/CHURYUMOV-GERASIMENKO 1 (1969 R1)").unwrap().name, "67p");
        assert_eq!(RotationModel::for_target("EROS").unwrap().name, "eros");
        assert!(RotationModel::for_target("VESTA").is_none());
        // 12.4043 h, 4.296 h, 12.132 h.
        let period_h = |n: &str| 360.0 * 24.0 / RotationModel::preset(n).unwrap().w1_deg_per_day;
        assert!((period_h("67p") - 12.4043).abs() < 1e-6);
        assert!((period_h("bennu") - 4.29606).abs() < 1e-4);
        assert!((period_h("itokawa") - 12.132).abs() < 1e-3);
        // The README's preset table: pole RA, Dec, W0, rate (deg, deg/day).
        for (name, ra, dec, w0, w1) in [
            ("67p", 69.54, 64.11, 285.011832, 696.5326540),
            ("eros", 11.35, 17.22, 326.07, 1639.38864745),
            ("bennu", 85.4567, -60.3574, 135.8156, 2011.14645095),
            ("ryugu", 96.4, -66.4, 0.0, 360.0 * 24.0 / 7.63262),
            ("itokawa", 90.53, -66.30, 0.0, 712.143),
        ] {
            let m = RotationModel::preset(name).unwrap();
            let got = [m.pole_ra_deg, m.pole_dec_deg, m.w0_deg, m.w1_deg_per_day];
            for (g, w) in got.iter().zip([ra, dec, w0, w1]) {
                assert!((g - w).abs() < 1e-6, "{name}: {got:?}");
            }
        }
        assert!((RotationModel::preset("bennu").unwrap().w2_deg_per_day2 - 1.815e-6).abs() < 1e-12);
    }
}
