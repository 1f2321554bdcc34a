//! Checks of a solver answer that share no code with `slew_solver` or `slew_model`
//! (issue 12): the plant is held as the exact roots the test generated, never as
//! roots found by the library.
//!
//! * [`Plant::residual`]: the output after t_n by **residues** — for t >= t_n,
//!   y(t) = Σ_j a_j f_step(t − t_j) + Σ_tail f_φ(t − t_n), where each f is the inverse
//!   Laplace transform Σ_q Res[F(s) e^{st}, q] of F = G(s)/s or G(s)/(s − z)^{k+1},
//!   computed from Taylor series of (s − q)^r F(s) at each pole q of order r. No state,
//!   no matrix exponential, no integration.
//! * [`Plant::grid_lp_defect`]: the best piecewise-constant command on a uniform grid
//!   over [0, T] (plus the tail of exponentials at the minimum-phase zeros the thesis
//!   allows after T, eq. 3.1) as a Clarabel LP written here: the least scaled defect ρ
//!   of the rest-to-rest conditions. A grid command is a special command, so
//!   ρ(T) > 0 for every T below the true minimum time; ρ(T) ≈ 0 once T exceeds it by
//!   the grid's resolution. The tail's limits are kept by an exchange method: sampled
//!   first, then wherever the LP's own tail leaves them between samples (a tail that
//!   overshoots by 1e-3 of its swing there once "beat" optimal commands by 0.1 %).
//!   Only a solved LP's optimum is a lower bound (no grid command arrives sooner:
//!   [`grid_lp::Bound::Lower`]); an upper bound (a grid command does arrive by T: [`grid_lp::Bound::Upper`])
//!   also takes, where Clarabel stops short on a badly conditioned LP, the command of its
//!   last iterate, polished (clipped, the free levels and the tail corrected by least
//!   squares) and its defect evaluated here.
#![allow(dead_code)]

pub mod grid_lp;

use num_complex::Complex64 as C;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// The seeded runner of the sweeps: `cases` cases from `env` (a variable naming the count),
/// else `default`, drawn from ChaCha's deterministic sequence (the same cases every run).
pub fn seeded_runner(env: &str, default: u32) -> (u32, TestRunner) {
    let cases = std::env::var(env)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default);
    let config = Config {
        cases,
        ..Config::default()
    };
    let rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    (cases, TestRunner::new_with_rng(config, rng))
}

/// The `[system]` of a generated case, written from the exact roots the test drew (an input
/// to the solver; no check here reads it back): `poles` with their multiplicities, no zeros,
/// the non-rigid gain `dc_gain`.
pub fn roots_spec(poles: &[(C, usize)], dc_gain: f64) -> slew_model::SystemSpec {
    slew_model::SystemSpec {
        poles: Some(
            poles
                .iter()
                .flat_map(|(p, m)| std::iter::repeat_n([p.re, p.im], *m))
                .collect(),
        ),
        zeros: Some(Vec::new()),
        dc_gain: Some(dc_gain),
        ..Default::default()
    }
}

/// The move of a generated case: a fraction `size` (at most 0.9) of the limit on its side
/// without rigid-body poles (so dy/G(0) stays inside the limits, G(0) = 1), else ±`size`.
pub fn drawn_move(rigid: usize, size: f64, negative: bool, (u_min, u_max): (f64, f64)) -> f64 {
    match (rigid, negative) {
        (0, true) => size.min(0.9) * u_min,
        (0, false) => size.min(0.9) * u_max,
        (_, true) => -size,
        (_, false) => size,
    }
}

/// Prints a sweep's summary and its unsolved cases, and fails on any wrong answer.
pub fn report_sweep(
    name: &str,
    cases: u32,
    start: std::time::Instant,
    wrong: &[String],
    unsolved: &[String],
) {
    eprintln!(
        "{name}: {}/{cases} solved and verified in {:.1} s; {} unsolved (typed error), {} wrong",
        cases as usize - wrong.len() - unsolved.len(),
        start.elapsed().as_secs_f64(),
        unsolved.len(),
        wrong.len()
    );
    for u in unsolved {
        eprintln!("unsolved {u}");
    }
    assert!(
        wrong.is_empty(),
        "{} wrong answers:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

/// G(s) = gain · Π (s − z)^m / Π (s − p)^m, every complex root listed with its conjugate.
#[derive(Debug, Clone)]
pub struct Plant {
    pub gain: f64,
    pub poles: Vec<(C, usize)>,
    pub zeros: Vec<(C, usize)>,
}

/// A command of the form of eq. 3.1, as the solver returns it.
#[derive(Debug, Clone)]
pub struct Cmd {
    pub switch_times: Vec<f64>,
    pub amplitudes: Vec<f64>,
    /// (zero, coefficient, power): c·τ^k/k!·e^{zτ}, conjugates listed both.
    pub tail: Vec<(C, C, usize)>,
}

impl Cmd {
    pub fn from_solution(s: &slew_solver::Solution) -> Cmd {
        Cmd {
            switch_times: s.switch_times.clone(),
            amplitudes: s.amplitudes.clone(),
            tail: s
                .tail
                .iter()
                .map(|t| {
                    (
                        C::new(t.zero[0], t.zero[1]),
                        C::new(t.coefficient[0], t.coefficient[1]),
                        t.power as usize,
                    )
                })
                .collect(),
        }
    }

    pub fn t_n(&self) -> f64 {
        *self.switch_times.last().unwrap_or(&0.0)
    }

    /// u(t), evaluated from the definition.
    pub fn at(&self, t: f64) -> f64 {
        let mut u: f64 = self
            .switch_times
            .iter()
            .zip(&self.amplitudes)
            .filter(|(tj, _)| t >= **tj)
            .map(|(_, a)| a)
            .sum();
        if t >= self.t_n() {
            let tau = t - self.t_n();
            for &(z, c, k) in &self.tail {
                u += (c * (z * tau).exp() * tau.powi(k as i32) / factorial(k)).re;
            }
        }
        u
    }
}

/// Real coefficients, highest power first, of lead · Π (s − r)^m.
pub fn expand(roots: &[(C, usize)], lead: f64) -> Vec<f64> {
    let mut c = vec![C::new(lead, 0.0)];
    for &(r, m) in roots {
        for _ in 0..m {
            let mut next = vec![C::new(0.0, 0.0); c.len() + 1];
            for (i, &ci) in c.iter().enumerate() {
                next[i] += ci;
                next[i + 1] -= ci * r;
            }
            c = next;
        }
    }
    c.iter().map(|z| z.re).collect()
}

fn factorial(k: usize) -> f64 {
    (1..=k).map(|i| i as f64).product()
}

fn binom(n: usize, k: usize) -> f64 {
    factorial(n) / (factorial(k) * factorial(n - k))
}

/// Truncated power series in ε (ascending), length `len`.
fn series_mul(a: &[C], b: &[C]) -> Vec<C> {
    let len = a.len();
    let mut out = vec![C::new(0.0, 0.0); len];
    for i in 0..len {
        for j in 0..len - i {
            out[i + j] += a[i] * b[j];
        }
    }
    out
}

/// Series of (q + ε − a)^e at ε = 0 (e may be negative), `len` terms.
fn factor_series(q: C, a: C, e: i32, len: usize) -> Vec<C> {
    let d = q - a;
    let mut out = vec![C::new(0.0, 0.0); len];
    if e >= 0 {
        // Binomial expansion of (d + ε)^e.
        for (k, o) in out.iter_mut().enumerate().take((e as usize + 1).min(len)) {
            *o = d.powi(e - k as i32) * binom(e as usize, k);
        }
    } else {
        // (d + ε)^{-m} = Σ_k C(m+k-1, k) (−1)^k ε^k / d^{m+k}
        let m = (-e) as usize;
        for (k, o) in out.iter_mut().enumerate() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            *o = binom(m + k - 1, k) * sign / d.powi((m + k) as i32);
        }
    }
    out
}

/// Roots with multiplicity.
pub type Roots = Vec<(C, usize)>;

/// Modes of an [`ExpPoly`]: pole and polynomial coefficients (ascending).
type Modes = Vec<(C, Vec<C>)>;

/// A real tail basis function ψ(τ) and the modes of the response to it.
type TailFn = (Box<dyn Fn(f64) -> f64>, Modes);

/// Σ_q e^{qτ} P_q(τ) with P_q in ascending powers of τ.
#[derive(Debug, Clone)]
pub struct ExpPoly(pub Vec<(C, Vec<C>)>);

impl ExpPoly {
    pub fn eval(&self, tau: f64) -> C {
        self.0
            .iter()
            .map(|(q, p)| {
                let poly = p
                    .iter()
                    .rev()
                    .fold(C::new(0.0, 0.0), |acc, c| acc * tau + c);
                (q * tau).exp() * poly
            })
            .sum()
    }

    /// Coefficients of σ^l e^{qσ} of f(σ + d) (the function delayed to start d earlier).
    fn shifted(&self, d: f64) -> Vec<(C, Vec<C>)> {
        self.0
            .iter()
            .map(|(q, p)| {
                let e = (q * d).exp();
                let coeffs = (0..p.len())
                    .map(|l| {
                        (l..p.len())
                            .map(|j| p[j] * binom(j, l) * d.powi((j - l) as i32))
                            .sum::<C>()
                            * e
                    })
                    .collect();
                (*q, coeffs)
            })
            .collect()
    }
}

impl Plant {
    /// G(s) with the non-rigid gain `dc_gain = lim s^rbp G(s)`.
    pub fn new(poles: Vec<(C, usize)>, zeros: Vec<(C, usize)>, dc_gain: f64) -> Plant {
        let prod = |r: &[(C, usize)]| {
            r.iter()
                .filter(|(v, _)| v.norm() != 0.0)
                .fold(C::new(1.0, 0.0), |acc, (v, m)| acc * (-v).powi(*m as i32))
                .re
        };
        let gain = dc_gain * prod(&poles) / prod(&zeros);
        Plant { gain, poles, zeros }
    }

    pub fn eval(&self, s: C) -> C {
        let mut g = C::new(self.gain, 0.0);
        for (z, m) in &self.zeros {
            g *= (s - z).powi(*m as i32);
        }
        for (p, m) in &self.poles {
            g /= (s - p).powi(*m as i32);
        }
        g
    }

    pub fn rigid(&self) -> usize {
        self.poles
            .iter()
            .filter(|(p, _)| p.norm() == 0.0)
            .map(|(_, m)| m)
            .sum()
    }

    /// Non-rigid gain N(0)/D(0) with the origin roots removed.
    pub fn dc_gain(&self) -> f64 {
        let prod = |r: &[(C, usize)]| {
            r.iter()
                .filter(|(v, _)| v.norm() != 0.0)
                .fold(C::new(1.0, 0.0), |acc, (v, m)| acc * (-v).powi(*m as i32))
                .re
        };
        self.gain * prod(&self.zeros) / prod(&self.poles)
    }

    /// Inverse Laplace transform of G(s)/(s − e)^k by residues.
    pub fn inverse(&self, e: C, k: usize) -> ExpPoly {
        let mut poles: Vec<(C, usize)> = self.poles.clone();
        match poles.iter_mut().find(|(p, _)| *p == e) {
            Some(p) => p.1 += k,
            None => poles.push((e, k)),
        }
        let mut out = Vec::new();
        for &(q, r) in &poles {
            let mut h = vec![C::new(0.0, 0.0); r];
            h[0] = C::new(self.gain, 0.0);
            for &(z, m) in &self.zeros {
                h = series_mul(&h, &factor_series(q, z, m as i32, r));
            }
            for &(p, m) in &poles {
                if p != q {
                    h = series_mul(&h, &factor_series(q, p, -(m as i32), r));
                }
            }
            // Res = Σ_j h_j τ^{r−1−j}/(r−1−j)!: ascending coefficient of τ^l is h_{r−1−l}/l!.
            let p: Vec<C> = (0..r).map(|l| h[r - 1 - l] / factorial(l)).collect();
            out.push((q, p));
        }
        ExpPoly(out)
    }

    /// y(t) for t >= t_n, and the sum of the magnitudes of the terms summed.
    pub fn output_after(&self, cmd: &Cmd, t: f64) -> (f64, f64) {
        let step = self.inverse(C::new(0.0, 0.0), 1);
        let mut y = C::new(0.0, 0.0);
        let mut size = 0.0;
        for (&tj, &a) in cmd.switch_times.iter().zip(&cmd.amplitudes) {
            let v = step.eval(t - tj) * a;
            y += v;
            size += v.norm();
        }
        for &(z, c, k) in &cmd.tail {
            let v = self.inverse(z, k + 1).eval(t - cmd.t_n()) * c;
            y += v;
            size += v.norm();
        }
        (y.re, size)
    }

    /// Slowest time constant / period and fastest frequency of the plant.
    fn scales(&self) -> (f64, f64) {
        let (mut slow, mut fast): (f64, f64) = (0.0, 0.0);
        for (p, _) in self.poles.iter().chain(&self.zeros) {
            if p.re < 0.0 {
                slow = slow.max(1.0 / -p.re);
            }
            if p.im != 0.0 {
                slow = slow.max(2.0 * std::f64::consts::PI / p.im.abs());
            }
            fast = fast.max(p.norm());
        }
        (slow.max(1e-3), fast.max(1e-3))
    }

    /// max |y(t) − dy| over t_n <= t <= t_n + window, sampled at 1/20 of the fastest
    /// period (at least 400 samples): the residual of a rest-to-rest command.
    pub fn residual(&self, cmd: &Cmd, dy: f64) -> f64 {
        let (slow, fast) = self.scales();
        let window = (5.0 * slow).max(2.0 * cmd.t_n()).clamp(1.0, 2e3);
        let steps = ((window * fast * 20.0 / (2.0 * std::f64::consts::PI)).ceil() as usize)
            .clamp(400, 20_000);
        (0..=steps)
            .map(|i| {
                let t = cmd.t_n() + window * i as f64 / steps as f64;
                (self.output_after(cmd, t).0 - dy).abs()
            })
            .fold(0.0, f64::max)
    }

    /// The largest |u(t)| relative to the limits: > 1 means a limit is exceeded.
    pub fn peak_ratio(&self, cmd: &Cmd, u_min: f64, u_max: f64) -> f64 {
        let ratio = |u: f64| if u >= 0.0 { u / u_max } else { u / u_min };
        let mut worst: f64 = 0.0;
        for &tj in &cmd.switch_times {
            worst = worst.max(ratio(cmd.at(tj)));
        }
        if !cmd.tail.is_empty() {
            let (slow, fast) = self.scales();
            let window = 10.0 * slow;
            let steps = ((window * fast * 20.0).ceil() as usize).clamp(400, 20_000);
            for i in 0..=steps {
                worst = worst.max(ratio(cmd.at(cmd.t_n() + window * i as f64 / steps as f64)));
            }
        }
        worst
    }
}
