//! `gyrocompass reset`: Restart the unit (clears faults).

use clap::Args as ClapArgs;

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass reset`.
#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    pub port: PortArgs,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port } = a;
    on_unit(&port, "reset", |dev, _| {
        let st = dev.status().map_err(device_err)?;
        let new = dev.reset(st.boot_id).map_err(device_err)?;
        print_stdout(&format!(
            "the unit restarted (boot {:#06x} → {new:#06x}) and is ready",
            st.boot_id
        ));
        Ok(())
    })
}
