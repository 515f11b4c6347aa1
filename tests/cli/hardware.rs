//! Tests against a real unit: always compiled, ignored unless asked for.
//!
//!     GYROCOMPASS_TEST_PORT=/dev/ttyUSB0 cargo test --test cli hardware -- --ignored
//!
//! They only identify and read the status; they never turn the platform.

use std::process::Command;

fn port() -> String {
    std::env::var("GYROCOMPASS_TEST_PORT").expect("set GYROCOMPASS_TEST_PORT to the unit's port")
}

#[test]
#[ignore = "needs a real unit on GYROCOMPASS_TEST_PORT"]
fn a_real_unit_identifies_and_reports_its_status() {
    let bin = env!("CARGO_BIN_EXE_gyrocompass");
    for cmd in ["info", "status"] {
        let o = Command::new(bin).args([cmd, "--port", &port(), "--json"]).output().unwrap();
        assert!(o.status.success(), "{cmd}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(v.is_object());
    }
}
