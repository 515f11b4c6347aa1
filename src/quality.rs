//! Quality checks on the sample stream: motion of the housing during a dwell.
//!
//! A bump shows as a step between consecutive 1-s block means of an accelerometer
//! (a tilt change) or as an outlying 1-s gyro increment (the rotation itself, seen
//! along the SA). Thresholds come from the dwell's own noise (a robust scatter of
//! the block-to-block differences) with a floor, so a quiet unit and a noisy one are
//! judged each by its own standard.

use crate::device::{DeviceInfo, Reading};

/// Motion found in a dwell.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Device time of the disturbed block, s since boot.
    pub time_s: f64,
    /// What was seen.
    pub what: String,
}

/// Threshold of a step, in robust σ of the block-to-block differences.
pub const MOTION_SIGMAS: f64 = 8.0;
/// Smallest accelerometer step reported, g₀ (≈ 1′ of tilt; a real bump tilts by far more, and the gyro sees smaller ones).
pub const ACCEL_FLOOR_G: f64 = 3e-4;
/// Smallest gyro step reported, pulses.
pub const GYRO_FLOOR_PULSES: f64 = 4.0;

/// The median, by selection (linear time; the check runs every second).
fn median(v: &mut [f64]) -> f64 {
    let n = v.len();
    let (lower, mid, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let mid = *mid;
    if n % 2 == 1 {
        mid
    } else {
        // The largest of the lower half is the other middle value.
        let below = lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (below + mid)
    }
}

/// The value of `d` farthest from its median, if beyond the threshold: (index,
/// deviation, threshold). The scatter is the RMS deviation of all other values (so
/// one step does not hide itself), and at least the floor.
fn outlier(d: &[f64], floor: f64) -> Option<(usize, f64, f64)> {
    if d.len() < 3 {
        return None;
    }
    let mut dd = d.to_vec();
    let m = median(&mut dd);
    let (imax, _) =
        d.iter().enumerate().max_by(|a, b| (a.1 - m).abs().total_cmp(&(b.1 - m).abs()))?;
    let rest: f64 =
        d.iter().enumerate().filter(|(i, _)| *i != imax).map(|(_, x)| (x - m).powi(2)).sum();
    let sigma = (rest / (d.len() - 1) as f64).sqrt();
    let thr = (MOTION_SIGMAS * sigma).max(floor);
    let dev = d[imax] - m;
    (dev.abs() > thr).then_some((imax, dev, thr))
}

/// One 1-s block: its number, count, sums of the accelerometers, the gyro at its
/// last sample, and its first sample's time.
#[derive(Debug, Clone, Copy)]
struct Block {
    k: u64,
    n: usize,
    a: f64,
    b: f64,
    gyro_end: f64,
    t_first_us: u64,
}

/// A dwell's 1-s blocks, built as its samples come: the check while a dwell runs
/// adds each sample once instead of going over the whole dwell every second.
#[derive(Debug, Clone)]
pub struct MotionBlocks {
    per_block: usize,
    t0: Option<u64>,
    blocks: Vec<Block>,
    /// Of the closed blocks (all but the last, which may still grow): how many are
    /// complete, and the range of each series' steps between neighbouring complete
    /// ones. The quiet screen of a window that starts with the dwell then looks at
    /// the newest block alone.
    closed_complete: usize,
    closed_range: [(f64, f64); 3],
}

/// The range of a series with no value yet.
const NO_RANGE: (f64, f64) = (f64::INFINITY, f64::NEG_INFINITY);

impl MotionBlocks {
    /// Empty, for a unit with `info`'s sample period.
    pub fn new(info: &DeviceInfo) -> MotionBlocks {
        MotionBlocks {
            per_block: ((1.0 / info.sample_period_s).round() as usize).max(1),
            t0: None,
            blocks: vec![],
            closed_complete: 0,
            closed_range: [NO_RANGE; 3],
        }
    }

    /// Add one sample (in time order).
    pub fn push(&mut self, s: &Reading) {
        let t0 = *self.t0.get_or_insert(s.time_us);
        let k = (s.time_us - t0) / 1_000_000;
        match self.blocks.last_mut() {
            Some(bl) if bl.k == k => {
                bl.n += 1;
                bl.a += s.accel_a_g;
                bl.b += s.accel_b_g;
                bl.gyro_end = s.gyro_rad;
            }
            _ => {
                self.close_last();
                self.blocks.push(Block {
                    k,
                    n: 1,
                    a: s.accel_a_g,
                    b: s.accel_b_g,
                    gyro_end: s.gyro_rad,
                    t_first_us: s.time_us,
                })
            }
        }
    }

    /// The last block is closed: no sample will join it.
    fn close_last(&mut self) {
        (self.closed_complete, self.closed_range) = self.screen_whole();
    }

    /// [`screen`] of the whole dwell: what the closed blocks hold, and the newest block.
    fn screen_whole(&self) -> (usize, [(f64, f64); 3]) {
        let per = self.per_block;
        let mut complete = self.closed_complete;
        let mut range = self.closed_range;
        if let Some(last) = self.blocks.last().filter(|b| b.n == per) {
            complete += 1;
            if let [.., prev, _] = self.blocks.as_slice() {
                if let Some(d) = step(prev, last, per) {
                    widen(&mut range, d);
                }
            }
        }
        (complete, range)
    }

    /// Motion in the complete blocks that start at or after `from_us` (0: the whole
    /// dwell). Only complete blocks count, and only steps between neighbouring
    /// complete blocks (samples lost to a slow host leave gaps).
    pub fn judge(&self, info: &DeviceInfo, from_us: u64) -> Option<Motion> {
        let k = self.blocks.partition_point(|b| b.t_first_us < from_us);
        let window = &self.blocks[k..];
        let per = self.per_block;
        let gyro_floor = GYRO_FLOOR_PULSES * info.pulse_rad();
        let (complete, range) = if k == 0 { self.screen_whole() } else { screen(window, per) };
        if complete < 4 || within_floors(&range, gyro_floor) {
            return None;
        }
        let blocks: Vec<Block> = window.iter().filter(|bl| bl.n == per).copied().collect();
        judge_in_full(&blocks, gyro_floor)
    }
}

/// The judgement itself: a step looked for in each series by [`outlier`].
fn judge_in_full(blocks: &[Block], gyro_floor: f64) -> Option<Motion> {
    // Runs of neighbouring blocks; a step is looked for within each run.
    let cap = blocks.len();
    let (mut a, mut b, mut g, mut at) = (
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
    );
    for w in blocks.windows(2) {
        if w[1].k != w[0].k + 1 {
            continue;
        }
        let (n0, n1) = (w[0].n as f64, w[1].n as f64);
        a.push(w[1].a / n1 - w[0].a / n0);
        b.push(w[1].b / n1 - w[0].b / n0);
        g.push(w[1].gyro_end - w[0].gyro_end);
        at.push(w[1].t_first_us as f64 * 1e-6);
    }
    if at.is_empty() {
        return None;
    }
    let t = |i: usize| at[i.min(at.len() - 1)];
    if let Some((i, s, thr)) = outlier(&a, ACCEL_FLOOR_G) {
        return Some(Motion {
            time_s: t(i),
            what: format!("accelerometer A stepped {s:+.2e} g (threshold {thr:.1e} g)"),
        });
    }
    if let Some((i, s, thr)) = outlier(&b, ACCEL_FLOOR_G) {
        return Some(Motion {
            time_s: t(i),
            what: format!("accelerometer B stepped {s:+.2e} g (threshold {thr:.1e} g)"),
        });
    }
    // Increments, not their differences: an outlier increment is a rotation.
    if let Some((i, x, thr)) = outlier(&g, gyro_floor) {
        return Some(Motion {
            time_s: t(i),
            what: format!(
                "the gyro turned {:+.1}″ in one second beyond its rate (threshold {:.1}″)",
                x.to_degrees() * 3600.0,
                thr.to_degrees() * 3600.0
            ),
        });
    }
    None
}

/// How many of `blocks` are complete (`per` samples), and the range of each series'
/// steps between neighbouring complete ones: the quiet screen's figures.
///
/// The screen ([`within_floors`]) is true if no step can pass its floor: every value's
/// distance from the median is at most the spread (max − min) of the values, so a
/// spread within the floor rules out an outlier whatever the scatter. The same
/// verdict as [`outlier`] on each of the three series, at a pass over the blocks
/// with no copy and no median (and, for a window that starts with the dwell, the
/// newest block alone: [`MotionBlocks`] keeps the closed blocks' figures): a quiet
/// dwell, the usual case, is judged every second at little cost.
///
/// `blocks` may hold incomplete blocks (fewer than `per` samples): like the full
/// judgement, the screen takes steps only between neighbouring complete blocks.
fn screen(blocks: &[Block], per: usize) -> (usize, [(f64, f64); 3]) {
    let mut range = [NO_RANGE; 3];
    for w in blocks.windows(2) {
        if let Some(d) = step(&w[0], &w[1], per) {
            widen(&mut range, d);
        }
    }
    (blocks.iter().filter(|bl| bl.n == per).count(), range)
}

/// The steps of A, B and the gyro increment from block `b0` to `b1`, if both are
/// complete and neighbours.
fn step(b0: &Block, b1: &Block, per: usize) -> Option<[f64; 3]> {
    if b0.n != per || b1.n != per || b1.k != b0.k + 1 {
        return None;
    }
    let (n0, n1) = (b0.n as f64, b1.n as f64);
    Some([b1.a / n1 - b0.a / n0, b1.b / n1 - b0.b / n0, b1.gyro_end - b0.gyro_end])
}

fn widen(range: &mut [(f64, f64); 3], d: [f64; 3]) {
    for (r, x) in range.iter_mut().zip(d) {
        *r = (r.0.min(x), r.1.max(x));
    }
}

/// True if each series' range is within its floor (see [`screen`]).
fn within_floors(range: &[(f64, f64); 3], gyro_floor: f64) -> bool {
    let floors = [ACCEL_FLOOR_G, ACCEL_FLOOR_G, gyro_floor];
    // (A margin of 1e-12 against rounding; an empty series, r.0 > r.1, has no
    // outlier either; min and max skip a NaN, which is never an outlier there.)
    range.iter().zip(floors).all(|(r, f)| r.1 - r.0 <= f * (1.0 - 1e-12) || r.0 > r.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_median_by_selection_is_the_median_of_the_sorted_values() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in 1..60 {
            let v: Vec<f64> = (0..n).map(|_| rng.gen_range(-5.0..5.0_f64).round()).collect();
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let want =
                if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
            assert_eq!(median(&mut v.clone()), want, "{v:?}");
        }
    }

    #[test]
    fn a_dwell_the_screen_calls_quiet_has_no_step_in_full_either() {
        // Noise from far below to far above the floors, with and without a step and
        // gaps, so both verdicts and found steps all occur.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let floor_g = 4.0 * 4e-6;
        let (mut quiet_n, mut loud_n, mut found) = (0, 0, 0);
        for case in 0..3000 {
            let n = rng.gen_range(4..40);
            let scale = 10f64.powf(rng.gen_range(-6.0..-2.5));
            let mut blocks = vec![];
            let (mut a, mut b, mut g) = (0.0, 0.0, 0.0);
            for k in 0..n as u64 {
                if rng.gen_bool(0.05) {
                    continue;
                }
                a += scale * rng.gen_range(-1.0..1.0);
                b += scale * rng.gen_range(-1.0..1.0);
                g += 1e-5 + scale * 0.1 * rng.gen_range(-1.0..1.0);
                if case % 3 == 0 && k == n as u64 / 2 {
                    a += 1e-3;
                }
                let m = if rng.gen_bool(0.9) { 100 } else { rng.gen_range(1..100) };
                blocks.push(Block {
                    k,
                    n: m,
                    a: a * m as f64,
                    b: b * m as f64,
                    gyro_end: g,
                    t_first_us: k * 1_000_000,
                });
            }
            let per = 100;
            let complete: Vec<Block> = blocks.iter().filter(|b| b.n == per).copied().collect();
            let full = (complete.len() >= 4).then(|| judge_in_full(&complete, floor_g)).flatten();
            let (_, range) = screen(&blocks, per);
            if within_floors(&range, floor_g) {
                quiet_n += 1;
                assert_eq!(full, None, "case {case}");
            } else {
                loud_n += 1;
                found += usize::from(full.is_some());
            }
        }
        assert!(quiet_n > 300 && loud_n > 300 && found > 100, "{quiet_n} {loud_n} {found}");
    }

    /// The figures kept as the blocks close are the ones a pass over the whole dwell
    /// gives, after every sample: with samples lost, blocks of more or fewer than a
    /// second's samples (a unit's clock off), and steps.
    #[test]
    fn the_kept_screen_is_the_whole_dwells_after_every_sample() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        for case in 0..40 {
            let mut mb = MotionBlocks {
                per_block: 100,
                t0: None,
                blocks: vec![],
                closed_complete: 0,
                closed_range: [NO_RANGE; 3],
            };
            let (mut t_us, mut g) = (5_000_000u64 + case, 0.0);
            for i in 0..rng.gen_range(50..3000) {
                t_us += match rng.gen_range(0..100) {
                    0 => rng.gen_range(20_000..3_000_000),
                    1..=4 => 9_000,
                    5..=8 => 11_000,
                    _ => 10_000,
                };
                g += 1e-6 + 1e-7 * rng.gen_range(-1.0..1.0);
                let step = if i % 997 == 500 { 1e-3 } else { 0.0 };
                let s = Reading {
                    time_us: t_us,
                    accel_a_g: 1e-4 * rng.gen_range(-1.0..1.0) + step,
                    accel_b_g: 1e-4 * rng.gen_range(-1.0..1.0),
                    gyro_rad: g,
                    ..Reading::default()
                };
                mb.push(&s);
                let (n1, r1) = mb.screen_whole();
                let (n2, r2) = screen(&mb.blocks, mb.per_block);
                assert_eq!(n1, n2, "case {case}, sample {i}");
                for (a, b) in r1.iter().zip(&r2) {
                    assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()));
                }
            }
        }
    }
}
