//! The simulated measurement unit: physics (Earth rate, gyro, accelerometers,
//! platform, encoder) and firmware (the protocol of `docs/protocol.md`), on a device
//! clock that the caller advances. No I/O and no wall clock here: the transports in
//! `crate::transport::sim` and `crate::sim::server` drive it.

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use gyrocompass_protocol::{
    encode_message, Decoder, DeviceState, Faults, Message, MsgType, NakReason, Sample, SampleBatch,
    MAX_SAMPLES_PER_REPLY, MAX_WIRE,
};

use super::Scenario;
use crate::attitude::{accel_b_in_body, sa_in_body, Attitude};
use crate::earth::{earth_rate_enu, normal_gravity_g0};
use crate::profile::Profile;
use crate::scheme::{steps_between, POSITIONS, STEP_DEG};
use crate::units::{arcsec_to_rad, deg_h_to_rad_s};

/// Sample period, µs (100 Hz).
pub const SAMPLE_PERIOD_US: u64 = 10_000;
/// Ring buffer capacity, samples.
pub const RING_CAPACITY: usize = 8192;
/// Encoder counts per platform revolution (2²¹).
pub const ENCODER_COUNTS: u32 = 1 << 21;
/// Accelerometer LSB, 1e-9 g₀.
pub const ACCEL_LSB_NG: u32 = 100;
/// Gyro pulse weight of the simulated units, 1e-9 arcsec (0.8237″: near the DUP-4's
/// nominal 0.82″, and deliberately not equal to it, so a host that ignores
/// IDENTIFY_REPLY shows).
pub const PULSE_WEIGHT_NARCSEC: u32 = 823_700_000;
/// Time of one 22.5° platform step, µs.
pub const STEP_US: u64 = 1_000_000;
/// Clutch lock time after a turn, µs.
pub const LOCK_US: u64 = 300_000;
/// Boot time (gyro start, homing), µs.
pub const BOOT_US: u64 = 2_000_000;
/// Time the unit stays silent in a power cycle, µs.
pub const POWER_OFF_US: u64 = 1_000_000;
/// Firmware processing time before a reply starts, µs.
pub const PROCESSING_US: u64 = 2_000;

#[derive(Debug, Clone)]
struct Motion {
    from_rad: f64,
    to_rad: f64,
    start_us: u64,
    move_end_us: u64,
    lock_end_us: u64,
    target: u8,
}

/// Per-unit constants drawn once from the seed.
#[derive(Debug, Clone)]
struct Constants {
    index_err_rad: [f64; 16],
    encoder_err_rad: [f64; 16],
    drift0_rad_s: f64,
    scale_err: f64,
    /// S·H in ENU, rad/s per unit SA component.
    mag_rate_enu: Vector3<f64>,
    accel_bias0_g: [f64; 2],
    q_rad: f64,
    arw_rad_rts: f64,
    walk_rad_s_rts: f64,
    trend_rad_s2: f64,
    accel_noise_g_rthz: f64,
    accel_turn_bias_g: f64,
    serial: u32,
}

/// A simulated 9A184-class measurement unit.
pub struct SimUnit {
    sc: Scenario,
    k: Constants,
    rng: ChaCha8Rng,
    /// Draws made on request (encoder read noise, boot ids), kept apart from the
    /// physics stream so that the number of requests never changes the physics.
    aux: ChaCha8Rng,
    /// Accelerometer bias changes at each lock: a stream of their own, so that the
    /// moment a turn ends never shifts the physics stream.
    turn_rng: ChaCha8Rng,
    lat_rad: f64,
    g_local: f64,
    omega_enu: Vector3<f64>,
    /// Device time since power-up, µs (a multiple of the sample period).
    t_us: u64,
    boot_start_us: u64,
    off_until_us: u64,
    att: Attitude,
    c_bn: Matrix3<f64>,
    up_b: Vector3<f64>,
    platform_rad: f64,
    position: Option<u8>,
    target: u8,
    motion: Option<Motion>,
    theta_rad: f64,
    walk_bias: f64,
    accel_turn: [f64; 2],
    state: DeviceState,
    faults: u16,
    boot_id: u16,
    run: Option<(u16, u32)>,
    last_run: Option<(u16, u32, u32)>,
    ring: VecDeque<Sample>,
    next_index: u32,
    served_to: u32,
    cache: Option<(u8, u8, Vec<u8>, Vec<u8>)>,
    decoder: Decoder,
    bumped: bool,
    /// The frozen counter value once `counter_stuck_at` has passed.
    stuck_pulses: Option<i64>,
    power_cycled: bool,
    pending_reset: bool,
    /// Frames the unit received, and of them, rejected by the decoder.
    pub stats: UnitStats,
}

/// Counters of what the unit saw on the line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UnitStats {
    /// Requests executed.
    pub executed: u64,
    /// Requests answered from the retry cache.
    pub cached: u64,
    /// Candidate frames rejected (CRC, COBS, length, version).
    pub rejected: u64,
    /// Frames addressed to another unit.
    pub other_address: u64,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl SimUnit {
    /// A unit for `sc` at latitude `lat_deg` (used when the scenario names none),
    /// powered up at device time 0.
    pub fn new(sc: &Scenario, host_lat_deg: f64) -> SimUnit {
        let lat_deg = sc.lat.unwrap_or(host_lat_deg);
        let lat_deg = if lat_deg.is_finite() { lat_deg.clamp(-90.0, 90.0) } else { 0.0 };
        let prof: Profile = sc.profile();
        let mut rng = ChaCha8Rng::seed_from_u64(sc.seed);
        let mut index_err_rad = [0.0; 16];
        let mut encoder_err_rad = [0.0; 16];
        for i in 0..16 {
            index_err_rad[i] =
                arcsec_to_rad(prof.platform_index_arcsec) * rng.gen_range(-1.0..=1.0);
            encoder_err_rad[i] = arcsec_to_rad(prof.platform_sigma_arcsec) * gauss(&mut rng);
        }
        let mag_sigma = sc.mag_oe.unwrap_or(prof.mag_field_oe);
        let s_rad = deg_h_to_rad_s(prof.mag_sens_deg_h_per_oe);
        // Horizontal components random, vertical a typical mid-latitude 0.45 Oe.
        let mag_rate_enu = Vector3::new(
            s_rad * mag_sigma * gauss(&mut rng),
            s_rad * mag_sigma * gauss(&mut rng),
            s_rad * 0.45,
        );
        let k = Constants {
            index_err_rad,
            encoder_err_rad,
            drift0_rad_s: deg_h_to_rad_s(0.5) * gauss(&mut rng),
            scale_err: prof.scale_factor_ppm * 1e-6 * gauss(&mut rng),
            mag_rate_enu,
            accel_bias0_g: [2e-3 * gauss(&mut rng), 2e-3 * gauss(&mut rng)],
            q_rad: arcsec_to_rad(PULSE_WEIGHT_NARCSEC as f64 * 1e-9),
            arw_rad_rts: prof.arw_deg_rth().to_radians() / 60.0,
            walk_rad_s_rts: deg_h_to_rad_s(sc.walk) / 60.0,
            trend_rad_s2: deg_h_to_rad_s(sc.trend) / 3600.0,
            accel_noise_g_rthz: prof.accel_noise_g_rthz,
            accel_turn_bias_g: prof.accel_bias_g,
            serial: 184_000 + (sc.seed % 1000) as u32,
        };
        let att = Attitude {
            heading_rad: sc.azimuth.to_radians(),
            pitch_rad: sc.pitch.to_radians(),
            roll_rad: sc.roll.to_radians(),
        };
        let lat_rad = lat_deg.to_radians();
        let mut u = SimUnit {
            sc: sc.clone(),
            k,
            rng,
            aux: ChaCha8Rng::seed_from_u64(sc.seed ^ 0x0041_5558),
            turn_rng: ChaCha8Rng::seed_from_u64(sc.seed ^ 0x5455_524E),
            lat_rad,
            g_local: normal_gravity_g0(lat_rad),
            omega_enu: Vector3::from(earth_rate_enu(lat_rad)),
            t_us: 0,
            boot_start_us: 0,
            off_until_us: 0,
            att,
            c_bn: att.body_to_enu(),
            up_b: att.up_in_body(),
            platform_rad: 0.0,
            position: None,
            target: 0,
            motion: None,
            theta_rad: 0.0,
            walk_bias: 0.0,
            accel_turn: [0.0; 2],
            state: DeviceState::Booting,
            faults: 0,
            boot_id: 0,
            run: None,
            last_run: None,
            ring: VecDeque::with_capacity(RING_CAPACITY),
            next_index: 0,
            served_to: 0,
            cache: None,
            decoder: Decoder::new(),
            bumped: false,
            stuck_pulses: None,
            power_cycled: false,
            pending_reset: false,
            stats: UnitStats::default(),
        };
        u.boot(0, 0);
        u
    }

    fn boot(&mut self, now_us: u64, faults: u16) {
        self.boot_start_us = now_us;
        self.boot_id = self.aux.gen_range(1..=u16::MAX);
        self.state = DeviceState::Booting;
        self.faults = faults;
        self.theta_rad = 0.0;
        self.run = None;
        self.last_run = None;
        self.ring.clear();
        self.next_index = 0;
        self.served_to = 0;
        self.cache = None;
        self.decoder.reset();
        self.motion = None;
        self.position = None;
        self.target = 0;
        // Homing ends at position 0.
        self.platform_rad = self.k.index_err_rad[0];
        self.accel_turn = self.draw_turn_bias();
    }

    fn draw_turn_bias(&mut self) -> [f64; 2] {
        let s = self.k.accel_turn_bias_g;
        [s * gauss(&mut self.turn_rng), s * gauss(&mut self.turn_rng)]
    }

    /// Device time since power-up, µs.
    pub fn now_us(&self) -> u64 {
        self.t_us
    }

    /// Latitude the unit stands at, degrees.
    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }

    /// The unit's address.
    pub fn address(&self) -> u8 {
        self.sc.address
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// True attitude now (the truth a measurement should find).
    pub fn truth(&self) -> Attitude {
        self.att
    }

    /// Whether the unit is powered off (silent) at its present time.
    pub fn is_off(&self) -> bool {
        self.t_us < self.off_until_us
    }

    /// Run the physics up to device time `t_us` (in whole sample periods).
    pub fn advance_to(&mut self, t_us: u64) {
        while self.t_us + SAMPLE_PERIOD_US <= t_us {
            self.step();
        }
    }

    fn sa_enu(&self, platform_rad: f64) -> Vector3<f64> {
        self.c_bn * sa_in_body(platform_rad)
    }

    fn step(&mut self) {
        let dt_us = SAMPLE_PERIOD_US;
        let t0 = self.t_us;
        let t1 = t0 + dt_us;
        let dt = dt_us as f64 * 1e-6;
        self.events(t1);
        if self.is_off() {
            self.t_us = t1;
            return;
        }
        // Platform motion: the angle at the middle of the step.
        let mid_us = t0 + dt_us / 2;
        let alpha_mid = match &self.motion {
            Some(m) if mid_us < m.move_end_us => {
                let f = (mid_us.saturating_sub(m.start_us)) as f64
                    / (m.move_end_us - m.start_us).max(1) as f64;
                m.from_rad + (m.to_rad - m.from_rad) * f.clamp(0.0, 1.0)
            }
            Some(m) => m.to_rad,
            None => self.platform_rad,
        };
        // Gyro: Earth rate + magnetic term (both along the SA, with the scale
        // error), zero drift + trend + walk, white rate noise; integrated exactly
        // and read as whole pulses, so no angle is lost to rounding.
        let s = self.sa_enu(alpha_mid);
        let tt = t1 as f64 * 1e-6;
        let along =
            (1.0 + self.k.scale_err) * (self.omega_enu.dot(&s) + self.k.mag_rate_enu.dot(&s));
        let bias = self.k.drift0_rad_s + self.k.trend_rad_s2 * tt + self.walk_bias;
        let noise = self.k.arw_rad_rts * dt.sqrt() * gauss(&mut self.rng);
        self.theta_rad += (along + bias) * dt + noise;
        if self.k.walk_rad_s_rts > 0.0 {
            self.walk_bias += self.k.walk_rad_s_rts * dt.sqrt() * gauss(&mut self.rng);
        }
        // Accelerometers: mean specific force over the step, biases, white noise.
        let sa_b = sa_in_body(alpha_mid);
        let sb_b = accel_b_in_body(alpha_mid);
        let sig = self.k.accel_noise_g_rthz / dt.sqrt();
        let a = self.g_local * self.up_b.dot(&sa_b)
            + self.k.accel_bias0_g[0]
            + self.accel_turn[0]
            + sig * gauss(&mut self.rng);
        let b = self.g_local * self.up_b.dot(&sb_b)
            + self.k.accel_bias0_g[1]
            + self.accel_turn[1]
            + sig * gauss(&mut self.rng);
        self.t_us = t1;
        self.motion_update(t1, alpha_mid);
        self.store(t1, tt, a, b);
    }

    /// The scenario's events due by `t1`: a bump, a power cycle.
    fn events(&mut self, t1: u64) {
        // Events.
        if let Some(tb) = self.sc.bump_at {
            if !self.bumped && (t1 as f64) * 1e-6 >= tb {
                self.bumped = true;
                // The gyro sees the bump's rotation along its SA: body rotation
                // vector (Δroll, −Δpitch, −Δheading) for small steps.
                let (daz, dt_) = (self.sc.bump_az.to_radians(), self.sc.bump_tilt.to_radians());
                let r_b = Vector3::new(-dt_, -dt_, -daz);
                self.theta_rad += r_b.dot(&sa_in_body(self.platform_rad));
                self.att.heading_rad += self.sc.bump_az.to_radians();
                self.att.pitch_rad += self.sc.bump_tilt.to_radians();
                self.att.roll_rad -= self.sc.bump_tilt.to_radians();
                self.c_bn = self.att.body_to_enu();
                self.up_b = self.att.up_in_body();
            }
        }
        if let Some(tp) = self.sc.power_cycle_at {
            if !self.power_cycled && (t1 as f64) * 1e-6 >= tp {
                self.power_cycled = true;
                self.off_until_us = t1 + POWER_OFF_US;
                self.boot(t1 + POWER_OFF_US, Faults::UNEXPECTED_RESET);
            }
        }
    }

    /// The platform's turn and the clutch's lock, as of `t1`.
    fn motion_update(&mut self, t1: u64, alpha_mid: f64) {
        // Motion state.
        if let Some(m) = self.motion.clone() {
            if t1 >= m.move_end_us {
                self.platform_rad = m.to_rad;
            } else {
                self.platform_rad = alpha_mid;
            }
            if t1 >= m.lock_end_us {
                self.motion = None;
                if self.sc.clutch_fail == Some(m.target) {
                    self.state = DeviceState::Fault;
                    self.faults |= Faults::CLUTCH;
                    self.position = None;
                    // An unlocked platform settles off the position.
                    self.platform_rad += 0.3f64.to_radians();
                } else {
                    self.state = DeviceState::Idle;
                    self.position = Some(m.target);
                    self.accel_turn = self.draw_turn_bias();
                }
            }
        }
        if self.state == DeviceState::Booting && t1 >= self.boot_start_us + BOOT_US {
            self.state = DeviceState::Idle;
            self.position = Some(0);
        }
    }

    /// Store a sample while a run is active.
    fn store(&mut self, t1: u64, tt: f64, a: f64, b: f64) {
        if self.run.is_some() {
            let temp =
                21.5 + 3.0 * (1.0 - (-(tt - self.boot_start_us as f64 * 1e-6) / 600.0).exp());
            let mut gyro_pulses = (self.theta_rad / self.k.q_rad).floor() as i64;
            if self.sc.counter_stuck_at.is_some_and(|t| tt >= t) {
                gyro_pulses = *self.stuck_pulses.get_or_insert(gyro_pulses);
            }
            if self.sc.counter_saturate_at.is_some_and(|t| tt >= t) {
                gyro_pulses = i64::MAX;
            }
            let sample = Sample {
                index: self.next_index,
                time_us: t1 - self.boot_start_us,
                gyro_pulses,
                accel_a: (a * 1e9 / ACCEL_LSB_NG as f64).round() as i32,
                accel_b: (b * 1e9 / ACCEL_LSB_NG as f64).round() as i32,
                temp_cdeg: (temp * 100.0).round() as i16,
            };
            if self.ring.len() == RING_CAPACITY {
                let dropped = self.ring.pop_front().expect("full");
                if dropped.index >= self.served_to {
                    self.faults |= Faults::OVERRUN;
                }
            }
            self.ring.push_back(sample);
            self.next_index = self.next_index.wrapping_add(1);
        }
    }

    fn encoder_counts(&mut self) -> u32 {
        let err = match self.position {
            Some(p) => self.k.encoder_err_rad[p as usize],
            None => 0.0,
        };
        let noise = 0.3 * gauss(&mut self.aux);
        let turn = std::f64::consts::TAU;
        let a = (self.platform_rad + err).rem_euclid(turn);
        let c = (a / turn * ENCODER_COUNTS as f64 + noise).round() as i64;
        c.rem_euclid(ENCODER_COUNTS as i64) as u32
    }

    /// Feed bytes received from the line at the present device time; returns the
    /// reply frames to send, in order.
    pub fn receive(&mut self, bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = vec![];
        if self.is_off() {
            return out;
        }
        for &b in bytes {
            match self.decoder.push(b) {
                None => {}
                Some(Err(_)) => self.stats.rejected += 1,
                Some(Ok(frame)) => {
                    if frame.header.address != self.sc.address {
                        self.stats.other_address += 1;
                        continue;
                    }
                    let key = (frame.header.msg_type, frame.header.seq, frame.payload().to_vec());
                    if let Some((t, s, p, reply)) = &self.cache {
                        if (*t, *s, p.as_slice()) == (key.0, key.1, key.2.as_slice()) {
                            self.stats.cached += 1;
                            out.push(reply.clone());
                            continue;
                        }
                    }
                    self.stats.executed += 1;
                    let reply = self.execute(frame.header.msg_type, frame.payload());
                    let mut buf = [0u8; MAX_WIRE];
                    let n = encode_message(self.sc.address, frame.header.seq, &reply, &mut buf)
                        .expect("replies fit a frame");
                    let bytes = buf[..n].to_vec();
                    self.cache = Some((key.0, key.1, key.2, bytes.clone()));
                    out.push(bytes);
                    if self.pending_reset {
                        self.pending_reset = false;
                        let t = self.t_us + 100_000;
                        self.off_until_us = t;
                        self.boot(t, 0);
                    }
                }
            }
        }
        out
    }

    fn nak(req: MsgType, reason: NakReason, detail: u32) -> Message {
        Message::Nak { request_type: req as u8, reason, detail }
    }

    fn execute(&mut self, msg_type: u8, payload: &[u8]) -> Message {
        let t = match MsgType::from_code(msg_type) {
            Some(t) if t.is_request() => t,
            _ => {
                return Message::Nak {
                    request_type: msg_type,
                    reason: NakReason::UnknownType,
                    detail: 0,
                }
            }
        };
        let msg = match Message::decode(msg_type, payload) {
            Ok(m) => m,
            Err(_) => return Self::nak(t, NakReason::BadLength, payload.len() as u32),
        };
        let wrong = |s: DeviceState| Self::nak(t, NakReason::WrongState, s as u32);
        match msg {
            Message::Identify => {
                let mut model = [0u8; 12];
                model[..9].copy_from_slice(b"9A184-SIM");
                Message::IdentifyReply {
                    protocol_version: gyrocompass_protocol::PROTOCOL_VERSION,
                    model,
                    serial: self.k.serial,
                    firmware: [1, 0, 0],
                    pulse_weight_narcsec: PULSE_WEIGHT_NARCSEC,
                    accel_lsb_ng: ACCEL_LSB_NG,
                    encoder_counts_per_rev: ENCODER_COUNTS,
                    sample_period_us: SAMPLE_PERIOD_US as u32,
                    ring_capacity: RING_CAPACITY as u32,
                    positions: POSITIONS,
                }
            }
            Message::Status => Message::StatusReply {
                state: self.state,
                position: self.position.unwrap_or(0xFF),
                target: self.target,
                run_id: self.run.map(|r| r.0).unwrap_or(0),
                encoder_counts: self.encoder_counts(),
                gyro_temp_cdeg: 2150,
                board_temp_cdeg: 3020,
                supply_mv: 27_000,
                faults: Faults(self.faults),
                boot_id: self.boot_id,
                oldest_index: self.ring.front().map(|s| s.index).unwrap_or(self.next_index),
                next_index: self.next_index,
                uptime_us: self.t_us - self.boot_start_us.min(self.t_us),
            },
            Message::Rotate { position } => {
                if position >= POSITIONS {
                    return Self::nak(t, NakReason::OutOfRange, position as u32);
                }
                match self.state {
                    DeviceState::Fault => {
                        return Self::nak(t, NakReason::Faulted, self.faults as u32)
                    }
                    DeviceState::Rotating if self.target == position => {
                        let lock = self.motion.as_ref().map(|m| m.lock_end_us).unwrap_or(self.t_us);
                        return Message::RotateAck {
                            target: position,
                            eta_ms: ((lock - self.t_us) / 1000) as u16,
                            lock_at_us: lock - self.boot_start_us,
                        };
                    }
                    DeviceState::Idle => {}
                    s => return wrong(s),
                }
                if self.position == Some(position) {
                    return Message::RotateAck {
                        target: position,
                        eta_ms: 0,
                        lock_at_us: self.t_us - self.boot_start_us,
                    };
                }
                let from = self.position.unwrap_or(0);
                let steps = steps_between(from, position) as u64;
                let to_rad = (position as f64 * STEP_DEG).to_radians()
                    + self.k.index_err_rad[position as usize];
                // The shorter way; a reversal (8 steps) turns clockwise.
                let fwd = (position as i16 - from as i16).rem_euclid(POSITIONS as i16) as u8;
                let mut to_unwrapped = to_rad;
                let tau = std::f64::consts::TAU;
                while to_unwrapped < self.platform_rad - 1e-9 && fwd <= POSITIONS / 2 {
                    to_unwrapped += tau;
                }
                while to_unwrapped > self.platform_rad + 1e-9 && fwd > POSITIONS / 2 {
                    to_unwrapped -= tau;
                }
                let start = self.t_us;
                let move_end = start + steps * STEP_US;
                self.motion = Some(Motion {
                    from_rad: self.platform_rad,
                    to_rad: to_unwrapped,
                    start_us: start,
                    move_end_us: move_end,
                    lock_end_us: move_end + LOCK_US,
                    target: position,
                });
                self.state = DeviceState::Rotating;
                self.position = None;
                self.target = position;
                Message::RotateAck {
                    target: position,
                    eta_ms: ((move_end + LOCK_US - start) / 1000) as u16,
                    lock_at_us: move_end + LOCK_US - self.boot_start_us,
                }
            }
            Message::StartRun { run_id } => {
                if run_id == 0 {
                    return Self::nak(t, NakReason::OutOfRange, 0);
                }
                if let Some((id, first)) = self.run {
                    if id == run_id {
                        return Message::StartRunAck { run_id, first_index: first };
                    }
                    return wrong(self.state);
                }
                match self.state {
                    DeviceState::Idle => {}
                    DeviceState::Fault => {
                        return Self::nak(t, NakReason::Faulted, self.faults as u32)
                    }
                    s => return wrong(s),
                }
                self.run = Some((run_id, self.next_index));
                self.state = DeviceState::Accumulating;
                Message::StartRunAck { run_id, first_index: self.next_index }
            }
            Message::StopRun { run_id } => match self.run {
                Some((id, first)) if id == run_id => {
                    self.run = None;
                    self.last_run = Some((id, first, self.next_index));
                    if self.state == DeviceState::Accumulating {
                        self.state = DeviceState::Idle;
                    }
                    Message::StopRunAck { run_id, first_index: first, end_index: self.next_index }
                }
                Some((id, _)) => Self::nak(t, NakReason::Mismatch, id as u32),
                None => match self.last_run {
                    Some((id, first, end)) if id == run_id => {
                        Message::StopRunAck { run_id, first_index: first, end_index: end }
                    }
                    _ => Self::nak(t, NakReason::Mismatch, 0),
                },
            },
            Message::ReadSamples { from_index, max_count } => {
                if max_count == 0 || max_count as usize > MAX_SAMPLES_PER_REPLY {
                    return Self::nak(t, NakReason::OutOfRange, max_count as u32);
                }
                let oldest = self.ring.front().map(|s| s.index).unwrap_or(self.next_index);
                if from_index < oldest {
                    return Self::nak(t, NakReason::Overwritten, oldest);
                }
                let start = (from_index - oldest) as usize;
                let v: Vec<Sample> =
                    self.ring.iter().skip(start).take(max_count as usize).copied().collect();
                if let Some(last) = v.last() {
                    self.served_to = self.served_to.max(last.index + 1);
                }
                Message::Samples(SampleBatch::from_slice(&v).expect("at most 8"))
            }
            Message::Reset { boot_id } => {
                if boot_id != self.boot_id {
                    return Self::nak(t, NakReason::Mismatch, self.boot_id as u32);
                }
                self.pending_reset = true;
                Message::ResetAck { boot_id }
            }
            Message::SelfTest => match self.state {
                DeviceState::Idle => {
                    Message::SelfTestReply { failed: Faults(self.faults), duration_ms: 500 }
                }
                DeviceState::Fault => Self::nak(t, NakReason::Faulted, self.faults as u32),
                s => wrong(s),
            },
            Message::Ping { token } => {
                Message::Pong { token, uptime_us: self.t_us - self.boot_start_us.min(self.t_us) }
            }
            _ => Self::nak(t, NakReason::UnknownType, 0),
        }
    }

    /// Decoder errors so far are in `stats`; this drops a partial frame (used by the
    /// transports when the line is reset).
    pub fn reset_line(&mut self) {
        self.decoder.reset();
    }

    /// Exact integrated gyro angle since boot, rad (for the physics tests).
    pub fn true_gyro_angle_rad(&self) -> f64 {
        self.theta_rad
    }

    /// Gyro pulse weight, rad.
    pub fn pulse_rad(&self) -> f64 {
        self.k.q_rad
    }

    /// Platform angle now, rad (true, not the encoder's).
    pub fn platform_true_rad(&self) -> f64 {
        self.platform_rad
    }
}
