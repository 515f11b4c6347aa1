//! Site defaults: where the config file, the environment and the flags disagree,
//! the flag wins over the environment and the environment over the file.

use std::process::Command;

/// The command with a clean environment whose config home is `home`.
fn cmd(home: &std::path::Path) -> Command {
    let mut c = Command::new(crate::common::bin());
    // Every variable of the program's, whatever the list is today (the binary's
    // own list is `config::VARS`; a copy here would drift from it).
    for (v, _) in std::env::vars().filter(|(k, _)| k.starts_with("GYROCOMPASS_")) {
        c.env_remove(v);
    }
    c.env("XDG_CONFIG_HOME", home).env("HOME", home);
    c
}

fn plan(c: &mut Command, extra: &[&str]) -> serde_json::Value {
    let o = c.args(["plan", "--json", "--scheme", "classic"]).args(extra).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn flags_over_environment_over_file() {
    let home = std::env::temp_dir().join(format!("gc-config-{}", std::process::id()));
    let dir = home.join("gyrocompass");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        "lat = 10.0\nprofile = \"dup4m\"\nport = \"sim:seed=5\"\n",
    )
    .unwrap();
    // The file alone (found at the XDG path).
    let v = plan(&mut cmd(&home), &[]);
    assert_eq!(v["latitude_deg"], 10.0);
    assert_eq!(v["profile"], "dup4m");
    // The environment over the file.
    let v = plan(
        cmd(&home).env("GYROCOMPASS_LAT", "33.9S").env("GYROCOMPASS_PROFILE", "precision"),
        &[],
    );
    assert_eq!(v["latitude_deg"], -33.9);
    assert_eq!(v["profile"], "precision");
    // The flag over both.
    let v = plan(
        cmd(&home).env("GYROCOMPASS_LAT", "20").env("GYROCOMPASS_PROFILE", "precision"),
        &["--lat", "55.7", "--profile", "dup4"],
    );
    assert_eq!(v["latitude_deg"], 55.7);
    assert_eq!(v["profile"], "dup4");
    // The port from the file reaches a unit command; the environment's wins.
    let o = cmd(&home).args(["info", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["serial"], 184_005);
    let o =
        cmd(&home).env("GYROCOMPASS_PORT", "sim:seed=7").args(["info", "--json"]).output().unwrap();
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["serial"], 184_007);
    // --config names another file, over the XDG one.
    let other = home.join("other.toml");
    std::fs::write(&other, "lat = \"45°30′N\"\n").unwrap();
    let v = plan(&mut cmd(&home), &["--config", other.to_str().unwrap()]);
    assert_eq!(v["latitude_deg"], 45.5);
    // A bad file is a usage error naming it; a named file that is missing too.
    std::fs::write(&other, "latitude = 45\n").unwrap();
    for args in [
        vec!["--config", other.to_str().unwrap(), "plan", "--lat", "1"],
        vec!["--config", "/nonexistent/x.toml", "plan", "--lat", "1"],
    ] {
        let o = cmd(&home).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("config "), "{args:?}");
    }
    // A latitude the file gives that is no latitude: the error names the file and
    // the key, not `--lat`; a --lat on the command line does not need it.
    std::fs::write(&other, "lat = 95\n").unwrap();
    let o = cmd(&home).args(["--config", other.to_str().unwrap(), "plan"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let first = err.lines().next().unwrap_or("");
    assert!(first.contains("other.toml") && first.contains("lat = 95"), "{err}");
    let v = plan(&mut cmd(&home), &["--config", other.to_str().unwrap(), "--lat", "50"]);
    assert_eq!(v["latitude_deg"], 50.0);
    let _ = std::fs::remove_dir_all(&home);
}
