//! The live-shaping loop: one shaped setpoint array per tick of a fixed grid, pure but for the
//! clock and the sink it is given (the playback's [`Clock`] and [`Sink`]).
//!
//! Tick `k` is due at `t0 + k dt` (monotonic); before it is computed, every target that has
//! arrived is taken and the newest one is the input `x[k]` (a zero-order hold of the target
//! stream on the grid: targets faster than the grid are decimated, slower ones held). Each
//! joint's output is its [`ShaperFilter`] of that held input, or the input itself for a joint
//! without a shaper. A late wake-up sends the ticks it missed one after the other, each with
//! its own stamp (the tick's deadline in system time): no tick is skipped, so the output is a
//! function of the sequence of inputs per tick, whatever the wake-up jitter.

use std::sync::mpsc;

use slew_shaping::{DelayMode, Shaper, ShaperFilter, ShapingError};

use crate::playback::ports::Values;
use crate::playback::{Clock, Sink};

/// Per joint: a shaping filter, or `None` (the target passes through).
#[derive(Debug, Clone)]
pub struct FilterBank {
    filters: Vec<Option<ShaperFilter>>,
}

impl FilterBank {
    /// The filters of `shapers` at period `dt` (s), at rest at `initial` (one value per joint).
    pub fn new(
        shapers: &[Option<Shaper>],
        dt: f64,
        mode: DelayMode,
        initial: &[f64],
    ) -> Result<FilterBank, ShapingError> {
        let mut filters = shapers
            .iter()
            .map(|s| {
                s.as_ref()
                    .map(|s| ShaperFilter::new(s, dt, mode))
                    .transpose()
            })
            .collect::<Result<Vec<_>, _>>()?;
        for (f, x) in filters.iter_mut().zip(initial) {
            if let Some(f) = f {
                f.reset(*x);
            }
        }
        Ok(FilterBank { filters })
    }

    /// The number of joints.
    pub fn joints(&self) -> usize {
        self.filters.len()
    }

    /// The longest shaper delay (s): how long after a target stops changing the output is still
    /// moving.
    pub fn delay(&self) -> f64 {
        self.filters
            .iter()
            .flatten()
            .map(ShaperFilter::delay)
            .fold(0.0, f64::max)
    }

    /// One tick: `out[j]` = joint j's filter of `targets[j]` (or `targets[j]`).
    pub fn push(&mut self, targets: &[f64], out: &mut [f64]) {
        for ((f, x), y) in self.filters.iter_mut().zip(targets).zip(out) {
            *y = match f {
                Some(f) => f.push(*x),
                None => *x,
            };
        }
    }
}

/// The loop's settings.
#[derive(Debug, Clone, Copy)]
pub struct StreamSettings {
    /// Period (ns).
    pub dt_ns: u64,
    /// A tick sent later than this after its deadline is counted late (ns).
    pub late_ns: u64,
}

/// What the loop did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StreamReport {
    /// Ticks computed and handed to the sink.
    pub ticks: u64,
    /// Ticks the sink refused (its queue full).
    pub refused: u64,
    /// Ticks sent later than the threshold.
    pub late: u64,
    /// The largest lateness (us).
    pub max_lateness_us: f64,
    /// Targets taken from the inbox (each the input of at least the next tick, unless a newer
    /// one came before that tick).
    pub targets: u64,
    /// The stamps of the first and the last tick sent (ns since the epoch; 0 before any).
    pub first_stamp_ns: u64,
    pub last_stamp_ns: u64,
}

/// The live-shaping loop.
pub struct ShapeStream {
    s: StreamSettings,
    bank: FilterBank,
    input: Vec<f64>,
    output: Vec<f64>,
    /// (monotonic deadline of tick 0, system - monotonic offset)
    origin: Option<(u64, i128)>,
    k: u64,
    report: StreamReport,
}

impl ShapeStream {
    /// A loop at rest at `initial` (the input held there until the first target).
    pub fn new(s: StreamSettings, bank: FilterBank, initial: &[f64]) -> ShapeStream {
        let n = bank.joints();
        let mut input = vec![0.0; n];
        for (i, x) in input.iter_mut().zip(initial) {
            *i = *x;
        }
        ShapeStream {
            s,
            bank,
            output: input.clone(),
            input,
            origin: None,
            k: 0,
            report: StreamReport::default(),
        }
    }

    pub fn report(&self) -> &StreamReport {
        &self.report
    }

    /// Sleep until the next tick is due, take the targets that have arrived, send the tick.
    /// Returns `false` once the inbox is closed (after sending that tick).
    pub fn step<C: Clock, O: Sink>(
        &mut self,
        clock: &mut C,
        inbox: &mpsc::Receiver<Values>,
        out: &mut O,
    ) -> bool {
        let (t0, offset) = *self.origin.get_or_insert_with(|| {
            let mono = clock.monotonic_ns();
            let offset = i128::from(clock.system_ns()) - i128::from(mono);
            (mono + 2 * self.s.dt_ns, offset)
        });
        let deadline = t0 + self.k * self.s.dt_ns;
        clock.sleep_until(deadline);
        let mut open = true;
        loop {
            match inbox.try_recv() {
                Ok(v) => {
                    self.report.targets += 1;
                    let v = match &v {
                        Values::Inline(a, n) => &a[..(*n).min(a.len())],
                        Values::Heap(h) => h.as_slice(),
                    };
                    for (i, x) in self.input.iter_mut().zip(v) {
                        *i = *x;
                    }
                }
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => {
                    open = false;
                    break;
                }
            }
        }
        self.bank.push(&self.input, &mut self.output);
        let stamp = u64::try_from((i128::from(deadline) + offset).max(0)).unwrap_or(u64::MAX);
        if out.publish_setpoints(&self.output, stamp).is_err() {
            self.report.refused += 1;
        }
        if self.k == 0 {
            self.report.first_stamp_ns = stamp;
        }
        self.report.last_stamp_ns = stamp;
        let late = clock.monotonic_ns().saturating_sub(deadline);
        if late > self.s.late_ns {
            self.report.late += 1;
        }
        self.report.max_lateness_us = self.report.max_lateness_us.max(late as f64 / 1e3);
        self.report.ticks += 1;
        self.k += 1;
        open
    }
}

#[cfg(test)]
mod tests;
