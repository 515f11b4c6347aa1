//! Scripted field surveys: a plan of stations, a crash-safe journal, resumption,
//! statistics per station, grid bearings (`docs/survey.md`).

use serde::{Deserialize, Serialize};

pub mod export;
mod journal;
mod plan;
pub mod run;
mod stats;

pub use journal::*;
pub use plan::*;
pub use run::{Hooks, Outcome, RunError, RunOptions};
pub use stats::*;

use crate::geodesy::{Grid, GridPoint};
use crate::report::Measurement;
use crate::units::AngleUnit;

/// Schema tag of a journal line.
pub const ENTRY_SCHEMA: &str = "gyrocompass/survey-entry/v1";
/// Schema tag of a journal line that records a failed measurement.
pub const FAILURE_SCHEMA: &str = "gyrocompass/survey-failure/v1";
/// Largest journal line, bytes (a 16-position measurement is about 20 KB).
pub const MAX_JOURNAL_LINE: usize = 1 << 20;
/// Largest journal, bytes.
pub const MAX_JOURNAL_BYTES: u64 = 1 << 30;

/// What a survey does when a measurement fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnFailure {
    /// Stop the survey (the failure is in the journal).
    Stop,
    /// Record the failure and go on to the next measurement.
    Skip,
    /// Measure again up to N times, then stop.
    Retry(u32),
}

impl OnFailure {
    /// Parse `stop`, `skip`, `retry:N`.
    pub fn parse(s: &str) -> Result<OnFailure, crate::error::InputError> {
        match s {
            "stop" => Ok(OnFailure::Stop),
            "skip" => Ok(OnFailure::Skip),
            _ => s
                .strip_prefix("retry:")
                .and_then(|n| n.parse::<u32>().ok())
                .filter(|n| (1..=10).contains(n))
                .map(OnFailure::Retry)
                .ok_or_else(|| {
                    format!("on_failure `{s}`: stop, skip or retry:N (N = 1–10)").into()
                }),
        }
    }
}

/// A failed measurement, as the journal records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// [`FAILURE_SCHEMA`].
    pub schema: String,
    /// Unique id of the attempt.
    pub id: String,
    /// Station id.
    pub station: String,
    /// Repeat number, from 1.
    pub repeat: u32,
    /// What failed.
    pub error: String,
    /// The exit code the failure would have had.
    pub exit_code: u8,
    /// When, UTC.
    pub time_utc: String,
}

/// A survey plan (TOML).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// The unit's port (as `--port`); `survey --port` overrides it, and without
    /// it the site default (`GYROCOMPASS_PORT`, the config file) is used.
    #[serde(default)]
    pub port: Option<String>,
    /// Scheme (default as `measure`'s: symmetric with `field = "earth"` unless
    /// `heading_check` is "0" or a duration, else classic).
    #[serde(default)]
    pub scheme: Option<String>,
    /// "+" dwell (default 230s).
    #[serde(default)]
    pub dwell: Option<String>,
    /// Stop each measurement at this p90 bound instead of dwelling a fixed time,
    /// as `measure --target` (e.g. "10′", "3arcmin"): each station's dwells are
    /// planned for its latitude, and the last ends when the bound reaches it. (A
    /// station's `target` is the mark its reference axis points at.)
    #[serde(default)]
    pub target_p90: Option<String>,
    /// With `target_p90`: the longest device time of one measurement (as `measure
    /// --max-time`; default twice the station's plan).
    #[serde(default)]
    pub max_time: Option<String>,
    /// Each preliminary dwell (default 10s; with `target_p90` or `max_time`, the fast
    /// timing's: 3s, or 1s for the symmetric scheme).
    #[serde(default)]
    pub preliminary: Option<String>,
    /// The classic scheme's closing check dwell, as `measure --heading-check`:
    /// "auto" (the default), "0" or a duration.
    #[serde(default)]
    pub heading_check: Option<String>,
    /// Instrument profile (default dup4).
    #[serde(default)]
    pub profile: Option<String>,
    /// Journal path, relative to the plan (default: the plan's name with `.jsonl`).
    #[serde(default)]
    pub journal: Option<String>,
    /// Grid for bearings (default utm): `utm`, `gk` (6° zones) or `gk3` (3° zones).
    #[serde(default)]
    pub grid: Option<Grid>,
    /// Datum of the grid's coordinates: `wgs84` for utm; `sk42` (default), `sk95` or `gsk2011`
    /// for gk and gk3. Station and GNSS coordinates are always WGS-84.
    #[serde(default)]
    pub datum: Option<crate::geodesy::Datum>,
    /// One zone for every station (a crew working across a zone edge); default:
    /// each station's own.
    #[serde(default)]
    pub zone: Option<u32>,
    /// Units of the report (default deg, dms).
    #[serde(default)]
    pub units: Option<Vec<AngleUnit>>,
    /// Serial rate (default 115200).
    #[serde(default)]
    pub baud: Option<u32>,
    /// Dwell repeats after motion (default 0).
    #[serde(default)]
    pub retry_on_motion: Option<u32>,
    /// The magnetic field the unit stands in: `vehicle` (the default) or `earth`
    /// (the World Magnetic Model's at each station, which needs its `lon`).
    #[serde(default)]
    pub field: Option<String>,
    /// `earth`'s anomaly allowance, Oe, 1σ per horizontal component (default 0.1).
    #[serde(default)]
    pub field_anomaly_oe: Option<f64>,
    /// The date the field model is taken at, YYYY-MM-DD (default: the day of each
    /// measurement, UTC).
    #[serde(default)]
    pub field_date: Option<String>,
    /// What a failed measurement does: `stop` (default), `skip`, `retry:N`.
    pub on_failure: Option<String>,
    /// The stations, in order.
    pub station: Vec<Station>,
}

/// One station of a plan.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Station {
    /// Station id.
    pub id: String,
    /// Latitude, degrees (or from `--gnss`): a number, or text as `--lat` takes it
    /// ("55°42′N", "33.9S").
    #[serde(default, deserialize_with = "coordinate::lat")]
    pub lat: Option<f64>,
    /// Latitude 1σ, arcsec (default: the profile's).
    #[serde(default)]
    pub lat_sigma_arcsec: Option<f64>,
    /// Longitude, degrees east (for the grid bearing and the field): a number, or
    /// text as `--lon` takes it ("37°36′E", "122.4W").
    #[serde(default, deserialize_with = "coordinate::lon")]
    pub lon: Option<f64>,
    /// Height, m.
    #[serde(default)]
    pub height: Option<f64>,
    /// Measurements at this station (default 1).
    #[serde(default = "one")]
    pub repeats: u32,
    /// Target the reference axis points at.
    #[serde(default)]
    pub target: Option<String>,
    /// Known true azimuth of the target, degrees (a baseline: gives the instrument constant).
    #[serde(default)]
    pub known_azimuth: Option<f64>,
    /// A note.
    #[serde(default)]
    pub note: Option<String>,
    /// Deflection of the vertical, north–south component ξ, arcsec (a geoid
    /// model's or the map sheet's): it does not enter a horizontal line's azimuth,
    /// and is kept with the station.
    #[serde(default)]
    pub xi_arcsec: Option<f64>,
    /// Deflection of the vertical, east–west component η, arcsec: the gyro's
    /// astronomic azimuth is the geodetic one plus η·tan φ (Laplace's equation).
    #[serde(default)]
    pub eta_arcsec: Option<f64>,
    /// Lines to other points, read at this station (`[[station.line]]`): the report
    /// gives each one's true and grid azimuth, to orient a traverse.
    #[serde(default, rename = "line", skip_serializing_if = "Vec::is_empty")]
    pub lines: Vec<Line>,
}

/// A line from a station to another point: the horizontal angle from the unit's
/// reference axis to it, clockwise seen from above, as a theodolite or total
/// station on the same setup reads it.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    /// The point the line goes to.
    pub to: String,
    /// Horizontal angle from the reference axis to the point, degrees, 0 ≤ a < 360.
    pub angle: f64,
    /// The angle's 1σ, arcsec (default 5″).
    #[serde(default = "five")]
    pub sigma_arcsec: f64,
    /// Horizontal distance to the point, m, reduced to the grid's plane (a polar
    /// survey: the report gives the point's grid coordinates, and the gama-local
    /// export adjusts them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
    /// The distance's 1σ, m (default 0.003 m, with a distance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_sigma_m: Option<f64>,
}

/// The 1σ of a line's distance when the plan gives none, m.
pub const DEFAULT_DISTANCE_SIGMA_M: f64 = 0.003;

fn five() -> f64 {
    5.0
}

fn one() -> u32 {
    1
}

/// Where a measurement was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Position {
    /// Latitude (degrees in the journal).
    #[serde(rename = "lat_deg")]
    pub lat: crate::site::Latitude,
    /// Latitude 1σ, arcsec.
    pub lat_sigma_arcsec: Option<f64>,
    /// Longitude, degrees.
    pub lon_deg: Option<f64>,
    /// Height, m.
    pub height_m: Option<f64>,
    /// `plan`, or the GNSS receiver and its sentence.
    pub source: String,
}

/// One journal line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// [`ENTRY_SCHEMA`].
    pub schema: String,
    /// Unique id of this measurement: station, repeat and the run's start time.
    /// Journals written before it existed have none; (station, repeat) stands in.
    #[serde(default)]
    pub id: String,
    /// Station id.
    pub station: String,
    /// Repeat number, from 1.
    pub repeat: u32,
    /// Where.
    pub position: Position,
    /// Target.
    pub target: Option<String>,
    /// Known azimuth of the target, degrees.
    pub known_azimuth_deg: Option<f64>,
    /// Grid position and convergence, if the longitude is known.
    pub grid: Option<GridPoint>,
    /// The station's deflection of the vertical (ξ, η), arcsec, where the plan gave it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deflection_arcsec: Option<(f64, f64)>,
    /// Grid azimuth, degrees: the astronomic (gyro) azimuth − η·tan φ (the WGS-84
    /// geodetic azimuth), + the datum's Laplace term, − the convergence.
    pub grid_azimuth_deg: Option<f64>,
    /// Lines read at the station (from the plan).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lines: Vec<Line>,
    /// The plan's units, for `survey report` (absent in older journals).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<Vec<crate::units::AngleUnit>>,
    /// The measurement.
    pub measurement: Measurement,
}

impl Entry {
    /// Whether the entry's figures are possible: an azimuth in 0–360°, a σ and a
    /// p90 that are finite and positive, a latitude within ±90°, pitch and roll
    /// within ±90°. A journal is a file anyone can edit; an impossible figure
    /// makes the line untrusted rather than a wrong statistic.
    pub fn check(&self) -> Result<(), String> {
        let m = &self.measurement;
        let a = &m.azimuth;
        // An absurd figure shown as 1e308, not as 309 digits.
        let g =
            |x: f64| if x.is_finite() && x.abs() < 1e6 { x.to_string() } else { format!("{x:e}") };
        let in_circle = |x: f64| x.is_finite() && (0.0..360.0).contains(&x);
        let sigma = |x: f64| x.is_finite() && x > 0.0 && x <= 180.0;
        if !in_circle(a.deg) {
            return Err(format!("azimuth {}° is not in 0–360°", g(a.deg)));
        }
        if !sigma(a.sigma_deg) {
            return Err(format!("azimuth σ {}° is not a positive angle", g(a.sigma_deg)));
        }
        if let Some(p) = a.p90_deg.filter(|p| !sigma(*p)) {
            return Err(format!("azimuth p90 {}° is not a positive angle", g(p)));
        }
        for (name, t) in [("pitch", &m.pitch), ("roll", &m.roll)] {
            let possible = t.deg.is_finite()
                && t.deg.abs() <= 90.0
                && t.sigma_deg.is_finite()
                && t.sigma_deg >= 0.0;
            if !possible {
                return Err(format!("{name} {}° ± {}° is not possible", g(t.deg), g(t.sigma_deg)));
            }
        }
        // The measurement's latitude is a site's (or the gyro's within one's range).
        if let Err(e) = crate::site::Latitude::from_deg(m.latitude_deg) {
            return Err(format!("latitude: {e}"));
        }
        if let Some(x) = self.grid_azimuth_deg.filter(|x| !x.is_finite()) {
            return Err(format!("grid azimuth {}° is not a number", g(x)));
        }
        if let Some(k) = self.known_azimuth_deg.filter(|k| !in_circle(*k)) {
            return Err(format!("known azimuth {}° is not in 0–360°", g(k)));
        }
        Ok(())
    }
}

/// A station's coordinates as a number or as text, read by the same parsers as
/// `--lat` and `--lon` (one rule for every place a coordinate is written).
mod coordinate {
    use serde::{Deserialize, Deserializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum NumberOrText {
        Number(f64),
        Text(String),
    }

    fn read<'de, D: Deserializer<'de>>(
        d: D,
        parse: fn(&str) -> Result<f64, String>,
    ) -> Result<Option<f64>, D::Error> {
        match NumberOrText::deserialize(d)? {
            NumberOrText::Number(x) => Ok(Some(x)),
            NumberOrText::Text(t) => parse(&t).map(Some).map_err(serde::de::Error::custom),
        }
    }

    pub fn lat<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        read(d, |t| t.parse::<crate::site::Latitude>().map(|l| l.deg()).map_err(|e| e.to_string()))
    }

    pub fn lon<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        read(d, |t| t.parse::<crate::site::Longitude>().map(|l| l.deg()).map_err(|e| e.to_string()))
    }
}
