//! Preparing the dwells once: checks, angle increments and blocks, mean rates.

use super::*;

/// Gyro increments prepared once from the dwells' angle points.
#[derive(Debug, Clone)]
pub(super) struct Incr {
    pub(super) dwell: usize,
    pub(super) t_a: f64,
    pub(super) t_b: f64,
    pub(super) dy: f64,
}

#[derive(Debug, Clone)]
pub(super) struct Prepared {
    /// Dwell labels (fine dwells then preliminary).
    pub(super) labels: Vec<String>,
    /// Measured accelerometer noise densities, g₀/√Hz (0 where unknown).
    pub(super) accel_noise: Vec<f64>,
    pub(super) alpha: Vec<f64>,
    pub(super) accel_a: Vec<f64>,
    pub(super) accel_b: Vec<f64>,
    /// Dwell durations, s (fine dwells then preliminary).
    pub(super) dur: Vec<f64>,
    pub(super) n_fine: usize,
    /// Angle increments over blocks of every dwell (fine dwells, then preliminary).
    pub(super) incr: Vec<Incr>,
    /// Mean rates of the preliminary dwells, rad/s.
    pub(super) pre_rate: Vec<f64>,
    /// Mean rates of the fine dwells, rad/s.
    pub(super) fine_rate: Vec<f64>,
    pub(super) lat: f64,
}

pub(super) fn check_finite(name: &str, x: f64) -> Result<(), SolveError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(SolveError::NonFinite(name.to_string()))
    }
}

pub(super) fn prepare(input: &SolveInput) -> Result<Prepared, SolveError> {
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
        // 1 s is allowed (`--preliminary 1s`); the µs grid's times in f64 seconds
        // can make its span 0.9999999999 s, which is not a shorter dwell.
        if dur < 1.0 - 1e-6 {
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
        } else {
            p.pre_rate.push(d.mean_rate_rad_s());
        }
        blocks_of(d, i, block, &mut p.incr);
    }
    Ok(p)
}

/// The angle increments of dwell `d` (number `i`) over blocks of about `block`
/// seconds; the last block is at least half a block long.
pub(super) fn blocks_of(d: &Dwell, i: usize, block: f64, out: &mut Vec<Incr>) {
    let mut bounds = vec![0usize];
    for (k, pt) in d.gyro.iter().enumerate().skip(1) {
        // (Within a nanosecond: device times are whole µs, and their f64
        // seconds need not subtract to a whole 10.)
        if pt.0 - d.gyro[*bounds.last().unwrap()].0 >= block - 1e-9 {
            bounds.push(k);
        }
    }
    let last = d.gyro.len() - 1;
    if *bounds.last().unwrap() != last {
        if bounds.len() > 1 && d.gyro[last].0 - d.gyro[*bounds.last().unwrap()].0 < block / 2.0 {
            bounds.pop();
        }
        bounds.push(last);
    }
    for w in bounds.windows(2) {
        let (a, b) = (d.gyro[w[0]], d.gyro[w[1]]);
        out.push(Incr { dwell: i, t_a: a.0, t_b: b.0, dy: b.1 - a.1 });
    }
}
