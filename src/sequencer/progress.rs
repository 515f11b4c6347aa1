//! Progress: the phases a caller is told of, and the callbacks.

/// Phases of the method, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// IDENTIFY and STATUS checks.
    Identify,
    /// Rough dwells at positions 0 and 4.
    Preliminary,
    /// A platform turn.
    Turn,
    /// A fine dwell.
    Dwell,
    /// Computing.
    Solve,
    /// Turning back to position 0.
    Return,
}

/// Progress callbacks; the CLI draws a bar from them, the library draws nothing.
pub trait Progress {
    /// A phase starts. `total_s` is the dwell of a dwell phase, 0 otherwise.
    fn phase(&mut self, _phase: Phase, _label: &str, _position: u8, _total_s: f64) {}
    /// Device time done in the present dwell, and device time left in the whole measurement.
    fn dwell(&mut self, _done_s: f64, _left_total_s: f64) {}
    /// The measurement grew by this much device time, s (a stop rule read on past
    /// its plan).
    fn extended(&mut self, _more_s: f64) {}
    /// A provisional azimuth and its 1σ, degrees (NaN σ: the rough one): after the
    /// preliminary dwells, and while the dwells run if [`Progress::wants_live`].
    fn estimate(&mut self, _azimuth_deg: f64, _sigma_deg: f64) {}
    /// Whether to solve provisionally every few seconds while a dwell runs (costs
    /// a solve each time; off for the benchmark).
    fn wants_live(&self) -> bool {
        false
    }
    /// A dwell was accepted: its 1-s trace (for plots). A dwell measured again
    /// comes again with the same label.
    fn dwell_trace(&mut self, _trace: &DwellTrace) {}
    /// Whether [`Progress::dwell_trace`] is wanted (building a trace costs a little
    /// for every sample; off for the benchmark).
    fn wants_traces(&self) -> bool {
        false
    }
}

/// One accepted dwell in 1-s blocks of device time, for people to look at.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DwellTrace {
    /// Phase label.
    pub label: String,
    /// Position 0–15.
    pub position: u8,
    /// Middle of each block, device time, s.
    pub t_s: Vec<f64>,
    /// Gyro rate in each block, °/h.
    pub rate_deg_h: Vec<f64>,
    /// Accelerometer A, mean of each block, g₀.
    pub accel_a_g: Vec<f64>,
    /// Accelerometer B, mean of each block, g₀.
    pub accel_b_g: Vec<f64>,
    /// The dwell's mean rate, °/h (what the fit takes from it).
    pub mean_rate_deg_h: f64,
    /// The dwell's accelerometer means, g₀.
    pub mean_accel_g: (f64, f64),
}

impl DwellTrace {
    /// The trace of `samples` (ascending in time), in blocks of `block_s`: the
    /// every-sample form of what `record::DwellRecord` builds as samples come, kept
    /// as its test oracle.
    #[cfg(test)]
    pub fn from_samples(
        label: &str,
        position: u8,
        samples: &[crate::device::Reading],
        block_s: f64,
    ) -> DwellTrace {
        let mut t = DwellTrace {
            label: label.into(),
            position,
            t_s: vec![],
            rate_deg_h: vec![],
            accel_a_g: vec![],
            accel_b_g: vec![],
            mean_rate_deg_h: f64::NAN,
            mean_accel_g: (f64::NAN, f64::NAN),
        };
        let (Some(first), Some(last)) = (samples.first(), samples.last()) else { return t };
        let span = last.time_s() - first.time_s();
        if span > 0.0 {
            t.mean_rate_deg_h =
                crate::units::rad_s_to_deg_h((last.gyro_rad - first.gyro_rad) / span);
        }
        let mut i = 0;
        let (mut ta, mut tb, mut tn) = (0.0, 0.0, 0usize);
        while i < samples.len() {
            let start = &samples[i];
            let mut j = i;
            let (mut a, mut b, mut k) = (0.0, 0.0, 0usize);
            while j + 1 < samples.len()
                && samples[j + 1].time_s() - start.time_s() <= block_s + 1e-9
            {
                j += 1;
                a += samples[j].accel_a_g;
                b += samples[j].accel_b_g;
                k += 1;
            }
            if j == i {
                break;
            }
            let end = &samples[j];
            let dt = end.time_s() - start.time_s();
            t.t_s.push(0.5 * (start.time_s() + end.time_s()));
            t.rate_deg_h.push(crate::units::rad_s_to_deg_h((end.gyro_rad - start.gyro_rad) / dt));
            t.accel_a_g.push(a / k as f64);
            t.accel_b_g.push(b / k as f64);
            ta += a;
            tb += b;
            tn += k;
            i = j;
        }
        if tn > 0 {
            t.mean_accel_g = (ta / tn as f64, tb / tn as f64);
        }
        t
    }
}

/// No progress output.
pub struct NoProgress;

impl Progress for NoProgress {}
