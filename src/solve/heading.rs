//! The azimuth from the fitted Earth-rate components, and the rough azimuth.

use nalgebra::{DMatrix, DVector, Vector3};

use super::*;
use crate::attitude::{accel_b_in_body, heading_from_north_in_body, sa_in_body};
use crate::earth::OMEGA_E_RAD_S;
use crate::profile::Profile;
use crate::units::wrap_rad_pi;

/// Azimuth from the fitted Earth-rate components `h` (2 in the plane, or 1 along the
/// "+" SA), the up vector and the root choice. Returns (heading, root used).
#[allow(clippy::too_many_arguments)]
pub(super) fn heading_from_h(
    h: &[f64],
    two_d: bool,
    up: &Vector3<f64>,
    lat: f64,
    a0: f64,
    method: Method,
    x_ref: Option<f64>,
    rough: Option<f64>,
    warnings: &mut Vec<String>,
) -> Result<(f64, Option<f64>), SolveError> {
    let (so, co) = crate::earth::earth_rate_split(lat);
    if two_d {
        let nf = (h[0] - so * up.x) / co;
        let nl = (h[1] - so * up.y) / co;
        return Ok((heading_from_north_in_body(nf, nl, up), None));
    }
    let s_plus = sa_in_body(a0);
    let w_plus = accel_b_in_body(a0);
    let c1 = (h[0] - so * up.dot(&s_plus)) / co;
    match method {
        Method::Exact => {
            let (us, uw, uz) = (up.dot(&s_plus), up.dot(&w_plus), up.z);
            let a = 1.0 + uw * uw / (uz * uz);
            let b = 2.0 * c1 * us * uw / (uz * uz);
            let cc = c1 * c1 * (1.0 + us * us / (uz * uz)) - 1.0;
            let mut disc = b * b - 4.0 * a * cc;
            if disc < 0.0 {
                warnings.push(format!(
                    "the Earth-rate component along the SA ({c1:.3} of Ω·cos φ) exceeds the horizontal Earth rate: check the latitude"
                ));
                disc = 0.0;
            }
            let r1 = (-b + disc.sqrt()) / (2.0 * a);
            let r2 = (-b - disc.sqrt()) / (2.0 * a);
            let xr = x_ref.ok_or(SolveError::OppositeOnly)?;
            let x = if (r1 - xr).abs() <= (r2 - xr).abs() { r1 } else { r2 };
            let nf = c1 * s_plus.x + x * w_plus.x;
            let nl = c1 * s_plus.y + x * w_plus.y;
            Ok((heading_from_north_in_body(nf, nl, up), Some(x)))
        }
        Method::Paper => {
            let e = up.dot(&s_plus).clamp(-1.0, 1.0).asin();
            let mut cpsi = (h[0] / OMEGA_E_RAD_S - lat.sin() * e.sin()) / (lat.cos() * e.cos());
            if cpsi.abs() > 1.0 {
                warnings.push("cos ψ₊ beyond ±1 clamped (paper method)".into());
                cpsi = cpsi.clamp(-1.0, 1.0);
            }
            let psi = cpsi.acos();
            let r = rough.ok_or(SolveError::NoRoughAzimuth)?;
            // The SA azimuth is ψ₊ = heading + α₊ to first order in the tilts.
            let c1h = wrap_rad_pi(psi - a0);
            let c2h = wrap_rad_pi(-psi - a0);
            let hd =
                if wrap_rad_pi(c1h - r).abs() <= wrap_rad_pi(c2h - r).abs() { c1h } else { c2h };
            Ok((hd, x_ref))
        }
    }
}

/// Rough azimuth from the preliminary and fine mean rates together (h_F, h_L and a
/// drift where the positions allow), and the component of north across the "+" SA.
pub(super) fn rough(p: &Prepared, up: &Vector3<f64>) -> Option<(f64, f64)> {
    let rates: Vec<(f64, f64, f64)> = (0..p.n_fine)
        .map(|i| (p.alpha[i], p.fine_rate[i], p.dur[i]))
        .chain((0..p.pre_rate.len()).map(|j| {
            let i = p.n_fine + j;
            (p.alpha[i], p.pre_rate[j], p.dur[i])
        }))
        .collect();
    let solve = |with_drift: bool| {
        let cols = if with_drift { 3 } else { 2 };
        let mut x = DMatrix::zeros(rates.len(), cols);
        let mut y = DVector::zeros(rates.len());
        for (k, (a, r, d)) in rates.iter().enumerate() {
            let s = sa_in_body(*a);
            let w = d.sqrt();
            x[(k, 0)] = s.x * w;
            x[(k, 1)] = s.y * w;
            if with_drift {
                x[(k, 2)] = w;
            }
            y[k] = r * w;
        }
        if x.nrows() < x.ncols() {
            return None;
        }
        let svd = x.svd(true, true);
        if svd.singular_values.min() <= 1e-6 * svd.singular_values.max() {
            return None;
        }
        svd.solve(&y, 1e-12).ok()
    };
    let sol = solve(true).or_else(|| solve(false))?;
    let (so, co) = crate::earth::earth_rate_split(p.lat);
    let nf = (sol[0] - so * up.x) / co;
    let nl = (sol[1] - so * up.y) / co;
    let heading = heading_from_north_in_body(nf, nl, up);
    let w = accel_b_in_body(p.alpha[0]);
    let nu = -(nf * up.x + nl * up.y) / up.z;
    let norm = (nf * nf + nl * nl + nu * nu).sqrt();
    Some((heading, (nf * w.x + nl * w.y) / norm))
}

/// Rough azimuth from preliminary dwells alone (at least two positions that are not
/// opposite), rad: used to choose the "+" position nearest east-west.
pub fn preliminary_heading(
    dwells: &[Dwell],
    lat: crate::site::Latitude,
    profile: &Profile,
) -> Result<f64, SolveError> {
    let input = SolveInput {
        preliminary: vec![],
        dwells: dwells.to_vec(),
        lat,
        pulse_rad: 0.0,
        profile: profile.clone(),
        options: SolveOptions::default(),
    };
    let p = prepare(&input)?;
    let (up, _) = tilts(&p, profile)?;
    rough(&p, &up).map(|r| r.0).ok_or(SolveError::PreliminaryComponents)
}
