//! Insensitivity curves (sec. 5.1, Figs. 5.4-5.12): the peak residual, in percent of the move,
//! as one pole's or zero's natural frequency is scaled along its radial line in the s-plane
//! (damping ratio kept, conjugate moved with it, the non-rigid static gain kept so the move keeps
//! its size) with everything else exact; and the insensitivity width: the band of frequency ratio
//! around 1 where the residual stays under 5 %.

use crate::residual::ResidualResponse;
use crate::{AnalysisError, Designed};
use num_complex::Complex64;
use serde::Serialize;
use slew_model::{Model, Root};

/// Residual threshold of the insensitivity width, in percent.
pub const WIDTH_THRESHOLD_PERCENT: f64 = 5.0;

/// A non-rigid pole or zero (upper half-plane or real) that can be uncertain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Uncertain {
    /// "pole" or "zero"
    pub what: &'static str,
    /// index into `model.poles` / `model.zeros`
    pub index: usize,
    /// nominal value `[re, im]`
    pub nominal: [f64; 2],
    /// natural frequency in Hz
    pub hz: f64,
    /// damping ratio (1 for real roots)
    pub zeta: f64,
}

impl Uncertain {
    /// Short label such as `pole 1.55 Hz`.
    pub fn label(&self) -> String {
        if self.nominal[1] == 0.0 {
            format!("real {} {:.3} Hz", self.what, self.hz)
        } else {
            format!("{} {:.3} Hz", self.what, self.hz)
        }
    }
}

/// Every non-rigid pole and zero of the model (one entry per conjugate pair).
pub fn uncertain_roots(model: &Model) -> Vec<Uncertain> {
    let mut out = Vec::new();
    for (what, roots) in [("pole", &model.poles), ("zero", &model.zeros)] {
        for (index, r) in roots.iter().enumerate() {
            if r.is_origin() || r.value.im < 0.0 {
                continue;
            }
            let w = r.value.norm();
            out.push(Uncertain {
                what,
                index,
                nominal: [r.value.re, r.value.im],
                hz: w / (2.0 * std::f64::consts::PI),
                zeta: -r.value.re / w,
            });
        }
    }
    out
}

/// The model with one root (and its conjugate) scaled by `ratio`, static gain kept.
pub fn perturbed(model: &Model, item: &Uncertain, ratio: f64) -> Result<Model, AnalysisError> {
    let nominal = Complex64::new(item.nominal[0], item.nominal[1]);
    let scale = |roots: &[Root]| -> Vec<Root> {
        roots
            .iter()
            .map(|r| {
                if (r.value - nominal).norm() <= 1e-12 * nominal.norm()
                    || (r.value - nominal.conj()).norm() <= 1e-12 * nominal.norm()
                {
                    Root::new(r.value * ratio, r.multiplicity)
                } else {
                    *r
                }
            })
            .collect()
    };
    let (poles, zeros) = if item.what == "pole" {
        (scale(&model.poles), model.zeros.clone())
    } else {
        (model.poles.clone(), scale(&model.zeros))
    };
    Ok(Model::from_roots(poles, zeros, model.dc_gain())?)
}

/// Peak residual `max_{t >= t_end} |y(t) - dy|` in percent of `|dy|`, from the closed form.
pub fn residual_percent(model: &Model, cmd: &Designed, dy: f64) -> f64 {
    let r = ResidualResponse::new(model, &cmd.atoms(), cmd.move_time);
    100.0 * r.peak_deviation(dy, 1e-12 * dy.abs()) / dy.abs()
}

/// The band `[lo, hi]` of ratios around 1 with residual under the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Width {
    /// lower ratio
    pub lo: f64,
    /// upper ratio
    pub hi: f64,
    /// `hi - lo`
    pub width: f64,
    /// the band reaches the end of the scanned range (the width is a lower bound)
    pub open: bool,
}

/// One insensitivity curve.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    /// the uncertain root
    pub item: Uncertain,
    /// frequency ratios
    pub ratios: Vec<f64>,
    /// peak residual in percent of the move
    pub residual_percent: Vec<f64>,
    /// insensitivity width
    pub width: Width,
}

/// Ratio grid `lo..hi` with `points` points, containing 1 exactly.
pub fn ratio_grid(lo: f64, hi: f64, points: usize) -> Result<Vec<f64>, AnalysisError> {
    if !(lo > 0.0 && lo < 1.0 && hi > 1.0 && hi.is_finite() && points >= 3) {
        return Err(AnalysisError::BadRange { lo, hi, points });
    }
    let mut g: Vec<f64> = (0..points)
        .map(|i| lo + (hi - lo) * i as f64 / (points - 1) as f64)
        .collect();
    if !g.iter().any(|r| (r - 1.0).abs() < 1e-12) {
        g.push(1.0);
        g.sort_by(f64::total_cmp);
    }
    Ok(g)
}

fn width(ratios: &[f64], res: &[f64]) -> Width {
    let i1 = ratios
        .iter()
        .position(|r| (r - 1.0).abs() < 1e-12)
        .unwrap_or(0);
    let th = WIDTH_THRESHOLD_PERCENT;
    let cross = |a: usize, b: usize| {
        // linear interpolation of the crossing between grid points a (below) and b (above)
        let (ra, rb, va, vb) = (ratios[a], ratios[b], res[a], res[b]);
        ra + (rb - ra) * (th - va) / (vb - va)
    };
    let mut open = false;
    let mut hi = *ratios.last().unwrap_or(&1.0);
    match (i1..ratios.len()).find(|&i| res[i] >= th) {
        Some(i) if i > i1 => hi = cross(i - 1, i),
        Some(_) => hi = 1.0,
        None => open = true,
    }
    let mut lo = ratios[0];
    match (0..=i1).rev().find(|&i| res[i] >= th) {
        Some(i) if i < i1 => lo = cross(i + 1, i),
        Some(_) => lo = 1.0,
        None => open = true,
    }
    Width {
        lo,
        hi,
        width: hi - lo,
        open,
    }
}

/// Insensitivity curves of `cmd` for every uncertain root of `model`.
pub fn curves(
    model: &Model,
    cmd: &Designed,
    dy: f64,
    ratios: &[f64],
) -> Result<Vec<Curve>, AnalysisError> {
    uncertain_roots(model)
        .into_iter()
        .map(|item| {
            let res = ratios
                .iter()
                .map(|&r| Ok(residual_percent(&perturbed(model, &item, r)?, cmd, dy)))
                .collect::<Result<Vec<f64>, AnalysisError>>()?;
            Ok(Curve {
                item,
                width: width(ratios, &res),
                ratios: ratios.to_vec(),
                residual_percent: res,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn width_interpolates_crossings() {
        let r = [0.8, 0.9, 1.0, 1.1, 1.2];
        let v = [10.0, 4.0, 0.0, 2.0, 8.0];
        let w = width(&r, &v);
        assert!((w.lo - (0.9 - 0.1 * 1.0 / 6.0)).abs() < 1e-12);
        assert!((w.hi - 1.15).abs() < 1e-12);
        assert!(!w.open);
        let w = width(&r, &[0.0; 5]);
        assert!(w.open && (w.width - 0.4).abs() < 1e-12);
    }
}
