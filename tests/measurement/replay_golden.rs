//! Replay every captured session in `fixtures/sessions/` with the host's own code
//! and diff the result against its golden, as gpsd does with its device logs.
//!
//!     UPDATE_GOLDEN=1 cargo test --test measurement replay_golden
//!
//! rewrites every golden from its capture; with `UPDATE_CAPTURES=1` as well, it
//! first re-records every session listed in `SESSIONS` (with the simulated unit).
//! A capture without a golden fails.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::bin;

/// (name, measure arguments, cut the capture after this many lines).
const SESSIONS: &[(&str, &str, Option<usize>)] = &[
    ("classic_55p7", "--lat 55.7 --port sim:azimuth=123.4,pitch=1.5,roll=-0.7,seed=7", None),
    ("classic_0", "--lat 0 --port sim:azimuth=301,seed=11", None),
    ("classic_70", "--lat 70 --port sim:azimuth=12.5,seed=12", None),
    ("classic_m45", "--lat -45 --port sim:azimuth=200,seed=13", None),
    ("symmetric_35", "--lat 35 --scheme symmetric --port sim:azimuth=88,seed=14", None),
    ("multi_55p7", "--lat 55.7 --scheme multi:8 --port sim:azimuth=170,seed=15", None),
    ("tilted_55p7", "--lat 55.7 --port sim:azimuth=45,pitch=4.5,roll=-3.8,seed=16", None),
    ("dup4m_55p7", "--lat 55.7 --profile dup4m --port sim:azimuth=260,profile=dup4m,seed=17", None),
    (
        "precision_35",
        "--lat 35 --scheme symmetric --port sim:azimuth=330,profile=precision,seed=18",
        None,
    ),
    ("line_noise", "--lat 55.7 --port sim:azimuth=150,seed=19,ber=1e-4,lose=0.01,late=0.01", None),
    ("bump", "--lat 55.7 --port sim:azimuth=30,seed=20,bump_at=25", None),
    ("clutch_fault", "--lat 55.7 --port sim:azimuth=30,seed=21,clutch_fail=4", None),
    ("unit_power_cycle", "--lat 55.7 --port sim:azimuth=30,seed=22,power_cycle_at=25", None),
    ("host_power_loss", "--lat 55.7 --port sim:azimuth=30,seed=23", Some(900)),
];

/// Short dwells keep the captures small; they are regression tests, not accuracy tests.
const DWELL: [&str; 4] = ["--dwell", "20s", "--preliminary", "3s"];

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/sessions")
}

/// The replay's result, volatile fields removed, pretty-printed.
fn replay(path: &Path) -> String {
    let o = Command::new(bin()).arg("replay").arg(path).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"), "{}: {stderr}", path.display());
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|_| panic!("{}: no JSON on stdout; stderr: {stderr}", path.display()));
    let obj = v.as_object_mut().unwrap();
    for k in ["started_utc", "wall_s"] {
        obj.remove(k);
    }
    if let Some(d) = obj.get_mut("device").and_then(|d| d.as_object_mut()) {
        d.remove("port");
    }
    obj.insert("exit_code".into(), o.status.code().unwrap_or(-1).into());
    if let Some(e) = obj.get_mut("error") {
        // The capture's path is not part of the result.
        let s = e.as_str().unwrap_or("").replace(&path.display().to_string(), "CAPTURE");
        *e = s.into();
    }
    serde_json::to_string_pretty(&v).unwrap() + "\n"
}

fn record(name: &str, args: &str, cut: Option<usize>) {
    let cap = dir().join(format!("{name}.capture"));
    let mut cmd = Command::new(bin());
    // Recorded in the fixtures' directory by name, as a crew records in its own.
    cmd.current_dir(dir()).arg("measure").args(args.split(' ')).args(DWELL);
    cmd.arg("--record").arg(format!("{name}.capture")).arg("--force");
    let o = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(cap.exists() && !stderr.contains("--force"), "{name}: {stderr}");
    if let Some(n) = cut {
        let text = std::fs::read_to_string(&cap).unwrap();
        let kept: Vec<&str> = text.lines().take(n).collect();
        // Power lost mid-write: the last line is torn in half.
        let mut s = kept[..n - 1].join("\n");
        s.push('\n');
        s.push_str(&kept[n - 1][..kept[n - 1].len() / 2]);
        std::fs::write(&cap, s).unwrap();
    }
}

fn diff(want: &str, got: &str) -> String {
    let (w, g): (Vec<&str>, Vec<&str>) = (want.lines().collect(), got.lines().collect());
    let mut out = String::new();
    for i in 0..w.len().max(g.len()) {
        let (a, b) = (w.get(i).copied().unwrap_or(""), g.get(i).copied().unwrap_or(""));
        if a != b {
            out.push_str(&format!("line {}:\n  - {a}\n  + {b}\n", i + 1));
        }
    }
    out
}

/// A capture's provenance does not depend on where it was made: no fixture's
/// header names an absolute path, and one recorded by an absolute path under the
/// working directory records it relative to it.
#[test]
fn no_capture_records_the_absolute_path_it_was_made_at() {
    for e in std::fs::read_dir(dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|e| e == "capture") {
            let text = std::fs::read_to_string(&p).unwrap();
            let argv = text.lines().find(|l| l.starts_with("# argv: ")).unwrap();
            assert!(!argv.contains("\"/") && !argv.contains("=/"), "{}: {argv}", p.display());
        }
    }
    let work = std::env::temp_dir().join(format!("gc-relative-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let cap = work.join("run.capture");
    let o = Command::new(bin())
        .current_dir(&work)
        .args([
            "measure",
            "--lat",
            "55.7",
            "--port",
            "sim:seed=3",
            "--dwell",
            "5s",
            "--preliminary",
            "2s",
        ])
        .arg("--record")
        .arg(&cap)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&cap).unwrap();
    let argv = text.lines().find(|l| l.starts_with("# argv: ")).unwrap();
    assert!(argv.contains("\"run.capture\"") && !argv.contains(&*work.to_string_lossy()), "{argv}");
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn every_capture_replays_to_its_golden() {
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    if update && std::env::var_os("UPDATE_CAPTURES").is_some() {
        for (name, args, cut) in SESSIONS {
            record(name, args, *cut);
        }
    }
    let mut captures: Vec<PathBuf> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "capture"))
        .collect();
    captures.sort();
    assert!(captures.len() >= 12, "{} captures in fixtures/sessions", captures.len());
    let mut failures = vec![];
    for cap in &captures {
        let golden = cap.with_extension("expected.json");
        let got = replay(cap);
        if update {
            std::fs::write(&golden, &got).unwrap();
            continue;
        }
        match std::fs::read_to_string(&golden) {
            Err(_) => failures.push(format!("{}: no golden {}", cap.display(), golden.display())),
            Ok(want) if want != got => failures.push(format!(
                "{} differs from its golden:\n{}",
                cap.display(),
                diff(&want, &got)
            )),
            Ok(_) => {}
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn damaged(name: &str, f: impl Fn(&str) -> String) -> (i32, String) {
    let src = std::fs::read_to_string(dir().join("classic_55p7.capture")).unwrap();
    let path = std::env::temp_dir().join(format!("gc-{name}-{}.capture", std::process::id()));
    std::fs::write(&path, f(&src)).unwrap();
    let o = Command::new(bin()).arg("replay").arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    (o.status.code().unwrap(), err)
}

#[test]
fn a_damaged_capture_is_a_clear_error_with_its_line() {
    // One hex digit changed in a reply: the host rejects the reply, retries, and the
    // retry does not match the recording.
    let (code, err) = damaged("digit", |s| {
        let mut lines: Vec<String> = s.lines().map(String::from).collect();
        let i = lines.iter().position(|l| l.contains(" < ") && l.len() > 200).unwrap();
        let l = &mut lines[i];
        let k = l.len() - 10;
        let c = if &l[k..k + 1] == "0" { "1" } else { "0" };
        l.replace_range(k..k + 1, c);
        lines.join("\n")
    });
    assert_eq!(code, 5, "{err}");
    assert!(err.contains("line ") && err.contains("the host sent"), "{err}");
    // A line deleted.
    let (code, err) = damaged("deleted", |s| {
        let mut lines: Vec<&str> = s.lines().collect();
        let i = lines.iter().position(|l| l.contains(" > ")).unwrap() + 40;
        lines.remove(i);
        lines.join("\n")
    });
    assert_eq!(code, 5, "{err}");
    assert!(err.contains("line "), "{err}");
    // Cut short.
    let (code, err) = damaged("short", |s| s[..s.len() / 3].to_string());
    assert_eq!(code, 5, "{err}");
    assert!(err.contains("line"), "{err}");
    // Not a capture at all.
    let (code, err) = damaged("garbage", |_| "hello\nworld\n".into());
    assert_eq!(code, 5, "{err}");
    assert!(err.contains("line 1"), "{err}");
}

#[test]
fn decode_shows_every_frame_and_the_rejected_ones() {
    let cap = dir().join("line_noise.capture");
    let o = Command::new(bin()).arg("decode").arg(&cap).arg("--json").output().unwrap();
    assert!(o.status.success());
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() > 100);
    assert!(lines.iter().any(|l| l["kind"] == "rejected"), "bit errors show as rejected frames");
    assert!(lines.iter().any(|l| l["text"].as_str().is_some_and(|t| t.starts_with("SAMPLES"))));
    // The header first, then the markers among the frames, in order.
    assert_eq!(lines[0]["kind"], "header");
    assert!(lines[0]["header"]["argv"].is_string());
    let marks: Vec<&str> =
        lines.iter().filter(|l| l["kind"] == "marker").filter_map(|l| l["text"].as_str()).collect();
    assert!(marks.iter().any(|m| m.starts_with("identify: model=")), "{marks:?}");
    assert!(marks.iter().any(|m| m.starts_with("plus")), "{marks:?}");
    let at: Vec<u64> = lines.iter().skip(1).filter_map(|l| l["line"].as_u64()).collect();
    assert!(at.windows(2).all(|w| w[0] <= w[1]), "markers and frames in file order");
    // Text for people: identifiers as text, not byte lists.
    assert!(lines
        .iter()
        .any(|l| l["text"].as_str().is_some_and(|t| t.contains("model: \"9A184-SIM\""))));
    let o =
        Command::new(bin()).arg("decode").arg(&cap).args(["--format", "text"]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("# scenario:") && text.contains("READ_SAMPLES"));
}
