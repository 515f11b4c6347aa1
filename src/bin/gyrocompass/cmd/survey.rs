//! `gyrocompass survey`: a scripted field survey from a plan, with a crash-safe
//! journal; `survey report` prints a journal's statistics again.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args as ClapArgs, Subcommand};

use gyrocompass::survey::{self, RunError, RunOptions};
use gyrocompass::transport::PortAddress;
use gyrocompass::units::AngleUnit;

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
    /// Latitude (and longitude) from a GNSS receiver's NMEA: a serial port,
    /// tcp:HOST:PORT, or file:LOG (a log or a pipe).
    #[arg(long, value_name = "PORT", value_parser = parse_receiver)]
    pub gnss: Option<gyrocompass::gnss::ReceiverAddress>,
    /// GNSS serial rate, baud.
    #[arg(long, default_value_t = 4800, value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
    pub gnss_baud: u32,
    /// Longest wait for a GNSS fix (e.g. 2min, 30s).
    #[arg(long, value_name = "DURATION", default_value = "2min", value_parser = parse_seconds)]
    pub gnss_timeout: f64,
    /// The GNSS fix replaces the coordinates a station has in the plan too (with a
    /// warning naming each); without it, the fix only fills what a station lacks.
    #[arg(long, requires = "gnss")]
    pub gnss_override: bool,
    /// The unit, over the plan's `port` (the plan's, then GYROCOMPASS_PORT or the
    /// config file's, where neither is given).
    #[arg(long, value_name = "PORT")]
    pub port: Option<String>,
    /// Device time per wall time of the unit, as `measure --device-speed`: 1 for
    /// hardware; for a standalone simulated unit running faster than real time, its
    /// speed factor.
    #[arg(long, default_value_t = 1.0, hide_short_help = true)]
    pub device_speed: f64,
    /// Hand each measurement on as NMEA 0183 ($HEHDT and $PGYCA): serial:PATH[:BAUD],
    /// udp:HOST:PORT or file:PATH (docs/output.md)
    #[arg(long, value_name = "TARGET", value_parser = parse_nmea_target)]
    pub nmea_out: Option<gyrocompass::nmea_out::Target>,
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
        #[arg(long, conflicts_with = "lines_csv")]
        csv: bool,
        /// The lines' azimuths as CSV on stdout (station, to, true and grid azimuth, σ).
        #[arg(long, conflicts_with = "json")]
        lines_csv: bool,
        /// Units (default: the plan's, as the journal recorded them, else deg,dms).
        #[arg(long, value_delimiter = ',', value_parser = parse_unit)]
        units: Option<Vec<AngleUnit>>,
        /// Also write the line azimuths as GNU Gama gama-local XML (grid azimuths,
        /// degrees d-m-s, σ in arcseconds) to this file, for a network adjustment.
        #[arg(long, value_name = "FILE")]
        gama: Option<PathBuf>,
        /// Add the line azimuths (and distances) to an existing gama-local network,
        /// matching points by id; the result goes to --output, never into NETWORK.
        #[arg(long, value_name = "NETWORK", requires = "output")]
        gama_into: Option<PathBuf>,
        /// The file --gama-into writes.
        #[arg(long, value_name = "FILE", requires = "gama_into")]
        output: Option<PathBuf>,
        /// Also write the stations as GeoJSON (WGS-84 points, azimuths as properties).
        #[arg(long, value_name = "FILE")]
        geojson: Option<PathBuf>,
        /// Also write the survey plot (survey.svg) into this directory.
        #[arg(long, value_name = "DIR")]
        plot: Option<PathBuf>,
        /// Replace an existing --gama or --geojson file (never the journal itself).
        #[arg(long)]
        force: bool,
    },
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    match a {
        Args {
            report:
                Some(SurveyCmd::Report {
                    journal,
                    json,
                    csv,
                    lines_csv,
                    units,
                    gama,
                    gama_into,
                    output,
                    geojson,
                    plot,
                    force,
                }),
            ..
        } => report(
            &journal,
            json,
            csv,
            units,
            &Exports { gama, gama_into: gama_into.zip(output), geojson, plot, lines_csv, force },
        ),
        Args { plan: None, .. } => {
            Err(usage("give a plan (gyrocompass survey PLAN.toml) or `survey report JOURNAL`"))
        }
        Args {
            plan: Some(plan),
            non_interactive,
            gnss,
            gnss_baud,
            gnss_timeout,
            gnss_override,
            port,
            device_speed,
            nmea_out,
            report: None,
        } => {
            if !(device_speed.is_finite() && device_speed > 0.0) {
                return Err(usage(format!("--device-speed {device_speed}: must be > 0")));
            }
            let opts = RunOptions {
                gnss,
                gnss_baud,
                gnss_timeout_s: gnss_timeout,
                gnss_override,
                interactive: !non_interactive && std::io::stdin().is_terminal(),
                port,
                default_port: std::env::var("GYROCOMPASS_PORT").ok().filter(|p| !p.is_empty()),
            };
            survey_run(&plan, &opts, Cli { device_speed, nmea_out })
        }
    }
}

/// `--gnss`: a receiver's address.
fn parse_receiver(s: &str) -> Result<gyrocompass::gnss::ReceiverAddress, String> {
    s.parse().map_err(|e: gyrocompass::transport::OpenError| e.to_string())
}

/// What `survey report` writes beside stdout.
struct Exports {
    lines_csv: bool,
    gama: Option<PathBuf>,
    /// `--gama-into NETWORK --output OUT`.
    gama_into: Option<(PathBuf, PathBuf)>,
    geojson: Option<PathBuf>,
    plot: Option<PathBuf>,
    force: bool,
}

fn report(
    journal: &std::path::Path,
    json: bool,
    csv: bool,
    units: Option<Vec<AngleUnit>>,
    ex: &Exports,
) -> anyhow::Result<()> {
    use gyrocompass::survey;
    let network = check_exports(journal, ex)?;
    let j =
        survey::read_journal(journal, false).map_err(|e| fail(Class::Capture, e.to_string()))?;
    for (l, why) in &j.bad_lines {
        say(format!("warning: journal line {l}: {why}"));
    }
    if j.entries.is_empty() {
        return Err(fail(Class::Capture, format!("{}: no survey entries", journal.display())));
    }
    let st = survey::stats(&j.entries);
    // A network that cannot take the observations is refused before the report.
    let into = match (&ex.gama_into, &network) {
        (Some((net, out)), Some(text)) => Some((
            out,
            survey::export::gama_into(text, &st)
                .map_err(|e| usage(format!("--gama-into {}: {e}", net.display())))?,
        )),
        _ => None,
    };
    if json {
        emit("gyrocompass/survey-report/v1", &serde_json::json!({"stations": st}))?;
    } else if csv {
        print!("{}", survey::report_csv(&st));
    } else if ex.lines_csv {
        print!("{}", survey::report_lines_csv(&st));
    } else {
        let units = units
            .or_else(|| j.entries.iter().find_map(|e| e.units.clone()))
            .unwrap_or_else(|| vec![AngleUnit::Deg, AngleUnit::Dms]);
        print_stdout(&for_terminal(&survey::report_text(&st, &units)));
    }
    write_exports(journal, ex, &j.entries, &st, into)
}

/// The export files' paths, before anything is read (a path that cannot take its
/// file is said before the report, not after it), and the crew's network for
/// `--gama-into` (a regular file, at most 64 MiB; the result goes to `--output`,
/// which may be neither input).
fn check_exports(journal: &std::path::Path, ex: &Exports) -> anyhow::Result<Option<String>> {
    for (flag, p) in [("--gama", &ex.gama), ("--geojson", &ex.geojson)] {
        if let Some(p) = p {
            gyrocompass::files::check_output(p, ex.force, &[("the survey's journal", journal)])
                .map_err(|e| file_fail(Class::Usage, &format!("{flag} "), e))?;
        }
    }
    let Some((net, out)) = &ex.gama_into else { return Ok(None) };
    gyrocompass::files::check_output(
        out,
        ex.force,
        &[("the survey's journal", journal), ("the --gama-into network", net)],
    )
    .map_err(|e| file_fail(Class::Usage, "--output ", e))?;
    let text = gyrocompass::files::read_text(net, 64 << 20)
        .map_err(|e| usage(format!("--gama-into {e}")))?;
    Ok(Some(text))
}

/// The files after stdout, each written whole: the Gama network, the crew's
/// network with our observations, the GeoJSON, the plot.
fn write_exports(
    journal: &std::path::Path,
    ex: &Exports,
    entries: &[gyrocompass::survey::Entry],
    st: &[gyrocompass::survey::StationStats],
    into: Option<(&PathBuf, (String, usize))>,
) -> anyhow::Result<()> {
    use gyrocompass::survey;
    let write_as = |p: &std::path::Path, text: &str, replace: bool| {
        gyrocompass::files::write_output(
            p,
            text.as_bytes(),
            replace,
            &[("the survey's journal", journal)],
        )
        .map_err(|e| file_fail(Class::Output, "the report is on stdout, but ", e))
    };
    let write = |p: &std::path::Path, text: &str| write_as(p, text, ex.force);
    if let Some(p) = &ex.gama {
        let (xml, n, left_out) =
            survey::export::gama_local(st, &format!("gyrocompass {}", env!("CARGO_PKG_VERSION")));
        write(p, &xml)?;
        for s in left_out {
            say(format!("warning: {}: the lines of station {s} are left out: it has no grid coordinates (give its lon)", p.display()));
        }
        if n == 0 {
            say(format!(
                "warning: {}: no station has lines ([[station.line]]), so no azimuth was written",
                p.display()
            ));
        }
    }
    if let Some((out, (xml, n))) = &into {
        write(out, xml)?;
        if *n == 0 {
            say(format!(
                "warning: {}: no line had a grid azimuth, so nothing was added",
                out.display()
            ));
        }
    }
    if let Some(p) = &ex.geojson {
        write(p, &serde_json::to_string_pretty(&survey::export::geojson(st))?)?;
    }
    if let Some(d) = &ex.plot {
        plot_dir(d).map_err(|e| fail(Class::Output, e))?;
        let svg = gyrocompass::plot::survey_svg(entries, st).map_err(|e| fail(Class::Output, e))?;
        // The plot directory is the program's: its survey.svg is drawn anew.
        write_as(&d.join("survey.svg"), &svg, true)?;
    }
    Ok(())
}

/// The command line's side of a survey: the unit opened with its port arguments,
/// the crew prompted on the terminal, progress on stderr.
struct Cli {
    device_speed: f64,
    nmea_out: Option<gyrocompass::nmea_out::Target>,
}

impl survey::Hooks for Cli {
    fn open(
        &mut self,
        port: &PortAddress,
        lat: gyrocompass::site::Latitude,
        baud: u32,
    ) -> Result<gyrocompass::device::Device, RunError> {
        let pa = PortArgs {
            port: port.clone(),
            baud,
            address: 1,
            device_speed: self.device_speed,
            record: None,
            force: false,
            rs485: false,
        };
        // The class the error carries: a replayed unit's capture that cannot be
        // read is the capture's failure (exit 5), not the unit's.
        open_device(&pa, Some(lat), "survey")
            .map_err(|e| RunError::of(class_of(&e).unwrap_or(Class::Unit), format!("{e:#}")))
    }

    fn before_station(&mut self, st: &survey::Station) -> Result<(), RunError> {
        let note = st.note.as_deref().filter(|n| !n.trim().is_empty());
        eprint!(
            "set up at station {}{}, then press Enter: ",
            st.id,
            note.map(|n| format!(" ({n})")).unwrap_or_default()
        );
        match gyrocompass::files::stdin_line() {
            Ok(Some(_)) => Ok(()),
            Ok(None) => Err(RunError::of(
                Class::Interrupted,
                format!(
                    "interrupted at the prompt for station {}; run the survey again to resume",
                    st.id
                ),
            )),
            Err(e) => Err(RunError::of(Class::Unit, format!("stdin: {e}"))),
        }
    }

    fn say(&mut self, msg: &str) {
        if crate::output::quiet() {
            return;
        }
        let _ = crate::progress::write_above(format!("{msg}\n").as_bytes());
    }

    fn measured(&mut self, e: &gyrocompass::survey::Entry) {
        if let Some(t) = &self.nmea_out {
            crate::cmd::measure::send_nmea(t, &e.measurement);
        }
    }

    fn progress(
        &mut self,
        job: &gyrocompass::job::Job,
    ) -> Box<dyn gyrocompass::sequencer::Progress> {
        let fine = gyrocompass::scheme::plan(job.scheme(), 0, job.dwell_s()).len();
        Box::new(crate::progress::ProgressBar::for_measurement(
            crate::output::bar_allowed(),
            2.0 * job.timing().preliminary_s + 2.0 * job.dwell_s(),
            fine,
        ))
    }
}

fn survey_run(plan_path: &std::path::Path, opts: &RunOptions, mut cli: Cli) -> anyhow::Result<()> {
    let out = survey::run::run(plan_path, opts, &mut cli).map_err(|e| match e {
        RunError { class: Class::Output, msg, line, .. } => {
            // The record is not lost: it goes to stdout.
            if let Some(l) = line {
                print_stdout(&l);
            }
            fail(Class::Output, format!("{msg}; the record is on stdout"))
        }
        // Every other survey error carries its class (`exit::class_of`).
        e => anyhow::Error::new(e),
    })?;
    let plan = survey::load_plan(plan_path).map_err(usage)?;
    let units = plan.units.unwrap_or_else(|| vec![AngleUnit::Deg, AngleUnit::Dms]);
    print_stdout(&for_terminal(&survey::report_text(&survey::stats(&out.journal.entries), &units)));
    if out.skipped > 0 {
        return Err(fail(Class::SelfCheck, format!(
            "{} measurement(s) failed and were skipped (on_failure = \"skip\"); each is recorded in {}",
            out.skipped,
            out.journal_path.display()
        )));
    }
    Ok(())
}

/// A report for people: on a terminal each line wraps at its width (continuations
/// under the value column); in a file or a pipe the lines stay whole.
fn for_terminal(text: &str) -> String {
    let Some(width) = terminal_width() else { return text.to_string() };
    let mut out = String::new();
    for line in text.lines() {
        out.push_str(&wrap(line, width, 16));
    }
    out.trim_end().to_string()
}
