//! `gyrocompass replay`: Re-run a recorded command against its capture, strictly.

use std::path::PathBuf;

use clap::Args as ClapArgs;

use crate::cli::{Cli, Cmd};
use crate::exit::*;

/// Arguments of `gyrocompass replay`.
#[derive(ClapArgs)]
pub struct Args {
    /// The capture file.
    pub file: PathBuf,
    /// Write the plots of the replayed measurement or characterisation into this
    /// directory (instead of any the recording wrote).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { file, plot } = a;
    // The header only: the replay transport reads and checks the records.
    let header = gyrocompass::capture::Capture::read_header(&file).map_err(capture_err)?;
    let argv: Vec<String> =
        serde_json::from_str(header.get("argv").unwrap_or("")).map_err(|_| {
            fail(Class::Capture, format!("{}: no `# argv:` line to replay", file.display()))
        })?;
    let mut args = replay_args(argv, &file, &header);
    let sub = args.iter().skip(1).find(|a| !a.starts_with('-')).cloned().unwrap_or_default();
    let plots = matches!(sub.as_str(), "measure" | "characterise");
    if let Some(d) = &plot {
        if !plots {
            return Err(usage(format!(
                "--plot: the capture's command (`{sub}`) draws no plot; measure and characterise do"
            )));
        }
        args.push("--plot".into());
        args.push(d.display().to_string());
    }
    let cli = <Cli as clap::Parser>::try_parse_from(&args)
        .map_err(|e| fail(Class::Capture, format!("the recorded command does not parse: {e}")))?;
    check_header(&header, &cli.cmd, &file)?;
    let none = || Err(fail(Class::Capture, "the capture's command talks to no unit"));
    match cli.cmd {
        Cmd::Replay(_)
        | Cmd::Decode(_)
        | Cmd::Report(_)
        | Cmd::Ports(_)
        | Cmd::Budget(_)
        | Cmd::Completions(_)
        | Cmd::Manpage(_) => none(),
        #[cfg(feature = "sim")]
        Cmd::Sim(_) | Cmd::Montecarlo(_) => none(),
        cmd => crate::cli::dispatch(cmd),
    }
}

/// A capture's measurement run again against it, without printing: the result
/// and its traces (what `report` draws), the header checked as `replay` checks it.
/// A capture of any other command is a usage error.
pub fn recorded_measurement(
    file: &std::path::Path,
    cap: &gyrocompass::capture::Capture,
) -> anyhow::Result<super::measure::Done> {
    let argv: Vec<String> = serde_json::from_str(cap.get("argv").unwrap_or("")).map_err(|_| {
        fail(Class::Capture, format!("{}: no `# argv:` line to replay", file.display()))
    })?;
    let args = replay_args(argv, file, cap);
    let cli = <Cli as clap::Parser>::try_parse_from(&args)
        .map_err(|e| fail(Class::Capture, format!("the recorded command does not parse: {e}")))?;
    check_header(cap, &cli.cmd, file)?;
    let Cmd::Measure(m_args) = cli.cmd else {
        return Err(usage(format!(
            "{}: not a capture of `measure` (a report is a measurement's record)",
            file.display()
        )));
    };
    super::measure::execute(&m_args)
}

/// A capture is evidence: its header's own fields must agree with each other, or
/// it was edited. The recorded command (`# command:`) is the one `# argv:` runs,
/// and a measurement's `# latitude_deg:` is the latitude its `--lat` gives.
pub fn check_header(
    header: &gyrocompass::capture::Capture,
    cmd: &Cmd,
    file: &std::path::Path,
) -> anyhow::Result<()> {
    let edited = |what: String| {
        fail(
            Class::Capture,
            format!(
                "{}: {what}: the header was edited after recording, and is not replayed",
                file.display()
            ),
        )
    };
    let name = match cmd {
        Cmd::Measure(_) => "measure",
        Cmd::Characterise(_) => "characterise",
        Cmd::Conformance(_) => "conformance",
        Cmd::Info(_) => "info",
        Cmd::Status(_) => "status",
        Cmd::Rotate(_) => "rotate",
        Cmd::Reset(_) => "reset",
        Cmd::SelfTest(_) => "self-test",
        _ => "",
    };
    if let Some(c) = header.get("command").map(str::trim) {
        if !name.is_empty() && c != name {
            return Err(edited(format!("`# command: {c}` but `# argv:` runs `{name}`")));
        }
    }
    if let (Cmd::Measure(m), Some(l)) = (cmd, header.get("latitude_deg")) {
        let recorded: f64 = l
            .trim()
            .parse()
            .map_err(|_| edited(format!("`# latitude_deg: {l}` is not a number")))?;
        if !m.lat.auto && (recorded - m.lat.lat.deg()).abs() > 1e-9 {
            return Err(edited(format!(
                "`# latitude_deg: {recorded}` but `# argv:` gives --lat {}",
                m.lat.lat.deg()
            )));
        }
    }
    Ok(())
}

/// The recorded command line (`# argv:`), with its port replaced by the capture and
/// nothing recorded or written again (`--record`, `--output`, `--log-json`, `--plot`
/// dropped; `--force` and `--rs485` only concern the recording run).
pub fn replay_args(
    argv: Vec<String>,
    file: &std::path::Path,
    header: &gyrocompass::capture::Capture,
) -> Vec<String> {
    // A capture of method revision 1 (no `# method:` line) measured without the
    // classic scheme's closing check dwell: it is replayed so.
    // The flag given, alone or as `--flag=value`.
    let has = |flag: &str| {
        argv.iter().any(|a| a == flag || a.strip_prefix(flag).is_some_and(|r| r.starts_with('=')))
    };
    let measure = argv.iter().any(|a| a == "measure");
    let old_method = header.get("method").is_none() && measure && !has("--heading-check");
    let revision: u32 = header.get("method").and_then(|m| m.trim().parse().ok()).unwrap_or(1);
    // Before revision 3 a measurement that named no scheme took the classic one
    // whatever its field (unless the environment named one, as it may again), and
    // the fast timing's preliminaries were 3 s for every scheme.
    let classic_by_default = measure
        && revision < 3
        && !has("--scheme")
        && std::env::var_os("GYROCOMPASS_SCHEME").is_none();
    let fast = has("--target")
        || has("--max-time")
        || argv.windows(2).any(|w| w[0] == "--timing" && w[1] == "fast")
        || argv.iter().any(|a| a == "--timing=fast");
    let three_s = measure && revision < 3 && fast && !has("--preliminary");
    let dated = has("--date");
    let mut args = vec!["gyrocompass".to_string()];
    let mut it = argv.into_iter();
    // Before durations took their unit, a bare number was seconds: an older
    // capture's `--dwell 230` replays as the `--dwell 230s` it meant.
    let seconds = |v: String| if v.trim().parse::<f64>().is_ok() { format!("{v}s") } else { v };
    const DURATIONS: [&str; 5] =
        ["--dwell", "--preliminary", "--max-time", "--heading-check", "--duration"];
    while let Some(a) = it.next() {
        if DURATIONS.contains(&a.as_str()) {
            args.push(a);
            if let Some(v) = it.next() {
                args.push(seconds(v));
            }
            continue;
        }
        if let Some((flag, v)) = a.split_once('=').filter(|(f, _)| DURATIONS.contains(f)) {
            args.push(format!("{flag}={}", seconds(v.to_string())));
            continue;
        }
        if a == "--port"
            || a == "--record"
            || a == "--output"
            || a == "--log-json"
            || a == "--plot"
            || a == "--profile-out"
        {
            it.next();
        } else if a == "--force"
            || a == "--rs485"
            || a.starts_with("--port=")
            || a.starts_with("--record=")
            || a.starts_with("--output=")
            || a.starts_with("--log-json=")
            || a.starts_with("--plot=")
            || a.starts_with("--profile-out=")
        {
            // `--force` only lets `--record` overwrite, `--rs485` only sets up a
            // serial port: nothing to do in a replay.
        } else {
            args.push(a);
        }
    }
    if old_method {
        args.push("--heading-check".into());
        args.push("0s".into());
    }
    if classic_by_default {
        args.push("--scheme".into());
        args.push("classic".into());
    }
    if three_s {
        args.push("--preliminary".into());
        args.push("3s".into());
    }
    // The field model is taken on the day the capture was made, not the day it is
    // replayed, so the declination is what the measurement gave.
    if measure && !dated {
        if let Some(day) = header.get("date").and_then(|d| d.trim().get(..10)) {
            if gyrocompass::field::Date::parse(day).is_ok() {
                args.push("--date".into());
                args.push(day.to_string());
            }
        }
    }
    args.push("--port".into());
    args.push(format!("replay:{}", file.display()));
    args
}
