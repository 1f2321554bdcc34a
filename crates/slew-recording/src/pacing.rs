//! Replay pacing: when each message is due, as a pure function of the recorded log times.
//!
//! Message i of pass p is due at the absolute deadline
//! `t0 + p T + (log_time_i - origin) / rate`, where `origin = first log time + start` and
//! `T = span / rate + mean interval / rate` (the pass length plus one mean message interval,
//! so that the first message of a new pass does not coincide with the last of the previous
//! one). Deadlines are absolute (from `t0`), never relative to the previous message, so
//! lateness does not accumulate.

/// Options of the pacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pacing {
    /// Speed factor (> 0; 2 = twice as fast).
    pub rate: f64,
    /// Skip the first `start_s` seconds of the recording.
    pub start_s: f64,
    /// Start again after the last message, forever (or `passes` times).
    pub looping: bool,
    /// With `looping`: the number of passes (`None` = unlimited).
    pub passes: Option<u64>,
}

impl Default for Pacing {
    fn default() -> Self {
        Pacing {
            rate: 1.0,
            start_s: 0.0,
            looping: false,
            passes: None,
        }
    }
}

/// Why a pacing cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PacingError {
    #[error("rate {0} must be finite and > 0")]
    BadRate(f64),
    #[error("start {0} s must be finite and >= 0")]
    BadStart(f64),
    #[error("no message at or after {start_s} s (the recording spans {span_s} s)")]
    NothingAfterStart { start_s: f64, span_s: f64 },
    #[error("log times must be in non-decreasing order")]
    Unsorted,
}

/// One emission: which message and when (ns after `t0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Due {
    /// Index into the log times given to [`Schedule::new`].
    pub message: usize,
    pub pass: u64,
    pub deadline_ns: u64,
}

/// The deadlines of a replay.
#[derive(Clone, Debug)]
pub struct Schedule {
    first: usize,
    offsets_ns: Vec<u64>,
    period_ns: u64,
    passes: Option<u64>,
}

impl Schedule {
    /// `log_times` in replay order (non-decreasing).
    pub fn new(log_times: &[u64], p: &Pacing) -> Result<Schedule, PacingError> {
        if !(p.rate.is_finite() && p.rate > 0.0) {
            return Err(PacingError::BadRate(p.rate));
        }
        if !(p.start_s.is_finite() && p.start_s >= 0.0) {
            return Err(PacingError::BadStart(p.start_s));
        }
        if log_times.windows(2).any(|w| w[1] < w[0]) {
            return Err(PacingError::Unsorted);
        }
        let span_s = match (log_times.first(), log_times.last()) {
            (Some(a), Some(b)) => (b - a) as f64 / 1e9,
            _ => 0.0,
        };
        let nothing = PacingError::NothingAfterStart {
            start_s: p.start_s,
            span_s,
        };
        let t_first = *log_times.first().ok_or(nothing.clone())?;
        let origin = t_first.saturating_add((p.start_s * 1e9).round() as u64);
        let first = log_times.partition_point(|&t| t < origin);
        if first == log_times.len() {
            return Err(nothing);
        }
        let sel = &log_times[first..];
        let offsets_ns: Vec<u64> = sel
            .iter()
            .map(|&t| ((t - origin) as f64 / p.rate).round() as u64)
            .collect();
        let last = *offsets_ns.last().unwrap_or(&0);
        let mean_gap = if offsets_ns.len() > 1 {
            last / (offsets_ns.len() as u64 - 1)
        } else {
            (1e9 / p.rate) as u64
        };
        Ok(Schedule {
            first,
            offsets_ns,
            period_ns: last + mean_gap.max(1),
            passes: if p.looping { p.passes } else { Some(1) },
        })
    }

    /// Messages per pass.
    pub fn per_pass(&self) -> usize {
        self.offsets_ns.len()
    }

    /// Total emissions (`None` = unlimited).
    pub fn total(&self) -> Option<u64> {
        self.passes.map(|p| p * self.offsets_ns.len() as u64)
    }

    /// The length of one pass including the gap to the next (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The k-th emission, `None` after the last.
    pub fn get(&self, k: u64) -> Option<Due> {
        let n = self.offsets_ns.len() as u64;
        let pass = k / n;
        if self.passes.is_some_and(|p| pass >= p) {
            return None;
        }
        let i = (k % n) as usize;
        Some(Due {
            message: self.first + i,
            pass,
            deadline_ns: pass
                .saturating_mul(self.period_ns)
                .saturating_add(self.offsets_ns[i]),
        })
    }

    /// All emissions in order (unbounded with an unlimited loop).
    pub fn iter(&self) -> impl Iterator<Item = Due> + '_ {
        (0u64..).map_while(|k| self.get(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    /// The default pacing with `rate`.
    fn at_rate(rate: f64) -> Pacing {
        Pacing {
            rate,
            ..Default::default()
        }
    }

    /// The default pacing from `start_s`.
    fn from_start(start_s: f64) -> Pacing {
        Pacing {
            start_s,
            ..Default::default()
        }
    }

    /// Looping pacing for `passes` passes (`None`: forever).
    fn looping(passes: Option<u64>) -> Pacing {
        Pacing {
            looping: true,
            passes,
            ..Default::default()
        }
    }

    #[test]
    fn deadlines_are_absolute_and_scaled() {
        let t = [10 * S, 10 * S + 2_000_000, 10 * S + 4_000_000, 11 * S];
        let s = Schedule::new(&t, &Pacing::default()).unwrap();
        let d: Vec<u64> = s.iter().map(|d| d.deadline_ns).collect();
        assert_eq!(d, vec![0, 2_000_000, 4_000_000, S]);
        let fast = Schedule::new(&t, &at_rate(2.0)).unwrap();
        let d: Vec<u64> = fast.iter().map(|d| d.deadline_ns).collect();
        assert_eq!(d, vec![0, 1_000_000, 2_000_000, S / 2]);
    }

    #[test]
    fn start_skips_and_rebases() {
        let t = [0, S / 2, S, 2 * S];
        let s = Schedule::new(&t, &from_start(0.75)).unwrap();
        let v: Vec<Due> = s.iter().collect();
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].message, 2);
        assert_eq!(v[0].deadline_ns, S / 4);
        assert_eq!(v[1].deadline_ns, S + S / 4);
        assert_eq!(
            Schedule::new(&t, &from_start(3.0)).unwrap_err(),
            PacingError::NothingAfterStart {
                start_s: 3.0,
                span_s: 2.0
            }
        );
    }

    #[test]
    fn looping_repeats_with_one_mean_gap() {
        let t = [0, S, 2 * S];
        let s = Schedule::new(&t, &looping(Some(3))).unwrap();
        assert_eq!(s.period_ns(), 3 * S);
        let v: Vec<Due> = s.iter().collect();
        assert_eq!(v.len(), 9);
        assert_eq!((v[3].message, v[3].pass, v[3].deadline_ns), (0, 1, 3 * S));
        assert_eq!(v[8].deadline_ns, 8 * S);
        let forever = Schedule::new(&t, &looping(None)).unwrap();
        assert_eq!(forever.total(), None);
        assert_eq!(forever.get(3_000_000).unwrap().pass, 1_000_000);
    }

    #[test]
    fn bad_options_are_named() {
        let t = [0, 1];
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Schedule::new(&t, &at_rate(r)),
                Err(PacingError::BadRate(_))
            ));
        }
        assert!(matches!(
            Schedule::new(&t, &from_start(-1.0)),
            Err(PacingError::BadStart(_))
        ));
        assert_eq!(
            Schedule::new(&[2, 1], &Pacing::default()).unwrap_err(),
            PacingError::Unsorted
        );
        assert!(Schedule::new(&[], &Pacing::default()).is_err());
    }
}
