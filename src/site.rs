//! Where a measurement is made: the site's latitude (and longitude), valid by
//! construction.
//!
//! A [`Latitude`] can only be made by [`Latitude::from_deg`] (or `from_rad`, or
//! parsed from text), which refuses a value that is not a number or lies beyond
//! ±[`MAX_LATITUDE_DEG`]. Every layer below takes the type, so none checks it again.
//!
//! ```
//! use gyrocompass::site::Latitude;
//! let lat: Latitude = "55°42′N".parse().unwrap();
//! assert!((lat.deg() - 55.7).abs() < 1e-12);
//! assert!(Latitude::from_deg(95.0).is_err());
//! ```

use serde::{Deserialize, Serialize};

/// Highest |latitude| the method is used at, degrees: beyond it cos φ makes the
/// horizontal Earth rate too small for a meaningful azimuth.
pub const MAX_LATITUDE_DEG: f64 = 80.0;

/// A site's coordinate that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SiteError {
    /// |latitude| beyond [`MAX_LATITUDE_DEG`], or not a number.
    #[error("{}", latitude_message(*.0))]
    Latitude(f64),
    /// A latitude written in a way that is not one (the parser's message).
    #[error("{0}")]
    LatitudeText(String),
    /// A latitude beyond ±90° for a place on the Earth (a simulated unit's world).
    #[error("latitude {lat_deg}° is not a latitude (−90…90°)")]
    WorldLatitude {
        /// The value given, degrees.
        lat_deg: f64,
    },
    /// A longitude beyond ±180°, or not a number.
    #[error("longitude {0}° is not within ±180°")]
    Longitude(f64),
}

impl SiteError {
    /// Its class: always bad input.
    pub fn class(&self) -> crate::error::Class {
        crate::error::Class::Usage
    }
}

fn latitude_message(lat_deg: f64) -> String {
    if lat_deg.is_finite() {
        format!("latitude {lat_deg}° is outside ±80°: near the poles cos φ leaves too little horizontal Earth rate for a meaningful azimuth")
    } else {
        format!("latitude {lat_deg} is not a number of degrees: give one within ±80°")
    }
}

/// A geodetic latitude, north positive, within ±[`MAX_LATITUDE_DEG`].
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(into = "f64", try_from = "f64")]
pub struct Latitude(f64);

impl TryFrom<f64> for Latitude {
    type Error = SiteError;
    fn try_from(deg: f64) -> Result<Latitude, SiteError> {
        Latitude::from_deg(deg)
    }
}

impl From<Latitude> for f64 {
    fn from(l: Latitude) -> f64 {
        l.0
    }
}

impl Latitude {
    /// From degrees: finite and within ±[`MAX_LATITUDE_DEG`].
    pub fn from_deg(deg: f64) -> Result<Latitude, SiteError> {
        if !deg.is_finite() || deg.abs() > MAX_LATITUDE_DEG {
            return Err(SiteError::Latitude(deg));
        }
        Ok(Latitude(deg))
    }

    /// From radians, as [`Latitude::from_deg`].
    pub fn from_rad(rad: f64) -> Result<Latitude, SiteError> {
        Latitude::from_deg(rad.to_degrees())
    }

    /// Degrees.
    pub fn deg(self) -> f64 {
        self.0
    }

    /// Radians.
    pub fn rad(self) -> f64 {
        self.0.to_radians()
    }

    /// Whether it is in the northern hemisphere (the equator counts as north).
    pub fn north(self) -> bool {
        self.0 >= 0.0
    }
}

impl std::fmt::Display for Latitude {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}°", self.0)
    }
}

/// As people write one: `55.7`, `-33.9`, `55.7N`, `55°42′30″N`
/// ([`crate::units::parse_latitude_deg`]).
/// A latitude written as text (55.7, 33.9S, 55°42′30″N), degrees, any range.
fn latitude_text_deg(s: &str) -> Result<f64, SiteError> {
    crate::units::parse_latitude_deg(s).map_err(|e| SiteError::LatitudeText(e.0))
}

impl std::str::FromStr for Latitude {
    type Err = SiteError;
    fn from_str(s: &str) -> Result<Latitude, SiteError> {
        Latitude::from_deg(latitude_text_deg(s)?)
    }
}

/// Any latitude on the Earth, ±90°: where a simulated unit stands, whose world may
/// be one the method is not used in (near a pole). The method's own range is
/// [`Latitude`]'s, which converts into this one.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct WorldLatitude(f64);

impl WorldLatitude {
    /// From degrees: finite and within ±90°.
    pub fn from_deg(deg: f64) -> Result<WorldLatitude, SiteError> {
        if !deg.is_finite() || deg.abs() > 90.0 {
            return Err(SiteError::WorldLatitude { lat_deg: deg });
        }
        Ok(WorldLatitude(deg))
    }

    /// Degrees.
    pub fn deg(self) -> f64 {
        self.0
    }
}

impl From<Latitude> for WorldLatitude {
    fn from(l: Latitude) -> WorldLatitude {
        WorldLatitude(l.0)
    }
}

impl std::str::FromStr for WorldLatitude {
    type Err = SiteError;
    fn from_str(s: &str) -> Result<WorldLatitude, SiteError> {
        WorldLatitude::from_deg(latitude_text_deg(s)?)
    }
}

/// A longitude, east positive, degrees within ±180°.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(into = "f64", try_from = "f64")]
pub struct Longitude(f64);

impl TryFrom<f64> for Longitude {
    type Error = SiteError;
    fn try_from(deg: f64) -> Result<Longitude, SiteError> {
        Longitude::from_deg(deg)
    }
}

impl From<Longitude> for f64 {
    fn from(l: Longitude) -> f64 {
        l.0
    }
}

impl Longitude {
    /// From degrees: finite and within ±180°.
    pub fn from_deg(deg: f64) -> Result<Longitude, SiteError> {
        if !deg.is_finite() || deg.abs() > 180.0 {
            return Err(SiteError::Longitude(deg));
        }
        Ok(Longitude(deg))
    }

    /// Degrees.
    pub fn deg(self) -> f64 {
        self.0
    }
}

/// As people write one: `37.6`, `-122.4`, `37.6E`, `122.4W`, `37°36′E`.
impl std::str::FromStr for Longitude {
    type Err = SiteError;
    fn from_str(s: &str) -> Result<Longitude, SiteError> {
        // The latitude's reader, with E/W for N/S.
        let t: String = s
            .trim()
            .to_uppercase()
            .chars()
            .map(|c| match c {
                'E' => 'N',
                'W' => 'S',
                'N' | 'S' => '?',
                c => c,
            })
            .collect();
        let deg = crate::units::parse_latitude_deg(&t).map_err(|_| {
            SiteError::LatitudeText(format!(
                "`{s}` is not a longitude: give degrees east (37.6, -122.4), with E/W (37.6E, 122.4W) or as d°m′s″ (37°36′E)"
            ))
        })?;
        Longitude::from_deg(deg)
    }
}

/// Where a measurement is made.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Site {
    /// The latitude (with `lat_auto`, only its hemisphere is used).
    pub lat: Latitude,
    /// Take |latitude| from the gyro's horizontal Earth rate (a multi-position
    /// scheme), in the hemisphere of `lat`.
    pub lat_auto: bool,
    /// The longitude, where it is known.
    pub lon: Option<Longitude>,
}

impl Site {
    /// A site at a latitude, its longitude unknown.
    pub fn at(lat: Latitude) -> Site {
        Site { lat, lat_auto: false, lon: None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_latitude_is_valid_by_construction() {
        assert_eq!(Latitude::from_deg(55.7).unwrap().deg(), 55.7);
        assert_eq!(Latitude::from_deg(-80.0).unwrap().deg(), -80.0);
        for bad in [80.0001, -95.0, f64::NAN, f64::INFINITY] {
            let e = Latitude::from_deg(bad).unwrap_err();
            assert!(e.to_string().contains("80°"), "{e}");
        }
        assert!("33.9S".parse::<Latitude>().unwrap().deg() == -33.9);
        assert!(matches!("north".parse::<Latitude>(), Err(SiteError::LatitudeText(_))));
        assert!(matches!("85N".parse::<Latitude>(), Err(SiteError::Latitude(_))));
        assert!(Longitude::from_deg(180.0).is_ok() && Longitude::from_deg(180.5).is_err());
        assert!(Longitude::from_deg(f64::NAN).is_err());
        assert_eq!("122.4W".parse::<Longitude>().unwrap().deg(), -122.4);
        assert_eq!("37°36′E".parse::<Longitude>().unwrap().deg(), 37.6);
        assert_eq!("-0.5".parse::<Longitude>().unwrap().deg(), -0.5);
        assert!("37.6N".parse::<Longitude>().is_err() && "east".parse::<Longitude>().is_err());
        assert!(matches!("190E".parse::<Longitude>(), Err(SiteError::Longitude(_))));
    }
}
