//! `gyrocompass ports`: the serial ports on this machine.

use anyhow::anyhow;
use clap::Args as ClapArgs;

use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass ports`.
#[derive(ClapArgs)]
pub struct Args {
    /// JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let ports = serialport::available_ports().map_err(|e| anyhow!(DeviceFailure(e.to_string())))?;
    if a.json {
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
