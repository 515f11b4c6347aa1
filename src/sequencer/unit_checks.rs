//! The checks on what the unit itself reports: its constants, its gyro counter
//! and rate, its accelerometer noise.

use super::*;

/// Largest gyro bias a working unit can have, °/h (a DUP-4's zero drift is a few
/// tenths; the simulated unit's is 0.5 °/h 1σ): a rate beyond Ω + this is a fault.
pub const MAX_CREDIBLE_BIAS_DEG_H: f64 = 30.0;

/// A counter is called stuck when it did not move in a dwell over which the gyro's
/// white noise alone has a σ of this many pulses (a random walk of σ 2 pulses stays
/// within one pulse with a probability of about 1e-8).
pub const STUCK_NOISE_PULSES: f64 = 2.0;

/// The unit's reported constants must be numbers a real unit could have.
pub(super) fn check_unit_config(info: &DeviceInfo) -> Result<(), MeasureError> {
    let bad = |what: String| {
        Err(MeasureError::Rejected(vec![Check::new(
            "unit_config",
            Some("identify".into()),
            f64::NAN,
            (None, None),
            "the unit's reported constants",
            what,
            "the unit reports impossible constants: check its firmware and configuration",
        )]))
    };
    let ranges = [
        ("pulse weight", info.pulse_arcsec, 1e-3, 100.0, "″"),
        ("accelerometer LSB", info.accel_lsb_g, 1e-12, 1e-2, " g"),
        ("sample period", info.sample_period_s, 1e-4, 1.0, " s"),
    ];
    for (name, v, lo, hi, unit) in ranges {
        if !(v.is_finite() && v >= lo && v <= hi) {
            return bad(format!("{name} {v}{unit} is outside {lo}–{hi}{unit}"));
        }
    }
    if info.positions != crate::scheme::POSITIONS {
        return bad(format!(
            "{} platform positions where this method needs {}",
            info.positions,
            crate::scheme::POSITIONS
        ));
    }
    if info.ring_capacity < 64 || info.encoder_counts_per_rev < 1024 {
        return bad(format!(
            "ring of {} samples, encoder of {} counts per revolution: too small",
            info.ring_capacity, info.encoder_counts_per_rev
        ));
    }
    Ok(())
}

/// The gyro counter of one dwell must move, never sit at its limits, never jump,
/// and give a rate a working gyro can give.
pub(super) fn check_counter(
    label: &str,
    rec: &DwellRecord,
    info: &DeviceInfo,
    profile: &Profile,
) -> Result<(), MeasureError> {
    let fail = |value, max, stat, detail| counter_failed(label, value, max, stat, detail);
    let limit = i64::MAX - 1;
    let c = rec.counter();
    if let Some(s) = c.at_limit {
        return fail(
            s.gyro_count as f64,
            limit as f64,
            "gyro counter, pulses",
            format!("the counter sits at its limit ({}) at sample {}", s.gyro_count, s.index),
        );
    }
    let (Some(first), Some(last)) = (rec.first(), rec.last()) else { return Ok(()) };
    let span_s = (last.time_us - first.time_us) as f64 * 1e-6;
    let q = info.pulse_rad();
    // A jump between two samples of more than a whole turn: a wrap or a corrupted
    // count (a bump turns the housing by degrees at most, and is motion's to judge).
    if let Some((step, index)) = c.big_step {
        return fail(
            step.abs(),
            c.max_step,
            "gyro counter step between samples, pulses",
            format!("the counter jumped {step:+.0} pulses at sample {index}"),
        );
    }
    // A counter that never moves is stuck only where the gyro's own noise would
    // have moved it by several pulses (a short dwell near east-west may not move).
    let noise_pulses = profile.arw_deg_rth().to_radians() / 60.0 * span_s.sqrt() / q;
    if noise_pulses >= STUCK_NOISE_PULSES && c.never_moved {
        return fail(
            0.0,
            0.0,
            "gyro counter change over the dwell, pulses",
            format!("the counter did not move in {span_s:.1} s (stuck at {})", first.gyro_count),
        );
    }
    Ok(())
}

/// A failed `gyro_counter` check of the dwell `label`.
fn counter_failed(
    label: &str,
    value: f64,
    max: f64,
    stat: &str,
    detail: String,
) -> Result<(), MeasureError> {
    Err(MeasureError::Rejected(vec![Check::new(
        "gyro_counter",
        Some(label.into()),
        value,
        (None, Some(max)),
        stat,
        detail,
        "the gyro counter is stuck, saturated or faulty: check the unit (`gyrocompass status`, `reset`) before measuring again",
    )]))
}

/// The rate of one undisturbed dwell must be one a working gyro can give.
pub(super) fn check_rate(
    label: &str,
    rec: &DwellRecord,
    info: &DeviceInfo,
) -> Result<(), MeasureError> {
    let fail = |value, max, stat, detail| counter_failed(label, value, max, stat, detail);
    let (Some(&first), Some(&last)) = (rec.first(), rec.last()) else { return Ok(()) };
    let span_s = (last.time_us - first.time_us) as f64 * 1e-6;
    let q = info.pulse_rad();
    let max_rate =
        crate::earth::OMEGA_E_RAD_S + crate::units::deg_h_to_rad_s(MAX_CREDIBLE_BIAS_DEG_H);
    if span_s > 0.0 {
        let rate = (last.gyro_count as f64 - first.gyro_count as f64) * q / span_s;
        if rate.abs() > max_rate {
            return fail(
                rad_s_to_deg_h(rate.abs()),
                rad_s_to_deg_h(max_rate),
                "gyro rate, °/h",
                format!(
                    "the gyro turned at {:.1} °/h: more than Earth rate and the largest credible bias ({:.1} °/h)",
                    rad_s_to_deg_h(rate),
                    rad_s_to_deg_h(max_rate)
                ),
            );
        }
    }
    Ok(())
}
