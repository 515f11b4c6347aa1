//! The JSON output: versioned serde types of a measurement result
//! (`docs/output.md`). Every field names its unit.

use serde::{Deserialize, Serialize};

use crate::solve::Budget;

/// Schema tag of [`Measurement`].
pub const MEASUREMENT_SCHEMA: &str = "gyrocompass/measurement/v1";

/// An angle with its error bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngleOut {
    /// Value, degrees.
    pub deg: f64,
    /// 1σ, degrees.
    pub sigma_deg: f64,
    /// Two-sided p = 0.9 bound, degrees (azimuth only).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub p90_deg: Option<f64>,
}

/// Text made safe inside XML or HTML elements and attribute values.
pub fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The program that wrote a result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Program {
    /// `gyrocompass`.
    pub name: String,
    /// Its version (Cargo's).
    pub version: String,
}

impl Program {
    /// This program.
    pub fn this() -> Program {
        Program { name: env!("CARGO_PKG_NAME").into(), version: env!("CARGO_PKG_VERSION").into() }
    }
}

/// One phase of the method as it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseOut {
    /// `preliminary`, `plus`, `minus`, `plus2`, `pNNa`/`pNNb` (multi).
    pub name: String,
    /// Platform position 0–15.
    pub position: u8,
    /// Platform angle from the encoder, degrees.
    pub encoder_deg: f64,
    /// Device time at the start, s since the unit booted.
    pub start_s: f64,
    /// Dwell, s of device time.
    pub duration_s: f64,
    /// Samples used.
    pub samples: usize,
    /// Mean gyro rate, °/h.
    pub rate_deg_h: f64,
    /// Mean of accelerometer A, g₀.
    pub accel_a_g: f64,
    /// Mean of accelerometer B, g₀.
    pub accel_b_g: f64,
    /// Times the dwell was repeated after motion.
    #[serde(default)]
    pub repeats: u32,
}

/// The unit that measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeviceOut {
    /// Model.
    pub model: String,
    /// Serial number.
    pub serial: u32,
    /// Firmware version.
    pub firmware: String,
    /// True if this was the simulated unit.
    pub simulated: bool,
    /// The simulated unit's scenario, if simulated.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub scenario: Option<String>,
    /// The port, as given.
    pub port: String,
}

/// Quality figures of the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualityOut {
    /// Gyro noise seen in the data / the profile's (√ variance ratio).
    pub noise_ratio: Option<f64>,
    /// Degrees of freedom behind `noise_ratio`.
    pub noise_dof: Option<f64>,
    /// Fitted horizontal Earth rate / (Ω cos φ), where the positions determine it.
    pub horizontal_rate_ratio: Option<f64>,
    /// 1σ of `horizontal_rate_ratio`.
    pub horizontal_rate_sigma: Option<f64>,
    /// Every self-check with its statistic, limits and verdict (`docs/output.md`).
    #[serde(default)]
    pub checks: Vec<crate::solve::checks::Check>,
    /// Estimated zero drift, °/h.
    pub drift_deg_h: f64,
    /// Estimated drift trend, °/h per hour, where it was an unknown.
    pub trend_deg_h_per_h: Option<f64>,
    /// Rough azimuth from the preliminary, degrees.
    pub rough_azimuth_deg: Option<f64>,
    /// Link retries during the measurement.
    pub link_retries: u64,
    /// Rejected frames during the measurement.
    pub link_bad_frames: u64,
}

/// One measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// [`MEASUREMENT_SCHEMA`].
    pub schema: String,
    /// The program that made this result (absent in results of versions before it).
    #[serde(default)]
    pub program: Program,
    /// True azimuth of the reference axis, degrees in [0, 360), with σ and p = 0.9.
    pub azimuth: AngleOut,
    /// Pitch, degrees (nose up positive), 1σ.
    pub pitch: AngleOut,
    /// Roll, degrees (right side down positive), 1σ.
    pub roll: AngleOut,
    /// Latitude used, degrees.
    pub latitude_deg: f64,
    /// 1σ of the latitude, degrees, where it came from the gyro.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latitude_sigma_deg: Option<f64>,
    /// `given` (the user's or the plan's) or `gyro` (`--lat auto:N|S`).
    #[serde(default = "given")]
    pub latitude_source: String,
    /// Scheme name.
    pub scheme: String,
    /// Azimuth formula.
    pub method: String,
    /// Instrument profile of the a priori terms.
    pub profile: String,
    /// The a posteriori error budget (the one `azimuth` reports).
    pub budget: Budget,
    /// The a priori budget of the same scheme and latitude, for comparison.
    pub budget_a_priori: Budget,
    /// The phases as they ran.
    pub phases: Vec<PhaseOut>,
    /// The unit.
    pub device: DeviceOut,
    /// Host UTC time at the start, RFC 3339.
    pub started_utc: String,
    /// Device time from the first to the last dwell sample, s.
    pub duration_s: f64,
    /// Host wall time of the whole command, s (volatile).
    pub wall_s: f64,
    /// Fit quality.
    pub quality: QualityOut,
    /// The site's magnetic field, where its longitude is known: the declination
    /// (the model's, with its 1σ) and the magnetic azimuth of the reference axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub magnetic: Option<crate::field::MagneticOut>,
    /// Warnings a user must read.
    pub warnings: Vec<String>,
}

fn given() -> String {
    "given".into()
}

pub use crate::units::utc_now;

/// What one run of the method produced, for [`Measurement::from_run`].
pub struct RunFacts<'a> {
    /// The solver's answer.
    pub solution: &'a crate::solve::Solution,
    /// The latitude used, degrees.
    pub latitude_deg: f64,
    /// Its 1σ where it came from the gyro, degrees.
    pub latitude_sigma_deg: Option<f64>,
    /// Scheme name.
    pub scheme: String,
    /// `exact` or `paper`.
    pub method: String,
    /// Profile name.
    pub profile: String,
    /// The a priori budget of the same scheme and latitude.
    pub budget_a_priori: crate::solve::Budget,
    /// Every dwell.
    pub phases: Vec<PhaseOut>,
    /// The unit.
    pub device: DeviceOut,
    /// Host time at the start, RFC 3339.
    pub started_utc: String,
    /// Device time from the first to the last dwell sample, s.
    pub duration_s: f64,
    /// Host time of the whole command, s.
    pub wall_s: f64,
    /// Link retries during the run.
    pub link_retries: u64,
    /// Bad frames during the run.
    pub link_bad_frames: u64,
    /// The declination and the magnetic azimuth, where the longitude is known.
    pub magnetic: Option<crate::field::MagneticOut>,
    /// Everything a user must read.
    pub warnings: Vec<String>,
}

impl Measurement {
    /// The result of one run, in the output's units.
    pub fn from_run(r: RunFacts<'_>) -> Measurement {
        use crate::units::{rad_s_to_deg_h, wrap_deg_360};
        let sol = r.solution;
        Measurement {
            schema: MEASUREMENT_SCHEMA.into(),
            program: Program::this(),
            azimuth: AngleOut {
                deg: wrap_deg_360(sol.heading_rad.to_degrees()),
                sigma_deg: sol.budget.sigma_deg,
                p90_deg: Some(sol.budget.p90_deg),
            },
            pitch: AngleOut {
                deg: sol.pitch_rad.to_degrees(),
                sigma_deg: sol.pitch_sigma_rad.to_degrees(),
                p90_deg: None,
            },
            roll: AngleOut {
                deg: sol.roll_rad.to_degrees(),
                sigma_deg: sol.roll_sigma_rad.to_degrees(),
                p90_deg: None,
            },
            latitude_deg: r.latitude_deg,
            latitude_sigma_deg: r.latitude_sigma_deg,
            latitude_source: if r.latitude_sigma_deg.is_some() { "gyro" } else { "given" }.into(),
            scheme: r.scheme,
            method: r.method,
            profile: r.profile,
            budget: sol.budget.clone(),
            budget_a_priori: r.budget_a_priori,
            phases: r.phases,
            device: r.device,
            started_utc: r.started_utc,
            duration_s: r.duration_s,
            wall_s: r.wall_s,
            quality: QualityOut {
                noise_ratio: sol.noise_ratio.map(|x| x.0),
                noise_dof: sol.noise_ratio.map(|x| x.1),
                horizontal_rate_ratio: sol.horizontal_rate_ratio,
                horizontal_rate_sigma: sol.horizontal_rate_sigma,
                checks: sol.checks.clone(),
                drift_deg_h: rad_s_to_deg_h(sol.drift_rad_s),
                trend_deg_h_per_h: sol.trend_rad_s2.map(|t| rad_s_to_deg_h(t) * 3600.0),
                rough_azimuth_deg: sol.rough_heading_rad.map(|x| wrap_deg_360(x.to_degrees())),
                link_retries: r.link_retries,
                link_bad_frames: r.link_bad_frames,
            },
            magnetic: r.magnetic,
            warnings: r.warnings,
        }
    }
}
