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

mod firmware;
mod physics;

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
/// SELF_TEST's duration, µs of device time.
pub const SELF_TEST_US: u64 = 500_000;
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

/// What the gyro and the accelerometers see of the Earth at one platform angle.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    platform_rad: f64,
    /// The Earth rate and the magnetic term along the SA, with the scale error, rad/s.
    along_rad_s: f64,
    /// Accelerometers A and B: gravity along their axes plus their zero biases, g₀.
    accel_static_g: [f64; 2],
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
    /// The SA and accelerometer axes at the last platform angle (physics.rs).
    geometry: Option<Geometry>,
    /// The gyro temperature's last centidegree (physics.rs).
    temperature: physics::Temperature,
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
    cache: Option<ReplyCache>,
    decoder: Decoder,
    bumped: bool,
    /// The frozen counter value once `counter_stuck_at` has passed.
    stuck_pulses: Option<i64>,
    power_cycled: bool,
    pending_reset: bool,
    reply_delay_us: u64,
    /// Frames the unit received, and of them, rejected by the decoder.
    pub stats: UnitStats,
}

/// The last request executed and the frame that answered it: a retry (the same
/// type, sequence number and payload) is answered from here, not executed again.
/// Its buffers are reused from request to request.
pub(crate) struct ReplyCache {
    pub(crate) msg_type: u8,
    pub(crate) seq: u8,
    pub(crate) request: Vec<u8>,
    pub(crate) reply: Vec<u8>,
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

/// The gyro's magnetic drift as a rate vector in ENU, rad/s (S times the field):
/// a random horizontal field of σ `mag_oe` (the profile's by default) on a
/// vehicle; the World Magnetic Model's field plus a drawn anomaly with
/// `field = earth`. The vertical is a typical mid-latitude 0.45 Oe on a vehicle,
/// the model's own with `earth` (it does not reach a horizontal SA).
fn magnetic_rate_enu(
    sc: &Scenario,
    prof: &Profile,
    lat_deg: f64,
    rng: &mut ChaCha8Rng,
) -> Vector3<f64> {
    let s_rad = deg_h_to_rad_s(prof.mag_sens_deg_h_per_oe);
    let earth = match (sc.field, sc.lon) {
        (crate::field::FieldKind::Earth, Some(lon)) => {
            let date = sc
                .date
                .as_deref()
                .and_then(|d| crate::field::Date::parse(d).ok())
                .unwrap_or_else(crate::field::Date::today);
            crate::field::site_field(lat_deg, lon, 0.0, date).ok()
        }
        _ => None,
    };
    match earth {
        Some(f) => Vector3::new(
            s_rad * (f.east_oe + sc.anomaly_oe * gauss(rng)),
            s_rad * (f.north_oe + sc.anomaly_oe * gauss(rng)),
            -s_rad * f.down_oe,
        ),
        None => {
            let mag_sigma = sc.mag_oe.unwrap_or(prof.mag_field_oe);
            Vector3::new(
                s_rad * mag_sigma * gauss(rng),
                s_rad * mag_sigma * gauss(rng),
                s_rad * 0.45,
            )
        }
    }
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
        let mag_rate_enu = magnetic_rate_enu(sc, &prof, lat_deg, &mut rng);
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
            geometry: None,
            temperature: Default::default(),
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
            reply_delay_us: 0,
            stats: UnitStats::default(),
        };
        u.boot(0, 0);
        u
    }

    /// Whether this unit breaks the rule of `docs/protocol.md` §10 that mutation
    /// `id` names (`sim:break=ID`, [`crate::sim::scenario::MUTATIONS`]).
    pub(crate) fn broken(&self, id: &str) -> bool {
        self.sc.break_rule == Some(id)
    }

    fn boot(&mut self, now_us: u64, faults: u16) {
        self.boot_start_us = now_us;
        self.boot_id = self.aux.gen_range(1..=u16::MAX);
        self.state = DeviceState::Booting;
        // (Broken: a RESET leaves `unexpected_reset` as it was.)
        let kept = if self.broken("F1r") { self.faults & Faults::UNEXPECTED_RESET } else { 0 };
        self.faults = faults | kept;
        self.theta_rad = 0.0;
        self.run = None;
        self.last_run = None;
        self.ring.clear();
        self.next_index = 0;
        self.served_to = 0;
        if !self.broken("C18") {
            self.cache = None;
        }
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
