//! Excitation commands, for measuring a plant on purpose (`excite:chirp`, `excite:prbs`): not
//! moves (they start and end at u = 0 and leave the output where the plant takes it), but
//! commands that stay inside the actuator limits and excite the modes that identification
//! fits.
//!
//! - **Chirp** `excite:chirp[:F0:F1:SECONDS:AMPLITUDE]`: `u(t) = A w(t) sin(2 pi (f0 t +
//!   (f1 - f0) t^2 / (2 T)))` on `0 <= t <= T` (a linear sweep, instantaneous frequency `f0 +
//!   (f1 - f0) t / T`), `w` a Tukey window with 10 % cosine tapers (no jump at either end),
//!   held over [`EXCITE_PERIOD`] (the value at each sample's midpoint), then 0. `A = AMPLITUDE x
//!   min(-u_min, u_max)`. Defaults: `F0` half the slowest flexible mode's frequency, `F1` twice
//!   the fastest (0.1 and 10 Hz for a model without flexible modes), 8 s (4001 samples: the playback
//!   takes at most 4096 switches), 0.5. `F1` must stay
//!   below a quarter of the sample rate (125 Hz).
//! - **PRBS** `excite:prbs[:BIT_SECONDS:ORDER:AMPLITUDE]`: the maximal-length sequence of a
//!   Fibonacci LFSR of `ORDER` bits (2..=16, `2^ORDER - 1` bits, each held `BIT_SECONDS`)
//!   mapped to `+-A`, then 0. Defaults: 0.02 s, 7 (127 bits: 2.54 s), 0.5.
//!
//! Both need `u_min < 0 < u_max` (an excitation about u = 0).

use serde::Serialize;
use slew_command::Command;

use crate::AnalysisError;

/// The hold period of a chirp's samples (the playback's period).
pub const EXCITE_PERIOD: f64 = 0.002;

/// Fraction of each end of a chirp in its cosine taper.
const TAPER: f64 = 0.1;

/// An excitation signal; zeros are "the default" (resolved against the model and limits by
/// [`Excitation::command`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "signal", rename_all = "kebab-case")]
pub enum Excitation {
    /// linear sweep from `f0` to `f1` Hz over `seconds`, at `amplitude` of the limit
    Chirp {
        f0: f64,
        f1: f64,
        seconds: f64,
        amplitude: f64,
    },
    /// maximal-length pseudo-random binary sequence
    Prbs {
        bit: f64,
        order: u32,
        amplitude: f64,
    },
}

/// Feedback taps (1-based bit positions) of a maximal-length Fibonacci LFSR per order
/// (Xilinx XAPP052, table 3).
const TAPS: [(u32, &[u32]); 15] = [
    (2, &[2, 1]),
    (3, &[3, 2]),
    (4, &[4, 3]),
    (5, &[5, 3]),
    (6, &[6, 5]),
    (7, &[7, 6]),
    (8, &[8, 6, 5, 4]),
    (9, &[9, 5]),
    (10, &[10, 7]),
    (11, &[11, 9]),
    (12, &[12, 6, 4, 1]),
    (13, &[13, 4, 3, 1]),
    (14, &[14, 5, 3, 1]),
    (15, &[15, 14]),
    (16, &[16, 15, 13, 4]),
];

/// The `2^order - 1` bits of the maximal-length LFSR sequence of `order`, from the all-ones
/// state (`None` for an order without taps here).
pub fn prbs_bits(order: u32) -> Option<Vec<bool>> {
    let taps = TAPS.iter().find(|(o, _)| *o == order)?.1;
    let mut state: u32 = (1 << order) - 1;
    let n = (1usize << order) - 1;
    let mut bits = Vec::with_capacity(n);
    for _ in 0..n {
        bits.push(state & 1 == 1);
        let fb = taps
            .iter()
            .fold(0, |acc, t| acc ^ ((state >> (order - t)) & 1));
        state = (state >> 1) | (fb << (order - 1));
    }
    Some(bits)
}

impl Excitation {
    /// Parse the part after `excite:` (`chirp:0.5:12:20:0.5`, `prbs`, ...); `whole` is the
    /// kind as written, for the error.
    pub fn parse(arg: &str, whole: &str) -> Result<Excitation, AnalysisError> {
        let bad = || AnalysisError::BadKind(whole.to_string());
        let mut parts = arg.split(':');
        let signal = parts.next().unwrap_or("");
        let nums: Vec<f64> = parts
            .map(|p| p.trim().parse::<f64>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        if !nums.iter().all(|x| x.is_finite()) {
            return Err(bad());
        }
        let at = |i: usize, default: f64| nums.get(i).copied().unwrap_or(default);
        let fraction = |a: f64| a > 0.0 && a <= 1.0;
        match signal {
            "chirp" if nums.len() <= 4 => {
                let (f0, f1, seconds, amplitude) = (at(0, 0.0), at(1, 0.0), at(2, 8.0), at(3, 0.5));
                let ok = f0 >= 0.0
                    && f1 >= 0.0
                    && (f0 == 0.0 || f1 == 0.0 || f1 > f0)
                    && seconds > 0.0
                    && seconds <= 3600.0
                    && fraction(amplitude);
                ok.then_some(Excitation::Chirp {
                    f0,
                    f1,
                    seconds,
                    amplitude,
                })
            }
            "prbs" if nums.len() <= 3 => {
                let (bit, order, amplitude) = (at(0, 0.02), at(1, 7.0), at(2, 0.5));
                let ok = bit > 0.0
                    && bit <= 10.0
                    && order.fract() == 0.0
                    && (2.0..=16.0).contains(&order)
                    && fraction(amplitude);
                ok.then_some(Excitation::Prbs {
                    bit,
                    order: order as u32,
                    amplitude,
                })
            }
            _ => None,
        }
        .ok_or_else(bad)
    }

    /// The command for a model whose flexible mode frequencies (Hz) are `modes_hz`, inside
    /// `[u_min, u_max]`, with a note saying what it is.
    pub fn command(
        &self,
        modes_hz: &[f64],
        u_min: f64,
        u_max: f64,
    ) -> Result<(Command, f64, String), AnalysisError> {
        let not_applicable = |reason: String| AnalysisError::NotApplicable {
            kind: format!("excite:{}", self.name()),
            reason,
        };
        if !(u_min < 0.0 && u_max > 0.0) {
            return Err(not_applicable(format!(
                "an excitation about u = 0 needs u_min < 0 < u_max (limits {u_min} .. {u_max})"
            )));
        }
        let limit = (-u_min).min(u_max);
        match *self {
            Excitation::Chirp {
                f0,
                f1,
                seconds,
                amplitude,
            } => {
                let slowest = modes_hz.iter().copied().fold(f64::INFINITY, f64::min);
                let fastest = modes_hz.iter().copied().fold(0.0, f64::max);
                let f0 = if f0 > 0.0 {
                    f0
                } else if slowest.is_finite() {
                    slowest / 2.0
                } else {
                    0.1
                };
                let f1 = if f1 > 0.0 {
                    f1
                } else if fastest > 0.0 {
                    2.0 * fastest
                } else {
                    10.0
                };
                let nyquist_quarter = 0.25 / EXCITE_PERIOD;
                if !(f1 > f0 && f1 <= nyquist_quarter) {
                    return Err(not_applicable(format!(
                        "a sweep {f0} to {f1} Hz: F1 must exceed F0 and stay at or below {nyquist_quarter} Hz (a quarter of the {} Hz sample rate)",
                        1.0 / EXCITE_PERIOD
                    )));
                }
                let a = amplitude * limit;
                let n = (seconds / EXCITE_PERIOD).round().max(1.0) as usize;
                let t_end = n as f64 * EXCITE_PERIOD;
                let samples: Vec<f64> = (0..n)
                    .map(|k| {
                        let t = (k as f64 + 0.5) * EXCITE_PERIOD;
                        let phase = 2.0
                            * std::f64::consts::PI
                            * (f0 * t + (f1 - f0) * t * t / (2.0 * t_end));
                        a * tukey(t / t_end) * phase.sin()
                    })
                    .collect();
                let note = format!(
                    "linear chirp {f0:.4} to {f1:.4} Hz over {t_end} s, amplitude +-{a:.6} ({:.0} % of the limit), 10 % cosine tapers, held {EXCITE_PERIOD} s",
                    amplitude * 100.0
                );
                Ok((Command::held(&samples, EXCITE_PERIOD, 0.0), t_end, note))
            }
            Excitation::Prbs {
                bit,
                order,
                amplitude,
            } => {
                let bits = prbs_bits(order).ok_or_else(|| {
                    not_applicable(format!("no LFSR taps for order {order} (2..=16)"))
                })?;
                let a = amplitude * limit;
                let samples: Vec<f64> = bits.iter().map(|b| if *b { a } else { -a }).collect();
                let t_end = bits.len() as f64 * bit;
                let note = format!(
                    "maximal-length PRBS of order {order}: {} bits of {bit} s, +-{a:.6} ({:.0} % of the limit)",
                    bits.len(),
                    amplitude * 100.0
                );
                Ok((Command::held(&samples, bit, 0.0), t_end, note))
            }
        }
    }

    /// `chirp` or `prbs`.
    pub fn name(&self) -> &'static str {
        match self {
            Excitation::Chirp { .. } => "chirp",
            Excitation::Prbs { .. } => "prbs",
        }
    }
}

impl std::fmt::Display for Excitation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Excitation::Chirp {
                f0,
                f1,
                seconds,
                amplitude,
            } => write!(f, "chirp:{f0}:{f1}:{seconds}:{amplitude}"),
            Excitation::Prbs {
                bit,
                order,
                amplitude,
            } => write!(f, "prbs:{bit}:{order}:{amplitude}"),
        }
    }
}

/// Tukey window on `x` in [0, 1] with [`TAPER`] cosine tapers at each end.
fn tukey(x: f64) -> f64 {
    let edge = x.min(1.0 - x);
    if edge >= TAPER {
        1.0
    } else {
        0.5 * (1.0 - (std::f64::consts::PI * edge.max(0.0) / TAPER).cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prbs_is_maximal_length() {
        for order in 2..=12 {
            let bits = prbs_bits(order).unwrap();
            assert_eq!(bits.len(), (1 << order) - 1);
            // a maximal-length sequence has 2^(n-1) ones and every nonzero n-bit window once
            let ones = bits.iter().filter(|b| **b).count();
            assert_eq!(ones, 1 << (order - 1), "order {order}");
            let n = bits.len();
            let mut seen = std::collections::HashSet::new();
            for i in 0..n {
                let w: u32 =
                    (0..order as usize).fold(0, |acc, j| (acc << 1) | u32::from(bits[(i + j) % n]));
                assert!(w != 0 && seen.insert(w), "order {order}: window {w} twice");
            }
        }
        assert!(prbs_bits(17).is_none());
    }

    #[test]
    fn chirp_stays_inside_the_limits_and_starts_and_ends_at_rest() {
        let e = Excitation::parse("chirp:0.5:12:4:0.8", "excite:chirp:0.5:12:4:0.8").unwrap();
        let (c, t, _) = e.command(&[1.55], -0.035, 0.05).unwrap();
        assert!((t - 4.0).abs() < 1e-12);
        let a = 0.8 * 0.035;
        let mut peak: f64 = 0.0;
        for k in 0..2000 {
            let u = c.value_at(k as f64 * 0.002 + 0.001);
            peak = peak.max(u.abs());
            assert!(u.abs() <= a + 1e-15);
        }
        assert!(peak > 0.99 * a, "the sweep reaches its amplitude: {peak}");
        assert!(c.value_at(0.0005).abs() < 1e-4 * a);
        assert!(
            c.value_at(t + 0.1).abs() < 1e-15,
            "back to u = 0 (to the rounding of the step sum)"
        );
        // instantaneous frequency at the middle: zero crossings 2 ms apart near t = 2 s
        // (f = 0.5 + 11.5 / 2 = 6.25 Hz: a half period of 80 ms)
        let crossings: Vec<f64> = (900..1100)
            .filter(|k| {
                c.value_at(*k as f64 * 0.002 + 0.001).signum()
                    != c.value_at(*k as f64 * 0.002 + 0.003).signum()
            })
            .map(|k| k as f64 * 0.002)
            .collect();
        let half = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        assert!((half - 0.08).abs() < 0.005, "half period {half}");
    }

    #[test]
    fn bad_excitations_are_refused() {
        for bad in [
            "chirp:5:1",
            "chirp:1:2:3:4:5",
            "chirp:1:2:0",
            "chirp:1:2:3:1.5",
            "prbs:0.02:20",
            "prbs:0.02:7.5",
            "prbs:-1",
            "noise",
            "chirp:nan",
            "chirp:1:inf",
        ] {
            assert!(
                matches!(Excitation::parse(bad, bad), Err(AnalysisError::BadKind(_))),
                "{bad}"
            );
        }
        let e = Excitation::parse("chirp:1:200", "x").unwrap();
        assert!(
            e.command(&[], -1.0, 1.0).is_err(),
            "above a quarter of the sample rate"
        );
        let e = Excitation::parse("prbs", "x").unwrap();
        assert!(e.command(&[], 0.1, 1.0).is_err(), "limits not about 0");
    }
}
