//! The [`Command`] type, its constructors and its evaluator `u(t)`.

use serde::{Deserialize, Serialize};

use crate::{CommandError, Impulse, PolyPiece, Step, TailTerm};

/// A command of any kind, in the form of eq. 3.1 plus polynomial pieces:
///
/// `u(t) = Σ_j a_j 1(t − t_j) + Σ_k P_k(t − s_k)·[s_k <= t < e_k]
///        + 1(t − t_n) Σ_i c_i τ^{p_i}/p_i! e^{z_i τ}`,  `τ = t − t_n`.
///
/// The steps are the pulse train (a time-optimal command, a shaped or sampled one), the pieces
/// a smooth move, the tail the solver's terms at the zeros, starting at `tail_start` (t_n).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    /// steps `a_j 1(t − t_j)`, by non-decreasing time
    pub steps: Vec<Step>,
    /// polynomial pieces
    #[serde(default)]
    pub pieces: Vec<PolyPiece>,
    /// tail terms (conjugate pairs both listed)
    #[serde(default)]
    pub tail: Vec<TailTerm>,
    /// where the tail starts: t_n, the end of the pulse train (not written when 0, as for a
    /// command without a tail)
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tail_start: f64,
}

fn is_zero(t: &f64) -> bool {
    *t == 0.0
}

impl Command {
    /// A command from steps, sorted by time here, steps at equal times (to 1e-12 relative)
    /// merged and steps of height below 1e-14 dropped.
    pub fn from_steps(mut steps: Vec<Step>) -> Command {
        steps.sort_by(|a, b| a.time.total_cmp(&b.time));
        let mut merged: Vec<Step> = Vec::with_capacity(steps.len());
        for s in steps {
            match merged.last_mut() {
                Some(l) if (s.time - l.time).abs() <= 1e-12 * (1.0 + s.time.abs()) => {
                    l.amplitude += s.amplitude;
                }
                _ => merged.push(s),
            }
        }
        merged.retain(|s| s.amplitude.abs() > 1e-14);
        Command {
            steps: merged,
            ..Command::default()
        }
    }

    /// The zero-order hold of `samples`, sample k on `[k period, (k+1) period)`, then `last`
    /// for good: steps of `samples[k] - samples[k-1]` at `k period` (the sampled and the
    /// excitation kinds).
    pub fn held(samples: &[f64], period: f64, last: f64) -> Command {
        let mut prev = 0.0;
        let steps = samples
            .iter()
            .chain(std::iter::once(&last))
            .enumerate()
            .map(|(k, u)| {
                let s = Step {
                    time: k as f64 * period,
                    amplitude: u - prev,
                };
                prev = *u;
                s
            })
            .collect();
        Command::from_steps(steps)
    }

    /// A plain step of height `u_final` at `t = 0` (the "step" command kind).
    pub fn step(u_final: f64) -> Command {
        Command {
            steps: vec![Step {
                time: 0.0,
                amplitude: u_final,
            }],
            ..Command::default()
        }
    }

    /// `u(t)` of eq. 3.1 (0 before the first step; a step takes effect at its time, the tail
    /// from `tail_start` on).
    pub fn value_at(&self, t: f64) -> f64 {
        let mut u = 0.0;
        for s in &self.steps {
            if t >= s.time {
                u += s.amplitude;
            }
        }
        if !self.pieces.is_empty() {
            u += self.pieces.iter().map(|p| p.value_at(t)).sum::<f64>();
        }
        if !self.tail.is_empty() && t >= self.tail_start {
            u += self.tail_at(t - self.tail_start);
        }
        u
    }

    /// The value as `t → ∞`: the sum of the steps (pieces end, the tail decays).
    pub fn final_value(&self) -> f64 {
        self.steps.iter().map(|s| s.amplitude).sum()
    }

    /// When the pulse train and the pieces end (and the tail, if any, starts): after this the
    /// command is constant but for the decaying tail. 0 for an empty command.
    pub fn end_time(&self) -> f64 {
        let s = self.steps.iter().map(|s| s.time).fold(0.0, f64::max);
        let e = self.pieces.iter().map(|p| p.end).fold(s, f64::max);
        if self.tail.is_empty() {
            e
        } else {
            e.max(self.tail_start)
        }
    }

    /// Number of switches (steps).
    pub fn switches(&self) -> usize {
        self.steps.len()
    }

    /// The command filtered by an impulse sequence: `Σ_i A_i u(t − t_i)` (steps merged as in
    /// [`Command::from_steps`]). A tail starts at one time, t_n, so a delayed copy per impulse
    /// cannot be written in this form: a command with a tail is refused.
    pub fn shaped(&self, impulses: &[Impulse]) -> Result<Command, CommandError> {
        if !self.tail.is_empty() {
            return Err(CommandError::TailNotShapeable);
        }
        let mut steps = Vec::new();
        let mut pieces = Vec::new();
        for imp in impulses {
            steps.extend(self.steps.iter().map(|s| Step {
                time: s.time + imp.time,
                amplitude: s.amplitude * imp.amplitude,
            }));
            pieces.extend(self.pieces.iter().map(|p| PolyPiece {
                start: p.start + imp.time,
                end: p.end + imp.time,
                coefficients: p.coefficients.iter().map(|c| c * imp.amplitude).collect(),
            }));
        }
        let mut c = Command::from_steps(steps);
        c.pieces = pieces;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(v: &[(f64, f64)]) -> Vec<Step> {
        v.iter()
            .map(|&(time, amplitude)| Step { time, amplitude })
            .collect()
    }

    #[test]
    fn from_steps_sorts_merges_and_drops() {
        let c = Command::from_steps(steps(&[(0.5, 1.0), (0.0, 2.0), (0.5, -1.0), (0.2, 1.0)]));
        assert_eq!(c.steps, steps(&[(0.0, 2.0), (0.2, 1.0)]));
        assert_eq!(c.final_value(), 3.0);
        assert_eq!(c.end_time(), 0.2);
        assert_eq!(c.switches(), 2);
        let s = Command::step(0.5);
        assert_eq!(
            (s.value_at(0.0), s.end_time(), s.final_value()),
            (0.5, 0.0, 0.5)
        );
    }

    #[test]
    fn steps_pieces_and_tail_add_up() {
        let mut c = Command::from_steps(steps(&[(0.0, 1.0), (1.0, -1.0)]));
        c.pieces.push(PolyPiece {
            start: 0.5,
            end: 1.5,
            coefficients: vec![0.0, 2.0],
        });
        c.tail.push(TailTerm {
            zero: [-1.0, 0.0],
            coefficient: [0.5, 0.0],
            power: 0,
        });
        c.tail_start = 1.0;
        assert_eq!(c.value_at(-0.1), 0.0);
        assert_eq!(c.value_at(0.0), 1.0);
        assert!((c.value_at(0.75) - 1.5).abs() < 1e-15);
        // at t_n: the steps cancel, the piece is 1, the tail 0.5
        assert!((c.value_at(1.0) - 1.5).abs() < 1e-15);
        assert!((c.value_at(2.0) - 0.5 * (-1.0f64).exp()).abs() < 1e-15);
        assert_eq!(c.end_time(), 1.5);
    }

    #[test]
    fn shaping_convolves_steps_and_pieces() {
        let mut c = Command::from_steps(steps(&[(0.0, 1.0)]));
        c.pieces.push(PolyPiece {
            start: 0.0,
            end: 1.0,
            coefficients: vec![1.0],
        });
        let s = c
            .shaped(&[
                Impulse {
                    time: 0.0,
                    amplitude: 0.5,
                },
                Impulse {
                    time: 0.5,
                    amplitude: 0.5,
                },
            ])
            .unwrap();
        assert_eq!(s.steps, steps(&[(0.0, 0.5), (0.5, 0.5)]));
        assert_eq!(s.pieces.len(), 2);
        assert_eq!(s.value_at(0.75), 2.0);
        assert_eq!(s.value_at(1.2), 1.5);
        c.tail.push(TailTerm {
            zero: [-1.0, 0.0],
            coefficient: [1.0, 0.0],
            power: 0,
        });
        assert_eq!(c.shaped(&[]), Err(CommandError::TailNotShapeable));
    }

    #[test]
    fn serialises_tail_terms_as_the_solver_does() {
        let t = [
            TailTerm {
                zero: [-1.0, 2.0],
                coefficient: [0.5, -0.25],
                power: 0,
            },
            TailTerm {
                zero: [-1.0, 0.0],
                coefficient: [0.5, 0.0],
                power: 2,
            },
        ];
        let j = serde_json::to_string(&t).unwrap();
        assert_eq!(
            j,
            r#"[{"zero":[-1.0,2.0],"coefficient":[0.5,-0.25]},{"zero":[-1.0,0.0],"coefficient":[0.5,0.0],"power":2}]"#
        );
        let back: Vec<TailTerm> = serde_json::from_str(&j).unwrap();
        assert_eq!(back, t);
    }

    #[test]
    fn held_samples_are_a_zero_order_hold() {
        let c = Command::held(&[1.0, 3.0, 3.0], 0.5, 2.0);
        let at: Vec<f64> = [0.25, 0.75, 1.25, 1.75, 9.0]
            .iter()
            .map(|t| c.value_at(*t))
            .collect();
        assert_eq!(at, vec![1.0, 3.0, 3.0, 2.0, 2.0]);
        assert_eq!(c.steps.len(), 3, "the repeated sample adds no step");
    }
}
