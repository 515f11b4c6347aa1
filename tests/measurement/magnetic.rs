//! The site's magnetic field (`--field earth`): the model's field in the budget and
//! in the simulated unit, the declination and the magnetic azimuth in the result,
//! and the refusals when the model cannot be had.

use std::process::Command;

use gyrocompass::field::{Date, Field, FieldKind};
use gyrocompass::montecarlo::{self, Config, Drift, Plan};
use gyrocompass::scheme::{Scheme, Timing};
use gyrocompass::site::{Latitude, Longitude};

/// The command with none of the program's variables and no config file.
fn gc(args: &[&str]) -> std::process::Output {
    let mut c = Command::new(crate::common::bin());
    for (v, _) in std::env::vars().filter(|(k, _)| k.starts_with("GYROCOMPASS_")) {
        c.env_remove(v);
    }
    c.args(args).env("XDG_CONFIG_HOME", "/nonexistent").output().unwrap()
}

#[test]
fn earth_needs_a_longitude_and_a_date_within_the_model_and_says_so_with_exit_2() {
    let o =
        gc(&["measure", "--lat", "55.7", "--port", "sim", "--field", "earth", "--dwell", "20s"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--lon"), "{err}");
    let o =
        gc(&["plan", "--lat", "55.7", "--lon", "37.6", "--field", "earth", "--date", "2031-01-01"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("validity"));
    let o = gc(&["budget", "--lat", "55.7", "--lon", "200"]);
    assert_eq!(o.status.code(), Some(2));
    let o = gc(&["budget", "--lat", "55.7", "--field", "tripod"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("vehicle"));
}

#[test]
fn a_measurement_with_a_longitude_reports_the_declination_and_the_magnetic_azimuth() {
    let run = |field: &str| {
        let o = gc(&[
            "measure",
            "--lat",
            "55.7",
            "--lon",
            "37.6",
            "--date",
            "2026-12-22",
            "--port",
            "sim",
            "--dwell",
            "40s",
            "--field",
            field,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let (vehicle, earth) = (run("vehicle"), run("earth"));
    for m in [&vehicle, &earth] {
        let g = &m["magnetic"];
        // WMM2025 at 55.7° N 37.6° E at the end of 2026: about 12.1° east.
        let d = g["declination_deg"].as_f64().unwrap();
        assert!((d - 12.13).abs() < 0.05, "{d}");
        assert!(g["declination_sigma_deg"].as_f64().unwrap() > 0.1);
        let az = m["azimuth"]["deg"].as_f64().unwrap();
        let mag = g["magnetic_azimuth_deg"].as_f64().unwrap();
        assert!(((az - d - mag).rem_euclid(360.0)).min((mag - az + d).rem_euclid(360.0)) < 1e-9);
    }
    assert_eq!(vehicle["magnetic"]["field"], "vehicle");
    assert_eq!(earth["magnetic"]["field"], "earth");
    // The simulated unit stood in the model's field (the host's, its scenario silent).
    let sc = earth["device"]["scenario"].as_str().unwrap();
    assert!(sc.contains("field=earth") && sc.contains("lon=37.6"), "{sc}");
    // The magnetic term of the bar: 1.30′ on a vehicle, about 0.17′ standing clear.
    let mag_term = |m: &serde_json::Value| {
        m["budget"]["terms"].as_array().unwrap().iter().find(|t| t["name"] == "magnetic").unwrap()
            ["sigma_deg"]
            .as_f64()
            .unwrap()
            * 60.0
    };
    assert!(mag_term(&vehicle) > 1.0, "{}", mag_term(&vehicle));
    assert!(mag_term(&earth) < 0.25 && mag_term(&earth) > 0.1, "{}", mag_term(&earth));
    // The text names it too.
    let o = gc(&[
        "measure", "--lat", "55.7", "--lon", "37.6E", "--port", "sim", "--dwell", "20s",
        "--format", "text",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("declination +12."), "{text}");
}

#[test]
fn standing_clear_of_the_vehicle_the_bar_holds_and_a_target_run_is_shorter() {
    // The Monte Carlo of the issue's goal, small: the model's field and a drawn
    // anomaly in every unit, the host budgeting the east component and the
    // allowance. The bar must hold, and the run must be shorter than on a vehicle.
    let cfg = Config {
        profile: "dup4".into(),
        lat: Latitude::from_deg(55.7).unwrap(),
        scheme: Scheme::Classic,
        drift: Drift::White,
    };
    let plan = |kind: FieldKind| Plan {
        configs: vec![cfg.clone()],
        n: 300,
        seed: 3,
        dwell_s: 230.0,
        threads: 2,
        fault: String::new(),
        lat_error_deg: 0.0,
        lat_auto: false,
        target: Some((10.0 / 60.0, gyrocompass::solve::target::Confidence::P90)),
        host_profile: None,
        timing: Timing::fast(gyrocompass::scheme::FAST_PRELIMINARY_S),
        bytes: false,
        field: Field { kind, date: Date::parse("2026-12-22").unwrap(), ..Field::vehicle() },
        lon: Some(Longitude::from_deg(37.6).unwrap()),
    };
    let earth = montecarlo::run(&plan(FieldKind::Earth), &|_, _| {}).unwrap().remove(0);
    let vehicle = montecarlo::run(&plan(FieldKind::Vehicle), &|_, _| {}).unwrap().remove(0);
    assert!((0.85..=0.95).contains(&earth.coverage_p90), "{}", earth.coverage_p90);
    assert!(earth.dwell_s < vehicle.dwell_s, "{} {}", earth.dwell_s, vehicle.dwell_s);
    assert!(
        earth.device_time_s < vehicle.device_time_s - 8.0,
        "{} against {}",
        earth.device_time_s,
        vehicle.device_time_s
    );
}

#[test]
fn on_its_own_a_target_run_takes_the_quickest_checked_scheme_and_a_vehicle_keeps_the_papers() {
    let run = |extra: &[&str]| {
        let base = "measure --lat 55.7 --lon 37.6 --date 2026-12-22 --target 10′ --port sim:seed=4";
        let mut args: Vec<&str> = base.split(' ').collect();
        args.extend_from_slice(extra);
        let o = gc(&args);
        assert!(o.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (v, String::from_utf8_lossy(&o.stderr).to_string())
    };
    let phases = |v: &serde_json::Value| -> Vec<(String, f64)> {
        v["phases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p["name"].as_str().unwrap().to_string(), p["duration_s"].as_f64().unwrap()))
            .collect()
    };
    // Standing clear: "+ − +", after two 1-s preliminaries, dwells planned to a
    // tenth of a second, and the plan says which scheme it is.
    let (earth, err) = run(&["--field", "earth"]);
    assert_eq!(earth["scheme"], "symmetric", "{err}");
    let p = phases(&earth);
    let names: Vec<&str> = p.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["preliminary", "preliminary", "plus", "minus", "plus2"]);
    assert!(p[..2].iter().all(|(_, d)| (d - 1.0).abs() < 0.011), "{p:?}");
    assert!(err.contains("the symmetric scheme, after two preliminary dwells of 1 s"), "{err}");
    let planned: f64 = err
        .split("plan: dwells of ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{err}"));
    assert!((planned - planned.round()).abs() > 0.05, "{planned}: not to a tenth");
    // This unit's noise read 1.03 × its profile's: the plan ran, its bound came to a
    // little over the target, and the warning says why, not that the plan was wrong.
    let w = earth["warnings"].to_string();
    assert!(w.contains("not reached") && w.contains("× the profile's on"), "{w}");
    assert!(!w.contains("optimistic"), "{w}");
    // A vehicle, and a crew that turns the check off: the classic "+ −" with its
    // 3-s preliminaries, as before; a scheme named is the scheme run.
    for extra in [&["--field", "vehicle"][..], &["--field", "earth", "--heading-check", "0"]] {
        let (v, err) = run(extra);
        assert_eq!(v["scheme"], "classic", "{extra:?}: {err}");
        let p = phases(&v);
        assert!(p[..2].iter().all(|(n, d)| n == "preliminary" && (d - 3.0).abs() < 0.011), "{p:?}");
    }
    let (v, _) = run(&["--field", "earth", "--scheme", "classic"]);
    assert_eq!(v["scheme"], "classic");
    // The Monte Carlo and `budget` default the same way.
    let json = |cmd: &str, lat: &str, more: &[&str]| -> serde_json::Value {
        let mut args = vec![cmd, "--lat", lat, "--lon", "37.6", "--date", "2026-12-22"];
        args.extend_from_slice(&["--field", "earth", "--json"]);
        args.extend_from_slice(more);
        let o = gc(&args);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let v = json("montecarlo", "55.7", &["--target", "10′", "-n", "4"]);
    assert_eq!(v["configs"][0]["scheme"], "symmetric");
    assert_eq!(json("budget", "55.7", &[])["scheme"], "symmetric");
    // Further north the fine dwells are longer and the symmetric scheme's
    // preliminaries with them: 3 s at 70°, as the classic scheme's.
    let v = json("plan", "70", &["--target", "10′", "--scheme", "symmetric,classic"]);
    let pre: Vec<(String, f64)> = v["schemes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["comparison"] != true)
        .map(|r| (r["scheme"].as_str().unwrap().into(), r["preliminary_s"].as_f64().unwrap()))
        .collect();
    assert_eq!(pre, [("symmetric".to_string(), 3.0), ("classic".to_string(), 3.0)]);
}

#[test]
fn a_replay_takes_the_field_on_the_day_of_the_capture_and_an_older_captures_bare_seconds() {
    let dir = std::env::temp_dir().join(format!("gc-mag-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cap = dir.join("m.capture");
    let o = gc(&[
        "measure",
        "--lat",
        "55.7",
        "--lon",
        "37.6",
        "--port",
        "sim",
        "--dwell",
        "20s",
        "--record",
        cap.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // As if recorded on 2 July 2025, by a version that wrote durations bare.
    let text = std::fs::read_to_string(&cap).unwrap();
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("# date: ") {
                "# date: 2025-07-02T10:00:00Z".to_string()
            } else if l.starts_with("# argv: ") {
                l.replace("\"20s\"", "\"20\"")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n";
    std::fs::write(&cap, text).unwrap();
    let o = gc(&["replay", cap.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m["magnetic"]["date"], "2025-07-02");
    let then = gyrocompass::field::site_field(55.7, 37.6, 0.0, Date::parse("2025-07-02").unwrap())
        .unwrap();
    let d = m["magnetic"]["declination_deg"].as_f64().unwrap();
    assert!((d - then.declination_deg).abs() < 1e-12, "{d} against {}", then.declination_deg);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A capture made before the symmetric scheme became the default standing clear
/// (method revision 2) measured with the classic scheme and the fast timing's 3-s
/// preliminaries for every scheme: it is replayed so, and gives what it gave.
#[test]
fn a_capture_of_revision_2_standing_clear_replays_with_the_scheme_and_timing_it_ran() {
    let dir = std::env::temp_dir().join(format!("gc-rev2-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // (recorded with, then the flags revision 2 did not need taken out)
    for (recorded, taken_out) in [
        (&["--scheme", "classic"][..], r#","--scheme","classic""#),
        (&["--scheme", "symmetric", "--preliminary", "3s"][..], r#","--preliminary","3s""#),
    ] {
        let cap = dir.join(format!("{}.capture", recorded[1]));
        let base = "measure --lat 55.7 --lon 37.6 --date 2026-12-22 --field earth --target 10′ --port sim:seed=5";
        let mut args: Vec<&str> = base.split(' ').collect();
        args.extend_from_slice(recorded);
        args.extend_from_slice(&["--record", cap.to_str().unwrap()]);
        let o = gc(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let text = std::fs::read_to_string(&cap).unwrap();
        assert!(text.contains("\n# method: 3\n"), "{}", &text[..400]);
        let old: String = text
            .lines()
            .map(|l| match l {
                "# method: 3" => "# method: 2".to_string(),
                l if l.starts_with("# argv: ") => l.replacen(taken_out, "", 1),
                l => l.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n")
            + "\n";
        assert_ne!(old, text);
        std::fs::write(&cap, &old).unwrap();
        let o = gc(&["replay", cap.to_str().unwrap()]);
        assert!(o.status.success(), "{recorded:?}: {}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["scheme"], m["scheme"]);
        assert_eq!(r["azimuth"]["deg"], m["azimuth"]["deg"], "{recorded:?}");
        // The same capture as of revision 3 would run today's method, and does not
        // match what was recorded.
        std::fs::write(&cap, old.replace("# method: 2", "# method: 3")).unwrap();
        let o = gc(&["replay", cap.to_str().unwrap()]);
        assert!(!o.status.success(), "{recorded:?}: a revision-3 replay matched");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
