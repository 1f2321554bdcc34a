//! One deflection output `y = G_d(s) u` (`limits.deflection`) and its exact extrema under a
//! pulse train.
//!
//! For a pulse train with levels L_k on [t_k, t_{k+1}) and the level u_f after t_n, the state
//! of a realization (A, B, C) of G_d is exact at every switch, x_{k+1} = Φ(d_k) x_k + Γ(d_k) L_k
//! (the zero-order hold of [`slew_model::StateSpace::zoh`]), and inside a segment
//! y(t) = C x(t), y'(t) = C (A x(t) + B L_k). The extrema of y are its values at the roots
//! of y' (y' is continuous where G_d has relative degree >= 2; with relative degree 1 it
//! jumps at a switch, where the extremum then sits): every local extremum of the samples
//! (1/32 of G_d's fastest period apart, and every switch) is refined by bisection on the sign
//! of y' to 1e-13 of the horizon. So the bound is checked at the true extrema of y, not at
//! the samples; two extrema closer than the sample spacing are the only ones that could hide.

use nalgebra::DVector;
use num_complex::Complex64;
use slew_model::{Model, StateSpace};

/// A deflection output in the solve's unit-scaled units.
#[derive(Debug, Clone)]
pub(crate) struct Output {
    /// Position of this output in `limits.deflection` (for messages).
    pub index: usize,
    pub ss: StateSpace,
    /// The bound `max` (unit scaled).
    pub max: f64,
    /// The command on a boundary arc per unit of the signed bound, when G_d = K/D(s) has no
    /// zeros: y ≡ c with y' = … = y^{(r−1)} = 0 needs D(0) c = K u, so u ≡ c/G_d(0), or u ≡ 0
    /// when G_d has a pole at the origin. `Some(1/G_d(0))` (or `Some(0)`) when that level lies
    /// strictly inside the amplitude limits for c = max or c = −max (each side is checked
    /// where it is used).
    pub arc: Option<f64>,
    /// Relative degree r of G_d (>= 1: strictly proper).
    pub degree: usize,
    /// Every pole of G_d is a pole the rest-to-rest rows cancel (with its multiplicity): y is
    /// constant after t_n, so only [0, t_n] needs searching.
    pub settles: bool,
    /// Sample spacing of the extremum search (s).
    pub spacing: f64,
    /// How long after t_n the free response is searched when it does not settle (s).
    pub window: f64,
}

/// A pulse train: switch times t_0 = 0..t_n, levels L_0..L_{n−1}, the level after t_n.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Train<'a> {
    pub times: &'a [f64],
    pub levels: &'a [f64],
    pub u_final: f64,
}

/// An extremum of y: its time and value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremum {
    pub time: f64,
    pub value: f64,
}

impl Output {
    /// The output of `model` bounded by `max`, for a plant whose rest-to-rest rows cancel
    /// `cancelled` (poles with Im >= 0 and multiplicity) under amplitude limits `[u_min, u_max]`.
    /// The reason when it is not a usable deflection output.
    pub fn new(
        index: usize,
        model: &Model,
        max: f64,
        cancelled: &[(Complex64, usize)],
        (u_min, u_max): (f64, f64),
    ) -> Result<Output, String> {
        let degree = model.order() - model.zeros.iter().map(|z| z.multiplicity).sum::<usize>();
        if degree == 0 {
            return Err("must be strictly proper (more poles than zeros): a deflection does not jump with the command".into());
        }
        let covered = |p: Complex64, m: usize| {
            cancelled.iter().any(|&(q, mq)| {
                let qq = if p.im < 0.0 { q.conj() } else { q };
                (p - qq).norm() <= 1e-9 * p.norm().max(1.0) && mq >= m
            })
        };
        let mut settles = true;
        let (mut slow, mut fast): (f64, f64) = (0.0, 0.0);
        for r in &model.poles {
            let p = r.value;
            if !covered(p, r.multiplicity) {
                settles = false;
                if p.re >= 0.0 {
                    return Err(format!(
                        "has the pole {p} that the plant's rest-to-rest conditions do not cancel and that does not decay: the deflection would not stay bounded after the move; accepted are poles in the open left half-plane or poles of the plant"
                    ));
                }
                slow = slow.max(1.0 / -p.re);
            }
            fast = fast.max(p.norm());
        }
        let per_bound = if model.rigid_body_poles() > 0 {
            0.0
        } else {
            1.0 / model.dc_gain()
        };
        let arc = (model.zeros.is_empty() && per_bound.is_finite())
            .then_some(per_bound)
            .filter(|a| max * a < u_max || -max * a > u_min);
        let period = if fast > 0.0 {
            2.0 * std::f64::consts::PI / fast
        } else {
            1.0
        };
        Ok(Output {
            index,
            ss: model.realize(),
            max,
            arc,
            degree,
            settles,
            spacing: period / 32.0,
            window: 12.0 * slow,
        })
    }

    /// The state at every switch t_0..t_n (x(0) = 0).
    pub fn states(&self, train: &Train) -> Vec<DVector<f64>> {
        let mut x = DVector::zeros(self.ss.order());
        let mut out = vec![x.clone()];
        for (k, &l) in train.levels.iter().enumerate() {
            let d = train.times[k + 1] - train.times[k];
            if d > 0.0 {
                self.ss.zoh(d).step(&mut x, l);
            }
            out.push(x.clone());
        }
        out
    }

    /// y(t) and y'(t) (inside a segment; at a switch, the right-hand value of y').
    pub fn at(&self, train: &Train, states: &[DVector<f64>], t: f64) -> (f64, f64) {
        let n = train.levels.len();
        let (k, u) = if t >= train.times[n] {
            (n, train.u_final)
        } else {
            let k = train.times.partition_point(|&s| s <= t).saturating_sub(1);
            (k, train.levels[k])
        };
        let mut x = states[k].clone();
        let d = t - train.times[k];
        if d > 0.0 {
            self.ss.zoh(d).step(&mut x, u);
        }
        (self.ss.output(&x, u), self.ss.output_rate(&x, u))
    }

    /// Every local extremum of y over [0, t_n] (and after t_n over the window when y does not
    /// settle), refined to the root of y' between samples; the ends of the range included.
    pub fn extrema(&self, train: &Train) -> Vec<Extremum> {
        let states = self.states(train);
        let n = train.levels.len();
        let t_n = train.times[n];
        // samples: every switch and at most `spacing` apart in between
        let mut ts = Vec::new();
        let mut push_range = |a: f64, b: f64| {
            let m = ((b - a) / self.spacing).ceil().max(1.0) as usize;
            for i in 0..m {
                ts.push(a + (b - a) * i as f64 / m as f64);
            }
        };
        for k in 0..n {
            push_range(train.times[k], train.times[k + 1]);
        }
        let end = if self.settles {
            t_n
        } else {
            let end = t_n + self.window.max(self.spacing);
            push_range(t_n, end);
            end
        };
        ts.push(end);
        let ys: Vec<(f64, f64)> = ts.iter().map(|&t| self.at(train, &states, t)).collect();
        let mut out = vec![Extremum {
            time: 0.0,
            value: ys[0].0,
        }];
        for i in 1..ts.len() - 1 {
            let (a, b, c) = (ys[i - 1].0, ys[i].0, ys[i + 1].0);
            let is_max = b >= a && b >= c;
            let is_min = b <= a && b <= c;
            if !(is_max || is_min) || (a == b && b == c) {
                continue;
            }
            let sign = if is_max { 1.0 } else { -1.0 };
            out.push(self.refine(train, &states, ts[i - 1], ts[i + 1], sign));
        }
        out.push(Extremum {
            time: end,
            value: ys[ys.len() - 1].0,
        });
        out
    }

    /// The extremum of `sign·y` in [a, b] (a local maximum of the samples inside): bisection on
    /// the sign of `sign·y'` (positive before the maximum), to 1e-13 of b.
    fn refine(
        &self,
        train: &Train,
        states: &[DVector<f64>],
        a: f64,
        b: f64,
        sign: f64,
    ) -> Extremum {
        let (mut lo, mut hi) = (a, b);
        for _ in 0..80 {
            if hi - lo <= 1e-13 * b.max(1e-300) {
                break;
            }
            let mid = 0.5 * (lo + hi);
            if sign * self.at(train, states, mid).1 > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // the larger of the bracket's ends (a kink at a switch lies between them)
        let best = [lo, hi]
            .into_iter()
            .map(|t| (t, self.at(train, states, t).0))
            .max_by(|p, q| (sign * p.1).total_cmp(&(sign * q.1)))
            .unwrap_or((lo, 0.0));
        Extremum {
            time: best.0,
            value: best.1,
        }
    }

    /// The extremum of largest |y|.
    pub fn peak(&self, train: &Train) -> Extremum {
        self.extrema(train)
            .into_iter()
            .max_by(|p, q| p.value.abs().total_cmp(&q.value.abs()))
            .unwrap_or(Extremum {
                time: 0.0,
                value: 0.0,
            })
    }

    /// The local maximum of `sign·y` nearest `near` within ±`half` (s): the touch point of a
    /// structure. Samples the window at 64 points and refines the best.
    pub fn local_max(
        &self,
        train: &Train,
        states: &[DVector<f64>],
        near: f64,
        half: f64,
        sign: f64,
    ) -> Extremum {
        let (a, b) = ((near - half).max(0.0), near + half);
        let m = 64;
        let t = |i: usize| a + (b - a) * i as f64 / m as f64;
        let best = (0..=m)
            .max_by(|&i, &j| {
                (sign * self.at(train, states, t(i)).0)
                    .total_cmp(&(sign * self.at(train, states, t(j)).0))
            })
            .unwrap_or(0);
        let (lo, hi) = (t(best.saturating_sub(1)), t((best + 1).min(m)));
        self.refine(train, states, lo, hi, sign)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_model::Root;

    fn mode(w: f64, zeta: f64, dc: f64) -> Model {
        let p = Complex64::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        Model::from_roots(vec![Root::new(p, 1), Root::new(p.conj(), 1)], vec![], dc).unwrap()
    }

    /// The step response of ω²/(s² + 2ζωs + ω²) peaks at t = π/ω_d with 1 + e^{−ζπ/√(1−ζ²)}.
    #[test]
    fn the_step_response_peaks_at_its_closed_form_overshoot() {
        let (w, z) = (3.0, 0.1);
        let out = Output::new(0, &mode(w, z, 1.0), 2.0, &[], (-1.0, 1.0)).unwrap();
        let train = Train {
            times: &[0.0, 1e-300],
            levels: &[0.0],
            u_final: 1.0,
        };
        let p = out.peak(&train);
        let wd = w * (1.0f64 - z * z).sqrt();
        let expect = 1.0 + (-z * std::f64::consts::PI / (1.0f64 - z * z).sqrt()).exp();
        assert!((p.time - std::f64::consts::PI / wd).abs() < 1e-9, "{p:?}");
        assert!((p.value - expect).abs() < 1e-12, "{p:?} against {expect}");
    }

    /// The posicast command of an undamped mode (half the step at 0, the rest at π/ω): the
    /// mode rises to the final value at π/ω and stays (rest to rest): peak exactly 1, never
    /// more, and its pole counts as cancelled.
    #[test]
    fn a_posicast_command_brings_an_undamped_mode_to_rest_without_overshoot() {
        let w = 2.0;
        let model = mode(w, 0.0, 1.0);
        let poles: Vec<(Complex64, usize)> = vec![(Complex64::new(0.0, w), 1)];
        let out = Output::new(0, &model, 3.0, &poles, (-1.0, 1.0)).unwrap();
        assert!(
            out.settles,
            "the undamped mode's pole is cancelled by the plant's rows"
        );
        let t1 = std::f64::consts::PI / w;
        let train = Train {
            times: &[0.0, t1],
            levels: &[0.5],
            u_final: 1.0,
        };
        let p = out.peak(&train);
        assert!((p.value - 1.0).abs() < 1e-12, "{p:?}");
        let inside = out.extrema(&train);
        assert!(inside.iter().all(|e| e.value <= 1.0 + 1e-12), "{inside:?}");
    }

    #[test]
    fn outputs_that_would_not_stay_bounded_or_jump_are_refused() {
        let unstable =
            Model::from_roots(vec![Root::new(Complex64::new(0.0, 0.0), 1)], vec![], 1.0).unwrap();
        let e = Output::new(0, &unstable, 1.0, &[], (-1.0, 1.0)).unwrap_err();
        assert!(e.contains("does not decay"), "{e}");
        let proper = Model::from_roots(
            vec![Root::new(Complex64::new(-1.0, 0.0), 1)],
            vec![Root::new(Complex64::new(-2.0, 0.0), 1)],
            1.0,
        )
        .unwrap();
        let e = Output::new(0, &proper, 1.0, &[], (-1.0, 1.0)).unwrap_err();
        assert!(e.contains("strictly proper"), "{e}");
    }
}
