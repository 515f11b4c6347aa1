//! `gyrocompass ports`: the serial ports on this machine, with their USB details,
//! and with `--probe` the units that answer IDENTIFY.

use clap::Args as ClapArgs;

use gyrocompass::ports::PortInfo;
use gyrocompass::transport::{OpenOptions, PortAddress};

use crate::args::OutputArgs;
use crate::exit::*;
use crate::output::*;

/// Arguments of `gyrocompass ports`.
#[derive(ClapArgs)]
pub struct Args {
    /// Ask each port for IDENTIFY and show the unit that answers (this sends bytes
    /// on every port listed).
    #[arg(long)]
    pub probe: bool,
    /// More ports to probe beside those listed (a pseudo-terminal, tcp:HOST:PORT).
    #[arg(requires = "probe", value_name = "PORT")]
    pub extra: Vec<String>,
    /// Line rate for the probe, baud.
    #[arg(long, env = "GYROCOMPASS_BAUD", default_value_t = 115_200)]
    pub baud: u32,
    #[command(flatten)]
    pub out: OutputArgs,
}

/// A port and, when probed, what answered.
#[derive(serde::Serialize)]
struct Row {
    #[serde(flatten)]
    info: PortInfo,
    #[serde(skip_serializing_if = "Option::is_none")]
    unit: Option<serde_json::Value>,
}

/// The units that answer on the listed ports and on `extra`: (port, model, serial).
pub fn probe_all(
    extra: &[String],
    baud: u32,
) -> anyhow::Result<Vec<(PortInfo, Result<gyrocompass::device::DeviceInfo, String>)>> {
    let mut ports = gyrocompass::ports::list().map_err(|e| fail(Class::Unit, e))?;
    for e in extra {
        ports.push(PortInfo { port: e.clone(), kind: "given".into(), ..Default::default() });
    }
    let opts = OpenOptions { baud, device_speed: 1.0, rs485: false };
    Ok(ports
        .into_iter()
        .map(|p| {
            let r = p
                .port
                .parse::<PortAddress>()
                .map_err(|e| e.to_string())
                .and_then(|a| gyrocompass::ports::probe(&a, &opts, 1));
            (p, r)
        })
        .collect())
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    let rows: Vec<Row> = if a.probe {
        probe_all(&a.extra, a.baud)?
            .into_iter()
            .map(|(info, r)| Row {
                info,
                unit: Some(match r {
                    Ok(d) => serde_json::json!({"model": d.model, "serial": d.serial, "firmware": d.firmware}),
                    Err(e) => serde_json::json!({"none": e}),
                }),
            })
            .collect()
    } else {
        gyrocompass::ports::list()
            .map_err(|e| fail(Class::Unit, e))?
            .into_iter()
            .map(|info| Row { info, unit: None })
            .collect()
    };
    if a.out.json() {
        // One object, as every command's JSON is (docs/output.md).
        emit("gyrocompass/ports/v1", &serde_json::json!({ "ports": rows }))?;
        return Ok(());
    }
    if rows.is_empty() {
        print_stdout("no serial ports found");
        return Ok(());
    }
    let mut s = String::new();
    for r in &rows {
        let i = &r.info;
        s.push_str(&i.port);
        if i.kind == "usb" {
            s.push_str(&format!(
                "  usb {}:{}  {} {}{}",
                i.vid,
                i.pid,
                i.manufacturer,
                i.product,
                if i.serial.is_empty() { String::new() } else { format!("  serial {}", i.serial) }
            ));
        } else {
            s.push_str(&format!("  {}", i.kind));
        }
        if !i.driver.is_empty() {
            s.push_str(&format!("  driver {}", i.driver));
        }
        if let Some(u) = &r.unit {
            match u.get("model") {
                Some(m) => s.push_str(&format!(
                    "  → unit {} serial {}",
                    m.as_str().unwrap_or(""),
                    u["serial"]
                )),
                None => s.push_str("  → no unit"),
            }
        }
        s.push('\n');
    }
    print_stdout(s.trim_end());
    Ok(())
}
