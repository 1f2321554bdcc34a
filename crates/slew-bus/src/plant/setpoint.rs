//! One setpoint as the plant thread gets it ([`Setpoint`]), its stamp, and how many periods
//! lie between two stamps on the playback's grid ([`periods_between`]).

/// A setpoint stamp farther than this (1 h) from the receive time is not used.
pub const MAX_STAMP_OFFSET_NS: u64 = 3_600_000_000_000;
/// Two setpoint stamps are on one grid when their distance is within this of `n dt`. The
/// playback's stamps are exact to the nanosecond (its deadlines are whole multiples of the
/// same `dt_ns`), while stamps of sending times (a replay, another publisher) fall within a
/// nanosecond of a multiple of the period only by rare chance.
pub const GRID_TOLERANCE_NS: u64 = 1;
/// The most periods one setpoint advances the plant (`clock = "setpoints"`): 1 s at 500 Hz.
/// A longer silence is a gap: simulated time stands still over it.
pub const MAX_CATCH_UP_PERIODS: u64 = 500;

/// One setpoint as the plant thread gets it.
#[derive(Clone, Debug, PartialEq)]
pub struct Setpoint {
    pub values: Vec<f64>,
    /// The time of its tick (ns since the epoch): the DDS source timestamp, else the receive
    /// time (`stamped = false`).
    pub stamp_ns: u64,
    pub stamped: bool,
}

impl Setpoint {
    /// `values` stamped `source_ns` (the DDS source timestamp, if any) when usable (the
    /// [`plant`](super) module doc), else `received_ns`.
    pub fn new(values: Vec<f64>, source_ns: Option<i64>, received_ns: u64) -> Setpoint {
        let usable = source_ns
            .and_then(|t| u64::try_from(t).ok())
            .filter(|&t| t > 0 && t.abs_diff(received_ns) <= MAX_STAMP_OFFSET_NS);
        Setpoint {
            values,
            stamp_ns: usable.unwrap_or(received_ns),
            stamped: usable.is_some(),
        }
    }
}

/// How many periods setpoint stamp `now` lies after `prev` when both are on one grid of
/// period `dt_ns` (the [`plant`](super) module doc); 1 otherwise (the first setpoint, a
/// receive-time stamp, a gap, a stamp off the grid or not after the previous one).
pub fn periods_between(prev: Option<u64>, now: u64, dt_ns: u64) -> u64 {
    let Some(prev) = prev.filter(|&p| p < now && dt_ns > 0) else {
        return 1;
    };
    let d = now - prev;
    let n = (d + dt_ns / 2) / dt_ns;
    if (2..=MAX_CATCH_UP_PERIODS).contains(&n) && d.abs_diff(n * dt_ns) <= GRID_TOLERANCE_NS {
        n
    } else {
        1
    }
}
