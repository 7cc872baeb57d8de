//! The units a label writes after a number (`<ms>`, `<KM>`, `<MICRON>`), converted to the
//! unit the caller works in. A unit of another dimension, or one not known here, is refused
//! by the accessor that asked, naming the keyword and the unit: `<msec>` is never read as
//! seconds, nor `<m>` as km.

/// A unit a caller asks for: the value comes back in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    Seconds,
    Kilometres,
    Metres,
    Millimetres,
    Micrometres,
    Degrees,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dimension {
    Time,
    Length,
    Angle,
}

/// Known spellings (lower case), their dimension and their size in s, m or deg.
const KNOWN: &[(&[&str], Dimension, f64)] = &[
    (&["s", "sec", "secs", "second", "seconds"], Dimension::Time, 1.0),
    (&["ms", "msec", "msecs", "millisecond", "milliseconds"], Dimension::Time, 1e-3),
    (&["us", "usec", "microsecond", "microseconds"], Dimension::Time, 1e-6),
    (&["km", "kilometer", "kilometers", "kilometre", "kilometres"], Dimension::Length, 1e3),
    (&["m", "meter", "meters", "metre", "metres"], Dimension::Length, 1.0),
    (&["mm", "millimeter", "millimeters", "millimetre", "millimetres"], Dimension::Length, 1e-3),
    (&["um", "micron", "microns", "micrometer", "micrometers", "micrometre", "micrometres"], Dimension::Length, 1e-6),
    (&["deg", "degree", "degrees"], Dimension::Angle, 1.0),
    (&["rad", "radian", "radians"], Dimension::Angle, 180.0 / std::f64::consts::PI),
];

impl Unit {
    fn dimension_and_size(self) -> (Dimension, f64) {
        match self {
            Unit::Seconds => (Dimension::Time, 1.0),
            Unit::Kilometres => (Dimension::Length, 1e3),
            Unit::Metres => (Dimension::Length, 1.0),
            Unit::Millimetres => (Dimension::Length, 1e-3),
            Unit::Micrometres => (Dimension::Length, 1e-6),
            Unit::Degrees => (Dimension::Angle, 1.0),
        }
    }

    /// How the unit is written in messages.
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Seconds => "s",
            Unit::Kilometres => "km",
            Unit::Metres => "m",
            Unit::Millimetres => "mm",
            Unit::Micrometres => "um",
            Unit::Degrees => "deg",
        }
    }

    /// The factor that turns a number written in `written` into this unit, if `written` is
    /// a known unit of the same dimension (case-insensitive: `<KM>`, `<Msec>`).
    pub fn factor_from(self, written: &str) -> Option<f64> {
        let w = written.trim().to_ascii_lowercase();
        let (dim, size) = self.dimension_and_size();
        KNOWN.iter().find(|(names, d, _)| *d == dim && names.contains(&w.as_str())).map(|(_, _, s)| snap(s / size))
    }
}

/// A ratio of powers of ten made exact (1e-3 / 1e-6 is 1000.0000000000001 in floating point).
fn snap(r: f64) -> f64 {
    let near = |x: f64| (x - x.round()).abs() <= 1e-9 * x.abs();
    if r >= 1.0 && near(r) {
        r.round()
    } else if r < 1.0 && near(1.0 / r) {
        1.0 / (1.0 / r).round()
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_units_convert_exactly_and_others_are_refused() {
        assert_eq!(Unit::Seconds.factor_from("msec"), Some(1e-3));
        assert_eq!(Unit::Seconds.factor_from("MS"), Some(1e-3));
        assert_eq!(Unit::Seconds.factor_from("s"), Some(1.0));
        assert_eq!(Unit::Kilometres.factor_from("m"), Some(1e-3));
        assert_eq!(Unit::Metres.factor_from("mm"), Some(1e-3));
        assert_eq!(Unit::Micrometres.factor_from("MICRON"), Some(1.0));
        assert_eq!(Unit::Micrometres.factor_from("mm"), Some(1000.0));
        assert_eq!(Unit::Degrees.factor_from("rad").unwrap(), 180.0 / std::f64::consts::PI);
        // Another dimension, or unknown.
        assert_eq!(Unit::Seconds.factor_from("km"), None);
        assert_eq!(Unit::Kilometres.factor_from("AU"), None);
        assert_eq!(Unit::Degrees.factor_from("arcsec"), None);
    }
}
