//! Choosing the dwell before measuring: the shortest "+" dwell whose a priori bound
//! meets a target, or the longest that fits a time. The rule looks at the profile,
//! the latitude and the scheme only, never at the data, so it cannot bias the error
//! bar: the a posteriori bound of the measurement that follows keeps its coverage.

use super::{a_priori_budget, Budget, SolveError, SolveOptions, P90_FACTOR};
use crate::profile::Profile;
use crate::scheme::{plan, steps_between, Scheme, POSITIONS};
use crate::solve::synth::PRELIMINARY_POSITIONS;

/// Which figure a target bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Confidence {
    /// The two-sided p = 0.9 bound (1.645σ).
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

/// Settling after a lock and the whole-second start of a dwell, s (on average).
const SETTLE_S: f64 = 0.7;

/// Expected device time of a whole measurement, s: the preliminary dwells, every
/// turn (the "+" position averaged over the 16 it may be), every dwell and its
/// settling. What the unit spends, not the host's wall time.
pub fn expected_device_time_s(scheme: Scheme, dwell_s: f64, preliminary_s: f64) -> f64 {
    // The turn and lock times of the synthetic timeline (the DUP-4's nominal).
    let o = crate::solve::SynthOptions::default();
    let turn = |a: u8, b: u8| {
        let s = steps_between(a, b) as f64;
        if s > 0.0 {
            s * o.turn_s_per_step + o.lock_s
        } else {
            0.0
        }
    };
    let mut total = 0.0;
    for plus in 0..POSITIONS {
        let mut at = 0u8;
        let mut t = 0.0;
        for &p in PRELIMINARY_POSITIONS.iter() {
            t += turn(at, p) + preliminary_s + SETTLE_S;
            at = p;
        }
        for d in plan(scheme, plus, dwell_s) {
            t += turn(at, d.position) + d.dwell_s + SETTLE_S;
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
    lat_deg: f64,
    scheme: Scheme,
    target_deg: f64,
    conf: Confidence,
    pulse_rad: f64,
) -> Result<(f64, Budget), SolveError> {
    if !(target_deg.is_finite() && target_deg > 0.0) {
        return Err(SolveError::TooFew(format!("a target of {target_deg}°")));
    }
    let opts = SolveOptions::default();
    let at = |d: f64| a_priori_budget(profile, lat_deg, scheme, d, pulse_rad, &opts);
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
            for _ in 0..30 {
                if hi - lo_d < 0.5 {
                    break;
                }
                let mid = 0.5 * (lo_d + hi);
                if at(mid).is_ok_and(|b| conf.of(&b) <= target_deg) {
                    hi = mid;
                } else {
                    lo_d = mid;
                }
            }
            let hi = hi.ceil();
            return Ok((hi, at(hi)?));
        }
        lo = Some(d);
        d *= 1.15;
    }
    Err(SolveError::TooFew(format!(
        "a target of {:.2}′ is out of reach: the best a priori bound is {:.2}′ at a dwell of {:.0} s",
        target_deg * 60.0,
        best.0 * 60.0,
        best.1
    )))
}

/// The longest "+" dwell, s, whose whole measurement fits `max_time_s` of device
/// time (at least 10 s), and that budget.
pub fn dwell_for_time(
    profile: &Profile,
    lat_deg: f64,
    scheme: Scheme,
    max_time_s: f64,
    preliminary_s: f64,
    pulse_rad: f64,
) -> Result<(f64, Budget), SolveError> {
    let fixed = expected_device_time_s(scheme, 0.0, preliminary_s);
    // Every scheme spends 2 × the "+" dwell in all.
    let d = ((max_time_s - fixed) / 2.0).floor();
    if d.is_nan() || d < 10.0 {
        return Err(SolveError::TooFew(format!(
            "{max_time_s:.0} s leaves no dwell: turns and preliminary dwells take {fixed:.0} s, and a dwell needs 10 s"
        )));
    }
    let b = a_priori_budget(profile, lat_deg, scheme, d, pulse_rad, &SolveOptions::default())?;
    Ok((d, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dwell_for_a_target_is_the_shortest_that_meets_it() {
        let p = Profile::named("dup4").unwrap();
        let q = crate::units::arcsec_to_rad(0.82);
        let target = 10.0 / 60.0;
        let (d, b) =
            dwell_for_target(&p, 55.7, Scheme::Classic, target, Confidence::P90, q).unwrap();
        assert!(b.p90_deg <= target, "{} > {target}", b.p90_deg);
        let shorter =
            a_priori_budget(&p, 55.7, Scheme::Classic, d - 2.0, q, &SolveOptions::default())
                .unwrap();
        assert!(shorter.p90_deg > target, "{d} s is not the shortest");
        assert!(
            dwell_for_target(&p, 55.7, Scheme::Classic, 0.1 / 3600.0, Confidence::P90, q).is_err()
        );
        // The time budget: the measurement fits.
        let (d, _) = dwell_for_time(&p, 55.7, Scheme::Classic, 300.0, 10.0, q).unwrap();
        assert!(expected_device_time_s(Scheme::Classic, d, 10.0) <= 300.0);
        assert!(expected_device_time_s(Scheme::Classic, d + 2.0, 10.0) > 300.0);
        assert!(dwell_for_time(&p, 55.7, Scheme::Classic, 20.0, 10.0, q).is_err());
    }
}
