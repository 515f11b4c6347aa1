//! The library says what failed and what would cure it in its own words; only the
//! command line names its flags (`exit::advice`).

use std::process::Command;

/// A string literal in the library's code (not its tests, not its comments) that
/// names a command-line flag: ` --flag`, `(--flag`, `` `--flag`` or `"--flag`.
fn flags_named_in(text: &str) -> Vec<String> {
    let mut found = vec![];
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            break; // the test module, at the end of a file
        }
        let code = line.trim_start();
        if code.starts_with("//") || !code.contains('"') {
            continue;
        }
        // Only what is inside quotes.
        for (k, part) in code.split('"').enumerate() {
            if k % 2 == 0 {
                continue;
            }
            let b = part.as_bytes();
            for j in 0..b.len().saturating_sub(3) {
                let before_ok = j == 0 || matches!(b[j - 1], b' ' | b'(' | b'`');
                if before_ok && &b[j..j + 2] == b"--" && b[j + 2].is_ascii_lowercase() {
                    found.push(format!("line {}: {}", i + 1, code));
                }
            }
        }
    }
    found
}

#[test]
fn no_library_message_names_a_flag() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut bad = vec![];
    let mut stack = vec![root.clone()];
    let mut files = 0;
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p != root.join("bin") {
                    stack.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "rs") {
                files += 1;
                let text = std::fs::read_to_string(&p).unwrap();
                for f in flags_named_in(&text) {
                    bad.push(format!("{}: {f}", p.display()));
                }
            }
        }
    }
    assert!(files > 30, "{files} library files read");
    assert!(bad.is_empty(), "library messages that name a flag:\n{}", bad.join("\n"));
    // The scanner itself sees one.
    assert_eq!(flags_named_in("    format!(\"or use --retry-on-motion N\")").len(), 1);
    assert!(flags_named_in("    // or use --retry-on-motion N").is_empty());
}

#[test]
fn the_command_line_adds_the_flag_the_library_means() {
    let dir = std::env::temp_dir().join(format!("gc-house-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("noport.toml");
    std::fs::write(&plan, "[[station]]\nid = \"A\"\nlat = 55.7\n").unwrap();
    let o = Command::new(crate::common::bin())
        .args(["survey", "--non-interactive"])
        .arg(&plan)
        .env_remove("GYROCOMPASS_PORT")
        .env_remove("GYROCOMPASS_CONFIG")
        .env("XDG_CONFIG_HOME", &dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no unit") && err.contains("give --port, GYROCOMPASS_PORT"), "{err}");
    // A station with no position and no receiver: the flag that gives one.
    std::fs::write(&plan, "port = \"sim\"\n[[station]]\nid = \"A\"\n").unwrap();
    let o = Command::new(crate::common::bin())
        .args(["survey", "--non-interactive"])
        .arg(&plan)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("has no lat") && err.contains("--gnss receiver"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A simulated unit's world may be anywhere on the Earth (±90°), and its latitude
/// is checked by the one constructor for it, as the method's is by `Latitude`'s.
#[test]
fn the_simulated_world_takes_any_latitude_on_the_earth_and_no_other() {
    for (lat, why) in [("95", "not a latitude (−90…90°)"), ("nan", "not a latitude")] {
        let o = Command::new(crate::common::bin()).args(["sim", "--lat", lat]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(why), "{lat}: {err}");
    }
    let o = Command::new(crate::common::bin())
        .args(["measure", "--lat", "55.7", "--port", "sim:lat=91", "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("sim key `lat`"), "{err}");
}
