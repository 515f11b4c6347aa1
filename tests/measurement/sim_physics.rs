//! The simulated unit's physics against closed forms, seen through the protocol as
//! the host sees it.

use gyrocompass::earth::OMEGA_E_RAD_S;
use gyrocompass::profile::Profile;
use gyrocompass::sim::{Scenario, SimUnit};
use gyrocompass::units::arcsec_to_rad;
use gyrocompass_protocol::*;

struct Host {
    seq: u8,
}

impl Host {
    fn req(&mut self, u: &mut SimUnit, m: &Message) -> Message {
        self.seq = self.seq.wrapping_add(1);
        let mut out = [0u8; MAX_WIRE];
        let n = encode_message(1, self.seq, m, &mut out).unwrap();
        let replies = u.receive(&out[..n]);
        assert_eq!(replies.len(), 1, "one reply per request");
        let mut d = Decoder::new();
        let f = replies[0].iter().filter_map(|&b| d.push(b)).next().unwrap().unwrap();
        assert_eq!(f.header.seq, self.seq);
        Message::from_frame(&f).unwrap()
    }
}

fn unit(spec: &str) -> (SimUnit, Host) {
    let sc = Scenario::parse(spec).unwrap();
    let mut u = SimUnit::new(&sc, 55.7);
    u.advance_to(2_100_000);
    (u, Host { seq: 0 })
}

fn rotate(u: &mut SimUnit, h: &mut Host, p: u8) {
    assert!(matches!(h.req(u, &Message::Rotate { position: p }), Message::RotateAck { .. }));
    u.advance_to(u.now_us() + 10_000_000);
    match h.req(u, &Message::Status) {
        Message::StatusReply { state: DeviceState::Idle, position, .. } => assert_eq!(position, p),
        m => panic!("{m:?}"),
    }
}

/// Run at the present position for `secs`; returns all samples.
fn run(u: &mut SimUnit, h: &mut Host, id: u16, secs: f64) -> Vec<Sample> {
    let Message::StartRunAck { first_index, .. } = h.req(u, &Message::StartRun { run_id: id })
    else {
        panic!()
    };
    let mut out = vec![];
    let mut from = first_index;
    let need = (secs * 100.0) as usize + 1;
    while out.len() < need {
        u.advance_to(u.now_us() + 80_000);
        loop {
            match h.req(u, &Message::ReadSamples { from_index: from, max_count: 8 }) {
                Message::Samples(b) if b.as_slice().is_empty() => break,
                Message::Samples(b) => {
                    from += b.as_slice().len() as u32;
                    out.extend_from_slice(b.as_slice());
                }
                m => panic!("{m:?}"),
            }
        }
    }
    assert!(matches!(h.req(u, &Message::StopRun { run_id: id }), Message::StopRunAck { .. }));
    out.truncate(need);
    out
}

fn mean_rate(s: &[Sample], q_rad: f64) -> f64 {
    let (a, b) = (s[0], s[s.len() - 1]);
    (b.gyro_pulses - a.gyro_pulses) as f64 * q_rad / ((b.time_us - a.time_us) as f64 * 1e-6)
}

#[test]
fn level_sa_at_azimuth_psi_sees_omega_cos_phi_cos_psi() {
    // dup4m: no magnetic term; the constant drift cancels between opposite positions.
    for (az, pos) in [(0.0, 0u8), (30.0, 2), (200.0, 5), (300.0, 12)] {
        let (mut u, mut h) = unit(&format!("azimuth={az},pitch=0,roll=0,profile=dup4m,seed=3"));
        let q = u.pulse_rad();
        rotate(&mut u, &mut h, pos);
        let r1 = mean_rate(&run(&mut u, &mut h, 1, 200.0), q);
        rotate(&mut u, &mut h, (pos + 8) % 16);
        let r2 = mean_rate(&run(&mut u, &mut h, 2, 200.0), q);
        let psi = (az + pos as f64 * 22.5_f64).to_radians();
        let expect = OMEGA_E_RAD_S * 55.7_f64.to_radians().cos() * psi.cos();
        let earth = (r1 - r2) / 2.0;
        let drift = (r1 + r2) / 2.0;
        // σ of the half-difference: N/√(2T) plus quantisation; 0.004 °/h → 1.9e-8 rad/s.
        let tol = 6.0 * gyrocompass::units::deg_h_to_rad_s(0.004 * (230.0f64 / 200.0).sqrt());
        assert!((earth - expect).abs() < tol, "az {az} pos {pos}: {earth:e} vs {expect:e}");
        // Reversal flips the Earth term and not the drift: the drift seen is the
        // unit's constant zero drift (same in both positions), far above the noise.
        assert!(drift.abs() > 0.0 && drift.abs() < gyrocompass::units::deg_h_to_rad_s(3.0));
    }
}

#[test]
fn accelerometers_give_back_the_set_tilts() {
    let (mut u, mut h) = unit("azimuth=10,pitch=4.5,roll=-3.2,profile=precision,seed=5");
    let g = gyrocompass::earth::normal_gravity_g0(55.7f64.to_radians());
    let mut means = vec![];
    for p in [0u8, 4, 8, 12] {
        rotate(&mut u, &mut h, p);
        let s = run(&mut u, &mut h, p as u16 + 1, 20.0);
        let a = s.iter().map(|x| x.accel_a as f64).sum::<f64>() / s.len() as f64 * 1e-7 / g;
        means.push(a);
    }
    // Along the SA at 0° and 180°: ±sin θ + bias; at 90°/270°: ∓cos θ sin γ + bias.
    let sin_pitch = (means[0] - means[2]) / 2.0;
    let up_left = -(means[1] - means[3]) / 2.0;
    let pitch = sin_pitch.asin().to_degrees();
    let roll = (up_left / 4.5f64.to_radians().cos()).asin().to_degrees();
    // precision profile: 1e-5 g residual bias per turn → a few arcsec.
    assert!((pitch - 4.5).abs() < 0.005, "pitch {pitch}");
    assert!((roll + 3.2).abs() < 0.005, "roll {roll}");
}

#[test]
fn pulse_count_equals_integrated_angle_within_one_pulse() {
    let (mut u, mut h) = unit("azimuth=77,profile=dup4,seed=9");
    let q = u.pulse_rad();
    assert!((q - arcsec_to_rad(0.8237)).abs() < 1e-15);
    let Message::StartRunAck { first_index, .. } = h.req(&mut u, &Message::StartRun { run_id: 5 })
    else {
        panic!()
    };
    let mut from = first_index;
    let mut checked = 0;
    for _ in 0..500 {
        u.advance_to(u.now_us() + 80_000);
        let truth = u.true_gyro_angle_rad();
        let Message::Samples(b) =
            h.req(&mut u, &Message::ReadSamples { from_index: from, max_count: 8 })
        else {
            panic!()
        };
        let s = b.as_slice();
        from += s.len() as u32;
        if let Some(last) = s.last() {
            // The last stored sample is at the unit's present time.
            let err = truth - last.gyro_pulses as f64 * q;
            assert!((0.0..q).contains(&err), "remainder {err:e} rad not within one pulse");
            checked += 1;
        }
    }
    assert!(checked > 400);
}

/// Overlapping Allan deviation of a rate series from angle samples at spacing dt.
fn adev(theta: &[f64], dt: f64, m: usize) -> f64 {
    let tau = m as f64 * dt;
    let n = theta.len();
    let mut s = 0.0;
    let mut k = 0;
    for i in 0..n - 2 * m {
        let d = theta[i + 2 * m] - 2.0 * theta[i + m] + theta[i];
        s += d * d;
        k += 1;
    }
    (s / (2.0 * tau * tau * k as f64)).sqrt()
}

#[test]
fn allan_deviation_matches_the_profile_from_1_to_100_s() {
    let (mut u, _) = unit("azimuth=0,profile=dup4,seed=11");
    let prof = Profile::named("dup4").unwrap();
    let n = prof.arw_deg_rth().to_radians() / 60.0; // rad/√s
    let mut theta = Vec::with_capacity(2_000_001);
    let t0 = u.now_us();
    for k in 0..2_000_000u64 {
        u.advance_to(t0 + k * 10_000);
        theta.push(u.true_gyro_angle_rad());
    }
    for tau_s in [1usize, 3, 10, 30, 100] {
        let a = adev(&theta, 0.01, tau_s * 100);
        let expect = n / (tau_s as f64).sqrt();
        assert!((a / expect - 1.0).abs() < 0.10, "τ = {tau_s} s: ADEV {a:e} vs {expect:e} rad/s");
    }
}
