//! `gyrocompass plan`: before measuring, what each scheme would do at a site: its
//! dwells, its expected device time, and its expected σ and p90, from the same
//! model the a priori budget uses.

use clap::Args as ClapArgs;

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
    for name in a.scheme.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let scheme = Scheme::parse(name).map_err(usage)?;
        // The job `measure` would run with these flags, planned as it plans it.
        let chosen = Job::new(JobSpec {
            timing: timing.clone(),
            until: a.until.until(a.dwell_s),
            ..JobSpec::new(Site::at(a.lat), scheme, profile.clone())
        });
        rows.push(match chosen {
            Ok(job) => row(&job),
            Err(e) => serde_json::json!({"scheme": scheme.name(), "error": e.to_string()}),
        });
    }
    // Nothing to plan is an error, as `measure --target` makes it: a script that
    // asks `plan` first learns it from the exit code.
    if !rows.is_empty() && rows.iter().all(|r| r["error"].is_string()) {
        let mut why: Vec<&str> = rows.iter().filter_map(|r| r["error"].as_str()).collect();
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
            "profile": profile.name,
            "target_deg": a.until.target,
            "max_time_s": a.until.max_time_s,
            "confidence": "sigma_deg: 1σ; p90_deg: two-sided p = 0.9 bound (1.645σ), a priori",
            "schemes": rows,
        });
        print_json(&v)?;
        return Ok(());
    }
    print_stdout(&text(&rows, &profile.name, &a, &timing));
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
        "sigma_deg": b.map(|b| b.sigma_deg),
        "p90_deg": b.map(|b| b.p90_deg),
    })
}

/// The rows for people.
fn text(
    rows: &[serde_json::Value],
    profile: &str,
    a: &Args,
    timing: &gyrocompass::scheme::Timing,
) -> String {
    let mut s = format!(
        "{} at {:.4}°; positions counted from the \"+\" one (chosen at the site: near east–west)\n",
        profile,
        a.lat.deg()
    );
    s.push_str(&format!(
        "{:<10} {:>9} {:>12} {:>9} {:>9}  dwells\n",
        "scheme", "dwell", "device time", "σ", "p90"
    ));
    for r in rows {
        if let Some(e) = r["error"].as_str() {
            s.push_str(&format!("{:<10} {e}\n", r["scheme"].as_str().unwrap_or("")));
            continue;
        }
        let dwells: Vec<String> = r["dwells"]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|d| {
                        format!(
                            "{}@{} {:.0}s",
                            d["phase"].as_str().unwrap_or(""),
                            d["position_from_plus"],
                            d["dwell_s"].as_f64().unwrap_or(0.0)
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        s.push_str(&format!(
            "{:<10} {:>7.0} s {:>8.1} min {:>7.2}′ {:>7.2}′  {}\n",
            r["scheme"].as_str().unwrap_or(""),
            r["dwell_s"].as_f64().unwrap_or(0.0),
            r["device_time_s"].as_f64().unwrap_or(0.0) / 60.0,
            r["sigma_deg"].as_f64().unwrap_or(0.0) * 60.0,
            r["p90_deg"].as_f64().unwrap_or(0.0) * 60.0,
            dwells.join(", ")
        ));
    }
    let [p0, p1] = timing.preliminary_positions;
    s.push_str(&format!(
        "plus 2 preliminary dwells of {:.0} s at positions {p0} and {p1}; σ and p90 a priori (the profile's noise); device time with turns, from the first dwell's start to the last one's end{}",
        timing.preliminary_s,
        if a.until.target.is_some() { "; with --target the first fine dwell follows the noise it shows (classic), and the last ends when the measurement's own bound reaches the target" } else { "" }
    ));
    s
}
