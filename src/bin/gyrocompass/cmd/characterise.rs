//! `gyrocompass characterise`: a long static record, its Allan deviation, the fitted
//! noise terms, and the profile TOML the budget takes (`--profile-file`).

use std::path::PathBuf;

use clap::Args as ClapArgs;

use gyrocompass::characterise::{analyse, record, CharacteriseConfig, Checkpoint, Provenance};
use gyrocompass::profile::Profile;

use crate::args::*;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass characterise`.
#[derive(ClapArgs, Clone)]
pub struct Args {
    #[command(flatten)]
    pub port: UnitOrCapture,
    /// Device time recorded in all, split equally over the visits, e.g. 2h.
    #[arg(long = "duration", value_name = "DURATION", default_value = "2h", value_parser = parse_seconds)]
    pub duration_s: f64,
    /// Positions in the order visited; repeat one (0,8,0,8) for the turn-to-turn bias.
    #[arg(long, value_delimiter = ',', default_values = ["0", "8"])]
    pub positions: Vec<u8>,
    /// The profile whose figures are kept where this record cannot measure them.
    #[arg(long, default_value = "dup4")]
    pub profile: String,
    /// Write the profile (TOML, with its provenance) to this file.
    #[arg(long, value_name = "FILE")]
    pub profile_out: Option<PathBuf>,
    /// Write the Allan deviation plot (allan.svg) into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Keep the record so far in this file (every visit's end and every 15 min of
    /// device time; written whole each time), to go on from with --resume.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Go on from the --checkpoint file an interrupted run left: its whole visits
    /// are kept, an unfinished one is completed, the rest are recorded.
    #[arg(long, requires = "checkpoint")]
    pub resume: bool,
    /// Analyse a capture made by an earlier characterise instead of a unit (as
    /// --port replay:FILE).
    #[arg(long, value_name = "FILE", conflicts_with = "port")]
    pub from_capture: Option<PathBuf>,
    /// Latitude of a simulated unit that names none, degrees (no effect on hardware).
    #[arg(long, default_value = "55.7", allow_negative_numbers = true, value_parser = parse_lat_deg)]
    pub lat: gyrocompass::site::Latitude,
    /// Output on stdout: auto (text on a terminal, JSON otherwise), json, text.
    #[arg(long, value_enum, default_value = "auto")]
    pub format: Format,
    /// JSON on stdout (as --format json).
    #[arg(long, conflicts_with = "format")]
    pub json: bool,
}

/// The unit's flags, as every command's ([`PortArgs`]), but `--port` optional:
/// `--from-capture` stands in for it, and `--force` (for `--profile-out`) needs
/// no unit.
#[derive(ClapArgs, Clone)]
pub struct UnitOrCapture {
    /// The unit: a serial port (/dev/ttyUSB0), auto, tcp:HOST:PORT, sim or
    /// sim:KEY=VALUE,…, replay:FILE (or --from-capture) [env: GYROCOMPASS_PORT,
    /// unless --from-capture is given]
    #[arg(long, value_parser = parse_port)]
    pub port: Option<gyrocompass::transport::PortAddress>,
    /// Serial line rate, baud.
    #[arg(long, env = "GYROCOMPASS_BAUD", default_value_t = 115_200, value_parser = clap::value_parser!(u32).range(300..=4_000_000))]
    pub baud: u32,
    /// Unit address on the RS-485 bus.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=247))]
    pub address: u8,
    /// Device time per wall time of the unit (a standalone simulated unit's speed).
    #[arg(long, default_value_t = 1.0, hide_short_help = true)]
    pub device_speed: f64,
    /// Record every byte on the wire to this capture file (`docs/capture.md`).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Replace an existing file this command writes whole: --record and --profile-out.
    #[arg(long)]
    pub force: bool,
    /// Put the serial port in the kernel's RS-485 mode (docs/protocol.md §1.1).
    #[arg(long)]
    pub rs485: bool,
}

/// The checkpoint and the profile's paths, before any work: the checkpoint is
/// new (or, with --resume, an existing regular file), the profile's path takes
/// a new file (an existing one with --force), and each one's directory is
/// writable.
fn check_files(a: &Args, force: bool) -> anyhow::Result<()> {
    use gyrocompass::files;
    let record = a.port.record.as_ref();
    if force && record.is_none() && a.profile_out.is_none() {
        return Err(usage(
            "--force replaces an existing --record or --profile-out file: give one of them",
        ));
    }
    if let Some(c) = &a.checkpoint {
        let exists = std::fs::symlink_metadata(c).is_ok();
        if exists && !a.resume {
            return Err(usage(format!(
                "--checkpoint {}: the file exists; --resume to go on from it, or give another name",
                c.display()
            )));
        }
        if !exists && a.resume {
            return Err(usage(format!("--resume: {} does not exist", c.display())));
        }
        if a.resume {
            files::open(c, files::Accept::Regular)
                .map_err(|e| usage(format!("--checkpoint {e}")))?;
        }
        files::check_writable_dir(c).map_err(|e| usage(format!("--checkpoint {e}")))?;
    }
    if let Some(p) = &a.profile_out {
        let mut inputs = vec![];
        if let Some(c) = &a.checkpoint {
            inputs.push(("the --checkpoint file", c.as_path()));
        }
        if let Some(c) = &a.from_capture {
            inputs.push(("the --from-capture file", c.as_path()));
        }
        files::check_output(p, force, &inputs)
            .map_err(|e| crate::exit::file_fail(Class::Usage, "--profile-out ", e))?;
    }
    Ok(())
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let (cfg, port) = setup(&a)?;
    // Every file's path is checked before the unit is touched: a bad one costs
    // nothing, not hours of device time.
    let force = port.force;
    check_files(&a, force)?;
    let mut dev = open_device(&port, Some(a.lat), "characterise")?;
    let bar = bar();
    let mut last = 0u64;
    let mut tick = |done: f64, total: f64| {
        if let Some(b) = &bar {
            let p = (done / total * 1000.0) as u64;
            if p != last {
                last = p;
                b.set_position(p);
                b.set_message(format!("{:.0} of {:.0} min device time", done / 60.0, total / 60.0));
            }
        }
    };
    let info = dev.identify().map_err(device_err);
    let checkpoint_failed = std::cell::Cell::new(None::<String>);
    let rec = info.and_then(|info| {
        let resume = match (&a.checkpoint, a.resume) {
            (Some(c), true) => Some(Checkpoint::read(c, &cfg, info.serial).map_err(|e| {
                let remedy = e.remedy();
                fail_with(e.class(), format!("--resume {e}"), remedy)
            })?),
            _ => None,
        };
        let serial = info.serial;
        let mut save = |r: &gyrocompass::characterise::Record| {
            if let Some(c) = &a.checkpoint {
                if let Err(e) = Checkpoint::write(c, r, &cfg, serial) {
                    checkpoint_failed.set(Some(format!("--checkpoint {}: {e}", c.display())));
                }
            }
        };
        let r = record(&mut dev, &cfg, resume, &mut tick, &mut save).map_err(anyhow::Error::new)?;
        Ok((info, r))
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    // Leave the unit at position 0, as every command does.
    if rec.is_ok() {
        let _ = dev.rotate_and_wait(0);
    }
    let simulated = dev.simulated().is_some();
    let outcome = match &rec {
        Ok((_, r)) if r.interrupted => "interrupted".to_string(),
        Ok((_, r)) if r.failed.is_some() => format!("error: {}", r.failed.as_deref().unwrap_or("")),
        Ok(_) => "ok".into(),
        Err(e) => format!("error: {e:#}"),
    };
    let finished = dev.finish(&outcome);
    let (info, rec) = rec?;
    // A record that ended early is analysed whatever the capture says about it.
    if rec.failed.is_none() && !rec.interrupted {
        finished.map_err(|e| fail(Class::Capture, format!("capture: {e}")))?;
    }
    let prov = provenance(&info, simulated);
    // The last checkpoint: what an interruption or a failure left.
    if let Some(c) = &a.checkpoint {
        if let Err(e) = Checkpoint::write(c, &rec, &cfg, info.serial) {
            checkpoint_failed.set(Some(format!("--checkpoint {}: {e}", c.display())));
        }
    }
    let mut c = analyse(&rec, &cfg, prov).map_err(|e| fail(Class::SelfCheck, e.to_string()))?;
    let checkpoint_failed = checkpoint_failed.take();
    if let Some(f) = &checkpoint_failed {
        c.warnings.push(format!("{f}: the record could not be kept for --resume"));
    }
    match a.format.resolve(a.json) {
        Format::Text => print_stdout(&characterisation_text(&c)),
        _ => emit("gyrocompass/characterisation/v1", &c)?,
    }
    // Files after stdout: the result is out whatever happens to them.
    write_files(&a, &c, &info, force)?;
    if let (Some(f), false) = (&checkpoint_failed, c.interrupted || c.failed.is_some()) {
        return Err(fail(Class::Output, format!("the result is on stdout, but {f}")));
    }
    if c.interrupted {
        return Err(fail(Class::Interrupted, "interrupted: the record so far is analysed above"));
    }
    if let Some(f) = &c.failed {
        let msg = format!("the record ended early ({f}); what was recorded is analysed above");
        return Err(fail(c.failed_class.unwrap_or(Class::Unit), msg));
    }
    Ok(())
}

/// The provenance of a record on this unit (`analyse` fills in what it measured).
fn provenance(info: &gyrocompass::device::DeviceInfo, simulated: bool) -> Provenance {
    Provenance {
        program: format!("gyrocompass {}", env!("CARGO_PKG_VERSION")),
        model: info.model.clone(),
        serial: info.serial,
        firmware: info.firmware.clone(),
        started_utc: gyrocompass::report::utc_now(),
        duration_s: 0.0,
        positions: vec![],
        gyro_temp_c: None,
        base_profile: String::new(),
        measured: String::new(),
        simulated,
    }
}

/// The record's configuration and the unit (a port, or a capture replayed).
fn setup(a: &Args) -> anyhow::Result<(CharacteriseConfig, PortArgs)> {
    if a.positions.is_empty() || a.positions.iter().any(|p| *p > 15) {
        return Err(usage("--positions: one or more of 0–15"));
    }
    if !(a.duration_s >= 60.0 * a.positions.len() as f64 && a.duration_s <= 7.0 * 86_400.0) {
        return Err(usage(format!(
            "--duration {} s: at least a minute per visit ({} visits), at most 7 days",
            a.duration_s,
            a.positions.len()
        )));
    }
    let base = Profile::by_name(&a.profile).map_err(usage)?;
    if let Some(d) = &a.plot {
        plot_dir(d).map_err(usage)?;
    }
    let cfg = CharacteriseConfig {
        positions: a.positions.clone(),
        visit_s: a.duration_s / a.positions.len() as f64,
        base,
    };
    let u = &a.port;
    // The environment's (or the config file's) unit stands in for --port only
    // where no capture is given: a site default never conflicts with a replay.
    let from_env = match (&u.port, &a.from_capture) {
        (None, None) => std::env::var("GYROCOMPASS_PORT")
            .ok()
            .filter(|p| !p.is_empty())
            .map(|p| parse_port(&p).map_err(|e| usage(format!("GYROCOMPASS_PORT: {e}"))))
            .transpose()?,
        _ => None,
    };
    let port = match (u.port.as_ref().or(from_env.as_ref()), &a.from_capture) {
        (Some(p), None) => PortArgs {
            port: p.clone(),
            baud: u.baud,
            address: u.address,
            device_speed: u.device_speed,
            record: u.record.clone(),
            force: u.force,
            rs485: u.rs485,
        },
        (None, Some(f)) => {
            if u.record.is_some() {
                return Err(usage(
                    "--record records a unit: --from-capture replays one already recorded",
                ));
            }
            PortArgs {
                port: parse_port(&format!("replay:{}", f.display())).map_err(usage)?,
                baud: 115_200,
                address: 1,
                device_speed: 1.0,
                record: None,
                force: u.force,
                rs485: false,
            }
        }
        (None, None) => return Err(usage("give the unit (--port) or a capture (--from-capture)")),
        _ => return Err(usage("give the unit (--port) or a capture (--from-capture), not both")),
    };
    Ok((cfg, port))
}

/// The recording's bar, on a terminal.
fn bar() -> Option<indicatif::ProgressBar> {
    crate::output::bar_allowed().then(|| {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} recording {percent:>3}% [{bar:30}] {msg}",
            )
            .expect("template")
            .progress_chars("=> "),
        );
        b
    })
}

/// The profile file and the plot, after the result is on stdout.
fn write_files(
    a: &Args,
    c: &gyrocompass::characterise::Characterisation,
    info: &gyrocompass::device::DeviceInfo,
    force: bool,
) -> anyhow::Result<()> {
    if let Some(p) = &a.profile_out {
        gyrocompass::files::write_output(p, c.profile.to_toml().as_bytes(), force, &[]).map_err(
            |e| file_fail(Class::Output, "the result is on stdout, but --profile-out ", e),
        )?;
    }
    if let Some(d) = &a.plot {
        let title = format!("{} {} — Allan deviation", info.model, info.serial);
        let svg = gyrocompass::plot::allan_svg(&c.allan, c.fit.as_ref(), &title)
            .map_err(|e| fail(Class::Output, e))?;
        let p = d.join("allan.svg");
        gyrocompass::files::write_output(&p, svg.as_bytes(), true, &[])
            .map_err(|e| fail(Class::Output, format!("the result is on stdout, but {e}")))?;
    }
    Ok(())
}

fn characterisation_text(c: &gyrocompass::characterise::Characterisation) -> String {
    let mut s = String::new();
    let dur: f64 = c.visits.iter().map(|v| v.duration_s).sum();
    s.push_str(&format!(
        "characterisation: {} visits, {:.1} h of device time at {} Hz\n",
        c.visits.len(),
        dur / 3600.0,
        (1.0 / c.sample_period_s).round()
    ));
    for v in &c.visits {
        s.push_str(&format!(
            "  position {:>2}  {:>7.0} s  mean rate {:+.4} °/h\n",
            v.position, v.duration_s, v.mean_rate_deg_h
        ));
    }
    s.push_str("noise terms (Allan deviation fit; ± is the p = 0.95 half-width):\n");
    for t in &c.terms {
        let name = format!("{:?}", t.term);
        if t.value > 0.0 {
            s.push_str(&format!(
                "  {:<18} {:.4e} ± {:.1e} {}\n",
                name, t.value, t.uncertainty_p95, t.unit
            ));
        } else {
            s.push_str(&format!(
                "  {:<18} none found (below {:.1e} {})\n",
                name, t.uncertainty_p95, t.unit
            ));
        }
    }
    if let Some(b) = c.bias_deg_h {
        s.push_str(&format!("zero drift {b:+.4} °/h\n"));
    }
    if let Some(t) = c.turn_to_turn_deg_h {
        s.push_str(&format!("turn-to-turn bias {t:.4} °/h (1σ)\n"));
    }
    for n in &c.not_estimated {
        s.push_str(&format!("not estimated: {n}\n"));
    }
    let p = &c.profile.profile;
    s.push_str(&format!(
        "profile {}: drift_resid_deg_h {:.5} (at {} s), walk_deg_h_rth {:.5}, trend_deg_h_per_h {:.5}\n",
        p.name, p.drift_resid_deg_h, p.drift_ref_dwell_s, p.walk_deg_h_rth, p.trend_deg_h_per_h
    ));
    for w in &c.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    s.trim_end().to_string()
}
