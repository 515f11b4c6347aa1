//! `measure` through the host's real code on the in-process simulated unit:
//! results, error bars, and every line and unit fault.

mod common;

use gyrocompass::profile::Profile;
use gyrocompass::report::Measurement;
use gyrocompass::scheme::Scheme;
use gyrocompass::sequencer::{measure_on, MeasureConfig, MeasureError, NoProgress};
use gyrocompass::sim::Scenario;
use gyrocompass::solve::SolveOptions;
use gyrocompass::transport::sim::SimTransport;
use gyrocompass::units::wrap_rad_pi;

fn cfg(scheme: Scheme) -> MeasureConfig {
    MeasureConfig {
        lat_deg: 55.7,
        scheme,
        preliminary_s: 10.0,
        dwell_s: 230.0,
        profile: Profile::named("dup4").unwrap(),
        solve: SolveOptions::default(),
        retry_on_motion: 0,
        return_home: true,
    }
}

fn run(spec: &str, c: MeasureConfig) -> Result<Measurement, MeasureError> {
    let sc = Scenario::parse(spec).unwrap();
    measure_on(Box::new(SimTransport::new(&sc, c.lat_deg)), 1, "sim", c, &mut NoProgress)
}

fn err_deg(m: &Measurement, truth: f64) -> f64 {
    wrap_rad_pi((m.azimuth.deg - truth).to_radians()).to_degrees()
}

#[test]
fn every_scheme_measures_within_its_bound_and_reports_the_schema() {
    for scheme in [Scheme::Classic, Scheme::Symmetric, Scheme::Multi(16)] {
        let m = run("azimuth=123.4,pitch=1.5,roll=-0.7,seed=7", cfg(scheme)).unwrap();
        assert_eq!(m.schema, "gyrocompass/measurement/v1");
        assert!((0.0..360.0).contains(&m.azimuth.deg));
        let p90 = m.azimuth.p90_deg.unwrap();
        assert!((p90 / m.azimuth.sigma_deg - 1.6449).abs() < 1e-3);
        assert!(
            err_deg(&m, 123.4).abs() < 2.5 * p90,
            "{scheme:?}: error {} vs p90 {p90}",
            err_deg(&m, 123.4)
        );
        assert!((m.pitch.deg - 1.5).abs() < 5.0 * m.pitch.sigma_deg + 0.01);
        assert!((m.roll.deg + 0.7).abs() < 5.0 * m.roll.sigma_deg + 0.01);
        assert!(m.device.simulated);
        assert_eq!(m.phases[0].name, "preliminary");
        let names: Vec<&str> = m.phases.iter().map(|p| p.name.as_str()).collect();
        match scheme {
            Scheme::Classic => assert_eq!(names, ["preliminary", "preliminary", "plus", "minus"]),
            Scheme::Symmetric => assert_eq!(names[2..], ["plus", "minus", "plus2"]),
            Scheme::Multi(_) => assert_eq!(names.len(), 2 + 32),
        }
        let json = serde_json::to_value(&m).unwrap();
        for key in [
            "azimuth",
            "pitch",
            "roll",
            "latitude_deg",
            "scheme",
            "budget",
            "phases",
            "device",
            "started_utc",
            "duration_s",
            "warnings",
        ] {
            assert!(json.get(key).is_some(), "{key}");
        }
    }
}

/// A small coverage check (the full one is `gyrocompass montecarlo`): over 100
/// random truths the p = 0.9 bound must hold in about 90% of them.
#[test]
fn p90_bound_holds_about_90_percent_of_the_time() {
    let mut inside = 0;
    let n = 100;
    for seed in 0..n {
        let az = (seed as f64 * 137.508) % 360.0;
        let spec = format!(
            "azimuth={az},pitch={},roll={},seed={}",
            (seed % 7) as f64 - 3.0,
            (seed % 5) as f64 - 2.0,
            1000 + seed
        );
        let m = run(&spec, cfg(Scheme::Classic)).unwrap();
        if err_deg(&m, az).abs() <= m.azimuth.p90_deg.unwrap() {
            inside += 1;
        }
    }
    // Binomial(100, 0.9): 80…98 holds with probability > 0.999.
    assert!((80..=98).contains(&inside), "{inside} of {n} inside the p = 0.9 bound");
}

#[test]
fn line_faults_give_the_same_azimuth_or_a_clear_error() {
    let base = "azimuth=250,pitch=-1,roll=2,seed=21";
    let clean = run(base, cfg(Scheme::Classic)).unwrap();
    for faults in [
        "ber=1e-4",
        "lose=0.02",
        "late=0.02",
        "insert=1e-3",
        "drop=1e-4",
        "ber=1e-4,lose=0.01,late=0.01,insert=1e-4",
    ] {
        let m = run(&format!("{base},{faults}"), cfg(Scheme::Classic))
            .unwrap_or_else(|e| panic!("{faults}: {e}"));
        // The dwells sit on the unit's own timeline, whatever the link did.
        let starts = |m: &Measurement| m.phases.iter().map(|p| p.start_s).collect::<Vec<_>>();
        assert_eq!(starts(&m), starts(&clean), "{faults}: dwell windows");
        // Retries delay a ROTATE by some ms, which moves the gyro's pulse phase:
        // a dwell's count may differ by one pulse (the budget's quantisation term),
        // never by more.
        let d = (m.azimuth.deg - clean.azimuth.deg).abs();
        let q = clean.budget.term("pulse_quantisation").unwrap();
        assert!(d <= 4.0 * q, "{faults}: azimuth moved {d}° (quantisation term {q}°)");
        assert!(
            m.quality.link_retries > 0 || m.quality.link_bad_frames > 0,
            "{faults}: faults seen"
        );
    }
}

#[test]
fn a_line_too_bad_to_use_is_a_clear_error() {
    let e = run("seed=3,lose=0.9", cfg(Scheme::Classic)).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("no valid reply after") && s.contains("attempts"), "{s}");
    assert!(!e.is_quality());
}

#[test]
fn bump_during_plus_is_detected_and_can_be_retried() {
    // "+" starts about 34 s after power-up.
    let e = run("seed=5,bump_at=120", cfg(Scheme::Classic)).unwrap_err();
    match &e {
        MeasureError::Motion { phase, time_s, .. } => {
            assert_eq!(phase, "plus");
            assert!((time_s - 120.0).abs() < 2.0, "at {time_s}");
        }
        e => panic!("{e}"),
    }
    assert!(e.is_quality());
    let mut c = cfg(Scheme::Classic);
    c.retry_on_motion = 1;
    let m = run("seed=5,bump_at=120", c).unwrap();
    assert!(m.warnings.iter().any(|w| w.contains("motion in `plus`")), "{:?}", m.warnings);
    assert_eq!(m.phases[2].repeats, 1);
}

#[test]
fn clutch_fault_is_a_clear_device_error() {
    // The unit's first preliminary is at 0, the second at 4.
    let e = run("seed=5,clutch_fail=4", cfg(Scheme::Classic)).unwrap_err();
    assert!(e.to_string().contains("clutch"), "{e}");
}

#[test]
fn power_cycle_mid_run_is_a_clear_error_not_a_hang() {
    let t = std::time::Instant::now();
    let e = run("seed=5,power_cycle_at=200", cfg(Scheme::Classic)).unwrap_err();
    assert!(e.to_string().contains("restarted"), "{e}");
    assert!(t.elapsed().as_secs() < 10);
}

#[test]
fn a_wrong_latitude_is_refused_before_any_traffic() {
    let mut c = cfg(Scheme::Classic);
    c.lat_deg = 95.0;
    assert!(matches!(run("", c), Err(MeasureError::Solve(_))));
}
