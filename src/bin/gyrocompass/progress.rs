//! The progress bar on stderr, only when it is a terminal.

use gyrocompass::sequencer::{DwellTrace, Phase, Progress};

/// A progress bar on stderr when it is a terminal; silent otherwise.
pub struct ProgressBar {
    bar: Option<indicatif::ProgressBar>,
    label: String,
    estimate: String,
    /// Every accepted dwell's trace, for `--plot` and `report` (a dwell measured
    /// again at its position replaces its first try).
    pub traces: Vec<DwellTrace>,
}

impl ProgressBar {
    /// A bar if `enabled`.
    pub fn new(enabled: bool) -> ProgressBar {
        let bar = enabled.then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{prefix:>12} [{bar:30}] {msg}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            b
        });
        ProgressBar { bar, label: String::new(), estimate: String::new(), traces: vec![] }
    }

    /// Clear the bar.
    pub fn finish(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Progress for ProgressBar {
    fn dwell_trace(&mut self, trace: &DwellTrace) {
        match self
            .traces
            .iter_mut()
            .find(|t| t.label == trace.label && t.position == trace.position)
        {
            Some(t) => *t = trace.clone(),
            None => self.traces.push(trace.clone()),
        }
    }
    fn phase(&mut self, phase: Phase, label: &str, position: u8, total_s: f64) {
        self.label = label.to_string();
        if let Some(b) = &self.bar {
            b.set_prefix(label.to_string());
            b.set_length((total_s * 10.0).max(1.0) as u64);
            b.set_position(0);
            let what = match phase {
                Phase::Turn => format!("turning to position {position}"),
                Phase::Return => "returning to position 0".into(),
                Phase::Identify => "identifying the unit".into(),
                Phase::Solve => "solving".into(),
                _ => format!("position {position}"),
            };
            b.set_message(format!("{what} {}", self.estimate));
        }
    }
    fn dwell(&mut self, done_s: f64, left_total_s: f64) {
        if let Some(b) = &self.bar {
            b.set_position((done_s * 10.0) as u64);
            b.set_message(format!(
                "{:.0} s of device time left {}",
                left_total_s.max(0.0),
                self.estimate
            ));
        }
    }
    fn estimate(&mut self, azimuth_deg: f64, sigma_deg: f64) {
        self.estimate = if sigma_deg.is_finite() {
            format!("· azimuth {azimuth_deg:.3}° ± {:.1}′", sigma_deg * 60.0)
        } else {
            format!("· rough azimuth {azimuth_deg:.1}°")
        };
    }
}
