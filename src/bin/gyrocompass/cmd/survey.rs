//! `gyrocompass survey`: a scripted field survey from a plan, with a crash-safe
//! journal; `survey report` prints a journal's statistics again.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::anyhow;
use clap::{Args as ClapArgs, Subcommand};

use gyrocompass::profile::Profile;
use gyrocompass::scheme::Scheme;
use gyrocompass::sequencer::{MeasureConfig, MeasureError};
use gyrocompass::solve::{self, SolveOptions};
use gyrocompass::transport::PortAddress;
use gyrocompass::units::{parse_duration_s, AngleUnit};

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass survey`.
#[derive(ClapArgs)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    /// The plan.
    pub plan: Option<PathBuf>,
    /// Do not wait for Enter between stations.
    #[arg(long)]
    pub non_interactive: bool,
    /// Latitude (and longitude) from a GNSS receiver: a serial port or file:LOG.
    #[arg(long, value_name = "PORT")]
    pub gnss: Option<String>,
    /// GNSS serial rate, baud.
    #[arg(long, default_value_t = 4800, value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
    pub gnss_baud: u32,
    /// Longest wait for a GNSS fix, s.
    #[arg(long, default_value_t = 120.0)]
    pub gnss_timeout: f64,
    #[command(subcommand)]
    pub report: Option<SurveyCmd>,
}

/// `survey report`.
#[derive(Subcommand)]
pub enum SurveyCmd {
    /// Print a journal's statistics again.
    Report {
        /// The journal.
        journal: PathBuf,
        /// JSON on stdout.
        #[arg(long, conflicts_with = "csv")]
        json: bool,
        /// CSV on stdout.
        #[arg(long)]
        csv: bool,
        /// Units.
        #[arg(long, value_delimiter = ',', default_values = ["deg", "dms"], value_parser = parse_unit)]
        units: Vec<AngleUnit>,
    },
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    match a {
        Args { report: Some(SurveyCmd::Report { journal, json, csv, units }), .. } => {
            report(&journal, json, csv, &units)
        }
        Args { plan: None, .. } => {
            Err(usage("give a plan (gyrocompass survey PLAN.toml) or `survey report JOURNAL`"))
        }
        Args { plan: Some(plan), non_interactive, gnss, gnss_baud, gnss_timeout, report: None } => {
            survey_run(&plan, non_interactive, gnss.as_deref(), gnss_baud, gnss_timeout)
        }
    }
}

fn report(
    journal: &std::path::Path,
    json: bool,
    csv: bool,
    units: &[AngleUnit],
) -> anyhow::Result<()> {
    use gyrocompass::survey;
    let j = survey::read_journal(journal, false).map_err(|e| anyhow!(CaptureFailure(e)))?;
    for (l, why) in &j.bad_lines {
        eprintln!("warning: journal line {l}: {why}");
    }
    if j.entries.is_empty() {
        return Err(anyhow!(CaptureFailure(format!("{}: no survey entries", journal.display()))));
    }
    let st = survey::stats(&j.entries);
    if json {
        print_stdout(&serde_json::to_string_pretty(&serde_json::json!({"stations": st}))?);
    } else if csv {
        print!("{}", survey::report_csv(&st));
    } else {
        print_stdout(&survey::report_text(&st, units));
    }
    Ok(())
}

fn survey_run(
    plan_path: &std::path::Path,
    non_interactive: bool,
    gnss: Option<&str>,
    gnss_baud: u32,
    gnss_timeout: f64,
) -> anyhow::Result<()> {
    use gyrocompass::survey::{self, Position};
    if !(gnss_timeout.is_finite() && (0.1..=86_400.0).contains(&gnss_timeout)) {
        return Err(usage(format!("--gnss-timeout {gnss_timeout}: 0.1 s to 24 h")));
    }
    let plan = survey::load_plan(plan_path).map_err(usage)?;
    let base_port: PortAddress =
        plan.port.parse().map_err(|e| usage(format!("plan `port`: {e}")))?;
    let scheme = Scheme::parse(plan.scheme.as_deref().unwrap_or("classic")).map_err(usage)?;
    let dwell_s = parse_duration_s(plan.dwell.as_deref().unwrap_or("230s")).map_err(usage)?;
    let preliminary_s =
        parse_duration_s(plan.preliminary.as_deref().unwrap_or("10s")).map_err(usage)?;
    let profile = Profile::by_name(plan.profile.as_deref().unwrap_or("dup4")).map_err(usage)?;
    let grid = plan.grid.unwrap_or(gyrocompass::geodesy::Grid::Utm);
    let units = plan.units.clone().unwrap_or_else(|| vec![AngleUnit::Deg, AngleUnit::Dms]);
    for s in &plan.station {
        if s.lat.is_none() && gnss.is_none() {
            return Err(usage(format!(
                "station `{}` has no lat and no --gnss receiver is given",
                s.id
            )));
        }
    }
    let on_failure =
        survey::OnFailure::parse(plan.on_failure.as_deref().unwrap_or("stop")).map_err(usage)?;
    let jpath = survey::journal_path(&plan, plan_path);
    // Opened and locked before anything is measured: a bad journal costs nothing,
    // and a second survey of it refuses at once.
    let mut jfile = survey::open_journal(&jpath, plan_path).map_err(usage)?;
    let journal = survey::read_journal(&jpath, true).map_err(|e| anyhow!(CaptureFailure(e)))?;
    for (l, why) in &journal.bad_lines {
        eprintln!("warning: journal {} line {l}: {why}", jpath.display());
    }
    if let Some(p) = &journal.torn_saved_to {
        eprintln!("warning: the torn line was moved to {}", p.display());
    }
    let done: std::collections::HashSet<(String, u32)> =
        journal.entries.iter().map(|e| (e.station.clone(), e.repeat)).collect();
    if !done.is_empty() {
        eprintln!("resuming: {} measurements already in {}", done.len(), jpath.display());
    }
    let interactive = !non_interactive && std::io::stdin().is_terminal();
    let mut measured_any = false;
    let mut skipped = 0usize;
    for (si, st) in plan.station.iter().enumerate() {
        let todo: Vec<u32> =
            (1..=st.repeats).filter(|r| !done.contains(&(st.id.clone(), *r))).collect();
        if todo.is_empty() {
            continue;
        }
        if interactive && measured_any {
            eprint!(
                "set up at station {} ({}), then press Enter: ",
                st.id,
                st.note.clone().unwrap_or_default()
            );
            let mut line = String::new();
            std::io::stdin().read_line(&mut line)?;
        }
        let position = match gnss {
            Some(g) => {
                let mut r = gyrocompass::gnss::open(g, gnss_baud)
                    .map_err(|e| anyhow!(DeviceFailure(e.to_string())))?;
                let f = gyrocompass::gnss::wait_for_fix(
                    &mut r,
                    g,
                    &gyrocompass::gnss::FixPolicy::default(),
                    std::time::Duration::from_secs_f64(gnss_timeout.max(0.1)),
                )
                .map_err(|e| anyhow!(DeviceFailure(e.to_string())))?;
                solve::check_latitude_deg(f.lat_deg)
                    .map_err(|e| anyhow!(QualityFailure(e.to_string())))?;
                Position {
                    lat_deg: f.lat_deg,
                    lat_sigma_arcsec: Some(f.lat_sigma_arcsec),
                    lon_deg: Some(f.lon_deg),
                    height_m: f.height_m,
                    source: format!(
                        "gnss {} ({}, {} satellites, HDOP {:?}): {}",
                        g,
                        f.quality,
                        f.satellites.unwrap_or(0),
                        f.hdop,
                        f.source
                    ),
                }
            }
            None => Position {
                lat_deg: st.lat.expect("checked"),
                lat_sigma_arcsec: st.lat_sigma_arcsec,
                lon_deg: st.lon,
                height_m: st.height,
                source: "plan".into(),
            },
        };
        for r in todo {
            let mut prof = profile.clone();
            if let Some(s) = position.lat_sigma_arcsec {
                prof.set("lat_sigma_arcsec", s).map_err(usage)?;
            }
            // A simulated unit gets its own seed per station and repeat, as a real
            // setup gets its own noise.
            let port = match &base_port {
                PortAddress::Sim(sc) => {
                    let mut sc = sc.clone();
                    sc.seed = sc.seed.wrapping_mul(1000).wrapping_add(si as u64 * 10 + r as u64);
                    PortAddress::Sim(sc)
                }
                other => other.clone(),
            };
            let cfg = MeasureConfig {
                lat_deg: position.lat_deg,
                lat_auto: false,
                scheme,
                preliminary_s,
                dwell_s,
                profile: prof,
                solve: SolveOptions::default(),
                retry_on_motion: plan.retry_on_motion.unwrap_or(0),
                return_home: true,
            };
            eprintln!("station {} repeat {r} of {}: measuring", st.id, st.repeats);
            let pa = PortArgs {
                port: port.clone(),
                baud: plan.baud.unwrap_or(115_200),
                address: 1,
                device_speed: 1.0,
                record: None,
                force: false,
            };
            let mut attempts = 0;
            let m = loop {
                let mut dev = open_device(&pa, position.lat_deg, "survey")?;
                let res = gyrocompass::sequencer::Sequencer::new(&mut dev, cfg.clone())
                    .run(&port.to_string(), &mut gyrocompass::sequencer::NoProgress);
                let e = match res {
                    Ok(m) => break Some(m),
                    Err(e @ MeasureError::Interrupted(_)) => {
                        return Err(anyhow!(Interrupted(format!(
                            "station {} repeat {r}: {e}; run the survey again to resume",
                            st.id
                        ))));
                    }
                    Err(e) => e,
                };
                let msg = format!("station {} repeat {r}: {e}", st.id);
                let (err, code) = if e.is_quality() {
                    (anyhow!(QualityFailure(msg.clone())), EXIT_QUALITY)
                } else {
                    (anyhow!(DeviceFailure(msg.clone())), EXIT_DEVICE)
                };
                attempts += 1;
                let failure = survey::Failure {
                    schema: survey::FAILURE_SCHEMA.into(),
                    id: format!("{}#{r}@{}", st.id, now_utc()),
                    station: st.id.clone(),
                    repeat: r,
                    error: e.to_string(),
                    exit_code: code,
                    time_utc: now_utc(),
                };
                survey::append(&mut jfile, &jpath, &failure)
                    .map_err(|e| anyhow!(OutputFailure(e)))?;
                match on_failure {
                    survey::OnFailure::Skip => {
                        eprintln!("warning: {msg}; recorded as failed, going on");
                        skipped += 1;
                        break None;
                    }
                    survey::OnFailure::Retry(n) if attempts <= n => {
                        eprintln!("warning: {msg}; measuring again ({attempts} of {n})");
                    }
                    _ => return Err(err),
                }
            };
            let Some(m) = m else { continue };
            let e = survey::entry(st, r, position.clone(), grid, m);
            if let Err(err) = survey::append(&mut jfile, &jpath, &e) {
                // The measurement is not lost: it goes to stdout.
                print_stdout(&serde_json::to_string(&e)?);
                return Err(anyhow!(OutputFailure(format!(
                    "{err}; the measurement of station {} repeat {r} is on stdout",
                    st.id
                ))));
            }
            measured_any = true;
        }
    }
    let j = survey::read_journal(&jpath, false).map_err(|e| anyhow!(CaptureFailure(e)))?;
    print_stdout(&survey::report_text(&survey::stats(&j.entries), &units));
    if skipped > 0 {
        return Err(anyhow!(QualityFailure(format!(
            "{skipped} measurement(s) failed and were skipped (on_failure = \"skip\"); each is recorded in {}",
            jpath.display()
        ))));
    }
    Ok(())
}

/// Now, UTC, RFC 3339.
fn now_utc() -> String {
    time::OffsetDateTime::now_utc()
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_default()
}
