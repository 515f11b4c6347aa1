//! `gyrocompass sim`: Run the simulated unit standalone on a pseudo-terminal or a TCP port.

use std::io::Write;
use std::path::PathBuf;

use clap::Args as ClapArgs;

use gyrocompass::sim::Scenario;

use crate::args::parse_key_value;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass sim`.
#[derive(ClapArgs)]
pub struct Args {
    /// Serve on a new pseudo-terminal (its path is printed on stdout).
    #[arg(long, conflicts_with = "tcp")]
    pub pty: bool,
    /// Serve on TCP, e.g. 127.0.0.1:4001 (port 0: any free port; the address is printed).
    #[arg(long)]
    pub tcp: Option<String>,
    /// Let --tcp listen on every interface (0.0.0.0, [::]): the simulated unit
    /// has no authentication, so this exposes it to the network.
    #[arg(long, requires = "tcp")]
    pub all_interfaces: bool,
    /// Scenario as KEY=VALUE,… (the same keys as --port sim:…).
    #[arg(long, default_value = "")]
    pub scenario: String,
    /// Scenario as a TOML file (keys as in the string form). (`--config` is the
    /// site defaults file of every command.)
    #[arg(long, value_name = "FILE")]
    pub scenario_file: Option<PathBuf>,
    /// Set one scenario key (repeatable), e.g. --set azimuth=120.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_key_value)]
    pub set: Vec<(String, String)>,
    /// Latitude when the scenario names none, degrees (any on the Earth, ±90°).
    #[arg(long, default_value = "55.7", allow_negative_numbers = true, value_parser = parse_world_lat)]
    pub lat: gyrocompass::site::WorldLatitude,
}

/// `--lat`: any latitude on the Earth.
fn parse_world_lat(s: &str) -> Result<gyrocompass::site::WorldLatitude, String> {
    s.parse().map_err(|e: gyrocompass::site::SiteError| e.to_string())
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let Args { pty, tcp, all_interfaces, scenario, scenario_file, set, lat } = a;
    if let Some(addr) = &tcp {
        use std::net::ToSocketAddrs;
        // An address that does not resolve fails at bind, as a unit's port would.
        let every = addr
            .to_socket_addrs()
            .map(|mut it| it.any(|sa| sa.ip().is_unspecified()))
            .unwrap_or(false);
        if every && !all_interfaces {
            return Err(usage(format!(
                "--tcp {addr}: that listens on every interface and exposes an unauthenticated unit to the network; use 127.0.0.1 (or ::1), or add --all-interfaces"
            )));
        }
        if every {
            say(format!("warning: --tcp {addr}: the simulated unit listens on every interface, without authentication"));
        }
    }
    let mut sc = match scenario_file {
        Some(path) => {
            let text = gyrocompass::files::read_text(&path, 1 << 20)
                .map_err(|e| usage(format!("--scenario-file {e}")))?;
            let mut sc: Scenario =
                toml::from_str(&text).map_err(|e| usage(format!("{}: {e}", path.display())))?;
            if sc.speed == 0.0 {
                sc.speed = 1.0;
            }
            sc
        }
        None => {
            let mut spec = scenario.clone();
            if !spec.split(',').any(|kv| kv.trim_start().starts_with("speed=")) {
                spec = if spec.is_empty() { "speed=1".into() } else { format!("{spec},speed=1") };
            }
            Scenario::parse(&spec).map_err(usage)?
        }
    };
    for (k, v) in &set {
        sc.set(k, v).map_err(usage)?;
    }
    sc.validate().map_err(usage)?;
    gyrocompass::sim::server::check_speed(&sc).map_err(usage)?;
    let ready = |where_: &str| {
        print_stdout(where_);
        let _ = std::io::stdout().flush();
    };
    let r = if pty {
        gyrocompass::sim::server::serve_pty(&sc, lat.deg(), ready)
    } else if let Some(addr) = tcp {
        gyrocompass::sim::server::serve_tcp(&sc, lat.deg(), &addr, ready)
    } else {
        return Err(usage("give --pty or --tcp ADDR"));
    };
    r.map_err(|e| match e {
        e @ gyrocompass::sim::server::ServeError::Stopped => {
            fail(Class::Interrupted, e.to_string())
        }
        e => fail(Class::Unit, e.to_string()),
    })
}
