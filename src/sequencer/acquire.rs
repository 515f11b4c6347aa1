//! Acquiring one dwell: turning to it, reading its samples on the device clock,
//! watching them for motion while they come, and checking its counter.

use super::*;

/// Where a dwell's window goes: after the platform's lock, this long.
#[derive(Clone, Copy)]
pub(super) struct Window {
    lock_at_s: Option<f64>,
    dwell_us: u64,
    whole_second: bool,
    /// The latest end, µs of device uptime (a stop rule's time limit), if any; a
    /// dwell keeps at least 2 s.
    max_end_us: Option<u64>,
}

/// Take one batch of samples into a dwell: every sample's index must be the one
/// asked and its time must go forward; the window is placed on the first sample;
/// samples before it are dropped. True once the window is complete.
pub(super) fn take_batch(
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
        // Dwells start SETTLE_S after the platform locked (on the next whole second
        // of device time in the seed's timing): the clutch's vibration has died down,
        // and the windows do not depend on how long the link took (retries shift
        // requests, never windows).
        let (start_us, end_us) = *window.get_or_insert_with(|| {
            let t0 = s.time_us as f64 * 1e-6;
            let t = w.lock_at_s.filter(|l| *l <= t0).unwrap_or(t0) + SETTLE_S;
            let t = if w.whole_second { t.ceil() } else { t };
            let start = (t.max(t0) * 1e6).round() as u64;
            let end = start + w.dwell_us;
            (start, w.max_end_us.map_or(end, |m| end.min(m.max(start + 2_000_000))))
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

/// Device time between the gyro points a dwell keeps for the solver, µs.
pub(super) const GYRO_POINT_US: u64 = 1_000_000;

/// The gyro points the solver needs of a dwell's samples: the first, one at each
/// whole second after it, and the last. The solver's blocks (10 s) start and end on
/// whole seconds of the dwell, so it gets the same increments as from every sample,
/// at a hundredth of the memory (a day-long dwell: 1.4 MB of points, not 140 MB).
pub(super) fn gyro_points(samples: &[Reading]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(samples.len() / 100 + 2);
    let mut next_us = 0u64;
    for (k, s) in samples.iter().enumerate() {
        if k == 0 || s.time_us >= next_us || k + 1 == samples.len() {
            out.push((s.time_s(), s.gyro_rad));
            // The next whole second of the dwell after this point.
            let t0 = samples[0].time_us;
            next_us = t0 + (s.time_us - t0) / GYRO_POINT_US * GYRO_POINT_US + GYRO_POINT_US;
        }
    }
    out
}

/// A dwell for the solver from its samples (at least two).
fn dwell_of(
    label: &str,
    position: u8,
    encoder_deg: f64,
    samples: &[Reading],
    info: &DeviceInfo,
) -> Dwell {
    let gyro = gyro_points(samples);
    let mean = |f: &dyn Fn(&Reading) -> f64| {
        samples.iter().skip(1).map(f).sum::<f64>() / (samples.len() - 1).max(1) as f64
    };
    Dwell {
        label: label.into(),
        position,
        platform_rad: encoder_deg.to_radians(),
        gyro,
        accel_a_g: mean(&|s| s.accel_a_g),
        accel_b_g: mean(&|s| s.accel_b_g),
        accel_noise_g_rthz: accel_noise(samples, info),
    }
}

/// Device time between two live estimates while a dwell runs, µs.
const LIVE_EVERY_US: u64 = 5_000_000;

impl Sequencer<'_> {
    /// A provisional azimuth from every dwell so far and the samples of the one
    /// running, for a progress display that asks for it; None until the method's
    /// dwells can give one (from the first "−" data on in the classic scheme).
    fn live_estimate(&self, label: &str, samples: &[Reading]) -> Option<(f64, f64)> {
        let sol = self.solve_so_far(label, samples)?;
        Some((wrap_deg_360(sol.heading_rad.to_degrees()), sol.heading_sigma_rad.to_degrees()))
    }

    /// The solution from every dwell so far and the samples of the one running.
    fn solve_so_far(&self, label: &str, samples: &[Reading]) -> Option<Solution> {
        if self.live_fine.is_empty() || samples.len() < 2 {
            return None;
        }
        let info = self.info.as_ref()?;
        let partial = dwell_of(label, self.position, self.live_encoder_deg, samples, info);
        let mut dwells = self.live_fine.clone();
        dwells.push(partial);
        let input = SolveInput {
            preliminary: self.live_pre.clone(),
            dwells,
            lat_rad: self.cfg.lat_deg.to_radians(),
            pulse_rad: info.pulse_rad(),
            profile: self.cfg.profile.clone(),
            options: self.cfg.solve.clone(),
        };
        solve::solve(&input).ok()
    }

    /// The stop rule's verdict at the end of a window: stop, or read on to this
    /// device time (µs). Solves with what has been read; predicts the length the
    /// target needs from the terms that fall as 1/√T (white noise and counter) and
    /// those that do not.
    fn stop_or_extend(&mut self, rule: &StopRule, label: &str, samples: &[Reading]) -> Option<u64> {
        let last = samples.last()?;
        let now_s = last.time_s();
        let elapsed = now_s - self.started_s.unwrap_or(now_s);
        let Some(sol) = self.solve_so_far(label, samples) else {
            // No solution from the partial data (it would be rare): stop here, and
            // the final solve says why.
            return None;
        };
        let b = &sol.budget;
        let bound = rule.confidence.of(b);
        if bound <= rule.target_deg {
            tracing::info!(bound_deg = bound, elapsed_s = elapsed, "target reached");
            return None;
        }
        // (Within a sample of the limit: the window ends on the first sample at it.)
        if elapsed >= rule.max_time_s - 0.02 {
            let msg = format!(
                "the target {:.2}′ was not reached within {:.1} min of device time: the bound is {:.2}′ ({})",
                rule.target_deg * 60.0,
                rule.max_time_s / 60.0,
                bound * 60.0,
                conf_word(rule.confidence)
            );
            tracing::warn!("{msg}");
            self.warnings.push(msg);
            return None;
        }
        use crate::solve::Term;
        let falling: f64 = [Term::GyroNoise, Term::PulseQuantisation]
            .iter()
            .filter_map(|t| b.term(*t))
            .map(|x| x * x)
            .sum();
        let fixed = (b.sigma_deg.powi(2) - falling).max(0.0);
        let sigma_t = rule.target_deg * b.sigma_deg / bound;
        let t_fine: f64 = self.live_fine.iter().map(|d| d.duration_s()).sum::<f64>()
            + (now_s - samples[0].time_s());
        let more_s = if sigma_t * sigma_t > fixed {
            let need = t_fine * falling / (sigma_t * sigma_t - fixed);
            ((need - t_fine) * 1.02 + 0.5).max(1.0)
        } else {
            // Out of reach whatever the time: read to the limit, then say so.
            f64::INFINITY
        };
        let to_s = (now_s + more_s).min(self.started_s.unwrap_or(now_s) + rule.max_time_s);
        tracing::debug!(bound_deg = bound, elapsed_s = elapsed, to_s, "dwell extended");
        Some((to_s.max(now_s + 0.01) * 1e6).round() as u64)
    }

    pub(super) fn acquire(
        &mut self,
        kind: DwellKind,
        position: u8,
        dwell_s: f64,
        stop: Option<&StopRule>,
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
            self.live_encoder_deg = encoder_deg;
            let (samples, early) = self.samples(label, dwell_s, stop, progress)?;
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
            if progress.wants_traces() {
                progress.dwell_trace(&DwellTrace::from_samples(label, position, &samples, 1.0));
            }
            let t0 = samples[0].time_s();
            let dwell = dwell_of(label, position, encoder_deg, &samples, &info);
            let (aa, ab) = (dwell.accel_a_g, dwell.accel_b_g);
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
            tracing::debug!(
                phase = label,
                position,
                start_s = phase.start_s,
                duration_s = phase.duration_s,
                samples = phase.samples,
                rate_deg_h = phase.rate_deg_h,
                accel_a_g = aa,
                accel_b_g = ab,
                "dwell accepted"
            );
            return Ok(Acquired { dwell, phase });
        }
    }

    /// Start a run and read its samples until they span `dwell_s` of device time,
    /// or until motion is seen in them (the motion is returned with what was read).
    pub(super) fn samples(
        &mut self,
        label: &str,
        dwell_s: f64,
        stop: Option<&StopRule>,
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
        // With a stop rule the window first ends where the rule first looks.
        let first_s = if stop.is_some() { dwell_s * STOP_FIRST_CHECK } else { dwell_s };
        let dwell_us = (first_s * 1e6).round() as u64;
        let whole_second = self.cfg.timing.whole_second_start;
        let info = self.info().clone();
        let mut next_check_us = 0u64;
        let mut next_live_us = 0u64;
        let live = progress.wants_live() && label != "preliminary";
        let mut motion = None;
        // The dwell's 1-s blocks, fed as samples come, for the check while it runs.
        let mut blocks = crate::quality::MotionBlocks::new(&info);
        let mut fed = 0usize;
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
                    let max_end_us = stop.map(|r| {
                        let s = self.started_s.unwrap_or(0.0) + r.max_time_s;
                        (s * 1e6).round() as u64
                    });
                    let w =
                        Window { lock_at_s: self.lock_at_s, dwell_us, whole_second, max_end_us };
                    if take_batch(batch, &mut from, &mut out, &mut window, w, &bad)? {
                        match stop.and_then(|r| self.stop_or_extend(r, label, &out)) {
                            Some(to_us) => {
                                if let Some(w) = window.as_mut() {
                                    w.1 = to_us;
                                }
                            }
                            None => break 'read,
                        }
                    }
                    if let (Some(first), Some(last)) = (out.first(), out.last()) {
                        let done = (last.time_us - first.time_us) as f64 * 1e-6;
                        progress.dwell(done, self.total_left_s - done);
                        if live && done >= EARLY_MOTION_MIN_S && last.time_us >= next_live_us {
                            next_live_us = last.time_us + LIVE_EVERY_US;
                            if let Some((az, sigma)) = self.live_estimate(label, &out) {
                                tracing::debug!(
                                    azimuth_deg = az,
                                    sigma_deg = sigma,
                                    done_s = done,
                                    "live estimate"
                                );
                                progress.estimate(az, sigma);
                            }
                        }
                        // Look for motion every second of device time once there
                        // are enough blocks to judge by: a disturbed dwell is
                        // abandoned at once, not at its end.
                        if done >= EARLY_MOTION_MIN_S && last.time_us >= next_check_us {
                            next_check_us = last.time_us + 1_000_000;
                            // The last EARLY_MOTION_WINDOW_S only: a check each second
                            // over the whole of a day-long dwell would cost its square.
                            // The whole dwell is judged once at its end.
                            let from_us = last.time_us.saturating_sub(EARLY_MOTION_WINDOW_US);
                            for s in &out[fed..] {
                                blocks.push(s);
                            }
                            fed = out.len();
                            if let Some(m) = blocks.judge(&info, from_us) {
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
        self.total_left_s -= match (out.first(), out.last()) {
            (Some(a), Some(b)) => (b.time_us - a.time_us) as f64 * 1e-6,
            _ => dwell_s,
        };
        if lost > 0 {
            let msg = format!(
                "`{label}`: {lost} samples were overwritten in the unit before they were read (the host or the line too slow to carry them all); the cumulative counter keeps their angle, only time resolution is lost"
            );
            tracing::warn!("{msg}");
            self.warnings.push(msg);
        }
        if out.len() < 2 {
            return Err(bad("fewer than two samples".into()));
        }
        Ok((out, motion))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// 100-Hz readings from `t0_us` for `secs`, a quantised noisy gyro at `rate`.
    fn readings(
        rng: &mut rand_chacha::ChaCha8Rng,
        t0_us: u64,
        secs: u64,
        rate: f64,
    ) -> Vec<Reading> {
        let q = crate::units::arcsec_to_rad(0.82);
        let mut theta = rng.gen_range(0.0..1.0);
        (0..=secs * 100)
            .map(|k| {
                theta += rate * 0.01 + 2e-6 * rng.gen_range(-1.0..1.0);
                let count = (theta / q).floor() as i64;
                Reading {
                    index: k as u32,
                    time_us: t0_us + k * 10_000,
                    gyro_count: count,
                    gyro_rad: count as f64 * q,
                    accel_a_g: 0.01,
                    accel_b_g: -0.005,
                }
            })
            .collect()
    }

    #[test]
    fn the_gyro_points_kept_give_the_solution_every_sample_gives() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let dwell = |label: &str, pos: u8, s: &[Reading], thin: bool| Dwell {
            label: label.into(),
            position: pos,
            platform_rad: (pos as f64 * 22.5).to_radians(),
            gyro: if thin {
                gyro_points(s)
            } else {
                s.iter().map(|r| (r.time_s(), r.gyro_rad)).collect()
            },
            accel_a_g: 0.01 * (pos as f64 * 22.5).to_radians().cos(),
            accel_b_g: -0.01 * (pos as f64 * 22.5).to_radians().sin(),
            accel_noise_g_rthz: None,
        };
        // Dwells that start off the whole second of uptime, with odd lengths.
        let w = 4.1e-5;
        let sets = [
            ("preliminary", 0u8, readings(&mut rng, 3_010_000, 10, w * 0.6)),
            ("preliminary", 4, readings(&mut rng, 17_730_000, 10, -w * 0.8)),
            ("plus", 2, readings(&mut rng, 31_450_000, 117, 1e-6)),
            ("minus", 10, readings(&mut rng, 157_070_000, 113, -1e-6)),
        ];
        let points: Vec<usize> = sets.iter().map(|s| gyro_points(&s.2).len()).collect();
        assert_eq!(points, vec![11, 11, 118, 114]);
        let input = |thin: bool| SolveInput {
            preliminary: sets[..2].iter().map(|(l, p, s)| dwell(l, *p, s, thin)).collect(),
            dwells: sets[2..].iter().map(|(l, p, s)| dwell(l, *p, s, thin)).collect(),
            lat_rad: 55.7f64.to_radians(),
            pulse_rad: crate::units::arcsec_to_rad(0.82),
            profile: Profile::named("dup4").unwrap(),
            options: solve::SolveOptions::default(),
        };
        let (all, kept) =
            (solve::solve(&input(false)).unwrap(), solve::solve(&input(true)).unwrap());
        assert_eq!(all.heading_rad, kept.heading_rad);
        assert_eq!(all.budget, kept.budget);
        assert_eq!(all.noise_ratio, kept.noise_ratio);
    }
}
