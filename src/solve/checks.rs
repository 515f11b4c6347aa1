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
        "the housing's tilt changed between dwells or during a turn: set it steady, re-level and measure again, or use --retry-on-motion N",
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
}
