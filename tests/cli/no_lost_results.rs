//! A finished measurement is never lost: bad output paths are refused before any
//! work, a result reaches stdout whatever happens to the files after it, appends
//! never interleave, a signal leaves the unit idle and the capture whole, and the
//! survey journal counts every measurement once.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{bin, interrupt};

const SHORT: [&str; 4] = ["--dwell", "20s", "--preliminary", "3s"];

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gc-lost-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn measure(args: &[&str]) -> Output {
    Command::new(bin()).args(["measure", "--lat", "55.7"]).args(SHORT).args(args).output().unwrap()
}

/// The first JSON line on stdout (a result; after it, an exit-6 error object may follow).
fn stdout_json(o: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(text.lines().next().unwrap_or(""))
        .unwrap_or_else(|_| panic!("stdout: {text}"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_bad_output_path_is_refused_before_the_unit_is_touched() {
    let d = tmp("paths");
    let nodir = d.join("nodir/x.jsonl");
    for (path, what) in
        [(nodir.to_str().unwrap(), "No such file"), (d.to_str().unwrap(), "directory")]
    {
        let t = Instant::now();
        let o = measure(&["--port", "sim", "--output", path]);
        assert_eq!(o.status.code(), Some(2), "{path}: {}", stderr(&o));
        assert!(stderr(&o).contains(what), "{}", stderr(&o));
        assert!(stdout_json(&o)["error"].as_str().unwrap().contains("--output"));
        assert!(t.elapsed() < Duration::from_secs(5));
    }
    let o = measure(&["--port", "sim", "--record", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn a_full_disk_after_the_result_keeps_it_on_stdout_with_exit_6() {
    // --output on a full disk: a file-size limit below the record's length.
    let d = tmp("full");
    let out = d.join("full.jsonl");
    let _ = std::fs::remove_file(&out);
    let o = Command::new("bash")
        .args(["-c", "ulimit -f 1; exec \"$@\"", "_", bin(), "measure", "--lat", "55.7"])
        .args(["--dwell", "10s", "--preliminary", "2s", "--port", "sim", "--output"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", stderr(&o));
    assert!(stdout_json(&o)["azimuth"]["deg"].is_number());
    assert!(stderr(&o).contains("the result is on stdout"), "{}", stderr(&o));
    // stdout itself on a full disk: not silent.
    let o = Command::new("bash")
        .args(["-c", "ulimit -f 1; exec \"$@\" > \"$0\""])
        .arg(d.join("stdout.json"))
        .args([bin(), "measure", "--lat", "55.7", "--port", "sim"])
        .args(SHORT)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", stderr(&o));
    assert!(stderr(&o).contains("standard output could not be written"), "{}", stderr(&o));
    // The JSON log on a full disk: not silent either.
    let log = d.join("log.jsonl");
    let _ = std::fs::remove_file(&log);
    let o = Command::new("bash")
        .args(["-c", "ulimit -f 1; exec \"$@\"", "_", bin(), "-v", "measure", "--lat", "55.7"])
        .args(["--port", "sim", "--log-json"])
        .arg(&log)
        .args(SHORT)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", stderr(&o));
    assert!(stdout_json(&o)["azimuth"]["deg"].is_number());
    // A closed pipe stays quiet.
    let mut child = Command::new(bin())
        .args(["measure", "--lat", "55.7", "--port", "sim"])
        .args(SHORT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(!stderr(&o).contains("error"), "{}", stderr(&o));
}

#[test]
fn a_capture_that_fills_the_disk_does_not_cost_the_result() {
    let d = tmp("ulimit");
    let cap = d.join("big.capture");
    let out = d.join("out.jsonl");
    // 100 blocks of 512 bytes: the capture of a 20-s run is about 500 KB.
    let script = format!(
        "trap '' XFSZ; ulimit -f 100; exec {} measure --lat 55.7 --port sim:seed=3 {} --record {} --output {}",
        bin(),
        SHORT.join(" "),
        cap.display(),
        out.display()
    );
    let o = Command::new("bash").args(["-c", &script]).output().unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", stderr(&o));
    let v = stdout_json(&o);
    assert!(v["azimuth"]["deg"].is_number());
    assert!(v["warnings"].to_string().contains("capture could not be written"), "{v}");
    let line = std::fs::read_to_string(&out).unwrap();
    assert_eq!(line.lines().count(), 1);
    // What was written of the capture decodes, up to the tear.
    let o = Command::new(bin()).arg("decode").arg(&cap).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn concurrent_appends_never_glue_lines() {
    let d = tmp("concurrent");
    let shared = d.join("shared.jsonl");
    let workers: Vec<_> = (0..8)
        .map(|w| {
            let shared = shared.clone();
            std::thread::spawn(move || {
                for k in 0..20 {
                    let seed = format!("sim:seed={}", w * 100 + k);
                    let o = Command::new(bin())
                        .args(["measure", "--lat", "55.7", "--port", &seed])
                        .args(["--dwell", "2s", "--preliminary", "1s", "--output"])
                        .arg(&shared)
                        .output()
                        .unwrap();
                    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
                }
            })
        })
        .collect();
    for w in workers {
        w.join().unwrap();
    }
    let text = std::fs::read_to_string(&shared).unwrap();
    let mut scenarios: Vec<String> = text
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("every line parses");
            v["device"]["scenario"].as_str().unwrap().to_string()
        })
        .collect();
    assert_eq!(scenarios.len(), 160);
    scenarios.sort();
    scenarios.dedup();
    assert_eq!(scenarios.len(), 160, "every result present once");
}

#[test]
fn record_refuses_to_overwrite_without_force() {
    let d = tmp("force");
    let cap = d.join("a.capture");
    let c = cap.to_str().unwrap();
    assert!(measure(&["--port", "sim", "--record", c]).status.success());
    let before = std::fs::read(&cap).unwrap();
    let o = measure(&["--port", "sim:seed=9", "--record", c]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&cap).unwrap(), before, "the capture is untouched");
    assert!(measure(&["--port", "sim:seed=9", "--record", c, "--force"]).status.success());
}

/// A standalone simulated unit on TCP with `scenario` (its speed factor among the
/// keys); returns the child and `tcp:ADDR`.
fn standalone(scenario: &str) -> (std::process::Child, String) {
    let mut child = Command::new(bin())
        .args(["sim", "--tcp", "127.0.0.1:0", "--scenario", scenario])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    let addr = line.trim().trim_start_matches("tcp:").to_string();
    (child, format!("tcp:{addr}"))
}

#[test]
fn ctrl_c_stops_the_unit_returns_the_platform_and_closes_the_capture() {
    let d = tmp("sigint");
    let (mut unit, port) = standalone("speed=50");
    let cap = d.join("int.capture");
    let child = Command::new(bin())
        .args(["measure", "--lat", "55.7", "--port", &port, "--device-speed", "50", "--record"])
        .arg(&cap)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // 3 s of wall time is 150 s of device time: inside "+".
    std::thread::sleep(Duration::from_secs(3));
    interrupt(child.id());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let v = stdout_json(&o);
    assert_eq!(v["interrupted"], true, "{v}");
    assert!(v["error"].as_str().unwrap().contains("platform returned to position 0"), "{v}");
    let st = Command::new(bin()).args(["status", "--json", "--port", &port]).output().unwrap();
    let st: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(st["state"], "idle", "{st}");
    assert_eq!(st["position"], 0, "{st}");
    unit.kill().unwrap();
    let _ = unit.wait();
    let text = std::fs::read_to_string(&cap).unwrap();
    assert!(text.trim_end().ends_with("# end: interrupted"), "{}", &text[text.len() - 200..]);
    let o = Command::new(bin()).arg("decode").arg(&cap).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // The replay reproduces the interruption, byte for byte.
    let o = Command::new(bin()).arg("replay").arg(&cap).output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
}

#[test]
fn two_signals_at_once_are_one_request_and_still_leave_the_unit_idle() {
    // `timeout -s INT` signals the command and then its process group: two SIGINTs
    // a moment apart. They were a "second Ctrl-C" and ended the process at once, with
    // the unit still accumulating (two runs in three, by hand); they are one request.
    let (mut unit, port) = standalone("speed=50");
    for attempt in 1..=3 {
        let child = Command::new(bin())
            .args(["measure", "--lat", "55.7", "--port", &port, "--device-speed", "50", "--json"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(2500));
        interrupt(child.id());
        interrupt(child.id());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "attempt {attempt}: {}", stderr(&o));
        let v = stdout_json(&o);
        assert_eq!(v["interrupted"], true, "attempt {attempt}: {v}");
        assert_eq!(unit_state(&port), ("idle".to_string(), 0), "attempt {attempt}");
    }
    unit.kill().unwrap();
    let _ = unit.wait();
}

/// The unit's state and platform position, as `gyrocompass status` reads them.
fn unit_state(port: &str) -> (String, u64) {
    let st = Command::new(bin()).args(["status", "--json", "--port", port]).output().unwrap();
    let st: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    (st["state"].as_str().unwrap_or("?").to_string(), st["position"].as_u64().unwrap_or(99))
}

#[test]
fn a_failed_measurement_leaves_the_unit_idle_at_position_0() {
    // A self-check after the last dwell (the latitude typed wrong: the unit is at
    // 55.7°), and a bump 24 s of device time after the unit started: in a dwell or a
    // turn, as the host's connection takes its time (motion or a tilt change), each
    // on a unit of its own.
    for (speed, fault, lat, what) in [
        ("100", "", "35", "check `latitude` failed"),
        ("10", ",bump_at=24", "55.7", "set it steady"),
    ] {
        let scenario = format!("speed={speed}{fault}");
        let (mut unit, port) = standalone(&scenario);
        let o = Command::new(bin())
            .args(["measure", "--lat", lat, "--port", &port, "--device-speed", speed])
            .args(["--dwell", "20s", "--preliminary", "3s"])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(4), "{scenario}: {}", stderr(&o));
        assert!(stderr(&o).contains(what), "{scenario}: {}", stderr(&o));
        assert_eq!(unit_state(&port), ("idle".to_string(), 0), "{scenario}");
        unit.kill().unwrap();
        let _ = unit.wait();
    }
}

fn plan(dir: &Path, port: &str, extra: &str) -> PathBuf {
    let p = dir.join("plan.toml");
    std::fs::write(
        &p,
        format!(
            r#"port = "{port}"
dwell = "20s"
preliminary = "3s"
journal = "survey.jsonl"
{extra}

[[station]]
id = "A1"
lat = 55.7
repeats = 2

[[station]]
id = "B2"
lat = 60.0
repeats = 1
"#
        ),
    )
    .unwrap();
    p
}

fn survey(args: &[&str]) -> Output {
    Command::new(bin()).arg("survey").args(args).arg("--non-interactive").output().unwrap()
}

fn report(journal: &Path) -> (Output, serde_json::Value) {
    let o = Command::new(bin()).args(["survey", "report", "--json"]).arg(journal).output().unwrap();
    let v = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (o, v)
}

#[test]
fn the_journal_counts_each_measurement_once_and_says_what_it_skipped() {
    let d = tmp("journal");
    let p = plan(&d, "sim", "");
    let o = survey(&[p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = d.join("survey.jsonl");
    let text = std::fs::read_to_string(&j).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    let (_, v) = report(&j);
    assert_eq!(v["stations"][0]["n"], 2);
    let se = v["stations"][0]["se_deg"].as_f64().unwrap();

    // A duplicated line: reported, counted once.
    let dup = format!("{text}{}\n", lines[0]);
    std::fs::write(&j, &dup).unwrap();
    let (o, v) = report(&j);
    assert_eq!(v["stations"][0]["n"], 2, "{v}");
    assert_eq!(v["stations"][0]["se_deg"].as_f64().unwrap(), se);
    assert!(stderr(&o).contains("line 4: a duplicate of line 1"), "{}", stderr(&o));

    // A byte that is not UTF-8: that line is reported by number, the rest is read.
    let mut bad = text.clone().into_bytes();
    bad.extend_from_slice(b"{\"x\": \"\xff\"}\n");
    std::fs::write(&j, &bad).unwrap();
    let (o, v) = report(&j);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(v["stations"][0]["n"], 2);
    assert!(stderr(&o).contains("line 4: not UTF-8"), "{}", stderr(&o));

    // A complete record that lost only its newline is kept; the survey resumes
    // without measuring it again.
    std::fs::write(&j, text.trim_end_matches('\n')).unwrap();
    let o = survey(&[p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("a complete record without its newline: kept"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("measuring"), "nothing measured again: {}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&j).unwrap(), text);
}

#[test]
fn a_plan_whose_simulated_unit_names_its_seed_runs() {
    // Each station and repeat gets its own seed derived from the plan's.
    let d = tmp("seeded");
    let p = plan(&d, "sim:seed=5,azimuth=200", "");
    let o = survey(&[p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("survey.jsonl")).unwrap();
    let ports: Vec<String> = text
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["measurement"]["device"]["port"]
                .to_string()
        })
        .collect();
    assert_eq!(ports.len(), 3);
    // Each is the plan's seed mixed with its station and repeat, and no two agree.
    let derived: Vec<u64> = (0..3)
        .flat_map(|st| (1..=3).map(move |r| gyrocompass::survey::run::run_seed(5, st, r)))
        .collect();
    for p in &ports {
        assert!(derived.iter().any(|s| p.contains(&format!("seed={s}\""))), "{ports:?}");
    }
    let mut unique = ports.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 3, "{ports:?}");
}

#[test]
fn a_survey_runs_on_a_standalone_unit_faster_than_real_time() {
    // `sim --tcp` at 50 × real time, as `measure --device-speed 50` drives it: four
    // 20-s measurements in seconds of wall time, the unit left at 0.
    let d = tmp("speed");
    let (mut unit, port) = standalone("speed=50");
    // One unit, one site: both stations at its latitude.
    let p = d.join("plan.toml");
    let station = |id: &str| format!("[[station]]\nid = \"{id}\"\nlat = 55.7\nrepeats = 2\n\n");
    std::fs::write(
        &p,
        format!(
            "port = \"{port}\"\ndwell = \"20s\"\npreliminary = \"3s\"\njournal = \"survey.jsonl\"\n\n{}{}",
            station("A1"),
            station("B2")
        ),
    )
    .unwrap();
    let o = survey(&[p.to_str().unwrap(), "--device-speed", "50"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, v) = report(&d.join("survey.jsonl"));
    assert_eq!(v["stations"].as_array().map(|s| s.len()), Some(2), "{v}");
    assert_eq!(unit_state(&port), ("idle".to_string(), 0));
    let o = survey(&[p.to_str().unwrap(), "--device-speed", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    unit.kill().unwrap();
    let _ = unit.wait();
}

#[test]
fn a_journal_that_is_the_plan_or_in_use_is_refused() {
    let d = tmp("jplan");
    let p = plan(&d, "sim", "");
    let text = std::fs::read_to_string(&p).unwrap().replace("survey.jsonl", "plan.toml");
    std::fs::write(&p, &text).unwrap();
    let o = survey(&[p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is the plan itself"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&p).unwrap(), text, "the plan is untouched");

    // Two surveys of one journal: the second refuses at once.
    let d = tmp("jlock");
    let p = plan(&d, "sim:speed=20", "");
    let mut first = Command::new(bin())
        .args(["survey", p.to_str().unwrap(), "--non-interactive"])
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let o = survey(&[p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("in use by another survey"), "{}", stderr(&o));
    first.kill().unwrap();
    let _ = first.wait();
}

#[test]
fn a_failed_measurement_is_recorded_and_the_plan_says_what_happens_next() {
    let d = tmp("onfail");
    // Every measurement fails its counter check.
    let p = plan(&d, "sim:counter_saturate_at=0", "on_failure = \"skip\"");
    let o = survey(&[p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(stderr(&o).contains("3 measurement(s) failed and were skipped"), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("survey.jsonl")).unwrap();
    let failures: Vec<serde_json::Value> =
        text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(failures.len(), 3);
    assert!(failures.iter().all(|f| f["schema"] == "gyrocompass/survey-failure/v1"));
    assert!(failures[0]["error"].as_str().unwrap().contains("gyro_counter"));

    let d = tmp("onfail-stop");
    let p = plan(&d, "sim:counter_saturate_at=0", "on_failure = \"retry:1\"");
    let o = survey(&[p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("survey.jsonl")).unwrap();
    assert_eq!(text.lines().count(), 2, "tried twice, then stopped: {text}");

    let p = plan(&d, "sim", "on_failure = \"sometimes\"");
    assert_eq!(survey(&[p.to_str().unwrap()]).status.code(), Some(2));
}

/// Ctrl-C during a Monte Carlo run stops it after the measurements under way, with
/// exit 130 and no figures: the runs a stop cut short were counted as failures, and
/// a partial run's coverage printed with exit 0, as if it were the one asked for.
#[test]
fn ctrl_c_during_montecarlo_gives_no_figures_and_exit_130() {
    let child = Command::new(bin())
        .args(["montecarlo", "-n", "20000", "--lat", "55.7", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let t = Instant::now();
    interrupt(child.id());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted after") && err.contains("of 20000 measurements"), "{err}");
    assert!(o.stdout.is_empty(), "{}", String::from_utf8_lossy(&o.stdout));
    // After the measurements under way (each well under a second of wall time).
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
}
