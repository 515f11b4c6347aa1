//! Running a survey: stations × repeats through the sequencer, exactly as
//! `measure` runs one measurement, with the journal, resumption, the GNSS fix and
//! the plan's `on_failure`.
//!
//! Owns the loop and its decisions. It must not open ports or talk to the crew
//! itself: the caller's [`Hooks`] do (the command line opens the unit with its
//! recorder and prompts on the terminal; a test can do neither).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::{
    append, entry, journal_path, load_plan, open_journal, read_journal, Failure, Journal,
    OnFailure, Plan, Position, Station, FAILURE_SCHEMA,
};
use crate::device::Device;
use crate::error::{Class, Remedy};
use crate::job::{Job, JobError, JobSpec, Until};
use crate::profile::Profile;
use crate::scheme::{Scheme, Timing};
use crate::sequencer::{MeasureError, NoProgress, Sequencer};
use crate::site::{Latitude, Site};
use crate::survey::{stats, Entry};
use crate::transport::PortAddress;
use crate::units::parse_duration_s;

/// How to run a survey, beyond its plan.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// A GNSS receiver for each station's position (`--gnss`).
    pub gnss: Option<crate::gnss::ReceiverAddress>,
    /// Its serial rate, baud.
    pub gnss_baud: u32,
    /// Longest wait for its fix, s.
    pub gnss_timeout_s: f64,
    /// The fix replaces a station's planned coordinates too (`--gnss-override`);
    /// otherwise it only fills the coordinates a station lacks.
    pub gnss_override: bool,
    /// Wait for the crew before each station after the first.
    pub interactive: bool,
    /// The unit, over the plan's `port` (`survey --port`).
    pub port: Option<String>,
    /// The unit where neither `--port` nor the plan names one (the site default:
    /// `GYROCOMPASS_PORT` or the config file).
    pub default_port: Option<String>,
}

/// What the caller provides.
pub trait Hooks {
    /// Open the unit at `port` for a measurement at `lat`.
    fn open(&mut self, port: &PortAddress, lat: Latitude, baud: u32) -> Result<Device, RunError>;
    /// The crew sets up at `station` (interactive surveys).
    fn before_station(&mut self, station: &Station) -> Result<(), RunError>;
    /// Tell the crew something (progress, warnings).
    fn say(&mut self, msg: &str);
    /// The progress display of one measurement of `job` (none by default).
    fn progress(&mut self, _job: &Job) -> Box<dyn crate::sequencer::Progress> {
        Box::new(NoProgress)
    }
    /// A measurement is journalled (hand it on: `--nmea-out`); nothing by default.
    fn measured(&mut self, _entry: &Entry) {}
}

/// Why a survey stopped: its class (the plan's or the options', the unit's, a
/// self-check's, the journal's or a capture's, an output's, a stop), what failed
/// at which station, and what would let it go on where the survey knows.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{msg}")]
pub struct RunError {
    /// Its class.
    pub class: Class,
    /// What failed, in words.
    pub msg: String,
    /// What would let the survey go on (the command line names it as a flag).
    pub remedy: Option<crate::error::Remedy>,
    /// The record that could not be written, as JSON (an output failure), so that
    /// it is not lost.
    pub line: Option<String>,
}

impl RunError {
    /// A survey error of `class` with `msg`.
    pub fn of(class: Class, msg: impl Into<String>) -> RunError {
        RunError { class, msg: msg.into(), remedy: None, line: None }
    }

    /// The same, with what would cure it.
    pub fn with_remedy(mut self, remedy: Option<crate::error::Remedy>) -> RunError {
        self.remedy = remedy;
        self
    }

    /// Its class.
    pub fn class(&self) -> Class {
        self.class
    }

    /// What would let the survey go on, if the survey knows.
    pub fn remedy(&self) -> Option<crate::error::Remedy> {
        self.remedy
    }
}

/// How a survey ended.
#[derive(Debug)]
pub struct Outcome {
    /// The journal as it stands at the end.
    pub journal: Journal,
    /// Its path.
    pub journal_path: PathBuf,
    /// Measurements that failed and were skipped (`on_failure = "skip"`).
    pub skipped: usize,
}

/// The plan's settings, parsed once.
struct Setup {
    plan: Plan,
    port: PortAddress,
    scheme: Scheme,
    dwell_s: f64,
    /// The plan's `preliminary`, if it gives one.
    preliminary_s: Option<f64>,
    /// The classic scheme's closing check dwell (`heading_check`).
    check: crate::scheme::CheckDwell,
    /// The p90 bound to stop at, degrees (the plan's `target_p90`).
    target_deg: Option<f64>,
    /// With a target, the longest device time of one measurement, s (`max_time`).
    max_time_s: Option<f64>,
    profile: Profile,
    grid: crate::geodesy::GridSpec,
    on_failure: OnFailure,
    /// The field the unit stands in (`field`, `field_anomaly_oe`).
    field: crate::field::Field,
}

fn setup(plan_path: &Path, opts: &RunOptions) -> Result<Setup, RunError> {
    fn u(e: impl Into<String>) -> RunError {
        RunError::of(Class::Usage, e)
    }
    if !(opts.gnss_timeout_s.is_finite() && (0.1..=86_400.0).contains(&opts.gnss_timeout_s)) {
        return Err(u(format!("a GNSS timeout of {} s: give 0.1 s to 24 h", opts.gnss_timeout_s)));
    }
    let plan = load_plan(plan_path).map_err(u)?;
    let (from, port) = match (&opts.port, &plan.port, &opts.default_port) {
        (Some(p), _, _) => ("the port given", p),
        (None, Some(p), _) => ("plan `port`", p),
        (None, None, Some(p)) => ("the default port", p),
        _ => {
            return Err(u("no unit: give `port` in the plan, or a port with the command")
                .with_remedy(Some(Remedy::Port)))
        }
    };
    let port: PortAddress = port.parse().map_err(|e| u(format!("{from}: {e}")))?;
    let dwell_s = parse_duration_s(plan.dwell.as_deref().unwrap_or("230s")).map_err(u)?;
    let target_deg = plan.target_p90.as_deref().map(crate::units::parse_angle_deg).transpose();
    let target_deg = target_deg.map_err(u)?;
    let max_time_s = plan.max_time.as_deref().map(parse_duration_s).transpose().map_err(u)?;
    // A measurement that stops at a target runs the fast timing (the scheme's own
    // preliminary dwells unless the plan gives them), as `measure --target` does.
    let preliminary_s = plan.preliminary.as_deref().map(parse_duration_s).transpose().map_err(u)?;
    let check = crate::scheme::CheckDwell::parse(plan.heading_check.as_deref().unwrap_or("auto"))
        .map_err(|e| u(format!("heading_check: {e}")))?;
    let profile = Profile::by_name(plan.profile.as_deref().unwrap_or("dup4")).map_err(u)?;
    let on_failure = OnFailure::parse(plan.on_failure.as_deref().unwrap_or("stop")).map_err(u)?;
    let field = crate::field::Field {
        kind: plan
            .field
            .as_deref()
            .unwrap_or("vehicle")
            .parse()
            .map_err(|e| u(format!("field: {e}")))?,
        anomaly_oe: plan.field_anomaly_oe.unwrap_or(crate::field::DEFAULT_ANOMALY_OE),
        date: match plan.field_date.as_deref() {
            Some(d) => crate::field::Date::parse(d).map_err(|e| u(format!("field_date: {e}")))?,
            None => crate::field::Date::today(),
        },
        ..crate::field::Field::vehicle()
    };
    field.validate().map_err(|e| u(format!("field_anomaly_oe: {e}")))?;
    let scheme = match plan.scheme.as_deref() {
        Some(s) => Scheme::parse(s).map_err(u)?,
        None => Scheme::default_for(field.kind, check),
    };
    if let Some(mt) = max_time_s {
        // A limit no measurement keeps to, whatever the station.
        crate::solve::target::plan_within(scheme, mt, &Timing::fast_with(preliminary_s))
            .map_err(|e| u(format!("max_time: {e}")))?;
    }
    if field.kind == crate::field::FieldKind::Earth {
        if let Some(st) = plan.station.iter().find(|s| s.lon.is_none() && opts.gnss.is_none()) {
            return Err(u(format!(
                "station `{}`: field = \"earth\" needs the station's lon (or a GNSS receiver) for the World Magnetic Model",
                st.id
            ))
            .with_remedy(Some(Remedy::Longitude)));
        }
    }
    if let Some(s) = plan.station.iter().find(|s| s.lat.is_none() && opts.gnss.is_none()) {
        return Err(u(format!("station `{}` has no lat and no GNSS receiver is given", s.id))
            .with_remedy(Some(Remedy::Position)));
    }
    let mut grid = crate::geodesy::GridSpec::new(plan.grid.unwrap_or(crate::geodesy::Grid::Utm));
    if let Some(d) = plan.datum {
        grid.datum = d;
    }
    grid.zone = plan.zone;
    grid.validate().map_err(|e| u(format!("plan: {e}")))?;
    let s = Setup {
        plan,
        port,
        scheme,
        dwell_s,
        preliminary_s,
        check,
        target_deg,
        max_time_s,
        profile,
        grid,
        on_failure,
        field,
    };
    // A target out of reach at a station whose latitude is known is found before
    // the unit is touched.
    for st in &s.plan.station {
        if let Some(lat) = st.lat {
            let lat =
                Latitude::from_deg(lat).map_err(|e| u(format!("station `{}`: {e}", st.id)))?;
            let profile = s.profile_with(st.lat_sigma_arcsec).map_err(u)?;
            let lon = st.lon.map(crate::site::Longitude::from_deg).transpose();
            let lon = lon.map_err(|e| u(format!("station `{}`: {e}", st.id)))?;
            s.job_at(lat, lon, profile).map_err(|e| u(format!("station `{}`: {e}", st.id)))?;
        }
    }
    Ok(s)
}

impl Setup {
    /// The plan's profile with a station's latitude σ, arcsec, where it has one.
    fn profile_with(&self, lat_sigma_arcsec: Option<f64>) -> Result<Profile, String> {
        let mut profile = self.profile.clone();
        if let Some(sigma) = lat_sigma_arcsec {
            profile.set("lat_sigma_arcsec", sigma).map_err(String::from)?;
        }
        Ok(profile)
    }

    /// The job of a measurement at latitude `lat` with the a priori figures of
    /// `profile` (the plan's, with the station's latitude σ). A plan's error names
    /// its key.
    fn job_at(
        &self,
        lat: Latitude,
        lon: Option<crate::site::Longitude>,
        profile: Profile,
    ) -> Result<Job, String> {
        let (timing, until) = match self.target_deg {
            None => (
                Timing::seed(self.preliminary_s.unwrap_or(crate::scheme::SEED_PRELIMINARY_S)),
                Until::Dwell { dwell_s: self.dwell_s },
            ),
            Some(target_deg) => (
                Timing::fast_with(self.preliminary_s),
                Until::Target {
                    target_deg,
                    confidence: crate::solve::target::Confidence::P90,
                    max_time_s: self.max_time_s,
                },
            ),
        };
        Job::new(JobSpec {
            timing: Timing { check: self.check, ..timing },
            until,
            retry_on_motion: self.plan.retry_on_motion.unwrap_or(0),
            field: self.field.clone(),
            ..JobSpec::new(Site { lon, ..Site::at(lat) }, self.scheme, profile)
        })
        .map_err(|e| match e {
            JobError::Target(_) => format!("target_p90: {e}"),
            JobError::MaxTime(_) => format!("max_time: {e}"),
            e => e.to_string(),
        })
    }
}

/// Where the station is: from the plan, with what it lacks (or, with
/// `--gnss-override`, everything) from the GNSS receiver. A receiver replayed from a
/// `file:` log is read on from station to station, so each station gets the next
/// fix; a live receiver is opened afresh at each station, so no fix from the last
/// one is waiting in its buffer.
fn position(
    st: &Station,
    opts: &RunOptions,
    receiver: &mut Option<Box<dyn std::io::Read>>,
    hooks: &mut dyn Hooks,
) -> Result<Position, RunError> {
    let usage =
        |e: crate::site::SiteError| RunError::of(Class::Usage, format!("station `{}`: {e}", st.id));
    let plan_lat = st.lat.map(Latitude::from_deg).transpose().map_err(usage)?;
    let planned = |lat: Latitude, source: &str| Position {
        lat,
        lat_sigma_arcsec: st.lat_sigma_arcsec,
        lon_deg: st.lon,
        height_m: st.height,
        source: source.into(),
    };
    let Some(g) = &opts.gnss else {
        let lat = plan_lat.ok_or_else(|| {
            RunError::of(
                Class::Usage,
                format!("station `{}` has no lat and no GNSS receiver is given", st.id),
            )
            .with_remedy(Some(Remedy::Position))
        })?;
        return Ok(planned(lat, "plan"));
    };
    if let (Some(lat), Some(_), false) = (plan_lat, st.lon, opts.gnss_override) {
        return Ok(planned(lat, "plan (surveyed coordinates; the GNSS receiver is not used)"));
    }
    let dev = |e: crate::gnss::GnssError| RunError::of(e.class(), e.to_string());
    if receiver.is_none() || !g.is_stream() {
        *receiver = Some(g.open(opts.gnss_baud).map_err(dev)?);
    }
    let r = receiver.as_mut().expect("opened above");
    let f = crate::gnss::wait_for_fix(
        r.as_mut(),
        &g.to_string(),
        &crate::gnss::FixPolicy::default(),
        std::time::Duration::from_secs_f64(opts.gnss_timeout_s),
    )
    .map_err(dev)?;
    let fix_lat =
        Latitude::from_deg(f.lat_deg).map_err(|e| RunError::of(Class::SelfCheck, e.to_string()))?;
    let hdop = f.hdop.map(|h| format!("{h}")).unwrap_or_else(|| "–".into());
    let from_gnss = format!(
        "gnss {} ({}, {} satellites, HDOP {hdop}): {}",
        g,
        f.quality,
        f.satellites.unwrap_or(0),
        f.source
    );
    if opts.gnss_override {
        if st.lat.is_some() || st.lon.is_some() {
            hooks.say(&format!(
                "warning: station `{}`: the planned coordinates ({}, {}) are replaced by the GNSS fix ({:.6}, {:.6}) (the fix overrides the plan)",
                st.id,
                st.lat.map(|v| v.to_string()).unwrap_or_else(|| "–".into()),
                st.lon.map(|v| v.to_string()).unwrap_or_else(|| "–".into()),
                f.lat_deg,
                f.lon_deg
            ));
        }
        return Ok(Position {
            lat: fix_lat,
            lat_sigma_arcsec: Some(f.lat_sigma_arcsec),
            lon_deg: Some(f.lon_deg),
            height_m: f.height_m,
            source: from_gnss,
        });
    }
    // Fill only what the plan lacks, and say which came from where.
    let mut p = planned(plan_lat.unwrap_or(fix_lat), "");
    let mut filled = vec![];
    if st.lat.is_none() {
        p.lat_sigma_arcsec = Some(f.lat_sigma_arcsec);
        filled.push("lat");
    }
    if st.lon.is_none() {
        p.lon_deg = Some(f.lon_deg);
        filled.push("lon");
    }
    if st.height.is_none() && f.height_m.is_some() {
        p.height_m = f.height_m;
        filled.push("height");
    }
    p.source = format!("plan; {} from {from_gnss}", filled.join(", "));
    Ok(p)
}

/// The journal, opened, locked and held for the survey's run.
struct Open {
    file: std::fs::File,
    path: PathBuf,
    /// The entries so far (those resumed included): each station's running mean.
    entries: Vec<Entry>,
}

impl Open {
    fn write<T: serde::Serialize>(&mut self, record: &T) -> Result<(), RunError> {
        append(&mut self.file, &self.path, record).map(|_| ()).map_err(|msg| RunError {
            line: serde_json::to_string(record).ok(),
            ..RunError::of(Class::Output, msg.0)
        })
    }
}

/// One station's repeat: measured (with the plan's `on_failure`), and journalled.
/// `Ok(false)`: it failed and was skipped.
fn measure_one(
    s: &Setup,
    j: &mut Open,
    hooks: &mut dyn Hooks,
    (si, st, r): (usize, &Station, u32),
    position: &Position,
) -> Result<bool, RunError> {
    let profile =
        s.profile_with(position.lat_sigma_arcsec).map_err(|e| RunError::of(Class::Usage, e))?;
    // A simulated unit gets its own seed per station and repeat, as a real setup
    // gets its own noise: distinct for every (station, repeat) of one seed.
    let port = s.port.reseeded(|seed| run_seed(seed, si, r));
    let lon = position.lon_deg.map(crate::site::Longitude::from_deg).transpose();
    let lon = lon.map_err(|e| RunError::of(Class::Usage, format!("station `{}`: {e}", st.id)))?;
    let job = s
        .job_at(position.lat, lon, profile)
        .map_err(|e| RunError::of(Class::Usage, format!("station `{}`: {e}", st.id)))?;
    let how = match job.stop() {
        Some(rule) => format!(
            " to p90 ≤ {:.2}′ (planned dwells {:.0} s, about {}; at most {})",
            rule.target_deg * 60.0,
            job.dwell_s(),
            crate::units::format_duration(job.expected_device_time_s()),
            crate::units::format_duration(rule.max_time_s)
        ),
        None => String::new(),
    };
    hooks.say(&format!("station {} repeat {r} of {}: measuring{how}", st.id, st.repeats));
    let mut attempts = 0;
    loop {
        let port = port.clone().in_field(job.field(), job.site().lon);
        let mut dev = hooks.open(&port, position.lat, s.plan.baud.unwrap_or(115_200))?;
        let mut progress = hooks.progress(&job);
        let run = Sequencer::new(&mut dev, job.clone()).run(&port.to_string(), progress.as_mut());
        drop(progress);
        let e = match run {
            Ok(m) => {
                let mut e = entry(st, r, position.clone(), s.grid, m);
                e.units = s.plan.units.clone();
                j.write(&e)?;
                hooks.measured(&e);
                let (az, p90) = (e.measurement.azimuth.deg, e.measurement.azimuth.p90_deg);
                j.entries.push(e);
                let mine: Vec<Entry> =
                    j.entries.iter().filter(|x| x.station == st.id).cloned().collect();
                let so_far = stats(&mine);
                let unit = s
                    .plan
                    .units
                    .as_ref()
                    .and_then(|u| u.first().copied())
                    .unwrap_or(crate::units::AngleUnit::Deg);
                if let Some(m) = so_far.first() {
                    hooks.say(&format!(
                        "station {} repeat {r}: {} ± {} (p = 0.9); station mean of {}: {} ± {} (s.e.)",
                        st.id,
                        unit.format_azimuth(az),
                        unit.format_error(p90.unwrap_or(f64::NAN)),
                        m.n - m.outliers.len(),
                        unit.format_azimuth(m.mean_azimuth_deg),
                        unit.format_error(m.se_deg),
                    ));
                }
                return Ok(true);
            }
            Err(e @ MeasureError::Interrupted { .. }) => {
                return Err(RunError::of(
                    Class::Interrupted,
                    format!("station {} repeat {r}: {e}; run the survey again to resume", st.id),
                ));
            }
            Err(e) => e,
        };
        let msg = format!("station {} repeat {r}: {e}", st.id);
        let code = e.class().exit_code();
        let err = RunError::of(e.class(), msg.clone()).with_remedy(e.remedy());
        attempts += 1;
        let now = crate::units::utc_now();
        j.write(&Failure {
            schema: FAILURE_SCHEMA.into(),
            id: format!("{}#{r}@{now}", st.id),
            station: st.id.clone(),
            repeat: r,
            error: e.to_string(),
            exit_code: code,
            time_utc: now,
        })?;
        match s.on_failure {
            OnFailure::Skip => {
                hooks.say(&format!("warning: {msg}; recorded as failed, going on"));
                return Ok(false);
            }
            OnFailure::Retry(n) if attempts <= n => {
                hooks.say(&format!("warning: {msg}; measuring again ({attempts} of {n})"));
            }
            _ => return Err(err),
        }
    }
}

/// Run the survey of the plan at `plan_path`: every (station, repeat) not yet in
/// its journal, in order.
pub fn run(
    plan_path: &Path,
    opts: &RunOptions,
    hooks: &mut dyn Hooks,
) -> Result<Outcome, RunError> {
    let s = setup(plan_path, opts)?;
    let path = journal_path(&s.plan, plan_path);
    // Opened and locked before anything is measured: a bad journal costs nothing,
    // and a second survey of it refuses at once.
    let file = open_journal(&path, plan_path).map_err(|e| RunError::of(Class::Usage, e))?;
    let journal = read_journal(&path, true).map_err(|e| RunError::of(Class::Capture, e))?;
    let mut j = Open { file, path: path.clone(), entries: journal.entries.clone() };
    for (l, why) in &journal.bad_lines {
        hooks.say(&format!("warning: journal {} line {l}: {why}", path.display()));
    }
    if let Some(p) = &journal.torn_saved_to {
        hooks.say(&format!("warning: the torn line was moved to {}", p.display()));
    }
    let done: HashSet<(String, u32)> =
        journal.entries.iter().map(|e| (e.station.clone(), e.repeat)).collect();
    if !done.is_empty() {
        hooks.say(&format!("resuming: {} measurements already in {}", done.len(), path.display()));
    }
    let (mut measured_any, mut skipped) = (false, 0);
    let mut receiver = None;
    for (si, st) in s.plan.station.iter().enumerate() {
        let todo: Vec<u32> =
            (1..=st.repeats).filter(|r| !done.contains(&(st.id.clone(), *r))).collect();
        if todo.is_empty() {
            continue;
        }
        if opts.interactive && measured_any {
            hooks.before_station(st)?;
        }
        let pos = position(st, opts, &mut receiver, hooks)?;
        for r in todo {
            if measure_one(&s, &mut j, hooks, (si, st, r), &pos)? {
                measured_any = true;
            } else {
                skipped += 1;
            }
        }
    }
    let journal = read_journal(&path, false).map_err(|e| RunError::of(Class::Capture, e))?;
    Ok(Outcome { journal, journal_path: path, skipped })
}

/// The seed of one station's repeat: SplitMix64's finaliser (a bijection of u64)
/// over the station and repeat packed into one word, mixed into the survey's
/// seed and finalised again, so no two (station, repeat) pairs of one survey
/// share a seed (`seed·1000 + station·10 + repeat` made station A's 11th repeat
/// station B's 1st).
pub fn run_seed(seed: u64, station: usize, repeat: u32) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    mix(seed ^ mix(((station as u64) << 32) | repeat as u64))
}

#[cfg(test)]
mod seed_tests {
    #[test]
    fn no_two_repeats_of_a_survey_share_a_seed() {
        let mut seen = std::collections::HashSet::new();
        for st in 0..50 {
            for r in 1..=50 {
                assert!(seen.insert(super::run_seed(7, st, r)), "station {st} repeat {r}");
            }
        }
        // The case that collided: station 0 repeat 11 and station 1 repeat 1.
        assert_ne!(super::run_seed(1, 0, 11), super::run_seed(1, 1, 1));
    }
}
