//! `gyrocompass plan`: before measuring, what each scheme would do at a site: its
//! dwells, its expected device time, and its expected σ and p90, from the same
//! model the a priori budget uses.

use clap::Args as ClapArgs;
use gyrocompass::units::format_dwell_s;

use gyrocompass::field::FieldKind;
use gyrocompass::job::{Job, JobSpec};
use gyrocompass::scheme::Scheme;
use gyrocompass::site::{Latitude, Site};

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass plan`.
#[derive(ClapArgs)]
pub struct Args {
    /// Site latitude, degrees.
    #[arg(long, env = "GYROCOMPASS_LAT", allow_negative_numbers = true, value_parser = parse_lat_deg)]
    pub lat: Latitude,
    #[command(flatten)]
    pub until: TargetArgs,
    /// The "+" dwell, when neither --target nor --max-time is given.
    #[arg(long = "dwell", value_name = "DURATION", default_value = "230s", value_parser = parse_seconds)]
    pub dwell_s: f64,
    /// Each preliminary dwell [default: 10s; 3s with --target or --max-time].
    #[arg(long = "preliminary", value_name = "DURATION", value_parser = parse_seconds)]
    pub preliminary_s: Option<f64>,
    /// Instrument profile [default: dup4].
    #[arg(long, env = "GYROCOMPASS_PROFILE")]
    pub profile: Option<String>,
    /// A profile file (TOML, as `characterise --profile-out` writes it) instead of a named profile.
    #[arg(long, value_name = "FILE")]
    pub profile_file: Option<std::path::PathBuf>,
    /// Schemes to compare, comma-separated.
    #[arg(long, default_value = "classic,symmetric,multi")]
    pub scheme: String,
    #[command(flatten)]
    pub site: FieldArgs,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let profile = host_profile(a.profile.as_deref(), "dup4", a.profile_file.as_deref())?;
    let timing = a.until.timing(a.preliminary_s);
    let mut rows = vec![];
    if a.scheme.split(',').all(|s| s.trim().is_empty()) {
        return Err(usage(format!(
            "--scheme `{}`: give at least one scheme (classic, symmetric, multi, multi:N; a comma-separated list)",
            a.scheme
        )));
    }
    // With the longitude known, both fields side by side (the one asked for
    // first), so a crew sees what standing clear of the vehicle buys.
    let other = match a.site.field {
        FieldKind::Vehicle => FieldKind::Earth,
        FieldKind::Earth => FieldKind::Vehicle,
    };
    // The field asked for must be had before anything is planned with it.
    a.site.field().at(a.lat.deg(), a.site.lon.map(|l| l.deg())).map_err(field_error)?;
    let mut fields = vec![a.site.field];
    if a.site.lon.is_some() {
        fields.push(other);
    }
    for name in a.scheme.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let scheme = Scheme::parse(name).map_err(usage)?;
        for &kind in &fields {
            // The job `measure` would run with these flags, planned as it plans it.
            let chosen = Job::new(JobSpec {
                timing: timing.clone(),
                until: a.until.until(a.dwell_s),
                field: gyrocompass::field::Field { kind, ..a.site.field() },
                ..JobSpec::new(a.site.site(Site::at(a.lat)), scheme, profile.clone())
            });
            let mut r = match chosen {
                Ok(job) => row(&job),
                Err(e) => {
                    serde_json::json!({"scheme": scheme.name(), "field": kind.name(), "error": e.to_string()})
                }
            };
            if kind != a.site.field {
                // The comparison: its failure is no reason to fail the plan asked for.
                r["comparison"] = true.into();
            }
            rows.push(r);
        }
    }
    // Nothing to plan is an error, as `measure --target` makes it: a script that
    // asks `plan` first learns it from the exit code.
    let asked: Vec<&serde_json::Value> = rows.iter().filter(|r| r["comparison"] != true).collect();
    if !asked.is_empty() && asked.iter().all(|r| r["error"].is_string()) {
        let mut why: Vec<&str> = asked.iter().filter_map(|r| r["error"].as_str()).collect();
        why.dedup();
        let flag = match (a.until.target, a.until.max_time_s) {
            (Some(_), _) => "--target",
            (None, Some(_)) => "--max-time",
            (None, None) => "--dwell",
        };
        return Err(usage(format!("{flag}: no scheme has a plan: {}", why.join("; "))));
    }
    if a.out.json() {
        let v = serde_json::json!({
            "schema": "gyrocompass/plan/v1",
            "latitude_deg": a.lat.deg(),
            "longitude_deg": a.site.lon.map(|l| l.deg()),
            "profile": profile.name,
            "target_deg": a.until.target,
            "max_time_s": a.until.max_time_s,
            "confidence": "sigma_deg: 1σ; p90_deg: two-sided p = 0.9 bound (1.645σ), a priori",
            "schemes": rows,
        });
        emit("gyrocompass/plan/v1", &v)?;
        return Ok(());
    }
    print_stdout(&text(&rows, &profile, &a, &timing));
    Ok(())
}

/// A job's row: its dwells, device time and a priori σ and p90.
fn row(job: &Job) -> serde_json::Value {
    let (scheme, d) = (job.scheme(), job.dwell_s());
    let b = job.a_priori();
    serde_json::json!({
        "scheme": scheme.name(),
        "dwell_s": d,
        "dwells": job.timing().order(scheme, 0, d).iter().map(|p| serde_json::json!({
            "phase": p.kind.to_string(),
            "position_from_plus": p.position,
            "dwell_s": p.dwell_s,
        })).collect::<Vec<_>>(),
        "device_time_s": job.expected_device_time_s(),
        "preliminary_s": job.timing().preliminary_s,
        "field": job.field().kind.name(),
        "field_oe": job.profile().mag_field_oe,
        "magnetic_sigma_deg": b.and_then(|b| b.terms.iter().find(|t| t.name == gyrocompass::solve::Term::Magnetic)).map(|t| t.sigma_deg),
        "declination_deg": job.site_field().map(|f| f.declination_deg),
        "sigma_deg": b.map(|b| b.sigma_deg),
        "p90_deg": b.map(|b| b.p90_deg),
    })
}

/// The rows for people.
fn text(
    rows: &[serde_json::Value],
    profile: &gyrocompass::profile::Profile,
    a: &Args,
    timing: &gyrocompass::scheme::Timing,
) -> String {
    let mut s = wrap(
        &format!(
            "{} at {:.4}°; positions counted from the \"+\" one (chosen at the site: near east–west)",
            profile.name,
            a.lat.deg()
        ),
        80,
        0,
    );
    s.push_str(&format!(
        "{:<10} {:<8} {:>7} {:>12} {:>8} {:>8} {:>9}\n",
        "scheme", "field", "dwell", "device time", "σ", "p90", "magnetic"
    ));
    for r in rows {
        let (scheme, field) =
            (r["scheme"].as_str().unwrap_or(""), r["field"].as_str().unwrap_or(""));
        if let Some(e) = r["error"].as_str() {
            s.push_str(&wrap(&format!("{scheme:<10} {field:<8} {e}"), 80, 20));
            continue;
        }
        let dwells: Vec<String> = r["dwells"]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|d| {
                        format!(
                            "{}@{} {}s",
                            d["phase"].as_str().unwrap_or(""),
                            d["position_from_plus"],
                            format_dwell_s(d["dwell_s"].as_f64().unwrap_or(0.0))
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        s.push_str(&format!(
            "{scheme:<10} {field:<8} {:>5} s {:>8.1} min {:>7.2}′ {:>7.2}′ {:>8.2}′\n",
            format_dwell_s(r["dwell_s"].as_f64().unwrap_or(0.0)),
            r["device_time_s"].as_f64().unwrap_or(0.0) / 60.0,
            r["sigma_deg"].as_f64().unwrap_or(0.0) * 60.0,
            r["p90_deg"].as_f64().unwrap_or(0.0) * 60.0,
            r["magnetic_sigma_deg"].as_f64().unwrap_or(0.0) * 60.0,
        ));
        let lens: Vec<f64> = r["dwells"]
            .as_array()
            .map(|v| v.iter().filter_map(|d| d["dwell_s"].as_f64()).collect())
            .unwrap_or_default();
        let listed = if dwells.len() > 4 && lens.windows(2).all(|w| w[0] == w[1]) {
            format!(
                "{} × {} s, {} … {}",
                dwells.len(),
                format_dwell_s(lens[0]),
                dwells.first().map_or("", |d| d.as_str()),
                dwells.last().map_or("", |d| d.as_str())
            )
        } else {
            dwells.join(", ")
        };
        s.push_str(&wrap(&format!("  dwells: {listed}"), 80, 10));
    }
    let [p0, p1] = timing.preliminary_positions;
    // Each scheme's own preliminaries (the symmetric scheme's are shorter under the
    // fast timing), said once where they agree.
    let mut pre: Vec<(String, f64)> = vec![];
    for r in rows {
        if let (Some(sc), Some(p)) = (r["scheme"].as_str(), r["preliminary_s"].as_f64()) {
            if !pre.iter().any(|(s, _)| s == sc) {
                pre.push((sc.to_string(), p));
            }
        }
    }
    let pre_s = if pre.windows(2).all(|w| w[0].1 == w[1].1) {
        format!("{} s", format_dwell_s(pre.first().map_or(timing.preliminary_s, |p| p.1)))
    } else {
        pre.iter()
            .map(|(sc, p)| format!("{} s ({sc})", format_dwell_s(*p)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    s.push_str(&wrap(&format!(
        "plus 2 preliminary dwells of {pre_s} at positions {p0} and {p1}; σ and p90 a priori (the profile's noise), magnetic: its 1σ term (field vehicle: the profile's {:.2} Oe per axis; earth: the model's east component and the anomaly allowance); device time with turns, from the first dwell's start to the last one's end{}",
        profile.mag_field_oe,
        if a.until.target.is_some() { "; with --target the first fine dwell follows the noise it shows (classic and symmetric), and the classic scheme's last ends when the measurement's own bound reaches the target (the symmetric one's keep their proportions)" } else { "" }
    ), 80, 0));
    s.trim_end().to_string()
}
