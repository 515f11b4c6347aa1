//! Pure computation: from what the unit measured to the true azimuth of the
//! reference axis, pitch and roll, with the error budget.
//!
//! Owns the estimators and the error budget. It must not touch I/O, clocks or the
//! protocol: its inputs are plain numbers in SI units (rad, s, g₀), already scaled by
//! the unit's constants. See `docs/error-budget.md` for the derivations.
//!
//! Steps, for any set of positions:
//! 1. Tilts: least squares over the two accelerometers of every dwell, with both
//!    biases as unknowns wherever the positions allow (`tilts`).
//! 2. Gyro: generalised least squares over the angle increments of the dwells, with
//!    the Earth-rate components in the platform plane, the zero drift and (where the
//!    design allows, or on request from samples inside the dwells) its linear trend.
//! 3. Azimuth: the exact rotation through the measured tilts and encoder angles
//!    (no small-angle approximation); with opposite positions only, the component
//!    across the SA follows from |Ω_h| = Ω·cos φ and its sign from the preliminary.
//! 4. Budget: every term is the response of this same estimator to one error source
//!    at its 1σ size, so it holds for every scheme, latitude and tilt.

mod budget;
pub mod checks;
mod fit;
mod heading;
mod noise;
mod prepare;
mod synth;
pub mod target;
mod tilts;

pub use budget::{
    a_priori_budget, a_priori_budget_of, a_priori_budget_timed, noise_scale, paper_budget,
    quiet_unit, Budget, BudgetTerm, Term, P90_FACTOR, Z_NOISE_CONFLICT,
};
pub use heading::preliminary_heading;
pub use noise::dwell_noise_ratio;
pub use synth::{synthesize, SynthOptions, PRELIMINARY_POSITIONS};

use fit::*;
use heading::*;
use noise::*;
use prepare::*;
use tilts::*;

use serde::Serialize;

use crate::profile::Profile;
use crate::units::wrap_rad_pi;

use crate::site::Latitude;
pub use crate::site::MAX_LATITUDE_DEG;

/// Shortest fine dwell a measurement or a budget takes, s.
pub const MIN_DWELL_S: f64 = 2.0;

/// One accumulation at a locked platform position.
#[derive(Debug, Clone, PartialEq)]
pub struct Dwell {
    /// Phase label (`preliminary`, `plus`, `minus`, …).
    pub label: String,
    /// Working position 0–15.
    pub position: u8,
    /// Platform angle read by the encoder, rad, clockwise from the reference axis.
    pub platform_rad: f64,
    /// Gyro angle points (device time s, cumulative gyro angle rad), ascending in
    /// time: at least the dwell's start and end, and the samples between if known.
    pub gyro: Vec<(f64, f64)>,
    /// Mean of accelerometer A over the dwell, g₀.
    pub accel_a_g: f64,
    /// Mean of accelerometer B over the dwell, g₀.
    pub accel_b_g: f64,
    /// Accelerometer white noise density seen in this dwell's samples, g₀/√Hz (the
    /// larger of the two axes), if measured. The tilt consistency check uses the
    /// larger of this and the profile's figure.
    pub accel_noise_g_rthz: Option<f64>,
    /// One-pulse steps of the counter, ascending in time, where the samples show
    /// them: the first in each whole second of device time, and the dwell's last.
    /// There the angle is known to a fraction of a pulse, not to a whole one
    /// (`docs/error-budget.md`, reading the counter at its one-pulse steps).
    pub edges: Vec<PulseEdge>,
}

/// A step of the gyro counter by one pulse between two successive samples: the
/// angle crossed a whole pulse in between, so at the later sample it is that whole
/// pulse plus what the rate adds in part of one sample period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseEdge {
    /// Device time of the later sample, s.
    pub t_s: f64,
    /// The cumulative gyro angle it read (whole pulses), rad.
    pub angle_rad: f64,
    /// The count went up (true) or down.
    pub rising: bool,
    /// Device time since the sample before, s.
    pub gap_s: f64,
}

/// The one-pulse steps a dwell keeps as its samples come: the first in each whole
/// second of device time, and the latest (memory of one per second).
#[derive(Debug, Clone, Default)]
pub struct EdgeKeeper {
    kept: Vec<PulseEdge>,
    latest: Option<PulseEdge>,
}

impl EdgeKeeper {
    /// Take the step between two successive samples (time s, count, angle rad), if
    /// it is one.
    #[inline]
    pub fn push(&mut self, prev: (f64, i64, f64), next: (f64, i64, f64)) {
        // Most samples of a dwell read the count of the one before.
        if next.1 == prev.1 {
            return;
        }
        let Some(e) = PulseEdge::between(prev, next) else { return };
        if self.kept.last().is_none_or(|k| e.t_s.floor() > k.t_s.floor()) {
            self.kept.push(e);
        }
        self.latest = Some(e);
    }

    /// The steps kept, the latest one last.
    pub fn edges(&self) -> Vec<PulseEdge> {
        let mut v = self.kept.clone();
        if let Some(l) = self.latest.filter(|l| v.last().is_none_or(|k| k.t_s < l.t_s)) {
            v.push(l);
        }
        v
    }
}

impl PulseEdge {
    /// The edge between samples `prev` and `next` (time s, count, angle rad), if
    /// the count stepped by exactly one pulse.
    pub fn between(prev: (f64, i64, f64), next: (f64, i64, f64)) -> Option<PulseEdge> {
        let step = next.1.checked_sub(prev.1)?;
        (step.abs() == 1 && next.0 > prev.0).then_some(PulseEdge {
            t_s: next.0,
            angle_rad: next.2,
            rising: step > 0,
            gap_s: next.0 - prev.0,
        })
    }
}

impl Dwell {
    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        match (self.gyro.first(), self.gyro.last()) {
            (Some(a), Some(b)) => b.0 - a.0,
            _ => 0.0,
        }
    }
    /// Mean gyro rate over the dwell, rad/s.
    pub fn mean_rate_rad_s(&self) -> f64 {
        match (self.gyro.first(), self.gyro.last()) {
            (Some(a), Some(b)) if b.0 > a.0 => (b.1 - a.1) / (b.0 - a.0),
            _ => f64::NAN,
        }
    }
}

/// How the azimuth is computed from the gyro estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Exact rotation through tilts and encoder angles (default).
    Exact,
    /// The paper's eq. (9): cos ψ₊ = [ΔΘ/(2TΩ) − sin φ sin e₊]/(cos φ cos e₊),
    /// azimuth = ψ₊ − α₊. First order in the tilts; for comparison.
    Paper,
}

/// Whether the zero drift's linear trend is an unknown of the gyro fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TrendMode {
    /// Estimate it where the dwells' means determine it at no cost (symmetric and
    /// palindromic schemes); otherwise leave it out and budget it.
    Auto,
    /// Never estimate it (budget it a priori).
    Off,
    /// Estimate it from blocks inside each dwell, even with two positions.
    Samples,
}

impl Method {
    /// Parse `exact` or `paper`.
    pub fn parse(s: &str) -> Result<Method, crate::error::InputError> {
        match s {
            "exact" => Ok(Method::Exact),
            "paper" => Ok(Method::Paper),
            _ => Err(format!("unknown method `{s}`; known: exact, paper").into()),
        }
    }
}

impl TrendMode {
    /// Parse `auto`, `off` or `samples`.
    pub fn parse(s: &str) -> Result<TrendMode, crate::error::InputError> {
        match s {
            "auto" => Ok(TrendMode::Auto),
            "off" => Ok(TrendMode::Off),
            "samples" => Ok(TrendMode::Samples),
            _ => Err(format!("unknown trend mode `{s}`; known: auto, off, samples").into()),
        }
    }
}

/// Options of the solver.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Azimuth formula.
    pub method: Method,
    /// Trend handling.
    pub trend: TrendMode,
    /// Block length for [`TrendMode::Samples`] and the a posteriori noise estimate, s.
    pub block_s: f64,
    /// Prior weight of the profile's gyro noise, in degrees of freedom, against the
    /// noise seen in the data (see `docs/error-budget.md` §a posteriori).
    pub prior_dof: f64,
    /// The preliminary dwells' gyro data are rows of the fine fit (not only of the
    /// rough azimuth and the tilts).
    pub preliminary_in_fit: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            method: Method::Exact,
            trend: TrendMode::Auto,
            block_s: 10.0,
            prior_dof: 50.0,
            preliminary_in_fit: true,
        }
    }
}

/// Everything the solver needs.
#[derive(Debug, Clone)]
pub struct SolveInput {
    /// Rough dwells (preliminary): used for tilts, for the rough azimuth that
    /// resolves the sign, and (`SolveOptions::preliminary_in_fit`) in the fine fit.
    pub preliminary: Vec<Dwell>,
    /// Fine dwells ("+", "−", …).
    pub dwells: Vec<Dwell>,
    /// Site latitude.
    pub lat: Latitude,
    /// Angle of one gyro pulse, rad (0 for unquantised data).
    pub pulse_rad: f64,
    /// A priori error figures.
    pub profile: Profile,
    /// Options.
    pub options: SolveOptions,
}

/// What the solver found.
#[derive(Debug, Clone, Serialize)]
pub struct Solution {
    /// True azimuth of the reference axis, rad, in (−π, π].
    pub heading_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// 1σ of the azimuth, rad (the budget's total).
    pub heading_sigma_rad: f64,
    /// 1σ of pitch, rad.
    pub pitch_sigma_rad: f64,
    /// 1σ of roll, rad.
    pub roll_sigma_rad: f64,
    /// Rough azimuth from preliminary and fine dwells together, rad, if it could be formed.
    pub rough_heading_rad: Option<f64>,
    /// Estimated zero drift, rad/s.
    pub drift_rad_s: f64,
    /// Estimated drift trend, rad/s², if it was an unknown.
    pub trend_rad_s2: Option<f64>,
    /// Fitted horizontal Earth rate / (Ω·cos φ), where the positions determine it
    /// (self-check: a wrong latitude or scale factor shows as a ratio away from 1).
    pub horizontal_rate_ratio: Option<f64>,
    /// 1σ of `horizontal_rate_ratio`.
    pub horizontal_rate_sigma: Option<f64>,
    /// Gyro noise seen in the data over the profile's (√ of the variance ratio), and its dof.
    pub noise_ratio: Option<(f64, f64)>,
    /// The self-checks, passed and failed (`checks`); the caller refuses on a failure.
    pub checks: Vec<checks::Check>,
    /// The error budget.
    pub budget: Budget,
    /// Warnings: conditions that did not stop the solution but that a user must see.
    pub warnings: Vec<String>,
}

/// Why no azimuth could be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// |latitude| beyond [`MAX_LATITUDE_DEG`] (the latitude from the gyro).
    #[error(transparent)]
    Latitude(#[from] crate::site::SiteError),
    /// An input is NaN or infinite (its name: "accelerometer A of dwell `plus`").
    #[error("input `{0}` is not a finite number")]
    NonFinite(String),
    /// Fewer than two fine dwells.
    #[error("too few dwells: {0} fine dwell(s); at least two opposite positions are needed")]
    TooFew(usize),
    /// A dwell shorter than a second.
    #[error("too few dwells: dwell `{label}` lasts {duration_s:.3} s")]
    ShortDwell {
        /// The dwell.
        label: String,
        /// Its span, s.
        duration_s: f64,
    },
    /// A planned dwell shorter than the method takes ([`MIN_DWELL_S`]).
    #[error("too few dwells: a dwell of {dwell_s} s: give at least {MIN_DWELL_S} s")]
    PlannedDwell {
        /// The dwell planned, s.
        dwell_s: f64,
    },
    /// A target that is not a positive angle.
    #[error("a target of {target_deg}°: give a positive angle")]
    TargetNotPositive {
        /// The target, degrees.
        target_deg: f64,
    },
    /// A target no dwell reaches a priori.
    #[error("a target of {} ({}) is out of reach for {profile} at {lat_deg}° with the {scheme} scheme: the best a priori {} is {} at a dwell of {}", target::small_angle(*.target_deg), .confidence.name(), .confidence.name(), target::small_angle(*.best_deg), crate::units::format_duration(*.best_dwell_s))]
    TargetOutOfReach {
        /// The target, degrees.
        target_deg: f64,
        /// Which figure it bounds.
        confidence: target::Confidence,
        /// The profile's name.
        profile: String,
        /// The latitude, degrees.
        lat_deg: f64,
        /// The scheme's name.
        scheme: String,
        /// The best bound a priori, degrees.
        best_deg: f64,
        /// At this dwell, s.
        best_dwell_s: f64,
    },
    /// A time limit that leaves no dwell after the turns and preliminary dwells.
    #[error("{} leaves no dwell: the turns and preliminary dwells take {}, and each dwell needs {:.0} s; allow at least {}", crate::units::format_duration(*.max_time_s), crate::units::format_duration(*.fixed_s), target::MIN_DWELL_WITHIN_LIMIT_S, crate::units::format_duration((*.fixed_s + 2.0 * target::MIN_DWELL_WITHIN_LIMIT_S).ceil()))]
    NoDwellWithin {
        /// The limit, s.
        max_time_s: f64,
        /// What the turns and the preliminary dwells take, s.
        fixed_s: f64,
    },
    /// A dwell's gyro points go back in time.
    #[error("degenerate positions: gyro points of dwell `{0}` are not ascending in time")]
    NotAscending(String),
    /// The dwells' positions do not determine the Earth-rate components and the
    /// drift (`trend`: with the drift's trend from the samples).
    #[error("degenerate positions: {}", if *.trend { "the drift trend cannot be estimated from these dwells" } else { "the dwells' positions do not determine the Earth-rate components and the drift" })]
    Undetermined {
        /// Whether the trend was to be estimated from the samples.
        trend: bool,
    },
    /// The fine dwells alone do not determine the Earth rate and the drift (the
    /// preliminary dwells refine them, they do not stand in for a reversal).
    #[error("degenerate positions: the fine dwells' positions do not determine the Earth-rate components and the drift")]
    FineUndetermined,
    /// The preliminary positions do not give both horizontal Earth-rate components.
    #[error("degenerate positions: the preliminary positions do not give both horizontal Earth-rate components")]
    PreliminaryComponents,
    /// The accelerometers' fit has no solution (the linear algebra's reason).
    #[error("degenerate positions: {0}")]
    TiltFit(&'static str),
    /// The gyro's horizontal Earth rate fits no latitude.
    #[error("degenerate positions: the gyro's horizontal Earth rate is {over_omega:.4} × Ω: no latitude fits it (the equator, or a fault)")]
    NoLatitudeFits {
        /// The horizontal rate over the Earth's rate Ω (a ratio).
        over_omega: f64,
    },
    /// Two opposite positions without a preliminary dwell elsewhere: the sign of
    /// the azimuth cannot be resolved.
    #[error("the azimuth's sign is ambiguous: two opposite positions give the Earth rate along the SA only; a preliminary dwell at another position is needed")]
    OppositeOnly,
    /// The paper's method without a rough azimuth.
    #[error("the azimuth's sign is ambiguous: the paper method needs a rough azimuth")]
    NoRoughAzimuth,
    /// The latitude from the gyro was asked of positions that do not give both
    /// horizontal Earth-rate components (a scheme of more positions does).
    #[error("the latitude from the gyro needs positions that give both horizontal Earth-rate components")]
    LatitudeUnobservable,
    /// The latitude from the gyro is too uncertain to use (near the equator).
    #[error("the latitude from the gyro, {lat_deg:.2}°, is uncertain by {sigma_deg:.1}°: too near the equator for this method; give the site's latitude")]
    LatitudeUncertain {
        /// The latitude found, degrees.
        lat_deg: f64,
        /// Its 1σ, degrees.
        sigma_deg: f64,
    },
    /// The accelerometers give a tilt over 30°.
    #[error("implausible tilt: the accelerometers give a tilt of {tilt_deg:.1}° (> 30°): not a static setup, or an accelerometer fault")]
    Tilt {
        /// The tilt, degrees.
        tilt_deg: f64,
    },
}

impl SolveError {
    /// Every solver error is the input's: a usage error (a measurement that fails
    /// to solve is a self-check failure, `MeasureError::Solve`).
    pub fn class(&self) -> crate::error::Class {
        crate::error::Class::Usage
    }

    /// What would let the solution go on, where known.
    pub fn remedy(&self) -> Option<crate::error::Remedy> {
        match self {
            SolveError::LatitudeUnobservable => Some(crate::error::Remedy::MorePositions),
            SolveError::LatitudeUncertain { .. } => Some(crate::error::Remedy::Latitude),
            _ => None,
        }
    }
}

/// The site latitude from the gyro alone: the horizontal Earth rate it measured is
/// Ω·cos φ, so |φ| = acos(|Ω_h|/Ω), with the hemisphere given (`north`). Iterated,
/// since the vertical Earth rate's share through the tilts depends on φ. Returns
/// (φ, 1σ of φ), rad. Needs positions that give both horizontal components, and
/// fails near the equator (cos φ ≈ 1 leaves |φ| ill-determined) and the poles.
pub fn latitude_from_gyro(input: &SolveInput, north: bool) -> Result<(f64, f64), SolveError> {
    let mut lat = if north { 45f64.to_radians() } else { -45f64.to_radians() };
    let mut sigma = f64::NAN;
    // The dwells and their noise do not depend on φ: prepared once; only the
    // latitude-dependent parts (local gravity, the Earth-rate split) are redone.
    let mut inp = input.clone();
    inp.lat = Latitude::from_rad(lat)?;
    let mut p = prepare(&inp)?;
    let noise = noise_ratio(&p, &inp).map_or(1.0, |r| r.0);
    for _ in 0..8 {
        p.lat = lat;
        let (up, _) = tilts(&p, &inp.profile)?;
        let (r, sr) = checks::horizontal_rate(&p, &up, &inp.profile, inp.pulse_rad, noise)
            .ok_or(SolveError::LatitudeUnobservable)?;
        let c = r * lat.cos();
        if !(c.is_finite() && c > 0.0 && c < 1.0) {
            return Err(SolveError::NoLatitudeFits { over_omega: c });
        }
        let new = c.acos().copysign(if north { 1.0 } else { -1.0 });
        // σ(φ) = σ(cos φ)/sin φ, σ(cos φ) = σ_r·cos φ.
        sigma = sr * c / new.sin().abs();
        let done = (new - lat).abs() < 1e-10;
        lat = new;
        if done {
            break;
        }
    }
    let lat = Latitude::from_rad(lat)?.rad();
    if !(sigma.is_finite() && sigma < 2f64.to_radians()) {
        return Err(SolveError::LatitudeUncertain {
            lat_deg: lat.to_degrees(),
            sigma_deg: sigma.to_degrees(),
        });
    }
    Ok((lat, sigma))
}

/// Solve one measurement: azimuth, tilts and the a posteriori budget.
pub fn solve(input: &SolveInput) -> Result<Solution, SolveError> {
    let prep = prepare(input)?;
    let (up0, _) = tilts(&prep, &input.profile)?;
    let rough = rough(&prep, &up0);
    let nominal = core(&prep, input, rough.map(|r| r.1), rough.map(|r| r.0))?;
    let (pitch, roll) = pitch_roll(&nominal.up);
    let mut warnings = nominal.warnings.clone();

    let noise_ratio = noise_ratio(&prep, input);
    if let Some((r, dof)) = noise_ratio {
        if noise_scale(input.options.prior_dof, r, dof).1 {
            warnings.push(format!(
                "the gyro's noise is {r:.2} × its profile's on {dof:.0} degrees of freedom, more than the profile allows (p = 0.999): the error budget uses the noise the data show, not the profile's; characterise this unit (`gyrocompass characterise`) and measure with its profile"
            ));
        }
    }
    let mut checks = vec![];
    if let Some(c) = checks::tilt_consistency(&prep, &input.profile) {
        checks.push(c);
    }
    let hr = checks::horizontal_rate(
        &prep,
        &nominal.up,
        &input.profile,
        input.pulse_rad,
        noise_ratio.map_or(1.0, |r| r.0),
    );
    if let Some((r, sr)) = hr {
        checks.push(checks::latitude(r, sr, prep.lat));
    }
    if let Some((r, dof, quant_share)) = noise_total_ratio(&prep, input) {
        checks.push(checks::gyro_noise(r, dof, quant_share));
    }
    if let Some((rh, _)) = rough {
        let d = wrap_rad_pi(rh - nominal.heading).abs().to_degrees();
        if d > 10.0 {
            warnings.push(format!(
                "the rough azimuth differs from the fine one by {d:.1}°: the sign may be wrong; repeat the measurement"
            ));
        }
    }
    let mut budget = budget::sensitivity_budget(&prep, input, &nominal, noise_ratio, rough)?;
    if input.options.method == Method::Paper {
        // The approximation's own error, on this very geometry: the exact rotation
        // of the same fitted rates. A systematic, carried as a term of its own.
        let mut exact = input.clone();
        exact.options.method = Method::Exact;
        let e = core(&prep, &exact, rough.map(|r| r.1), rough.map(|r| r.0))?;
        let d = wrap_rad_pi(nominal.heading - e.heading).abs();
        let mut terms = budget.terms.clone();
        terms.push(BudgetTerm { name: Term::PaperModel, sigma_deg: d.to_degrees() });
        budget = Budget::from_terms(&budget.kind, &budget.model, terms);
    }
    let (pitch_sigma_rad, roll_sigma_rad) = budget::tilt_sigmas(&prep, input, &nominal)?;
    Ok(Solution {
        heading_rad: nominal.heading,
        pitch_rad: pitch,
        roll_rad: roll,
        heading_sigma_rad: budget.sigma_deg.to_radians(),
        pitch_sigma_rad,
        roll_sigma_rad,
        rough_heading_rad: rough.map(|r| r.0),
        drift_rad_s: nominal.p[if nominal.two_d { 2 } else { 1 }],
        trend_rad_s2: nominal.trend_col.map(|c| nominal.p[c]),
        horizontal_rate_ratio: hr.map(|h| h.0),
        horizontal_rate_sigma: hr.map(|h| h.1),
        noise_ratio,
        checks,
        budget,
        warnings,
    })
}

#[cfg(test)]
mod tests;
