//! The scenario's `[coma]` table and its checks.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::Coma;
use super::jets::{self, Jet};
use super::phase::DustPhase;

/// The scenario's `coma` table: an optically thin dust coma about the nucleus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ComaConfig {
    /// Render the coma (off: every output is that of a run without the table).
    pub enabled: bool,
    /// A'Hearn et al.'s (1984) Afrho at phase 0, m.
    pub afrho_m: f64,
    /// `isotropic`, `hg` (Henyey-Greenstein with `g`) or `schleicher-marcus` (the Halley-Marcus
    /// composite), each normalised to 1 at phase 0.
    pub phase_function: String,
    /// Henyey-Greenstein asymmetry, (-1, 1), > 0 forward (with `phase_function = "hg"`).
    pub g: f64,
    /// The grains' single-scattering albedo, (0, 1]: sets the extinction (optical depth =
    /// scattering / albedo); the coma's brightness is Afrho's.
    pub single_scattering_albedo: f64,
    /// Outflow speed of the isotropic part, m/s: with the jets' speeds it sets each part's
    /// share of the dust ([`super::jets`]).
    pub speed_m_s: f64,
    /// The body's spin rate about +z, deg/day (0: straight jets).
    pub spin_deg_per_day: f64,
    /// The jets' activity while their source is in the dark, a share of the day's, [0, 1].
    pub night_activity: f64,
    /// Jets: cones of outflow from sources on the nucleus.
    pub jets: Vec<JetConfig>,
    /// Comet shine: the coma's scattered light lights the nucleus (what a bounce ray that
    /// leaves the body gathers); false leaves it out, for comparison.
    pub comet_shine: bool,
}

/// One jet of `coma.jets`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JetConfig {
    /// Source latitude and longitude on the body, deg (body frame, planetocentric; longitude
    /// from +x towards +y).
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Half-angle of the cone, deg, (0, 90].
    pub half_angle_deg: f64,
    /// Outflow speed, m/s, > 0.
    pub speed_m_s: f64,
    /// Share of the dust production, (0, 1]; the shares sum to at most 1.
    pub share: f64,
}

impl Default for ComaConfig {
    fn default() -> Self {
        ComaConfig {
            enabled: false,
            afrho_m: 1.0,
            phase_function: "schleicher-marcus".into(),
            g: 0.5,
            single_scattering_albedo: 0.1,
            speed_m_s: 100.0,
            spin_deg_per_day: 0.0,
            night_activity: 0.0,
            jets: Vec::new(),
            comet_shine: true,
        }
    }
}

impl Default for JetConfig {
    fn default() -> Self {
        JetConfig { latitude_deg: 0.0, longitude_deg: 0.0, half_angle_deg: 30.0, speed_m_s: 100.0, share: 0.1 }
    }
}

impl ComaConfig {
    /// Range checks: the key and what was expected.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |key: &str, msg: String| Err((format!("coma.{key}"), msg));
        if !(self.afrho_m >= 0.0 && self.afrho_m.is_finite()) {
            return bad("afrho_m", format!("expected Afrho >= 0 m, got {}", self.afrho_m));
        }
        if DustPhase::from_name(&self.phase_function, self.g).is_none() {
            return bad(
                "phase_function",
                format!("expected isotropic, hg or schleicher-marcus, got `{}`", self.phase_function),
            );
        }
        if self.g.is_nan() || self.g.abs() >= 1.0 {
            return bad("g", format!("expected a Henyey-Greenstein asymmetry in (-1, 1), got {}", self.g));
        }
        let w = self.single_scattering_albedo;
        if !(w > 0.0 && w <= 1.0) {
            return bad("single_scattering_albedo", format!("expected an albedo in (0, 1], got {w}"));
        }
        if !(self.speed_m_s > 0.0 && self.speed_m_s.is_finite()) {
            return bad("speed_m_s", format!("expected an outflow speed > 0 m/s, got {}", self.speed_m_s));
        }
        if !self.spin_deg_per_day.is_finite() {
            return bad("spin_deg_per_day", format!("expected a finite spin rate, got {}", self.spin_deg_per_day));
        }
        if !(0.0..=1.0).contains(&self.night_activity) {
            return bad("night_activity", format!("expected a share in [0, 1], got {}", self.night_activity));
        }
        let mut total = 0.0;
        for (i, j) in self.jets.iter().enumerate() {
            let key = |k: &str| format!("jets[{i}].{k}");
            if !(-90.0..=90.0).contains(&j.latitude_deg) {
                return bad(
                    &key("latitude_deg"),
                    format!("expected a latitude in [-90, 90] deg, got {}", j.latitude_deg),
                );
            }
            if !j.longitude_deg.is_finite() {
                return bad(&key("longitude_deg"), format!("expected a finite longitude, got {}", j.longitude_deg));
            }
            if !(j.half_angle_deg > 0.0 && j.half_angle_deg <= 90.0) {
                return bad(
                    &key("half_angle_deg"),
                    format!("expected a half-angle in (0, 90] deg, got {}", j.half_angle_deg),
                );
            }
            if !(j.speed_m_s > 0.0 && j.speed_m_s.is_finite()) {
                return bad(&key("speed_m_s"), format!("expected an outflow speed > 0 m/s, got {}", j.speed_m_s));
            }
            if !(j.share > 0.0 && j.share <= 1.0) {
                return bad(&key("share"), format!("expected a share of the production in (0, 1], got {}", j.share));
            }
            total += j.share;
            if total > 1.0 + 1e-12 {
                return bad(
                    &key("share"),
                    format!("expected the jets' shares to sum to at most 1, got {total} up to this jet"),
                );
            }
        }
        Ok(())
    }

    /// The coma to render; None when it is off or has no dust (Afrho 0). `surface` gives the
    /// body-frame point (km) where the surface meets the half-line from the centre along a
    /// unit direction (outermost crossing): the jets' sources.
    pub fn coma(&self, surface: impl Fn(DVec3) -> DVec3) -> Option<Coma> {
        let phase = DustPhase::from_name(&self.phase_function, self.g)?;
        if !(self.enabled && self.afrho_m > 0.0) {
            return None;
        }
        let coma =
            Coma::new(self.afrho_m * 1e-3, phase, self.single_scattering_albedo).with_comet_shine(self.comet_shine);
        if self.jets.is_empty() {
            return Some(coma);
        }
        let shares: Vec<f64> = self.jets.iter().map(|j| j.share).collect();
        let speeds: Vec<f64> = self.jets.iter().map(|j| j.speed_m_s).collect();
        let halves: Vec<f64> = self.jets.iter().map(|j| j.half_angle_deg.to_radians()).collect();
        let (background, k) = jets::densities(&shares, &speeds, &halves, self.speed_m_s);
        let spin_rad_s = self.spin_deg_per_day.to_radians() / 86_400.0;
        let list = self
            .jets
            .iter()
            .zip(k)
            .map(|(j, k)| {
                let (lat, lon) = (j.latitude_deg.to_radians(), j.longitude_deg.to_radians());
                let axis = DVec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
                Jet::new(surface(axis), axis, j.half_angle_deg.to_radians(), j.speed_m_s * 1e-3, spin_rad_s, k)
            })
            .collect();
        Some(coma.with_jets(background, list, self.night_activity))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_name_their_key() {
        let key = |c: ComaConfig| c.check().unwrap_err().0;
        assert_eq!(key(ComaConfig { afrho_m: -1.0, ..Default::default() }), "coma.afrho_m");
        assert_eq!(key(ComaConfig { g: 1.0, ..Default::default() }), "coma.g");
        assert_eq!(key(ComaConfig { phase_function: "mie".into(), ..Default::default() }), "coma.phase_function");
        assert_eq!(
            key(ComaConfig { single_scattering_albedo: 0.0, ..Default::default() }),
            "coma.single_scattering_albedo"
        );
        let jet = |j: JetConfig| key(ComaConfig { jets: vec![JetConfig::default(), j], ..Default::default() });
        assert_eq!(jet(JetConfig { latitude_deg: 91.0, ..Default::default() }), "coma.jets[1].latitude_deg");
        assert_eq!(jet(JetConfig { longitude_deg: f64::NAN, ..Default::default() }), "coma.jets[1].longitude_deg");
        assert_eq!(jet(JetConfig { half_angle_deg: 0.0, ..Default::default() }), "coma.jets[1].half_angle_deg");
        assert_eq!(jet(JetConfig { half_angle_deg: 90.5, ..Default::default() }), "coma.jets[1].half_angle_deg");
        assert_eq!(jet(JetConfig { speed_m_s: 0.0, ..Default::default() }), "coma.jets[1].speed_m_s");
        assert_eq!(jet(JetConfig { share: 0.0, ..Default::default() }), "coma.jets[1].share");
        assert_eq!(jet(JetConfig { share: 0.95, ..Default::default() }), "coma.jets[1].share", "sum 1.05");
        assert_eq!(key(ComaConfig { night_activity: 1.5, ..Default::default() }), "coma.night_activity");
        assert_eq!(key(ComaConfig { speed_m_s: -1.0, ..Default::default() }), "coma.speed_m_s");
        assert!(ComaConfig { jets: vec![JetConfig::default(); 3], ..Default::default() }.check().is_ok());
        assert!(ComaConfig::default().check().is_ok());
        let radial = |d: DVec3| d * 2.0;
        assert!(ComaConfig::default().coma(radial).is_none(), "off by default");
        let on = ComaConfig { enabled: true, afrho_m: 2.0, ..Default::default() }.coma(radial).unwrap();
        assert!((on.afrho_km - 2e-3).abs() < 1e-15);
        assert!(on.jets.is_empty() && on.background == 1.0);
    }
}
