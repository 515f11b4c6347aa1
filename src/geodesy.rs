//! Grid bearings: meridian convergence and grid coordinates in a transverse
//! Mercator grid (UTM on WGS-84, Gauss–Krüger 6° zones on Krasovsky 1940), by the
//! Krüger series to sixth order in n (Karney 2011, "Transverse Mercator with an
//! accuracy of a few nanometers"), checked against PROJ (`fixtures/geodesy/`).

use serde::{Deserialize, Serialize};

/// A grid of 6° zones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// UTM: WGS-84, k₀ = 0.9996, false easting 500 km, false northing 10 000 km south.
    Utm,
    /// Gauss–Krüger 6° zones (SK-42): Krasovsky 1940, k₀ = 1, false easting zone·10⁶ + 500 km.
    Gk,
}

/// Where a point falls in a grid, and the convergence there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// Grid name.
    pub grid: Grid,
    /// Zone number.
    pub zone: u32,
    /// Central meridian, degrees.
    pub central_meridian_deg: f64,
    /// Easting, m.
    pub easting_m: f64,
    /// Northing, m.
    pub northing_m: f64,
    /// Meridian convergence γ, degrees: grid north is γ clockwise of true north, so
    /// grid azimuth = true azimuth − γ.
    pub convergence_deg: f64,
}

struct Ellipsoid {
    a: f64,
    f: f64,
}

const WGS84: Ellipsoid = Ellipsoid { a: 6_378_137.0, f: 1.0 / 298.257_223_563 };
const KRASOVSKY: Ellipsoid = Ellipsoid { a: 6_378_245.0, f: 1.0 / 298.3 };

/// Zone of a longitude (6° zones from 180° W; UTM's Norway/Svalbard exceptions are
/// not applied).
pub fn zone_of(lon_deg: f64) -> u32 {
    let z = ((lon_deg + 180.0).rem_euclid(360.0) / 6.0).floor() as u32 + 1;
    z.min(60)
}

/// Project a point into a grid, with its zone chosen from its longitude.
pub fn to_grid(
    grid: Grid,
    lat_deg: f64,
    lon_deg: f64,
) -> Result<GridPoint, crate::error::InputError> {
    if !(lat_deg.is_finite() && lon_deg.is_finite())
        || lat_deg.abs() > 84.0
        || lon_deg.abs() > 180.0
    {
        return Err(format!(
            "({lat_deg}, {lon_deg}) is outside the grid's latitudes (±84°) or not a position"
        )
        .into());
    }
    let utm_zone = zone_of(lon_deg);
    let cm = utm_zone as f64 * 6.0 - 183.0;
    let (ell, k0, fe, fn_, zone) = match grid {
        Grid::Utm => {
            (&WGS84, 0.9996, 500_000.0, if lat_deg < 0.0 { 10_000_000.0 } else { 0.0 }, utm_zone)
        }
        Grid::Gk => {
            // GK zone n has its central meridian at 6n − 3 degrees east.
            let z = ((lon_deg.rem_euclid(360.0)) / 6.0).floor() as u32 + 1;
            (&KRASOVSKY, 1.0, z as f64 * 1e6 + 500_000.0, 0.0, z)
        }
    };
    let (x, y, gamma) = kruger(ell, lat_deg.to_radians(), (lon_deg - cm).to_radians());
    Ok(GridPoint {
        grid,
        zone,
        central_meridian_deg: cm,
        easting_m: fe + k0 * x,
        northing_m: fn_ + k0 * y,
        convergence_deg: gamma.to_degrees(),
    })
}

/// Krüger's series: (easting/k₀, northing/k₀, convergence) for latitude φ and
/// longitude from the central meridian λ, radians.
fn kruger(ell: &Ellipsoid, phi: f64, lam: f64) -> (f64, f64, f64) {
    let n = ell.f / (2.0 - ell.f);
    let e = (ell.f * (2.0 - ell.f)).sqrt();
    let (n2, n3) = (n * n, n * n * n);
    let (n4, n5, n6) = (n2 * n2, n2 * n3, n3 * n3);
    let big_a = ell.a / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0 + n6 / 256.0);
    let alpha = [
        n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0 - 127.0 * n5 / 288.0
            + 7891.0 * n6 / 37800.0,
        13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0 + 281.0 * n5 / 630.0
            - 1_983_433.0 * n6 / 1_935_360.0,
        61.0 * n3 / 240.0 - 103.0 * n4 / 140.0
            + 15061.0 * n5 / 26880.0
            + 167_603.0 * n6 / 181_440.0,
        49561.0 * n4 / 161_280.0 - 179.0 * n5 / 168.0 + 6_601_661.0 * n6 / 7_257_600.0,
        34729.0 * n5 / 80640.0 - 3_418_889.0 * n6 / 1_995_840.0,
        212_378_941.0 * n6 / 319_334_400.0,
    ];
    let t = (phi.sin().atanh() - e * (e * phi.sin()).atanh()).sinh();
    let xi1 = t.atan2(lam.cos());
    let eta1 = (lam.sin() / (1.0 + t * t).sqrt()).atanh();
    let (mut xi, mut eta, mut sigma, mut tau) = (xi1, eta1, 1.0, 0.0);
    for (j, a) in alpha.iter().enumerate() {
        let k = 2.0 * (j as f64 + 1.0);
        xi += a * (k * xi1).sin() * (k * eta1).cosh();
        eta += a * (k * xi1).cos() * (k * eta1).sinh();
        sigma += k * a * (k * xi1).cos() * (k * eta1).cosh();
        tau += k * a * (k * xi1).sin() * (k * eta1).sinh();
    }
    let p = xi1.tan() * eta1.tanh();
    let gamma = (tau + sigma * p).atan2(sigma - tau * p);
    (big_a * eta, big_a * xi, gamma)
}
