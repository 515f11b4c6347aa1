//! Pure computation: from what the unit measured to the true azimuth of the
//! reference axis, pitch and roll, with the error budget.
//!
//! Owns the estimators and the error budget. It must not touch I/O, clocks or the
//! protocol: its inputs are plain numbers in SI units (rad, s, g₀), already scaled by
//! the unit's constants. See `docs/error-budget.md` for the derivations.
//!
//! Steps, for any set of positions:
//! 1. Tilts: least squares over the two accelerometers of every dwell, with both
//!    biases as unknowns wherever the positions allow ([`tilts`]).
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
mod synth;

pub use budget::{a_priori_budget, paper_budget, Budget, BudgetTerm, P90_FACTOR};
pub use synth::{synthesize, SynthOptions, PRELIMINARY_POSITIONS};

use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;

use crate::attitude::{accel_b_in_body, heading_from_north_in_body, sa_in_body};
use crate::earth::{normal_gravity_g0, OMEGA_E_RAD_S};
use crate::profile::Profile;
use crate::units::{deg_h_to_rad_s, wrap_rad_pi};

/// Highest |latitude| the method is used at, degrees: beyond it cos φ makes the
/// horizontal Earth rate too small for a meaningful azimuth.
pub const MAX_LATITUDE_DEG: f64 = 80.0;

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
    pub fn parse(s: &str) -> Result<Method, String> {
        match s {
            "exact" => Ok(Method::Exact),
            "paper" => Ok(Method::Paper),
            _ => Err(format!("unknown method `{s}`; known: exact, paper")),
        }
    }
}

impl TrendMode {
    /// Parse `auto`, `off` or `samples`.
    pub fn parse(s: &str) -> Result<TrendMode, String> {
        match s {
            "auto" => Ok(TrendMode::Auto),
            "off" => Ok(TrendMode::Off),
            "samples" => Ok(TrendMode::Samples),
            _ => Err(format!("unknown trend mode `{s}`; known: auto, off, samples")),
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
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            method: Method::Exact,
            trend: TrendMode::Auto,
            block_s: 10.0,
            prior_dof: 50.0,
        }
    }
}

/// Everything the solver needs.
#[derive(Debug, Clone)]
pub struct SolveInput {
    /// Rough dwells (preliminary): used for tilts and for the rough azimuth that
    /// resolves the sign, not for the fine gyro estimate.
    pub preliminary: Vec<Dwell>,
    /// Fine dwells ("+", "−", …).
    pub dwells: Vec<Dwell>,
    /// Site latitude, rad.
    pub lat_rad: f64,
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
    /// |latitude| beyond [`MAX_LATITUDE_DEG`], or not a number.
    #[error("latitude {0}° is outside ±80°: near the poles cos φ leaves too little horizontal Earth rate for a meaningful azimuth")]
    Latitude(f64),
    /// An input is NaN or infinite.
    #[error("input `{0}` is not a finite number")]
    NonFinite(String),
    /// Not enough dwells, or dwells too short.
    #[error("too few dwells: {0}")]
    TooFew(String),
    /// The positions do not determine the unknowns.
    #[error("degenerate positions: {0}")]
    Degenerate(String),
    /// The sign of the azimuth cannot be resolved.
    #[error("the azimuth's sign is ambiguous: {0}")]
    Ambiguous(String),
    /// The accelerometers give no plausible tilt.
    #[error("implausible tilt: {0}")]
    Tilt(String),
}

/// Gyro increments prepared once from the dwells' angle points.
#[derive(Debug, Clone)]
struct Incr {
    dwell: usize,
    t_a: f64,
    t_b: f64,
    dy: f64,
}

#[derive(Debug, Clone)]
struct Prepared {
    /// Dwell labels (fine dwells then preliminary).
    labels: Vec<String>,
    /// Measured accelerometer noise densities, g₀/√Hz (0 where unknown).
    accel_noise: Vec<f64>,
    alpha: Vec<f64>,
    accel_a: Vec<f64>,
    accel_b: Vec<f64>,
    /// Dwell durations, s (fine dwells then preliminary).
    dur: Vec<f64>,
    n_fine: usize,
    incr: Vec<Incr>,
    /// Mean rates of the preliminary dwells, rad/s.
    pre_rate: Vec<f64>,
    /// Mean rates of the fine dwells, rad/s.
    fine_rate: Vec<f64>,
    lat: f64,
}

/// Result of the core estimate for one (possibly perturbed) input.
#[derive(Debug, Clone)]
struct Core {
    heading: f64,
    up: Vector3<f64>,
    /// GLS parameters and gain.
    p: DVector<f64>,
    gain: DMatrix<f64>,
    two_d: bool,
    trend_col: Option<usize>,
    /// Root choice in the 1D case: component of north across the "+" SA.
    x_cross: Option<f64>,
    /// Increments' a priori covariance parts (white, quantisation).
    c_white: DMatrix<f64>,
    c_quant: DMatrix<f64>,
    /// The rows of the fit.
    rows: Vec<Row>,
    warnings: Vec<String>,
}

fn check_finite(name: &str, x: f64) -> Result<(), SolveError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(SolveError::NonFinite(name.to_string()))
    }
}

/// Validate a latitude in degrees for the method.
pub fn check_latitude_deg(lat_deg: f64) -> Result<(), SolveError> {
    if !lat_deg.is_finite() || lat_deg.abs() > MAX_LATITUDE_DEG {
        return Err(SolveError::Latitude(lat_deg));
    }
    Ok(())
}

fn prepare(input: &SolveInput) -> Result<Prepared, SolveError> {
    check_latitude_deg(input.lat_rad.to_degrees())?;
    check_finite("pulse weight", input.pulse_rad)?;
    if input.dwells.len() < 2 {
        return Err(SolveError::TooFew(format!(
            "{} fine dwell(s); at least two opposite positions are needed",
            input.dwells.len()
        )));
    }
    let block = input.options.block_s;
    let mut p = Prepared {
        labels: vec![],
        accel_noise: vec![],
        alpha: vec![],
        accel_a: vec![],
        accel_b: vec![],
        dur: vec![],
        n_fine: input.dwells.len(),
        incr: vec![],
        pre_rate: vec![],
        fine_rate: vec![],
        lat: input.lat_rad,
    };
    for (i, d) in input.dwells.iter().chain(&input.preliminary).enumerate() {
        for (name, x) in [
            ("platform angle", d.platform_rad),
            ("accelerometer A", d.accel_a_g),
            ("accelerometer B", d.accel_b_g),
        ] {
            check_finite(&format!("{} of dwell `{}`", name, d.label), x)?;
        }
        if d.gyro.len() < 2 || d.gyro.iter().any(|(t, a)| !t.is_finite() || !a.is_finite()) {
            return Err(SolveError::NonFinite(format!("gyro points of dwell `{}`", d.label)));
        }
        if d.gyro.windows(2).any(|w| w[1].0 <= w[0].0) {
            return Err(SolveError::Degenerate(format!(
                "gyro points of dwell `{}` are not ascending in time",
                d.label
            )));
        }
        let dur = d.duration_s();
        if dur < 1.0 {
            return Err(SolveError::TooFew(format!("dwell `{}` lasts {dur:.3} s", d.label)));
        }
        p.labels.push(d.label.clone());
        p.accel_noise.push(d.accel_noise_g_rthz.filter(|x| x.is_finite()).unwrap_or(0.0));
        p.alpha.push(d.platform_rad);
        p.accel_a.push(d.accel_a_g);
        p.accel_b.push(d.accel_b_g);
        p.dur.push(dur);
        if i < p.n_fine {
            p.fine_rate.push(d.mean_rate_rad_s());
            // Block boundaries about every `block` seconds; the last block is at
            // least half a block long.
            let mut bounds = vec![0usize];
            for (k, pt) in d.gyro.iter().enumerate().skip(1) {
                if pt.0 - d.gyro[*bounds.last().unwrap()].0 >= block {
                    bounds.push(k);
                }
            }
            let last = d.gyro.len() - 1;
            if *bounds.last().unwrap() != last {
                if bounds.len() > 1
                    && d.gyro[last].0 - d.gyro[*bounds.last().unwrap()].0 < block / 2.0
                {
                    bounds.pop();
                }
                bounds.push(last);
            }
            for w in bounds.windows(2) {
                let (a, b) = (d.gyro[w[0]], d.gyro[w[1]]);
                p.incr.push(Incr { dwell: i, t_a: a.0, t_b: b.0, dy: b.1 - a.1 });
            }
        } else {
            p.pre_rate.push(d.mean_rate_rad_s());
        }
    }
    Ok(p)
}

/// A least-squares tilt fit over a set of dwells.
#[derive(Debug, Clone)]
struct TiltFit {
    /// Up in body axes (unit norm).
    up: Vector3<f64>,
    /// Whether the accelerometer biases were unknowns of the fit.
    with_bias: bool,
    /// Residuals (A, B) of each dwell of the fit, in its order, units of local g.
    resid: Vec<(f64, f64)>,
}

/// Tilts from the dwells `idx`: least squares for the up direction (in body axes,
/// units of local g) and, where these positions separate them, the two accelerometer
/// biases.
fn tilt_fit(p: &Prepared, profile: &Profile, idx: &[usize]) -> Result<TiltFit, SolveError> {
    let gl = normal_gravity_g0(p.lat);
    let n = idx.len();
    let build = |with_bias: bool| {
        let cols = if with_bias { 4 } else { 2 };
        let mut a = DMatrix::zeros(2 * n, cols);
        let mut y = DVector::zeros(2 * n);
        let mut w_of = vec![0.0; n];
        for (k, &i) in idx.iter().enumerate() {
            let w = 1.0
                / (profile.accel_bias_g.powi(2)
                    + profile.accel_noise_g_rthz.powi(2) / p.dur[i]
                    + 1e-18)
                    .sqrt();
            w_of[k] = w;
            let (s, c) = p.alpha[i].sin_cos();
            a[(2 * k, 0)] = c * w;
            a[(2 * k, 1)] = -s * w;
            a[(2 * k + 1, 0)] = -s * w;
            a[(2 * k + 1, 1)] = -c * w;
            if with_bias {
                a[(2 * k, 2)] = w;
                a[(2 * k + 1, 3)] = w;
            }
            y[2 * k] = p.accel_a[i] / gl * w;
            y[2 * k + 1] = p.accel_b[i] / gl * w;
        }
        (a, y, w_of)
    };
    let (a, y, w) = build(true);
    let svd = a.clone().svd(true, true);
    let with_bias = a.nrows() >= 4 && svd.singular_values.min() > 1e-9 * svd.singular_values.max();
    let (a, y, w) = if with_bias { (a, y, w) } else { build(false) };
    let x = a
        .clone()
        .svd(true, true)
        .solve(&y, 1e-12)
        .map_err(|e| SolveError::Degenerate(e.to_string()))?;
    let r = &y - &a * &x;
    let resid = (0..n).map(|k| (r[2 * k] / w[k], r[2 * k + 1] / w[k])).collect();
    let (uf, ul) = (x[0], x[1]);
    let h2 = uf * uf + ul * ul;
    if h2.is_nan() || h2 >= 0.25 {
        return Err(SolveError::Tilt(format!(
            "the accelerometers give a tilt of {:.1}° (> 30°): not a static setup, or an accelerometer fault",
            h2.sqrt().min(1.0).asin().to_degrees()
        )));
    }
    Ok(TiltFit { up: Vector3::new(uf, ul, (1.0 - h2).sqrt()), with_bias, resid })
}

/// Tilts for the azimuth: from the dwells that carry it (the fine dwells) where
/// their positions separate the accelerometer biases, so a tilt change before them
/// (during the preliminary, or a turn) cannot leak in; otherwise from every dwell.
/// Returns up (unit-norm z) and a warning if the biases could not be separated.
fn tilts(p: &Prepared, profile: &Profile) -> Result<(Vector3<f64>, Vec<String>), SolveError> {
    let fine: Vec<usize> = (0..p.n_fine).collect();
    let f = tilt_fit(p, profile, &fine)?;
    if f.with_bias {
        return Ok((f.up, vec![]));
    }
    let all: Vec<usize> = (0..p.alpha.len()).collect();
    let f = tilt_fit(p, profile, &all)?;
    let mut warnings = vec![];
    if !f.with_bias {
        warnings.push(
            "the positions do not separate the accelerometer biases from the tilts; biases assumed zero"
                .into(),
        );
    }
    Ok((f.up, warnings))
}

/// Generalised least squares: p = G y with the gain G = (XᵀC⁻¹X)⁻¹XᵀC⁻¹. Returns
/// (p, G), or `None` if X does not determine p.
fn gls(
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    c: &DMatrix<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let chol = c.clone().cholesky()?;
    let l = chol.l();
    let xw = l.solve_lower_triangular(x)?;
    let svd = xw.clone().svd(true, true);
    let sv = &svd.singular_values;
    if sv.is_empty() || sv.min() <= 1e-9 * sv.max() || xw.nrows() < xw.ncols() {
        return None;
    }
    let nrm = xw.transpose() * &xw;
    let inv = nrm.try_inverse()?;
    let linv = l.solve_lower_triangular(&DMatrix::identity(c.nrows(), c.nrows()))?;
    let gain = &inv * xw.transpose() * linv;
    let p = &gain * y;
    Some((p, gain))
}

fn arw_rad_rts(profile: &Profile) -> f64 {
    // °/√h → rad/√s
    profile.arw_deg_rth().to_radians() / 60.0
}

/// Rows of the gyro fit: (dwell, t_a, t_b, angle increment), whole dwells or blocks.
type Row = (usize, f64, f64, f64);

/// Azimuth from the fitted Earth-rate components `h` (2 in the plane, or 1 along the
/// "+" SA), the up vector and the root choice. Returns (heading, root used).
#[allow(clippy::too_many_arguments)]
fn heading_from_h(
    h: &[f64],
    two_d: bool,
    up: &Vector3<f64>,
    lat: f64,
    a0: f64,
    method: Method,
    x_ref: Option<f64>,
    rough: Option<f64>,
    warnings: &mut Vec<String>,
) -> Result<(f64, Option<f64>), SolveError> {
    let (so, co) = (OMEGA_E_RAD_S * lat.sin(), OMEGA_E_RAD_S * lat.cos());
    if two_d {
        let nf = (h[0] - so * up.x) / co;
        let nl = (h[1] - so * up.y) / co;
        return Ok((heading_from_north_in_body(nf, nl, up), None));
    }
    let s_plus = sa_in_body(a0);
    let w_plus = accel_b_in_body(a0);
    let c1 = (h[0] - so * up.dot(&s_plus)) / co;
    match method {
        Method::Exact => {
            let (us, uw, uz) = (up.dot(&s_plus), up.dot(&w_plus), up.z);
            let a = 1.0 + uw * uw / (uz * uz);
            let b = 2.0 * c1 * us * uw / (uz * uz);
            let cc = c1 * c1 * (1.0 + us * us / (uz * uz)) - 1.0;
            let mut disc = b * b - 4.0 * a * cc;
            if disc < 0.0 {
                warnings.push(format!(
                    "the Earth-rate component along the SA ({c1:.3} of Ω·cos φ) exceeds the horizontal Earth rate: check the latitude"
                ));
                disc = 0.0;
            }
            let r1 = (-b + disc.sqrt()) / (2.0 * a);
            let r2 = (-b - disc.sqrt()) / (2.0 * a);
            let xr = x_ref.ok_or_else(|| {
                SolveError::Ambiguous(
                    "two opposite positions give the Earth rate along the SA only; a preliminary dwell at another position is needed".into(),
                )
            })?;
            let x = if (r1 - xr).abs() <= (r2 - xr).abs() { r1 } else { r2 };
            let nf = c1 * s_plus.x + x * w_plus.x;
            let nl = c1 * s_plus.y + x * w_plus.y;
            Ok((heading_from_north_in_body(nf, nl, up), Some(x)))
        }
        Method::Paper => {
            let e = up.dot(&s_plus).clamp(-1.0, 1.0).asin();
            let mut cpsi = (h[0] / OMEGA_E_RAD_S - lat.sin() * e.sin()) / (lat.cos() * e.cos());
            if cpsi.abs() > 1.0 {
                warnings.push("cos ψ₊ beyond ±1 clamped (paper method)".into());
                cpsi = cpsi.clamp(-1.0, 1.0);
            }
            let psi = cpsi.acos();
            let r = rough.ok_or_else(|| {
                SolveError::Ambiguous("the paper method needs a rough azimuth".into())
            })?;
            // The SA azimuth is ψ₊ = heading + α₊ to first order in the tilts.
            let c1h = wrap_rad_pi(psi - a0);
            let c2h = wrap_rad_pi(-psi - a0);
            let hd =
                if wrap_rad_pi(c1h - r).abs() <= wrap_rad_pi(c2h - r).abs() { c1h } else { c2h };
            Ok((hd, x_ref))
        }
    }
}

/// What one gyro fit needs of the measurement.
struct Fitter<'a> {
    p: &'a Prepared,
    two_d: bool,
    s_plus: Vector3<f64>,
    w_plus: Vector3<f64>,
    nwhite: f64,
    q2: f64,
    ncol_h: usize,
}

/// A fit's parameters, gain, and the white and quantisation covariances of its rows.
type Fit = (DVector<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

impl Fitter<'_> {
    /// One generalised least-squares fit over `rows`, the trend an unknown if asked,
    /// with an optional prior N(0, prior²) on it as one more observation.
    fn fit(&self, rows: &[Row], with_trend: bool, prior: Option<f64>, h_w: f64) -> Option<Fit> {
        let Fitter { p, two_d, s_plus, w_plus, nwhite, q2, ncol_h } = *self;
        let n = rows.len();
        let (sw, st) = rows.iter().fold((0.0, 0.0), |(sw, st), r| {
            let dt = r.2 - r.1;
            (sw + dt, st + dt * 0.5 * (r.1 + r.2))
        });
        let t_ref = st / sw;
        let mut c_white = DMatrix::zeros(n, n);
        let mut c_quant = DMatrix::zeros(n, n);
        for k in 0..n {
            c_white[(k, k)] = nwhite * nwhite * (rows[k].2 - rows[k].1);
            c_quant[(k, k)] = 2.0 * q2;
            if k + 1 < n && rows[k + 1].0 == rows[k].0 {
                c_quant[(k, k + 1)] = -q2;
                c_quant[(k + 1, k)] = -q2;
            }
        }
        let extra = usize::from(prior.is_some());
        let m = n + extra;
        // A floor keeps C positive definite for noise-free profiles.
        let floor = 1e-30 + 1e-12 * (c_white.max() + c_quant.max());
        let mut c = DMatrix::identity(m, m) * floor;
        c.view_mut((0, 0), (n, n)).copy_from(&(&c_white + &c_quant));
        let cols = ncol_h + 1 + usize::from(with_trend);
        let mut x = DMatrix::zeros(m, cols);
        let mut y = DVector::zeros(m);
        for (k, r) in rows.iter().enumerate() {
            let dt = r.2 - r.1;
            let s = sa_in_body(p.alpha[r.0]);
            let mut yk = r.3;
            if two_d {
                x[(k, 0)] = dt * s.x;
                x[(k, 1)] = dt * s.y;
            } else {
                x[(k, 0)] = dt * s.dot(&s_plus);
                // The small cross term of a reversal that is not exactly 180°.
                yk -= dt * h_w * s.dot(&w_plus);
            }
            x[(k, ncol_h)] = dt;
            if with_trend {
                x[(k, ncol_h + 1)] = dt * (0.5 * (r.1 + r.2) - t_ref);
            }
            y[k] = yk;
        }
        if let Some(pa) = prior {
            x[(n, ncol_h + 1)] = 1.0;
            c[(n, n)] = pa * pa;
        }
        gls(&x, &y, &c).map(|(pp, gain)| {
            // The prior's own column is not a measurement: its effect is the trend term.
            let gain = gain.columns(0, n).into_owned();
            (pp, gain, c_white, c_quant)
        })
    }
}

/// The gyro estimate and the azimuth.
fn core(
    p: &Prepared,
    input: &SolveInput,
    x_ref: Option<f64>,
    rough: Option<f64>,
) -> Result<Core, SolveError> {
    let (up, mut warnings) = tilts(p, &input.profile)?;
    let lat = p.lat;
    let (so, co) = (OMEGA_E_RAD_S * lat.sin(), OMEGA_E_RAD_S * lat.cos());
    let a0 = p.alpha[0];
    let s_plus = sa_in_body(a0);
    let w_plus = accel_b_in_body(a0);
    let two_d = (0..p.n_fine).any(|i| (p.alpha[i] - a0).sin().abs() > 10f64.to_radians().sin());

    let whole: Vec<Row> = (0..p.n_fine)
        .map(|i| {
            let inc: Vec<&Incr> = p.incr.iter().filter(|r| r.dwell == i).collect();
            let dy: f64 = inc.iter().map(|r| r.dy).sum();
            (i, inc[0].t_a, inc[inc.len() - 1].t_b, dy)
        })
        .collect();
    let blocks: Vec<Row> = p.incr.iter().map(|r| (r.dwell, r.t_a, r.t_b, r.dy)).collect();
    let prior_a = deg_h_to_rad_s(input.profile.trend_deg_h_per_h) / 3600.0;
    let ncol_h = if two_d { 2 } else { 1 };
    let cross_rate = |x: f64| co * x + so * up.dot(&w_plus);
    let nwhite = arw_rad_rts(&input.profile);
    let q2 = input.pulse_rad.powi(2) / 12.0;

    let fitter = Fitter { p, two_d, s_plus, w_plus, nwhite, q2, ncol_h };
    let fit = |rows: &[Row], with_trend: bool, prior: Option<f64>, h_w: f64| {
        fitter.fit(rows, with_trend, prior, h_w)
    };
    // Which fit: the scheme's own means where they determine a trend at no cost
    // (symmetric, palindromic); otherwise, in Auto, blocks inside the dwells with the
    // profile's trend as a prior (a "+ −" run learns what its samples say of the trend,
    // and its budget carries only what remains); `samples`: blocks, no prior.
    let plans: Vec<(&[Row], bool, Option<f64>)> = match input.options.trend {
        TrendMode::Off => vec![(&whole, false, None)],
        TrendMode::Samples => vec![(&blocks, true, None)],
        TrendMode::Auto => {
            let mut v: Vec<(&[Row], bool, Option<f64>)> = vec![(&whole, true, None)];
            if prior_a > 0.0 && blocks.len() > whole.len() {
                v.push((&blocks, true, Some(prior_a)));
            }
            v.push((&whole, false, None));
            v
        }
    };
    let mut x_cross = x_ref;
    let mut result = None;
    for _ in 0..if two_d { 1 } else { 3 } {
        let h_w = x_cross.map(cross_rate).unwrap_or(0.0);
        let mut chosen = None;
        for (rows, with_trend, prior) in &plans {
            if let Some(f) = fit(rows, *with_trend, *prior, h_w) {
                chosen = Some((f, rows.to_vec(), with_trend.then_some(ncol_h + 1)));
                break;
            }
        }
        let ((pp, gain, c_white, c_quant), rows, trend_col) = chosen.ok_or_else(|| {
            SolveError::Degenerate(if input.options.trend == TrendMode::Samples {
                "the drift trend cannot be estimated from these dwells".into()
            } else {
                "the dwells' positions do not determine the Earth-rate components and the drift"
                    .into()
            })
        })?;
        let mut w = vec![];
        let (heading, xc) = heading_from_h(
            pp.as_slice(),
            two_d,
            &up,
            lat,
            a0,
            input.options.method,
            x_cross,
            rough,
            &mut w,
        )?;
        x_cross = xc;
        result = Some(Core {
            heading: wrap_rad_pi(heading),
            up,
            p: pp,
            gain,
            two_d,
            trend_col,
            x_cross,
            c_white,
            c_quant,
            rows,
            warnings: w,
        });
    }
    let mut core = result.expect("at least one iteration");
    warnings.append(&mut core.warnings);
    core.warnings = warnings;
    Ok(core)
}

/// Rough azimuth from the preliminary and fine mean rates together (h_F, h_L and a
/// drift where the positions allow), and the component of north across the "+" SA.
fn rough(p: &Prepared, up: &Vector3<f64>) -> Option<(f64, f64)> {
    let rates: Vec<(f64, f64, f64)> = (0..p.n_fine)
        .map(|i| (p.alpha[i], p.fine_rate[i], p.dur[i]))
        .chain((0..p.pre_rate.len()).map(|j| {
            let i = p.n_fine + j;
            (p.alpha[i], p.pre_rate[j], p.dur[i])
        }))
        .collect();
    let solve = |with_drift: bool| {
        let cols = if with_drift { 3 } else { 2 };
        let mut x = DMatrix::zeros(rates.len(), cols);
        let mut y = DVector::zeros(rates.len());
        for (k, (a, r, d)) in rates.iter().enumerate() {
            let s = sa_in_body(*a);
            let w = d.sqrt();
            x[(k, 0)] = s.x * w;
            x[(k, 1)] = s.y * w;
            if with_drift {
                x[(k, 2)] = w;
            }
            y[k] = r * w;
        }
        if x.nrows() < x.ncols() {
            return None;
        }
        let svd = x.svd(true, true);
        if svd.singular_values.min() <= 1e-6 * svd.singular_values.max() {
            return None;
        }
        svd.solve(&y, 1e-12).ok()
    };
    let sol = solve(true).or_else(|| solve(false))?;
    let (so, co) = (OMEGA_E_RAD_S * p.lat.sin(), OMEGA_E_RAD_S * p.lat.cos());
    let nf = (sol[0] - so * up.x) / co;
    let nl = (sol[1] - so * up.y) / co;
    let heading = heading_from_north_in_body(nf, nl, up);
    let w = accel_b_in_body(p.alpha[0]);
    let nu = -(nf * up.x + nl * up.y) / up.z;
    let norm = (nf * nf + nl * nl + nu * nu).sqrt();
    Some((heading, (nf * w.x + nl * w.y) / norm))
}

fn pitch_roll(up: &Vector3<f64>) -> (f64, f64) {
    (up.x.clamp(-1.0, 1.0).asin(), up.y.atan2(up.z))
}

/// Rough azimuth from preliminary dwells alone (at least two positions that are not
/// opposite), rad: used to choose the "+" position nearest east-west.
pub fn preliminary_heading(
    dwells: &[Dwell],
    lat_rad: f64,
    profile: &Profile,
) -> Result<f64, SolveError> {
    check_latitude_deg(lat_rad.to_degrees())?;
    let input = SolveInput {
        preliminary: vec![],
        dwells: dwells.to_vec(),
        lat_rad,
        pulse_rad: 0.0,
        profile: profile.clone(),
        options: SolveOptions::default(),
    };
    let p = prepare(&input)?;
    let (up, _) = tilts(&p, profile)?;
    rough(&p, &up).map(|r| r.0).ok_or_else(|| {
        SolveError::Degenerate(
            "the preliminary positions do not give both horizontal Earth-rate components".into(),
        )
    })
}

/// The site latitude from the gyro alone: the horizontal Earth rate it measured is
/// Ω·cos φ, so |φ| = acos(|Ω_h|/Ω), with the hemisphere given (`north`). Iterated,
/// since the vertical Earth rate's share through the tilts depends on φ. Returns
/// (φ, 1σ of φ), rad. Needs positions that give both horizontal components, and
/// fails near the equator (cos φ ≈ 1 leaves |φ| ill-determined) and the poles.
pub fn latitude_from_gyro(input: &SolveInput, north: bool) -> Result<(f64, f64), SolveError> {
    let mut lat = if north { 45f64.to_radians() } else { -45f64.to_radians() };
    let mut sigma = f64::NAN;
    for _ in 0..8 {
        let mut inp = input.clone();
        inp.lat_rad = lat;
        let p = prepare(&inp)?;
        let (up, _) = tilts(&p, &inp.profile)?;
        let noise = noise_ratio(&p, &inp).map_or(1.0, |r| r.0);
        let (r, sr) = checks::horizontal_rate(&p, &up, &inp.profile, inp.pulse_rad, noise)
            .ok_or_else(|| {
                SolveError::Degenerate(
                    "the latitude from the gyro needs positions that give both horizontal Earth-rate components (--scheme multi)".into(),
                )
            })?;
        let c = r * lat.cos();
        if !(c.is_finite() && c > 0.0 && c < 1.0) {
            return Err(SolveError::Degenerate(format!(
                "the gyro's horizontal Earth rate is {c:.4} × Ω: no latitude fits it (the equator, or a fault)"
            )));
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
    if lat.abs().to_degrees() > MAX_LATITUDE_DEG {
        return Err(SolveError::Latitude(lat.to_degrees()));
    }
    if !(sigma.is_finite() && sigma < 2f64.to_radians()) {
        return Err(SolveError::Degenerate(format!(
            "the latitude from the gyro, {:.2}°, is uncertain by {:.1}°: too near the equator for this method; give --lat",
            lat.to_degrees(),
            sigma.to_degrees()
        )));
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
        terms.push(BudgetTerm { name: "paper_model".into(), sigma_deg: d.to_degrees() });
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

/// White gyro noise seen in the data relative to the profile: block rates inside
/// each fine dwell, their scatter about the dwell's mean against its expectation
/// under the profile (white noise + quantisation). Returns (√ratio of the white
/// part, degrees of freedom).
fn noise_ratio(p: &Prepared, input: &SolveInput) -> Option<(f64, f64)> {
    let (obs, e_white, e_quant, dof) = noise_sums(p, input)?;
    let ratio = ((obs - e_quant) / e_white).max(0.0);
    Some((ratio.sqrt(), dof))
}

/// The whole gyro noise seen (white and quantisation) over what the profile and the
/// pulse weight lead one to expect, √ of the variance ratio, and its dof.
/// Also the share of quantisation in the expectation.
fn noise_total_ratio(p: &Prepared, input: &SolveInput) -> Option<(f64, f64, f64)> {
    let (obs, e_white, e_quant, dof) = noise_sums(p, input)?;
    Some(((obs / (e_white + e_quant)).sqrt(), dof, e_quant / (e_white + e_quant)))
}

/// Σ(r_b − r̄)² of the block rates of the fine dwells, its expectations under white
/// noise and quantisation, and the degrees of freedom.
fn noise_sums(p: &Prepared, input: &SolveInput) -> Option<(f64, f64, f64, f64)> {
    let nw = arw_rad_rts(&input.profile);
    let q2 = input.pulse_rad.powi(2) / 12.0;
    let (mut obs, mut e_white, mut e_quant, mut dof) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..p.n_fine {
        let blocks: Vec<&Incr> = p.incr.iter().filter(|r| r.dwell == i).collect();
        let k = blocks.len();
        if k < 3 {
            continue;
        }
        let rates: Vec<f64> = blocks.iter().map(|b| b.dy / (b.t_b - b.t_a)).collect();
        let mean_w: f64 = blocks.iter().map(|b| b.dy).sum::<f64>()
            / blocks.iter().map(|b| b.t_b - b.t_a).sum::<f64>();
        obs += rates.iter().map(|r| (r - mean_w).powi(2)).sum::<f64>();
        // Expectations of Σ(r_b − r̄)² under white noise and under quantisation of
        // the block boundaries, with r̄ the dwell's mean rate: tr(M C_r M ᵀ).
        let dts: Vec<f64> = blocks.iter().map(|b| b.t_b - b.t_a).collect();
        let tot: f64 = dts.iter().sum();
        for (j, dt) in dts.iter().enumerate() {
            // White: Var(r_j − r̄) = N²/dt − N²/T.
            e_white += nw * nw * (1.0 / dt - 1.0 / tot);
            // Quantisation: r_j − r̄ = (e_{j+1} − e_j)/dt − (e_K − e_0)/T.
            let mut coef = vec![0.0; k + 1];
            coef[j + 1] += 1.0 / dt;
            coef[j] -= 1.0 / dt;
            coef[k] -= 1.0 / tot;
            coef[0] += 1.0 / tot;
            e_quant += q2 * coef.iter().map(|c| c * c).sum::<f64>();
        }
        dof += (k - 1) as f64;
    }
    if dof < 2.0 || e_white <= 0.0 {
        return None;
    }
    Some((obs, e_white, e_quant, dof))
}

#[cfg(test)]
mod tests;
