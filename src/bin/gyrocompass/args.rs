//! What the subcommands share: the unit's port arguments and opening it, recording,
//! the latitude and value parsers, the output format.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};

use gyrocompass::field::FieldKind;
use gyrocompass::job::Until;
use gyrocompass::scheme::{CheckDwell, Timing, SEED_PRELIMINARY_S};
use gyrocompass::site::{Latitude, Longitude, Site, SiteError};
use gyrocompass::solve::{Method, TrendMode};
use gyrocompass::transport::{OpenError, OpenOptions, PortAddress};
use gyrocompass::units::AngleUnit;

use crate::exit::*;
use crate::output::print_stdout;

#[derive(Args, Clone)]
pub struct PortArgs {
    /// The unit: a serial port (/dev/ttyUSB0), auto (the one unit that answers on
    /// this machine's ports), tcp:HOST:PORT, sim or sim:KEY=VALUE,…, replay:FILE.
    #[arg(long, env = "GYROCOMPASS_PORT", value_parser = parse_port)]
    pub port: PortAddress,
    /// Serial line rate, baud.
    #[arg(long, env = "GYROCOMPASS_BAUD", default_value_t = 115_200, value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
    pub baud: u32,
    /// Unit address on the RS-485 bus.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=247))]
    pub address: u8,
    /// Device time per wall time of the unit: 1 for hardware; for a standalone
    /// simulated unit running faster than real time, its speed factor.
    #[arg(long, default_value_t = 1.0, hide_short_help = true)]
    pub device_speed: f64,
    /// Record every byte on the wire to this capture file (`docs/capture.md`).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Replace an existing file this command writes whole: --record, and
    /// characterise's --profile-out.
    #[arg(long)]
    pub force: bool,
    /// Put the serial port in the kernel's RS-485 mode (RTS high while sending),
    /// for a UART that drives the transceiver from RTS; not needed with an adapter
    /// that switches direction itself (docs/protocol.md §1.1).
    #[arg(long)]
    pub rs485: bool,
}

/// What stdout gets: text for people on a terminal and JSON in a pipe or a file
/// (`auto`, as cargo and ripgrep do), or either on request.
#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
pub enum Format {
    Auto,
    Json,
    Text,
}

impl Format {
    /// `auto` decided by whether stdout is a terminal; `json` when `--json` is given.
    pub fn resolve(self, json_flag: bool) -> Format {
        match (self, json_flag) {
            (_, true) => Format::Json,
            (Format::Auto, _) if std::io::IsTerminal::is_terminal(&std::io::stdout()) => {
                Format::Text
            }
            (Format::Auto, _) => Format::Json,
            (f, _) => f,
        }
    }
}

/// `--format auto|text|json` and `--json`, as every command that prints a result
/// takes them: text on a terminal and JSON in a pipe or a file by default.
#[derive(Args, Clone, Debug)]
pub struct OutputArgs {
    /// Output on stdout: auto (text on a terminal, JSON in a pipe or a file), json, text.
    #[arg(long, value_enum, default_value = "auto")]
    pub format: Format,
    /// JSON on stdout (as --format json).
    #[arg(long, conflicts_with = "format")]
    pub json: bool,
}

impl OutputArgs {
    /// Whether stdout gets JSON.
    pub fn json(&self) -> bool {
        self.format.resolve(self.json) == Format::Json
    }
}

/// `--lat` of `measure`: degrees, or `auto:N` / `auto:S` for the latitude from
/// the gyro (in that hemisphere).
#[derive(Clone, Copy, Debug)]
pub struct LatArg {
    pub lat: Latitude,
    pub auto: bool,
}

impl LatArg {
    /// The site it names.
    pub fn site(self) -> Site {
        Site { lat: self.lat, lat_auto: self.auto, lon: None }
    }
}

pub fn parse_latitude(s: &str) -> Result<LatArg, String> {
    let hemisphere = |deg: f64| Latitude::from_deg(deg).expect("±1° is a latitude");
    match s.trim() {
        "auto:N" | "auto:n" => Ok(LatArg { lat: hemisphere(1.0), auto: true }),
        "auto:S" | "auto:s" => Ok(LatArg { lat: hemisphere(-1.0), auto: true }),
        "auto" => Err("give the hemisphere: auto:N or auto:S".into()),
        t => match t.parse::<Latitude>() {
            Ok(lat) => Ok(LatArg { lat, auto: false }),
            Err(e @ SiteError::LatitudeText(_)) => Err(format!("{e}; or auto:N / auto:S")),
            Err(e) => Err(e.to_string()),
        },
    }
}

/// A latitude as people write it (55.7, 55.7N, 33.9S, 55°42′N), within ±80°.
pub fn parse_lat_deg(s: &str) -> Result<Latitude, SiteError> {
    s.parse()
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum BudgetModel {
    Paper,
    Sensitivity,
}

/// A duration flag (`230s`, `4m`, `1.5h`, `500ms`) as seconds.
pub fn parse_seconds(s: &str) -> Result<f64, gyrocompass::error::InputError> {
    gyrocompass::units::parse_duration_s(s)
}

/// A profile override `--set KEY=VALUE` (VALUE a number; KEY checked when applied).
pub fn parse_profile_set(kv: &str) -> Result<(String, f64), String> {
    let (k, v) = kv.split_once('=').ok_or_else(|| format!("`{kv}` is not KEY=VALUE"))?;
    let x: f64 = v.trim().parse().map_err(|_| format!("`{v}` is not a number"))?;
    Ok((k.trim().to_string(), x))
}

/// A scenario key `--set KEY=VALUE` for the simulated unit.
#[cfg(feature = "sim")]
pub fn parse_key_value(kv: &str) -> Result<(String, String), String> {
    let (k, v) = kv.split_once('=').ok_or_else(|| format!("`{kv}` is not KEY=VALUE"))?;
    Ok((k.trim().to_string(), v.trim().to_string()))
}

/// Apply profile overrides parsed by [`parse_profile_set`].
pub fn apply_profile_sets(
    p: &mut gyrocompass::profile::Profile,
    sets: &[(String, f64)],
) -> anyhow::Result<()> {
    for (k, v) in sets {
        p.set(k, *v).map_err(|e| {
            usage(format!("--set: {e} (`gyrocompass budget --list-params` says what each is)"))
        })?;
    }
    Ok(())
}

/// `--port`.
pub fn parse_port(s: &str) -> Result<PortAddress, OpenError> {
    s.parse()
}

/// `--method`.
pub fn parse_method(s: &str) -> Result<Method, gyrocompass::error::InputError> {
    Method::parse(s)
}

/// `--trend`.
pub fn parse_trend(s: &str) -> Result<TrendMode, gyrocompass::error::InputError> {
    TrendMode::parse(s)
}

/// The arguments of a command on the unit that prints one thing: the port, and
/// `--json` for JSON on stdout instead of text (info, status, reset, self-test,
/// conformance).
#[derive(Args, Clone)]
pub struct UnitArgs {
    #[command(flatten)]
    pub port: PortArgs,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// How long to measure, when not by `--dwell`: to an accuracy, or within a time.
#[derive(Args, Clone, Debug)]
pub struct TargetArgs {
    /// Stop at an accuracy instead of a fixed dwell, e.g. 10′ (10arcmin), 30″
    /// (30arcsec), 2mil, 0.1deg: the dwells start from the shortest plan whose a
    /// priori bound meets it, and (classic scheme) the last one ends when the
    /// measurement's own a posteriori bound does, or at --max-time (by default
    /// twice the plan's time); other schemes run the plan.
    #[arg(long, value_name = "ANGLE", value_parser = parse_angle, conflicts_with = "dwell_s")]
    pub target: Option<f64>,
    /// What --target bounds: p90 (the two-sided p = 0.9 bound) or 1sigma.
    #[arg(long, default_value = "p90", value_parser = parse_confidence, requires = "target")]
    pub target_confidence: gyrocompass::solve::target::Confidence,
    /// The best azimuth within this much device time, e.g. 5min (from the first
    /// dwell's start to the last one's end): the longest dwell that fits. With
    /// --target: the most the measurement may take.
    #[arg(long = "max-time", value_name = "DURATION", value_parser = parse_seconds, conflicts_with = "dwell_s")]
    pub max_time_s: Option<f64>,
    /// seed: 10-s preliminary dwells at positions 0 and 4, dwells on whole seconds,
    /// "+" first; fast: 3-s preliminary dwells one step apart (1 s for the symmetric
    /// scheme, whose dwells are planned to 0.1 s), no idle time, the nearer of "+"
    /// and "−" first [default: fast with --target or --max-time, else seed].
    #[arg(long, value_enum)]
    pub timing: Option<TimingName>,
    /// The classic scheme's closing check dwell back at its first position, which
    /// sees a turn of the housing during the reversal: auto (26 % of the "+" dwell,
    /// 60 s at 230 s), a duration, or 0 for none (docs/error-budget.md).
    #[arg(long = "heading-check", value_name = "auto|DURATION|0", default_value = "auto", value_parser = parse_check_dwell)]
    pub heading_check: CheckDwell,
}

/// `--heading-check`: auto, 0 (none) or a duration of 2 s to 1 h.
pub fn parse_check_dwell(s: &str) -> Result<CheckDwell, String> {
    CheckDwell::parse(s).map_err(String::from)
}

/// `--timing`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimingName {
    /// The seed's method.
    Seed,
    /// No idle device time.
    Fast,
}

/// The timing named (or the default: fast when stopping at a target or a time),
/// with its preliminary dwell (or the timing's own).
pub fn timing_of(name: Option<TimingName>, stopping: bool, preliminary_s: Option<f64>) -> Timing {
    match name.unwrap_or(if stopping { TimingName::Fast } else { TimingName::Seed }) {
        TimingName::Fast => Timing::fast_with(preliminary_s),
        TimingName::Seed => Timing::seed(preliminary_s.unwrap_or(SEED_PRELIMINARY_S)),
    }
}

impl TargetArgs {
    /// The timing: `--timing`, by default the fast one when stopping at a target or
    /// a time, else the seed's.
    pub fn timing(&self, preliminary_s: Option<f64>) -> Timing {
        let stopping = self.target.is_some() || self.max_time_s.is_some();
        Timing { check: self.heading_check, ..timing_of(self.timing, stopping, preliminary_s) }
    }

    /// When the measurement ends: at the target (within --max-time), within
    /// --max-time, or after the "+" dwell `dwell_s`.
    pub fn until(&self, dwell_s: f64) -> Until {
        match (self.target, self.max_time_s) {
            (Some(target_deg), max_time_s) => {
                Until::Target { target_deg, confidence: self.target_confidence, max_time_s }
            }
            (None, Some(max_time_s)) => Until::MaxTime { max_time_s },
            (None, None) => Until::Dwell { dwell_s },
        }
    }
}

/// The site's longitude and the magnetic field the unit stands in.
#[derive(Args, Clone, Debug)]
pub struct FieldArgs {
    /// Site longitude, east positive (37.6, 37.6E, 122.4W, 37°36′E): gives the
    /// magnetic declination and azimuth, and `--field earth` its model field
    #[arg(long, env = "GYROCOMPASS_LON", allow_negative_numbers = true, value_parser = parse_lon)]
    pub lon: Option<Longitude>,
    /// The magnetic field: vehicle (on or beside a vehicle: the profile's
    /// 0.8 Oe) or earth (on its own, away from vehicles and iron: the World
    /// Magnetic Model's field at --lon and --date, plus --field-anomaly)
    #[arg(long, env = "GYROCOMPASS_FIELD", default_value = "vehicle", value_parser = parse_field_kind)]
    pub field: FieldKind,
    /// `--field earth`'s allowance for crustal fields and nearby iron, Oe, 1σ per
    /// horizontal component
    #[arg(long = "field-anomaly", value_name = "OE", default_value_t = gyrocompass::field::DEFAULT_ANOMALY_OE)]
    pub field_anomaly: f64,
    /// The field model's date, YYYY-MM-DD [default: today, UTC]
    #[arg(long, value_parser = parse_date)]
    pub date: Option<gyrocompass::field::Date>,
    /// Height above the WGS-84 ellipsoid for the field model, m
    #[arg(long = "height", value_name = "M", default_value_t = 0.0, allow_negative_numbers = true)]
    pub height_m: f64,
}

impl FieldArgs {
    /// The field these flags name.
    pub fn field(&self) -> gyrocompass::field::Field {
        gyrocompass::field::Field {
            kind: self.field,
            anomaly_oe: self.field_anomaly,
            date: self.date.unwrap_or_else(gyrocompass::field::Date::today),
            height_m: self.height_m,
        }
    }

    /// A site with this longitude.
    pub fn site(&self, site: Site) -> Site {
        Site { lon: self.lon, ..site }
    }
}

pub fn parse_nmea_target(
    s: &str,
) -> Result<gyrocompass::nmea_out::Target, gyrocompass::error::InputError> {
    s.parse()
}

pub fn parse_lon(s: &str) -> Result<Longitude, SiteError> {
    s.parse()
}

pub fn parse_field_kind(s: &str) -> Result<FieldKind, gyrocompass::field::FieldError> {
    s.parse()
}

pub fn parse_date(s: &str) -> Result<gyrocompass::field::Date, gyrocompass::field::FieldError> {
    s.parse()
}

/// A job that cannot be run, as a usage error naming the flag it is about.
pub fn job_error(e: gyrocompass::job::JobError) -> anyhow::Error {
    use gyrocompass::job::JobError;
    match &e {
        JobError::Target(_) => usage(format!("--target: {e}")),
        JobError::MaxTime(_) => usage(format!("--max-time: {e}")),
        JobError::LatAutoScheme => usage(format!("--lat auto: {e} (--scheme multi)")),
        JobError::LatAutoUntil => usage(format!("--lat auto with --target or --max-time: {e}")),
        JobError::Timing(_) | JobError::Budget(_) => usage(e),
        JobError::Field(f) => field_error(f.clone()),
        JobError::FieldLatAuto => usage(format!("--lat auto with --field earth: {e}: give --lat")),
    }
}

/// The site's field that cannot be had, as a usage error naming its flag.
pub fn field_error(e: gyrocompass::field::FieldError) -> anyhow::Error {
    use gyrocompass::field::FieldError;
    match &e {
        FieldError::NoLongitude => usage(format!(
            "--field earth: {e}: give --lon (or the config file's `lon`), or use --field vehicle"
        )),
        FieldError::Anomaly(_) => usage(format!("--field-anomaly: {e}")),
        FieldError::Date(_) => {
            usage(format!("--date: {e}; give a date within it, or use --field vehicle"))
        }
        FieldError::Kind(_) => usage(format!("--field: {e}")),
        FieldError::Model(_) => usage(format!("--field earth: {e}")),
    }
}

/// An angle with its unit (`--target`).
pub fn parse_angle(s: &str) -> Result<f64, gyrocompass::error::InputError> {
    gyrocompass::units::parse_angle_deg(s)
}

/// `--target-confidence`.
pub fn parse_confidence(
    s: &str,
) -> Result<gyrocompass::solve::target::Confidence, gyrocompass::error::InputError> {
    gyrocompass::solve::target::Confidence::parse(s)
}

/// `--units` (one of a comma-separated list).
pub fn parse_unit(s: &str) -> Result<AngleUnit, gyrocompass::error::InputError> {
    AngleUnit::parse(s)
}

/// Open the transport at `--port` (wrapped in its recorder when `--record` is given).
pub fn open_transport(
    p: &PortArgs,
    lat: Option<Latitude>,
    command: &str,
) -> anyhow::Result<Box<dyn gyrocompass::transport::Transport>> {
    if !(p.device_speed.is_finite() && p.device_speed > 0.0) {
        return Err(usage(format!("--device-speed {}: must be > 0", p.device_speed)));
    }
    if p.force && p.record.is_none() && command != "characterise" {
        return Err(usage("--force replaces an existing --record file: give --record FILE"));
    }
    let opts = OpenOptions { baud: p.baud, device_speed: p.device_speed, rs485: p.rs485 };
    let port = match &p.port {
        PortAddress::Serial(s) if s == "auto" => auto_port(p.baud)?,
        other => other.clone(),
    };
    // A capture that cannot be replayed is the capture's failure, not a unit's.
    let t = port.at_latitude(lat).open(&opts).map_err(|e| match e {
        // The library says what failed; the flag that asked for it is the binary's to name.
        OpenError::Rs485 { .. } | OpenError::Rs485NotSerial(_) => {
            fail(e.class(), format!("--rs485: {e}"))
        }
        e => fail(e.class(), e),
    })?;
    let lat = lat.filter(|_| command == "measure").map(|l| l.deg());
    let t = wrap_recorder(t, p.record.as_deref(), p.force, command, lat)?;
    Ok(t)
}

/// `--port auto`: the one unit that answers IDENTIFY on this machine's serial
/// ports; none or several is an error that lists what was found.
fn auto_port(baud: u32) -> anyhow::Result<PortAddress> {
    choose_auto_port(&crate::cmd::ports::probe_all(&[], baud)?)
}

/// The port `--port auto` takes from what each port answered to IDENTIFY.
type Probed = (gyrocompass::ports::PortInfo, Result<gyrocompass::device::DeviceInfo, String>);

fn choose_auto_port(found: &[Probed]) -> anyhow::Result<PortAddress> {
    let units: Vec<_> = found.iter().filter(|(_, r)| r.is_ok()).collect();
    match units.as_slice() {
        [(p, Ok(d))] => {
            tracing::info!(port = %p.port, model = %d.model, serial = d.serial, "--port auto");
            p.port.parse::<PortAddress>().map_err(|e| usage(e.to_string()))
        }
        [] => Err(fail(Class::Unit, format!(
            "--port auto: no unit answered IDENTIFY on {} (`gyrocompass ports --probe` shows each port); give --port",
            if found.is_empty() {
                "any serial port: none was found".to_string()
            } else {
                found.iter().map(|(p, _)| p.port.clone()).collect::<Vec<_>>().join(", ")
            }
        ))),
        many => Err(usage(format!(
            "--port auto: {} units answered ({}); choose one with --port",
            many.len(),
            many.iter()
                .map(|(p, r)| format!("{} serial {}", p.port, r.as_ref().map(|d| d.serial).unwrap_or(0)))
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// Open the unit at `--port` (with its recorder) as a [`Device`](gyrocompass::device::Device).
pub fn open_device(
    p: &PortArgs,
    lat: Option<Latitude>,
    command: &str,
) -> anyhow::Result<gyrocompass::device::Device> {
    let t = open_transport(p, lat, command)?;
    Ok(gyrocompass::device::Device::new(gyrocompass::link::Link::new(t, p.address)))
}

/// Wrap a transport in a recorder when `--record` is given. The provenance holds
/// the program, the command line (as JSON, for `gyrocompass replay`), the date and
/// the latitude.
pub fn wrap_recorder(
    t: Box<dyn gyrocompass::transport::Transport>,
    record: Option<&Path>,
    force: bool,
    command: &str,
    lat_deg: Option<f64>,
) -> anyhow::Result<Box<dyn gyrocompass::transport::Transport>> {
    let Some(path) = record else { return Ok(t) };
    if path.is_dir() {
        return Err(usage(format!("--record {}: a directory, not a file", path.display())));
    }
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let prov = gyrocompass::capture::provenance(command, &argv, lat_deg);
    let r =
        gyrocompass::transport::record::Recorder::create(t, path, force, &prov).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                usage(format!(
                    "--record {}: the file exists; give another name, or --force to replace it",
                    path.display()
                ))
            } else {
                usage(format!("--record {}: {e}", path.display()))
            }
        })?;
    Ok(Box::new(r))
}

/// End a command on a unit: a recorder closes its capture, a replayer checks that
/// nothing is left over (a mismatch found during the command wins).
pub fn close(dev: &mut gyrocompass::device::Device, r: anyhow::Result<()>) -> anyhow::Result<()> {
    let outcome = match &r {
        Ok(()) => "ok".to_string(),
        Err(e) => format!("error: {e:#}"),
    };
    let finished = dev.finish(&outcome);
    r?;
    finished.map_err(|e| fail(Class::Capture, format!("capture: {e}")))
}

/// A command on the unit: open it (with its recorder), identify it, run `body`,
/// and close the capture whatever `body` returned.
pub fn on_unit(
    port: &PortArgs,
    command: &str,
    body: impl FnOnce(
        &mut gyrocompass::device::Device,
        &gyrocompass::device::DeviceInfo,
    ) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut dev = open_device(port, None, command)?;
    let r = dev.identify().map_err(device_err).and_then(|info| body(&mut dev, &info));
    close(&mut dev, r)
}

/// A unit's status on stdout, as JSON or for people.
pub fn print_status(st: &gyrocompass::device::Status, json: bool) -> anyhow::Result<()> {
    if json {
        crate::output::emit("gyrocompass/status/v1", st)?;
    } else {
        print_stdout(&crate::output::status_text(st));
    }
    Ok(())
}

/// The host's a priori profile: the file's (`--profile-file`), or the one named
/// (`--profile`, else `fallback`). A `--profile` typed beside `--profile-file` is
/// refused, as two answers to one question; `GYROCOMPASS_PROFILE` is a default and
/// yields to the file.
pub fn host_profile(
    name: Option<&str>,
    fallback: &str,
    file: Option<&Path>,
) -> anyhow::Result<gyrocompass::profile::Profile> {
    let from_env = std::env::var("GYROCOMPASS_PROFILE").ok();
    match (file, name) {
        (Some(f), Some(n)) if from_env.as_deref() != Some(n) => Err(usage(format!(
            "--profile {n} and --profile-file {} name two profiles; give one",
            f.display()
        ))),
        (Some(f), _) => profile_from_file(f),
        (None, n) => gyrocompass::profile::Profile::by_name(n.unwrap_or(fallback)).map_err(usage),
    }
}

/// `--profile-file FILE`: a profile TOML (`[profile]`, optional `[provenance]`), as
/// `characterise --profile-out` writes it.
pub fn profile_from_file(path: &Path) -> anyhow::Result<gyrocompass::profile::Profile> {
    gyrocompass::characterise::ProfileFile::read(path)
        .map(|f| f.profile)
        .map_err(|e| usage(format!("--profile-file {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gyrocompass::device::DeviceInfo;
    use gyrocompass::ports::PortInfo;

    fn probed(port: &str, serial: Option<u32>) -> Probed {
        let info = PortInfo { port: port.into(), kind: "usb".into(), ..Default::default() };
        let unit = serial.map(|serial| DeviceInfo {
            model: "9A184".into(),
            serial,
            firmware: "1.0.0".into(),
            protocol_version: 1,
            pulse_arcsec: 0.8237,
            accel_lsb_g: 1e-6,
            encoder_counts_per_rev: 1 << 20,
            sample_period_s: 0.01,
            ring_capacity: 4096,
            positions: 16,
        });
        (info, unit.ok_or_else(|| "IDENTIFY: no valid reply".to_string()))
    }

    #[test]
    fn port_auto_takes_the_one_unit_that_answers_and_names_the_ports_otherwise() {
        // One unit among silent ports: that one.
        let found = [
            probed("/dev/ttyS0", None),
            probed("/dev/ttyUSB1", Some(7)),
            probed("/dev/ttyS1", None),
        ];
        let p = choose_auto_port(&found).expect("one unit");
        assert_eq!(p.to_string(), "/dev/ttyUSB1");
        // None: a device failure (exit 3) naming every port tried.
        let e = choose_auto_port(&[probed("/dev/ttyS0", None), probed("/dev/ttyS1", None)])
            .expect_err("no unit");
        assert_eq!(class_of(&e), Some(Class::Unit), "{e}");
        assert!(e.to_string().contains("/dev/ttyS0, /dev/ttyS1"), "{e}");
        let e = choose_auto_port(&[]).expect_err("no port");
        assert!(e.to_string().contains("none was found"), "{e}");
        // Two: a usage error (exit 2) naming both, never a guess.
        let e =
            choose_auto_port(&[probed("/dev/ttyUSB0", Some(1)), probed("/dev/ttyUSB1", Some(2))])
                .expect_err("two units");
        assert_eq!(class_of(&e), Some(Class::Usage), "{e}");
        let msg = e.to_string();
        assert!(msg.contains("2 units") && msg.contains("/dev/ttyUSB0 serial 1"), "{msg}");
        assert!(msg.contains("/dev/ttyUSB1 serial 2"), "{msg}");
    }
}
