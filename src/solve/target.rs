//! Choosing the dwell before measuring: the shortest "+" dwell whose a priori bound
//! meets a target, or the longest that fits a time. The rule looks at the profile,
//! the latitude and the scheme only, never at the data, so it cannot bias the error
//! bar: the a posteriori bound of the measurement that follows keeps its coverage.

use super::{a_priori_budget_timed, Budget, SolveError, SolveOptions, P90_FACTOR};
use crate::profile::Profile;
use crate::scheme::{steps_between, Scheme, Timing, POSITIONS};
use crate::site::Latitude;

/// Which figure a target bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Confidence {
    /// The two-sided p = 0.9 bound (1.645σ).
    #[default]
    P90,
    /// 1σ.
    Sigma,
}

impl Confidence {
    /// Parse `p90` or `1sigma`.
    pub fn parse(s: &str) -> Result<Confidence, crate::error::InputError> {
        match s.trim() {
            "p90" | "0.9" => Ok(Confidence::P90),
            "1sigma" | "sigma" | "1σ" => Ok(Confidence::Sigma),
            o => Err(format!("confidence `{o}`: give p90 or 1sigma").into()),
        }
    }

    /// The figure's name in messages: `p90` or `1σ`.
    pub fn name(self) -> &'static str {
        match self {
            Confidence::P90 => "p90",
            Confidence::Sigma => "1σ",
        }
    }

    /// The bound of `b` at this confidence, degrees.
    pub fn of(self, b: &Budget) -> f64 {
        match self {
            Confidence::P90 => b.p90_deg,
            Confidence::Sigma => b.p90_deg / P90_FACTOR,
        }
    }
}

/// The pulse weight a target's bound assumes before the unit says its own, arcsec:
/// the DUP-4's nominal 0.82″.
pub const NOMINAL_PULSE_ARCSEC: f64 = 0.82;

/// Expected device time from one dwell's end to the next one's start across a turn of
/// `steps` positions, s: the turn and lock times of the synthetic timeline (the
/// DUP-4's nominal) and the settling after the lock (with the wait for a whole
/// second, on average, in the seed's timing). 0 for no turn.
pub fn expected_turn_s(steps: u8, timing: &Timing) -> f64 {
    if steps == 0 {
        return 0.0;
    }
    let o = crate::solve::SynthOptions::default();
    let settle = crate::scheme::SETTLE_S + if timing.whole_second_start { 0.5 } else { 0.0 };
    steps as f64 * o.turn_s_per_step + o.lock_s + settle
}

/// Expected device time of a whole measurement, s, from the first dwell's start to
/// the last one's end (what the seed's "8 minutes" counts): the preliminary dwells,
/// every turn and its lock, the settling, and every dwell, averaged over the 16
/// positions "+" may be. What the unit spends, not the host's wall time.
pub fn expected_device_time_s(scheme: Scheme, dwell_s: f64, timing: &Timing) -> f64 {
    let turn = |a: u8, b: u8| expected_turn_s(steps_between(a, b), timing);
    let mut total = 0.0;
    for plus in 0..POSITIONS {
        let [p0, p1] = timing.preliminary_positions;
        let mut t = timing.preliminary_s + turn(p0, p1) + timing.preliminary_s;
        let mut at = p1;
        for d in timing.order(scheme, plus, dwell_s) {
            t += turn(at, d.position) + d.dwell_s;
            at = d.position;
        }
        total += t;
    }
    total / POSITIONS as f64
}

/// The shortest "+" dwell, s, whose a priori bound at `conf` is at most
/// `target_deg`, and that budget. An error names the best the unit can do when no
/// dwell up to 24 h reaches the target.
pub fn dwell_for_target(
    profile: &Profile,
    lat: Latitude,
    scheme: Scheme,
    target_deg: f64,
    conf: Confidence,
    pulse_rad: f64,
    timing: &Timing,
) -> Result<(f64, Budget), SolveError> {
    if !(target_deg.is_finite() && target_deg > 0.0) {
        return Err(SolveError::TargetNotPositive { target_deg });
    }
    let opts = SolveOptions::default();
    let at = |d: f64| a_priori_budget_timed(profile, lat, scheme, d, pulse_rad, &opts, timing);
    // A coarse scan (the bound need not fall monotonically: a walk and a trend grow
    // with time), then bisection between the last miss and the first hit.
    let (mut lo, mut best) = (None::<f64>, (f64::INFINITY, 0.0));
    let mut d = 10.0;
    while d <= 86_400.0 {
        // Too short for the scheme (a multi-position dwell under its few seconds):
        // a miss, not an error.
        let Ok(b) = at(d) else {
            lo = Some(d);
            d *= 1.15;
            continue;
        };
        let v = conf.of(&b);
        if v < best.0 {
            best = (v, d);
        }
        if v <= target_deg {
            let mut hi = d;
            let mut lo_d = lo.unwrap_or(d);
            let step = timing.dwell_step_s;
            for _ in 0..30 {
                if hi - lo_d < 0.5 * step {
                    break;
                }
                let mid = 0.5 * (lo_d + hi);
                if at(mid).is_ok_and(|b| conf.of(&b) <= target_deg) {
                    hi = mid;
                } else {
                    lo_d = mid;
                }
            }
            // Up to the timing's step.
            let hi = on_step((hi / step).ceil(), step);
            return Ok((hi, at(hi)?));
        }
        lo = Some(d);
        d *= 1.15;
    }
    Err(SolveError::TargetOutOfReach {
        target_deg,
        confidence: conf,
        profile: profile.name.clone(),
        lat_deg: lat.deg(),
        scheme: scheme.name(),
        best_deg: best.0,
        best_dwell_s: best.1,
    })
}

/// `k` steps of `step_s` seconds, s, as a plan gives them: a whole second, or a
/// tenth (106.9, not 106.90000000000001).
fn on_step(k: f64, step_s: f64) -> f64 {
    (k * step_s * 1e6).round() / 1e6
}

/// [`dwell_for_target`] with the timing as the scheme runs it and fitted to the
/// dwell found ([`Timing::fitted_to`]: the symmetric scheme's preliminaries grow
/// with its dwell), planned again with it: the dwell, its budget and that timing.
pub fn plan_for_target(
    profile: &Profile,
    lat: Latitude,
    scheme: Scheme,
    target_deg: f64,
    conf: Confidence,
    pulse_rad: f64,
    timing: &Timing,
) -> Result<(f64, Budget, Timing), SolveError> {
    let first = timing.for_scheme(scheme);
    let (d, b) = dwell_for_target(profile, lat, scheme, target_deg, conf, pulse_rad, &first)?;
    let fitted = first.fitted_to(scheme, d);
    if fitted == first {
        return Ok((d, b, first));
    }
    let (d, b) = dwell_for_target(profile, lat, scheme, target_deg, conf, pulse_rad, &fitted)?;
    Ok((d, b, fitted))
}

/// [`longest_dwell_within`] with the timing as the scheme runs it, fitted to the
/// dwell the limit leaves with its shortest preliminaries; the dwell the limit then
/// leaves (the preliminaries are no longer for it than for the first, so the whole
/// still fits) and that timing.
pub fn plan_within(
    scheme: Scheme,
    max_time_s: f64,
    timing: &Timing,
) -> Result<(f64, Timing), SolveError> {
    let first = timing.for_scheme(scheme);
    let d = longest_dwell_within(scheme, max_time_s, &first)?;
    let fitted = first.fitted_to(scheme, d);
    if fitted == first {
        return Ok((d, first));
    }
    Ok((longest_dwell_within(scheme, max_time_s, &fitted)?, fitted))
}

/// An angle of a target's size, degrees, as a surveyor reads it: arcseconds under
/// an arcminute, arcminutes to a degree, then degrees.
pub(crate) fn small_angle(deg: f64) -> String {
    let a = deg.abs();
    if a < 1.0 / 60.0 {
        format!("{:.1}″", deg * 3600.0)
    } else if a < 1.0 {
        format!("{:.2}′", deg * 60.0)
    } else {
        format!("{deg:.3}°")
    }
}

/// Shortest "+" dwell a time limit may leave, s.
pub(crate) const MIN_DWELL_WITHIN_LIMIT_S: f64 = 10.0;

/// The longest "+" dwell, s (whole [`Timing::dwell_step_s`]), that `max_time_s` of device time leaves
/// after the scheme's turns and preliminary dwells; an error if that is under
/// [`MIN_DWELL_WITHIN_LIMIT_S`]: no measurement keeps to such a limit, with a target or without.
pub fn longest_dwell_within(
    scheme: Scheme,
    max_time_s: f64,
    timing: &Timing,
) -> Result<f64, SolveError> {
    let fixed = expected_device_time_s(scheme, 0.0, timing);
    // Every scheme spends 2 × the "+" dwell in all, and the classic scheme's check
    // dwell a share of it: the time is affine in the dwell (past the check's least).
    let slope = (expected_device_time_s(scheme, 1000.0, timing)
        - expected_device_time_s(scheme, 500.0, timing))
        / 500.0;
    let step = timing.dwell_step_s;
    let mut k = ((max_time_s - fixed) / slope / step).floor();
    while on_step(k, step) >= MIN_DWELL_WITHIN_LIMIT_S
        && expected_device_time_s(scheme, on_step(k, step), timing) > max_time_s
    {
        k -= 1.0;
    }
    let d = on_step(k, step);
    if d.is_nan() || d < MIN_DWELL_WITHIN_LIMIT_S {
        return Err(SolveError::NoDwellWithin { max_time_s, fixed_s: fixed });
    }
    Ok(d)
}

/// The longest "+" dwell, s, whose whole measurement fits `max_time_s` of device
/// time (at least 10 s), that budget, and the timing as the scheme runs it
/// ([`plan_within`]).
pub fn dwell_for_time(
    profile: &Profile,
    lat: Latitude,
    scheme: Scheme,
    max_time_s: f64,
    timing: &Timing,
    pulse_rad: f64,
) -> Result<(f64, Budget, Timing), SolveError> {
    let (d, timing) = plan_within(scheme, max_time_s, timing)?;
    let opts = SolveOptions::default();
    let b = a_priori_budget_timed(profile, lat, scheme, d, pulse_rad, &opts, &timing)?;
    Ok((d, b, timing))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lat() -> Latitude {
        Latitude::from_deg(55.7).unwrap()
    }

    #[test]
    fn the_dwell_for_a_target_is_the_shortest_that_meets_it() {
        let p = Profile::named("dup4").unwrap();
        let q = crate::units::arcsec_to_rad(0.82);
        let target = 10.0 / 60.0;
        let tm = Timing::fast(crate::scheme::FAST_PRELIMINARY_S);
        let c = Scheme::Classic;
        let (d, b) = dwell_for_target(&p, lat(), c, target, Confidence::P90, q, &tm).unwrap();
        assert!(b.p90_deg <= target, "{} > {target}", b.p90_deg);
        let o = SolveOptions::default();
        let shorter = a_priori_budget_timed(&p, lat(), c, d - 2.0, q, &o, &tm).unwrap();
        assert!(shorter.p90_deg > target, "{d} s is not the shortest");
        assert!(dwell_for_target(&p, lat(), c, 0.1 / 3600.0, Confidence::P90, q, &tm).is_err());
        // The time budget: the measurement fits.
        let (d, _, _) = dwell_for_time(&p, lat(), c, 300.0, &tm, q).unwrap();
        assert!(expected_device_time_s(c, d, &tm) <= 300.0);
        assert!(expected_device_time_s(c, d + 2.0, &tm) > 300.0);
        assert!(dwell_for_time(&p, lat(), c, 20.0, &tm, q).is_err());
        // The symmetric scheme's fast timing plans to a tenth of a second: the
        // shortest such dwell, a tenth shorter misses.
        let sym = Scheme::Symmetric;
        let tm_s = Timing::fast_default().for_scheme(sym);
        let (d, b) = dwell_for_target(&p, lat(), sym, target, Confidence::P90, q, &tm_s).unwrap();
        assert!(b.p90_deg <= target, "{} > {target}", b.p90_deg);
        assert!((d * 10.0 - (d * 10.0).round()).abs() < 1e-6, "{d}");
        assert!((d - d.round()).abs() > 1e-6, "{d} is a whole second: the step was not taken");
        let shorter = a_priori_budget_timed(&p, lat(), sym, d - 0.1, q, &o, &tm_s).unwrap();
        assert!(shorter.p90_deg > target, "{d} s is not the shortest to 0.1 s");
        let (d, _, _) = dwell_for_time(&p, lat(), sym, 240.0, &tm_s, q).unwrap();
        assert!(expected_device_time_s(sym, d, &tm_s) <= 240.0);
        assert!(expected_device_time_s(sym, d + 0.1, &tm_s) > 240.0, "{d}");
        // The seed's timing: 10 + 4.3 + 10, the turn to "+" (4 steps on average, up
        // to 8), 2 × 230 s and the reversal of 8.3 s, each turn with 0.7 s settling;
        // then the turn back to "+" and the 60-s check dwell.
        let seed = expected_device_time_s(c, 230.0, &Timing::seed(10.0).without_check());
        assert!((seed - 498.0).abs() < 2.0, "{seed}");
        let checked = expected_device_time_s(c, 230.0, &Timing::seed(10.0));
        assert!((checked - seed - 69.0).abs() < 1.0, "{checked}");
    }
}
