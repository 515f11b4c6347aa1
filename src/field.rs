//! The site's magnetic field: what the gyro's magnetic sensitivity sees, and what
//! the crew gets back (the declination, the magnetic azimuth).
//!
//! A Zeeman ring-laser gyro's drift moves with the magnetic field along its
//! sensitive axis (SA): S·H·s, S in °/h per Oe. A field fixed in the local frame
//! turns with the SA exactly as the Earth rate does, so no rotation about the
//! vertical separates the two: its east component H_E passes for an azimuth
//! offset of S·H_E/(Ω cos φ), its north component only for a scale of the
//! horizontal Earth rate (`docs/error-budget.md`, "The magnetic term").
//!
//! Two fields are known to the program ([`FieldKind`]):
//! - `vehicle` (the default): the paper's worst case for a unit mounted on a
//!   vehicle, the profile's `mag_field_oe` (0.8 Oe, 1σ per horizontal component);
//! - `earth`: the unit stands on its own, away from vehicles and iron. The field is
//!   the World Magnetic Model's at the site and date (NOAA/BGS WMM2025, WMM2020
//!   before 2025, through the `world_magnetic_model` crate), plus an anomaly
//!   allowance for crustal fields and nearby objects, [`DEFAULT_ANOMALY_OE`] per
//!   horizontal component unless set.
//!
//! ```
//! use gyrocompass::field::{site_field, Date};
//! let f = site_field(55.7, 37.6, 0.0, Date::parse("2025-07-02").unwrap()).unwrap();
//! assert!((f.declination_deg - 12.0).abs() < 0.1);
//! assert!((f.horizontal_oe - 0.167).abs() < 0.002);
//! ```

use serde::{Deserialize, Serialize};

/// Nanotesla per oersted in air (1 Oe ↔ 1 G = 10⁻⁴ T).
pub const NT_PER_OE: f64 = 1e5;

/// The anomaly allowance of `--field earth`, Oe, 1σ per horizontal component.
///
/// 0.1 Oe (10 000 nT) covers the crustal anomalies of most of the globe (the
/// model's own error model allows about 130 nT in the east component; strong
/// anomalies over magnetised rock reach a few thousand nT) and steel at a few
/// metres (a car at 5 m: about 100–1 000 nT; rebar under a tunnel floor: up to
/// several thousand). It does not cover a unit on or beside a vehicle (the
/// paper's 0.8 Oe), nor the strongest anomalies, such as Kursk's (up to about
/// 1.5 Oe): there `vehicle`, or `--field-anomaly`, is the right choice.
pub const DEFAULT_ANOMALY_OE: f64 = 0.1;

/// The largest anomaly allowance accepted, Oe: beyond the Earth's whole field
/// several times over, the site is not the Earth's field at all.
pub const MAX_ANOMALY_OE: f64 = 5.0;

/// Which field the unit stands in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldKind {
    /// On or beside a vehicle: the profile's `mag_field_oe`, direction unknown.
    #[default]
    Vehicle,
    /// Standing on its own: the model's field at the site, plus an anomaly allowance.
    Earth,
}

impl FieldKind {
    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            FieldKind::Vehicle => "vehicle",
            FieldKind::Earth => "earth",
        }
    }
}

impl std::str::FromStr for FieldKind {
    type Err = FieldError;
    fn from_str(s: &str) -> Result<FieldKind, FieldError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "vehicle" => Ok(FieldKind::Vehicle),
            "earth" => Ok(FieldKind::Earth),
            _ => Err(FieldError::Kind(s.to_string())),
        }
    }
}

/// Why the site's field cannot be had.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldError {
    /// Neither `vehicle` nor `earth`.
    #[error("field `{0}`: give `vehicle` (on or beside a vehicle, the default) or `earth` (standing on its own, away from vehicles and iron)")]
    Kind(String),
    /// `earth` without a longitude.
    #[error("the Earth's field needs the site's longitude for the World Magnetic Model")]
    NoLongitude,
    /// A date that is not one, or outside the bundled models.
    #[error("{0}")]
    Date(String),
    /// The model refused the place (its own message).
    #[error("the World Magnetic Model: {0}")]
    Model(String),
    /// An anomaly allowance that is not a field.
    #[error("field anomaly {0} Oe: give a number of oersted from 0 to 5 (the default is 0.1)")]
    Anomaly(f64),
}

impl FieldError {
    /// Its class: always bad input.
    pub fn class(&self) -> crate::error::Class {
        crate::error::Class::Usage
    }
}

/// A calendar date (UTC), the model's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Date(time::Date);

impl Date {
    /// `YYYY-MM-DD`.
    pub fn parse(s: &str) -> Result<Date, FieldError> {
        let bad = || FieldError::Date(format!("date `{s}`: give a calendar date as YYYY-MM-DD"));
        let mut it = s.trim().splitn(3, '-');
        let mut part = |len: usize| {
            it.next()
                .filter(|p| p.len() == len && p.bytes().all(|b| b.is_ascii_digit()))
                .ok_or_else(bad)
        };
        let (y, m, d) = (part(4)?, part(2)?, part(2)?);
        let month =
            time::Month::try_from(m.parse::<u8>().map_err(|_| bad())?).map_err(|_| bad())?;
        time::Date::from_calendar_date(
            y.parse().map_err(|_| bad())?,
            month,
            d.parse().map_err(|_| bad())?,
        )
        .map(Date)
        .map_err(|_| bad())
    }

    /// Today, UTC, from the host's clock.
    pub fn today() -> Date {
        Date(time::OffsetDateTime::now_utc().date())
    }

    /// The first and last day the bundled models cover.
    pub fn validity() -> (Date, Date) {
        let d = |y, m, day| Date(time::Date::from_calendar_date(y, m, day).expect("a date"));
        (d(2020, time::Month::January, 1), d(2029, time::Month::December, 31))
    }
}

impl std::fmt::Display for Date {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let d = self.0;
        write!(f, "{:04}-{:02}-{:02}", d.year(), d.month() as u8, d.day())
    }
}

impl std::str::FromStr for Date {
    type Err = FieldError;
    fn from_str(s: &str) -> Result<Date, FieldError> {
        Date::parse(s)
    }
}

impl Serialize for Date {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The model's field at a site and date. Intensities in oersted, angles in degrees;
/// every uncertainty is the model's own (its error model, 1σ).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SiteField {
    /// `WMM2025` (or `WMM2020` before 2025).
    pub model: &'static str,
    /// The date it is taken at.
    pub date: Date,
    /// Height above the WGS-84 ellipsoid, m.
    pub height_m: f64,
    /// Declination: from true north to the field's horizontal component, east positive, °.
    pub declination_deg: f64,
    /// Its 1σ, ° (the model's, which grows where the horizontal field is weak).
    pub declination_sigma_deg: f64,
    /// Inclination (dip), down positive, °.
    pub inclination_deg: f64,
    /// Its 1σ, °.
    pub inclination_sigma_deg: f64,
    /// Horizontal intensity H, Oe.
    pub horizontal_oe: f64,
    /// Its 1σ, Oe.
    pub horizontal_sigma_oe: f64,
    /// North component X, Oe.
    pub north_oe: f64,
    /// East component Y, Oe: the part that moves the azimuth.
    pub east_oe: f64,
    /// Its 1σ, Oe.
    pub east_sigma_oe: f64,
    /// Down component Z, Oe.
    pub down_oe: f64,
    /// The model's warning zone near a magnetic pole, where compasses and the
    /// declination are unreliable (`blackout`: H < 2000 nT; `caution`: < 6000 nT).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zone: Option<&'static str>,
}

/// The World Magnetic Model's field at a geodetic latitude and longitude (degrees,
/// WGS 84), a height above the ellipsoid (m) and a date.
pub fn site_field(
    lat_deg: f64,
    lon_deg: f64,
    height_m: f64,
    date: Date,
) -> Result<SiteField, FieldError> {
    use world_magnetic_model::uom::si::angle::degree;
    use world_magnetic_model::uom::si::f32::{Angle, Length};
    use world_magnetic_model::uom::si::length::meter;
    use world_magnetic_model::uom::si::magnetic_flux_density::nanotesla;
    let (first, last) = Date::validity();
    if date < first || date > last {
        return Err(FieldError::Date(format!(
            "date {date} is outside the World Magnetic Model's validity ({first} to {last}): the model is not to be used beyond its span"
        )));
    }
    let g = world_magnetic_model::GeomagneticField::new(
        Length::new::<meter>(height_m as f32),
        Angle::new::<degree>(lat_deg as f32),
        Angle::new::<degree>(lon_deg as f32),
        date.0,
    )
    .map_err(|e| FieldError::Model(e.to_string()))?;
    let oe = |b: world_magnetic_model::uom::si::f32::MagneticFluxDensity| {
        f64::from(b.get::<nanotesla>()) / NT_PER_OE
    };
    let deg = |a: Angle| f64::from(a.get::<degree>());
    Ok(SiteField {
        model: if date.0.year() >= 2025 { "WMM2025" } else { "WMM2020" },
        date,
        height_m,
        declination_deg: deg(g.declination()),
        declination_sigma_deg: deg(g.declination_uncertainty()),
        inclination_deg: deg(g.inclination()),
        inclination_sigma_deg: deg(g.inclination_uncertainty()),
        horizontal_oe: oe(g.h()),
        horizontal_sigma_oe: oe(g.h_uncertainty()),
        north_oe: oe(g.x()),
        east_oe: oe(g.y()),
        east_sigma_oe: oe(g.y_uncertainty()),
        down_oe: oe(g.z()),
        zone: g.declination_warning().map(|w| match w {
            world_magnetic_model::WarningZone::BlackoutZone => "blackout",
            world_magnetic_model::WarningZone::CautionZone => "caution",
        }),
    })
}

/// The field a measurement assumes: its kind, the anomaly allowance, the date and
/// the height the model is taken at.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Field {
    /// `vehicle` or `earth`.
    pub kind: FieldKind,
    /// The anomaly allowance of `earth`, Oe, 1σ per horizontal component.
    pub anomaly_oe: f64,
    /// The date the model is taken at.
    pub date: Date,
    /// Height above the WGS-84 ellipsoid, m.
    pub height_m: f64,
}

impl Default for Field {
    fn default() -> Field {
        Field::vehicle()
    }
}

impl Field {
    /// Today's behaviour: the profile's vehicle field.
    pub fn vehicle() -> Field {
        Field {
            kind: FieldKind::Vehicle,
            anomaly_oe: DEFAULT_ANOMALY_OE,
            date: Date::today(),
            height_m: 0.0,
        }
    }

    /// Check the anomaly allowance.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(0.0..=MAX_ANOMALY_OE).contains(&self.anomaly_oe) {
            return Err(FieldError::Anomaly(self.anomaly_oe));
        }
        Ok(())
    }

    /// The model's field at a site, where its longitude is known. For `earth` a
    /// missing longitude or a date beyond the model is an error; for `vehicle` the
    /// field is only reported, so there it is `None`.
    pub fn at(&self, lat_deg: f64, lon_deg: Option<f64>) -> Result<Option<SiteField>, FieldError> {
        self.validate()?;
        match (self.kind, lon_deg) {
            (FieldKind::Earth, None) => Err(FieldError::NoLongitude),
            (FieldKind::Earth, Some(lon)) => {
                site_field(lat_deg, lon, self.height_m, self.date).map(Some)
            }
            (FieldKind::Vehicle, Some(lon)) => {
                Ok(site_field(lat_deg, lon, self.height_m, self.date).ok())
            }
            (FieldKind::Vehicle, None) => Ok(None),
        }
    }

    /// The 1σ per horizontal component the error budget takes for the field, Oe.
    ///
    /// - `vehicle`: the profile's `vehicle_oe`.
    /// - `earth`: the east component the model gives, its uncertainty and the
    ///   anomaly allowance, in quadrature. The profiles' sensitivity is the
    ///   paper's bound ("up to"), its sign not calibrated, so the known part
    ///   S·H_E is budgeted whole rather than subtracted. Only the east component
    ///   moves the azimuth; the same σ on the north component (which only scales
    ///   the horizontal Earth rate) is a bound that costs nothing measurable.
    pub fn budget_oe(&self, vehicle_oe: f64, site: Option<&SiteField>) -> Result<f64, FieldError> {
        match self.kind {
            FieldKind::Vehicle => Ok(vehicle_oe),
            FieldKind::Earth => {
                let s = site.ok_or(FieldError::NoLongitude)?;
                Ok((s.east_oe.powi(2) + s.east_sigma_oe.powi(2) + self.anomaly_oe.powi(2)).sqrt())
            }
        }
    }
}

/// What the crew gets back: the declination and the magnetic azimuth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MagneticOut {
    /// `vehicle` or `earth`: the field the budget assumed.
    pub field: String,
    /// The model, `WMM2025` or `WMM2020`.
    pub model: String,
    /// The date, YYYY-MM-DD.
    pub date: String,
    /// Declination, east positive, °.
    pub declination_deg: f64,
    /// Its 1σ (the model's), °.
    pub declination_sigma_deg: f64,
    /// Magnetic azimuth of the reference axis (true − declination), ° in [0, 360).
    pub magnetic_azimuth_deg: f64,
    /// Its 1σ: the azimuth's and the declination's in quadrature, °.
    pub magnetic_azimuth_sigma_deg: f64,
    /// Grid–magnetic angle (declination − grid convergence), °, where a grid is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid_magnetic_angle_deg: Option<f64>,
    /// The field's east component, Oe.
    pub east_oe: f64,
    /// The field σ per horizontal component the budget took, Oe.
    pub budget_field_oe: f64,
    /// The model's warning zone, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zone: Option<String>,
}

impl MagneticOut {
    /// From the site's field and a true azimuth with its 1σ (degrees).
    pub fn new(
        kind: FieldKind,
        s: &SiteField,
        budget_field_oe: f64,
        azimuth_deg: f64,
        azimuth_sigma_deg: f64,
    ) -> MagneticOut {
        MagneticOut {
            field: kind.name().into(),
            model: s.model.into(),
            date: s.date.to_string(),
            declination_deg: s.declination_deg,
            declination_sigma_deg: s.declination_sigma_deg,
            magnetic_azimuth_deg: crate::units::wrap_deg_360(azimuth_deg - s.declination_deg),
            magnetic_azimuth_sigma_deg: azimuth_sigma_deg.hypot(s.declination_sigma_deg),
            grid_magnetic_angle_deg: None,
            east_oe: s.east_oe,
            budget_field_oe,
            zone: s.zone.map(str::to_string),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// NOAA's published WMM2025 test values (`WMM2025_TestValues.txt` in NCEI's
    /// WMM2025COF.zip, public domain): decimal year, height km, latitude,
    /// longitude, declination °, inclination °, H nT, as printed.
    const WMM2025_TEST_VALUES: &[(f64, f64, f64, f64, f64, f64, f64)] = &[
        (2025.0, 28.0, 89.0, -121.0, -99.77, 88.47, 1504.298146),
        (2025.0, 48.0, 80.0, -96.0, -29.91, 87.77, 2164.285547),
        (2025.0, 54.0, 82.0, 87.0, 54.89, 87.68, 2302.427342),
        (2025.0, 65.0, 43.0, 93.0, 0.50, 64.10, 24300.764692),
        (2025.0, 51.0, -33.0, 109.0, -5.49, -67.50, 21838.046477),
        (2025.0, 39.0, -59.0, -8.0, -15.75, -58.55, 14918.115796),
        (2025.0, 3.0, -50.0, -103.0, 27.96, -54.89, 22106.041373),
        (2025.0, 94.0, -29.0, -110.0, 15.74, -38.25, 24181.990098),
        (2025.0, 66.0, 14.0, 143.0, -0.19, 12.82, 35003.635649),
        (2025.0, 18.0, 0.0, 21.0, 1.29, -26.06, 29282.246275),
        (2026.0, 74.0, -57.0, 3.0, -22.51, -58.65, 14362.206593),
        (2026.0, 46.0, -24.0, -122.0, 14.01, -34.17, 26638.500090),
        (2026.0, 69.0, 23.0, 63.0, 1.17, 35.92, 34565.858527),
        (2027.0, 37.0, -66.0, -5.0, -17.22, -59.04, 17159.836500),
        (2027.0, 67.0, 72.0, -115.0, 13.73, 84.84, 5026.868699),
        (2028.0, 49.0, 20.0, 167.0, 5.10, 26.82, 30251.262453),
        (2028.0, 71.0, 5.0, -13.0, -6.47, -17.66, 28323.200567),
        (2029.0, 95.0, -60.0, -59.0, 8.58, -55.17, 18095.598879),
        (2029.0, 50.0, 87.0, -154.0, -73.48, 89.07, 906.920459),
    ];

    #[test]
    fn the_model_gives_the_published_wmm2025_test_values_to_their_printed_digits() {
        for &(year, h_km, lat, lon, d, i, h_nt) in WMM2025_TEST_VALUES {
            // Every row is on 1 January of its year.
            let date = Date::parse(&format!("{}-01-01", year as i32)).unwrap();
            let f = site_field(lat, lon, h_km * 1000.0, date).unwrap();
            assert_eq!(
                format!("{:.2}", f.declination_deg),
                format!("{d:.2}"),
                "D at {lat} {lon} {year}"
            );
            assert_eq!(
                format!("{:.2}", f.inclination_deg),
                format!("{i:.2}"),
                "I at {lat} {lon} {year}"
            );
            // H to 0.1 nT (the crate computes in f32: 7 significant digits).
            let h = f.horizontal_oe * NT_PER_OE;
            assert!(
                (h - h_nt).abs() < 0.1 + 2e-6 * h_nt,
                "H at {lat} {lon} {year}: {h} against {h_nt}"
            );
        }
    }

    #[test]
    fn dates_beyond_the_model_are_refused_and_earth_needs_a_longitude() {
        assert!(matches!(
            site_field(55.7, 37.6, 0.0, Date::parse("2030-01-01").unwrap()),
            Err(FieldError::Date(_))
        ));
        assert!(matches!(
            site_field(55.7, 37.6, 0.0, Date::parse("2019-12-31").unwrap()),
            Err(FieldError::Date(_))
        ));
        assert!(Date::parse("2026-13-01").is_err() && Date::parse("yesterday").is_err());
        let earth = Field { kind: FieldKind::Earth, ..Field::vehicle() };
        assert_eq!(earth.at(55.7, None), Err(FieldError::NoLongitude));
        // A vehicle field needs nothing, and reports the model's where it can.
        assert_eq!(Field::vehicle().at(55.7, None), Ok(None));
        let bad = Field { anomaly_oe: -0.1, ..earth };
        assert!(matches!(bad.at(55.7, Some(37.6)), Err(FieldError::Anomaly(_))));
    }

    #[test]
    fn the_budget_takes_the_east_component_and_the_anomaly_not_the_whole_field() {
        let date = Date::parse("2025-07-02").unwrap();
        let s = site_field(55.7, 37.6, 0.0, date).unwrap();
        // WMM2025 at 55.7° N 37.6° E: H 0.167 Oe, east 0.035 Oe, declination 12.0°.
        assert!((s.horizontal_oe - 0.167).abs() < 0.001, "{}", s.horizontal_oe);
        assert!((s.east_oe - 0.035).abs() < 0.001, "{}", s.east_oe);
        assert!((s.declination_deg - 12.0).abs() < 0.05, "{}", s.declination_deg);
        let earth = Field { kind: FieldKind::Earth, anomaly_oe: 0.1, date, height_m: 0.0 };
        let b = earth.budget_oe(0.8, Some(&s)).unwrap();
        let expected = (s.east_oe.powi(2) + s.east_sigma_oe.powi(2) + 0.01).sqrt();
        assert!((b - expected).abs() < 1e-12);
        // Not the whole field, nor the east component alone.
        assert!(b < (s.horizontal_oe.powi(2) + 0.01).sqrt() - 0.05, "{b}");
        assert!(b > s.east_oe + 0.05, "{b}");
        // With no anomaly only the model's east component and its σ are left.
        let bare = Field { anomaly_oe: 0.0, ..earth.clone() };
        assert!(
            (bare.budget_oe(0.8, Some(&s)).unwrap() - s.east_oe.hypot(s.east_sigma_oe)).abs()
                < 1e-12
        );
        // The vehicle field is the profile's.
        assert_eq!(Field::vehicle().budget_oe(0.8, Some(&s)).unwrap(), 0.8);
    }
}
