//! The progress display on a real terminal (a pseudo-terminal through util-linux's
//! `script`): one overall bar, the phase in words, the azimuth converging, nothing
//! past 80 columns, log lines above the bar; and the same command into a pipe
//! prints JSON and no ANSI codes.

use std::process::Command;

fn strip_ansi(s: &str) -> String {
    let mut out = String::new();
    let mut it = s.chars().peekable();
    while let Some(c) = it.next() {
        if c == '\x1b' {
            // CSI: ESC [ parameters final-byte.
            if it.peek() == Some(&'[') {
                it.next();
                for d in it.by_ref() {
                    if d.is_ascii_alphabetic() {
                        break;
                    }
                }
            }
            continue;
        }
        out.push(c);
    }
    out
}

const ARGS: &str = "-v measure --lat 55.7 --port sim:speed=10 --dwell 30s --preliminary 3s";

#[test]
fn on_a_terminal_one_bar_converges_within_80_columns_with_logs_above_it() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: util-linux `script` is not installed; no pseudo-terminal to test on");
        return;
    }
    let out = std::env::temp_dir().join(format!("gc-tty-{}.out", std::process::id()));
    let cmd = format!("stty cols 80 rows 24; {} {ARGS} --format text", crate::common::bin());
    let o = Command::new("script").args(["-qfec", &cmd]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let raw = String::from_utf8_lossy(&std::fs::read(&out).unwrap()).to_string();
    let _ = std::fs::remove_file(&out);
    let frames: Vec<String> = raw
        .split(['\r', '\n'])
        .map(|l| strip_ansi(l).trim_end().to_string())
        .filter(|l| !l.trim().is_empty() && !l.starts_with("Script "))
        .collect();
    let bars: Vec<&String> = frames.iter().filter(|f| f.contains("% ~")).collect();
    assert!(bars.len() > 10, "{frames:#?}");
    for b in &bars {
        assert!(b.chars().count() <= 80, "{} columns: {b}", b.chars().count());
    }
    for words in [
        "identifying the unit",
        "rough dwell at position 0",
        "accumulating east, 1 of 2",
        "accumulating west, 2 of 2",
        "turning to position",
    ] {
        assert!(bars.iter().any(|b| b.contains(words)), "no `{words}` in {bars:#?}");
    }
    // The live estimate, while the second dwell runs: its bound shrinks.
    let bounds: Vec<f64> = bars
        .iter()
        .filter(|b| b.contains("accumulating west"))
        .filter_map(|b| b.split(" ±").nth(1)?.split('′').next()?.parse().ok())
        .collect();
    assert!(bounds.len() >= 2, "{bars:#?}");
    assert!(bounds.last().unwrap() < bounds.first().unwrap(), "{bounds:?}");
    // Logs on lines of their own, never glued to a bar.
    let logs: Vec<&String> = frames.iter().filter(|f| f.contains(" INFO ")).collect();
    assert!(!logs.is_empty());
    for l in logs {
        assert!(!l.contains("% ~"), "a log line glued to the bar: {l}");
    }
    // And the result, for people.
    assert!(frames.iter().any(|f| f.starts_with("azimuth ")));
}

#[test]
fn in_a_pipe_the_same_command_prints_json_and_no_ansi() {
    let args: Vec<&str> = ARGS.split(' ').collect();
    let o = Command::new(crate::common::bin()).args(&args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["schema"], "gyrocompass/measurement/v1");
    assert!(!o.stdout.contains(&0x1b) && !o.stderr.contains(&0x1b), "ANSI codes in a pipe");
    // The logs still come, plain.
    assert!(String::from_utf8_lossy(&o.stderr).contains("INFO"));
}

/// The lines a command prints on an 80-column terminal (a pseudo-terminal through
/// `script`), ANSI codes and the progress bar's redraws stripped; `None` without
/// `script`.
fn at_80_columns(args: &str) -> Option<Vec<String>> {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: util-linux `script` is not installed; no pseudo-terminal to test on");
        return None;
    }
    let out = std::env::temp_dir().join(format!("gc-80-{}-{}.out", std::process::id(), args.len()));
    let cmd = format!("stty cols 80 rows 24; {} {args}", crate::common::bin());
    let o = Command::new("script")
        .args(["-qfec", &cmd])
        .arg(&out)
        .env_remove("COLUMNS")
        .output()
        .unwrap();
    assert!(o.status.success(), "{args}: {}", String::from_utf8_lossy(&o.stderr));
    let raw = String::from_utf8_lossy(&std::fs::read(&out).unwrap()).to_string();
    let _ = std::fs::remove_file(&out);
    Some(
        raw.split(['\r', '\n'])
            .map(|l| strip_ansi(l).trim_end().to_string())
            .filter(|l| !l.trim().is_empty() && !l.starts_with("Script "))
            .collect(),
    )
}

#[test]
fn help_plan_montecarlo_and_measure_fit_80_columns() {
    let runs = [
        "--help",
        "measure --help",
        "plan --help",
        "montecarlo --help",
        "survey --help",
        "plan --lat 55.7 --lon 37.6 --target 10′",
        "plan --lat 55.7",
        "montecarlo -n 20 --lat 35,55.7 --format text",
        "montecarlo -n 20 --target 10′ --format text",
        "measure --lat 55.7 --lon 37.6 --port sim --dwell 30s --format text",
        // A result with a warning: the target not reached in the time allowed.
        "-q measure --lat 55.7 --port sim --target 7′ --max-time 3min --format text",
    ];
    for args in runs {
        let Some(lines) = at_80_columns(args) else { return };
        assert!(lines.len() > 3, "{args}: {lines:#?}");
        for l in &lines {
            assert!(l.chars().count() <= 80, "{args}: {} columns: {l}", l.chars().count());
        }
    }
    // A survey's report, its long grid lines wrapped under the value column.
    let dir = std::env::temp_dir().join(format!("gc-80-survey-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("plan.toml");
    std::fs::write(
        &plan,
        "port = \"sim\"\ndwell = \"10s\"\npreliminary = \"2s\"\ngrid = \"gk\"\n[[station]]\nid = \"A\"\nlat = 55.7\nlon = 37.6\n[[station.line]]\nto = \"T\"\nangle = 10.0\ndistance_m = 100.0\n",
    )
    .unwrap();
    let o = Command::new(crate::common::bin())
        .args(["survey", "--non-interactive"])
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let journal = dir.join("plan.jsonl");
    let lines = at_80_columns(&format!("survey report {}", journal.display())).unwrap();
    assert!(lines.iter().any(|l| l.contains("grid azimuth")), "{lines:#?}");
    for l in &lines {
        assert!(l.chars().count() <= 80, "survey report: {} columns: {l}", l.chars().count());
    }
    let _ = std::fs::remove_dir_all(&dir);
    // The warning wrapped, not cut.
    let lines =
        at_80_columns("-q measure --lat 55.7 --port sim --target 7′ --max-time 3min --format text")
            .unwrap();
    assert!(lines.iter().any(|l| l.starts_with("warning: the target")), "{lines:#?}");
    assert!(lines.iter().any(|l| l.contains("characterisation")), "{lines:#?}");
    // The stacked Monte Carlo table says what the wide one says.
    let lines = at_80_columns("montecarlo -n 20 --format text").unwrap();
    assert!(lines.iter().any(|l| l.contains("coverage")), "{lines:#?}");
}

#[test]
fn a_file_keeps_the_full_tables() {
    let o = Command::new(crate::common::bin())
        .args(["montecarlo", "-n", "20", "--format", "text"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    let widest = text.lines().map(|l| l.chars().count()).max().unwrap();
    assert!(widest > 150, "the full table in a file: {widest} columns\n{text}");
}
