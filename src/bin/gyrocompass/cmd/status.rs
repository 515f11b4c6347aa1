//! `gyrocompass status`: The unit's state.

use clap::Args as ClapArgs;

use crate::args::*;
use crate::exit::*;

/// Arguments of `gyrocompass status`.
#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    pub port: PortArgs,
    /// JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port, json } = a;
    let mut dev = open_device(&port, 0.0, "status")?;
    let r = (|| -> anyhow::Result<()> {
        dev.identify().map_err(device_err)?;
        let st = dev.status().map_err(device_err)?;
        print_status(&st, json)
    })();
    close(&mut dev, r)
}
