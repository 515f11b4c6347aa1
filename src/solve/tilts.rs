//! Tilts: the up vector and the accelerometer biases from the dwells.

use nalgebra::{DMatrix, DVector, Vector3};

use super::*;
use crate::earth::normal_gravity_g0;
use crate::profile::Profile;

/// A least-squares tilt fit over a set of dwells.
#[derive(Debug, Clone)]
pub(super) struct TiltFit {
    /// Up in body axes (unit norm).
    pub(super) up: Vector3<f64>,
    /// Whether the accelerometer biases were unknowns of the fit.
    pub(super) with_bias: bool,
    /// Residuals (A, B) of each dwell of the fit, in its order, units of local g.
    pub(super) resid: Vec<(f64, f64)>,
}

/// Tilts from the dwells `idx`: least squares for the up direction (in body axes,
/// units of local g) and, where these positions separate them, the two accelerometer
/// biases.
pub(super) fn tilt_fit(
    p: &Prepared,
    profile: &Profile,
    idx: &[usize],
) -> Result<TiltFit, SolveError> {
    let gl = normal_gravity_g0(p.lat);
    let n = idx.len();
    let build = |with_bias: bool| {
        let cols = if with_bias { 4 } else { 2 };
        let mut a = DMatrix::zeros(2 * n, cols);
        let mut y = DVector::zeros(2 * n);
        let mut w_of = vec![0.0; n];
        for (k, &i) in idx.iter().enumerate() {
            let w = 1.0
                / (profile.accel_bias_g.powi(2)
                    + profile.accel_noise_g_rthz.powi(2) / p.dur[i]
                    + 1e-18)
                    .sqrt();
            w_of[k] = w;
            let (s, c) = p.alpha[i].sin_cos();
            a[(2 * k, 0)] = c * w;
            a[(2 * k, 1)] = -s * w;
            a[(2 * k + 1, 0)] = -s * w;
            a[(2 * k + 1, 1)] = -c * w;
            if with_bias {
                a[(2 * k, 2)] = w;
                a[(2 * k + 1, 3)] = w;
            }
            y[2 * k] = p.accel_a[i] / gl * w;
            y[2 * k + 1] = p.accel_b[i] / gl * w;
        }
        (a, y, w_of)
    };
    let (a, y, w) = build(true);
    let svd = a.clone().svd(true, true);
    let with_bias = a.nrows() >= 4 && svd.singular_values.min() > 1e-9 * svd.singular_values.max();
    let (a, y, w) = if with_bias { (a, y, w) } else { build(false) };
    let x = a.clone().svd(true, true).solve(&y, 1e-12).map_err(SolveError::TiltFit)?;
    let r = &y - &a * &x;
    let resid = (0..n).map(|k| (r[2 * k] / w[k], r[2 * k + 1] / w[k])).collect();
    let (uf, ul) = (x[0], x[1]);
    let h2 = uf * uf + ul * ul;
    if h2.is_nan() || h2 >= 0.25 {
        return Err(SolveError::Tilt { tilt_deg: h2.sqrt().min(1.0).asin().to_degrees() });
    }
    Ok(TiltFit { up: Vector3::new(uf, ul, (1.0 - h2).sqrt()), with_bias, resid })
}

/// Tilts for the azimuth: from the dwells that carry it (the fine dwells) where
/// their positions separate the accelerometer biases, so a tilt change before them
/// (during the preliminary, or a turn) cannot leak in; otherwise from every dwell.
/// Returns up (unit-norm z) and a warning if the biases could not be separated.
pub(super) fn tilts(
    p: &Prepared,
    profile: &Profile,
) -> Result<(Vector3<f64>, Vec<String>), SolveError> {
    let fine: Vec<usize> = (0..p.n_fine).collect();
    let f = tilt_fit(p, profile, &fine)?;
    if f.with_bias {
        return Ok((f.up, vec![]));
    }
    let all: Vec<usize> = (0..p.alpha.len()).collect();
    let f = tilt_fit(p, profile, &all)?;
    let mut warnings = vec![];
    if !f.with_bias {
        warnings.push(
            "the positions do not separate the accelerometer biases from the tilts; biases assumed zero"
                .into(),
        );
    }
    Ok((f.up, warnings))
}

pub(super) fn pitch_roll(up: &Vector3<f64>) -> (f64, f64) {
    (up.x.clamp(-1.0, 1.0).asin(), up.y.atan2(up.z))
}
