//! `gyrocompass budget`: The a priori error budget of a scheme at a latitude.

use clap::Args as ClapArgs;

use gyrocompass::scheme::Scheme;
use gyrocompass::solve::{self, SolveOptions, TrendMode};

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass budget`.
#[derive(ClapArgs)]
pub struct Args {
    /// Latitude, degrees.
    #[arg(long, env = "GYROCOMPASS_LAT", allow_negative_numbers = true, required_unless_present = "list_params", value_parser = parse_lat_deg)]
    pub lat: Option<gyrocompass::site::Latitude>,
    /// List every profile parameter (the keys of --set and of a profile file) with
    /// its value in the profile and its meaning, and exit.
    #[arg(long)]
    pub list_params: bool,
    /// Instrument profile [default: dup4].
    #[arg(long, env = "GYROCOMPASS_PROFILE")]
    pub profile: Option<String>,
    /// A profile file (TOML, as `characterise --profile-out` writes it) instead of a named profile.
    #[arg(long, value_name = "FILE")]
    pub profile_file: Option<std::path::PathBuf>,
    /// Scheme [default: as `measure`: symmetric with --field earth, else classic].
    #[arg(long, env = "GYROCOMPASS_SCHEME")]
    pub scheme: Option<String>,
    /// The "+" dwell.
    #[arg(long = "dwell", value_name = "DURATION", default_value = "230s", value_parser = parse_seconds)]
    pub dwell_s: f64,
    /// paper: eq. (10) as printed (magnetic added linearly); sensitivity: this solver's own response.
    #[arg(long, value_enum, default_value = "paper")]
    pub model: BudgetModel,
    /// Override a profile parameter (KEY=VALUE, repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_profile_set)]
    pub set: Vec<(String, f64)>,
    /// Residual gyro drift after reversal, °/h (the profile's drift_resid_deg_h).
    #[arg(long)]
    pub gyro_drift: Option<f64>,
    /// Magnetic sensitivity, °/h per Oe.
    #[arg(long)]
    pub mag_sens: Option<f64>,
    /// Magnetic field, Oe.
    #[arg(long)]
    pub mag_field: Option<f64>,
    /// Residual accelerometer bias, g.
    #[arg(long)]
    pub accel_bias: Option<f64>,
    /// Platform angle error, arcsec.
    #[arg(long)]
    pub platform: Option<f64>,
    /// Latitude uncertainty, arcsec (1σ).
    #[arg(long)]
    pub lat_sigma: Option<f64>,
    /// Drift trend handling of the solver (sensitivity model).
    #[arg(long, default_value = "auto", value_parser = parse_trend)]
    pub trend: TrendMode,
    /// Pulse weight for the quantisation term (sensitivity model), arcsec.
    #[arg(long, default_value_t = 0.82)]
    pub pulse: f64,
    #[command(flatten)]
    pub site: FieldArgs,
    /// The p90 bound the field comparison's time to target is for.
    #[arg(long, value_name = "ANGLE", default_value = "10′", value_parser = parse_angle)]
    pub target: f64,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args {
        lat,
        profile,
        scheme,
        dwell_s,
        model,
        set,
        gyro_drift,
        mag_sens,
        mag_field,
        accel_bias,
        platform,
        lat_sigma,
        trend,
        pulse,
        out,
        profile_file,
        list_params,
        site,
        target,
    } = a;
    let json = out.json();
    let mut prof = host_profile(profile.as_deref(), "dup4", profile_file.as_deref())?;
    apply_profile_sets(&mut prof, &set)?;
    if list_params {
        return print_params(&prof, json);
    }
    let lat = lat.expect("required unless --list-params");
    for (k, v) in [
        ("drift_resid_deg_h", gyro_drift),
        ("mag_sens_deg_h_per_oe", mag_sens),
        ("mag_field_oe", mag_field),
        ("accel_bias_g", accel_bias),
        ("platform_sigma_arcsec", platform),
        ("lat_sigma_arcsec", lat_sigma),
    ] {
        if let Some(v) = v {
            prof.set(k, v).map_err(usage)?;
        }
    }
    let scheme = match &scheme {
        Some(s) => Scheme::parse(s).map_err(usage)?,
        None => Scheme::default_for(site.field, gyrocompass::scheme::CheckDwell::default()),
    };
    let vehicle_oe = prof.mag_field_oe;
    let field = site.field();
    let site_field = field.at(lat.deg(), site.lon.map(|l| l.deg())).map_err(field_error)?;
    prof.mag_field_oe = field.budget_oe(vehicle_oe, site_field.as_ref()).map_err(field_error)?;
    let fields =
        compare_fields(&prof, vehicle_oe, lat, scheme, target, &field, site_field.as_ref());
    let b = match model {
        BudgetModel::Paper => solve::paper_budget(&prof, lat)?,
        BudgetModel::Sensitivity => solve::a_priori_budget(
            &prof,
            lat,
            scheme,
            dwell_s,
            gyrocompass::units::arcsec_to_rad(pulse),
            &SolveOptions { trend, ..SolveOptions::default() },
        )?,
    };
    if json {
        let v = serde_json::json!({
            "budget": b,
            "latitude_deg": lat,
            "profile": prof,
            "scheme": scheme.name(),
            "dwell_s": dwell_s,
            "field": field.kind.name(),
            "site_field": site_field,
            "fields": fields,
        });
        emit("gyrocompass/budget/v1", &v)?;
    } else {
        let mut t = budget_table(&b, lat.deg(), &prof, &scheme.name(), dwell_s);
        if !fields.is_empty() {
            t.push_str(&fields_table(&fields, &scheme.name(), target));
        }
        print_stdout(&t);
    }
    Ok(())
}

/// `--list-params`: the profile's keys, values and meanings.
fn print_params(prof: &gyrocompass::profile::Profile, json: bool) -> anyhow::Result<()> {
    if json {
        let v: Vec<serde_json::Value> = gyrocompass::profile::PARAMS
            .iter()
            .zip(prof.values())
            .map(|((k, m), (_, v))| serde_json::json!({"key": k, "value": v, "meaning": m}))
            .collect();
        return emit(
            "gyrocompass/profile-params/v1",
            &serde_json::json!({"profile": prof.name, "params": v}),
        );
    }
    let mut s =
        format!("profile {}: the keys of --set KEY=VALUE and of a profile file\n", prof.name);
    for ((k, m), (_, v)) in gyrocompass::profile::PARAMS.iter().zip(prof.values()) {
        s.push_str(&format!("{k:<22} {v:>10}  {m}\n"));
    }
    print_stdout(s.trim_end());
    Ok(())
}

/// The fields side by side, as text, after the budget's table.
fn fields_table(fields: &[serde_json::Value], scheme: &str, target: f64) -> String {
    let mut t = format!(
        "\n\nthe field, side by side ({scheme}, fast timing, to p90 ≤ {:.2}′):\n{:<8} {:>9} {:>11} {:>12}\n",
        target * 60.0,
        "field",
        "field σ",
        "magnetic",
        "device time"
    );
    for f in fields {
        t.push_str(&format!(
            "{:<8} {:>6.3} Oe {:>10.2}′ {:>12}\n",
            f["field"].as_str().unwrap_or(""),
            f["field_oe"].as_f64().unwrap_or(f64::NAN),
            f["magnetic_sigma_deg"].as_f64().unwrap_or(f64::NAN) * 60.0,
            f["device_time_s"]
                .as_f64()
                .map_or("out of reach".to_string(), |x| format!("{:.1} min", x / 60.0)),
        ));
    }
    t.trim_end().to_string()
}

/// With the site's field known (its longitude given), the magnetic term and the
/// time to the target for both fields, side by side: what a tripod buys.
fn compare_fields(
    prof: &gyrocompass::profile::Profile,
    vehicle_oe: f64,
    lat: gyrocompass::site::Latitude,
    scheme: Scheme,
    target_deg: f64,
    field: &gyrocompass::field::Field,
    site_field: Option<&gyrocompass::field::SiteField>,
) -> Vec<serde_json::Value> {
    use gyrocompass::field::{Field, FieldKind};
    let Some(site_field) = site_field else { return vec![] };
    let timing = gyrocompass::scheme::Timing::fast_default();
    let q = gyrocompass::units::arcsec_to_rad(gyrocompass::solve::target::NOMINAL_PULSE_ARCSEC);
    [FieldKind::Vehicle, FieldKind::Earth]
        .into_iter()
        .map(|kind| {
            let f = Field { kind, ..field.clone() };
            let mut p = prof.clone();
            p.mag_field_oe = f.budget_oe(vehicle_oe, Some(site_field)).unwrap_or(vehicle_oe);
            let plan = solve::target::plan_for_target(
                &p,
                lat,
                scheme,
                target_deg,
                solve::target::Confidence::P90,
                q,
                &timing,
            );
            let (dwell, device, mag) = match &plan {
                Ok((d, b, timing)) => (
                    Some(*d),
                    Some(solve::target::expected_device_time_s(scheme, *d, timing)),
                    b.terms.iter().find(|t| t.name == solve::Term::Magnetic).map(|t| t.sigma_deg),
                ),
                Err(_) => (None, None, None),
            };
            serde_json::json!({
                "field": kind.name(),
                "field_oe": p.mag_field_oe,
                "magnetic_sigma_deg": mag,
                "dwell_s": dwell,
                "device_time_s": device,
                "error": plan.err().map(|e| e.to_string()),
            })
        })
        .collect()
}
