//! The error budget: every term is the response of the solver itself to one error
//! source at its 1σ size (`docs/error-budget.md`), and the paper's closed forms of
//! eq. (10) for comparison.

#[cfg(test)]
use nalgebra::DMatrix;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::{
    core, heading_from_h, synthesize, Core, Prepared, SolveError, SolveInput, SynthOptions,
};
use crate::attitude::{sa_in_body, Attitude};
use crate::profile::Profile;
use crate::scheme::{Scheme, Timing};
use crate::site::Latitude;
use crate::units::{arcsec_to_rad, deg_h_to_rad_s, wrap_rad_pi};

/// p = 0.9 two-sided quantile of the normal distribution: P(|X| ≤ 1.6449σ) = 0.9.
pub const P90_FACTOR: f64 = 1.644_853_626_951_472_2;

/// The sources of azimuth error a budget names (`docs/error-budget.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    /// Gyro white rate noise (angle random walk).
    GyroNoise,
    /// The counter's whole pulses.
    PulseQuantisation,
    /// Bias random walk.
    BiasWalk,
    /// Linear drift trend.
    DriftTrend,
    /// Magnetic sensitivity × field.
    Magnetic,
    /// Gyro scale factor.
    ScaleFactor,
    /// Platform and encoder angles.
    Platform,
    /// Accelerometer biases and noise.
    Accelerometer,
    /// Latitude uncertainty.
    Latitude,
    /// The paper method's own approximation error.
    PaperModel,
    /// The paper's eq. (10) drift term (residual drift and magnetic, added linearly).
    Drift,
}

impl Term {
    /// The name in the JSON output and the tables.
    pub fn name(self) -> &'static str {
        match self {
            Term::GyroNoise => "gyro_noise",
            Term::PulseQuantisation => "pulse_quantisation",
            Term::BiasWalk => "bias_walk",
            Term::DriftTrend => "drift_trend",
            Term::Magnetic => "magnetic",
            Term::ScaleFactor => "scale_factor",
            Term::Platform => "platform",
            Term::Accelerometer => "accelerometer",
            Term::Latitude => "latitude",
            Term::PaperModel => "paper_model",
            Term::Drift => "drift",
        }
    }
}

impl std::fmt::Display for Term {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// One named term of the budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BudgetTerm {
    /// Which source.
    pub name: Term,
    /// 1σ contribution to the azimuth, degrees.
    pub sigma_deg: f64,
}

/// An azimuth error budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    /// `a_priori` (from the profile alone) or `a_posteriori` (this measurement's data,
    /// its geometry, and the profile for what the data cannot show).
    pub kind: String,
    /// `sensitivity` (the solver's response to each source) or `paper-eq10`.
    pub model: String,
    /// The terms, each a 1σ azimuth error, degrees.
    pub terms: Vec<BudgetTerm>,
    /// Root-sum-square of the terms: 1σ of the azimuth, degrees.
    pub sigma_deg: f64,
    /// Two-sided p = 0.9 bound, degrees: `P90_FACTOR` × `sigma_deg`.
    pub p90_deg: f64,
    /// What the figures mean.
    pub confidence: String,
}

impl Budget {
    /// A budget from its terms; the total is their root-sum-square.
    pub fn from_terms(kind: &str, model: &str, terms: Vec<BudgetTerm>) -> Budget {
        let sigma_deg = terms.iter().map(|t| t.sigma_deg.powi(2)).sum::<f64>().sqrt();
        Budget {
            kind: kind.into(),
            model: model.into(),
            terms,
            sigma_deg,
            p90_deg: P90_FACTOR * sigma_deg,
            confidence:
                "sigma_deg: 1σ; p90_deg: two-sided p = 0.9 bound, assuming a normal error (1.645σ)"
                    .into(),
        }
    }

    /// A term's σ, degrees.
    pub fn term(&self, name: Term) -> Option<f64> {
        self.terms.iter().find(|t| t.name == name).map(|t| t.sigma_deg)
    }
}

fn term(name: Term, sigma_rad: f64) -> BudgetTerm {
    BudgetTerm { name, sigma_deg: sigma_rad.to_degrees() }
}

/// ∫_0^x∫_0^y min(t, s) ds dt.
/// ∫₀ˣ∫₀ʸ min(t, u) du dt: the covariance of two integrals of a Wiener process.
#[cfg(test)]
fn f_min(x: f64, y: f64) -> f64 {
    let (a, b) = if x <= y { (x, y) } else { (y, x) };
    a * a * b / 2.0 - a * a * a / 6.0
}

/// √(gᵀ C g) for C the covariance of the rows' increments under a unit bias random
/// walk b(t) = W(t − t₀) (rad/s per √s), in time linear in the rows.
///
/// Σ gᵢ ∫ᵢ b dt = ∫ h(t) W(t) dt with h = Σ gᵢ 1[aᵢ, bᵢ], and W(t) = ∫ dW(s) over
/// s < t, so its variance is ∫ H(s)² ds with H(s) = ∫ₛ h(t) dt. H is piecewise
/// linear between the rows' ends; each piece is integrated exactly.
fn walk_quad(rows: &[super::fit::Row], g: &DVector<f64>) -> f64 {
    let t0 = rows.iter().map(|r| r.t_a).fold(f64::INFINITY, f64::min);
    // Events: at a row's start its weight joins the slope, at its end it leaves.
    let mut ev: Vec<(f64, f64)> = Vec::with_capacity(2 * rows.len() + 1);
    for (r, gi) in rows.iter().zip(g.iter()) {
        ev.push((r.t_a - t0, *gi));
        ev.push((r.t_b - t0, -*gi));
    }
    ev.push((0.0, 0.0));
    ev.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Sweep from the end: `slope` = Σ gᵢ over the rows active in (x_j, x_{j+1}).
    let mut slope: f64 = ev.iter().map(|e| e.1).sum::<f64>(); // 0 up to rounding
    let mut h = 0.0;
    let mut var = 0.0;
    for j in (0..ev.len()).rev() {
        slope -= ev[j].1;
        if j == 0 {
            break;
        }
        let len = ev[j].0 - ev[j - 1].0;
        // On the piece, H(s) = h + slope·(x_j − s); ∫ over its length of that².
        let s_ = slope;
        var += h * h * len + h * s_ * len * len + s_ * s_ * len * len * len / 3.0;
        h += s_ * len;
    }
    var.max(0.0).sqrt()
}

/// Heading gradient with respect to the fit's rows (angle increments), rad per rad.
fn heading_gradient(
    p: &Prepared,
    input: &SolveInput,
    c: &Core,
    rough: Option<f64>,
) -> DVector<f64> {
    let nh = if c.two_d { 2 } else { 1 };
    let mut g = DVector::zeros(c.rows.len());
    let heading_at = |h: &[f64]| {
        let mut w = vec![];
        heading_from_h(
            h,
            c.two_d,
            &c.up,
            p.lat,
            p.alpha[0],
            input.options.method,
            c.x_cross,
            rough,
            &mut w,
        )
    };
    for j in 0..nh {
        let d = 1e-10;
        let mut h: Vec<f64> = c.p.iter().take(nh).copied().collect();
        h[j] += d;
        let hp = heading_at(&h);
        h[j] -= 2.0 * d;
        let hm = heading_at(&h);
        if let (Ok(hp), Ok(hm)) = (hp, hm) {
            let dj = wrap_rad_pi(hp.0 - hm.0) / (2.0 * d);
            g += c.gain.row(j).transpose() * dj;
        }
    }
    g
}

#[cfg(test)]
fn quad(g: &DVector<f64>, m: &DMatrix<f64>) -> f64 {
    (g.transpose() * m * g)[(0, 0)].max(0.0).sqrt()
}

/// Re-solve with a modified input and return the azimuth change, rad.
fn delta(
    p: &Prepared,
    input: &SolveInput,
    nominal: &Core,
    rough: Option<f64>,
    f: impl FnOnce(&mut Prepared),
) -> Result<f64, SolveError> {
    let mut q = p.clone();
    f(&mut q);
    let c = core(&q, input, nominal.x_cross, rough)?;
    Ok(wrap_rad_pi(c.heading - nominal.heading))
}

/// Standard normal quantile at which the data's gyro noise contradicts the profile:
/// p = 0.999, one-sided, the self-checks' false-alarm rate (at p = 0.99 a unit that
/// fits its profile read on for minutes in one `--target` run of a hundred).
pub const Z_NOISE_CONFLICT: f64 = super::checks::Z_FALSE_ALARM;

/// The scale of the profile's gyro white noise the budget uses, from the data's
/// ratio `r` (σ seen / σ of the profile) on `dof` degrees of freedom, and whether the
/// data contradict the profile. The profile counts as `prior_dof` degrees of freedom
/// and the two are pooled, as long as the data agree with it: `r²` within the
/// F(dof, prior_dof) quantile at p = 0.999, the spread of one estimate against the
/// other. Beyond it the profile does not fit this unit, and a bar pooled with it
/// would be narrower than the truth: the data's own `r` is used (never less than
/// the pooled figure). Below its lower quantile the unit is quieter than its
/// profile, and a bar pooled with it would be wider than the truth: the data's own
/// `r` is used there too (never less than [`QUIET_NOISE_FLOOR`]).
///
/// A σ estimated from `dof` degrees of freedom alone spreads a bound as Student's t
/// does, not the normal law: the data's `r` is widened by t₀.₉₅(dof)/z₀.₉₅, so the
/// p = 0.9 bound keeps its promise (to first order: the factor widens the noise
/// term, not the whole budget).
pub fn noise_scale(prior_dof: f64, r: f64, dof: f64) -> (f64, bool) {
    let pooled = (prior_dof + dof * r * r) / (prior_dof + dof);
    let conflict =
        dof >= 2.0 && r * r > super::checks::f_quantile(dof, prior_dof, Z_NOISE_CONFLICT);
    let quiet = quiet_unit(prior_dof, r, dof);
    if !conflict && !quiet {
        return (pooled.sqrt(), false);
    }
    // Student's t quantile by the Cornish–Fisher series in 1/dof.
    let z = P90_FACTOR;
    let t = z
        + (z.powi(3) + z) / (4.0 * dof)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * dof * dof);
    if quiet {
        // A unit quieter than its profile, shown on enough degrees of freedom: the
        // data's own σ narrows the bar, to at most [`QUIET_NOISE_FLOOR`] of the
        // profile's (a batch's units differ by about 2, the paper's Table 1; a
        // counter that looks quiet because it is stuck is the counter and noise
        // checks' to refuse).
        let wide = pooled.sqrt();
        return ((r * t / z).max(QUIET_NOISE_FLOOR.min(wide)).min(wide), false);
    }
    (pooled.max(r * r).sqrt() * t / z, true)
}

/// Whether the data's gyro noise ratio `r` on `dof` degrees of freedom shows the
/// unit quieter than its profile (`prior_dof`): `r²` below the F(dof, prior_dof)
/// quantile at p = 0.001 (the reciprocal of F(prior_dof, dof)'s at 0.999), and `r`
/// at least [`QUIET_RATIO_MIN`].
pub fn quiet_unit(prior_dof: f64, r: f64, dof: f64) -> bool {
    dof >= 2.0
        && r >= QUIET_RATIO_MIN
        && r * r < 1.0 / super::checks::f_quantile(prior_dof, dof, Z_NOISE_CONFLICT)
}

/// Below this ratio the data say more about the counter than about the unit: where
/// whole pulses hide the white noise (a precision gyro on short dwells reads 0.1 of
/// its profile) the white part is what is left after the quantisation's share, and
/// no bar is narrowed on it. A batch's units differ by about 2 (the paper's Table 1).
pub const QUIET_RATIO_MIN: f64 = 0.35;

/// The least share of the profile's gyro noise the data may narrow the bar to.
pub const QUIET_NOISE_FLOOR: f64 = 0.5;

/// The a posteriori budget of a solved measurement.
pub(super) fn sensitivity_budget(
    p: &Prepared,
    input: &SolveInput,
    nominal: &Core,
    noise_ratio: Option<(f64, f64)>,
    rough: Option<(f64, f64)>,
) -> Result<Budget, SolveError> {
    let prof = &input.profile;
    let rough_h = rough.map(|r| r.0);
    let g = heading_gradient(p, input, nominal, rough_h);
    let rows = &nominal.rows;
    let n = rows.len();
    let t0 = rows.iter().map(|r| r.t_a).fold(f64::INFINITY, f64::min);

    // Gyro white noise, pooled with what the data show (or the data's own, where
    // they say the profile does not fit this unit).
    let scale = noise_ratio.map_or(1.0, |(r, dof)| noise_scale(input.options.prior_dof, r, dof).0);
    let mut terms = vec![
        term(Term::GyroNoise, nominal.c_white.quad(&g) * scale),
        term(Term::PulseQuantisation, nominal.c_quant.quad(&g)),
    ];
    // Bias random walk.
    let k = deg_h_to_rad_s(prof.walk_deg_h_rth) / 60.0;
    terms.push(term(Term::BiasWalk, k * walk_quad(rows, &g)));
    // Linear trend at its 1σ size; zero where the scheme or the fit cancels it.
    let a = deg_h_to_rad_s(prof.trend_deg_h_per_h) / 3600.0;
    let bt = DVector::from_iterator(
        n,
        rows.iter().map(|r| a * (r.t_b - r.t_a) * (0.5 * (r.t_a + r.t_b) - t0)),
    );
    terms.push(term(Term::DriftTrend, g.dot(&bt).abs()));
    // Magnetic field: east and north components independent, each mag_field_oe (1σ).
    let att = Attitude {
        heading_rad: nominal.heading,
        pitch_rad: nominal.up.x.clamp(-1.0, 1.0).asin(),
        roll_rad: nominal.up.y.atan2(nominal.up.z),
    };
    let cbn = att.body_to_enu();
    let sh = deg_h_to_rad_s(prof.mag_sens_deg_h_per_oe) * prof.mag_field_oe;
    let mut mag2 = 0.0;
    for axis in 0..2 {
        let b = DVector::from_iterator(
            n,
            rows.iter().map(|r| sh * (cbn * sa_in_body(p.alpha[r.dwell]))[axis] * (r.t_b - r.t_a)),
        );
        mag2 += g.dot(&b).powi(2);
    }
    terms.push(term(Term::Magnetic, mag2.sqrt()));
    let kappa = prof.scale_factor_ppm * 1e-6;
    let bs = DVector::from_iterator(n, rows.iter().map(|r| kappa * r.dy));
    terms.push(term(Term::ScaleFactor, g.dot(&bs).abs()));

    // Platform angles, accelerometers, latitude: re-solve with each perturbed.
    let sp = arcsec_to_rad(prof.platform_sigma_arcsec);
    let mut plat2 = 0.0;
    let mut acc2 = 0.0;
    for i in 0..p.alpha.len() {
        plat2 += delta(p, input, nominal, rough_h, |q| q.alpha[i] += sp)?.powi(2);
        let sa = accel_sigma(prof, p.dur[i]);
        acc2 += delta(p, input, nominal, rough_h, |q| q.accel_a[i] += sa)?.powi(2);
        acc2 += delta(p, input, nominal, rough_h, |q| q.accel_b[i] += sa)?.powi(2);
    }
    terms.push(term(Term::Platform, plat2.sqrt()));
    terms.push(term(Term::Accelerometer, acc2.sqrt()));
    let sl = arcsec_to_rad(prof.lat_sigma_arcsec);
    terms.push(term(Term::Latitude, delta(p, input, nominal, rough_h, |q| q.lat += sl)?.abs()));
    Ok(Budget::from_terms(
        if noise_ratio.is_some() { "a_posteriori" } else { "a_priori" },
        "sensitivity",
        terms,
    ))
}

fn accel_sigma(prof: &Profile, dur_s: f64) -> f64 {
    (prof.accel_bias_g.powi(2) + prof.accel_noise_g_rthz.powi(2) / dur_s).sqrt()
}

/// 1σ of pitch and roll, rad: the tilt solution's response to each accelerometer
/// error and platform-angle error.
pub(super) fn tilt_sigmas(
    p: &Prepared,
    input: &SolveInput,
    nominal: &Core,
) -> Result<(f64, f64), SolveError> {
    let prof = &input.profile;
    let (p0, r0) = super::pitch_roll(&nominal.up);
    let (mut sp2, mut sr2) = (0.0, 0.0);
    let sp = arcsec_to_rad(prof.platform_sigma_arcsec);
    for i in 0..p.alpha.len() {
        let sa = accel_sigma(prof, p.dur[i]);
        let perturb: [&dyn Fn(&mut Prepared); 3] =
            [&|q| q.accel_a[i] += sa, &|q| q.accel_b[i] += sa, &|q| q.alpha[i] += sp];
        for f in perturb {
            let mut q = p.clone();
            f(&mut q);
            let (up, _) = super::tilts(&q, prof)?;
            let (pp, rr) = super::pitch_roll(&up);
            sp2 += (pp - p0).powi(2);
            sr2 += (rr - r0).powi(2);
        }
    }
    Ok((sp2.sqrt(), sr2.sqrt()))
}

/// The a priori budget of a scheme at a latitude with the seed's timing (10-s
/// preliminary dwells at 0 and 4): see [`a_priori_budget_timed`].
pub fn a_priori_budget(
    profile: &Profile,
    lat: Latitude,
    scheme: Scheme,
    dwell_s: f64,
    pulse_rad: f64,
    options: &super::SolveOptions,
) -> Result<Budget, SolveError> {
    let timing = Timing::seed(crate::scheme::SEED_PRELIMINARY_S);
    a_priori_budget_timed(profile, lat, scheme, dwell_s, pulse_rad, options, &timing)
}

/// The a priori budget of a scheme at a latitude: the sensitivity budget of a
/// noise-free synthetic measurement, level, "+" SA pointing east, with the
/// preliminary dwells and the order of `timing`.
pub fn a_priori_budget_timed(
    profile: &Profile,
    lat: Latitude,
    scheme: Scheme,
    dwell_s: f64,
    pulse_rad: f64,
    options: &super::SolveOptions,
    timing: &Timing,
) -> Result<Budget, SolveError> {
    let q = Query {
        profile: profile.clone(),
        lat,
        scheme,
        dwell_s,
        pulse_rad,
        options: options.clone(),
        timing: timing.clone(),
    };
    // A pure function of its inputs, asked again and again with the same ones (every
    // measurement of a Monte Carlo configuration, every stop-rule plan): the last
    // few answers are kept.
    static MEMO: std::sync::Mutex<Vec<(Query, Result<Budget, SolveError>)>> =
        std::sync::Mutex::new(Vec::new());
    const KEEP: usize = 64;
    if let Some((_, r)) =
        MEMO.lock().ok().as_ref().and_then(|m| m.iter().find(|(k, _)| k.same(&q)).cloned())
    {
        return r;
    }
    let r = q.compute();
    if let Ok(mut m) = MEMO.lock() {
        if m.len() >= KEEP {
            drop(m.remove(0));
        }
        m.push((q, r.clone()));
    }
    r
}

/// What an a priori budget is of: the arguments of [`a_priori_budget_timed`], and
/// the key of its memo.
#[derive(Debug, Clone)]
struct Query {
    profile: Profile,
    lat: Latitude,
    scheme: Scheme,
    dwell_s: f64,
    pulse_rad: f64,
    options: super::SolveOptions,
    timing: Timing,
}

impl Query {
    /// The same question, bit for bit.
    fn same(&self, o: &Query) -> bool {
        let bits = |q: &Query| (q.lat.deg().to_bits(), q.dwell_s.to_bits(), q.pulse_rad.to_bits());
        bits(self) == bits(o)
            && self.scheme == o.scheme
            && self.profile == o.profile
            && self.options == o.options
            && self.timing == o.timing
    }

    /// [`a_priori_budget_timed`] itself, without the memo.
    fn compute(&self) -> Result<Budget, SolveError> {
        let Query { profile, lat, scheme, dwell_s, pulse_rad, options, timing } = self;
        if !(dwell_s.is_finite() && *dwell_s >= super::MIN_DWELL_S) {
            return Err(SolveError::PlannedDwell { dwell_s: *dwell_s });
        }
        let order = timing.without_check().order(*scheme, 4, *dwell_s);
        a_priori_budget_of(profile, *lat, &order, *pulse_rad, options, timing)
    }
}

/// The a priori budget of the fine dwells `order` as given (positions, lengths),
/// after `timing`'s preliminaries: what [`a_priori_budget_timed`] computes for a
/// scheme's own layout, for any layout (a symmetric run whose dwells were fitted to
/// its target as it went). `order` has "+" at position 4 (east–west for the
/// synthetic truth's heading of 0).
pub fn a_priori_budget_of(
    profile: &Profile,
    lat: Latitude,
    order: &[crate::scheme::PlannedDwell],
    pulse_rad: f64,
    options: &super::SolveOptions,
    timing: &Timing,
) -> Result<Budget, SolveError> {
    let truth = Attitude { heading_rad: 0.0, pitch_rad: 0.0, roll_rad: 0.0 };
    let synth = SynthOptions {
        preliminary_s: timing.preliminary_s,
        preliminary_positions: timing.preliminary_positions,
        ..SynthOptions::default()
    };
    let (pre, fine) = synthesize(&truth, lat.rad(), order, &synth);
    let input = SolveInput {
        preliminary: pre,
        dwells: fine,
        lat,
        pulse_rad,
        profile: profile.clone(),
        options: options.clone(),
    };
    let p = super::prepare(&input)?;
    let (up, _) = super::tilts(&p, profile)?;
    let rough = super::rough(&p, &up);
    let c = core(&p, &input, rough.map(|r| r.1), rough.map(|r| r.0))?;
    sensitivity_budget(&p, &input, &c, None, rough)
}

/// The paper's eq. (10) with its closed-form terms: drift (13) with the magnetic
/// term added linearly, latitude (15), accelerometer (16–17), platform.
pub fn paper_budget(profile: &Profile, lat: Latitude) -> Result<Budget, SolveError> {
    let lat = lat.rad();
    let omega_deg_h = crate::units::rad_s_to_deg_h(crate::earth::OMEGA_E_RAD_S);
    let wcos = omega_deg_h * lat.cos();
    let drift =
        (profile.drift_resid_deg_h + profile.mag_field_oe * profile.mag_sens_deg_h_per_oe) / wcos;
    // Eq. (15) is ambiguous (brief §4); read as Δφ·tan φ times the largest
    // |cos ψ₊| a 22.5° platform leaves (sin 11.25°), with the paper's 3σ Δφ.
    let dphi = arcsec_to_rad(3.0 * profile.lat_sigma_arcsec);
    let latitude = dphi * lat.tan().abs() * 11.25f64.to_radians().sin();
    let accel = profile.accel_bias_g * lat.tan().abs();
    let platform = arcsec_to_rad(profile.platform_sigma_arcsec);
    Ok(Budget::from_terms(
        "a_priori",
        "paper-eq10",
        vec![
            term(Term::Drift, drift),
            term(Term::Latitude, latitude),
            term(Term::Accelerometer, accel),
            term(Term::Platform, platform),
        ],
    ))
}

#[cfg(test)]
mod linear_time {
    use super::super::fit::{gls, gls_dense, Row, Tridiag};
    use super::*;
    use rand::{Rng, SeedableRng};

    fn rows(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<Row> {
        // Blocks of 3–12 s in dwells of 8 blocks, with gaps of 5 s between dwells.
        let mut t = 0.0;
        (0..n)
            .map(|k| {
                if k > 0 && k % 8 == 0 {
                    t += 5.0;
                }
                let len = rng.gen_range(3.0..12.0);
                let r = Row {
                    dwell: k / 8,
                    t_a: t,
                    t_b: t + len,
                    dy: rng.gen_range(-1e-3..1e-3),
                    qa: 0.0,
                    qb: 0.0,
                };
                t += len;
                r
            })
            .collect()
    }

    #[test]
    fn the_banded_fit_and_the_linear_walk_term_equal_their_dense_forms() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for n in [3, 17, 64] {
            let rows = rows(&mut rng, n);
            let q2 = 1e-12;
            let c = Tridiag {
                d: rows.iter().map(|r| 1e-10 * (r.t_b - r.t_a) + 2.0 * q2).collect(),
                e: rows
                    .windows(2)
                    .map(|w| if w[0].dwell == w[1].dwell { -q2 } else { 0.0 })
                    .collect(),
            };
            let x = DMatrix::from_fn(n, 3, |i, j| {
                let dt = rows[i].t_b - rows[i].t_a;
                [dt * (i as f64 * 0.3).cos(), dt * (i as f64 * 0.3).sin(), dt][j]
            });
            let y = DVector::from_iterator(n, rows.iter().map(|r| r.dy));
            let (p1, g1) = gls(&x, &y, &c).unwrap();
            let (p2, g2) = gls_dense(&x, &y, &c.dense()).unwrap();
            assert!((&p1 - &p2).norm() <= 1e-9 * p2.norm(), "n {n}: p {p1} vs {p2}");
            assert!((&g1 - &g2).norm() <= 1e-9 * g2.norm(), "n {n}: gain");
            // The quadratic forms.
            let g = DVector::from_iterator(n, (0..n).map(|_| rng.gen_range(-1.0..1.0)));
            assert!((c.quad(&g) - quad(&g, &c.dense())).abs() <= 1e-12 * c.quad(&g));
            let t0 = rows[0].t_a;
            let cw = DMatrix::from_fn(n, n, |i, j| {
                let (a1, b1, a2, b2) =
                    (rows[i].t_a - t0, rows[i].t_b - t0, rows[j].t_a - t0, rows[j].t_b - t0);
                f_min(b1, b2) - f_min(a1, b2) - f_min(b1, a2) + f_min(a1, a2)
            });
            let (lin, dense) = (walk_quad(&rows, &g), quad(&g, &cw));
            assert!((lin - dense).abs() <= 1e-9 * dense, "n {n}: walk {lin} vs dense {dense}");
        }
    }
}

#[cfg(test)]
mod noise_pooling {
    use super::*;

    #[test]
    fn the_profile_is_pooled_while_the_data_agree_with_it_and_dropped_when_they_do_not() {
        // Agreeing data: pooled with the profile's 50 degrees of freedom.
        let (s, c) = noise_scale(50.0, 1.2, 20.0);
        assert!(!c);
        assert!((s * s - (50.0 + 20.0 * 1.44) / 70.0).abs() < 1e-12);
        // A unit twice as noisy on 40 degrees of freedom: the profile does not fit it,
        // and the scale is the data's own, widened as Student's t (t₀.₉₅(40) = 1.684).
        let (s, c) = noise_scale(50.0, 2.0, 40.0);
        assert!(c);
        assert!((s / 2.0 - 1.684 / P90_FACTOR).abs() < 2e-3, "{s}");
        // The threshold is the F(ν, 50) quantile at p = 0.999: F(20, 50) ≈ 2.9.
        assert!(!noise_scale(50.0, 2.8f64.sqrt(), 20.0).1);
        assert!(noise_scale(50.0, 3.05f64.sqrt(), 20.0).1);
        // A quieter unit is no conflict to warn of; shown on enough degrees of
        // freedom, its own σ narrows the bar (to half the profile's at most).
        assert!(!noise_scale(50.0, 0.3, 40.0).1);
        let (s, _) = noise_scale(50.0, 0.6, 170.0);
        assert!((s / 0.6 - 1.0).abs() < 0.02, "{s}");
        assert_eq!(noise_scale(50.0, 0.4, 170.0).0, QUIET_NOISE_FLOOR);
        // A ratio no unit of a batch shows (whole pulses hiding the white noise):
        // pooled, as before.
        let (s, _) = noise_scale(50.0, 0.1, 170.0);
        assert!((s * s - (50.0 + 170.0 * 0.01) / 220.0).abs() < 1e-12);
        // Within the F quantile's lower side it is pooled, as before: F(20, 50) at
        // p = 0.001 is about 0.26.
        let (s, _) = noise_scale(50.0, 0.8, 20.0);
        assert!((s * s - (50.0 + 20.0 * 0.64) / 70.0).abs() < 1e-12);
    }
}
