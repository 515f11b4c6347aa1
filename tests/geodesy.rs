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
