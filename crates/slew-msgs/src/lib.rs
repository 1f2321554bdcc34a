//! The messages of slew's bus, with no DDS dependency: what the bus nodes publish, the recorder
//! stores and every offline tool reads.
//!
//! - [`types`]: the ROS 2 messages as serde structs whose fields follow their `.msg` files in
//!   order (`interfaces/slew_interfaces/` for slew's own, `ros_msgs/` for the standard ones);
//! - [`schema`]: those `.msg` texts, and the rosbag2 `ros2msg` schema of a type;
//! - [`cdr`]: the one `cdr` payload codec (encapsulation header + CDR body);
//! - [`qos`]: a topic's QoS and its rosbag2 `offered_qos_profiles` YAML.
//!
//! ```
//! use slew_msgs::{cdr, Float64MultiArray};
//! let m = Float64MultiArray { data: vec![0.5, 0.0], ..Default::default() };
//! let payload = cdr::encode(&m)?;
//! assert_eq!(cdr::decode::<Float64MultiArray>(&payload)?, m);
//! # Ok::<(), slew_msgs::cdr::CdrError>(())
//! ```

pub mod cdr;
pub mod qos;
pub mod schema;
pub mod types;

pub use cdr::CdrError;
pub use types::*;
