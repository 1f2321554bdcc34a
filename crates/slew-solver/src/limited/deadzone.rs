//! The PMP test of a bang-off-bang command: the switching function with the fuel budget's
//! dead zone.
//!
//! With the multipliers (λ, ν) of the KKT point ([`super::kkt`]), perturbing w by δw on a
//! short interval at τ changes the shortest arrival time by `ε (δw g(τ) + ν δ|w|)`, with the
//! switching function in the coordinates of the constraint rows
//!
//! ```text
//! g(τ) = Σ_i λ_i f_i'(τ),   f_i(τ) = part of τ^m e^{pτ}   (the rows of eq. 3.16)
//! ```
//!
//! (R_i = Σ_k L_k ∫_{τ_{k+1}}^{τ_k} f_i'(s) ds). The command is optimal only if w minimizes
//! `w g(τ) + ν|w|` over [w_min, w_max] at every τ: w_max where g < −ν, w_min where g > ν,
//! 0 where |g| < ν (the dead zone; ν = 0 without a fuel budget: bang-bang). Newton imposes
//! g = ∓ν only at the switches; this test checks the sign everywhere in between, on a grid
//! of at least 50 points per period of the fastest pole and 32 per segment.

use super::kkt::Exact;
use crate::constraints::Equations;

/// Ok when the levels are the pointwise minimizers; else where they are not.
pub(crate) fn verify(eq: &Equations, cand: &Exact, nu: f64) -> Result<(), String> {
    let g = |tau: f64| -> f64 {
        eq.rows
            .iter()
            .enumerate()
            .map(|(i, _)| cand.lambda[i] * eq.row_derivatives(i, tau)[1])
            .sum()
    };
    let fastest = eq.rows.iter().map(|r| r.pole.norm()).fold(0.0f64, f64::max);
    let t_n = cand.tau[0];
    let n = cand.levels.len();
    let mut samples: Vec<(usize, f64, f64)> = Vec::new(); // (segment, τ, g)
    for k in 0..n {
        let (hi, lo) = (cand.tau[k], cand.tau[k + 1]);
        let d = hi - lo;
        let per_period = if fastest > 0.0 {
            (50.0 * d * fastest / (2.0 * std::f64::consts::PI)).ceil() as usize
        } else {
            0
        };
        let count = per_period.clamp(32, 20_000);
        for s in 1..count {
            let tau = lo + d * s as f64 / count as f64;
            samples.push((k, tau, g(tau)));
        }
    }
    let scale = samples.iter().fold(nu.abs(), |m, s| m.max(s.2.abs()));
    let tol = 1e-6 * scale;
    for &(k, tau, gv) in &samples {
        let level = cand.levels[k];
        let margin = if level > 0.0 {
            -(gv + nu)
        } else if level < 0.0 {
            gv - nu
        } else {
            nu - gv.abs()
        };
        if margin < -tol {
            return Err(format!(
                "at t = {:.6} s the level {level} is not the pointwise best (switching function {gv:.4e}, dead zone ±{nu:.4e})",
                t_n - tau
            ));
        }
    }
    Ok(())
}
