//! Scenario strings and sim config TOML: parse, validate, build a unit, ask it once.
#![no_main]
use libfuzzer_sys::fuzz_target;

use gyrocompass::sim::{Scenario, SimUnit};

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    let mut scs = vec![];
    if let Ok(sc) = Scenario::parse(s) {
        scs.push(sc);
    }
    if let Ok(sc) = toml::from_str::<Scenario>(s) {
        if sc.validate().is_ok() {
            scs.push(sc);
        }
    }
    for sc in scs {
        let mut u = SimUnit::new(&sc, 55.7);
        u.advance_to(2_000_000);
        // An IDENTIFY request, seq 1, address of the scenario.
        let _ = u.receive(&[0x00, 0x00]);
    }
});
