//! Seconds from a peer, a configuration or a flag, made a [`Duration`] only once checked.
//!
//! `Duration::from_secs_f64` panics on NaN, a negative value or one beyond `u64::MAX` s; every
//! such value slew receives goes through [`duration`] instead, and is refused with a
//! [`BadSeconds`] that names where it came from. (The configuration's seconds are checked
//! with their key when it is loaded: `crate::config`.)

use std::time::Duration;

/// Seconds that are not a duration slew accepts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} = {value} s is not accepted: expected a finite time 0 to {max_s} s")]
pub struct BadSeconds {
    /// Where the value came from: a flag (`--duration`) or a peer's field.
    pub what: &'static str,
    pub value: f64,
    pub max_s: f64,
}

/// `value` seconds as a [`Duration`] if it is finite and within `0 ..= max_s`.
pub fn duration(what: &'static str, value: f64, max_s: f64) -> Result<Duration, BadSeconds> {
    let bad = BadSeconds { what, value, max_s };
    if !(value.is_finite() && (0.0..=max_s).contains(&value)) {
        return Err(bad);
    }
    Duration::try_from_secs_f64(value).map_err(|_| bad)
}

/// The longest `--duration` of a node run, seconds (a year).
pub const MAX_RUN_S: f64 = 365.0 * 86_400.0;

/// `clap` parser of a node's `--duration SECONDS`: finite, 0 to [`MAX_RUN_S`].
pub fn parse_run_seconds(s: &str) -> Result<Duration, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    duration("--duration", v, MAX_RUN_S).map_err(|e| e.to_string())
}

/// `clap` parser of any other seconds flag (`slew send --hold`, `--timeout`): finite, 0 to
/// [`MAX_RUN_S`] (clap names the flag in its error).
pub fn parse_seconds(s: &str) -> Result<Duration, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    duration("the value", v, MAX_RUN_S).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_finite_times_in_range_are_durations() {
        assert_eq!(duration("t", 1.5, 10.0), Ok(Duration::from_millis(1500)));
        assert_eq!(duration("t", 0.0, 10.0), Ok(Duration::ZERO));
        for v in [
            f64::NAN,
            -f64::NAN,
            -1.0,
            -0.0 - 1e-300,
            10.5,
            f64::INFINITY,
            1e300,
        ] {
            let e = duration("peer.field", v, 10.0).unwrap_err();
            assert_eq!(e.what, "peer.field");
            assert!(e.to_string().starts_with("peer.field = "), "{e}");
        }
        // beyond what a Duration holds, even if the bound allows it
        assert!(duration("t", 1e20, f64::MAX).is_err());
    }

    #[test]
    fn the_duration_flag_is_checked_when_parsed() {
        assert_eq!(parse_run_seconds("2.5"), Ok(Duration::from_millis(2500)));
        for s in ["nan", "NaN", "-1", "inf", "1e300", "x", ""] {
            let e = parse_run_seconds(s).unwrap_err();
            assert!(!e.is_empty(), "{s}");
        }
        assert!(parse_run_seconds("nan").unwrap_err().contains("--duration"));
    }
}
