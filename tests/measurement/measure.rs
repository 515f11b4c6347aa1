//! `measure` through the host's real code on the in-process simulated unit:
//! results, error bars, and every line and unit fault.

use gyrocompass::job::{Job, JobSpec, Until};
use gyrocompass::profile::Profile;
use gyrocompass::report::Measurement;
use gyrocompass::scheme::Scheme;
use gyrocompass::scheme::Timing;
use gyrocompass::sequencer::{measure_on, MeasureError, NoProgress};
use gyrocompass::sim::Scenario;
use gyrocompass::site::{Latitude, Site};
use gyrocompass::solve::target::Confidence;
use gyrocompass::solve::{SolveOptions, Term};
use gyrocompass::transport::sim::SimTransport;
use gyrocompass::units::wrap_rad_pi;

fn lat(deg: f64) -> Latitude {
    Latitude::from_deg(deg).unwrap()
}

/// The seed's measurement at 55.7°, 2 × 230 s.
fn cfg(scheme: Scheme) -> JobSpec {
    JobSpec {
        timing: Timing::seed(10.0),
        solve: SolveOptions::default(),
        ..JobSpec::new(Site::at(lat(55.7)), scheme, Profile::named("dup4").unwrap())
    }
}

/// Until a p90 of `target_deg`, within `max_time_s`.
fn target(target_deg: f64, max_time_s: f64) -> Until {
    Until::Target { target_deg, confidence: Confidence::P90, max_time_s: Some(max_time_s) }
}

#[test]
fn a_target_ends_the_last_dwell_when_the_bound_reaches_it_or_the_time_runs_out() {
    let target = 10.0 / 60.0;
    let fast = JobSpec {
        timing: Timing::fast(3.0),
        until: self::target(target, 600.0),
        ..cfg(Scheme::Classic)
    };
    assert_eq!(Job::new(fast.clone()).unwrap().dwell_s(), 113.0, "the plan");
    let mut lengths = vec![];
    for (seed, az) in [(1, 37.5), (2, 200.0), (3, 300.0)] {
        let m = run(&format!("azimuth={az},seed={seed}"), fast.clone()).unwrap();
        let p90 = m.azimuth.p90_deg.unwrap();
        // Reached: the bound the result reports is the one the rule stopped on.
        assert!(p90 <= target, "seed {seed}: p90 {p90}");
        assert!(err_deg(&m, az).abs() < 3.0 * m.azimuth.sigma_deg, "seed {seed}");
        assert!(m.warnings.iter().all(|w| !w.contains("not reached")), "{:?}", m.warnings);
        // Fast timing: 3-s preliminary dwells at 0 and 1, no wait for whole seconds.
        let ph = &m.phases;
        assert_eq!((ph[0].position, ph[1].position), (0, 1));
        assert!((ph[0].duration_s - 3.0).abs() < 0.02);
        assert!(ph.iter().any(|p| (p.start_s - p.start_s.round()).abs() > 0.01), "{ph:?}");
        // The first fine dwell is the plan's 113 s scaled by the noise it shows (from
        // 0.8 of it), and the last ends by the rule, not at the plan.
        assert!((0.8 * 113.0 - 0.02..=2.0 * 113.0).contains(&ph[2].duration_s), "{ph:?}");
        lengths.push(ph[3].duration_s);
    }
    assert!(lengths.iter().any(|l| (l - 113.0).abs() > 1.0), "{lengths:?}");
    // A symmetric scheme whose noise agrees with its profile runs its plan as it
    // is: lengthening its last dwell alone would break the symmetry that cancels the
    // trend. Its result says so when its bound misses the target (these two units
    // leave one over it and one under).
    let sym = JobSpec { scheme: Scheme::Symmetric, ..fast.clone() };
    let planned = Job::new(sym.clone()).unwrap().dwell_s();
    let mut missed = vec![];
    for seed in [5, 8] {
        let m = run(&format!("seed={seed}"), sym.clone()).unwrap();
        let last = m.phases.last().unwrap();
        assert!((last.duration_s - planned / 2.0).abs() < 0.02, "{last:?}");
        let over = m.azimuth.p90_deg.unwrap() > target;
        assert_eq!(over, m.warnings.iter().any(|w| w.contains("not reached")), "{:?}", m.warnings);
        missed.push(over);
    }
    assert!(missed.contains(&true) && missed.contains(&false), "{missed:?}");
    // The time runs out first: the result is given, and says so.
    let short = JobSpec { until: self::target(target, 180.0), ..fast };
    let m = run("seed=4", short).unwrap();
    assert!(m.duration_s <= 180.0 + 0.5, "{}", m.duration_s);
    assert!(m.azimuth.p90_deg.unwrap() > target);
    // A limit shorter than the plan is shared evenly between the two dwells (about
    // 81 s each, not the plan's 113 s and what is left), which gives the best bound
    // the time allows.
    let (first, last) = (m.phases[2].duration_s, m.phases[3].duration_s);
    assert!(first < 100.0 && (first - last).abs() < 3.0, "{:?}", m.phases);
    assert_eq!(
        m.warnings.iter().filter(|w| w.contains("not reached")).count(),
        1,
        "{:?}",
        m.warnings
    );
}

fn run(spec: &str, c: JobSpec) -> Result<Measurement, MeasureError> {
    let sc = Scenario::parse(spec).unwrap();
    let job = Job::new(c).unwrap();
    let unit = SimTransport::new(&sc, job.site().lat.deg());
    measure_on(Box::new(unit), 1, "sim", job, &mut NoProgress)
}

fn err_deg(m: &Measurement, truth: f64) -> f64 {
    wrap_rad_pi((m.azimuth.deg - truth).to_radians()).to_degrees()
}

#[test]
fn under_a_target_the_first_dwell_grows_with_the_noise_the_unit_shows() {
    // The host believes the gyro quieter than it is (its profile's drift 0.007 °/h
    // against the unit's 0.01): the first fine dwell reads on beyond the plan, so
    // the last need not make up for it alone. With the right profile it stays
    // near the plan.
    let base = JobSpec {
        timing: Timing::fast(3.0),
        until: target(10.0 / 60.0, 900.0),
        ..cfg(Scheme::Classic)
    };
    assert_eq!(Job::new(base.clone()).unwrap().dwell_s(), 113.0, "the plan");
    let mut quiet = base.clone();
    quiet.profile.drift_resid_deg_h = 0.007;
    // Each against the plan its own profile gives (the quiet one plans shorter).
    let quiet_plan = Job::new(quiet.clone()).unwrap().dwell_s();
    assert!(quiet_plan < 113.0, "{quiet_plan}");
    let (mut right, mut wrong) = (vec![], vec![]);
    for seed in 1..=3 {
        let sc = format!("seed={seed},azimuth={}", 40 * seed);
        right.push(run(&sc, base.clone()).unwrap().phases[2].duration_s / 113.0);
        let m = run(&sc, quiet.clone()).unwrap();
        wrong.push(m.phases[2].duration_s / quiet_plan);
        assert!(m.azimuth.p90_deg.unwrap() <= 10.0 / 60.0, "seed {seed}");
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(wrong.iter().all(|r| *r > 1.08), "{wrong:?}");
    assert!((0.85..1.15).contains(&mean(&right)), "{right:?}");
    assert!(mean(&wrong) > mean(&right) + 0.08, "{wrong:?} vs {right:?}");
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
            Scheme::Classic => {
                assert_eq!(names, ["preliminary", "preliminary", "plus", "minus", "check"])
            }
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
        // (The check dwell after them starts on a whole second after its turn, which
        // a slow link may move by one: it is not in the azimuth.)
        let starts = |m: &Measurement| {
            m.phases.iter().filter(|p| p.name != "check").map(|p| p.start_s).collect::<Vec<_>>()
        };
        assert_eq!(starts(&m), starts(&clean), "{faults}: dwell windows");
        // Retries delay a ROTATE by some ms, which moves the gyro's pulse phase:
        // a dwell's count may differ by one pulse (the budget's quantisation term),
        // never by more.
        let d = (m.azimuth.deg - clean.azimuth.deg).abs();
        let q = clean.budget.term(gyrocompass::solve::Term::PulseQuantisation).unwrap();
        assert!(d <= 4.0 * q, "{faults}: azimuth moved {d}° (quantisation term {q}°)");
        assert!(
            m.quality.link_retries > 0 || m.quality.link_bad_frames > 0,
            "{faults}: faults seen"
        );
    }
}

#[test]
fn a_line_with_one_bit_in_a_thousand_wrong_still_measures() {
    // docs/protocol.md §7: at BER 1e-3 nine long replies in ten are spoilt. The host
    // retries at once after a damaged frame, asks for fewer samples while replies
    // fail, and does not take a noisy line for a missing unit.
    for seed in [31, 32, 33] {
        let spec = format!("azimuth=75,seed={seed},ber=1e-3");
        let m = run(&spec, cfg(Scheme::Classic)).unwrap_or_else(|e| panic!("{spec}: {e}"));
        assert!(
            m.quality.link_bad_frames > 100,
            "{spec}: {} bad frames",
            m.quality.link_bad_frames
        );
        let e = err_deg(&m, 75.0);
        assert!(
            e.abs() < 3.0 * m.azimuth.p90_deg.unwrap(),
            "{spec}: error {e}° vs p90 {}°",
            m.azimuth.p90_deg.unwrap()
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
    // The bump also tilted the housing, so the preliminaries no longer agree with the
    // repeated "+": every dwell was measured again after it.
    assert!(
        m.warnings.iter().any(|w| w.contains("every dwell measured again")),
        "{:?}",
        m.warnings
    );
    assert!(m.phases[0].start_s > 120.0, "{:?}", m.phases[0]);
    // The bump turned the housing by bump_az = 0.5°: the result is the new heading
    // (within 2.5 × p90: a correct bar fails that once in 10⁴ runs).
    assert!(err_deg(&m, 38.0).abs() < 2.5 * m.azimuth.p90_deg.unwrap(), "{:?}", m.azimuth);
}

fn rejected_by(e: &MeasureError) -> Vec<String> {
    match e {
        MeasureError::Rejected(c) => c.iter().map(|c| c.name.clone()).collect(),
        e => panic!("not a rejection: {e}"),
    }
}

#[test]
fn a_tilt_step_outside_any_dwell_is_refused_or_measured_again() {
    // The timeline at the default dwells: preliminaries 3–13 s and 18–28 s, the turn
    // to "+" 28–31 s, "+" 31–261 s, the turn to "−" 261–270 s, "−" 270–500 s.
    for (at, tilt) in [(29.5, 1.0), (265.0, 1.0), (265.0, 0.2), (15.5, 0.5)] {
        let spec = format!("seed=3,bump_at={at},bump_az=0,bump_tilt={tilt}");
        let e = run(&spec, cfg(Scheme::Classic)).unwrap_err();
        // A tilt step also moves the check dwell's rate (the SA's elevation takes
        // a share of the vertical Earth rate): the heading check may see it too.
        let by = rejected_by(&e);
        assert_eq!(by[0], "tilt_consistency", "{spec}: {e}");
        assert!(by[1..].iter().all(|c| c == "heading_change"), "{spec}: {e}");
        assert!(e.is_quality());
        assert!(e.to_string().contains("re-level"), "{e}");
        let mut c = cfg(Scheme::Classic);
        c.retry_on_motion = 1;
        let m = run(&spec, c).unwrap();
        let err = err_deg(&m, 37.5).abs();
        assert!(err < m.azimuth.p90_deg.unwrap(), "{spec}: error {err}° vs {:?}", m.azimuth);
        assert!(
            (m.pitch.deg - 0.8 - tilt).abs() < 4.0 * m.pitch.sigma_deg,
            "{spec}: {:?}",
            m.pitch
        );
    }
}

#[test]
fn a_stuck_or_saturated_gyro_counter_is_refused() {
    for spec in [
        "seed=3,counter_stuck_at=100",
        "seed=3,counter_stuck_at=0",
        "seed=3,counter_saturate_at=300",
    ] {
        let e = run(spec, cfg(Scheme::Classic)).unwrap_err();
        assert_eq!(rejected_by(&e), ["gyro_counter"], "{spec}: {e}");
        assert!(e.is_quality());
    }
}

#[test]
fn a_latitude_the_gyro_disagrees_with_is_refused() {
    for (host, unit) in [(55.7, 20.0), (80.0, 20.0), (55.7, 0.0), (55.7, -55.7 + 111.4 - 50.0)] {
        let mut c = cfg(Scheme::Classic);
        c.site.lat = lat(host);
        let e = run(&format!("seed=3,lat={unit}"), c).unwrap_err();
        assert_eq!(rejected_by(&e), ["latitude"], "{host} vs {unit}: {e}");
        assert!(e.to_string().contains("implies |φ|"), "{e}");
    }
    // A clean run passes every check, and says so.
    let m = run("seed=3", cfg(Scheme::Classic)).unwrap();
    let names: Vec<&str> = m.quality.checks.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["tilt_consistency", "latitude", "gyro_noise", "heading_change"]);
    assert!(m.quality.checks.iter().all(|c| c.passed), "{:?}", m.quality.checks);
}

/// Records the device time done in each dwell.
#[derive(Default)]
struct Watch {
    label: String,
    done: Vec<(String, f64)>,
}

impl gyrocompass::sequencer::Progress for Watch {
    fn phase(&mut self, _: gyrocompass::sequencer::Phase, label: &str, _: u8, _: f64) {
        self.label = label.into();
    }
    fn dwell(&mut self, done_s: f64, _: f64) {
        self.done.push((self.label.clone(), done_s));
    }
}

#[test]
fn motion_abandons_the_dwell_at_once() {
    // A small tilt step 150 s into "+", which starts at 31 s: the dwell is
    // abandoned about 120 s in, not read to its end at 230 s.
    let sc = Scenario::parse("seed=3,bump_at=150,bump_tilt=0.05,bump_az=0").unwrap();
    let mut w = Watch::default();
    let c = cfg(Scheme::Classic);
    let e =
        measure_on(Box::new(SimTransport::new(&sc, 55.7)), 1, "sim", Job::new(c).unwrap(), &mut w)
            .unwrap_err();
    assert!(matches!(e, MeasureError::Motion { .. }), "{e}");
    let most = w.done.iter().filter(|(l, _)| l == "plus").map(|d| d.1).fold(0.0, f64::max);
    assert!((118.0..125.0).contains(&most), "read {most} s of `plus`");
}

#[test]
fn the_paper_method_carries_its_own_model_error() {
    let mut c = cfg(Scheme::Classic);
    c.site.lat = lat(64.1);
    c.solve.method = gyrocompass::solve::Method::Paper;
    let m = run("seed=3,pitch=3,roll=3", c).unwrap();
    let model = m.budget.term(gyrocompass::solve::Term::PaperModel).unwrap();
    assert!(model > 0.05, "{model}");
    assert!(err_deg(&m, 37.5).abs() < m.azimuth.p90_deg.unwrap(), "{:?}", m.azimuth);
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
    // It cannot be made, so no job can carry it to a unit.
    let e = Latitude::from_deg(95.0).unwrap_err();
    assert!(e.to_string().contains("outside ±80°"), "{e}");
}

#[test]
fn a_unit_noisier_than_its_profile_gets_the_bar_its_data_show_and_a_warning() {
    // The host's profile says the gyro is half as noisy as it is (0.005 °/h against
    // the unit's 0.01). Pooled with that profile, the bar would be some 1.4× too
    // narrow; the data's 44 degrees of freedom contradict it, so the budget uses
    // the noise the data show, and says so.
    let mut c = cfg(Scheme::Classic);
    c.profile.drift_resid_deg_h = 0.005;
    for (seed, az) in [(1, 30.0), (2, 150.0), (3, 290.0)] {
        let m = run(&format!("seed={seed},azimuth={az}"), c.clone()).unwrap();
        let noise =
            |b: &gyrocompass::solve::Budget| b.term(gyrocompass::solve::Term::GyroNoise).unwrap();
        let widened = noise(&m.budget) / noise(&m.budget_a_priori);
        assert!(widened > 1.7, "seed {seed}: the noise term is {widened:.2} × the profile's");
        assert!(
            m.warnings.iter().any(|w| w.contains("more than the profile allows")),
            "{:?}",
            m.warnings
        );
    }
    // With the right profile, no such warning.
    let m = run("seed=1,azimuth=30", cfg(Scheme::Classic)).unwrap();
    assert!(
        m.warnings.iter().all(|w| !w.contains("more than the profile allows")),
        "{:?}",
        m.warnings
    );
}

/// A unit twice as noisy as the host's profile says: the counter read at its
/// one-pulse steps gives the noise estimate blocks of 2 s and more of clean white
/// noise (60–90 degrees of freedom in 2 × 113 s, against 20 for 10-s blocks), so every run sees
/// the conflict and widens its bar to the data's own noise. With 10-s blocks one run
/// in five pooled with the profile and kept a bar 1.6 times too narrow.
#[test]
fn a_unit_noisier_than_its_profile_gets_the_bar_its_data_show() {
    let mut quiet = Profile::named("dup4").unwrap();
    quiet.drift_resid_deg_h /= 2.0;
    let c = JobSpec {
        until: Until::Dwell { dwell_s: 113.0 },
        timing: Timing::fast(3.0),
        profile: quiet.clone(),
        ..cfg(Scheme::Classic)
    };
    for seed in 1..=12 {
        let m = run(&format!("azimuth={},seed={seed}", 17.0 * seed as f64), c.clone()).unwrap();
        let (r, dof) = (m.quality.noise_ratio.unwrap(), m.quality.noise_dof.unwrap());
        assert!(dof > 60.0, "seed {seed}: {dof} degrees of freedom");
        assert!((1.6..2.5).contains(&r), "seed {seed}: noise ratio {r}");
        let noise = m.budget.term(Term::GyroNoise).unwrap();
        let profile_noise = m.budget_a_priori.term(Term::GyroNoise).unwrap();
        assert!(noise > 1.6 * profile_noise, "seed {seed}: {noise} vs {profile_noise}");
    }
}

/// The other way round: a unit ten times quieter than the host's profile (a
/// precision gyro measured with the dup4 profile). Its noise shows clean in the
/// blocks between one-pulse steps, but a unit better than its profile is measured
/// with a bar on the safe side, not refused: the noise check's lower limit is for a
/// counter that whole pulses cannot hide, as it was with 10-s blocks.
#[test]
fn a_unit_quieter_than_its_profile_is_measured_not_refused() {
    for seed in 1..=3 {
        let m = run(&format!("profile=precision,seed={seed}"), cfg(Scheme::Classic))
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let r = m.quality.noise_ratio.unwrap();
        assert!(r < 0.3, "seed {seed}: noise ratio {r}");
        let noise = m.budget.term(Term::GyroNoise).unwrap();
        let profile_noise = m.budget_a_priori.term(Term::GyroNoise).unwrap();
        assert!(noise < profile_noise && noise > 3.0 * r * profile_noise, "seed {seed}");
    }
}

#[test]
fn a_knock_during_the_reversal_is_refused_by_the_heading_check_and_can_be_measured_again() {
    use gyrocompass::scheme::CheckDwell;
    // "+" 31–261 s, the reversal 261–270 s, "−" 270–500 s, the check dwell 509–569 s.
    // The housing turns by 2° about the vertical alone: no accelerometer sees it.
    let spec = "seed=4,bump_at=265.5,bump_az=2,bump_tilt=0";
    let e = run(spec, cfg(Scheme::Classic)).unwrap_err();
    assert_eq!(rejected_by(&e), ["heading_change"], "{e}");
    assert!(e.is_quality());
    assert!(e.to_string().contains("about the vertical"), "{e}");
    // Without the check dwell the same knock passes as a confident wrong answer,
    // halfway between the two headings: what the check is for.
    let mut off = cfg(Scheme::Classic);
    off.timing.check = CheckDwell::Off;
    let m = run(spec, off).unwrap();
    assert!(err_deg(&m, 39.5).abs() > 3.0 * m.azimuth.p90_deg.unwrap(), "{:?}", m.azimuth);
    // With a retry every dwell is measured again, at the heading the crew will use.
    let mut c = cfg(Scheme::Classic);
    c.retry_on_motion = 1;
    let m = run(spec, c).unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("every dwell measured again")),
        "{:?}",
        m.warnings
    );
    assert!(err_deg(&m, 39.5).abs() < 2.5 * m.azimuth.p90_deg.unwrap(), "{:?}", m.azimuth);
    // The symmetric scheme's second "+" sees it at no extra device time.
    let e = run("seed=4,bump_at=150.5,bump_az=2,bump_tilt=0", cfg(Scheme::Symmetric)).unwrap_err();
    assert_eq!(rejected_by(&e), ["heading_change"], "{e}");
    // A clean run passes it, and the check dwell is not in the azimuth: the same
    // result as without it.
    let with = run("seed=4", cfg(Scheme::Classic)).unwrap();
    let mut off = cfg(Scheme::Classic);
    off.timing.check = CheckDwell::Off;
    let without = run("seed=4", off).unwrap();
    assert_eq!(with.azimuth.deg, without.azimuth.deg);
    assert_eq!(with.phases.last().unwrap().name, "check");
}

/// A unit half as noisy as the host's profile says (a profile written for the
/// batch, the better half of it): the data narrow the bar, and a `--target` run is
/// planned anew from the noise they show instead of running the profile's plan,
/// which at 55.7° and 10′ asks for dwells of 1210 s.
#[test]
fn a_unit_quieter_than_its_profile_gets_the_bar_its_data_show_and_a_target_run_as_short() {
    let mut loud = Profile::named("dup4").unwrap();
    loud.drift_resid_deg_h *= 2.0;
    for seed in 1..=6 {
        let spec = format!("azimuth={},seed={seed}", 23.0 * seed as f64);
        let m = run(&spec, JobSpec { profile: loud.clone(), ..cfg(Scheme::Classic) }).unwrap();
        let noise = m.budget.term(Term::GyroNoise).unwrap();
        let profile_noise = m.budget_a_priori.term(Term::GyroNoise).unwrap();
        // Pooled with the profile's 50 degrees of freedom it was 0.65 of it.
        assert!(
            noise / profile_noise < 0.6,
            "seed {seed}: {:.2} of the profile's",
            noise / profile_noise
        );
        let target = JobSpec {
            profile: loud.clone(),
            timing: Timing::fast(3.0),
            until: target(10.0 / 60.0, 16.0 * 3600.0),
            ..cfg(Scheme::Classic)
        };
        assert_eq!(Job::new(target.clone()).unwrap().dwell_s(), 1210.0, "the loud profile's plan");
        let m = run(&spec, target).unwrap();
        // The right profile's plan takes about 4.8 min; the loud one's, 40 min.
        assert!(m.duration_s < 9.0 * 60.0, "seed {seed}: {:.1} min", m.duration_s / 60.0);
        assert!(m.azimuth.p90_deg.unwrap() <= 10.0 / 60.0 + 1e-9, "seed {seed}: {:?}", m.azimuth);
    }
}

#[test]
fn a_symmetric_target_run_follows_the_noise_its_first_dwell_shows_and_keeps_its_proportions() {
    // A host profile twice as noisy as the unit: the plan is 2 × 1210 s, 4 × the
    // right one. The symmetric scheme ran it as it was (15 min); its first dwell now
    // looks at the noise, as the classic one's does, and the "− +" after it keep
    // "+ ½ − 1 + ½", so the trend still cancels, or, where the look spoke late, are
    // fitted to the target on the layout's whole budget.
    let mut loud = Profile::named("dup4").unwrap();
    loud.drift_resid_deg_h *= 2.0;
    let mut late = 0;
    for seed in 1..=4 {
        let spec = format!("azimuth={},seed={seed}", 31.0 * seed as f64);
        let target = JobSpec {
            profile: loud.clone(),
            timing: Timing::fast(3.0),
            until: target(10.0 / 60.0, 16.0 * 3600.0),
            ..cfg(Scheme::Symmetric)
        };
        let m = run(&spec, target).unwrap();
        assert!(m.duration_s < 9.0 * 60.0, "seed {seed}: {:.1} min", m.duration_s / 60.0);
        let fine: Vec<(String, f64)> = m
            .phases
            .iter()
            .filter(|d| d.name != "preliminary")
            .map(|d| (d.name.clone(), d.duration_s))
            .collect();
        let names: Vec<&str> = fine.iter().map(|(p, _)| p.as_str()).collect();
        assert_eq!(names, ["plus", "minus", "plus2"], "seed {seed}");
        // 1:2:1, or, where the look spoke late and the first ran long, the "− +"
        // fitted to what the target still needs: shorter than 2× and 1×, the second
        // "+" at least a quarter of the first.
        let (a, b, c) = (fine[0].1, fine[1].1, fine[2].1);
        let kept = (b / a - 2.0).abs() < 0.02 && (c / a - 1.0).abs() < 0.02;
        let fitted = b + c < 3.0 * a - 1.0 && (0.25 * a - 0.05..=a + 0.05).contains(&c);
        assert!(kept || fitted, "seed {seed}: {fine:?}");
        late += usize::from(fitted);
        // The bar is the data's: near the target, not the loud profile's half of it.
        let p90 = m.azimuth.p90_deg.unwrap() * 60.0;
        assert!((8.0..12.0).contains(&p90), "seed {seed}: p90 {p90:.2}′");
    }
    // These four units show both: kept to 1:2:1, and fitted after a late look.
    assert!((1..4).contains(&late), "{late} of 4 fitted after a late look");
}
