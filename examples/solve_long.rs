//! The solver on one long measurement: `cargo run --release --example solve_long --
//! HOURS [SAMPLE_HZ]` synthesises a classic "+ −" measurement with dwells of HOURS
//! each (gyro points at SAMPLE_HZ, default 100 Hz as the unit gives them), solves it
//! with the a posteriori budget, and prints the solver's wall time. Run it under
//! `/usr/bin/time -v` for the peak memory. `docs/performance.md` has the figures.

use std::time::Instant;

use gyrocompass::attitude::Attitude;
use gyrocompass::profile::Profile;
use gyrocompass::scheme::{plan, Scheme};
use gyrocompass::solve::{solve, synthesize, SolveInput, SolveOptions, SynthOptions};

fn main() {
    let mut args = std::env::args().skip(1);
    let hours: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(24.0);
    let hz: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(100.0);
    let truth = Attitude { heading_rad: 0.6, pitch_rad: 0.01, roll_rad: -0.005 };
    let lat = 55.7f64.to_radians();
    let opts = SynthOptions { sample_hz: hz, ..SynthOptions::default() };
    let (pre, fine) = synthesize(&truth, lat, &plan(Scheme::Classic, 4, hours * 3600.0), &opts);
    let points: usize = fine.iter().map(|d| d.gyro.len()).sum();
    let input = SolveInput {
        preliminary: pre,
        dwells: fine,
        lat: gyrocompass::site::Latitude::from_rad(lat).expect("55.7° is a latitude"),
        pulse_rad: 4e-6,
        profile: Profile::named("dup4").expect("a built-in profile"),
        options: SolveOptions::default(),
    };
    let t = Instant::now();
    let s = solve(&input).expect("a noise-free measurement solves");
    let secs = t.elapsed().as_secs_f64();
    println!(
        "dwells of {hours} h at {hz} Hz ({points} gyro points): solved in {secs:.3} s; azimuth {:.6}° (truth {:.6}°), p90 {:.4}°",
        s.heading_rad.to_degrees(),
        truth.heading_rad.to_degrees(),
        s.budget.p90_deg
    );
}
