use gyrocompass::profile::Profile;
use gyrocompass::scheme::Scheme;
use gyrocompass::sequencer::*;
use gyrocompass::sim::Scenario;
use gyrocompass::solve::SolveOptions;
use gyrocompass::transport::sim::SimTransport;

#[test]
fn quick() {
    for scheme in [Scheme::Classic, Scheme::Symmetric, Scheme::Multi(16)] {
        let sc = Scenario::parse("azimuth=123.4,pitch=1.5,roll=-0.7,seed=7").unwrap();
        let t = SimTransport::new(&sc, 55.7);
        let cfg = MeasureConfig {
            lat_deg: 55.7,
            scheme,
            preliminary_s: 10.0,
            dwell_s: 230.0,
            profile: Profile::named("dup4").unwrap(),
            solve: SolveOptions::default(),
            retry_on_motion: 0,
            return_home: true,
        };
        let t0 = std::time::Instant::now();
        let m = measure_on(Box::new(t), 1, "sim", cfg, &mut NoProgress).unwrap();
        eprintln!("{scheme:?} {:.4} ± {:.4} (p90 {:.4}) pitch {:.4} roll {:.4} wall {:?} warn {:?}", m.azimuth.deg, m.azimuth.sigma_deg, m.azimuth.p90_deg.unwrap(), m.pitch.deg, m.roll.deg, t0.elapsed(), m.warnings);
        eprintln!("{}", serde_json::to_string(&m.budget).unwrap());
    }
}
