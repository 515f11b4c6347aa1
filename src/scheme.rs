//! Measurement schemes: which platform positions are dwelt at, in which order, for
//! how long. Shared by the sequencer (what to do) and the a priori budget (what
//! would be done), so the two cannot disagree.

use serde::{Deserialize, Serialize};

/// Number of platform working positions.
pub const POSITIONS: u8 = 16;
/// Angle between neighbouring positions, degrees.
pub const STEP_DEG: f64 = 22.5;

/// A measurement scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// The paper's: "+" then "−" (SA reversed), each for the dwell.
    Classic,
    /// "+ − − +": "+" for half the dwell, "−" for the whole dwell, "+" for half the
    /// dwell; the same total dwell, and a linear drift trend cancels.
    Symmetric,
    /// N evenly spaced positions visited in palindromic order (each twice,
    /// mirrored about the middle of the run), the same total dwell split evenly.
    Multi(u8),
}

impl Scheme {
    /// Parse `classic`, `symmetric`, `multi` or `multi:N` (N even, 4–16, dividing 16).
    pub fn parse(s: &str) -> Result<Scheme, crate::error::InputError> {
        match s {
            "classic" => Ok(Scheme::Classic),
            "symmetric" => Ok(Scheme::Symmetric),
            "multi" => Ok(Scheme::Multi(POSITIONS)),
            _ => {
                if let Some(n) = s.strip_prefix("multi:") {
                    let n: u8 = n.parse().map_err(|_| format!("bad position count in `{s}`"))?;
                    if [4u8, 8, 16].contains(&n) {
                        return Ok(Scheme::Multi(n));
                    }
                    return Err(format!("`{s}`: multi takes 4, 8 or 16 positions").into());
                }
                Err(format!("unknown scheme `{s}`; known: classic, symmetric, multi, multi:N")
                    .into())
            }
        }
    }

    /// The scheme's name as in the output.
    pub fn name(&self) -> String {
        match self {
            Scheme::Classic => "classic".into(),
            Scheme::Symmetric => "symmetric".into(),
            Scheme::Multi(POSITIONS) => "multi".into(),
            Scheme::Multi(n) => format!("multi:{n}"),
        }
    }

    /// The scheme a measurement takes when none is named (`--scheme`, the plan's
    /// `scheme`, `GYROCOMPASS_SCHEME`): on its own in the Earth's field with the
    /// heading check left `auto`, the symmetric one, the quickest run that checks its
    /// reversal (docs/performance.md, "Standing clear of the vehicle"); otherwise
    /// the paper's classic one: on a vehicle, so that its plans and results stay as
    /// they were before the field was known, and where the classic scheme's check
    /// dwell is turned off or given a length.
    pub fn default_for(field: crate::field::FieldKind, check: CheckDwell) -> Scheme {
        match (field, check) {
            (crate::field::FieldKind::Earth, CheckDwell::Share(_)) => Scheme::Symmetric,
            _ => Scheme::Classic,
        }
    }
}

/// What a dwell is in the method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DwellKind {
    /// A rough dwell before the turn to east–west (positions 0 and 4).
    Preliminary,
    /// "+", near east–west.
    Plus,
    /// "−", the reversal of "+".
    Minus,
    /// The second "+" of the symmetric scheme.
    Plus2,
    /// A multi-position dwell on the way out, at this position.
    Out(u8),
    /// A multi-position dwell on the way back, at this position.
    Back(u8),
    /// The classic scheme's closing dwell back at its first fine position: not in
    /// the azimuth, only compared with that dwell, so a turn of the housing about
    /// the vertical during the reversal is seen (`heading_change`).
    Check,
}

impl std::fmt::Display for DwellKind {
    /// The phase name of the result: `preliminary`, `plus`, `minus`, `plus2`,
    /// `p03a` / `p03b` (multi, position 3, out / back).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DwellKind::Preliminary => write!(f, "preliminary"),
            DwellKind::Plus => write!(f, "plus"),
            DwellKind::Minus => write!(f, "minus"),
            DwellKind::Plus2 => write!(f, "plus2"),
            DwellKind::Out(p) => write!(f, "p{p:02}a"),
            DwellKind::Back(p) => write!(f, "p{p:02}b"),
            DwellKind::Check => write!(f, "check"),
        }
    }
}

/// One planned dwell.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedDwell {
    /// What it is.
    pub kind: DwellKind,
    /// Platform position 0–15.
    pub position: u8,
    /// Dwell, s of device time.
    pub dwell_s: f64,
}

/// The fine dwells of `scheme` for a "+" position and a total dwell per
/// direction `dwell_s` (the classic scheme's "+" dwell; every scheme has the same
/// total time 2·`dwell_s`).
pub fn plan(scheme: Scheme, plus_position: u8, dwell_s: f64) -> Vec<PlannedDwell> {
    let minus = (plus_position + POSITIONS / 2) % POSITIONS;
    let d = |kind, position, dwell_s| PlannedDwell { kind, position, dwell_s };
    use DwellKind::*;
    match scheme {
        Scheme::Classic => vec![d(Plus, plus_position, dwell_s), d(Minus, minus, dwell_s)],
        Scheme::Symmetric => vec![
            d(Plus, plus_position, dwell_s / 2.0),
            d(Minus, minus, dwell_s),
            d(Plus2, plus_position, dwell_s / 2.0),
        ],
        Scheme::Multi(n) => {
            let stride = POSITIONS / n;
            let each = 2.0 * dwell_s / (2.0 * n as f64);
            let forward: Vec<u8> =
                (0..n).map(|k| (plus_position + k * stride) % POSITIONS).collect();
            let mut out: Vec<PlannedDwell> = forward.iter().map(|&p| d(Out(p), p, each)).collect();
            out.extend(forward.iter().rev().map(|&p| d(Back(p), p, each)));
            out
        }
    }
}

/// Settling after a platform lock before a dwell may start, s of device time.
pub const SETTLE_S: f64 = 0.2;

/// How a measurement spends its device time around the scheme's dwells.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Positions of the two preliminary dwells (not opposite).
    pub preliminary_positions: [u8; 2],
    /// Each preliminary dwell, s of device time.
    pub preliminary_s: f64,
    /// Start each dwell on a whole second of device time (the seed's method, and
    /// what captures made before the fast timing recorded); otherwise as soon as
    /// the platform has settled.
    pub whole_second_start: bool,
    /// A classic measurement dwells first at whichever of "+" and "−" is the
    /// shorter turn from the last preliminary dwell.
    pub nearer_first: bool,
    /// The classic scheme's closing check dwell back at its first fine position:
    /// its only defence against a turn of the housing during the reversal
    /// (docs/error-budget.md, "A knock during the reversal").
    pub check: CheckDwell,
    /// The fast timing with no preliminary length given: the scheme's own
    /// preliminary and dwell step ([`Timing::for_scheme`]).
    pub scheme_lengths: bool,
    /// A planned dwell is a whole number of these, s: 1 s, or 0.1 s for the
    /// symmetric scheme's fast timing.
    pub dwell_step_s: f64,
}

/// How long the classic scheme's closing check dwell is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CheckDwell {
    /// None.
    Off,
    /// This long, s of device time.
    Fixed(f64),
    /// This share of the "+" dwell (at least [`MIN_CHECK_S`]).
    Share(f64),
}

/// The check dwell's share of the "+" dwell by default: 60 s at the seed's 230 s,
/// with its turn back 14 % of a default measurement's device time.
pub const DEFAULT_CHECK_SHARE: f64 = 60.0 / 230.0;
/// The shortest check dwell, s.
pub const MIN_CHECK_S: f64 = 2.0;

impl Default for CheckDwell {
    /// `auto`: [`DEFAULT_CHECK_SHARE`] of the "+" dwell.
    fn default() -> CheckDwell {
        CheckDwell::Share(DEFAULT_CHECK_SHARE)
    }
}

impl CheckDwell {
    /// Parse `auto`, `0` (none) or a duration of 2 s to 1 h (`--heading-check`, the
    /// survey plan's `heading_check`).
    pub fn parse(s: &str) -> Result<CheckDwell, crate::error::InputError> {
        match s.trim() {
            "auto" => return Ok(CheckDwell::Share(DEFAULT_CHECK_SHARE)),
            "0" | "0s" | "off" | "none" => return Ok(CheckDwell::Off),
            _ => {}
        }
        let v = crate::units::parse_duration_s(s)?;
        if (MIN_CHECK_S..=3600.0).contains(&v) {
            Ok(CheckDwell::Fixed(v))
        } else {
            Err(format!("{s}: auto, 0 (no check dwell), or 2 s to 1 h").into())
        }
    }

    /// Its length for a "+" dwell of `dwell_s`, s (0: none).
    pub fn seconds(&self, dwell_s: f64) -> f64 {
        match *self {
            CheckDwell::Off => 0.0,
            CheckDwell::Fixed(s) => s,
            CheckDwell::Share(k) => (k * dwell_s).max(MIN_CHECK_S),
        }
    }
}

/// The seed's preliminary dwell, s (brief §2: 10 s at the initial position).
pub const SEED_PRELIMINARY_S: f64 = 10.0;

/// The fast timing's preliminary dwell, s: long enough that the rough azimuth is
/// limited by the unknown zero drift (0.5 °/h, about 3.4° at 55.7°), not by the
/// counter (about 1° in 3 s), and no longer, since its data count in the fine fit at
/// about half the weight of a second at east–west.
pub const FAST_PRELIMINARY_S: f64 = 3.0;

/// The symmetric scheme's shortest preliminary dwell under the fast timing, s. The
/// rough azimuth then errs about as much from the counter (about 3° in 1 s at 55.7°)
/// as from the unknown zero drift (3.4°), both well inside the ±11.25° that picks
/// the position nearest east–west.
pub const SYMMETRIC_PRELIMINARY_S: f64 = 1.0;

/// The symmetric scheme's preliminary dwell under the fast timing as a share of its
/// "+" dwell ([`Timing::fitted_to`]), between [`SYMMETRIC_PRELIMINARY_S`] and
/// [`FAST_PRELIMINARY_S`]. A rough azimuth a little off puts every fine second a
/// little off east–west, so what a longer preliminary buys grows with the fine
/// dwells, while it costs only its own seconds: 1 s at 55.7° and 10′ (a "+" dwell
/// of 107 s), where 1-s and 3-s preliminaries gave the same share within the target
/// for the 4 s they differ by, and 3 s at 70° (290 s), where 1-s ones let the error
/// grow by 2.5 % (docs/performance.md, "Standing clear of the vehicle"). The
/// classic scheme keeps [`FAST_PRELIMINARY_S`], so that its plans and results, a
/// vehicle's default, stay as they were.
pub const SYMMETRIC_PRELIMINARY_SHARE: f64 = 0.01;

/// The symmetric scheme's planned dwell under the fast timing is a whole number of
/// these, s: rounding 106.7 s up to 107 s spends 0.3 s of each of its three dwells'
/// worth for nothing.
pub const SYMMETRIC_DWELL_STEP_S: f64 = 0.1;

impl Timing {
    /// The seed's timing: 10-s preliminary dwells at positions 0 and 4, dwells on
    /// whole seconds, "+" first.
    pub fn seed(preliminary_s: f64) -> Timing {
        Timing {
            preliminary_positions: [0, 4],
            preliminary_s,
            whole_second_start: true,
            nearer_first: false,
            check: CheckDwell::Share(DEFAULT_CHECK_SHARE),
            scheme_lengths: false,
            dwell_step_s: 1.0,
        }
    }

    /// The timing of a measurement that stops at a target or a time: short
    /// preliminary dwells one step apart, no idle time, the nearer fine position
    /// first.
    pub fn fast(preliminary_s: f64) -> Timing {
        Timing {
            preliminary_positions: [0, 1],
            preliminary_s,
            whole_second_start: false,
            nearer_first: true,
            check: CheckDwell::Share(DEFAULT_CHECK_SHARE),
            scheme_lengths: false,
            dwell_step_s: 1.0,
        }
    }

    /// The fast timing with the lengths left to the scheme: [`FAST_PRELIMINARY_S`]
    /// and whole-second dwells, or the symmetric scheme's own
    /// ([`Timing::for_scheme`]).
    pub fn fast_default() -> Timing {
        Timing { scheme_lengths: true, ..Timing::fast(FAST_PRELIMINARY_S) }
    }

    /// The fast timing with the preliminary dwell given (`--preliminary`, a plan's
    /// `preliminary`), else with the lengths left to the scheme.
    pub fn fast_with(preliminary_s: Option<f64>) -> Timing {
        preliminary_s.map_or_else(Timing::fast_default, Timing::fast)
    }

    /// This timing as `scheme` runs it: where the lengths are left to the scheme
    /// ([`Timing::fast_default`]), the symmetric scheme's shortest preliminaries
    /// ([`SYMMETRIC_PRELIMINARY_S`], until [`Timing::fitted_to`] knows the dwell)
    /// and dwells planned to 0.1 s ([`SYMMETRIC_DWELL_STEP_S`]); otherwise as it is.
    pub fn for_scheme(&self, scheme: Scheme) -> Timing {
        if self.scheme_lengths && scheme == Scheme::Symmetric {
            Timing {
                preliminary_s: SYMMETRIC_PRELIMINARY_S,
                dwell_step_s: SYMMETRIC_DWELL_STEP_S,
                ..self.clone()
            }
        } else {
            self.clone()
        }
    }

    /// This timing for a "+" dwell of `dwell_s` of `scheme`: where the lengths are
    /// the symmetric scheme's own, preliminaries of [`SYMMETRIC_PRELIMINARY_SHARE`]
    /// of the dwell in whole seconds, 1 to 3 s (1 s up to a "+" dwell of 150 s, 3 s
    /// from 250 s); otherwise as it is.
    pub fn fitted_to(&self, scheme: Scheme, dwell_s: f64) -> Timing {
        let t = self.for_scheme(scheme);
        if !(t.scheme_lengths && scheme == Scheme::Symmetric && dwell_s.is_finite()) {
            return t;
        }
        let p = (SYMMETRIC_PRELIMINARY_SHARE * dwell_s).round();
        Timing { preliminary_s: p.clamp(SYMMETRIC_PRELIMINARY_S, FAST_PRELIMINARY_S), ..t }
    }

    /// The fine dwells of `scheme` in the order this timing takes them, from the
    /// last preliminary position, and the classic scheme's closing check dwell
    /// (back at the first fine position) unless [`Timing::check`] is off.
    pub fn order(&self, scheme: Scheme, plus_position: u8, dwell_s: f64) -> Vec<PlannedDwell> {
        let from = self.preliminary_positions[1];
        let opposite = (plus_position + POSITIONS / 2) % POSITIONS;
        let nearer = steps_between(from, opposite) < steps_between(from, plus_position);
        // The symmetric scheme is the same whichever of the pair it calls "+": it
        // starts at the nearer.
        let plus_position = if self.nearer_first && nearer && scheme == Scheme::Symmetric {
            opposite
        } else {
            plus_position
        };
        let mut p = plan(scheme, plus_position, dwell_s);
        if self.nearer_first && nearer && scheme == Scheme::Classic {
            p.swap(0, 1);
        }
        let check_s = self.check.seconds(dwell_s);
        if scheme == Scheme::Classic && check_s > 0.0 {
            p.push(PlannedDwell {
                kind: DwellKind::Check,
                position: p[0].position,
                dwell_s: check_s,
            });
        }
        p
    }

    /// The same timing without the closing check dwell.
    pub fn without_check(&self) -> Timing {
        Timing { check: CheckDwell::Off, ..self.clone() }
    }
}

/// Platform angle of a position, degrees.
pub fn position_deg(position: u8) -> f64 {
    position as f64 * STEP_DEG
}

/// Steps of the shorter turn between two positions (8 for a reversal).
pub fn steps_between(from: u8, to: u8) -> u8 {
    let d = (to as i16 - from as i16).rem_euclid(POSITIONS as i16) as u8;
    d.min(POSITIONS - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_have_equal_total_dwell_and_are_palindromic() {
        for s in [Scheme::Classic, Scheme::Symmetric, Scheme::Multi(16), Scheme::Multi(4)] {
            let p = plan(s, 4, 230.0);
            let total: f64 = p.iter().map(|d| d.dwell_s).sum();
            assert!((total - 460.0).abs() < 1e-9, "{s:?}");
        }
        let m = plan(Scheme::Multi(16), 3, 230.0);
        let pos: Vec<u8> = m.iter().map(|d| d.position).collect();
        let mut rev = pos.clone();
        rev.reverse();
        assert_eq!(pos, rev);
        assert_eq!(steps_between(15, 1), 2);
        assert_eq!(steps_between(4, 12), 8);
        assert!(Scheme::parse("multi:5").is_err());
        assert!(Scheme::parse("zigzag").is_err());
    }

    #[test]
    fn a_unit_on_its_own_takes_the_quickest_checked_scheme_and_a_vehicle_the_papers() {
        use crate::field::FieldKind::{Earth, Vehicle};
        let auto = CheckDwell::default();
        assert_eq!(Scheme::default_for(Earth, auto), Scheme::Symmetric);
        // No check asked for: the classic "+ −", one reversal fewer; the classic
        // scheme's check dwell given a length: the classic scheme.
        assert_eq!(Scheme::default_for(Earth, CheckDwell::Off), Scheme::Classic);
        assert_eq!(Scheme::default_for(Earth, CheckDwell::Fixed(30.0)), Scheme::Classic);
        assert_eq!(Scheme::default_for(Vehicle, auto), Scheme::Classic);
        assert_eq!(Scheme::default_for(Vehicle, CheckDwell::Off), Scheme::Classic);
    }

    #[test]
    fn the_symmetric_scheme_takes_its_own_fast_lengths_where_none_are_given() {
        let fast = Timing::fast_default();
        let sym = fast.for_scheme(Scheme::Symmetric);
        assert_eq!((sym.preliminary_s, sym.dwell_step_s), (1.0, 0.1));
        // Everything else as the fast timing has it.
        assert_eq!(
            Timing { preliminary_s: 3.0, dwell_step_s: 1.0, ..sym.clone() },
            fast,
            "{sym:?}"
        );
        // The classic scheme keeps 3 s and whole seconds (a vehicle's plans stay as
        // they were), as do a preliminary given and the seed's timing.
        for (t, s) in [
            (fast.clone(), Scheme::Classic),
            (fast.clone(), Scheme::Multi(16)),
            (Timing::fast(3.0), Scheme::Symmetric),
            (Timing::fast(5.0), Scheme::Symmetric),
            (Timing::seed(SEED_PRELIMINARY_S), Scheme::Symmetric),
        ] {
            assert_eq!(t.for_scheme(s), t, "{s:?}");
        }
        // Asked twice, the same.
        assert_eq!(sym.for_scheme(Scheme::Symmetric), sym);
        // Its preliminaries grow with its dwell: 1 s at 55.7° and 10′ (107 s), 3 s
        // at 70° (290 s), never under 1 s nor over 3 s; the others' stay.
        let pre = |d: f64| fast.fitted_to(Scheme::Symmetric, d).preliminary_s;
        assert_eq!(
            [pre(20.0), pre(107.0), pre(149.0), pre(151.0), pre(290.0), pre(5e4)],
            [1.0, 1.0, 1.0, 2.0, 3.0, 3.0]
        );
        assert_eq!(fast.fitted_to(Scheme::Symmetric, 290.0).dwell_step_s, 0.1);
        assert_eq!(fast.fitted_to(Scheme::Classic, 290.0), fast);
        assert_eq!(Timing::fast(1.5).fitted_to(Scheme::Symmetric, 290.0), Timing::fast(1.5));
        // 4 s less of preliminaries: two dwells 2 s shorter each.
        let t = |tm: &Timing| {
            crate::solve::target::expected_device_time_s(Scheme::Symmetric, 100.0, tm)
        };
        assert!((t(&fast) - t(&sym) - 4.0).abs() < 1e-9, "{} {}", t(&fast), t(&sym));
    }

    #[test]
    fn the_fast_timing_starts_a_two_position_scheme_at_the_nearer_of_its_pair() {
        // From the last preliminary position (1), "+" at 12 is 5 steps away and its
        // opposite (4) 3: both schemes start at 4.
        let fast = Timing::fast(FAST_PRELIMINARY_S).without_check();
        let pos = |s| fast.order(s, 12, 100.0).iter().map(|d| d.position).collect::<Vec<_>>();
        assert_eq!(pos(Scheme::Classic), [4, 12]);
        assert_eq!(pos(Scheme::Symmetric), [4, 12, 4]);
        // Its halves and whole keep their roles: "+" twice for half the dwell.
        let sym = fast.order(Scheme::Symmetric, 12, 100.0);
        let kinds: Vec<_> = sym.iter().map(|d| (d.kind, d.dwell_s)).collect();
        assert_eq!(
            kinds,
            [(DwellKind::Plus, 50.0), (DwellKind::Minus, 100.0), (DwellKind::Plus2, 50.0)]
        );
        // The nearer already first, and the seed's timing: as planned.
        assert_eq!(
            fast.order(Scheme::Symmetric, 3, 100.0).iter().map(|d| d.position).collect::<Vec<_>>(),
            [3, 11, 3]
        );
        let seed = Timing::seed(SEED_PRELIMINARY_S).without_check();
        let p: Vec<u8> =
            seed.order(Scheme::Symmetric, 12, 100.0).iter().map(|d| d.position).collect();
        assert_eq!(p, [12, 4, 12]);
        // On average over where "+" falls, the turn to the first fine dwell is
        // 2 steps instead of 4: 2 s of device time.
        let t = |s| crate::solve::target::expected_device_time_s(s, 100.0, &fast);
        let plain = Timing { nearer_first: false, ..fast.clone() };
        let t_plain =
            crate::solve::target::expected_device_time_s(Scheme::Symmetric, 100.0, &plain);
        assert!(
            (t_plain - t(Scheme::Symmetric) - 2.0).abs() < 0.1,
            "{t_plain} {}",
            t(Scheme::Symmetric)
        );
        assert!((t(Scheme::Symmetric) - t(Scheme::Classic) - 8.5).abs() < 0.1);
    }
}
