//! Hostile and endless input, every subcommand: a documented exit code and a clear
//! message, never a panic, never a run past its bound. The parsers outside the
//! protocol crate also take arbitrary strings under proptest without a panic.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::bin;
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
        (sv(&["sim", "--tcp", "127.0.0.1:0", "--scenario-file", "/dev/null/x"]), 2, "--scenario-file"),
        (sv(&["sim", "--tcp", "not-an-address", "--scenario", "speed=1"]), 3, "not-an-address"),
        (sv(&["sim", "--pty", "--set", "ber=2"]), 2, "ber"),
        // replay and decode
        (sv(&["replay", "/dev/null"]), 5, "a character device"),
        (sv(&["decode", "/dev/null"]), 5, "a character device"),
        (sv(&["decode", "/"]), 5, "directory"),
        (vec!["decode".into(), file("empty.capture", b"")], 5, "empty"),
        (vec!["replay".into(), file("huge.capture", huge_ts.as_bytes())], 5, "timestamp"),
        (vec!["replay".into(), file("back.capture", backwards_ts.as_bytes())], 5, "timestamp"),
        (vec!["decode".into(), file("bin.capture", b"# gyrocompass capture v1\n\xff\xfe\n")], 5, "UTF-8"),
        (vec!["decode".into(), file("dir.capture", b"# gyrocompass capture v1\n0.1 ? 00\n0.2 > 00\n")], 5, "direction"),
        (vec!["replay".into(), file("noargv.capture", b"# gyrocompass capture v1\n0.1 > 00 01\n")], 5, "argv"),
        // A file that is no capture: the error names it.
        (vec!["replay".into(), file("garbage.capture", b"garbage\n")], 5, "garbage.capture line 1"),
        (vec!["decode".into(), file("garbage2.capture", b"# gyrocompass capture v1\nzz\n")], 5, "garbage2.capture line 2"),
        (vec!["decode".into(), file("long.capture", format!("# gyrocompass capture v1\n0.1 > {}\n0.2 < 00\n", "00 ".repeat(100_000)).as_bytes())], 5, "bytes"),
        // survey
        (sv(&["survey", "report", "/dev/null"]), 5, "a character device"),
        (sv(&["survey", "report", "/no/such/journal"]), 5, "no survey entries"),
        (vec!["survey".into(), journal_plan("/dev/null"), "--non-interactive".into()], 2, "not a regular file"),
        (vec!["survey".into(), plan("p1.toml", PLAN_HEAD, STATION), "--non-interactive".into(), "--gnss".into(), "file:/dev/null".into(), "--gnss-timeout".into(), "1e30".into()], 2, "gnss-timeout"),
        (vec!["survey".into(), plan("p2.toml", PLAN_HEAD, STATION), "--non-interactive".into(), "--gnss".into(), "file:/dev/null".into(), "--gnss-timeout".into(), "1s".into()], 3, "a character device"),
        (vec!["survey".into(), plan("p3.toml", PLAN_HEAD, "\n[[station]]\nid = \"A\"\nlat = 95\n"), "--non-interactive".into()], 2, "latitude"),
        (vec!["survey".into(), plan("p4.toml", PLAN_HEAD, "\n[[station]]\nid = \"A\"\nlat = 55\nheight = 1e300\n"), "--non-interactive".into()], 2, "height"),
        (vec!["survey".into(), plan("p5.toml", PLAN_HEAD, "\n[[station]]\nid = \"A\"\nlat = 55\nrepeats = 0\n"), "--non-interactive".into()], 2, "repeats"),
        (vec!["survey".into(), plan("p6.toml", &format!("{PLAN_HEAD}baud = 1\n"), STATION), "--non-interactive".into()], 2, "baud"),
        (vec!["survey".into(), plan("p7.toml", &format!("{PLAN_HEAD}on_failure = \"maybe\"\n"), STATION), "--non-interactive".into()], 2, "on_failure"),
        (vec!["survey".into(), plan("p8.toml", "port = \"sim\"\ndwell = \"1e40s\"\n", STATION), "--non-interactive".into()], 2, "duration"),
        (vec!["survey".into(), plan("p9.toml", PLAN_HEAD, "\n[[station]]\nid = \"\"\nlat = 55\n"), "--non-interactive".into()], 2, "station id"),
        (vec!["survey".into(), file("bad.toml", b"\xff\xfe"), "--non-interactive".into()], 2, "plan"),
        (sv(&["survey", "/dev/null", "--non-interactive"]), 2, "a character device"),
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
        (sv(&["montecarlo", "--lat", "abc"]), 2, "is not a latitude"),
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
        let _ = s.parse::<gyrocompass::site::Longitude>();
        let _ = gyrocompass::field::Date::parse(&s);
        let _ = s.parse::<gyrocompass::field::FieldKind>();
        let _ = s.parse::<gyrocompass::nmea_out::Target>();
        let _ = gyrocompass::survey::export::gama_into(&s, &[]);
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

/// Every file the program touches (`docs/files.md`): FIFOs, devices, symlinks,
/// existing files, file-size limits, edited evidence, and signals. Only
/// `/dev/null` is used of `/dev`; everything else is made in the test's folder.
mod files_and_signals {
    use super::*;
    use std::io::{BufRead, BufReader, Write};
    use std::os::unix::fs::FileTypeExt;

    /// A short measurement on the in-process simulated unit, JSON on stdout.
    const SHORT: [&str; 10] = [
        "measure",
        "--lat",
        "55.7",
        "--port",
        "sim",
        "--dwell",
        "10s",
        "--preliminary",
        "2s",
        "--json",
    ];

    /// A standalone simulated unit on loopback TCP: the child and its `tcp:` port.
    fn standalone(speed: u32) -> (std::process::Child, String) {
        let mut srv = gc(&["sim", "--tcp", "127.0.0.1:0", "--scenario", &format!("speed={speed}")])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut addr = String::new();
        BufReader::new(srv.stdout.take().unwrap()).read_line(&mut addr).unwrap();
        (srv, format!("tcp:{}", addr.trim()))
    }

    fn here(name: &str) -> PathBuf {
        let d = dir().join("files");
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn fifo(name: &str) -> String {
        let p = here(name);
        let _ = std::fs::remove_file(&p);
        assert!(Command::new("mkfifo").arg(&p).status().unwrap().success());
        p.to_str().unwrap().to_string()
    }

    fn sv(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| s.to_string()).collect()
    }

    fn gc(args: &[&str]) -> Command {
        let mut c = Command::new(bin());
        c.args(args)
            .env_remove("GYROCOMPASS_PORT")
            .env("GYROCOMPASS_CONFIG", "")
            .env("XDG_CONFIG_HOME", here("no-config"))
            .stdin(Stdio::null());
        c
    }

    fn out(args: &[&str]) -> (i32, String, String) {
        let o = gc(args).output().unwrap();
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stdout).into(),
            String::from_utf8_lossy(&o.stderr).into(),
        )
    }

    fn signal(pid: u32, sig: &str) {
        assert!(Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success());
    }

    /// Wait for a child with a bound; its exit code.
    fn wait_for(child: &mut std::process::Child, limit: Duration) -> i32 {
        let t = Instant::now();
        loop {
            if let Some(s) = child.try_wait().unwrap() {
                return s.code().unwrap_or(-1);
            }
            if t.elapsed() > limit {
                let _ = child.kill();
                panic!("still running after {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// A short measurement's capture, recorded once per test.
    fn capture(name: &str) -> String {
        let p = here(name);
        let _ = std::fs::remove_file(&p);
        let ps = p.to_str().unwrap();
        let (c, _, e) = out(&[
            "measure",
            "--lat",
            "55.7",
            "--port",
            "sim",
            "--dwell",
            "10s",
            "--preliminary",
            "2s",
            "--record",
            ps,
            "--json",
        ]);
        assert_eq!(c, 0, "{e}");
        ps.to_string()
    }

    #[test]
    fn a_fifo_or_a_device_where_a_file_a_person_wrote_is_meant_is_refused_at_once() {
        let f = fifo("in.fifo");
        let ck = fifo("ck.fifo");
        let cases: Vec<(Vec<String>, Option<&str>)> = vec![
            (sv(&["budget", "--lat", "55"]), Some(f.as_str())),
            (sv(&["budget", "--lat", "55"]), Some("/dev/null")),
            (sv(&["plan", "--lat", "55", "--profile-file", &f]), None),
            (sv(&["plan", "--lat", "55", "--profile-file", "/dev/null"]), None),
            (sv(&["survey", &f]), None),
            (sv(&["survey", "report", &f]), None),
            (sv(&["sim", "--tcp", "127.0.0.1:0", "--scenario-file", &f]), None),
            (sv(&["sim", "--tcp", "127.0.0.1:0", "--scenario-file", "/dev/null"]), None),
            (
                sv(&[
                    "characterise",
                    "--port",
                    "sim",
                    "--duration",
                    "10min",
                    "--checkpoint",
                    &ck,
                    "--resume",
                ]),
                None,
            ),
        ];
        for (args, config) in cases {
            let t = Instant::now();
            let mut c = gc(&args.iter().map(String::as_str).collect::<Vec<_>>());
            if let Some(cf) = config {
                c.env("GYROCOMPASS_CONFIG", cf);
            }
            let mut child = c.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
            let code = wait_for(&mut child, Duration::from_secs(10));
            let mut err = String::new();
            std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
            assert!(code == 2 || code == 5, "{args:?} {config:?}: exit {code}: {err}");
            assert!(
                err.contains("a FIFO") || err.contains("a character device"),
                "{args:?} {config:?}: {err}"
            );
            assert!(t.elapsed() < Duration::from_secs(5), "{args:?}: {:?}", t.elapsed());
        }
    }

    #[test]
    fn a_capture_through_a_pipe_replays_and_a_signal_ends_the_wait_for_one() {
        let cap = capture("piped.capture");
        let (c, want, e) = out(&["replay", &cap]);
        assert_eq!(c, 0, "{e}");
        // The same capture through a FIFO, as `<(zcat run.capture.gz)` gives it.
        let f = fifo("cap.fifo");
        let (f2, cap2) = (f.clone(), cap.clone());
        let w = std::thread::spawn(move || {
            let mut o = std::fs::OpenOptions::new().write(true).open(&f2).unwrap();
            o.write_all(&std::fs::read(&cap2).unwrap()).unwrap();
        });
        let (c, got, e) = out(&["replay", &f]);
        w.join().unwrap();
        assert_eq!(c, 0, "{e}");
        let strip = |s: &str| {
            let mut v: serde_json::Value = serde_json::from_str(s).unwrap();
            v["wall_s"] = 0.into();
            v
        };
        assert_eq!(strip(&got)["azimuth"], strip(&want)["azimuth"]);
        // Nobody writes: SIGTERM ends the wait at once, exit 130.
        for sig in ["-TERM", "-INT"] {
            let f = fifo("idle.fifo");
            let mut child =
                gc(&["replay", &f]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
            std::thread::sleep(Duration::from_millis(300));
            signal(child.id(), sig);
            assert_eq!(wait_for(&mut child, Duration::from_secs(3)), 130, "{sig}");
        }
        // A signal the moment the process starts is a stop, not a kill by default.
        let f = fifo("early.fifo");
        let mut child =
            gc(&["decode", &f]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(20));
        signal(child.id(), "-TERM");
        assert_eq!(wait_for(&mut child, Duration::from_secs(3)), 130);
    }

    #[test]
    fn a_broken_site_config_stops_only_the_commands_that_take_its_defaults() {
        let bad = here("bad.toml");
        std::fs::write(&bad, "lat = [1, 2]\n").unwrap();
        let run = |args: &[&str]| {
            let o = gc(args).env("GYROCOMPASS_CONFIG", &bad).output().unwrap();
            (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).to_string())
        };
        assert_eq!(run(&["measure", "--help"]).0, 0);
        assert_eq!(run(&["ports"]).0, 0);
        let (c, e) = run(&["budget", "--lat", "55"]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("bad.toml"), "{e}");
    }

    #[test]
    fn a_whole_file_output_never_replaces_a_fifo_a_symlink_an_input_or_a_file_unasked() {
        let cap = capture("rep.capture");
        let before = std::fs::read(&cap).unwrap();
        // Its own input: refused, even with --force, and the capture is intact.
        for force in [false, true] {
            let mut a = vec!["report", &cap, "--html", &cap];
            if force {
                a.push("--force");
            }
            let (c, _, e) = out(&a);
            assert_eq!(c, 2, "{e}");
            assert!(e.contains("never overwritten"), "{e}");
        }
        assert_eq!(std::fs::read(&cap).unwrap(), before);
        // A FIFO (no reader) is written into, not replaced: a failed write, exit 6.
        let f = fifo("page.fifo");
        let (c, _, e) = out(&["report", &cap, "--html", &f]);
        assert_eq!(c, 6, "{e}");
        assert!(std::fs::metadata(&f).unwrap().file_type().is_fifo(), "the FIFO was replaced");
        // /dev/null is written into and stays a device.
        let (c, _, e) = out(&["report", &cap, "--html", "/dev/null"]);
        assert_eq!(c, 0, "{e}");
        // An existing file is kept without --force; a symlink stays a symlink.
        let page = here("page.html");
        std::fs::write(&page, "mine").unwrap();
        let link = here("page-link.html");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&page, &link).unwrap();
        let (c, _, e) = out(&["report", &cap, "--html", link.to_str().unwrap()]);
        assert_eq!(c, 2, "{e}");
        assert_eq!(std::fs::read_to_string(&page).unwrap(), "mine");
        let (c, _, e) = out(&["report", &cap, "--html", link.to_str().unwrap(), "--force"]);
        assert_eq!(c, 0, "{e}");
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert!(std::fs::read_to_string(&page).unwrap().contains("<html"));
    }

    #[test]
    fn an_append_that_fails_leaves_the_file_as_it_was_and_a_torn_last_line_is_closed() {
        let o = here("results.jsonl");
        let _ = std::fs::remove_file(&o);
        let os = o.to_str().unwrap();
        let m = [&SHORT[..], &["--output", os]].concat();
        assert_eq!(out(&m).0, 0);
        let one = std::fs::read(&o).unwrap();
        // Under a file-size limit just above the file: the result still reaches
        // stdout, exit 6, and the file is exactly as it was.
        let lim = (one.len() / 1024 + 1).to_string();
        let mut c = Command::new("bash");
        c.args(["-c", "ulimit -f \"$1\"; shift; exec \"$@\"", "_", &lim, bin()]).args(&m);
        let r = c.env("GYROCOMPASS_CONFIG", "").output().unwrap();
        assert_eq!(r.status.code(), Some(6), "{}", String::from_utf8_lossy(&r.stderr));
        let first = String::from_utf8_lossy(&r.stdout).lines().next().unwrap_or("").to_string();
        assert!(
            serde_json::from_str::<serde_json::Value>(&first).unwrap()["azimuth"]["deg"].is_f64()
        );
        assert_eq!(std::fs::read(&o).unwrap(), one, "a failed append changed the file");
        // A last line without its newline (left by something else): the next
        // result starts its own line and parses.
        let mut f = std::fs::OpenOptions::new().append(true).open(&o).unwrap();
        f.write_all(b"{\"torn\": ").unwrap();
        let (c, _, e) = out(&m);
        assert_eq!(c, 0, "{e}");
        assert!(e.contains("no newline"), "{e}");
        let text = std::fs::read_to_string(&o).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(serde_json::from_str::<serde_json::Value>(lines[2]).is_ok());
    }

    #[test]
    fn a_file_size_limit_is_a_failed_write_after_the_result_not_a_killed_process() {
        let cap = here("lim.capture");
        let _ = std::fs::remove_file(&cap);
        let r = Command::new("bash")
            .args(["-c", "ulimit -f 20; exec \"$@\"", "_", bin()])
            .args(SHORT)
            .arg("--record")
            .arg(&cap)
            .env("GYROCOMPASS_CONFIG", "")
            .output()
            .unwrap();
        assert_eq!(r.status.code(), Some(6), "{}", String::from_utf8_lossy(&r.stderr));
        let first = String::from_utf8_lossy(&r.stdout).lines().next().unwrap_or("").to_string();
        let m: serde_json::Value = serde_json::from_str(&first).unwrap();
        assert!(m["azimuth"]["deg"].is_f64());
    }

    #[test]
    fn two_recordings_to_one_name_cannot_both_get_it() {
        let cap = here("race.capture");
        let _ = std::fs::remove_file(&cap);
        let kids: Vec<_> = (0..6)
            .map(|_| {
                gc(&[&SHORT[..], &["--record", cap.to_str().unwrap()]].concat())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let codes: Vec<i32> =
            kids.into_iter().map(|mut k| wait_for(&mut k, Duration::from_secs(60))).collect();
        assert_eq!(codes.iter().filter(|&&c| c == 0).count(), 1, "{codes:?}");
        assert!(codes.iter().all(|&c| c == 0 || c == 2), "{codes:?}");
        assert_eq!(out(&["replay", cap.to_str().unwrap()]).0, 0, "the one capture replays");
    }

    /// `characterise --port sim --duration 4min` with more arguments.
    fn characterise(more: &[&str]) -> (i32, String, String) {
        out(&[&["characterise", "--port", "sim", "--duration", "4min"][..], more].concat())
    }

    #[test]
    fn characterise_checks_its_files_before_the_unit_and_its_checkpoint_by_digest() {
        let missing = here("no-such-dir/unit.toml");
        let missing = missing.to_str().unwrap();
        let (c, o, e) = characterise(&["--profile-out", missing, "--json"]);
        assert_eq!(c, 2, "{e}");
        assert!(o.is_empty(), "the unit was measured: {o}");
        let (c, o, e) = characterise(&["--checkpoint", missing, "--json"]);
        assert_eq!(c, 2, "{e}");
        assert!(o.is_empty());
        // One flipped bit in a stored angle: refused on --resume, exit 2.
        let ck = here("flip.checkpoint");
        let _ = std::fs::remove_file(&ck);
        let cks = ck.to_str().unwrap();
        let (c, _, e) = characterise(&["--checkpoint", cks, "--json"]);
        assert_eq!(c, 0, "{e}");
        let mut b = std::fs::read(&ck).unwrap();
        let at = b.len() - 100;
        b[at] ^= 0x01;
        std::fs::write(&ck, &b).unwrap();
        let (c, _, e) = characterise(&["--checkpoint", cks, "--resume", "--json"]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("SHA-256"), "{e}");
        // The whole checkpoint resumed with other --positions: a usage error, not the
        // unit's. (More visits than positions: `characterise::checkpoint_tests`.)
        b[at] ^= 0x01;
        std::fs::write(&ck, &b).unwrap();
        let (c, _, e) =
            characterise(&["--positions", "0", "--checkpoint", cks, "--resume", "--json"]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("give the same to resume"), "{e}");
        // --plot naming a file says so.
        let file = here("plotfile");
        std::fs::write(&file, "x").unwrap();
        let (c, _, e) = characterise(&["--plot", file.to_str().unwrap()]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("not a directory"), "{e}");
    }

    #[test]
    fn an_edited_capture_header_is_refused_as_edited() {
        let cap = capture("edit.capture");
        let text = std::fs::read_to_string(&cap).unwrap();
        assert!(text.contains("\"--lat\",\"55.7\""));
        let edited = here("edited.capture");
        std::fs::write(&edited, text.replace("\"--lat\",\"55.7\"", "\"--lat\",\"58.7\"")).unwrap();
        let (c, _, e) = out(&["replay", edited.to_str().unwrap()]);
        assert_eq!(c, 5, "{e}");
        assert!(e.contains("edited"), "{e}");
    }

    #[test]
    fn a_capture_that_ends_in_a_link_failure_replays_to_the_same_exit() {
        let (mut srv, port) = standalone(50);
        let cap = here("cut.capture");
        let _ = std::fs::remove_file(&cap);
        let mut m = gc(&[
            "measure",
            "--lat",
            "55.7",
            "--port",
            &port,
            "--device-speed",
            "50",
            "--dwell",
            "60s",
            "--preliminary",
            "2s",
            "--json",
            "--record",
            cap.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        let _ = srv.kill();
        let _ = srv.wait();
        assert_eq!(wait_for(&mut m, Duration::from_secs(60)), 3);
        let (c, _, e) = out(&["replay", cap.to_str().unwrap()]);
        assert_eq!(c, 3, "{e}");
        assert!(e.contains("as recorded at line"), "{e}");
    }

    #[test]
    fn survey_report_does_not_trust_impossible_values() {
        let p = plan(
            "imp.toml",
            &format!("{PLAN_HEAD}journal = \"{}\"\n", here("imp.jsonl").display()),
            &format!("{STATION}repeats = 2\n"),
        );
        let _ = std::fs::remove_file(here("imp.jsonl"));
        let (c, _, e) = out(&["survey", &p, "--non-interactive"]);
        assert_eq!(c, 0, "{e}");
        let j = std::fs::read_to_string(here("imp.jsonl")).unwrap();
        let mut lines: Vec<serde_json::Value> =
            j.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        lines[1]["measurement"]["azimuth"]["deg"] = 1e308.into();
        lines[1]["measurement"]["azimuth"]["sigma_deg"] = (-1.0).into();
        let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
        std::fs::write(here("imp.jsonl"), text).unwrap();
        let (c, o, e) = out(&["survey", "report", here("imp.jsonl").to_str().unwrap(), "--json"]);
        assert_eq!(c, 0, "{e}");
        assert!(e.contains("not trusted: azimuth 1e308°"), "{e}");
        assert!(!o.contains("-0.3"), "{o}");
    }

    #[test]
    fn the_standalone_unit_stops_on_its_first_signal_turns_a_second_host_away_and_binds_loopback() {
        for sig in ["-TERM", "-INT", "-HUP"] {
            let (mut srv, port) = standalone(20);
            if sig == "-TERM" {
                // One host is served; a second one hears "busy".
                let mut first = gc(&[
                    "measure",
                    "--lat",
                    "55.7",
                    "--port",
                    &port,
                    "--device-speed",
                    "20",
                    "--dwell",
                    "60s",
                    "--preliminary",
                    "2s",
                    "--json",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
                std::thread::sleep(Duration::from_millis(800));
                let (c, _, e) = out(&["info", "--port", &port]);
                assert_eq!(c, 3, "{e}");
                assert!(e.contains("busy"), "{e}");
                let _ = first.kill();
                let _ = first.wait();
            }
            signal(srv.id(), sig);
            assert_eq!(wait_for(&mut srv, Duration::from_secs(3)), 130, "{sig}");
        }
        let (c, _, e) = out(&["sim", "--tcp", "0.0.0.0:0", "--scenario", "speed=1"]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("--all-interfaces"), "{e}");
    }

    #[test]
    fn errors_found_before_the_unit_are_usage_errors_with_a_clear_message() {
        let x = here("same.out");
        let _ = std::fs::remove_file(&x);
        let xs = x.to_str().unwrap();
        let cases: Vec<(Vec<&str>, i32, &str)> = vec![
            (
                vec![
                    "measure",
                    "--lat",
                    "55.7",
                    "--port",
                    "sim",
                    "--scheme",
                    "multi",
                    "--dwell",
                    "10s",
                    "--preliminary",
                    "2s",
                ],
                2,
                "each needs at least",
            ),
            (vec!["plan", "--lat", "55.7", "--scheme", ""], 2, "at least one scheme"),
            (vec!["montecarlo", "--lat", "", "-n", "2"], 2, "--lat"),
            (vec!["montecarlo", "--lat", "nan", "-n", "2"], 2, "is not a latitude"),
            (
                vec!["measure", "--lat", "55.7", "--port", "sim", "--record", xs, "--output", xs],
                2,
                "two files",
            ),
            (vec!["conformance", "--port", "sim:ber=1e-3,seed=3"], 3, "not judged"),
        ];
        for (a, code, msg) in cases {
            let (c, _, e) = out(&a);
            assert_eq!(c, code, "{a:?}: {e}");
            assert!(e.contains(msg), "{a:?}: {e}");
        }
    }
}
