//! `gyrocompass`: the command line. `main` parses and dispatches; each subcommand
//! lives in `cmd/`, the shared arguments in `args`, the exit codes in `exit`.

mod args;
mod cli;
mod cmd;
mod config;
mod exit;
mod logging;
mod output;
mod progress;

use std::process::ExitCode;
use std::sync::atomic::Ordering;

use clap::Parser;

use crate::cli::{dispatch, Cli, Cmd};
use crate::exit::*;
use crate::output::{print_stdout, STDOUT_FAILED};

fn main() -> ExitCode {
    // First of all, so that a signal at any moment is a request to stop (exit 130),
    // and a file-size limit is a failed write (exit 6), not a killed process.
    if let Err(e) = gyrocompass::interrupt::install() {
        eprintln!("warning: Ctrl-C will not stop the unit cleanly: {e}");
    }
    let argv: Vec<String> = std::env::args().collect();
    // A broken site config fails the commands that take its defaults, not
    // `--help`, `ports` or the ones that need no site.
    let config_failed = config::apply(&argv[1..]).err();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_USAGE } else { 0 };
            if let (Some(c), true) = (&config_failed, e.use_stderr()) {
                eprintln!("error: {c}");
            }
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    if let Some(e) = config_failed {
        if cli.cmd.takes_site_defaults() {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_USAGE);
        }
        eprintln!("warning: {e} (not needed by this command)");
    }
    if gyrocompass::interrupt::requested() {
        eprintln!("error: interrupted before anything was done");
        return ExitCode::from(EXIT_INTERRUPTED);
    }
    output::QUIET.store(cli.quiet, Ordering::Relaxed);
    output::PRETTY.store(cli.pretty, Ordering::Relaxed);
    if let Err(e) = logging::init_logging(cli.verbose, cli.quiet, cli.log_json.as_deref()) {
        eprintln!("error: {e:#}");
        return ExitCode::from(EXIT_USAGE);
    }
    let json_errors = matches!(&cli.cmd, Cmd::Measure(m) if m.format.resolve(m.json) == args::Format::Json)
        || matches!(&cli.cmd, Cmd::Replay(_));
    let code = match dispatch(cli.cmd) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            let code = exit_code(&e);
            let msg = message(&e);
            eprintln!("error: {msg}");
            if json_errors {
                let mut v = serde_json::json!({
                    "schema": "gyrocompass/error/v1",
                    "error": msg,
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
