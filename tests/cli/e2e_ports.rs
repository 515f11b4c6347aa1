//! End to end over real ports: the standalone simulated unit on a pseudo-terminal
//! (opened through the `serialport` crate, as hardware would be) and on TCP.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::common::bin;
use gyrocompass_protocol::*;

/// `TTYPort::pair()` (used by `sim --pty` and by these tests) is not thread-safe.
static PTY: Mutex<()> = Mutex::new(());

struct Server(Child, String);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(args: &[&str]) -> Server {
    let mut child = Command::new(bin())
        .arg("sim")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    Server(child, line.trim().to_string())
}

#[test]
fn sim_pty_answers_identify_through_serialport() {
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let srv = serve(&["--pty", "--scenario", "speed=50"]);
    assert!(srv.1.starts_with("/dev/"), "pty path: {}", srv.1);
    let mut port =
        serialport::new(&srv.1, 115_200).timeout(Duration::from_millis(50)).open().unwrap();
    let mut out = [0u8; MAX_WIRE];
    let n = encode_message(1, 42, &Message::Identify, &mut out).unwrap();
    port.write_all(&out[..n]).unwrap();
    let mut d = Decoder::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut buf = [0u8; 256];
    let reply = loop {
        assert!(Instant::now() < deadline, "no reply on the pty");
        let k = port.read(&mut buf).unwrap_or(0);
        if let Some(f) = buf[..k].iter().filter_map(|&b| d.push(b)).find_map(|r| r.ok()) {
            break f;
        }
    };
    assert_eq!(reply.header.seq, 42);
    match Message::from_frame(&reply).unwrap() {
        Message::IdentifyReply { protocol_version, model, positions, .. } => {
            assert_eq!(protocol_version, 1);
            assert_eq!(message::model_str(&model), "9A184-SIM");
            assert_eq!(positions, 16);
        }
        m => panic!("{m:?}"),
    }
}

fn measure_json(port: &str) -> serde_json::Value {
    let out = Command::new(bin())
        .args(["measure", "--lat", "55.7", "--port", port, "--device-speed", "200"])
        .args(["--dwell", "30s", "--preliminary", "3s"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn check(m: &serde_json::Value, truth: f64) {
    let az = m["azimuth"]["deg"].as_f64().unwrap();
    let p90 = m["azimuth"]["p90_deg"].as_f64().unwrap();
    let e = ((az - truth + 540.0) % 360.0) - 180.0;
    // A single run: within 3 × p90 (p ≈ 1e-6 of failing by chance).
    assert!(e.abs() < 3.0 * p90, "error {e}° vs p90 {p90}°");
    assert_eq!(m["device"]["simulated"], true);
    // Two preliminaries, "+", "−" and the closing check dwell.
    assert_eq!(m["phases"].as_array().unwrap().len(), 5);
}

#[test]
fn measure_over_a_real_pseudo_terminal() {
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let srv = serve(&["--pty", "--scenario", "speed=200,azimuth=300,seed=4"]);
    check(&measure_json(&srv.1), 300.0);
}

#[test]
fn measure_over_tcp_on_loopback() {
    let srv = serve(&["--tcp", "127.0.0.1:0", "--scenario", "speed=200,azimuth=77,seed=5"]);
    check(&measure_json(&format!("tcp:{}", srv.1)), 77.0);
}

/// The least wall time between the end of a reply and the next request in a
/// capture of a real line, s.
fn least_turnaround_s(capture: &str) -> (f64, usize) {
    let cap = gyrocompass::capture::Capture::parse(capture).unwrap();
    let mut least = f64::INFINITY;
    let mut n = 0;
    for w in cap.records.windows(2) {
        use gyrocompass::capture::Dir;
        if w[0].dir == Dir::ToHost && w[1].dir == Dir::ToUnit {
            least = least.min(w[1].t_s - w[0].t_s);
            n += 1;
        }
    }
    (least, n)
}

#[test]
fn the_host_keeps_the_bus_turnaround_at_every_speed_factor() {
    // docs/protocol.md §1: at least 1 ms of wall time after a reply's closing
    // delimiter before the next request, whatever the unit's clock speed.
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    for speed in [10, 100] {
        for pty in [false, true] {
            let srv = if pty {
                serve(&["--pty", "--scenario", &format!("speed={speed}")])
            } else {
                serve(&["--tcp", "127.0.0.1:0", "--scenario", &format!("speed={speed}")])
            };
            let port = if pty { srv.1.clone() } else { format!("tcp:{}", srv.1) };
            let cap = std::env::temp_dir()
                .join(format!("gc-turnaround-{}-{speed}-{pty}.capture", std::process::id()));
            let _ = std::fs::remove_file(&cap);
            let out = Command::new(bin())
                .args(["measure", "--lat", "55.7", "--port", &port])
                .args([
                    "--device-speed",
                    &speed.to_string(),
                    "--dwell",
                    "2s",
                    "--preliminary",
                    "1s",
                ])
                .arg("--record")
                .arg(&cap)
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let (least, n) = least_turnaround_s(&std::fs::read_to_string(&cap).unwrap());
            assert!(n > 20, "{n} exchanges");
            assert!(least >= 0.001, "speed {speed}, pty {pty}: a request {least} s after a reply");
        }
    }
}

#[test]
fn a_unit_whose_clock_runs_at_another_speed_than_the_host_was_told_still_measures() {
    // docs/protocol.md §1.2: every wait on the unit is timed by the unit's own
    // clock (its uptimes), so a wrong `--device-speed`, or none, costs time at worst.
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let srv = serve(&["--pty", "--scenario", "speed=10,azimuth=210,seed=8"]);
    for told in ["40", "1"] {
        let out = Command::new(bin())
            .args(["measure", "--lat", "55.7", "--port", &srv.1, "--device-speed", told])
            .args(["--dwell", "10s", "--preliminary", "2s"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "told {told}× of a 10× unit: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        check(&m, 210.0);
        if told == "1" {
            // Told nothing true, the host reads the unit's clock from its samples
            // before the first turn: the measurement takes about the 46 s of device
            // time it takes when told right. Before, the first turn was waited out in
            // the host's time, 10 × too long: 85 s.
            let d = m["duration_s"].as_f64().unwrap();
            assert!(d < 60.0, "told 1× of a 10× unit: {d} s of device time");
        }
    }
}

#[test]
fn the_simulated_unit_passes_every_conformance_rule_in_process_and_over_a_pty() {
    // docs/protocol.md §10: the rules a maker runs against their firmware, in
    // process and over a pty at two clock speeds (at real time it takes about 2 min,
    // most of it F1 letting the ring overflow: measured by hand, in the notes).
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let fast = serve(&["--pty", "--scenario", "speed=20"]);
    let faster = serve(&["--pty", "--scenario", "speed=200"]);
    for (port, speed) in [("sim", "1"), (fast.1.as_str(), "20"), (faster.1.as_str(), "200")] {
        let out = Command::new(bin())
            .args(["conformance", "--port", port, "--device-speed", speed, "--json"])
            .output()
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let failed: Vec<_> =
            v["rules"].as_array().unwrap().iter().filter(|r| r["passed"] != true).collect();
        assert!(out.status.success() && failed.is_empty(), "{port}: {failed:?}");
        assert_eq!(v["rules"].as_array().unwrap().len(), 19);
        assert_eq!(v["document"], "docs/protocol.md 1.1");
    }
}

/// Ctrl-C during `conformance` (a long run at real time) ends it at the request
/// under way, leaves the unit idle at position 0 with no run, and exits 130 with the
/// rules done so far; it was ignored until the last rule.
#[test]
fn ctrl_c_during_conformance_leaves_the_unit_idle_at_position_0() {
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let unit = serve(&["--pty"]);
    let child = Command::new(bin())
        .args(["conformance", "--port", &unit.1, "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Some rules in, before the whole run's 2 min.
    std::thread::sleep(Duration::from_secs(5));
    crate::common::interrupt(child.id());
    let o = crate::common::output_within(
        child,
        Duration::from_secs(30),
        "conformance did not stop within 30 s of Ctrl-C",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted after") && err.contains("of 19 rules"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["passed"], false);
    assert!(v["interrupted"].as_str().unwrap().contains("idle"), "{v}");
    let done = v["rules"].as_array().unwrap().len();
    assert!((1..19).contains(&done), "{done} rules");
    let st = Command::new(bin()).args(["status", "--port", &unit.1, "--json"]).output().unwrap();
    let st: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!((st["state"].as_str(), st["position"].as_u64()), (Some("idle"), Some(0)), "{st}");
    assert!(st["run_id"].is_null(), "{st}");
}

#[test]
fn rs485_mode_is_set_on_a_serial_port_or_refused_clearly() {
    // docs/protocol.md §1.1. A pseudo-terminal has no RS-485 mode: the kernel's
    // refusal is reported (exit 3) with what to do; on a non-serial port the flag
    // is a usage error (exit 2). The ioctl's success needs a real UART.
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let srv = serve(&["--pty", "--scenario", "speed=20"]);
    let out = Command::new(bin()).args(["info", "--port", &srv.1, "--rs485"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("RS-485 mode could not be set") && err.contains("adapter"), "{err}");
    let out = Command::new(bin()).args(["info", "--port", "sim", "--rs485"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    // Without the flag the same pty works.
    let out = Command::new(bin()).args(["info", "--port", &srv.1]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn ports_lists_each_device_with_its_fields_and_the_probe_finds_the_unit() {
    let o = Command::new(bin()).args(["ports", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["schema"], "gyrocompass/ports/v1");
    for p in v["ports"].as_array().unwrap() {
        for k in ["port", "kind", "vid", "pid", "manufacturer", "product", "serial", "driver"] {
            assert!(p[k].is_string(), "{k} in {p}");
        }
    }
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let srv = serve(&["--pty", "--scenario", "speed=50,seed=3"]);
    let o = Command::new(bin()).args(["ports", "--probe", "--json", &srv.1]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let given =
        v["ports"].as_array().unwrap().iter().find(|p| p["port"] == srv.1.as_str()).unwrap();
    assert_eq!(given["unit"]["serial"], 184_003, "{given}");
}
