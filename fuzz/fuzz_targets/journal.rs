//! Survey journals: read (through a file, as the survey does), statistics, report.
#![no_main]
use libfuzzer_sys::fuzz_target;

use gyrocompass::survey;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("gc-fuzz-journal-{}", std::process::id()));
    std::fs::write(&path, data).unwrap();
    if let Ok(j) = survey::read_journal(&path, false) {
        let st = survey::stats(&j.entries);
        let _ = survey::report_text(&st, &[gyrocompass::units::AngleUnit::Deg]);
        let _ = survey::report_csv(&st);
    }
});
