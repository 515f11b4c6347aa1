//! `gyrocompass status`: The unit's state.

use crate::args::*;
use crate::exit::*;

/// Arguments: the port and `--json`.
pub type Args = UnitArgs;

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port, out } = a;
    let json = out.json();
    on_unit(&port, "status", |dev, _| print_status(&dev.status().map_err(device_err)?, json))
}
