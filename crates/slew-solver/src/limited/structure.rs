//! The level sequence and approximate switch times of a grid optimum.
//!
//! The grid LP's optimum sits at the levels {w_min, 0, w_max} except in the cells that hold
//! a switch. Cells within 1e-6 of the span of a level are runs of that level; the cells
//! between two runs of levels a and b carry a switch placed where the area matches,
//! `a θ + b (ℓ − θ) = ∫w` over those cells of length ℓ; between two runs of one level they
//! carry a short pulse of the level the area points to, of the length that matches it. For a
//! rate limit a zero run is a hold only where u sits at an amplitude limit (within 1e-3 of
//! the span); elsewhere it is read as part of a switch.

use super::{Extra, GridCommand, Posed};

/// One segment of the start: its level, its duration, and the amplitude limit u sits at
/// when the segment starts, if it is pinned there: a hold (level 0) or a touch point (a
/// ramp that reaches the limit and turns back at once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    pub level: f64,
    pub duration: f64,
    pub pin: Option<f64>,
}

/// The segments of a grid optimum (None if no run of a level was found).
pub(crate) fn segments(cmd: &GridCommand, posed: &Posed) -> Option<Vec<Segment>> {
    let h = cmd.horizon / cmd.cells as f64;
    let span = posed.w_max - posed.w_min;
    let levels = [posed.w_min, 0.0, posed.w_max];
    let classify = |w: f64| {
        levels
            .iter()
            .copied()
            .find(|l| (w - l).abs() <= 1e-6 * span)
    };
    // Runs (level, first cell, end cell) and the unclassified cells between them.
    let mut runs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &w) in cmd.w.iter().enumerate() {
        let Some(l) = classify(w) else { continue };
        match runs.last_mut() {
            Some(r) if r.0 == l && r.2 == i => r.2 = i + 1,
            _ => runs.push((l, i, i + 1)),
        }
    }
    if let Extra::Rate { u_min, u_max, .. } = posed.extra {
        // Zero runs away from the amplitude limits are not holds: drop them.
        let mut u = vec![0.0];
        for &w in &cmd.w {
            u.push(u.last().unwrap() + h * w);
        }
        let uspan = u_max - u_min;
        runs.retain(|r| {
            r.0 != 0.0 || {
                let at = u[r.1];
                (at - u_max).abs() <= 1e-3 * uspan || (at - u_min).abs() <= 1e-3 * uspan
            }
        });
    }
    // Segments in time: each run, with the gaps split by area.
    let area = |a: usize, b: usize| cmd.w[a..b].iter().sum::<f64>() * h;
    let mut segs: Vec<(f64, f64)> = Vec::new(); // (level, duration)
    let push = |segs: &mut Vec<(f64, f64)>, level: f64, d: f64| {
        if d <= 0.0 {
            return;
        }
        match segs.last_mut() {
            Some(s) if s.0 == level => s.1 += d,
            _ => segs.push((level, d)),
        }
    };
    // The rest before and after the command are runs of level 0 (waiting at rest is free):
    // the cells before the first run and after the last are gaps like any other.
    runs.insert(0, (0.0, 0, 0));
    runs.push((0.0, cmd.cells, cmd.cells));
    for pair in runs.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let len = (b.1 - a.2) as f64 * h;
        let gap = area(a.2, b.1);
        if a.0 != b.0 {
            let theta = ((gap - b.0 * len) / (a.0 - b.0)).clamp(0.0, len);
            push(&mut segs, a.0, theta);
            push(&mut segs, b.0, len - theta);
        } else if len > 0.0 {
            // a short pulse of another level inside one level's run
            let excess = gap - a.0 * len;
            let other = if excess > 0.0 {
                levels.iter().copied().find(|&l| l > a.0)
            } else {
                levels.iter().copied().rev().find(|&l| l < a.0)
            };
            match other {
                // a pulse shorter than a thousandth of a cell is the LP's noise
                Some(c) if (excess / (c - a.0)).abs() > 1e-3 * h => {
                    let d = (excess / (c - a.0)).clamp(0.0, len);
                    push(&mut segs, a.0, 0.5 * (len - d));
                    push(&mut segs, c, d);
                    push(&mut segs, a.0, 0.5 * (len - d));
                }
                _ => push(&mut segs, a.0, len),
            }
        }
        push(&mut segs, b.0, (b.2 - b.1) as f64 * h);
    }
    // Leading and trailing coasts do nothing for a rest-to-rest command.
    while segs.first().is_some_and(|s| s.0 == 0.0) {
        segs.remove(0);
    }
    while segs.last().is_some_and(|s| s.0 == 0.0) {
        segs.pop();
    }
    if segs.is_empty() {
        return None;
    }
    Some(with_holds(&segs, posed))
}

/// Marks the zero segments of a rate-limited command as holds at the limit u is nearest.
fn with_holds(segs: &[(f64, f64)], posed: &Posed) -> Vec<Segment> {
    let mut u = 0.0;
    segs.iter()
        .map(|&(level, duration)| {
            let pin = match posed.extra {
                Extra::Rate { u_min, u_max, .. } if level == 0.0 => {
                    Some(if u >= 0.0 { u_max } else { u_min })
                }
                _ => None,
            };
            u += level * duration;
            Segment {
                level,
                duration,
                pin,
            }
        })
        .collect()
}
