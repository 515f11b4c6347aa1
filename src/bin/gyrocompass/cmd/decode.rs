//! `gyrocompass decode`: Decode every frame of a capture.

use std::path::PathBuf;

use anyhow::anyhow;
use clap::Args as ClapArgs;

use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass decode`.
#[derive(ClapArgs)]
pub struct Args {
    /// The capture file.
    pub file: PathBuf,
    /// JSON Lines on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { file, json } = a;
    let cap = gyrocompass::capture::Capture::read(&file)
        .map_err(|e| anyhow!(CaptureFailure(e.to_string())))?;
    if !json {
        for (k, v) in &cap.header {
            print_stdout(&format!("# {k}: {v}"));
        }
    }
    for l in gyrocompass::capture::decode(&cap, json) {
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
