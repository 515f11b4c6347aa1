//! Finding the unit: the serial ports on this machine with what the kernel knows of
//! each (on Linux from `/sys`: USB vendor and product ids, manufacturer, product,
//! serial number, driver), and a probe that asks a port for IDENTIFY.

use serde::Serialize;

use crate::device::{Device, DeviceInfo};
use crate::link::Link;
use crate::transport::{OpenOptions, PortAddress};

/// One serial port.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Default)]
pub struct PortInfo {
    /// Its path (`/dev/ttyUSB0`).
    pub port: String,
    /// `usb`, `pci`, `platform`, or `unknown`.
    pub kind: String,
    /// USB vendor id, 4 hex digits, or empty.
    pub vid: String,
    /// USB product id, 4 hex digits, or empty.
    pub pid: String,
    /// USB manufacturer string, or empty.
    pub manufacturer: String,
    /// USB product string, or empty.
    pub product: String,
    /// USB serial number, or empty.
    pub serial: String,
    /// Kernel driver (`ftdi_sio`, `cp210x`, `serial8250`, …), or empty.
    pub driver: String,
}

fn read_attr(dir: &std::path::Path, name: &str) -> String {
    // Sysfs attributes are small; a bound all the same.
    std::fs::read(dir.join(name))
        .map(|b| String::from_utf8_lossy(&b[..b.len().min(256)]).trim().to_string())
        .unwrap_or_default()
}

/// What `/sys` says of the tty `name` (`ttyUSB0`), under `sys_root` (`/sys`).
pub fn sysfs_info(sys_root: &std::path::Path, port: &str) -> PortInfo {
    let mut info =
        PortInfo { port: port.to_string(), kind: "unknown".into(), ..Default::default() };
    let Some(name) = std::path::Path::new(port).file_name() else { return info };
    let dev = sys_root.join("class/tty").join(name).join("device");
    let Ok(real) = std::fs::canonicalize(&dev) else { return info };
    if let Ok(d) = std::fs::read_link(dev.join("driver")) {
        info.driver = d.file_name().map(|f| f.to_string_lossy().to_string()).unwrap_or_default();
    }
    // Up the device tree to the USB device (the directory with idVendor).
    let mut dir = real.as_path();
    for _ in 0..8 {
        if dir.join("idVendor").exists() {
            info.kind = "usb".into();
            info.vid = read_attr(dir, "idVendor");
            info.pid = read_attr(dir, "idProduct");
            info.manufacturer = read_attr(dir, "manufacturer");
            info.product = read_attr(dir, "product");
            info.serial = read_attr(dir, "serial");
            return info;
        }
        match dir.parent() {
            Some(p) => dir = p,
            None => break,
        }
    }
    let s = real.to_string_lossy();
    info.kind = if s.contains("/pci") {
        "pci"
    } else if s.contains("/platform") {
        "platform"
    } else {
        "unknown"
    }
    .into();
    info
}

/// The serial ports on this machine, with what `/sys` says of each.
pub fn list() -> Result<Vec<PortInfo>, String> {
    let ports = serialport::available_ports().map_err(|e| e.to_string())?;
    let root = std::path::Path::new("/sys");
    Ok(ports.iter().map(|p| sysfs_info(root, &p.port_name)).collect())
}

/// Ask `address` for IDENTIFY (the link's own timeouts and retries bound it).
pub fn probe(
    address: &PortAddress,
    opts: &OpenOptions,
    bus_address: u8,
) -> Result<DeviceInfo, String> {
    let t = address.clone().open(opts).map_err(|e| e.to_string())?;
    let mut dev = Device::new(Link::new(t, bus_address));
    dev.identify().map_err(|e| e.to_string())
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn a_usb_adapter_is_described_from_a_sysfs_tree() {
        let root = std::env::temp_dir().join(format!("gc-sys-{}", std::process::id()));
        let usb = root.join("devices/pci0000:00/0000:00:14.0/usb1/1-2");
        let iface = usb.join("1-2:1.0/ttyUSB0");
        std::fs::create_dir_all(&iface).unwrap();
        for (k, v) in [
            ("idVendor", "0403\n"),
            ("idProduct", "6001\n"),
            ("manufacturer", "FTDI\n"),
            ("product", "USB-RS485\n"),
            ("serial", "A12345\n"),
        ] {
            std::fs::write(usb.join(k), v).unwrap();
        }
        let drv = root.join("bus/usb-serial/drivers/ftdi_sio");
        std::fs::create_dir_all(&drv).unwrap();
        std::os::unix::fs::symlink(&drv, iface.join("driver")).unwrap();
        let class = root.join("class/tty/ttyUSB0");
        std::fs::create_dir_all(&class).unwrap();
        std::os::unix::fs::symlink(&iface, class.join("device")).unwrap();
        let i = sysfs_info(&root, "/dev/ttyUSB0");
        assert_eq!(
            i,
            PortInfo {
                port: "/dev/ttyUSB0".into(),
                kind: "usb".into(),
                vid: "0403".into(),
                pid: "6001".into(),
                manufacturer: "FTDI".into(),
                product: "USB-RS485".into(),
                serial: "A12345".into(),
                driver: "ftdi_sio".into(),
            }
        );
        // No such tty: its name only.
        assert_eq!(sysfs_info(&root, "/dev/ttyS9").kind, "unknown");
        let _ = std::fs::remove_dir_all(&root);
    }
}
