//! The checks of a `[system]` table and of a problem (`[design]` of the scenario, each demo
//! command's problem), with the key of every value they reject.

use slew_model::{Mode, Model, SystemSpec};
use slew_solver::Problem;

use super::error::{at, ensure, ConfigError, KeyError};

/// A `[system]` table at `key` as the model it describes: every number finite and in range
/// (keys down to `modes[i].zeta`), then the model built as the solver builds it
/// ([`SystemSpec::to_model`]: one form, proper, conjugate pairs, nonzero gain).
pub(crate) fn check_system(key: &str, s: &SystemSpec) -> Result<Model, ConfigError> {
    let finite = |name: &str, v: &[f64]| -> Result<(), ConfigError> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => ensure(false, format!("{key}.{name}[{i}]"), v[i], "a finite number"),
            None => Ok(()),
        }
    };
    finite("num", s.num.as_deref().unwrap_or(&[]))?;
    finite("den", s.den.as_deref().unwrap_or(&[]))?;
    finite("real_poles", s.real_poles.as_deref().unwrap_or(&[]))?;
    finite("real_zeros", s.real_zeros.as_deref().unwrap_or(&[]))?;
    for (name, pairs) in [("poles", &s.poles), ("zeros", &s.zeros)] {
        for (i, p) in pairs.as_deref().unwrap_or(&[]).iter().enumerate() {
            ensure(
                p.iter().all(|x| x.is_finite()),
                format!("{key}.{name}[{i}]"),
                p,
                "a root [re, im] of finite numbers",
            )?;
        }
    }
    for (name, modes) in [("modes", &s.modes), ("zero_modes", &s.zero_modes)] {
        for (i, m) in modes.as_deref().unwrap_or(&[]).iter().enumerate() {
            check_mode(&format!("{key}.{name}[{i}]"), m)?;
        }
    }
    for (name, g) in [("gain", s.gain), ("dc_gain", s.dc_gain)] {
        if let Some(g) = g {
            ensure(
                g.is_finite() && g != 0.0,
                format!("{key}.{name}"),
                g,
                "a finite, nonzero gain",
            )?;
        }
    }
    s.to_model().map_err(|e| at(key, KeyError::Model(e)))
}

fn check_mode(key: &str, m: &Mode) -> Result<(), ConfigError> {
    ensure(
        m.hz.is_finite() && m.hz > 0.0,
        format!("{key}.hz"),
        m.hz,
        "a natural frequency > 0 Hz",
    )?;
    ensure(
        m.zeta.is_finite() && m.zeta >= 0.0,
        format!("{key}.zeta"),
        m.zeta,
        "a damping ratio >= 0",
    )
}

/// A problem whose tables sit at `key` (`design`): the system realizable, `u_min < 0 < u_max`
/// finite, `dy` finite and nonzero, and the `[design]` options at `design_key` accepted by
/// [`Problem::validate`].
pub(crate) fn check_problem(key: &str, design_key: &str, p: &Problem) -> Result<(), ConfigError> {
    check_system(&format!("{key}.system"), &p.system)?;
    let l = &p.limits;
    ensure(
        l.u_min.is_finite() && l.u_min < 0.0,
        format!("{key}.limits.u_min"),
        l.u_min,
        "a finite lower limit < 0",
    )?;
    ensure(
        l.u_max.is_finite() && l.u_max > 0.0,
        format!("{key}.limits.u_max"),
        l.u_max,
        "a finite upper limit > 0",
    )?;
    ensure(
        p.motion.dy.is_finite() && p.motion.dy != 0.0,
        format!("{key}.move.dy"),
        p.motion.dy,
        "a finite, nonzero move",
    )?;
    // limits and move are checked above, so only the design options can fail here
    p.validate()
        .map_err(|e| at(design_key, KeyError::Problem(e)))
}
