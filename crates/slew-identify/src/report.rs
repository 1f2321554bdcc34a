//! What `slew identify` reports: the modes with standard errors, DC gain, zeros, the fit's
//! quality, and a problem file for `slew solve`.

use serde::Serialize;
use slew_model::SystemSpec;
use slew_solver::{Design, Limits, Move, Problem};

use crate::data::Samples;
use crate::fit::{Fit, OrderTrial};
use crate::model::{modal_numerator, mode_of, Structure};

/// The method, as printed.
pub const METHOD: &str = "output-error fit: modes added one at a time from a frequency grid, \
    poles refined by Levenberg-Marquardt (MINPACK lmder, levenberg-marquardt crate) with the \
    linear parameters by least squares inside (variable projection); order by BIC";

/// One identified mode.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct IdentifiedMode {
    pub hz: f64,
    pub hz_se: Option<f64>,
    pub zeta: f64,
    pub zeta_se: Option<f64>,
}

/// One order of the search.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Trial {
    pub modes: usize,
    pub bic: f64,
    pub residual_rms: f64,
}

/// Limits and move of the problem file written.
#[derive(Clone, Debug)]
pub enum ProblemBase {
    /// A template problem: its limits, move and design.
    Template(Box<Problem>),
    /// Given limits and move.
    Given(Limits, Move),
    /// From the data: limits +- the largest setpoint excursion, the move the window's net
    /// setpoint change times the DC gain.
    FromData,
}

/// The result of an identification.
#[derive(Clone, Debug, Serialize)]
pub struct Identified {
    pub joint: usize,
    pub joint_name: Option<String>,
    pub samples: usize,
    pub period_s: f64,
    /// The window fitted (s from the recording's start).
    pub window_s: (f64, f64),
    pub method: &'static str,
    /// `"bic"`, or `"given"` (--modes).
    pub order_rule: &'static str,
    pub trials: Vec<Trial>,
    pub structure: Structure,
    pub modes: Vec<IdentifiedMode>,
    pub dc_gain: f64,
    pub dc_gain_se: Option<f64>,
    /// `[re, im]` of each zero (conjugates listed), none for the all-pole structure.
    pub zeros: Vec<[f64; 2]>,
    /// Samples between a setpoint and the feedthrough it causes in the measured position.
    pub feedthrough_delay: usize,
    /// Samples the plant responds later (> 0) or earlier (< 0) than the stamps pair setpoints
    /// and positions ([`crate::fit`], "Input shift"); 0 when the stamps are right.
    pub input_shift: isize,
    pub residual_rms: f64,
    /// The measurement noise estimated from the data alone (median absolute second
    /// difference / (0.6745 sqrt 6)): a residual near it leaves nothing to fit.
    pub noise_rms_estimate: f64,
    pub variance_explained: f64,
    pub problem_toml: Option<String>,
    pub notes: Vec<String>,
}

impl Identified {
    /// Build the report of fit `f` on samples `s`.
    pub fn new(
        s: &Samples,
        f: &Fit,
        trials: &[OrderTrial],
        given_order: bool,
        base: &ProblemBase,
    ) -> Identified {
        let n = f.modes.len();
        let se = |i: usize| -> Option<f64> {
            let c = f.cov.as_ref()?;
            let v = c[(i, i)];
            (v.is_finite() && v >= 0.0).then(|| v.sqrt())
        };
        let modes = f
            .modes
            .iter()
            .enumerate()
            .map(|(i, &(w, z))| {
                let m = mode_of(w, z);
                IdentifiedMode {
                    hz: m.hz,
                    hz_se: se(2 * i).map(|s| s * m.hz),
                    zeta: z,
                    zeta_se: se(2 * i + 1).map(|s| s * z),
                }
            })
            .collect();
        // DC gain and its gradient over (ln w, ln z, beta)
        let np = 2 * n + f.beta.len();
        let mut grad = vec![0.0; np];
        let dc = match f.structure {
            Structure::ModalSum => {
                let mut dc = f.beta[2 * n];
                grad[2 * n + 2 * n] = 1.0;
                for (i, &(w, _)) in f.modes.iter().enumerate() {
                    let a = f.beta[2 * i];
                    dc += a / (w * w);
                    grad[2 * n + 2 * i] = 1.0 / (w * w);
                    grad[2 * i] = -2.0 * a / (w * w);
                }
                dc
            }
            Structure::AllPole => {
                grad[2 * n] = 1.0;
                f.beta[0]
            }
        };
        let dc_gain_se = f.cov.as_ref().and_then(|c| {
            let v: f64 = (0..np)
                .flat_map(|a| (0..np).map(move |b| (a, b)))
                .map(|(a, b)| grad[a] * c[(a, b)] * grad[b])
                .sum();
            (v.is_finite() && v >= 0.0).then(|| v.sqrt())
        });
        let zeros = match f.structure {
            Structure::ModalSum => {
                let num = modal_numerator(&f.modes, &f.beta);
                let big = num.iter().fold(0.0f64, |a, c| a.max(c.abs()));
                let first = num.iter().position(|c| c.abs() > 1e-12 * big).unwrap_or(0);
                slew_model::poly::roots(&num[first..])
                    .iter()
                    .flat_map(|r| std::iter::repeat_n([r.value.re, r.value.im], r.multiplicity))
                    .collect()
            }
            Structure::AllPole => Vec::new(),
        };
        let ym = s.y.iter().sum::<f64>() / s.y.len() as f64;
        let tss: f64 = s.y.iter().map(|y| (y - ym).powi(2)).sum();
        let mut notes = Vec::new();
        let problem_toml = problem(s, f, dc, &zeros, base, &mut notes);
        Identified {
            joint: s.joint,
            joint_name: s.joint_name.clone(),
            samples: s.y.len(),
            period_s: s.dt,
            window_s: (s.t0_s, s.t0_s + s.duration()),
            method: METHOD,
            order_rule: if given_order { "given" } else { "bic" },
            trials: trials
                .iter()
                .map(|&(modes, bic, residual_rms)| Trial {
                    modes,
                    bic,
                    residual_rms,
                })
                .collect(),
            structure: f.structure,
            modes,
            dc_gain: dc,
            dc_gain_se,
            zeros,
            feedthrough_delay: f.delay,
            input_shift: f.input_shift,
            residual_rms: (f.rss / s.y.len() as f64).sqrt(),
            noise_rms_estimate: noise_estimate(&s.y),
            variance_explained: if tss > 0.0 {
                1.0 - f.rss / tss
            } else {
                f64::NAN
            },
            problem_toml,
            notes,
        }
    }

    /// The report as text.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let joint = self
            .joint_name
            .as_deref()
            .map_or(format!("{}", self.joint), |n| {
                format!("{n} ({})", self.joint)
            });
        s += &format!(
            "joint {joint}: {} samples at {:.3} ms, window {:.3} .. {:.3} s\n",
            self.samples,
            self.period_s * 1e3,
            self.window_s.0,
            self.window_s.1
        );
        s += &format!("method: {}\n", self.method);
        let trials: Vec<String> = self
            .trials
            .iter()
            .map(|t| format!("{}: {:.1}", t.modes, t.bic))
            .collect();
        s += &format!(
            "order: {} modes ({}; BIC per order {}), structure {}\n",
            self.modes.len(),
            if self.order_rule == "given" {
                "given"
            } else {
                "lowest BIC"
            },
            trials.join(", "),
            match self.structure {
                Structure::ModalSum => "poles and zeros (modal sum)",
                Structure::AllPole => "all-pole (no zeros: lower BIC than with them)",
            }
        );
        s += "  mode     hz           ± se        zeta          ± se\n";
        let opt = |x: Option<f64>| x.map_or_else(|| "-".to_string(), |v| format!("{v:.2e}"));
        for (i, m) in self.modes.iter().enumerate() {
            s += &format!(
                "  {:<4} {:>10.5} {:>12} {:>11.5} {:>12}\n",
                i + 1,
                m.hz,
                opt(m.hz_se),
                m.zeta,
                opt(m.zeta_se)
            );
        }
        s += &format!("DC gain {:.6} ± {}\n", self.dc_gain, opt(self.dc_gain_se));
        if !self.zeros.is_empty() {
            let z: Vec<String> = self
                .zeros
                .iter()
                .filter(|z| z[1] >= 0.0)
                .map(|z| {
                    if z[1] == 0.0 {
                        format!("{:.4}", z[0])
                    } else {
                        format!("{:.4}±{:.4}i", z[0], z[1])
                    }
                })
                .collect();
            s += &format!("zeros (rad/s): {}\n", z.join(", "));
        }
        s += &format!(
            "fit: residual RMS {:.3e}, noise estimate {:.3e} (ratio {:.2}), variance explained {:.6} %",
            self.residual_rms,
            self.noise_rms_estimate,
            self.residual_rms / self.noise_rms_estimate,
            100.0 * self.variance_explained,
        );
        if self.structure == Structure::ModalSum {
            s += &format!("; feedthrough delay {} sample(s)", self.feedthrough_delay);
        }
        if self.input_shift != 0 {
            s += &format!(
                "; input shifted {} sample(s): the plant responds {} than the stamps pair setpoints and positions",
                self.input_shift.abs(),
                if self.input_shift > 0 { "later" } else { "earlier" }
            );
        }
        s.push('\n');
        for n in &self.notes {
            s += &format!("note: {n}\n");
        }
        s
    }
}

/// `1.4826 * median |second difference| / sqrt(6)`: white noise of standard deviation σ
/// gives second differences of standard deviation σ √6; the median ignores the few large
/// ones of the moves.
fn noise_estimate(y: &[f64]) -> f64 {
    let mut d: Vec<f64> = y
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    1.4826 * d[d.len() / 2] / 6f64.sqrt()
}

/// The problem file: the identified system as poles, zeros and DC gain, with the base's
/// limits, move and design.
fn problem(
    s: &Samples,
    f: &Fit,
    dc: f64,
    zeros: &[[f64; 2]],
    base: &ProblemBase,
    notes: &mut Vec<String>,
) -> Option<String> {
    let poles: Vec<[f64; 2]> = f
        .modes
        .iter()
        .flat_map(|&(w, z)| mode_of(w, z).roots().unwrap_or_default())
        .flat_map(|r| std::iter::repeat_n([r.value.re, r.value.im], r.multiplicity))
        .collect();
    let system = SystemSpec {
        poles: Some(poles),
        zeros: (!zeros.is_empty()).then(|| zeros.to_vec()),
        dc_gain: Some(dc),
        ..Default::default()
    };
    let (limits, motion, design) = match base {
        ProblemBase::Template(p) => (p.limits.clone(), p.motion, p.design.clone()),
        ProblemBase::Given(l, m) => (l.clone(), *m, Design::default()),
        ProblemBase::FromData => {
            let u0 = s.u[0];
            let reach = s.u.iter().map(|u| (u - u0).abs()).fold(0.0, f64::max);
            let net = s.u[s.u.len() - 1] - u0;
            let du = if net != 0.0 { net } else { reach };
            notes.push(format!(
                "the problem file's limits (+-{reach:.6e}, the largest setpoint excursion) and move (dy = {:.6e}, the window's net setpoint change times the DC gain) come from the data: give --template or --u-max and --dy for your own",
                du * dc
            ));
            (
                Limits::amplitude(-reach, reach),
                Move { dy: du * dc },
                Design::default(),
            )
        }
    };
    let p = Problem {
        system,
        limits,
        motion,
        design,
    };
    match toml::to_string(&p) {
        Ok(t) => Some(t),
        Err(e) => {
            notes.push(format!("no problem file: {e}"));
            None
        }
    }
}
