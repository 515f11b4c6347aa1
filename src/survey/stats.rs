//! Station statistics, outliers, grid bearings and the reports.

use serde::Serialize;

use super::*;
use crate::geodesy::{to_grid_spec, GridPoint, GridSpec};
use crate::report::Measurement;
use crate::units::{wrap_deg_360, AngleUnit};

/// Statistics of one station.
#[derive(Debug, Clone, Serialize)]
pub struct StationStats {
    /// Station id.
    pub station: String,
    /// Measurements.
    pub n: usize,
    /// Repeats flagged as outliers (left out of the mean).
    pub outliers: Vec<u32>,
    /// Circular mean of the true azimuths (outliers left out), degrees.
    pub mean_azimuth_deg: f64,
    /// Sample standard deviation about the mean, degrees (n ≥ 2).
    pub sd_deg: Option<f64>,
    /// Standard error of the mean, degrees: sd/√n, or the mean reported σ/√n for one value.
    pub se_deg: f64,
    /// Mean reported 1σ of the measurements, degrees.
    pub mean_reported_sigma_deg: f64,
    /// Grid position and convergence.
    pub grid: Option<GridPoint>,
    /// Mean grid azimuth, degrees.
    pub mean_grid_azimuth_deg: Option<f64>,
    /// The station's deflection of the vertical (ξ, η), arcsec, where given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deflection_arcsec: Option<(f64, f64)>,
    /// Target.
    pub target: Option<String>,
    /// Known azimuth of the target, degrees.
    pub known_azimuth_deg: Option<f64>,
    /// Instrument constant: known − measured mean, degrees, and its standard error.
    pub instrument_constant_deg: Option<f64>,
    /// The lines read at the station, with their azimuths.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub lines: Vec<LineStats>,
    /// Where the station is (its first measurement's position), WGS-84.
    pub position: Option<Position>,
    /// The declination at the station (its first measurement's), the mean
    /// magnetic azimuth and the grid–magnetic angle, where the longitude is known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnetic: Option<StationMagnetic>,
}

/// The station's magnetic figures.
#[derive(Debug, Clone, Serialize)]
pub struct StationMagnetic {
    /// The model and date, e.g. `WMM2025 2026-12-22`.
    pub model: String,
    /// Declination, east positive, °, and its 1σ (the model's).
    pub declination_deg: f64,
    /// Its 1σ, °.
    pub declination_sigma_deg: f64,
    /// Mean magnetic azimuth of the reference axis (mean true − declination), °.
    pub mean_magnetic_azimuth_deg: f64,
    /// Grid–magnetic angle (declination − convergence), °, where a grid is known.
    pub grid_magnetic_angle_deg: Option<f64>,
}

/// A line's azimuths: the station's mean azimuth of the reference axis plus the
/// angle read to the point.
#[derive(Debug, Clone, Serialize)]
pub struct LineStats {
    /// The point the line goes to.
    pub to: String,
    /// True azimuth, degrees in [0, 360).
    pub azimuth_deg: f64,
    /// Grid azimuth (true − convergence), degrees, where the station has a grid point.
    pub grid_azimuth_deg: Option<f64>,
    /// 1σ, degrees: the station mean's s.e. and the angle's σ combined.
    pub sigma_deg: f64,
    /// The line's distance and its 1σ, m, where the plan gives it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<(f64, f64)>,
    /// The point's grid coordinates by the polar method (station + distance at the
    /// grid azimuth): northing and easting, m, where the station has a grid point
    /// and the line a distance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polar: Option<Polar>,
}

/// A point's grid coordinates from a station, an azimuth and a distance, with
/// their 1σ along the line (the distance's) and across it (the azimuth's × d).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Polar {
    /// Northing, m.
    pub northing_m: f64,
    /// Easting, m.
    pub easting_m: f64,
    /// 1σ along the line, m.
    pub sigma_along_m: f64,
    /// 1σ across the line, m.
    pub sigma_across_m: f64,
}

impl Polar {
    /// From a station's grid point, a grid azimuth (degrees, 1σ degrees) and a
    /// distance (m, 1σ m).
    pub fn of(g: &GridPoint, az_deg: f64, az_sigma_deg: f64, d_m: f64, d_sigma_m: f64) -> Polar {
        let a = az_deg.to_radians();
        Polar {
            northing_m: g.northing_m + d_m * a.cos(),
            easting_m: g.easting_m + d_m * a.sin(),
            sigma_along_m: d_sigma_m,
            sigma_across_m: d_m * az_sigma_deg.to_radians(),
        }
    }

    /// The σ of its northing and easting, m.
    pub fn sigma_ne_m(&self, az_deg: f64) -> (f64, f64) {
        let (s, c) = az_deg.to_radians().sin_cos();
        let (l, t) = (self.sigma_along_m, self.sigma_across_m);
        ((c * c * l * l + s * s * t * t).sqrt(), (s * s * l * l + c * c * t * t).sqrt())
    }
}

/// The WGS-84 geodetic azimuth of an astronomic (gyro) one, degrees: Laplace's
/// equation for a horizontal line, A_geodetic = A_astronomic − η·tan φ (ξ does not
/// enter). Without a deflection it is taken as zero, and the report says so.
pub fn geodetic(astronomic_deg: f64, lat_deg: f64, deflection_arcsec: Option<(f64, f64)>) -> f64 {
    let eta = deflection_arcsec.map_or(0.0, |d| d.1);
    astronomic_deg - eta / 3600.0 * lat_deg.to_radians().tan()
}

/// Outlier rule: a repeat is flagged if it differs from the circular median of the
/// station's other repeats by more than 3 times its own reported 1σ combined with
/// their scatter (only with 3 or more repeats).
pub const OUTLIER_SIGMAS: f64 = 3.0;

fn circ_mean(a: &[f64]) -> f64 {
    let (s, c) =
        a.iter().fold((0.0, 0.0), |(s, c), x| (s + x.to_radians().sin(), c + x.to_radians().cos()));
    wrap_deg_360(s.atan2(c).to_degrees())
}

fn d(a: f64, b: f64) -> f64 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}

/// The repeats (indices into `az`) that differ from the circular median of the
/// others by more than [`OUTLIER_SIGMAS`] × their combined σ; none below 3 repeats.
/// Mirror-symmetric: negating every azimuth flags the same repeats.
pub fn outlier_indices(az: &[f64], sig: &[f64]) -> Vec<usize> {
    let mut out = vec![];
    if az.len() < 3 {
        return out;
    }
    for i in 0..az.len() {
        let others: Vec<f64> =
            az.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, a)| *a).collect();
        let m = circ_mean(&others);
        let mut dev: Vec<f64> = others.iter().map(|a| d(*a, m)).collect();
        dev.sort_by(f64::total_cmp);
        // The median of an even count is the midpoint of the middle two: taking
        // either one would make the verdict depend on which way the repeats deviate.
        let k = dev.len();
        let mid = if k % 2 == 1 { dev[k / 2] } else { 0.5 * (dev[k / 2 - 1] + dev[k / 2]) };
        let med = wrap_deg_360(m + mid);
        let spread =
            (dev.iter().map(|x| x * x).sum::<f64>() / (dev.len() as f64 - 1.0).max(1.0)).sqrt();
        if d(az[i], med).abs() > OUTLIER_SIGMAS * (sig[i].powi(2) + spread.powi(2)).sqrt() {
            out.push(i);
        }
    }
    out
}

/// Statistics of every station in the journal, in journal order.
pub fn stats(entries: &[Entry]) -> Vec<StationStats> {
    let mut order: Vec<String> = vec![];
    for e in entries {
        if !order.contains(&e.station) {
            order.push(e.station.clone());
        }
    }
    order
        .iter()
        .map(|id| {
            let es: Vec<&Entry> = entries.iter().filter(|e| &e.station == id).collect();
            let az: Vec<f64> = es.iter().map(|e| e.measurement.azimuth.deg).collect();
            let sig: Vec<f64> = es.iter().map(|e| e.measurement.azimuth.sigma_deg).collect();
            let outliers: Vec<u32> =
                outlier_indices(&az, &sig).into_iter().map(|i| es[i].repeat).collect();
            let kept: Vec<usize> =
                (0..es.len()).filter(|i| !outliers.contains(&es[*i].repeat)).collect();
            let ka: Vec<f64> = kept.iter().map(|&i| az[i]).collect();
            let mean = circ_mean(&ka);
            let n = ka.len();
            let sd = (n >= 2).then(|| {
                (ka.iter().map(|a| d(*a, mean).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt()
            });
            let mean_sig = kept.iter().map(|&i| sig[i]).sum::<f64>() / n.max(1) as f64;
            let se = sd.unwrap_or(mean_sig) / (n.max(1) as f64).sqrt();
            let first = es[0];
            let grid = first.grid.clone();
            let known = first.known_azimuth_deg;
            StationStats {
                station: id.clone(),
                n: es.len(),
                outliers,
                mean_azimuth_deg: mean,
                sd_deg: sd,
                se_deg: se,
                mean_reported_sigma_deg: mean_sig,
                mean_grid_azimuth_deg: grid.as_ref().map(|g| {
                    g.grid_azimuth(geodetic(
                        mean,
                        first.position.lat.deg(),
                        first.deflection_arcsec,
                    ))
                }),
                deflection_arcsec: first.deflection_arcsec,
                grid,
                target: first.target.clone(),
                known_azimuth_deg: known,
                instrument_constant_deg: known.map(|k| d(k, mean)),
                position: Some(first.position.clone()),
                magnetic: first.measurement.magnetic.as_ref().map(|g| StationMagnetic {
                    model: format!("{} {}", g.model, g.date),
                    declination_deg: g.declination_deg,
                    declination_sigma_deg: g.declination_sigma_deg,
                    mean_magnetic_azimuth_deg: wrap_deg_360(mean - g.declination_deg),
                    grid_magnetic_angle_deg: first
                        .grid
                        .as_ref()
                        .map(|gp| g.declination_deg - gp.convergence_deg),
                }),
                lines: first
                    .lines
                    .iter()
                    .map(|l| {
                        let az = wrap_deg_360(mean + l.angle);
                        let sigma_deg = (se * se + (l.sigma_arcsec / 3600.0).powi(2)).sqrt();
                        let distance = l.distance_m.map(|d| {
                            (d, l.distance_sigma_m.unwrap_or(super::DEFAULT_DISTANCE_SIGMA_M))
                        });
                        let grid_az = first.grid.as_ref().map(|g| {
                            g.grid_azimuth(geodetic(
                                az,
                                first.position.lat.deg(),
                                first.deflection_arcsec,
                            ))
                        });
                        let polar = match (&first.grid, grid_az, distance) {
                            (Some(g), Some(ga), Some((d, ds))) => {
                                Some(Polar::of(g, ga, sigma_deg, d, ds))
                            }
                            _ => None,
                        };
                        LineStats {
                            distance_m: distance,
                            polar,
                            to: l.to.clone(),
                            azimuth_deg: az,
                            grid_azimuth_deg: grid_az,
                            sigma_deg,
                        }
                    })
                    .collect(),
            }
        })
        .collect()
}

/// The statistics as a table for people.
pub fn report_text(st: &[StationStats], units: &[AngleUnit]) -> String {
    let mut s = String::new();
    for x in st {
        let f =
            |deg: f64| units.iter().map(|u| u.format_azimuth(deg)).collect::<Vec<_>>().join("  ");
        // An error bar in every unit asked for (arcmin once for deg and dms).
        let e = |deg: f64| {
            let mut v: Vec<String> = units.iter().map(|u| u.format_error(deg)).collect();
            v.dedup();
            v.join(" ")
        };
        s.push_str(&format!(
            "station {}  n = {}{}\n  true azimuth  {}\n  σ (scatter) {}  s.e. {}  mean reported σ {}\n",
            x.station,
            x.n,
            if x.outliers.is_empty() { String::new() } else { format!("  outliers: repeats {:?}", x.outliers) },
            f(x.mean_azimuth_deg),
            x.sd_deg.map(e).unwrap_or_else(|| "–".into()),
            e(x.se_deg),
            e(x.mean_reported_sigma_deg),
        ));
        if let (Some(g), Some(ga)) = (&x.grid, x.mean_grid_azimuth_deg) {
            s.push_str(&format!(
                "  grid azimuth  {}  ({} zone {} on {}, convergence {:+.6}°, E {:.3} m, N {:.3} m)\n",
                f(ga),
                g.grid.name(),
                g.zone,
                g.datum.map(|d| d.name()).unwrap_or("WGS-84 coordinates as they are"),
                g.convergence_deg,
                g.easting_m,
                g.northing_m
            ));
            // Each step from the gyro's azimuth to the grid's (docs/survey.md).
            let lat = x.position.as_ref().map_or(0.0, |p| p.lat.deg());
            let vertical = (x.mean_azimuth_deg
                - geodetic(x.mean_azimuth_deg, lat, x.deflection_arcsec))
                * 3600.0;
            s.push_str(&format!(
                "  steps         astronomic (the gyro's) {:+.2}″ ({}) = WGS-84 geodetic;\n                {:+.2}″ = geodetic on {}; − convergence = grid\n",
                0.0 - vertical + 0.0,
                match x.deflection_arcsec {
                    Some((xi, eta)) => format!("ξ {xi:+.1}″, η {eta:+.1}″"),
                    None => "no deflection given: taken as 0".into(),
                },
                g.datum_azimuth_deg * 3600.0,
                g.datum.map(|d| d.name()).unwrap_or("WGS-84"),
            ));
        }
        if let Some(g) = &x.magnetic {
            s.push_str(&format!(
                "  magnetic      {}\n  declination   {:+.2}° ± {:.2}° ({}){}\n",
                f(g.mean_magnetic_azimuth_deg),
                g.declination_deg,
                g.declination_sigma_deg,
                g.model,
                g.grid_magnetic_angle_deg
                    .map(|a| format!("\n  grid–magnetic angle {a:+.2}°"))
                    .unwrap_or_default()
            ));
        }
        for l in &x.lines {
            s.push_str(&format!(
                "  line to {}  true {}{}  ± {} (1σ)\n",
                l.to,
                f(l.azimuth_deg),
                l.grid_azimuth_deg.map(|g| format!("  grid {}", f(g))).unwrap_or_default(),
                e(l.sigma_deg)
            ));
            if let Some(p) = &l.polar {
                s.push_str(&format!(
                    "    at {:.3} m: N {:.4} m, E {:.4} m (1σ {:.4} m along, {:.4} m across)\n",
                    l.distance_m.map_or(f64::NAN, |d| d.0),
                    p.northing_m,
                    p.easting_m,
                    p.sigma_along_m,
                    p.sigma_across_m
                ));
            }
        }
        if let (Some(k), Some(c)) = (x.known_azimuth_deg, x.instrument_constant_deg) {
            s.push_str(&format!(
                "  baseline {} known {:.4}°: instrument constant {:+.2}′ ± {} (s.e.)\n",
                x.target.clone().unwrap_or_default(),
                k,
                c * 60.0,
                e(x.se_deg)
            ));
        }
    }
    s.trim_end().to_string()
}

/// Every line's azimuths as CSV (RFC 4180, the `csv` crate): station, target, true
/// and grid azimuth (degrees), grid and zone, 1σ (degrees).
pub fn report_lines_csv(st: &[StationStats]) -> String {
    let mut w = csv::Writer::from_writer(vec![]);
    w.write_record([
        "station",
        "to",
        "azimuth_deg",
        "grid_azimuth_deg",
        "grid",
        "zone",
        "sigma_deg",
        "distance_m",
        "northing_m",
        "easting_m",
    ])
    .expect("in memory");
    for x in st {
        for l in &x.lines {
            let g = x.grid.as_ref();
            w.write_record([
                x.station.clone(),
                l.to.clone(),
                format!("{:.9}", l.azimuth_deg),
                l.grid_azimuth_deg.map(|v| format!("{v:.9}")).unwrap_or_default(),
                g.map(|g| g.grid.name().to_string()).unwrap_or_default(),
                g.map(|g| g.zone.to_string()).unwrap_or_default(),
                format!("{:.9}", l.sigma_deg),
                l.distance_m.map(|d| format!("{:.4}", d.0)).unwrap_or_default(),
                l.polar.map(|p| format!("{:.4}", p.northing_m)).unwrap_or_default(),
                l.polar.map(|p| format!("{:.4}", p.easting_m)).unwrap_or_default(),
            ])
            .expect("in memory");
        }
    }
    String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8 in, UTF-8 out")
}

/// The statistics as CSV (RFC 4180, through the `csv` crate: a station id with a
/// comma or a quote is quoted, never splits a row).
pub fn report_csv(st: &[StationStats]) -> String {
    let mut w = csv::Writer::from_writer(vec![]);
    let header = [
        "station",
        "n",
        "outliers",
        "mean_azimuth_deg",
        "sd_deg",
        "se_deg",
        "mean_reported_sigma_deg",
        "grid",
        "zone",
        "convergence_deg",
        "easting_m",
        "northing_m",
        "mean_grid_azimuth_deg",
        "known_azimuth_deg",
        "instrument_constant_deg",
        "datum_azimuth_arcsec",
        "declination_deg",
        "mean_magnetic_azimuth_deg",
        "grid_magnetic_angle_deg",
    ];
    let o = |v: Option<f64>| v.map(|x| format!("{x:.9}")).unwrap_or_default();
    // Writing to a Vec cannot fail.
    w.write_record(header).expect("in memory");
    for x in st {
        let g = x.grid.as_ref();
        w.write_record([
            x.station.clone(),
            x.n.to_string(),
            x.outliers.iter().map(|r| r.to_string()).collect::<Vec<_>>().join(" "),
            format!("{:.9}", x.mean_azimuth_deg),
            o(x.sd_deg),
            format!("{:.9}", x.se_deg),
            format!("{:.9}", x.mean_reported_sigma_deg),
            g.map(|g| g.grid.name().to_string()).unwrap_or_default(),
            g.map(|g| g.zone.to_string()).unwrap_or_default(),
            o(g.map(|g| g.convergence_deg)),
            o(g.map(|g| g.easting_m)),
            o(g.map(|g| g.northing_m)),
            o(x.mean_grid_azimuth_deg),
            o(x.known_azimuth_deg),
            o(x.instrument_constant_deg),
            o(g.map(|g| g.datum_azimuth_deg * 3600.0)),
            o(x.magnetic.as_ref().map(|m| m.declination_deg)),
            o(x.magnetic.as_ref().map(|m| m.mean_magnetic_azimuth_deg)),
            o(x.magnetic.as_ref().and_then(|m| m.grid_magnetic_angle_deg)),
        ])
        .expect("in memory");
    }
    String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8 in, UTF-8 out")
}

/// Build an entry from a measurement made at a station.
pub fn entry(
    station: &Station,
    repeat: u32,
    position: Position,
    grid: GridSpec,
    mut m: Measurement,
) -> Entry {
    let h = position.height_m.unwrap_or(0.0);
    let gp = position.lon_deg.and_then(|lon| to_grid_spec(&grid, position.lat.deg(), lon, h).ok());
    // The grid–magnetic angle, which crews set a compass or an aiming circle by.
    let deflection = match (station.xi_arcsec, station.eta_arcsec) {
        (None, None) => None,
        (xi, eta) => Some((xi.unwrap_or(0.0), eta.unwrap_or(0.0))),
    };
    let lat = position.lat.deg();
    if let (Some(g), Some(mag)) = (&gp, m.magnetic.as_mut()) {
        mag.grid_magnetic_angle_deg = Some(mag.declination_deg - g.convergence_deg);
    }
    Entry {
        schema: ENTRY_SCHEMA.into(),
        id: format!("{}#{repeat}@{}", station.id, m.started_utc),
        station: station.id.clone(),
        repeat,
        grid_azimuth_deg: gp
            .as_ref()
            .map(|g| g.grid_azimuth(geodetic(m.azimuth.deg, lat, deflection))),
        deflection_arcsec: deflection,
        grid: gp,
        position,
        target: station.target.clone(),
        known_azimuth_deg: station.known_azimuth,
        lines: station.lines.clone(),
        units: None,
        measurement: m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_station_id_with_a_comma_and_quotes_stays_one_csv_field() {
        let st = StationStats {
            station: "A,1 \"north\"".into(),
            n: 2,
            outliers: vec![],
            mean_azimuth_deg: 12.5,
            sd_deg: Some(0.01),
            se_deg: 0.007,
            mean_reported_sigma_deg: 0.02,
            grid: None,
            mean_grid_azimuth_deg: None,
            deflection_arcsec: None,
            target: None,
            known_azimuth_deg: None,
            instrument_constant_deg: None,
            lines: vec![],
            position: None,
            magnetic: None,
        };
        let text = report_csv(&[st]);
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let header = r.headers().unwrap().len();
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        assert_eq!((header, rows[0].len()), (19, 19), "{text}");
        assert_eq!(&rows[0][0], "A,1 \"north\"");
    }

    #[test]
    fn an_outlier_verdict_does_not_depend_on_which_way_the_repeats_deviate() {
        // The case: 0, 0.2, 0.55 (σ 0.01) and its mirror image.
        let sig = [0.01; 3];
        assert_eq!(
            outlier_indices(&[0.0, 0.2, 0.55], &sig),
            outlier_indices(&[0.0, -0.2, -0.55], &sig)
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..300 {
            let n = rng.gen_range(3..8);
            let base = rng.gen_range(0.0..360.0);
            let az: Vec<f64> = (0..n)
                .map(|_| {
                    base + rng.gen_range(-0.3..0.3) * if rng.gen_bool(0.2) { 5.0 } else { 1.0 }
                })
                .collect();
            let sig: Vec<f64> = (0..n).map(|_| rng.gen_range(0.005..0.05)).collect();
            let mirrored: Vec<f64> = az.iter().map(|a| -a).collect();
            assert_eq!(outlier_indices(&az, &sig), outlier_indices(&mirrored, &sig), "{az:?}");
        }
    }
}
