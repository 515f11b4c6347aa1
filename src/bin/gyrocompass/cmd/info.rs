//! `gyrocompass info`: Identify the unit.

use crate::args::*;
use crate::output::*;

/// Arguments: the port and `--json`.
pub type Args = UnitArgs;

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port, out } = a;
    let json = out.json();
    on_unit(&port, "info", |_, info| {
        if json {
            emit("gyrocompass/info/v1", info)?;
        } else {
            print_stdout(&format!(
                "model {}  serial {}  firmware {}  protocol v{}\npulse {}″  accelerometer LSB {} ng₀  encoder {} counts/rev  sample period {} ms  ring {} samples  {} positions",
                info.model, info.serial, info.firmware, info.protocol_version, info.pulse_arcsec,
                (info.accel_lsb_g * 1e9).round(), info.encoder_counts_per_rev,
                (info.sample_period_s * 1e6).round() / 1e3,
                info.ring_capacity, info.positions
            ));
        }
        Ok(())
    })
}
