//! Hostile and endless input, every subcommand: a documented exit code and a clear
//! message, never a panic, never a run past its bound. The parsers outside the
//! protocol crate also take arbitrary strings under proptest without a panic.

mod common;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::bin;
use proptest::prelude::*;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("gc-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Write `text` to a file in the test's folder and give its path.
fn file(name: &str, text: &[u8]) -> String {
    let p = dir().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

const PLAN_HEAD: &str = "port = \"sim\"\ndwell = \"2s\"\npreliminary = \"1s\"\n";
const STATION: &str = "\n[[station]]\nid = \"A\"\nlat = 55.7\n";

fn plan(name: &str, head: &str, station: &str) -> String {
    file(name, format!("{head}{station}").as_bytes())
}

/// Run with a bound on wall time; a run past it is killed and fails the test.
fn run_bounded(args: &[String], limit: Duration) -> (i32, String, String) {
    let t = Instant::now();
    let mut child = Command::new(bin())
        .args(args)
        .env_remove("GYROCOMPASS_PORT")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if let Some(_status) = child.try_wait().unwrap() {
            break;
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            panic!("{args:?} ran past {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    (o.status.code().unwrap_or(-1), out, err)
}

#[test]
fn bad_input_of_every_kind_gets_its_exit_code_and_a_clear_message() {
    let good_capture = {
        let p = dir().join("good.capture");
        let _ = std::fs::remove_file(&p);
        let o = Command::new(bin())
            .args(["measure", "--lat", "55.7", "--port", "sim", "--dwell", "2s"])
            .args(["--preliminary", "1s", "--record", p.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success());
        std::fs::read_to_string(&p).unwrap()
    };
    let huge_ts = {
        let mut lines: Vec<String> = good_capture.lines().map(String::from).collect();
        let i = lines.iter().position(|l| l.starts_with("1.")).unwrap();
        let (t, rest) = lines[i].split_once(' ').unwrap();
        lines[i] = format!("{t}e69 {rest}");
        lines.join("\n") + "\n"
    };
    let backwards_ts = {
        let mut lines: Vec<String> = good_capture.lines().map(String::from).collect();
        let i = lines.iter().position(|l| l.starts_with("1.")).unwrap();
        let (_, rest) = lines[i].split_once(' ').unwrap();
        lines[i] = format!("-5.0 {rest}");
        lines.join("\n") + "\n"
    };
    let sim_cfg = |body: &str| file("sim.toml", body.as_bytes());
    let journal_plan =
        |j: &str| plan("jplan.toml", &format!("{PLAN_HEAD}journal = \"{j}\"\n"), STATION);

    #[rustfmt::skip]
    let cases: Vec<(Vec<String>, i32, &str)> = vec![
        // measure: ports
        (sv(&["measure", "--lat", "55.7", "--port", "/dev/ttyNOPE"]), 3, "ttyNOPE"),
        (sv(&["measure", "--lat", "55.7", "--port", "tcp:127.0.0.1:1"]), 3, "127.0.0.1:1"),
        (sv(&["measure", "--lat", "55.7", "--port", "tcp:no-such-host.invalid:1"]), 3, "no-such-host"),
        // sim
        (sv(&["sim", "--tcp", "127.0.0.1:0", "--lat", "95", "--scenario", "speed=1"]), 2, "latitude"),
        (sv(&["sim", "--tcp", "127.0.0.1:0", "--lat", "NaN", "--scenario", "speed=1"]), 2, "latitude"),
        (vec!["sim".into(), "--tcp".into(), "127.0.0.1:0".into(), "--scenario-file".into(), sim_cfg("ber = 5.0\nspeed = 100\n")], 2, "ber"),
        (vec!["sim".into(), "--tcp".into(), "127.0.0.1:0".into(), "--scenario-file".into(), sim_cfg("lat = nan\nspeed = 100\n")], 2, "lat"),
        (vec!["sim".into(), "--tcp".into(), "127.0.0.1:0".into(), "--scenario-file".into(), sim_cfg("speed = 1e-300\n")], 2, "speed"),
        (vec!["sim".into(), "--tcp".into(), "127.0.0.1:0".into(), "--scenario-file".into(), sim_cfg("nonsense = 1\n")], 2, "nonsense"),
        (sv(&["sim", "--tcp", "127.0.0.1:0", "--scenario-file", "/dev/null/x"]), 2, "cannot read"),
        (sv(&["sim", "--tcp", "not-an-address", "--scenario", "speed=1"]), 3, "not-an-address"),
        (sv(&["sim", "--pty", "--set", "ber=2"]), 2, "ber"),
        // replay and decode
        (sv(&["replay", "/dev/zero"]), 5, "not a gyrocompass capture"),
        (sv(&["decode", "/dev/zero"]), 5, "not a gyrocompass capture"),
        (sv(&["decode", "/"]), 5, "directory"),
        (vec!["decode".into(), file("empty.capture", b"")], 5, "empty"),
        (vec!["replay".into(), file("huge.capture", huge_ts.as_bytes())], 5, "timestamp"),
        (vec!["replay".into(), file("back.capture", backwards_ts.as_bytes())], 5, "timestamp"),
        (vec!["decode".into(), file("bin.capture", b"# gyrocompass capture v1\n\xff\xfe\n")], 5, "UTF-8"),
        (vec!["decode".into(), file("dir.capture", b"# gyrocompass capture v1\n0.1 ? 00\n0.2 > 00\n")], 5, "direction"),
        (vec!["replay".into(), file("noargv.capture", b"# gyrocompass capture v1\n0.1 > 00 01\n")], 5, "argv"),
        (vec!["decode".into(), file("long.capture", format!("# gyrocompass capture v1\n0.1 > {}\n0.2 < 00\n", "00 ".repeat(100_000)).as_bytes())], 5, "bytes"),
        // survey
        (sv(&["survey", "report", "/dev/zero"]), 5, "not a regular file"),
        (sv(&["survey", "report", "/no/such/journal"]), 5, "no survey entries"),
        (vec!["survey".into(), journal_plan("/dev/full"), "--non-interactive".into()], 2, "not a regular file"),
        (vec!["survey".into(), plan("p1.toml", PLAN_HEAD, STATION), "--non-interactive".into(), "--gnss".into(), "file:/dev/null".into(), "--gnss-timeout".into(), "1e30".into()], 2, "gnss-timeout"),
        (vec!["survey".into(), plan("p2.toml", PLAN_HEAD, STATION), "--non-interactive".into(), "--gnss".into(), "file:/dev/zero".into(), "--gnss-timeout".into(), "1".into()], 3, "no fix"),
        (vec!["survey".into(), plan("p3.toml", PLAN_HEAD, "\n[[station]]\nid = \"A\"\nlat = 95\n"), "--non-interactive".into()], 2, "latitude"),
        (vec!["survey".into(), plan("p4.toml", PLAN_HEAD, "\n[[station]]\nid = \"A\"\nlat = 55\nheight = 1e300\n"), "--non-interactive".into()], 2, "height"),
        (vec!["survey".into(), plan("p5.toml", PLAN_HEAD, "\n[[station]]\nid = \"A\"\nlat = 55\nrepeats = 0\n"), "--non-interactive".into()], 2, "repeats"),
        (vec!["survey".into(), plan("p6.toml", &format!("{PLAN_HEAD}baud = 1\n"), STATION), "--non-interactive".into()], 2, "baud"),
        (vec!["survey".into(), plan("p7.toml", &format!("{PLAN_HEAD}on_failure = \"maybe\"\n"), STATION), "--non-interactive".into()], 2, "on_failure"),
        (vec!["survey".into(), plan("p8.toml", "port = \"sim\"\ndwell = \"1e40s\"\n", STATION), "--non-interactive".into()], 2, "duration"),
        (vec!["survey".into(), plan("p9.toml", PLAN_HEAD, "\n[[station]]\nid = \"\"\nlat = 55\n"), "--non-interactive".into()], 2, "station id"),
        (vec!["survey".into(), file("bad.toml", b"\xff\xfe"), "--non-interactive".into()], 2, "plan"),
        (sv(&["survey", "/dev/zero", "--non-interactive"]), 2, "not a regular file"),
    ];
    let mut cases = cases;
    cases.extend(flag_cases());
    assert!(cases.len() >= 60, "{} cases", cases.len());
    let mut wrong = vec![];
    for (args, code, needle) in &cases {
        let (got, out, err) = run_bounded(args, Duration::from_secs(20));
        if err.contains("panicked")
            || got != *code
            || !err.to_lowercase().contains(&needle.to_lowercase())
        {
            wrong.push(format!("{args:?}: exit {got} (want {code}, `{needle}`): {err}{out}"));
        }
    }
    assert!(wrong.is_empty(), "{} of {} cases:\n{}", wrong.len(), cases.len(), wrong.join("\n"));
}

/// Bad flags and values that need no file: (argv, exit code, message fragment).
#[rustfmt::skip]
fn flag_cases() -> Vec<(Vec<String>, i32, &'static str)> {
    vec![
        // measure: flags
        (vec!["measure", "--lat", "95", "--port", "sim"].into_iter().map(String::from).collect(), 2, "latitude"),
        (sv(&["measure", "--lat", "NaN", "--port", "sim"]), 2, "latitude"),
        (sv(&["measure", "--lat", "inf", "--port", "sim"]), 2, "latitude"),
        (sv(&["measure", "--lat", "1e400", "--port", "sim"]), 2, "latitude"),
        (sv(&["measure", "--lat", "auto", "--port", "sim"]), 2, "auto:N"),
        (sv(&["measure", "--lat", "auto:N", "--port", "sim:lat=50"]), 2, "multi"),
        (sv(&["measure", "--lat", "auto:N", "--scheme", "multi", "--port", "sim"]), 2, "its own latitude"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--dwell", "1e30s"]), 2, "duration"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--dwell", "NaNs"]), 2, "duration"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--dwell", "0s"]), 2, "duration"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--dwell", "25h"]), 2, "duration"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--preliminary=-1s"]), 2, "duration"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--baud", "0"]), 2, "baud"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--address", "0"]), 2, "address"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--device-speed", "0"]), 2, "device-speed"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--device-speed", "NaN"]), 2, "device-speed"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--scheme", "multi:0"]), 2, "multi"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--scheme", "multi:99999999999"]), 2, "multi:"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--set", "accel_bias_g=1e300"]), 2, "1e6"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--set", "accel_bias_g=-1"]), 2, "1e6"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--set", "accel_bias_g"]), 2, "KEY=VALUE"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--units", "furlong"]), 2, "furlong"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--output", "/"]), 2, "directory"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--record", "/no/such/dir/x"]), 2, "--record"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--force"]), 2, "--record"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim", "--log-json", "/no/such/dir/x"]), 2, "--log-json"),
        // measure: scenario strings
        (sv(&["measure", "--lat", "55.7", "--port", "sim:seed=1,seed=2"]), 2, "twice"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:speed=1e-300"]), 2, "speed"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:speed=1e6"]), 2, "speed"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:speed=-1"]), 2, "speed"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:ber=5"]), 2, "ber"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:lat=95"]), 2, "lat"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:lat=NaN"]), 2, "lat"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:trend=1e300"]), 2, "trend"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:mag_oe=1e300"]), 2, "mag_oe"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:bump_at=-5"]), 2, "bump_at"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:seed=-1"]), 2, "seed"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:baud=1"]), 2, "baud"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:address=300"]), 2, "address"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:late_ms=1e12"]), 2, "late_ms"),
        (sv(&["measure", "--lat", "55.7", "--port", "sim:,,=,"]), 2, "sim key"),
        // budget
        (sv(&["budget", "--lat", "NaN"]), 2, "latitude"),
        (sv(&["budget", "--lat", "55.7", "--gyro-drift=-1"]), 2, "1e6"),
        (sv(&["budget", "--lat", "55.7", "--mag-field", "inf"]), 2, "1e6"),
        (sv(&["budget", "--lat", "55.7", "--dwell", "0"]), 2, "duration"),
        // montecarlo
        (sv(&["montecarlo", "-n", "18446744073709551615"]), 2, "-n"),
        (sv(&["montecarlo", "-n", "1"]), 2, "-n"),
        (sv(&["montecarlo", "--lat", "abc"]), 2, "not a number"),
        (sv(&["montecarlo", "--lat", "95"]), 2, "latitude"),
        (sv(&["montecarlo", "--threads", "0"]), 2, "threads"),
        (sv(&["montecarlo", "--lat-error", "1e9"]), 2, "lat-error"),
        (sv(&["montecarlo", "--fault", "ber=9"]), 2, "ber"),
        (sv(&["montecarlo", "--drift", "chaos"]), 2, "drift"),
        // unit commands and the rest
        (sv(&["rotate", "99", "--port", "sim"]), 2, "99"),
        (sv(&["status", "--port", "sim:drop=2"]), 2, "drop"),
        (sv(&["info", "--port", "tcp:127.0.0.1:1"]), 3, "127.0.0.1:1"),
        (sv(&["reset", "--port", "/dev/ttyNOPE"]), 3, "ttyNOPE"),
        (sv(&["frobnicate"]), 2, "frobnicate"),
    ]
}

fn sv(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// No string makes a parser outside the protocol crate panic, and each returns
    /// at once.
    #[test]
    fn parsers_take_any_string(s in "\\PC{0,200}") {
        let t = Instant::now();
        let _ = gyrocompass::sim::Scenario::parse(&s);
        let _ = toml::from_str::<gyrocompass::sim::Scenario>(&s).map(|sc| sc.validate());
        let _ = gyrocompass::survey::parse_plan(&s);
        let _ = gyrocompass::capture::Capture::parse(&s);
        let _ = gyrocompass::units::parse_duration_s(&s);
        let _ = gyrocompass::scheme::Scheme::parse(&s);
        let _ = gyrocompass::survey::OnFailure::parse(&s);
        let p = gyrocompass::gnss::FixPolicy::default();
        let _ = gyrocompass::gnss::judge(&s, &p, "t");
        let _ = gyrocompass::gnss::wait_for_fix(&mut s.as_bytes(), "t", &p, Duration::from_secs(1));
        prop_assert!(t.elapsed() < Duration::from_secs(1));
    }

    /// Key=value strings near the scenario's own keys, with hostile numbers.
    #[test]
    fn scenario_values_are_checked(
        k in prop::sample::select(gyrocompass::sim::scenario::KEYS.iter().map(|k| k.0).collect::<Vec<_>>()),
        v in prop_oneof![
            Just("NaN".to_string()), Just("inf".to_string()), Just("-inf".to_string()),
            Just("1e308".to_string()), Just("-1e308".to_string()), Just("1e-300".to_string()),
            any::<f64>().prop_map(|x| x.to_string()), any::<i64>().prop_map(|x| x.to_string()),
        ],
    ) {
        if let Ok(sc) = gyrocompass::sim::Scenario::parse(&format!("{k}={v}")) {
            prop_assert!(sc.validate().is_ok());
            // A unit that validates can be built and asked.
            let mut u = gyrocompass::sim::SimUnit::new(&sc, 55.7);
            u.advance_to(1_000_000);
        }
    }
}
