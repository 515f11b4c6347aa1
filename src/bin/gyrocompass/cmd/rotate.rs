//! `gyrocompass rotate`: Turn the platform to a position 0–15 and wait until it locks.

use clap::Args as ClapArgs;

use crate::args::*;
use crate::exit::*;

/// Arguments of `gyrocompass rotate`.
#[derive(ClapArgs)]
pub struct Args {
    /// Position 0–15.
    #[arg(value_parser = clap::value_parser!(u8).range(0..=15))]
    pub position: u8,
    #[command(flatten)]
    pub port: PortArgs,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { position, port, out } = a;
    let json = out.json();
    on_unit(&port, "rotate", |dev, _| {
        dev.wait_ready().map_err(device_err)?;
        let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
        let (st, _) =
            crate::progress::spinning(tty, &format!("turning to position {position}"), || {
                dev.rotate_and_wait(position)
            })
            .map_err(device_err)?;
        print_status(&st, json)
    })
}
