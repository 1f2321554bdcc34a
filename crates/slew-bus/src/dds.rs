//! The DDS participant and ROS 2 nodes of slew.
//!
//! Every participant is built with RustDDS `with_only_networks` on the configured interfaces
//! (loopback by default) and handed to ros2-client with `Context::from_domain_participant`, so
//! nothing leaves the machine unless a configuration names an interface. The domain id honours
//! `ROS_DOMAIN_ID` (ros2-client itself ignores it). Every publisher and subscription gets an
//! explicit QoS from the configuration; reliable publishers fail fast when full by default.
//!
//! **Source timestamps.** ros2-client 0.12's `Publisher::publish` always stamps a sample with
//! the time of the call (`Timestamp::now()`) and has no way to pass another. A
//! [`StampedPublisher`] is a RustDDS DataWriter on the node's topic, created from the same
//! participant, whose samples carry the source timestamp the caller gives
//! (`DataWriter::write(data, Some(ts))`): the playback stamps each setpoint with the time of
//! its tick ([`rtps_timestamp`] makes the nanoseconds survive the 2^-32 s wire format exactly).

use std::time::Duration;

use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    ServiceMapping, Subscription,
};
use rustdds::{DataWriterStatus, DomainParticipantBuilder, QosPolicies, StatusEvented, Timestamp};

use serde::{Deserialize, Serialize};
use slew_msgs::{Play, PlaybackStatus, RosType, SolveCommandRequest, SolveCommandResponse};

use crate::config::{self, BusConfig, QosSetting, ServiceMappingSetting};

/// Errors creating DDS entities.
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    #[error("cannot create the DDS participant on domain {domain}: {reason}")]
    Participant { domain: u16, reason: String },
    #[error("cannot create {what}: {reason}")]
    Create { what: String, reason: String },
    #[error("invalid ROS name {name:?}: {reason}")]
    Name { name: String, reason: String },
    #[error(transparent)]
    Config(#[from] config::ConfigError),
}

/// Maps a ros2-client / RustDDS error in creating `what` (`node /slew/x`, `publisher /y`, …)
/// to [`DdsError::Create`].
fn create_failed<E: std::fmt::Debug>(what: String) -> impl FnOnce(E) -> DdsError {
    move |e| DdsError::Create {
        what,
        reason: format!("{e:?}"),
    }
}

/// The ros2-client QoS of a configured profile.
pub fn qos(s: &QosSetting) -> QosProfile {
    use ros2_client::qos::{Durability, History, Reliability, WhenFull};
    let when_full = match s.when_full {
        config::WhenFull::Fail => WhenFull::Fail,
        config::WhenFull::Wait100ms => WhenFull::Wait(Duration::from_millis(100)),
    };
    QosProfile::subscription_default()
        .reliability(match s.reliability {
            config::Reliability::Reliable => Reliability::Reliable { when_full },
            config::Reliability::BestEffort => Reliability::BestEffort,
        })
        .durability(match s.durability {
            config::Durability::Volatile => Durability::Volatile,
            config::Durability::TransientLocal => Durability::TransientLocal,
        })
        .history(History::KeepLast { depth: s.depth })
}

/// The ros2-client service mapping of the setting.
pub fn service_mapping(s: ServiceMappingSetting) -> ServiceMapping {
    match s {
        ServiceMappingSetting::Enhanced => ServiceMapping::Enhanced,
        ServiceMappingSetting::Cyclone => ServiceMapping::Cyclone,
    }
}

/// Parse an absolute ROS name such as `/gimbal/commands`.
pub fn ros_name(full: &str) -> Result<Name, DdsError> {
    Name::parse(full).map_err(|e| DdsError::Name {
        name: full.to_string(),
        reason: format!("{e:?}"),
    })
}

/// A DDS participant restricted to the configured interfaces, as a ros2-client context.
pub fn context(cfg: &BusConfig) -> Result<Context, DdsError> {
    let domain = cfg.domain_id()?;
    let mut builder = DomainParticipantBuilder::new(domain)
        .with_only_networks(cfg.dds.interfaces.iter().copied());
    if let Some(sec) = &cfg.dds.security {
        // (the key is unencrypted PKCS#8: RustDDS 0.15.1 reads no password)
        builder = builder.builtin_security(
            rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                &sec.enclave,
                String::new(),
            ),
        );
    }
    let dp = builder.build().map_err(|e| DdsError::Participant {
        domain,
        reason: format!("{e:?}"),
    })?;
    Context::from_domain_participant(dp).map_err(|e| DdsError::Participant {
        domain,
        reason: format!("{e:?}"),
    })
}

/// A node named `/slew/<name>` (no rosout, no parameter services).
pub fn node(ctx: &Context, name: &str) -> Result<Node, DdsError> {
    let nn = NodeName::new("/slew", name).map_err(|e| DdsError::Name {
        name: name.to_string(),
        reason: format!("{e:?}"),
    })?;
    // (the parameter services would be six more endpoints per node for a secure domain's
    // permissions to grant, and nothing of slew uses them)
    let options = NodeOptions::new()
        .enable_rosout(false)
        .start_parameter_services(false);
    ctx.new_node(nn, options)
        .map_err(create_failed(format!("node {name}")))
}

/// Start the node's spinner on the current tokio runtime (without it, matching and services
/// never complete). It stops when the node is dropped.
pub fn spawn_spinner(node: &mut Node) -> Result<(), DdsError> {
    let sp = node.spinner().map_err(create_failed("spinner".into()))?;
    tokio::spawn(async move {
        if let Err(e) = sp.spin().await {
            tracing::warn!("spinner ended: {e:?}");
        }
    });
    Ok(())
}

/// A `/slew/solve` request as ros2-client's services take it: [`SolveCommandRequest`] with
/// ros2-client's `Message` marker (serialised as the inner message, byte for byte).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SolveRequest(pub SolveCommandRequest);
impl ros2_client::Message for SolveRequest {}

/// A `/slew/solve` response as ros2-client's services take it (see [`SolveRequest`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SolveResponse(pub SolveCommandResponse);
impl ros2_client::Message for SolveResponse {}

/// The ros2-client type name of `M` (DDS `pkg::msg::dds_::Type_`).
pub fn type_name<M: RosType>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

/// The DDS topic of `M` named `topic`, and the QoS policies of `q`.
fn topic_of<M: RosType>(
    node: &mut Node,
    topic: &str,
    q: &QosSetting,
) -> Result<(rustdds::Topic, QosProfile), DdsError> {
    let qp = qos(q);
    let t = node
        .create_topic(&ros_name(topic)?, type_name::<M>(), &qp)
        .map_err(create_failed(format!("topic {topic}")))?;
    Ok((t, qp))
}

/// A publisher of `M` on `topic` with QoS `q`.
pub fn publisher<M: RosType + serde::Serialize>(
    node: &mut Node,
    topic: &str,
    q: &QosSetting,
) -> Result<Publisher<M>, DdsError> {
    let (t, qp) = topic_of::<M>(node, topic, q)?;
    node.create_publisher(&t, Some(qp))
        .map_err(create_failed(format!("publisher {topic}")))
}

/// The RTPS timestamp of `ns` (ns since the epoch; valid until 2106).
///
/// RTPS time is seconds + fraction / 2^32. Receivers (ros2-client's `MessageInfo`, rmw)
/// truncate the fraction to whole nanoseconds, so the fraction is rounded *up* here: then
/// `ns <= fraction * 1e9 / 2^32 < ns + 1` and they get `ns` back exactly.
pub fn rtps_timestamp(ns: u64) -> Timestamp {
    let (secs, sub) = (ns / 1_000_000_000, ns % 1_000_000_000);
    let frac = (sub << 32).div_ceil(1_000_000_000);
    Timestamp::from_ticks((secs << 32) | frac)
}

/// A publisher whose samples carry the DDS source timestamp the caller gives (module doc).
///
/// It is a plain RustDDS writer on the participant of the node's context, so the node's ROS
/// graph information (`ros_discovery_info`) does not list it: ROS 2 tools see the endpoint on
/// the topic, without a node name. Its matched readers are counted from the writer's own
/// `PublicationMatched` statuses ([`StampedPublisher::subscription_count`]).
pub struct StampedPublisher<M: serde::Serialize> {
    writer: rustdds::no_key::DataWriterCdr<M>,
    matched: usize,
}

impl<M: serde::Serialize> StampedPublisher<M> {
    /// Write `m` with source timestamp `stamp_ns` (ns since the epoch). Never waits longer
    /// than the QoS allows (a reliable writer configured to fail fast refuses at once).
    pub fn publish_at(&self, m: M, stamp_ns: u64) -> Result<(), rustdds::dds::WriteError<M>> {
        self.writer.write(m, Some(rtps_timestamp(stamp_ns)))
    }

    /// Wait (at most `max_wait`) until every matched reliable reader has acknowledged every
    /// sample written: before a node drops the writer at exit, so its last samples are not
    /// lost in flight. `false` if some were still unacknowledged.
    pub fn flush(&self, max_wait: std::time::Duration) -> bool {
        self.writer
            .wait_for_acknowledgments(max_wait)
            .unwrap_or(false)
    }

    /// The number of readers currently matched (the last `PublicationMatched` status taken
    /// from the writer; call it now and then, the status queue is short).
    pub fn subscription_count(&mut self) -> usize {
        while let Some(st) = self.writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = st {
                self.matched = usize::try_from(current.count()).unwrap_or(0);
            }
        }
        self.matched
    }
}

/// A [`StampedPublisher`] of `M` on `topic` with QoS `q` (on the node's topic and the
/// participant of `ctx`, the context the node was made from).
pub fn stamped_publisher<M: RosType + serde::Serialize>(
    ctx: &Context,
    node: &mut Node,
    topic: &str,
    q: &QosSetting,
) -> Result<StampedPublisher<M>, DdsError> {
    let (t, qp) = topic_of::<M>(node, topic, q)?;
    stamped_publisher_on(ctx, &t, qp)
}

/// The setpoint writer of the playback and the shaping node: `topics.commands` with
/// `qos.commands`, each setpoint stamped with its tick.
pub fn setpoint_publisher(
    ctx: &Context,
    node: &mut Node,
    cfg: &crate::config::BusConfig,
) -> Result<StampedPublisher<slew_msgs::Float64MultiArray>, DdsError> {
    stamped_publisher(ctx, node, &cfg.topics.commands, &cfg.qos.commands)
}

/// A [`StampedPublisher`] on the DDS topic `t` (made by a node of `ctx`) with QoS `qp`.
pub fn stamped_publisher_on<M: serde::Serialize>(
    ctx: &Context,
    t: &rustdds::Topic,
    qp: QosProfile,
) -> Result<StampedPublisher<M>, DdsError> {
    let what = format!("publisher {}", rustdds::TopicDescription::name(t));
    let publisher = ctx
        .domain_participant()
        .create_publisher(&QosPolicies::from(ros2_client::DEFAULT_PUBLISHER_QOS))
        .map_err(create_failed(what.clone()))?;
    let writer = publisher
        .create_datawriter_no_key_cdr::<M>(t, Some(QosPolicies::from(qp)))
        .map_err(create_failed(what))?;
    Ok(StampedPublisher { writer, matched: 0 })
}

/// A subscription to `M` on `topic` with QoS `q`.
pub fn subscription<M: RosType>(
    node: &mut Node,
    topic: &str,
    q: &QosSetting,
) -> Result<Subscription<M>, DdsError> {
    let (t, qp) = topic_of::<M>(node, topic, q)?;
    node.create_subscription(&t, Some(qp))
        .map_err(create_failed(format!("subscription {topic}")))
}

/// What a node that plays commands needs besides the solver: a [`Play`] publisher and a
/// [`PlaybackStatus`] subscription, on the configured topics and QoS.
pub fn player_endpoints(
    node: &mut Node,
    cfg: &BusConfig,
) -> Result<(Publisher<Play>, Subscription<PlaybackStatus>), DdsError> {
    Ok((
        publisher::<Play>(node, &cfg.topics.play, &cfg.qos.play)?,
        subscription::<PlaybackStatus>(node, &cfg.topics.status, &cfg.qos.status)?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_mapping_is_explicit() {
        let q = qos(&QosSetting {
            reliability: config::Reliability::Reliable,
            durability: config::Durability::TransientLocal,
            depth: 5,
            when_full: config::WhenFull::Fail,
        });
        assert_eq!(
            q.reliability,
            ros2_client::qos::Reliability::Reliable {
                when_full: ros2_client::qos::WhenFull::Fail
            }
        );
        assert_eq!(q.history, ros2_client::qos::History::KeepLast { depth: 5 });
        assert_eq!(q.durability, ros2_client::qos::Durability::TransientLocal);
    }

    #[test]
    fn rtps_timestamps_round_trip_to_the_nanosecond() {
        use ros2_client::ROSTime;
        let base = 1_797_000_000_123_456_789u64;
        let mut ns: Vec<u64> = (0..20_000u64).map(|k| base + k * 2_000_000).collect();
        ns.extend((0..20_000u64).map(|k| base + k * 7_919));
        ns.extend([
            0,
            1,
            999_999_999,
            1_000_000_000,
            4_000_000_000 * 1_000_000_000,
        ]);
        for n in ns {
            let back = ROSTime::try_from(rtps_timestamp(n))
                .ok()
                .map(|t| t.to_nanos());
            assert_eq!(back, Some(n as i64), "{n}");
        }
    }

    #[test]
    fn names() {
        assert!(ros_name("/gimbal/commands").is_ok());
        assert!(ros_name("no spaces allowed").is_err());
    }
}
