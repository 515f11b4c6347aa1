use super::*;
use crate::attitude::Attitude;
use crate::scheme::{plan, Scheme};
use crate::site::Latitude;
use crate::units::{rad_to_arcmin, wrap_rad_pi};

fn deg(d: f64) -> Latitude {
    Latitude::from_deg(d).unwrap()
}

/// The "+" position the sequencer picks: the SA nearest east.
pub(crate) fn plus_position_for(heading_rad: f64) -> u8 {
    (0..16u8)
        .min_by(|&a, &b| {
            let ea = wrap_rad_pi(heading_rad + (a as f64 * 22.5).to_radians() - FRAC_PI_2).abs();
            let eb = wrap_rad_pi(heading_rad + (b as f64 * 22.5).to_radians() - FRAC_PI_2).abs();
            ea.partial_cmp(&eb).unwrap()
        })
        .unwrap()
}
use std::f64::consts::FRAC_PI_2;

fn input_for(
    att: &Attitude,
    lat_deg: f64,
    scheme: Scheme,
    synth: &SynthOptions,
    options: SolveOptions,
) -> SolveInput {
    let lat = lat_deg.to_radians();
    let plus = plus_position_for(att.heading_rad);
    let (pre, fine) = synthesize(att, lat, &plan(scheme, plus, 230.0), synth);
    SolveInput {
        preliminary: pre,
        dwells: fine,
        lat: Latitude::from_rad(lat).unwrap(),
        pulse_rad: 0.0,
        profile: Profile::named("dup4").unwrap(),
        options,
    }
}

#[test]
fn noise_free_data_recover_the_truth_everywhere() {
    let schemes = [Scheme::Classic, Scheme::Symmetric, Scheme::Multi(16), Scheme::Multi(4)];
    let mut worst: f64 = 0.0;
    let mut cases = 0;
    for (k, heading_deg) in (0..360).step_by(23).enumerate() {
        for lat_deg in [-80.0, -45.0, 0.0, 35.0, 55.7, 70.0, 80.0] {
            let tilt = [(0.0, 0.0), (5.0, -5.0), (-5.0, 3.0), (2.5, 5.0)][k % 4];
            let att = Attitude {
                heading_rad: (heading_deg as f64 + 0.37).to_radians(),
                pitch_rad: f64::to_radians(tilt.0),
                roll_rad: f64::to_radians(tilt.1),
            };
            for scheme in schemes {
                let input = input_for(
                    &att,
                    lat_deg,
                    scheme,
                    &SynthOptions::default(),
                    SolveOptions::default(),
                );
                let sol = solve(&input)
                    .unwrap_or_else(|e| panic!("{heading_deg} {lat_deg} {scheme:?}: {e}"));
                let e = wrap_rad_pi(sol.heading_rad - att.heading_rad).abs();
                let ep = (sol.pitch_rad - att.pitch_rad).abs();
                let er = (sol.roll_rad - att.roll_rad).abs();
                worst = worst.max(e).max(ep).max(er);
                assert!(
                    e < 1e-9 && ep < 1e-9 && er < 1e-9,
                    "heading {heading_deg}° lat {lat_deg}° {scheme:?} tilt {tilt:?}: errors {e:e} {ep:e} {er:e} rad"
                );
                cases += 1;
            }
        }
    }
    assert!(cases > 400);
    eprintln!("worst error over {cases} cases: {worst:e} rad");
}

#[test]
fn trend_biases_classic_as_predicted_and_not_the_others() {
    let att = Attitude { heading_rad: 0.3, pitch_rad: 0.01, roll_rad: -0.02 };
    let lat_deg: f64 = 55.7;
    let a = crate::units::deg_h_to_rad_s(0.1) / 3600.0; // 0.1 °/h per hour
    let synth = SynthOptions { trend_rad_s2: a, drift_rad_s: 1e-7, ..SynthOptions::default() };
    let opt = |trend| SolveOptions { trend, ..SolveOptions::default() };
    let classic =
        solve(&input_for(&att, lat_deg, Scheme::Classic, &synth, opt(TrendMode::Auto))).unwrap();
    let input = input_for(&att, lat_deg, Scheme::Classic, &synth, opt(TrendMode::Auto));
    let (tp, tm) = (&input.dwells[0].gyro, &input.dwells[1].gyro);
    let centre = |g: &Vec<(f64, f64)>| 0.5 * (g[0].0 + g[g.len() - 1].0);
    let dt = centre(tm) - centre(tp);
    let predicted = a * dt / (2.0 * crate::earth::OMEGA_E_RAD_S * lat_deg.to_radians().cos());
    let err = wrap_rad_pi(classic.heading_rad - att.heading_rad);
    // The SA is up to 11.25° from east-west and tilted: the first-order prediction
    // holds to a few per cent.
    assert!(
        (err.abs() / predicted - 1.0).abs() < 0.05,
        "classic bias {:.3}′ vs predicted {:.3}′",
        rad_to_arcmin(err),
        rad_to_arcmin(predicted)
    );
    for (scheme, mode) in [
        (Scheme::Classic, TrendMode::Samples),
        (Scheme::Symmetric, TrendMode::Auto),
        (Scheme::Multi(16), TrendMode::Auto),
    ] {
        let s = solve(&input_for(&att, lat_deg, scheme, &synth, opt(mode))).unwrap();
        let e = wrap_rad_pi(s.heading_rad - att.heading_rad).abs();
        assert!(e < 1e-9, "{scheme:?} {mode:?}: {e:e} rad");
        let t = s.trend_rad_s2.expect("trend estimated");
        assert!((t - a).abs() < 1e-6 * a, "{scheme:?}: trend {t:e} vs {a:e}");
    }
}

#[test]
fn paper_worked_example() {
    let dup4 = Profile::named("dup4").unwrap();
    let b = paper_budget(&dup4, deg(70.0)).unwrap();
    let arcmin = |x: f64| x * 60.0;
    assert!((arcmin(b.sigma_deg) - 8.9).abs() <= 0.1, "total {}′", arcmin(b.sigma_deg));
    assert!((arcmin(b.term(crate::solve::Term::Drift).unwrap()) - 8.8).abs() <= 0.05);
    assert!((arcmin(b.term(crate::solve::Term::Accelerometer).unwrap()) - 0.94).abs() <= 0.01);
    assert!((b.term(crate::solve::Term::Platform).unwrap() * 3600.0 - 30.0).abs() < 1e-9);
    let m = paper_budget(&Profile::named("dup4m").unwrap(), deg(70.0)).unwrap();
    assert!((arcmin(m.sigma_deg) - 2.9).abs() <= 0.1, "dup4m {}′", arcmin(m.sigma_deg));
    let p = paper_budget(&Profile::named("precision").unwrap(), deg(70.0)).unwrap();
    // Brief §4: with 10″ platform error the outlook RSSes to about 42″.
    assert!((p.sigma_deg * 3600.0 - 42.0).abs() < 1.5, "precision {}″", p.sigma_deg * 3600.0);
    assert!((p.p90_deg / p.sigma_deg - 1.644_853_6).abs() < 1e-6);
}

#[test]
fn the_preliminary_dwells_count_in_the_fine_fit() {
    // A priori geometry: "+" at position 4 (SA east), preliminary dwells at 0 (SA
    // north, no information on the east component) and 4 (the "+" SA itself): with
    // them in the fit the white-noise limit is that of 2 × 230 s + 10 s.
    let prof = Profile::named("dup4").unwrap();
    let lat: f64 = 55.7;
    let n = prof.arw_deg_rth().to_radians() / 60.0;
    let limit = |t: f64| n / (crate::earth::OMEGA_E_RAD_S * lat.to_radians().cos() * t.sqrt());
    for (in_fit, t) in [(false, 460.0), (true, 470.0)] {
        let o = SolveOptions {
            preliminary_in_fit: in_fit,
            trend: TrendMode::Off,
            ..Default::default()
        };
        for scheme in [Scheme::Classic, Scheme::Symmetric] {
            let b = a_priori_budget(&prof, deg(lat), scheme, 230.0, 0.0, &o).unwrap();
            let g = b.term(crate::solve::Term::GyroNoise).unwrap().to_radians();
            assert!(
                (g / limit(t) - 1.0).abs() < 2e-3,
                "{scheme:?} {in_fit}: {g:e} vs {:e}",
                limit(t)
            );
        }
    }
    // Noise-free data with a zero drift: exact either way.
    let att = Attitude { heading_rad: 0.7, pitch_rad: 0.01, roll_rad: -0.02 };
    let synth = SynthOptions { drift_rad_s: 3e-6, ..SynthOptions::default() };
    for in_fit in [false, true] {
        let o = SolveOptions { preliminary_in_fit: in_fit, ..Default::default() };
        let s = solve(&input_for(&att, lat, Scheme::Classic, &synth, o)).unwrap();
        assert!(wrap_rad_pi(s.heading_rad - att.heading_rad).abs() < 1e-9, "{in_fit}");
    }
}

#[test]
fn a_priori_noise_term_is_the_statistical_limit() {
    let prof = Profile::named("dup4").unwrap();
    let lat: f64 = 55.7;
    let n = prof.arw_deg_rth().to_radians() / 60.0;
    let limit = n / (crate::earth::OMEGA_E_RAD_S * lat.to_radians().cos() * (460f64).sqrt());
    for (scheme, factor) in
        [(Scheme::Classic, 1.0), (Scheme::Symmetric, 1.0), (Scheme::Multi(16), 2f64.sqrt())]
    {
        let b =
            a_priori_budget(&prof, deg(lat), scheme, 230.0, 0.0, &SolveOptions::default()).unwrap();
        let g = b.term(crate::solve::Term::GyroNoise).unwrap().to_radians();
        assert!(
            (g / (limit * factor) - 1.0).abs() < 0.02,
            "{scheme:?}: {g:e} vs {:e}",
            limit * factor
        );
        // The trend cancels in the symmetric and palindromic schemes only.
        let t = b.term(crate::solve::Term::DriftTrend).unwrap();
        if scheme == Scheme::Classic {
            assert!(t > 0.01, "classic trend term {t}");
        } else {
            assert!(t < 1e-9, "{scheme:?} trend term {t}");
        }
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let att = Attitude { heading_rad: 1.0, pitch_rad: 0.0, roll_rad: 0.0 };
    let good =
        input_for(&att, 55.7, Scheme::Classic, &SynthOptions::default(), SolveOptions::default());
    // A latitude beyond ±80° cannot reach the solver: it cannot be made.
    assert!(Latitude::from_rad(95f64.to_radians()).is_err());
    assert!(Latitude::from_rad(f64::NAN).is_err());
    let mut i = good.clone();
    i.dwells.truncate(1);
    assert!(matches!(solve(&i), Err(SolveError::TooFew(1))));
    let mut i = good.clone();
    i.dwells[0].accel_a_g = f64::INFINITY;
    assert!(matches!(solve(&i), Err(SolveError::NonFinite(_))));
    let mut i = good.clone();
    i.preliminary.clear();
    let r = solve(&i);
    assert!(matches!(r, Err(SolveError::OppositeOnly)), "{r:?}");
    let mut i = good.clone();
    i.dwells[1].platform_rad = i.dwells[0].platform_rad;
    assert!(matches!(
        solve(&i),
        Err(SolveError::FineUndetermined | SolveError::Undetermined { .. })
    ));
    let mut i = good;
    for d in i.dwells.iter_mut().chain(i.preliminary.iter_mut()) {
        // A forward tilt of 64°: the housing is not standing, or the accelerometers fail.
        d.accel_a_g = 0.9 * d.platform_rad.cos();
        d.accel_b_g = -0.9 * d.platform_rad.sin();
    }
    assert!(matches!(solve(&i), Err(SolveError::Tilt { tilt_deg }) if tilt_deg > 30.0));
}

#[test]
fn paper_method_is_first_order_in_tilt() {
    let lat = 55.7;
    let level = Attitude { heading_rad: 0.4, pitch_rad: 0.0, roll_rad: 0.0 };
    let paper = SolveOptions { method: Method::Paper, ..SolveOptions::default() };
    let s =
        solve(&input_for(&level, lat, Scheme::Classic, &SynthOptions::default(), paper.clone()))
            .unwrap();
    assert!(wrap_rad_pi(s.heading_rad - level.heading_rad).abs() < 1e-9);
    let tilted = Attitude { pitch_rad: 0.05, roll_rad: 0.05, ..level };
    let s =
        solve(&input_for(&tilted, lat, Scheme::Classic, &SynthOptions::default(), paper)).unwrap();
    let e = wrap_rad_pi(s.heading_rad - tilted.heading_rad).abs();
    assert!(e > 1e-5, "the small-angle formula should show its tilt error, got {e:e}");
}

/// Noise-free dwells read as whole pulses at 100 Hz, the counter's phase at the
/// start `phase` (in pulses); the dwells keep a point a second, as the sequencer's
/// record does, and their first and last one-pulse steps if `edges`.
fn quantised(att: &Attitude, lat_deg: f64, dwell_s: f64, phase: f64, edges: bool) -> SolveInput {
    let q = crate::units::arcsec_to_rad(0.8237);
    let synth = SynthOptions { sample_hz: 100.0, preliminary_s: 3.0, ..SynthOptions::default() };
    let plus = plus_position_for(att.heading_rad);
    let lat = lat_deg.to_radians();
    let (pre, fine) = synthesize(att, lat, &plan(Scheme::Classic, plus, dwell_s), &synth);
    let read = |d: Dwell| {
        let pts: Vec<(f64, i64, f64)> = d
            .gyro
            .iter()
            .map(|&(t, a)| {
                let c = (a / q + phase).floor() as i64;
                (t, c, c as f64 * q)
            })
            .collect();
        let mut k = EdgeKeeper::default();
        pts.windows(2).for_each(|w| k.push(w[0], w[1]));
        let mut gyro: Vec<(f64, f64)> = pts.iter().step_by(100).map(|p| (p.0, p.2)).collect();
        let end = pts[pts.len() - 1];
        if gyro.last().is_some_and(|g| g.0 < end.0) {
            gyro.push((end.0, end.2));
        }
        Dwell { gyro, edges: if edges { k.edges() } else { vec![] }, ..d }
    };
    SolveInput {
        preliminary: pre.into_iter().map(read).collect(),
        dwells: fine.into_iter().map(read).collect(),
        lat: Latitude::from_rad(lat).unwrap(),
        pulse_rad: q,
        profile: Profile::named("dup4").unwrap(),
        options: SolveOptions::default(),
    }
}

#[test]
fn the_counters_one_pulse_steps_read_the_angle_to_a_fraction_of_a_pulse() {
    // 30-s dwells at 35°, noise-free: the whole pulses are the only error. Read at
    // its first and last steps the counter gives the azimuth over twice as close
    // (rms over 24 headings and phases; 3.3′ against 1.3′), and the budget's
    // quantisation term says so.
    let (mut ss_whole, mut ss_edges) = (0.0, 0.0);
    let (mut q_whole, mut q_edges) = (0.0, 0.0);
    for k in 0..24 {
        let att = Attitude {
            heading_rad: (17.0 + 14.3 * k as f64).to_radians(),
            pitch_rad: 0.01,
            roll_rad: -0.005,
        };
        let phase = (k as f64 * 0.618_034).fract();
        for (edges, ss, qt) in
            [(false, &mut ss_whole, &mut q_whole), (true, &mut ss_edges, &mut q_edges)]
        {
            let input = quantised(&att, 35.0, 30.0, phase, edges);
            assert!(input.dwells.iter().all(|d| d.edges.is_empty() != edges));
            let sol = solve(&input).unwrap();
            let err = rad_to_arcmin(wrap_rad_pi(sol.heading_rad - att.heading_rad)).abs();
            *ss += err * err;
            *qt += sol.budget.term(Term::PulseQuantisation).unwrap() / 24.0;
        }
    }
    let (rms_whole, rms_edges) = ((ss_whole / 24.0).sqrt(), (ss_edges / 24.0).sqrt());
    assert!(rms_whole > 1.0, "whole pulses: rms {rms_whole}′");
    assert!(rms_edges < 0.5 * rms_whole, "edges rms {rms_edges}′ vs whole {rms_whole}′");
    assert!(q_edges < 0.4 * q_whole, "quantisation term {q_edges}° vs {q_whole}°");
}
