//! A survey's results for other programs: GNU Gama's gama-local XML (the line
//! azimuths as observations for a network adjustment) and GeoJSON (the stations).

use super::StationStats;
use crate::report::xml_escape as esc;
use crate::units::wrap_deg_360;

/// Degrees as gama-local's sexagesimal string `d-m-s.sss` (non-negative, < 360).
pub fn gama_dms(deg: f64) -> String {
    let mut x = wrap_deg_360(deg);
    // Rounding at 0.0001″ may carry into 360.
    let total = (x * 3600.0 * 1e4).round() / 1e4;
    x = if total >= 360.0 * 3600.0 { 0.0 } else { total };
    let d = (x / 3600.0).floor();
    let m = ((x - d * 3600.0) / 60.0).floor();
    let s = x - d * 3600.0 - m * 60.0;
    format!("{}-{:02}-{:07.4}", d as u32, m as u32, s)
}

/// gama-local XML: every station with grid coordinates as a point (x north,
/// y east, metres: `axes-xy="ne"`), and every line as an azimuth observation from
/// its station, its **grid** azimuth (the network's axes are the grid's) in degrees
/// `d-m-s` with its 1σ in arcseconds. Lines of a station without grid coordinates
/// are left out (a true azimuth is not an azimuth in the network's axes), with a
/// comment naming them. Returns the XML, the number of azimuths written and the
/// stations whose lines were left out.
pub fn gama_local(st: &[StationStats], program: &str) -> (String, usize, Vec<String>) {
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str("<gama-local xmlns=\"http://www.gnu.org/software/gama/gama-local\">\n");
    x.push_str("<network axes-xy=\"ne\">\n");
    x.push_str(&format!(
        "<description>Gyro azimuths of lines from {}: grid azimuths (true azimuth − grid convergence) in degrees (d-m-s), standard deviations in arcseconds (1σ: the station mean's standard error and the angle read to the target, combined)</description>\n",
        esc(program)
    ));
    x.push_str("<parameters sigma-act=\"apriori\" />\n");
    x.push_str("<points-observations>\n");
    let mut targets: Vec<&str> = vec![];
    for s in st {
        match &s.grid {
            Some(g) => x.push_str(&format!(
                "<point id=\"{}\" x=\"{:.4}\" y=\"{:.4}\" adj=\"xy\" />\n",
                esc(&s.station),
                g.northing_m,
                g.easting_m
            )),
            None => x.push_str(&format!("<point id=\"{}\" adj=\"xy\" />\n", esc(&s.station))),
        }
    }
    for s in st {
        for l in &s.lines {
            if !targets.contains(&l.to.as_str()) && !st.iter().any(|o| o.station == l.to) {
                targets.push(&l.to);
            }
        }
    }
    for t in &targets {
        x.push_str(&format!("<point id=\"{}\" adj=\"xy\" />\n", esc(t)));
    }
    let mut n = 0;
    let mut left_out = vec![];
    for s in st.iter().filter(|s| !s.lines.is_empty()) {
        if s.grid.is_none() {
            x.push_str(&format!(
                "<!-- station {}: {} line(s) left out: no grid coordinates (no longitude), so no grid azimuth -->\n",
                esc(&s.station).replace("--", "- -"),
                s.lines.len()
            ));
            left_out.push(s.station.clone());
            continue;
        }
        x.push_str(&format!("<obs from=\"{}\">\n", esc(&s.station)));
        for l in &s.lines {
            let Some(az) = l.grid_azimuth_deg else { continue };
            x.push_str(&format!(
                "<azimuth to=\"{}\" val=\"{}\" stdev=\"{:.2}\" />\n",
                esc(&l.to),
                gama_dms(az),
                l.sigma_deg * 3600.0
            ));
            n += 1;
        }
        x.push_str("</obs>\n");
    }
    x.push_str("</points-observations>\n</network>\n</gama-local>\n");
    (x, n, left_out)
}

/// GeoJSON (RFC 7946): one Point feature per station with a longitude, WGS-84
/// [lon, lat] (as the positions were given or received), the azimuths as
/// properties (degrees; σ 1σ, degrees).
pub fn geojson(st: &[StationStats]) -> serde_json::Value {
    let features: Vec<serde_json::Value> = st
        .iter()
        .filter_map(|s| {
            let p = s.position.as_ref()?;
            let lon = p.lon_deg?;
            let mut coords = vec![serde_json::json!(lon), serde_json::json!(p.lat.deg())];
            if let Some(h) = p.height_m {
                coords.push(serde_json::json!(h));
            }
            Some(serde_json::json!({
                "type": "Feature",
                "id": s.station,
                "geometry": {"type": "Point", "coordinates": coords},
                "properties": {
                    "station": s.station,
                    "n": s.n,
                    "outliers": s.outliers,
                    "mean_azimuth_deg": s.mean_azimuth_deg,
                    "se_deg": s.se_deg,
                    "mean_grid_azimuth_deg": s.mean_grid_azimuth_deg,
                    "grid": s.grid.as_ref().map(|g| format!("{} zone {}", g.grid.name(), g.zone)),
                    "convergence_deg": s.grid.as_ref().map(|g| g.convergence_deg),
                    "position_source": p.source,
                    "lines": s.lines,
                    "confidence": "se_deg and lines[].sigma_deg are 1σ",
                }
            }))
        })
        .collect();
    serde_json::json!({"type": "FeatureCollection", "features": features})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sexagesimal_strings_round_and_never_reach_360() {
        assert_eq!(gama_dms(57.5412300), "57-32-28.4280");
        assert_eq!(gama_dms(0.0), "0-00-00.0000");
        assert_eq!(gama_dms(359.999_999_99), "0-00-00.0000");
        assert_eq!(gama_dms(-0.5), "359-30-00.0000");
    }
}
