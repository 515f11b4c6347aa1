//! Survey plans: reading one (bounded) and checking every value.

use std::path::{Path, PathBuf};

use super::*;

/// Largest plan file, bytes.
pub const MAX_PLAN_BYTES: u64 = 1 << 20;

/// Read a plan (at most [`MAX_PLAN_BYTES`]).
pub fn load_plan(path: &Path) -> Result<Plan, crate::error::InputError> {
    let text = crate::files::read_text(path, MAX_PLAN_BYTES).map_err(|e| format!("plan {e}"))?;
    parse_plan(&text).map_err(|e| format!("plan {}: {e}", path.display()).into())
}

/// Parse and check a plan's text: every value in its range.
pub fn parse_plan(text: &str) -> Result<Plan, crate::error::InputError> {
    let plan: Plan = toml::from_str(text).map_err(|e| e.to_string())?;

    if plan.station.is_empty() {
        return Err("no [[station]]".into());
    }
    if let Some(f) = &plan.on_failure {
        OnFailure::parse(f)?;
    }
    let mut ids = std::collections::HashSet::new();
    for s in &plan.station {
        if !ids.insert(&s.id) {
            return Err(format!("station `{}` appears twice", s.id).into());
        }
        check_station(s)?;
    }
    if let Some(b) = plan.baud {
        if !(300..=4_000_000).contains(&b) {
            return Err(format!("baud {b} is outside 300…4000000").into());
        }
    }
    if plan.retry_on_motion.is_some_and(|r| r > 10) {
        return Err("retry_on_motion: at most 10".into());
    }
    if let Some(t) = &plan.target_p90 {
        let deg = crate::units::parse_angle_deg(t).map_err(|e| format!("target_p90: {e}"))?;
        if !(deg.is_finite() && deg > 0.0 && deg < 180.0) {
            return Err(format!("target_p90 = \"{t}\": a bound above 0 and below 180°").into());
        }
        if plan.dwell.is_some() {
            return Err(
                "give `dwell` or `target_p90`, not both: a target chooses the dwells".into()
            );
        }
    } else if plan.max_time.is_some() {
        return Err("`max_time` needs a `target_p90`".into());
    }
    for (k, v) in
        [("dwell", &plan.dwell), ("preliminary", &plan.preliminary), ("max_time", &plan.max_time)]
    {
        if let Some(v) = v {
            crate::units::parse_duration_s(v).map_err(|e| format!("{k}: {e}"))?;
        }
    }
    if let Some(v) = &plan.heading_check {
        crate::scheme::CheckDwell::parse(v).map_err(|e| format!("heading_check: {e}"))?;
    }
    if plan.station.len() > 10_000 {
        return Err(format!("{} stations: at most 10000", plan.station.len()).into());
    }
    Ok(plan)
}

/// One station's values, each in its range.
fn check_station(s: &Station) -> Result<(), crate::error::InputError> {
    if s.repeats == 0 || s.repeats > 100 {
        return Err(format!("station `{}`: repeats {} is not 1–100", s.id, s.repeats).into());
    }
    if let Some(l) = s.lat {
        crate::site::Latitude::from_deg(l).map_err(|e| format!("station `{}`: {e}", s.id))?;
    }
    if let Some(l) = s.lon {
        crate::site::Longitude::from_deg(l).map_err(|e| format!("station `{}`: {e}", s.id))?;
    }
    for (k, v, lo, hi) in [
        ("lat_sigma_arcsec", s.lat_sigma_arcsec, 0.0, 1e6),
        ("height", s.height, -12_000.0, 10_000.0),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(format!("station `{}`: {k} = {v} is outside {lo}…{hi}", s.id).into());
            }
        }
    }
    if let Some(k) = s.known_azimuth {
        // A true azimuth as surveyed: 0 ≤ k < 360, never taken modulo 360 (a 400
        // is a typo or gon, not 40°).
        if !(k.is_finite() && (0.0..360.0).contains(&k)) {
            return Err(format!(
                "station `{}`: known_azimuth = {k} is not a true azimuth in degrees, 0 ≤ a < 360",
                s.id
            )
            .into());
        }
    }
    for l in &s.lines {
        if !(l.angle.is_finite() && (0.0..360.0).contains(&l.angle)) {
            return Err(format!(
                "station `{}`, line to `{}`: angle = {} is not 0 ≤ a < 360 degrees",
                s.id, l.to, l.angle
            )
            .into());
        }
        if !(l.sigma_arcsec.is_finite() && (0.0..=36_000.0).contains(&l.sigma_arcsec)) {
            return Err(format!(
                "station `{}`, line to `{}`: sigma_arcsec = {} is not 0–36000",
                s.id, l.to, l.sigma_arcsec
            )
            .into());
        }
        for (k, v, lo, hi) in [
            ("distance_m", l.distance_m, 0.0, 100_000.0),
            ("distance_sigma_m", l.distance_sigma_m, 0.0, 1_000.0),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > lo && *v <= hi)) {
                return Err(format!(
                    "station `{}`, line to `{}`: {k} = {v} is not above {lo} and at most {hi} m",
                    s.id, l.to
                )
                .into());
            }
        }
        if l.distance_sigma_m.is_some() && l.distance_m.is_none() {
            return Err(format!(
                "station `{}`, line to `{}`: distance_sigma_m without distance_m",
                s.id, l.to
            )
            .into());
        }
        if l.to.is_empty() || l.to.len() > 100 || l.to.chars().any(char::is_control) {
            return Err(format!(
                "station `{}`: a line's `to` must be 1–100 printable characters",
                s.id
            )
            .into());
        }
    }
    if s.id.is_empty() || s.id.len() > 100 || s.id.chars().any(char::is_control) {
        return Err(
            format!("station id `{}`: 1–100 printable characters", s.id.escape_debug()).into()
        );
    }
    Ok(())
}

/// The journal path of a plan.
pub fn journal_path(plan: &Plan, plan_path: &Path) -> PathBuf {
    let base = plan_path.parent().unwrap_or(Path::new("."));
    match &plan.journal {
        Some(j) => base.join(j),
        None => plan_path.with_extension("jsonl"),
    }
}
