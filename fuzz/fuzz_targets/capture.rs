//! Captures: parse, decode every frame, and play them back through the replayer.
#![no_main]
use libfuzzer_sys::fuzz_target;

use gyrocompass::capture::Capture;
use gyrocompass::transport::replay::ReplayTransport;
use gyrocompass::transport::Transport;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    let Ok(cap) = Capture::parse(s) else { return };
    let _ = gyrocompass::capture::decode(&cap, true);
    let _ = gyrocompass::capture::decode(&cap, false);
    let sends: Vec<Vec<u8>> = cap
        .records
        .iter()
        .filter(|r| r.dir == gyrocompass::capture::Dir::ToUnit)
        .map(|r| r.bytes.clone())
        .collect();
    let mut t = ReplayTransport::from_capture(cap, "fuzz");
    let mut buf = [0u8; 512];
    for s in sends.iter().take(64) {
        let _ = t.send(s);
        let _ = t.recv(&mut buf, std::time::Duration::from_millis(10));
    }
    let _ = t.finish("ok");
    let _ = t.interrupt_due();
});
