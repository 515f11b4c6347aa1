//! The command line's value parsers: durations, schemes, profile overrides,
//! on_failure, angle units.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    let _ = gyrocompass::units::parse_duration_s(s);
    let _ = gyrocompass::scheme::Scheme::parse(s);
    let _ = gyrocompass::survey::OnFailure::parse(s);
    let mut p = gyrocompass::profile::Profile::named("dup4").unwrap();
    let _ = p.apply_sets(&[s.to_string()]);
    let _ = gyrocompass::sim::Scenario::parse(s);
});
