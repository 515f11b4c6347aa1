//! `gyrocompass`: the command line. One function per subcommand; errors become the
//! documented exit codes (`docs/output.md`).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::anyhow;
use clap::{Args, Parser, Subcommand, ValueEnum};

use gyrocompass::cli_support::*;
use gyrocompass::profile::{Profile, PROFILE_NAMES};
use gyrocompass::scheme::Scheme;
use gyrocompass::sequencer::{MeasureConfig, MeasureError};
use gyrocompass::sim::Scenario;
use gyrocompass::solve::{self, Method, SolveOptions, TrendMode};
use gyrocompass::transport::{self, OpenOptions};
use gyrocompass::units::AngleUnit;

#[derive(Parser)]
#[command(name = "gyrocompass", version, about = "Host driver for 9A184-class ring-laser-gyro north finders", long_about = None)]
struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Also write logs as JSON lines (one span per phase) to this file.
    #[arg(long, global = true, value_name = "FILE")]
    log_json: Option<PathBuf>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Args, Clone)]
struct PortArgs {
    /// The unit: a serial port (/dev/ttyUSB0), tcp:HOST:PORT, sim or sim:KEY=VALUE,…, replay:FILE.
    #[arg(long, env = "GYROCOMPASS_PORT")]
    port: String,
    /// Serial line rate, baud.
    #[arg(long, env = "GYROCOMPASS_BAUD", default_value_t = 115_200, value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
    baud: u32,
    /// Unit address on the RS-485 bus.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=247))]
    address: u8,
    /// Device time per wall time of the unit: 1 for hardware; for a standalone
    /// simulated unit running faster than real time, its speed factor.
    #[arg(long, default_value_t = 1.0, hide_short_help = true)]
    device_speed: f64,
    /// Record every byte on the wire to this capture file (`docs/capture.md`).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Overwrite an existing --record file.
    #[arg(long, requires = "record")]
    force: bool,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum Format {
    Json,
    Text,
}

/// `--lat`: degrees, or `auto:N` / `auto:S` for the latitude from the gyro.
#[derive(Clone, Copy, Debug)]
struct Latitude {
    deg: f64,
    auto: bool,
}

fn parse_latitude(s: &str) -> Result<Latitude, String> {
    match s.trim() {
        "auto:N" | "auto:n" => Ok(Latitude { deg: 1.0, auto: true }),
        "auto:S" | "auto:s" => Ok(Latitude { deg: -1.0, auto: true }),
        "auto" => Err("give the hemisphere: auto:N or auto:S".into()),
        t => {
            let deg: f64 = t.parse().map_err(|_| {
                format!("`{t}` is not a latitude in degrees (e.g. 55.7, -33.9) or auto:N / auto:S")
            })?;
            solve::check_latitude_deg(deg).map_err(|e| e.to_string())?;
            Ok(Latitude { deg, auto: false })
        }
    }
}

#[derive(Args, Clone)]
struct MeasureArgs {
    /// Site latitude, degrees (north positive), |lat| ≤ 80; or auto:N / auto:S to
    /// measure it with the gyro (--scheme multi).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_latitude)]
    lat: Latitude,
    #[command(flatten)]
    port: PortArgs,
    /// classic ("+ −", the paper's), symmetric ("+ − − +"), multi (16 positions) or multi:N.
    #[arg(long, default_value = "classic")]
    scheme: String,
    /// Each preliminary dwell (device time), e.g. 10s.
    #[arg(long, default_value = "10s")]
    preliminary: String,
    /// The "+" dwell (device time), e.g. 230s or 4m; every scheme spends 2× this in total.
    #[arg(long, default_value = "230s")]
    dwell: String,
    /// Instrument profile for the a priori terms (default: dup4, or the simulated unit's).
    #[arg(long)]
    profile: Option<String>,
    /// Override a profile parameter (KEY=VALUE, repeatable; keys in docs/error-budget.md).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Azimuth formula.
    #[arg(long, value_enum, default_value = "exact")]
    method: Method,
    /// Drift trend: auto (estimated where free), off, samples (from blocks inside each dwell).
    #[arg(long, value_enum, default_value = "auto")]
    trend: TrendMode,
    /// Repeat a dwell disturbed by motion up to N times.
    #[arg(long, default_value_t = 0)]
    retry_on_motion: u32,
    /// Output format on stdout.
    #[arg(long, value_enum, default_value = "json")]
    format: Format,
    /// Units of the azimuth in text output.
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["deg", "dms", "mil6000"])]
    units: Vec<AngleUnit>,
    /// Append the JSON result line to this file (synced to disk before exit).
    #[arg(long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Leave the platform where it ends instead of returning to position 0.
    #[arg(long)]
    no_return: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// Measure azimuth, pitch and roll.
    Measure(MeasureArgs),
    /// The a priori error budget of a scheme at a latitude.
    Budget {
        /// Latitude, degrees.
        #[arg(long, allow_negative_numbers = true)]
        lat: f64,
        /// Instrument profile.
        #[arg(long, default_value = "dup4")]
        profile: String,
        /// Scheme.
        #[arg(long, default_value = "classic")]
        scheme: String,
        /// The "+" dwell.
        #[arg(long, default_value = "230s")]
        dwell: String,
        /// paper: eq. (10) as printed (magnetic added linearly); sensitivity: this solver's own response.
        #[arg(long, value_enum, default_value = "paper")]
        model: BudgetModel,
        /// Override a profile parameter (KEY=VALUE, repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Residual gyro drift after reversal, °/h (the profile's drift_resid_deg_h).
        #[arg(long)]
        gyro_drift: Option<f64>,
        /// Magnetic sensitivity, °/h per Oe.
        #[arg(long)]
        mag_sens: Option<f64>,
        /// Magnetic field, Oe.
        #[arg(long)]
        mag_field: Option<f64>,
        /// Residual accelerometer bias, g.
        #[arg(long)]
        accel_bias: Option<f64>,
        /// Platform angle error, arcsec.
        #[arg(long)]
        platform: Option<f64>,
        /// Latitude uncertainty, arcsec (1σ).
        #[arg(long)]
        lat_sigma: Option<f64>,
        /// Drift trend handling of the solver (sensitivity model).
        #[arg(long, value_enum, default_value = "auto")]
        trend: TrendMode,
        /// Pulse weight for the quantisation term (sensitivity model), arcsec.
        #[arg(long, default_value_t = 0.82)]
        pulse: f64,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Run the simulated unit standalone on a pseudo-terminal or a TCP port.
    Sim {
        /// Serve on a new pseudo-terminal (its path is printed on stdout).
        #[arg(long, conflicts_with = "tcp")]
        pty: bool,
        /// Serve on TCP, e.g. 127.0.0.1:4001 (port 0: any free port; the address is printed).
        #[arg(long)]
        tcp: Option<String>,
        /// Scenario as KEY=VALUE,… (the same keys as --port sim:…).
        #[arg(long, default_value = "")]
        scenario: String,
        /// Scenario as a TOML file (keys as in the string form).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Set one scenario key (repeatable), e.g. --set azimuth=120.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Latitude when the scenario names none, degrees.
        #[arg(long, default_value_t = 55.7, allow_negative_numbers = true)]
        lat: f64,
    },
    /// Identify the unit.
    Info {
        #[command(flatten)]
        port: PortArgs,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// The unit's state.
    Status {
        #[command(flatten)]
        port: PortArgs,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Turn the platform to a position 0–15 and wait until it locks.
    Rotate {
        /// Position 0–15.
        #[arg(value_parser = clap::value_parser!(u8).range(0..=15))]
        position: u8,
        #[command(flatten)]
        port: PortArgs,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Restart the unit (clears faults).
    Reset {
        #[command(flatten)]
        port: PortArgs,
    },
    /// The accuracy benchmark: many simulated measurements with random truth.
    Montecarlo {
        /// Profiles, comma-separated.
        #[arg(long, default_value = "dup4")]
        profile: String,
        /// Latitudes, degrees, comma-separated.
        #[arg(long, default_value = "55.7", allow_negative_numbers = true)]
        lat: String,
        /// Schemes, comma-separated.
        #[arg(long, default_value = "classic")]
        scheme: String,
        /// Drift models (white, trend, walk), comma-separated.
        #[arg(long, default_value = "white")]
        drift: String,
        /// Measurements per configuration.
        #[arg(short = 'n', long, default_value_t = 500)]
        n: usize,
        /// Base seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The "+" dwell.
        #[arg(long, default_value = "230s")]
        dwell: String,
        /// A small run: 50 measurements per configuration.
        #[arg(long)]
        quick: bool,
        /// Worker threads (default: the machine's cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Extra simulated-unit keys for every run (KEY=VALUE,…), e.g. a tilt step:
        /// bump_at=28.5,bump_az=0,bump_tilt=0.2.
        #[arg(long, default_value = "")]
        fault: String,
        /// The unit's true latitude minus the one the host is given, degrees.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        lat_error: f64,
        /// Measure the latitude with the gyro (as `measure --lat auto:N|S`).
        #[arg(long)]
        lat_auto: bool,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Re-run a recorded command against its capture, strictly.
    Replay {
        /// The capture file.
        file: PathBuf,
    },
    /// Decode every frame of a capture.
    Decode {
        /// The capture file.
        file: PathBuf,
        /// JSON Lines on stdout.
        #[arg(long)]
        json: bool,
    },
    /// A scripted field survey from a plan (TOML), with a crash-safe journal.
    #[command(args_conflicts_with_subcommands = true)]
    Survey {
        /// The plan.
        plan: Option<PathBuf>,
        /// Do not wait for Enter between stations.
        #[arg(long)]
        non_interactive: bool,
        /// Latitude (and longitude) from a GNSS receiver: a serial port or file:LOG.
        #[arg(long, value_name = "PORT")]
        gnss: Option<String>,
        /// GNSS serial rate, baud.
        #[arg(long, default_value_t = 4800, value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
        gnss_baud: u32,
        /// Longest wait for a GNSS fix, s.
        #[arg(long, default_value_t = 120.0)]
        gnss_timeout: f64,
        #[command(subcommand)]
        report: Option<SurveyCmd>,
    },
    /// List serial ports.
    Ports {
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum SurveyCmd {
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
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["deg", "dms"])]
        units: Vec<AngleUnit>,
    },
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum BudgetModel {
    Paper,
    Sensitivity,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_USAGE } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    if let Err(e) = init_logging(cli.verbose, cli.log_json.as_deref()) {
        eprintln!("error: {e:#}");
        return ExitCode::from(EXIT_USAGE);
    }
    if let Err(e) = gyrocompass::interrupt::install() {
        eprintln!("warning: Ctrl-C will not stop the unit cleanly: {e}");
    }
    let json_errors = matches!(&cli.cmd, Cmd::Measure(m) if m.format == Format::Json)
        || matches!(&cli.cmd, Cmd::Replay { .. });
    let code = match run(cli) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            let code = exit_code(&e);
            eprintln!("error: {e:#}");
            if json_errors {
                let mut v = serde_json::json!({
                    "schema": "gyrocompass/error/v1",
                    "error": format!("{e:#}"),
                    "exit_code": code,
                });
                if code == EXIT_INTERRUPTED {
                    v["interrupted"] = true.into();
                }
                print_stdout(&v.to_string());
            }
            code
        }
    };
    // What was printed must have reached stdout, and the log its file.
    use std::sync::atomic::Ordering;
    if STDOUT_FAILED.load(Ordering::Relaxed) {
        eprintln!("error: standard output could not be written (disk full?): the output is lost");
        return ExitCode::from(if code == EXIT_OK { EXIT_OUTPUT } else { code });
    }
    if LOG_WRITE_FAILED.load(Ordering::Relaxed) {
        eprintln!("error: the --log-json file could not be written (disk full?)");
        return ExitCode::from(if code == EXIT_OK { EXIT_OUTPUT } else { code });
    }
    ExitCode::from(code)
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.cmd {
        Cmd::Measure(a) => measure(a),
        Cmd::Budget {
            lat,
            profile,
            scheme,
            dwell,
            model,
            set,
            gyro_drift,
            mag_sens,
            mag_field,
            accel_bias,
            platform,
            lat_sigma,
            trend,
            pulse,
            json,
        } => {
            let mut prof = Profile::by_name(&profile).map_err(usage)?;
            apply_sets(&mut prof, &set)?;
            for (k, v) in [
                ("drift_resid_deg_h", gyro_drift),
                ("mag_sens_deg_h_per_oe", mag_sens),
                ("mag_field_oe", mag_field),
                ("accel_bias_g", accel_bias),
                ("platform_sigma_arcsec", platform),
                ("lat_sigma_arcsec", lat_sigma),
            ] {
                if let Some(v) = v {
                    prof.set(k, v).map_err(usage)?;
                }
            }
            let scheme = Scheme::parse(&scheme).map_err(usage)?;
            let dwell_s = parse_duration_s(&dwell).map_err(usage)?;
            solve::check_latitude_deg(lat).map_err(|e| usage(e.to_string()))?;
            let b = match model {
                BudgetModel::Paper => solve::paper_budget(&prof, lat)?,
                BudgetModel::Sensitivity => solve::a_priori_budget(
                    &prof,
                    lat,
                    scheme,
                    dwell_s,
                    gyrocompass::units::arcsec_to_rad(pulse),
                    &SolveOptions { trend, ..SolveOptions::default() },
                )?,
            };
            if json {
                let v = serde_json::json!({
                    "budget": b,
                    "latitude_deg": lat,
                    "profile": prof,
                    "scheme": scheme.name(),
                    "dwell_s": dwell_s,
                });
                print_stdout(&serde_json::to_string_pretty(&v)?);
            } else {
                print_stdout(&budget_table(&b, lat, &prof, &scheme.name(), dwell_s));
            }
            Ok(())
        }
        Cmd::Sim { pty, tcp, scenario, config, set, lat } => {
            let mut sc = match config {
                Some(path) => {
                    let text = std::fs::read_to_string(&path)
                        .map_err(|e| usage(format!("cannot read {}: {e}", path.display())))?;
                    let mut sc: Scenario = toml::from_str(&text)
                        .map_err(|e| usage(format!("{}: {e}", path.display())))?;
                    if sc.speed == 0.0 {
                        sc.speed = 1.0;
                    }
                    sc
                }
                None => {
                    let mut spec = scenario.clone();
                    if !spec.split(',').any(|kv| kv.trim_start().starts_with("speed=")) {
                        spec = if spec.is_empty() {
                            "speed=1".into()
                        } else {
                            format!("{spec},speed=1")
                        };
                    }
                    Scenario::parse(&spec).map_err(usage)?
                }
            };
            for kv in &set {
                let (k, v) = kv
                    .split_once('=')
                    .ok_or_else(|| usage(format!("--set {kv}: not KEY=VALUE")))?;
                sc.set(k, v).map_err(usage)?;
            }
            sc.validate().map_err(usage)?;
            if !(lat.is_finite() && lat.abs() <= 90.0) {
                return Err(usage(format!("--lat {lat}: not a latitude (−90…90°)")));
            }
            if sc.speed <= 0.0 {
                return Err(usage(
                    "a standalone simulated unit runs on a real clock: give speed=1 (real time) or a factor such as speed=100",
                ));
            }
            let ready = |where_: &str| {
                print_stdout(where_);
                let _ = std::io::stdout().flush();
            };
            let r = if pty {
                gyrocompass::sim::server::serve_pty(&sc, lat, ready)
            } else if let Some(addr) = tcp {
                gyrocompass::sim::server::serve_tcp(&sc, lat, &addr, ready)
            } else {
                return Err(usage("give --pty or --tcp ADDR"));
            };
            r.map_err(|e| anyhow!(DeviceFailure(e)))
        }
        Cmd::Info { port, json } => {
            let mut dev = open_device(&port, 0.0, "info")?;
            let r = (|| -> anyhow::Result<()> {
                let info = dev.identify().map_err(device_err)?;
                if json {
                    print_stdout(&serde_json::to_string_pretty(&info)?);
                } else {
                    print_stdout(&format!(
                        "model {}  serial {}  firmware {}  protocol v{}\npulse {:.6}″  accelerometer LSB {:e} g  encoder {} counts/rev  sample period {} ms  ring {} samples  {} positions",
                        info.model, info.serial, info.firmware, info.protocol_version, info.pulse_arcsec,
                        info.accel_lsb_g, info.encoder_counts_per_rev, info.sample_period_s * 1e3,
                        info.ring_capacity, info.positions
                    ));
                }
                Ok(())
            })();
            close(&mut dev, r)
        }
        Cmd::Status { port, json } => {
            let mut dev = open_device(&port, 0.0, "status")?;
            let r = (|| -> anyhow::Result<()> {
                dev.identify().map_err(device_err)?;
                let st = dev.status().map_err(device_err)?;
                print_status(&st, json)
            })();
            close(&mut dev, r)
        }
        Cmd::Rotate { position, port, json } => {
            let mut dev = open_device(&port, 0.0, "rotate")?;
            let r = (|| -> anyhow::Result<()> {
                dev.identify().map_err(device_err)?;
                dev.wait_ready().map_err(device_err)?;
                let (st, _) = dev.rotate_and_wait(position).map_err(device_err)?;
                print_status(&st, json)
            })();
            close(&mut dev, r)
        }
        Cmd::Reset { port } => {
            let mut dev = open_device(&port, 0.0, "reset")?;
            let r = (|| -> anyhow::Result<()> {
                dev.identify().map_err(device_err)?;
                let st = dev.status().map_err(device_err)?;
                dev.reset(st.boot_id).map_err(device_err)?;
                print_stdout("reset sent; the unit restarts (about 2 s)");
                Ok(())
            })();
            close(&mut dev, r)
        }
        Cmd::Montecarlo {
            profile,
            lat,
            scheme,
            drift,
            n,
            seed,
            dwell,
            quick,
            threads,
            fault,
            lat_error,
            lat_auto,
            json,
        } => {
            use gyrocompass::montecarlo::{self as mc, Config, Drift, Plan};
            let list = |s: &str| {
                s.split(',')
                    .map(str::trim)
                    .filter(|x| !x.is_empty())
                    .map(String::from)
                    .collect::<Vec<_>>()
            };
            let mut configs = vec![];
            for p in list(&profile) {
                Profile::by_name(&p).map_err(usage)?;
                for l in list(&lat) {
                    let lat_deg: f64 =
                        l.parse().map_err(|_| usage(format!("--lat: `{l}` is not a number")))?;
                    solve::check_latitude_deg(lat_deg).map_err(|e| usage(e.to_string()))?;
                    for sc in list(&scheme) {
                        let scheme = Scheme::parse(&sc).map_err(usage)?;
                        for d in list(&drift) {
                            let drift = Drift::parse(&d).map_err(usage)?;
                            configs.push(Config { profile: p.clone(), lat_deg, scheme, drift });
                        }
                    }
                }
            }
            if configs.is_empty() {
                return Err(usage("no configuration to run"));
            }
            let n = if quick { 50 } else { n };
            if !(2..=MAX_MONTECARLO_RUNS).contains(&n) {
                return Err(usage(format!("-n must be 2 to {MAX_MONTECARLO_RUNS}")));
            }
            if !(lat_error.is_finite() && lat_error.abs() <= 90.0) {
                return Err(usage(format!("--lat-error {lat_error}: at most ±90°")));
            }
            if let Err(e) = Scenario::parse(&fault) {
                return Err(usage(format!("--fault: {e}")));
            }
            if threads.is_some_and(|t| !(1..=256).contains(&t)) {
                return Err(usage("--threads: 1 to 256"));
            }
            let threads = threads.unwrap_or_else(|| {
                std::thread::available_parallelism().map(|x| x.get()).unwrap_or(1)
            });
            let plan = Plan {
                configs,
                n,
                seed,
                dwell_s: parse_duration_s(&dwell).map_err(usage)?,
                threads,
                fault,
                lat_error_deg: lat_error,
                lat_auto,
            };
            let bar = std::io::stderr()
                .is_terminal()
                .then(|| indicatif::ProgressBar::new((plan.configs.len() * n) as u64));
            let t0 = std::time::Instant::now();
            let rs = mc::run(&plan, &|done, _| {
                if let Some(b) = &bar {
                    b.set_position(done as u64);
                }
            })
            .map_err(|e| anyhow!(e))?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            let wall = t0.elapsed().as_secs_f64();
            let total = plan.configs.len() * n;
            if json {
                let v = serde_json::json!({
                    "configs": rs,
                    "n_per_config": n,
                    "seed": seed,
                    "dwell_s": plan.dwell_s,
                    "threads": threads,
                    "wall_s": wall,
                    "measurements_per_s": total as f64 / wall,
                });
                print_stdout(&serde_json::to_string_pretty(&v)?);
            } else {
                print_stdout(&mc::table(&rs));
                print_stdout(&format!(
                    "{total} measurements in {wall:.1} s on {threads} threads: {:.1} measurements/s",
                    total as f64 / wall
                ));
            }
            Ok(())
        }
        Cmd::Replay { file } => {
            let cap = gyrocompass::capture::Capture::read(&file)
                .map_err(|e| anyhow!(CaptureFailure(e.to_string())))?;
            let argv: Vec<String> =
                serde_json::from_str(cap.get("argv").unwrap_or("")).map_err(|_| {
                    anyhow!(CaptureFailure(format!(
                        "{}: no `# argv:` line to replay",
                        file.display()
                    )))
                })?;
            // The recorded command, with its port replaced by the capture and no new recording.
            let mut args = vec!["gyrocompass".to_string()];
            let mut it = argv.into_iter();
            while let Some(a) = it.next() {
                if a == "--port" || a == "--record" || a == "--output" || a == "--log-json" {
                    it.next();
                } else if a.starts_with("--port=")
                    || a.starts_with("--record=")
                    || a.starts_with("--output=")
                {
                } else {
                    args.push(a);
                }
            }
            args.push("--port".into());
            args.push(format!("replay:{}", file.display()));
            let cli = Cli::try_parse_from(&args).map_err(|e| {
                anyhow!(CaptureFailure(format!("the recorded command does not parse: {e}")))
            })?;
            match cli.cmd {
                Cmd::Replay { .. }
                | Cmd::Decode { .. }
                | Cmd::Sim { .. }
                | Cmd::Montecarlo { .. }
                | Cmd::Ports { .. }
                | Cmd::Budget { .. } => {
                    Err(anyhow!(CaptureFailure("the capture's command talks to no unit".into())))
                }
                cmd => run(Cli { cmd, ..cli }),
            }
        }
        Cmd::Decode { file, json } => {
            let cap = gyrocompass::capture::Capture::read(&file)
                .map_err(|e| anyhow!(CaptureFailure(e.to_string())))?;
            if !json {
                for (k, v) in &cap.header {
                    print_stdout(&format!("# {k}: {v}"));
                }
            }
            for l in decode_capture(&cap, json) {
                print_stdout(&l);
            }
            if let Some((line, why)) = &cap.torn {
                eprintln!(
                    "warning: {}: torn at line {line} ({why}); decoded up to line {}",
                    file.display(),
                    line - 1
                );
            }
            if cap.end.is_none() && !json {
                print_stdout("# (no `# end:` line: the capture was cut short)");
            }
            Ok(())
        }
        Cmd::Survey { report: Some(SurveyCmd::Report { journal, json, csv, units }), .. } => {
            use gyrocompass::survey;
            let j =
                survey::read_journal(&journal, false).map_err(|e| anyhow!(CaptureFailure(e)))?;
            for (l, why) in &j.bad_lines {
                eprintln!("warning: journal line {l}: {why}");
            }
            if j.entries.is_empty() {
                return Err(anyhow!(CaptureFailure(format!(
                    "{}: no survey entries",
                    journal.display()
                ))));
            }
            let st = survey::stats(&j.entries);
            if json {
                print_stdout(&serde_json::to_string_pretty(&serde_json::json!({"stations": st}))?);
            } else if csv {
                print!("{}", survey::report_csv(&st));
            } else {
                print_stdout(&survey::report_text(&st, &units));
            }
            Ok(())
        }
        Cmd::Survey { plan: None, .. } => {
            Err(usage("give a plan (gyrocompass survey PLAN.toml) or `survey report JOURNAL`"))
        }
        Cmd::Survey {
            plan: Some(plan),
            non_interactive,
            gnss,
            gnss_baud,
            gnss_timeout,
            report: None,
        } => survey_run(&plan, non_interactive, gnss.as_deref(), gnss_baud, gnss_timeout),
        Cmd::Ports { json } => {
            let ports =
                serialport::available_ports().map_err(|e| anyhow!(DeviceFailure(e.to_string())))?;
            if json {
                let v: Vec<_> = ports
                    .iter()
                    .map(|p| serde_json::json!({"port": p.port_name, "type": format!("{:?}", p.port_type)}))
                    .collect();
                print_stdout(&serde_json::to_string_pretty(&v)?);
            } else if ports.is_empty() {
                print_stdout("no serial ports found");
            } else {
                for p in ports {
                    print_stdout(&p.port_name);
                }
            }
            Ok(())
        }
    }
}

/// Most measurements per configuration of `montecarlo`.
const MAX_MONTECARLO_RUNS: usize = 1_000_000;

fn open_device(
    p: &PortArgs,
    lat_deg: f64,
    command: &str,
) -> anyhow::Result<gyrocompass::device::Device> {
    if !(p.device_speed.is_finite() && p.device_speed > 0.0) {
        return Err(usage(format!("--device-speed {}: must be > 0", p.device_speed)));
    }
    let opts = OpenOptions { baud: p.baud, lat_deg, device_speed: p.device_speed };
    let t = transport::open(&p.port, &opts).map_err(|e| match e {
        transport::OpenError::Scenario(s) => usage(s),
        other => anyhow!(DeviceFailure(other.to_string())),
    })?;
    let lat = (command == "measure").then_some(lat_deg);
    let t = wrap_recorder(t, p.record.as_deref(), p.force, command, lat)?;
    Ok(gyrocompass::device::Device::new(gyrocompass::link::Link::new(t, p.address)))
}

fn measure(a: MeasureArgs) -> anyhow::Result<()> {
    let scheme = Scheme::parse(&a.scheme).map_err(usage)?;
    if a.lat.auto {
        if !matches!(scheme, Scheme::Multi(_)) {
            return Err(usage(
                "--lat auto needs a multi-position scheme (--scheme multi): two opposite positions do not give the horizontal Earth rate",
            ));
        }
        let sc =
            a.port.port.strip_prefix("sim").map(|r| Scenario::parse(r.trim_start_matches(':')));
        if let Some(Ok(sc)) = sc {
            if sc.lat.is_none() {
                return Err(usage(
                    "--lat auto on the simulated unit: give the unit its own latitude, e.g. --port sim:lat=55.7",
                ));
            }
        }
    }
    let dwell_s = parse_duration_s(&a.dwell).map_err(usage)?;
    let preliminary_s = parse_duration_s(&a.preliminary).map_err(usage)?;
    let sim_profile = a
        .port
        .port
        .strip_prefix("sim")
        .and_then(|rest| Scenario::parse(rest.trim_start_matches(':')).ok().map(|s| s.profile));
    let profile_name = a.profile.clone().or(sim_profile).unwrap_or_else(|| "dup4".into());
    let mut profile = Profile::by_name(&profile_name)
        .map_err(|e| usage(format!("{e} (profiles: {})", PROFILE_NAMES.join(", "))))?;
    apply_sets(&mut profile, &a.set)?;
    let cfg = MeasureConfig {
        lat_deg: a.lat.deg,
        lat_auto: a.lat.auto,
        scheme,
        preliminary_s,
        dwell_s,
        profile,
        solve: SolveOptions { method: a.method, trend: a.trend, ..SolveOptions::default() },
        retry_on_motion: a.retry_on_motion,
        return_home: !a.no_return,
    };
    // Every output is opened before the unit is touched: a bad path costs nothing.
    let mut out_file = a.output.as_deref().map(|p| open_for_append(p, "--output")).transpose()?;
    let mut dev = open_device(&a.port, a.lat.deg, "measure")?;
    let mut bar = ProgressBar::new(std::io::stderr().is_terminal());
    let result = gyrocompass::sequencer::Sequencer::new(&mut dev, cfg).run(&a.port.port, &mut bar);
    bar.finish();
    let outcome = match &result {
        Ok(_) => "ok".to_string(),
        Err(MeasureError::Interrupted(_)) => "interrupted".to_string(),
        Err(e) => format!("error: {e}"),
    };
    let finished = dev.link.transport().finish(&outcome);
    let capture_fault = dev.link.transport().fault();
    if let Err(e) = &finished {
        // A mismatch found during the run says more than "left over" at its end.
        if capture_fault.is_none()
            && !matches!(&result, Err(e) if e.is_replay_mismatch())
            && !matches!(&result, Err(MeasureError::Interrupted(_)))
        {
            return Err(anyhow!(CaptureFailure(format!("capture: {e}"))));
        }
    }
    let mut m = result.map_err(|e| match e {
        e if e.is_replay_mismatch() => anyhow!(CaptureFailure(e.to_string())),
        e @ MeasureError::Interrupted(_) => anyhow!(Interrupted(e.to_string())),
        e if e.is_quality() => anyhow!(QualityFailure(e.to_string())),
        MeasureError::Config(s) => usage(s),
        other => anyhow!(DeviceFailure(other.to_string())),
    })?;
    if let Some(f) = &capture_fault {
        m.warnings.push(f.clone());
    }
    // The result reaches stdout first, whatever happens to the files after it.
    let line = serde_json::to_string(&m)?;
    match a.format {
        Format::Json => print_stdout(&line),
        Format::Text => print_stdout(&measurement_text(&m, &a.units)),
    }
    if let (Some(f), Some(path)) = (out_file.as_mut(), &a.output) {
        append_record(f, &line).map_err(|e| {
            anyhow!(OutputFailure(format!(
                "the result is on stdout, but it could not be appended to {}: {e}",
                path.display()
            )))
        })?;
    }
    if let (Some(f), Some(path)) = (capture_fault, &a.port.record) {
        return Err(anyhow!(OutputFailure(format!(
            "the result is on stdout, but the capture {} is incomplete: {f}",
            path.display()
        ))));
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
            let port = if plan.port == "sim" || plan.port.starts_with("sim:") {
                let sc = Scenario::parse(
                    plan.port.strip_prefix("sim").unwrap_or("").trim_start_matches(':'),
                )
                .map_err(usage)?;
                let seed = sc.seed.wrapping_mul(1000).wrapping_add(si as u64 * 10 + r as u64);
                let sep = if plan.port == "sim" { ":" } else { "," };
                format!("{}{sep}seed={seed}", plan.port)
            } else {
                plan.port.clone()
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
                    .run(&port, &mut gyrocompass::sequencer::NoProgress);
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

/// End a command on a unit: a recorder closes its capture, a replayer checks that
/// nothing is left over (a mismatch found during the command wins).
fn close(dev: &mut gyrocompass::device::Device, r: anyhow::Result<()>) -> anyhow::Result<()> {
    let outcome = match &r {
        Ok(()) => "ok".to_string(),
        Err(e) => format!("error: {e:#}"),
    };
    let finished = dev.link.transport().finish(&outcome);
    r?;
    finished.map_err(|e| anyhow!(CaptureFailure(format!("capture: {e}"))))
}

/// A unit's status on stdout, as JSON or for people.
fn print_status(st: &gyrocompass::device::Status, json: bool) -> anyhow::Result<()> {
    if json {
        print_stdout(&serde_json::to_string_pretty(st)?);
    } else {
        print_stdout(&status_text(st));
    }
    Ok(())
}
