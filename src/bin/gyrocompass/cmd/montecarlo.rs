//! `gyrocompass montecarlo`: The accuracy benchmark: many simulated measurements with random truth.

use clap::Args as ClapArgs;

use gyrocompass::profile::Profile;
use gyrocompass::scheme::{Scheme, Timing};
use gyrocompass::sim::Scenario;

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Most measurements per configuration.
const MAX_MONTECARLO_RUNS: usize = 1_000_000;

/// Arguments of `gyrocompass montecarlo`.
#[derive(ClapArgs)]
pub struct Args {
    /// Profiles, comma-separated.
    #[arg(long, default_value = "dup4")]
    pub profile: String,
    /// A profile file (TOML, as `characterise --profile-out` writes it) for the host's a priori figures; the simulated units keep --profile's physics.
    #[arg(long, value_name = "FILE")]
    pub profile_file: Option<std::path::PathBuf>,
    /// Latitudes, degrees, comma-separated.
    #[arg(long, default_value = "55.7", allow_negative_numbers = true)]
    pub lat: String,
    /// Schemes, comma-separated [default: as `measure`: symmetric with --field
    /// earth (unless --heading-check is 0 or a duration), else classic].
    #[arg(long)]
    pub scheme: Option<String>,
    /// Drift models (white, trend, walk), comma-separated.
    #[arg(long, default_value = "white")]
    pub drift: String,
    /// Measurements per configuration.
    #[arg(short = 'n', long, default_value_t = 500)]
    pub n: usize,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The "+" dwell.
    #[arg(long = "dwell", value_name = "DURATION", default_value = "230s", value_parser = parse_seconds)]
    pub dwell_s: f64,
    /// A small run: 50 measurements per configuration.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Extra simulated-unit keys for every run (KEY=VALUE,…), e.g. a tilt step:
    /// bump_at=28.5,bump_az=0,bump_tilt=0.2.
    #[arg(long, default_value = "")]
    pub fault: String,
    /// The unit's true latitude minus the one the host is given, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub lat_error: f64,
    /// Measure the latitude with the gyro (as `measure --lat auto:N|S`).
    #[arg(long)]
    pub lat_auto: bool,
    /// Stop at an accuracy, as `measure --target`: each configuration's dwell is the
    /// shortest whose a priori bound meets it (e.g. 10′, 3arcmin).
    #[arg(long, value_name = "ANGLE", value_parser = parse_angle, conflicts_with = "dwell_s")]
    pub target: Option<f64>,
    /// What --target bounds: p90 or 1sigma.
    #[arg(long, default_value = "p90", value_parser = parse_confidence, requires = "target")]
    pub target_confidence: gyrocompass::solve::target::Confidence,
    /// As `measure --timing` [default: fast with --target, else seed].
    #[arg(long, value_enum)]
    pub timing: Option<TimingName>,
    /// Carry every request and reply as bytes on the simulated line (frames, COBS,
    /// CRC-32C). By default they are handed over as messages where the line is
    /// clean, with the same results, about twice as fast.
    #[arg(long)]
    pub bytes: bool,
    /// As `measure --heading-check`.
    #[arg(long = "heading-check", value_name = "auto|DURATION|0", default_value = "auto", value_parser = parse_check_dwell)]
    pub heading_check: gyrocompass::scheme::CheckDwell,
    #[command(flatten)]
    pub site: FieldArgs,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// Every configuration of the lists: profiles × latitudes × schemes × drifts.
fn configs(
    profile: &str,
    lat: &str,
    scheme: &str,
    drift: &str,
) -> anyhow::Result<Vec<gyrocompass::montecarlo::Config>> {
    use gyrocompass::montecarlo::{Config, Drift};
    let list = |s: &str| {
        s.split(',').map(str::trim).filter(|x| !x.is_empty()).map(String::from).collect::<Vec<_>>()
    };
    for (flag, v) in
        [("--profile", profile), ("--lat", lat), ("--scheme", scheme), ("--drift", drift)]
    {
        if list(v).is_empty() {
            return Err(usage(format!(
                "{flag} `{v}`: give at least one value (a comma-separated list)"
            )));
        }
    }
    let mut configs = vec![];
    for p in list(profile) {
        Profile::by_name(&p).map_err(usage)?;
        for l in list(lat) {
            let lat: gyrocompass::site::Latitude =
                l.parse().map_err(|e| usage(format!("--lat `{l}`: {e}")))?;
            for sc in list(scheme) {
                let scheme = Scheme::parse(&sc).map_err(usage)?;
                for d in list(drift) {
                    let drift = Drift::parse(&d).map_err(usage)?;
                    configs.push(Config { profile: p.clone(), lat, scheme, drift });
                }
            }
        }
    }
    if configs.is_empty() {
        return Err(usage("no configuration to run"));
    }
    Ok(configs)
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args {
        profile,
        lat,
        scheme,
        drift,
        n,
        seed,
        dwell_s,
        quick,
        threads,
        fault,
        lat_error,
        lat_auto,
        out,
        target,
        target_confidence,
        profile_file,
        timing,
        bytes,
        heading_check,
        site,
    } = a;
    let json = out.json();
    let host_profile = profile_file.as_deref().map(profile_from_file).transpose()?;
    use gyrocompass::montecarlo::{self as mc, Plan};
    let scheme = scheme.unwrap_or_else(|| Scheme::default_for(site.field, heading_check).name());
    let configs = configs(&profile, &lat, &scheme, &drift)?;
    let n = if quick { 50 } else { n };
    if !(2..=MAX_MONTECARLO_RUNS).contains(&n) {
        return Err(usage(format!("-n must be 2 to {MAX_MONTECARLO_RUNS}")));
    }
    if !(lat_error.is_finite() && lat_error.abs() <= 90.0) {
        return Err(usage(format!("--lat-error {lat_error}: at most ±90°")));
    }
    if let Err(e) = Scenario::parse(&fault) {
        return Err(usage(format!("--fault: {e}")));
    }
    if threads.is_some_and(|t| !(1..=256).contains(&t)) {
        return Err(usage("--threads: 1 to 256"));
    }
    let threads = threads
        .unwrap_or_else(|| std::thread::available_parallelism().map(|x| x.get()).unwrap_or(1));
    let plan = Plan {
        configs,
        n,
        seed,
        dwell_s,
        threads,
        fault,
        lat_error_deg: lat_error,
        lat_auto,
        target: target.map(|t| (t, target_confidence)),
        host_profile,
        timing: Timing { check: heading_check, ..timing_of(timing, target.is_some(), None) },
        bytes,
        field: site.field(),
        lon: site.lon,
    };
    let bar = crate::output::bar_allowed()
        .then(|| indicatif::ProgressBar::new((plan.configs.len() * n) as u64));
    let t0 = std::time::Instant::now();
    let rs = mc::run(&plan, &|done, _| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    })
    .map_err(|e| {
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        fail(e.class(), e)
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let wall = t0.elapsed().as_secs_f64();
    let total = plan.configs.len() * n;
    if json {
        let v = serde_json::json!({
            "configs": rs,
            "n_per_config": n,
            "seed": seed,
            "dwell_s": plan.dwell_s,
            "threads": threads,
            "wall_s": wall,
            "measurements_per_s": total as f64 / wall,
        });
        emit("gyrocompass/montecarlo/v1", &v)?;
    } else {
        // The full table is about 170 columns: stacked on a narrower terminal.
        let narrow = terminal_width().is_some_and(|w| w < 172);
        print_stdout(&if narrow { mc::table_narrow(&rs) } else { mc::table(&rs) });
        print_stdout(&format!(
            "{total} measurements in {wall:.1} s on {threads} threads: {:.1} measurements/s",
            total as f64 / wall
        ));
    }
    Ok(())
}
