//! Characterising the gyro: a long static record at one or more platform positions,
//! its Allan deviation, the fitted noise terms, and the profile they give the budget.
//!
//! Owns the acquisition order (turn, settle, one run per visit) and the translation
//! from fitted terms to a [`Profile`]. It holds one f64 angle per sample (8 B), so a
//! day at 100 Hz is 69 MB; the Allan sums are linear in the samples per cluster time.

use serde::{Deserialize, Serialize};
use std::time::Duration;

use crate::allan::{allan, fit_terms, AllanPoint, NoiseFit, NoiseTerm, TERMS};
use crate::device::{Device, DeviceError};
use crate::profile::Profile;
use crate::units::rad_s_to_deg_h;

/// Settling after a lock before a visit's record starts, s of device time.
pub const SETTLE_S: f64 = 1.0;

/// What to record.
#[derive(Debug, Clone)]
pub struct CharacteriseConfig {
    /// Positions in the order visited (a position may repeat: repeated visits give
    /// the turn-to-turn bias).
    pub positions: Vec<u8>,
    /// Device time per visit, s.
    pub visit_s: f64,
    /// The profile whose other figures (magnetic, accelerometers, platform) the
    /// written profile keeps.
    pub base: Profile,
}

/// One visit: a contiguous record at one position.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Visit {
    /// Position 0–15.
    pub position: u8,
    /// Encoder angle at the visit, degrees.
    pub encoder_deg: f64,
    /// Device time of the first sample, s.
    pub start_s: f64,
    /// Device time spanned, s.
    pub duration_s: f64,
    /// Samples recorded.
    pub samples: usize,
    /// Mean gyro rate, °/h (the Earth-rate component along the SA plus the bias).
    pub mean_rate_deg_h: f64,
    /// Samples the unit overwrote before they were read (the record is split there).
    pub lost: u64,
}

/// One fitted term in the units people quote.
#[derive(Debug, Clone, Serialize)]
pub struct TermOut {
    /// Term name.
    pub term: NoiseTerm,
    /// Value (0 where the fit found none).
    pub value: f64,
    /// Half-width of the p = 0.95 interval (where the value is 0: the largest value
    /// the deviation leaves room for).
    pub uncertainty_p95: f64,
    /// Unit of both.
    pub unit: &'static str,
}

/// Where the profile came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Program and version that wrote it.
    pub program: String,
    /// Unit model.
    pub model: String,
    /// Unit serial number.
    pub serial: u32,
    /// Unit firmware.
    pub firmware: String,
    /// UTC start of the record, RFC 3339.
    pub started_utc: String,
    /// Device time recorded, s.
    pub duration_s: f64,
    /// Positions visited.
    pub positions: Vec<u8>,
    /// Gyro temperature range seen, °C (min, max), if the unit reports it.
    pub gyro_temp_c: Option<(f64, f64)>,
    /// The profile the figures not measured here come from.
    pub base_profile: String,
    /// Which figures were measured, and how.
    pub measured: String,
    /// True if the unit is the simulated one.
    pub simulated: bool,
}

/// A profile file: `[profile]` and `[provenance]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileFile {
    /// The figures.
    pub profile: Profile,
    /// Where they came from.
    pub provenance: Option<Provenance>,
}

impl ProfileFile {
    /// Read and check a profile file.
    pub fn read(path: &std::path::Path) -> Result<ProfileFile, crate::error::InputError> {
        let s = crate::files::read_text(path, 1 << 20).map_err(|e| e.to_string())?;
        let f: ProfileFile =
            toml::from_str(&s).map_err(|e| format!("{}: {}", path.display(), e.message()))?;
        // Every figure through the same check as `--set`.
        let mut p = f.profile.clone();
        for (k, v) in f.profile.values() {
            p.set(k, v).map_err(|e| format!("{}: {}", path.display(), e.0))?;
        }
        Ok(f)
    }

    /// The TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a profile serialises")
    }
}

/// The result of a characterisation.
#[derive(Debug, Clone, Serialize)]
pub struct Characterisation {
    /// `gyrocompass/characterisation/v1`.
    pub schema: &'static str,
    /// Every visit.
    pub visits: Vec<Visit>,
    /// Sample period, s.
    pub sample_period_s: f64,
    /// The overlapping Allan deviation, pooled over the visits.
    pub allan: Vec<AllanPoint>,
    /// The fitted terms, SI.
    pub fit: Option<NoiseFit>,
    /// The fitted terms, in °/√h, °/h, …
    pub terms: Vec<TermOut>,
    /// Zero drift, °/h: the mean rate over visits at opposite positions in equal
    /// numbers (the Earth rate cancels), if the positions allow.
    pub bias_deg_h: Option<f64>,
    /// The change of the zero drift from one visit of a position to the next, °/h,
    /// 1σ, beyond what the noise explains, where a position was visited twice.
    pub turn_to_turn_deg_h: Option<f64>,
    /// What could not be estimated, and why.
    pub not_estimated: Vec<String>,
    /// The profile these figures give (the base profile's for the rest).
    pub profile: ProfileFile,
    /// True if the record was cut short (Ctrl-C); what was recorded is analysed.
    pub interrupted: bool,
    /// What ended the record early (a unit, link or capture failure), if anything;
    /// what was recorded is analysed.
    pub failed: Option<String>,
    /// The class of that failure (a unit's, or a capture's that does not match).
    #[serde(skip)]
    pub failed_class: Option<crate::error::Class>,
    /// Warnings.
    pub warnings: Vec<String>,
}

/// Why a characterisation failed.
#[derive(Debug, thiserror::Error)]
pub enum CharacteriseError {
    /// The unit or the link failed.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// A position the unit does not have.
    #[error("positions must be 0–{max}")]
    Position {
        /// The unit's last position.
        max: u8,
    },
    /// The record to resume does not fit this configuration or this unit.
    #[error("the record to resume {what}")]
    Resume {
        /// How it differs, in words ("visited position 8 where the positions asked
        /// have 0").
        what: String,
    },
    /// Too little was recorded to say anything.
    #[error(
        "{samples} samples recorded: too few for an Allan deviation (record at least a minute)"
    )]
    TooShort {
        /// The samples recorded.
        samples: usize,
    },
    /// The unit sent samples out of the protocol's order.
    #[error("the unit sent sample index {got} where {asked} was asked: it breaks the sample order of docs/protocol.md; reset the unit and resume from the checkpoint")]
    SampleOrder {
        /// The index received.
        got: u32,
        /// The index asked for.
        asked: u32,
    },
}

/// Why a checkpoint cannot be resumed from.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// It cannot be read (missing, not a regular file, too large).
    #[error(transparent)]
    File(#[from] crate::files::FileError),
    /// It is not a checkpoint of this version, or it was changed or damaged after
    /// it was written.
    #[error("{path}: {what}")]
    Damaged {
        /// The file.
        path: String,
        /// What is wrong, in words.
        what: String,
    },
    /// It was recorded on another unit.
    #[error("{path}: recorded on unit {recorded}, this is unit {this}")]
    OtherUnit {
        /// The file.
        path: String,
        /// The serial number it holds.
        recorded: u32,
        /// This unit's.
        this: u32,
    },
    /// It was recorded with other positions or another visit length.
    #[error("{path}: recorded with positions {positions:?} and {visit_s} s per visit; give the same to resume")]
    OtherPlan {
        /// The file.
        path: String,
        /// Its positions.
        positions: Vec<u8>,
        /// Its visit, s.
        visit_s: f64,
    },
}

impl CheckpointError {
    /// Its class: always bad input (the file given to resume from).
    pub fn class(&self) -> crate::error::Class {
        crate::error::Class::Usage
    }

    /// What would let the resume go on, where known.
    pub fn remedy(&self) -> Option<crate::error::Remedy> {
        match self {
            CheckpointError::OtherPlan { .. } => Some(crate::error::Remedy::SameRecordPlan),
            _ => None,
        }
    }
}

impl CharacteriseError {
    /// Its class: the unit's (or the capture's), the configuration's, or a record
    /// too short to say anything (a failed self-check).
    pub fn class(&self) -> crate::error::Class {
        match self {
            CharacteriseError::Device(d) => d.class(),
            CharacteriseError::Position { .. } | CharacteriseError::Resume { .. } => {
                crate::error::Class::Usage
            }
            CharacteriseError::SampleOrder { .. } => crate::error::Class::Unit,
            CharacteriseError::TooShort { .. } => crate::error::Class::SelfCheck,
        }
    }

    /// What would let it go on, where known.
    pub fn remedy(&self) -> Option<crate::error::Remedy> {
        match self {
            CharacteriseError::Resume { .. } => Some(crate::error::Remedy::SameRecordPlan),
            _ => None,
        }
    }
}

/// A record: the visits and their angle series (one segment per unbroken stretch).
pub struct Record {
    /// The visits.
    pub visits: Vec<Visit>,
    /// Angle series, rad, each at the sample period.
    pub segments: Vec<Vec<f64>>,
    /// Sample period, s.
    pub period_s: f64,
    /// Gyro temperature range, °C.
    pub temp_c: Option<(f64, f64)>,
    /// Cut short by a stop request.
    pub interrupted: bool,
    /// Cut short by a failure of the unit, the link or the capture, after samples
    /// were recorded: what failed.
    pub failed: Option<String>,
    /// The class of that failure.
    pub failed_class: Option<crate::error::Class>,
    /// The unit's run while a visit records (stopped if the record fails).
    run: Option<u16>,
}

/// Record every visit of `cfg` on `dev` (identified and idle). `progress` is told
/// the device time recorded and the total. A stop request (Ctrl-C) ends the record
/// where it is; the unit's run is stopped. A failure of the unit or the link (or a
/// capture that ends) after samples were recorded ends the record too, with the
/// failure in [`Record::failed`]: what was recorded is never thrown away.
///
/// `resume`: a record an earlier run left (its [`Checkpoint`]); its whole visits are
/// kept and not measured again, and a visit it left unfinished is completed at its
/// position. `checkpoint` is called with the record so far at the end of every
/// visit and every [`CHECKPOINT_EVERY_S`] of device time.
pub fn record(
    dev: &mut Device,
    cfg: &CharacteriseConfig,
    resume: Option<Record>,
    progress: &mut dyn FnMut(f64, f64),
    checkpoint: &mut dyn FnMut(&Record),
) -> Result<Record, CharacteriseError> {
    let mut rec = resume.unwrap_or(Record {
        visits: vec![],
        segments: vec![],
        period_s: 0.0,
        temp_c: None,
        interrupted: false,
        failed: None,
        failed_class: None,
        run: None,
    });
    rec.interrupted = false;
    rec.failed = None;
    rec.failed_class = None;
    let r = record_into(dev, cfg, progress, checkpoint, &mut rec);
    // Empty segments and visits without samples say nothing.
    rec.segments.retain(|s| s.len() > 1);
    rec.visits.retain(|v| v.samples > 1);
    match r {
        Ok(()) => Ok(rec),
        Err(CharacteriseError::Device(e)) if !rec.segments.is_empty() => {
            // Best effort: the link may be what failed.
            if let Some(run) = rec.run.take() {
                let _ = dev.stop_run(run);
            }
            rec.failed = Some(e.to_string());
            rec.failed_class = Some(e.class());
            Ok(rec)
        }
        Err(e) => Err(e),
    }
}

/// Device time between two checkpoints inside a visit, s.
pub const CHECKPOINT_EVERY_S: f64 = 900.0;

fn record_into(
    dev: &mut Device,
    cfg: &CharacteriseConfig,
    progress: &mut dyn FnMut(f64, f64),
    checkpoint: &mut dyn FnMut(&Record),
    rec: &mut Record,
) -> Result<(), CharacteriseError> {
    let info = dev.identify()?;
    let done_visits = resume_point(cfg, rec, &info)?;
    let mut st = dev.wait_ready()?;
    if let Some(run) = st.run_id {
        dev.stop_run(run)?;
        st = dev.status()?;
    }
    note_temp(rec, st.gyro_temp_c);
    let mut at = Progress {
        boot: st.boot_id,
        position: st.position,
        run_id: st.boot_id.wrapping_mul(17).max(1),
        done_s: rec.visits.iter().map(|v| v.duration_s.min(cfg.visit_s)).sum(),
        total_s: cfg.visit_s * cfg.positions.len() as f64,
    };
    for (k, &pos) in cfg.positions.iter().enumerate().skip(done_visits) {
        if stopping(dev) {
            rec.interrupted = true;
            return Ok(());
        }
        if !record_visit(dev, cfg, &info, rec, (k, pos), &mut at, progress, checkpoint)? {
            rec.interrupted = true;
            return Ok(());
        }
        let t = dev.status()?.gyro_temp_c;
        note_temp(rec, t);
    }
    Ok(())
}

/// Where a record is, across its visits.
struct Progress {
    boot: u16,
    position: Option<u8>,
    run_id: u16,
    /// Device time recorded so far and in all, s.
    done_s: f64,
    total_s: f64,
}

fn stopping(dev: &mut Device) -> bool {
    crate::interrupt::requested() || dev.interrupt_due()
}

fn note_temp(rec: &mut Record, t: f64) {
    rec.temp_c = Some(rec.temp_c.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
}

/// The number of whole visits a resumed record holds (0 for a new one), once it is
/// shown to fit this configuration and this unit.
fn resume_point(
    cfg: &CharacteriseConfig,
    rec: &mut Record,
    info: &crate::device::DeviceInfo,
) -> Result<usize, CharacteriseError> {
    if cfg.positions.iter().any(|p| *p >= info.positions) {
        return Err(CharacteriseError::Position { max: info.positions.saturating_sub(1) });
    }
    let period = info.sample_period_s;
    if rec.period_s > 0.0 && (rec.period_s - period).abs() > 1e-12 {
        return Err(CharacteriseError::Resume {
            what: format!("was sampled every {} s, this unit every {period} s", rec.period_s),
        });
    }
    rec.period_s = period;
    // What the resumed record already holds: its whole visits, and how much of an
    // unfinished last one.
    let whole = |v: &Visit| v.duration_s >= cfg.visit_s - 1.5 * period;
    let done_visits = rec.visits.iter().take_while(|v| whole(v)).count();
    if rec.visits.len() > done_visits + 1 {
        return Err(CharacteriseError::Resume {
            what: "has visits after an unfinished one".into(),
        });
    }
    for (v, p) in rec.visits.iter().zip(&cfg.positions) {
        if v.position != *p {
            return Err(CharacteriseError::Resume {
                what: format!("visited position {} where the positions asked have {p}", v.position),
            });
        }
    }
    if rec.visits.len() > cfg.positions.len() {
        return Err(CharacteriseError::Resume {
            what: "has more visits than the positions asked".into(),
        });
    }
    Ok(done_visits)
}

/// A visit with nothing recorded yet.
fn empty_visit(position: u8, encoder_deg: f64, mean_rate_deg_h: f64) -> Visit {
    Visit {
        position,
        encoder_deg,
        start_s: f64::NAN,
        duration_s: 0.0,
        samples: 0,
        mean_rate_deg_h,
        lost: 0,
    }
}

/// One visit (or the rest of an unfinished one): turn, run, read until its time is
/// recorded. `Ok(false)`: a stop request ended it (the run is stopped).
#[allow(clippy::too_many_arguments)]
fn record_visit(
    dev: &mut Device,
    cfg: &CharacteriseConfig,
    info: &crate::device::DeviceInfo,
    rec: &mut Record,
    (k, pos): (usize, u8),
    at: &mut Progress,
    progress: &mut dyn FnMut(f64, f64),
    checkpoint: &mut dyn FnMut(&Record),
) -> Result<bool, CharacteriseError> {
    let period = info.sample_period_s;
    // An unfinished visit of the resumed record goes on, in a segment of its own.
    let carried = rec.visits.get(k).cloned();
    let want_s = cfg.visit_s - carried.as_ref().map_or(0.0, |v| v.duration_s);
    let (encoder_deg, lock_at) = if at.position != Some(pos) {
        let (s, lock) = dev.rotate_and_wait(pos)?;
        (s.encoder_deg, Some(lock))
    } else {
        (dev.status()?.encoder_deg, None)
    };
    at.position = Some(pos);
    dev.mark(&format!("characterise position {pos} for {} s", cfg.visit_s));
    at.run_id = at.run_id.wrapping_add(1).max(1);
    let run_id = at.run_id;
    let mut from = dev.start_run(run_id)?;
    rec.run = Some(run_id);
    // The visit and its segment live in the record from their first sample on,
    // so that a failure keeps them.
    if carried.is_none() {
        rec.visits.push(empty_visit(pos, encoder_deg, f64::NAN));
    }
    let mut v = VisitRead {
        before: carried.unwrap_or(empty_visit(pos, encoder_deg, 0.0)),
        want_s,
        settled_s: lock_at.map_or(0.0, |l| l + SETTLE_S),
        boot: at.boot,
        next_checkpoint: CHECKPOINT_EVERY_S,
        t0_us: None,
        last_us: 0,
        first_rad: f64::NAN,
    };
    rec.segments.push(Vec::with_capacity((cfg.visit_s / period) as usize + 2));
    let mut empty = 0u32;
    let mut batch = crate::device::Readings::default();
    loop {
        if stopping(dev) {
            let _ = dev.stop_run(run_id);
            return Ok(false);
        }
        match dev.read_samples(from, &mut batch)? {
            crate::device::Read::Overwritten { oldest } => {
                let to = oldest.wrapping_add(info.ring_capacity / 4);
                let visit = rec.visits.last_mut().expect("a visit");
                visit.lost += to.wrapping_sub(from) as u64;
                from = to;
                // A gap: the record goes on in a new segment.
                rec.segments.push(vec![]);
            }
            crate::device::Read::Filled if batch.is_empty() => {
                empty += 1;
                if empty.is_multiple_of(50) {
                    let now = dev.status()?.boot_id;
                    if now != at.boot {
                        return Err(DeviceError::Restarted { old: at.boot, new: now }.into());
                    }
                }
                dev.idle(Duration::from_secs_f64(period * 8.0));
            }
            crate::device::Read::Filled => {
                empty = 0;
                let short = batch.len() < dev.batch_max();
                let (done_s, total_s) = (at.done_s, at.total_s);
                let mut tick = |span: f64| progress(done_s + span, total_s);
                let done = v.take(&batch, &mut from, rec, period, &mut tick, checkpoint)?;
                if done {
                    break;
                }
                if short {
                    dev.idle(Duration::from_secs_f64(period * 8.0));
                }
            }
        }
    }
    dev.stop_run(run_id)?;
    rec.run = None;
    at.done_s += want_s;
    checkpoint(rec);
    Ok(true)
}

/// A visit being read: what came before it (a resumed part), and its samples so far.
struct VisitRead {
    before: Visit,
    want_s: f64,
    /// Device time from which samples count (the platform settled), s.
    settled_s: f64,
    boot: u16,
    next_checkpoint: f64,
    t0_us: Option<u64>,
    last_us: u64,
    first_rad: f64,
}

impl VisitRead {
    /// Take a batch of samples into the record's last visit and segment. `tick` is
    /// told the span recorded after each sample, `checkpoint` the record every
    /// [`CHECKPOINT_EVERY_S`]. `Ok(true)`: the visit has its time.
    fn take(
        &mut self,
        batch: &crate::device::Readings,
        from: &mut u32,
        rec: &mut Record,
        period: f64,
        tick: &mut dyn FnMut(f64),
        checkpoint: &mut dyn FnMut(&Record),
    ) -> Result<bool, CharacteriseError> {
        for &s in batch.iter() {
            if s.index != *from {
                return Err(CharacteriseError::SampleOrder { got: s.index, asked: *from });
            }
            *from = from.wrapping_add(1);
            if s.time_us <= self.last_us && self.last_us > 0 {
                return Err(DeviceError::Restarted { old: self.boot, new: 0 }.into());
            }
            self.last_us = s.time_us;
            if s.time_s() < self.settled_s {
                continue;
            }
            let t0 = *self.t0_us.get_or_insert(s.time_us);
            if self.first_rad.is_nan() {
                self.first_rad = s.gyro_rad;
            }
            rec.segments.last_mut().expect("a segment").push(s.gyro_rad);
            let span = (s.time_us - t0) as f64 * 1e-6;
            let before = &self.before;
            let v = rec.visits.last_mut().expect("a visit");
            if before.start_s.is_nan() {
                v.start_s = t0 as f64 * 1e-6;
            }
            v.duration_s = before.duration_s + span;
            v.samples += 1;
            if span > 0.0 {
                // The earlier part and this one, weighted by their time.
                let now = rad_s_to_deg_h((s.gyro_rad - self.first_rad) / span);
                v.mean_rate_deg_h = (before.mean_rate_deg_h * before.duration_s + now * span)
                    / (before.duration_s + span);
            }
            tick(span);
            if span >= self.want_s - 0.5 * period {
                return Ok(true);
            }
            if span >= self.next_checkpoint {
                self.next_checkpoint += CHECKPOINT_EVERY_S;
                checkpoint(rec);
            }
        }
        Ok(false)
    }
}

/// The header of a checkpoint file: what recorded it, its visits, and the length
/// of each angle segment that follows it as little-endian f64.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CheckpointHeader {
    schema: String,
    serial: u32,
    positions: Vec<u8>,
    visit_s: f64,
    period_s: f64,
    temp_c: Option<(f64, f64)>,
    visits: Vec<Visit>,
    segments: Vec<usize>,
    /// SHA-256 (hex) of this header with this field empty, its newline and the
    /// angles: one flipped bit anywhere is found on --resume.
    #[serde(default)]
    sha256: String,
}

const CHECKPOINT_SCHEMA: &str = "gyrocompass/characterise-checkpoint/v2";
/// The largest checkpoint read back, bytes (7 days of 100-Hz angles is 484 MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 1 << 30;

/// SHA-256 (hex) of a header line as written with an empty digest field, its
/// newline and the angles. Over the bytes as written, not a header parsed and
/// written again: a number read back from JSON need not print the same.
fn checkpoint_digest(header_line: &[u8], data: &[u8]) -> String {
    use sha2::Digest;
    let mut d = sha2::Sha256::new();
    d.update(header_line);
    d.update(b"\n");
    d.update(data);
    d.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// A record on disk, to resume from: one JSON header line, then the angles.
pub struct Checkpoint;

impl Checkpoint {
    /// Write `rec` to `path` whole (a temporary file renamed over it).
    pub fn write(
        path: &std::path::Path,
        rec: &Record,
        cfg: &CharacteriseConfig,
        serial: u32,
    ) -> std::io::Result<()> {
        let h = CheckpointHeader {
            schema: CHECKPOINT_SCHEMA.into(),
            serial,
            positions: cfg.positions.clone(),
            visit_s: cfg.visit_s,
            period_s: rec.period_s,
            temp_c: rec.temp_c,
            visits: rec.visits.iter().filter(|v| v.samples > 1).cloned().collect(),
            segments: rec.segments.iter().filter(|s| s.len() > 1).map(|s| s.len()).collect(),
            sha256: String::new(),
        };
        let mut data = vec![];
        for s in rec.segments.iter().filter(|s| s.len() > 1) {
            for x in s {
                data.extend_from_slice(&x.to_le_bytes());
            }
        }
        let blank = serde_json::to_vec(&h).map_err(std::io::Error::other)?;
        let h = CheckpointHeader { sha256: checkpoint_digest(&blank, &data), ..h };
        let mut bytes = serde_json::to_vec(&h).map_err(std::io::Error::other)?;
        bytes.push(b'\n');
        bytes.extend_from_slice(&data);
        // The program's own file (checked to be new, or resumed from, before the
        // unit was touched): replaced whole each time.
        crate::files::write_output(path, &bytes, true, &[]).map_err(std::io::Error::from)
    }

    /// Read a checkpoint for `cfg` on the unit `serial`; every count is checked
    /// against the bytes that are there.
    pub fn read(
        path: &std::path::Path,
        cfg: &CharacteriseConfig,
        serial: u32,
    ) -> Result<Record, CheckpointError> {
        let bytes = crate::files::read(path, crate::files::Accept::Regular, MAX_CHECKPOINT_BYTES)?;
        let shown = path.display().to_string();
        let bad = |what: String| CheckpointError::Damaged { path: shown.clone(), what };
        let nl = bytes
            .iter()
            .take(1 << 20)
            .position(|b| *b == b'\n')
            .ok_or_else(|| bad("not a characterise checkpoint (no header line)".into()))?;
        let h: CheckpointHeader = serde_json::from_slice(&bytes[..nl])
            .map_err(|e| bad(format!("not a characterise checkpoint: {e}")))?;
        if h.schema != CHECKPOINT_SCHEMA {
            return Err(bad(format!(
                "schema `{}`, not `{CHECKPOINT_SCHEMA}` (a checkpoint of another version, without the digest this one checks)",
                h.schema
            )));
        }
        // The header line as it was written before its digest was filled in.
        let line = String::from_utf8_lossy(&bytes[..nl]);
        let blank = line.replacen(&format!("\"sha256\":\"{}\"", h.sha256), "\"sha256\":\"\"", 1);
        if h.sha256.is_empty() || checkpoint_digest(blank.as_bytes(), &bytes[nl + 1..]) != h.sha256
        {
            return Err(bad(
                "its SHA-256 does not match its contents: the file was changed or damaged after it was written".into(),
            ));
        }
        if h.serial != serial {
            return Err(CheckpointError::OtherUnit {
                path: shown,
                recorded: h.serial,
                this: serial,
            });
        }
        if h.positions != cfg.positions || (h.visit_s - cfg.visit_s).abs() > 1e-6 {
            return Err(CheckpointError::OtherPlan {
                path: shown,
                positions: h.positions,
                visit_s: h.visit_s,
            });
        }
        if h.visits.len() > cfg.positions.len() {
            return Err(bad(format!(
                "{} visits recorded, more than the {} of positions {:?}",
                h.visits.len(),
                cfg.positions.len(),
                cfg.positions
            )));
        }
        if !(h.period_s.is_finite() && h.period_s > 0.0) {
            return Err(bad(format!("a sample period of {} s (it must be > 0)", h.period_s)));
        }
        let data = &bytes[nl + 1..];
        let n: usize = h.segments.iter().sum();
        if data.len() != n * 8 {
            return Err(bad(format!(
                "{} bytes of angles where the header says {}",
                data.len(),
                n * 8
            )));
        }
        let mut segments = vec![];
        let mut at = 0;
        for len in &h.segments {
            let s: Vec<f64> = data[at..at + len * 8]
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            if s.iter().any(|x| !x.is_finite()) {
                return Err(bad("an angle that is not a finite number".into()));
            }
            at += len * 8;
            segments.push(s);
        }
        Ok(Record {
            visits: h.visits,
            segments,
            period_s: h.period_s,
            temp_c: h.temp_c,
            interrupted: false,
            failed: None,
            failed_class: None,
            run: None,
        })
    }
}

/// The zero drift (positions in opposite pairs) and the turn-to-turn bias (a
/// position visited twice), °/h, where the record's visits give them; what they
/// cannot give is said in `not_estimated`.
fn bias_figures(
    rec: &Record,
    terms: &[TermOut],
    not_estimated: &mut Vec<String>,
) -> (Option<f64>, Option<f64>) {
    let get = |n: NoiseTerm| terms.iter().find(|t| t.term == n).map(|t| t.value);
    // The zero drift: positions in opposite pairs, equally often, cancel the Earth rate.
    let mut count = [0i32; 16];
    for v in &rec.visits {
        count[v.position as usize % 16] += 1;
    }
    let paired = !rec.visits.is_empty() && (0..8).all(|p| count[p] == count[p + 8]);
    let bias_deg_h = paired.then(|| {
        rec.visits.iter().map(|v| v.mean_rate_deg_h).sum::<f64>() / rec.visits.len() as f64
    });
    if !paired {
        not_estimated.push(
            "zero drift: the positions are not in opposite pairs visited equally often".into(),
        );
    }
    // Turn to turn: successive visits of one position, less the noise's share.
    let n_rth = get(NoiseTerm::AngleRandomWalk).unwrap_or(0.0); // °/√h
    let mut diffs = vec![];
    for p in 0..16u8 {
        let vs: Vec<&Visit> = rec.visits.iter().filter(|v| v.position == p).collect();
        for w in vs.windows(2) {
            let noise = n_rth * n_rth * (3600.0 / w[0].duration_s + 3600.0 / w[1].duration_s);
            diffs.push((w[1].mean_rate_deg_h - w[0].mean_rate_deg_h).powi(2) - noise);
        }
    }
    let turn_to_turn_deg_h = (!diffs.is_empty())
        .then(|| (diffs.iter().sum::<f64>() / diffs.len() as f64 / 2.0).max(0.0).sqrt());
    if diffs.is_empty() {
        not_estimated.push(
            "turn-to-turn bias: needs a position visited twice (e.g. positions 0,8,0,8)".into(),
        );
    }
    (bias_deg_h, turn_to_turn_deg_h)
}

/// The profile the record gives: the base profile with the terms it measures.
fn profile_from(
    cfg: &CharacteriseConfig,
    terms: &[TermOut],
    warnings: &mut Vec<String>,
) -> Profile {
    let get = |n: NoiseTerm| terms.iter().find(|t| t.term == n).map(|t| t.value);
    // The profile: the white noise as the two-position residual at the base's
    // reference dwell, the walk and the trend as fitted.
    let mut profile = cfg.base.clone();
    if let Some(n) = get(NoiseTerm::AngleRandomWalk).filter(|n| *n > 0.0) {
        profile.drift_resid_deg_h = n / (2.0 * profile.drift_ref_dwell_s / 3600.0).sqrt();
    } else {
        warnings.push("no angle random walk found: the base profile's noise is kept".into());
    }
    // A term the record resolves (its p = 0.95 interval clear of 0) takes its
    // estimate. One it cannot resolve keeps the base profile's figure, or the
    // interval's upper end where that is lower: a record too short to see a walk is
    // no evidence that there is none, and a bar without it would be too narrow.
    let mut resolved_or_base = |n: NoiseTerm, base: f64, key: &str| -> f64 {
        let Some(t) = terms.iter().find(|t| t.term == n) else { return base };
        if t.value - t.uncertainty_p95 > 0.0 {
            return t.value;
        }
        let upper = t.value + t.uncertainty_p95;
        let (u, b) = (t.unit, &cfg.base.name);
        let kept = upper.min(base);
        let how = if upper < base {
            format!("the upper end of its p = 0.95 interval, {kept:.4} {u} (under {b}'s {base:.4})")
        } else {
            format!("{b}'s {base:.4} {u}")
        };
        warnings.push(format!(
            "{key}: this record does not resolve it ({:.3e} ± {:.1e} {u}); the profile takes {how}",
            t.value, t.uncertainty_p95
        ));
        kept
    };
    profile.walk_deg_h_rth =
        resolved_or_base(NoiseTerm::RateRandomWalk, cfg.base.walk_deg_h_rth, "walk_deg_h_rth");
    profile.trend_deg_h_per_h =
        resolved_or_base(NoiseTerm::RateRamp, cfg.base.trend_deg_h_per_h, "trend_deg_h_per_h");
    if let Some(b) = get(NoiseTerm::BiasInstability).filter(|b| *b > 0.0) {
        warnings.push(format!(
            "a bias instability of {b:.4} °/h was found; the budget has no such term, and its walk and trend figures may not cover it"
        ));
    }
    profile
}

/// Analyse a record: the Allan deviation, the terms, the bias figures and the
/// profile. `provenance` is completed with the record's own facts.
pub fn analyse(
    rec: &Record,
    cfg: &CharacteriseConfig,
    mut provenance: Provenance,
) -> Result<Characterisation, CharacteriseError> {
    let segs: Vec<&[f64]> = rec.segments.iter().map(|s| s.as_slice()).collect();
    let points = allan(&segs, rec.period_s);
    if points.len() < 3 {
        return Err(CharacteriseError::TooShort {
            samples: rec.segments.iter().map(|s| s.len()).sum::<usize>(),
        });
    }
    let fit = fit_terms(&points, &TERMS);
    let terms: Vec<TermOut> = fit
        .iter()
        .flat_map(|f| f.terms.iter())
        .map(|t| {
            let (unit, k) = t.term.display_unit();
            TermOut { term: t.term, value: t.value * k, uncertainty_p95: t.uncertainty * k, unit }
        })
        .collect();
    let mut warnings = vec![];
    let mut not_estimated = vec![
        "magnetic sensitivity: needs a known change of the field along the SA (a coil); the base profile's figure is kept".to_string(),
    ];
    let (bias_deg_h, turn_to_turn_deg_h) = bias_figures(rec, &terms, &mut not_estimated);
    let duration_s: f64 = rec.visits.iter().map(|v| v.duration_s).sum();
    let mut profile = profile_from(cfg, &terms, &mut warnings);
    let max_tau = points.last().map_or(0.0, |p| p.tau_s);
    if max_tau < 3600.0 {
        warnings.push(format!(
            "the longest cluster time is {max_tau:.0} s: a walk or a trend slower than that is not seen (record longer for them)"
        ));
    }
    profile.name =
        format!("{}-{}", provenance.model.to_lowercase().replace(' ', "-"), provenance.serial);
    provenance.duration_s = duration_s;
    provenance.positions = rec.visits.iter().map(|v| v.position).collect();
    provenance.gyro_temp_c = rec.temp_c;
    provenance.base_profile = cfg.base.name.clone();
    provenance.measured = "drift_resid_deg_h (from the angle random walk at drift_ref_dwell_s), walk_deg_h_rth (rate random walk), trend_deg_h_per_h (rate ramp): the overlapping Allan deviation, IEEE Std 952 Annex C".into();
    if rec.interrupted {
        warnings.push(format!("the record was interrupted after {duration_s:.0} s; this is the analysis of what was recorded"));
    }
    if let Some(f) = &rec.failed {
        warnings.push(format!("the record ended early after {duration_s:.0} s ({f}); this is the analysis of what was recorded"));
    }
    let lost: u64 = rec.visits.iter().map(|v| v.lost).sum();
    if lost > 0 {
        warnings.push(format!("{lost} samples were overwritten in the unit before they were read; the record is split at each gap"));
    }
    Ok(Characterisation {
        schema: "gyrocompass/characterisation/v1",
        visits: rec.visits.clone(),
        sample_period_s: rec.period_s,
        allan: points,
        fit,
        terms,
        bias_deg_h,
        turn_to_turn_deg_h,
        not_estimated,
        profile: ProfileFile { profile, provenance: Some(provenance) },
        interrupted: rec.interrupted,
        failed: rec.failed.clone(),
        failed_class: rec.failed_class,
        warnings,
    })
}

#[cfg(test)]
mod checkpoint_tests {
    use super::*;

    fn cfg() -> CharacteriseConfig {
        CharacteriseConfig {
            positions: vec![0, 8],
            visit_s: 60.0,
            base: Profile::by_name("dup4").unwrap(),
        }
    }

    fn rec(period_s: f64) -> Record {
        Record {
            visits: vec![],
            segments: vec![vec![0.0, 1e-6, 2e-6, 3e-6]],
            period_s,
            temp_c: None,
            interrupted: false,
            failed: None,
            failed_class: None,
            run: None,
        }
    }

    #[test]
    fn a_checkpoint_reads_back_and_says_what_is_wrong_with_a_bad_one() {
        let d = std::env::temp_dir().join(format!("gc-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("c");
        let _ = std::fs::remove_file(&p);
        Checkpoint::write(&p, &rec(0.01), &cfg(), 7).unwrap();
        let back = Checkpoint::read(&p, &cfg(), 7).unwrap();
        assert_eq!(back.segments, rec(0.01).segments);
        // A period of 0 (its digest intact) is named as such, not as a byte count.
        Checkpoint::write(&p, &rec(0.0), &cfg(), 7).unwrap();
        let e = Checkpoint::read(&p, &cfg(), 7).err().unwrap().to_string();
        assert!(e.contains("sample period of 0 s"), "{e}");
        // One flipped bit anywhere: the digest says so.
        Checkpoint::write(&p, &rec(0.01), &cfg(), 7).unwrap();
        let mut b = std::fs::read(&p).unwrap();
        let last = b.len() - 1;
        b[last] ^= 0x40;
        std::fs::write(&p, &b).unwrap();
        let e = Checkpoint::read(&p, &cfg(), 7).err().unwrap().to_string();
        assert!(e.contains("SHA-256"), "{e}");
        // More visits than --positions (a file written whole, its digest intact):
        // named, not taken.
        let visit = Visit {
            position: 0,
            encoder_deg: 0.0,
            start_s: 0.0,
            duration_s: 60.0,
            samples: 4,
            mean_rate_deg_h: 0.0,
            lost: 0,
        };
        let three = Record { visits: vec![visit.clone(), visit.clone(), visit], ..rec(0.01) };
        Checkpoint::write(&p, &three, &cfg(), 7).unwrap();
        let e = Checkpoint::read(&p, &cfg(), 7).err().unwrap().to_string();
        assert!(e.contains("3 visits recorded, more than the 2"), "{e}");
    }
}
