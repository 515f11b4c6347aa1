//! Earth constants and the local frame (ENU: east, north, up).
//!
//! Owns the physical constants both the solver and the simulated unit use, so that
//! the two agree by construction on what "Earth rate" and "gravity" mean.

/// Earth rotation rate, rad/s (WGS-84: 7.292115e-5 rad/s = 15.041 °/h).
pub const OMEGA_E_RAD_S: f64 = 7.292_115e-5;
/// Standard gravity g₀, m/s²: the unit of the accelerometer fields on the wire.
pub const G0_M_S2: f64 = 9.806_65;

/// Normal gravity on the WGS-84 ellipsoid at geodetic latitude `lat_rad`, m/s²
/// (Somigliana's closed formula).
pub fn normal_gravity_m_s2(lat_rad: f64) -> f64 {
    const GE: f64 = 9.780_325_335_9; // equatorial normal gravity, m/s²
    const K: f64 = 0.001_931_852_652_41;
    const E2: f64 = 0.006_694_379_990_14;
    let s2 = lat_rad.sin().powi(2);
    GE * (1.0 + K * s2) / (1.0 - E2 * s2).sqrt()
}

/// Normal gravity at `lat_rad` in units of g₀.
pub fn normal_gravity_g0(lat_rad: f64) -> f64 {
    normal_gravity_m_s2(lat_rad) / G0_M_S2
}

/// Earth rate in ENU, rad/s: Ω·(0, cos φ, sin φ).
pub fn earth_rate_enu(lat_rad: f64) -> [f64; 3] {
    [0.0, OMEGA_E_RAD_S * lat_rad.cos(), OMEGA_E_RAD_S * lat_rad.sin()]
}

/// Earth rate split at latitude `lat_rad`: (vertical Ω·sin φ, horizontal Ω·cos φ), rad/s.
pub fn earth_rate_split(lat_rad: f64) -> (f64, f64) {
    (OMEGA_E_RAD_S * lat_rad.sin(), OMEGA_E_RAD_S * lat_rad.cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_gravity_matches_published_values() {
        // WGS-84 normal gravity: 9.7803253359 at the equator, 9.8321849378 at the poles.
        assert!((normal_gravity_m_s2(0.0) - 9.780_325_335_9).abs() < 1e-9);
        assert!((normal_gravity_m_s2(std::f64::consts::FRAC_PI_2) - 9.832_184_937_8).abs() < 1e-7);
        assert!((OMEGA_E_RAD_S.to_degrees() * 3600.0 - 15.041).abs() < 1e-3);
    }
}
