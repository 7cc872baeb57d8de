//! The scenario's `[coma]` table and its checks.

use serde::{Deserialize, Serialize};

use super::Coma;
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
    /// Jets (not rendered yet: a non-empty list is refused).
    pub jets: Vec<JetConfig>,
    /// Comet shine: the coma's scattered light lights the nucleus (what a bounce ray that
    /// leaves the body gathers); false leaves it out, for comparison.
    pub comet_shine: bool,
}

/// One jet of `coma.jets` (the schema only; jets are not rendered yet).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JetConfig {
    /// Source latitude and longitude on the body, deg (body frame).
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Half-angle of the cone, deg.
    pub half_angle_deg: f64,
    /// Outflow speed, m/s.
    pub speed_m_s: f64,
    /// Share of the dust production.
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
        if !self.jets.is_empty() {
            return bad("jets", "expected no jets: jets are not rendered yet (the coma is isotropic)".into());
        }
        Ok(())
    }

    /// The coma to render; None when it is off or has no dust (Afrho 0).
    pub fn coma(&self) -> Option<Coma> {
        let phase = DustPhase::from_name(&self.phase_function, self.g)?;
        (self.enabled && self.afrho_m > 0.0).then(|| {
            Coma::new(self.afrho_m * 1e-3, phase, self.single_scattering_albedo).with_comet_shine(self.comet_shine)
        })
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
        assert_eq!(key(ComaConfig { jets: vec![JetConfig::default()], ..Default::default() }), "coma.jets");
        assert!(ComaConfig::default().check().is_ok());
        assert!(ComaConfig::default().coma().is_none(), "off by default");
        let on = ComaConfig { enabled: true, afrho_m: 2.0, ..Default::default() }.coma().unwrap();
        assert!((on.afrho_km - 2e-3).abs() < 1e-15);
    }
}
