//! The accuracy benchmark: many simulated measurements with random truth, through
//! the host's real measurement code on the in-process simulated unit, compared with
//! the truth, with the program's own error bars and with the statistical limit.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::job::{Job, JobSpec, Until};
use crate::profile::Profile;
use crate::scheme::{Scheme, Timing};
use crate::sequencer::{measure_on, NoProgress};
use crate::sim::Scenario;
use crate::site::{Latitude, Site};
use crate::solve::{a_priori_budget_timed, SolveOptions};
use crate::transport::sim::SimTransport;
use crate::units::{arcsec_to_rad, wrap_rad_pi};

/// Drift models of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Drift {
    /// White rate noise only (plus the constant zero drift).
    White,
    /// Plus a linear trend of 0.1 °/h per hour.
    Trend,
    /// Plus a bias random walk at the profile's a priori figure.
    Walk,
}

impl Drift {
    /// Parse `white`, `trend`, `walk`.
    pub fn parse(s: &str) -> Result<Drift, crate::error::InputError> {
        match s {
            "white" => Ok(Drift::White),
            "trend" => Ok(Drift::Trend),
            "walk" => Ok(Drift::Walk),
            _ => Err(format!("unknown drift model `{s}`; known: white, trend, walk").into()),
        }
    }
}

/// Trend of the `trend` configuration, °/h per hour.
pub const TREND_DEG_H_PER_H: f64 = 0.1;
/// Tilt range of the random truths, degrees (uniform in ±).
pub const TILT_RANGE_DEG: f64 = 3.0;

/// One configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Profile name.
    pub profile: String,
    /// Latitude.
    pub lat: Latitude,
    /// Scheme.
    pub scheme: Scheme,
    /// Drift model.
    pub drift: Drift,
}

/// Results of one configuration.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigResult {
    /// Profile.
    pub profile: String,
    /// Latitude, degrees.
    pub latitude_deg: f64,
    /// Scheme name.
    pub scheme: String,
    /// Drift model.
    pub drift: Drift,
    /// Measurements that gave a result.
    pub n: usize,
    /// Measurements that failed (should be 0), rejections included.
    pub failures: usize,
    /// Of the failures, measurements a self-check rejected (false alarms: the
    /// benchmark's runs are clean), by check name.
    pub rejected: usize,
    /// Rejections by check (`tilt_consistency`, `latitude`, …, or `motion`).
    pub rejected_by: std::collections::BTreeMap<String, usize>,
    /// Mean error, degrees.
    pub bias_deg: f64,
    /// Standard error of the mean error, degrees.
    pub bias_se_deg: f64,
    /// RMS error, degrees.
    pub rms_deg: f64,
    /// 90th percentile of |error|, degrees.
    pub p90_abs_deg: f64,
    /// With the latitude from the gyro: share of runs whose latitude is within its
    /// own p = 0.9 bound, and the RMS latitude error, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latitude_coverage_p90: Option<f64>,
    /// RMS of the gyro latitude's error, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latitude_rms_deg: Option<f64>,
    /// Mean reported 1σ of the gyro latitude, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latitude_mean_sigma_deg: Option<f64>,
    /// Largest |error| of the runs that gave a result, degrees.
    pub max_abs_deg: f64,
    /// Largest |error| / reported p90 of the runs that gave a result.
    pub max_error_over_p90: f64,
    /// Mean reported σ, degrees.
    pub mean_sigma_deg: f64,
    /// Mean reported p = 0.9 bound, degrees.
    pub mean_p90_deg: f64,
    /// Share of runs with |error| ≤ the reported p90.
    pub coverage_p90: f64,
    /// Statistical limit: white-noise bound and the counter read in whole pulses, degrees.
    pub limit_deg: f64,
    /// The white-noise bound alone, degrees.
    pub limit_white_deg: f64,
    /// limit_deg / rms_deg.
    pub efficiency: f64,
    /// Wall time per measurement, ms.
    pub wall_ms_per_measurement: f64,
    /// First failure message, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_failure: Option<String>,
    /// The "+" dwell of this configuration, s (`--target` chooses it).
    pub dwell_s: f64,
    /// Device time of a measurement, from its first dwell's start to its last one's
    /// end (what the seed's "8 minutes" counts), s: the mean, the 90th percentile
    /// and the most.
    pub device_time_s: f64,
    /// See `device_time_s`.
    pub device_time_p90_s: f64,
    /// See `device_time_s`.
    pub device_time_max_s: f64,
    /// With `--target`: the share of runs whose |error| is within it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub within_target: Option<f64>,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Configurations.
    pub configs: Vec<Config>,
    /// Measurements per configuration.
    pub n: usize,
    /// Base seed.
    pub seed: u64,
    /// "+" dwell, s.
    pub dwell_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Extra scenario keys for every run (`KEY=VALUE,…`), e.g. a tilt step.
    pub fault: String,
    /// The unit's true latitude minus the latitude the host is given, degrees.
    pub lat_error_deg: f64,
    /// Latitude from the gyro (`--lat auto`), the configuration's only for its sign.
    pub lat_auto: bool,
    /// Stop at a target instead of `dwell_s` (`--target`): each configuration's
    /// dwell is the shortest whose a priori bound meets it, degrees.
    pub target: Option<(f64, crate::solve::target::Confidence)>,
    /// The host's a priori profile (`--profile-file`, e.g. from `characterise`)
    /// instead of the named one; the simulated units keep the named profile's physics.
    pub host_profile: Option<Profile>,
    /// The preliminary dwells and the device time around the dwells (the seed's
    /// by default; `measure --target` uses `Timing::fast`).
    pub timing: Timing,
    /// Every request and reply as bytes on the simulated line (frames, COBS,
    /// CRC-32C), instead of handed over as messages where the line is clean: the
    /// same results, slower.
    pub bytes: bool,
    /// The field the units stand in and the host assumes (`vehicle` by default;
    /// `earth` puts each simulated unit in the model's field at `lon` and the
    /// field's date, with an anomaly drawn at the field's allowance).
    pub field: crate::field::Field,
    /// The sites' longitude (every configuration's), where known.
    pub lon: Option<crate::site::Longitude>,
}

impl Plan {
    /// The profile the host uses for configuration `c`.
    pub fn host_profile(&self, c: &Config) -> Result<Profile, crate::error::InputError> {
        match &self.host_profile {
            Some(p) => Ok(p.clone()),
            None => Profile::by_name(&c.profile),
        }
    }

    /// The job of configuration `c`: its site, scheme and timing, the host's
    /// profile, until the plan's dwell or its target (the dwell planned with the
    /// simulated unit's pulse weight), never returning home or retrying.
    pub fn job_for(&self, c: &Config) -> Result<Job, crate::error::InputError> {
        let until = match self.target {
            Some((target_deg, confidence)) => {
                Until::Target { target_deg, confidence, max_time_s: None }
            }
            None => Until::Dwell { dwell_s: self.dwell_s },
        };
        let site = Site { lat_auto: self.lat_auto, lon: self.lon, ..Site::at(c.lat) };
        Job::new(JobSpec {
            field: self.field.clone(),
            timing: self.timing.clone(),
            until,
            return_home: false,
            plan_pulse_rad: arcsec_to_rad(crate::sim::unit::PULSE_WEIGHT_NARCSEC as f64 * 1e-9),
            ..JobSpec::new(site, c.scheme, self.host_profile(c)?)
        })
        .map_err(|e| e.to_string().into())
    }
}

struct Run {
    /// Latitude from the gyro minus the truth, and its reported 1σ, degrees.
    lat: Option<(f64, f64)>,
    err_deg: f64,
    sigma_deg: f64,
    p90_deg: f64,
    wall_s: f64,
    /// Device time from the first dwell's start to the last one's end, s.
    device_s: f64,
}

impl Config {
    /// A stable 64-bit key of the configuration (FNV-1a of its name).
    fn key(&self) -> u64 {
        let name =
            format!("{}/{}/{}/{:?}", self.profile, self.lat.deg(), self.scheme.name(), self.drift);
        name.bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
    }
}

/// Why a run gave no result: the check that rejected it (None: another failure), and the message.
type Fail = (Option<String>, String);

/// A run's slot: empty until a thread has done it.
type Slot = Option<Result<Run, Fail>>;

fn one(cfg: &Config, plan: &Plan, job: &Job, k: usize) -> Result<Run, Fail> {
    // Each run's truth and unit come from (seed, configuration, run) alone, so a
    // run is the same whatever thread does it and whatever else is run with it.
    let mut rng = ChaCha8Rng::seed_from_u64(
        plan.seed ^ cfg.key() ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
    );
    let az: f64 = rng.gen_range(0.0..360.0);
    let pitch: f64 = rng.gen_range(-TILT_RANGE_DEG..TILT_RANGE_DEG);
    let roll: f64 = rng.gen_range(-TILT_RANGE_DEG..TILT_RANGE_DEG);
    let unit_seed: u64 = rng.gen();
    let profile = Profile::by_name(&cfg.profile).map_err(|e| (None, e.0))?;
    let mut sc = Scenario {
        azimuth: az,
        pitch,
        roll,
        lat: Some(cfg.lat.deg()),
        profile: cfg.profile.clone(),
        seed: unit_seed,
        ..Scenario::default()
    };
    sc.lat = Some(cfg.lat.deg() + plan.lat_error_deg);
    if plan.field.kind == crate::field::FieldKind::Earth {
        sc.field = crate::field::FieldKind::Earth;
        sc.lon = plan.lon.map(|l| l.deg());
        sc.date = Some(plan.field.date.to_string());
        sc.anomaly_oe = plan.field.anomaly_oe;
    }
    for item in plan.fault.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        let (k, v) = item.split_once('=').ok_or_else(|| (None, format!("fault `{item}`")))?;
        sc.set(k.trim(), v.trim()).map_err(|e| (None, e.0))?;
    }
    match cfg.drift {
        Drift::White => {}
        Drift::Trend => sc.trend = TREND_DEG_H_PER_H,
        Drift::Walk => sc.walk = profile.walk_deg_h_rth,
    }
    let t = Instant::now();
    let unit = SimTransport::new(&sc, cfg.lat.deg());
    let unit = if plan.bytes { unit } else { unit.carrying_messages() };
    let m = measure_on(Box::new(unit), 1, "sim", job.clone(), &mut NoProgress).map_err(|e| {
        let by = match &e {
            crate::sequencer::MeasureError::Rejected(c) => {
                Some(c.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join("+"))
            }
            crate::sequencer::MeasureError::Motion { .. } => Some("motion".into()),
            e if e.is_quality() => Some("quality".into()),
            _ => None,
        };
        (by, e.to_string())
    })?;
    // A bump (`--fault bump_at=…,bump_az=…`) before the last dwell ended turned the
    // housing: the result is judged against the heading it has at the end, where
    // the crew uses it.
    let end_s = m.phases.last().map_or(0.0, |p| p.start_s + p.duration_s);
    let truth = match sc.bump_at {
        Some(t) if t <= end_s => az + sc.bump_az,
        _ => az,
    };
    Ok(Run {
        lat: m.latitude_sigma_deg.map(|s| (m.latitude_deg - cfg.lat.deg() - plan.lat_error_deg, s)),
        err_deg: wrap_rad_pi((m.azimuth.deg - truth).to_radians()).to_degrees(),
        sigma_deg: m.azimuth.sigma_deg,
        p90_deg: m.azimuth.p90_deg.unwrap_or(f64::NAN),
        wall_s: t.elapsed().as_secs_f64(),
        device_s: m.duration_s,
    })
}

/// Why a Monte Carlo run gave no figures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum McError {
    /// A configuration that cannot be run.
    #[error(transparent)]
    Input(#[from] crate::error::InputError),
    /// A stop request (Ctrl-C, SIGTERM, SIGHUP) ended it: figures from part of the
    /// runs would be another experiment's, so none are given.
    #[error(
        "interrupted after {done} of {total} measurements: no figures are given from part of a run"
    )]
    Interrupted {
        /// Measurements done.
        done: usize,
        /// Measurements planned.
        total: usize,
    },
}

impl McError {
    /// Its class: bad input, or a stop.
    pub fn class(&self) -> crate::error::Class {
        match self {
            McError::Input(_) => crate::error::Class::Usage,
            McError::Interrupted { .. } => crate::error::Class::Interrupted,
        }
    }
}

/// Run the plan on `plan.threads` threads; `tick` is called after every measurement.
/// A stop request ends it after the measurements under way.
pub fn run(
    plan: &Plan,
    tick: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<ConfigResult>, McError> {
    let jobs: Vec<Job> = plan.configs.iter().map(|c| plan.job_for(c)).collect::<Result<_, _>>()?;
    let total = plan.configs.len() * plan.n;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    // Each run in its own slot, so the sums are taken in the same order whatever
    // thread finished first: the figures are the same on any number of threads.
    let results: Mutex<Vec<Vec<Slot>>> =
        Mutex::new(plan.configs.iter().map(|_| (0..plan.n).map(|_| None).collect()).collect());
    std::thread::scope(|s| {
        for _ in 0..plan.threads.max(1) {
            s.spawn(|| loop {
                if crate::interrupt::requested() {
                    break;
                }
                let j = next.fetch_add(1, Ordering::Relaxed);
                if j >= total {
                    break;
                }
                let (ci, k) = (j / plan.n, j % plan.n);
                let r = one(&plan.configs[ci], plan, &jobs[ci], k);
                results.lock().expect("no panics while held")[ci][k] = Some(r);
                tick(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            });
        }
    });
    if crate::interrupt::requested() {
        return Err(McError::Interrupted { done: done.load(Ordering::Relaxed), total });
    }
    let results = results.into_inner().expect("threads joined");
    plan.configs
        .iter()
        .zip(results)
        .zip(&jobs)
        .map(|((c, runs), j)| {
            summarise(c, plan, j.dwell_s(), runs.into_iter().flatten().collect())
                .map_err(McError::from)
        })
        .collect()
}

/// The 90th percentile of sorted values (the ⌈0.9 n⌉-th), NaN for none.
fn p90_of_sorted(v: &[f64]) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    v[((0.9 * n as f64).ceil() as usize).clamp(1, n) - 1]
}

fn summarise(
    c: &Config,
    plan: &Plan,
    dwell_s: f64,
    runs: Vec<Result<Run, Fail>>,
) -> Result<ConfigResult, crate::error::InputError> {
    let profile = Profile::by_name(&c.profile)?;
    let q = arcsec_to_rad(crate::sim::unit::PULSE_WEIGHT_NARCSEC as f64 * 1e-9);
    // The limit belongs to the scheme, not to an estimator: the white noise and the
    // counter read through the dwells' means, no trend estimated; with the runs'
    // own timing (its preliminary dwells count too).
    let white_only =
        SolveOptions { trend: crate::solve::TrendMode::Off, ..SolveOptions::default() };
    let b = a_priori_budget_timed(&profile, c.lat, c.scheme, dwell_s, q, &white_only, &plan.timing)
        .map_err(|e| e.to_string())?;
    let white = b.term(crate::solve::Term::GyroNoise).unwrap_or(f64::NAN);
    let quant = b.term(crate::solve::Term::PulseQuantisation).unwrap_or(0.0);
    let limit = (white * white + quant * quant).sqrt();
    let failures: Vec<&Fail> = runs.iter().filter_map(|r| r.as_ref().err()).collect();
    let mut rejected_by = std::collections::BTreeMap::new();
    for (by, _) in &failures {
        if let Some(b) = by {
            *rejected_by.entry(b.clone()).or_insert(0) += 1;
        }
    }
    let ok: Vec<&Run> = runs.iter().filter_map(|r| r.as_ref().ok()).collect();
    let n = ok.len();
    let nf = n.max(1) as f64;
    let lats: Vec<(f64, f64)> = ok.iter().filter_map(|r| r.lat).collect();
    let mean = ok.iter().map(|r| r.err_deg).sum::<f64>() / nf;
    let rms = (ok.iter().map(|r| r.err_deg.powi(2)).sum::<f64>() / nf).sqrt();
    let sd =
        (ok.iter().map(|r| (r.err_deg - mean).powi(2)).sum::<f64>() / (nf - 1.0).max(1.0)).sqrt();
    let mut abs: Vec<f64> = ok.iter().map(|r| r.err_deg.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let p90_abs = p90_of_sorted(&abs);
    Ok(ConfigResult {
        profile: c.profile.clone(),
        latitude_deg: c.lat.deg(),
        scheme: c.scheme.name(),
        drift: c.drift,
        n,
        failures: failures.len(),
        rejected: rejected_by.values().sum(),
        rejected_by,
        bias_deg: mean,
        bias_se_deg: sd / nf.sqrt(),
        rms_deg: rms,
        p90_abs_deg: p90_abs,
        latitude_coverage_p90: (!lats.is_empty()).then(|| {
            lats.iter().filter(|(e, s)| e.abs() <= crate::solve::P90_FACTOR * s).count() as f64
                / lats.len() as f64
        }),
        latitude_rms_deg: (!lats.is_empty())
            .then(|| (lats.iter().map(|l| l.0 * l.0).sum::<f64>() / lats.len() as f64).sqrt()),
        latitude_mean_sigma_deg: (!lats.is_empty())
            .then(|| lats.iter().map(|l| l.1).sum::<f64>() / lats.len() as f64),
        max_abs_deg: abs.last().copied().unwrap_or(f64::NAN),
        max_error_over_p90: ok.iter().map(|r| r.err_deg.abs() / r.p90_deg).fold(f64::NAN, f64::max),
        mean_sigma_deg: ok.iter().map(|r| r.sigma_deg).sum::<f64>() / nf,
        mean_p90_deg: ok.iter().map(|r| r.p90_deg).sum::<f64>() / nf,
        coverage_p90: ok.iter().filter(|r| r.err_deg.abs() <= r.p90_deg).count() as f64 / nf,
        limit_deg: limit,
        limit_white_deg: white,
        efficiency: limit / rms,
        wall_ms_per_measurement: ok.iter().map(|r| r.wall_s).sum::<f64>() / nf * 1e3,
        first_failure: failures.first().map(|s| s.1.clone()),
        dwell_s,
        device_time_s: ok.iter().map(|r| r.device_s).sum::<f64>() / nf,
        device_time_p90_s: {
            let mut t: Vec<f64> = ok.iter().map(|r| r.device_s).collect();
            t.sort_by(f64::total_cmp);
            p90_of_sorted(&t)
        },
        device_time_max_s: ok.iter().map(|r| r.device_s).fold(f64::NAN, f64::max),
        within_target: plan.target.map(|(t, conf)| {
            let bound = match conf {
                crate::solve::target::Confidence::P90 => t,
                crate::solve::target::Confidence::Sigma => t * crate::solve::P90_FACTOR,
            };
            ok.iter().filter(|r| r.err_deg.abs() <= bound).count() as f64 / nf
        }),
    })
}

/// The results as a table for people (angles in arcminutes).
pub fn table(rs: &[ConfigResult]) -> String {
    let target = rs.iter().any(|r| r.within_target.is_some());
    let mut s = String::from(
        "profile   lat°   scheme     drift     n  fail  rej  bias′ (±se)     rms′   p90|e|′  σ̄′    p90̄′   cover  limit′  effic  ms/meas  device min (mean/p90/max)",
    );
    s.push_str(if target { "  in target\n" } else { "\n" });
    for r in rs {
        s.push_str(&format!(
            "{:<9} {:>5.1}  {:<9} {:<6} {:>5} {:>4} {:>4}  {:>+6.2} (±{:.2})  {:>6.2}  {:>6.2}  {:>5.2}  {:>6.2}  {:>5.3}  {:>6.2}  {:>5.2}  {:>7.1}  {:>6.2} {:>6.2} {:>6.2}{}\n",
            r.profile,
            r.latitude_deg,
            r.scheme,
            format!("{:?}", r.drift).to_lowercase(),
            r.n,
            r.failures,
            r.rejected,
            r.bias_deg * 60.0,
            r.bias_se_deg * 60.0,
            r.rms_deg * 60.0,
            r.p90_abs_deg * 60.0,
            r.mean_sigma_deg * 60.0,
            r.mean_p90_deg * 60.0,
            r.coverage_p90,
            r.limit_deg * 60.0,
            r.efficiency,
            r.wall_ms_per_measurement,
            r.device_time_s / 60.0,
            r.device_time_p90_s / 60.0,
            r.device_time_max_s / 60.0,
            r.within_target.map_or(String::new(), |w| format!("  {w:>9.3}")),
        ));
    }
    s.trim_end().to_string()
}

/// The results stacked for a narrow terminal: each configuration in four lines
/// of at most 80 characters, the same figures as [`table`].
pub fn table_narrow(rs: &[ConfigResult]) -> String {
    let mut s = String::new();
    for r in rs {
        s.push_str(&format!(
            "{} {:.1}° {} {}: n {}, failed {}, refused {}\n",
            r.profile,
            r.latitude_deg,
            r.scheme,
            format!("{:?}", r.drift).to_lowercase(),
            r.n,
            r.failures,
            r.rejected
        ));
        s.push_str(&format!(
            "  error  bias {:+.2}′ (±{:.2}), rms {:.2}′, p90 of |e| {:.2}′\n",
            r.bias_deg * 60.0,
            r.bias_se_deg * 60.0,
            r.rms_deg * 60.0,
            r.p90_abs_deg * 60.0
        ));
        s.push_str(&format!(
            "  bar    mean σ {:.2}′, mean p90 {:.2}′, coverage {:.3}{}\n",
            r.mean_sigma_deg * 60.0,
            r.mean_p90_deg * 60.0,
            r.coverage_p90,
            r.within_target.map_or(String::new(), |w| format!(", in target {w:.3}")),
        ));
        s.push_str(&format!(
            "  limit  {:.2}′ (efficiency {:.2}); {:.1} ms each; device {:.2} / {:.2} / {:.2} min\n",
            r.limit_deg * 60.0,
            r.efficiency,
            r.wall_ms_per_measurement,
            r.device_time_s / 60.0,
            r.device_time_p90_s / 60.0,
            r.device_time_max_s / 60.0,
        ));
    }
    s.push_str("(device time mean / p90 / max; arcminutes, 1σ unless p90)");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(fault: &str, target: Option<f64>, bytes: bool) -> (Config, Plan) {
        let cfg = Config {
            profile: "dup4".into(),
            lat: Latitude::from_deg(55.7).unwrap(),
            scheme: Scheme::Classic,
            drift: Drift::Walk,
        };
        let plan = Plan {
            configs: vec![cfg.clone()],
            n: 1,
            seed: 7,
            dwell_s: 40.0,
            threads: 1,
            fault: fault.into(),
            lat_error_deg: 0.0,
            lat_auto: false,
            target: target.map(|t| (t, crate::solve::target::Confidence::P90)),
            host_profile: None,
            timing: Timing::fast(5.0),
            bytes,
            field: crate::field::Field::vehicle(),
            lon: None,
        };
        (cfg, plan)
    }

    /// What a run gave, bit for bit (its wall time aside), or why it failed.
    fn outcome(fault: &str, target: Option<f64>, bytes: bool, k: usize) -> String {
        let (cfg, plan) = plan(fault, target, bytes);
        let job = plan.job_for(&cfg).expect("job");
        match one(&cfg, &plan, &job, k) {
            Ok(r) => format!(
                "{:?} {:?} {:?} {:?} {:?}",
                r.lat,
                r.err_deg.to_bits(),
                r.sigma_deg.to_bits(),
                r.p90_deg.to_bits(),
                r.device_s.to_bits()
            ),
            Err(e) => format!("failed: {e:?}"),
        }
    }

    #[test]
    fn messages_give_the_results_bytes_give_bit_for_bit() {
        // A plain run, a stop at a target (its dwells follow the data), a bump the
        // motion check rejects, a unit that is off for a while (requests unanswered
        // until it boots) and a stuck counter the self-checks reject.
        let cases: [(&str, Option<f64>); 5] = [
            ("", None),
            ("", Some(0.5)),
            ("bump_at=30,bump_az=0.05,bump_tilt=0.1", None),
            ("power_cycle_at=25", None),
            ("counter_stuck_at=20", None),
        ];
        let mut failed = 0;
        for (fault, target) in cases {
            for k in 0..2 {
                let bytes = outcome(fault, target, true, k);
                let messages = outcome(fault, target, false, k);
                assert_eq!(bytes, messages, "{fault} {target:?} run {k}");
                failed += usize::from(bytes.starts_with("failed"));
            }
        }
        // The faults did take effect: both ways failed the same runs, and not all.
        assert!((1..10).contains(&failed), "{failed} of 10 failed");
    }

    #[test]
    fn a_faulty_line_is_carried_as_bytes() {
        let line = |s: &str| {
            let sc = Scenario::parse(s).expect("scenario");
            SimTransport::new(&sc, 55.7).carrying_messages()
        };
        use crate::transport::Transport;
        assert!(line("seed=1").carries_messages());
        for faulty in
            ["ber=1e-5", "drop=0.001", "insert=0.001", "late=0.1", "lose=0.01", "speed=10"]
        {
            assert!(!line(faulty).carries_messages(), "{faulty}");
        }
    }
}
