//! A dwell's samples, reduced as they arrive: what the solver, the self-checks and
//! the motion check need of them, in memory that does not grow with the samples
//! (a day-long dwell holds a few MB, not every 48-byte reading).

use super::*;
use crate::quality::MotionBlocks;

/// Device time between the gyro points a dwell keeps for the solver, µs.
pub(super) const GYRO_POINT_US: u64 = 1_000_000;

/// What the counter's self-checks need of a dwell (`unit_checks::check_counter`).
#[derive(Debug, Clone, Default)]
pub(super) struct CounterSummary {
    /// The first sample whose count sits at the counter's limit.
    pub(super) at_limit: Option<Reading>,
    /// The first step between two samples beyond a whole turn: (step, index).
    pub(super) big_step: Option<(f64, u32)>,
    /// Every count equal to the first.
    pub(super) never_moved: bool,
    /// The largest step between two samples a working counter makes, pulses: a
    /// whole turn of the gyro.
    pub(super) max_step: f64,
}

/// A dwell's samples as they come.
pub(super) struct DwellRecord {
    first: Option<Reading>,
    last: Option<Reading>,
    n: usize,
    /// Gyro points for the solver: the first sample, one at each whole second of the
    /// dwell after it (the last appended when the dwell is taken).
    points: Vec<(f64, f64)>,
    next_point_us: u64,
    /// The counter's one-pulse steps: the first in each second, and the latest.
    edges: crate::solve::EdgeKeeper,
    /// Σ of each accelerometer over the samples after the first.
    sum_a: f64,
    sum_b: f64,
    /// Σ of the squared differences of successive samples, each accelerometer.
    dsq_a: f64,
    dsq_b: f64,
    counter: CounterSummary,
    blocks: MotionBlocks,
    /// The dwell's trace in 1-s blocks, for a display or plot that wants it.
    trace: Option<TraceAcc>,
}

/// `DwellTrace::from_samples` over 1-s blocks, built a sample at a time: each block
/// runs from its first sample to the last within 1 s of it, and the next block starts
/// on that last sample; a gap longer than a block ends the trace.
#[derive(Debug, Clone, Default)]
struct TraceAcc {
    start: Option<Reading>,
    prev: Option<Reading>,
    a: f64,
    b: f64,
    k: usize,
    stopped: bool,
    t_s: Vec<f64>,
    rate_deg_h: Vec<f64>,
    accel_a_g: Vec<f64>,
    accel_b_g: Vec<f64>,
    ta: f64,
    tb: f64,
    tn: usize,
}

/// The trace's block length, s.
const TRACE_BLOCK_S: f64 = 1.0;

impl TraceAcc {
    fn push(&mut self, s: Reading) {
        if self.stopped {
            return;
        }
        let Some(mut start) = self.start else {
            self.start = Some(s);
            self.prev = Some(s);
            return;
        };
        if s.time_s() - start.time_s() > TRACE_BLOCK_S + 1e-9 {
            if self.k == 0 {
                self.stopped = true;
                return;
            }
            self.close();
            start = self.prev.expect("a block has samples");
            self.start = Some(start);
            if s.time_s() - start.time_s() > TRACE_BLOCK_S + 1e-9 {
                self.stopped = true;
                return;
            }
        }
        self.a += s.accel_a_g;
        self.b += s.accel_b_g;
        self.k += 1;
        self.prev = Some(s);
    }

    fn close(&mut self) {
        let (Some(start), Some(end)) = (self.start, self.prev) else { return };
        let dt = end.time_s() - start.time_s();
        self.t_s.push(0.5 * (start.time_s() + end.time_s()));
        self.rate_deg_h.push(crate::units::rad_s_to_deg_h((end.gyro_rad - start.gyro_rad) / dt));
        self.accel_a_g.push(self.a / self.k as f64);
        self.accel_b_g.push(self.b / self.k as f64);
        self.ta += self.a;
        self.tb += self.b;
        self.tn += self.k;
        (self.a, self.b, self.k) = (0.0, 0.0, 0);
    }
}

impl DwellRecord {
    /// An empty record for `info`'s unit; `keep_trace` builds the dwell's trace too.
    pub(super) fn new(info: &DeviceInfo, keep_trace: bool) -> DwellRecord {
        DwellRecord {
            first: None,
            last: None,
            n: 0,
            points: vec![],
            next_point_us: 0,
            edges: Default::default(),
            sum_a: 0.0,
            sum_b: 0.0,
            dsq_a: 0.0,
            dsq_b: 0.0,
            counter: CounterSummary {
                never_moved: true,
                max_step: (std::f64::consts::TAU / info.pulse_rad()).ceil(),
                ..CounterSummary::default()
            },
            blocks: MotionBlocks::new(info),
            trace: keep_trace.then(TraceAcc::default),
        }
    }

    /// Add the next sample (ascending in time).
    pub(super) fn push(&mut self, s: Reading) {
        let limit = i64::MAX - 1;
        if self.counter.at_limit.is_none() && (s.gyro_count >= limit || s.gyro_count <= -limit) {
            self.counter.at_limit = Some(s);
        }
        match (self.first, self.last) {
            (Some(first), Some(prev)) => {
                self.sum_a += s.accel_a_g;
                self.sum_b += s.accel_b_g;
                self.dsq_a += (s.accel_a_g - prev.accel_a_g).powi(2);
                self.dsq_b += (s.accel_b_g - prev.accel_b_g).powi(2);
                let at = |r: &Reading| (r.time_s(), r.gyro_count, r.gyro_rad);
                self.edges.push(at(&prev), at(&s));
                let step = s.gyro_count as f64 - prev.gyro_count as f64;
                if self.counter.big_step.is_none() && step.abs() > self.counter.max_step {
                    self.counter.big_step = Some((step, s.index));
                }
                if s.gyro_count != first.gyro_count {
                    self.counter.never_moved = false;
                }
                if s.time_us >= self.next_point_us {
                    self.point(s, first.time_us);
                }
            }
            _ => {
                self.first = Some(s);
                self.point(s, s.time_us);
            }
        }
        self.last = Some(s);
        self.n += 1;
        self.blocks.push(&s);
        if let Some(t) = &mut self.trace {
            t.push(s);
        }
    }

    fn point(&mut self, s: Reading, t0_us: u64) {
        self.points.push((s.time_s(), s.gyro_rad));
        self.next_point_us =
            t0_us + (s.time_us - t0_us) / GYRO_POINT_US * GYRO_POINT_US + GYRO_POINT_US;
    }

    /// Samples taken.
    pub(super) fn len(&self) -> usize {
        self.n
    }

    /// The first sample.
    pub(super) fn first(&self) -> Option<&Reading> {
        self.first.as_ref()
    }

    /// The latest sample.
    pub(super) fn last(&self) -> Option<&Reading> {
        self.last.as_ref()
    }

    /// The dwell's 1-s motion blocks.
    pub(super) fn blocks(&self) -> &MotionBlocks {
        &self.blocks
    }

    /// What the counter checks need.
    pub(super) fn counter(&self) -> &CounterSummary {
        &self.counter
    }

    /// The dwell's trace in 1-s blocks, if it was asked for.
    pub(super) fn trace(&self, label: &str, position: u8) -> Option<DwellTrace> {
        let mut acc = self.trace.clone()?;
        if !acc.stopped && acc.k > 0 {
            acc.close();
        }
        let mut t = DwellTrace {
            label: label.into(),
            position,
            t_s: acc.t_s,
            rate_deg_h: acc.rate_deg_h,
            accel_a_g: acc.accel_a_g,
            accel_b_g: acc.accel_b_g,
            mean_rate_deg_h: f64::NAN,
            mean_accel_g: (f64::NAN, f64::NAN),
        };
        if let (Some(first), Some(last)) = (self.first, self.last) {
            let span = last.time_s() - first.time_s();
            if span > 0.0 {
                t.mean_rate_deg_h =
                    crate::units::rad_s_to_deg_h((last.gyro_rad - first.gyro_rad) / span);
            }
        }
        if acc.tn > 0 {
            t.mean_accel_g = (acc.ta / acc.tn as f64, acc.tb / acc.tn as f64);
        }
        Some(t)
    }

    /// The dwell for the solver (at least two samples): the gyro points, the
    /// accelerometers' means over the samples after the first, and their noise.
    pub(super) fn dwell(
        &self,
        label: &str,
        position: u8,
        encoder_deg: f64,
        info: &DeviceInfo,
    ) -> Dwell {
        let mut gyro = self.points.clone();
        if let Some(l) = self.last.filter(|_| self.n > 1) {
            if gyro.last().is_some_and(|p| p.0 < l.time_s()) {
                gyro.push((l.time_s(), l.gyro_rad));
            }
        }
        let k = (self.n.saturating_sub(1)).max(1) as f64;
        Dwell {
            label: label.into(),
            position,
            platform_rad: encoder_deg.to_radians(),
            gyro,
            accel_a_g: self.sum_a / k,
            accel_b_g: self.sum_b / k,
            accel_noise_g_rthz: self.accel_noise(info),
            edges: self.edges.edges(),
        }
    }

    /// Accelerometer white noise density seen, g₀/√Hz (the larger axis), from the
    /// differences of successive samples; None under 10 samples.
    fn accel_noise(&self, info: &DeviceInfo) -> Option<f64> {
        if self.n < 10 {
            return None;
        }
        let n = (self.n - 1) as f64;
        let sd = |dsq: f64| (dsq / (2.0 * n)).sqrt();
        let d = sd(self.dsq_a).max(sd(self.dsq_b)) * info.sample_period_s.sqrt();
        d.is_finite().then_some(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solve::EdgeKeeper;
    use rand::{Rng, SeedableRng};

    fn info() -> DeviceInfo {
        DeviceInfo {
            model: "T".into(),
            serial: 1,
            firmware: "1.0.0".into(),
            protocol_version: 1,
            pulse_arcsec: 0.82,
            accel_lsb_g: 1e-7,
            encoder_counts_per_rev: 1 << 21,
            sample_period_s: 0.01,
            ring_capacity: 4096,
            positions: 16,
        }
    }

    /// 100-Hz readings from `t0_us` for `secs`, a quantised noisy gyro at `rate`.
    fn readings(
        rng: &mut rand_chacha::ChaCha8Rng,
        t0_us: u64,
        secs: u64,
        rate: f64,
    ) -> Vec<Reading> {
        let q = crate::units::arcsec_to_rad(0.82);
        let mut theta = rng.gen_range(0.0..1.0);
        (0..=secs * 100)
            .map(|k| {
                theta += rate * 0.01 + 2e-6 * rng.gen_range(-1.0..1.0);
                let count = (theta / q).floor() as i64;
                Reading {
                    index: k as u32,
                    time_us: t0_us + k * 10_000,
                    gyro_count: count,
                    gyro_rad: count as f64 * q,
                    accel_a_g: 0.01 + 1e-5 * rng.gen_range(-1.0..1.0),
                    accel_b_g: -0.005 + 1e-5 * rng.gen_range(-1.0..1.0),
                }
            })
            .collect()
    }

    /// The dwell as it was built from every sample before the record.
    fn dwell_from_all(label: &str, pos: u8, s: &[Reading], info: &DeviceInfo) -> Dwell {
        let mean = |f: &dyn Fn(&Reading) -> f64| {
            s.iter().skip(1).map(f).sum::<f64>() / (s.len() - 1).max(1) as f64
        };
        let sd = |f: fn(&Reading) -> f64| {
            let n = (s.len() - 1) as f64;
            (s.windows(2).map(|w| (f(&w[1]) - f(&w[0])).powi(2)).sum::<f64>() / (2.0 * n)).sqrt()
        };
        Dwell {
            label: label.into(),
            position: pos,
            platform_rad: (pos as f64 * 22.5).to_radians(),
            gyro: s.iter().map(|r| (r.time_s(), r.gyro_rad)).collect(),
            accel_a_g: mean(&|r| r.accel_a_g),
            accel_b_g: mean(&|r| r.accel_b_g),
            accel_noise_g_rthz: Some(
                sd(|r| r.accel_a_g).max(sd(|r| r.accel_b_g)) * info.sample_period_s.sqrt(),
            ),
            edges: {
                let at = |r: &Reading| (r.time_s(), r.gyro_count, r.gyro_rad);
                let mut k = EdgeKeeper::default();
                s.windows(2).for_each(|w| k.push(at(&w[0]), at(&w[1])));
                k.edges()
            },
        }
    }

    #[test]
    fn a_record_gives_the_solution_and_the_checks_every_sample_gives() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let info = info();
        // Dwells that start off the whole second of uptime, with odd lengths.
        let w = 4.1e-5;
        let sets = [
            ("preliminary", 0u8, readings(&mut rng, 3_010_000, 10, w * 0.6)),
            ("preliminary", 4, readings(&mut rng, 17_730_000, 10, -w * 0.8)),
            ("plus", 2, readings(&mut rng, 31_450_000, 117, 1e-6)),
            ("minus", 10, readings(&mut rng, 157_070_000, 113, -1e-6)),
        ];
        let recorded: Vec<Dwell> = sets
            .iter()
            .map(|(l, p, s)| {
                let mut r = DwellRecord::new(&info, false);
                s.iter().for_each(|x| r.push(*x));
                assert_eq!(r.len(), s.len());
                assert!(r.trace(l, *p).is_none());
                r.dwell(l, *p, *p as f64 * 22.5, &info)
            })
            .collect();
        let points: Vec<usize> = recorded.iter().map(|d| d.gyro.len()).collect();
        assert_eq!(points, vec![11, 11, 118, 114]);
        let all: Vec<Dwell> =
            sets.iter().map(|(l, p, s)| dwell_from_all(l, *p, s, &info)).collect();
        for (a, b) in all.iter().zip(&recorded) {
            assert_eq!((a.accel_a_g, a.accel_b_g), (b.accel_a_g, b.accel_b_g));
            assert_eq!(a.accel_noise_g_rthz, b.accel_noise_g_rthz);
            assert_eq!(a.duration_s(), b.duration_s());
        }
        let input = |d: &[Dwell]| SolveInput {
            preliminary: d[..2].to_vec(),
            dwells: d[2..].to_vec(),
            lat: crate::site::Latitude::from_deg(55.7).unwrap(),
            pulse_rad: crate::units::arcsec_to_rad(0.82),
            profile: Profile::named("dup4").unwrap(),
            options: solve::SolveOptions::default(),
        };
        let (x, y) =
            (solve::solve(&input(&all)).unwrap(), solve::solve(&input(&recorded)).unwrap());
        assert_eq!(x.heading_rad, y.heading_rad);
        assert_eq!(x.budget, y.budget);
        assert_eq!(x.noise_ratio, y.noise_ratio);
    }

    #[test]
    fn the_trace_built_as_samples_come_is_the_trace_of_every_sample() {
        let info = info();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let whole = readings(&mut rng, 1_230_000, 40, 2e-5);
        // Samples lost: a short gap inside a block, and a gap longer than a block.
        let mut lossy = whole.clone();
        lossy.drain(500..530);
        let mut broken = whole.clone();
        broken.drain(2000..2200);
        for (name, s) in [
            ("whole", &whole),
            ("lossy", &lossy),
            ("broken", &broken),
            ("short", &whole[..3].to_vec()),
        ] {
            let mut r = DwellRecord::new(&info, true);
            s.iter().for_each(|x| r.push(*x));
            let want = DwellTrace::from_samples("plus", 2, s, 1.0);
            let got = r.trace("plus", 2).unwrap();
            assert_eq!(got, want, "{name}");
            assert!(!want.t_s.is_empty(), "{name}");
        }
    }

    #[test]
    fn the_counter_summary_names_the_first_fault() {
        let info = info();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut s = readings(&mut rng, 0, 5, 1e-5);
        s[200].gyro_count += 10_000_000;
        s[300].gyro_count = i64::MAX;
        let mut r = DwellRecord::new(&info, true);
        s.iter().for_each(|x| r.push(*x));
        let c = r.counter();
        assert_eq!(c.at_limit.map(|x| x.index), Some(300));
        assert_eq!(c.big_step.map(|x| x.1), Some(200));
        assert!(!c.never_moved);
        assert!(r.trace("plus", 2).is_some());
        let mut still = DwellRecord::new(&info, false);
        for x in &s[..100] {
            still.push(Reading { gyro_count: 7, ..*x });
        }
        assert!(still.counter().never_moved);
    }
}
