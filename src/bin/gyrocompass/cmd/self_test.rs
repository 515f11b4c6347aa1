//! `gyrocompass self-test`: run the unit's built-in test (SELF_TEST) and say what
//! failed.

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments: the port and `--json`.
pub type Args = UnitArgs;

/// Run it: exit 0 when every item passed, 3 when one failed.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port, out } = a;
    let json = out.json();
    on_unit(&port, "self-test", |dev, _| {
        dev.wait_ready().map_err(device_err)?;
        let failed = dev.self_test().map_err(device_err)?;
        if json {
            let v = serde_json::json!({"passed": failed.is_empty(), "failed": failed});
            emit("gyrocompass/self-test/v1", &v)?;
        } else if failed.is_empty() {
            print_stdout("self-test passed");
        } else {
            print_stdout(&format!("self-test failed: {}", failed.join(", ")));
        }
        if failed.is_empty() {
            return Ok(());
        }
        Err(fail(
            Class::Unit,
            format!(
                "the unit's self-test failed: {}; check the unit before measuring",
                failed.join(", ")
            ),
        ))
    })
}
