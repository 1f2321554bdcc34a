//! Test recordings written in slew's recording layout with the `mcap` crate: [`Synth`], any
//! messages on slew's four topics (for the definition of each figure), and [`write_known`], a
//! known time-optimal command (slew_solver on config/mace_4mode.toml) played at 500 Hz into
//! the exactly discretised design model (slew_model's Zoh).
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use slew_msgs::{cdr, Float64MultiArray, Header, JointState, PlaybackStatus, Solution, Time};

pub const DT_NS: u64 = 2_000_000;
pub const T0: u64 = 1_700_000_000_000_000_000;
/// Ticks at rest before the move.
pub const REST_TICKS: u64 = 100;

pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slew-recording-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

pub fn config(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config")
        .join(name)
}

const F64MA: &str = "MultiArrayLayout layout\nfloat64[] data\n================================================================================\nMSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n================================================================================\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n";
const JS: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const STATUS: &str = "builtin_interfaces/Time stamp\nstring command_id\nuint8 state\nfloat64 progress\nuint64 ticks_sent\nuint64 ticks_late\nuint64 ticks_skipped\nuint64 ticks_failed\nfloat64 max_lateness_us\nbuiltin_interfaces/Time start_time\nuint32 queued\nstring message\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const SOLUTION: &str = "string command_id\nstring method\nfloat64[] switch_times\nfloat64[] amplitudes\nfloat64[] tail_zeros_re\nfloat64[] tail_zeros_im\nfloat64[] tail_coefficients_re\nfloat64[] tail_coefficients_im\nuint32[] tail_powers\nfloat64 final_value\nfloat64 arrival_time\nstring pmp\nfloat64 max_residual\nfloat64 peak_command\nfloat64 solve_time_us\nstring[] notes\n";

/// How the test file is written.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Also write `/slew/solutions` and `/slew/status` (moves from the status).
    pub with_status: bool,
    pub chunked: bool,
    pub zstd: bool,
    pub chunk_size: u64,
}

impl Default for Layout {
    fn default() -> Self {
        Layout {
            with_status: true,
            chunked: true,
            zstd: true,
            chunk_size: 64 * 1024,
        }
    }
}

/// The known command and what was written.
pub struct Known {
    pub arrival_time: f64,
    pub dy: f64,
    pub messages: u64,
    /// Setpoints written during the command (tick 0 to the end).
    pub command_ticks: u64,
}

/// The solution of config/mace_4mode.toml and the matching (zero-free design) plant.
pub fn known_command() -> (slew_solver::Solution, slew_model::StateSpace, f64) {
    let text = std::fs::read_to_string(config("mace_4mode.toml")).unwrap();
    let problem = slew_solver::Problem::from_toml_str(&text).unwrap();
    let sol = slew_solver::solve(&problem).unwrap();
    assert!(sol.tail.is_empty(), "mace_4mode ignores zeros: no tail");
    let mut spec = problem.system.clone();
    spec.zero_modes = None; // design.zeros = "ignore": the design model has the poles only
    let model = spec.to_model().unwrap();
    (sol, model.realize(), problem.motion.dy)
}

/// Mean of the pulse train over [a, b) (the area sampling of slew's playback).
fn mean_over(sol: &slew_solver::Solution, a: f64, b: f64) -> f64 {
    let len = b - a;
    sol.switch_times
        .iter()
        .zip(&sol.amplitudes)
        .map(|(tj, aj)| aj * (b - tj.max(a)).clamp(0.0, len))
        .sum::<f64>()
        / len
}

/// rosbag2's offered QoS YAML, complete (rosbags refuses profiles without deadline etc.).
const QOS: &str = "- history: 1\n  depth: 8\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";

/// A recording written message by message on slew's topics (`/gimbal/commands`,
/// `/joint_states`, and with [`Layout::with_status`] `/slew/solutions`, `/slew/status`).
/// Sequence numbers count from 1 per channel unless given.
pub struct Synth {
    w: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    cmd: u16,
    js: u16,
    sol: Option<u16>,
    st: Option<u16>,
    seq: BTreeMap<u16, u32>,
    pub messages: u64,
}

impl Synth {
    pub fn create(path: &Path, layout: &Layout) -> Synth {
        let f = std::fs::File::create(path).unwrap();
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .library("slew-recording tests")
            .use_chunks(layout.chunked)
            .compression(layout.zstd.then_some(mcap::Compression::Zstd))
            .chunk_size(Some(layout.chunk_size))
            .create(std::io::BufWriter::new(f))
            .unwrap();
        let qos = BTreeMap::from([("offered_qos_profiles".to_string(), QOS.to_string())]);
        let s_cmd = w
            .add_schema(
                "std_msgs/msg/Float64MultiArray",
                "ros2msg",
                F64MA.as_bytes(),
            )
            .unwrap();
        let s_js = w
            .add_schema("sensor_msgs/msg/JointState", "ros2msg", JS.as_bytes())
            .unwrap();
        let cmd = w
            .add_channel(s_cmd, "/gimbal/commands", "cdr", &qos)
            .unwrap();
        let js = w.add_channel(s_js, "/joint_states", "cdr", &qos).unwrap();
        let (mut sol, mut st) = (None, None);
        if layout.with_status {
            let s_sol = w
                .add_schema(
                    "slew_interfaces/msg/Solution",
                    "ros2msg",
                    SOLUTION.as_bytes(),
                )
                .unwrap();
            let s_st = w
                .add_schema(
                    "slew_interfaces/msg/PlaybackStatus",
                    "ros2msg",
                    STATUS.as_bytes(),
                )
                .unwrap();
            sol = Some(
                w.add_channel(s_sol, "/slew/solutions", "cdr", &qos)
                    .unwrap(),
            );
            st = Some(w.add_channel(s_st, "/slew/status", "cdr", &qos).unwrap());
        }
        Synth {
            w,
            cmd,
            js,
            sol,
            st,
            seq: BTreeMap::new(),
            messages: 0,
        }
    }

    fn put(&mut self, ch: u16, seq: Option<u32>, log: u64, publish: u64, data: &[u8]) {
        let next = self.seq.entry(ch).or_insert(0);
        *next += 1;
        let sequence = seq.unwrap_or(*next);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence,
                    log_time: log,
                    publish_time: publish,
                },
                data,
            )
            .unwrap();
        self.messages += 1;
    }

    /// A setpoint array published at `publish` (0 = not set) and logged at `log`.
    pub fn setpoint(&mut self, publish: u64, log: u64, data: &[f64]) {
        self.setpoint_seq(None, publish, log, data);
    }

    /// [`Synth::setpoint`] with a given sequence number.
    pub fn setpoint_seq(&mut self, seq: Option<u32>, publish: u64, log: u64, data: &[f64]) {
        let m = Float64MultiArray {
            data: data.to_vec(),
            ..Default::default()
        };
        self.put(self.cmd, seq, log, publish, &cdr::encode(&m).unwrap());
    }

    /// A joint state (joints `elevation`, `azimuth`, ...) stamped and published at `publish`.
    pub fn state(&mut self, publish: u64, log: u64, position: &[f64]) {
        self.state_stamped(publish, publish, log, position);
    }

    /// A joint state with header stamp `stamp`, published at `publish`, logged at `log`.
    pub fn state_stamped(&mut self, stamp: u64, publish: u64, log: u64, position: &[f64]) {
        let names = ["elevation", "azimuth", "roll"];
        let js = JointState {
            header: Header {
                stamp: Time::from_nanos(stamp),
                frame_id: String::new(),
            },
            name: names[..position.len()]
                .iter()
                .map(|n| n.to_string())
                .collect(),
            position: position.to_vec(),
            velocity: vec![0.0; position.len()],
            effort: vec![],
        };
        self.put(self.js, None, log, publish, &cdr::encode(&js).unwrap());
    }

    /// A solution (needs [`Layout::with_status`]).
    pub fn solution(&mut self, publish: u64, log: u64, sol: &Solution) {
        let ch = self.sol.expect("a layout with status");
        self.put(ch, None, log, publish, &cdr::encode(sol).unwrap());
    }

    /// A playback status (needs [`Layout::with_status`]).
    pub fn status(&mut self, publish: u64, log: u64, st: &PlaybackStatus) {
        let ch = self.st.expect("a layout with status");
        self.put(ch, None, log, publish, &cdr::encode(st).unwrap());
    }

    pub fn finish(mut self) -> u64 {
        self.w.finish().unwrap();
        self.messages
    }
}

/// Write the recording; returns the command's facts.
pub fn write_known(path: &Path, layout: &Layout) -> Known {
    let (sol, ss, dy) = known_command();
    let dt = DT_NS as f64 / 1e9;
    let zoh = ss.zoh(dt);
    let mut x = nalgebra::DVector::<f64>::zeros(ss.order());
    let mut w = Synth::create(path, layout);
    let t_n = sol.arrival_time;
    let total_ticks = REST_TICKS + ((t_n + 2.0) / dt).ceil() as u64;
    let start_ns = T0 + REST_TICKS * DT_NS + 20_000;
    let command_ticks = total_ticks - REST_TICKS;
    let end_ns = T0 + total_ticks * DT_NS;
    if layout.with_status {
        let m = Solution {
            command_id: "test-1".into(),
            method: "time_optimal".into(),
            switch_times: sol.switch_times.clone(),
            amplitudes: sol.amplitudes.clone(),
            final_value: sol.final_value,
            arrival_time: t_n,
            pmp: "optimal".into(),
            ..Default::default()
        };
        w.solution(T0 + 900_000, T0 + 1_000_000, &m);
    }
    let mut u_prev = 0.0;
    for k in 0..total_ticks {
        let tk = T0 + k * DT_NS;
        // the plant's tick: advance with the setpoint received last, publish its position
        if k > 0 {
            zoh.step(&mut x, u_prev);
        }
        let y = ss.output(&x, u_prev);
        w.state(tk + 100_000, tk + 300_000, &[y, 0.25]);
        // playback's tick: the setpoint of this period
        let u = if k < REST_TICKS {
            0.0
        } else {
            let a = (k - REST_TICKS) as f64 * dt;
            if a >= t_n {
                sol.final_value
            } else {
                mean_over(&sol, a, a + dt)
            }
        };
        w.setpoint(tk + 20_000, tk + 170_000, &[u, 0.25]);
        u_prev = u;
        if layout.with_status {
            let status = |state: u8, sent: u64, stamp: u64| PlaybackStatus {
                stamp: Time::from_nanos(stamp),
                command_id: "test-1".into(),
                state,
                progress: sent as f64 / command_ticks as f64,
                ticks_sent: sent,
                start_time: Time::from_nanos(start_ns),
                ..Default::default()
            };
            if k == REST_TICKS {
                w.status(
                    tk + 50_000,
                    tk + 200_000,
                    &status(PlaybackStatus::STATE_PLAYING, 0, tk),
                );
            }
            if k + 1 == total_ticks {
                w.status(
                    end_ns,
                    end_ns + 200_000,
                    &status(PlaybackStatus::STATE_DONE, command_ticks, end_ns),
                );
            }
        }
    }
    Known {
        arrival_time: t_n,
        dy,
        messages: w.finish(),
        command_ticks,
    }
}
