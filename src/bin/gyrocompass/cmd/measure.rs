//! `gyrocompass measure`: azimuth, pitch and roll, with the error budget.

use std::path::PathBuf;

use clap::Args as ClapArgs;

use gyrocompass::job::{Job, JobSpec, Until};
use gyrocompass::scheme::Scheme;
use gyrocompass::solve::{Method, SolveOptions, TrendMode};
use gyrocompass::units::{format_duration, AngleUnit};

use crate::args::*;
use crate::exit::*;
use crate::output::*;
use crate::progress::ProgressBar;

/// Arguments of `gyrocompass measure`.
#[derive(ClapArgs, Clone)]
pub struct Args {
    /// Site latitude, degrees (north positive), |lat| ≤ 80; or auto:N / auto:S to
    /// measure it with the gyro (--scheme multi).
    #[arg(long, env = "GYROCOMPASS_LAT", allow_negative_numbers = true, value_parser = parse_latitude)]
    pub lat: LatArg,
    #[command(flatten)]
    pub site: FieldArgs,
    #[command(flatten)]
    pub port: PortArgs,
    /// classic ("+ −", the paper's), symmetric ("+ − − +"), multi (16 positions) or
    /// multi:N [default: symmetric with --field earth, the quickest run that checks
    /// its reversal (classic where --heading-check is 0 or a duration); else classic].
    #[arg(long, env = "GYROCOMPASS_SCHEME")]
    pub scheme: Option<String>,
    /// Each preliminary dwell (device time), e.g. 10s [default: 10s; 3s with
    /// --target or --max-time].
    #[arg(long = "preliminary", value_name = "DURATION", value_parser = parse_seconds)]
    pub preliminary_s: Option<f64>,
    /// The "+" dwell (device time), e.g. 230s or 4m; every scheme spends 2× this in total.
    #[arg(long = "dwell", value_name = "DURATION", default_value = "230s", value_parser = parse_seconds)]
    pub dwell_s: f64,
    #[command(flatten)]
    pub until: TargetArgs,
    /// Instrument profile for the a priori terms (default: dup4, or the simulated unit's).
    #[arg(long, env = "GYROCOMPASS_PROFILE")]
    pub profile: Option<String>,
    /// A profile file (TOML, as `characterise --profile-out` writes it) instead of a named profile.
    #[arg(long, value_name = "FILE")]
    pub profile_file: Option<std::path::PathBuf>,
    /// Override a profile parameter (KEY=VALUE, repeatable; keys in docs/error-budget.md).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_profile_set)]
    pub set: Vec<(String, f64)>,
    /// Azimuth formula.
    #[arg(long, default_value = "exact", value_parser = parse_method)]
    pub method: Method,
    /// Drift trend: auto (estimated where free), off, samples (from blocks inside each dwell).
    #[arg(long, default_value = "auto", value_parser = parse_trend)]
    pub trend: TrendMode,
    /// Repeat a dwell disturbed by motion up to N times.
    #[arg(long, default_value_t = 0)]
    pub retry_on_motion: u32,
    /// Output on stdout: auto (text on a terminal, JSON in a pipe or file), json, text.
    #[arg(long, value_enum, default_value = "auto")]
    pub format: Format,
    /// JSON on stdout (as --format json; the flag every other command takes).
    #[arg(long, conflicts_with = "format")]
    pub json: bool,
    /// Units of the azimuth in text output.
    #[arg(long, env = "GYROCOMPASS_UNITS", value_delimiter = ',', default_values = ["deg", "dms", "mil6000"], value_parser = parse_unit)]
    pub units: Vec<AngleUnit>,
    /// Append the JSON result line to this file (synced to disk before exit).
    #[arg(long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Leave the platform where it ends instead of returning to position 0.
    #[arg(long)]
    pub no_return: bool,
    /// Write the measurement's plot (measurement.svg: gyro, accelerometers, budget)
    /// into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Hand the result on as NMEA 0183 ($HEHDT and $PGYCA): serial:PATH[:BAUD],
    /// udp:HOST:PORT or file:PATH (docs/output.md)
    #[arg(long, value_name = "TARGET", value_parser = parse_nmea_target)]
    pub nmea_out: Option<gyrocompass::nmea_out::Target>,
}

/// Send a result's sentences; a failure is a warning (the result is on stdout).
pub fn send_nmea(t: &gyrocompass::nmea_out::Target, m: &gyrocompass::report::Measurement) {
    if let Err(e) = gyrocompass::nmea_out::send(t, &gyrocompass::nmea_out::sentences(m)) {
        say(format!("warning: --nmea-out: the result is on stdout, but it was not sent: {e}"));
    }
}

/// A measurement that ran, before it is printed.
pub struct Done {
    /// The result.
    pub m: gyrocompass::report::Measurement,
    /// Every dwell's trace.
    pub traces: Vec<gyrocompass::sequencer::DwellTrace>,
    capture_fault: Option<String>,
    out_file: Option<std::fs::File>,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Done { m, traces, capture_fault, mut out_file } = execute(&a)?;
    // The result reaches stdout first, whatever happens to the files after it.
    let line = serde_json::to_string(&m)?;
    match a.format.resolve(a.json) {
        Format::Text => print_stdout(&measurement_text(&m, &a.units)),
        _ => print_stdout(&line),
    }
    if let Some(t) = &a.nmea_out {
        send_nmea(t, &m);
    }
    if let (Some(f), Some(path)) = (out_file.as_mut(), &a.output) {
        let repaired = gyrocompass::durable::append_record(f, &line).map_err(|e| {
            fail(Class::Output, format!(
                "the result is on stdout, but it could not be appended to {} (the file is as it was): {e}",
                path.display()
            ))
        })?;
        if repaired {
            say(format!(
                "warning: {}: its last line had no newline (an append cut short by something else); this result starts a new line",
                path.display()
            ));
        }
    }
    if let Some(d) = &a.plot {
        let p = d.join("measurement.svg");
        let svg =
            gyrocompass::plot::measurement_svg(&m, &traces).map_err(|e| fail(Class::Output, e))?;
        gyrocompass::files::write_output(&p, svg.as_bytes(), true, &[])
            .map_err(|e| fail(Class::Output, format!("the result is on stdout, but {e}")))?;
    }
    if let (Some(f), Some(path)) = (capture_fault, &a.port.record) {
        return Err(fail(
            Class::Output,
            format!(
                "the result is on stdout, but the capture {} is incomplete: {f}",
                path.display()
            ),
        ));
    }
    Ok(())
}

/// The job `measure` runs, from its flags (and the simulated unit's profile when
/// no other is named).
pub fn job(a: &Args) -> anyhow::Result<Job> {
    let scheme = match &a.scheme {
        Some(s) => Scheme::parse(s).map_err(usage)?,
        None => Scheme::default_for(a.site.field, a.until.heading_check),
    };
    #[cfg(feature = "sim")]
    if a.lat.auto && a.port.port.scenario().is_some_and(|sc| sc.lat.is_none()) {
        return Err(usage(
            "--lat auto on the simulated unit: give the unit its own latitude, e.g. --port sim:lat=55.7",
        ));
    }
    #[cfg(feature = "sim")]
    let sim_profile = a.port.port.scenario().map(|s| s.profile.clone());
    #[cfg(not(feature = "sim"))]
    let sim_profile: Option<String> = None;
    let fallback = sim_profile.unwrap_or_else(|| "dup4".into());
    let mut profile = host_profile(a.profile.as_deref(), &fallback, a.profile_file.as_deref())?;
    apply_profile_sets(&mut profile, &a.set)?;
    Job::new(JobSpec {
        timing: a.until.timing(a.preliminary_s),
        until: a.until.until(a.dwell_s),
        solve: SolveOptions { method: a.method, trend: a.trend, ..SolveOptions::default() },
        retry_on_motion: a.retry_on_motion,
        return_home: !a.no_return,
        field: a.site.field(),
        ..JobSpec::new(a.site.site(a.lat.site()), scheme, profile)
    })
    .map_err(job_error)
}

/// What a target or a time limit planned, on stderr before the unit is touched.
fn say_plan(job: &Job) {
    let expected = job.expected_device_time_s();
    let Some(b) = job.a_priori() else { return };
    match job.until() {
        Until::Target { target_deg: t, confidence: conf, max_time_s } => {
            // A limit shorter than the plan's is taken, and said.
            if let Some(mt) = max_time_s.filter(|mt| *mt < expected) {
                say(format!(
                    "the plan for {} ≤ {:.2}′ takes {}, more than --max-time {mt}: the measurement stops there, and says so if the target is not reached by then",
                    conf.name(), t * 60.0, format_duration(expected), mt = format_duration(mt)
                ));
            }
            let how = if gyrocompass::sequencer::StopRule::applies_to(job.scheme()) {
                "the first fine dwell follows the noise it shows, and the last ends when the measurement's own bound reaches the target"
            } else if gyrocompass::sequencer::StopRule::balances(job.scheme()) {
                "the first fine dwell follows the noise it shows, and the dwells after it keep their proportions"
            } else {
                "this scheme runs the plan as it is (lengthening its last dwell would break its symmetry)"
            };
            say(format!(
                "plan: dwells of {} s for {} ≤ {:.2}′ (a priori {:.2}′; expected device time {:.1} min; the {} scheme, after two preliminary dwells of {} s); {how}",
                gyrocompass::units::format_dwell_s(job.dwell_s()),
                conf.name(),
                t * 60.0,
                conf.of(b) * 60.0,
                expected / 60.0,
                job.scheme().name(),
                gyrocompass::units::format_dwell_s(job.timing().preliminary_s),
            ));
        }
        Until::MaxTime { max_time_s } => say(format!(
            "dwell {} s fits {} of device time (a priori p90 {:.2}′)",
            gyrocompass::units::format_dwell_s(job.dwell_s()),
            format_duration(*max_time_s),
            b.p90_deg * 60.0
        )),
        Until::Dwell { .. } => {}
    }
}

/// Measure (or replay) and check, without printing.
pub fn execute(a: &Args) -> anyhow::Result<Done> {
    let job = job(a)?;
    say_plan(&job);
    let (preliminary_s, dwell_s) = (job.timing().preliminary_s, job.dwell_s());
    if let (Some(r), Some(o)) = (&a.port.record, &a.output) {
        let same = r == o
            || matches!((std::fs::canonicalize(r), std::fs::canonicalize(o)), (Ok(x), Ok(y)) if x == y);
        if same {
            return Err(usage(format!(
                "--record and --output both name {}: the capture and the results file must be two files",
                r.display()
            )));
        }
    }
    // Every output is opened before the unit is touched: a bad path costs nothing.
    let out_file = a.output.as_deref().map(|p| open_for_append(p, "--output")).transpose()?;
    if let Some(d) = &a.plot {
        plot_dir(d).map_err(usage)?;
    }
    let port = PortArgs {
        port: a.port.port.clone().in_field(job.field(), job.site().lon),
        ..a.port.clone()
    };
    let mut dev = open_device(&port, Some(a.lat.lat), "measure")?;
    let fine = gyrocompass::scheme::plan(job.scheme(), 0, dwell_s).len();
    let mut bar = ProgressBar::for_measurement(
        crate::output::bar_allowed(),
        2.0 * preliminary_s + 2.0 * dwell_s,
        fine,
    );
    let (result, capture_fault) =
        gyrocompass::sequencer::run_to_end(&mut dev, job, &a.port.port.to_string(), &mut bar);
    bar.finish();
    // The error carries its class (`MeasureError::class`, read by `exit::class_of`).
    let m = result?;
    Ok(Done { m, traces: std::mem::take(&mut bar.traces), capture_fault, out_file })
}
