//! Site defaults: a config file whose values stand in for the environment
//! variables that are not set, so that one rule holds everywhere: **flags over
//! environment over file** (over the built-in defaults).
//!
//! The file is `--config FILE`, else `$GYROCOMPASS_CONFIG`, else
//! `$XDG_CONFIG_HOME/gyrocompass/config.toml` (default `~/.config/…`). A missing
//! default file is no error; a missing or bad named one is.

use std::path::PathBuf;

use serde::Deserialize;

/// The keys of the file, each the default of one environment variable.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `GYROCOMPASS_PORT`: the unit (as --port).
    pub port: Option<String>,
    /// `GYROCOMPASS_BAUD`.
    pub baud: Option<u32>,
    /// `GYROCOMPASS_LAT`: the site latitude (a number, or text such as "55.7N").
    pub lat: Option<toml::Value>,
    /// `GYROCOMPASS_UNITS`: units of text output.
    pub units: Option<Vec<String>>,
    /// `GYROCOMPASS_PROFILE`: the instrument profile.
    pub profile: Option<String>,
    /// `GYROCOMPASS_SCHEME`: the measurement scheme.
    pub scheme: Option<String>,
    /// `GYROCOMPASS_LON`: the site longitude (a number, or text such as "37.6E").
    pub lon: Option<toml::Value>,
    /// `GYROCOMPASS_FIELD`: the magnetic field, "vehicle" or "earth".
    pub field: Option<String>,
}

/// The environment variables the file provides defaults for.
pub const VARS: [&str; 8] = [
    "GYROCOMPASS_PORT",
    "GYROCOMPASS_BAUD",
    "GYROCOMPASS_LAT",
    "GYROCOMPASS_UNITS",
    "GYROCOMPASS_PROFILE",
    "GYROCOMPASS_SCHEME",
    "GYROCOMPASS_LON",
    "GYROCOMPASS_FIELD",
];

/// The config file to read: (path, whether it was named explicitly).
pub fn path(args: &[String]) -> Option<(PathBuf, bool)> {
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--" {
            break;
        }
        if a == "--config" {
            return it.next().map(|p| (PathBuf::from(p), true));
        }
        if let Some(p) = a.strip_prefix("--config=") {
            return Some((PathBuf::from(p), true));
        }
    }
    if let Some(p) = std::env::var_os("GYROCOMPASS_CONFIG").filter(|p| !p.is_empty()) {
        return Some((PathBuf::from(p), true));
    }
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some((base.join("gyrocompass").join("config.toml"), false))
}

/// Read the config file (if any) and set each of its values as the environment
/// variable's value where that variable is not set. Called once, before the
/// command line is parsed and before any thread starts.
pub fn apply(args: &[String]) -> Result<Option<PathBuf>, String> {
    let Some((p, named)) = path(args) else { return Ok(None) };
    use gyrocompass::files::{read_text, FileError};
    let text = match read_text(&p, 1 << 20) {
        Ok(t) => t,
        Err(FileError::Io { source, .. })
            if !named && source.kind() == std::io::ErrorKind::NotFound =>
        {
            return Ok(None)
        }
        Err(e) => return Err(format!("config {e}")),
    };
    let c: Config = toml::from_str(&text).map_err(|e| {
        format!(
            "config {}: {} (keys: port, baud, lat, lon, field, units, profile, scheme)",
            p.display(),
            e.message()
        )
    })?;
    let coordinate = |key: &str, v: &Option<toml::Value>, example: &str| match v {
        None => Ok(None),
        Some(toml::Value::Float(x)) => Ok(Some(x.to_string())),
        Some(toml::Value::Integer(x)) => Ok(Some(x.to_string())),
        Some(toml::Value::String(s)) => Ok(Some(s.clone())),
        Some(_) => Err(format!(
            "config {}: `{key}` must be a number or a string such as \"{example}\"",
            p.display()
        )),
    };
    let lat = coordinate("lat", &c.lat, "55.7N")?;
    let lon = coordinate("lon", &c.lon, "37.6E")?;
    // As the latitude: a file's value is judged here, where its error can name the key.
    let given = |flag: &str, var: &str| {
        args.iter().any(|a| a == flag || a.starts_with(&format!("{flag}=")))
            || std::env::var_os(var).is_some()
    };
    if let (Some(l), false) = (&lon, given("--lon", "GYROCOMPASS_LON")) {
        if let Err(e) = l.parse::<gyrocompass::site::Longitude>() {
            return Err(format!("config {}: lon = {l}: {e}", p.display()));
        }
    }
    if let (Some(f), false) = (&c.field, given("--field", "GYROCOMPASS_FIELD")) {
        if let Err(e) = f.parse::<gyrocompass::field::FieldKind>() {
            return Err(format!("config {}: field = {f}: {e}", p.display()));
        }
    }
    // A latitude the command will take from the file is judged here, so that its
    // error names the file and the key, not `--lat` (unless `--lat` is given, or
    // the environment sets it).
    let lat_given = args.iter().any(|a| a == "--lat" || a.starts_with("--lat="))
        || std::env::var_os("GYROCOMPASS_LAT").is_some();
    if let (Some(l), false) = (&lat, lat_given) {
        if !l.trim().starts_with("auto") {
            if let Err(e) = l.parse::<gyrocompass::site::Latitude>() {
                return Err(format!("config {}: lat = {l}: {e}", p.display()));
            }
        }
    }
    let values = [
        c.port,
        c.baud.map(|b| b.to_string()),
        lat,
        c.units.map(|u| u.join(",")),
        c.profile,
        c.scheme,
        lon,
        c.field,
    ];
    for (var, v) in VARS.iter().zip(values) {
        if let Some(v) = v {
            if std::env::var_os(var).is_none() {
                // Single-threaded here: nothing else reads the environment yet.
                std::env::set_var(var, v);
            }
        }
    }
    Ok(Some(p))
}
