//! `gyrocompass replay`: Re-run a recorded command against its capture, strictly.

use std::path::PathBuf;

use anyhow::anyhow;
use clap::Args as ClapArgs;

use crate::exit::*;
use crate::{Cli, Cmd};

/// Arguments of `gyrocompass replay`.
#[derive(ClapArgs)]
pub struct Args {
    /// The capture file.
    pub file: PathBuf,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { file } = a;
    let cap = gyrocompass::capture::Capture::read(&file)
        .map_err(|e| anyhow!(CaptureFailure(e.to_string())))?;
    let argv: Vec<String> = serde_json::from_str(cap.get("argv").unwrap_or("")).map_err(|_| {
        anyhow!(CaptureFailure(format!("{}: no `# argv:` line to replay", file.display())))
    })?;
    // The recorded command, with its port replaced by the capture and no new recording.
    let mut args = vec!["gyrocompass".to_string()];
    let mut it = argv.into_iter();
    while let Some(a) = it.next() {
        if a == "--port" || a == "--record" || a == "--output" || a == "--log-json" {
            it.next();
        } else if a == "--force"
            || a == "--rs485"
            || a.starts_with("--port=")
            || a.starts_with("--record=")
            || a.starts_with("--output=")
            || a.starts_with("--log-json=")
        {
            // `--force` only lets `--record` overwrite, `--rs485` only sets up a
            // serial port: nothing to do in a replay.
        } else {
            args.push(a);
        }
    }
    args.push("--port".into());
    args.push(format!("replay:{}", file.display()));
    let cli = <Cli as clap::Parser>::try_parse_from(&args).map_err(|e| {
        anyhow!(CaptureFailure(format!("the recorded command does not parse: {e}")))
    })?;
    let none = || Err(anyhow!(CaptureFailure("the capture's command talks to no unit".into())));
    match cli.cmd {
        Cmd::Replay(_) | Cmd::Decode(_) | Cmd::Ports(_) | Cmd::Budget(_) => none(),
        #[cfg(feature = "sim")]
        Cmd::Sim(_) | Cmd::Montecarlo(_) => none(),
        cmd => crate::dispatch(cmd),
    }
}
