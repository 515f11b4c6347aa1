//! The command line's shape: the global options, the subcommands, their help and
//! the dispatch to `cmd/`.

use clap::{Parser, Subcommand};

use crate::cmd;

/// The command line.
#[derive(Parser)]
#[command(
    name = "gyrocompass",
    version,
    about = "Host driver for 9A184-class ring-laser-gyro north finders",
    long_about = None,
    after_help = EXAMPLES_AND_EXIT_CODES
)]
pub struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace; RUST_LOG or
    /// GYROCOMPASS_LOG, if set, decide instead).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, help_heading = "Global options")]
    pub verbose: u8,
    /// Nothing on stderr but errors: no progress, plan or warning lines (a result's
    /// warnings are still in its JSON).
    #[arg(short, long, global = true, conflicts_with = "verbose", help_heading = "Global options")]
    pub quiet: bool,
    /// JSON indented over several lines (in a pipe it is one object per line).
    #[arg(long, global = true, help_heading = "Global options")]
    pub pretty: bool,
    /// Also write logs as JSON lines (one span per phase) to this file.
    #[arg(long, global = true, value_name = "FILE", help_heading = "Global options")]
    pub log_json: Option<std::path::PathBuf>,
    /// Site defaults (port, baud, lat, units, profile, scheme) from this TOML file
    /// instead of $GYROCOMPASS_CONFIG or ~/.config/gyrocompass/config.toml; flags
    /// win over the environment, the environment over the file.
    #[arg(long, global = true, value_name = "FILE", help_heading = "Global options")]
    pub config: Option<std::path::PathBuf>,
    #[command(subcommand)]
    pub cmd: Cmd,
}

/// Examples and the exit codes, at the end of `--help`.
const EXAMPLES_AND_EXIT_CODES: &str = "\
Examples:
  gyrocompass measure --lat 55.7 --port sim                measure on the simulated unit
  gyrocompass measure --lat 55.7 --port /dev/ttyUSB0 --target 10′
  gyrocompass plan --lat 55.7 --target 10′                 dwells and time before going out
  gyrocompass survey plan.toml                             stations × repeats, journalled
  gyrocompass characterise --port sim --duration 24h --profile-out unit.toml

Numbers: a duration or an angle carries its unit, on every flag, plan key and
config key (230s, 4m, 1.5h, 500ms; 10′, 10arcmin, 30″, 2mil, 0.1deg): a bare
number is refused. Coordinates (--lat, --lon) are degrees, bare or 55°42′N;
a value whose flag names its unit (--field-anomaly OE) is a plain number.

Exit codes:
  0 success · 1 internal error · 2 usage · 3 port, link or unit failure ·
  4 the measurement failed a self-check · 5 capture mismatch or unreadable ·
  6 the result is on stdout but a file could not be written · 130 interrupted";

/// The subcommands.
#[derive(Subcommand)]
pub enum Cmd {
    /// Measure azimuth, pitch and roll.
    #[command(
        after_help = "Examples:\n  gyrocompass measure --lat 55.7 --port sim\n  gyrocompass measure --lat 55.7 --port /dev/ttyUSB0 --target 10′ --output results.jsonl\n  gyrocompass measure --lat 55.7 --port sim --record run.capture --plot plots/\n\nText on a terminal, JSON in a pipe (--json or --format to choose).\nExit codes: 0 ok · 2 usage · 3 unit/link · 4 self-check failed · 5 capture · 6 file not written · 130 interrupted"
    )]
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
    #[command(
        after_help = "Examples:\n  gyrocompass characterise --port sim --duration 24h --profile-out unit.toml --plot plots/\n  gyrocompass characterise --port /dev/ttyUSB0 --positions 0,8,0,8 --record char.capture\n  gyrocompass characterise --from-capture char.capture --duration 24h\n\nCtrl-C analyses what was recorded and exits 130."
    )]
    Characterise(cmd::characterise::Args),
    /// Before measuring: each scheme's dwells, device time and expected σ/p90 at a site.
    Plan(cmd::plan::Args),
    /// The accuracy benchmark: many simulated measurements with random truth.
    #[cfg(feature = "sim")]
    Montecarlo(cmd::montecarlo::Args),
    /// Re-run a recorded command against its capture, strictly.
    Replay(cmd::replay::Args),
    /// A printable HTML record of a measurement, from its capture.
    #[command(
        after_help = "Example:\n  gyrocompass measure --lat 55.7 --port sim --record run.capture\n  gyrocompass report run.capture --html record.html"
    )]
    Report(cmd::report::Args),
    /// Decode every frame of a capture.
    Decode(cmd::decode::Args),
    /// A scripted field survey from a plan (TOML), with a crash-safe journal.
    #[command(
        after_help = "Examples:\n  gyrocompass survey plan.toml\n  gyrocompass survey plan.toml --gnss /dev/ttyACM0\n  gyrocompass survey report survey.jsonl --gama net.xml --geojson stations.geojson --plot plots/\n\nRun the same command again after an interruption: it resumes from the journal."
    )]
    Survey(cmd::survey::Args),
    /// List serial ports.
    Ports(cmd::ports::Args),
    /// Print a shell completion script (bash, zsh, fish, …).
    Completions(cmd::completions::Args),
    /// Print the man page (roff), or write one per subcommand with --dir.
    Manpage(cmd::completions::ManArgs),
}

impl Cmd {
    /// Whether the command takes the site's defaults (port, lat, units, profile,
    /// scheme), so that a broken config must stop it.
    pub fn takes_site_defaults(&self) -> bool {
        !matches!(self, Cmd::Ports(_) | Cmd::Completions(_) | Cmd::Manpage(_) | Cmd::Decode(_))
    }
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
        Cmd::Completions(a) => cmd::completions::run(a),
        Cmd::Manpage(a) => cmd::completions::man(a),
    }
}
