//! GNU Gama's gama-local: every export validates against its schema
//! (`../shared/gama/gama-local.xsd`, GNU Gama 2.24's, with xmllint), a polar
//! survey becomes a network with fixed stations, approximate target coordinates
//! and distances, and `--gama-into` adds the observations to a user's network.

use std::process::Command;

use crate::common::bin;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gc-gama-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// xmllint against the shared schema; `false` (with a message) when either is
/// missing: the check is skipped, never failed.
pub(crate) fn validate(xml: &std::path::Path) -> bool {
    let xsd = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/gama/gama-local.xsd");
    if !std::path::Path::new(xsd).exists() {
        eprintln!("skipped: {xsd} is not beside the project; the schema check needs it");
        return false;
    }
    let Ok(o) = Command::new("xmllint").args(["--noout", "--schema", xsd]).arg(xml).output() else {
        eprintln!(
            "skipped: xmllint is not installed (Debian: libxml2-utils); the schema check needs it"
        );
        return false;
    };
    assert!(
        o.status.success(),
        "{} does not validate:\n{}",
        xml.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    true
}

const PLAN: &str = r#"port = "sim:azimuth=100"
dwell = "30s"
preliminary = "3s"
grid = "gk"
datum = "sk42"
field_date = "2026-12-22"

[[station]]
id = "A"
lat = 55.7558
lon = 37.6173
repeats = 2
[[station.line]]
to = "T1"
angle = 20.0
distance_m = 412.345
[[station.line]]
to = "T2"
angle = 200.5
distance_m = 250.0
distance_sigma_m = 0.002

[[station]]
id = "B"
lat = 55.76
lon = 37.63
[[station.line]]
to = "T1"
angle = 300.0
"#;

fn surveyed(dir: &std::path::Path) {
    std::fs::write(dir.join("plan.toml"), PLAN).unwrap();
    let o = Command::new(bin())
        .current_dir(dir)
        .args(["survey", "plan.toml", "--non-interactive"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn attr(l: &str, k: &str) -> Option<String> {
    Some(l.split(&format!(" {k}=\"")).nth(1)?.split('"').next()?.to_string())
}

#[test]
fn a_polar_survey_becomes_a_network_gama_local_can_adjust_and_it_validates() {
    let dir = tmp("polar");
    surveyed(&dir);
    let o = Command::new(bin())
        .current_dir(&dir)
        .args(["survey", "report", "plan.jsonl", "--json", "--gama", "net.xml"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let xml = std::fs::read_to_string(dir.join("net.xml")).unwrap();
    validate(&dir.join("net.xml"));
    assert!(xml.contains("angular=\"360\""), "degrees, not gon: {xml}");
    // The stations fixed at their grid coordinates.
    for s in rep["stations"].as_array().unwrap() {
        let id = s["station"].as_str().unwrap();
        let line = xml.lines().find(|l| l.starts_with(&format!("<point id=\"{id}\""))).unwrap();
        assert_eq!(attr(line, "fix").as_deref(), Some("xy"), "{line}");
        let x: f64 = attr(line, "x").unwrap().parse().unwrap();
        assert!((x - s["grid"]["northing_m"].as_f64().unwrap()).abs() < 1e-4);
    }
    // A target with a distance: the polar coordinates, free to adjust, and a
    // distance observation in millimetres' σ beside its azimuth.
    let a = &rep["stations"][0];
    let t1 = a["lines"].as_array().unwrap().iter().find(|l| l["to"] == "T1").unwrap();
    let p = &t1["polar"];
    let line = xml.lines().find(|l| l.starts_with("<point id=\"T1\"")).unwrap();
    assert_eq!(attr(line, "adj").as_deref(), Some("xy"));
    let (x, y): (f64, f64) =
        (attr(line, "x").unwrap().parse().unwrap(), attr(line, "y").unwrap().parse().unwrap());
    assert!(
        (x - p["northing_m"].as_f64().unwrap()).abs() < 1e-4
            && (y - p["easting_m"].as_f64().unwrap()).abs() < 1e-4
    );
    // Polar coordinates from the station, the grid azimuth and the distance.
    let az = t1["grid_azimuth_deg"].as_f64().unwrap().to_radians();
    let n0 = a["grid"]["northing_m"].as_f64().unwrap();
    assert!((p["northing_m"].as_f64().unwrap() - (n0 + 412.345 * az.cos())).abs() < 1e-6);
    let d = xml.lines().find(|l| l.starts_with("<distance to=\"T2\"")).unwrap();
    assert_eq!(attr(d, "val").as_deref(), Some("250.0000"));
    assert_eq!(attr(d, "stdev").as_deref(), Some("2.00"), "σ in mm");
    assert_eq!(xml.matches("<distance ").count(), 2, "B's line has no distance: {xml}");
}

#[test]
fn gama_into_adds_the_observations_to_a_users_network_and_never_rewrites_it() {
    let dir = tmp("into");
    surveyed(&dir);
    let net = r#"<?xml version="1.0" encoding="UTF-8"?>
<gama-local xmlns="http://www.gnu.org/software/gama/gama-local">
<network axes-xy="ne">
<description>a user's network</description>
<parameters sigma-act="apriori" />
<points-observations>
<point id="A" x="6186000.000" y="7412000.000" fix="xy" />
<point id="B" x="6186500.000" y="7412800.000" fix="xy" />
<point id="T1" x="6186300.000" y="7412200.000" adj="xy" />
<point id="T2" x="6185800.000" y="7411900.000" adj="xy" />
<obs from="A">
<distance to="B" val="943.398" stdev="3" />
</obs>
</points-observations>
</network>
</gama-local>
"#;
    std::fs::write(dir.join("net.xml"), net).unwrap();
    let run = |extra: &[&str]| {
        Command::new(bin())
            .current_dir(&dir)
            .args(["survey", "report", "plan.jsonl"])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--gama-into", "net.xml", "--output", "out.xml"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(dir.join("net.xml")).unwrap(),
        net,
        "the user's file is as it was"
    );
    let out = std::fs::read_to_string(dir.join("out.xml")).unwrap();
    validate(&dir.join("out.xml"));
    // Everything the user wrote is there, in its place; the new observations
    // before </points-observations>, in gon (the network's default unit).
    assert!(out.starts_with(&net[..net.find("</points-observations>").unwrap()]));
    assert_eq!(out.matches("<azimuth ").count(), 3, "{out}");
    let az = out.lines().find(|l| l.starts_with("<azimuth ")).unwrap();
    assert!(!attr(az, "val").unwrap().contains('-'), "gon, as the network reads it: {az}");
    // Into the network itself: refused.
    let o = run(&["--gama-into", "net.xml", "--output", "net.xml", "--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    // Over an existing file without --force: refused.
    let o = run(&["--gama-into", "net.xml", "--output", "out.xml"]);
    assert_eq!(o.status.code(), Some(2));
    // A network without one of the points: refused, naming it, before the report.
    std::fs::write(
        dir.join("small.xml"),
        net.replace("<point id=\"T2\" x=\"6185800.000\" y=\"7411900.000\" adj=\"xy\" />\n", ""),
    )
    .unwrap();
    let o = run(&["--gama-into", "small.xml", "--output", "o2.xml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("T2"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.stdout.is_empty() && !dir.join("o2.xml").exists());
    // Not a gama-local document: refused.
    std::fs::write(dir.join("x.xml"), "<svg/>").unwrap();
    let o = run(&["--gama-into", "x.xml", "--output", "o3.xml"]);
    assert_eq!(o.status.code(), Some(2));
}
