//! The shaper table: every kind is one row of [`ShaperKind`] with typed parameters and a pure
//! design function returning a [`Shaper`] normalised once (amplitudes sum to 1, first impulse at
//! t = 0, times sorted).
//!
//! Closed forms (K = exp(-zeta*pi/sqrt(1-zeta^2)), T_d the damped period):
//!
//! | kind | amplitudes (before normalisation) | times / T_d | source |
//! |---|---|---|---|
//! | ZV | 1, K | 0, 1/2 | Singer & Seering 1990 |
//! | ZVD | 1, 2K, K^2 | 0, 1/2, 1 | Singer & Seering 1990 |
//! | ZVDD | 1, 3K, 3K^2, K^3 | 0, 1/2, 1, 3/2 | Singhose et al. 1994 |
//! | EI(V) | (1+V)/4, (1-V)K/2, (1+V)K^2/4 | 0, 1/2, 1 | Singhose, Seering & Singer 1994 |
//! | EI2(V) | a1, (1/2-a1)K, (1/2-a1)K^2, a1 K^3 | 0, 1/2, 1, 3/2 | Singhose et al. 1997 |
//! | EI3(V) | a1, (1-V)K/4, ((1+V)/2-2a1)K^2, (1-V)K^3/4, a1 K^4 | 0 .. 2 step 1/2 | Singhose et al. 1997 |
//! | UM-ZV | 1, -1, 1 | 0, 1/6, 1/3 (undamped) | Singhose, Seering & Singer 1997 |
//! | UM-ZVD | 1, -1, 1, -1, 1 | 0, .08945, .36613, .64281, .73226 (undamped) | same |
//!
//! with `a1 = (3X^2 + 2X + 3V^2)/(16X)`, `X = (V^2 (sqrt(1-V^2)+1))^(1/3)` for EI2 and
//! `a1 = (1 + 3V + 2 sqrt(2V(V+1)))/16` for EI3. The EI family's damped forms use the
//! amplitude correction `a_i K^i` (Klipper, Singhose); for EI and EI3, whose residual at the
//! design frequency is Vtol, the tolerance parameter inside `a_i` is re-solved so that the damped
//! residual there is exactly Vtol (EI2 is exactly zero there for any zeta).
//! The unity-magnitude shapers are defined by their constraint equations, solved exactly for
//! the damped mode by Newton's method with continuation in zeta from the undamped times:
//! `sum_i A_i t_i^j exp(-p t_i) = 0` for `j = 0` (UM-ZV) or `j = 0, 1` (UM-ZVD).

use crate::{newton, underdamped, Mode, Shaper, ShapingError};
use nalgebra::DVector;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use slew_command::Impulse;

/// The row of the shaper table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ShaperKind {
    /// zero vibration
    Zv,
    /// zero vibration and derivative
    Zvd,
    /// zero vibration, first and second derivative
    Zvdd,
    /// extra insensitive: residual `vtol` at the design frequency, zero slope there
    Ei {
        /// vibration tolerance (fraction, e.g. 0.05)
        vtol: f64,
    },
    /// two-hump extra insensitive
    Ei2 {
        /// vibration tolerance
        vtol: f64,
    },
    /// three-hump extra insensitive
    Ei3 {
        /// vibration tolerance
        vtol: f64,
    },
    /// negative unity-magnitude zero-vibration shaper
    UmZv,
    /// negative unity-magnitude zero-vibration-and-derivative shaper
    UmZvd,
}

/// Default vibration tolerance of the EI family (5 %).
pub const DEFAULT_VTOL: f64 = 0.05;

impl ShaperKind {
    /// The kind's short name (`zv`, `zvd`, `zvdd`, `ei`, `ei2`, `ei3`, `um-zv`, `um-zvd`).
    pub fn name(&self) -> &'static str {
        match self {
            ShaperKind::Zv => "zv",
            ShaperKind::Zvd => "zvd",
            ShaperKind::Zvdd => "zvdd",
            ShaperKind::Ei { .. } => "ei",
            ShaperKind::Ei2 { .. } => "ei2",
            ShaperKind::Ei3 { .. } => "ei3",
            ShaperKind::UmZv => "um-zv",
            ShaperKind::UmZvd => "um-zvd",
        }
    }

    /// For the zero-vibration family: how many derivatives of the residual vanish plus one
    /// (ZV 1, ZVD 2, ZVDD 3), i.e. the multiplicity of the shaper's zeros at the mode's poles.
    pub fn cancellation_order(&self) -> Option<usize> {
        match self {
            ShaperKind::Zv | ShaperKind::UmZv => Some(1),
            ShaperKind::Zvd | ShaperKind::UmZvd => Some(2),
            ShaperKind::Zvdd => Some(3),
            _ => None,
        }
    }

    /// Designs the shaper of this kind for one mode (see the module table).
    pub fn design(&self, mode: Mode) -> Result<Shaper, ShapingError> {
        underdamped(mode)?;
        let k = mode.k();
        let td = mode.damped_period();
        let half = |n: usize| (0..n).map(|i| i as f64 * td / 2.0).collect::<Vec<_>>();
        let powers = |a: &[f64]| {
            a.iter()
                .enumerate()
                .map(|(i, ai)| ai * k.powi(i as i32))
                .collect::<Vec<_>>()
        };
        let (amps, times) = match *self {
            ShaperKind::Zv => (powers(&[1.0, 1.0]), half(2)),
            ShaperKind::Zvd => (powers(&[1.0, 2.0, 1.0]), half(3)),
            ShaperKind::Zvdd => (powers(&[1.0, 3.0, 3.0, 1.0]), half(4)),
            ShaperKind::Ei { vtol } => {
                check_vtol(vtol)?;
                let ei = |v: f64| [(1.0 + v) / 4.0, (1.0 - v) / 2.0, (1.0 + v) / 4.0];
                let v = damped_tolerance(mode, vtol, &|v| powers(&ei(v)), &half(3));
                (powers(&ei(v)), half(3))
            }
            ShaperKind::Ei2 { vtol } => {
                check_vtol(vtol)?;
                let v2 = vtol * vtol;
                let x = (v2 * ((1.0 - v2).sqrt() + 1.0)).cbrt();
                let a1 = (3.0 * x * x + 2.0 * x + 3.0 * v2) / (16.0 * x);
                (powers(&[a1, 0.5 - a1, 0.5 - a1, a1]), half(4))
            }
            ShaperKind::Ei3 { vtol } => {
                check_vtol(vtol)?;
                let ei3 = |v: f64| {
                    let a1 = (1.0 + 3.0 * v + 2.0 * (2.0 * v * (v + 1.0)).sqrt()) / 16.0;
                    let a2 = (1.0 - v) / 4.0;
                    let a3 = (1.0 + v) / 2.0 - 2.0 * a1;
                    [a1, a2, a3, a2, a1]
                };
                let v = damped_tolerance(mode, vtol, &|v| powers(&ei3(v)), &half(5));
                (powers(&ei3(v)), half(5))
            }
            ShaperKind::UmZv => {
                let t = unity_magnitude(mode, &[1.0 / 6.0, 1.0 / 3.0], 1, "um-zv")?;
                (vec![1.0, -1.0, 1.0], t)
            }
            ShaperKind::UmZvd => {
                let t = unity_magnitude(mode, &[0.08945, 0.36613, 0.64281, 0.73226], 2, "um-zvd")?;
                (vec![1.0, -1.0, 1.0, -1.0, 1.0], t)
            }
        };
        Shaper::new(
            times
                .into_iter()
                .zip(amps)
                .map(|(time, amplitude)| Impulse { time, amplitude })
                .collect(),
        )
    }
}

/// For a damped mode the corrected amplitudes `a_i(V) K^i` leave a residual
/// `K^(N-1) V / sum_i a_i(V) K^i` at the design frequency instead of `V`; this re-solves the
/// tolerance parameter `V` (secant iteration) so the residual equals `vtol` exactly. For EI this
/// is the closed form `V = vtol (1+K)^2/4 / (K^2 - vtol (1-K)^2/4)`.
fn damped_tolerance(
    mode: Mode,
    vtol: f64,
    amplitudes: &dyn Fn(f64) -> Vec<f64>,
    times: &[f64],
) -> f64 {
    if mode.zeta == 0.0 {
        return vtol;
    }
    let residual = |v: f64| {
        let imps = times
            .iter()
            .zip(amplitudes(v))
            .map(|(&time, amplitude)| Impulse { time, amplitude })
            .collect();
        Shaper::new(imps).map_or(f64::NAN, |s| s.residual_vibration(mode)) - vtol
    };
    let (mut x0, mut x1) = (vtol, (vtol * 1.1).min(0.5 * (1.0 + vtol)));
    let (mut f0, mut f1) = (residual(x0), residual(x1));
    for _ in 0..50 {
        if !(f1.is_finite() && f0.is_finite()) || f1 == f0 || f1.abs() < 1e-15 {
            break;
        }
        let x2 = (x1 - f1 * (x1 - x0) / (f1 - f0)).clamp(1e-9, 1.0 - 1e-9);
        (x0, f0) = (x1, f1);
        x1 = x2;
        f1 = residual(x1);
    }
    if f1.is_finite() && f1.abs() < 1e-12 {
        x1
    } else {
        vtol
    }
}

fn check_vtol(v: f64) -> Result<(), ShapingError> {
    if v.is_finite() && v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        Err(ShapingError::BadTolerance(v))
    }
}

/// Solves the unity-magnitude constraint equations `sum_i (-1)^i t_i^j exp(-p t_i) = 0`,
/// `j < order` (real and imaginary parts), for the times `t_1..` with `t_0 = 0`, by Newton's
/// method with continuation in zeta from the published undamped solution `undamped * T`.
fn unity_magnitude(
    mode: Mode,
    undamped: &[f64],
    order: usize,
    kind: &'static str,
) -> Result<Vec<f64>, ShapingError> {
    let period = 1.0 / mode.hz;
    // Work in units of the undamped period so the unknowns are O(1).
    let mut x = DVector::from_iterator(undamped.len(), undamped.iter().copied());
    let steps = if mode.zeta == 0.0 { 1 } else { 20 };
    for s in 1..=steps {
        let zeta = mode.zeta * s as f64 / steps as f64;
        let p = Mode { hz: 1.0, zeta }.pole();
        let f = |t: &DVector<f64>| {
            let mut out = DVector::zeros(2 * order);
            for j in 0..order {
                let mut acc = if j == 0 {
                    Complex64::new(1.0, 0.0)
                } else {
                    Complex64::new(0.0, 0.0)
                };
                for (i, ti) in t.iter().enumerate() {
                    let sign = if i % 2 == 0 { -1.0 } else { 1.0 };
                    acc += sign * ti.powi(j as i32) * (-p * *ti).exp();
                }
                out[2 * j] = acc.re;
                out[2 * j + 1] = acc.im;
            }
            out
        };
        x = newton::solve(&f, x, 1e-13).ok_or(ShapingError::NoShaperSolution { kind, zeta })?;
        let increasing = x.iter().zip(x.iter().skip(1)).all(|(a, b)| b > a) && x[0] > 0.0;
        if !increasing {
            return Err(ShapingError::NoShaperSolution { kind, zeta });
        }
    }
    let mut times = vec![0.0];
    times.extend(x.iter().map(|t| t * period));
    Ok(times)
}

/// One shaper for several modes by convolving the single-mode shapers of the same kind.
pub fn convolved(kind: ShaperKind, modes: &[Mode]) -> Result<Shaper, ShapingError> {
    let mut iter = modes.iter();
    let first = iter.next().ok_or(ShapingError::NoModes)?;
    let mut acc = kind.design(*first)?;
    for m in iter {
        acc = acc.convolve(&kind.design(*m)?);
    }
    Ok(acc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} vs {b}");
    }

    fn check(shaper: &Shaper, amps: &[f64], times: &[f64]) {
        let imp = shaper.impulses();
        assert_eq!(imp.len(), amps.len());
        let s: f64 = amps.iter().sum();
        for (i, (a, t)) in amps.iter().zip(times).enumerate() {
            assert_close(imp[i].amplitude, a / s, 1e-12);
            assert_close(imp[i].time, *t, 1e-12);
        }
    }

    #[test]
    fn zv_zvd_undamped_closed_forms() {
        let m = Mode::new(2.0, 0.0);
        check(
            &ShaperKind::Zv.design(m).unwrap(),
            &[0.5, 0.5],
            &[0.0, 0.25],
        );
        check(
            &ShaperKind::Zvd.design(m).unwrap(),
            &[0.25, 0.5, 0.25],
            &[0.0, 0.25, 0.5],
        );
        for kind in [ShaperKind::Zv, ShaperKind::Zvd, ShaperKind::Zvdd] {
            assert!(kind.design(m).unwrap().residual_vibration(m) < 1e-12);
        }
    }

    #[test]
    fn zv_zvd_damped_closed_forms() {
        let m = Mode::new(1.3, 0.1);
        let k = (-0.1 * std::f64::consts::PI / (1.0_f64 - 0.01).sqrt()).exp();
        let td = 1.0 / (1.3 * (1.0_f64 - 0.01).sqrt());
        check(
            &ShaperKind::Zv.design(m).unwrap(),
            &[1.0, k],
            &[0.0, td / 2.0],
        );
        check(
            &ShaperKind::Zvd.design(m).unwrap(),
            &[1.0, 2.0 * k, k * k],
            &[0.0, td / 2.0, td],
        );
        for kind in [ShaperKind::Zv, ShaperKind::Zvd, ShaperKind::Zvdd] {
            assert!(kind.design(m).unwrap().residual_vibration(m) < 1e-12);
        }
    }

    #[test]
    fn ei_undamped_hits_vtol_with_zero_slope() {
        let m = Mode::new(1.0, 0.0);
        let v = 0.05;
        let s = ShaperKind::Ei { vtol: v }.design(m).unwrap();
        check(
            &s,
            &[(1.0 + v) / 4.0, (1.0 - v) / 2.0, (1.0 + v) / 4.0],
            &[0.0, 0.5, 1.0],
        );
        assert_close(s.residual_vibration(m), v, 1e-12);
        let h = 1e-5;
        let slope = (s.residual_vibration(m.scaled(1.0 + h))
            - s.residual_vibration(m.scaled(1.0 - h)))
            / (2.0 * h);
        assert!(slope.abs() < 1e-6, "slope {slope}");
    }

    #[test]
    fn ei_damped_closed_form() {
        let m = Mode::new(0.7, 0.05);
        let (k, td, vtol) = (m.k(), m.damped_period(), 0.1);
        let s = ShaperKind::Ei { vtol }.design(m).unwrap();
        let v = vtol * (1.0 + k).powi(2) / 4.0 / (k * k - vtol * (1.0 - k).powi(2) / 4.0);
        check(
            &s,
            &[
                (1.0 + v) / 4.0,
                (1.0 - v) / 2.0 * k,
                (1.0 + v) / 4.0 * k * k,
            ],
            &[0.0, td / 2.0, td],
        );
        assert_close(s.residual_vibration(m), vtol, 1e-12);
        let s3 = ShaperKind::Ei3 { vtol }.design(m).unwrap();
        assert_close(s3.residual_vibration(m), vtol, 1e-12);
        let s2 = ShaperKind::Ei2 { vtol }.design(m).unwrap();
        assert!(s2.residual_vibration(m) < 1e-12);
    }

    /// Width of the frequency-ratio band around 1 where the residual stays <= vtol.
    fn band(s: &Shaper, m: Mode, vtol: f64) -> (f64, f64) {
        let v = |r: f64| s.residual_vibration(m.scaled(r));
        let mut lo = 1.0;
        while lo > 0.2 && v(lo - 1e-4) <= vtol + 1e-12 {
            lo -= 1e-4;
        }
        let mut hi = 1.0;
        while hi < 2.0 && v(hi + 1e-4) <= vtol + 1e-12 {
            hi += 1e-4;
        }
        (lo, hi)
    }

    #[test]
    fn multi_hump_ei_widths_and_humps() {
        let m = Mode::new(1.0, 0.0);
        let v = 0.05;
        let mut last = 0.0;
        for (kind, width) in [
            (ShaperKind::Zv, None),
            (ShaperKind::Zvd, None),
            (ShaperKind::Ei { vtol: v }, None),
            (ShaperKind::Ei2 { vtol: v }, Some(0.724)),
            (ShaperKind::Ei3 { vtol: v }, Some(0.962)),
        ] {
            let s = kind.design(m).unwrap();
            let (lo, hi) = band(&s, m, v);
            assert!(hi - lo > last, "{} not wider", kind.name());
            last = hi - lo;
            if let Some(w) = width {
                assert!(
                    (hi - lo - w).abs() < 2e-3,
                    "{} width {}",
                    kind.name(),
                    hi - lo
                );
                let hump = (0..=1000)
                    .map(|i| s.residual_vibration(m.scaled(lo + (hi - lo) * i as f64 / 1000.0)))
                    .fold(0.0, f64::max);
                assert!(
                    hump <= v + 1e-9 && hump > v - 1e-4,
                    "{} hump {hump}",
                    kind.name()
                );
            }
        }
    }

    #[test]
    fn unity_magnitude_undamped_and_damped() {
        let m = Mode::new(1.0, 0.0);
        let s = ShaperKind::UmZv.design(m).unwrap();
        check(&s, &[1.0, -1.0, 1.0], &[0.0, 1.0 / 6.0, 1.0 / 3.0]);
        let d = Mode::new(1.0, 0.1);
        for kind in [ShaperKind::UmZv, ShaperKind::UmZvd] {
            let s = kind.design(d).unwrap();
            assert!(s.residual_vibration(d) < 1e-10, "{}", kind.name());
            let (lo, hi) = s.partial_sum_range();
            assert_close(lo, 0.0, 1e-12);
            assert_close(hi, 1.0, 1e-12);
        }
    }

    #[test]
    fn convolution_cancels_both_modes() {
        let modes = [Mode::new(1.0, 0.02), Mode::new(3.7, 0.1)];
        let s = convolved(ShaperKind::Zvd, &modes).unwrap();
        for m in modes {
            assert!(s.residual_vibration(m) < 1e-12);
        }
        let sum: f64 = s.impulses().iter().map(|i| i.amplitude).sum();
        assert_close(sum, 1.0, 1e-14);
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert_eq!(
            ShaperKind::Zv.design(Mode::new(1.0, 1.0)),
            Err(ShapingError::BadDamping(1.0))
        );
        let m = Mode::new(1.0, 0.0);
        assert_eq!(
            ShaperKind::Ei { vtol: 0.0 }.design(m),
            Err(ShapingError::BadTolerance(0.0))
        );
    }
}
