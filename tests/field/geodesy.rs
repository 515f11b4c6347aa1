//! Grid convergence and coordinates against PROJ (fixtures/geodesy/reference.csv,
//! made by fixtures/geodesy/make_reference.py with pyproj).

use gyrocompass::geodesy::{to_grid, Grid};

#[test]
fn convergence_and_coordinates_agree_with_proj() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/geodesy/reference.csv"
    ))
    .unwrap();
    let mut n = 0;
    let mut worst_gamma: f64 = 0.0;
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("grid")) {
        let f: Vec<&str> = line.split(',').collect();
        let grid = match f[0] {
            "utm" => Grid::Utm,
            _ => Grid::Gk,
        };
        let (lat, lon): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        let (zone, e, nn, g): (u32, f64, f64, f64) = (
            f[3].parse().unwrap(),
            f[4].parse().unwrap(),
            f[5].parse().unwrap(),
            f[6].parse().unwrap(),
        );
        if lat.abs() > 84.0 {
            assert!(to_grid(grid, lat, lon).is_err());
            continue;
        }
        let p = to_grid(grid, lat, lon).unwrap();
        assert_eq!(p.zone, zone, "{line}");
        let dg = (p.convergence_deg - g).abs();
        worst_gamma = worst_gamma.max(dg);
        assert!(dg < 1e-6, "{line}: convergence {} vs PROJ {g}", p.convergence_deg);
        assert!(
            (p.easting_m - e).abs() < 1e-3 && (p.northing_m - nn).abs() < 1e-3,
            "{line}: {} {}",
            p.easting_m,
            p.northing_m
        );
        n += 1;
    }
    assert!(n >= 200, "{n} points");
    eprintln!("{n} points, worst convergence difference {worst_gamma:e}°");
}

#[test]
fn sk42_and_sk95_gauss_kruger_from_wgs84_agree_with_proj() {
    use gyrocompass::geodesy::{to_grid_spec, Datum, GridSpec};
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/geodesy/datum_reference.csv"
    ))
    .unwrap();
    let (mut same, mut epsg, mut gsk, mut gost) = (0, 0, 0, 0);
    let (mut worst_same, mut worst_epsg, mut worst_gsk, mut worst_gost): (f64, f64, f64, f64) =
        (0.0, 0.0, 0.0, 0.0);
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("kind")) {
        let f: Vec<&str> = line.split(',').collect();
        let datum = match f[1] {
            "sk42" => Datum::Sk42,
            "sk95" => Datum::Sk95,
            _ => Datum::Gsk2011,
        };
        let grid = if f[2] == "gk" { Grid::Gk } else { Grid::Gk3 };
        let (lat, lon): (f64, f64) = (f[3].parse().unwrap(), f[4].parse().unwrap());
        let zone: u32 = f[5].parse().unwrap();
        let (e, n): (f64, f64) = (f[6].parse().unwrap(), f[7].parse().unwrap());
        let p = to_grid_spec(&GridSpec { grid, datum, zone: None }, lat, lon, 0.0).unwrap();
        assert_eq!(p.zone, zone, "{line}");
        let d = (p.easting_m - e).hypot(p.northing_m - n);
        if f[0] == "gsk" {
            // EPSG's GSK-2011 grids from WGS 84 by EPSG:9773, as the program does.
            assert!(d < 0.01, "{line}: {} {} is {d} m off", p.easting_m, p.northing_m);
            let g: f64 = f[8].parse().unwrap();
            assert!((p.convergence_deg - g).abs() < 1e-6, "{line}: γ {}", p.convergence_deg);
            worst_gsk = worst_gsk.max(d);
            gsk += 1;
        } else if f[0] == "e5044" || f[0] == "e5043" {
            // EPSG's own GOST-derived sets (Pulkovo 1942 / 1995 to WGS 84, EPSG:5044 and
            // EPSG:5043), inside their area of use: the program's composed chain is
            // the same transformation. (With the PZ-90.11 → WGS-84 step's sign wrong
            // it was 0.44 m off.)
            assert!(
                d < 0.001,
                "{line}: {} {} is {d} m from EPSG:{}",
                p.easting_m,
                p.northing_m,
                &f[0][1..]
            );
            worst_gost = worst_gost.max(d);
            gost += 1;
        } else if f[0] == "same" {
            // The same parameters: PROJ and this program agree to far below 0.1 m.
            assert!(d < 0.1, "{line}: {} {} is {d} m off", p.easting_m, p.northing_m);
            let g: f64 = f[8].parse().unwrap();
            assert!((p.convergence_deg - g).abs() < 1e-6, "{line}: γ {}", p.convergence_deg);
            worst_same = worst_same.max(d);
            same += 1;
        } else {
            // PROJ's default operation for EPSG:284nn / 200nn at these points is
            // EPSG:5044 / 5043 (docs/survey.md): the same transformation.
            assert!(d < 0.001, "{line}: {d} m from PROJ's default EPSG operation");
            worst_epsg = worst_epsg.max(d);
            epsg += 1;
        }
    }
    assert!(
        same >= 200 && epsg >= 100 && gsk >= 100 && gost >= 100,
        "{same}, {epsg}, {gsk} and {gost} points"
    );
    eprintln!("{same} points against the same parameters: worst {worst_same:.4} m; {gost} against EPSG:5044/5043: worst {worst_gost:.6} m; {epsg} against PROJ's default EPSG operation: worst {worst_epsg:.6} m; {gsk} GSK-2011 against EPSG: worst {worst_gsk:.4} m");
}

#[test]
fn utm_norway_and_svalbard_zones_and_a_forced_zone() {
    use gyrocompass::geodesy::{utm_zone_of, GridSpec};
    // Bergen is in 32V, not 31; Svalbard's 31X/33X/35X/37X.
    assert_eq!(utm_zone_of(60.39, 5.32), 32);
    assert_eq!(utm_zone_of(60.39, 2.9), 31);
    assert_eq!(utm_zone_of(78.22, 15.65), 33);
    assert_eq!(utm_zone_of(78.0, 8.9), 31);
    assert_eq!(utm_zone_of(79.0, 25.0), 35);
    assert_eq!(utm_zone_of(80.0, 35.0), 37);
    assert_eq!(utm_zone_of(71.9, 15.65), 33);
    let p = to_grid(Grid::Utm, 60.39, 5.32).unwrap();
    assert_eq!((p.zone, p.central_meridian_deg), (32, 9.0));
    // PROJ 9.5.1: +proj=utm +zone=32 +ellps=WGS84 at (60.39, 5.32).
    assert!((p.easting_m - 297_230.220_210).abs() < 1e-3, "{}", p.easting_m);
    assert!((p.northing_m - 6_700_510.175_254).abs() < 1e-3, "{}", p.northing_m);
    // A crew working across a zone edge keeps one zone: 35.9° E is in GK zone 6
    // (33° E), and the plan forces zone 7 (39° E).
    let own =
        gyrocompass::geodesy::to_grid_spec(&GridSpec::new(Grid::Gk), 55.75, 35.9, 0.0).unwrap();
    assert_eq!(own.zone, 6);
    let spec = GridSpec { zone: Some(7), ..GridSpec::new(Grid::Gk) };
    let p = gyrocompass::geodesy::to_grid_spec(&spec, 55.75, 35.9, 0.0).unwrap();
    assert_eq!((p.zone, p.central_meridian_deg), (7, 39.0));
    assert!(p.easting_m > 7_000_000.0 && p.easting_m < 7_500_000.0, "{}", p.easting_m);
    assert!(GridSpec { zone: Some(61), ..GridSpec::new(Grid::Gk) }.validate().is_err());
    assert!(GridSpec { zone: Some(120), ..GridSpec::new(Grid::Gk3) }.validate().is_ok());
}

/// The grid azimuth of a short line, against PROJ: on SK-42 and SK-95 the datum
/// turns every line by its share of the Laplace correction (up to about 26″ over
/// the CIS), which the grid azimuth must carry; on UTM and GSK-2011 nothing turns
/// (fixtures/geodesy/azimuth_reference.csv, made by make_azimuth_reference.py).
#[test]
fn a_short_lines_grid_azimuth_agrees_with_proj_to_a_hundredth_of_an_arcsecond() {
    use gyrocompass::geodesy::{to_grid_spec, Datum, GridSpec};
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/geodesy/azimuth_reference.csv"
    ))
    .unwrap();
    let mut worst = std::collections::BTreeMap::<&str, f64>::new();
    let mut turned: f64 = 0.0;
    let mut n = 0;
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("datum")) {
        let f: Vec<&str> = line.split(',').collect();
        let (datum, grid) = match (f[0], f[1]) {
            ("sk42", _) => (Datum::Sk42, Grid::Gk),
            ("sk95", _) => (Datum::Sk95, Grid::Gk),
            ("gsk2011", _) => (Datum::Gsk2011, Grid::Gk),
            _ => (Datum::Wgs84, Grid::Utm),
        };
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        let spec = GridSpec { datum, zone: Some(f[4].parse().unwrap()), ..GridSpec::new(grid) };
        let p = to_grid_spec(&spec, num(2), num(3), 0.0).unwrap();
        let got = p.grid_azimuth(num(5));
        let d = ((got - num(6) + 180.0).rem_euclid(360.0) - 180.0).abs() * 3600.0;
        let w = worst.entry(f[0]).or_default();
        *w = w.max(d);
        if matches!(datum, Datum::Sk42 | Datum::Sk95) {
            turned = turned.max(p.datum_azimuth_deg.abs() * 3600.0);
        } else {
            assert!(p.datum_azimuth_deg.abs() * 3600.0 < 1e-3, "{line}: {}", p.datum_azimuth_deg);
        }
        n += 1;
    }
    assert!(n >= 400, "{n} rows");
    eprintln!("{n} lines; worst against PROJ, arcsec: {worst:?}; largest datum term {turned:.2}″");
    for (datum, w) in &worst {
        assert!(*w < 0.01, "{datum}: worst {w:.4}″ against PROJ");
    }
    // Without the datum's term SK-42 is off by up to about 26″: the term is real.
    assert!(turned > 10.0, "{turned}″");
}

/// A point on a zone's edge goes to the zone east of it, on every grid and datum
/// (GSK-2011's geocentric round trip used to put 30° E into zone 5).
#[test]
fn a_longitude_on_a_zone_edge_belongs_to_the_zone_east_of_it_on_every_grid() {
    use gyrocompass::geodesy::{to_grid_spec, Datum, GridSpec};
    for (lon, gk, utm) in [(30.0, 6, 36), (60.0, 11, 41), (120.0, 21, 51)] {
        for datum in [Datum::Gsk2011, Datum::Sk42, Datum::Sk95] {
            let spec = GridSpec { datum, ..GridSpec::new(Grid::Gk) };
            let p = to_grid_spec(&spec, 55.0, lon, 0.0).unwrap();
            // SK-42 and SK-95 shift the longitude by seconds: their edge is their own.
            if datum == Datum::Gsk2011 {
                assert_eq!(p.zone, gk, "{datum:?} at {lon}° E");
            }
        }
        assert_eq!(to_grid(Grid::Utm, 55.0, lon).unwrap().zone, utm, "UTM at {lon}° E");
        assert_eq!(to_grid(Grid::Gk, 55.0, lon).unwrap().zone, gk, "GK at {lon}° E");
    }
    // 3° zones: zone n is centred on 3n° E, an edge (3n + 1.5°) goes east.
    assert_eq!(to_grid(Grid::Gk3, 55.0, 31.5).unwrap().zone, 11);
    assert_eq!(to_grid(Grid::Gk3, 55.0, 28.5).unwrap().zone, 10);
}
