//! `gyrocompass decode`: Decode every frame of a capture.

use std::path::PathBuf;

use clap::Args as ClapArgs;

use crate::args::OutputArgs;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass decode`.
#[derive(ClapArgs)]
pub struct Args {
    /// The capture file.
    pub file: PathBuf,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { file, out } = a;
    let json = out.json();
    let cap = gyrocompass::capture::Capture::read(&file).map_err(capture_err)?;
    if json {
        let header: serde_json::Map<String, serde_json::Value> = cap
            .header
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone())))
            .collect();
        emit("gyrocompass/decode/v1", &serde_json::json!({"kind": "header", "header": header}))?;
    } else {
        for (k, v) in &cap.header {
            print_stdout(&format!("# {k}: {v}"));
        }
    }
    for l in gyrocompass::capture::decode(&cap, json) {
        print_stdout(&l);
    }
    if let Some((line, why)) = &cap.torn {
        say(format!(
            "warning: {}: torn at line {line} ({why}); decoded up to line {}",
            file.display(),
            line - 1
        ));
    }
    if cap.end.is_none() && !json {
        print_stdout("# (no `# end:` line: the capture was cut short)");
    }
    Ok(())
}
