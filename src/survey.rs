//! Scripted field surveys: a plan of stations, a crash-safe journal, resumption,
//! statistics per station, grid bearings (`docs/survey.md`).

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub mod run;

pub use run::{Hooks, Outcome, RunError, RunOptions};

use crate::geodesy::{to_grid, Grid, GridPoint};
use crate::report::Measurement;
use crate::units::{wrap_deg_360, AngleUnit};

/// Schema tag of a journal line.
pub const ENTRY_SCHEMA: &str = "gyrocompass/survey-entry/v1";
/// Schema tag of a journal line that records a failed measurement.
pub const FAILURE_SCHEMA: &str = "gyrocompass/survey-failure/v1";
/// Largest journal line, bytes (a 16-position measurement is about 20 KB).
pub const MAX_JOURNAL_LINE: usize = 1 << 20;
/// Largest journal, bytes.
pub const MAX_JOURNAL_BYTES: u64 = 1 << 30;

/// What a survey does when a measurement fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnFailure {
    /// Stop the survey (the failure is in the journal).
    Stop,
    /// Record the failure and go on to the next measurement.
    Skip,
    /// Measure again up to N times, then stop.
    Retry(u32),
}

impl OnFailure {
    /// Parse `stop`, `skip`, `retry:N`.
    pub fn parse(s: &str) -> Result<OnFailure, String> {
        match s {
            "stop" => Ok(OnFailure::Stop),
            "skip" => Ok(OnFailure::Skip),
            _ => s
                .strip_prefix("retry:")
                .and_then(|n| n.parse::<u32>().ok())
                .filter(|n| (1..=10).contains(n))
                .map(OnFailure::Retry)
                .ok_or_else(|| format!("on_failure `{s}`: stop, skip or retry:N (N = 1–10)")),
        }
    }
}

/// A failed measurement, as the journal records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// [`FAILURE_SCHEMA`].
    pub schema: String,
    /// Unique id of the attempt.
    pub id: String,
    /// Station id.
    pub station: String,
    /// Repeat number, from 1.
    pub repeat: u32,
    /// What failed.
    pub error: String,
    /// The exit code the failure would have had.
    pub exit_code: u8,
    /// When, UTC.
    pub time_utc: String,
}

/// A survey plan (TOML).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// The unit's port (as `--port`).
    pub port: String,
    /// Scheme (default classic).
    #[serde(default)]
    pub scheme: Option<String>,
    /// "+" dwell (default 230s).
    #[serde(default)]
    pub dwell: Option<String>,
    /// Each preliminary dwell (default 10s).
    #[serde(default)]
    pub preliminary: Option<String>,
    /// Instrument profile (default dup4).
    #[serde(default)]
    pub profile: Option<String>,
    /// Journal path, relative to the plan (default: the plan's name with `.jsonl`).
    #[serde(default)]
    pub journal: Option<String>,
    /// Grid for bearings (default utm).
    #[serde(default)]
    pub grid: Option<Grid>,
    /// Units of the report (default deg, dms).
    #[serde(default)]
    pub units: Option<Vec<AngleUnit>>,
    /// Serial rate (default 115200).
    #[serde(default)]
    pub baud: Option<u32>,
    /// Dwell repeats after motion (default 0).
    #[serde(default)]
    pub retry_on_motion: Option<u32>,
    /// What a failed measurement does: `stop` (default), `skip`, `retry:N`.
    pub on_failure: Option<String>,
    /// The stations, in order.
    pub station: Vec<Station>,
}

/// One station of a plan.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Station {
    /// Station id.
    pub id: String,
    /// Latitude, degrees (or from `--gnss`).
    #[serde(default)]
    pub lat: Option<f64>,
    /// Latitude 1σ, arcsec (default: the profile's).
    #[serde(default)]
    pub lat_sigma_arcsec: Option<f64>,
    /// Longitude, degrees (for the grid bearing).
    #[serde(default)]
    pub lon: Option<f64>,
    /// Height, m.
    #[serde(default)]
    pub height: Option<f64>,
    /// Measurements at this station (default 1).
    #[serde(default = "one")]
    pub repeats: u32,
    /// Target the reference axis points at.
    #[serde(default)]
    pub target: Option<String>,
    /// Known true azimuth of the target, degrees (a baseline: gives the instrument constant).
    #[serde(default)]
    pub known_azimuth: Option<f64>,
    /// A note.
    #[serde(default)]
    pub note: Option<String>,
}

fn one() -> u32 {
    1
}

/// Where a measurement was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Position {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Latitude 1σ, arcsec.
    pub lat_sigma_arcsec: Option<f64>,
    /// Longitude, degrees.
    pub lon_deg: Option<f64>,
    /// Height, m.
    pub height_m: Option<f64>,
    /// `plan`, or the GNSS receiver and its sentence.
    pub source: String,
}

/// One journal line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// [`ENTRY_SCHEMA`].
    pub schema: String,
    /// Unique id of this measurement: station, repeat and the run's start time.
    /// Journals written before it existed have none; (station, repeat) stands in.
    #[serde(default)]
    pub id: String,
    /// Station id.
    pub station: String,
    /// Repeat number, from 1.
    pub repeat: u32,
    /// Where.
    pub position: Position,
    /// Target.
    pub target: Option<String>,
    /// Known azimuth of the target, degrees.
    pub known_azimuth_deg: Option<f64>,
    /// Grid position and convergence, if the longitude is known.
    pub grid: Option<GridPoint>,
    /// Grid azimuth = true azimuth − convergence, degrees.
    pub grid_azimuth_deg: Option<f64>,
    /// The measurement.
    pub measurement: Measurement,
}

/// Largest plan file, bytes.
pub const MAX_PLAN_BYTES: u64 = 1 << 20;

/// Read a plan (at most [`MAX_PLAN_BYTES`]).
pub fn load_plan(path: &Path) -> Result<Plan, String> {
    use std::io::Read;
    let f = std::fs::File::open(path)
        .map_err(|e| format!("cannot read plan {}: {e}", path.display()))?;
    if !f.metadata().map(|m| m.is_file()).unwrap_or(false) {
        return Err(format!("plan {}: not a regular file", path.display()));
    }
    let mut text = String::new();
    f.take(MAX_PLAN_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| format!("cannot read plan {}: {e}", path.display()))?;
    if text.len() as u64 > MAX_PLAN_BYTES {
        return Err(format!("plan {}: larger than {MAX_PLAN_BYTES} bytes", path.display()));
    }
    parse_plan(&text).map_err(|e| format!("plan {}: {e}", path.display()))
}

/// Parse and check a plan's text: every value in its range.
pub fn parse_plan(text: &str) -> Result<Plan, String> {
    let plan: Plan = toml::from_str(text).map_err(|e| e.to_string())?;

    if plan.station.is_empty() {
        return Err("no [[station]]".into());
    }
    if let Some(f) = &plan.on_failure {
        OnFailure::parse(f)?;
    }
    let mut ids = std::collections::HashSet::new();
    for s in &plan.station {
        if !ids.insert(&s.id) {
            return Err(format!("station `{}` appears twice", s.id));
        }
        if s.repeats == 0 || s.repeats > 100 {
            return Err(format!("station `{}`: repeats {} is not 1–100", s.id, s.repeats));
        }
        if let Some(l) = s.lat {
            crate::solve::check_latitude_deg(l).map_err(|e| format!("station `{}`: {e}", s.id))?;
        }
        if let Some(l) = s.lon {
            if !(l.is_finite() && l.abs() <= 180.0) {
                return Err(format!("station `{}`: longitude {l} is not −180…180", s.id));
            }
        }
        for (k, v, lo, hi) in [
            ("lat_sigma_arcsec", s.lat_sigma_arcsec, 0.0, 1e6),
            ("height", s.height, -12_000.0, 10_000.0),
            ("known_azimuth", s.known_azimuth, -360.0, 720.0),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (lo..=hi).contains(&v)) {
                    return Err(format!("station `{}`: {k} = {v} is outside {lo}…{hi}", s.id));
                }
            }
        }
        if s.id.is_empty() || s.id.len() > 100 || s.id.chars().any(char::is_control) {
            return Err(format!(
                "station id `{}`: 1–100 printable characters",
                s.id.escape_debug()
            ));
        }
    }
    if let Some(b) = plan.baud {
        if !(300..=4_000_000).contains(&b) {
            return Err(format!("baud {b} is outside 300…4000000"));
        }
    }
    if plan.retry_on_motion.is_some_and(|r| r > 10) {
        return Err("retry_on_motion: at most 10".into());
    }
    for (k, v) in [("dwell", &plan.dwell), ("preliminary", &plan.preliminary)] {
        if let Some(v) = v {
            crate::units::parse_duration_s(v).map_err(|e| format!("{k}: {e}"))?;
        }
    }
    if plan.station.len() > 10_000 {
        return Err(format!("{} stations: at most 10000", plan.station.len()));
    }
    Ok(plan)
}

/// The journal path of a plan.
pub fn journal_path(plan: &Plan, plan_path: &Path) -> PathBuf {
    let base = plan_path.parent().unwrap_or(Path::new("."));
    match &plan.journal {
        Some(j) => base.join(j),
        None => plan_path.with_extension("jsonl"),
    }
}

/// What a journal holds.
#[derive(Debug, Default)]
pub struct Journal {
    /// The trusted entries, each once.
    pub entries: Vec<Entry>,
    /// Failed measurements recorded.
    pub failures: Vec<Failure>,
    /// Lines that are not entries: (line number, why); never trusted.
    pub bad_lines: Vec<(usize, String)>,
    /// A torn last line (a power cut mid-write), moved aside to this file.
    pub torn_saved_to: Option<PathBuf>,
}

/// Read a journal; a torn last line (no newline) is moved to `JOURNAL.torn` and cut
/// off so that appending goes on cleanly. Nothing is deleted.
pub fn read_journal(path: &Path, repair: bool) -> Result<Journal, String> {
    use std::io::Read;
    let mut j = Journal::default();
    let f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(j),
        Err(e) => return Err(format!("cannot read journal {}: {e}", path.display())),
    };
    match f.metadata() {
        Ok(m) if m.is_file() => {}
        _ => return Err(format!("journal {}: not a regular file", path.display())),
    }
    let mut bytes = vec![];
    f.take(MAX_JOURNAL_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read journal {}: {e}", path.display()))?;
    if bytes.len() as u64 > MAX_JOURNAL_BYTES {
        return Err(format!("journal {}: larger than {MAX_JOURNAL_BYTES} bytes", path.display()));
    }
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None => 0,
    };
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    let mut take = |j: &mut Journal, lineno: usize, line: &[u8]| -> Result<(), String> {
        if line.len() > MAX_JOURNAL_LINE {
            return Err(format!("line of {} bytes (at most {MAX_JOURNAL_LINE})", line.len()));
        }
        let text = std::str::from_utf8(line).map_err(|e| {
            format!("not UTF-8 text at byte {} of the line: not trusted", e.valid_up_to())
        })?;
        let text = text.strip_suffix('\r').unwrap_or(text);
        if text.trim().is_empty() {
            return Ok(());
        }
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format!("not trusted: {e}"))?;
        match v.get("schema").and_then(|s| s.as_str()) {
            Some(ENTRY_SCHEMA) => {
                let e: Entry =
                    serde_json::from_value(v).map_err(|e| format!("not trusted: {e}"))?;
                let key = if e.id.is_empty() {
                    format!("{}#{}", e.station, e.repeat)
                } else {
                    e.id.clone()
                };
                let pair = format!("{}#{}", e.station, e.repeat);
                if let Some(first) = seen.get(&key).or_else(|| seen.get(&pair)) {
                    return Err(format!(
                        "a duplicate of line {first} (station {} repeat {}): counted once",
                        e.station, e.repeat
                    ));
                }
                seen.insert(key, lineno);
                seen.insert(pair, lineno);
                j.entries.push(e);
                Ok(())
            }
            Some(FAILURE_SCHEMA) => {
                let f: Failure =
                    serde_json::from_value(v).map_err(|e| format!("not trusted: {e}"))?;
                j.failures.push(f);
                Ok(())
            }
            _ => Err("not a survey entry".into()),
        }
    };
    for (i, line) in bytes[..complete].split(|&b| b == b'\n').enumerate() {
        if let Err(why) = take(&mut j, i + 1, line) {
            j.bad_lines.push((i + 1, why));
        }
    }
    if complete < bytes.len() {
        let lineno = bytes[..complete].iter().filter(|&&b| b == b'\n').count() + 1;
        torn_tail(&mut j, path, &bytes[complete..], lineno, complete, repair, &mut take)?;
    }
    Ok(j)
}

/// Judges one journal line (line number, bytes) into the journal.
type LineReader<'a> = dyn FnMut(&mut Journal, usize, &[u8]) -> Result<(), String> + 'a;

/// The last line of a journal, without its newline: kept if it is a whole record
/// (its newline written back in `repair`), else reported and (in `repair`) moved to
/// `JOURNAL.torn` and cut off.
fn torn_tail(
    j: &mut Journal,
    path: &Path,
    torn: &[u8],
    lineno: usize,
    complete: usize,
    repair: bool,
    take: &mut LineReader<'_>,
) -> Result<(), String> {
    // A record whose newline alone was lost is whole: it is kept.
    let before = j.entries.len() + j.failures.len();
    let kept = take(j, lineno, torn).is_ok() && j.entries.len() + j.failures.len() > before;
    if kept {
        j.bad_lines.push((lineno, "a complete record without its newline: kept".into()));
        if repair {
            let mut f = OpenOptions::new().append(true).open(path).map_err(|e| e.to_string())?;
            f.write_all(b"\n").and_then(|_| f.sync_all()).map_err(|e| e.to_string())?;
        }
    } else {
        j.bad_lines.push((
            lineno,
            format!("torn line of {} bytes (a power cut mid-write): not trusted", torn.len()),
        ));
        if repair {
            let aside = path.with_extension("torn");
            let mut f =
                OpenOptions::new().create(true).append(true).open(&aside).map_err(|e| {
                    format!("cannot save the torn line to {}: {e}", aside.display())
                })?;
            f.write_all(torn)
                .and_then(|_| f.write_all(b"\n"))
                .and_then(|_| f.sync_all())
                .map_err(|e| e.to_string())?;
            let f = OpenOptions::new().write(true).open(path).map_err(|e| e.to_string())?;
            f.set_len(complete as u64).and_then(|_| f.sync_all()).map_err(|e| e.to_string())?;
            j.torn_saved_to = Some(aside);
        }
    }
    Ok(())
}

/// Append one record (an entry or a failure) to the journal, held open and locked
/// by this survey, in one write, synced to disk before returning.
pub fn append<T: Serialize>(
    journal: &mut std::fs::File,
    path: &Path,
    record: &T,
) -> Result<String, String> {
    let line = serde_json::to_string(record).map_err(|e| e.to_string())?;
    crate::durable::write_record(journal, &line)
        .map_err(|err| format!("cannot append to journal {}: {err}", path.display()))?;
    Ok(line)
}

/// Open the journal for this survey: appended to, and locked for the survey's
/// whole run so a second survey of the same journal refuses at once.
pub fn open_journal(path: &Path, plan_path: &Path) -> Result<std::fs::File, String> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    if same(path, plan_path) {
        return Err(format!(
            "the journal {} is the plan itself: name another file",
            path.display()
        ));
    }
    if path.exists() && !path.is_file() {
        return Err(format!("journal {}: not a regular file", path.display()));
    }
    let f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("journal {}: {e}", path.display()))?;
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => Err(format!(
            "journal {} is in use by another survey: wait for it to finish",
            path.display()
        )),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(format!("journal {}: cannot lock it: {e}", path.display()))
        }
    }
}

/// Statistics of one station.
#[derive(Debug, Clone, Serialize)]
pub struct StationStats {
    /// Station id.
    pub station: String,
    /// Measurements.
    pub n: usize,
    /// Repeats flagged as outliers (left out of the mean).
    pub outliers: Vec<u32>,
    /// Circular mean of the true azimuths (outliers left out), degrees.
    pub mean_azimuth_deg: f64,
    /// Sample standard deviation about the mean, degrees (n ≥ 2).
    pub sd_deg: Option<f64>,
    /// Standard error of the mean, degrees: sd/√n, or the mean reported σ/√n for one value.
    pub se_deg: f64,
    /// Mean reported 1σ of the measurements, degrees.
    pub mean_reported_sigma_deg: f64,
    /// Grid position and convergence.
    pub grid: Option<GridPoint>,
    /// Mean grid azimuth, degrees.
    pub mean_grid_azimuth_deg: Option<f64>,
    /// Target.
    pub target: Option<String>,
    /// Known azimuth of the target, degrees.
    pub known_azimuth_deg: Option<f64>,
    /// Instrument constant: known − measured mean, degrees, and its standard error.
    pub instrument_constant_deg: Option<f64>,
}

/// Outlier rule: a repeat is flagged if it differs from the circular median of the
/// station's other repeats by more than 3 times its own reported 1σ combined with
/// their scatter (only with 3 or more repeats).
pub const OUTLIER_SIGMAS: f64 = 3.0;

fn circ_mean(a: &[f64]) -> f64 {
    let (s, c) =
        a.iter().fold((0.0, 0.0), |(s, c), x| (s + x.to_radians().sin(), c + x.to_radians().cos()));
    wrap_deg_360(s.atan2(c).to_degrees())
}

fn d(a: f64, b: f64) -> f64 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}

/// Statistics of every station in the journal, in journal order.
pub fn stats(entries: &[Entry]) -> Vec<StationStats> {
    let mut order: Vec<String> = vec![];
    for e in entries {
        if !order.contains(&e.station) {
            order.push(e.station.clone());
        }
    }
    order
        .iter()
        .map(|id| {
            let es: Vec<&Entry> = entries.iter().filter(|e| &e.station == id).collect();
            let az: Vec<f64> = es.iter().map(|e| e.measurement.azimuth.deg).collect();
            let sig: Vec<f64> = es.iter().map(|e| e.measurement.azimuth.sigma_deg).collect();
            let mut outliers = vec![];
            if es.len() >= 3 {
                for i in 0..es.len() {
                    let others: Vec<f64> =
                        az.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, a)| *a).collect();
                    let m = circ_mean(&others);
                    let mut dev: Vec<f64> = others.iter().map(|a| d(*a, m)).collect();
                    dev.sort_by(f64::total_cmp);
                    let med = wrap_deg_360(m + dev[dev.len() / 2]);
                    let spread = (dev.iter().map(|x| x * x).sum::<f64>()
                        / (dev.len() as f64 - 1.0).max(1.0))
                    .sqrt();
                    if d(az[i], med).abs()
                        > OUTLIER_SIGMAS * (sig[i].powi(2) + spread.powi(2)).sqrt()
                    {
                        outliers.push(es[i].repeat);
                    }
                }
            }
            let kept: Vec<usize> =
                (0..es.len()).filter(|i| !outliers.contains(&es[*i].repeat)).collect();
            let ka: Vec<f64> = kept.iter().map(|&i| az[i]).collect();
            let mean = circ_mean(&ka);
            let n = ka.len();
            let sd = (n >= 2).then(|| {
                (ka.iter().map(|a| d(*a, mean).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt()
            });
            let mean_sig = kept.iter().map(|&i| sig[i]).sum::<f64>() / n.max(1) as f64;
            let se = sd.unwrap_or(mean_sig) / (n.max(1) as f64).sqrt();
            let first = es[0];
            let grid = first.grid.clone();
            let known = first.known_azimuth_deg;
            StationStats {
                station: id.clone(),
                n: es.len(),
                outliers,
                mean_azimuth_deg: mean,
                sd_deg: sd,
                se_deg: se,
                mean_reported_sigma_deg: mean_sig,
                mean_grid_azimuth_deg: grid
                    .as_ref()
                    .map(|g| wrap_deg_360(mean - g.convergence_deg)),
                grid,
                target: first.target.clone(),
                known_azimuth_deg: known,
                instrument_constant_deg: known.map(|k| d(k, mean)),
            }
        })
        .collect()
}

/// The statistics as a table for people.
pub fn report_text(st: &[StationStats], units: &[AngleUnit]) -> String {
    let mut s = String::new();
    for x in st {
        let f = |deg: f64| units.iter().map(|u| u.format(deg)).collect::<Vec<_>>().join("  ");
        s.push_str(&format!(
            "station {}  n = {}{}\n  true azimuth  {}\n  σ (scatter) {}  s.e. {:.2}′  mean reported σ {:.2}′\n",
            x.station,
            x.n,
            if x.outliers.is_empty() { String::new() } else { format!("  outliers: repeats {:?}", x.outliers) },
            f(x.mean_azimuth_deg),
            x.sd_deg.map(|v| format!("{:.2}′", v * 60.0)).unwrap_or_else(|| "–".into()),
            x.se_deg * 60.0,
            x.mean_reported_sigma_deg * 60.0,
        ));
        if let (Some(g), Some(ga)) = (&x.grid, x.mean_grid_azimuth_deg) {
            s.push_str(&format!(
                "  grid azimuth  {}  ({:?} zone {}, convergence {:+.6}°, E {:.3} m, N {:.3} m)\n",
                f(ga),
                g.grid,
                g.zone,
                g.convergence_deg,
                g.easting_m,
                g.northing_m
            ));
        }
        if let (Some(k), Some(c)) = (x.known_azimuth_deg, x.instrument_constant_deg) {
            s.push_str(&format!(
                "  baseline {} known {:.4}°: instrument constant {:+.2}′ ± {:.2}′ (s.e.)\n",
                x.target.clone().unwrap_or_default(),
                k,
                c * 60.0,
                x.se_deg * 60.0
            ));
        }
    }
    s.trim_end().to_string()
}

/// The statistics as CSV.
pub fn report_csv(st: &[StationStats]) -> String {
    let mut s = String::from(
        "station,n,outliers,mean_azimuth_deg,sd_deg,se_deg,mean_reported_sigma_deg,grid,zone,convergence_deg,easting_m,northing_m,mean_grid_azimuth_deg,known_azimuth_deg,instrument_constant_deg\n",
    );
    let o = |v: Option<f64>| v.map(|x| format!("{x:.9}")).unwrap_or_default();
    for x in st {
        s.push_str(&format!(
            "{},{},{},{:.9},{},{:.9},{:.9},{},{},{},{},{},{},{},{}\n",
            x.station,
            x.n,
            x.outliers.iter().map(|r| r.to_string()).collect::<Vec<_>>().join(" "),
            x.mean_azimuth_deg,
            o(x.sd_deg),
            x.se_deg,
            x.mean_reported_sigma_deg,
            x.grid.as_ref().map(|g| format!("{:?}", g.grid).to_lowercase()).unwrap_or_default(),
            x.grid.as_ref().map(|g| g.zone.to_string()).unwrap_or_default(),
            o(x.grid.as_ref().map(|g| g.convergence_deg)),
            o(x.grid.as_ref().map(|g| g.easting_m)),
            o(x.grid.as_ref().map(|g| g.northing_m)),
            o(x.mean_grid_azimuth_deg),
            o(x.known_azimuth_deg),
            o(x.instrument_constant_deg),
        ));
    }
    s
}

/// Build an entry from a measurement made at a station.
pub fn entry(
    station: &Station,
    repeat: u32,
    position: Position,
    grid: Grid,
    m: Measurement,
) -> Entry {
    let gp = position.lon_deg.and_then(|lon| to_grid(grid, position.lat_deg, lon).ok());
    Entry {
        schema: ENTRY_SCHEMA.into(),
        id: format!("{}#{repeat}@{}", station.id, m.started_utc),
        station: station.id.clone(),
        repeat,
        grid_azimuth_deg: gp.as_ref().map(|g| wrap_deg_360(m.azimuth.deg - g.convergence_deg)),
        grid: gp,
        position,
        target: station.target.clone(),
        known_azimuth_deg: station.known_azimuth,
        measurement: m,
    }
}
