//! One entry point for every command kind: [`design`] turns a problem and a [`CommandKind`] into
//! a [`Designed`] command in the common form of eq. 3.1 (steps, polynomial pieces, tail).

use crate::residual::Atom;
use crate::{AnalysisError, CommandKind, MultiMode};
use num_complex::Complex64;
use serde::Serialize;
use slew_model::Model;
use slew_shaping::{
    convolved, joint, rest_state, rigid_body_profile, shaped_move, shortest_sampled, smooth_move,
    Command, Mode, MoveSpec, PolyPiece, SampledPlant, Step,
};
use slew_solver::{Design, Problem, Robust, TailSettle, Zeros};

/// Largest sampled sequence searched.
const MAX_SAMPLES: usize = 20_000;

/// One tail term `coefficient tau^power/power! e^{zero tau}`, `tau = t - start`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TailPart {
    /// start (t_n)
    pub start: f64,
    /// `[re, im]` of the zero
    pub zero: [f64; 2],
    /// `[re, im]` of the coefficient
    pub coefficient: [f64; 2],
    /// power
    pub power: u32,
}

/// A designed command of any kind, in the form of eq. 3.1 plus polynomial pieces.
#[derive(Debug, Clone, Serialize)]
pub struct Designed {
    /// what was designed
    pub kind: CommandKind,
    /// steps `a_j 1(t - t_j)`
    pub steps: Vec<Step>,
    /// polynomial pieces (smooth baseline)
    pub pieces: Vec<PolyPiece>,
    /// tail terms (time-optimal kinds with zeros)
    pub tail: Vec<TailPart>,
    /// end of the pulse train / shaped command: t_n, or the shaper-extended length
    pub move_time: f64,
    /// hold period for sampled commands
    pub sample_period: Option<f64>,
    /// notes from the designer
    pub notes: Vec<String>,
}

impl Designed {
    fn from_command(kind: CommandKind, c: Command, notes: Vec<String>) -> Designed {
        Designed {
            kind,
            move_time: c.end_time(),
            steps: c.steps,
            pieces: c.pieces,
            tail: Vec::new(),
            sample_period: None,
            notes,
        }
    }

    /// The command as atoms for the analytic residual (see [`crate::residual`]).
    pub fn atoms(&self) -> Vec<Atom> {
        let real = |v: f64| Complex64::new(v, 0.0);
        let mut atoms: Vec<Atom> = self
            .steps
            .iter()
            .map(|s| Atom {
                start: s.time,
                coefficient: real(s.amplitude),
                root: real(0.0),
                power: 0,
            })
            .collect();
        for p in &self.pieces {
            // P(t-s) on [s, e) = sum_k c_k k! (t-s)^k/k! 1(t-s) - sum_j P^(j)(e-s) (t-e)^j/j! 1(t-e)
            let mut fact = 1.0;
            let mut deriv = p.coefficients.clone();
            for k in 0..p.coefficients.len() {
                if k > 0 {
                    fact *= k as f64;
                }
                atoms.push(Atom {
                    start: p.start,
                    coefficient: real(p.coefficients[k] * fact),
                    root: real(0.0),
                    power: k as u32,
                });
                let x = p.end - p.start;
                let value = deriv.iter().rev().fold(0.0, |a, c| a * x + c);
                atoms.push(Atom {
                    start: p.end,
                    coefficient: real(-value),
                    root: real(0.0),
                    power: k as u32,
                });
                deriv = deriv
                    .iter()
                    .enumerate()
                    .skip(1)
                    .map(|(i, c)| c * i as f64)
                    .collect();
            }
        }
        atoms.extend(self.tail.iter().map(|t| Atom {
            start: t.start,
            coefficient: Complex64::new(t.coefficient[0], t.coefficient[1]),
            root: Complex64::new(t.zero[0], t.zero[1]),
            power: t.power,
        }));
        atoms
    }

    /// `u(t)`.
    pub fn command_at(&self, t: f64) -> f64 {
        let steps: f64 = self
            .steps
            .iter()
            .filter(|s| s.time <= t)
            .map(|s| s.amplitude)
            .sum();
        let pieces: f64 = self.pieces.iter().map(|p| p.value_at(t)).sum();
        let tail: f64 = self
            .tail
            .iter()
            .filter(|p| p.start <= t)
            .map(|p| {
                let tau = t - p.start;
                let fact = (1..=p.power).fold(1.0, |a, i| a * i as f64);
                let c = Complex64::new(p.coefficient[0], p.coefficient[1]);
                (c * tau.powi(p.power as i32) / fact
                    * (Complex64::new(p.zero[0], p.zero[1]) * tau).exp())
                .re
            })
            .sum();
        steps + pieces + tail
    }

    /// Number of switches (steps).
    pub fn switches(&self) -> usize {
        self.steps.len()
    }

    /// Largest `|u(t)|` (steps exact; pieces and tail sampled densely).
    pub fn peak_command(&self) -> f64 {
        let mut times: Vec<f64> = self.steps.iter().map(|s| s.time).collect();
        let horizon = self.move_time + self.tail_length(0.001, 1.0).unwrap_or(0.0);
        let n = 4000;
        times.extend((0..=n).map(|i| horizon * i as f64 / n as f64));
        times
            .iter()
            .map(|t| self.command_at(*t).abs())
            .fold(0.0, f64::max)
    }

    /// Tail length (5.2): the time after t_n from which the tail
    /// `u(t) - u_final = sum_j c_j tau^p/p! e^{z_j tau}` stays within `fraction * u_lim` (the
    /// band the solver's `design.tail_settle` enforces; eq. 5.7 bounds the sum of envelopes
    /// instead, which is stricter). Scanned at 20 000 points up to the time the envelope
    /// `sum |c_j| tau^p/p! e^{Re(z_j) tau}` falls below the band. `None` without tail.
    pub fn tail_length(&self, fraction: f64, u_lim: f64) -> Option<f64> {
        if self.tail.is_empty() {
            return None;
        }
        let band = fraction * u_lim;
        let terms: Vec<(Complex64, Complex64, i32, f64)> = self
            .tail
            .iter()
            .map(|p| {
                let fact = (1..=p.power).fold(1.0, |a, i| a * i as f64);
                (
                    Complex64::new(p.zero[0], p.zero[1]),
                    Complex64::new(p.coefficient[0], p.coefficient[1]),
                    p.power as i32,
                    fact,
                )
            })
            .collect();
        let env = |tau: f64| -> f64 {
            terms
                .iter()
                .map(|(z, c, p, f)| c.norm() * tau.powi(*p) / f * (z.re * tau).exp())
                .sum()
        };
        let value = |tau: f64| -> f64 {
            terms
                .iter()
                .map(|(z, c, p, f)| (c * tau.powi(*p) / *f * (z * tau).exp()).re)
                .sum::<f64>()
                .abs()
        };
        if terms.iter().any(|(z, ..)| z.re >= 0.0) {
            return Some(f64::INFINITY);
        }
        let mut horizon = 1e-3;
        while env(horizon) > band && horizon < 1e6 {
            horizon *= 1.5;
        }
        let n = 20_000;
        let h = horizon / n as f64;
        let last = (0..=n).rev().find(|&i| value(i as f64 * h) > band);
        Some(last.map_or(0.0, |i| (i + 1) as f64 * h))
    }
}

/// The flexible modes (upper half-plane poles) of a model.
pub fn flexible_modes(model: &Model) -> Vec<Mode> {
    model
        .poles
        .iter()
        .filter(|r| r.value.im > 0.0)
        .map(|r| Mode {
            hz: r.value.norm() / (2.0 * std::f64::consts::PI),
            zeta: -r.value.re / r.value.norm(),
        })
        .collect()
}

fn move_spec(problem: &Problem, model: &Model) -> MoveSpec {
    MoveSpec {
        rigid_body_poles: model.rigid_body_poles(),
        dc_gain: model.dc_gain(),
        u_min: problem.limits.u_min,
        u_max: problem.limits.u_max,
        dy: problem.motion.dy,
    }
}

/// Designs a command of `kind` for `problem`. The time-optimal family comes from
/// `slew_solver::solve` (with `[design]` adjusted for `robust`, `tail:T`, `no-tail`), the others
/// from `slew_shaping`.
pub fn design(problem: &Problem, kind: &CommandKind) -> Result<Designed, AnalysisError> {
    let model = problem.system.to_model()?;
    let spec = move_spec(problem, &model);
    let rbp = model.rigid_body_poles();
    let not_applicable = |reason: &str| AnalysisError::NotApplicable {
        kind: kind.to_string(),
        reason: reason.to_string(),
    };
    match *kind {
        CommandKind::TimeOptimal => solve_with(problem, &problem.design, *kind),
        CommandKind::Robust { modes } => {
            let mut d = problem.design.clone();
            if modes != 0 || d.robust.is_empty() {
                let mut poles: Vec<_> = model
                    .poles
                    .iter()
                    .filter(|r| !r.is_origin() && r.value.im >= 0.0)
                    .collect();
                poles.sort_by(|a, b| a.value.norm().total_cmp(&b.value.norm()));
                if modes >> poles.len().min(31) != 0 && poles.len() < 32 {
                    return Err(not_applicable(&format!(
                        "the model has only {} non-rigid poles",
                        poles.len()
                    )));
                }
                d.robust = poles
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| modes == 0 || modes & (1 << i) != 0)
                    .map(|(_, r)| Robust {
                        pole: [r.value.re, r.value.im],
                        extra: 1,
                    })
                    .collect();
            }
            solve_with(problem, &d, *kind)
        }
        CommandKind::TailLimited { time } => {
            if model.zeros.iter().all(|z| z.is_origin()) {
                return Err(not_applicable("the system has no zeros, so no tail"));
            }
            let mut d = problem.design.clone();
            d.tail_settle = Some(TailSettle {
                time,
                fraction: 0.05,
            });
            solve_with(problem, &d, *kind)
        }
        CommandKind::NoTail => {
            let mut d = problem.design.clone();
            d.zeros = Zeros::Ignore;
            d.tail_settle = None;
            solve_with(problem, &d, *kind)
        }
        CommandKind::Staircase => {
            let mut d = problem.design.clone();
            d.staircase = true;
            d.tail_settle = None;
            solve_with(problem, &d, *kind)
        }
        CommandKind::Shaper { shaper, multi } => {
            let modes = flexible_modes(&model);
            if modes.is_empty() {
                return Err(not_applicable("the model has no flexible (complex) modes"));
            }
            let s = match (multi, shaper.cancellation_order()) {
                (MultiMode::Joint, Some(order))
                    if !matches!(
                        shaper,
                        slew_shaping::ShaperKind::UmZv | slew_shaping::ShaperKind::UmZvd
                    ) =>
                {
                    joint(&modes, order)?
                }
                _ => convolved(shaper, &modes)?,
            };
            let mut notes = vec![format!(
                "{} shaper for {} mode(s): {} impulses, {:.6} s",
                shaper.name(),
                modes.len(),
                s.impulses().len(),
                s.duration()
            )];
            if model
                .poles
                .iter()
                .any(|p| p.value.im == 0.0 && !p.is_origin())
            {
                notes.push("real poles are not cancelled by a shaper".into());
            }
            if model.zeros.iter().any(|z| !z.is_origin()) {
                notes.push("zeros are ignored by a shaper".into());
            }
            Ok(Designed::from_command(
                *kind,
                shaped_move(&spec, &s)?,
                notes,
            ))
        }
        CommandKind::Step => {
            if rbp > 0 {
                return Err(not_applicable(
                    "a step never comes to rest on rigid-body poles; use pulse",
                ));
            }
            Ok(Designed::from_command(
                *kind,
                rigid_body_profile(&spec, 1.0)?,
                Vec::new(),
            ))
        }
        CommandKind::Pulse => {
            if rbp == 0 {
                return Err(not_applicable("no rigid-body poles; use step"));
            }
            Ok(Designed::from_command(
                *kind,
                rigid_body_profile(&spec, 1.0)?,
                Vec::new(),
            ))
        }
        CommandKind::Smooth { duration } => {
            let d = if duration > 0.0 {
                duration
            } else {
                let slowest = flexible_modes(&model)
                    .iter()
                    .map(|m| 2.0 / m.hz)
                    .fold(0.0, f64::max);
                if slowest > 0.0 {
                    slowest
                } else {
                    1.0
                }
            };
            Ok(Designed::from_command(
                *kind,
                smooth_move(&spec, d)?,
                vec![format!("minimum-jerk s-curve, duration >= {d:.4} s")],
            ))
        }
        CommandKind::Sampled { period } => sampled(problem, &model, period, *kind),
    }
}

fn sampled(
    problem: &Problem,
    model: &Model,
    period: f64,
    kind: CommandKind,
) -> Result<Designed, AnalysisError> {
    let ss = model.realize();
    let (x_final, u_final) = rest_state(
        &ss.a,
        &ss.b,
        &ss.c,
        ss.d,
        problem.motion.dy,
        model.rigid_body_poles() > 0,
    )?;
    let zoh = ss.zoh(period);
    let plant = SampledPlant {
        phi: zoh.phi.clone(),
        gamma: zoh.gamma.clone(),
        x_final: x_final.clone(),
        u_final,
    };
    let cmd = shortest_sampled(
        &plant,
        period,
        problem.limits.u_min,
        problem.limits.u_max,
        MAX_SAMPLES,
    )?;
    // Check on the continuous plant under the hold: the exact ZOH transition over each sample
    // (slew_model), then the state must be the rest state, so y stays at dy afterwards.
    let mut x = nalgebra::DVector::zeros(ss.order());
    for u in &cmd.samples {
        zoh.step(&mut x, *u);
    }
    let dy = problem.motion.dy;
    let miss = (&x - &x_final).amax() / dy.abs();
    if !(miss.is_finite() && miss < 1e-8) {
        return Err(AnalysisError::Verification(format!(
            "{kind}: the sampled command misses the rest state by {miss:.2e} of the move"
        )));
    }
    let mut steps = Vec::with_capacity(cmd.samples.len() + 1);
    let mut prev = 0.0;
    for (k, u) in cmd
        .samples
        .iter()
        .chain(std::iter::once(&cmd.final_input))
        .enumerate()
    {
        steps.push(Step {
            time: k as f64 * period,
            amplitude: u - prev,
        });
        prev = *u;
    }
    let c = Command::from_steps(steps);
    let mut d = Designed::from_command(
        kind,
        c,
        vec![format!(
            "{} samples at {} s reach rest on the continuous plant under the hold (state error {:.1e} of the move)",
            cmd.samples.len(),
            period,
            miss
        )],
    );
    d.move_time = cmd.duration();
    d.sample_period = Some(period);
    Ok(d)
}

/// The only place that calls the solver: `solve` with a replaced `[design]`.
fn solve_with(
    problem: &Problem,
    design: &Design,
    kind: CommandKind,
) -> Result<Designed, AnalysisError> {
    let mut p = problem.clone();
    p.design = design.clone();
    let sol = slew_solver::solve(&p)?;
    let steps = sol
        .switch_times
        .iter()
        .zip(&sol.amplitudes)
        .map(|(&time, &amplitude)| Step { time, amplitude })
        .collect();
    let tn = sol.switch_times.last().copied().unwrap_or(0.0);
    let tail = sol
        .tail
        .iter()
        .map(|t| TailPart {
            start: tn,
            zero: t.zero,
            coefficient: t.coefficient,
            power: t.power,
        })
        .collect();
    Ok(Designed {
        kind,
        steps: Command::from_steps(steps).steps,
        pieces: Vec::new(),
        tail,
        move_time: tn,
        sample_period: None,
        notes: sol.notes.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The atoms of a command reproduce the command itself: `sum c (t-T)^p/p! e^{rho (t-T)}`.
    #[test]
    fn atoms_reproduce_the_command() {
        let spec = MoveSpec {
            rigid_body_poles: 0,
            dc_gain: 2.0,
            u_min: -1.0,
            u_max: 1.0,
            dy: 1.5,
        };
        let mut d = Designed::from_command(
            CommandKind::Smooth { duration: 1.3 },
            smooth_move(&spec, 1.3).unwrap(),
            Vec::new(),
        );
        d.tail.push(TailPart {
            start: 1.3,
            zero: [-0.5, 2.0],
            coefficient: [0.1, -0.2],
            power: 1,
        });
        d.tail.push(TailPart {
            start: 1.3,
            zero: [-0.5, -2.0],
            coefficient: [0.1, 0.2],
            power: 1,
        });
        let atoms = d.atoms();
        for i in 0..=60 {
            let t = i as f64 * 0.05;
            let v: f64 = atoms
                .iter()
                .filter(|a| a.start <= t)
                .map(|a| {
                    let tau = t - a.start;
                    let fact = (1..=a.power).fold(1.0, |f, k| f * k as f64);
                    (a.coefficient * tau.powi(a.power as i32) / fact * (a.root * tau).exp()).re
                })
                .sum();
            assert!(
                (v - d.command_at(t)).abs() < 1e-9,
                "t = {t}: {v} vs {}",
                d.command_at(t)
            );
        }
        assert!(
            (d.command_at(60.0) - 0.75).abs() < 1e-9,
            "{}",
            d.command_at(60.0)
        );
    }
}
