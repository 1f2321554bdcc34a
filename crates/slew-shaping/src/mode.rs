//! The flexible modes the shapers are designed for: slew's one [`Mode`], which a shaper needs
//! underdamped.

use crate::ShapingError;
use slew_model::Mode;

/// `mode` if a shaper can be designed for it: a finite natural frequency > 0 and a damping
/// ratio in [0, 1) (an oscillating, not overdamped, mode).
pub fn underdamped(mode: Mode) -> Result<Mode, ShapingError> {
    if !(mode.hz.is_finite() && mode.hz > 0.0) {
        return Err(ShapingError::BadFrequency(mode.hz));
    }
    if !(mode.zeta.is_finite() && (0.0..1.0).contains(&mode.zeta)) {
        return Err(ShapingError::BadDamping(mode.zeta));
    }
    Ok(mode)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_underdamped_modes_are_accepted() {
        let m = Mode::new(1.0, 0.1);
        assert_eq!(underdamped(m), Ok(m));
        assert_eq!(underdamped(Mode::new(1.0, 0.0)).map(|m| m.zeta), Ok(0.0));
        for (hz, zeta, err) in [
            (-1.0, 0.0, ShapingError::BadFrequency(-1.0)),
            (0.0, 0.1, ShapingError::BadFrequency(0.0)),
            (1.0, 1.0, ShapingError::BadDamping(1.0)),
            (1.0, -0.1, ShapingError::BadDamping(-0.1)),
        ] {
            assert_eq!(underdamped(Mode { hz, zeta }), Err(err));
        }
        assert!(matches!(
            underdamped(Mode::new(f64::NAN, 0.0)),
            Err(ShapingError::BadFrequency(_))
        ));
    }

    #[test]
    fn pole_and_mode_round_trip() {
        let m = Mode::new(1.3, 0.1);
        let back = Mode::from_pole(m.pole());
        assert!((back.hz - 1.3).abs() < 1e-14 && (back.zeta - 0.1).abs() < 1e-14);
        assert!((m.damped_period() - 1.0 / (1.3 * (0.99f64).sqrt())).abs() < 1e-14);
        assert!((m.k() - (-0.1 * std::f64::consts::PI / 0.99f64.sqrt()).exp()).abs() < 1e-15);
        assert_eq!(m.scaled(2.0), Mode::new(2.6, 0.1));
    }
}
