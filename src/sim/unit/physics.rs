//! The simulated unit's physics: Earth rate, gyro, accelerometers, platform turns,
//! encoder and events, advanced one sample period at a time.

use super::*;

impl SimUnit {
    /// Run the physics up to device time `t_us` (in whole sample periods).
    pub fn advance_to(&mut self, t_us: u64) {
        while self.t_us + SAMPLE_PERIOD_US <= t_us {
            self.step();
        }
    }

    /// What the sensors see of the Earth at a platform angle, kept while the
    /// platform stands (the same numbers, computed once per angle and attitude
    /// instead of every sample, with the same operations in the same order).
    fn geometry(&mut self, platform_rad: f64) -> Geometry {
        // (The attitude changes only in a bump, which drops the cache.)
        if let Some(g) = self.geometry.as_ref().filter(|g| g.platform_rad == platform_rad) {
            return *g;
        }
        let sa_b = sa_in_body(platform_rad);
        let sb_b = accel_b_in_body(platform_rad);
        let s = self.c_bn * sa_b;
        let g = Geometry {
            platform_rad,
            along_rad_s: (1.0 + self.k.scale_err)
                * (self.omega_enu.dot(&s) + self.k.mag_rate_enu.dot(&s)),
            accel_static_g: [
                self.g_local * self.up_b.dot(&sa_b) + self.k.accel_bias0_g[0],
                self.g_local * self.up_b.dot(&sb_b) + self.k.accel_bias0_g[1],
            ],
        };
        self.geometry = Some(g);
        g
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
        let Geometry { along_rad_s: along, accel_static_g: [a0, b0], .. } =
            self.geometry(alpha_mid);
        let tt = t1 as f64 * 1e-6;
        let bias = self.k.drift0_rad_s + self.k.trend_rad_s2 * tt + self.walk_bias;
        let noise = self.k.arw_rad_rts * dt.sqrt() * gauss(&mut self.rng);
        self.theta_rad += (along + bias) * dt + noise;
        if self.k.walk_rad_s_rts > 0.0 {
            self.walk_bias += self.k.walk_rad_s_rts * dt.sqrt() * gauss(&mut self.rng);
        }
        // Accelerometers: mean specific force over the step, biases, white noise.
        let sig = self.k.accel_noise_g_rthz / dt.sqrt();
        let a = a0 + self.accel_turn[0] + sig * gauss(&mut self.rng);
        let b = b0 + self.accel_turn[1] + sig * gauss(&mut self.rng);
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
                self.geometry = None;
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
            let temp_cdeg = self.temperature.cdeg(self.boot_start_us, tt);
            let mut gyro_pulses = floor_i64(self.theta_rad / self.k.q_rad);
            if self.sc.counter_stuck_at.is_some_and(|t| tt >= t) {
                gyro_pulses = *self.stuck_pulses.get_or_insert(gyro_pulses);
            }
            if self.sc.counter_saturate_at.is_some_and(|t| tt >= t) {
                gyro_pulses = i64::MAX;
            }
            // (Broken: stamped at the period's start; numbered by period.)
            let stamp = if self.broken("C13") { SAMPLE_PERIOD_US } else { 0 };
            let index = if self.broken("C13i") {
                ((t1 - self.boot_start_us) / SAMPLE_PERIOD_US - 1) as u32
            } else {
                self.next_index
            };
            let sample = Sample {
                index,
                time_us: t1 - self.boot_start_us - stamp,
                gyro_pulses,
                accel_a: round_i64(a * 1e9 / ACCEL_LSB_NG as f64) as i32,
                accel_b: round_i64(b * 1e9 / ACCEL_LSB_NG as f64) as i32,
                temp_cdeg,
            };
            if self.ring.len() == RING_CAPACITY {
                let dropped = self.ring.pop_front().expect("full");
                // Only a sample of the active run counts (docs/protocol.md §5).
                let of_this_run = self.run.is_some_and(|(_, first)| dropped.index >= first);
                if dropped.index >= self.served_to && of_this_run {
                    self.faults |= Faults::OVERRUN;
                }
            }
            self.ring.push_back(sample);
            self.next_index = self.next_index.wrapping_add(1);
        }
    }

    pub(super) fn encoder_counts(&mut self) -> u32 {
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
}

/// The gyro's temperature from boot: 21.5 °C rising to 24.5 °C with a 600-s time
/// constant, °C.
fn temperature_c(since_boot_s: f64) -> f64 {
    21.5 + 3.0 * (1.0 - (-since_boot_s / 600.0).exp())
}

/// The gyro's temperature in whole centidegrees, as each sample reports it. It
/// changes every few seconds and then never, so its `exp` is worked out only near a
/// change: between changes the last value is kept until 50 ms before the time the
/// next one is due. The integers are those of working it out every sample (test).
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct Temperature {
    last: Option<KeptTemperature>,
}

/// The last centidegree worked out, and until when it holds.
#[derive(Debug, Clone, Copy)]
struct KeptTemperature {
    /// The boot it belongs to, device µs.
    boot_us: u64,
    /// Kept before this device time, s.
    until_s: f64,
    cdeg: i16,
}

impl Temperature {
    /// Centidegrees at device time `t_s` of a unit booted at `boot_us`.
    pub(super) fn cdeg(&mut self, boot_us: u64, t_s: f64) -> i16 {
        if let Some(k) = self.last.filter(|k| k.boot_us == boot_us && t_s < k.until_s) {
            return k.cdeg;
        }
        let boot_s = boot_us as f64 * 1e-6;
        let x = temperature_c(t_s - boot_s) * 100.0;
        let c = round_i64(x);
        // The temperature only rises: the next change is where it reaches c + ½.
        let frac = 1.0 - ((c as f64 + 0.5) / 100.0 - 21.5) / 3.0;
        let until_s = if x - (c as f64 - 0.5) < 1e-6 {
            // Just past a change: no margin to keep it by.
            t_s
        } else if frac <= 0.0 {
            f64::INFINITY
        } else {
            boot_s - 600.0 * frac.ln() - 0.05
        };
        self.last = Some(KeptTemperature { boot_us, until_s, cdeg: c as i16 });
        c as i16
    }
}

/// Below 2⁵², an f64 and its integer part differ by an exact fraction: rounding by
/// a conversion and a comparison gives `f64::round`'s and `f64::floor`'s integers
/// without their software forms (a baseline x86-64 has no rounding instruction),
/// three times for every simulated sample.
const EXACT: f64 = 4_503_599_627_370_496.0;

/// `x.round() as i64` (half away from zero), the same integer for every x.
fn round_i64(x: f64) -> i64 {
    if x.is_nan() || x.abs() >= EXACT {
        return x.round() as i64;
    }
    let i = x as i64;
    let frac = x - i as f64;
    if frac >= 0.5 {
        i + 1
    } else if frac <= -0.5 {
        i - 1
    } else {
        i
    }
}

/// `x.floor() as i64`, the same integer for every x.
fn floor_i64(x: f64) -> i64 {
    if x.is_nan() || x.abs() >= EXACT {
        return x.floor() as i64;
    }
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kept_temperature_is_the_one_worked_out_every_sample() {
        let mut kept = Temperature::default();
        let direct = |boot_us: u64, t_s: f64| {
            (temperature_c(t_s - boot_us as f64 * 1e-6) * 100.0).round() as i16
        };
        let mut changes = 0;
        let mut last = None;
        // Five hours of samples at 100 Hz, with a reboot at 7 min 0.003 s.
        let reboot_us = 420_003_000u64;
        for k in 1..=1_800_000u64 {
            let t_us = k * 10_000;
            let boot_us = if t_us >= reboot_us { reboot_us } else { 0 };
            let t_s = t_us as f64 * 1e-6;
            let c = kept.cdeg(boot_us, t_s);
            assert_eq!(c, direct(boot_us, t_s), "at {t_s} s");
            changes += usize::from(last.is_some_and(|l| l != c));
            last = Some(c);
        }
        // It did change, across the whole rise (and back down at the reboot).
        assert!(changes > 290, "{changes} changes");
        assert_eq!(last, Some(2450));
    }

    #[test]
    fn rounding_by_conversion_is_round_and_floor() {
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut cases = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994];
        cases.extend([EXACT - 0.5, -EXACT + 0.5, EXACT, 1e300, -1e300, f64::NAN, f64::INFINITY]);
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let scale = 10f64.powi((x % 17) as i32 - 4);
            let v = (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            cases.push(v * scale);
            cases.push((v * 64.0).round() / 2.0);
        }
        for c in cases {
            assert_eq!(round_i64(c), c.round() as i64, "round {c:e}");
            assert_eq!(floor_i64(c), c.floor() as i64, "floor {c:e}");
        }
    }
}
