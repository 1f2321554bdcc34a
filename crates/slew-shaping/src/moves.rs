//! The moves built from slew's one [`Command`] type: the rigid-body baseline profiles, shaped
//! moves and the smooth (s-curve) baseline.

use crate::{Shaper, ShapingError};
use serde::{Deserialize, Serialize};
use slew_command::{derivative, Command, PolyPiece, Step};

/// The plant data a move needs: number of rigid-body poles, static gain of the non-rigid part
/// (`lim s^rbp G(s)`, s -> 0), actuator limits and the output change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MoveSpec {
    /// rigid-body poles (0, 1 or 2 supported)
    pub rigid_body_poles: usize,
    /// static gain of the non-rigid part
    pub dc_gain: f64,
    /// lower actuator limit
    pub u_min: f64,
    /// upper actuator limit
    pub u_max: f64,
    /// output change
    pub dy: f64,
}

impl MoveSpec {
    fn validate(&self) -> Result<(), ShapingError> {
        if !(self.u_min.is_finite() && self.u_max.is_finite() && self.u_min < self.u_max) {
            return Err(ShapingError::BadLimits {
                u_min: self.u_min,
                u_max: self.u_max,
            });
        }
        if !(self.dy.is_finite() && self.dy != 0.0) {
            return Err(ShapingError::BadMove(self.dy));
        }
        if !(self.dc_gain.is_finite() && self.dc_gain != 0.0) {
            return Err(ShapingError::BadGain(self.dc_gain));
        }
        if self.rigid_body_poles > 2 {
            return Err(ShapingError::TooManyRigidBodyPoles(self.rigid_body_poles));
        }
        Ok(())
    }

    /// `D = dy / dc_gain`: the "rigid-body distance" the command must integrate to.
    fn distance(&self) -> f64 {
        self.dy / self.dc_gain
    }

    /// Limits in the direction of motion: (accelerating level, decelerating level).
    fn levels(&self, scale: f64) -> Result<(f64, f64), ShapingError> {
        let (toward, back) = if self.distance() > 0.0 {
            (self.u_max, self.u_min)
        } else {
            (self.u_min, self.u_max)
        };
        if toward * self.distance() <= 0.0 {
            return Err(ShapingError::NoAuthority {
                u_min: self.u_min,
                u_max: self.u_max,
            });
        }
        Ok((toward * scale, back * scale))
    }
}

/// The unshaped minimum-time profile of the rigid-body part (the plain step or single pulse
/// baseline), with the limits multiplied by `scale` in (0, 1]:
/// * 0 rigid-body poles: the step `dy/dc` at t = 0 (must lie within the limits);
/// * 1 pole: one pulse at the limit toward the goal, of width `D / u` (`D = dy/dc`);
/// * 2 poles: bang-bang with accelerating level `u_a` for `t_a` and decelerating level `u_d` for
///   `t_d = r t_a`, `r = |u_a / u_d|`, `t_a = sqrt(2 D / (u_a (1 + r)))` (zero final velocity
///   and position `D`).
pub fn rigid_body_profile(spec: &MoveSpec, scale: f64) -> Result<Command, ShapingError> {
    spec.validate()?;
    let d = spec.distance();
    match spec.rigid_body_poles {
        0 => {
            if d < spec.u_min || d > spec.u_max {
                return Err(ShapingError::OutOfLimits {
                    required: d,
                    u_min: spec.u_min,
                    u_max: spec.u_max,
                });
            }
            Ok(Command::from_steps(vec![Step {
                time: 0.0,
                amplitude: d,
            }]))
        }
        1 => {
            let (u, _) = spec.levels(scale)?;
            let width = d / u;
            Ok(Command::from_steps(vec![
                Step {
                    time: 0.0,
                    amplitude: u,
                },
                Step {
                    time: width,
                    amplitude: -u,
                },
            ]))
        }
        _ => {
            let (ua, ud) = spec.levels(scale)?;
            if ud * ua >= 0.0 {
                return Err(ShapingError::NoAuthority {
                    u_min: spec.u_min,
                    u_max: spec.u_max,
                });
            }
            let r = (ua / ud).abs();
            let ta = (2.0 * d / (ua * (1.0 + r))).sqrt();
            let td = r * ta;
            Ok(Command::from_steps(vec![
                Step {
                    time: 0.0,
                    amplitude: ua,
                },
                Step {
                    time: ta,
                    amplitude: ud - ua,
                },
                Step {
                    time: ta + td,
                    amplitude: -ud,
                },
            ]))
        }
    }
}

/// A shaped move: the rigid-body profile convolved with the shaper, with the limits scaled down
/// (bisection on the scale) until the shaped command stays within `[u_min, u_max]`. For systems
/// without rigid-body poles the step is fixed by `dy`, so the move fails if the shaped step
/// leaves the limits.
pub fn shaped_move(spec: &MoveSpec, shaper: &Shaper) -> Result<Command, ShapingError> {
    let inside = |c: &Command| {
        let (lo, hi) = c.range();
        lo >= spec.u_min - 1e-12 * spec.u_min.abs().max(1.0)
            && hi <= spec.u_max + 1e-12 * spec.u_max.abs().max(1.0)
    };
    let full = rigid_body_profile(spec, 1.0)?.shaped(shaper.impulses())?;
    if inside(&full) {
        return Ok(full);
    }
    if spec.rigid_body_poles == 0 {
        let (lo, hi) = full.range();
        let required = if hi > spec.u_max { hi } else { lo };
        return Err(ShapingError::OutOfLimits {
            required,
            u_min: spec.u_min,
            u_max: spec.u_max,
        });
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut best = None;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let c = rigid_body_profile(spec, mid)?.shaped(shaper.impulses())?;
        if inside(&c) {
            lo = mid;
            best = Some(c);
        } else {
            hi = mid;
        }
    }
    best.ok_or(ShapingError::NoAuthority {
        u_min: spec.u_min,
        u_max: spec.u_max,
    })
}

/// The minimum-jerk position profile `s(x) = 10x^3 - 15x^4 + 6x^5`, in powers of `x`.
const MINIMUM_JERK: [f64; 6] = [0.0, 0.0, 0.0, 10.0, -15.0, 6.0];

/// The smooth (s-curve) baseline of Fig. 7.3: the minimum-jerk position profile
/// `s(x) = 10x^3 - 15x^4 + 6x^5`, `x = t/T`, differentiated once per rigid-body pole:
/// `u(t) = D s^(rbp)(t/T) / T^rbp`, `D = dy/dc`. `T` is the larger of `min_duration` and the
/// shortest duration that keeps `u` within the limits (peaks of `s'` and `s''` are 15/8 and
/// 10/sqrt(3)).
pub fn smooth_move(spec: &MoveSpec, min_duration: f64) -> Result<Command, ShapingError> {
    spec.validate()?;
    if !(min_duration.is_finite() && min_duration > 0.0) {
        return Err(ShapingError::BadDuration {
            what: "smooth move duration",
            value: min_duration,
        });
    }
    let d = spec.distance();
    let rbp = spec.rigid_body_poles;
    let t = match rbp {
        0 => {
            rigid_body_profile(spec, 1.0)?;
            min_duration
        }
        1 => {
            let (u, _) = spec.levels(1.0)?;
            min_duration.max(15.0 / 8.0 * d / u)
        }
        _ => {
            let (ua, ud) = spec.levels(1.0)?;
            let u = ua.abs().min(ud.abs());
            min_duration.max((10.0 / 3f64.sqrt() * d.abs() / u).sqrt())
        }
    };
    // D s^(rbp)(t/T) / T^rbp in powers of t: sigma_k D / T^(k + rbp), sigma = s^(rbp)
    let mut sigma = MINIMUM_JERK.to_vec();
    for _ in 0..rbp {
        sigma = derivative(&sigma);
    }
    let coeffs = sigma
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            if c == 0.0 {
                0.0
            } else {
                c * d / t.powi((k + rbp) as i32)
            }
        })
        .collect();
    let mut cmd = Command::default();
    if spec.rigid_body_poles == 0 {
        cmd.steps.push(Step {
            time: t,
            amplitude: d,
        });
    }
    cmd.pieces.push(PolyPiece {
        start: 0.0,
        end: t,
        coefficients: coeffs,
    });
    Ok(cmd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Mode, ShaperKind};

    fn spec(rbp: usize) -> MoveSpec {
        MoveSpec {
            rigid_body_poles: rbp,
            dc_gain: 2.0,
            u_min: -1.0,
            u_max: 1.5,
            dy: 1.0,
        }
    }

    /// Integral of u (q times) by fine quadrature, to check the rigid-body distance.
    fn moments(c: &Command, horizon: f64) -> (f64, f64) {
        let n = 200_000;
        let h = horizon / n as f64;
        let (mut i1, mut i2) = (0.0, 0.0);
        for k in 0..n {
            let t = (k as f64 + 0.5) * h;
            let u = c.value_at(t);
            i1 += u * h;
            i2 += u * (horizon - t) * h;
        }
        (i1, i2)
    }

    #[test]
    fn rigid_body_profiles_reach_the_distance() {
        let c1 = rigid_body_profile(&spec(1), 1.0).unwrap();
        assert!((moments(&c1, 3.0).0 - 0.5).abs() < 1e-4);
        let c2 = rigid_body_profile(&spec(2), 1.0).unwrap();
        let (v, x) = moments(&c2, 3.0);
        assert!(v.abs() < 1e-4 && (x - 0.5).abs() < 1e-4, "{v} {x}");
        assert!((c2.value_at(0.1) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn shaped_moves_stay_in_limits() {
        let m = Mode::new(1.0, 0.05);
        for kind in [ShaperKind::Zvd, ShaperKind::UmZv] {
            let s = kind.design(m).unwrap();
            for rbp in 0..=2 {
                let c = shaped_move(&spec(rbp), &s).unwrap();
                let (lo, hi) = c.range();
                assert!(
                    lo >= -1.0 - 1e-9 && hi <= 1.5 + 1e-9,
                    "{} {rbp}",
                    kind.name()
                );
            }
        }
    }

    #[test]
    fn smooth_moves_integrate_to_distance() {
        for rbp in 1..=2 {
            let c = smooth_move(&spec(rbp), 0.5).unwrap();
            let (lo, hi) = c.range();
            assert!(lo >= -1.0 - 1e-9 && hi <= 1.5 + 1e-9);
            let (v, x) = moments(&c, 4.0);
            if rbp == 1 {
                assert!((v - 0.5).abs() < 1e-4);
            } else {
                assert!(v.abs() < 1e-4 && (x - 0.5).abs() < 1e-4);
            }
        }
        let c0 = smooth_move(&spec(0), 0.5).unwrap();
        assert!((c0.value_at(0.25) - 0.25).abs() < 1e-12);
        assert!((c0.value_at(0.7) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn out_of_limits_step_is_an_error() {
        let mut s = spec(0);
        s.dy = 10.0;
        assert!(matches!(
            rigid_body_profile(&s, 1.0),
            Err(ShapingError::OutOfLimits { .. })
        ));
    }
}
