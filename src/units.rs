//! Angle and rate units, and the formats surveyors read them in. Every conversion of
//! the program lives here.

use std::f64::consts::PI;

/// Arcseconds per radian.
pub const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / PI;

/// Degrees per hour → radians per second.
pub fn deg_h_to_rad_s(x: f64) -> f64 {
    x.to_radians() / 3600.0
}
/// Radians per second → degrees per hour.
pub fn rad_s_to_deg_h(x: f64) -> f64 {
    x.to_degrees() * 3600.0
}
/// Arcseconds → radians.
pub fn arcsec_to_rad(x: f64) -> f64 {
    x / ARCSEC_PER_RAD
}
/// Radians → arcseconds.
pub fn rad_to_arcsec(x: f64) -> f64 {
    x * ARCSEC_PER_RAD
}
/// Radians → arcminutes.
pub fn rad_to_arcmin(x: f64) -> f64 {
    x * ARCSEC_PER_RAD / 60.0
}

/// An angle in degrees wrapped to [0, 360).
pub fn wrap_deg_360(x: f64) -> f64 {
    let r = x.rem_euclid(360.0);
    // rem_euclid can return 360.0 for tiny negative inputs.
    if r >= 360.0 {
        0.0
    } else {
        r
    }
}

/// An angle in radians wrapped to (−π, π].
pub fn wrap_rad_pi(x: f64) -> f64 {
    let r = (x + PI).rem_euclid(2.0 * PI) - PI;
    if r <= -PI {
        r + 2.0 * PI
    } else {
        r
    }
}

/// The units an azimuth can be shown in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AngleUnit {
    /// Decimal degrees.
    Deg,
    /// Degrees, minutes, seconds.
    Dms,
    /// NATO mils, 6400 to the circle.
    Mil6400,
    /// Warsaw-pact mils, 6000 to the circle.
    Mil6000,
    /// Gon (grad), 400 to the circle.
    Gon,
}

impl AngleUnit {
    /// The names `parse` takes.
    pub const NAMES: [&'static str; 5] = ["deg", "dms", "mil6400", "mil6000", "gon"];

    /// Parse a unit's name.
    pub fn parse(s: &str) -> Result<AngleUnit, crate::error::InputError> {
        Ok(match s.trim() {
            "deg" => AngleUnit::Deg,
            "dms" => AngleUnit::Dms,
            "mil6400" => AngleUnit::Mil6400,
            "mil6000" => AngleUnit::Mil6000,
            "gon" => AngleUnit::Gon,
            _ => {
                return Err(format!(
                    "unknown angle unit `{s}`; known: {}",
                    AngleUnit::NAMES.join(", ")
                )
                .into())
            }
        })
    }

    /// Format an azimuth given in degrees: wrapped into [0, 360) **after** rounding
    /// to the unit's shown resolution, so 359.99999° prints as 0.0000°, never
    /// 360.0000° (nor 360° 00′ 00.0″, 6400.0 mil or 400.0000 gon).
    pub fn format_azimuth(self, deg: f64) -> String {
        // Shown steps per full circle.
        let steps = match self {
            AngleUnit::Deg => 360.0e4,
            AngleUnit::Dms => 360.0 * 36_000.0,
            AngleUnit::Mil6400 => 64_000.0,
            AngleUnit::Mil6000 => 60_000.0,
            AngleUnit::Gon => 400.0e4,
        };
        let q = (wrap_deg_360(deg) / 360.0 * steps).round().rem_euclid(steps);
        self.format(q / steps * 360.0)
    }

    /// Format an error bar given in degrees, in the unit's own small measure: arcmin
    /// for degrees and d° m′ s″, mils for mils, milligon for gon.
    pub fn format_error(self, deg: f64) -> String {
        match self {
            AngleUnit::Deg | AngleUnit::Dms => format!("{:.2}′", deg * 60.0),
            AngleUnit::Mil6400 => format!("{:.2} mil", deg / 360.0 * 6400.0),
            AngleUnit::Mil6000 => format!("{:.2} mil (6000)", deg / 360.0 * 6000.0),
            AngleUnit::Gon => format!("{:.1} mgon", deg / 360.0 * 400.0 * 1000.0),
        }
    }

    /// Format an angle given in degrees.
    pub fn format(self, deg: f64) -> String {
        match self {
            AngleUnit::Deg => format!("{deg:.4}°"),
            AngleUnit::Dms => format_dms(deg),
            AngleUnit::Mil6400 => format!("{:.1} mil (6400)", deg / 360.0 * 6400.0),
            AngleUnit::Mil6000 => format!("{:.1} mil (6000)", deg / 360.0 * 6000.0),
            AngleUnit::Gon => format!("{:.4} gon", deg / 360.0 * 400.0),
        }
    }
}

/// Parse an angle with its unit, as a user writes it: `10′`, `10'`, `10arcmin`,
/// `30″`, `30"`, `30arcsec`, `2mil` (6400 to the turn), `0.1deg`, `0.1°`. A bare
/// number is refused: the unit is the point.
pub fn parse_angle_deg(s: &str) -> Result<f64, crate::error::InputError> {
    let t = s.trim();
    let units: [(&str, f64); 9] = [
        ("arcmin", 1.0 / 60.0),
        ("arcsec", 1.0 / 3600.0),
        ("mil", 360.0 / 6400.0),
        ("deg", 1.0),
        ("′", 1.0 / 60.0),
        ("'", 1.0 / 60.0),
        ("″", 1.0 / 3600.0),
        ("\"", 1.0 / 3600.0),
        ("°", 1.0),
    ];
    let Some((num, mul)) = units.iter().find_map(|(u, m)| t.strip_suffix(u).map(|n| (n, *m)))
    else {
        return Err(format!(
            "`{s}`: give the angle with its unit, e.g. 10′ (or 10arcmin), 30″ (30arcsec), 2mil, 0.1deg; a bare number is refused for every duration and angle"
        )
        .into());
    };
    let x: f64 = num.trim().parse().map_err(|_| format!("`{s}` is not an angle"))?;
    let v = x * mul;
    if !(v.is_finite() && v > 0.0 && v <= 90.0) {
        return Err(format!("angle `{s}` must be above 0 and at most 90°").into());
    }
    Ok(v)
}

/// A latitude as people write it, degrees (north positive): `55.7`, `-33.9`,
/// `55.7N`, `33.9S`, `N55.7`, `55°42′N`, `55°42'30"N`, `55 42 30 N`, `55d42m30sN`.
/// A hemisphere letter with a sign is refused (`-33.9S` is ambiguous).
pub fn parse_latitude_deg(s: &str) -> Result<f64, crate::error::InputError> {
    let t = s.trim();
    let bad = || -> crate::error::InputError {
        format!("`{s}` is not a latitude: give degrees (55.7, -33.9), with N/S (55.7N, 33.9S) or as d°m′s″ (55°42′30″N)").into()
    };
    let upper = t.to_uppercase();
    let (body, hemi) = if let Some(b) = upper.strip_suffix('N').or_else(|| upper.strip_prefix('N'))
    {
        (b.trim().to_string(), Some(1.0))
    } else if let Some(b) = upper.strip_suffix('S').or_else(|| upper.strip_prefix('S')) {
        (b.trim().to_string(), Some(-1.0))
    } else {
        (upper.clone(), None)
    };
    if body.is_empty() {
        return Err(bad());
    }
    if hemi.is_some() && (body.starts_with('-') || body.starts_with('+')) {
        return Err(format!(
            "`{s}`: a sign and a hemisphere letter together are ambiguous; give one"
        )
        .into());
    }
    // Degrees, minutes, seconds: split at the symbols (or spaces).
    let parts: Vec<&str> = body
        .split(|c: char| {
            matches!(c, '°' | '′' | '″' | '\'' | '"' | 'D' | 'M' | ' ' | '\u{2019}' | '\u{201D}')
        })
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .collect();
    let parts: Vec<&str> = parts.iter().map(|p| p.trim_end_matches('S')).collect();
    if parts.is_empty() || parts.len() > 3 {
        return Err(bad());
    }
    let nums: Vec<f64> =
        parts.iter().map(|p| p.parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if nums.iter().any(|x| !x.is_finite()) || nums.iter().skip(1).any(|x| !(0.0..60.0).contains(x))
    {
        return Err(bad());
    }
    if nums.len() > 1 && (nums[0].fract() != 0.0 || nums.len() == 3 && nums[1].fract() != 0.0) {
        return Err(bad());
    }
    let sign = if nums[0] < 0.0 || body.starts_with('-') { -1.0 } else { 1.0 };
    let mag =
        nums[0].abs() + nums.get(1).unwrap_or(&0.0) / 60.0 + nums.get(2).unwrap_or(&0.0) / 3600.0;
    Ok(hemi.unwrap_or(sign) * mag)
}

/// Parse `230`, `230s`, `4m`, `4min`, `1.5h`, `500ms` into seconds.
pub fn parse_duration_s(s: &str) -> Result<f64, crate::error::InputError> {
    let t = s.trim();
    let (num, mul) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("min") {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 60.0)
    } else if let Some(n) = t.strip_suffix('h') {
        (n, 3600.0)
    } else {
        // One rule for every duration and angle: the unit is written. A bare
        // number would be seconds here and arcminutes to a crew's ear.
        return Err(if t.parse::<f64>().is_ok() {
            format!("`{s}`: give the duration with its unit, e.g. {t}s (or {t}min, {t}h, {t}ms); a bare number is refused for every duration and angle")
        } else {
            format!("`{s}` is not a duration (e.g. 230s, 4m, 1.5h, 500ms)")
        }
        .into());
    };
    let x: f64 =
        num.trim().parse().map_err(|_| format!("`{s}` is not a duration (e.g. 230s, 4m)"))?;
    let v = x * mul;
    if !v.is_finite() || v <= 0.0 || v > 86_400.0 {
        return Err(format!("duration `{s}`: give more than 0 s and at most 24 h").into());
    }
    Ok(v)
}

/// A duration for a message: whole seconds under 90 s (`45 s`), else minutes to
/// 0.1 (`4.1 min`), so a short limit never reads as `0.0 min`.
pub fn format_duration(seconds: f64) -> String {
    if seconds < 89.5 {
        format!("{seconds:.0} s")
    } else {
        format!("{:.1} min", seconds / 60.0)
    }
}

/// A planned dwell's seconds as a plan gives them: whole seconds as `107`, a plan
/// made to a tenth of a second as `106.9`.
pub fn format_dwell_s(seconds: f64) -> String {
    if (seconds - seconds.round()).abs() < 1e-6 {
        format!("{seconds:.0}")
    } else {
        format!("{seconds:.1}")
    }
}

/// Degrees as `d° m′ s.s″`, rounded to 0.1″ with carries done right (never 60″).
pub fn format_dms(deg: f64) -> String {
    let sign = if deg < 0.0 { "-" } else { "" };
    let tenths = (deg.abs() * 36_000.0).round() as u64;
    let (d, rem) = (tenths / 36_000, tenths % 36_000);
    let (m, s10) = (rem / 600, rem % 600);
    format!("{sign}{d}° {m:02}′ {:02}.{}″", s10 / 10, s10 % 10)
}

/// A latitude for people, its hemisphere spelt out (a sign is easily lost, and the
/// gyro cannot check it): `55.7° N`, `33.9° S`, `0°`; to 4 decimals, trailing zeros
/// dropped.
pub fn format_latitude(deg: f64) -> String {
    let digits = format!("{:.4}", deg.abs());
    let digits = digits.trim_end_matches('0').trim_end_matches('.');
    match deg {
        d if d > 0.0 && digits != "0" => format!("{digits}° N"),
        d if d < 0.0 && digits != "0" => format!("{digits}° S"),
        _ => "0°".to_string(),
    }
}

/// The host's time now, UTC, RFC 3339 (empty if the clock cannot be formatted).
/// Here, not in `report`, so that a capture can name its date without the solver.
pub fn utc_now() -> String {
    time::OffsetDateTime::now_utc()
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latitudes_read_with_their_hemisphere() {
        assert_eq!(format_latitude(55.7), "55.7° N");
        assert_eq!(format_latitude(-42.065345), "42.0653° S");
        assert_eq!(format_latitude(35.0), "35° N");
        assert_eq!(format_latitude(0.0), "0°");
        assert_eq!(format_latitude(-0.00001), "0°");
    }

    #[test]
    fn short_durations_read_in_seconds_long_ones_in_minutes() {
        assert_eq!(format_duration(1.0), "1 s");
        assert_eq!(format_duration(45.4), "45 s");
        assert_eq!(format_duration(89.4), "89 s");
        assert_eq!(format_duration(89.6), "1.5 min");
        assert_eq!(format_duration(246.0), "4.1 min");
    }

    #[test]
    fn latitudes_as_people_write_them() {
        for (s, want) in [
            ("55.7", 55.7),
            ("-33.9", -33.9),
            ("55.7N", 55.7),
            ("55.7 n", 55.7),
            ("33.9S", -33.9),
            ("S33.9", -33.9),
            ("55°42′N", 55.7),
            ("55°42'N", 55.7),
            ("55°42′30″N", 55.0 + 42.5 / 60.0),
            ("55 42 30 N", 55.0 + 42.5 / 60.0),
            ("55d42m30sN", 55.0 + 42.5 / 60.0),
            ("33°52′S", -(33.0 + 52.0 / 60.0)),
        ] {
            let got = parse_latitude_deg(s).unwrap_or_else(|e| panic!("{s}: {e}"));
            assert!((got - want).abs() < 1e-12, "{s}: {got}");
        }
        for s in ["", "N", "-33.9S", "55°61′N", "55.5°30′N", "abc", "55°42′30″12N", "nan"]
        {
            assert!(parse_latitude_deg(s).is_err(), "{s}");
        }
    }

    #[test]
    fn durations() {
        assert_eq!(parse_duration_s("230s").unwrap(), 230.0);
        assert_eq!(parse_duration_s("4m").unwrap(), 240.0);
        assert_eq!(parse_duration_s("500ms").unwrap(), 0.5);
        let bare = parse_duration_s("10").unwrap_err().to_string();
        assert!(bare.contains("10s") && bare.contains("bare number"), "{bare}");
        for bad in ["", "-3s", "abc", "nan", "1e9h", "0"] {
            assert!(parse_duration_s(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn azimuths_round_into_the_circle_in_every_unit() {
        let near = 360.0 - 0.05 / 3600.0; // 0.05″ short of a full turn
        assert_eq!(AngleUnit::Deg.format_azimuth(near), "0.0000°");
        assert_eq!(AngleUnit::Dms.format_azimuth(near), "0° 00′ 00.0″");
        assert_eq!(AngleUnit::Mil6400.format_azimuth(359.999), "0.0 mil (6400)");
        assert_eq!(AngleUnit::Mil6000.format_azimuth(359.999), "0.0 mil (6000)");
        assert_eq!(AngleUnit::Gon.format_azimuth(near), "0.0000 gon");
        assert_eq!(AngleUnit::Deg.format_azimuth(-0.25), "359.7500°");
        assert_eq!(AngleUnit::Dms.format_azimuth(123.5), "123° 30′ 00.0″");
    }

    #[test]
    fn angles_with_their_units() {
        assert!((parse_angle_deg("10′").unwrap() - 1.0 / 6.0).abs() < 1e-15);
        assert!((parse_angle_deg("10arcmin").unwrap() - 1.0 / 6.0).abs() < 1e-15);
        assert!((parse_angle_deg("3'").unwrap() - 0.05).abs() < 1e-15);
        assert!((parse_angle_deg("36″").unwrap() - 0.01).abs() < 1e-15);
        assert!((parse_angle_deg("32mil").unwrap() - 1.8).abs() < 1e-12);
        assert_eq!(parse_angle_deg("0.5deg").unwrap(), 0.5);
        for bad in ["10", "", "-1′", "nan′", "100deg", "x arcmin"] {
            assert!(parse_angle_deg(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn dms_carries() {
        assert_eq!(format_dms(10.5), "10° 30′ 00.0″");
        assert_eq!(format_dms(359.999_99), "360° 00′ 00.0″");
        assert_eq!(format_dms(0.016_666_666), "0° 01′ 00.0″");
        assert_eq!(format_dms(-1.25), "-1° 15′ 00.0″");
    }

    #[test]
    fn wraps() {
        assert_eq!(wrap_deg_360(-1e-15), 0.0);
        assert!((wrap_deg_360(-90.0) - 270.0).abs() < 1e-12);
        assert!((wrap_rad_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_rad_pi(-PI) - PI).abs() < 1e-12);
    }

    #[test]
    fn mils_and_gon() {
        assert_eq!(AngleUnit::Mil6400.format(90.0), "1600.0 mil (6400)");
        assert_eq!(AngleUnit::Mil6000.format(180.0), "3000.0 mil (6000)");
        assert_eq!(AngleUnit::Gon.format(90.0), "100.0000 gon");
    }
}
