//! Preparing the dwells once: checks, angle increments and blocks, mean rates.

use super::*;

/// Gyro increments prepared once from the dwells' angle points.
#[derive(Debug, Clone)]
pub(super) struct Incr {
    pub(super) dwell: usize,
    pub(super) t_a: f64,
    pub(super) t_b: f64,
    pub(super) dy: f64,
    /// Variance of the counter's reading of the angle at `t_a` and at `t_b`, rad²:
    /// a whole pulse's q²/12, or far less where the counter stepped by one pulse.
    pub(super) qa: f64,
    pub(super) qb: f64,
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
    /// Angle increments over blocks of every dwell (fine dwells, then preliminary),
    /// with the counter's one-pulse steps at the dwells' ends as block boundaries.
    pub(super) incr: Vec<Incr>,
    /// The blocks the noise the data show is judged over (`noise_blocks_of`).
    pub(super) noise_incr: Vec<Incr>,
    /// The fine dwells' blocks with whole-pulse ends only.
    pub(super) whole_incr: Vec<Incr>,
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
    check_finite("pulse weight", input.pulse_rad)?;
    if input.dwells.len() < 2 {
        return Err(SolveError::TooFew(input.dwells.len()));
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
        noise_incr: vec![],
        whole_incr: vec![],
        pre_rate: vec![],
        fine_rate: vec![],
        lat: input.lat.rad(),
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
            return Err(SolveError::NotAscending(d.label.clone()));
        }
        let dur = d.duration_s();
        // 1 s is allowed (`--preliminary 1s`); the µs grid's times in f64 seconds
        // can make its span 0.9999999999 s, which is not a shorter dwell.
        if dur < 1.0 - 1e-6 {
            return Err(SolveError::ShortDwell { label: d.label.clone(), duration_s: dur });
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
        let pulse = Pulse { q: input.pulse_rad, nwhite: super::fit::arw_rad_rts(&input.profile) };
        blocks_of(d, i, block, pulse, true, &mut p.incr);
        if i < p.n_fine {
            let whole = noise_blocks_of(d, i, block, pulse, &mut p.noise_incr);
            p.whole_incr.extend(whole);
        }
    }
    Ok(p)
}

/// What the counter's one-pulse steps need: the pulse weight, rad, and the gyro's
/// white noise, rad/√s.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pulse {
    pub(super) q: f64,
    pub(super) nwhite: f64,
}

/// A block boundary: device time s, the angle there, rad (whole pulses, as read,
/// or at an edge the crossed pulse in the same convention), and its variance, rad².
#[derive(Debug, Clone, Copy)]
struct Bound {
    t: f64,
    angle: f64,
    var: f64,
}

/// An edge as a block boundary. The angle read at a whole-pulse reading lies
/// within a pulse above it (q/2 above on average, q²/12 around that); at an edge
/// it lies within what the rate adds in part of the gap above the crossed pulse
/// (below it if the count fell), to which the gyro's own noise over the gap adds.
/// So the boundary takes the crossed pulse less q/2, in the readings' convention,
/// and that small variance.
fn edge_bound(e: &PulseEdge, rate: f64, pulse: Pulse) -> Bound {
    let part = rate.abs() * e.gap_s;
    let shift = 0.5 * (part - pulse.q);
    Bound {
        t: e.t_s,
        angle: e.angle_rad + if e.rising { shift } else { -shift },
        var: part * part / 12.0 + pulse.nwhite * pulse.nwhite * e.gap_s,
    }
}

/// The angle increments of dwell `d` (number `i`) over blocks of about `block`
/// seconds; the last block is at least half a block long. With `at_edges`, the
/// counter's first and last one-pulse steps are block boundaries too.
pub(super) fn blocks_of(
    d: &Dwell,
    i: usize,
    block: f64,
    pulse: Pulse,
    at_edges: bool,
    out: &mut Vec<Incr>,
) {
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
    let whole = pulse.q * pulse.q / 12.0;
    let mut at: Vec<Bound> =
        bounds.iter().map(|&k| Bound { t: d.gyro[k].0, angle: d.gyro[k].1, var: whole }).collect();
    if at_edges && pulse.q > 0.0 {
        // The first and the last one-pulse steps become boundaries: the dwell's
        // mean rate is known from its ends to one pulse, and from these to a
        // fraction of one. A whole-pulse boundary within EDGE_CLEAR_S of one
        // inside the dwell gives way to it, so that no short block has a reading
        // whose pulse the edge already tells.
        let rate = d.mean_rate_rad_s();
        let (t0, t1) = (at[0].t, at[at.len() - 1].t);
        let mut edges: Vec<PulseEdge> = d.edges.first().into_iter().copied().collect();
        edges.extend(d.edges.last().filter(|_| d.edges.len() > 1));
        for e in edges.iter().filter(|e| e.t_s > t0 && e.t_s < t1 && rate.is_finite()) {
            let b = edge_bound(e, rate, pulse);
            at.retain(|x| x.t == t0 || x.t == t1 || (x.t - b.t).abs() >= EDGE_CLEAR_S);
            let k = at.partition_point(|x| x.t < b.t);
            at.insert(k, b);
        }
    }
    out.extend(at.windows(2).map(|w| Incr::between(i, w[0], w[1])));
}

impl Incr {
    /// The increment of dwell `i` from boundary `a` to boundary `b`.
    fn between(i: usize, a: Bound, b: Bound) -> Incr {
        Incr { dwell: i, t_a: a.t, t_b: b.t, dy: b.angle - a.angle, qa: a.var, qb: b.var }
    }
}

/// How close to an edge a whole-pulse block boundary inside the dwell may stay, s.
const EDGE_CLEAR_S: f64 = 2.0;

/// Shortest block between two one-pulse steps that the noise estimate takes, s.
const NOISE_BLOCK_S: f64 = 2.0;

/// The blocks the noise the data show is judged over, for dwell `d`: blocks of at
/// least [`NOISE_BLOCK_S`] from one kept one-pulse step to another, where the dwell
/// has more of them than of `block`-second blocks (a counter read at its steps has
/// no quantisation to speak of, so short blocks are clean white noise: five times
/// the degrees of freedom of 10-s blocks); else the `block`-second ones. Returns the
/// `block`-second ones.
pub(super) fn noise_blocks_of(
    d: &Dwell,
    i: usize,
    block: f64,
    pulse: Pulse,
    out: &mut Vec<Incr>,
) -> Vec<Incr> {
    let mut whole = vec![];
    blocks_of(d, i, block, pulse, false, &mut whole);
    let rate = d.mean_rate_rad_s();
    let mut clean: Vec<Incr> = vec![];
    if pulse.q > 0.0 && rate.is_finite() {
        let mut from: Option<Bound> = None;
        for e in &d.edges {
            let b = edge_bound(e, rate, pulse);
            match from {
                Some(a) if b.t - a.t < NOISE_BLOCK_S => {}
                Some(a) => {
                    clean.push(Incr::between(i, a, b));
                    from = Some(b);
                }
                None => from = Some(b),
            }
        }
    }
    out.extend(if clean.len() > whole.len() { clean } else { whole.clone() });
    whole
}
