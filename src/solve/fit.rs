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
    /// Increments' a priori covariance parts (white, quantisation): both banded,
    /// so a day-long dwell costs memory and time linear in its blocks.
    pub(super) c_white: Tridiag,
    pub(super) c_quant: Tridiag,
    /// The rows of the fit.
    pub(super) rows: Vec<Row>,
    pub(super) warnings: Vec<String>,
}

/// A symmetric tridiagonal matrix: its diagonal `d` and first off-diagonal `e`
/// (`e[k]` couples rows k and k + 1). The rows' noise covariance has this shape:
/// white noise is diagonal, and a pulse's quantisation error is shared by the two
/// increments on either side of a block boundary.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Tridiag {
    pub(super) d: Vec<f64>,
    pub(super) e: Vec<f64>,
}

impl Tridiag {
    /// √(gᵀ M g).
    pub(super) fn quad(&self, g: &DVector<f64>) -> f64 {
        let diag: f64 = self.d.iter().zip(g.iter()).map(|(d, x)| d * x * x).sum();
        let off: f64 = self.e.iter().enumerate().map(|(k, e)| 2.0 * e * g[k] * g[k + 1]).sum();
        (diag + off).max(0.0).sqrt()
    }

    /// The dense matrix (for the tests' dense oracle).
    #[cfg(test)]
    pub(super) fn dense(&self) -> DMatrix<f64> {
        let n = self.d.len();
        DMatrix::from_fn(n, n, |i, j| match i.abs_diff(j) {
            0 => self.d[i],
            1 => self.e[i.min(j)],
            _ => 0.0,
        })
    }
}

/// The Cholesky factor of a tridiagonal SPD matrix: L lower bidiagonal, with
/// diagonal `l` and subdiagonal `m`. `None` if the matrix is not positive definite.
struct BandChol {
    l: Vec<f64>,
    m: Vec<f64>,
}

impl BandChol {
    fn new(c: &Tridiag) -> Option<BandChol> {
        let n = c.d.len();
        let (mut l, mut m) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let mi = if i == 0 { 0.0 } else { c.e[i - 1] / l[i - 1] };
            let li2 = c.d[i] - mi * mi;
            if li2.is_nan() || li2 <= 0.0 {
                return None;
            }
            m.push(mi);
            l.push(li2.sqrt());
        }
        Some(BandChol { l, m })
    }

    /// L⁻¹ v, column by column.
    fn solve_lower(&self, v: &DMatrix<f64>) -> DMatrix<f64> {
        let mut z = v.clone();
        for c in 0..z.ncols() {
            for i in 0..z.nrows() {
                let prev = if i == 0 { 0.0 } else { self.m[i] * z[(i - 1, c)] };
                z[(i, c)] = (z[(i, c)] - prev) / self.l[i];
            }
        }
        z
    }

    /// L⁻ᵀ v, column by column.
    fn solve_upper(&self, v: &DMatrix<f64>) -> DMatrix<f64> {
        let mut z = v.clone();
        let n = z.nrows();
        for c in 0..z.ncols() {
            for i in (0..n).rev() {
                let next = if i + 1 == n { 0.0 } else { self.m[i + 1] * z[(i + 1, c)] };
                z[(i, c)] = (z[(i, c)] - next) / self.l[i];
            }
        }
        z
    }
}

/// Generalised least squares with a tridiagonal covariance, in time and memory
/// linear in the rows: p = G y with the gain G = (XᵀC⁻¹X)⁻¹XᵀC⁻¹. Returns (p, G),
/// or `None` if X does not determine p. (The fit takes the gain once and applies
/// it to each y: [`gls_gain`].)
#[cfg(test)]
pub(super) fn gls(
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    c: &Tridiag,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let gain = gls_gain(x, c)?;
    let p = &gain * y;
    Some((p, gain))
}

/// The gain G of [`gls`] alone: it depends on the design and the covariance, not on
/// the data, so one gain serves every y over the same rows.
pub(super) fn gls_gain(x: &DMatrix<f64>, c: &Tridiag) -> Option<DMatrix<f64>> {
    let chol = BandChol::new(c)?;
    let xw = chol.solve_lower(x);
    if xw.nrows() < xw.ncols() {
        return None;
    }
    let sv = xw.clone().svd(false, false).singular_values;
    if sv.is_empty() || sv.min() <= 1e-9 * sv.max() {
        return None;
    }
    let inv = (xw.transpose() * &xw).try_inverse()?;
    // C⁻¹X = L⁻ᵀ(L⁻¹X), so G = (XᵀC⁻¹X)⁻¹ (C⁻¹X)ᵀ.
    let cix = chol.solve_upper(&xw);
    Some(&inv * cix.transpose())
}

/// The dense GLS this module replaced, kept as the test oracle.
#[cfg(test)]
pub(super) fn gls_dense(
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
pub(super) struct Fitter {
    /// Each dwell's SA in the body frame.
    pub(super) sa: Vec<Vector3<f64>>,
    pub(super) two_d: bool,
    pub(super) s_plus: Vector3<f64>,
    pub(super) w_plus: Vector3<f64>,
    pub(super) nwhite: f64,
    pub(super) q2: f64,
    pub(super) ncol_h: usize,
}

/// A fit's design over its rows: all but the data, so one serves every y. The gain
/// covers every row of the fit, the prior's own included (its datum is 0).
pub(super) struct Design {
    gain: DMatrix<f64>,
    c_white: Tridiag,
    c_quant: Tridiag,
}

impl Fitter {
    /// The design of one generalised least-squares fit over `rows`, the trend an
    /// unknown if asked, with an optional prior N(0, prior²) on it as one more
    /// observation; `None` if the rows do not determine the parameters.
    fn design(&self, rows: &[Row], with_trend: bool, prior: Option<f64>) -> Option<Design> {
        let Fitter { two_d, s_plus, nwhite, q2, ncol_h, .. } = *self;
        let n = rows.len();
        let (sw, st) = rows.iter().fold((0.0, 0.0), |(sw, st), r| {
            let dt = r.t_b - r.t_a;
            (sw + dt, st + dt * 0.5 * (r.t_a + r.t_b))
        });
        let t_ref = st / sw;
        let c_white = Tridiag {
            d: rows.iter().map(|r| nwhite * nwhite * (r.t_b - r.t_a)).collect(),
            e: vec![0.0; n.saturating_sub(1)],
        };
        // The counter's reading errors at the rows' ends: one boundary is shared by
        // the rows on either side of it inside a dwell.
        let shared = |a: &Row, b: &Row| a.dwell == b.dwell && a.t_b == b.t_a;
        let c_quant = Tridiag {
            d: rows.iter().map(|r| r.qa + r.qb).collect(),
            e: rows.windows(2).map(|w| if shared(&w[0], &w[1]) { -w[0].qb } else { 0.0 }).collect(),
        };
        let extra = usize::from(prior.is_some());
        let m = n + extra;
        // A floor keeps C positive definite for noise-free profiles.
        let maxd = |t: &Tridiag| t.d.iter().copied().fold(0.0, f64::max);
        let floor = 1e-30 + 1e-12 * (maxd(&c_white) + 2.0 * q2);
        let mut c = Tridiag { d: vec![floor; m], e: vec![0.0; m.saturating_sub(1)] };
        for k in 0..n {
            c.d[k] += c_white.d[k] + c_quant.d[k];
            if k + 1 < n {
                c.e[k] = c_quant.e[k];
            }
        }
        let cols = ncol_h + 1 + usize::from(with_trend);
        let mut x = DMatrix::zeros(m, cols);
        for (k, r) in rows.iter().enumerate() {
            let dt = r.t_b - r.t_a;
            let s = self.sa[r.dwell];
            if two_d {
                x[(k, 0)] = dt * s.x;
                x[(k, 1)] = dt * s.y;
            } else {
                x[(k, 0)] = dt * s.dot(&s_plus);
            }
            x[(k, ncol_h)] = dt;
            if with_trend {
                x[(k, ncol_h + 1)] = dt * (0.5 * (r.t_a + r.t_b) - t_ref);
            }
        }
        if let Some(pa) = prior {
            x[(n, ncol_h + 1)] = 1.0;
            c.d[n] = pa * pa;
        }
        Some(Design { gain: gls_gain(&x, &c)?, c_white, c_quant })
    }

    /// The parameters the design's rows give, with `h_w` the Earth rate across the
    /// "+" SA (the small cross term of a reversal that is not exactly 180°).
    fn params(&self, d: &Design, rows: &[Row], h_w: f64) -> DVector<f64> {
        let mut y = DVector::zeros(d.gain.ncols());
        for (k, r) in rows.iter().enumerate() {
            let mut yk = r.dy;
            if !self.two_d {
                yk -= (r.t_b - r.t_a) * h_w * self.sa[r.dwell].dot(&self.w_plus);
            }
            y[k] = yk;
        }
        &d.gain * y
    }
}

/// Each dwell whole: its first block's start, its last one's end, the sum of its
/// increments in order (one pass over the blocks).
fn whole_dwells(p: &Prepared) -> Vec<Option<Incr>> {
    let mut wholes: Vec<Option<Incr>> = vec![None; p.alpha.len()];
    for r in &p.incr {
        match &mut wholes[r.dwell] {
            Some(w) => {
                w.t_b = r.t_b;
                w.dy += r.dy;
                w.qb = r.qb;
            }
            w @ None => *w = Some(r.clone()),
        }
    }
    wholes
}

/// The fit a solve uses, and its design: the first of the plans its trend mode
/// allows whose rows determine the parameters (the design does not depend on the
/// root chosen later, which moves the data alone). Returns the design, its rows and
/// the trend's column, if any.
fn choose_fit<'a>(
    fitter: &Fitter,
    fine_whole: &[Row],
    (whole, blocks): (&'a [Row], &'a [Row]),
    trend: TrendMode,
    prior_a: f64,
) -> Result<(Design, &'a [Row], Option<usize>), SolveError> {
    let ncol_h = fitter.ncol_h;
    let plans: Vec<(&[Row], bool, Option<f64>)> = match trend {
        TrendMode::Off => vec![(whole, false, None)],
        TrendMode::Samples => vec![(blocks, true, None)],
        TrendMode::Auto => {
            // "At no cost": the fine dwells' own means determine the trend (short
            // preliminary dwells would, but poorly).
            let means_do = fitter.design(fine_whole, true, None).is_some();
            let mut v: Vec<(&[Row], bool, Option<f64>)> = vec![];
            if means_do {
                v.push((whole, true, None));
            }
            if prior_a > 0.0 && blocks.len() > whole.len() {
                v.push((blocks, true, Some(prior_a)));
            }
            v.push((whole, false, None));
            v
        }
    };
    plans
        .iter()
        .find_map(|&(rows, with_trend, prior)| {
            let d = fitter.design(rows, with_trend, prior)?;
            Some((d, rows, with_trend.then_some(ncol_h + 1)))
        })
        .ok_or(SolveError::Undetermined { trend: trend == TrendMode::Samples })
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

    // The preliminary dwells are rows of the fine fit too (every sample counts):
    // with |Ω_h| known, a dwell at any position tells the Earth rate along the "+" SA
    // through its own SA's share of it, the component across coming from the root.
    let in_fit = |i: usize| i < p.n_fine || input.options.preliminary_in_fit;
    let wholes = whole_dwells(p);
    let whole_of = |i: usize| wholes[i].clone().expect("every dwell has blocks");
    let fine_whole: Vec<Row> = (0..p.n_fine).map(whole_of).collect();
    let whole: Vec<Row> = (0..p.alpha.len()).filter(|&i| in_fit(i)).map(whole_of).collect();
    let blocks: Vec<Row> = p.incr.iter().filter(|r| in_fit(r.dwell)).cloned().collect();
    let prior_a = deg_h_to_rad_s(input.profile.trend_deg_h_per_h) / 3600.0;
    let ncol_h = if two_d { 2 } else { 1 };
    let cross_rate = |x: f64| co * x + so * up.dot(&w_plus);
    let nwhite = arw_rad_rts(&input.profile);
    let q2 = input.pulse_rad.powi(2) / 12.0;

    let sa = p.alpha.iter().map(|&a| sa_in_body(a)).collect();
    let fitter = Fitter { sa, two_d, s_plus, w_plus, nwhite, q2, ncol_h };
    // Which fit: the scheme's own means where they determine a trend at no cost
    // (symmetric, palindromic); otherwise, in Auto, blocks inside the dwells with the
    // profile's trend as a prior (a "+ −" run learns what its samples say of the trend,
    // and its budget carries only what remains); `samples`: blocks, no prior.
    // The fine dwells alone must determine the Earth rate and the drift (a reversal):
    // the preliminary rows refine that estimate, they do not stand in for it.
    if fitter.design(&fine_whole, false, None).is_none() {
        return Err(SolveError::FineUndetermined);
    }
    let (design, rows, trend_col) =
        choose_fit(&fitter, &fine_whole, (&whole, &blocks), input.options.trend, prior_a)?;
    let mut x_cross = x_ref;
    let mut result = None;
    for _ in 0..if two_d { 1 } else { 3 } {
        let h_w = x_cross.map(cross_rate).unwrap_or(0.0);
        let pp = fitter.params(&design, rows, h_w);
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
        result = Some((heading, pp, w));
    }
    let (heading, pp, w) = result.expect("at least one iteration");
    // The prior's own column is not a measurement: its effect is the trend term.
    let gain = design.gain.columns(0, rows.len()).into_owned();
    let mut core = Core {
        heading: wrap_rad_pi(heading),
        up,
        p: pp,
        gain,
        two_d,
        trend_col,
        x_cross,
        c_white: design.c_white,
        c_quant: design.c_quant,
        rows: rows.to_vec(),
        warnings: w,
    };
    warnings.append(&mut core.warnings);
    core.warnings = warnings;
    Ok(core)
}
