//! `characterise`: the Allan deviation of a simulated unit with known noise, the
//! profile it writes, and that profile taken by the other commands.

use std::process::Command;

use gyrocompass::allan::NoiseTerm;
use gyrocompass::characterise::{analyse, record, CharacteriseConfig, Provenance};
use gyrocompass::device::Device;
use gyrocompass::link::Link;
use gyrocompass::profile::Profile;
use gyrocompass::sim::Scenario;
use gyrocompass::transport::sim::SimTransport;

fn provenance() -> Provenance {
    Provenance {
        program: "test".into(),
        model: "sim".into(),
        serial: 1,
        firmware: "1".into(),
        started_utc: String::new(),
        duration_s: 0.0,
        positions: vec![],
        gyro_temp_c: None,
        base_profile: String::new(),
        measured: String::new(),
        simulated: true,
    }
}

/// A day on the simulated DUP-4 with a walk and a trend: the white noise (from the
/// profile), the walk and the trend (from the scenario) are each recovered within
/// their own stated p = 0.95 interval.
#[test]
fn a_day_recovers_the_known_noise_terms_within_their_intervals() {
    let truth = Profile::named("dup4").unwrap();
    for seed in [1u64, 2, 3] {
        let sc = Scenario::parse(&format!("walk=0.02,trend=0.02,seed={seed}")).unwrap();
        let mut dev = Device::new(Link::new(Box::new(SimTransport::new(&sc, 55.7)), 1));
        let cfg =
            CharacteriseConfig { positions: vec![0, 8], visit_s: 43_200.0, base: truth.clone() };
        let rec = record(&mut dev, &cfg, None, &mut |_, _| {}, &mut |_| {}).unwrap();
        assert!(!rec.interrupted);
        let c = analyse(&rec, &cfg, provenance()).unwrap();
        for (term, want) in [
            (NoiseTerm::AngleRandomWalk, truth.arw_deg_rth()),
            (NoiseTerm::RateRandomWalk, 0.02),
            (NoiseTerm::RateRamp, 0.02),
        ] {
            let t = c.terms.iter().find(|t| t.term == term).unwrap();
            assert!(
                (t.value - want).abs() <= t.uncertainty_p95,
                "seed {seed}: {term:?} {} ± {} {}, truth {want}",
                t.value,
                t.uncertainty_p95,
                t.unit
            );
            // And the interval says something.
            assert!(t.uncertainty_p95 < want, "{term:?} ± {}", t.uncertainty_p95);
        }
        // Opposite positions visited equally: the zero drift, the Earth rate gone.
        assert!(c.bias_deg_h.is_some());
        let p = &c.profile.profile;
        assert!((p.drift_resid_deg_h / truth.drift_resid_deg_h - 1.0).abs() < 0.1);
    }
}

/// Half an hour on a unit with white noise only: too short to see a walk or a
/// trend. The profile keeps the base's figures for what the record does not resolve
/// (or the record's upper bound, where lower), not a zero that would narrow every bar.
#[test]
fn a_term_the_record_does_not_resolve_keeps_the_base_profiles_figure() {
    let base = Profile::named("dup4").unwrap();
    let sc = Scenario::parse("seed=4").unwrap();
    let mut dev = Device::new(Link::new(Box::new(SimTransport::new(&sc, 55.7)), 1));
    let cfg = CharacteriseConfig { positions: vec![0, 8], visit_s: 900.0, base: base.clone() };
    let rec = record(&mut dev, &cfg, None, &mut |_, _| {}, &mut |_| {}).unwrap();
    let c = analyse(&rec, &cfg, provenance()).unwrap();
    let p = &c.profile.profile;
    for (term, got, base_fig, key) in [
        (NoiseTerm::RateRandomWalk, p.walk_deg_h_rth, base.walk_deg_h_rth, "walk_deg_h_rth"),
        (NoiseTerm::RateRamp, p.trend_deg_h_per_h, base.trend_deg_h_per_h, "trend_deg_h_per_h"),
    ] {
        let t = c.terms.iter().find(|t| t.term == term).unwrap();
        assert!(t.value - t.uncertainty_p95 <= 0.0, "{term:?} resolved in 30 min: {t:?}");
        assert_eq!(got, base_fig.min(t.value + t.uncertainty_p95), "{term:?}");
        assert!(got > 0.0, "{term:?}");
        assert!(c.warnings.iter().any(|w| w.starts_with(key)), "{:?}", c.warnings);
    }
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(crate::common::bin()).args(args).output().unwrap()
}

#[test]
fn the_profile_file_it_writes_is_taken_by_budget_plan_measure_and_montecarlo() {
    let dir = std::env::temp_dir().join(format!("gc-char-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prof = dir.join("unit.toml");
    let plot = dir.join("plots");
    let o = run(&[
        "characterise",
        "--port",
        "sim:seed=4",
        "--duration",
        "20min",
        "--positions",
        "0,8,0,8",
        "--profile-out",
        prof.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["schema"], "gyrocompass/characterisation/v1");
    assert_eq!(v["visits"].as_array().unwrap().len(), 4);
    // Visited twice: the turn-to-turn figure exists.
    assert!(v["turn_to_turn_deg_h"].is_number());
    let text = std::fs::read_to_string(&prof).unwrap();
    assert!(text.contains("[provenance]") && text.contains("serial = "), "{text}");
    let svg = std::fs::read_to_string(plot.join("allan.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    match Command::new("xmllint").arg("--noout").arg(plot.join("allan.svg")).output() {
        Ok(o) => assert!(o.status.success(), "allan.svg: {}", String::from_utf8_lossy(&o.stderr)),
        Err(_) => eprintln!("skipped: xmllint is not installed; allan.svg not checked as XML"),
    }
    let p = prof.to_str().unwrap();
    for args in [
        vec!["budget", "--lat", "55.7", "--profile-file", p, "--json"],
        vec!["plan", "--lat", "55.7", "--profile-file", p, "--json"],
        vec![
            "measure",
            "--lat",
            "55.7",
            "--port",
            "sim",
            "--dwell",
            "30s",
            "--profile-file",
            p,
            "--json",
        ],
        vec!["montecarlo", "-n", "4", "--dwell", "30s", "--profile-file", p, "--json"],
    ] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
    // The plan names the file's profile.
    let o = run(&["plan", "--lat", "55.7", "--profile-file", p, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["profile"], "9a184-sim-184004");
    // The environment's profile is a default: the file wins over it.
    let o = Command::new(crate::common::bin())
        .args(["plan", "--lat", "55.7", "--profile-file", p, "--json"])
        .env("GYROCOMPASS_PROFILE", "dup4m")
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["profile"], "9a184-sim-184004");
    // A --profile typed beside the file is two answers: refused, where it once lost
    // to the file without a word.
    for cmd in ["budget", "plan", "measure"] {
        let mut args = vec![cmd, "--lat", "55.7", "--profile", "dup4m", "--profile-file", p];
        if cmd == "measure" {
            args.extend(["--port", "sim", "--dwell", "30s"]);
        }
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("name two profiles"), "{cmd}: {err}");
    }
    // A damaged file is a usage error naming it, never a silent default.
    for (name, body) in [
        ("neg.toml", text.replace("drift_resid_deg_h = ", "drift_resid_deg_h = -")),
        ("unknown.toml", text.replace("[profile]\n", "[profile]\nfoo = 1.0\n")),
        ("cut.toml", text[..text.len() / 3].to_string()),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, body).unwrap();
        let o = run(&["budget", "--lat", "55.7", "--profile-file", f.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(name), "{name}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_recorded_characterisation_is_analysed_again_from_its_capture() {
    let dir = std::env::temp_dir().join(format!("gc-char-cap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cap = dir.join("c.capture");
    let o = run(&[
        "characterise",
        "--port",
        "sim:seed=9",
        "--duration",
        "3min",
        "--record",
        cap.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let strip = |b: &[u8]| {
        let mut v: serde_json::Value = serde_json::from_slice(b).unwrap();
        v["profile"]["provenance"]["started_utc"] = serde_json::Value::Null;
        v
    };
    let first = strip(&o.stdout);
    for args in [
        vec!["replay", cap.to_str().unwrap()],
        vec![
            "characterise",
            "--from-capture",
            cap.to_str().unwrap(),
            "--duration",
            "3min",
            "--json",
        ],
    ] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(strip(&o.stdout), first, "{args:?}");
    }
    // Its profile again, over the last one (--force needs no unit), with a site
    // default unit in the environment that the capture stands in for.
    let prof = dir.join("unit.toml");
    std::fs::write(&prof, "# an earlier profile\n").unwrap();
    let o = std::process::Command::new(crate::common::bin())
        .args(["characterise", "--from-capture", cap.to_str().unwrap(), "--duration", "3min"])
        .args(["--profile-out", prof.to_str().unwrap(), "--force", "--json"])
        .env("GYROCOMPASS_PORT", "/dev/ttyUSB9")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_to_string(&prof).unwrap().contains("drift_resid_deg_h"));
    // A capture cut at 60 % (a power cut at hour 14 of 24): what it holds is
    // analysed and printed, and the exit code says the capture ended (5).
    let text = std::fs::read_to_string(&cap).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let cut = dir.join("cut.capture");
    std::fs::write(&cut, lines[..lines.len() * 6 / 10].join("\n") + "\n").unwrap();
    let o = run(&[
        "characterise",
        "--from-capture",
        cut.to_str().unwrap(),
        "--duration",
        "3min",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(5), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["failed"].is_string());
    let recorded: f64 =
        v["visits"].as_array().unwrap().iter().map(|x| x["duration_s"].as_f64().unwrap()).sum();
    assert!(recorded > 60.0 && recorded < 175.0, "{recorded} s analysed");
    assert!(v["terms"].as_array().unwrap().iter().any(|t| t["term"] == "angle_random_walk"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_record_cut_by_a_failure_goes_on_from_its_checkpoint() {
    let dir = std::env::temp_dir().join(format!("gc-char-ck-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ck = dir.join("day.checkpoint");
    let ckp = ck.to_str().unwrap();
    // The unit restarts 300 s in: the first visit is half done, and kept.
    let o = run(&[
        "characterise",
        "--port",
        "sim:power_cycle_at=300",
        "--duration",
        "20min",
        "--checkpoint",
        ckp,
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let cut: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let first = cut["visits"][0]["samples"].as_u64().unwrap();
    assert!(first > 20_000 && first < 60_000, "{first}");
    // Without --resume an existing checkpoint is not overwritten; with other
    // positions it is refused.
    let o = run(&["characterise", "--port", "sim", "--duration", "20min", "--checkpoint", ckp]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&[
        "characterise",
        "--port",
        "sim",
        "--duration",
        "20min",
        "--positions",
        "0,4",
        "--checkpoint",
        ckp,
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--positions"));
    // Resumed: the unfinished visit is completed, the second recorded.
    let o = run(&[
        "characterise",
        "--port",
        "sim",
        "--duration",
        "20min",
        "--checkpoint",
        ckp,
        "--resume",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let visits = v["visits"].as_array().unwrap();
    assert_eq!(visits.len(), 2);
    for x in visits {
        assert!((x["duration_s"].as_f64().unwrap() - 600.0).abs() < 0.02, "{x}");
    }
    assert!(visits[0]["samples"].as_u64().unwrap() > first);
    // A damaged checkpoint is a usage error naming it.
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() - 5]).unwrap();
    let o = run(&[
        "characterise",
        "--port",
        "sim",
        "--duration",
        "20min",
        "--checkpoint",
        ckp,
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("day.checkpoint"));
    let _ = std::fs::remove_dir_all(&dir);
}
