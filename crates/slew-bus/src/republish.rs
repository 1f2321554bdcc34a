//! Republishing a recording onto the ROS 2 bus (`slew replay FILE` without `--out`).
//!
//! The participant comes from [`crate::dds::context`]: RustDDS restricted to the configured
//! interfaces (loopback by default). Every recorded channel gets a topic under its recorded
//! type name (`pkg/msg/Type` -> DDS `pkg::msg::dds_::Type_`) with the QoS of its
//! `offered_qos_profiles` (reliability, durability, keep-last depth; reliable writers fail
//! fast when full), and the recorded CDR body is published verbatim as [`RawCdr`], so types
//! slew does not know are republished too. `/clock` (`rosgraph_msgs/msg/Clock`) carries the
//! recorded log time of each message when asked. Pacing: [`slew_recording::replay::run_paced`].
//!
//! Source timestamps ([`Stamps`]): by default each message is stamped with the time it is sent;
//! with `--keep-stamps` with the time it was recorded with (MCAP publish time, else log time)
//! plus one constant, so the data keep their own times. The writers are
//! [`dds::StampedPublisher`]s (RustDDS writers on the replay node's topics), which ROS 2 tools see
//! on their topics without a node name.

use std::collections::BTreeMap;
use std::time::Duration;

use ros2_client::{MessageTypeName, Publisher};
use serde::{ser::SerializeTuple, Deserialize, Serialize};
use slew_msgs::qos::{qos_from_offered, Durability, QosSetting, Reliability, WhenFull};
use slew_recording::cli::{BusTarget, ReplayArgs};
use slew_recording::pacing::Pacing;
use slew_recording::read::event_time;
use slew_recording::read::Recording;
use slew_recording::replay::{self, ReplayReport};
use slew_recording::stats::Quantiles;
use slew_recording::ReplayError;

use crate::config::BusConfig;
use crate::dds;

/// A CDR body copied verbatim: serialised as a fixed-length tuple of octets (CDR arrays carry
/// no length and octets need no alignment), so the bytes on the wire are the recorded ones.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawCdr(pub Vec<u8>);

impl Serialize for RawCdr {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for RawCdr {
    fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(serde::de::Error::custom("RawCdr is only published"))
    }
}

impl ros2_client::Message for RawCdr {}

/// `rosgraph_msgs/msg/Clock`.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: slew_msgs::Time,
}

/// `pkg/msg/Type` (or `pkg/Type`) as a ros2-client type name.
pub fn type_name(full: &str) -> Option<MessageTypeName> {
    let parts: Vec<&str> = full.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", name] | [pkg, name] if !pkg.is_empty() && !name.is_empty() => {
            Some(MessageTypeName::new(pkg, name))
        }
        _ => None,
    }
}

fn bus_err(e: impl std::fmt::Display) -> ReplayError {
    ReplayError::Bus(e.to_string())
}

/// The bus as the target of `slew replay` (the configuration is read from `--config`).
pub struct Bus;

impl BusTarget for Bus {
    fn republish(
        &self,
        rec: &Recording,
        a: &ReplayArgs,
        p: &Pacing,
    ) -> Result<ReplayReport, ReplayError> {
        let cfg = BusConfig::load(&a.config).map_err(|e| ReplayError::BusConfig(Box::new(e)))?;
        let stamps = if a.keep_stamps {
            Stamps::Recorded
        } else {
            Stamps::Sent
        };
        let r = Republish {
            topics: &a.topics,
            pacing: p,
            clock: a.clock,
            wait_s: a.wait,
            stamps,
        };
        republish(rec, &cfg, &r)
    }
}

/// The DDS source timestamp a republished message carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stamps {
    /// When it is sent.
    Sent,
    /// Its recorded time (publish time, else log time) + (send time - recorded time) of the
    /// first message sent: the data keep their own times and spacing.
    Recorded,
}

/// The longest `--wait` for subscribers before republishing, seconds.
pub const MAX_WAIT_S: f64 = 60.0;

/// What [`republish`] sends and how: the `topics` (empty: all), paced by `pacing`, after
/// waiting `wait_s` for subscribers to match (at most [`MAX_WAIT_S`]; NaN or negative is
/// `BadNumber`), with `/clock` if `clock`, stamped as `stamps` says.
#[derive(Clone, Copy, Debug)]
pub struct Republish<'a> {
    pub topics: &'a [String],
    pub pacing: &'a Pacing,
    pub clock: bool,
    pub wait_s: f64,
    pub stamps: Stamps,
}

impl<'a> Republish<'a> {
    /// Every topic at `pacing`, after 2 s for subscribers, no `/clock`, stamped when sent.
    pub fn new(pacing: &'a Pacing) -> Self {
        Republish {
            topics: &[],
            pacing,
            clock: false,
            wait_s: 2.0,
            stamps: Stamps::Sent,
        }
    }
}

/// Republish `rec` onto the bus of `cfg` as `r` says.
pub fn republish(
    rec: &Recording,
    cfg: &BusConfig,
    r: &Republish<'_>,
) -> Result<ReplayReport, ReplayError> {
    let Republish {
        topics,
        pacing,
        clock,
        wait_s,
        stamps,
    } = *r;
    let wait = crate::seconds::duration("--wait", wait_s, f64::MAX)
        .map_err(|_| ReplayError::BadNumber {
            option: "--wait",
            value: wait_s,
            expected: "a finite time >= 0 s",
        })?
        .min(Duration::from_secs_f64(MAX_WAIT_S));
    let msgs = replay::select(rec, topics);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(bus_err)?;
    let _guard = rt.enter();
    let ctx = dds::context(cfg).map_err(bus_err)?;
    let mut node = dds::node(&ctx, "replay").map_err(bus_err)?;
    let mut pubs: BTreeMap<u16, dds::StampedPublisher<RawCdr>> = BTreeMap::new();
    for c in rec.channels.values() {
        if !msgs.iter().any(|m| m.channel_id == c.id) {
            continue;
        }
        let ty = rec.type_of(c.id);
        let tn = type_name(ty).ok_or_else(|| ReplayError::NotRosType {
            topic: c.topic.clone(),
            ty: ty.to_string(),
        })?;
        let q = dds::qos(&qos_from_offered(
            c.metadata.get("offered_qos_profiles").map(String::as_str),
        ));
        let name = dds::ros_name(&c.topic).map_err(bus_err)?;
        let t = node
            .create_topic(&name, tn, &q)
            .map_err(|e| bus_err(format!("{e:?}")))?;
        let p = dds::stamped_publisher_on::<RawCdr>(&ctx, &t, q).map_err(bus_err)?;
        pubs.insert(c.id, p);
    }
    let clock_pub: Option<Publisher<Clock>> = if clock {
        let q = dds::qos(&QosSetting {
            reliability: Reliability::BestEffort,
            durability: Durability::Volatile,
            depth: 1,
            when_full: WhenFull::Fail,
        });
        let t = node
            .create_topic(
                &dds::ros_name("/clock").map_err(bus_err)?,
                MessageTypeName::new("rosgraph_msgs", "Clock"),
                &q,
            )
            .map_err(|e| bus_err(format!("{e:?}")))?;
        Some(
            node.create_publisher::<Clock>(&t, Some(q))
                .map_err(|e| bus_err(format!("{e:?}")))?,
        )
    } else {
        None
    };
    dds::spawn_spinner(&mut node).map_err(bus_err)?;
    std::thread::sleep(wait);
    let mut failed = 0u64;
    // (send time - recorded time) of the first message, for Stamps::Recorded
    let mut shift: Option<i128> = None;
    let (n, passes, late, wall) = replay::run_paced(&msgs, pacing, |m, now| {
        if let Some(c) = &clock_pub {
            let _ = c.publish(Clock {
                clock: slew_msgs::Time::from_nanos(m.log_time),
            });
        }
        let Some(p) = pubs.get(&m.channel_id) else {
            return Ok(());
        };
        // only little-endian plain CDR is copied verbatim (the writer adds its own header)
        if m.data.len() < 4 || m.data[1] != 0x01 {
            failed += 1;
            return Ok(());
        }
        let stamp = match stamps {
            Stamps::Sent => now,
            Stamps::Recorded => {
                let t = i128::from(event_time(m));
                let d = *shift.get_or_insert(i128::from(now) - t);
                u64::try_from(t + d).unwrap_or(now)
            }
        };
        if p.publish_at(RawCdr(m.data[4..].to_vec()), stamp).is_err() {
            failed += 1;
        }
        Ok(())
    })?;
    // let reliable writers deliver the tail before the participant goes away
    std::thread::sleep(Duration::from_millis(300));
    drop(clock_pub);
    drop(pubs);
    drop(node);
    drop(ctx);
    Ok(ReplayReport {
        messages: n,
        passes,
        topics: rec
            .channels
            .values()
            .filter(|c| msgs.iter().any(|m| m.channel_id == c.id))
            .map(|c| c.topic.clone())
            .collect(),
        rate: pacing.rate,
        start_s: pacing.start_s,
        wall_s: wall,
        lateness_us: Quantiles::of(late),
        output: None,
        publish_failures: failed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_cdr_is_copied_verbatim() {
        let body = vec![3u8, 0, 0, 0, 1, 2, 3, 4, 5];
        let enc =
            rustdds::cdr_encoding::to_vec::<RawCdr, byteorder::LittleEndian>(&RawCdr(body.clone()))
                .unwrap();
        assert_eq!(enc, body);
    }

    #[test]
    fn type_names_are_parsed() {
        assert!(type_name("std_msgs/msg/Float64MultiArray").is_some());
        assert!(type_name("nonsense").is_none());
    }
}
