//! slew on a real ROS 2 bus (ros2-client 0.12 on RustDDS 0.15, no ROS install needed).
//!
//! Four nodes, each runnable as its own process (`slew serve`, `slew play`, `slew plant`,
//! `slew record`) or all together (`slew demo`):
//!
//! - [`serve`]: the `/slew/solve` service (`slew_interfaces/srv/SolveCommand`), keeping solved
//!   commands by id and publishing each on `/slew/solutions` (transient-local);
//! - [`playback`]: `/slew/play` -> 500 Hz setpoints on `/gimbal/commands`
//!   (`std_msgs/msg/Float64MultiArray`) from a dedicated real-time thread, status on
//!   `/slew/status`;
//! - [`plant`]: the simulated gimbal (exact zero-order-hold integration of the truth model),
//!   `sensor_msgs/msg/JointState` on `/joint_states` at 500 Hz;
//! - [`recorder`]: every topic into one MCAP file (ros2 profile, cdr, ros2msg schemas), written
//!   by `slew_recording::writer`;
//! - [`republish`]: a recording onto the bus again (`slew replay FILE`);
//! - [`shape`]: live shaping, raw targets on `/gimbal/targets` -> shaped 500 Hz setpoints on
//!   `/gimbal/commands` (`slew shape`, instead of the playback).
//!
//! The messages, their schemas and the CDR codec are `slew_msgs`; everything about recordings
//! that needs no bus (reading, analysis, plots) is `slew_recording`.

pub mod bench;
pub mod cli;
pub mod client;
pub mod command;
pub mod config;
pub mod dds;
pub mod demo;
pub mod plant;
pub mod playback;
pub mod recorder;
pub mod republish;
pub mod rt;
pub mod seconds;
pub mod send;
pub mod serve;
pub mod session;
pub mod shape;
pub mod solve;
pub mod tune;
