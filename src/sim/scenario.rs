//! The simulated unit's scenario: the truth it stands in, its instrument profile,
//! its clock and the faults it injects, from a `KEY=VALUE,…` string or a TOML file.

use serde::{Deserialize, Serialize};

use crate::profile::Profile;

/// Everything that defines one simulated unit and its surroundings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// True azimuth of the reference axis, degrees clockwise from true north.
    pub azimuth: f64,
    /// Pitch of the housing, degrees (nose up positive).
    pub pitch: f64,
    /// Roll of the housing, degrees (right side down positive).
    pub roll: f64,
    /// Site latitude, degrees; `None` = the latitude the host was given.
    pub lat: Option<f64>,
    /// Instrument profile name.
    pub profile: String,
    /// Seed of every random draw of this unit.
    pub seed: u64,
    /// Clock: 0 = virtual (as fast as the host asks), 1 = real time, s = s × real time.
    pub speed: f64,
    /// Unit address on the bus.
    pub address: u8,
    /// Line rate used for the virtual line time of each exchange, baud.
    pub baud: u32,
    /// Drift trend, °/h per hour (actual, not a priori).
    pub trend: f64,
    /// Bias random walk, °/h/√h (actual).
    pub walk: f64,
    /// Magnetic field σ per horizontal component, Oe; `None` = the profile's
    /// (with `field = vehicle`).
    pub mag_oe: Option<f64>,
    /// The field the unit stands in: `vehicle` (a random field of σ `mag_oe`) or
    /// `earth` (the World Magnetic Model's at `lat`, `lon` and `date`, plus an
    /// anomaly drawn with σ `anomaly_oe` per horizontal component).
    pub field: crate::field::FieldKind,
    /// Site longitude, degrees east (`field = earth`).
    pub lon: Option<f64>,
    /// The field model's date, YYYY-MM-DD (`field = earth`; `None`: today, UTC).
    pub date: Option<String>,
    /// σ of the drawn anomaly per horizontal component, Oe (`field = earth`).
    pub anomaly_oe: f64,
    /// Bit error rate on the line, per bit, both directions.
    pub ber: f64,
    /// Probability that a byte is dropped on the line.
    pub drop: f64,
    /// Probability that a garbage byte is inserted after a byte.
    pub insert: f64,
    /// Probability that a reply is late.
    pub late: f64,
    /// Delay of a late reply, ms of device time.
    pub late_ms: f64,
    /// Probability that a reply is lost entirely.
    pub lose: f64,
    /// Position at which the clutch fails to lock (`None`: never).
    pub clutch_fail: Option<u8>,
    /// Device time of a bump, s since power-up (`None`: no bump).
    pub bump_at: Option<f64>,
    /// Azimuth step of the bump, degrees.
    pub bump_az: f64,
    /// Pitch and roll step of the bump, degrees.
    pub bump_tilt: f64,
    /// Device time of a power cycle, s since power-up (`None`: none).
    pub power_cycle_at: Option<f64>,
    /// Device time from which the gyro counter is frozen, s (`None`: never).
    pub counter_stuck_at: Option<f64>,
    /// Device time from which the gyro counter reads its largest value, s (`None`: never).
    pub counter_saturate_at: Option<f64>,
    /// One rule of `docs/protocol.md` §10 this unit breaks (a [`MUTATIONS`] id), for
    /// testing `conformance`; `None`: it keeps every rule. (Only in a scenario
    /// string, `break=ID`.)
    #[serde(skip)]
    pub break_rule: Option<&'static str>,
}

/// The ways a simulated unit can break one rule of `docs/protocol.md` §10
/// (`sim:break=ID`): (id, the rule it breaks, how). `conformance` must fail each
/// with its rule, and pass the unit that breaks none (`conformance::tests`).
pub const MUTATIONS: &[(&str, &str, &str)] = &[
    ("C1", "C1", "IDENTIFY gives protocol version 2"),
    ("C2", "C2", "replies carry the request's seq + 1"),
    ("C3", "C3", "frames to every address are answered"),
    ("C4", "C4", "a frame with a bad CRC is answered (NAK UNKNOWN_TYPE, seq 0)"),
    ("C5", "C5", "an unknown type is refused with BAD_LENGTH"),
    ("C6", "C6", "a wrong length is refused with detail 0"),
    ("C7", "C7", "the state is checked before the range"),
    ("C8", "C8", "a field out of range is refused with detail 0"),
    ("C9", "C9", "no retry cache: a retried request is executed again"),
    ("C10", "C10", "PONG carries the uptime of the previous request"),
    ("C11", "C11", "ROTATE to the position held says eta 1 ms"),
    ("C12", "C12", "the clutch locks 50 ms after lock_at_us"),
    ("C13", "C13", "time_us is the start of the sample's period, not its end"),
    ("C13i", "C13", "indices are period numbers, not a count of stored samples"),
    ("C14", "C14", "START_RUN of the active run again is WRONG_STATE"),
    ("C15", "C15", "STOP_RUN of an unrelated run while Idle names the run just stopped"),
    ("C16", "C16", "READ_SAMPLES ignores max_count (up to 8)"),
    ("C17", "C17", "SELF_TEST replies at once"),
    ("C18", "C18", "the retry cache survives RESET"),
    ("F1", "F1", "overrun is cleared at STOP_RUN"),
    ("F1r", "F1", "unexpected_reset is not cleared at RESET"),
];

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            azimuth: 37.5,
            pitch: 0.8,
            roll: -0.4,
            lat: None,
            profile: "dup4".into(),
            seed: 1,
            speed: 0.0,
            address: 1,
            baud: 115_200,
            trend: 0.0,
            walk: 0.0,
            mag_oe: None,
            field: crate::field::FieldKind::Vehicle,
            lon: None,
            date: None,
            anomaly_oe: crate::field::DEFAULT_ANOMALY_OE,
            ber: 0.0,
            drop: 0.0,
            insert: 0.0,
            late: 0.0,
            late_ms: 150.0,
            lose: 0.0,
            clutch_fail: None,
            bump_at: None,
            bump_az: 0.5,
            bump_tilt: 0.2,
            power_cycle_at: None,
            counter_stuck_at: None,
            counter_saturate_at: None,
            break_rule: None,
        }
    }
}

/// Slowest real-time factor of a simulated unit's clock (speed 0 is the virtual clock).
pub const MIN_SPEED: f64 = 0.01;
/// Fastest real-time factor: beyond it a real-clock unit outruns the host's reads.
pub const MAX_SPEED: f64 = 1000.0;

/// The keys of a scenario string, with their meaning (for `--help` and errors).
pub const KEYS: &[(&str, &str)] = &[
    ("azimuth", "true azimuth of the reference axis, deg (default 37.5)"),
    ("pitch", "pitch, deg, |pitch| ≤ 10 (default 0.8)"),
    ("roll", "roll, deg, |roll| ≤ 10 (default -0.4)"),
    ("lat", "site latitude, deg (default: the host's site latitude)"),
    ("profile", "dup4 | dup4m | precision (default dup4)"),
    ("seed", "seed of all random draws (default 1)"),
    ("speed", "0 virtual clock, 1 real time, s = s × real time (default 0)"),
    ("address", "bus address 1–247 (default 1)"),
    ("baud", "line rate for virtual line time (default 115200)"),
    ("trend", "drift trend, °/h per hour (default 0)"),
    ("walk", "bias random walk, °/h/√h (default 0)"),
    ("mag_oe", "magnetic field σ per horizontal axis, Oe (default: profile)"),
    ("field", "vehicle (a random field of σ mag_oe) | earth (WMM at lat, lon, date + anomaly) (default vehicle)"),
    ("lon", "site longitude, deg east (field=earth)"),
    ("date", "field model date, YYYY-MM-DD (field=earth; default today, UTC)"),
    ("anomaly_oe", "σ of the drawn field anomaly per horizontal axis, Oe (field=earth; default 0.1)"),
    ("ber", "bit error rate per bit (default 0)"),
    ("drop", "probability a byte is dropped (default 0)"),
    ("insert", "probability a garbage byte is inserted (default 0)"),
    ("late", "probability a reply is late (default 0)"),
    ("late_ms", "delay of a late reply, ms (default 150)"),
    ("lose", "probability a reply is lost (default 0)"),
    ("clutch_fail", "position 0–15 where the clutch fails to lock (default none)"),
    ("bump_at", "device time of a bump, s (default none)"),
    ("bump_az", "azimuth step of the bump, deg (default 0.5)"),
    ("bump_tilt", "tilt step of the bump, deg (default 0.2)"),
    ("power_cycle_at", "device time of a power cycle, s (default none)"),
    ("counter_stuck_at", "device time from which the gyro counter is frozen, s (default none)"),
    (
        "counter_saturate_at",
        "device time from which the gyro counter reads i64::MAX, s (default none)",
    ),
    ("break", "a rule of docs/protocol.md §10 to break, for testing conformance (default none)"),
];

fn num(key: &str, v: &str) -> Result<f64, crate::error::InputError> {
    let x: f64 = v.trim().parse().map_err(|_| format!("sim key `{key}`: `{v}` is not a number"))?;
    if !x.is_finite() {
        return Err(format!("sim key `{key}`: `{v}` is not a finite number").into());
    }
    Ok(x)
}

fn prob(key: &str, v: &str) -> Result<f64, crate::error::InputError> {
    let x = num(key, v)?;
    if !(0.0..=1.0).contains(&x) {
        return Err(format!("sim key `{key}`: {x} is not a probability in [0, 1]").into());
    }
    Ok(x)
}

impl Scenario {
    /// Parse `KEY=VALUE,…` (the part after `sim:`); an empty string gives the defaults.
    pub fn parse(spec: &str) -> Result<Scenario, crate::error::InputError> {
        let mut s = Scenario::default();
        let mut seen: Vec<&str> = vec![];
        for item in spec.split(',').map(str::trim).filter(|x| !x.is_empty()) {
            let (k, v) = item
                .split_once('=')
                .ok_or_else(|| format!("sim scenario item `{item}` is not KEY=VALUE"))?;
            let k = k.trim();
            if seen.contains(&k) {
                return Err(format!("sim key `{k}` is given twice").into());
            }
            seen.push(k);
            s.set(k, v.trim())?;
        }
        s.validate()?;
        Ok(s)
    }

    /// Set one key.
    pub fn set(&mut self, k: &str, v: &str) -> Result<(), crate::error::InputError> {
        match k {
            "azimuth" => self.azimuth = num(k, v)?,
            "pitch" => self.pitch = num(k, v)?,
            "roll" => self.roll = num(k, v)?,
            "lat" => self.lat = Some(num(k, v)?),
            "profile" => self.profile = v.to_string(),
            "seed" => {
                self.seed = v
                    .parse()
                    .map_err(|_| format!("sim key `seed`: `{v}` is not an unsigned integer"))?
            }
            "speed" => self.speed = num(k, v)?,
            "address" => {
                self.address =
                    v.parse().map_err(|_| format!("sim key `address`: `{v}` is not 1–247"))?
            }
            "baud" => {
                self.baud = v.parse().map_err(|_| format!("sim key `baud`: `{v}` is not a rate"))?
            }
            "trend" => self.trend = num(k, v)?,
            "walk" => self.walk = num(k, v)?,
            "mag_oe" => self.mag_oe = Some(num(k, v)?),
            "field" => self.field = v.parse().map_err(|e| format!("sim key `field`: {e}"))?,
            "lon" => self.lon = Some(num(k, v)?),
            "date" => self.date = Some(v.to_string()),
            "anomaly_oe" => self.anomaly_oe = num(k, v)?,
            "ber" => self.ber = prob(k, v)?,
            "drop" => self.drop = prob(k, v)?,
            "insert" => self.insert = prob(k, v)?,
            "late" => self.late = prob(k, v)?,
            "late_ms" => self.late_ms = num(k, v)?,
            "lose" => self.lose = prob(k, v)?,
            "clutch_fail" => {
                self.clutch_fail = Some(
                    v.parse().map_err(|_| format!("sim key `clutch_fail`: `{v}` is not 0–15"))?,
                )
            }
            "bump_at" => self.bump_at = Some(num(k, v)?),
            "bump_az" => self.bump_az = num(k, v)?,
            "bump_tilt" => self.bump_tilt = num(k, v)?,
            "power_cycle_at" => self.power_cycle_at = Some(num(k, v)?),
            "counter_stuck_at" => self.counter_stuck_at = Some(num(k, v)?),
            "counter_saturate_at" => self.counter_saturate_at = Some(num(k, v)?),
            "break" => {
                let id = MUTATIONS.iter().find(|m| m.0 == v).map(|m| m.0).ok_or_else(|| {
                    let ids: Vec<&str> = MUTATIONS.iter().map(|m| m.0).collect();
                    format!("sim key `break`: `{v}` is none of {}", ids.join(", "))
                })?;
                self.break_rule = Some(id);
            }
            _ => {
                let known: Vec<&str> = KEYS.iter().map(|(k, _)| *k).collect();
                return Err(format!("unknown sim key `{k}`; known: {}", known.join(", ")).into());
            }
        }
        Ok(())
    }

    /// Check ranges: every number finite and in its range, whatever the source
    /// (string, TOML, `--set`).
    pub fn validate(&self) -> Result<(), crate::error::InputError> {
        let opt = |x: Option<f64>| x.unwrap_or(0.0);
        for (k, v, lo, hi) in [
            ("azimuth", self.azimuth, -1e6, 1e6),
            ("pitch", self.pitch, -10.0, 10.0),
            ("roll", self.roll, -10.0, 10.0),
            ("trend", self.trend, 0.0, 100.0),
            ("walk", self.walk, 0.0, 10.0),
            ("mag_oe", opt(self.mag_oe), 0.0, 10.0),
            ("lon", opt(self.lon), -180.0, 180.0),
            ("anomaly_oe", self.anomaly_oe, 0.0, crate::field::MAX_ANOMALY_OE),
            ("late_ms", self.late_ms, 0.0, 10_000.0),
            ("bump_at", opt(self.bump_at), 0.0, 1e9),
            ("bump_az", self.bump_az, -10.0, 10.0),
            ("bump_tilt", self.bump_tilt, -10.0, 10.0),
            ("power_cycle_at", opt(self.power_cycle_at), 0.0, 1e9),
            ("counter_stuck_at", opt(self.counter_stuck_at), 0.0, 1e9),
            ("counter_saturate_at", opt(self.counter_saturate_at), 0.0, 1e9),
            ("ber", self.ber, 0.0, 1.0),
            ("drop", self.drop, 0.0, 1.0),
            ("insert", self.insert, 0.0, 1.0),
            ("late", self.late, 0.0, 1.0),
            ("lose", self.lose, 0.0, 1.0),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(format!("sim key `{k}`: {v} is outside {lo}…{hi}").into());
            }
        }
        if self.speed != 0.0 && !(MIN_SPEED..=MAX_SPEED).contains(&self.speed) {
            return Err(format!(
                "sim key `speed`: {} is not 0 (virtual clock) or a factor from {MIN_SPEED} to {MAX_SPEED}",
                self.speed
            ).into());
        }
        if self.pitch.abs() > 10.0 || self.roll.abs() > 10.0 {
            return Err(format!(
                "sim: pitch {}° / roll {}° beyond ±10° (the unit's tilt range)",
                self.pitch, self.roll
            )
            .into());
        }
        if let Some(l) = self.lat {
            crate::site::WorldLatitude::from_deg(l).map_err(|e| format!("sim key `lat`: {e}"))?;
        }
        Profile::by_name(&self.profile).map_err(|e| format!("sim key `profile`: {e}"))?;
        if !(1..=247).contains(&self.address) {
            return Err(format!("sim key `address`: {} is not 1–247", self.address).into());
        }
        if !(1200..=4_000_000).contains(&self.baud) {
            return Err(format!("sim key `baud`: {} is too low", self.baud).into());
        }
        if let Some(p) = self.clutch_fail {
            if p > 15 {
                return Err(format!("sim key `clutch_fail`: {p} is not a position 0–15").into());
            }
        }
        for (k, v) in [("trend", self.trend), ("walk", self.walk), ("late_ms", self.late_ms)] {
            if v < 0.0 {
                return Err(format!("sim key `{k}`: {v} must be ≥ 0").into());
            }
        }
        if let Some(d) = &self.date {
            let d = crate::field::Date::parse(d).map_err(|e| format!("sim key `date`: {e}"))?;
            let (first, last) = crate::field::Date::validity();
            if d < first || d > last {
                return Err(format!(
                    "sim key `date`: {d} is outside the World Magnetic Model's {first} to {last}"
                )
                .into());
            }
        }
        if self.field == crate::field::FieldKind::Earth && self.lon.is_none() {
            return Err("sim key `field`: earth needs the site's longitude, lon=…".into());
        }
        if let Some(m) = self.mag_oe {
            if m < 0.0 {
                return Err(format!("sim key `mag_oe`: {m} must be ≥ 0").into());
            }
        }
        Ok(())
    }

    /// The `KEY=VALUE,…` string of this scenario: the keys that differ from the
    /// defaults, in the order of [`KEYS`]; `Scenario::parse` of it gives it back.
    pub fn spec(&self) -> String {
        let v = serde_json::to_value(self).unwrap_or_default();
        let d = serde_json::to_value(Scenario::default()).unwrap_or_default();
        let mut items = vec![];
        for (k, _) in KEYS {
            let (x, y) = (&v[*k], &d[*k]);
            if x != y && !x.is_null() {
                let text = match x {
                    serde_json::Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                items.push(format!("{k}={text}"));
            }
        }
        items.join(",")
    }

    /// The profile this scenario names.
    pub fn profile(&self) -> Profile {
        Profile::by_name(&self.profile).expect("validated")
    }

    /// Whether any line fault is switched on.
    pub fn has_line_faults(&self) -> bool {
        self.ber > 0.0 || self.drop > 0.0 || self.insert > 0.0 || self.late > 0.0 || self.lose > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_keys_and_errors() {
        let s = Scenario::parse(
            "azimuth=123.4,pitch=1.5,roll=-0.7,lat=55.7,profile=dup4,seed=7,speed=0",
        )
        .unwrap();
        assert_eq!((s.azimuth, s.pitch, s.roll, s.lat, s.seed), (123.4, 1.5, -0.7, Some(55.7), 7));
        assert_eq!(Scenario::parse("").unwrap(), Scenario::default());
        for bad in [
            "azimth=3",
            "azimuth=abc",
            "pitch=20",
            "profile=foo",
            "ber=2",
            "seed=-1",
            "azimuth",
            "lat=nan",
            "clutch_fail=16",
        ] {
            assert!(Scenario::parse(bad).is_err(), "{bad}");
        }
        let e = Scenario::parse("azimth=3").unwrap_err();
        let e = e.as_str();
        assert!(e.contains("unknown sim key `azimth`") && e.contains("azimuth"), "{e}");
    }
}
