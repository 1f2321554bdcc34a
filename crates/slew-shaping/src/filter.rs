//! A shaper as a causal filter on a setpoint stream sampled at a fixed period `h`:
//! `y[k] = sum_i A_i x(k h - t_i)`.
//!
//! [`DelayMode::Rounded`] rounds every delay to the nearest sample (`x[k - round(t_i/h)]`; the
//! amplitudes still sum to 1, so steady state is exact, but residual vibration grows with the
//! rounding error). [`DelayMode::Interpolated`] interpolates linearly between the two neighbouring
//! samples, `(1-f) x[k-n] + f x[k-n-1]` with `t_i/h = n + f`, which is exact for ramps and keeps
//! the effective impulse centroid at `t_i`.

use crate::{Shaper, ShapingError};

/// How fractional delays are realised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DelayMode {
    /// nearest sample
    Rounded,
    /// linear interpolation between neighbouring samples
    Interpolated,
}

/// Causal FIR filter realising a shaper at a fixed period.
#[derive(Debug, Clone)]
pub struct ShaperFilter {
    /// (sample delay, weight) pairs
    taps: Vec<(usize, f64)>,
    buffer: Vec<f64>,
    head: usize,
    period: f64,
}

impl ShaperFilter {
    /// Builds the filter; the history starts at 0 (use [`ShaperFilter::reset`] to start at rest
    /// elsewhere).
    pub fn new(shaper: &Shaper, period: f64, mode: DelayMode) -> Result<Self, ShapingError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(ShapingError::BadDuration {
                what: "filter period",
                value: period,
            });
        }
        let mut taps: Vec<(usize, f64)> = Vec::new();
        let mut add = |d: usize, w: f64| match taps.iter_mut().find(|(k, _)| *k == d) {
            Some(t) => t.1 += w,
            None => taps.push((d, w)),
        };
        for imp in shaper.impulses() {
            let x = imp.time / period;
            match mode {
                DelayMode::Rounded => add(x.round() as usize, imp.amplitude),
                DelayMode::Interpolated => {
                    let n = x.floor();
                    let f = x - n;
                    add(n as usize, (1.0 - f) * imp.amplitude);
                    if f > 0.0 {
                        add(n as usize + 1, f * imp.amplitude);
                    }
                }
            }
        }
        let len = taps.iter().map(|t| t.0).max().unwrap_or(0) + 1;
        Ok(ShaperFilter {
            taps,
            buffer: vec![0.0; len],
            head: 0,
            period,
        })
    }

    /// Filters one sample: stores `x[k]` and returns `y[k]`, computed as
    /// `x[k] + sum_d w_d (x[k-d] - x[k])`: equal to `sum_d w_d x[k-d]` (the weights sum to 1)
    /// and exactly `x[k]` once the history is constant, so a held input gives a held output
    /// bit for bit (what a servo fed by a forward controller must get).
    pub fn push(&mut self, sample: f64) -> f64 {
        let len = self.buffer.len();
        self.head = (self.head + 1) % len;
        self.buffer[self.head] = sample;
        sample
            + self
                .taps
                .iter()
                .map(|(d, w)| w * (self.buffer[(self.head + len - d) % len] - sample))
                .sum::<f64>()
    }

    /// Fills the history with `value` (the filter is then at rest at `value`).
    pub fn reset(&mut self, value: f64) {
        self.buffer.iter_mut().for_each(|b| *b = value);
    }

    /// Longest delay in seconds.
    pub fn delay(&self) -> f64 {
        (self.buffer.len() - 1) as f64 * self.period
    }

    /// The sampling period.
    pub fn period(&self) -> f64 {
        self.period
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{convolved, Mode, ShaperKind};

    /// ZVD for the four MACE modes, convolved (weights that do not sum to 1 exactly in f64).
    fn convolved_zvd() -> Shaper {
        let modes = [(1.55, 0.04), (3.86, 0.22), (4.03, 0.46), (7.43, 0.03)];
        let modes: Vec<Mode> = modes.iter().map(|&(hz, z)| Mode::new(hz, z)).collect();
        convolved(ShaperKind::Zvd, &modes).unwrap()
    }

    #[test]
    fn rounded_filter_on_exact_grid_equals_shaped_step() {
        // 2 Hz undamped ZVD: impulses at 0, 0.25, 0.5 s, on a 1 ms grid exactly.
        let s = ShaperKind::Zvd.design(Mode::new(2.0, 0.0)).unwrap();
        let mut f = ShaperFilter::new(&s, 1e-3, DelayMode::Rounded).unwrap();
        let out: Vec<f64> = (0..600).map(|_| f.push(1.0)).collect();
        assert!((out[0] - 0.25).abs() < 1e-12);
        assert!((out[249] - 0.25).abs() < 1e-12);
        assert!((out[250] - 0.75).abs() < 1e-12);
        assert!((out[599] - 1.0).abs() < 1e-12);
        assert!((f.delay() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn interpolated_filter_keeps_gain_and_centroid() {
        let s = ShaperKind::Zv.design(Mode::new(3.3, 0.05)).unwrap();
        let h = 2e-3;
        let mut f = ShaperFilter::new(&s, h, DelayMode::Interpolated).unwrap();
        // A ramp input is delayed by exactly the shaper centroid sum A_i t_i.
        let centroid: f64 = s.impulses().iter().map(|i| i.amplitude * i.time).sum();
        let mut last = 0.0;
        for k in 0..1000 {
            last = f.push(k as f64 * h);
        }
        assert!((last - (999.0 * h - centroid)).abs() < 1e-12);
        f.reset(2.0);
        assert!((f.push(2.0) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn held_input_gives_exactly_the_held_output() {
        let s = convolved_zvd();
        let mut f = ShaperFilter::new(&s, 2e-3, DelayMode::Interpolated).unwrap();
        let x = 0.017_453_292_519_943_295;
        let out: Vec<f64> = (0..2000).map(|_| f.push(x)).collect();
        let settled = (f.delay() / 2e-3).ceil() as usize;
        assert!(out[..settled].iter().any(|y| *y != x));
        assert!(
            out[settled..].iter().all(|y| *y == x),
            "bit for bit once the history is x"
        );
    }
}
