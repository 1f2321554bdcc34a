//! `sync = "arrival"`: the axes of one move arrive at one instant.
//!
//! **Why a limit scale.** For a linear plant the command `s·u` moves the output by `s·dy`, and
//! stays within `s·(u_min, u_max)` exactly when `u` stays within the limits. So the command of a
//! kind designed as the fastest under its limits (time-optimal, robust, tail-limited, the
//! shaped and staircase relatives) at limits scaled by `s ∈ (0, 1]` for a move `dy` is `s`
//! times its command at the original limits for the move `dy / s`: a larger move, never a
//! faster one. Its arrival time `t(s)` grows as `s` shrinks (for the rigid body
//! `t(s) = t(1) / √s`). The slowest axis keeps its command and arrival `T`; every other axis
//! is solved again at the scale `s*` with `t(s*) = T`.
//!
//! **Search.** `t(s)` is bracketed on `ln s ∈ [ln S_MIN, 0]` and the root of `t(s) − T` found
//! by false position with the Illinois modification (superlinear, and the bracket never
//! lost), to [`ARRIVAL_TOL_S`]. **Verification**: the command returned is the one solved (and
//! verified by the solver, as every command is) at `s*`, and its arrival is within the tolerance
//! of `T`; a kind whose arrival does not grow as the limits shrink (a step, a shaper of a step:
//! `t(S_MIN) < T`) or jumps past `T` (a command on a sampling grid) is an error naming the
//! arrival it can reach, never a silently unsynchronised move.

/// The smallest limit scale tried: an axis slowed by more than `1/√S_MIN ≈ 32` (rigid body)
/// is more likely a mistake in its problem than a wish.
pub const S_MIN: f64 = 1e-3;

/// Arrival times count as equal to this (s): far below the 2 ms tick.
pub const ARRIVAL_TOL_S: f64 = 1e-9;

/// At most this many solves per axis.
const MAX_EVALS: usize = 80;

/// Why an axis cannot be made to arrive at the target time.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SyncError<E> {
    /// Designing at a scale failed.
    #[error("{0}")]
    Design(E),
    /// Even at the smallest feasible limit scale (at least [`S_MIN`]) the command arrives
    /// before the target.
    #[error("its arrival does not grow enough as the limits shrink: {reached:.6} s at limits scaled by {scale:.3e} (the smallest tried), the slowest axis arrives at {target:.6} s")]
    NotSlowable {
        reached: f64,
        target: f64,
        scale: f64,
    },
    /// The arrival jumps past the target (no scale gives it to the tolerance).
    #[error("no limit scale makes it arrive at {target:.9} s (nearest {nearest:.9} s at scale {scale:.9}): its arrival time jumps")]
    Jumps {
        target: f64,
        nearest: f64,
        scale: f64,
    },
}

/// The scale `s ∈ [S_MIN, 1]` at which `design(s)` (returning the arrival time of the command
/// designed at limits `s·(u_min, u_max)`, and that command) arrives at `target`, with that
/// command (module doc). `design(1.0)` must arrive no later than `target`.
pub fn scale_for_arrival<P, E>(
    mut design: impl FnMut(f64) -> Result<(f64, P), E>,
    target: f64,
) -> Result<(f64, P), SyncError<E>> {
    let mut eval = |x: f64| -> Result<(f64, P), SyncError<E>> {
        let (t, p) = design(x.exp()).map_err(SyncError::Design)?;
        Ok((t - target, p))
    };
    let (mut xb, (mut fb, pb)) = (0.0f64, eval(0.0)?);
    if fb.abs() <= ARRIVAL_TOL_S {
        return Ok((1.0, pb));
    }
    // the nearest arrival seen (|error|, ln s, error), for the error message
    let mut best = (fb.abs(), 0.0, fb);
    let (mut xa, mut fa) = match eval(S_MIN.ln()) {
        Ok((f, p)) if f.abs() <= ARRIVAL_TOL_S => return Ok((S_MIN, p)),
        Ok((f, _)) if f < 0.0 => {
            return Err(SyncError::NotSlowable {
                reached: f + target,
                target,
                scale: S_MIN,
            })
        }
        Ok((f, _)) => (S_MIN.ln(), f),
        // small scales can be infeasible (a plant with a finite DC gain needs its steady
        // command dy / G(0) inside the limits, and gets slower without bound as the limits
        // approach it): bisect for a feasible scale slower than the target
        Err(_) => {
            let (mut bad, mut good, mut f_good) = (S_MIN.ln(), 0.0f64, fb);
            loop {
                let x = 0.5 * (bad + good);
                match eval(x) {
                    Err(_) => bad = x,
                    Ok((f, p)) if f.abs() <= ARRIVAL_TOL_S => return Ok((x.exp(), p)),
                    Ok((f, _)) if f > 0.0 => break (x, f),
                    Ok((f, _)) => (good, f_good) = (x, f),
                }
                if good - bad <= 1e-13 {
                    return Err(SyncError::NotSlowable {
                        reached: f_good + target,
                        target,
                        scale: good.exp(),
                    });
                }
            }
        }
    };
    // f(xa) > 0 (slower than the target), f(xb) < 0 (faster)
    let mut side = 0i8;
    for _ in 0..MAX_EVALS {
        let x = if fa.is_finite() && fb.is_finite() && fa != fb {
            (xa * fb - xb * fa) / (fb - fa)
        } else {
            0.5 * (xa + xb)
        };
        // a step stuck at an end of the bracket (or outside it) falls back to bisection
        let x = if x > xa.min(xb) && x < xa.max(xb) {
            x
        } else {
            0.5 * (xa + xb)
        };
        let (f, p) = eval(x)?;
        if f.abs() <= ARRIVAL_TOL_S {
            return Ok((x.exp(), p));
        }
        if f.abs() < best.0 {
            best = (f.abs(), x, f);
        }
        if f > 0.0 {
            (xa, fa) = (x, f);
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        } else {
            (xb, fb) = (x, f);
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        }
        if (xb - xa).abs() <= 1e-15 {
            break;
        }
    }
    Err(SyncError::Jumps {
        target,
        nearest: target + best.2,
        scale: best.1.exp(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rigid_body_scale_is_the_square_of_the_time_ratio() {
        // bang-bang of 1/s^2: t(s) = t1 / sqrt(s), so t(s*) = T at s* = (t1 / T)^2
        let (t1, target) = (0.4, 1.3);
        let mut evals = 0;
        let (s, t) = scale_for_arrival(
            |s: f64| {
                evals += 1;
                Ok::<_, ()>((t1 / s.sqrt(), t1 / s.sqrt()))
            },
            target,
        )
        .unwrap();
        assert!((s - (t1 / target).powi(2)).abs() < 1e-8, "{s}");
        assert!((t - target).abs() <= ARRIVAL_TOL_S);
        assert!(evals < 20, "{evals} evaluations");
    }

    #[test]
    fn already_there_is_scale_one() {
        let r = scale_for_arrival(|_| Ok::<_, ()>((2.0, "same")), 2.0);
        assert_eq!(r, Ok((1.0, "same")));
    }

    #[test]
    fn an_arrival_that_ignores_the_limits_is_refused() {
        let r = scale_for_arrival(|_| Ok::<_, ()>((0.25, ())), 1.0);
        assert_eq!(
            r,
            Err(SyncError::NotSlowable {
                reached: 0.25,
                target: 1.0,
                scale: S_MIN
            })
        );
    }

    #[test]
    fn an_arrival_on_a_grid_that_jumps_past_the_target_is_refused() {
        // sampled on a 10 ms grid: ceil(t / 0.01) 0.01 never equals 1.0055
        let r = scale_for_arrival(
            |s: f64| Ok::<_, ()>(((0.5 / s.sqrt() / 0.01).ceil() * 0.01, ())),
            1.0055,
        );
        match r {
            Err(SyncError::Jumps { nearest, .. }) => {
                assert!((nearest - 1.0055).abs() < 0.0051, "{nearest}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn infeasible_small_scales_are_skipped_up_to_the_feasible_boundary() {
        // first-order plant 1/(s+1), steady command 0.5, limit s: t(s) = ln(s / (s - 0.5)),
        // infeasible for s <= 0.5 and slower without bound as s -> 0.5
        let t = |s: f64| {
            if s <= 0.5 {
                Err("steady command outside the limits")
            } else {
                Ok(((s / (s - 0.5)).ln(), ()))
            }
        };
        let target = 3.0;
        let (s, ()) = scale_for_arrival(t, target).unwrap();
        let want = 0.5 / (1.0 - (-target).exp());
        assert!((s - want).abs() < 1e-8, "{s} vs {want}");
    }

    #[test]
    fn a_design_that_fails_everywhere_below_one_is_not_slowable() {
        let r = scale_for_arrival(
            |s: f64| if s < 1.0 { Err("no") } else { Ok((1.0, ())) },
            3.0,
        );
        assert!(
            matches!(r, Err(SyncError::NotSlowable { reached, .. }) if reached == 1.0),
            "{r:?}"
        );
    }
}
