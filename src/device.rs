//! The typed device API over the link: identify, status, rotate, runs, samples,
//! reset, self-test, with the unit's scale factors applied. Owns the meaning of
//! replies and NAKs; knows nothing of the measurement method.

use std::time::Duration;

use gyrocompass_protocol::{
    message::model_str, Faults, Message, NakReason, Sample, MAX_SAMPLES_PER_REPLY, PROTOCOL_VERSION,
};
use serde::Serialize;

use crate::link::{Link, LinkError};
use crate::units::arcsec_to_rad;

/// Who the unit is, and its scale factors (IDENTIFY_REPLY).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeviceInfo {
    /// Model string.
    pub model: String,
    /// Serial number.
    pub serial: u32,
    /// Firmware version `major.minor.patch`.
    pub firmware: String,
    /// Protocol version.
    pub protocol_version: u8,
    /// Angle of one gyro pulse, arcsec.
    pub pulse_arcsec: f64,
    /// Accelerometer LSB, g₀.
    pub accel_lsb_g: f64,
    /// Encoder counts per revolution.
    pub encoder_counts_per_rev: u32,
    /// Sample period, s.
    pub sample_period_s: f64,
    /// Ring buffer capacity, samples.
    pub ring_capacity: u32,
    /// Working positions.
    pub positions: u8,
}

impl DeviceInfo {
    /// Pulse weight, rad.
    pub fn pulse_rad(&self) -> f64 {
        arcsec_to_rad(self.pulse_arcsec)
    }
}

/// The unit's state (STATUS_REPLY).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Status {
    /// State name.
    pub state: String,
    #[serde(skip)]
    /// State.
    pub state_code: u8,
    /// Locked position, if locked.
    pub position: Option<u8>,
    /// Target of the last rotation.
    pub target: u8,
    /// Active run, if any.
    pub run_id: Option<u16>,
    /// Platform angle from the encoder, degrees.
    pub encoder_deg: f64,
    /// Gyro temperature, °C.
    pub gyro_temp_c: f64,
    /// Board temperature, °C.
    pub board_temp_c: f64,
    /// Supply, V.
    pub supply_v: f64,
    /// Fault names.
    pub faults: Vec<String>,
    #[serde(skip)]
    /// Fault bits.
    pub fault_bits: u16,
    /// Boot id.
    pub boot_id: u16,
    /// Oldest sample index held.
    pub oldest_index: u32,
    /// Index of the next sample.
    pub next_index: u32,
    /// Uptime, s.
    pub uptime_s: f64,
}

/// Why a device operation failed.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    /// The link failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The unit refused a request.
    #[error("the unit refused {command}: {reason} (detail {detail})")]
    Nak {
        /// Request name.
        command: &'static str,
        /// NAK reason name.
        reason: &'static str,
        /// NAK detail.
        detail: u32,
    },
    /// The reply was of the wrong type.
    #[error("{command}: unexpected reply {got}")]
    Unexpected {
        /// Request name.
        command: &'static str,
        /// What came.
        got: &'static str,
    },
    /// The unit speaks another protocol version.
    #[error(
        "the unit speaks protocol version {0}; this program speaks version {PROTOCOL_VERSION}"
    )]
    Version(u8),
    /// The unit reports faults.
    #[error("the unit reports faults: {0}")]
    Faulted(String),
    /// The unit restarted (power dip, watchdog) and lost what it was doing.
    #[error("the unit restarted during the measurement (boot id {old:#06x} → {new:#06x}); everything since its last report is lost: repeat the measurement")]
    Restarted {
        /// Boot id before.
        old: u16,
        /// Boot id now.
        new: u16,
    },
    /// A rotation did not complete in time.
    #[error("the platform did not lock at position {0} within {1:.0} s of device time")]
    RotateTimeout(u8, f64),
    /// The unit's identify reply is implausible.
    #[error("implausible IDENTIFY_REPLY: {0}")]
    Implausible(String),
}

impl DeviceError {
    /// Its class: a capture that does not match its replay, or the unit's or the
    /// link's failure.
    pub fn class(&self) -> crate::error::Class {
        match self {
            DeviceError::Link(LinkError::Replay(_)) => crate::error::Class::Capture,
            _ => crate::error::Class::Unit,
        }
    }
}

/// One sample, scaled: the unit's own index and time, the gyro's cumulative
/// angle, the accelerometers in g₀.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reading {
    /// The unit's sample index.
    pub index: u32,
    /// Device uptime at the end of the sample period, µs.
    pub time_us: u64,
    /// The gyro's cumulative counter as the unit gave it, pulses (for the
    /// counter's own checks: its limits, its steps).
    pub gyro_count: i64,
    /// The gyro's cumulative angle, rad.
    pub gyro_rad: f64,
    /// Accelerometer A, g₀.
    pub accel_a_g: f64,
    /// Accelerometer B, g₀.
    pub accel_b_g: f64,
}

/// The readings of one SAMPLES reply (at most [`MAX_SAMPLES_PER_REPLY`]), without
/// an allocation: a slice of them by `Deref`.
#[derive(Debug, Clone, Copy)]
pub struct Readings {
    len: u8,
    items: [Reading; MAX_SAMPLES_PER_REPLY],
}

impl Default for Readings {
    /// None yet.
    fn default() -> Readings {
        Readings { len: 0, items: [Reading::default(); MAX_SAMPLES_PER_REPLY] }
    }
}

impl std::ops::Deref for Readings {
    type Target = [Reading];
    fn deref(&self) -> &[Reading] {
        &self.items[..usize::from(self.len)]
    }
}

impl Reading {
    /// Device time, s.
    pub fn time_s(&self) -> f64 {
        self.time_us as f64 * 1e-6
    }
}

/// A unit on a link.
pub struct Device {
    /// The link.
    link: Link,
    /// Its identity, after [`Device::identify`].
    pub info: Option<DeviceInfo>,
    /// Samples asked per READ_SAMPLES: shrinks when replies are lost or damaged,
    /// grows back while they come clean (`docs/protocol.md` §7).
    batch: u8,
    /// READ_SAMPLES answered at the first attempt since the batch last changed.
    clean: u32,
    /// The unit's clock against the transport's: the first reply of this boot
    /// (boot id, transport clock, unit uptime µs), and the measured rate.
    clock_anchor: Option<(u16, Duration, u64)>,
    rate: Option<f64>,
}

/// Clean READ_SAMPLES replies in a row before the batch grows by one.
const BATCH_GROW_AFTER: u32 = 8;
/// Retries of a READ_SAMPLES of more than one sample on a noisy line before it is
/// asked for again with half as many.
const BATCH_NOISY_RETRIES: u32 = 3;
/// Least transport time between two uptimes before their rate is trusted (and,
/// for the samples' coarse check, least device time).
const RATE_BASELINE: Duration = Duration::from_secs(2);
/// How far above 1 a rate from the samples must be to be taken before STATUS
/// measures it: far beyond what timing jitter can add to it (a reading from samples
/// is otherwise only ever low).
const SAMPLE_RATE_ADOPT: f64 = 0.05;

fn nak_err(command: &'static str, reason: NakReason, detail: u32) -> DeviceError {
    DeviceError::Nak { command, reason: reason.name(), detail }
}

fn unexpected(command: &'static str, m: &Message) -> DeviceError {
    DeviceError::Unexpected { command, got: m.msg_type().name() }
}

/// What a [`Device::read_samples`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Read {
    /// The samples from the index asked for (none if none is stored yet) are in
    /// the batch.
    Filled,
    /// The index asked for was overwritten: the oldest the unit holds.
    Overwritten {
        /// The oldest index held.
        oldest: u32,
    },
}

impl Device {
    /// A device on a link.
    pub fn new(link: Link) -> Device {
        Device {
            link,
            info: None,
            batch: MAX_SAMPLES_PER_REPLY as u8,
            clean: 0,
            clock_anchor: None,
            rate: None,
        }
    }

    /// A reply gave the unit's uptime (boot `boot_id`): measure its clock's rate
    /// against the transport's, so quiet waits and timeouts follow the unit's own
    /// clock whatever speed the host was told (or not told).
    fn note_uptime(&mut self, boot_id: Option<u16>, uptime_us: u64) {
        let now = self.link.clock();
        let boot = boot_id.or(self.clock_anchor.map(|a| a.0)).unwrap_or(0);
        match self.clock_anchor {
            Some((b, t0, u0)) if b == boot && uptime_us >= u0 => {
                let dt = now.saturating_sub(t0);
                // A baseline on either clock: a unit 40 × faster than the host passes
                // its 2 s in 50 ms of the host's.
                let du = Duration::from_micros(uptime_us - u0);
                if (dt >= RATE_BASELINE || du >= RATE_BASELINE) && !dt.is_zero() {
                    let rate = (uptime_us - u0) as f64 * 1e-6 / dt.as_secs_f64();
                    let changed = self.rate.is_none_or(|r| (rate / r - 1.0).abs() > 0.01);
                    if rate > 0.0 && changed {
                        tracing::debug!(rate, "the unit's clock rate against the host's");
                        self.rate = Some(rate);
                        self.link.set_unit_rate(rate);
                    }
                }
            }
            _ => self.clock_anchor = Some((boot, now, uptime_us)),
        }
    }

    /// The newest sample of a SAMPLES reply: its time is the unit's uptime, or older
    /// when the host is behind. While STATUS has not yet measured the unit's clock,
    /// this is a coarse check of it, and it can only read low. It is taken when it
    /// shows a unit clearly faster than the host (beyond 1 + [`SAMPLE_RATE_ADOPT`]):
    /// a simulated unit run faster than real time, whose first turn would otherwise
    /// be waited out in the host's time. Any other unit waits for STATUS, as before.
    fn note_sample_time(&mut self, newest_us: u64) {
        let Some((_, t0, u0)) = self.clock_anchor.filter(|_| self.rate.is_none()) else {
            return;
        };
        let du = newest_us.saturating_sub(u0);
        let dt = self.link.clock().saturating_sub(t0).as_secs_f64();
        if du < RATE_BASELINE.as_micros() as u64 || dt <= 0.0 {
            return;
        }
        let rate = du as f64 * 1e-6 / dt;
        if rate.is_finite() && rate > 1.0 + SAMPLE_RATE_ADOPT {
            tracing::debug!(rate, "the unit's clock rate against the host's, from its samples");
            self.rate = Some(rate);
            self.link.set_unit_rate(rate);
        }
    }

    /// The unit's clock rate against the host's, once measured (device seconds
    /// per second of the transport's clock; 1 for hardware and the virtual clock).
    pub fn unit_clock_rate(&self) -> Option<f64> {
        self.rate
    }

    fn req(&mut self, m: &Message) -> Result<Message, DeviceError> {
        let command = m.msg_type().name();
        match self.link.request(m)? {
            Message::Nak { reason, detail, .. } => Err(nak_err(command, reason, detail)),
            r => Ok(r),
        }
    }

    /// IDENTIFY; refuses a unit of another protocol version or with nonsense scales.
    pub fn identify(&mut self) -> Result<DeviceInfo, DeviceError> {
        let r = self.req(&Message::Identify)?;
        let Message::IdentifyReply {
            protocol_version,
            model,
            serial,
            firmware,
            pulse_weight_narcsec,
            accel_lsb_ng,
            encoder_counts_per_rev,
            sample_period_us,
            ring_capacity,
            positions,
        } = r
        else {
            return Err(unexpected("IDENTIFY", &r));
        };
        if protocol_version != PROTOCOL_VERSION {
            return Err(DeviceError::Version(protocol_version));
        }
        let pulse_arcsec = pulse_weight_narcsec as f64 / 1e9;
        if !(0.1..=10.0).contains(&pulse_arcsec) {
            return Err(DeviceError::Implausible(format!("gyro pulse weight {pulse_arcsec}″")));
        }
        if accel_lsb_ng == 0 || encoder_counts_per_rev < 360 || sample_period_us == 0 {
            return Err(DeviceError::Implausible(
                "zero accelerometer scale, encoder resolution or sample period".into(),
            ));
        }
        if positions != 16 {
            return Err(DeviceError::Implausible(format!(
                "{positions} platform positions (16 expected)"
            )));
        }
        let info = DeviceInfo {
            model: model_str(&model).to_string(),
            serial,
            firmware: format!("{}.{}.{}", firmware[0], firmware[1], firmware[2]),
            protocol_version,
            pulse_arcsec,
            accel_lsb_g: accel_lsb_ng as f64 / 1e9,
            encoder_counts_per_rev,
            sample_period_s: sample_period_us as f64 / 1e6,
            ring_capacity,
            positions,
        };
        self.info = Some(info.clone());
        Ok(info)
    }

    /// STATUS.
    pub fn status(&mut self) -> Result<Status, DeviceError> {
        let counts = self.info.as_ref().map(|i| i.encoder_counts_per_rev).unwrap_or(1 << 21);
        let r = self.req(&Message::Status)?;
        let Message::StatusReply {
            state,
            position,
            target,
            run_id,
            encoder_counts,
            gyro_temp_cdeg,
            board_temp_cdeg,
            supply_mv,
            faults,
            boot_id,
            oldest_index,
            next_index,
            uptime_us,
        } = r
        else {
            return Err(unexpected("STATUS", &r));
        };
        self.note_uptime(Some(boot_id), uptime_us);
        Ok(Status {
            state: state.name().into(),
            state_code: state as u8,
            position: (position < 16).then_some(position),
            target,
            run_id: (run_id != 0).then_some(run_id),
            encoder_deg: encoder_counts as f64 / counts as f64 * 360.0,
            gyro_temp_c: gyro_temp_cdeg as f64 / 100.0,
            board_temp_c: board_temp_cdeg as f64 / 100.0,
            supply_v: supply_mv as f64 / 1000.0,
            faults: faults.names().map(String::from).collect(),
            fault_bits: faults.0,
            boot_id,
            oldest_index,
            next_index,
            uptime_s: uptime_us as f64 / 1e6,
        })
    }

    /// ROTATE to an absolute position; returns the expected time to lock, s, and the
    /// device uptime of the lock, s.
    pub fn rotate(&mut self, position: u8) -> Result<(f64, f64), DeviceError> {
        match self.req(&Message::Rotate { position })? {
            Message::RotateAck { eta_ms, lock_at_us, .. } => {
                Ok((eta_ms as f64 / 1000.0, lock_at_us as f64 * 1e-6))
            }
            r => Err(unexpected("ROTATE", &r)),
        }
    }

    /// Rotate and wait until locked: idle for the announced time, then poll STATUS
    /// every 50 ms of device time. The deadline is on the unit's own clock (its
    /// uptime in STATUS): 10 s after the announced lock. Returns the status and the
    /// lock's device uptime, s.
    pub fn rotate_and_wait(&mut self, position: u8) -> Result<(Status, f64), DeviceError> {
        let (eta, lock_at) = self.rotate(position)?;
        if eta > 0.0 {
            self.link.idle(Duration::from_secs_f64(eta));
        }
        let limit_s = 10.0;
        let mut boot = None;
        loop {
            let st = self.status()?;
            if st.fault_bits & (Faults::CLUTCH | Faults::ENCODER | Faults::GYRO) != 0 {
                return Err(DeviceError::Faulted(st.faults.join(", ")));
            }
            if st.state == "idle" && st.position == Some(position) {
                return Ok((st, lock_at));
            }
            // Late by the unit's clock. A unit that restarted meanwhile starts its
            // uptime again: that is a restart, not a slow turn.
            let old = *boot.get_or_insert(st.boot_id);
            if st.boot_id != old {
                return Err(DeviceError::Restarted { old, new: st.boot_id });
            }
            let late = st.uptime_s - lock_at;
            if late > limit_s {
                return Err(DeviceError::RotateTimeout(position, eta + late));
            }
            self.link.idle(Duration::from_millis(50));
        }
    }

    /// Wait (polling STATUS every 250 ms of device time, at most 15 s of the unit's
    /// clock) while the unit boots or turns; returns its status once it is neither.
    pub fn wait_ready(&mut self) -> Result<Status, DeviceError> {
        let mut st = self.status()?;
        let start = st.uptime_s;
        let mut polls = 0u32;
        while st.state == "booting" || st.state == "rotating" {
            // The unit's clock decides; a bounded count of polls guards against a
            // unit whose uptime does not move.
            let waited = (st.uptime_s - start).max(0.0);
            if waited > 15.0 || polls > 15 * 4 * 20 {
                return Err(DeviceError::RotateTimeout(st.target, waited));
            }
            self.link.idle(Duration::from_millis(250));
            polls += 1;
            st = self.status()?;
        }
        Ok(st)
    }

    /// START_RUN; returns the run's first sample index.
    pub fn start_run(&mut self, run_id: u16) -> Result<u32, DeviceError> {
        match self.req(&Message::StartRun { run_id })? {
            Message::StartRunAck { first_index, .. } => Ok(first_index),
            r => Err(unexpected("START_RUN", &r)),
        }
    }

    /// STOP_RUN; returns (first index, end index).
    pub fn stop_run(&mut self, run_id: u16) -> Result<(u32, u32), DeviceError> {
        match self.req(&Message::StopRun { run_id })? {
            Message::StopRunAck { first_index, end_index, .. } => Ok((first_index, end_index)),
            r => Err(unexpected("STOP_RUN", &r)),
        }
    }

    /// READ_SAMPLES from `from`: the samples held (maybe none yet), scaled. If
    /// `from` was overwritten, returns `Err(oldest)` so the caller can skip ahead:
    /// the cumulative counters lose no angle.
    ///
    /// The batch adapts to the line: halved when a request needed a retry (a long
    /// reply is the likeliest to be hit by a bit error), grown by one after
    /// `BATCH_GROW_AFTER` clean replies.
    ///
    /// The samples go into `out` (a batch is some 400 bytes: filled where it lies,
    /// not returned); [`Read::Overwritten`] if `from` was already overwritten.
    pub fn read_samples(&mut self, from: u32, out: &mut Readings) -> Result<Read, DeviceError> {
        loop {
            let m = Message::ReadSamples { from_index: from, max_count: self.batch };
            let retries0 = self.link.stats.retries;
            // Above one sample, a reply that keeps failing on a noisy line is asked
            // for again, shorter (a new request: READ_SAMPLES changes nothing).
            let limit = (self.batch > 1).then_some(BATCH_NOISY_RETRIES);
            let r = self.link.request_limited(&m, limit);
            let retried = self.link.stats.retries > retries0;
            if retried {
                self.batch = (self.batch / 2).max(1);
                self.clean = 0;
            }
            // (The reply is looked at where it lies: a batch of samples is 264
            // bytes, and every move of it is a copy.)
            return match r {
                Err(LinkError::NoReply { .. }) if limit.is_some() => continue,
                Ok(Message::Samples(ref b)) => {
                    let b = b.as_slice();
                    if let Some(last) = b.last() {
                        self.note_sample_time(last.time_us);
                    }
                    if !retried && b.len() >= self.batch as usize {
                        // Only a full reply says that replies of this length get through.
                        self.clean += 1;
                        if self.clean >= BATCH_GROW_AFTER
                            && (self.batch as usize) < MAX_SAMPLES_PER_REPLY
                        {
                            self.batch += 1;
                            self.clean = 0;
                        }
                    }
                    for (o, s) in out.items.iter_mut().zip(b) {
                        *o = self.scale(s);
                    }
                    out.len = b.len() as u8;
                    Ok(Read::Filled)
                }
                Ok(Message::Nak { reason: NakReason::Overwritten, detail, .. }) => {
                    Ok(Read::Overwritten { oldest: detail })
                }
                Ok(Message::Nak { reason, detail, .. }) => {
                    Err(nak_err("READ_SAMPLES", reason, detail))
                }
                Ok(ref r) => Err(unexpected("READ_SAMPLES", r)),
                Err(e) => Err(e.into()),
            };
        }
    }

    /// RESET the present boot `boot_id` and wait until the unit is back; returns the
    /// new boot id. A RESET_ACK lost on the line is no failure: the retried RESET
    /// meets a unit that has already restarted (its retry cache gone with it), which
    /// answers NAK MISMATCH with its new boot id, and the restart is confirmed by
    /// STATUS.
    pub fn reset(&mut self, boot_id: u16) -> Result<u16, DeviceError> {
        match self.req(&Message::Reset { boot_id }) {
            Ok(Message::ResetAck { .. }) => {}
            Ok(r) => return Err(unexpected("RESET", &r)),
            Err(DeviceError::Nak { reason: "MISMATCH", detail, .. })
                if detail != boot_id as u32 =>
            {
                tracing::info!(new_boot = detail, "RESET_ACK lost; the unit restarted anyway");
            }
            Err(e) => return Err(e),
        }
        // The unit restarts: it may be silent for a moment, then boots.
        self.link.idle(Duration::from_millis(500));
        let mut tries = 0;
        let st = loop {
            match self.wait_ready() {
                Ok(st) => break st,
                Err(DeviceError::Link(LinkError::NoReply { .. })) if tries < 10 => {
                    tries += 1;
                    self.link.idle(Duration::from_millis(500));
                }
                Err(e) => return Err(e),
            }
        };
        if st.boot_id == boot_id {
            return Err(DeviceError::Faulted(
                "RESET was acknowledged but the unit did not restart (same boot id)".into(),
            ));
        }
        Ok(st.boot_id)
    }

    /// SELF_TEST; returns the names of failed items (empty = passed).
    pub fn self_test(&mut self) -> Result<Vec<String>, DeviceError> {
        match self.req(&Message::SelfTest)? {
            Message::SelfTestReply { failed, .. } => Ok(failed.names().map(String::from).collect()),
            r => Err(unexpected("SELF_TEST", &r)),
        }
    }

    /// PING: the unit answers with the token and its uptime, µs (a link check that
    /// changes nothing on the unit).
    pub fn ping(&mut self, token: u32) -> Result<u64, DeviceError> {
        match self.req(&Message::Ping { token })? {
            Message::Pong { token: t, uptime_us } if t == token => {
                self.note_uptime(None, uptime_us);
                Ok(uptime_us)
            }
            r => Err(unexpected("PING", &r)),
        }
    }

    fn scale(&self, s: &Sample) -> Reading {
        let (q, lsb) =
            self.info.as_ref().map_or((f64::NAN, f64::NAN), |i| (i.pulse_rad(), i.accel_lsb_g));
        Reading {
            index: s.index,
            time_us: s.time_us,
            gyro_count: s.gyro_pulses,
            gyro_rad: s.gyro_pulses as f64 * q,
            accel_a_g: s.accel_a as f64 * lsb,
            accel_b_g: s.accel_b as f64 * lsb,
        }
    }

    /// Most samples the next READ_SAMPLES asks for.
    pub fn batch_max(&self) -> usize {
        self.batch as usize
    }

    /// A phase boundary in the capture, if one is recorded.
    pub fn mark(&mut self, note: &str) {
        self.link.transport().mark(note)
    }

    /// Let `d` of device time pass with the line quiet.
    pub fn idle(&mut self, d: Duration) {
        self.link.idle(d)
    }

    /// The link's counters (retries, bad frames).
    pub fn link_stats(&self) -> crate::link::LinkStats {
        self.link.stats
    }

    /// A replayed capture's recorded command was interrupted here.
    pub fn interrupt_due(&mut self) -> bool {
        self.link.transport().interrupt_due()
    }

    /// Whether this unit is simulated, and its scenario where the host knows it:
    /// `Some(scenario)` for the in-process unit (or its replay), `Some("")` for a
    /// standalone simulated unit (known by its model), `None` for hardware.
    pub fn simulated(&mut self) -> Option<String> {
        let sc = self.link.transport().simulated();
        let by_model = self.info.as_ref().is_some_and(|i| i.model.ends_with("-SIM"));
        sc.or_else(|| by_model.then(String::new))
    }

    /// The command is done: a recorder closes its capture, a replayer checks that
    /// nothing is left over.
    pub fn finish(&mut self, outcome: &str) -> std::io::Result<()> {
        self.link.transport().finish(outcome)
    }

    /// The transport's first failure that did not stop the link (a recorder that
    /// could not write).
    pub fn transport_fault(&mut self) -> Option<String> {
        self.link.transport().fault()
    }
}

impl Status {
    /// A fault that forbids measuring (anything but an unexpected reset or an
    /// overrun, which a new run clears).
    pub fn serious_fault(&self) -> bool {
        self.state == "fault"
            || self.fault_bits & !(Faults::UNEXPECTED_RESET | Faults::OVERRUN) != 0
    }

    /// The unit restarted unexpectedly before this status.
    pub fn restarted_unexpectedly(&self) -> bool {
        self.fault_bits & Faults::UNEXPECTED_RESET != 0
    }
}
