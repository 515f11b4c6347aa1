//! `gyrocompass conformance`: every numbered rule of `docs/protocol.md` §10 run
//! against a unit, each reported pass or fail, for a maker checking their firmware.

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments: the port and `--json`.
pub type Args = UnitArgs;

/// Run it: exit 0 when every rule passed, 3 when one failed. The unit is left Idle
/// at position 0 (the last rule resets it).
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { port, out } = a;
    let json = out.json();
    let t = open_transport(&port, None, "conformance")?;
    let gyrocompass::conformance::Run { verdicts, interrupted } =
        gyrocompass::conformance::run(t, port.address);
    let failed: Vec<&str> = verdicts.iter().filter(|v| !v.passed).map(|v| v.rule).collect();
    if json {
        let v = serde_json::json!({
            "schema": "gyrocompass/conformance/v1",
            "protocol_version": gyrocompass_protocol::PROTOCOL_VERSION,
            "document": format!("docs/protocol.md {}", gyrocompass::conformance::DOCUMENT_REVISION),
            "passed": failed.is_empty() && interrupted.is_none(),
            "interrupted": interrupted,
            "rules": verdicts,
        });
        emit("gyrocompass/conformance/v1", &v)?;
    } else {
        let mut s = String::new();
        for v in &verdicts {
            let mark = match (v.passed, v.judged) {
                (true, _) => "pass",
                (false, true) => "FAIL",
                (false, false) => "n/j ",
            };
            s.push_str(&format!("{mark}  {:<4} {}", v.rule, v.title));
            if !v.detail.is_empty() {
                s.push_str(&format!("\n            {}", v.detail));
            }
            s.push('\n');
        }
        s.push_str(&format!(
            "{} of {} rules of docs/protocol.md {} pass",
            verdicts.len() - failed.len(),
            gyrocompass::conformance::RULE_COUNT,
            gyrocompass::conformance::DOCUMENT_REVISION
        ));
        print_stdout(&s);
    }
    if let Some(how) = interrupted {
        return Err(fail(
            Class::Interrupted,
            format!(
                "interrupted after {} of {} rules: {how}",
                verdicts.len(),
                gyrocompass::conformance::RULE_COUNT
            ),
        ));
    }
    let judged: Vec<&str> =
        verdicts.iter().filter(|v| !v.passed && v.judged).map(|v| v.rule).collect();
    if failed.is_empty() {
        Ok(())
    } else if judged.is_empty() {
        Err(fail(Class::Unit, format!(
            "rule(s) {} not passed on a line that damaged or lost frames: the unit is not judged; run conformance on a clean line",
            failed.join(", ")
        )))
    } else {
        Err(fail(
            Class::Unit,
            format!(
                "the unit breaks protocol rule(s) {} (docs/protocol.md §10)",
                judged.join(", ")
            ),
        ))
    }
}
