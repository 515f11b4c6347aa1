//! Allan variance of a gyro's cumulative angle, and the fit of its noise terms
//! (IEEE Std 952-1997 Annex C, IEEE Std 1554-2005).
//!
//! Pure computation on plain numbers: angle samples in rad at a fixed period in s.
//! Rates out are rad/s; the `…_deg_h` helpers convert for people.
//!
//! The overlapping Allan variance of a rate whose integral is sampled as
//! θ₀, θ₁, … at period τ₀, at cluster time τ = m·τ₀, is
//! σ²(τ) = Σₖ (θₖ₊₂ₘ − 2θₖ₊ₘ + θₖ)² / (2τ²(N − 2m)), k = 0 … N − 2m − 1.
//! Several segments (one per platform position) pool their sums: each has its own
//! constant Earth rate, which the second difference removes.
//!
//! Its confidence uses the simple equivalent degrees of freedom of IEEE 952 Annex C,
//! ν = K − 1 for K = N/m non-overlapping clusters (the percentage error
//! 1/√(2(K − 1))). The overlapping estimator has more degrees of freedom than that
//! for most noise types, so the intervals are conservative.

use serde::Serialize;

/// One cluster time of an Allan deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AllanPoint {
    /// Cluster time τ, s.
    pub tau_s: f64,
    /// Allan deviation σ(τ), rad/s.
    pub adev_rad_s: f64,
    /// Lower end of its p = 0.9 interval (two-sided), rad/s.
    pub lo_rad_s: f64,
    /// Upper end of its p = 0.9 interval, rad/s.
    pub hi_rad_s: f64,
    /// Equivalent degrees of freedom of σ²(τ).
    pub edf: f64,
}

/// Standard normal quantile of 0.95 (the two-sided p = 0.9 interval's ends): the
/// budget's p90 factor.
const Z95: f64 = crate::solve::P90_FACTOR;
/// Standard normal quantile of 0.975 (the two-sided p = 0.95 interval's ends).
const Z975: f64 = 1.959_963_984_540_054;

/// The p-quantile of χ²(ν) by Wilson and Hilferty's cube-root normal approximation
/// (relative error below 1 % from ν = 3), for z the standard normal quantile of p.
fn chi2_quantile(nu: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * nu);
    (nu * (1.0 - a + z * a.sqrt()).powi(3)).max(1e-12)
}

/// Cluster sizes m for a record of `n` angle samples: every m = 1 … 9, then about
/// ten per decade, while at least four non-overlapping clusters remain (ν ≥ 3).
pub fn cluster_sizes(n: usize) -> Vec<usize> {
    let max = n.saturating_sub(1) / 4;
    let mut ms = vec![];
    let mut x = 1.0f64;
    while (x as usize) <= max {
        let m = x as usize;
        if ms.last() != Some(&m) {
            ms.push(m);
        }
        x = if x < 10.0 { x + 1.0 } else { x * 10f64.powf(0.1) };
    }
    ms
}

/// The overlapping Allan deviation pooled over `segments` (each the cumulative angle,
/// rad, at period `tau0_s`), at the cluster sizes that the longest segment allows.
/// Segments too short for a cluster size do not count at it. Time and memory are
/// linear in the samples for each cluster size.
pub fn allan(segments: &[&[f64]], tau0_s: f64) -> Vec<AllanPoint> {
    let longest = segments.iter().map(|s| s.len()).max().unwrap_or(0);
    let mut out = vec![];
    for m in cluster_sizes(longest) {
        let (mut sum, mut count, mut edf) = (0.0f64, 0usize, 0.0f64);
        for s in segments {
            let n = s.len();
            if n < 4 * m + 1 {
                continue;
            }
            // Sum in chunks: a day at 100 Hz is 8.6 M terms of very different sizes.
            let mut part = 0.0f64;
            for k in 0..n - 2 * m {
                let d = s[k + 2 * m] - 2.0 * s[k + m] + s[k];
                part += d * d;
            }
            sum += part;
            count += n - 2 * m;
            edf += ((n - 1) / m) as f64 - 1.0;
        }
        if count == 0 || edf < 1.0 {
            continue;
        }
        let tau = m as f64 * tau0_s;
        let var = sum / (2.0 * tau * tau * count as f64);
        out.push(AllanPoint {
            tau_s: tau,
            adev_rad_s: var.sqrt(),
            lo_rad_s: (var * edf / chi2_quantile(edf, Z95)).sqrt(),
            hi_rad_s: (var * edf / chi2_quantile(edf, -Z95)).sqrt(),
            edf,
        });
    }
    out
}

/// The noise terms of IEEE Std 952 Annex C, each with the Allan variance it adds:
/// σ²(τ) = 3Q²/τ² + N²/τ + (2 ln 2/π)B² + K²τ/3 + R²τ²/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseTerm {
    /// Angle quantisation noise Q, rad.
    Quantisation,
    /// Angle random walk N, rad/√s.
    AngleRandomWalk,
    /// Bias instability B, rad/s.
    BiasInstability,
    /// Rate random walk K, rad/s/√s.
    RateRandomWalk,
    /// Rate ramp R, rad/s².
    RateRamp,
}

/// The five terms in order.
pub const TERMS: [NoiseTerm; 5] = [
    NoiseTerm::Quantisation,
    NoiseTerm::AngleRandomWalk,
    NoiseTerm::BiasInstability,
    NoiseTerm::RateRandomWalk,
    NoiseTerm::RateRamp,
];

impl NoiseTerm {
    /// σ²(τ) per unit of the coefficient squared.
    pub fn basis(self, tau: f64) -> f64 {
        match self {
            NoiseTerm::Quantisation => 3.0 / (tau * tau),
            NoiseTerm::AngleRandomWalk => 1.0 / tau,
            NoiseTerm::BiasInstability => 2.0 * std::f64::consts::LN_2 / std::f64::consts::PI,
            NoiseTerm::RateRandomWalk => tau / 3.0,
            NoiseTerm::RateRamp => tau * tau / 2.0,
        }
    }

    /// The slope of σ(τ) on a log–log plot.
    pub fn slope(self) -> f64 {
        match self {
            NoiseTerm::Quantisation => -1.0,
            NoiseTerm::AngleRandomWalk => -0.5,
            NoiseTerm::BiasInstability => 0.0,
            NoiseTerm::RateRandomWalk => 0.5,
            NoiseTerm::RateRamp => 1.0,
        }
    }

    /// Name in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            NoiseTerm::Quantisation => "quantisation",
            NoiseTerm::AngleRandomWalk => "angle_random_walk",
            NoiseTerm::BiasInstability => "bias_instability",
            NoiseTerm::RateRandomWalk => "rate_random_walk",
            NoiseTerm::RateRamp => "rate_ramp",
        }
    }

    /// The unit people quote the term in, and the factor from SI to it.
    pub fn display_unit(self) -> (&'static str, f64) {
        let deg_h = 180.0 / std::f64::consts::PI * 3600.0; // rad/s → °/h
        match self {
            NoiseTerm::Quantisation => ("arcsec", 180.0 / std::f64::consts::PI * 3600.0),
            NoiseTerm::AngleRandomWalk => ("deg/sqrt(h)", 180.0 / std::f64::consts::PI * 60.0),
            NoiseTerm::BiasInstability => ("deg/h", deg_h),
            NoiseTerm::RateRandomWalk => ("deg/h/sqrt(h)", deg_h * 60.0),
            NoiseTerm::RateRamp => ("deg/h/h", deg_h * 3600.0),
        }
    }
}

/// One fitted term.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FittedTerm {
    /// Which.
    pub term: NoiseTerm,
    /// Its coefficient in SI (Q rad, N rad/√s, B rad/s, K rad/s/√s, R rad/s²);
    /// 0 where the fit found none.
    pub value: f64,
    /// Half-width of its p = 0.95 interval, same unit: the value is within
    /// `value ± uncertainty` (clamped at 0) with p ≈ 0.95.
    pub uncertainty: f64,
}

/// A fit of the noise terms to an Allan deviation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseFit {
    /// Every term, in the order of [`TERMS`].
    pub terms: Vec<FittedTerm>,
    /// χ² of the fit per degree of freedom (≈ 1 for a model that fits, with the
    /// points' correlation making it smaller).
    pub chi2_per_dof: f64,
}

impl NoiseFit {
    /// One term.
    pub fn get(&self, t: NoiseTerm) -> FittedTerm {
        self.terms[TERMS.iter().position(|x| *x == t).expect("a term")]
    }

    /// The fitted σ(τ), rad/s.
    pub fn adev_at(&self, tau: f64) -> f64 {
        self.terms.iter().map(|t| t.value * t.value * t.term.basis(tau)).sum::<f64>().sqrt()
    }
}

/// The shortest cluster time the fit uses, s.
pub const FIT_MIN_TAU_S: f64 = 1.0;

/// Relative error of σ²(τ) that the model is allowed at any τ, whatever the
/// points' degrees of freedom.
pub const MODEL_FLOOR: f64 = 0.05;

/// How much the neighbouring cluster times of an overlapping Allan deviation repeat
/// each other: the fit's covariance, computed as if the points were independent, is
/// scaled by the number of points per factor of two in τ (adjacent octaves of the
/// overlapping estimator are the independent unit of information).
fn points_per_octave(points: &[AllanPoint]) -> f64 {
    if points.len() < 2 {
        return 1.0;
    }
    let span = (points.last().unwrap().tau_s / points[0].tau_s).log2();
    (points.len() as f64 / span.max(1.0)).max(1.0)
}

/// Fit the five terms of [`NoiseTerm`] to the Allan variance by weighted least
/// squares (each σ²(τ) weighted by ν/(2σ⁴), its inverse variance), every coefficient
/// squared non-negative: the best of the fits over every subset of terms whose
/// coefficients all come out positive (32 small solves, exact where Lawson–Hanson
/// would iterate). `only` restricts the terms tried.
pub fn fit_terms(points: &[AllanPoint], only: &[NoiseTerm]) -> Option<NoiseFit> {
    use nalgebra::{DMatrix, DVector};
    // A counter read as whole pulses is white phase noise only where a cluster holds
    // many pulses: below FIT_MIN_TAU_S successive quantisation errors are correlated
    // (at 2 pulses/s, 10-ms samples mostly repeat the same fraction), and the model
    // would mistake that for the other terms.
    let points: Vec<AllanPoint> =
        points.iter().filter(|p| p.tau_s >= FIT_MIN_TAU_S).copied().collect();
    let points = points.as_slice();
    let n = points.len();
    if n < 2 {
        return None;
    }
    let rows = |sel: &[NoiseTerm]| {
        let mut a = DMatrix::zeros(n, sel.len());
        let mut y = DVector::zeros(n);
        for (i, p) in points.iter().enumerate() {
            let v = p.adev_rad_s * p.adev_rad_s;
            // Weighted by the point's own variance, relative: var(σ²) = σ⁴·2/ν, and
            // a floor of MODEL_FLOOR² for what the five-term model cannot follow
            // (a pulse counter's quantisation is not exactly white phase noise at a
            // few samples; without the floor the millions of degrees of freedom at
            // the shortest τ would decide every term).
            let w = 1.0 / (v * (2.0 / p.edf + MODEL_FLOOR * MODEL_FLOOR).sqrt());
            for (j, t) in sel.iter().enumerate() {
                a[(i, j)] = t.basis(p.tau_s) * w;
            }
            y[i] = v * w;
        }
        (a, y)
    };
    // (χ², the terms, their coefficients, the inverse normal matrix).
    type Best = (f64, Vec<NoiseTerm>, DVector<f64>, DMatrix<f64>);
    let mut best: Option<Best> = None;
    for mask in 1u32..32 {
        let sel: Vec<NoiseTerm> =
            TERMS.iter().enumerate().filter(|(j, _)| mask >> j & 1 == 1).map(|x| *x.1).collect();
        if sel.iter().any(|t| !only.contains(t)) || sel.len() >= n {
            continue;
        }
        let (a, y) = rows(&sel);
        let ata = a.transpose() * &a;
        let Some(inv) = ata.clone().try_inverse() else { continue };
        let c = &inv * (a.transpose() * &y);
        if c.iter().any(|x| x.is_nan() || *x <= 0.0) {
            continue;
        }
        let r = &a * &c - &y;
        let chi2 = r.dot(&r);
        if best.as_ref().is_none_or(|b| chi2 < b.0) {
            best = Some((chi2, sel, c, inv));
        }
    }
    let (chi2, sel, c, inv) = best?;
    let dof = (n - sel.len()) as f64;
    let inflate = points_per_octave(points);
    let terms = TERMS
        .iter()
        .map(|&t| match sel.iter().position(|s| *s == t) {
            Some(j) => {
                let v = c[j];
                // σ of c = v² scaled; δ(√v) = δv/(2√v), at p = 0.95 (1.96σ).
                let sd = (inv[(j, j)] * inflate).sqrt();
                let value = v.sqrt();
                let unc = Z975 * sd / (2.0 * value);
                // Where the interval reaches 0 the first-order form fails: the
                // upper end is then √(v + 1.96 sd).
                let unc = if Z975 * sd >= v { (v + Z975 * sd).sqrt() - value } else { unc };
                FittedTerm { term: t, value, uncertainty: unc }
            }
            None => {
                // Not in the best fit: bounded by what the points allow it to add.
                let bound = points
                    .iter()
                    .map(|p| {
                        let v = p.hi_rad_s * p.hi_rad_s;
                        (v / t.basis(p.tau_s)).sqrt()
                    })
                    .fold(f64::INFINITY, f64::min);
                FittedTerm { term: t, value: 0.0, uncertainty: bound }
            }
        })
        .collect();
    Some(NoiseFit { terms, chi2_per_dof: chi2 / dof.max(1.0) })
}

#[cfg(all(test, feature = "sim"))]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// A cumulative angle at period `tau0` with white rate noise `n` (rad/√s), rate
    /// random walk `k` (rad/s/√s) and ramp `r` (rad/s²), from `seed`.
    fn series(len: usize, tau0: f64, n: f64, k: f64, r: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut th = 0.0;
        let mut bias = 0.0;
        let mut out = Vec::with_capacity(len);
        for i in 0..len {
            out.push(th);
            let t = i as f64 * tau0;
            let w: f64 = StandardNormal.sample(&mut rng);
            let b: f64 = StandardNormal.sample(&mut rng);
            th += (bias + r * t) * tau0 + n * tau0.sqrt() * w;
            bias += k * tau0.sqrt() * b;
        }
        out
    }

    #[test]
    fn white_rate_noise_has_slope_minus_half_and_its_level() {
        let n = 1e-5;
        let s = series(200_000, 0.01, n, 0.0, 0.0, 3);
        let a = allan(&[&s], 0.01);
        for p in &a {
            let want = n / p.tau_s.sqrt();
            assert!(p.lo_rad_s <= p.adev_rad_s && p.adev_rad_s <= p.hi_rad_s);
            // Inside a generous 3-interval band at every τ.
            let half = (p.hi_rad_s / p.lo_rad_s).ln();
            assert!((p.adev_rad_s / want).ln().abs() < 1.5 * half + 0.02, "τ {}", p.tau_s);
        }
        let f = fit_terms(&a, &TERMS).unwrap();
        let got = f.get(NoiseTerm::AngleRandomWalk);
        // One seed: within twice its p = 0.95 half-width (the 10-seed test below
        // counts how often it falls within once).
        assert!((got.value - n).abs() <= 2.0 * got.uncertainty, "{got:?}");
        assert!(got.uncertainty < 0.1 * n, "{got:?}");
    }

    #[test]
    fn the_fit_separates_white_noise_a_walk_and_a_ramp() {
        let (n, k, r) = (1e-5, 3e-8, 2e-10);
        let mut inside = [0; 3];
        for seed in 0..10 {
            let s = series(400_000, 0.05, n, k, r, seed);
            let a = allan(&[&s[..200_000], &s[200_000..]], 0.05);
            let f = fit_terms(&a, &TERMS).unwrap();
            for (i, (t, want)) in [
                (NoiseTerm::AngleRandomWalk, n),
                (NoiseTerm::RateRandomWalk, k),
                (NoiseTerm::RateRamp, r),
            ]
            .into_iter()
            .enumerate()
            {
                let g = f.get(t);
                if (g.value - want).abs() <= g.uncertainty {
                    inside[i] += 1;
                }
            }
        }
        assert!(inside.iter().all(|&c| c >= 9), "{inside:?} of 10 within their interval");
    }

    #[test]
    fn cluster_sizes_leave_four_clusters() {
        let ms = cluster_sizes(1001);
        assert_eq!(&ms[..9], &[1, 2, 3, 4, 5, 6, 7, 8, 9]);
        assert!(*ms.last().unwrap() <= 250);
        assert!(ms.windows(2).all(|w| w[0] < w[1]));
        assert!(cluster_sizes(3).is_empty());
    }
}
