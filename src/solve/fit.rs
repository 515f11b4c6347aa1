//! The gyro fit: generalised least squares over the increments, with the trend where the design or the prior allows, and the azimuth from it.

use nalgebra::{DMatrix, DVector, Vector3};

use super::*;
use crate::attitude::{accel_b_in_body, sa_in_body};
use crate::profile::Profile;
use crate::units::{deg_h_to_rad_s, wrap_rad_pi};

/// Result of the core estimate for one (possibly perturbed) input.
#[derive(Debug, Clone)]
pub(super) struct Core {
    pub(super) heading: f64,
    pub(super) up: Vector3<f64>,
    /// GLS parameters and gain.
    pub(super) p: DVector<f64>,
    pub(super) gain: DMatrix<f64>,
    pub(super) two_d: bool,
    pub(super) trend_col: Option<usize>,
    /// Root choice in the 1D case: component of north across the "+" SA.
    pub(super) x_cross: Option<f64>,
    /// Increments' a priori covariance parts (white, quantisation).
    pub(super) c_white: DMatrix<f64>,
    pub(super) c_quant: DMatrix<f64>,
    /// The rows of the fit.
    pub(super) rows: Vec<Row>,
    pub(super) warnings: Vec<String>,
}

/// Generalised least squares: p = G y with the gain G = (XᵀC⁻¹X)⁻¹XᵀC⁻¹. Returns
/// (p, G), or `None` if X does not determine p.
pub(super) fn gls(
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    c: &DMatrix<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let chol = c.clone().cholesky()?;
    let l = chol.l();
    let xw = l.solve_lower_triangular(x)?;
    let svd = xw.clone().svd(true, true);
    let sv = &svd.singular_values;
    if sv.is_empty() || sv.min() <= 1e-9 * sv.max() || xw.nrows() < xw.ncols() {
        return None;
    }
    let nrm = xw.transpose() * &xw;
    let inv = nrm.try_inverse()?;
    let linv = l.solve_lower_triangular(&DMatrix::identity(c.nrows(), c.nrows()))?;
    let gain = &inv * xw.transpose() * linv;
    let p = &gain * y;
    Some((p, gain))
}

pub(super) fn arw_rad_rts(profile: &Profile) -> f64 {
    // °/√h → rad/√s
    profile.arw_deg_rth().to_radians() / 60.0
}

/// A row of the gyro fit: an angle increment over a whole dwell or a block of one.
pub(super) type Row = Incr;

/// What one gyro fit needs of the measurement.
pub(super) struct Fitter<'a> {
    pub(super) p: &'a Prepared,
    pub(super) two_d: bool,
    pub(super) s_plus: Vector3<f64>,
    pub(super) w_plus: Vector3<f64>,
    pub(super) nwhite: f64,
    pub(super) q2: f64,
    pub(super) ncol_h: usize,
}

/// A fit's parameters, gain, and the white and quantisation covariances of its rows.
pub(super) type Fit = (DVector<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

impl Fitter<'_> {
    /// One generalised least-squares fit over `rows`, the trend an unknown if asked,
    /// with an optional prior N(0, prior²) on it as one more observation.
    fn fit(&self, rows: &[Row], with_trend: bool, prior: Option<f64>, h_w: f64) -> Option<Fit> {
        let Fitter { p, two_d, s_plus, w_plus, nwhite, q2, ncol_h } = *self;
        let n = rows.len();
        let (sw, st) = rows.iter().fold((0.0, 0.0), |(sw, st), r| {
            let dt = r.t_b - r.t_a;
            (sw + dt, st + dt * 0.5 * (r.t_a + r.t_b))
        });
        let t_ref = st / sw;
        let mut c_white = DMatrix::zeros(n, n);
        let mut c_quant = DMatrix::zeros(n, n);
        for k in 0..n {
            c_white[(k, k)] = nwhite * nwhite * (rows[k].t_b - rows[k].t_a);
            c_quant[(k, k)] = 2.0 * q2;
            if k + 1 < n && rows[k + 1].dwell == rows[k].dwell {
                c_quant[(k, k + 1)] = -q2;
                c_quant[(k + 1, k)] = -q2;
            }
        }
        let extra = usize::from(prior.is_some());
        let m = n + extra;
        // A floor keeps C positive definite for noise-free profiles.
        let floor = 1e-30 + 1e-12 * (c_white.max() + c_quant.max());
        let mut c = DMatrix::identity(m, m) * floor;
        c.view_mut((0, 0), (n, n)).copy_from(&(&c_white + &c_quant));
        let cols = ncol_h + 1 + usize::from(with_trend);
        let mut x = DMatrix::zeros(m, cols);
        let mut y = DVector::zeros(m);
        for (k, r) in rows.iter().enumerate() {
            let dt = r.t_b - r.t_a;
            let s = sa_in_body(p.alpha[r.dwell]);
            let mut yk = r.dy;
            if two_d {
                x[(k, 0)] = dt * s.x;
                x[(k, 1)] = dt * s.y;
            } else {
                x[(k, 0)] = dt * s.dot(&s_plus);
                // The small cross term of a reversal that is not exactly 180°.
                yk -= dt * h_w * s.dot(&w_plus);
            }
            x[(k, ncol_h)] = dt;
            if with_trend {
                x[(k, ncol_h + 1)] = dt * (0.5 * (r.t_a + r.t_b) - t_ref);
            }
            y[k] = yk;
        }
        if let Some(pa) = prior {
            x[(n, ncol_h + 1)] = 1.0;
            c[(n, n)] = pa * pa;
        }
        gls(&x, &y, &c).map(|(pp, gain)| {
            // The prior's own column is not a measurement: its effect is the trend term.
            let gain = gain.columns(0, n).into_owned();
            (pp, gain, c_white, c_quant)
        })
    }
}

/// The gyro estimate and the azimuth.
pub(super) fn core(
    p: &Prepared,
    input: &SolveInput,
    x_ref: Option<f64>,
    rough: Option<f64>,
) -> Result<Core, SolveError> {
    let (up, mut warnings) = tilts(p, &input.profile)?;
    let lat = p.lat;
    let (so, co) = crate::earth::earth_rate_split(lat);
    let a0 = p.alpha[0];
    let s_plus = sa_in_body(a0);
    let w_plus = accel_b_in_body(a0);
    let two_d = (0..p.n_fine).any(|i| (p.alpha[i] - a0).sin().abs() > 10f64.to_radians().sin());

    let whole: Vec<Row> = (0..p.n_fine)
        .map(|i| {
            let inc: Vec<&Incr> = p.incr.iter().filter(|r| r.dwell == i).collect();
            let dy: f64 = inc.iter().map(|r| r.dy).sum();
            Incr { dwell: i, t_a: inc[0].t_a, t_b: inc[inc.len() - 1].t_b, dy }
        })
        .collect();
    let blocks: Vec<Row> = p.incr.clone();
    let prior_a = deg_h_to_rad_s(input.profile.trend_deg_h_per_h) / 3600.0;
    let ncol_h = if two_d { 2 } else { 1 };
    let cross_rate = |x: f64| co * x + so * up.dot(&w_plus);
    let nwhite = arw_rad_rts(&input.profile);
    let q2 = input.pulse_rad.powi(2) / 12.0;

    let fitter = Fitter { p, two_d, s_plus, w_plus, nwhite, q2, ncol_h };
    let fit = |rows: &[Row], with_trend: bool, prior: Option<f64>, h_w: f64| {
        fitter.fit(rows, with_trend, prior, h_w)
    };
    // Which fit: the scheme's own means where they determine a trend at no cost
    // (symmetric, palindromic); otherwise, in Auto, blocks inside the dwells with the
    // profile's trend as a prior (a "+ −" run learns what its samples say of the trend,
    // and its budget carries only what remains); `samples`: blocks, no prior.
    let plans: Vec<(&[Row], bool, Option<f64>)> = match input.options.trend {
        TrendMode::Off => vec![(&whole, false, None)],
        TrendMode::Samples => vec![(&blocks, true, None)],
        TrendMode::Auto => {
            let mut v: Vec<(&[Row], bool, Option<f64>)> = vec![(&whole, true, None)];
            if prior_a > 0.0 && blocks.len() > whole.len() {
                v.push((&blocks, true, Some(prior_a)));
            }
            v.push((&whole, false, None));
            v
        }
    };
    let mut x_cross = x_ref;
    let mut result = None;
    for _ in 0..if two_d { 1 } else { 3 } {
        let h_w = x_cross.map(cross_rate).unwrap_or(0.0);
        let mut chosen = None;
        for (rows, with_trend, prior) in &plans {
            if let Some(f) = fit(rows, *with_trend, *prior, h_w) {
                chosen = Some((f, rows.to_vec(), with_trend.then_some(ncol_h + 1)));
                break;
            }
        }
        let ((pp, gain, c_white, c_quant), rows, trend_col) = chosen.ok_or_else(|| {
            SolveError::Degenerate(if input.options.trend == TrendMode::Samples {
                "the drift trend cannot be estimated from these dwells".into()
            } else {
                "the dwells' positions do not determine the Earth-rate components and the drift"
                    .into()
            })
        })?;
        let mut w = vec![];
        let (heading, xc) = heading_from_h(
            pp.as_slice(),
            two_d,
            &up,
            lat,
            a0,
            input.options.method,
            x_cross,
            rough,
            &mut w,
        )?;
        x_cross = xc;
        result = Some(Core {
            heading: wrap_rad_pi(heading),
            up,
            p: pp,
            gain,
            two_d,
            trend_col,
            x_cross,
            c_white,
            c_quant,
            rows,
            warnings: w,
        });
    }
    let mut core = result.expect("at least one iteration");
    warnings.append(&mut core.warnings);
    core.warnings = warnings;
    Ok(core)
}
