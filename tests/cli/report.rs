//! `report`: the HTML record of a measurement from its capture, and the plots
//! (`--plot`) as valid SVG; rendered in a real headless browser where one is
//! installed (`.ci/run` installs Debian's chromium).

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(crate::common::bin()).args(args).output().unwrap()
}

fn have(tool: &str) -> bool {
    Command::new(tool).arg("--version").output().is_ok_and(|o| o.status.success())
}

/// Well-formed XML, by xmllint where it is installed.
fn xml_ok(p: &Path) {
    if !have("xmllint") {
        eprintln!(
            "skipped: xmllint is not installed (Debian: libxml2-utils); {} not validated",
            p.display()
        );
        return;
    }
    let o = Command::new("xmllint").arg("--noout").arg(p).output().unwrap();
    assert!(
        o.status.success() && o.stderr.is_empty(),
        "{}: {}",
        p.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_capture_becomes_a_printable_record_that_a_browser_renders() {
    let dir = std::env::temp_dir().join(format!("gc-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cap = dir.join("m.capture");
    let plots = dir.join("plots");
    let o = run(&[
        "measure",
        "--lat",
        "55.7",
        "--port",
        "sim:seed=3",
        "--dwell",
        "40s",
        "--record",
        cap.to_str().unwrap(),
        "--plot",
        plots.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let svg = plots.join("measurement.svg");
    xml_ok(&svg);
    // The replay draws the same plot.
    let again = dir.join("again");
    let o = run(&["replay", cap.to_str().unwrap(), "--plot", again.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&svg).unwrap(),
        std::fs::read_to_string(again.join("measurement.svg")).unwrap()
    );
    let html = dir.join("record.html");
    let o = run(&["report", cap.to_str().unwrap(), "--html", html.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(&html).unwrap();
    // The result the measurement printed, its checks, budget, plot and provenance.
    let az = m["azimuth"]["deg"].as_f64().unwrap();
    assert!(page.contains(&format!("{az:.4}°")), "azimuth {az:.4} not in the record");
    for needle in [
        "Self-checks",
        "tilt_consistency",
        "Error budget",
        "gyro_noise",
        "<svg",
        "Provenance",
        "SIMULATED UNIT",
        "@page { size: A4",
    ] {
        assert!(page.contains(needle), "{needle}");
    }
    // Self-contained: nothing fetched from anywhere.
    assert!(!page.contains("src=\"http") && !page.contains("href=\"http"));
    // Well-formed as XML too (the page is written so), which checks the inline SVG.
    xml_ok(&html);
    for c in ["chromium", "chromium-browser"] {
        if !have(c) {
            continue;
        }
        let png = dir.join("record.png");
        let o = Command::new(c)
            .args(["--headless", "--no-sandbox", "--disable-gpu", "--window-size=900,2400"])
            .arg(format!("--screenshot={}", png.display()))
            .arg(format!("file://{}", html.display()))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = std::fs::read(&png).unwrap();
        assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000, "{} bytes", bytes.len());
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    eprintln!("skipped: no chromium; the record was not rendered in a browser (Debian: apt-get install chromium)");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_report_needs_a_capture_of_a_measurement() {
    let dir = std::env::temp_dir().join(format!("gc-report-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cap = dir.join("info.capture");
    let o = run(&["info", "--port", "sim", "--record", cap.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("x.html");
    let o = run(&["report", cap.to_str().unwrap(), "--html", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a capture of `measure`"));
    assert!(!out.exists());
    let o = run(&["report", dir.join("none").to_str().unwrap(), "--html", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(5));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_survey_journal_becomes_a_printable_record() {
    let dir = std::env::temp_dir().join(format!("gc-report-survey-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("plan.toml"),
        "port = \"sim:azimuth=100\"\ndwell = \"20s\"\npreliminary = \"2s\"\njournal = \"s.jsonl\"\n\n[[station]]\nid = \"A<1>\"\nlat = 55.75\nlon = 37.62\nrepeats = 2\n\n[[station.line]]\nto = \"P&9\"\nangle = 10.0\n",
    )
    .unwrap();
    let o = Command::new(crate::common::bin())
        .current_dir(&dir)
        .args(["survey", "plan.toml", "--non-interactive"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = dir.join("s.html");
    let o =
        run(&["report", dir.join("s.jsonl").to_str().unwrap(), "--html", html.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(&html).unwrap();
    // Names escaped, every measurement and the line listed, the plot inline.
    for needle in
        ["Survey record", "A&lt;1&gt;", "P&amp;9", "Measurements", "<svg", "gyrocompass 0.1.0"]
    {
        assert!(page.contains(needle), "{needle}");
    }
    assert_eq!(page.matches("<span class=\"ok\">pass</span>").count(), 2);
    xml_ok(&html);
    let _ = std::fs::remove_dir_all(&dir);
}
