//! The progress display on stderr, only when it is a terminal: one overall bar with
//! elapsed and remaining time, the phase in plain words, and the azimuth as it
//! converges; at most 80 columns. Log lines print above it (`suspend`).

use std::sync::Mutex;

use gyrocompass::sequencer::{DwellTrace, Phase, Progress};

/// The bar on screen, if any: the log writer prints above it.
static ACTIVE: Mutex<Option<indicatif::ProgressBar>> = Mutex::new(None);

/// Write `buf` to stderr above the bar on screen, if there is one.
pub fn write_above(buf: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let bar = ACTIVE.lock().ok().and_then(|b| b.clone());
    match bar {
        Some(b) => b.suspend(|| std::io::stderr().write_all(buf)),
        None => std::io::stderr().write_all(buf),
    }
}

/// Width the whole line keeps within, columns.
pub const COLUMNS: usize = 80;
/// Columns the template takes before the message: "⠋ 00:12:34 [" + 8 + "] 100% ~12m   ".
const FIXED_COLUMNS: usize = 2 + 9 + 1 + 8 + 2 + 5 + 7;

fn fit(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n.saturating_sub(1)).collect();
        t.push('…');
        t
    }
}

/// The display of a measurement (or of a survey's measurements).
pub struct ProgressBar {
    bar: Option<indicatif::ProgressBar>,
    /// Device time of every dwell of the measurement, s (the bar's length).
    total_s: f64,
    phase: String,
    estimate: String,
    /// Fine dwells begun, of `fine_total`.
    fine_done: usize,
    fine_total: usize,
    /// Every accepted dwell's trace, for `--plot` and `report` (a dwell measured
    /// again at its position replaces its first try).
    pub traces: Vec<DwellTrace>,
}

impl ProgressBar {
    /// A display if `enabled`, for a measurement whose dwells take `total_s` of
    /// device time in all, `fine` of them after the preliminary ones.
    pub fn for_measurement(enabled: bool, total_s: f64, fine: usize) -> ProgressBar {
        let bar = enabled.then(|| {
            let b = indicatif::ProgressBar::new(((total_s * 10.0) as u64).max(1));
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} {elapsed_precise} [{bar:8}] {percent:>3}% ~{eta:<5} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            if let Ok(mut a) = ACTIVE.lock() {
                *a = Some(b.clone());
            }
            b
        });
        ProgressBar {
            bar,
            total_s,
            phase: String::new(),
            estimate: String::new(),
            fine_done: 0,
            fine_total: fine,
            traces: vec![],
        }
    }

    fn show(&self) {
        if let Some(b) = &self.bar {
            let msg = if self.estimate.is_empty() {
                self.phase.clone()
            } else {
                format!("{} · {}", self.phase, self.estimate)
            };
            b.set_message(fit(&msg, COLUMNS - FIXED_COLUMNS));
        }
    }

    /// Clear the bar.
    pub fn finish(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        if let Ok(mut a) = ACTIVE.lock() {
            *a = None;
        }
    }
}

impl Drop for ProgressBar {
    fn drop(&mut self) {
        self.finish();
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

    fn wants_traces(&self) -> bool {
        true
    }

    fn wants_live(&self) -> bool {
        self.bar.is_some()
    }

    fn phase(&mut self, phase: Phase, label: &str, position: u8, _total_s: f64) {
        self.phase = match phase {
            Phase::Identify => "identifying the unit".into(),
            Phase::Preliminary => format!("rough dwell at position {position}"),
            Phase::Turn => format!("turning to position {position}"),
            Phase::Dwell => {
                self.fine_done += 1;
                let of = if self.fine_total > 0 {
                    format!(", {} of {}", self.fine_done.min(self.fine_total), self.fine_total)
                } else {
                    String::new()
                };
                // The "+" position is the one whose SA points nearest east.
                let dir = if label.starts_with("plus") {
                    "east".to_string()
                } else if label.starts_with("minus") {
                    "west".to_string()
                } else {
                    format!("at position {position}")
                };
                format!("accumulating {dir}{of}")
            }
            Phase::Solve => "solving".into(),
            Phase::Return => "returning to position 0".into(),
        };
        if phase == Phase::Preliminary && label == "preliminary" && self.fine_done > 0 {
            // Every dwell measured again (a tilt change): count afresh.
            self.fine_done = 0;
        }
        self.show();
    }

    fn dwell(&mut self, _done_s: f64, left_total_s: f64) {
        if let Some(b) = &self.bar {
            if self.total_s > 0.0 {
                b.set_position((((self.total_s - left_total_s) * 10.0).max(0.0)) as u64);
            }
        }
    }

    fn extended(&mut self, more_s: f64) {
        self.total_s += more_s;
        if let Some(b) = &self.bar {
            b.set_length(((self.total_s * 10.0) as u64).max(1));
        }
    }

    fn estimate(&mut self, azimuth_deg: f64, sigma_deg: f64) {
        self.estimate = if sigma_deg.is_finite() {
            format!(
                "{azimuth_deg:.3}° ±{:.1}′ p90",
                sigma_deg * 60.0 * gyrocompass::solve::P90_FACTOR
            )
        } else {
            format!("rough {azimuth_deg:.1}°")
        };
        self.show();
    }
}

/// A spinner on stderr while `f` runs (a turn), only on a terminal.
pub fn spinning<T>(enabled: bool, msg: &str, f: impl FnOnce() -> T) -> T {
    let s = enabled.then(|| {
        let s = indicatif::ProgressBar::new_spinner();
        s.set_message(fit(msg, COLUMNS - 4));
        s.enable_steady_tick(std::time::Duration::from_millis(120));
        s
    });
    let r = f();
    if let Some(s) = s {
        s.finish_and_clear();
    }
    r
}
