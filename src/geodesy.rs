//! Grid bearings: meridian convergence and grid coordinates in a transverse
//! Mercator grid (UTM on WGS-84 with its Norway and Svalbard zones; Gauss–Krüger 6°
//! and 3° zones on SK-42 or SK-95, reached from WGS-84 by the seven-parameter
//! transformations of GOST 32453-2017 through PZ-90.11), by the Krüger series to
//! sixth order in n (Karney 2011, "Transverse Mercator with an accuracy of a few
//! nanometers"), checked against PROJ (`fixtures/geodesy/`).

use serde::{Deserialize, Serialize};

/// A transverse Mercator grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grid {
    /// UTM: WGS-84, 6° zones, k₀ = 0.9996, false easting 500 km, false northing
    /// 10 000 km south; zones 32V and 31X/33X/35X/37X as the standard has them.
    Utm,
    /// Gauss–Krüger 6° zones: Krasovsky 1940, k₀ = 1, zone n on 6n − 3° E, false
    /// easting n·10⁶ + 500 km (EPSG's Pulkovo 1942 / Gauss-Kruger zone n).
    Gk,
    /// Gauss–Krüger 3° zones: zone n on 3n° E, false easting n·10⁶ + 500 km
    /// (EPSG's Pulkovo 1942 / 3-degree Gauss-Kruger zone n).
    Gk3,
}

impl Grid {
    /// Its name in plans and reports.
    pub fn name(self) -> &'static str {
        match self {
            Grid::Utm => "utm",
            Grid::Gk => "gk",
            Grid::Gk3 => "gk3",
        }
    }
}

/// A geodetic datum of the coordinates a grid is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Datum {
    /// WGS-84 (what a GNSS receiver gives).
    Wgs84,
    /// SK-42 (Pulkovo 1942): Krasovsky 1940.
    Sk42,
    /// SK-95 (Pulkovo 1995): Krasovsky 1940.
    Sk95,
    /// GSK-2011 (Russia's geodetic system since 2017, mandatory from 2021): its own
    /// ellipsoid; from WGS-84 by EPSG's null transformation (EPSG:9773, "for many
    /// purposes coincident with WGS 84", within the WGS 84 ensemble's 2 m).
    Gsk2011,
}

impl Datum {
    /// Its name in plans and reports.
    pub fn name(self) -> &'static str {
        match self {
            Datum::Wgs84 => "wgs84",
            Datum::Sk42 => "sk42",
            Datum::Sk95 => "sk95",
            Datum::Gsk2011 => "gsk2011",
        }
    }
}

/// A grid as a plan names it: the grid, the datum of its coordinates and, if the
/// crew works in one zone across a zone edge, that zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// The grid.
    pub grid: Grid,
    /// The datum its coordinates are in: WGS-84 for UTM; SK-42 (default) or SK-95
    /// for Gauss–Krüger.
    pub datum: Datum,
    /// A zone forced for every point (`None`: each point's own zone).
    pub zone: Option<u32>,
}

impl GridSpec {
    /// `grid` with its default datum and each point's own zone.
    pub fn new(grid: Grid) -> GridSpec {
        let datum = if grid == Grid::Utm { Datum::Wgs84 } else { Datum::Sk42 };
        GridSpec { grid, datum, zone: None }
    }

    /// Check the combination: UTM is on WGS-84, Gauss–Krüger on SK-42 or SK-95, and
    /// a forced zone exists in the grid.
    pub fn validate(&self) -> Result<(), crate::error::InputError> {
        match (self.grid, self.datum) {
            (Grid::Utm, Datum::Wgs84)
            | (Grid::Gk | Grid::Gk3, Datum::Sk42 | Datum::Sk95 | Datum::Gsk2011) => {}
            (g, d) => {
                return Err(format!(
                    "grid `{}` is not defined on datum `{}` (utm: wgs84; gk, gk3: sk42, sk95 or gsk2011)",
                    g.name(),
                    d.name()
                )
                .into())
            }
        }
        let max = match self.grid {
            Grid::Utm | Grid::Gk => 60,
            Grid::Gk3 => 120,
        };
        if let Some(z) = self.zone {
            if z == 0 || z > max {
                return Err(format!(
                    "zone {z} is not a zone of grid `{}` (1–{max})",
                    self.grid.name()
                )
                .into());
            }
        }
        Ok(())
    }
}

/// Where a point falls in a grid, and the convergence there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// Grid name.
    pub grid: Grid,
    /// The datum of the grid's coordinates (`None` in journals written before
    /// datums: WGS-84 latitude and longitude put straight on the grid's ellipsoid).
    #[serde(default)]
    pub datum: Option<Datum>,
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
    /// The datum's share of the Laplace correction, degrees: a line's geodetic
    /// azimuth on the grid's datum minus its WGS-84 geodetic azimuth (about
    /// Δλ·sin φ, Δλ the datum's longitude shift; 0 on WGS-84 and, to 10⁻⁶″,
    /// GSK-2011). Absent (0) in journals written before it.
    #[serde(default)]
    pub datum_azimuth_deg: f64,
}

impl GridPoint {
    /// The grid azimuth of a line whose WGS-84 geodetic azimuth is `geodetic_deg`:
    /// on the grid's datum (+ the datum's term), then − the convergence.
    pub fn grid_azimuth(&self, geodetic_deg: f64) -> f64 {
        crate::units::wrap_deg_360(geodetic_deg + self.datum_azimuth_deg - self.convergence_deg)
    }
}

struct Ellipsoid {
    a: f64,
    f: f64,
}

const WGS84: Ellipsoid = Ellipsoid { a: 6_378_137.0, f: 1.0 / 298.257_223_563 };
const KRASOVSKY: Ellipsoid = Ellipsoid { a: 6_378_245.0, f: 1.0 / 298.3 };
/// GSK-2011's ellipsoid (EPSG:1025).
const GSK2011: Ellipsoid = Ellipsoid { a: 6_378_136.5, f: 1.0 / 298.256_415_1 };

/// Zone of a longitude (6° zones from 180° W, without UTM's exceptions).
pub fn zone_of(lon_deg: f64) -> u32 {
    let z = ((lon_deg + 180.0).rem_euclid(360.0) / 6.0).floor() as u32 + 1;
    z.min(60)
}

/// UTM zone of a point, with the standard's exceptions: 32V (56–64° N, 3–12° E)
/// and, in band X (72–84° N), 31X (0–9° E), 33X (9–21°), 35X (21–33°), 37X (33–42°).
pub fn utm_zone_of(lat_deg: f64, lon_deg: f64) -> u32 {
    if (56.0..64.0).contains(&lat_deg) && (3.0..12.0).contains(&lon_deg) {
        return 32;
    }
    if (72.0..=84.0).contains(&lat_deg) && (0.0..42.0).contains(&lon_deg) {
        return match lon_deg {
            l if l < 9.0 => 31,
            l if l < 21.0 => 33,
            l if l < 33.0 => 35,
            _ => 37,
        };
    }
    zone_of(lon_deg)
}

/// WGS-84 latitude and longitude, degrees (height `h_m` above the ellipsoid) into a
/// grid: the datum shift where the grid's datum is not WGS-84, then the projection
/// in the point's own zone or the forced one.
pub fn to_grid_spec(
    spec: &GridSpec,
    lat_deg: f64,
    lon_deg: f64,
    h_m: f64,
) -> Result<GridPoint, crate::error::InputError> {
    spec.validate()?;
    check_position(lat_deg, lon_deg)?;
    let (lat, lon) = match spec.datum {
        Datum::Wgs84 => (lat_deg, lon_deg),
        d => {
            let (la, lo, _) =
                wgs84_to_local(d, lat_deg, lon_deg, if h_m.is_finite() { h_m } else { 0.0 });
            (la, lo)
        }
    };
    let mut p = project_on(spec.grid, spec.datum, lat, lon, spec.zone)?;
    p.datum = Some(spec.datum);
    let h = if h_m.is_finite() { h_m } else { 0.0 };
    p.datum_azimuth_deg = datum_azimuth_shift_deg(spec.datum, lat_deg, lon_deg, h, 0.0);
    Ok(p)
}

/// A line's geodetic azimuth on datum `d` minus its WGS-84 geodetic azimuth
/// `az_deg`, at a WGS-84 point (degrees, height m), degrees: the datum's share of
/// the Laplace correction. The line's direction in space is carried through the
/// datum transformation's linear part (rotation and scale) and read in the local
/// datum's own north and east at the transformed point, whose normal is the
/// datum ellipsoid's. It does not depend on the azimuth to 10⁻⁷″.
pub fn datum_azimuth_shift_deg(d: Datum, lat_deg: f64, lon_deg: f64, h_m: f64, az_deg: f64) -> f64 {
    use nalgebra::{Matrix3, Vector3};
    let frame = |lat: f64, lon: f64| {
        let (sl, cl, so, co) = (lat.sin(), lat.cos(), lon.sin(), lon.cos());
        (Vector3::new(-sl * co, -sl * so, cl), Vector3::new(-so, co, 0.0))
    };
    let a_inv: Matrix3<f64> = match d {
        Datum::Wgs84 => return 0.0,
        Datum::Gsk2011 => Matrix3::identity(),
        Datum::Sk42 | Datum::Sk95 => {
            let local = if d == Datum::Sk42 { &SK42_TO_PZ9011 } else { &SK95_TO_PZ9011 };
            (PZ9011_TO_WGS84.matrix() * local.matrix())
                .try_inverse()
                .expect("a rotation near the identity")
        }
    };
    let (n, e) = frame(lat_deg.to_radians(), lon_deg.to_radians());
    let az = az_deg.to_radians();
    let u = a_inv * (n * az.cos() + e * az.sin());
    let (la, lo, _) = wgs84_to_local(d, lat_deg, lon_deg, h_m);
    let (n2, e2) = frame(la.to_radians(), lo.to_radians());
    let shift = u.dot(&e2).atan2(u.dot(&n2)) - az;
    shift.sin().atan2(shift.cos()).to_degrees()
}

fn check_position(lat_deg: f64, lon_deg: f64) -> Result<(), crate::error::InputError> {
    if !(lat_deg.is_finite() && lon_deg.is_finite())
        || lat_deg.abs() > 84.0
        || lon_deg.abs() > 180.0
    {
        return Err(format!(
            "({lat_deg}, {lon_deg}) is outside the grid's latitudes (±84°) or not a position"
        )
        .into());
    }
    Ok(())
}

/// Project a point into a grid as it is (no datum shift), with its zone chosen from
/// its longitude (UTM's exceptions applied).
pub fn to_grid(
    grid: Grid,
    lat_deg: f64,
    lon_deg: f64,
) -> Result<GridPoint, crate::error::InputError> {
    project(grid, lat_deg, lon_deg, None)
}

/// The projection alone, in the point's zone or `zone` (Gauss–Krüger on the
/// Krasovsky ellipsoid, as SK-42 and SK-95 have it).
pub fn project(
    grid: Grid,
    lat_deg: f64,
    lon_deg: f64,
    zone: Option<u32>,
) -> Result<GridPoint, crate::error::InputError> {
    project_on(grid, Datum::Sk42, lat_deg, lon_deg, zone)
}

/// The projection of coordinates already in `datum`: Gauss–Krüger on GSK-2011's
/// own ellipsoid, with its 3° zones' false easting of n·10⁶ + 250 km (EPSG's
/// "GSK-2011 / GSK 3GK zone n"), or on Krasovsky's for SK-42 and SK-95.
fn project_on(
    grid: Grid,
    datum: Datum,
    lat_deg: f64,
    lon_deg: f64,
    zone: Option<u32>,
) -> Result<GridPoint, crate::error::InputError> {
    check_position(lat_deg, lon_deg)?;
    let (gk_ell, gk3_fe) =
        if datum == Datum::Gsk2011 { (&GSK2011, 250_000.0) } else { (&KRASOVSKY, 500_000.0) };
    let wrap = |cm: f64| if cm > 180.0 { cm - 360.0 } else { cm };
    // One rule for every grid: a longitude on a zone's edge belongs to the zone
    // east of it (UTM's rule, and EPSG's zone extents, west edge included). The
    // longitude is snapped to 10⁻⁹° (0.1 mm) first, so that a datum's round trip
    // through geocentric coordinates (GSK-2011's 30° E coming back as
    // 29.999999999999996°) does not move a point on the edge into the zone west.
    let edge = (lon_deg * 1e9).round() / 1e9;
    let (ell, k0, fe, fn_, zone, cm) = match grid {
        Grid::Utm => {
            let z = zone.unwrap_or_else(|| utm_zone_of(lat_deg, lon_deg));
            let fn_ = if lat_deg < 0.0 { 10_000_000.0 } else { 0.0 };
            (&WGS84, 0.9996, 500_000.0, fn_, z, z as f64 * 6.0 - 183.0)
        }
        Grid::Gk => {
            // GK zone n has its central meridian at 6n − 3 degrees east.
            let z = zone.unwrap_or(((edge.rem_euclid(360.0)) / 6.0).floor() as u32 + 1);
            (gk_ell, 1.0, z as f64 * 1e6 + 500_000.0, 0.0, z, wrap(z as f64 * 6.0 - 3.0))
        }
        Grid::Gk3 => {
            // 3° zone n has its central meridian at 3n degrees east (zone 0 is 120).
            let z = zone.unwrap_or_else(|| {
                let n = (edge.rem_euclid(360.0) / 3.0).round() as u32;
                if n == 0 {
                    120
                } else {
                    n
                }
            });
            (gk_ell, 1.0, z as f64 * 1e6 + gk3_fe, 0.0, z, wrap(z as f64 * 3.0))
        }
    };
    let mut dl = (lon_deg - cm + 540.0).rem_euclid(360.0) - 180.0;
    if dl.abs() > 30.0 {
        return Err(format!(
            "({lat_deg}, {lon_deg}) is {dl:.1}° from zone {zone}'s central meridian: too far for this grid"
        )
        .into());
    }
    if dl == -180.0 {
        dl = 180.0;
    }
    let (x, y, gamma) = kruger(ell, lat_deg.to_radians(), dl.to_radians());
    Ok(GridPoint {
        grid,
        datum: None,
        zone,
        central_meridian_deg: cm,
        easting_m: fe + k0 * x,
        northing_m: fn_ + k0 * y,
        convergence_deg: gamma.to_degrees(),
        datum_azimuth_deg: 0.0,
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

/// A seven-parameter (Helmert) transformation in the coordinate-frame convention of
/// GOST 32453-2017 (EPSG method 9607): X_B = (1 + m)·R·X_A + T with
/// R = [[1, ωz, −ωy], [−ωz, 1, ωx], [ωy, −ωx, 1]].
struct Helmert {
    /// Translations, m.
    t: [f64; 3],
    /// Rotations, arcsec.
    r: [f64; 3],
    /// Scale, 1e-6.
    m_ppm: f64,
}

impl Helmert {
    /// The reverse transformation as the standard and EPSG define it for this
    /// method: every parameter's sign changed.
    const fn reversed(&self) -> Helmert {
        Helmert {
            t: [-self.t[0], -self.t[1], -self.t[2]],
            r: [-self.r[0], -self.r[1], -self.r[2]],
            m_ppm: -self.m_ppm,
        }
    }

    fn matrix(&self) -> nalgebra::Matrix3<f64> {
        let k = std::f64::consts::PI / 180.0 / 3600.0;
        let (wx, wy, wz) = (self.r[0] * k, self.r[1] * k, self.r[2] * k);
        nalgebra::Matrix3::new(1.0, wz, -wy, -wz, 1.0, wx, wy, -wx, 1.0) * (1.0 + self.m_ppm * 1e-6)
    }
}

/// GOST 32453-2017, SK-42 → PZ-90.11.
const SK42_TO_PZ9011: Helmert =
    Helmert { t: [23.557, -140.844, -79.778], r: [-0.00230, -0.34646, -0.79421], m_ppm: -0.22800 };
/// GOST 32453-2017, SK-95 → PZ-90.11.
const SK95_TO_PZ9011: Helmert =
    Helmert { t: [24.457, -130.784, -81.538], r: [-0.00230, 0.00354, -0.13421], m_ppm: -0.22800 };
/// GOST 32453-2017, WGS-84 (G1150) → PZ-90.11: the direction the standard gives
/// this set in. Composed with SK-42 → PZ-90.11 through its reverse, it gives
/// EPSG:5044's parameters exactly (23.57, −140.95, −79.80 m; 0, −0.35, −0.79″;
/// −0.22 ppm), and with SK-95 EPSG:5043's.
const WGS84_TO_PZ9011: Helmert =
    Helmert { t: [-0.013, 0.106, 0.022], r: [-0.00230, 0.00354, -0.00421], m_ppm: -0.008 };
/// PZ-90.11 → WGS-84 (G1150): the reverse of [`WGS84_TO_PZ9011`].
const PZ9011_TO_WGS84: Helmert = WGS84_TO_PZ9011.reversed();

fn to_ecef(ell: &Ellipsoid, lat: f64, lon: f64, h: f64) -> nalgebra::Vector3<f64> {
    let e2 = ell.f * (2.0 - ell.f);
    let n = ell.a / (1.0 - e2 * lat.sin().powi(2)).sqrt();
    nalgebra::Vector3::new(
        (n + h) * lat.cos() * lon.cos(),
        (n + h) * lat.cos() * lon.sin(),
        (n * (1.0 - e2) + h) * lat.sin(),
    )
}

fn from_ecef(ell: &Ellipsoid, x: &nalgebra::Vector3<f64>) -> (f64, f64, f64) {
    let e2 = ell.f * (2.0 - ell.f);
    let p = x.x.hypot(x.y);
    let lon = x.y.atan2(x.x);
    let mut lat = x.z.atan2(p * (1.0 - e2));
    let mut h = 0.0;
    for _ in 0..10 {
        let n = ell.a / (1.0 - e2 * lat.sin().powi(2)).sqrt();
        h = p / lat.cos() - n;
        lat = x.z.atan2(p * (1.0 - e2 * n / (n + h)));
    }
    (lat, lon, h)
}

/// WGS-84 latitude, longitude (degrees) and height (m) into the local datum `d`:
/// the exact inverse of GOST 32453-2017's local → PZ-90.11 → WGS-84.
pub fn wgs84_to_local(d: Datum, lat_deg: f64, lon_deg: f64, h_m: f64) -> (f64, f64, f64) {
    let local = match d {
        Datum::Wgs84 => return (lat_deg, lon_deg, h_m),
        Datum::Sk42 => &SK42_TO_PZ9011,
        Datum::Sk95 => &SK95_TO_PZ9011,
        Datum::Gsk2011 => {
            // EPSG:9773: the same geocentric coordinates, on GSK-2011's ellipsoid.
            let x = to_ecef(&WGS84, lat_deg.to_radians(), lon_deg.to_radians(), h_m);
            let (lat, lon, h) = from_ecef(&GSK2011, &x);
            return (lat.to_degrees(), lon.to_degrees(), h);
        }
    };
    let (m1, m2) = (local.matrix(), PZ9011_TO_WGS84.matrix());
    let a = m2 * m1;
    let t = m2 * nalgebra::Vector3::from(local.t) + nalgebra::Vector3::from(PZ9011_TO_WGS84.t);
    let xw = to_ecef(&WGS84, lat_deg.to_radians(), lon_deg.to_radians(), h_m);
    let xl = a.try_inverse().expect("a rotation near the identity") * (xw - t);
    let (lat, lon, h) = from_ecef(&KRASOVSKY, &xl);
    (lat.to_degrees(), lon.to_degrees(), h)
}
