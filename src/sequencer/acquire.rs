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
    batch: &[Reading],
    from: &mut u32,
    out: &mut DwellRecord,
    window: &mut Option<(u64, u64)>,
    w: Window,
    bad: &dyn Fn(String) -> MeasureError,
) -> Result<bool, MeasureError> {
    for &s in batch {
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

/// Device time between two live estimates while a dwell runs, µs.
const LIVE_EVERY_US: u64 = 5_000_000;

impl Sequencer<'_> {
    /// A provisional azimuth from every dwell so far and the samples of the one
    /// running, for a progress display that asks for it; None until the method's
    /// dwells can give one (from the first "−" data on in the classic scheme).
    fn live_estimate(&self, label: &str, rec: &DwellRecord) -> Option<(f64, f64)> {
        let sol = self.solve_so_far(label, rec)?;
        Some((wrap_deg_360(sol.heading_rad.to_degrees()), sol.heading_sigma_rad.to_degrees()))
    }

    /// The solution from every dwell so far and the samples of the one running.
    fn solve_so_far(&self, label: &str, rec: &DwellRecord) -> Option<Solution> {
        if self.live_fine.is_empty() || rec.len() < 2 {
            return None;
        }
        let info = self.info.as_ref()?;
        let partial = rec.dwell(label, self.position, self.live_encoder_deg, info);
        let mut dwells = self.live_fine.clone();
        dwells.push(partial);
        let input = SolveInput {
            preliminary: self.live_pre.clone(),
            dwells,
            lat: self.job.site.lat,
            pulse_rad: info.pulse_rad(),
            profile: self.job.profile.clone(),
            options: self.job.solve.clone(),
        };
        solve::solve(&input).ok()
    }

    /// The first dwell's length under a stop rule: the plan's, scaled by the noise
    /// this dwell shows (pooled with the profile's as the budget pools it), so the
    /// dwells stay balanced and the last one, which the rule ends, need not make up
    /// alone for a noisier unit (a long last dwell adds little: its share of the
    /// noise falls as 1/T² of its length). Stop, or read on to this device time (µs).
    fn balance(
        &mut self,
        rule: &StopRule,
        label: &str,
        rec: &DwellRecord,
        planned_s: f64,
    ) -> Option<u64> {
        let (first_s, now_s) = (rec.first()?.time_s(), rec.last()?.time_s());
        let info = self.info.as_ref()?;
        let d = rec.dwell(label, self.position, self.live_encoder_deg, info);
        let opts = &self.job.solve;
        let (r, dof) =
            solve::dwell_noise_ratio(&d, info.pulse_rad(), &self.job.profile, opts.block_s)?;
        let (scale, conflict) = solve::noise_scale(opts.prior_dof, r, dof);
        let scale2 = scale.powi(2);
        let room = self.balance_room(rule, first_s);
        let done = now_s - first_s;
        let quiet = solve::quiet_unit(opts.prior_dof, r, dof);
        // Where the rule first looks (the plan, or what a time limit leaves).
        let first_look = planned_s.min(room) * STOP_FIRST_CHECK;
        if done + 0.05 < first_look {
            // The quiet look. A unit its data show to be quieter than its profile
            // has its dwells planned anew from the noise it shows (the profile's
            // plan may be several times longer than it needs); any other reads on
            // to where the rule first looks, as before.
            if !quiet {
                // Not (yet) shown quiet: look again at twice the span, up to where
                // the rule first looks.
                let next = (2.0 * done).min(first_look);
                return Some(((first_s + next) * 1e6).round() as u64);
            }
            // (The replan is of the "+" dwell; the first dwell is its share of it.)
            let share = planned_s / self.job.dwell_s;
            let plus_s = self.replan_quiet(rule, scale).unwrap_or(self.job.dwell_s * scale2);
            self.balanced = Some((plus_s, scale));
            let want = (plus_s * share).min(room);
            if done + 0.05 >= want {
                return None;
            }
            return Some(((first_s + want) * 1e6).round() as u64);
        }
        // Where no stop rule ends the last dwell (the symmetric scheme), only noise
        // the profile cannot explain moves the plan: a scale from noise that agrees
        // with it would only add its scatter to the run's length.
        let keeps_plan = !StopRule::applies_to(self.job.scheme) && !conflict && !quiet;
        let (scale, scale2) = if keeps_plan { (1.0, 1.0) } else { (scale, scale2) };
        self.balanced = Some((self.job.dwell_s * scale2, scale));
        let want = (planned_s * scale2).min(room);
        if done + 0.05 >= want {
            return None;
        }
        Some(((first_s + want) * 1e6).round() as u64)
    }

    /// The "+" dwell the target needs with the profile's gyro noise scaled by
    /// `scale` (the noise a quiet unit's data show), s.
    fn replan_quiet(&self, rule: &StopRule, scale: f64) -> Option<f64> {
        let mut p = self.job.profile.clone();
        p.drift_resid_deg_h *= scale;
        let q = self.info.as_ref()?.pulse_rad();
        solve::target::dwell_for_target(
            &p,
            self.job.site.lat,
            self.job.scheme,
            rule.target_deg,
            rule.confidence,
            q,
            &self.job.timing,
        )
        .ok()
        .map(|(d, _)| d)
    }

    /// The longest the first dwell may be, starting at `first_s`, with the
    /// scheme's reversals and the dwells after it in proportion within the rule's
    /// limit (at least 2 s): half of what the limit leaves after one reversal for
    /// the classic scheme, a quarter of it after two for the symmetric one.
    pub(super) fn balance_room(&self, rule: &StopRule, first_s: f64) -> f64 {
        let reversal = solve::target::expected_turn_s(8, &self.job.timing);
        let started = self.started_s.unwrap_or(first_s);
        let (share, reversals) = match self.job.scheme {
            crate::scheme::Scheme::Symmetric => (0.25, 2.0),
            _ => (0.5, 1.0),
        };
        (share * (rule.max_time_s - (first_s - started) - reversals * reversal)).max(2.0)
    }

    /// The stop rule's verdict at the end of a window: stop, or read on to this
    /// device time (µs). Solves with what has been read; predicts the length the
    /// target needs from the terms that fall as 1/√T (white noise and counter) and
    /// those that do not.
    fn stop_or_extend(&mut self, rule: &StopRule, label: &str, rec: &DwellRecord) -> Option<u64> {
        let (first_s, now_s) = (rec.first()?.time_s(), rec.last()?.time_s());
        let elapsed = now_s - self.started_s.unwrap_or(now_s);
        let Some(sol) = self.solve_so_far(label, rec) else {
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
                "the target {:.2}′ was not reached within {} of device time: the measured {} is {:.2}′; allow more time, accept a wider target, or check the unit's noise against its profile (a characterisation)",
                rule.target_deg * 60.0,
                crate::units::format_duration(rule.max_time_s),
                rule.confidence.name(),
                bound * 60.0,
            );
            tracing::warn!("{msg}");
            self.warnings.push(msg);
            self.target_missed = true;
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
        // Only this dwell grows. In "+ −" the noise's variance is Σ 1/Tᵢ over the fine
        // dwells (each dwell's mean rate is read with N²/Tᵢ): scaling the whole as
        // 1/ΣT would overshoot, by more the earlier the check.
        let inv_done: f64 = self.live_fine.iter().map(|d| 1.0 / d.duration_s()).sum();
        let t_now = now_s - first_s;
        let want = sigma_t * sigma_t - fixed;
        let more_s = if want > 0.0 && t_now > 0.0 {
            // falling·(inv_done + 1/T)/(inv_done + 1/t_now) = want, for T.
            let inv_t = want / falling * (inv_done + 1.0 / t_now) - inv_done;
            if inv_t > 0.0 {
                // Half-way at a time, then a second at a time: the noise estimate
                // moves with every new block, and a run that overshoots the target
                // has spent time the bound did not need.
                let need = 1.0 / inv_t - t_now;
                if need > 4.0 {
                    0.5 * need
                } else {
                    need.max(0.0) + 0.5
                }
            } else {
                f64::INFINITY
            }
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
        end: DwellEnd<'_>,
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
            self.dev.mark(&format!("{label} position {position} dwell {dwell_s:.1} s"));
            let span = tracing::info_span!("dwell", phase = label, position, dwell_s);
            let _s = span.enter();
            progress.phase(
                if kind == DwellKind::Preliminary { Phase::Preliminary } else { Phase::Dwell },
                label,
                position,
                dwell_s,
            );
            self.live_encoder_deg = encoder_deg;
            let (rec, early) = self.samples(label, dwell_s, end, progress)?;
            let info = self.info().clone();
            // A counter at its limit or jumping is a fault of the unit, not motion.
            check_counter(label, &rec, &info, &self.job.profile)?;
            // The whole dwell judged once at its end.
            match early.or_else(|| rec.blocks().judge(&info, 0)) {
                None => {}
                Some(Motion { time_s, what }) => {
                    if repeats < self.job.retry_on_motion {
                        repeats += 1;
                        let msg = format!(
                            "motion in `{label}` at device time {time_s:.1} s ({what}); dwell repeated ({repeats} of {})",
                            self.job.retry_on_motion
                        );
                        tracing::warn!("{msg}");
                        self.warnings.push(msg);
                        continue;
                    }
                    return Err(MeasureError::Motion { phase: label.into(), time_s, what });
                }
            }
            check_rate(label, &rec, &info)?;
            if let Some(t) = rec.trace(label, position).filter(|_| progress.wants_traces()) {
                progress.dwell_trace(&t);
            }
            let t0 = rec.first().map_or(0.0, |s| s.time_s());
            let dwell = rec.dwell(label, position, encoder_deg, &info);
            let (aa, ab) = (dwell.accel_a_g, dwell.accel_b_g);
            let phase = PhaseOut {
                name: label.into(),
                position,
                encoder_deg: wrap_deg_360(encoder_deg),
                start_s: t0,
                duration_s: dwell.duration_s(),
                samples: rec.len(),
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
        end: DwellEnd<'_>,
        progress: &mut dyn Progress,
    ) -> Result<(DwellRecord, Option<Motion>), MeasureError> {
        let stop = end.rule();
        // With nothing (more) to read, the line rests for 8 sample periods.
        let rest = Duration::from_secs_f64(self.info().sample_period_s * 8.0);
        let ring = self.info().ring_capacity;
        self.run_id = self.run_id.wrapping_add(1).max(1);
        let run = self.run_id;
        let first = self.dev.start_run(run).map_err(|e| self.explain(e))?;
        self.active_run = Some(run);
        // The dwell's trace only for a display or plot that draws it.
        let mut out = DwellRecord::new(self.info(), progress.wants_traces());
        let mut from = first;
        let mut polls_empty = 0u32;
        let mut lost = 0u64;
        // (start, end) of the dwell, µs of device uptime.
        let mut window: Option<(u64, u64)> = None;
        let bad = |what: String| MeasureError::Samples { phase: label.into(), what };
        // With a stop rule the window first ends where the rule first looks; the
        // first fine dwell's balance looks once before that, at the quiet look, to
        // see whether the unit is quieter than its profile.
        let first_s = match end {
            DwellEnd::Balance(..) => (dwell_s * STOP_FIRST_CHECK).min(quiet_look_s(dwell_s)),
            _ if stop.is_some() => dwell_s * STOP_FIRST_CHECK,
            _ => dwell_s,
        };
        let dwell_us = (first_s * 1e6).round() as u64;
        let whole_second = self.job.timing.whole_second_start;
        let mut watch = Watch {
            next_check_us: 0,
            next_live_us: 0,
            live: progress.wants_live() && label != "preliminary",
        };
        let mut motion = None;
        let mut batch = crate::device::Readings::default();
        'read: loop {
            self.poll_interrupt()?;
            let got = self.dev.read_samples(from, &mut batch).map_err(|e| self.explain(e))?;
            match got {
                crate::device::Read::Overwritten { oldest } => {
                    // The host fell a whole ring behind. Jump well inside what the
                    // unit holds, or the next request would find it overwritten again.
                    let to = oldest.wrapping_add(ring / 4);
                    lost += to.wrapping_sub(from) as u64;
                    from = to;
                }
                crate::device::Read::Filled if batch.is_empty() => {
                    polls_empty += 1;
                    if polls_empty.is_multiple_of(50) {
                        // Nothing for 4 s of device time: is the unit still this boot?
                        self.check_boot()?;
                    }
                    self.dev.idle(rest);
                }
                crate::device::Read::Filled => {
                    polls_empty = 0;
                    let short = batch.len() < self.dev.batch_max();
                    let max_end_us = stop.map(|r| {
                        let s = self.started_s.unwrap_or(0.0) + r.max_time_s;
                        (s * 1e6).round() as u64
                    });
                    let w =
                        Window { lock_at_s: self.lock_at_s, dwell_us, whole_second, max_end_us };
                    // The window ended: its rule ends the dwell here or reads on.
                    if take_batch(&batch, &mut from, &mut out, &mut window, w, &bad)?
                        && !self.extend(end, label, &out, dwell_s, &mut window, progress)
                    {
                        break 'read;
                    }
                    if let Some(m) = self.watch(label, &out, &mut watch, progress) {
                        motion = Some(m);
                        break 'read;
                    }
                    if short {
                        self.dev.idle(rest);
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
        self.note_lost(label, lost);
        if out.len() < 2 {
            return Err(bad("fewer than two samples".into()));
        }
        Ok((out, motion))
    }

    /// Samples the unit overwrote before they were read: a warning.
    fn note_lost(&mut self, label: &str, lost: u64) {
        if lost > 0 {
            let msg = format!(
                "`{label}`: {lost} samples were overwritten in the unit before they were read (the host or the line too slow to carry them all); the cumulative counter keeps their angle, only time resolution is lost"
            );
            tracing::warn!("{msg}");
            self.warnings.push(msg);
        }
    }

    /// A dwell's window has ended (at its plan, or where its rule last looked): its
    /// rule says whether it ends here (`false`) or reads on, to a later end.
    fn extend(
        &mut self,
        end: DwellEnd<'_>,
        label: &str,
        out: &DwellRecord,
        dwell_s: f64,
        window: &mut Option<(u64, u64)>,
        progress: &mut dyn Progress,
    ) -> bool {
        let verdict = match end {
            DwellEnd::Plan => None,
            DwellEnd::Balance(r, plan_s) => self.balance(r, label, out, plan_s),
            DwellEnd::Target(r) => self.stop_or_extend(r, label, out),
        };
        match verdict {
            Some(to_us) => {
                if let Some(w) = window.as_mut() {
                    // Past the plan, the measurement grows.
                    let planned = w.0 + (dwell_s * 1e6).round() as u64;
                    let more = to_us.saturating_sub(w.1.max(planned));
                    if more > 0 {
                        self.total_left_s += more as f64 * 1e-6;
                        progress.extended(more as f64 * 1e-6);
                    }
                    w.1 = to_us;
                }
            }
            None => return false,
        }
        true
    }

    /// While a dwell runs: its progress, a live estimate where one is drawn, and
    /// the motion check every second of device time.
    fn watch(
        &mut self,
        label: &str,
        out: &DwellRecord,
        w: &mut Watch,
        progress: &mut dyn Progress,
    ) -> Option<Motion> {
        if let (Some(first), Some(last)) = (out.first(), out.last()) {
            let done = (last.time_us - first.time_us) as f64 * 1e-6;
            progress.dwell(done, self.total_left_s - done);
            if w.live && done >= EARLY_MOTION_MIN_S && last.time_us >= w.next_live_us {
                w.next_live_us = last.time_us + LIVE_EVERY_US;
                if let Some((az, sigma)) = self.live_estimate(label, out) {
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
            if done >= EARLY_MOTION_MIN_S && last.time_us >= w.next_check_us {
                w.next_check_us = last.time_us + 1_000_000;
                // The last EARLY_MOTION_WINDOW_S only: a check each second
                // over the whole of a day-long dwell would cost its square.
                // The whole dwell is judged once at its end.
                let from_us = last.time_us.saturating_sub(EARLY_MOTION_WINDOW_US);
                if let Some(m) = out.blocks().judge(self.info(), from_us) {
                    return Some(m);
                }
            }
        }
        None
    }
}

/// When a running dwell is next looked at, µs of device uptime.
struct Watch {
    next_check_us: u64,
    next_live_us: u64,
    /// A live estimate is drawn.
    live: bool,
}
