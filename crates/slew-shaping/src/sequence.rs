//! [`Shaper`]: a normalised impulse sequence `Σ_i A_i δ(t − t_i)` (times sorted, first at 0,
//! amplitudes summing to 1), its convolution and its residual vibration.

use crate::{Mode, ShapingError};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use slew_command::Impulse;

/// A normalised impulse sequence: times sorted, first at 0, amplitudes summing to 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shaper {
    impulses: Vec<Impulse>,
}

impl Shaper {
    /// Builds a shaper from impulses: sorts them, merges equal times, shifts the first to t = 0
    /// and divides by the amplitude sum (the only normalisation point of the crate).
    pub fn new(mut impulses: Vec<Impulse>) -> Result<Shaper, ShapingError> {
        for (index, imp) in impulses.iter().enumerate() {
            if !(imp.time.is_finite() && imp.amplitude.is_finite() && imp.time >= 0.0) {
                return Err(ShapingError::BadImpulse { index });
            }
        }
        impulses.sort_by(|a, b| a.time.total_cmp(&b.time));
        let mut merged: Vec<Impulse> = Vec::with_capacity(impulses.len());
        for imp in impulses {
            match merged.last_mut() {
                Some(last) if (imp.time - last.time).abs() <= 1e-12 * (1.0 + imp.time) => {
                    last.amplitude += imp.amplitude;
                }
                _ => merged.push(imp),
            }
        }
        merged.retain(|i| i.amplitude != 0.0);
        let sum: f64 = merged.iter().map(|i| i.amplitude).sum();
        if merged.is_empty() || sum.abs() < 1e-12 {
            return Err(ShapingError::DegenerateShaper);
        }
        let t0 = merged[0].time;
        for imp in &mut merged {
            imp.time -= t0;
            imp.amplitude /= sum;
        }
        Ok(Shaper { impulses: merged })
    }

    /// The impulses (sorted, normalised).
    pub fn impulses(&self) -> &[Impulse] {
        &self.impulses
    }

    /// Time of the last impulse (the delay the shaper adds to a move).
    pub fn duration(&self) -> f64 {
        self.impulses.last().map_or(0.0, |i| i.time)
    }

    /// Convolution `D1(s) D2(s)` of two shapers (multi-mode shaping by convolution).
    pub fn convolve(&self, other: &Shaper) -> Shaper {
        let mut out = Vec::with_capacity(self.impulses.len() * other.impulses.len());
        for a in &self.impulses {
            for b in &other.impulses {
                out.push(Impulse {
                    time: a.time + b.time,
                    amplitude: a.amplitude * b.amplitude,
                });
            }
        }
        // Both factors are normalised, so the product is too; `new` only sorts and merges.
        Shaper::new(out).unwrap_or_else(|_| self.clone())
    }

    /// The percentage residual vibration of Singer & Seering (1990) for a mode, as a fraction of
    /// the vibration an unshaped step excites:
    /// `V = exp(-zeta w t_N) | sum_i A_i exp(zeta w t_i) exp(i w_d t_i) |`
    /// `  = | sum_i A_i exp(-p (t_i - t_N)) |`.
    pub fn residual_vibration(&self, mode: Mode) -> f64 {
        let p = mode.pole();
        let tn = self.duration();
        self.impulses
            .iter()
            .map(|i| i.amplitude * (-p * (i.time - tn)).exp())
            .sum::<Complex64>()
            .norm()
    }

    /// Largest partial sum of the amplitudes and smallest: the range a unit step takes after
    /// shaping (1 and 0..1 for the positive and unity-magnitude shapers).
    pub fn partial_sum_range(&self) -> (f64, f64) {
        let mut acc = 0.0;
        let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
        for i in &self.impulses {
            acc += i.amplitude;
            lo = lo.min(acc);
            hi = hi.max(acc);
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn imp(time: f64, amplitude: f64) -> Impulse {
        Impulse { time, amplitude }
    }

    #[test]
    fn new_sorts_merges_shifts_and_normalises() {
        let s = Shaper::new(vec![imp(1.5, 1.0), imp(0.5, 1.0), imp(1.5, 2.0)]).unwrap();
        assert_eq!(s.impulses(), &[imp(0.0, 0.25), imp(1.0, 0.75)]);
        assert_eq!(s.duration(), 1.0);
        assert_eq!(s.partial_sum_range(), (0.0, 1.0));
        let c = s.convolve(&s);
        assert_eq!(c.impulses().len(), 3);
        assert!((c.impulses().iter().map(|i| i.amplitude).sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(
            Shaper::new(vec![imp(0.0, 1.0), imp(f64::NAN, 1.0)]),
            Err(ShapingError::BadImpulse { index: 1 })
        );
        assert_eq!(
            Shaper::new(vec![imp(0.0, 1.0), imp(1.0, -1.0)]),
            Err(ShapingError::DegenerateShaper)
        );
        assert_eq!(Shaper::new(Vec::new()), Err(ShapingError::DegenerateShaper));
    }
}
