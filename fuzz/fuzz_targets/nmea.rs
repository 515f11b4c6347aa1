//! NMEA: one sentence judged, and a byte stream read to a fix or its end.
#![no_main]
use libfuzzer_sys::fuzz_target;

use gyrocompass::gnss::{judge, wait_for_fix, FixPolicy};

fuzz_target!(|data: &[u8]| {
    let p = FixPolicy::default();
    if let Ok(s) = std::str::from_utf8(data) {
        let _ = judge(s, &p, "fuzz");
    }
    let _ = wait_for_fix(&mut &data[..], "fuzz", &p, std::time::Duration::from_secs(1));
});
