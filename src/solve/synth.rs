//! Noise-free synthetic measurements from a known truth, with the same timeline the
//! sequencer follows. Used for the a priori budget and by the tests; the simulated
//! unit (`crate::sim`) is the noisy, protocol-level counterpart.

use super::Dwell;
use crate::attitude::{accel_b_in_body, sa_in_body, Attitude};
use crate::earth::{earth_rate_enu, normal_gravity_g0};
use crate::scheme::{position_deg, steps_between, PlannedDwell};
use nalgebra::Vector3;

/// Timeline and drift of a synthetic measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// Each preliminary dwell, s.
    pub preliminary_s: f64,
    /// Positions of the preliminary dwells.
    pub preliminary_positions: [u8; 2],
    /// Turn time per 22.5° step, s.
    pub turn_s_per_step: f64,
    /// Clutch lock time after a turn, s.
    pub lock_s: f64,
    /// Gyro points per second inside the dwells (0: ends only).
    pub sample_hz: f64,
    /// Constant zero drift, rad/s.
    pub drift_rad_s: f64,
    /// Linear drift trend, rad/s².
    pub trend_rad_s2: f64,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            preliminary_s: crate::scheme::SEED_PRELIMINARY_S,
            preliminary_positions: PRELIMINARY_POSITIONS,
            turn_s_per_step: 1.0,
            lock_s: 0.3,
            sample_hz: 1.0,
            drift_rad_s: 0.0,
            trend_rad_s2: 0.0,
        }
    }
}

/// Positions of the seed timing's two preliminary dwells: the reference axis and
/// 90° clockwise (`crate::scheme::Timing`).
pub const PRELIMINARY_POSITIONS: [u8; 2] = [0, 4];

/// (preliminary dwells, fine dwells) for `plan`, noise-free.
pub fn synthesize(
    att: &Attitude,
    lat_rad: f64,
    plan: &[PlannedDwell],
    opts: &SynthOptions,
) -> (Vec<Dwell>, Vec<Dwell>) {
    let c = att.body_to_enu();
    let omega = Vector3::from(earth_rate_enu(lat_rad));
    let up = att.up_in_body();
    let gl = normal_gravity_g0(lat_rad);
    let mut t = 0.0;
    let mut theta = 0.0;
    let mut at = 0u8;
    let dwell = |label: &str, position: u8, dur: f64, t: &mut f64, theta: &mut f64, at: &mut u8| {
        let turn = steps_between(*at, position) as f64;
        if turn > 0.0 {
            *t += turn * opts.turn_s_per_step + opts.lock_s;
        }
        *at = position;
        let alpha = position_deg(position).to_radians();
        let s = sa_in_body(alpha);
        let h = omega.dot(&(c * s));
        let (ts, th0) = (*t, *theta);
        let angle = |tt: f64| {
            th0 + (h + opts.drift_rad_s) * (tt - ts) + 0.5 * opts.trend_rad_s2 * (tt * tt - ts * ts)
        };
        let n =
            if opts.sample_hz > 0.0 { (dur * opts.sample_hz).round().max(1.0) as usize } else { 1 };
        let gyro: Vec<(f64, f64)> = (0..=n)
            .map(|k| {
                let tt = ts + dur * k as f64 / n as f64;
                (tt, angle(tt))
            })
            .collect();
        *t = ts + dur;
        *theta = angle(*t);
        Dwell {
            label: label.into(),
            position,
            platform_rad: alpha,
            gyro,
            accel_a_g: gl * up.dot(&s),
            accel_b_g: gl * up.dot(&accel_b_in_body(alpha)),
            accel_noise_g_rthz: None,
            edges: vec![],
        }
    };
    let pre: Vec<Dwell> = opts
        .preliminary_positions
        .iter()
        .map(|&p| dwell("preliminary", p, opts.preliminary_s, &mut t, &mut theta, &mut at))
        .collect();
    let fine: Vec<Dwell> = plan
        .iter()
        .map(|d| dwell(&d.kind.to_string(), d.position, d.dwell_s, &mut t, &mut theta, &mut at))
        .collect();
    (pre, fine)
}
