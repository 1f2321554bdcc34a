//! The simulated plant: the gimbal servo and the flexible structure.
//!
//! Each setpoint on `/gimbal/commands` is a zero-order hold at the servo rate: the configured
//! continuous "truth" model is integrated exactly over each period with the
//! [`slew_model::Zoh`] discretisation (matrix exponential, no Euler steps). The truth model is
//! configured separately from the design model (`[plant.truth]`).
//!
//! Timing convention (causal): when setpoint `k` arrives the plant first advances one period
//! with the previously held input, publishes the state reached (the position at `t_k`, which
//! does not depend on setpoint `k`), then holds setpoint `k`. Every joint is simulated, each
//! with its own truth model (`[axes.<joint>.truth]`, else `[plant.truth]`) and its own seeded
//! noise ([`joint_noise_seed`]).
//!
//! Stamps: the state published on arrival of setpoint `k` is the state at `t_k`, so its
//! `header.stamp` is `t_k`, the setpoint's DDS source timestamp (the playback stamps each
//! setpoint with the time of its tick on the 500 Hz grid), never the time the state happens
//! to be sent: on a loaded machine a state published late still carries the time it belongs
//! to. A setpoint without a usable source timestamp (none, or more than
//! [`MAX_STAMP_OFFSET_NS`] away from its receipt) is stamped with its receive time instead
//! and counted ([`PlantReport::unstamped`]).
//!
//! Diagnostics: on `/diagnostics` (`diagnostic_msgs/DiagnosticArray`, transient-local) the
//! plant says what it does ([`PlantState`]: waiting, streaming, or holding the last setpoint
//! because setpoints stopped, level WARN) and the setpoint each joint holds, on every change
//! and about once a second ([`diagnostics`]); a playback that starts late (a restart after a
//! crash) reads the held setpoint there and resumes the stream from it, with no jump. A
//! plant (re)started while setpoints already stream starts at rest at its first setpoint.
//!
//! What happens without setpoints is the `[plant] clock` setting ([`PlantClock`]):
//! - `setpoints` (default): nothing. Simulated time is the setpoint grid: each setpoint
//!   advances the plant one period, or `n` periods holding the previous setpoint (as a servo
//!   holds its last input) when its stamp lies exactly `n` periods after the previous
//!   setpoint's (`1 < n <=` [`MAX_CATCH_UP_PERIODS`], within [`GRID_TOLERANCE_NS`]): ticks
//!   the playback skipped or the bus lost ([`PlantReport::caught_up`]). Without such ticks the
//!   published sequence is a pure function of the received one and the noise seed: replaying a
//!   recording's `/gimbal/commands` into a fresh plant reproduces its `/joint_states` bit for
//!   bit (positions, velocities, noise; the header stamps are those of the replayed
//!   setpoints). The playback node streams the held setpoint between commands
//!   (`[playback] idle = "stream"`), so the structure keeps moving between moves and
//!   `/joint_states` keeps flowing at 500 Hz.
//! - `own`: with no setpoint for `hold_timeout_periods` periods it advances on its own 500 Hz
//!   clock holding the last setpoint (a free-running servo; how many such steps happen depends
//!   on wall-clock timing, so such runs do not repeat exactly). The `n`-th such step after
//!   setpoint `k` is stamped `t_k + n dt` (before the first setpoint, from the time of the
//!   first step).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use futures::StreamExt;
use nalgebra::DVector;
use ros2_client::{Context, Publisher};
use slew_model::{StateSpace, Zoh};

use crate::command::Command;
use crate::config::{BusConfig, PlantClock, Sampling};
use crate::dds::{self, DdsError};
use crate::rt;
use slew_msgs::{
    DiagnosticArray, DiagnosticStatus, Float64MultiArray, Header, JointState, KeyValue, Time,
};

/// Seeded Gaussian noise (splitmix64 + Box-Muller): reproducible, no allocation.
#[derive(Clone, Debug)]
pub struct Noise {
    state: u64,
    std: f64,
    spare: Option<f64>,
}

impl Noise {
    pub fn new(seed: u64, std: f64) -> Self {
        Noise {
            state: seed,
            std,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// One sample of N(0, std^2) (0 when std = 0).
    pub fn sample(&mut self) -> f64 {
        if self.std == 0.0 {
            return 0.0;
        }
        if let Some(s) = self.spare.take() {
            return s * self.std;
        }
        let u1 = ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
        let u2 = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let r = (-2.0 * u1.ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * th.sin());
        r * th.cos() * self.std
    }
}

/// The noise seed of joint `j`: `noise_seed` for joint 0 (a one-joint scenario's noise is what
/// it always was), `noise_seed` XOR `j` times an odd 64-bit constant for the others, so the
/// joints' splitmix64 streams start far apart.
pub fn joint_noise_seed(noise_seed: u64, j: usize) -> u64 {
    noise_seed ^ (j as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
}

/// The plant's model in discrete time.
#[derive(Clone, Debug)]
pub struct PlantSim {
    ss: StateSpace,
    zoh: Zoh,
    x: DVector<f64>,
    u: f64,
}

impl PlantSim {
    /// At rest with output `y0` (input `y0 / dc_gain`; for `y0 = 0` the zero state).
    pub fn new(ss: StateSpace, dt: f64, dc_gain: f64, y0: f64) -> Self {
        let zoh = ss.zoh(dt);
        let n = ss.order();
        let mut p = PlantSim {
            ss,
            zoh,
            x: DVector::zeros(n),
            u: 0.0,
        };
        if !(y0 == 0.0 || dc_gain.is_nan() || dc_gain.abs() <= 1e-12) {
            p.rest_at(y0 / dc_gain);
        }
        p
    }

    /// Put the plant at rest holding input `u`: the equilibrium `x = -A^-1 B u` (the zero
    /// state for `u = 0`, or when `A` is singular, a rigid-body mode: then only the input is
    /// set).
    pub fn rest_at(&mut self, u: f64) {
        let n = self.ss.order();
        self.x = if u == 0.0 {
            DVector::zeros(n)
        } else {
            self.ss
                .a
                .clone()
                .lu()
                .solve(&(&self.ss.b * -u))
                .unwrap_or_else(|| DVector::zeros(n))
        };
        self.u = u;
    }

    /// Advance one period holding the current input.
    pub fn advance(&mut self) {
        self.zoh.step(&mut self.x, self.u);
    }

    /// Hold `u` from now on.
    pub fn set_input(&mut self, u: f64) {
        self.u = u;
    }

    pub fn input(&self) -> f64 {
        self.u
    }

    /// y = C x + D u.
    pub fn position(&self) -> f64 {
        self.ss.output(&self.x, self.u)
    }

    /// d/dt (C x).
    pub fn velocity(&self) -> f64 {
        self.ss.output_rate(&self.x, self.u)
    }
}

/// The residual a sampling rule causes, by simulation of the plant convention above:
/// `max |y(t_k) - y_target|` over ticks with `t_k >= t_n + dt` up to `t_n + settle_s`, for the
/// command `profile` sampled at `dt` and held, `y_target = dc_gain * final command`.
pub fn sampling_residual(
    ss: &StateSpace,
    dc_gain: f64,
    profile: &Command,
    final_value: f64,
    dt: f64,
    sampling: Sampling,
    settle_s: f64,
) -> f64 {
    let mut p = PlantSim::new(ss.clone(), dt, dc_gain, 0.0);
    let target = dc_gain * final_value;
    let n = ((profile.end_time() + settle_s) / dt).ceil() as u64 + 1;
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let t = k as f64 * dt;
        // state at t_k (after the previous hold), then hold setpoint k
        // from the first tick whose previous hold lies entirely after t_n (with a feedthrough
        // term, y(t_k-) still contains the input held before t_k)
        if t >= profile.end_time() + dt - 1e-12 {
            worst = worst.max((p.position() - target).abs());
        }
        p.set_input(profile.setpoint(k, dt, sampling));
        p.advance();
    }
    worst
}

/// The residual of a setpoint stream (one value per tick, each held for `dt`), by simulation
/// of the plant convention above from rest at the first value: `max |y(t_k) - y_target|` over
/// the ticks after the last change (`k >= L + 1`, value `L` the first of the final run), with
/// `y_target = dc_gain * final value`; relative to the start, so a rigid-body plant works too.
/// 0 for a stream that never changes.
pub fn stream_residual(ss: &StateSpace, dc_gain: f64, values: &[f64], dt: f64) -> f64 {
    let (Some(&v0), Some(&last)) = (values.first(), values.last()) else {
        return 0.0;
    };
    let settled_from = values.iter().rposition(|&v| v != last).map_or(0, |i| i + 1);
    let mut p = PlantSim::new(ss.clone(), dt, dc_gain, 0.0);
    let target = dc_gain * (last - v0);
    let mut worst: f64 = 0.0;
    for (k, &v) in values.iter().enumerate() {
        if settled_from > 0 && k > settled_from {
            worst = worst.max((p.position() - target).abs());
        }
        p.set_input(v - v0);
        p.advance();
    }
    worst
}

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

/// Keep-last depth of the plant's setpoint reader (at least): 1 s at 500 Hz.
pub const SETPOINT_HISTORY: usize = 500;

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
    /// `values` stamped `source_ns` (the DDS source timestamp, if any) when usable (module
    /// doc), else `received_ns`.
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
/// period `dt_ns` (module doc); 1 otherwise (the first setpoint, a receive-time stamp, a gap,
/// a stamp off the grid or not after the previous one).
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

/// Errors of the plant node.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("the plant thread failed")]
    Thread,
}

/// Totals of a plant run.
#[derive(Clone, Debug, Default)]
pub struct PlantReport {
    pub setpoints: u64,
    pub rejected: u64,
    /// Steps on the plant's own clock (`clock = "own"` only).
    pub hold_ticks: u64,
    /// Gaps of more than `hold_timeout_periods` between setpoints (`clock = "setpoints"`).
    pub gaps: u64,
    /// Periods simulated for ticks whose setpoint never arrived (`clock = "setpoints"`).
    pub caught_up: u64,
    /// Setpoints without a usable source timestamp, stamped with their receive time.
    pub unstamped: u64,
    pub published: u64,
    pub publish_failed: u64,
}

struct PlantLoop {
    /// One simulation per joint, in `joints.names` order.
    sims: Vec<PlantSim>,
    dt_ns: u64,
    timeout_ns: u64,
    clock: PlantClock,
    /// One noise stream per joint.
    noise: Vec<Noise>,
    msg: JointState,
    fifo: Option<i32>,
    names: Vec<String>,
}

/// What the plant is doing, as its diagnostics say ([`diagnostics`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantState {
    /// No setpoint yet: at rest at `joints.initial`.
    Waiting,
    /// Setpoints arrive.
    Streaming,
    /// Setpoints stopped (none for [`HOLD_REPORT_NS`]): the servo holds the last one.
    Holding,
}

/// The plant's diagnostics are published on every change of [`PlantState`] and at least this
/// often (the ROS convention of about 1 Hz).
pub const DIAGNOSTICS_PERIOD_NS: u64 = 1_000_000_000;

/// The plant reports [`PlantState::Holding`] when no setpoint has come for this long (a
/// stream delayed by a few periods is not a stopped one).
pub const HOLD_REPORT_NS: u64 = 200_000_000;

/// The `name` of the plant's `DiagnosticStatus`.
pub const DIAGNOSTICS_NAME: &str = "slew plant";

/// The key of joint `name`'s held setpoint in the plant's diagnostics (value: the `f64` in
/// Rust's shortest round-trip decimal form, so it parses back to the same bits).
pub fn held_key(name: &str) -> String {
    format!("held_setpoint/{name}")
}

/// The plant's diagnostics: level OK while waiting or streaming, WARN while holding (the
/// setpoint stream stopped), with the state, the setpoint each joint holds
/// ([`held_key`]), the stamp of the last setpoint and the counts.
pub fn diagnostics(
    state: PlantState,
    names: &[String],
    held: &[f64],
    last_stamp_ns: Option<u64>,
    now_ns: u64,
    rep: &PlantReport,
) -> DiagnosticArray {
    let (level, message) = match state {
        PlantState::Waiting => (DiagnosticStatus::OK, "waiting for the first setpoint"),
        PlantState::Streaming => (DiagnosticStatus::OK, "receiving setpoints"),
        PlantState::Holding => (
            DiagnosticStatus::WARN,
            "no setpoints: holding the last setpoint",
        ),
    };
    let kv = |key: String, value: String| KeyValue { key, value };
    let mut values = vec![kv("state".into(), format!("{state:?}").to_lowercase())];
    values.extend(
        names
            .iter()
            .zip(held)
            .map(|(n, v)| kv(held_key(n), format!("{v:?}"))),
    );
    values.push(kv(
        "last_setpoint_stamp_ns".into(),
        last_stamp_ns.map_or_else(String::new, |t| t.to_string()),
    ));
    values.push(kv("setpoints".into(), rep.setpoints.to_string()));
    values.push(kv("gaps".into(), rep.gaps.to_string()));
    DiagnosticArray {
        header: Header {
            stamp: Time::from_nanos(now_ns),
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: DIAGNOSTICS_NAME.into(),
            message: message.into(),
            hardware_id: "simulated gimbal".into(),
            values,
        }],
    }
}

/// The setpoints a plant's diagnostics say it holds, in the order of `names` (`None` unless
/// the message is the plant's and names a finite value for every joint). A reader that joins
/// late gets a transient-local history of several messages (RustDDS keeps at least 64 per
/// writer whatever the depth): the newest by header stamp is the one that counts.
pub fn held_setpoints(d: &DiagnosticArray, names: &[String]) -> Option<Vec<f64>> {
    let st = d.status.iter().find(|s| s.name == DIAGNOSTICS_NAME)?;
    names
        .iter()
        .map(|n| {
            st.value(&held_key(n))?
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
        })
        .collect()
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

    fn run(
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

/// Run the plant node until `stop` changes to `true`.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<PlantReport, PlantError> {
    let dt = 1.0 / cfg.plant.rate_hz;
    let joints = cfg.joints.names.len();
    let sims = (0..joints)
        .map(|j| {
            let truth = cfg.truth_model_for(j)?;
            let (ss, dc) = (truth.realize(), truth.dc_gain());
            Ok(PlantSim::new(ss, dt, dc, cfg.joints.initial))
        })
        .collect::<Result<Vec<_>, crate::config::ConfigError>>()?;
    let noise = (0..joints)
        .map(|j| {
            Noise::new(
                joint_noise_seed(cfg.plant.noise_seed, j),
                cfg.plant.noise_std,
            )
        })
        .collect();
    let mut node = dds::node(ctx, "plant")?;
    let out =
        dds::publisher::<JointState>(&mut node, &cfg.topics.joint_states, &cfg.qos.joint_states)?;
    // a deep reader history: a subscription task the scheduler holds back takes every
    // setpoint once it runs again (the plant's time is the setpoints', not the wall clock's)
    let mut deep = cfg.qos.commands.clone();
    deep.depth = deep.depth.max(SETPOINT_HISTORY);
    let sub = dds::subscription::<Float64MultiArray>(&mut node, &cfg.topics.commands, &deep)?;
    let diag = dds::publisher::<DiagnosticArray>(
        &mut node,
        &cfg.topics.diagnostics,
        &cfg.qos.diagnostics,
    )?;
    dds::spawn_spinner(&mut node)?;
    let lp = PlantLoop {
        sims,
        dt_ns: (dt * 1e9).round() as u64,
        timeout_ns: (dt * cfg.plant.hold_timeout_periods * 1e9).round() as u64,
        clock: cfg.plant.clock,
        noise,
        msg: JointState {
            header: Header::default(),
            name: cfg.joints.names.clone(),
            position: vec![cfg.joints.initial; joints],
            velocity: vec![0.0; joints],
            effort: Vec::new(),
        },
        fifo: (cfg.plant.sched_fifo_priority > 0).then_some(cfg.plant.sched_fifo_priority),
        names: cfg.joints.names.clone(),
    };
    let (tx, rx) = mpsc::channel::<Setpoint>();
    let stop_flag = Arc::new(AtomicBool::new(false));
    let sf = stop_flag.clone();
    let handle = std::thread::Builder::new()
        .name("slew-plant".into())
        .spawn(move || lp.run(rx, sf, out, diag))
        .map_err(|_| PlantError::Thread)?;
    tracing::info!(
        "plant ready: {} -> {}",
        cfg.topics.commands,
        cfg.topics.joint_states
    );
    let (mut rejected, mut unstamped) = (0u64, 0u64);
    let mut stream = std::pin::pin!(sub.async_stream());
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            Some(r) = stream.next() => match r {
                Ok((m, info)) => {
                    let received = rt::system_now_ns();
                    if m.data.len() == joints && m.data.iter().all(|v| v.is_finite()) {
                        let source = info.source_timestamp().map(|t| t.to_nanos());
                        let sp = Setpoint::new(m.data, source, received);
                        if !sp.stamped {
                            unstamped += 1;
                            if unstamped <= 10 {
                                tracing::warn!("setpoint without a usable source timestamp ({source:?} ns): stamped with its receive time");
                            }
                        }
                        if tx.send(sp).is_err() { break; }
                    } else {
                        rejected += 1;
                        if rejected < 10 {
                            tracing::warn!("setpoint ignored: {} values (expected {joints}, all finite)", m.data.len());
                        }
                    }
                }
                Err(e) => tracing::warn!("bad setpoint sample: {e:?}"),
            },
        }
    }
    stop_flag.store(true, Ordering::Relaxed);
    drop(tx);
    let mut rep = tokio::task::spawn_blocking(move || handle.join())
        .await
        .map_err(|_| PlantError::Thread)?
        .map_err(|_| PlantError::Thread)?;
    rep.rejected = rejected;
    drop(node);
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BusConfig;

    fn mace() -> BusConfig {
        BusConfig::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/mace.toml"
        )))
        .unwrap()
    }

    #[test]
    fn noise_is_seeded_and_scaled() {
        let mut a = Noise::new(7, 0.5);
        let mut b = Noise::new(7, 0.5);
        let xs: Vec<f64> = (0..20000).map(|_| a.sample()).collect();
        let ys: Vec<f64> = (0..20000).map(|_| b.sample()).collect();
        assert_eq!(xs, ys);
        let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
        assert!((var.sqrt() - 0.5).abs() < 0.02, "{}", var.sqrt());
        assert_eq!(Noise::new(1, 0.0).sample(), 0.0);
    }

    #[test]
    fn setpoint_stamps_come_from_the_source_timestamp_when_usable() {
        let recv = 1_800_000_000_000_000_000u64;
        let at = |src: Option<i64>| {
            let s = Setpoint::new(vec![0.0], src, recv);
            (s.stamp_ns, s.stamped)
        };
        let src = recv - 123_456;
        assert_eq!(at(Some(src as i64)), (src, true));
        assert_eq!(at(None), (recv, false));
        assert_eq!(at(Some(0)), (recv, false));
        assert_eq!(at(Some(-5)), (recv, false));
        let far = (recv - MAX_STAMP_OFFSET_NS - 1) as i64;
        assert_eq!(at(Some(far)), (recv, false));
    }

    #[test]
    fn skipped_or_lost_ticks_on_the_grid_are_caught_up() {
        let dt = 2_000_000u64;
        let t = 1_800_000_000_000_000_000u64;
        assert_eq!(periods_between(None, t, dt), 1, "the first setpoint");
        assert_eq!(periods_between(Some(t), t + dt, dt), 1);
        assert_eq!(
            periods_between(Some(t), t + 4 * dt, dt),
            4,
            "three ticks missing"
        );
        assert_eq!(
            periods_between(Some(t), t + 4 * dt + GRID_TOLERANCE_NS, dt),
            4
        );
        assert_eq!(
            periods_between(Some(t), t + 4 * dt + GRID_TOLERANCE_NS + 1, dt),
            1,
            "off the grid: a receive time or another grid"
        );
        assert_eq!(periods_between(Some(t), t + 2 * dt + 300_000, dt), 1);
        let cap = MAX_CATCH_UP_PERIODS;
        assert_eq!(periods_between(Some(t), t + cap * dt, dt), cap);
        assert_eq!(periods_between(Some(t), t + (cap + 1) * dt, dt), 1, "a gap");
        assert_eq!(periods_between(Some(t), t, dt), 1, "a repeated stamp");
        assert_eq!(periods_between(Some(t + dt), t, dt), 1, "out of order");
    }

    #[test]
    fn plant_reaches_dc_gain_times_input() {
        let cfg = mace();
        let truth = cfg.plant.truth_model().unwrap();
        let (ss, dc) = (truth.realize(), truth.dc_gain());
        let mut p = PlantSim::new(ss.clone(), 0.002, dc, 0.0);
        p.set_input(0.01);
        for _ in 0..20000 {
            p.advance();
        }
        assert!((p.position() - 0.01 * dc).abs() < 1e-9);
        assert!(p.velocity().abs() < 1e-9);
        let q = PlantSim::new(ss, 0.002, dc, 0.3);
        assert!((q.position() - 0.3).abs() < 1e-9);
    }

    #[test]
    fn at_rest_at_an_input_the_plant_does_not_move() {
        let cfg = mace();
        let truth = cfg.plant.truth_model().unwrap();
        let (ss, dc) = (truth.realize(), truth.dc_gain());
        let mut p = PlantSim::new(ss, 0.002, dc, 0.0);
        p.rest_at(0.02);
        let y0 = p.position();
        assert!((y0 - 0.02 * dc).abs() < 1e-12);
        for _ in 0..1000 {
            p.advance();
        }
        assert!((p.position() - y0).abs() < 1e-12 && p.velocity().abs() < 1e-12);
    }

    #[test]
    fn diagnostics_say_what_the_plant_holds_and_read_back_exactly() {
        let names = vec!["elevation".to_string(), "azimuth".to_string()];
        let held = [0.1 + 0.2, -1.0 / 3.0];
        let rep = PlantReport::default();
        let d = diagnostics(PlantState::Holding, &names, &held, Some(7), 9, &rep);
        let st = &d.status[0];
        assert_eq!(st.level, DiagnosticStatus::WARN);
        assert_eq!(st.value("state"), Some("holding"));
        assert_eq!(st.value("last_setpoint_stamp_ns"), Some("7"));
        // bit for bit through the text
        assert_eq!(held_setpoints(&d, &names), Some(held.to_vec()));
        let ok = diagnostics(PlantState::Streaming, &names, &held, None, 9, &rep);
        assert_eq!(ok.status[0].level, DiagnosticStatus::OK);
        // another component's status, a missing joint, a non-finite value: not a held setpoint
        let mut other = d.clone();
        other.status[0].name = "another driver".into();
        assert_eq!(held_setpoints(&other, &names), None);
        assert_eq!(held_setpoints(&d, &["pitch".to_string()]), None);
        let mut nan = d.clone();
        nan.status[0].values[1].value = "NaN".into();
        assert_eq!(held_setpoints(&nan, &names), None);
    }

    /// The figure of the sampling choice: residual after the move, design model = truth model.
    #[test]
    fn sampling_residual_on_mace() {
        let cfg = mace();
        let truth = cfg.plant.truth_model().unwrap();
        let (ss, dc) = (truth.realize(), truth.dc_gain());
        let dy = 0.017453292519943295;
        for cmd in cfg
            .demo
            .commands
            .iter()
            .filter(|c| c.method.is_none() && c.live_shaping_s.is_none())
        {
            let text = cfg.problem_toml(cmd);
            let Ok(sol) = crate::solve::solve_text(&text, "", "x") else {
                eprintln!("WARNING {}: not solved; see solve::tests", cmd.name);
                continue;
            };
            let prof = crate::command::from_msg(&sol).unwrap();
            let mut r = Vec::new();
            for s in [Sampling::Area, Sampling::Midpoint, Sampling::Start] {
                r.push(sampling_residual(&ss, dc, &prof, sol.final_value, 0.002, s, 1.5) / dy);
            }
            eprintln!(
                "{:40} residual/dy: area {:.2e} midpoint {:.2e} start {:.2e}",
                cmd.name, r[0], r[1], r[2]
            );
            // the chosen sampling beats plain sample-and-hold and stays below 1 % of the move
            assert!(
                r[0] < 0.01,
                "{}: area residual {:.3e} of dy",
                cmd.name,
                r[0]
            );
            assert!(
                r[0] < r[2],
                "{}: area {:.3e} vs start {:.3e}",
                cmd.name,
                r[0],
                r[2]
            );
        }
    }
}

#[cfg(test)]
mod stream_residual_tests {
    use super::*;

    /// An undamped 5 Hz mode, DC gain 1: a step leaves y = 1 - cos(wt) (residual 1 per unit
    /// move); the ZV shaped step (half, then half after half a period = 50 ticks at 2 ms)
    /// leaves none.
    #[test]
    fn a_zv_shaped_stream_leaves_no_residual_and_a_step_all_of_it() {
        let spec: slew_model::SystemSpec =
            toml::from_str("modes = [{ hz = 5.0, zeta = 0.0 }]").unwrap();
        let m = spec.to_model().unwrap();
        let (ss, dc) = (m.realize(), m.dc_gain());
        let (v0, dy) = (0.3, 0.02);
        let step: Vec<f64> = (0..600)
            .map(|k| if k < 10 { v0 } else { v0 + dy })
            .collect();
        let zv: Vec<f64> = (0..600)
            .map(|k| match k {
                0..=9 => v0,
                10..=59 => v0 + dy / 2.0,
                _ => v0 + dy,
            })
            .collect();
        let r_step = stream_residual(&ss, dc, &step, 0.002) / dy;
        let r_zv = stream_residual(&ss, dc, &zv, 0.002) / dy;
        assert!((r_step - 1.0).abs() < 1e-3, "step: {r_step}");
        assert!(r_zv < 1e-9, "zv: {r_zv}");
        assert_eq!(stream_residual(&ss, dc, &[v0; 50], 0.002), 0.0);
        assert_eq!(stream_residual(&ss, dc, &[], 0.002), 0.0);
    }
}
