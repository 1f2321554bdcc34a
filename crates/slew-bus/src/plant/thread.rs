//! The plant thread: it takes the setpoints from the node's subscription, advances the
//! simulations, publishes the joint states and the diagnostics ([`PlantLoop::run`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use ros2_client::Publisher;

use super::{
    diagnostics, periods_between, Noise, PlantReport, PlantSim, PlantState, Setpoint,
    DIAGNOSTICS_PERIOD_NS, HOLD_REPORT_NS,
};
use crate::config::PlantClock;
use crate::rt;
use slew_msgs::{DiagnosticArray, JointState, Time};

pub(super) struct PlantLoop {
    /// One simulation per joint, in `joints.names` order.
    pub(super) sims: Vec<PlantSim>,
    pub(super) dt_ns: u64,
    pub(super) timeout_ns: u64,
    pub(super) clock: PlantClock,
    /// One noise stream per joint.
    pub(super) noise: Vec<Noise>,
    pub(super) msg: JointState,
    pub(super) fifo: Option<i32>,
    pub(super) names: Vec<String>,
}

impl PlantLoop {
    /// Publish the current state stamped `stamp_ns` (the time it is the state of).
    fn publish(&mut self, out: &Publisher<JointState>, stamp_ns: u64, rep: &mut PlantReport) {
        let mut m = self.msg.clone();
        m.header.stamp = Time::from_nanos(stamp_ns);
        let joints = m.position.iter_mut().zip(m.velocity.iter_mut());
        for ((p, v), (sim, noise)) in joints.zip(self.sims.iter().zip(self.noise.iter_mut())) {
            *p = sim.position() + noise.sample();
            *v = sim.velocity();
        }
        match out.publish(m) {
            Ok(()) => rep.published += 1,
            Err(_) => rep.publish_failed += 1,
        }
    }

    pub(super) fn run(
        mut self,
        rx: mpsc::Receiver<Setpoint>,
        stop: Arc<AtomicBool>,
        out: Publisher<JointState>,
        diag: Publisher<DiagnosticArray>,
    ) -> PlantReport {
        rt::setup_thread(self.fifo);
        let mut rep = PlantReport::default();
        // the setpoint each joint holds (for the diagnostics)
        let mut held = self.msg.position.clone();
        let mut state = PlantState::Waiting;
        let mut last_diag: Option<u64> = None;
        let mut last_arrival = 0u64;
        let mut next = rt::monotonic_now_ns() + self.dt_ns;
        // before the first setpoint a plant on `clock = "setpoints"` just waits
        let mut waiting = true;
        // the stamp of the last setpoint (from its source timestamp), and of the last state
        let mut last_source: Option<u64> = None;
        let mut last_stamp: Option<u64> = None;
        while !stop.load(Ordering::Relaxed) {
            let now = rt::monotonic_now_ns();
            if last_diag.is_none_or(|t| now >= t + DIAGNOSTICS_PERIOD_NS) {
                let d = diagnostics(
                    state,
                    &self.names,
                    &held,
                    last_stamp,
                    rt::system_now_ns(),
                    &rep,
                );
                if diag.publish(d).is_err() {
                    tracing::warn!("diagnostics not published");
                }
                last_diag = Some(now);
            }
            let wait = next.saturating_sub(now).min(DIAGNOSTICS_PERIOD_NS);
            match rx.recv_timeout(Duration::from_nanos(wait)) {
                Ok(sp) => {
                    waiting = false;
                    if rep.setpoints == 0 {
                        // a plant (re)started mid-stream starts at rest at its first setpoint
                        // (no step into the structure); with the idle stream at
                        // `joints.initial` this is the state it was created in
                        for (sim, &u) in self.sims.iter_mut().zip(&sp.values) {
                            sim.rest_at(u);
                        }
                    }
                    rep.setpoints += 1;
                    let n = if self.clock == PlantClock::Setpoints && sp.stamped {
                        periods_between(last_source, sp.stamp_ns, self.dt_ns)
                    } else {
                        1
                    };
                    if !sp.stamped {
                        rep.unstamped += 1;
                    }
                    rep.caught_up += n - 1;
                    for _ in 0..n {
                        self.sims.iter_mut().for_each(PlantSim::advance);
                    }
                    self.publish(&out, sp.stamp_ns, &mut rep);
                    for (sim, &u) in self.sims.iter_mut().zip(&sp.values) {
                        sim.set_input(u);
                    }
                    held.copy_from_slice(&sp.values);
                    last_source = sp.stamped.then_some(sp.stamp_ns);
                    last_stamp = Some(sp.stamp_ns);
                    next = rt::monotonic_now_ns() + self.timeout_ns;
                    last_arrival = rt::monotonic_now_ns();
                    if state != PlantState::Streaming {
                        state = PlantState::Streaming;
                        last_diag = None;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) if rt::monotonic_now_ns() < next => {
                    // woke for the diagnostics only
                }
                Err(mpsc::RecvTimeoutError::Timeout) if self.clock == PlantClock::Setpoints => {
                    // simulated time stands still until the next setpoint
                    if !waiting && rep.setpoints > 0 {
                        rep.gaps += 1;
                        if rep.gaps <= 10 {
                            tracing::info!(
                                "no setpoint for {:.0} ms: the plant waits (clock = \"setpoints\")",
                                self.timeout_ns as f64 / 1e6
                            );
                        }
                    }
                    waiting = true;
                    let now = rt::monotonic_now_ns();
                    next = now + self.timeout_ns;
                    if state == PlantState::Streaming && now >= last_arrival + HOLD_REPORT_NS {
                        state = PlantState::Holding;
                        last_diag = None;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if state == PlantState::Streaming
                        && rt::monotonic_now_ns() >= last_arrival + HOLD_REPORT_NS
                    {
                        state = PlantState::Holding;
                        last_diag = None;
                    }
                    rep.hold_ticks += 1;
                    self.sims.iter_mut().for_each(PlantSim::advance);
                    // on the own clock from the last state's time (before any setpoint: now)
                    let stamp = last_stamp.map_or_else(rt::system_now_ns, |t| t + self.dt_ns);
                    last_stamp = Some(stamp);
                    self.publish(&out, stamp, &mut rep);
                    next += self.dt_ns;
                    let now = rt::monotonic_now_ns();
                    if next < now {
                        next = now + self.dt_ns;
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        rep
    }
}
