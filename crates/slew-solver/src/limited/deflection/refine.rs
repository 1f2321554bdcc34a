//! The exact command of a deflection-limited structure read from a grid optimum.
//!
//! Structure: segments at the amplitude limits and boundary arcs (runs of at least three
//! cells where a grid output sits at its bound and the command at its arc level
//! `±max_j/G_j(0)`), the cells between runs split by area as in
//! [`crate::limited::structure`]; then as many touch points as the durations leave free
//! (n durations, m rest-to-rest rows, r_j entry conditions per arc: n − m − Σ r_j touches),
//! taken from the grid command's local extrema nearest their bound.
//!
//! Newton on the square system F(d) = 0 in the durations d_k:
//!
//! ```text
//! R(τ(d)) − rhs = 0                                  (eqs. 3.16/3.36, τ_k = Σ_{i>=k} d_i)
//! (σ y_j(s) − max_j)/max_j = 0                       (each touch: s the local max of σ y_j)
//! (σ C x_j(t_k) − max_j)/max_j = 0,  C A^i x_j(t_k)/(max_j ω^i) = 0, 0 < i < r_j   (each arc)
//! ```
//!
//! with the Jacobian by central differences (a touch point's s is held while differencing:
//! by the envelope theorem that is its derivative), a step that keeps every duration
//! positive, and a segment that shrinks away removed. At the answer, the sensitivity of t_n
//! to each active bound, `dt_n/dδ = −1ᵀ J⁻¹ ∂F/∂δ` (δ loosens that bound alone; for an arc it
//! moves the arc level with it), must not be positive: loosening a bound cannot slow the move.

use nalgebra::{DMatrix, DVector};

use super::super::{GridCommand, Posed};
use super::output::{Extremum, Train};
use crate::constraints::{amplitudes, Equations};

/// Newton iterations per structure.
const MAX_ITER: usize = 60;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Bang,
    /// A boundary arc of output `output` at `sign·max`.
    Arc {
        output: usize,
        sign: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    level: f64,
    duration: f64,
    kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Touch {
    output: usize,
    sign: f64,
    time: f64,
}

/// An exact deflection-limited pulse train.
#[derive(Debug, Clone)]
pub(crate) struct Exact {
    pub times: Vec<f64>,
    pub levels: Vec<f64>,
    /// Number of active bounds (touch points and arcs).
    pub active: usize,
}

/// The exact command from a grid optimum, or why not.
pub(crate) fn solve(posed: &Posed, cmd: &GridCommand) -> Result<Exact, String> {
    let mut segs = structure(posed, cmd)?;
    let eq = Equations::new(&posed.dm, posed.dy);
    let mut extra: Vec<Touch> = Vec::new();
    let mut dropped: Vec<Touch> = Vec::new();
    for _ in 0..16 {
        let (touches, missing) = touches(posed, &eq, &segs, cmd, &extra, &dropped)?;
        let mut sys = System {
            posed,
            eq: &eq,
            levels: segs.iter().map(|s| s.level).collect(),
            kinds: segs.iter().map(|s| s.kind).collect(),
            touches,
            loosen: None,
        };
        let d0: Vec<f64> = segs.iter().map(|s| s.duration).collect();
        match sys.newton(d0) {
            Newton::Converged(d) => {
                let mut times = vec![0.0];
                for x in &d {
                    times.push(times.last().unwrap() + x);
                }
                if let Some((output, at)) = violation(posed, &times, &sys.levels) {
                    // a bound passed where no condition holds it: a short boundary arc there
                    // (relative degree 1), or a counter-pulse with a touch point on either
                    // side (the structure of a bang arc that meets its bound)
                    if extra.len() >= 8 {
                        return Err(format!(
                            "output {} passes its bound at t = {:.6} s ({:.9}) after 4 inserted pulses",
                            output, at.time, at.value
                        ));
                    }
                    for (s, x) in segs.iter_mut().zip(&d) {
                        s.duration = *x;
                    }
                    let t_n = times[times.len() - 1];
                    let k = times.partition_point(|&t| t <= at.time).saturating_sub(1);
                    let Some(seg) = segs.get(k).copied().filter(|s| s.kind == Kind::Bang) else {
                        return Err(format!(
                            "output {output} passes its bound at t = {:.6} s ({:.9}), outside a bang arc",
                            at.time, at.value
                        ));
                    };
                    let (before, after) = (at.time - times[k], times[k + 1] - at.time);
                    let eps = (1e-3 * t_n).min(0.5 * before).min(0.5 * after);
                    let sign = at.value.signum();
                    let o = &posed.outputs[output];
                    let arc_level = o
                        .arc
                        .map(|a| sign * o.max * a)
                        .filter(|l| *l > posed.w_min && *l < posed.w_max);
                    let bang = |level, duration| Segment {
                        level,
                        duration,
                        kind: Kind::Bang,
                    };
                    let middle = match arc_level {
                        // relative degree 1: the bound is held on a short boundary arc there
                        // (one more duration, its entry condition)
                        Some(level) if o.degree == 1 => Segment {
                            level,
                            duration: eps,
                            kind: Kind::Arc { output, sign },
                        },
                        // else a counter-pulse with a touch point on either side
                        _ => {
                            for time in [at.time - eps, at.time + eps] {
                                extra.push(Touch { output, sign, time });
                            }
                            let other = if seg.level == posed.w_max {
                                posed.w_min
                            } else {
                                posed.w_max
                            };
                            bang(other, eps)
                        }
                    };
                    segs.splice(
                        k..=k,
                        [
                            bang(seg.level, before - 0.5 * eps),
                            middle,
                            bang(seg.level, after - 0.5 * eps),
                        ],
                    );
                    continue;
                }
                match sys.check_signs(&d) {
                    Ok(()) => {}
                    // a touch point that holds the move back: not active; solve without it
                    Err((c, _)) if c < sys.touches.len() && dropped.len() < 8 => {
                        let t = sys.touches[c];
                        dropped.push(t);
                        extra.retain(|x| *x != t);
                        continue;
                    }
                    Err((_, why)) => return Err(why),
                }
                return Ok(Exact {
                    times,
                    levels: sys.levels.clone(),
                    active: sys.touches.len() + sys.arcs(),
                });
            }
            Newton::Merged(a, b, d) if dropped.len() < 8 => {
                for (sg, x) in segs.iter_mut().zip(&d) {
                    sg.duration = *x;
                }
                let (ta, tb) = (sys.touches[a], sys.touches[b]);
                let o = &posed.outputs[ta.output];
                let level = o
                    .arc
                    .map(|p| ta.sign * o.max * p)
                    .filter(|l| *l > posed.w_min && *l < posed.w_max);
                // the segment between the two: a boundary arc there, if the output has one
                let mid = 0.5 * (ta.time + tb.time);
                let mut start = 0.0;
                let k = segs.iter().position(|sg| {
                    start += sg.duration;
                    start > mid
                });
                match (level, k) {
                    (Some(level), Some(k)) if o.degree >= 2 && sys.kinds[k] == Kind::Bang => {
                        segs[k] = Segment {
                            level,
                            duration: segs[k].duration,
                            kind: Kind::Arc {
                                output: ta.output,
                                sign: ta.sign,
                            },
                        };
                        dropped.extend([ta, tb]);
                        extra.retain(|x| *x != ta && *x != tb);
                    }
                    _ => {
                        dropped.push(ta);
                        extra.retain(|x| *x != ta);
                    }
                }
            }
            Newton::Shrunk(k, d) => {
                for (s, x) in segs.iter_mut().zip(&d) {
                    s.duration = *x;
                }
                segs = without(segs, k)?;
            }
            // fewer extrema at a bound than the durations leave room for, and no stationary
            // point with that many: the grid's reading has a segment too many (a pulse or a
            // switch the LP smeared); drop the shortest
            Newton::Failed(why) if missing > 0 && segs.len() > 1 => {
                let k = (0..segs.len())
                    .min_by(|&a, &b| segs[a].duration.total_cmp(&segs[b].duration))
                    .unwrap_or(0);
                segs = without(segs, k).map_err(|e| format!("{why}; {e}"))?;
            }
            Newton::Merged(..) => return Err("touch points keep merging".into()),
            Newton::Failed(why) => return Err(why),
        }
    }
    Err("too many structure changes".into())
}

/// Segments of a grid optimum: runs of a level (a limit, or an arc level where the output
/// sits at its bound), the gaps between split by area.
fn structure(posed: &Posed, cmd: &GridCommand) -> Result<Vec<Segment>, String> {
    let n = cmd.cells;
    let h = cmd.horizon / n as f64;
    let span = posed.w_max - posed.w_min;
    let edges = super::edges(cmd);
    let u_final = posed.dm.final_level(posed.dy);
    let train = Train {
        times: &edges,
        levels: &cmd.w,
        u_final,
    };
    // (level, kind) of each cell, if it belongs to a run
    let mut cell: Vec<Option<(f64, Kind)>> = cmd
        .w
        .iter()
        .map(|&w| {
            [posed.w_min, posed.w_max]
                .into_iter()
                .find(|l| (w - l).abs() <= 1e-6 * span)
                .map(|l| (l, Kind::Bang))
        })
        .collect();
    for (j, o) in posed.outputs.iter().enumerate() {
        let Some(per_bound) = o.arc else { continue };
        let states = o.states(&train);
        let y: Vec<f64> = states.iter().map(|x| o.ss.output(x, 0.0)).collect();
        for sign in [1.0, -1.0] {
            let level = sign * o.max * per_bound;
            if !(level > posed.w_min && level < posed.w_max) {
                continue;
            }
            let mut e = 0;
            while e <= n {
                let active = |e: usize| sign * y[e] >= o.max * (1.0 - 1e-6);
                if !active(e) {
                    e += 1;
                    continue;
                }
                let first = e;
                while e <= n && active(e) {
                    e += 1;
                }
                let (c0, c1) = (first, e - 1); // cells c0..c1 have both edges active
                if c1 >= c0 + 2 {
                    let mean = cmd.w[c0..c1].iter().sum::<f64>() / (c1 - c0) as f64;
                    if (mean - level).abs() <= 5e-2 * span {
                        for c in cell.iter_mut().take(c1).skip(c0) {
                            *c = Some((level, Kind::Arc { output: j, sign }));
                        }
                    }
                }
            }
        }
    }
    // runs (level, kind, first cell, end cell), with rest before and after
    let mut runs: Vec<(f64, Kind, usize, usize)> = vec![(0.0, Kind::Bang, 0, 0)];
    for (i, c) in cell.iter().enumerate() {
        let Some((l, k)) = *c else { continue };
        match runs.last_mut() {
            Some(r) if r.0 == l && r.1 == k && r.3 == i && i > 0 => r.3 = i + 1,
            _ => runs.push((l, k, i, i + 1)),
        }
    }
    runs.push((u_final, Kind::Bang, n, n));
    let area = |a: usize, b: usize| cmd.w[a..b].iter().sum::<f64>() * h;
    let mut segs: Vec<Segment> = Vec::new();
    let mut push = |level: f64, kind: Kind, d: f64| {
        if d <= 0.0 {
            return;
        }
        match segs.last_mut() {
            Some(s) if s.level == level && s.kind == kind => s.duration += d,
            _ => segs.push(Segment {
                level,
                duration: d,
                kind,
            }),
        }
    };
    for pair in runs.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let len = (b.2 - a.3) as f64 * h;
        let gap = area(a.3, b.2);
        if len > 0.0 {
            if a.0 != b.0 {
                let theta = ((gap - b.0 * len) / (a.0 - b.0)).clamp(0.0, len);
                push(a.0, a.1, theta);
                push(b.0, b.1, len - theta);
            } else {
                // a short pulse at the limit the area points to
                let excess = gap - a.0 * len;
                let other = if excess > 0.0 {
                    posed.w_max
                } else {
                    posed.w_min
                };
                let d = (excess / (other - a.0)).clamp(0.0, len);
                if d > 1e-3 * h {
                    push(a.0, a.1, 0.5 * (len - d));
                    push(other, Kind::Bang, d);
                    push(a.0, a.1, 0.5 * (len - d));
                } else {
                    push(a.0, a.1, len);
                }
            }
        }
        push(b.0, b.1, (b.3 - b.2) as f64 * h);
    }
    // the rest before the command and the final level after it are not segments
    let rest = |s: &Segment, l: f64| s.level == l && s.kind == Kind::Bang;
    while segs.first().is_some_and(|s| rest(s, 0.0)) {
        segs.remove(0);
    }
    while segs.last().is_some_and(|s| rest(s, u_final)) {
        segs.pop();
    }
    if segs.is_empty() {
        return Err("no level sequence read from the grid optimum".into());
    }
    Ok(segs)
}

/// The touch points a structure leaves room for: the grid command's local extrema within 1 %
/// of their bounds, nearest first, away from its arcs (two, one on either side, for an
/// extremum at a counter-pulse), and how many more the durations would leave room for.
fn touches(
    posed: &Posed,
    eq: &Equations,
    segs: &[Segment],
    cmd: &GridCommand,
    extra: &[Touch],
    dropped: &[Touch],
) -> Result<(Vec<Touch>, usize), String> {
    let arcs: usize = segs
        .iter()
        .map(|s| match s.kind {
            Kind::Arc { output, .. } => posed.outputs[output].degree,
            Kind::Bang => 0,
        })
        .sum();
    let free = segs.len() as isize - eq.len() as isize - arcs as isize - extra.len() as isize;
    if free < 0 {
        return Err(format!(
            "{} segments cannot meet {} rows, {arcs} arc conditions and {} touch points at inserted pulses",
            segs.len(),
            eq.len(),
            extra.len()
        ));
    }
    let h = cmd.horizon / cmd.cells as f64;
    let edges = super::edges(cmd);
    let train = Train {
        times: &edges,
        levels: &cmd.w,
        u_final: posed.dm.final_level(posed.dy),
    };
    // candidate extrema: (closeness to the bound, touch)
    let mut cands: Vec<(f64, Touch)> = Vec::new();
    let mut t0 = 0.0;
    let arc_spans: Vec<(f64, f64)> = segs
        .iter()
        .filter_map(|s| {
            let span = (t0, t0 + s.duration);
            t0 += s.duration;
            matches!(s.kind, Kind::Arc { .. }).then_some(span)
        })
        .collect();
    for (j, o) in posed.outputs.iter().enumerate() {
        for e in o.extrema(&train) {
            let near = |t: f64| (e.time - t).abs() <= 2.0 * h;
            if e.time <= 0.0
                || arc_spans
                    .iter()
                    .any(|&(a, b)| e.time >= a - 2.0 * h && e.time <= b + 2.0 * h)
                || extra
                    .iter()
                    .chain(dropped)
                    .any(|x| x.output == j && near(x.time))
            {
                continue;
            }
            let gap = 1.0 - e.value.abs() / o.max;
            cands.push((
                gap,
                Touch {
                    output: j,
                    sign: e.value.signum(),
                    time: e.time,
                },
            ));
        }
    }
    cands.sort_by(|a, b| a.0.total_cmp(&b.0));
    // counter-pulses: a short bang segment between two of the other level, where a grid
    // shows one extremum at the bound for the two touch points on either side of the pulse
    let mut starts = vec![0.0];
    for sg in segs {
        starts.push(starts.last().unwrap_or(&0.0) + sg.duration);
    }
    let t_n = starts[segs.len()];
    let mut pulses: Vec<(f64, f64)> = (1..segs.len().saturating_sub(1))
        .filter(|&k| {
            let (a, b, c) = (segs[k - 1], segs[k], segs[k + 1]);
            [a.kind, b.kind, c.kind].iter().all(|k| *k == Kind::Bang)
                && a.level == c.level
                && b.duration < 0.1 * t_n
        })
        .map(|k| (starts[k], starts[k + 1]))
        .collect();
    let mut need = free as usize;
    let mut out: Vec<Touch> = Vec::new();
    for (gap, t) in cands {
        if need == 0 || gap > 1e-2 {
            break;
        }
        // the nearest counter-pulse (by its middle) within two cells of the extremum
        let near = pulses
            .iter()
            .enumerate()
            .filter(|(_, &(a, b))| t.time >= a - 2.0 * h && t.time <= b + 2.0 * h)
            .min_by(|(_, p), (_, q)| {
                let off = |&(a, b): &(f64, f64)| (0.5 * (a + b) - t.time).abs();
                off(p).total_cmp(&off(q))
            })
            .map(|(i, _)| i);
        match near {
            Some(i) if need >= 2 => {
                let (a, b) = pulses.swap_remove(i);
                let d = 0.25 * (b - a);
                out.push(Touch { time: a - d, ..t });
                out.push(Touch { time: b + d, ..t });
                need -= 2;
            }
            _ => {
                out.push(t);
                need -= 1;
            }
        }
    }
    out.extend_from_slice(extra);
    out.sort_by(|a, b| a.time.total_cmp(&b.time));
    Ok((out, need))
}

/// The worst extremum of a pulse train past its output's bound, if any.
fn violation(posed: &Posed, times: &[f64], levels: &[f64]) -> Option<(usize, Extremum)> {
    let train = Train {
        times,
        levels,
        u_final: posed.dm.final_level(posed.dy),
    };
    posed
        .outputs
        .iter()
        .enumerate()
        .filter_map(|(j, o)| {
            let p = o.peak(&train);
            let excess = p.value.abs() / o.max - 1.0;
            (excess > super::BOUND_TOLERANCE).then_some((excess, j, p))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, j, p)| (j, p))
}

/// `segs` without segment k, equal neighbours merged.
fn without(mut segs: Vec<Segment>, k: usize) -> Result<Vec<Segment>, String> {
    segs.remove(k);
    let mut out: Vec<Segment> = Vec::new();
    for s in segs {
        match out.last_mut() {
            Some(p) if p.level == s.level && p.kind == s.kind => p.duration += s.duration,
            _ => out.push(s),
        }
    }
    if out.is_empty() {
        return Err("every segment shrank away".into());
    }
    Ok(out)
}

/// The largest step fraction (at most 1) that keeps every duration above a tenth of its
/// value (fraction to the boundary, 0.9), and the duration that limits it.
fn to_boundary(d: &[f64], step: &[f64]) -> (f64, Option<usize>) {
    let mut amax: f64 = 1.0;
    let mut blocking = None;
    for (k, (&dk, &sk)) in d.iter().zip(step).enumerate() {
        if sk < 0.0 && 0.9 * dk / -sk < amax {
            amax = 0.9 * dk / -sk;
            blocking = Some(k);
        }
    }
    (amax, blocking)
}

enum Newton {
    Converged(Vec<f64>),
    /// Touch points (a, b) of one output have run into each other (one maximum, or a boundary
    /// arc between them), at durations d.
    Merged(usize, usize, Vec<f64>),
    /// Segment k shrinks to nothing (durations at that point).
    Shrunk(usize, Vec<f64>),
    Failed(String),
}

/// The conditions of one structure.
struct System<'a> {
    posed: &'a Posed,
    eq: &'a Equations,
    levels: Vec<f64>,
    kinds: Vec<Kind>,
    touches: Vec<Touch>,
    /// (active bound, δ): that bound loosened by δ (for the sensitivities).
    loosen: Option<(usize, f64)>,
}

impl System<'_> {
    /// Two touch points of the same output and sign closer than its sample spacing.
    fn merged(&self) -> Option<(usize, usize)> {
        let t = &self.touches;
        (0..t.len()).find_map(|a| {
            (0..a)
                .find(|&b| {
                    t[a].output == t[b].output
                        && t[a].sign == t[b].sign
                        && (t[a].time - t[b].time).abs() < self.posed.outputs[t[a].output].spacing
                })
                .map(|b| (b, a))
        })
    }

    fn arcs(&self) -> usize {
        self.kinds
            .iter()
            .filter(|k| matches!(k, Kind::Arc { .. }))
            .count()
    }

    /// The output of touch/arc number `c`.
    fn bound_output(&self, c: usize) -> usize {
        match c.checked_sub(self.touches.len()) {
            None => self.touches[c].output,
            Some(a) => self
                .kinds
                .iter()
                .filter_map(|k| match k {
                    Kind::Arc { output, .. } => Some(*output),
                    Kind::Bang => None,
                })
                .nth(a)
                .unwrap_or(0),
        }
    }

    /// The bound of touch/arc number `c` (touches first, then arcs in time order).
    fn bound(&self, c: usize, max: f64) -> f64 {
        match self.loosen {
            Some((which, delta)) if which == c => max + delta,
            _ => max,
        }
    }

    /// Levels with each arc's level at its (possibly loosened) bound.
    fn levels(&self) -> Vec<f64> {
        let mut arc = self.touches.len();
        self.kinds
            .iter()
            .zip(&self.levels)
            .map(|(k, &l)| match *k {
                Kind::Bang => l,
                Kind::Arc { output, sign } => {
                    let o = &self.posed.outputs[output];
                    let b = self.bound(arc, o.max);
                    arc += 1;
                    sign * b * o.arc.unwrap_or(0.0)
                }
            })
            .collect()
    }

    /// F(d) of the module docs; with `track`, each touch's time moves to its new maximum.
    fn residual(&mut self, d: &[f64], track: bool) -> DVector<f64> {
        let n = d.len();
        let mut tau = vec![0.0; n + 1];
        for k in (0..n).rev() {
            tau[k] = tau[k + 1] + d[k];
        }
        let levels = self.levels();
        let u_final = self.eq.u_final;
        let a = amplitudes(&levels, u_final);
        let rows = self.eq.residual(&tau, &a, &[]);
        let times: Vec<f64> = tau.iter().map(|t| tau[0] - t).collect();
        let train = Train {
            times: &times,
            levels: &levels,
            u_final,
        };
        let mut out: Vec<f64> = rows.iter().copied().collect();
        let states: Vec<_> = self
            .posed
            .outputs
            .iter()
            .map(|o| o.states(&train))
            .collect();
        for c in 0..self.touches.len() {
            let t = self.touches[c];
            let o = &self.posed.outputs[t.output];
            // the window: a quarter of the output's fastest period, less than halfway to the
            // next touch point of the same output (two touches must not find one maximum)
            let gap = self
                .touches
                .iter()
                .enumerate()
                .filter(|&(i, u)| i != c && u.output == t.output)
                .map(|(_, u)| (u.time - t.time).abs())
                .fold(f64::INFINITY, f64::min);
            let half = (8.0 * o.spacing).min(0.45 * gap);
            let e = o.local_max(&train, &states[t.output], t.time, half, t.sign);
            if track {
                self.touches[c].time = e.time;
            }
            out.push((t.sign * e.value - self.bound(c, o.max)) / o.max);
        }
        let mut arc = self.touches.len();
        for (k, kind) in self.kinds.iter().enumerate() {
            let Kind::Arc { output, sign } = *kind else {
                continue;
            };
            let o = &self.posed.outputs[output];
            let x = &states[output][k];
            let omega = 2.0 * std::f64::consts::PI / (32.0 * o.spacing);
            out.push((sign * o.ss.output(x, 0.0) - self.bound(arc, o.max)) / o.max);
            let mut ax = x.clone();
            for i in 1..o.degree {
                ax = &o.ss.a * ax;
                out.push(o.ss.output(&ax, 0.0) / (o.max * omega.powi(i as i32)));
            }
            arc += 1;
        }
        DVector::from_vec(out)
    }

    fn jacobian(&mut self, d: &[f64]) -> DMatrix<f64> {
        let n = d.len();
        let t_n: f64 = d.iter().sum();
        let mut cols = Vec::with_capacity(n);
        for k in 0..n {
            let step = 1e-7 * t_n;
            let mut plus = d.to_vec();
            let mut minus = d.to_vec();
            plus[k] += step;
            minus[k] -= step.min(0.5 * d[k]);
            let (fp, fm) = (self.residual(&plus, false), self.residual(&minus, false));
            cols.push((fp - fm) / (plus[k] - minus[k]));
        }
        DMatrix::from_columns(&cols)
    }

    fn newton(&mut self, mut d: Vec<f64>) -> Newton {
        let n = d.len();
        let m = self.eq.len();
        let want = m + self.touches.len() + self.arc_conditions();
        if want > n {
            return Newton::Failed(format!("{n} durations for {want} conditions"));
        }
        if want < n {
            return self.stationary(d);
        }
        let row_scale = 1.0 + self.eq.rows.iter().map(|r| r.rhs.abs()).fold(0.0, f64::max);
        let mut f = self.residual(&d, true);
        for _ in 0..MAX_ITER {
            let rows = f.rows(0, m).amax();
            let bounds = if n > m { f.rows(m, n - m).amax() } else { 0.0 };
            if rows <= 1e-12 * row_scale && bounds <= 1e-11 {
                return Newton::Converged(d);
            }
            if let Some(c) = self.merged() {
                return Newton::Merged(c.0, c.1, d);
            }
            let j = self.jacobian(&d);
            let Some(step) = j
                .clone()
                .lu()
                .solve(&(-&f))
                .filter(|s| s.iter().all(|v| v.is_finite()))
            else {
                return Newton::Failed("singular Jacobian".into());
            };
            let t_n: f64 = d.iter().sum();
            let (amax, blocking) = to_boundary(&d, step.as_slice());
            if let Some(k) = blocking {
                if amax < 1e-2 && d[k] < 1e-3 * t_n {
                    return Newton::Shrunk(k, d);
                }
            }
            let norm0 = f.norm();
            let mut alpha = amax;
            let mut accepted = false;
            for _ in 0..30 {
                let trial: Vec<f64> = d
                    .iter()
                    .zip(step.iter())
                    .map(|(x, s)| x + alpha * s)
                    .collect();
                let saved = self.touches.clone();
                let f2 = self.residual(&trial, true);
                if f2.norm() < (1.0 - 1e-4 * alpha) * norm0 {
                    d = trial;
                    f = f2;
                    accepted = true;
                    break;
                }
                self.touches = saved;
                alpha *= 0.5;
            }
            if !accepted {
                if let Some(k) = (0..n).min_by(|&x, &y| d[x].total_cmp(&d[y])) {
                    if d[k] < 1e-3 * t_n {
                        return Newton::Shrunk(k, d);
                    }
                }
                return Newton::Failed(format!("Newton stalled at a residual of {norm0:.3e}"));
            }
        }
        Newton::Failed(format!(
            "Newton did not converge in {MAX_ITER} iterations (residual {:.3e})",
            f.norm()
        ))
    }

    /// With more durations than conditions: Newton on the KKT conditions of
    /// `min Σ d_k s.t. F(d) = 0`, `1 + Jᵀλ = 0` and `F = 0`, the Hessian of λᵀF by central
    /// differences of Jᵀλ, a merit of both residuals.
    fn stationary(&mut self, mut d: Vec<f64>) -> Newton {
        let n = d.len();
        let m = self.eq.len();
        let row_scale = 1.0 + self.eq.rows.iter().map(|r| r.rhs.abs()).fold(0.0, f64::max);
        let ones = DVector::from_element(n, 1.0);
        let mut f = self.residual(&d, true);
        let c = f.len();
        let mut j = self.jacobian(&d);
        let Ok(mut lam) = j.transpose().svd(true, true).solve(&(-&ones), 1e-14) else {
            return Newton::Failed("no multipliers at the start".into());
        };
        let merit = |f: &DVector<f64>, g: &DVector<f64>, lam: &DVector<f64>| {
            (g.norm() / (1.0 + lam.amax())).powi(2) + f.norm_squared()
        };
        for _ in 0..MAX_ITER {
            let g = &ones + j.transpose() * &lam;
            let bounds = if c > m { f.rows(m, c - m).amax() } else { 0.0 };
            if f.rows(0, m).amax() <= 1e-12 * row_scale
                && bounds <= 1e-11
                && g.amax() <= 1e-8 * (1.0 + lam.amax())
            {
                return Newton::Converged(d);
            }
            if let Some(c) = self.merged() {
                return Newton::Merged(c.0, c.1, d);
            }
            let t_n: f64 = d.iter().sum();
            let mut h = DMatrix::zeros(n, n);
            for k in 0..n {
                let dh = (1e-5 * t_n).min(0.5 * d[k]);
                let (mut plus, mut minus) = (d.clone(), d.clone());
                plus[k] += dh;
                minus[k] -= dh;
                let gp = self.jacobian(&plus).transpose() * &lam;
                let gm = self.jacobian(&minus).transpose() * &lam;
                h.set_column(k, &((gp - gm) / (2.0 * dh)));
            }
            let h = 0.5 * (&h + h.transpose());
            let mut kkt = DMatrix::zeros(n + c, n + c);
            kkt.view_mut((0, 0), (n, n)).copy_from(&h);
            kkt.view_mut((0, n), (n, c)).copy_from(&j.transpose());
            kkt.view_mut((n, 0), (c, n)).copy_from(&j);
            let mut rhs = DVector::zeros(n + c);
            rhs.rows_mut(0, n).copy_from(&(-&g));
            rhs.rows_mut(n, c).copy_from(&(-&f));
            let step = match kkt.clone().lu().solve(&rhs) {
                Some(s) if s.iter().all(|v| v.is_finite()) => s,
                _ => match kkt.svd(true, true).solve(&rhs, 1e-14) {
                    Ok(s) => s,
                    Err(_) => return Newton::Failed("singular KKT matrix".into()),
                },
            };
            let (amax, blocking) = to_boundary(&d, step.as_slice());
            if let Some(k) = blocking.filter(|&k| amax < 1e-2 && d[k] < 1e-3 * t_n) {
                return Newton::Shrunk(k, d);
            }
            let m0 = merit(&f, &g, &lam);
            let mut alpha = amax;
            let mut accepted = false;
            for _ in 0..30 {
                let trial: Vec<f64> = (0..n).map(|k| d[k] + alpha * step[k]).collect();
                let saved = self.touches.clone();
                let f2 = self.residual(&trial, true);
                let j2 = self.jacobian(&trial);
                let l2 = &lam + alpha * step.rows(n, c);
                let g2 = &ones + j2.transpose() * &l2;
                if merit(&f2, &g2, &l2) < (1.0 - 1e-4 * alpha) * m0 {
                    (d, f, j, lam) = (trial, f2, j2, l2);
                    accepted = true;
                    break;
                }
                self.touches = saved;
                alpha *= 0.5;
            }
            if !accepted {
                if let Some(k) = (0..n)
                    .filter(|&k| d[k] < 1e-3 * t_n)
                    .min_by(|&x, &y| d[x].total_cmp(&d[y]))
                {
                    return Newton::Shrunk(k, d);
                }
                return Newton::Failed(format!(
                    "KKT Newton stalled at a merit of {m0:.3e} ({n} durations, {c} conditions)"
                ));
            }
        }
        Newton::Failed(format!(
            "KKT Newton did not converge in {MAX_ITER} iterations"
        ))
    }

    fn arc_conditions(&self) -> usize {
        self.kinds
            .iter()
            .map(|k| match k {
                Kind::Arc { output, .. } => self.posed.outputs[*output].degree,
                Kind::Bang => 0,
            })
            .sum()
    }

    /// `dt_n/dδ <= 0` for every active bound (module docs); else the first bound with the
    /// wrong sign and the reason.
    fn check_signs(&mut self, d: &[f64]) -> Result<(), (usize, String)> {
        let j = self.jacobian(d);
        let ones = DVector::from_element(d.len(), 1.0);
        // Jᵀλ = 1 (least squares: consistent at a stationary point with more durations)
        let Ok(lambda) = j.transpose().svd(true, true).solve(&ones, 1e-14) else {
            return Err((usize::MAX, "singular Jacobian at the answer".into()));
        };
        let base = self.residual(d, false);
        let t_n: f64 = d.iter().sum();
        for c in 0..self.touches.len() + self.arcs() {
            let max = self.posed.outputs[self.bound_output(c)].max;
            let delta = 1e-6 * max;
            self.loosen = Some((c, delta));
            let moved = self.residual(d, false);
            self.loosen = None;
            let dfd = (moved - &base) / delta;
            let sens = -lambda.dot(&dfd);
            if sens > 1e-6 * t_n / max {
                return Err((
                    c,
                    format!(
                        "active bound {c} has a multiplier of the wrong sign (dt_n/dmax = {sens:.3e} s per unit): loosening it would slow the move"
                    ),
                ));
            }
        }
        Ok(())
    }
}
