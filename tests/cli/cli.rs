//! The command line: documented exit codes and clear errors for bad input of every
//! kind, never a panic; the budget figures of the paper's worked example.

use std::io::Write;
use std::process::{Command, Output};
use std::sync::Mutex;
use std::time::Duration;

use crate::common::bin;

static PTY: Mutex<()> = Mutex::new(());

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).env_remove("GYROCOMPASS_PORT").output().unwrap()
}

fn code_and_err(args: &[&str]) -> (i32, String) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    (o.status.code().unwrap(), err)
}

#[test]
fn bad_flags_are_usage_errors_exit_2() {
    for (args, needle) in [
        (vec!["measure", "--lat", "95", "--port", "sim"], "latitude"),
        (vec!["measure", "--lat", "nan", "--port", "sim"], "latitude"),
        (vec!["measure", "--lat", "-85", "--port", "sim"], "latitude"),
        (vec!["measure", "--lat", "55.7", "--port", "sim", "--scheme", "zigzag"], "unknown scheme"),
        (vec!["measure", "--lat", "55.7", "--port", "sim:azimth=3"], "unknown sim key"),
        (vec!["measure", "--lat", "55.7", "--port", "sim:pitch=45"], "pitch"),
        (vec!["measure", "--lat", "55.7", "--port", "sim", "--dwell=-3s"], "duration"),
        (vec!["measure", "--lat", "55.7", "--port", "sim", "--profile", "dup9"], "unknown profile"),
        (
            vec!["measure", "--lat", "55.7", "--port", "sim", "--set", "bogus=1"],
            "unknown profile parameter",
        ),
        (vec!["measure", "--lat", "55.7"], "--port"),
        (vec!["budget", "--lat", "91"], "latitude"),
        (vec!["rotate", "16", "--port", "sim"], "16"),
        (vec!["sim", "--pty", "--scenario", "speed=0"], "real clock"),
    ] {
        let (code, err) = code_and_err(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    }
}

#[test]
fn a_port_that_does_not_exist_is_exit_3() {
    let (code, err) = code_and_err(&["measure", "--lat", "55.7", "--port", "/dev/ttyNOPE9"]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("cannot open serial port") && err.contains("ttyNOPE9"), "{err}");
    let (code, err) = code_and_err(&["info", "--port", "tcp:127.0.0.1:1"]);
    assert_eq!(code, 3, "{err}");
}

#[test]
fn a_port_where_nothing_answers_is_exit_3() {
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let (_master, slave) = serialport::TTYPort::pair().unwrap();
    let path = serialport::SerialPort::name(&slave).unwrap();
    let (code, err) = code_and_err(&["measure", "--lat", "55.7", "--port", &path]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("IDENTIFY: no valid reply") && err.contains("nothing at all"), "{err}");
}

#[test]
fn a_port_that_answers_garbage_is_exit_3() {
    let _g = PTY.lock().unwrap_or_else(|e| e.into_inner());
    let (mut master, slave) = serialport::TTYPort::pair().unwrap();
    let path = serialport::SerialPort::name(&slave).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let t = std::thread::spawn(move || {
        let mut x = 12345u32;
        while !s2.load(std::sync::atomic::Ordering::Relaxed) {
            let junk: Vec<u8> = (0..64)
                .map(|_| {
                    x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    (x >> 16) as u8
                })
                .collect();
            let _ = master.write_all(&junk);
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let (code, err) = code_and_err(&["info", "--port", &path]);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    t.join().unwrap();
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("rejected frames"), "{err}");
}

#[test]
fn measure_on_sim_prints_one_json_object_and_appends_output() {
    let dir = std::env::temp_dir().join(format!("gc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("results.jsonl");
    for _ in 0..2 {
        let o =
            run(&["measure", "--lat", "55.7", "--port", "sim", "--output", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["schema"], "gyrocompass/measurement/v1");
        assert_eq!(v["device"]["simulated"], true);
    }
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 2);
    let o = run(&[
        "measure",
        "--lat",
        "55.7",
        "--port",
        "sim",
        "--format",
        "text",
        "--units",
        "deg,dms,mil6400,gon",
    ]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("azimuth")
            && s.contains("mil (6400)")
            && s.contains("gon")
            && s.contains("SIMULATED"),
        "{s}"
    );
}

#[test]
fn a_bump_is_exit_4_with_a_json_error_object() {
    let o = run(&["measure", "--lat", "55.7", "--port", "sim:bump_at=120"]);
    assert_eq!(o.status.code(), Some(4), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["schema"], "gyrocompass/error/v1");
    assert_eq!(v["exit_code"], 4);
    assert!(v["error"].as_str().unwrap().contains("moved"));
}

#[test]
fn budget_reproduces_the_paper() {
    let get = |profile: &str| {
        let o = run(&["budget", "--lat", "70", "--profile", profile, "--json"]);
        assert!(o.status.success());
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["budget"].clone()
    };
    let b = get("dup4");
    let sigma_arcmin = b["sigma_deg"].as_f64().unwrap() * 60.0;
    assert!((sigma_arcmin - 8.9).abs() <= 0.1, "{sigma_arcmin}′");
    let drift = b["terms"].as_array().unwrap().iter().find(|t| t["name"] == "drift").unwrap();
    assert!((drift["sigma_deg"].as_f64().unwrap() * 60.0 - 8.8).abs() <= 0.05);
    let m = get("dup4m")["sigma_deg"].as_f64().unwrap() * 60.0;
    assert!((m - 2.9).abs() <= 0.1, "dup4m {m}′");
    let o = run(&["budget", "--lat", "70", "--profile", "dup4"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("p = 0.9"));
}

#[test]
fn montecarlo_runs_and_reports_every_field() {
    let o = run(&[
        "montecarlo",
        "-n",
        "4",
        "--lat",
        "35,-45",
        "--scheme",
        "classic,symmetric",
        "--json",
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cs = v["configs"].as_array().unwrap();
    assert_eq!(cs.len(), 4);
    for c in cs {
        for k in [
            "profile",
            "latitude_deg",
            "scheme",
            "drift",
            "n",
            "bias_deg",
            "rms_deg",
            "p90_abs_deg",
            "mean_sigma_deg",
            "mean_p90_deg",
            "coverage_p90",
            "limit_deg",
            "efficiency",
            "wall_ms_per_measurement",
        ] {
            assert!(c.get(k).is_some(), "{k}");
        }
        assert_eq!(c["n"], 4);
        assert_eq!(c["failures"], 0);
    }
    let (code, err) = code_and_err(&["montecarlo", "--drift", "pink"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn montecarlo_figures_are_the_same_on_any_threads_and_over_bytes() {
    // Every figure but the wall times, as the JSON gives it.
    let figures = |extra: &[&str]| {
        let mut args = vec!["montecarlo", "-n", "80", "--dwell", "60s", "--seed", "5", "--json"];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for k in ["wall_s", "measurements_per_s", "threads"] {
            v.as_object_mut().unwrap().remove(k);
        }
        for c in v["configs"].as_array_mut().unwrap() {
            c.as_object_mut().unwrap().remove("wall_ms_per_measurement");
        }
        v.to_string()
    };
    let one = figures(&["--threads", "1"]);
    // The sums of many runs in the order they finished differed in the last bit.
    assert_eq!(one, figures(&["--threads", "2"]));
    assert_eq!(one, figures(&["--threads", "2", "--bytes"]));
}

#[test]
fn unit_commands_record_and_replay_to_the_same_output() {
    let dir = std::env::temp_dir().join(format!("gc-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for args in [
        vec!["info", "--json"],
        vec!["status", "--json"],
        vec!["rotate", "5", "--json"],
        vec!["reset", "--json"],
    ] {
        let cap = dir.join(format!("{}.capture", args[0]));
        let mut a = args.clone();
        a.extend(["--port", "sim", "--record", cap.to_str().unwrap()]);
        let rec = run(&a);
        assert!(rec.status.success(), "{args:?}: {}", String::from_utf8_lossy(&rec.stderr));
        let rep = run(&["replay", cap.to_str().unwrap()]);
        assert!(rep.status.success(), "{args:?}: {}", String::from_utf8_lossy(&rep.stderr));
        assert_eq!(rec.stdout, rep.stdout, "{args:?}");
        assert!(std::fs::read_to_string(&cap).unwrap().trim_end().ends_with("# end: ok"));
    }
}

#[test]
fn a_measurement_that_fails_a_self_check_is_exit_4_with_what_to_do() {
    for (port, needle) in [
        ("sim:seed=3,bump_at=29.5,bump_az=0,bump_tilt=1", "check `tilt_consistency` failed"),
        ("sim:seed=3,bump_at=265,bump_az=0,bump_tilt=0.2", "re-level"),
        ("sim:seed=3,counter_stuck_at=100", "check `gyro_counter` failed in `minus`"),
        ("sim:seed=3,counter_saturate_at=0", "sits at its limit"),
        ("sim:seed=3,lat=20", "implies |φ| ≈ 19"),
        ("sim:seed=3,bump_at=150", "the housing moved during `plus`"),
    ] {
        let (code, err) = code_and_err(&["measure", "--lat", "55.7", "--port", port]);
        assert_eq!(code, 4, "{port}: {err}");
        assert!(err.contains(needle), "{port}: `{needle}` not in {err}");
    }
    // The issue's own case: the host told 80°, the unit at 20°.
    let (code, err) = code_and_err(&["measure", "--lat", "80", "--port", "sim:seed=3,lat=20"]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("check `latitude` failed"), "{err}");
}

#[test]
fn self_test_runs_the_units_built_in_test() {
    let o = run(&["self-test", "--port", "sim", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["passed"], true);
    assert_eq!(v["failed"].as_array().unwrap().len(), 0);
}

fn plan_device_time(v: &serde_json::Value) -> f64 {
    v["schemes"][0]["device_time_s"].as_f64().unwrap()
}

#[test]
fn a_target_plans_the_dwells_and_the_measurement_stops_at_it() {
    // `plan` and `measure --target` agree on the plan; the last dwell ends when the
    // measurement's own bound reaches the target.
    let o = run(&["plan", "--lat", "55.7", "--target", "10′", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let classic = &v["schemes"][0];
    let d = classic["dwell_s"].as_f64().unwrap();
    assert!(classic["p90_deg"].as_f64().unwrap() <= 10.0 / 60.0);
    assert!(d > 30.0 && d < 230.0, "{d}");
    let o = run(&["measure", "--lat", "55.7", "--port", "sim", "--target", "10arcmin"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The first fine dwell is the plan scaled by the noise it shows.
    let first = m["phases"][2]["duration_s"].as_f64().unwrap();
    assert!(first > 0.8 * d - 0.05 && first < 2.0 * d, "{first} vs {d}");
    assert!(m["azimuth"]["p90_deg"].as_f64().unwrap() <= 10.0 / 60.0, "{}", m["azimuth"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains(&format!("plan: dwells of {d:.0} s")));
    // The measurement takes about the time the plan says (the last dwell varies
    // with the noise the data show).
    let (took, planned) = (m["duration_s"].as_f64().unwrap(), plan_device_time(&v));
    assert!(took > 0.75 * planned && took < 1.5 * planned, "{took} s vs {planned} s");
    for bad in [
        vec!["measure", "--lat", "55.7", "--port", "sim", "--target", "10"],
        vec!["measure", "--lat", "55.7", "--port", "sim", "--target", "1″"],
        vec!["measure", "--lat", "55.7", "--port", "sim", "--target", "10′", "--dwell", "60s"],
        vec!["measure", "--lat", "55.7", "--port", "sim", "--max-time", "20s"],
        // A limit no measurement keeps to, beside a target too (it ran 20 s anyway).
        vec!["measure", "--lat", "55.7", "--port", "sim", "--target", "10′", "--max-time", "30s"],
        vec!["plan", "--lat", "95", "--target", "10′"],
        // No scheme reaches it (one that does is a row; see below).
        vec!["plan", "--lat", "55.7", "--target", "1″"],
        vec!["plan", "--lat", "55.7", "--max-time", "30s"],
    ] {
        let (code, err) = code_and_err(&bad);
        assert_eq!(code, 2, "{bad:?}: {err}");
    }
    let (_, err) = code_and_err(&[
        "measure",
        "--lat",
        "55.7",
        "--port",
        "sim",
        "--target",
        "10′",
        "--max-time",
        "1s",
    ]);
    assert!(err.contains("--max-time") && err.contains("allow at least"), "{err}");
    // The flag that was given is named, and one reason shared by every scheme once.
    let (code, err) = code_and_err(&["plan", "--lat", "55.7", "--dwell", "1s"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--dwell: no scheme has a plan") && err.matches("give at least").count() == 1,
        "{err}"
    );
    let (_, err) = code_and_err(&["plan", "--lat", "55.7", "--target", "1″"]);
    assert!(err.contains("a target of 1.0″ (p90) is out of reach for dup4 at 55.7°"), "{err}");
    // Out of reach for one scheme, in reach for another: a plan, and the reason.
    let o = run(&["plan", "--lat", "70", "--profile", "dup4m", "--target", "3′", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v["schemes"].as_array().unwrap();
    assert!(rows[0]["error"].as_str().unwrap().contains("out of reach"), "{v}");
    assert!(rows[1]["dwell_s"].as_f64().is_some(), "{v}");
    let (code, err) = code_and_err(&["measure", "--lat", "55.7", "--port", "sim", "--dwell", "1s"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a dwell of 1 s is too short: give at least 2 s"), "{err}");
}

#[test]
fn text_for_people_json_in_a_pipe_and_error_bars_in_the_units_asked() {
    // In a pipe (as here) `auto` is JSON; --json says so explicitly.
    for extra in [vec![], vec!["--json"]] {
        let mut args = vec!["measure", "--lat", "55.7", "--port", "sim", "--dwell", "20s"];
        args.extend(extra);
        let o = run(&args);
        assert!(serde_json::from_slice::<serde_json::Value>(&o.stdout).is_ok(), "{args:?}");
    }
    let o = run(&[
        "measure",
        "--lat",
        "55.7",
        "--port",
        "sim",
        "--dwell",
        "20s",
        "--format",
        "text",
        "--units",
        "gon,mil6400",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains(" gon") && text.contains("mgon") && text.contains(" mil (1σ)"), "{text}");
    assert!(!text.contains('′'), "no arcmin when gon and mils are asked: {text}");
    // The hemisphere spelt out: the gyro cannot check a latitude's sign.
    assert!(text.contains("latitude  55.7° N  "), "{text}");
    let o =
        run(&["measure", "--lat", "-33.9", "--port", "sim", "--dwell", "20s", "--format", "text"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("latitude  33.9° S  "), "{text}");
    let (code, _) =
        code_and_err(&["measure", "--lat", "55.7", "--port", "sim", "--json", "--format", "text"]);
    assert_eq!(code, 2);
}

#[test]
fn every_profile_parameter_is_listed_by_the_program_and_in_the_docs() {
    let o = std::process::Command::new(crate::common::bin())
        .args(["budget", "--list-params", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let docs =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/error-budget.md"))
            .unwrap();
    let keys: Vec<&str> =
        v["params"].as_array().unwrap().iter().map(|p| p["key"].as_str().unwrap()).collect();
    assert_eq!(keys.len(), gyrocompass::profile::PARAMS.len());
    for k in keys {
        assert!(docs.contains(&format!("| `{k}` |")), "docs/error-budget.md does not list `{k}`");
    }
}

#[test]
fn latitudes_with_a_hemisphere_or_in_dms_are_taken() {
    for (lat, want) in [("55.7N", 55.7), ("55°42′N", 55.7), ("33.9S", -33.9)] {
        let port = format!("sim:lat={want}");
        let o = std::process::Command::new(crate::common::bin())
            .args([
                "measure",
                "--lat",
                lat,
                "--port",
                &port,
                "--dwell",
                "20s",
                "--preliminary",
                "2s",
                "--json",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{lat}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!((v["latitude_deg"].as_f64().unwrap() - want).abs() < 1e-9, "{lat}");
        assert_eq!(v["program"]["name"], "gyrocompass");
    }
    let o = std::process::Command::new(crate::common::bin())
        .args(["measure", "--lat", "-33.9S", "--port", "sim"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// In a pipe every command's JSON is one object a line (`jq -c`, `grep`, line
/// tools), and `--pretty` indents it; `-q` leaves stderr empty on success.
#[test]
fn every_commands_json_is_one_object_a_line_and_quiet_is_quiet() {
    let cap = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/sessions/classic_0.capture");
    // A survey's journal for `survey report --json`.
    let dir = std::env::temp_dir().join(format!("gc-json-lines-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("plan.toml"),
        "port = \"sim\"\ndwell = \"10s\"\npreliminary = \"2s\"\n[[station]]\nid = \"A\"\nlat = 55.7\nlon = 37.6\n",
    )
    .unwrap();
    let o = std::process::Command::new(crate::common::bin())
        .args(["survey", "--non-interactive"])
        .arg(dir.join("plan.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let journal_s = dir.join("plan.jsonl").display().to_string();
    let cases: &[&[&str]] = &[
        &["plan", "--lat", "55.7", "--json"],
        &["budget", "--lat", "55.7", "--json"],
        &["budget", "--list-params", "--json"],
        &["info", "--port", "sim", "--json"],
        &["status", "--port", "sim", "--json"],
        &["ports", "--json"],
        &[
            "montecarlo",
            "-n",
            "2",
            "--lat",
            "55.7",
            "--scheme",
            "classic",
            "--drift",
            "white",
            "--json",
        ],
        &[
            "measure",
            "--lat",
            "55.7",
            "--port",
            "sim",
            "--dwell",
            "5s",
            "--preliminary",
            "2s",
            "--json",
        ],
        &["decode", cap, "--json"],
        &["replay", cap],
        &["conformance", "--port", "sim", "--json"],
        &["self-test", "--port", "sim", "--json"],
        &["rotate", "3", "--port", "sim", "--json"],
        &["reset", "--port", "sim", "--json"],
        &["characterise", "--port", "sim", "--duration", "2min", "--json"],
        &["survey", "report", journal_s.as_str(), "--json"],
    ];
    let mut schemas = vec![];
    for args in cases {
        let o = std::process::Command::new(crate::common::bin()).args(*args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8(o.stdout).unwrap();
        assert!(!out.trim().is_empty(), "{args:?}: nothing on stdout");
        for (i, l) in out.lines().filter(|l| !l.is_empty()).enumerate() {
            let v: serde_json::Value =
                serde_json::from_str(l).unwrap_or_else(|e| panic!("{args:?}: {e}: {l:.80}"));
            assert!(v.is_object(), "{args:?}: not an object: {l:.80}");
            // The envelope (docs/output.md): the schema and the program, on the
            // first line (decode's frames follow their header line).
            if i == 0 {
                let schema = v["schema"].as_str().unwrap_or_default();
                assert!(
                    schema.starts_with("gyrocompass/") && schema.ends_with("/v1"),
                    "{args:?}: schema {schema:?}"
                );
                assert_eq!(v["program"]["name"], "gyrocompass", "{args:?}");
                assert!(v["program"]["version"].is_string(), "{args:?}");
                schemas.push(schema.to_string());
            }
        }
    }
    // Every schema is in docs/output.md's envelope table.
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/output.md")).unwrap();
    for s in &schemas {
        assert!(doc.contains(&format!("`{s}`")), "docs/output.md does not name {s}");
    }
    let pretty = std::process::Command::new(crate::common::bin())
        .args(["plan", "--lat", "55.7", "--json", "--pretty"])
        .output()
        .unwrap();
    let text = String::from_utf8(pretty.stdout).unwrap();
    assert!(text.lines().count() > 10, "{text:.200}");
    assert!(serde_json::from_str::<serde_json::Value>(&text).is_ok());
    // -q: a measurement that plans aloud (a target) says nothing, and its result
    // is on stdout.
    for extra in [["--dwell", "20s"], ["--target", "10′"]] {
        let o = std::process::Command::new(crate::common::bin())
            .args(["-q", "measure", "--lat", "55.7", "--port", "sim"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(o.stderr.is_empty(), "-q {extra:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1);
    }
}

/// `decode --json` gives every message's fields by their names in
/// docs/protocol.md: a script rebuilds the gyro's angle series from them alone,
/// and it is the series the frames carry.
#[test]
fn decode_json_gives_every_field_and_the_angle_series_rebuilds_from_them() {
    use gyrocompass_protocol::{Decoder, Message};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/sessions/classic_0.capture");
    let o = std::process::Command::new(crate::common::bin())
        .args(["decode", path, "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let mut weight_narcsec = None;
    let mut series: Vec<(u64, f64)> = vec![];
    for l in String::from_utf8(o.stdout).unwrap().lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let f = &v["fields"];
        match v["type"].as_str() {
            Some("IDENTIFY_REPLY") => weight_narcsec = f["pulse_weight_narcsec"].as_f64(),
            Some("SAMPLES") => {
                for s in f.as_array().unwrap() {
                    let arcsec =
                        s["gyro_pulses"].as_f64().unwrap() * weight_narcsec.unwrap() * 1e-9;
                    series.push((s["time_us"].as_u64().unwrap(), arcsec));
                }
            }
            Some("STATUS_REPLY") => assert!(f["state"].is_string() && f["uptime_us"].is_u64()),
            _ => {}
        }
    }
    // The same series from the frames themselves.
    let cap = gyrocompass::capture::Capture::read(path.as_ref()).unwrap();
    let mut dec = Decoder::new();
    let mut want = vec![];
    for r in cap.records.iter().filter(|r| r.dir == gyrocompass::capture::Dir::ToHost) {
        for &b in cap.bytes(r) {
            if let Some(Ok(fr)) = dec.push(b) {
                if let Ok(Message::Samples(batch)) = Message::from_frame(&fr) {
                    for s in batch.as_slice() {
                        want.push((s.time_us, s.gyro_pulses as f64 * 0.8237));
                    }
                }
            }
        }
    }
    assert!(series.len() > 1000, "{} samples", series.len());
    assert_eq!(series.len(), want.len());
    for (a, b) in series.iter().zip(&want) {
        assert_eq!(a.0, b.0);
        assert!((a.1 - b.1).abs() < 1e-6, "{a:?} {b:?}");
    }
}

#[test]
fn a_bare_number_is_refused_for_every_duration_and_angle_with_the_unit_named() {
    let dir = std::env::temp_dir().join(format!("gc-bare-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, "port = \"sim\"\ndwell = \"60\"\n[[station]]\nid = \"A\"\nlat = 55.7\n")
        .unwrap();
    let cases: Vec<Vec<String>> = [
        &["measure", "--lat", "55.7", "--port", "sim", "--dwell", "5"][..],
        &["measure", "--lat", "55.7", "--port", "sim", "--target", "10"],
        &["measure", "--lat", "55.7", "--port", "sim", "--max-time", "3"],
        &["plan", "--lat", "55.7", "--preliminary", "3"],
        &["montecarlo", "-n", "2", "--dwell", "30"],
        &["characterise", "--port", "sim", "--duration", "60"],
        &[
            "survey",
            "--non-interactive",
            "--gnss",
            "file:/dev/null",
            "--gnss-timeout",
            "5",
            "x.toml",
        ],
    ]
    .iter()
    .map(|a| a.iter().map(|s| s.to_string()).collect())
    .chain([vec!["survey".into(), plan.display().to_string(), "--non-interactive".into()]])
    .collect();
    for args in &cases {
        let o = std::process::Command::new(crate::common::bin()).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("bare number") || err.contains("with its unit"), "{args:?}: {err}");
    }
    // With the unit, the same values are taken; `--heading-check 0` (off) needs none.
    let o = std::process::Command::new(crate::common::bin())
        .args(["plan", "--lat", "55.7", "--dwell", "5s", "--heading-check", "0", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}
