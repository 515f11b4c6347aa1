//! Stdout and the text formats for people.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;

use gyrocompass::profile::Profile;
use gyrocompass::report::Measurement;
use gyrocompass::solve::Budget;
use gyrocompass::units::AngleUnit;

use crate::exit::usage;

/// `-q`: nothing on stderr but errors (no progress, no plan lines, no warnings; the
/// result's JSON still carries its warnings).
pub static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
/// `--pretty`: JSON indented over several lines (as on a terminal).
pub static PRETTY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether `-q` was given.
pub fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// A message for people on stderr (a plan, a warning), unless `-q`.
pub fn say(msg: impl std::fmt::Display) {
    if !quiet() {
        eprintln!("{msg}");
    }
}

/// Whether a progress bar may be drawn: stderr is a terminal and no `-q`.
pub fn bar_allowed() -> bool {
    !quiet() && std::io::IsTerminal::is_terminal(&std::io::stderr())
}

/// A JSON value on stdout: one line (so a pipe gets one object per line, for `jq
/// -c` and line tools), or indented with `--pretty` or on a terminal.
/// Print a command's JSON result in the envelope every command shares
/// (`docs/output.md`, "The envelope"): `schema` (the given one, where the value
/// has none of its own) and `program` (`{name, version}`) beside its own keys.
pub fn emit(schema: &str, v: &impl serde::Serialize) -> anyhow::Result<()> {
    let mut v = serde_json::to_value(v)?;
    if let Some(o) = v.as_object_mut() {
        o.entry("schema").or_insert_with(|| schema.into());
        o.entry("program").or_insert_with(|| {
            serde_json::to_value(gyrocompass::report::Program::this()).unwrap_or_default()
        });
    }
    print_json(&v)
}

pub fn print_json(v: &impl serde::Serialize) -> anyhow::Result<()> {
    let pretty = PRETTY.load(std::sync::atomic::Ordering::Relaxed)
        || std::io::IsTerminal::is_terminal(&std::io::stdout());
    let s = if pretty { serde_json::to_string_pretty(v)? } else { serde_json::to_string(v)? };
    print_stdout(&s);
    Ok(())
}

/// The width of the terminal stdout is, in columns (`COLUMNS` where set, as
/// terminals and `script` set it; else the terminal's own); `None` when stdout
/// is no terminal (a pipe or a file gets the full table).
pub fn terminal_width() -> Option<usize> {
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return None;
    }
    std::env::var("COLUMNS")
        .ok()
        .and_then(|c| c.trim().parse::<usize>().ok())
        .filter(|c| *c > 0)
        .or_else(|| terminal_size::terminal_size().map(|(w, _)| w.0 as usize))
}

/// Whether stdout failed with something other than a closed pipe.
pub static STDOUT_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Print a line on stdout; quiet on a broken pipe (`gyrocompass … | head`); any
/// other failure (a full disk) is remembered in [`STDOUT_FAILED`] for the exit code.
pub fn print_stdout(s: &str) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{s}").and_then(|_| out.flush()) {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            STDOUT_FAILED.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// Open a file a command will append records to, before any work, so a bad path
/// is a usage error and not a lost result: created if missing, never a directory.
pub fn open_for_append(path: &Path, what: &str) -> anyhow::Result<std::fs::File> {
    if path.is_dir() {
        return Err(usage(format!("{what} {}: a directory, not a file", path.display())));
    }
    // Readable too: an append looks at the last byte, to close a line something
    // else left without its newline. Opened without blocking: a FIFO without a
    // reader is an error at once, not a hang.
    use std::os::unix::fs::OpenOptionsExt;
    let f = OpenOptions::new()
        .create(true)
        .read(true)
        .append(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| usage(format!("{what} {}: {e}", path.display())))?;
    let t = f.metadata().map_err(|e| usage(format!("{what} {}: {e}", path.display())))?;
    if !t.is_file() {
        return Err(usage(format!(
            "{what} {}: not a regular file (records are appended to a file)",
            path.display()
        )));
    }
    Ok(f)
}

/// Make (or take) the directory `--plot DIR` names, before any work; a file of
/// that name is said to be one, not "File exists".
pub fn plot_dir(d: &Path) -> Result<(), String> {
    if std::fs::symlink_metadata(d).is_ok() && !d.is_dir() {
        return Err(format!(
            "--plot {}: it exists and is not a directory (the plots go into a directory)",
            d.display()
        ));
    }
    std::fs::create_dir_all(d).map_err(|e| format!("--plot {}: {e}", d.display()))
}

/// The budget as a table for people.
pub fn budget_table(b: &Budget, lat: f64, prof: &Profile, scheme: &str, dwell_s: f64) -> String {
    let mut s = format!(
        "a priori azimuth error budget ({}), profile {}, latitude {lat}°, scheme {scheme}, dwell {dwell_s} s\n",
        b.model, prof.name
    );
    s.push_str(&format!("{:<20} {:>12} {:>10}\n", "term", "1σ arcmin", "1σ arcsec"));
    for t in &b.terms {
        s.push_str(&format!(
            "{:<20} {:>12.3} {:>10.1}\n",
            t.name,
            t.sigma_deg * 60.0,
            t.sigma_deg * 3600.0
        ));
    }
    s.push_str(&format!(
        "{:<20} {:>12.3} {:>10.1}\n",
        "total (RSS, 1σ)",
        b.sigma_deg * 60.0,
        b.sigma_deg * 3600.0
    ));
    s.push_str(&format!(
        "{:<20} {:>12.3} {:>10.1}",
        "p = 0.9 (1.645σ)",
        b.p90_deg * 60.0,
        b.p90_deg * 3600.0
    ));
    s
}

/// A status for people.
pub fn status_text(st: &gyrocompass::device::Status) -> String {
    format!(
        "state {}  position {}  encoder {:.4}°  gyro {:.2} °C  supply {:.2} V  faults [{}]  boot {:#06x}  uptime {:.1} s",
        st.state,
        st.position.map(|p| p.to_string()).unwrap_or_else(|| "-".into()),
        st.encoder_deg,
        st.gyro_temp_c,
        st.supply_v,
        st.faults.join(", "),
        st.boot_id,
        st.uptime_s
    )
}

/// A measurement for people.
pub fn measurement_text(m: &Measurement, units: &[AngleUnit]) -> String {
    let az: Vec<String> = units.iter().map(|u| u.format_azimuth(m.azimuth.deg)).collect();
    // The error bar in every unit asked for (arcmin once for deg and dms).
    let bar = |deg: f64| {
        let mut v: Vec<String> =
            units.iter().map(|u| format!("±{}", u.format_error(deg))).collect();
        v.dedup();
        v.join("  ")
    };
    let mut s = format!(
        "azimuth   {}\n          {} (1σ);  {} (p = 0.9)\npitch     {:+.4}° ± {:.2}″ (1σ)\nroll      {:+.4}° ± {:.2}″ (1σ)\nlatitude  {}  scheme {}  profile {}\ndevice    {} {}{}\n",
        az.join("   "),
        bar(m.azimuth.sigma_deg),
        bar(m.azimuth.p90_deg.unwrap_or(f64::NAN)),
        m.pitch.deg,
        m.pitch.sigma_deg * 3600.0,
        m.roll.deg,
        m.roll.sigma_deg * 3600.0,
        match m.latitude_sigma_deg {
            Some(sd) => format!(
                "{} ± {:.2}° (1σ, from the gyro)",
                gyrocompass::units::format_latitude(m.latitude_deg),
                sd
            ),
            None => gyrocompass::units::format_latitude(m.latitude_deg),
        },
        m.scheme,
        m.profile,
        m.device.model,
        m.device.serial,
        if m.device.simulated { " (SIMULATED)" } else { "" },
    );
    if let Some(g) = &m.magnetic {
        s.push_str(&format!(
            "magnetic  azimuth {:.2}° ± {:.2}° (1σ), declination {:+.2}° ± {:.2}°\n          {} on {}; budget field {} ({:.3} Oe 1σ per axis)\n",
            g.magnetic_azimuth_deg,
            g.magnetic_azimuth_sigma_deg,
            g.declination_deg,
            g.declination_sigma_deg,
            g.model,
            g.date,
            g.field,
            g.budget_field_oe,
        ));
    }
    // On a terminal a warning wraps at its width; in a file it stays one line.
    let width = terminal_width().unwrap_or(usize::MAX);
    for w in &m.warnings {
        s.push_str(&wrap(&format!("warning: {w}"), width, 9));
    }
    s.trim_end().to_string()
}

/// A line broken at spaces into lines of at most `width` characters, the
/// continuations indented by `indent`. A line that fits is left as it is, its runs
/// of spaces (a table's alignment) included; a word longer than the width is not
/// broken.
pub fn wrap(text: &str, width: usize, indent: usize) -> String {
    if text.chars().count() <= width {
        return format!("{text}\n");
    }
    let mut out = String::new();
    let lead = text.len() - text.trim_start_matches(' ').len();
    let mut line = text[..lead].to_string();
    let mut first = true;
    for word in text[lead..].split(' ') {
        let len = line.chars().count();
        let start = if first { lead } else { indent };
        if !word.is_empty() && len > start && len + 1 + word.chars().count() > width {
            out.push_str(line.trim_end());
            out.push('\n');
            line = " ".repeat(indent);
            first = false;
        } else if len > start || (!first && len > indent) {
            line.push(' ');
        }
        line.push_str(word);
    }
    out.push_str(line.trim_end());
    out.push('\n');
    out
}
