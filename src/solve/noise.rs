//! The gyro noise the data show, against what the profile and the pulse weight give.

use super::*;

/// White gyro noise seen in the data relative to the profile: block rates inside
/// each fine dwell, their scatter about the dwell's mean against its expectation
/// under the profile (white noise + quantisation). Returns (√ratio of the white
/// part, degrees of freedom).
pub(super) fn noise_ratio(p: &Prepared, input: &SolveInput) -> Option<(f64, f64)> {
    let (obs, e_white, e_quant, dof) = noise_sums(p, input)?;
    Some((white_ratio(obs, e_white, e_quant), dof))
}

/// √ of the white part's variance ratio: what is seen beyond quantisation, over
/// what the profile's white noise leads one to expect.
fn white_ratio(obs: f64, e_white: f64, e_quant: f64) -> f64 {
    ((obs - e_quant) / e_white).max(0.0).sqrt()
}

/// The whole gyro noise seen (white and quantisation) over what the profile and the
/// pulse weight lead one to expect, √ of the variance ratio, and its dof; and the
/// share of quantisation in the expectation of whole-pulse 10-s blocks, whichever
/// blocks the ratio comes from: whether the counter's whole pulses could hide the
/// white noise, which is what the noise check's lower limit turns on
/// (`checks::gyro_noise`).
pub(super) fn noise_total_ratio(p: &Prepared, input: &SolveInput) -> Option<(f64, f64, f64)> {
    let (obs, e_white, e_quant, dof) = noise_sums(p, input)?;
    // Dwells too short for 10-s blocks: no lower limit.
    let share = noise_sums_of(&p.whole_incr, p.n_fine, &input.profile)
        .map_or(1.0, |(_, w, q, _)| q / (w + q));
    Some(((obs / (e_white + e_quant)).sqrt(), dof, share))
}

/// Σ(r_b − r̄)² of the block rates of the fine dwells, its expectations under white
/// noise and quantisation, and the degrees of freedom.
pub(super) fn noise_sums(p: &Prepared, input: &SolveInput) -> Option<(f64, f64, f64, f64)> {
    noise_sums_of(&p.noise_incr, p.n_fine, &input.profile)
}

/// The gyro noise of one dwell read so far against its profile: (√ratio of the
/// white part, degrees of freedom), as `noise_ratio` judges the fine dwells. The
/// stop rule balances a scheme's dwells with it while the first one runs.
pub fn dwell_noise_ratio(
    d: &Dwell,
    pulse_rad: f64,
    profile: &Profile,
    block_s: f64,
) -> Option<(f64, f64)> {
    if d.gyro.len() < 2 {
        return None;
    }
    let mut incr = vec![];
    let pulse = Pulse { q: pulse_rad, nwhite: arw_rad_rts(profile) };
    noise_blocks_of(d, 0, block_s, pulse, &mut incr);
    let (obs, e_white, e_quant, dof) = noise_sums_of(&incr, 1, profile)?;
    Some((white_ratio(obs, e_white, e_quant), dof))
}

fn noise_sums_of(incr: &[Incr], n_fine: usize, profile: &Profile) -> Option<(f64, f64, f64, f64)> {
    let nw = arw_rad_rts(profile);
    let (mut obs, mut e_white, mut e_quant, mut dof) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n_fine {
        let blocks: Vec<&Incr> = incr.iter().filter(|r| r.dwell == i).collect();
        let k = blocks.len();
        if k < 3 {
            continue;
        }
        let rates: Vec<f64> = blocks.iter().map(|b| b.dy / (b.t_b - b.t_a)).collect();
        let mean_w: f64 = blocks.iter().map(|b| b.dy).sum::<f64>()
            / blocks.iter().map(|b| b.t_b - b.t_a).sum::<f64>();
        obs += rates.iter().map(|r| (r - mean_w).powi(2)).sum::<f64>();
        // Expectations of Σ(r_b − r̄)² under white noise and under quantisation of
        // the block boundaries, with r̄ the dwell's mean rate: tr(M C_r M ᵀ).
        let dts: Vec<f64> = blocks.iter().map(|b| b.t_b - b.t_a).collect();
        let tot: f64 = dts.iter().sum();
        // The reading variance of boundary b (0..=k): the blocks are contiguous.
        let var = |b: usize| if b == 0 { blocks[0].qa } else { blocks[b - 1].qb };
        for (j, dt) in dts.iter().enumerate() {
            // White: Var(r_j − r̄) = N²/dt − N²/T.
            e_white += nw * nw * (1.0 / dt - 1.0 / tot);
            // Quantisation: r_j − r̄ = (e_{j+1} − e_j)/dt − (e_K − e_0)/T, each
            // boundary's error independent with its own variance.
            let (first, last) = (j == 0, j + 1 == k);
            let c0 = 1.0 / tot - if first { 1.0 / dt } else { 0.0 };
            let ck = if last { 1.0 / dt } else { 0.0 } - 1.0 / tot;
            e_quant += var(0) * c0 * c0 + var(k) * ck * ck;
            if !first {
                e_quant += var(j) / (dt * dt);
            }
            if !last {
                e_quant += var(j + 1) / (dt * dt);
            }
        }
        dof += (k - 1) as f64;
    }
    if dof < 2.0 || e_white <= 0.0 {
        return None;
    }
    Some((obs, e_white, e_quant, dof))
}
