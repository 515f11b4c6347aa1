//! Surveys: a run killed in the middle of a measurement and run again ends with
//! exactly every planned result; a torn journal line is reported and not trusted.

use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::bin;

fn plan(dir: &std::path::Path, speed: u32) -> std::path::PathBuf {
    let p = dir.join("plan.toml");
    std::fs::write(
        &p,
        format!(
            r#"port = "sim:azimuth=100,speed={speed}"
dwell = "30s"
preliminary = "3s"
journal = "survey.jsonl"
# A tilt or heading self-check's false alarm (about 1 in 700 of these short
# measurements) measures again instead of stopping the survey these tests count.
retry_on_motion = 1

[[station]]
id = "A1"
lat = 55.7512
lon = 37.6184
repeats = 3
known_azimuth = 100.0

[[station]]
id = "B2"
lat = -33.9
lon = 151.2
repeats = 3

[[station]]
id = "C3"
lat = 70.0
repeats = 3
"#
        ),
    )
    .unwrap();
    p
}

fn lines(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map(|s| s.lines().count()).unwrap_or(0)
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gc-survey-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn killed_mid_measurement_and_resumed_gives_exactly_nine_results() {
    let dir = tmp("kill");
    // speed=100: each measurement takes about 0.8 s of wall time.
    let p = plan(&dir, 100);
    let journal = dir.join("survey.jsonl");
    let mut child = Command::new(bin())
        .args(["survey", p.to_str().unwrap(), "--non-interactive"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while lines(&journal) < 4 {
        assert!(t.elapsed() < Duration::from_secs(60), "the survey made no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
    // In the middle of the fifth measurement.
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    let before = lines(&journal);
    assert!((4..9).contains(&before), "{before} entries when killed");
    let o = Command::new(bin())
        .args(["survey", p.to_str().unwrap(), "--non-interactive"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains(&format!("resuming: {before} measurements"))
    );
    let text = std::fs::read_to_string(&journal).unwrap();
    let entries: Vec<serde_json::Value> =
        text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(entries.len(), 9);
    let mut keys: Vec<(String, u64)> = entries
        .iter()
        .map(|e| (e["station"].as_str().unwrap().to_string(), e["repeat"].as_u64().unwrap()))
        .collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), 9, "nothing measured twice");
    // The statistics: every station with 3 results; grid bearings where there is a longitude.
    let o = Command::new(bin())
        .args(["survey", "report", journal.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let st = v["stations"].as_array().unwrap();
    assert_eq!(st.len(), 3);
    for s in st {
        assert_eq!(s["n"], 3);
        let m = s["mean_azimuth_deg"].as_f64().unwrap();
        let se = s["se_deg"].as_f64().unwrap();
        assert!(((m - 100.0 + 540.0) % 360.0 - 180.0).abs() < 6.0 * se.max(0.05), "{s}");
    }
    assert!(st[0]["grid"]["zone"] == 37 && st[0]["instrument_constant_deg"].is_number());
    assert!(st[1]["grid"]["zone"] == 56, "{}", st[1]);
    assert!(st[2]["grid"].is_null());
}

#[test]
fn a_torn_journal_line_is_reported_kept_aside_and_not_trusted() {
    let dir = tmp("torn");
    let p = plan(&dir, 0);
    let journal = dir.join("survey.jsonl");
    let o = Command::new(bin())
        .args(["survey", p.to_str().unwrap(), "--non-interactive"])
        .output()
        .unwrap();
    assert!(o.status.success());
    // Power cut while the last line was written: drop it, append half of it.
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut ls: Vec<&str> = text.lines().collect();
    let last = ls.pop().unwrap().to_string();
    std::fs::write(&journal, ls.join("\n") + "\n" + &last[..last.len() / 2]).unwrap();
    let o = Command::new(bin())
        .args(["survey", p.to_str().unwrap(), "--non-interactive"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("torn line") && err.contains("not trusted"), "{err}");
    assert_eq!(lines(&journal), 9);
    assert!(std::fs::read_to_string(dir.join("survey.torn"))
        .unwrap()
        .contains(&last[..last.len() / 2]));
}

/// A survey on a replayed unit whose capture is not a capture: the capture's
/// failure (exit 5, as `measure` gives it), not the unit's (3). The survey once
/// turned the error into an exit code and back, and lost its class on the way.
#[test]
fn a_survey_on_a_capture_that_cannot_be_read_is_a_capture_failure() {
    let dir = tmp("replay-capture");
    std::fs::write(dir.join("bad.capture"), "not a capture\n").unwrap();
    let p = dir.join("p.toml");
    std::fs::write(
        &p,
        "port = \"replay:bad.capture\"\njournal = \"s.jsonl\"\n[[station]]\nid = \"A\"\nlat = 50\n",
    )
    .unwrap();
    let o = Command::new(bin())
        .current_dir(&dir)
        .args(["survey", "p.toml", "--non-interactive"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(5), "{err}");
    assert!(err.contains("not a gyrocompass capture"), "{err}");
    let o = Command::new(bin())
        .current_dir(&dir)
        .args(["measure", "--lat", "50", "--port", "replay:bad.capture"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn bad_plans_are_usage_errors() {
    let dir = tmp("bad");
    for (text, needle) in [
        ("port = \"sim\"\n", "station"),
        ("port = \"sim\"\n[[station]]\nid = \"A\"\nlat = 95\n", "latitude"),
        ("port = \"sim\"\n[[station]]\nid = \"A\"\nlat = 50\nbogus = 1\n", "unknown field"),
        ("port = \"sim\"\n[[station]]\nid = \"A\"\n", "no lat"),
        ("target_p90 = \"10\"\n[[station]]\nid = \"A\"\nlat = 50\n", "unit"),
        ("target_p90 = \"10′\"\ndwell = \"30s\"\n[[station]]\nid = \"A\"\nlat = 50\n", "not both"),
        ("max_time = \"5min\"\n[[station]]\nid = \"A\"\nlat = 50\n", "needs a `target_p90`"),
        // A limit no measurement keeps to.
        (
            "port = \"sim\"\ntarget_p90 = \"10′\"\nmax_time = \"20s\"\n[[station]]\nid = \"A\"\nlat = 50\n",
            "max_time",
        ),
        // Out of reach at 78°: found before the unit is touched.
        (
            "port = \"sim\"\ntarget_p90 = \"1′\"\n[[station]]\nid = \"P\"\nlat = 78\n",
            "station `P`: target_p90",
        ),
    ] {
        let p = dir.join("p.toml");
        std::fs::write(&p, text).unwrap();
        let o = Command::new(bin())
            .args(["survey", p.to_str().unwrap(), "--non-interactive"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
    }
}

#[test]
fn a_survey_with_a_target_plans_each_station_for_its_latitude_and_stops_at_the_bound() {
    let dir = tmp("target");
    let p = dir.join("plan.toml");
    std::fs::write(
        &p,
        r#"port = "sim:azimuth=100"
target_p90 = "20′"
max_time = "20min"
journal = "survey.jsonl"

[[station]]
id = "S35"
lat = 35.0
repeats = 2

[[station]]
id = "S60"
lat = 60.0
repeats = 2
"#,
    )
    .unwrap();
    let o = Command::new(bin())
        .args(["survey", p.to_str().unwrap(), "--non-interactive"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let journal = std::fs::read_to_string(dir.join("survey.jsonl")).unwrap();
    let entries: Vec<serde_json::Value> =
        journal.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(entries.len(), 4, "{journal}");
    let mut time_at = std::collections::BTreeMap::<String, f64>::new();
    for e in &entries {
        let m = &e["measurement"];
        // Each result's own bound met the target, from the fast timing's 3-s
        // preliminary dwells.
        let p90_arcmin = m["azimuth"]["p90_deg"].as_f64().unwrap() * 60.0;
        assert!(p90_arcmin <= 20.0, "{p90_arcmin}′");
        assert!((m["phases"][0]["duration_s"].as_f64().unwrap() - 3.0).abs() < 0.05);
        // The fine dwells' time (the check dwell's is the same everywhere).
        let fine: f64 = m["phases"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| !matches!(p["name"].as_str(), Some("preliminary" | "check")))
            .map(|p| p["duration_s"].as_f64().unwrap())
            .sum();
        *time_at.entry(e["station"].as_str().unwrap().into()).or_default() += fine;
    }
    // Further north the Earth rate's horizontal part is smaller: longer dwells.
    assert!(time_at["S60"] > 1.8 * time_at["S35"], "{time_at:?}");
}

/// A GGA line for (lat, lon) in degrees (north and east), with its checksum.
fn gga(lat: f64, lon: f64) -> String {
    let f = |v: f64, w: usize| {
        let d = v.trunc();
        format!("{:0w$}{:07.4}", d as u32, (v - d) * 60.0, w = w)
    };
    let body = format!("GPGGA,120000,{},N,{},E,1,09,0.8,100.0,M,10.0,M,,", f(lat, 2), f(lon, 3));
    let c = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{c:02X}\r\n")
}

#[test]
fn gnss_fills_what_a_station_lacks_one_fix_per_station_and_overrides_only_when_asked() {
    let dir = tmp("gnss");
    let log = dir.join("gnss.nmea");
    // Fixes, in the order the crew sets up.
    std::fs::write(&log, gga(48.1173, 11.5167) + &gga(50.0, 20.0) + &gga(51.0, 21.0)).unwrap();
    let plan = dir.join("plan.toml");
    std::fs::write(
        &plan,
        r#"port = "sim:azimuth=100"
dwell = "10s"
preliminary = "2s"
journal = "survey.jsonl"

[[station]]
id = "SURVEYED"
lat = 10.0
lon = 10.0

[[station]]
id = "N1"

[[station]]
id = "N2"
lat = 49.5
"#,
    )
    .unwrap();
    let run = |extra: &[&str]| {
        let _ = std::fs::remove_file(dir.join("survey.jsonl"));
        let o = Command::new(bin())
            .arg("survey")
            .arg(&plan)
            .args(["--non-interactive", "--gnss", &format!("file:{}", log.display())])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(dir.join("survey.jsonl")).unwrap();
        let pos: Vec<(String, f64, Option<f64>)> = text
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|v| v["station"].is_string())
            .map(|v| {
                let p = &v["position"];
                (
                    v["station"].as_str().unwrap().to_string(),
                    p["lat_deg"].as_f64().unwrap(),
                    p["lon_deg"].as_f64(),
                )
            })
            .collect();
        (pos, String::from_utf8_lossy(&o.stderr).to_string())
    };
    let (pos, _) = run(&[]);
    let at = |id: &str| pos.iter().find(|p| p.0 == id).cloned().unwrap();
    // Surveyed coordinates stay; the first fix goes to N1, the next to N2, which
    // keeps its planned latitude and takes only the longitude.
    assert_eq!(at("SURVEYED"), ("SURVEYED".into(), 10.0, Some(10.0)));
    let n1 = at("N1");
    assert!((n1.1 - 48.1173).abs() < 1e-4 && (n1.2.unwrap() - 11.5167).abs() < 1e-4, "{n1:?}");
    let n2 = at("N2");
    assert!(n2.1 == 49.5 && (n2.2.unwrap() - 20.0).abs() < 1e-4, "{n2:?}");
    // --gnss-override replaces the planned ones, and says so for each station.
    let (pos, err) = run(&["--gnss-override"]);
    let s = pos.iter().find(|p| p.0 == "SURVEYED").unwrap();
    assert!((s.1 - 48.1173).abs() < 1e-4, "{s:?}");
    assert!(
        err.contains("station `SURVEYED`") && err.contains("the fix overrides the plan"),
        "{err}"
    );
}

/// docs/survey.md's worked example: its plan is run as written, and the statistics
/// it shows must be what the program prints (`UPDATE_DOCS=1` rewrites them).
#[test]
fn the_worked_example_in_the_survey_guide_is_what_the_program_prints() {
    let doc_path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/survey.md");
    let doc = std::fs::read_to_string(doc_path).unwrap();
    let plan = doc.split("```toml\n").nth(1).and_then(|s| s.split("\n```").next()).unwrap();
    let dir = tmp("worked-example");
    std::fs::write(dir.join("plan.toml"), plan).unwrap();
    let o = Command::new(bin())
        .current_dir(&dir)
        .args(["survey", "plan.toml", "--non-interactive"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = String::from_utf8_lossy(&o.stdout).to_string();
    // The document's block: `    $ gyrocompass survey …`, the progress lines, `…`,
    // then the statistics (indented by 4) up to the first blank line.
    let start = doc.find("    $ gyrocompass survey plan.toml").unwrap();
    let ellipsis = start + doc[start..].find("    …\n").unwrap() + "    …\n".len();
    let end = ellipsis + doc[ellipsis..].find("\n\n").unwrap();
    let shown: Vec<&str> =
        doc[ellipsis..end].lines().map(|l| l.strip_prefix("    ").unwrap_or(l)).collect();
    let got: Vec<&str> = printed.lines().collect();
    if std::env::var_os("UPDATE_DOCS").is_some() {
        let block: String = got.iter().map(|l| format!("    {l}\n")).collect();
        let new = format!("{}{}{}", &doc[..ellipsis], block.trim_end_matches('\n'), &doc[end..]);
        std::fs::write(doc_path, new).unwrap();
        return;
    }
    assert_eq!(shown, got, "docs/survey.md's worked example is stale: UPDATE_DOCS=1 cargo test --test field worked_example");
    exports_of(&dir);
}

/// `survey report --gama --geojson --plot` of the worked example's journal: every
/// line of a station with a grid point is one gama-local azimuth whose value is the
/// report's grid azimuth, the GeoJSON has the stations with a longitude at
/// [lon, lat], and the files are well-formed.
fn exports_of(dir: &std::path::Path) {
    let o = Command::new(bin())
        .current_dir(dir)
        .args([
            "survey",
            "report",
            "survey.jsonl",
            "--json",
            "--gama",
            "net.xml",
            "--geojson",
            "st.geojson",
            "--plot",
            "plots",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let stations = rep["stations"].as_array().unwrap();
    let xml = std::fs::read_to_string(dir.join("net.xml")).unwrap();
    let dms = |v: &str| {
        let p: Vec<f64> = v.split('-').map(|x| x.parse().unwrap()).collect();
        p[0] + p[1] / 60.0 + p[2] / 3600.0
    };
    let obs: Vec<(String, f64, f64)> = xml
        .lines()
        .filter(|l| l.starts_with("<azimuth "))
        .map(|l| {
            let attr = |k: &str| {
                l.split(&format!("{k}=\"")).nth(1).unwrap().split('"').next().unwrap().to_string()
            };
            (attr("to"), dms(&attr("val")), attr("stdev").parse().unwrap())
        })
        .collect();
    let mut want = vec![];
    for s in stations {
        if s["grid"].is_null() {
            continue;
        }
        for l in s["lines"].as_array().into_iter().flatten() {
            want.push((
                l["to"].as_str().unwrap().to_string(),
                l["grid_azimuth_deg"].as_f64().unwrap(),
                l["sigma_deg"].as_f64().unwrap() * 3600.0,
            ));
        }
    }
    assert!(!want.is_empty(), "the worked example has a line at a station with a grid point");
    assert_eq!(obs.len(), want.len(), "{xml}");
    for (o, w) in obs.iter().zip(&want) {
        assert_eq!(o.0, w.0);
        assert!((o.1 - w.1).abs() < 1e-7, "{} vs {}", o.1, w.1);
        assert!((o.2 - w.2).abs() < 0.006, "{} vs {}", o.2, w.2);
    }
    assert!(xml.contains("<gama-local xmlns=\"http://www.gnu.org/software/gama/gama-local\">"));
    crate::gama::validate(&dir.join("net.xml"));
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("st.geojson")).unwrap()).unwrap();
    assert_eq!(gj["type"], "FeatureCollection");
    let with_lon = stations.iter().filter(|s| s["position"]["lon_deg"].is_number()).count();
    let f = gj["features"].as_array().unwrap();
    assert_eq!(f.len(), with_lon);
    for (feat, s) in f.iter().zip(stations.iter().filter(|s| s["position"]["lon_deg"].is_number()))
    {
        assert_eq!(feat["geometry"]["coordinates"][0], s["position"]["lon_deg"]);
        assert_eq!(feat["geometry"]["coordinates"][1], s["position"]["lat_deg"]);
        assert_eq!(feat["properties"]["mean_azimuth_deg"], s["mean_azimuth_deg"]);
    }
    // The report takes the plan's units from the journal, and --units over them.
    let text = |extra: &[&str]| {
        let o = Command::new(bin())
            .current_dir(dir)
            .args(["survey", "report", "survey.jsonl"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    assert!(text(&[]).contains("mil (6000)"), "the plan's units (deg, dms, mil6000)");
    let gon = text(&["--units", "gon"]);
    assert!(gon.contains("gon") && !gon.contains("mil (6000)"), "{gon}");
    // The lines as CSV: one row per line, the same grid azimuths.
    let o = Command::new(bin())
        .current_dir(dir)
        .args(["survey", "report", "survey.jsonl", "--lines-csv"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let mut r = csv::Reader::from_reader(o.stdout.as_slice());
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    let all_lines: usize =
        stations.iter().map(|s| s["lines"].as_array().map_or(0, |l| l.len())).sum();
    assert_eq!(rows.len(), all_lines);
    for (row, w) in rows.iter().filter(|r| !r[3].is_empty()).zip(&want) {
        assert_eq!(&row[1], w.0.as_str());
        assert!((row[3].parse::<f64>().unwrap() - w.1).abs() < 1e-8);
    }
    let svg = dir.join("plots").join("survey.svg");
    assert!(std::fs::read_to_string(&svg).unwrap().trim_end().ends_with("</svg>"));
    for file in [dir.join("net.xml"), svg] {
        match Command::new("xmllint").arg("--noout").arg(&file).output() {
            Ok(o) => assert!(
                o.status.success(),
                "{}: {}",
                file.display(),
                String::from_utf8_lossy(&o.stderr)
            ),
            Err(_) => eprintln!(
                "skipped: xmllint is not installed; {} not checked as XML",
                file.display()
            ),
        }
    }
}

#[test]
fn a_line_angle_or_a_known_azimuth_outside_the_circle_is_refused() {
    let dir = tmp("bad-angles");
    for (what, station) in [
        ("angle = 400", "[[station.line]]\nto = \"P1\"\nangle = 400.0\n"),
        ("angle = nan", "[[station.line]]\nto = \"P1\"\nangle = nan\n"),
        ("known_azimuth = 400", ""),
        ("known_azimuth = -10", ""),
    ] {
        let known = what.strip_prefix("known_azimuth = ").map(|k| format!("known_azimuth = {k}\n"));
        let plan = dir.join("plan.toml");
        std::fs::write(
            &plan,
            format!(
                "port = \"sim\"\n[[station]]\nid = \"S\"\nlat = 55.0\n{}{station}",
                known.unwrap_or_default()
            ),
        )
        .unwrap();
        let o =
            Command::new(bin()).arg("survey").arg(&plan).arg("--non-interactive").output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains("0 ≤ a < 360"), "{what}: {err}");
    }
}

/// `heading_check` in a plan is `measure --heading-check`: a classic survey closes
/// each measurement with its check dwell by default, and not with "0"; a length no
/// measurement takes is refused before the unit is touched.
#[test]
fn a_plan_sets_the_classic_schemes_check_dwell_and_its_field_the_scheme() {
    let phases = |key: &str| {
        let dir = tmp(&format!("check-{}", key.len()));
        let p = dir.join("plan.toml");
        std::fs::write(
            &p,
            format!(
                "port = \"sim:azimuth=100\"\ndwell = \"20s\"\npreliminary = \"2s\"\njournal = \"survey.jsonl\"\nfield_date = \"2026-12-22\"\n{key}\n[[station]]\nid = \"A\"\nlat = 55.7\nlon = 37.6\n"
            ),
        )
        .unwrap();
        let o = Command::new(bin())
            .current_dir(&dir)
            .args(["survey", "plan.toml", "--non-interactive"])
            .output()
            .unwrap();
        if !o.status.success() {
            return Err((o.status.code(), String::from_utf8_lossy(&o.stderr).to_string()));
        }
        let j = std::fs::read_to_string(dir.join("survey.jsonl")).unwrap();
        let e: serde_json::Value = serde_json::from_str(j.lines().next().unwrap()).unwrap();
        Ok(e["measurement"]["phases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["name"].as_str().unwrap().to_string())
            .collect::<Vec<_>>())
    };
    assert_eq!(phases("").unwrap().last().unwrap(), "check");
    assert!(!phases("heading_check = \"0\"").unwrap().contains(&"check".to_string()));
    let (code, err) = phases("heading_check = \"1s\"").unwrap_err();
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("heading_check"), "{err}");
    // Standing clear, with no scheme named: the symmetric one, its reversal checked
    // by its second "+"; with the check off, the classic "+ −".
    let earth = phases("field = \"earth\"").unwrap();
    assert_eq!(earth[2..], ["plus", "minus", "plus2"], "{earth:?}");
    let off = phases("field = \"earth\"\nheading_check = \"0\"").unwrap();
    assert_eq!(off.len(), 4, "{off:?}");
    assert!(off.contains(&"plus".to_string()) && off.contains(&"minus".to_string()), "{off:?}");
}

/// A live receiver (here over TCP) that gives no fix: Ctrl-C ends the wait at once
/// with exit 130, not after the GNSS timeout with exit 3.
#[test]
fn ctrl_c_ends_the_wait_for_a_live_receivers_fix() {
    let dir = tmp("gnss-int");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, "port = \"sim\"\ndwell = \"10s\"\n[[station]]\nid = \"A\"\n").unwrap();
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = format!("tcp:{}", l.local_addr().unwrap());
    // The receiver accepts and sends nothing.
    std::thread::spawn(move || {
        let (s, _) = l.accept().unwrap();
        std::thread::sleep(Duration::from_secs(30));
        drop(s);
    });
    let child = Command::new(bin())
        .args(["survey", "--non-interactive", "--gnss", &addr, "--gnss-timeout", "20s"])
        .arg(&plan)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let t = Instant::now();
    crate::common::interrupt(child.id());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted while waiting for a fix"), "{err}");
    // At once (the reads time out every 200 ms), not after the 20 s.
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The crew's prompt between stations, on a terminal: Enter goes on to the next
/// station, and Ctrl-C there stops the survey at once with exit 130 (a blocking
/// read held it until the line came), the stations measured kept for the resume.
#[test]
fn the_prompt_between_stations_takes_enter_and_ctrl_c() {
    use std::io::Write;
    let dir = tmp("prompt");
    let plan = dir.join("plan.toml");
    let stations = "[[station]]\nid = \"A\"\nlat = 55.7\n[[station]]\nid = \"B\"\nlat = 55.7\n[[station]]\nid = \"C\"\nlat = 55.7\n";
    std::fs::write(
        &plan,
        format!("port = \"sim\"\ndwell = \"10s\"\npreliminary = \"2s\"\n{stations}"),
    )
    .unwrap();
    let (mut master, slave, _) = crate::common::pty();
    let child = Command::new(bin())
        .args(["survey"])
        .arg(&plan)
        .stdin(slave)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let journal = dir.join("plan.jsonl");
    let entries = || std::fs::read_to_string(&journal).map_or(0, |s| s.lines().count());
    let wait_for = |n: usize| {
        let t = Instant::now();
        while entries() < n {
            assert!(t.elapsed() < Duration::from_secs(60), "{} entries", entries());
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    // A measured, the prompt for B: Enter; B measured, the prompt for C: Ctrl-C.
    wait_for(1);
    std::thread::sleep(Duration::from_millis(300));
    master.write_all(b"\n").unwrap();
    wait_for(2);
    std::thread::sleep(Duration::from_millis(500));
    crate::common::interrupt(child.id());
    // At once; a survey still waiting for its line after 10 s is killed and fails.
    let o = crate::common::output_within(
        child,
        Duration::from_secs(10),
        "Ctrl-C at the prompt did not stop the survey in 10 s",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted at the prompt for station C"), "{err}");
    assert_eq!(entries(), 2, "A and B journalled, C not measured");
    let _ = std::fs::remove_dir_all(&dir);
}
