//! The output-error fit: poles by Levenberg-Marquardt, everything else by linear least
//! squares inside it (variable projection), modes added one at a time from a frequency grid,
//! the order chosen by the Bayesian information criterion.
//!
//! For poles `θ` (per mode `ln ω`, `ln ζ`: both stay positive) the model is linear in `β`
//! ([`crate::model`]), so the residual of the fit is `r(θ) = y - X(θ) β(θ)` with
//! `β(θ) = argmin |y - X(θ) β|` (Golub & Pereyra's variable projection): Levenberg-Marquardt
//! (the `levenberg-marquardt` crate, a port of MINPACK's lmder) minimises `|r(θ)|²` over the
//! few pole parameters only, with a forward-difference Jacobian of `r(θ)`.
//!
//! **Start** (why not equation error: an ARX fit of sampled data is biased by noise, damping
//! off by 3x in NOTES.md's trial): mode k is added at the point of a grid (60 frequencies,
//! log-spaced over the band, times ζ ∈ {0.02, 0.1, 0.3}) that minimises the projected residual
//! with the k - 1 modes found so far, then all k are refined. The feedthrough's delay `f` (0 or
//! 1 sample) is chosen on the first mode by the smaller residual.
//!
//! **Input shift**: the pairing of positions with setpoints ([`crate::data`]) trusts the
//! stamps; a recording whose setpoints carry receive times (rosbags writes publish time = log
//! time) pairs each position with a setpoint one or more samples late. The model fitted at
//! the chosen order is refined with the input shifted by each of [`SHIFTS`] samples (`u_k`
//! replaced by `u_(k-s)`: `s > 0` the plant responds later, `s < 0` earlier than the stamps
//! say); if one fits better than unshifted (by more than 0.1 %), the whole search is run
//! again on that shift, and the shift is reported.
//!
//! **Order**: `BIC(n) = M ln(RSS_n / M) + P_n ln M` (M samples, P_n parameters; RSS floored at
//! `1e-20 Σ (y - ȳ)²`, the precision of exact data); without a
//! given order the smallest BIC up to the largest order tried wins (the search stops after two
//! orders in a row that do not improve it). Then the all-pole structure with those poles
//! (refined again) replaces the modal sum if its BIC is lower: zeros are kept only when the
//! data need them.
//!
//! **Standard errors**: `cov = s² (JᵀJ)⁻¹` over all parameters (`θ` and `β`), `J` the
//! Jacobian of `y - X(θ) β` at the optimum, `s² = RSS / (M - P)`: valid for white measurement
//! noise and a model of the right structure (optimistic otherwise).

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector};
use nalgebra_lm as na34;

use crate::data::Samples;
use crate::model::{regressors, Structure};
use crate::IdentifyError;

/// Settings of a fit.
#[derive(Clone, Debug)]
pub struct FitOptions {
    /// The number of modes; `None`: chosen by BIC up to `max_modes`.
    pub modes: Option<usize>,
    pub max_modes: usize,
    /// The band searched for modes (Hz); `None`: from 2 / duration to a tenth of the sample
    /// rate (at most 50 Hz).
    pub band_hz: Option<(f64, f64)>,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            modes: None,
            max_modes: 8,
            band_hz: None,
        }
    }
}

/// One fitted model.
#[derive(Clone, Debug)]
pub struct Fit {
    pub structure: Structure,
    /// `(ω, ζ)` per mode, sorted by frequency.
    pub modes: Vec<(f64, f64)>,
    /// The linear parameters (order of [`crate::model::regressors`]).
    pub beta: Vec<f64>,
    /// The feedthrough's delay in samples.
    pub delay: usize,
    /// The input's shift in samples (module doc; 0 when the stamps are right).
    pub input_shift: isize,
    pub rss: f64,
    pub samples: usize,
    /// Covariance of `(ln ω_1, ln ζ_1, .., β..)`, if `JᵀJ` was invertible.
    pub cov: Option<DMatrix<f64>>,
}

impl Fit {
    /// Free parameters.
    pub fn params(&self) -> usize {
        2 * self.modes.len() + self.structure.linear_params(self.modes.len())
    }

    /// The Bayesian information criterion (module doc), the residual floored at `floor` (the
    /// data's own precision: below it a better fit is rounding, not signal).
    pub fn bic(&self, floor: f64) -> f64 {
        let m = self.samples as f64;
        m * (self.rss.max(floor).max(f64::MIN_POSITIVE) / m).ln() + self.params() as f64 * m.ln()
    }
}

/// The orders tried: order, BIC, residual RMS.
pub type OrderTrial = (usize, f64, f64);

/// The input shifts tried (samples; module doc).
pub const SHIFTS: [isize; 5] = [-2, -1, 1, 2, 3];

/// `s` with the input shifted by `shift` samples: `u_k <- u_(k - shift)`, the first (last)
/// setpoint repeated where the shift reaches outside the window.
pub fn shifted(s: &Samples, shift: isize) -> Samples {
    let n = s.u.len() as isize;
    let u = (0..n)
        .map(|k| s.u[(k - shift).clamp(0, n - 1) as usize])
        .collect();
    Samples { u, ..s.clone() }
}

/// Fit the samples (module doc); the chosen fit and the trials of the order search.
pub fn fit(s: &Samples, o: &FitOptions) -> Result<(Fit, Vec<OrderTrial>), IdentifyError> {
    let (f0, trials0) = fit_at(s, o)?;
    let mut best = (0, f0.rss);
    for shift in SHIFTS {
        if let Ok(r) = refine(&shifted(s, shift), f0.structure, &f0.modes, f0.delay) {
            if r.rss < 0.999 * best.1 {
                best = (shift, r.rss);
            }
        }
    }
    if best.0 == 0 {
        return Ok((f0, trials0));
    }
    tracing::info!(
        "the input shifted by {} samples fits better ({:.3e} vs {:.3e}): the search runs again on it",
        best.0,
        best.1,
        f0.rss
    );
    let (mut f, trials) = fit_at(&shifted(s, best.0), o)?;
    f.input_shift = best.0;
    Ok((f, trials))
}

/// [`fit`] at the stamps' pairing (no input shift).
fn fit_at(s: &Samples, o: &FitOptions) -> Result<(Fit, Vec<OrderTrial>), IdentifyError> {
    let (lo, hi) = o.band_hz.unwrap_or_else(|| {
        let nyq_tenth = 0.1 / s.dt;
        ((2.0 / s.duration()).max(0.01), nyq_tenth.min(50.0))
    });
    if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi) {
        return Err(IdentifyError::Data(format!(
            "band {lo}..{hi} Hz: expected 0 < low < high (the window is {:.3} s at {:.3} ms)",
            s.duration(),
            s.dt * 1e3
        )));
    }
    let max = o.modes.unwrap_or(o.max_modes).max(1);
    let grid: Vec<f64> = (0..60)
        .map(|i| 2.0 * std::f64::consts::PI * lo * (hi / lo).powf(f64::from(i) / 59.0))
        .collect();
    // the feedthrough's delay, on the best single mode of each
    let mut best: Option<Fit> = None;
    for delay in [0, 1] {
        let f = add_mode(s, &[], &grid, delay)?;
        if best.as_ref().is_none_or(|b| f.rss < b.rss) {
            best = Some(f);
        }
    }
    let mut current = best.ok_or_else(|| IdentifyError::Fit("no single-mode fit".into()))?;
    // exact data (a simulation without noise) fit to rounding: RSS below (1e-10 RMS(y))^2 M
    // counts as that, so that the penalty, not rounding, decides between orders
    let ym = s.y.iter().sum::<f64>() / s.y.len() as f64;
    let floor = 1e-20 * s.y.iter().map(|y| (y - ym).powi(2)).sum::<f64>();
    let bic = |f: &Fit| f.bic(floor);
    let mut trials = vec![(1, bic(&current), rms(&current))];
    let mut chosen = current.clone();
    let mut worse = 0;
    for n in 2..=max {
        let next = match add_mode(s, &current.modes, &grid, current.delay) {
            Ok(f) => f,
            Err(e) if o.modes.is_none() => {
                tracing::info!("order {n}: {e}; the search stops at {}", n - 1);
                break;
            }
            Err(e) => return Err(e),
        };
        trials.push((n, bic(&next), rms(&next)));
        current = next;
        if o.modes.is_some() || bic(&current) < bic(&chosen) {
            chosen = current.clone();
            worse = 0;
        } else {
            worse += 1;
            if worse == 2 {
                break;
            }
        }
    }
    // zeros only if the data need them
    if let Ok(all_pole) = refine(s, Structure::AllPole, &chosen.modes, chosen.delay) {
        if bic(&all_pole) < bic(&chosen) {
            chosen = all_pole;
        }
    }
    chosen.cov = covariance(s, &chosen);
    Ok((chosen, trials))
}

fn rms(f: &Fit) -> f64 {
    (f.rss / f.samples as f64).sqrt()
}

/// The best mode of the grid added to `modes`, then all refined.
fn add_mode(
    s: &Samples,
    modes: &[(f64, f64)],
    grid: &[f64],
    delay: usize,
) -> Result<Fit, IdentifyError> {
    let mut start: Option<(f64, (f64, f64))> = None;
    for &w in grid {
        if modes.iter().any(|&(m, _)| (w / m - 1.0).abs() < 0.05) {
            continue;
        }
        for z in [0.02, 0.1, 0.3] {
            let mut trial = modes.to_vec();
            trial.push((w, z));
            if let Some((_, rss)) = project(s, Structure::ModalSum, &trial, delay) {
                if start.is_none_or(|b| rss < b.0) {
                    start = Some((rss, (w, z)));
                }
            }
        }
    }
    let (_, m) =
        start.ok_or_else(|| IdentifyError::Fit("no start on the frequency grid".into()))?;
    let mut trial = modes.to_vec();
    trial.push(m);
    refine(s, Structure::ModalSum, &trial, delay)
}

/// `β(θ)` and the residual sum of squares for fixed poles.
fn project(
    s: &Samples,
    st: Structure,
    modes: &[(f64, f64)],
    delay: usize,
) -> Option<(Vec<f64>, f64)> {
    let x = regressors(st, modes, &s.u, s.dt, delay)?;
    let y = DVector::from_column_slice(&s.y);
    let beta = least_squares(&x, &y)?;
    let r = &y - &x * &beta;
    Some((beta.as_slice().to_vec(), r.norm_squared()))
}

/// `argmin |y - X β|`: Householder QR (columns scaled to unit norm), or the SVD's
/// minimum-norm solution when `R` is (numerically) singular.
fn least_squares(x: &DMatrix<f64>, y: &DVector<f64>) -> Option<DVector<f64>> {
    let norms: Vec<f64> = x.column_iter().map(|c| c.norm()).collect();
    if norms.iter().all(|&n| n.is_finite() && n > 0.0) {
        let mut xs = x.clone();
        for (p, n) in norms.iter().enumerate() {
            xs.column_mut(p).scale_mut(1.0 / n);
        }
        let (q, r) = xs.qr().unpack();
        let dmax = r.diagonal().amax();
        if r.diagonal().iter().all(|d| d.abs() > 1e-12 * dmax) {
            let mut b = r.solve_upper_triangular(&(q.transpose() * y))?;
            for (p, n) in norms.iter().enumerate() {
                b[p] /= n;
            }
            return b.iter().all(|v| v.is_finite()).then_some(b);
        }
    }
    slew_model::linalg::lstsq(x.clone(), y, 1e-13)
}

/// The projected residual as a Levenberg-Marquardt problem over `(ln ω_i, ln ζ_i)`.
struct Projected<'a> {
    s: &'a Samples,
    structure: Structure,
    delay: usize,
    theta: na34::DVector<f64>,
}

impl Projected<'_> {
    fn modes(theta: &[f64]) -> Vec<(f64, f64)> {
        theta.chunks(2).map(|c| (c[0].exp(), c[1].exp())).collect()
    }

    fn residual_at(&self, theta: &[f64]) -> Option<DVector<f64>> {
        let x = regressors(
            self.structure,
            &Self::modes(theta),
            &self.s.u,
            self.s.dt,
            self.delay,
        )?;
        let y = DVector::from_column_slice(&self.s.y);
        let beta = least_squares(&x, &y)?;
        Some(&y - &x * &beta)
    }
}

impl LeastSquaresProblem<f64, na34::Dyn, na34::Dyn> for Projected<'_> {
    type ResidualStorage = na34::storage::Owned<f64, na34::Dyn>;
    type JacobianStorage = na34::storage::Owned<f64, na34::Dyn, na34::Dyn>;
    type ParameterStorage = na34::storage::Owned<f64, na34::Dyn>;

    fn set_params(&mut self, x: &na34::DVector<f64>) {
        self.theta.copy_from(x);
    }

    fn params(&self) -> na34::DVector<f64> {
        self.theta.clone()
    }

    fn residuals(&self) -> Option<na34::DVector<f64>> {
        let r = self.residual_at(self.theta.as_slice())?;
        Some(na34::DVector::from_column_slice(r.as_slice()))
    }

    fn jacobian(&self) -> Option<na34::DMatrix<f64>> {
        let theta = self.theta.as_slice().to_vec();
        let r0 = self.residual_at(&theta)?;
        let mut j = na34::DMatrix::zeros(r0.len(), theta.len());
        for p in 0..theta.len() {
            let h = 1e-6;
            let mut t = theta.clone();
            t[p] += h;
            let r = self.residual_at(&t)?;
            for k in 0..r0.len() {
                j[(k, p)] = (r[k] - r0[k]) / h;
            }
        }
        Some(j)
    }
}

/// Refine the poles of `modes` for structure `st` (module doc).
fn refine(
    s: &Samples,
    st: Structure,
    modes: &[(f64, f64)],
    delay: usize,
) -> Result<Fit, IdentifyError> {
    let theta: Vec<f64> = modes.iter().flat_map(|&(w, z)| [w.ln(), z.ln()]).collect();
    let problem = Projected {
        s,
        structure: st,
        delay,
        theta: na34::DVector::from_vec(theta),
    };
    let (problem, report) = LevenbergMarquardt::new()
        .with_patience(200)
        .minimize(problem);
    if report.termination.was_usage_issue() {
        return Err(IdentifyError::Fit(format!(
            "Levenberg-Marquardt: {:?}",
            report.termination
        )));
    }
    let mut modes = Projected::modes(problem.theta.as_slice());
    modes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (beta, rss) = project(s, st, &modes, delay).ok_or_else(|| {
        IdentifyError::Fit("the refined poles give no least-squares solution".into())
    })?;
    Ok(Fit {
        structure: st,
        modes,
        beta,
        delay,
        input_shift: 0,
        rss,
        samples: s.y.len(),
        cov: None,
    })
}

/// `s² (JᵀJ)⁻¹` over `(θ, β)` at the fit (module doc); `None` if singular.
fn covariance(s: &Samples, f: &Fit) -> Option<DMatrix<f64>> {
    let theta: Vec<f64> = f
        .modes
        .iter()
        .flat_map(|&(w, z)| [w.ln(), z.ln()])
        .collect();
    let beta = DVector::from_column_slice(&f.beta);
    let model = |t: &[f64]| -> Option<DVector<f64>> {
        let x = regressors(f.structure, &Projected::modes(t), &s.u, s.dt, f.delay)?;
        Some(&x * &beta)
    };
    let x = regressors(f.structure, &f.modes, &s.u, s.dt, f.delay)?;
    let y0 = model(&theta)?;
    let (m, nt, nb) = (s.y.len(), theta.len(), f.beta.len());
    let mut j = DMatrix::zeros(m, nt + nb);
    for p in 0..nt {
        let h = 1e-6;
        let mut t = theta.clone();
        t[p] += h;
        let y = model(&t)?;
        j.set_column(p, &((y - &y0) / h));
    }
    for p in 0..nb {
        j.set_column(nt + p, &x.column(p));
    }
    let dof = m.checked_sub(nt + nb).filter(|&d| d > 0)? as f64;
    let s2 = f.rss / dof;
    // columns scaled to unit norm (the parameters' scales differ by many decades)
    let norms: Vec<f64> = j.column_iter().map(|c| c.norm()).collect();
    if norms.iter().any(|&n| !(n.is_finite() && n > 0.0)) {
        return None;
    }
    for (p, n) in norms.iter().enumerate() {
        j.column_mut(p).scale_mut(1.0 / n);
    }
    let jtj = j.transpose() * j;
    let inv = slew_model::linalg::svd(jtj, true, true)?
        .pseudo_inverse(1e-14)
        .ok()?;
    let cov = DMatrix::from_fn(nt + nb, nt + nb, |a, b| {
        inv[(a, b)] * s2 / (norms[a] * norms[b])
    });
    cov.iter().all(|v| v.is_finite()).then_some(cov)
}
