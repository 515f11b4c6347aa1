//! The measurement method, as straight-line code over its phases:
//! identify → preliminary → turn → "+" → turn → "−" (→ …) → solve → return.
//! A [`Sequencer`] runs one [`Job`] (checked and planned by `Job::new`); its
//! fields are what the phases so far have found (the unit, its run, the position,
//! the warnings, the stop rule's state).
//!
//! Owns the order of operations, dwell acquisition on the *device* clock (sample
//! indices and timestamps; the host's wall clock is only for link timeouts), motion
//! checks and recovery decisions. It must not compute azimuths (that is `solve`) or
//! touch bytes (that is `link`). Each phase runs in a tracing span named as in the
//! method.

mod acquire;
mod progress;
mod record;
mod unit_checks;

pub use progress::{DwellTrace, NoProgress, Phase, Progress};
use record::DwellRecord;
use unit_checks::*;
pub use unit_checks::{MAX_CREDIBLE_BIAS_DEG_H, STUCK_NOISE_PULSES};

use std::time::{Duration, Instant};

use crate::device::{Device, DeviceError, DeviceInfo, Reading};
use crate::job::Job;
use crate::link::LinkError;
use crate::profile::Profile;
use crate::quality::Motion;
use crate::report::{DeviceOut, Measurement, PhaseOut, RunFacts};
use crate::scheme::{position_deg, DwellKind, Scheme, STEP_DEG};
use crate::solve::checks::Check;
use crate::solve::target::Confidence;
use crate::solve::{self, Dwell, Solution, SolveError, SolveInput};
use crate::units::{rad_s_to_deg_h, wrap_deg_360, wrap_rad_pi};

pub use crate::scheme::SETTLE_S;

/// Device time a dwell must span before motion is looked for while it runs, s.
pub const EARLY_MOTION_MIN_S: f64 = 10.0;
/// The span of samples the early motion check looks at, µs of device time: the
/// longest default dwell (230 s) whole, and the last 300 s of a longer one.
pub const EARLY_MOTION_WINDOW_US: u64 = 300_000_000;

/// When the last fine dwell ends: as soon as the measurement's own a posteriori
/// bound (every dwell so far and the samples of this one, solved as at the end)
/// reaches the target, or when the time runs out. The bound is a function of the
/// design and of the noise level the data show, not of the azimuth they give, so
/// stopping on it leaves the error bar's coverage as it is (shown by Monte Carlo,
/// `docs/performance.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct StopRule {
    /// The target, degrees, at `confidence`.
    pub target_deg: f64,
    /// Which figure the target bounds.
    pub confidence: Confidence,
    /// Longest device time of the measurement, s from its first dwell's start: the
    /// last dwell ends there, target reached or not (and the result says so).
    pub max_time_s: f64,
}

/// The stop rule's time limit when none is given, as a multiple of the plan's
/// expected device time.
pub const DEFAULT_MAX_TIME_FACTOR: f64 = 2.0;

impl StopRule {
    /// A rule for `target_deg` at `confidence`, within `max_time_s` of device time or,
    /// if none is given, [`DEFAULT_MAX_TIME_FACTOR`] × the plan's `planned_s`.
    pub fn new(
        target_deg: f64,
        confidence: Confidence,
        max_time_s: Option<f64>,
        planned_s: f64,
    ) -> StopRule {
        let max_time_s = max_time_s.unwrap_or(DEFAULT_MAX_TIME_FACTOR * planned_s);
        StopRule { target_deg, confidence, max_time_s }
    }

    /// Whether the rule ends this scheme's last dwell. Only the classic scheme's:
    /// lengthening the last dwell of a symmetric or palindromic scheme breaks the
    /// symmetry that cancels a drift trend, so its bound falls slowly or not at all
    /// (a Monte Carlo of symmetric runs ran to the time limit in over 10 % of runs).
    /// Those schemes run the plan chosen for the target, or (the symmetric one) the
    /// plan its first dwell chose ([`StopRule::balances`]).
    pub fn applies_to(scheme: Scheme) -> bool {
        scheme == Scheme::Classic
    }

    /// Whether the rule sets the length of this scheme's first fine dwell from the
    /// noise it shows (the quiet look and the balance), the dwells after it planned
    /// in proportion: the classic scheme's, and the symmetric one's, whose "− +"
    /// then keep its 1:2:1 and so its cancelled trend.
    pub fn balances(scheme: Scheme) -> bool {
        matches!(scheme, Scheme::Classic | Scheme::Symmetric)
    }
}

/// The symmetric scheme's "−" and second "+" dwells, s, by white noise alone, after
/// a first "+" dwell of `first_s` that ran past half the "+" dwell `plus_s` the
/// target needs (its balance learnt the unit was quiet only late): the second "+"
/// makes the two "+" dwells `plus_s` together (but at least a quarter of the first,
/// for the heading check), and the "−" is the shortest whose white noise then meets
/// the target's, 1/(first + second) + 1/minus = 2/plus_s. `None` when the first
/// dwell kept to its half: the later dwells follow it at 2× and 1×, as planned.
/// [`Sequencer::fitted_rest`] starts here and adds what the trend, no longer
/// cancelled, costs.
fn symmetric_rest(first_s: f64, plus_s: Option<f64>) -> Option<(f64, f64)> {
    let plus_s = plus_s?;
    if first_s <= 0.5 * plus_s + 1.0 {
        return None;
    }
    let second_s = (plus_s - first_s).max(0.25 * first_s);
    let minus_s = 1.0 / (2.0 / plus_s - 1.0 / (first_s + second_s));
    Some((minus_s.max(second_s), second_s))
}

/// How a dwell ends.
#[derive(Debug, Clone, Copy)]
pub(super) enum DwellEnd<'a> {
    /// At its planned length.
    Plan,
    /// The first fine dwell under a stop rule: the plan's length (s) scaled by the
    /// noise it shows, within what the rule's limit leaves.
    Balance(&'a StopRule, f64),
    /// The last: when the measurement's own bound meets the rule's target.
    Target(&'a StopRule),
}

impl<'a> DwellEnd<'a> {
    fn rule(self) -> Option<&'a StopRule> {
        match self {
            DwellEnd::Plan => None,
            DwellEnd::Balance(r, _) | DwellEnd::Target(r) => Some(r),
        }
    }
}

/// Where the stop rule first looks, as a share of the last dwell's planned length:
/// the a posteriori bound may reach the target before the a priori plan does.
const STOP_FIRST_CHECK: f64 = 0.8;

/// When the first fine dwell's balance first looks at the noise, s: early enough
/// that a unit quieter than its profile is not held to the profile's plan, late
/// enough that its blocks give some 30 degrees of freedom.
fn quiet_look_s(planned_s: f64) -> f64 {
    (0.1 * planned_s).max(QUIET_LOOK_MIN_S)
}

/// The quiet look's least dwell, s.
const QUIET_LOOK_MIN_S: f64 = 40.0;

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
    #[error("the housing moved during `{phase}` at device time {time_s:.1} s ({what}); set it steady and measure again")]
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
    /// Ctrl-C, SIGTERM or SIGHUP: the unit's run was stopped and the platform
    /// returned (as far as the unit answered).
    #[error("interrupted{}", if .left.is_empty() { String::new() } else { format!(": {}", .left.join("; ")) })]
    Interrupted {
        /// What was done to leave the unit idle, a step each ("run 3 stopped",
        /// "platform returned to position 0").
        left: Vec<String>,
    },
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

    /// True if the unit was still answering when this happened, so it can be left
    /// idle at position 0: not after the link failed, a fault, a platform that did
    /// not lock, or a bad configuration (nothing was started); nor after a restart,
    /// which leaves the unit idle at position 0 by itself (`docs/protocol.md` §6).
    pub fn unit_answers(&self) -> bool {
        match self {
            MeasureError::Device(d) => {
                matches!(d, DeviceError::Nak { .. } | DeviceError::Unexpected { .. })
            }
            MeasureError::Solve(_)
            | MeasureError::Motion { .. }
            | MeasureError::Samples { .. }
            | MeasureError::Rejected(_) => true,
            MeasureError::Interrupted { .. } => false,
        }
    }

    /// True if the housing moved: during a dwell, or between dwells as the motion
    /// checks saw it. A measurement may be repeated for it (`MeasureJob`'s
    /// `retry_on_motion`).
    pub fn is_motion(&self) -> bool {
        match self {
            MeasureError::Motion { .. } => true,
            MeasureError::Rejected(cs) => !cs.is_empty() && cs.iter().all(Check::is_motion),
            _ => false,
        }
    }

    /// What would let it go on, where known: a repeat after motion, or what the
    /// solver names.
    pub fn remedy(&self) -> Option<crate::error::Remedy> {
        match self {
            e if e.is_motion() => Some(crate::error::Remedy::RetryOnMotion),
            MeasureError::Solve(s) => s.remedy(),
            _ => None,
        }
    }

    /// True if a replayed capture did not match.
    pub fn is_replay_mismatch(&self) -> bool {
        matches!(self, MeasureError::Device(DeviceError::Link(LinkError::Replay(_))))
    }

    /// Its class: a stop, a capture that does not match, a failed self-check, a
    /// bad configuration, or the unit's or the link's failure.
    pub fn class(&self) -> crate::error::Class {
        use crate::error::Class;
        match self {
            MeasureError::Interrupted { .. } => Class::Interrupted,
            e if e.is_replay_mismatch() => Class::Capture,
            e if e.is_quality() => Class::SelfCheck,
            _ => Class::Unit,
        }
    }
}

/// The preliminary dwells and the fine ones, as acquired.
type Dwells = (Vec<Acquired>, Vec<Acquired>);

/// Every dwell of a measurement that passed its checks, and its solution.
struct Checked {
    pre: Vec<Acquired>,
    fine: Vec<Acquired>,
    input: SolveInput,
    sol: Solution,
}

struct Acquired {
    dwell: Dwell,
    phase: PhaseOut,
}

/// Runs the method on one device.
pub struct Sequencer<'a> {
    dev: &'a mut Device,
    job: Job,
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
    /// The dwells done so far in this pass (for the live estimate).
    live_pre: Vec<Dwell>,
    live_fine: Vec<Dwell>,
    /// Encoder angle of the dwell running, degrees.
    live_encoder_deg: f64,
    /// Device time of the first dwell's start, s.
    started_s: Option<f64>,
    /// The stop rule said its target was not reached.
    target_missed: bool,
    /// The "+" dwell the first fine dwell's balance found the target to need, s
    /// (the plan's, scaled by the noise the dwell showed or made anew for a quiet
    /// unit), and the scale of the profile's gyro noise it used: what the symmetric
    /// scheme's later dwells are fitted to.
    balanced: Option<(f64, f64)>,
}

impl<'a> Sequencer<'a> {
    /// A sequencer for `dev`.
    pub fn new(dev: &'a mut Device, job: Job) -> Sequencer<'a> {
        Sequencer {
            dev,
            job,
            info: None,
            boot_id: 0,
            run_id: 0,
            position: 0,
            warnings: vec![],
            total_left_s: 0.0,
            lock_at_s: None,
            active_run: None,
            lat_estimate: None,
            live_pre: vec![],
            live_fine: vec![],
            live_encoder_deg: 0.0,
            started_s: None,
            target_missed: false,
            balanced: None,
        }
    }

    /// The dwells' planned device time, s.
    fn planned_s(&self) -> f64 {
        2.0 * self.job.timing.preliminary_s + 2.0 * self.job.dwell_s
    }

    /// Stop here if a stop was requested (a signal, or a replayed interruption).
    fn poll_interrupt(&mut self) -> Result<(), MeasureError> {
        if crate::interrupt::requested() || self.dev.interrupt_due() {
            self.dev.mark("interrupted");
            return Err(MeasureError::Interrupted { left: vec![] });
        }
        Ok(())
    }

    /// After an interruption or a failure: stop the unit's run and return the
    /// platform to position 0, each bounded by the link's own timeouts and retries
    /// (no turn once the unit did not answer the stop).
    fn leave_idle(&mut self) -> Vec<String> {
        let mut done = vec![];
        let mut answers = true;
        if let Some(run) = self.active_run.take() {
            match self.dev.stop_run(run) {
                Ok(_) => done.push(format!("run {run} stopped")),
                Err(e) => {
                    answers = !matches!(e, DeviceError::Link(_));
                    done.push(format!("run {run} could not be stopped: {e}"));
                }
            }
        }
        if answers && self.job.return_home && self.position != 0 && self.info.is_some() {
            match self.dev.rotate_and_wait(0) {
                Ok(_) => done.push("platform returned to position 0".into()),
                Err(e) => done.push(format!("platform not returned: {e}")),
            }
        }
        done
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
            // What the unit's own test finds says more than the latched bits
            // (docs/protocol.md §5: SELF_TEST is allowed in Fault).
            let test = match self.dev.self_test() {
                Ok(f) if f.is_empty() => "; its self-test passes now".to_string(),
                Ok(f) => format!("; its self-test fails: {}", f.join(", ")),
                Err(e) => format!("; its self-test could not run: {e}"),
            };
            return Err(DeviceError::Faulted(format!(
                "{} (state {}){test}; clear them with `gyrocompass reset` after checking the unit",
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
        tracing::debug!(
            position,
            encoder_deg = st.encoder_deg,
            lock_at_s = lock_at,
            off_deg = off,
            "platform locked"
        );
        if off.abs() > 0.5 {
            return Err(DeviceError::Faulted(format!(
                "encoder reads {:.3}° at position {position} (nominal {nominal}°)",
                st.encoder_deg
            ))
            .into());
        }
        Ok(nominal + off)
    }

    /// The preliminary dwells, the choice of "+", and the fine dwells of the scheme.
    fn dwells(&mut self, progress: &mut dyn Progress) -> Result<Dwells, MeasureError> {
        // Preliminary: positions 0 and 4 give both horizontal components, so the
        // turn to east-west and the sign of the fine solution are unambiguous.
        let mut pre = vec![];
        self.live_pre.clear();
        self.live_fine.clear();
        self.balanced = None;
        let timing = self.job.timing.clone();
        for p in timing.preliminary_positions {
            let a = self.acquire(
                DwellKind::Preliminary,
                p,
                timing.preliminary_s,
                DwellEnd::Plan,
                progress,
            )?;
            if pre.is_empty() {
                self.started_s = Some(a.phase.start_s);
            }
            pre.push(a);
        }
        self.live_pre = pre.iter().map(|a: &Acquired| a.dwell.clone()).collect();
        let pre_dwells: Vec<Dwell> = pre.iter().map(|a| a.dwell.clone()).collect();
        let rough = solve::preliminary_heading(&pre_dwells, self.job.site.lat, &self.job.profile)?;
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
        let mut order = timing.order(self.job.scheme, plus, self.job.dwell_s);
        // The stop rule ends the last dwell of the scheme, not the check after it,
        // and leaves the check its time within the limit.
        let last = order.iter().rposition(|d| d.kind != DwellKind::Check).expect("a fine dwell");
        let check_cost = order.iter().filter(|d| d.kind == DwellKind::Check).fold(0.0, |t, d| {
            t + d.dwell_s
                + crate::solve::target::expected_turn_s(
                    crate::scheme::steps_between(order[last].position, d.position),
                    &timing,
                )
        });
        let rule =
            self.job.stop.clone().filter(|_| StopRule::balances(self.job.scheme)).map(|mut r| {
                r.max_time_s = (r.max_time_s - check_cost).max(r.max_time_s / 2.0);
                r
            });
        let ends_last = StopRule::applies_to(self.job.scheme);
        for k in 0..order.len() {
            let mut d = order[k].clone();
            let plan_s = d.dwell_s;
            if let (Some(r), 0) = (&rule, k) {
                // Under a limit shorter than the plan the first dwell is shortened
                // from the start, so the two share what the limit leaves.
                let from = self.job.timing.preliminary_positions[1];
                let turn = crate::solve::target::expected_turn_s(
                    crate::scheme::steps_between(from, d.position),
                    &self.job.timing,
                );
                let start =
                    self.live_pre.last().map_or(0.0, |p| p.gyro.last().map_or(0.0, |g| g.0));
                d.dwell_s = d.dwell_s.min(self.balance_room(r, start + turn));
            }
            let end = match &rule {
                Some(r) if k == last && ends_last => DwellEnd::Target(r),
                Some(r) if k == 0 => DwellEnd::Balance(r, plan_s),
                _ => DwellEnd::Plan,
            };
            let a = self.acquire(d.kind, d.position, d.dwell_s, end, progress)?;
            if let DwellEnd::Balance(..) = end {
                // The dwells after it are planned in proportion to how long it
                // turned out (the classic "−" as long, the symmetric "−" twice and
                // its second "+" as long; the check its share of the "+" dwell).
                let len = a.dwell.duration_s();
                let plus_s = len * self.job.dwell_s / plan_s;
                for later in &mut order[k + 1..] {
                    later.dwell_s = match later.kind {
                        DwellKind::Check => self.job.timing.check.seconds(plus_s),
                        _ => later.dwell_s * len / plan_s,
                    };
                }
                if self.job.scheme == crate::scheme::Scheme::Symmetric {
                    let end_s = a.dwell.gyro.last().map_or(0.0, |g| g.0);
                    if let Some((minus, plus2)) = self.fitted_rest(len, end_s, rule.as_ref()) {
                        order[k + 1].dwell_s = minus;
                        order[k + 2].dwell_s = plus2;
                    }
                }
            }
            if d.kind != DwellKind::Check && (progress.wants_live() || self.job.stop.is_some()) {
                self.live_fine.push(a.dwell.clone());
            }
            fine.push(a);
        }
        Ok((pre, fine))
    }

    /// The symmetric scheme's "−" and second "+", s, after a first dwell of
    /// `first_s` ending at device time `end_s` that ran long ([`symmetric_rest`]):
    /// for second "+" dwells from the white-noise one up to the first's length, the
    /// shortest "−" whose layout meets the target on the whole a priori budget (the
    /// trend it no longer cancels included, the profile's noise scaled as the balance
    /// found it) within the rule's time limit, and the pair with the least time.
    /// `None`: the later dwells follow the first in proportion.
    fn fitted_rest(&self, first_s: f64, end_s: f64, rule: Option<&StopRule>) -> Option<(f64, f64)> {
        let rule = rule?;
        let (plus_s, scale) = self.balanced?;
        let (minus_s, plus2_s) = symmetric_rest(first_s, Some(plus_s))?;
        let mut profile = self.job.profile.clone();
        profile.drift_resid_deg_h *= scale;
        let pulse = self.info().pulse_rad();
        let timing = self.job.timing.without_check();
        let layout = |m_s: f64, c_s: f64| {
            use crate::scheme::{DwellKind::*, PlannedDwell};
            let d = |kind, position, dwell_s| PlannedDwell { kind, position, dwell_s };
            [d(Plus, 4, first_s), d(Minus, 12, m_s), d(Plus2, 4, c_s)]
        };
        let meets = |m_s: f64, c_s: f64| {
            solve::a_priori_budget_of(
                &profile,
                self.job.site.lat,
                &layout(m_s, c_s),
                pulse,
                &self.job.solve,
                &timing,
            )
            .is_ok_and(|b| rule.confidence.of(&b) <= rule.target_deg)
        };
        // What the limit leaves the "−" and the second "+": after this dwell, two
        // reversals.
        let reversal_s = crate::solve::target::expected_turn_s(8, &self.job.timing);
        let left_s = rule.max_time_s - (end_s - self.started_s.unwrap_or(end_s)) - 2.0 * reversal_s;
        // The second "+" from the white noise's least up to as long as the first
        // (which cancels the trend again), each with the shortest "−" that meets the
        // target; the pair with the least time wins.
        let mut best: Option<(f64, f64)> = None;
        for k in 0..=4 {
            let c_s = plus2_s + (first_s - plus2_s).max(0.0) * k as f64 / 4.0;
            // The longest "−" the limit leaves with this second "+".
            let most_s = left_s - c_s;
            if most_s < 1.0 || !meets(most_s, c_s) {
                continue;
            }
            let (mut lo_s, mut hi_s) = (minus_s.min(most_s), most_s);
            if meets(lo_s, c_s) {
                hi_s = lo_s;
                lo_s = 1.0;
            }
            while hi_s - lo_s > 0.5 {
                let mid_s = 0.5 * (lo_s + hi_s);
                if meets(mid_s, c_s) {
                    hi_s = mid_s;
                } else {
                    lo_s = mid_s;
                }
            }
            let m_s = hi_s.ceil().min(most_s.floor().max(1.0));
            if best.is_none_or(|(bm_s, bc_s)| m_s + c_s < bm_s + bc_s) {
                best = Some((m_s, c_s));
            }
        }
        // Out of reach within the limit: the white-noise fit, cut to the limit, and
        // the result says where its bound came to.
        Some(best.unwrap_or_else(|| {
            let c_s = plus2_s.min((left_s - 1.0).max(1.0));
            (minus_s.min((left_s - c_s).max(1.0)), c_s)
        }))
    }

    /// Every dwell, solved and checked. The whole set of dwells is measured again
    /// (preliminaries included) when the accelerometers say the tilt changed between
    /// dwells and retries are allowed.
    fn measure_checked(&mut self, progress: &mut dyn Progress) -> Result<Checked, MeasureError> {
        let mut attempt = 0;
        loop {
            let (pre, fine) = self.dwells(progress)?;
            self.check_boot()?;
            progress.phase(Phase::Solve, "solve", self.position, 0.0);
            self.dev.mark("solve");
            let is_check = |a: &&Acquired| a.dwell.label == DwellKind::Check.to_string();
            let mut input = SolveInput {
                preliminary: pre.iter().map(|a| a.dwell.clone()).collect(),
                dwells: fine.iter().filter(|a| !is_check(a)).map(|a| a.dwell.clone()).collect(),
                lat: self.job.site.lat,
                pulse_rad: self.info().pulse_rad(),
                profile: self.job.profile.clone(),
                options: self.job.solve.clone(),
            };
            let sol = {
                let _s = tracing::info_span!("solve").entered();
                if self.job.site.lat_auto {
                    let (lat, sigma) =
                        solve::latitude_from_gyro(&input, self.job.site.lat.north())?;
                    input.lat = crate::site::Latitude::from_rad(lat).map_err(SolveError::from)?;
                    input.profile.lat_sigma_arcsec = sigma.to_degrees() * 3600.0;
                    self.lat_estimate = Some((lat.to_degrees(), sigma.to_degrees()));
                }
                let mut sol = solve::solve(&input)?;
                // Every pair of dwells at one position, the check dwell's included:
                // the heading must not have changed between them.
                let all: Vec<&Dwell> = fine.iter().map(|a| &a.dwell).collect();
                if let Some(c) = solve::checks::heading_change(
                    &all,
                    &input.profile,
                    input.pulse_rad,
                    sol.noise_ratio.map_or(1.0, |r| r.0),
                    input.lat.rad(),
                ) {
                    sol.checks.push(c);
                }
                sol
            };
            let failed: Vec<Check> = sol
                .checks
                .iter()
                // The latitude came from this same rate: its check says nothing.
                .filter(|c| !(c.passed || self.job.site.lat_auto && c.name == "latitude"))
                .cloned()
                .collect();
            if failed.is_empty() {
                return Ok(Checked { pre, fine, input, sol });
            }
            // The housing moved (its tilt, or its heading between dwells at one
            // position): measured again where retries are allowed.
            let tilt_only = failed.iter().all(Check::is_motion);
            if tilt_only && attempt < self.job.retry_on_motion {
                attempt += 1;
                let msg = format!(
                    "{}; every dwell measured again ({attempt} of {})",
                    failed[0].detail, self.job.retry_on_motion
                );
                tracing::warn!("{msg}");
                self.warnings.push(msg);
                self.total_left_s = self.planned_s();
                continue;
            }
            return Err(MeasureError::Rejected(failed));
        }
    }

    /// Run the whole method. Interrupted, or failed while the unit still answers (a
    /// self-check, motion, a bad sample stream, a refusal), it leaves the
    /// unit idle at position 0, as a measurement that succeeds does.
    pub fn run(
        &mut self,
        port: &str,
        progress: &mut dyn Progress,
    ) -> Result<Measurement, MeasureError> {
        match self.run_inner(port, progress) {
            Err(MeasureError::Interrupted { .. }) => {
                Err(MeasureError::Interrupted { left: self.leave_idle() })
            }
            Err(e) if e.unit_answers() => {
                let _s = tracing::info_span!("return").entered();
                self.dev.mark("return");
                let done = self.leave_idle();
                if !done.is_empty() {
                    tracing::info!("after the failure: {}", done.join("; "));
                }
                Err(e)
            }
            r => r,
        }
    }

    fn run_inner(
        &mut self,
        port: &str,
        progress: &mut dyn Progress,
    ) -> Result<Measurement, MeasureError> {
        let wall = Instant::now();
        let started_utc = crate::units::utc_now();
        // The job was checked when it was built (`Job::new`): nothing here is
        // asked of the unit that could have been refused before it.
        progress.phase(Phase::Identify, "identify", 0, 0.0);
        self.dev.mark("identify");
        self.identify()?;
        let stats0 = self.dev.link_stats();
        self.total_left_s = self.planned_s();

        let Checked { pre, fine, input, sol } = self.measure_checked(progress)?;
        let a_priori = solve::a_priori_budget_timed(
            &input.profile,
            input.lat,
            self.job.scheme,
            self.job.dwell_s,
            input.pulse_rad,
            &self.job.solve,
            &self.job.timing,
        )?;
        progress.estimate(
            wrap_deg_360(sol.heading_rad.to_degrees()),
            sol.heading_sigma_rad.to_degrees(),
        );
        if let Some(r) = self.job.stop.as_ref().filter(|_| !self.target_missed) {
            // A scheme the rule does not end (or a stop without a partial solution):
            // the plan ran, and its bound may still miss the target.
            let got = r.confidence.of(&sol.budget);
            if got > r.target_deg {
                // A scheme that runs its plan reads its bound from the noise the
                // run showed, which falls either side of the profile's, and from
                // its positions, which the plan took exactly east–west: about half
                // its runs end a little over the target they were planned for.
                let why = match sol.noise_ratio {
                    Some((ratio, dof)) if !StopRule::applies_to(self.job.scheme) => format!(
                        "the {} scheme runs the dwells planned for the target, with \"+\" exactly east–west and the profile's noise; this run's bound takes where its positions fell, up to 11.25° off east–west, and the noise it showed, {ratio:.2} × the profile's on {dof:.0} degrees of freedom; the classic scheme dwells on until its bound reaches the target",
                        self.job.scheme.name()
                    ),
                    _ => "the a priori plan was optimistic for this unit; measure again or longer"
                        .to_string(),
                };
                self.warnings.push(format!(
                    "the target {:.2}′ was not reached: the measured {} is {:.2}′ ({why})",
                    r.target_deg * 60.0,
                    r.confidence.name(),
                    got * 60.0
                ));
            }
        }

        if self.job.return_home && self.position != 0 {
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
        let magnetic = self.job.site_field().map(|f| {
            crate::field::MagneticOut::new(
                self.job.field().kind,
                f,
                self.job.profile.mag_field_oe,
                sol.heading_rad.to_degrees(),
                sol.budget.sigma_deg,
            )
        });
        if let Some(z) = magnetic.as_ref().and_then(|m| m.zone.as_deref()) {
            warnings.push(format!(
                "the site is in the World Magnetic Model's {z} zone near a magnetic pole: its declination, and the magnetic azimuth, are unreliable there"
            ));
        }
        Ok(Measurement::from_run(RunFacts {
            magnetic,
            solution: &sol,
            latitude_deg: self.lat_estimate.map_or(self.job.site.lat.deg(), |l| l.0),
            latitude_sigma_deg: self.lat_estimate.map(|l| l.1),
            scheme: self.job.scheme.name(),
            method: format!("{:?}", self.job.solve.method).to_lowercase(),
            profile: self.job.profile.name.clone(),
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
    job: Job,
    progress: &mut dyn Progress,
) -> Result<Measurement, MeasureError> {
    let mut dev = Device::new(crate::link::Link::new(transport, address));
    run_to_end(&mut dev, job, port, progress).0
}

/// Run `job` on `dev`, then close its transport with the outcome: a recorder
/// writes its `# end:` line, a replayer checks that nothing recorded is left
/// over. A replay with bytes left over is a capture that does not match (unless
/// the run already said so, or was interrupted); a recorder that could not keep
/// its capture leaves the measurement standing, with a warning, and says why in
/// the second value.
pub fn run_to_end(
    dev: &mut Device,
    job: Job,
    port: &str,
    progress: &mut dyn Progress,
) -> (Result<Measurement, MeasureError>, Option<String>) {
    let result = Sequencer::new(dev, job).run(port, progress);
    let outcome = match &result {
        Ok(_) => "ok".to_string(),
        Err(MeasureError::Interrupted { .. }) => "interrupted".to_string(),
        Err(e) => format!("error: {e}"),
    };
    let finished = dev.finish(&outcome);
    let fault = dev.transport_fault();
    if let Err(e) = finished {
        let said = matches!(&result, Err(e) if e.is_replay_mismatch())
            || matches!(&result, Err(MeasureError::Interrupted { .. }));
        if fault.is_none() && !said {
            let e = LinkError::Replay(format!("capture: {e}"));
            return (Err(MeasureError::Device(DeviceError::Link(e))), fault);
        }
    }
    let result = result.map(|mut m| {
        m.warnings.extend(fault.clone());
        m
    });
    (result, fault)
}

#[cfg(test)]
mod tests {
    use super::symmetric_rest;

    #[test]
    fn a_symmetric_run_whose_first_dwell_ran_long_is_fitted_to_its_target() {
        // Kept to its half (within a second): the later dwells follow it, 2× and 1×.
        assert_eq!(symmetric_rest(54.0, Some(108.0)), None);
        assert_eq!(symmetric_rest(54.9, Some(108.0)), None);
        assert_eq!(symmetric_rest(80.0, None), None);
        // Ran to 80 s of a "+" dwell of 108 s: the second "+" makes up the 108 s, and
        // the "−" is then 108 s too (1/108 + 1/108 = 2/108), 216 s in all instead of
        // 1:2:1's 320 s.
        let (minus, plus2) = symmetric_rest(80.0, Some(108.0)).unwrap();
        assert!((plus2 - 28.0).abs() < 1e-9 && (minus - 108.0).abs() < 1e-9, "{minus} {plus2}");
        // Past the whole "+" dwell: the second "+" is a quarter of the first, and the
        // "−" only what the white noise still needs.
        let (first, plus_s) = (160.0, 108.0);
        let (minus, plus2) = symmetric_rest(first, Some(plus_s)).unwrap();
        assert!((plus2 - 40.0).abs() < 1e-9);
        let white = 1.0 / (first + plus2) + 1.0 / minus;
        assert!((white - 2.0 / plus_s).abs() < 1e-12, "{white}");
        assert!(minus < plus_s && minus >= plus2);
    }
}
