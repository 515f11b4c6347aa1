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

/// gama-local XML (`docs/survey.md`, "Exports"): a network in the grid's axes
/// (x north, y east, metres: `axes-xy="ne"`), angles in degrees (`angular="360"`:
/// values `d-m-s`, σ in arcseconds; distances' σ in millimetres).
///
/// - Every station with grid coordinates is a point, fixed there (`fix="xy"`);
///   one without is left free, and its lines are left out with a comment.
/// - Every line is an azimuth observation from its station: its **grid** azimuth.
/// - A line with a distance (a polar survey) adds a `<distance>`, and its target
///   gets the polar coordinates as its approximate ones (`adj="xy"`), so
///   gama-local adjusts it. A target without one has no coordinates.
///
/// Returns the XML, the number of azimuths written and the stations whose lines
/// were left out.
pub fn gama_local(st: &[StationStats], program: &str) -> (String, usize, Vec<String>) {
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str("<gama-local xmlns=\"http://www.gnu.org/software/gama/gama-local\">\n");
    x.push_str("<network axes-xy=\"ne\">\n");
    x.push_str(&format!(
        "<description>Gyro azimuths of lines from {}: grid azimuths (the gyro's astronomic azimuth, less η·tan φ where the deflection is given, plus the datum's Laplace term, less the grid convergence) in degrees (d-m-s), standard deviations in arcseconds (1σ: the station mean's standard error and the angle read to the target, combined); distances in metres on the grid's plane, their standard deviations in millimetres</description>\n",
        esc(program)
    ));
    x.push_str("<parameters sigma-act=\"apriori\" angular=\"360\" />\n");
    x.push_str("<points-observations>\n");
    for s in st {
        match &s.grid {
            Some(g) => x.push_str(&format!(
                "<point id=\"{}\" x=\"{:.4}\" y=\"{:.4}\" fix=\"xy\" />\n",
                esc(&s.station),
                g.northing_m,
                g.easting_m
            )),
            None => x.push_str(&format!("<point id=\"{}\" adj=\"xy\" />\n", esc(&s.station))),
        }
    }
    let mut targets: Vec<&str> = vec![];
    for s in st {
        for l in &s.lines {
            if targets.contains(&l.to.as_str()) || st.iter().any(|o| o.station == l.to) {
                continue;
            }
            targets.push(&l.to);
            // The first polar line to it gives its approximate coordinates.
            let polar =
                st.iter().flat_map(|s| &s.lines).filter(|m| m.to == l.to).find_map(|m| m.polar);
            match polar {
                Some(p) => x.push_str(&format!(
                    "<point id=\"{}\" x=\"{:.4}\" y=\"{:.4}\" adj=\"xy\" />\n",
                    esc(&l.to),
                    p.northing_m,
                    p.easting_m
                )),
                None => x.push_str(&format!("<point id=\"{}\" adj=\"xy\" />\n", esc(&l.to))),
            }
        }
    }
    let (obs, n, left_out) = observations(st, Angular::Degrees);
    x.push_str(&obs);
    x.push_str("</points-observations>\n</network>\n</gama-local>\n");
    (x, n, left_out)
}

/// The `<obs>` blocks of every station's lines: an azimuth each, and a distance
/// where the line has one. Returns them, the number of azimuths and the stations
/// whose lines were left out (no grid coordinates, so no grid azimuth).
pub fn observations(st: &[StationStats], unit: Angular) -> (String, usize, Vec<String>) {
    let mut x = String::new();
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
            let (val, stdev) = match unit {
                Angular::Degrees => (gama_dms(az), l.sigma_deg * 3600.0),
                // Gon and centesimal seconds (cc), as a network in gon reads them.
                Angular::Gon => (format!("{:.6}", az / 0.9), l.sigma_deg / 0.9 * 10_000.0),
            };
            x.push_str(&format!(
                "<azimuth to=\"{}\" val=\"{val}\" stdev=\"{stdev:.2}\" />\n",
                esc(&l.to)
            ));
            if let Some((d, ds)) = l.distance_m {
                x.push_str(&format!(
                    "<distance to=\"{}\" val=\"{:.4}\" stdev=\"{:.2}\" />\n",
                    esc(&l.to),
                    d,
                    ds * 1000.0
                ));
            }
            n += 1;
        }
        x.push_str("</obs>\n");
    }
    (x, n, left_out)
}

/// The angular unit of a gama-local document's values and σ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Angular {
    /// `angular="360"`: degrees (`d-m-s`), σ in arcseconds.
    Degrees,
    /// `angular="400"`, gama-local's default: gon, σ in cc.
    Gon,
}

/// Why a gama-local network cannot take a survey's observations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntoError {
    /// Not a gama-local document (the parser's message).
    #[error("{0}")]
    NotGama(String),
    /// Points the observations need that the network does not have.
    #[error("the network has no point {}: add them, or leave their lines out of the plan", .0.join(", "))]
    Missing(Vec<String>),
}

/// The user's gama-local network with the survey's observations added: every
/// `<obs>` block inserted before its `</points-observations>`, the rest of the
/// document byte for byte as it was. Every station and target id must be a
/// `<point>` of the network already (matched by id). Returns the new document and
/// the number of azimuths added.
pub fn gama_into(network: &str, st: &[StationStats]) -> Result<(String, usize), IntoError> {
    use quick_xml::events::Event;
    let mut r = quick_xml::Reader::from_str(network);
    let mut ids = std::collections::BTreeSet::new();
    let (mut root, mut po_end, mut unit) = (false, None, Angular::Gon);
    loop {
        let at = r.buffer_position() as usize;
        match r.read_event() {
            Ok(Event::Start(e)) | Ok(Event::Empty(e)) => {
                if e.local_name().as_ref() == b"gama-local" {
                    root = true;
                }
                if e.local_name().as_ref() == b"parameters" {
                    // `angular` supersedes the deprecated `angles`; 400 by default.
                    for key in ["angles", "angular"] {
                        if let Ok(Some(a)) = e.try_get_attribute(key) {
                            unit = if a.value.as_ref() == b"360" {
                                Angular::Degrees
                            } else {
                                Angular::Gon
                            };
                        }
                    }
                }
                if e.local_name().as_ref() == b"point" {
                    let id = e
                        .try_get_attribute("id")
                        .map_err(|e| IntoError::NotGama(e.to_string()))?
                        .ok_or_else(|| IntoError::NotGama("a <point> without an id".into()))?;
                    let v = id.unescape_value().map_err(|e| IntoError::NotGama(e.to_string()))?;
                    ids.insert(v.to_string());
                }
            }
            Ok(Event::End(e)) if e.local_name().as_ref() == b"points-observations" => {
                po_end = Some(at);
            }
            Ok(Event::Eof) => break,
            Ok(_) => {}
            Err(e) => {
                return Err(IntoError::NotGama(format!(
                    "not well-formed XML at byte {}: {e}",
                    r.error_position()
                )))
            }
        }
    }
    if !root {
        return Err(IntoError::NotGama(
            "not a gama-local document (no <gama-local> element)".into(),
        ));
    }
    let Some(at) = po_end else {
        return Err(IntoError::NotGama(
            "the network has no <points-observations> to add to".into(),
        ));
    };
    let mut missing = vec![];
    for s in st.iter().filter(|s| s.grid.is_some() && !s.lines.is_empty()) {
        for id in std::iter::once(&s.station).chain(s.lines.iter().map(|l| &l.to)) {
            if !ids.contains(id.as_str()) && !missing.contains(id) {
                missing.push(id.clone());
            }
        }
    }
    if !missing.is_empty() {
        return Err(IntoError::Missing(missing));
    }
    let (obs, n, _) = observations(st, unit);
    let mut out = String::with_capacity(network.len() + obs.len() + 64);
    out.push_str(&network[..at]);
    out.push_str("<!-- added by gyrocompass: gyro azimuths as grid azimuths -->\n");
    out.push_str(&obs);
    out.push_str(&network[at..]);
    Ok((out, n))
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
