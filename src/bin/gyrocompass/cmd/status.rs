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
    on_unit(&port, "status", |dev, _| print_status(&dev.status().map_err(device_err)?, json))
}
