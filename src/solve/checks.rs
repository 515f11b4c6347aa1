//! Self-checks of one measurement: statistics that must hold if the data are what
//! the model says, each with its threshold and its verdict, so that a measurement
//! whose error bar would be a lie refuses instead (`docs/output.md` §quality,
//! `docs/error-budget.md` §self-checks).
//!
//! Owns the consistency statistics computed from the solver's prepared data: the
//! accelerometer residuals across dwells, the horizontal Earth rate against the
//! latitude, the gyro noise against the profile. It must not decide what the
//! sequencer does about a failure (re-measure or refuse): that is the sequencer's.

use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

use super::{arw_rad_rts, tilt_fit, Prepared};
use crate::attitude::sa_in_body;
use crate::profile::Profile;
use crate::units::{arcsec_to_rad, deg_h_to_rad_s};

/// Upper standard normal quantile of each check's false-alarm rate, p = 0.999
/// (one clean measurement in a thousand fails a given χ² check).
pub const Z_FALSE_ALARM: f64 = 3.090_232_306_167_813;
/// Threshold of the horizontal-Earth-rate check, σ (two-sided 6e-5 false alarms).
pub const LATITUDE_SIGMAS: f64 = 4.0;
/// Relative accelerometer scale and misalignment error allowed in the tilt check
/// (a model floor proportional to the tilt).
pub const ACCEL_SCALE_REL: f64 = 5e-4;
/// Relative floor of the horizontal-rate ratio's σ (gyro scale factor, model).
pub const RATE_RATIO_FLOOR: f64 = 1e-3;
/// The gyro noise may be this many times quieter than its profile before the
/// counter is called stuck or the profile wrong.
pub const NOISE_LOW_FACTOR: f64 = 0.25;
/// The lower noise limit holds only where quantisation is at most this share of
/// the expected block scatter.
pub const QUANT_SHARE_FOR_LOW_LIMIT: f64 = 0.02;
/// … and this many times noisier.
pub const NOISE_HIGH_FACTOR: f64 = 3.0;

/// One check of a measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// `tilt_consistency`, `latitude`, `gyro_noise`, `gyro_counter`, `motion`, `unit_config`.
    pub name: String,
    /// The phase the check points at (the worst dwell), if any.
    pub phase: Option<String>,
    /// The statistic's value.
    pub value: f64,
    /// Smallest passing value, if bounded below.
    pub min: Option<f64>,
    /// Largest passing value, if bounded above.
    pub max: Option<f64>,
    /// What the value is, with its unit.
    pub statistic: String,
    /// Verdict.
    pub passed: bool,
    /// What was seen, by how much against what was expected.
    pub detail: String,
    /// What to do when it fails.
    pub advice: String,
}

impl Check {
    /// A check whose verdict is `min ≤ value ≤ max`.
    pub fn new(
        name: &str,
        phase: Option<String>,
        value: f64,
        (min, max): (Option<f64>, Option<f64>),
        statistic: &str,
        detail: String,
        advice: &str,
    ) -> Check {
        let passed =
            value.is_finite() && min.is_none_or(|m| value >= m) && max.is_none_or(|m| value <= m);
        Check {
            name: name.into(),
            phase,
            value,
            min,
            max,
            statistic: statistic.into(),
            passed,
            detail,
            advice: advice.into(),
        }
    }

    /// True for the checks that see the housing move (its tilt, or its heading
    /// between dwells at one position): a failure a repeat may cure.
    pub fn is_motion(&self) -> bool {
        self.name == "tilt_consistency" || self.name == "heading_change"
    }

    /// One line for people: what failed, where, by how much, what to do.
    pub fn message(&self) -> String {
        let at = self.phase.as_deref().map(|p| format!(" in `{p}`")).unwrap_or_default();
        format!("check `{}` failed{at}: {}; {}", self.name, self.detail, self.advice)
    }
}

/// Quantile of the χ² distribution with `dof` degrees of freedom at the standard
/// normal quantile `z` (Wilson–Hilferty; within 1 % of the exact value for dof ≥ 2 at
/// z = ±3.09). Never negative.
pub fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    let c = 1.0 - a + z * a.sqrt();
    if c <= 0.0 {
        0.0
    } else {
        dof * c.powi(3)
    }
}

/// Quantile of the F distribution with (`d1`, `d2`) degrees of freedom at the standard
/// normal quantile `z` (Paulson's cube-root normal approximation, Wilson–Hilferty's
/// for a ratio; within about 2 % for d1, d2 ≥ 5 in the upper tail).
pub fn f_quantile(d1: f64, d2: f64, z: f64) -> f64 {
    let (c1, c2) = (2.0 / (9.0 * d1), 2.0 / (9.0 * d2));
    let (a, b) = (1.0 - c2, 1.0 - c1);
    // a·x − b = z·√(c1 + c2·x²) for x = F^(1/3), the larger root.
    let qa = a * a - z * z * c2;
    let qb = -2.0 * a * b;
    let qc = b * b - z * z * c1;
    let disc = qb * qb - 4.0 * qa * qc;
    if qa <= 0.0 || disc < 0.0 {
        return f64::INFINITY;
    }
    let x = (-qb + disc.sqrt()) / (2.0 * qa);
    x.max(0.0).powi(3)
}

/// The accelerometers must give one tilt for every dwell once the platform angle and
/// both biases are fitted: χ² of the residuals of a fit over every dwell against
/// each dwell's expected scatter (the per-turn bias, the measured or profile white
/// noise over the dwell, a scale floor and the platform-angle error). `None` where
/// the dwells leave no redundancy.
pub(super) fn tilt_consistency(p: &Prepared, profile: &Profile) -> Option<Check> {
    let n = p.alpha.len();
    if 2 * n <= 4 {
        return None;
    }
    let all: Vec<usize> = (0..n).collect();
    let f = tilt_fit(p, profile, &all).ok()?;
    if !f.with_bias {
        return None;
    }
    let dof = (2 * n - 4) as f64;
    let h = f.up.x.hypot(f.up.y);
    let sa = arcsec_to_rad(profile.platform_sigma_arcsec);
    let mut chi2 = 0.0;
    let mut worst = (0usize, -1.0f64, 0.0f64);
    for (i, (ra, rb)) in f.resid.iter().enumerate() {
        let noise = p.accel_noise[i].max(profile.accel_noise_g_rthz);
        let var = profile.accel_bias_g.powi(2)
            + noise * noise / p.dur[i]
            + (ACCEL_SCALE_REL * h).powi(2)
            + (h * sa).powi(2)
            + 1e-24;
        let c = (ra * ra + rb * rb) / var;
        chi2 += c;
        if c > worst.1 {
            worst = (i, c, ra.hypot(*rb));
        }
    }
    let thr = chi2_quantile(dof, Z_FALSE_ALARM);
    let (wi, wc, wr) = worst;
    Some(Check::new(
        "tilt_consistency",
        Some(p.labels[wi].clone()),
        chi2,
        (None, Some(thr)),
        "χ² of the accelerometer residuals across dwells",
        format!(
            "the accelerometers disagree across dwells: χ² = {chi2:.1} on {dof:.0} degrees of freedom (threshold {thr:.1}, p = 0.999); the worst dwell, `{}` at {:.1}°, is {:.4}° of tilt off the common fit ({:.1}σ)",
            p.labels[wi],
            p.alpha[wi].to_degrees().rem_euclid(360.0),
            wr.asin().to_degrees(),
            wc.sqrt()
        ),
        "the housing's tilt changed between dwells or during a turn: set it steady, re-level and measure again",
    ))
}

/// The horizontal Earth rate the gyro measured, over Ω·cos φ for the given latitude,
/// and its 1σ: a weighted fit of every dwell's mean rate (fine and preliminary) for
/// the two horizontal components and the drift. `None` where the positions do not
/// determine both components (two opposite positions only).
pub(super) fn horizontal_rate(
    p: &Prepared,
    up: &Vector3<f64>,
    profile: &Profile,
    pulse_rad: f64,
    noise_scale: f64,
) -> Option<(f64, f64)> {
    let n = p.alpha.len();
    if n < 3 {
        return None;
    }
    let nw = arw_rad_rts(profile) * noise_scale.max(1.0);
    let total: f64 = p.dur.iter().sum::<f64>() * 1.1;
    let trend = deg_h_to_rad_s(profile.trend_deg_h_per_h) / 3600.0;
    let walk = deg_h_to_rad_s(profile.walk_deg_h_rth) / 60.0;
    let extra2 = (trend * total / 2.0).powi(2) + walk * walk * total / 2.0;
    let mut x = DMatrix::zeros(n, 3);
    let mut y = DVector::zeros(n);
    for i in 0..n {
        let d = p.dur[i];
        let rate = if i < p.n_fine { p.fine_rate[i] } else { p.pre_rate[i - p.n_fine] };
        let sd = (nw * nw / d + pulse_rad * pulse_rad / (6.0 * d * d) + extra2 + 1e-30).sqrt();
        let s = sa_in_body(p.alpha[i]);
        x[(i, 0)] = s.x / sd;
        x[(i, 1)] = s.y / sd;
        x[(i, 2)] = 1.0 / sd;
        y[i] = rate / sd;
    }
    let svd = x.clone().svd(false, false);
    if svd.singular_values.min() <= 1e-6 * svd.singular_values.max() {
        return None;
    }
    let cov = (x.transpose() * &x).try_inverse()?;
    let sol = &cov * x.transpose() * y;
    let (so, co) = crate::earth::earth_rate_split(p.lat);
    let ratio = |h0: f64, h1: f64| {
        let nf = (h0 - so * up.x) / co;
        let nl = (h1 - so * up.y) / co;
        let nu = -(nf * up.x + nl * up.y) / up.z;
        (nf * nf + nl * nl + nu * nu).sqrt()
    };
    let r = ratio(sol[0], sol[1]);
    let e = 1e-4 * co;
    let g = [(ratio(sol[0] + e, sol[1]) - r) / e, (ratio(sol[0], sol[1] + e) - r) / e];
    let var =
        g[0] * g[0] * cov[(0, 0)] + 2.0 * g[0] * g[1] * cov[(0, 1)] + g[1] * g[1] * cov[(1, 1)];
    let mag = deg_h_to_rad_s(profile.mag_sens_deg_h_per_oe) * profile.mag_field_oe / co;
    let sigma = (var + RATE_RATIO_FLOOR.powi(2) + mag * mag).sqrt();
    (r.is_finite() && sigma.is_finite()).then_some((r, sigma))
}

/// The latitude check from the horizontal-rate ratio and its σ.
pub(super) fn latitude(ratio: f64, sigma: f64, lat_rad: f64) -> Check {
    let z = (ratio - 1.0) / sigma;
    let implied = (ratio * lat_rad.cos()).clamp(0.0, 1.0).acos().to_degrees();
    let implied_sigma = (sigma * lat_rad.cos() / lat_rad.sin().abs().max(1e-3)).to_degrees();
    Check::new(
        "latitude",
        None,
        z,
        (Some(-LATITUDE_SIGMAS), Some(LATITUDE_SIGMAS)),
        "(measured horizontal Earth rate / Ω·cos φ − 1) in σ",
        format!(
            "the gyro measured {ratio:.4} × Ω·cos φ (σ {sigma:.4}, {z:+.1}σ): its horizontal Earth rate implies |φ| ≈ {implied:.1}° ± {implied_sigma:.1}° where {:.4}° was given",
            lat_rad.to_degrees()
        ),
        "check the latitude (sign, degrees vs radians, the station), the gyro scale factor and the profile",
    )
}

/// The gyro noise seen in the fine dwells against the profile's: a band of χ²
/// quantiles, widened by [`NOISE_LOW_FACTOR`] and [`NOISE_HIGH_FACTOR`], so a unit
/// somewhat better or worse than its profile passes and a stuck or wild counter does
/// not. Where quantisation has any real share of the expectation the block
/// increments take a few discrete values and may all be equal by chance (at 10-s
/// blocks a DUP-4's white noise is under one pulse per block), so only the upper
/// limit holds; a counter that does not move at all is the counter check's to find.
pub(super) fn gyro_noise(ratio: f64, dof: f64, quant_share: f64) -> Check {
    let lo = (quant_share <= QUANT_SHARE_FOR_LOW_LIMIT)
        .then(|| (chi2_quantile(dof, -Z_FALSE_ALARM) / dof).sqrt() * NOISE_LOW_FACTOR);
    let hi = (chi2_quantile(dof, Z_FALSE_ALARM) / dof).sqrt() * NOISE_HIGH_FACTOR;
    Check::new(
        "gyro_noise",
        None,
        ratio,
        (lo, Some(hi)),
        "gyro noise seen / expected from the profile and the pulse weight (ratio of σ)",
        format!(
            "the gyro's noise is {ratio:.3} × what its profile and pulse weight give, on {dof:.0} degrees of freedom (band {}–{hi:.3})",
            lo.map_or("0".to_string(), |l| format!("{l:.3}"))
        ),
        "the counter is stuck or erratic, or the profile does not fit this unit: check the unit (`gyrocompass status`) and the profile",
    )
}

/// The upper standard normal quantile z with P(Z > z) = `p` (0 < p < 0.5), by
/// bisection on the complementary error function (Abramowitz & Stegun 7.1.26,
/// |error| < 1.5e-7 in the probability).
pub fn normal_upper_quantile(p: f64) -> f64 {
    let tail = |z: f64| {
        let x = z / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * x);
        let poly = t
            * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
        0.5 * poly * (-x * x).exp()
    };
    let (mut lo, mut hi) = (0.0_f64, 10.0_f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if tail(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Two-sided false-alarm rate of the heading check on a clean measurement.
pub const HEADING_FALSE_ALARM: f64 = 1e-3;

/// Each dwell once, with the first later dwell at its position: the pairs a
/// heading change between them would move.
fn position_pairs(dwells: &[&super::Dwell]) -> Vec<(usize, usize)> {
    let mut used = vec![false; dwells.len()];
    let mut pairs = vec![];
    for i in 0..dwells.len() {
        if used[i] {
            continue;
        }
        if let Some(j) =
            (i + 1..dwells.len()).find(|&j| !used[j] && dwells[j].position == dwells[i].position)
        {
            used[i] = true;
            used[j] = true;
            pairs.push((i, j));
        }
    }
    pairs
}

/// Each pair's sensitivity to a heading change, rad/s per rad.
fn sensitivities(dwells: &[&super::Dwell], pairs: &[(usize, usize)], lat_rad: f64) -> DVector<f64> {
    let n = pairs.len();
    // Each pair's sensitivity to a heading change: ∂r/∂α at its platform angle,
    // from r = b + A cos α + B sin α where the positions give A and B.
    // Two opposite positions do not give A and B apart; near east–west (where the
    // two-position schemes dwell) the sensitivity is Ω cos φ.
    let mut h = DVector::from_element(n, crate::earth::OMEGA_E_RAD_S * lat_rad.cos());
    let mut distinct: Vec<u8> = dwells.iter().map(|d| d.position).collect();
    distinct.sort_unstable();
    distinct.dedup();
    if distinct.len() >= 3 {
        let mut x = DMatrix::zeros(dwells.len(), 3);
        let mut y = DVector::zeros(dwells.len());
        for (r, d) in dwells.iter().enumerate() {
            x[(r, 0)] = 1.0;
            x[(r, 1)] = d.platform_rad.cos();
            x[(r, 2)] = d.platform_rad.sin();
            y[r] = d.mean_rate_rad_s();
        }
        if let Some(sol) = (x.transpose() * &x).try_inverse().map(|m| m * x.transpose() * y) {
            for (k, &(i, _)) in pairs.iter().enumerate() {
                let a = dwells[i].platform_rad;
                h[k] = -sol[1] * a.sin() + sol[2] * a.cos();
            }
        }
    }
    h
}

/// Dwells at one platform position, the later after at least one turn, must see
/// the same heading: their mean rates may differ only by the noise of each and by
/// the drift between them. A turn of the housing by K about the vertical between
/// them moves the later one's rate by K·∂r/∂α (a heading change is a shift of every
/// platform angle α): near east–west Ω cos φ per radian, 0.148 °/h per degree at
/// 55.7°.
///
/// The pairs: the classic scheme's first fine dwell and its closing check dwell;
/// the symmetric scheme's "+" and second "+"; each position's two dwells of a
/// palindromic scheme. Their rate differences Δ have the covariance of each
/// dwell's white noise and quantisation, a common linear trend from the profile
/// (`trend_deg_h_per_h`, as 1σ) and the bias random walk between the dwells'
/// middles (nested intervals share it):
///
/// ```text
/// C_kl = δ_kl (σ²_i + σ²_j) + β²·Δt_k·Δt_l + R²·|[t_i,k, t_j,k] ∩ [t_i,l, t_j,l]|
/// ```
///
/// A knock in one turn moves exactly the pairs that straddle it, each by its own
/// ∂r/∂α (from a harmonic fit of the dwells' rates where three or more positions
/// give one; Ω cos φ for the two-position schemes, which dwell near east–west). For each distinct set of straddling pairs the
/// matched filter z = hᵀC⁻¹Δ / √(hᵀC⁻¹h) is formed; the check fails when the largest
/// |z| passes the two-sided 0.999 quantile shared among the M distinct sets
/// (Bonferroni: 3.29 for one set, 4.0 for a 16-position scheme's 16). `noise_scale`:
/// the noise the data show over the profile's (at least 1). Derivation and the
/// detection table: docs/error-budget.md, "A knock during the reversal".
pub fn heading_change(
    dwells: &[&super::Dwell],
    profile: &Profile,
    pulse_rad: f64,
    noise_scale: f64,
    lat_rad: f64,
) -> Option<Check> {
    let pairs = position_pairs(dwells);
    if pairs.is_empty() {
        return None;
    }
    let nw = arw_rad_rts(profile) * noise_scale.max(1.0);
    let var_mean = |d: &super::Dwell| {
        let t = d.duration_s().max(1e-3);
        nw * nw / t + pulse_rad * pulse_rad / (6.0 * t * t)
    };
    let mid = |d: &super::Dwell| match (d.gyro.first(), d.gyro.last()) {
        (Some(a), Some(b)) => 0.5 * (a.0 + b.0),
        _ => 0.0,
    };
    let trend = deg_h_to_rad_s(profile.trend_deg_h_per_h) / 3600.0;
    let walk = deg_h_to_rad_s(profile.walk_deg_h_rth) / 60.0;
    let n = pairs.len();
    let mut c = DMatrix::zeros(n, n);
    let mut delta = DVector::zeros(n);
    let span: Vec<(f64, f64)> =
        pairs.iter().map(|&(i, j)| (mid(dwells[i]), mid(dwells[j]))).collect();
    for (k, &(i, j)) in pairs.iter().enumerate() {
        delta[k] = dwells[j].mean_rate_rad_s() - dwells[i].mean_rate_rad_s();
        for l in 0..n {
            let overlap = (span[k].1.min(span[l].1) - span[k].0.max(span[l].0)).max(0.0);
            c[(k, l)] = trend * trend * (span[k].1 - span[k].0) * (span[l].1 - span[l].0)
                + walk * walk * overlap;
        }
        c[(k, k)] += var_mean(dwells[i]) + var_mean(dwells[j]);
    }
    let ch = c.clone().cholesky()?;
    let h = sensitivities(dwells, &pairs, lat_rad);
    // The distinct sets of pairs a knock in one turn would move.
    let mut sets: Vec<Vec<bool>> = vec![];
    for turn in 0..dwells.len().saturating_sub(1) {
        let s: Vec<bool> = pairs.iter().map(|&(i, j)| i <= turn && turn < j).collect();
        if s.iter().any(|&b| b) && !sets.contains(&s) {
            sets.push(s);
        }
    }
    let m = sets.len().max(1);
    let limit = normal_upper_quantile(HEADING_FALSE_ALARM / 2.0 / m as f64);
    let mut best = (0.0_f64, 0usize, 0.0_f64);
    for (si, s) in sets.iter().enumerate() {
        let hs = DVector::from_iterator(n, (0..n).map(|k| if s[k] { h[k] } else { 0.0 }));
        let w = ch.solve(&hs);
        let info = hs.dot(&w);
        if info <= 0.0 || !info.is_finite() {
            continue;
        }
        let z = w.dot(&delta) / info.sqrt();
        if z.abs() > best.0.abs() || si == 0 {
            best = (z, si, w.dot(&delta) / info);
        }
    }
    let (z, si, k_rad) = best;
    // (`sets` is not empty: a pair's own first dwell is a turn it straddles.)
    let moved: Vec<(usize, usize)> =
        pairs.iter().zip(&sets[si]).filter(|(_, &b)| b).map(|(&p, _)| p).collect();
    let later = moved.first().map(|&(_, j)| j);
    let moved: Vec<String> =
        moved.iter().map(|&(i, j)| format!("{}/{}", dwells[i].label, dwells[j].label)).collect();
    Some(Check::new(
        "heading_change",
        later.map(|j| dwells[j].label.clone()),
        z.abs(),
        (None, Some(limit)),
        "largest |z| of a heading change between dwells at one position, over the turns it could have happened in (noise, trend and walk of the profile)",
        format!(
            "the dwells at one position ({}) differ as a turn of the housing of about {:.2}° about the vertical would make them ({z:+.1}σ; threshold {limit:.2}σ over {m} turn(s), p = 0.999)",
            moved.join(", "),
            k_rad.abs().to_degrees(),
        ),
        "the housing turned about the vertical during a turn of the platform (a knock, a kicked tripod leg, soft ground): set it steady and measure again",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_quantiles_match_tables() {
        // Exact values: χ²(0.999; 4) = 18.467, χ²(0.999; 32) = 62.487,
        // χ²(0.001; 44) = 20.576 (lower tail).
        for (dof, z, exact) in [(4.0, Z_FALSE_ALARM, 18.467), (32.0, Z_FALSE_ALARM, 62.487)] {
            let q = chi2_quantile(dof, z);
            assert!((q / exact - 1.0).abs() < 0.02, "{dof}: {q} vs {exact}");
        }
        let lo = chi2_quantile(44.0, -Z_FALSE_ALARM);
        assert!((lo / 20.576 - 1.0).abs() < 0.01, "{lo}");
        assert_eq!(chi2_quantile(1.0, -10.0), 0.0);
    }

    #[test]
    fn f_quantiles_match_tables() {
        // F(0.99; d1, d2) from the tables: (10, 50) 2.70, (20, 50) 2.27, (40, 60)
        // 1.94, (5, 30) 3.70; F(0.95; 20, 50) 1.78.
        for (d1, d2, z, exact) in [
            (10.0, 50.0, 2.326, 2.70),
            (20.0, 50.0, 2.326, 2.27),
            (40.0, 60.0, 2.326, 1.94),
            (5.0, 30.0, 2.326, 3.70),
            (20.0, 50.0, 1.645, 1.78),
        ] {
            let q = f_quantile(d1, d2, z);
            assert!((q / exact - 1.0).abs() < 0.03, "F({d1}, {d2}) at z {z}: {q} vs {exact}");
        }
    }

    #[test]
    fn check_verdicts() {
        let c = Check::new("x", None, 2.0, (Some(0.0), Some(1.0)), "", String::new(), "");
        assert!(!c.passed);
        let c = Check::new("x", None, f64::NAN, (None, None), "", String::new(), "");
        assert!(!c.passed, "NaN never passes");
        assert!(gyro_noise(1.0, 44.0, 0.01).passed);
        assert!(!gyro_noise(0.0, 44.0, 0.01).passed);
        assert!(gyro_noise(0.0, 4.0, 0.9).passed, "quantisation-dominated: no lower limit");
        assert!(!gyro_noise(10.0, 44.0, 0.2).passed);
        assert!(latitude(1.0, 0.01, 0.97).passed);
        assert!(!latitude(1.1, 0.01, 0.97).passed);
    }

    #[test]
    fn the_normal_quantile_is_the_tables() {
        assert!((normal_upper_quantile(0.0005) - 3.2905).abs() < 1e-3);
        assert!((normal_upper_quantile(0.05) - 1.6449).abs() < 1e-3);
        assert!((normal_upper_quantile(0.0005 / 16.0) - 4.0033).abs() < 2e-3);
    }
}
