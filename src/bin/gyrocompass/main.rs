//! `gyrocompass`: the command line. `main` parses and dispatches; each subcommand
//! lives in `cmd/`, the shared arguments in `args`, the exit codes in `exit`.

mod args;
mod cmd;
mod exit;
mod logging;
mod output;
mod progress;

use std::process::ExitCode;
use std::sync::atomic::Ordering;

use clap::{Parser, Subcommand};

use crate::exit::*;
use crate::output::{print_stdout, STDOUT_FAILED};

/// The command line.
#[derive(Parser)]
#[command(name = "gyrocompass", version, about = "Host driver for 9A184-class ring-laser-gyro north finders", long_about = None)]
pub struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Also write logs as JSON lines (one span per phase) to this file.
    #[arg(long, global = true, value_name = "FILE")]
    log_json: Option<std::path::PathBuf>,
    #[command(subcommand)]
    pub cmd: Cmd,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Cmd {
    /// Measure azimuth, pitch and roll.
    Measure(cmd::measure::Args),
    /// The a priori error budget of a scheme at a latitude.
    Budget(cmd::budget::Args),
    /// Run the simulated unit standalone on a pseudo-terminal or a TCP port.
    #[cfg(feature = "sim")]
    Sim(cmd::sim::Args),
    /// Identify the unit.
    Info(cmd::info::Args),
    /// The unit's state.
    Status(cmd::status::Args),
    /// Turn the platform to a position 0–15 and wait until it locks.
    Rotate(cmd::rotate::Args),
    /// Restart the unit (clears faults).
    Reset(cmd::reset::Args),
    /// Run the unit's built-in test.
    SelfTest(cmd::self_test::Args),
    /// Check a unit against every numbered rule of the protocol (docs/protocol.md §10).
    Conformance(cmd::conformance::Args),
    /// Record a long static run: Allan deviation, noise terms, and a profile file.
    Characterise(cmd::characterise::Args),
    /// Before measuring: each scheme's dwells, device time and expected σ/p90 at a site.
    Plan(cmd::plan::Args),
    /// The accuracy benchmark: many simulated measurements with random truth.
    #[cfg(feature = "sim")]
    Montecarlo(cmd::montecarlo::Args),
    /// Re-run a recorded command against its capture, strictly.
    Replay(cmd::replay::Args),
    /// A printable HTML record of a measurement, from its capture.
    Report(cmd::report::Args),
    /// Decode every frame of a capture.
    Decode(cmd::decode::Args),
    /// A scripted field survey from a plan (TOML), with a crash-safe journal.
    Survey(cmd::survey::Args),
    /// List serial ports.
    Ports(cmd::ports::Args),
}

/// Run one parsed command.
pub fn dispatch(cmd: Cmd) -> anyhow::Result<()> {
    match cmd {
        Cmd::Measure(a) => cmd::measure::run(a),
        Cmd::Budget(a) => cmd::budget::run(a),
        #[cfg(feature = "sim")]
        Cmd::Sim(a) => cmd::sim::run(a),
        Cmd::Info(a) => cmd::info::run(a),
        Cmd::Status(a) => cmd::status::run(a),
        Cmd::Rotate(a) => cmd::rotate::run(a),
        Cmd::Reset(a) => cmd::reset::run(a),
        Cmd::SelfTest(a) => cmd::self_test::run(a),
        Cmd::Conformance(a) => cmd::conformance::run(a),
        #[cfg(feature = "sim")]
        Cmd::Montecarlo(a) => cmd::montecarlo::run(a),
        Cmd::Plan(a) => cmd::plan::run(a),
        Cmd::Characterise(a) => cmd::characterise::run(a),
        Cmd::Replay(a) => cmd::replay::run(a),
        Cmd::Decode(a) => cmd::decode::run(a),
        Cmd::Report(a) => cmd::report::run(a),
        Cmd::Survey(a) => cmd::survey::run(a),
        Cmd::Ports(a) => cmd::ports::run(a),
    }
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
    if let Err(e) = logging::init_logging(cli.verbose, cli.log_json.as_deref()) {
        eprintln!("error: {e:#}");
        return ExitCode::from(EXIT_USAGE);
    }
    if let Err(e) = gyrocompass::interrupt::install() {
        eprintln!("warning: Ctrl-C will not stop the unit cleanly: {e}");
    }
    let json_errors = matches!(&cli.cmd, Cmd::Measure(m) if m.format.resolve(m.json) == args::Format::Json)
        || matches!(&cli.cmd, Cmd::Replay(_));
    let code = match dispatch(cli.cmd) {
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
    let failed = if STDOUT_FAILED.load(Ordering::Relaxed) {
        Some("standard output could not be written (disk full?): the output is lost")
    } else if logging::LOG_WRITE_FAILED.load(Ordering::Relaxed) {
        Some("the --log-json file could not be written (disk full?)")
    } else {
        None
    };
    match failed {
        Some(why) => {
            eprintln!("error: {why}");
            ExitCode::from(if code == EXIT_OK { EXIT_OUTPUT } else { code })
        }
        None => ExitCode::from(code),
    }
}
