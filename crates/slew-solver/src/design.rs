//! From the user's model to the design model: the poles the command must cancel,
//! the zeros its tail may use, the DC gain and the rigid-body count (chapter 3,
//! 3.5 and 5.1.1).

use num_complex::Complex64;
use slew_model::{Model, Root};

use crate::{Problem, SolveError, Zeros};

/// Relative tolerance for matching a `design.robust` pole to a model pole.
const ROBUST_MATCH_TOL: f64 = 1e-6;

/// A distinct root with multiplicity, one per conjugate pair (Im >= 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rep {
    pub value: Complex64,
    pub mult: usize,
}

impl Rep {
    pub fn is_complex(&self) -> bool {
        self.value.im > 0.0
    }
}

/// What the constraint equations are written for.
#[derive(Debug, Clone)]
pub(crate) struct DesignModel {
    /// Poles to cancel (eq. 3.16), one per conjugate pair, with multiplicity.
    pub poles: Vec<Rep>,
    /// Minimum-phase zeros the tail is made of (eq. 3.1), one per pair.
    pub zeros: Vec<Rep>,
    /// lim s→0 N(s)/D(s) (eq. 3.24).
    pub dc_gain: f64,
    /// Number of rigid-body poles, rbp.
    pub rigid: usize,
    /// The model the command is checked against by simulation (the user's).
    pub plant: Model,
    /// All-pole model of the design poles (for the PMP test; only (A, B) matters).
    pub poles_only: Model,
    /// What was changed on the way, for the output's `notes`.
    pub notes: Vec<String>,
}

fn reps(roots: &[Root]) -> Vec<Rep> {
    roots
        .iter()
        .filter(|r| r.value.im >= 0.0)
        .map(|r| Rep {
            value: r.value,
            mult: r.multiplicity,
        })
        .collect()
}

fn full(reps: &[Rep]) -> Vec<Root> {
    let mut out = Vec::new();
    for r in reps {
        out.push(Root::new(r.value, r.mult));
        if r.is_complex() {
            out.push(Root::new(r.value.conj(), r.mult));
        }
    }
    out
}

fn fmt_root(z: Complex64) -> String {
    if z.im == 0.0 {
        format!("{:.10}", z.re)
    } else {
        format!("{:.10}{:+.10}i", z.re, z.im)
    }
}

impl DesignModel {
    /// Builds the design model of a validated problem.
    pub fn new(problem: &Problem) -> Result<DesignModel, SolveError> {
        let user = problem.system.to_model()?;
        let mut notes = Vec::new();
        let (rbp, rbz) = (user.rigid_body_poles(), user.rigid_body_zeros());
        if rbz > rbp {
            return Err(SolveError::RigidBodyZeros {
                zeros: rbz,
                poles: rbp,
            });
        }
        let mut poles = reps(&user.poles);
        let mut zeros = reps(&user.zeros);
        if rbz > 0 {
            notes.push(format!(
                "{rbz} zero(s) at s = 0 cancelled against rigid-body poles"
            ));
            zeros.retain(|z| z.value != Complex64::new(0.0, 0.0));
            if let Some(p) = poles
                .iter_mut()
                .find(|p| p.value == Complex64::new(0.0, 0.0))
            {
                p.mult -= rbz;
            }
            poles.retain(|p| p.mult > 0);
        }
        if let Some(p) = poles.iter().find(|p| p.value.re > 0.0) {
            return Err(SolveError::Unstable(fmt_root(p.value)));
        }
        // Exact pole-zero cancellations leave nothing to cancel or to put in a tail.
        for z in zeros.iter_mut() {
            if let Some(p) = poles
                .iter_mut()
                .find(|p| (p.value - z.value).norm() <= 1e-9 * p.value.norm().max(1e-300))
            {
                let k = p.mult.min(z.mult);
                p.mult -= k;
                z.mult -= k;
                notes.push(format!("pole-zero pair at {} cancelled", fmt_root(p.value)));
            }
        }
        poles.retain(|p| p.mult > 0);
        zeros.retain(|z| z.mult > 0);
        let dc_gain = user.dc_gain();
        match problem.design.zeros {
            Zeros::Ignore => {
                if !zeros.is_empty() {
                    notes.push(format!(
                        "{} zero(s) ignored by design.zeros = \"ignore\" (same DC gain, no tail)",
                        zeros
                            .iter()
                            .map(|z| z.mult * if z.is_complex() { 2 } else { 1 })
                            .sum::<usize>()
                    ));
                }
                zeros.clear();
            }
            Zeros::Use => {
                let dropped: Vec<String> = zeros
                    .iter()
                    .filter(|z| z.value.re >= 0.0)
                    .map(|z| fmt_root(z.value))
                    .collect();
                if !dropped.is_empty() {
                    notes.push(format!(
                        "non-minimum-phase or undamped zero(s) {} dropped keeping the DC gain (thesis 3.5, eqs. 3.47-3.48)",
                        dropped.join(", ")
                    ));
                }
                zeros.retain(|z| z.value.re < 0.0);
            }
        }
        for r in &problem.design.robust {
            let target = Complex64::new(r.pole[0], r.pole[1].abs());
            let found = poles
                .iter_mut()
                .filter(|p| p.value != Complex64::new(0.0, 0.0) || target.norm() == 0.0)
                .min_by(|a, b| {
                    (a.value - target)
                        .norm()
                        .partial_cmp(&(b.value - target).norm())
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
            match found {
                Some(p)
                    if (p.value - target).norm() <= ROBUST_MATCH_TOL * target.norm().max(1e-12) =>
                {
                    p.mult += r.extra;
                    notes.push(format!(
                        "robust: {} extra cop(ies) of pole {}",
                        r.extra,
                        fmt_root(p.value)
                    ));
                }
                _ => {
                    let list: Vec<String> = user
                        .poles
                        .iter()
                        .filter(|p| p.value.im >= 0.0)
                        .map(|p| fmt_root(p.value))
                        .collect();
                    return Err(SolveError::Design(format!(
                        "robust pole [{}, {}] matches no model pole within relative 1e-6; model poles: {}",
                        r.pole[0],
                        r.pole[1],
                        list.join(", ")
                    )));
                }
            }
        }
        let rigid = poles
            .iter()
            .find(|p| p.value == Complex64::new(0.0, 0.0))
            .map_or(0, |p| p.mult);
        let poles_only = Model::from_roots(full(&poles), Vec::new(), 1.0)?;
        Ok(DesignModel {
            poles,
            zeros,
            dc_gain,
            rigid,
            plant: user,
            poles_only,
            notes,
        })
    }

    /// The command level after the pulse train: dy / K without rigid-body poles,
    /// else 0 (eqs. 3.26, 3.28).
    pub fn final_level(&self, dy: f64) -> f64 {
        if self.rigid == 0 {
            dy / self.dc_gain
        } else {
            0.0
        }
    }

    /// Slowest and fastest characteristic times of poles and tail zeros (s).
    pub fn time_scales(&self) -> (f64, f64) {
        let mut slow: f64 = 0.0;
        let mut fast = f64::INFINITY;
        for r in self.poles.iter().chain(self.zeros.iter()) {
            let v = r.value;
            if v.norm() == 0.0 {
                continue;
            }
            if v.re < 0.0 {
                slow = slow.max(1.0 / -v.re);
            }
            if v.im > 0.0 {
                slow = slow.max(2.0 * std::f64::consts::PI / v.im);
            }
            fast = fast.min(1.0 / v.norm());
        }
        if !fast.is_finite() {
            fast = 1.0;
        }
        if slow == 0.0 {
            slow = 1.0;
        }
        (slow, fast)
    }
}
