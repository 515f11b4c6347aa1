//! The simulated measurement unit: physics and firmware ([`unit`](mod@unit)), line faults
//! ([`line`](mod@line)), its scenario ([`scenario`]) and the standalone server ([`server`]).
//! It speaks `docs/protocol.md` exactly as firmware would; `docs/simulator.md` gives
//! the model and where every number comes from. It is never chosen silently: only
//! `--port sim…` or `gyrocompass sim` start it.

pub mod line;
pub mod scenario;
pub mod server;
pub mod unit;

pub use scenario::Scenario;
pub use unit::SimUnit;

/// The scenario as `KEY=VALUE,…` with the latitude resolved, for provenance.
pub fn describe(sc: &Scenario, lat_deg: f64) -> String {
    let mut s = format!(
        "azimuth={},pitch={},roll={},lat={},profile={},seed={},speed={}",
        sc.azimuth, sc.pitch, sc.roll, lat_deg, sc.profile, sc.seed, sc.speed
    );
    let d = Scenario::default();
    let extra: [(&str, bool, String); 19] = [
        ("trend", sc.trend != d.trend, sc.trend.to_string()),
        ("walk", sc.walk != d.walk, sc.walk.to_string()),
        ("mag_oe", sc.mag_oe.is_some(), format!("{}", sc.mag_oe.unwrap_or(0.0))),
        ("field", sc.field != d.field, sc.field.name().to_string()),
        ("lon", sc.lon.is_some(), format!("{}", sc.lon.unwrap_or(0.0))),
        ("date", sc.date.is_some(), sc.date.clone().unwrap_or_default()),
        ("anomaly_oe", sc.anomaly_oe != d.anomaly_oe, sc.anomaly_oe.to_string()),
        ("ber", sc.ber != d.ber, sc.ber.to_string()),
        ("drop", sc.drop != d.drop, sc.drop.to_string()),
        ("insert", sc.insert != d.insert, sc.insert.to_string()),
        ("late", sc.late != d.late, sc.late.to_string()),
        ("late_ms", sc.late_ms != d.late_ms, sc.late_ms.to_string()),
        ("lose", sc.lose != d.lose, sc.lose.to_string()),
        ("clutch_fail", sc.clutch_fail.is_some(), format!("{}", sc.clutch_fail.unwrap_or(0))),
        ("bump_at", sc.bump_at.is_some(), format!("{}", sc.bump_at.unwrap_or(0.0))),
        ("bump_az", sc.bump_at.is_some(), sc.bump_az.to_string()),
        ("bump_tilt", sc.bump_at.is_some(), sc.bump_tilt.to_string()),
        (
            "power_cycle_at",
            sc.power_cycle_at.is_some(),
            format!("{}", sc.power_cycle_at.unwrap_or(0.0)),
        ),
        ("break", sc.break_rule.is_some(), sc.break_rule.unwrap_or("").to_string()),
    ];
    for (k, on, v) in extra {
        if on {
            s.push_str(&format!(",{k}={v}"));
        }
    }
    if sc.address != d.address {
        s.push_str(&format!(",address={}", sc.address));
    }
    s
}
