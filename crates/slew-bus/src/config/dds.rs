//! `[dds]`, `[topics]` and `[qos.*]`: where the nodes meet.

use std::net::IpAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::{ensure, ConfigError};
pub use slew_msgs::qos::{Durability, QosSetting, Reliability, WhenFull};

/// The largest ROS 2 domain id (the RTPS port formula of the DDS spec leaves 0..=232).
pub const MAX_DOMAIN_ID: u16 = 232;

/// DDS participant settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DdsConfig {
    /// Domain id; the environment variable `ROS_DOMAIN_ID` overrides it when set.
    #[serde(default)]
    pub domain_id: u16,
    /// Addresses of the interfaces DDS may use. Default: loopback only, so nothing leaves the
    /// machine unless a configuration names an interface.
    #[serde(default = "default_interfaces")]
    pub interfaces: Vec<IpAddr>,
    /// Service mapping: `enhanced` (Fast DDS peers, default) or `cyclone` (Cyclone peers).
    /// `basic` is refused: it is broken in ros2-client 0.12.1.
    #[serde(default)]
    pub service_mapping: ServiceMappingSetting,
    /// DDS Security (`[dds.security]`); absent = none (anyone on the domain is let in).
    #[serde(default)]
    pub security: Option<SecurityConfig>,
}

/// `[dds.security]`: the participant authenticates with the identity in `enclave` and is let in
/// only where the signed governance and permissions documents there allow (DDS Security 1.1,
/// RustDDS's builtin plugins; docs/hosts.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecurityConfig {
    /// A directory with the six files of a ROS 2 (SROS2) enclave, [`ENCLAVE_FILES`]; relative
    /// to the configuration file's directory.
    pub enclave: PathBuf,
}

/// The files of an enclave, as `DomainParticipantSecurityConfigFiles::with_ros_default_names`
/// reads them: identity CA, this participant's certificate and (unencrypted PKCS#8) key,
/// permissions CA, and the governance and permissions documents (S/MIME, signed by the
/// permissions CA).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

impl Default for DdsConfig {
    fn default() -> Self {
        DdsConfig {
            domain_id: 0,
            interfaces: default_interfaces(),
            service_mapping: ServiceMappingSetting::Enhanced,
            security: None,
        }
    }
}

fn default_interfaces() -> Vec<IpAddr> {
    vec![IpAddr::from([127, 0, 0, 1])]
}

impl DdsConfig {
    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        ensure(
            self.domain_id <= MAX_DOMAIN_ID,
            "dds.domain_id",
            self.domain_id,
            "a domain id 0..=232",
        )?;
        ensure(
            !self.interfaces.is_empty(),
            "dds.interfaces",
            &self.interfaces,
            "at least one interface address (\"127.0.0.1\" for loopback)",
        )?;
        if let Some(sec) = &self.security {
            let missing: Vec<&str> = ENCLAVE_FILES
                .into_iter()
                .filter(|f| !sec.enclave.join(f).is_file())
                .collect();
            ensure(
                missing.is_empty(),
                "dds.security.enclave",
                &sec.enclave,
                &format!(
                    "a directory holding {} (missing: {})",
                    ENCLAVE_FILES.join(", "),
                    missing.join(", ")
                ),
            )?;
        }
        Ok(())
    }

    /// A relative enclave is taken relative to `dir` (the configuration file's directory).
    pub(crate) fn resolve_paths(&mut self, dir: &Path) {
        if let Some(sec) = &mut self.security {
            if sec.enclave.is_relative() {
                sec.enclave = dir.join(&sec.enclave);
            }
        }
    }
}

/// The service mappings slew supports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceMappingSetting {
    #[default]
    Enhanced,
    Cyclone,
}

/// Topic and service names.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    pub commands: String,
    pub joint_states: String,
    pub play: String,
    pub status: String,
    pub solutions: String,
    pub solve_service: String,
    /// The plant's `diagnostic_msgs/DiagnosticArray` (the ROS convention: `/diagnostics`).
    pub diagnostics: String,
    /// Raw position targets for live shaping (`slew shape`): `Float64MultiArray`, one value
    /// per joint in `joints.names` order, any rate.
    pub targets: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            commands: "/gimbal/commands".into(),
            joint_states: "/joint_states".into(),
            play: "/slew/play".into(),
            status: "/slew/status".into(),
            solutions: "/slew/solutions".into(),
            solve_service: "/slew/solve".into(),
            diagnostics: "/diagnostics".into(),
            targets: "/gimbal/targets".into(),
        }
    }
}

impl Topics {
    /// Every name with its key.
    fn named(&self) -> [(&'static str, &str); 8] {
        [
            ("topics.commands", &self.commands),
            ("topics.joint_states", &self.joint_states),
            ("topics.play", &self.play),
            ("topics.status", &self.status),
            ("topics.solutions", &self.solutions),
            ("topics.solve_service", &self.solve_service),
            ("topics.diagnostics", &self.diagnostics),
            ("topics.targets", &self.targets),
        ]
    }

    /// Every name is a ROS 2 name the nodes can create (as `ros2_client::Name` parses it) and
    /// no two are the same.
    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        let named = self.named();
        for (i, (key, name)) in named.iter().enumerate() {
            ensure(
                ros2_client::Name::parse(name).is_ok(),
                *key,
                name,
                "a ROS 2 name such as \"/slew/play\" (segments of letters, digits and _, not \
                 starting with a digit, separated by single /)",
            )?;
            let taken = named[..i].iter().find(|(_, other)| other == name);
            ensure(
                taken.is_none(),
                *key,
                name,
                &format!(
                    "a name no other topic uses ({} has it)",
                    taken.map_or("", |t| t.0)
                ),
            )?;
        }
        Ok(())
    }
}

/// Explicit QoS for every topic (publisher and subscriber use the same profile).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QosConfig {
    pub commands: QosSetting,
    pub joint_states: QosSetting,
    pub play: QosSetting,
    pub status: QosSetting,
    pub solutions: QosSetting,
    pub service: QosSetting,
    /// The plant's diagnostics: transient-local, depth 1, so a playback that starts late (a
    /// restart) gets the plant's last word, and with it the setpoint the plant holds.
    pub diagnostics: QosSetting,
    /// The live-shaping targets: reliable, keep-last 256 (a burst from a planner is kept).
    pub targets: QosSetting,
}

impl Default for QosConfig {
    fn default() -> Self {
        // the 500 Hz streams keep 10 s: a reliable reader (the recorder on a loaded machine)
        // that lags by less than that never makes the writer refuse a setpoint (RustDDS's
        // reliable writer refuses a sample while its history is full of unacknowledged ones)
        let stream = QosSetting {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            depth: 5000,
            when_full: WhenFull::Fail,
        };
        let control = QosSetting {
            depth: 16,
            when_full: WhenFull::Fail,
            ..stream.clone()
        };
        QosConfig {
            commands: stream.clone(),
            joint_states: stream,
            play: control.clone(),
            // 12 s of statuses at 20 Hz, for the same reason as the streams'
            status: QosSetting {
                depth: 256,
                ..control.clone()
            },
            solutions: QosSetting {
                durability: Durability::TransientLocal,
                depth: 32,
                ..control.clone()
            },
            // deep: RustDDS evicts the oldest of max(depth, 64) received requests, taken or
            // not, so a burst deeper than that vanishes (see `crate::serve`)
            service: QosSetting {
                depth: 256,
                ..control.clone()
            },
            diagnostics: QosSetting {
                durability: Durability::TransientLocal,
                depth: 1,
                ..control.clone()
            },
            targets: QosSetting {
                depth: 256,
                ..control
            },
        }
    }
}

/// Largest keep-last depth accepted (RustDDS keeps that many samples per reader and writer).
pub const MAX_QOS_DEPTH: usize = 100_000;

impl QosConfig {
    /// Keep-last depths are 1..=[`MAX_QOS_DEPTH`]; `when_full = "wait_100ms"` only on a reliable
    /// profile (a best-effort writer never waits).
    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        for (name, q) in [
            ("commands", &self.commands),
            ("joint_states", &self.joint_states),
            ("play", &self.play),
            ("status", &self.status),
            ("solutions", &self.solutions),
            ("service", &self.service),
            ("diagnostics", &self.diagnostics),
            ("targets", &self.targets),
        ] {
            ensure(
                (1..=MAX_QOS_DEPTH).contains(&q.depth),
                format!("qos.{name}.depth"),
                q.depth,
                "a keep-last depth 1..=100000",
            )?;
            ensure(
                q.reliability == Reliability::Reliable || q.when_full == WhenFull::Fail,
                format!("qos.{name}.when_full"),
                "wait_100ms",
                "\"fail\" with reliability = \"best_effort\" (only a reliable writer can wait)",
            )?;
        }
        Ok(())
    }
}
