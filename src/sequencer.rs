//! The measurement method as an explicit state machine:
//! identify → preliminary → turn → "+" → turn → "−" (→ …) → solve → return.
//!
//! Owns the order of operations, dwell acquisition on the *device* clock (sample
//! indices and timestamps; the host's wall clock is only for link timeouts), motion
//! checks and recovery decisions. It must not compute azimuths (that is `solve`) or
//! touch bytes (that is `link`). Each phase runs in a tracing span named as in the
//! method.

use std::time::{Duration, Instant};

use crate::device::{Device, DeviceError, DeviceInfo, Reading};
use crate::link::LinkError;
use crate::profile::Profile;
use crate::quality::{detect_motion, Motion};
use crate::report::{DeviceOut, Measurement, PhaseOut, RunFacts};
use crate::scheme::{plan, position_deg, DwellKind, Scheme, STEP_DEG};
use crate::solve::checks::Check;
use crate::solve::{self, Dwell, Solution, SolveError, SolveInput, SolveOptions};
use crate::units::{rad_s_to_deg_h, wrap_deg_360, wrap_rad_pi};

/// Settling time after a turn before a dwell may start, s of device time.
pub const SETTLE_S: f64 = 0.2;

/// Device time a dwell must span before motion is looked for while it runs, s.
pub const EARLY_MOTION_MIN_S: f64 = 10.0;

/// Largest gyro bias a working unit can have, °/h (a DUP-4's zero drift is a few
/// tenths; the simulated unit's is 0.5 °/h 1σ): a rate beyond Ω + this is a fault.
pub const MAX_CREDIBLE_BIAS_DEG_H: f64 = 30.0;

/// A counter is called stuck when it did not move in a dwell over which the gyro's
/// white noise alone has a σ of this many pulses (a random walk of σ 2 pulses stays
/// within one pulse with a probability of about 1e-8).
pub const STUCK_NOISE_PULSES: f64 = 2.0;

/// The unit's reported constants must be numbers a real unit could have.
fn check_unit_config(info: &DeviceInfo) -> Result<(), MeasureError> {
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
    if info.positions != 16 {
        return bad(format!("{} platform positions where this method needs 16", info.positions));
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
fn check_counter(
    label: &str,
    samples: &[Reading],
    info: &DeviceInfo,
    profile: &Profile,
) -> Result<(), MeasureError> {
    let fail = |value: f64, max: f64, stat: &str, detail: String| {
        Err(MeasureError::Rejected(vec![Check::new(
            "gyro_counter",
            Some(label.into()),
            value,
            (None, Some(max)),
            stat,
            detail,
            "the gyro counter is stuck, saturated or faulty: check the unit (`gyrocompass status`, `reset`) before measuring again",
        )]))
    };
    let limit = i64::MAX - 1;
    if let Some(s) = samples.iter().find(|s| s.gyro_count >= limit || s.gyro_count <= -limit) {
        return fail(
            s.gyro_count as f64,
            limit as f64,
            "gyro counter, pulses",
            format!("the counter sits at its limit ({}) at sample {}", s.gyro_count, s.index),
        );
    }
    let (first, last) = (samples[0], samples[samples.len() - 1]);
    let span_s = (last.time_us - first.time_us) as f64 * 1e-6;
    let q = info.pulse_rad();
    // A jump between two samples of more than a whole turn: a wrap or a corrupted
    // count (a bump turns the housing by degrees at most, and is motion's to judge).
    let max_step = (std::f64::consts::TAU / q).ceil();
    for w in samples.windows(2) {
        let step = w[1].gyro_count as f64 - w[0].gyro_count as f64;
        if step.abs() > max_step {
            return fail(
                step.abs(),
                max_step,
                "gyro counter step between samples, pulses",
                format!("the counter jumped {step:+.0} pulses at sample {}", w[1].index),
            );
        }
    }
    // A counter that never moves is stuck only where the gyro's own noise would
    // have moved it by several pulses (a short dwell near east-west may not move).
    let noise_pulses = profile.arw_deg_rth().to_radians() / 60.0 * span_s.sqrt() / q;
    if noise_pulses >= STUCK_NOISE_PULSES
        && samples.iter().all(|s| s.gyro_count == first.gyro_count)
    {
        return fail(
            0.0,
            0.0,
            "gyro counter change over the dwell, pulses",
            format!("the counter did not move in {span_s:.1} s (stuck at {})", first.gyro_count),
        );
    }
    Ok(())
}

/// The rate of one undisturbed dwell must be one a working gyro can give.
fn check_rate(label: &str, samples: &[Reading], info: &DeviceInfo) -> Result<(), MeasureError> {
    let fail = |value: f64, max: f64, stat: &str, detail: String| {
        Err(MeasureError::Rejected(vec![Check::new(
            "gyro_counter",
            Some(label.into()),
            value,
            (None, Some(max)),
            stat,
            detail,
            "the gyro counter is stuck, saturated or faulty: check the unit (`gyrocompass status`, `reset`) before measuring again",
        )]))
    };
    let (first, last) = (samples[0], samples[samples.len() - 1]);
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

/// Where a dwell's window goes: after the platform's lock, this long.
#[derive(Clone, Copy)]
struct Window {
    lock_at_s: Option<f64>,
    dwell_us: u64,
}

/// Take one batch of samples into a dwell: every sample's index must be the one
/// asked and its time must go forward; the window is placed on the first sample;
/// samples before it are dropped. True once the window is complete.
fn take_batch(
    batch: Vec<Reading>,
    from: &mut u32,
    out: &mut Vec<Reading>,
    window: &mut Option<(u64, u64)>,
    w: Window,
    bad: &dyn Fn(String) -> MeasureError,
) -> Result<bool, MeasureError> {
    for s in batch {
        if s.index != *from {
            return Err(bad(format!("sample index {} where {from} was asked", s.index)));
        }
        if let Some(prev) = out.last() {
            if s.time_us <= prev.time_us {
                return Err(bad(format!(
                    "device time went backwards at sample {} (the unit restarted?)",
                    s.index
                )));
            }
        }
        *from = from.wrapping_add(1);
        // Dwells start on a whole second of device time at least SETTLE_S after the
        // platform locked: the clutch's vibration has died down, and the windows do
        // not depend on how long the link took (retries shift requests, never windows).
        let (start_us, end_us) = *window.get_or_insert_with(|| {
            let t0 = s.time_us as f64 * 1e-6;
            let t = w.lock_at_s.filter(|l| *l <= t0).unwrap_or(t0) + SETTLE_S;
            let start = (t.ceil().max(t0) * 1e6) as u64;
            (start, start + w.dwell_us)
        });
        if s.time_us < start_us {
            continue;
        }
        out.push(s);
        if s.time_us >= end_us {
            return Ok(true);
        }
    }
    Ok(false)
}

/// White noise density of the accelerometers in a dwell, g₀/√Hz (the larger axis),
/// from successive differences so a slow drift does not count.
fn accel_noise(samples: &[Reading], info: &DeviceInfo) -> Option<f64> {
    if samples.len() < 10 {
        return None;
    }
    let sd = |f: fn(&Reading) -> f64| {
        let n = (samples.len() - 1) as f64;
        let v = samples.windows(2).map(|w| (f(&w[1]) - f(&w[0])).powi(2)).sum::<f64>() / (2.0 * n);
        v.sqrt()
    };
    let d = sd(|s| s.accel_a_g).max(sd(|s| s.accel_b_g)) * info.sample_period_s.sqrt();
    d.is_finite().then_some(d)
}

/// How to measure.
#[derive(Debug, Clone)]
pub struct MeasureConfig {
    /// Site latitude, degrees (with `lat_auto`: only its hemisphere counts).
    pub lat_deg: f64,
    /// Estimate |latitude| from the gyro's horizontal Earth rate, in the hemisphere
    /// of `lat_deg`'s sign (multi-position schemes).
    pub lat_auto: bool,
    /// Scheme.
    pub scheme: Scheme,
    /// Each preliminary dwell, s of device time.
    pub preliminary_s: f64,
    /// The "+" dwell of the classic scheme (every scheme: total 2×), s.
    pub dwell_s: f64,
    /// A priori instrument figures.
    pub profile: Profile,
    /// Solver options.
    pub solve: SolveOptions,
    /// Times a dwell disturbed by motion is repeated before giving up.
    pub retry_on_motion: u32,
    /// Turn back to position 0 at the end.
    pub return_home: bool,
}

/// Phases of the method, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// IDENTIFY and STATUS checks.
    Identify,
    /// Rough dwells at positions 0 and 4.
    Preliminary,
    /// A platform turn.
    Turn,
    /// A fine dwell.
    Dwell,
    /// Computing.
    Solve,
    /// Turning back to position 0.
    Return,
}

/// Progress callbacks; the CLI draws a bar from them, the library draws nothing.
pub trait Progress {
    /// A phase starts. `total_s` is the dwell of a dwell phase, 0 otherwise.
    fn phase(&mut self, _phase: Phase, _label: &str, _position: u8, _total_s: f64) {}
    /// Device time done in the present dwell, and device time left in the whole measurement.
    fn dwell(&mut self, _done_s: f64, _left_total_s: f64) {}
    /// A provisional azimuth after a dwell.
    fn estimate(&mut self, _azimuth_deg: f64, _sigma_deg: f64) {}
}

/// No progress output.
pub struct NoProgress;
impl Progress for NoProgress {}

/// Why a measurement failed.
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// The unit or the link failed.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The data did not give an azimuth.
    #[error("no azimuth: {0}")]
    Solve(#[from] SolveError),
    /// The housing moved during a dwell.
    #[error("the housing moved during `{phase}` at device time {time_s:.1} s ({what}); set it steady and measure again, or use --retry-on-motion N")]
    Motion {
        /// Phase label.
        phase: String,
        /// Device time, s.
        time_s: f64,
        /// What was seen.
        what: String,
    },
    /// The samples do not make sense.
    #[error("sample stream of `{phase}`: {what}")]
    Samples {
        /// Phase.
        phase: String,
        /// What is wrong.
        what: String,
    },
    /// Bad configuration.
    #[error("{0}")]
    Config(String),
    /// Ctrl-C, SIGTERM or SIGHUP: the unit's run was stopped and the platform
    /// returned (as far as the unit answered).
    #[error("interrupted{0}")]
    Interrupted(String),
    /// The measurement ran but failed one or more of its self-checks.
    #[error("{}", .0.iter().map(Check::message).collect::<Vec<_>>().join("; "))]
    Rejected(Vec<Check>),
}

impl MeasureError {
    /// True if the measurement ran but failed its quality checks (motion, solve).
    pub fn is_quality(&self) -> bool {
        matches!(
            self,
            MeasureError::Solve(_)
                | MeasureError::Motion { .. }
                | MeasureError::Samples { .. }
                | MeasureError::Rejected(_)
        )
    }

    /// True if a replayed capture did not match.
    pub fn is_replay_mismatch(&self) -> bool {
        matches!(self, MeasureError::Device(DeviceError::Link(LinkError::Replay(_))))
    }
}

struct Acquired {
    dwell: Dwell,
    phase: PhaseOut,
}

/// Runs the method on one device.
pub struct Sequencer<'a> {
    dev: &'a mut Device,
    cfg: MeasureConfig,
    info: Option<DeviceInfo>,
    boot_id: u16,
    run_id: u16,
    position: u8,
    warnings: Vec<String>,
    total_left_s: f64,
    /// Device uptime of the last platform lock, s.
    lock_at_s: Option<f64>,
    /// The unit's run in progress, if any.
    active_run: Option<u16>,
    /// The latitude from the gyro and its 1σ, degrees (`lat_auto`).
    lat_estimate: Option<(f64, f64)>,
}

impl<'a> Sequencer<'a> {
    /// A sequencer for `dev`.
    pub fn new(dev: &'a mut Device, cfg: MeasureConfig) -> Sequencer<'a> {
        Sequencer {
            dev,
            cfg,
            info: None,
            boot_id: 0,
            run_id: 0,
            position: 0,
            warnings: vec![],
            total_left_s: 0.0,
            lock_at_s: None,
            active_run: None,
            lat_estimate: None,
        }
    }

    /// Stop here if a stop was requested (a signal, or a replayed interruption).
    fn poll_interrupt(&mut self) -> Result<(), MeasureError> {
        if crate::interrupt::requested() || self.dev.interrupt_due() {
            self.dev.mark("interrupted");
            return Err(MeasureError::Interrupted(String::new()));
        }
        Ok(())
    }

    /// After an interruption: stop the unit's run and return the platform to
    /// position 0, each bounded by the link's own timeouts and retries.
    fn leave_idle(&mut self) -> String {
        let mut done = vec![];
        if let Some(run) = self.active_run.take() {
            match self.dev.stop_run(run) {
                Ok(_) => done.push(format!("run {run} stopped")),
                Err(e) => done.push(format!("run {run} could not be stopped: {e}")),
            }
        }
        if self.cfg.return_home && self.position != 0 && self.info.is_some() {
            match self.dev.rotate_and_wait(0) {
                Ok(_) => done.push("platform returned to position 0".into()),
                Err(e) => done.push(format!("platform not returned: {e}")),
            }
        }
        if done.is_empty() {
            String::new()
        } else {
            format!(": {}", done.join("; "))
        }
    }

    fn info(&self) -> &DeviceInfo {
        self.info.as_ref().expect("identified")
    }

    /// Identify the unit and bring it to a known idle state.
    fn identify(&mut self) -> Result<(), MeasureError> {
        let _s = tracing::info_span!("identify").entered();
        let info = self.dev.identify()?;
        tracing::info!(model = %info.model, serial = info.serial, firmware = %info.firmware, "unit identified");
        check_unit_config(&info)?;
        self.info = Some(info);
        let mut st = self.dev.wait_ready()?;
        if let Some(run) = st.run_id {
            // A run left over from an interrupted host session.
            self.dev.stop_run(run)?;
            self.warnings.push(format!("stopped run {run} left active by an earlier session"));
            st = self.dev.status()?;
        }
        if st.serious_fault() {
            return Err(DeviceError::Faulted(format!(
                "{} (state {}); clear them with `gyrocompass reset` after checking the unit",
                st.faults.join(", "),
                st.state
            ))
            .into());
        }
        if st.restarted_unexpectedly() {
            self.warnings.push("the unit restarted unexpectedly before this measurement".into());
        }
        self.boot_id = st.boot_id;
        self.position = st.position.unwrap_or(0);
        self.run_id = st.boot_id.wrapping_mul(31).max(1);
        Ok(())
    }

    fn check_boot(&mut self) -> Result<(), MeasureError> {
        let st = self.dev.status()?;
        if st.boot_id != self.boot_id {
            return Err(DeviceError::Restarted { old: self.boot_id, new: st.boot_id }.into());
        }
        Ok(())
    }

    /// A link failure may be a unit that restarted: wait for it and say so.
    fn explain(&mut self, e: DeviceError) -> MeasureError {
        if let DeviceError::Link(LinkError::NoReply { .. }) = e {
            self.dev.idle(Duration::from_secs(3));
            if let Ok(st) = self.dev.status() {
                if st.boot_id != self.boot_id {
                    return DeviceError::Restarted { old: self.boot_id, new: st.boot_id }.into();
                }
            }
        }
        e.into()
    }

    fn turn(&mut self, position: u8, progress: &mut dyn Progress) -> Result<f64, MeasureError> {
        let _s = tracing::info_span!("turn", to = position).entered();
        progress.phase(Phase::Turn, "turn", position, 0.0);
        let (st, lock_at) = self.dev.rotate_and_wait(position).map_err(|e| self.explain(e))?;
        self.lock_at_s = Some(lock_at);
        if st.boot_id != self.boot_id {
            return Err(DeviceError::Restarted { old: self.boot_id, new: st.boot_id }.into());
        }
        self.position = position;
        let nominal = position_deg(position);
        let off = wrap_rad_pi((st.encoder_deg - nominal).to_radians()).to_degrees();
        if off.abs() > 0.5 {
            return Err(DeviceError::Faulted(format!(
                "encoder reads {:.3}° at position {position} (nominal {nominal}°)",
                st.encoder_deg
            ))
            .into());
        }
        Ok(nominal + off)
    }

    fn acquire(
        &mut self,
        kind: DwellKind,
        position: u8,
        dwell_s: f64,
        progress: &mut dyn Progress,
    ) -> Result<Acquired, MeasureError> {
        let label_owned = kind.to_string();
        let label = label_owned.as_str();
        let mut repeats = 0;
        loop {
            self.poll_interrupt()?;
            let encoder_deg = if self.position != position || repeats > 0 {
                self.turn(position, progress)?
            } else {
                let st = self.dev.status()?;
                st.encoder_deg
            };
            self.dev.mark(&format!("{label} position {position} dwell {dwell_s} s"));
            let span = tracing::info_span!("dwell", phase = label, position, dwell_s);
            let _s = span.enter();
            progress.phase(
                if kind == DwellKind::Preliminary { Phase::Preliminary } else { Phase::Dwell },
                label,
                position,
                dwell_s,
            );
            let (samples, early) = self.samples(label, dwell_s, progress)?;
            let info = self.info().clone();
            // A counter at its limit or jumping is a fault of the unit, not motion.
            check_counter(label, &samples, &info, &self.cfg.profile)?;
            match early.or_else(|| detect_motion(&samples, &info)) {
                None => {}
                Some(Motion { time_s, what }) => {
                    if repeats < self.cfg.retry_on_motion {
                        repeats += 1;
                        let msg = format!(
                            "motion in `{label}` at device time {time_s:.1} s ({what}); dwell repeated ({repeats} of {})",
                            self.cfg.retry_on_motion
                        );
                        tracing::warn!("{msg}");
                        self.warnings.push(msg);
                        continue;
                    }
                    return Err(MeasureError::Motion { phase: label.into(), time_s, what });
                }
            }
            check_rate(label, &samples, &info)?;
            let t0 = samples[0].time_s();
            let gyro: Vec<(f64, f64)> = samples.iter().map(|s| (s.time_s(), s.gyro_rad)).collect();
            let mean = |f: &dyn Fn(&Reading) -> f64| {
                samples.iter().skip(1).map(f).sum::<f64>() / (samples.len() - 1) as f64
            };
            let (aa, ab) = (mean(&|s| s.accel_a_g), mean(&|s| s.accel_b_g));
            let dwell = Dwell {
                label: label.into(),
                position,
                platform_rad: encoder_deg.to_radians(),
                gyro,
                accel_a_g: aa,
                accel_b_g: ab,
                accel_noise_g_rthz: accel_noise(&samples, &info),
            };
            let phase = PhaseOut {
                name: label.into(),
                position,
                encoder_deg: wrap_deg_360(encoder_deg),
                start_s: t0,
                duration_s: dwell.duration_s(),
                samples: samples.len(),
                rate_deg_h: rad_s_to_deg_h(dwell.mean_rate_rad_s()),
                accel_a_g: aa,
                accel_b_g: ab,
                repeats,
            };
            return Ok(Acquired { dwell, phase });
        }
    }

    /// Start a run and read its samples until they span `dwell_s` of device time,
    /// or until motion is seen in them (the motion is returned with what was read).
    fn samples(
        &mut self,
        label: &str,
        dwell_s: f64,
        progress: &mut dyn Progress,
    ) -> Result<(Vec<Reading>, Option<Motion>), MeasureError> {
        let period = self.info().sample_period_s;
        let ring = self.info().ring_capacity;
        let nominal = (dwell_s / period).round() as usize + 1;
        self.run_id = self.run_id.wrapping_add(1).max(1);
        let run = self.run_id;
        let first = self.dev.start_run(run).map_err(|e| self.explain(e))?;
        self.active_run = Some(run);
        let mut out: Vec<Reading> = Vec::with_capacity(nominal);
        let mut from = first;
        let mut polls_empty = 0u32;
        let mut lost = 0u64;
        // (start, end) of the dwell, µs of device uptime.
        let mut window: Option<(u64, u64)> = None;
        let bad = |what: String| MeasureError::Samples { phase: label.into(), what };
        let dwell_us = (dwell_s * 1e6).round() as u64;
        let info = self.info().clone();
        let mut next_check_us = 0u64;
        let mut motion = None;
        'read: loop {
            self.poll_interrupt()?;
            let got = self.dev.read_samples(from).map_err(|e| self.explain(e))?;
            match got {
                Err(oldest) => {
                    // The host fell a whole ring behind. Jump well inside what the
                    // unit holds, or the next request would find it overwritten again.
                    let to = oldest.wrapping_add(ring / 4);
                    lost += to.wrapping_sub(from) as u64;
                    from = to;
                }
                Ok(batch) if batch.is_empty() => {
                    polls_empty += 1;
                    if polls_empty.is_multiple_of(50) {
                        // Nothing for 4 s of device time: is the unit still this boot?
                        self.check_boot()?;
                    }
                    self.dev.idle(Duration::from_secs_f64(period * 8.0));
                }
                Ok(batch) => {
                    polls_empty = 0;
                    let short = batch.len() < self.dev.batch_max();
                    let w = Window { lock_at_s: self.lock_at_s, dwell_us };
                    if take_batch(batch, &mut from, &mut out, &mut window, w, &bad)? {
                        break 'read;
                    }
                    if let (Some(first), Some(last)) = (out.first(), out.last()) {
                        let done = (last.time_us - first.time_us) as f64 * 1e-6;
                        progress.dwell(done, self.total_left_s - done);
                        // Look for motion every second of device time once there
                        // are enough blocks to judge by: a disturbed dwell is
                        // abandoned at once, not at its end.
                        if done >= EARLY_MOTION_MIN_S && last.time_us >= next_check_us {
                            next_check_us = last.time_us + 1_000_000;
                            if let Some(m) = detect_motion(&out, &info) {
                                motion = Some(m);
                                break 'read;
                            }
                        }
                    }
                    if short {
                        self.dev.idle(Duration::from_secs_f64(period * 8.0));
                    }
                }
            }
        }
        self.dev.stop_run(run).map_err(|e| self.explain(e))?;
        self.active_run = None;
        self.total_left_s -= dwell_s;
        if lost > 0 {
            let msg = format!(
                "`{label}`: {lost} samples were overwritten in the unit before they were read (host too slow); the cumulative counter keeps their angle, only time resolution is lost"
            );
            tracing::warn!("{msg}");
            self.warnings.push(msg);
        }
        if out.len() < 2 {
            return Err(bad("fewer than two samples".into()));
        }
        Ok((out, motion))
    }

    /// The preliminary dwells, the choice of "+", and the fine dwells of the scheme.
    #[allow(clippy::type_complexity)]
    fn dwells(
        &mut self,
        progress: &mut dyn Progress,
    ) -> Result<(Vec<Acquired>, Vec<Acquired>), MeasureError> {
        // Preliminary: positions 0 and 4 give both horizontal components, so the
        // turn to east-west and the sign of the fine solution are unambiguous.
        let mut pre = vec![];
        for p in solve::PRELIMINARY_POSITIONS {
            pre.push(self.acquire(DwellKind::Preliminary, p, self.cfg.preliminary_s, progress)?);
        }
        let pre_dwells: Vec<Dwell> = pre.iter().map(|a| a.dwell.clone()).collect();
        let rough = solve::preliminary_heading(
            &pre_dwells,
            self.cfg.lat_deg.to_radians(),
            &self.cfg.profile,
        )?;
        let plus = (0..16u8)
            .min_by(|&a, &b| {
                let e = |k: u8| {
                    wrap_rad_pi(
                        rough + (k as f64 * STEP_DEG).to_radians() - std::f64::consts::FRAC_PI_2,
                    )
                    .abs()
                };
                e(a).total_cmp(&e(b))
            })
            .expect("16 positions");
        tracing::info!(rough_deg = wrap_deg_360(rough.to_degrees()), plus, "preliminary done");
        progress.estimate(wrap_deg_360(rough.to_degrees()), f64::NAN);
        let mut fine = vec![];
        for d in plan(self.cfg.scheme, plus, self.cfg.dwell_s) {
            fine.push(self.acquire(d.kind, d.position, d.dwell_s, progress)?);
        }
        Ok((pre, fine))
    }

    /// Every dwell, solved and checked. The whole set of dwells is measured again
    /// (preliminaries included) when the accelerometers say the tilt changed between
    /// dwells and retries are allowed.
    #[allow(clippy::type_complexity)]
    fn measure_checked(
        &mut self,
        progress: &mut dyn Progress,
    ) -> Result<(Vec<Acquired>, Vec<Acquired>, SolveInput, Solution), MeasureError> {
        let mut attempt = 0;
        loop {
            let (pre, fine) = self.dwells(progress)?;
            self.check_boot()?;
            progress.phase(Phase::Solve, "solve", self.position, 0.0);
            self.dev.mark("solve");
            let mut input = SolveInput {
                preliminary: pre.iter().map(|a| a.dwell.clone()).collect(),
                dwells: fine.iter().map(|a| a.dwell.clone()).collect(),
                lat_rad: self.cfg.lat_deg.to_radians(),
                pulse_rad: self.info().pulse_rad(),
                profile: self.cfg.profile.clone(),
                options: self.cfg.solve.clone(),
            };
            let sol = {
                let _s = tracing::info_span!("solve").entered();
                if self.cfg.lat_auto {
                    let (lat, sigma) = solve::latitude_from_gyro(&input, self.cfg.lat_deg >= 0.0)?;
                    input.lat_rad = lat;
                    input.profile.lat_sigma_arcsec = sigma.to_degrees() * 3600.0;
                    self.lat_estimate = Some((lat.to_degrees(), sigma.to_degrees()));
                }
                solve::solve(&input)?
            };
            let failed: Vec<Check> = sol
                .checks
                .iter()
                // The latitude came from this same rate: its check says nothing.
                .filter(|c| !(c.passed || self.cfg.lat_auto && c.name == "latitude"))
                .cloned()
                .collect();
            if failed.is_empty() {
                return Ok((pre, fine, input, sol));
            }
            let tilt_only = failed.iter().all(|c| c.name == "tilt_consistency");
            if tilt_only && attempt < self.cfg.retry_on_motion {
                attempt += 1;
                let msg = format!(
                    "{}; every dwell measured again ({attempt} of {})",
                    failed[0].detail, self.cfg.retry_on_motion
                );
                tracing::warn!("{msg}");
                self.warnings.push(msg);
                self.total_left_s = 2.0 * self.cfg.preliminary_s + 2.0 * self.cfg.dwell_s;
                continue;
            }
            return Err(MeasureError::Rejected(failed));
        }
    }

    /// Run the whole method. Interrupted, it leaves the unit idle at position 0.
    pub fn run(
        &mut self,
        port: &str,
        progress: &mut dyn Progress,
    ) -> Result<Measurement, MeasureError> {
        match self.run_inner(port, progress) {
            Err(MeasureError::Interrupted(_)) => Err(MeasureError::Interrupted(self.leave_idle())),
            r => r,
        }
    }

    fn run_inner(
        &mut self,
        port: &str,
        progress: &mut dyn Progress,
    ) -> Result<Measurement, MeasureError> {
        let wall = Instant::now();
        let started_utc = time::OffsetDateTime::now_utc()
            .format(&time::format_description::well_known::Rfc3339)
            .unwrap_or_default();
        solve::check_latitude_deg(self.cfg.lat_deg)?;
        if !(self.cfg.dwell_s >= 2.0 && self.cfg.preliminary_s >= 1.0) {
            return Err(MeasureError::Config(format!(
                "dwell {} s and preliminary {} s must be at least 2 s and 1 s",
                self.cfg.dwell_s, self.cfg.preliminary_s
            )));
        }
        progress.phase(Phase::Identify, "identify", 0, 0.0);
        self.dev.mark("identify");
        self.identify()?;
        let stats0 = self.dev.link_stats();
        self.total_left_s = 2.0 * self.cfg.preliminary_s + 2.0 * self.cfg.dwell_s;

        let (pre, fine, input, sol) = self.measure_checked(progress)?;
        let a_priori = solve::a_priori_budget(
            &input.profile,
            input.lat_rad.to_degrees(),
            self.cfg.scheme,
            self.cfg.dwell_s,
            input.pulse_rad,
            &self.cfg.solve,
        )?;
        progress.estimate(
            wrap_deg_360(sol.heading_rad.to_degrees()),
            sol.heading_sigma_rad.to_degrees(),
        );

        if self.cfg.return_home && self.position != 0 {
            let _s = tracing::info_span!("return").entered();
            progress.phase(Phase::Return, "return", 0, 0.0);
            self.dev.mark("return");
            if let Err(e) = self.dev.rotate_and_wait(0).map(|_| ()) {
                self.warnings.push(format!("could not return to position 0: {e}"));
            }
        }
        let stats = self.dev.link_stats();
        let info = self.info().clone();
        let mut warnings = std::mem::take(&mut self.warnings);
        warnings.extend(sol.warnings.iter().cloned());
        let simulated = self.dev.simulated();
        let is_sim = simulated.is_some();
        let simulated = simulated.filter(|s| !s.is_empty());
        let first_t = pre.first().map(|a| a.phase.start_s).unwrap_or(0.0);
        let last = fine.last().map(|a| a.phase.start_s + a.phase.duration_s).unwrap_or(0.0);
        Ok(Measurement::from_run(RunFacts {
            solution: &sol,
            latitude_deg: self.lat_estimate.map_or(self.cfg.lat_deg, |l| l.0),
            latitude_sigma_deg: self.lat_estimate.map(|l| l.1),
            scheme: self.cfg.scheme.name(),
            method: format!("{:?}", self.cfg.solve.method).to_lowercase(),
            profile: self.cfg.profile.name.clone(),
            budget_a_priori: a_priori,
            phases: pre.into_iter().chain(fine).map(|a| a.phase).collect(),
            device: DeviceOut {
                model: info.model,
                serial: info.serial,
                firmware: info.firmware,
                simulated: is_sim,
                scenario: simulated,
                port: port.to_string(),
            },
            started_utc,
            duration_s: last - first_t,
            wall_s: wall.elapsed().as_secs_f64(),
            link_retries: stats.retries - stats0.retries,
            link_bad_frames: stats.bad_frames - stats0.bad_frames,
            warnings,
        }))
    }
}

/// Open-link-identify-measure in one call, on any transport.
pub fn measure_on(
    transport: Box<dyn crate::transport::Transport>,
    address: u8,
    port: &str,
    cfg: MeasureConfig,
    progress: &mut dyn Progress,
) -> Result<Measurement, MeasureError> {
    let mut dev = Device::new(crate::link::Link::new(transport, address));
    Sequencer::new(&mut dev, cfg).run(port, progress)
}
