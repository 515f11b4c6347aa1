//! `gyrocompass reset`: Restart the unit (clears faults).

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments: the port and `--json`.
pub type Args = UnitArgs;

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port, out } = a;
    let json = out.json();
    on_unit(&port, "reset", |dev, _| {
        let st = dev.status().map_err(device_err)?;
        let new = dev.reset(st.boot_id).map_err(device_err)?;
        if json {
            let v = serde_json::json!({
                "restarted": true,
                "old_boot_id": st.boot_id,
                "new_boot_id": new,
                "cleared_faults": st.faults,
            });
            emit("gyrocompass/reset/v1", &v)?;
        } else {
            print_stdout(&format!(
                "the unit restarted (boot {:#06x} → {new:#06x}) and is ready",
                st.boot_id
            ));
        }
        Ok(())
    })
}
