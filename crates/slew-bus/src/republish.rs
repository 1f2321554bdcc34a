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
            wait_subscriptions: a.wait_matching_subscriptions,
            qos_depth: a.qos_depth,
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
/// `BadNumber`), with `/clock` if `clock`, stamped as `stamps` says. With
/// `wait_subscriptions` > 0 the wait ends as soon as every topic has that many matched
/// readers, settled ([`matched_and_settled`]), and not reaching it in `wait_s` is
/// [`ReplayError::NoSubscribers`]; with 0 it is a fixed sleep of `wait_s`. `qos_depth`
/// replaces every writer's recorded keep-last depth (1 to [`MAX_QOS_DEPTH`], else
/// `BadNumber`).
#[derive(Clone, Copy, Debug)]
pub struct Republish<'a> {
    pub topics: &'a [String],
    pub pacing: &'a Pacing,
    pub clock: bool,
    pub wait_s: f64,
    pub wait_subscriptions: usize,
    pub qos_depth: Option<usize>,
    pub stamps: Stamps,
}

/// The largest `--qos-depth`.
pub const MAX_QOS_DEPTH: usize = 100_000;

impl<'a> Republish<'a> {
    /// Every topic at `pacing`, after 2 s for subscribers, no `/clock`, stamped when sent.
    pub fn new(pacing: &'a Pacing) -> Self {
        Republish {
            topics: &[],
            pacing,
            clock: false,
            wait_s: 2.0,
            wait_subscriptions: 0,
            qos_depth: None,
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
        wait_subscriptions,
        qos_depth,
        stamps,
    } = *r;
    if let Some(d) = qos_depth.filter(|d| !(1..=MAX_QOS_DEPTH).contains(d)) {
        return Err(ReplayError::BadNumber {
            option: "--qos-depth",
            value: d as f64,
            expected: "from 1 to 100000",
        });
    }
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
        let mut offered =
            qos_from_offered(c.metadata.get("offered_qos_profiles").map(String::as_str));
        offered.depth = qos_depth.unwrap_or(offered.depth);
        let q = dds::qos(&offered);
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
    if wait_subscriptions == 0 {
        std::thread::sleep(wait);
    } else {
        let start = std::time::Instant::now();
        let need = Matching {
            want: wait_subscriptions,
            limit: wait,
            settled: crate::client::settle_time(cfg),
            poll: POLL,
        };
        let counts = || pubs.values_mut().map(|p| p.subscription_count()).collect();
        let waited = matched_and_settled(&need, counts, || start.elapsed(), std::thread::sleep);
        if let Err((k, matched)) = waited {
            return Err(ReplayError::NoSubscribers {
                topic: pubs
                    .keys()
                    .nth(k)
                    .and_then(|id| rec.channels.get(id))
                    .map_or_else(|| "the replayed topics".to_string(), |c| c.topic.clone()),
                matched,
                wanted: wait_subscriptions,
                waited_s: wait.as_secs_f64(),
            });
        }
        tracing::info!(
            "every replayed topic has {wait_subscriptions} matched subscription(s) after {:.2} s",
            start.elapsed().as_secs_f64()
        );
    }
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
    // reliable writers deliver their last messages before the participant goes away: every
    // matched reader acknowledges them (at most FLUSH_WAIT per topic; best-effort writers and
    // readers that left are not waited for)
    let unacknowledged = pubs.values().filter(|p| !p.flush(FLUSH_WAIT)).count();
    if unacknowledged > 0 {
        tracing::warn!(
            "{unacknowledged} replayed topic(s) still had unacknowledged messages after {} s",
            FLUSH_WAIT.as_secs_f64()
        );
    }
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

/// The longest wait at the end for the readers to acknowledge a topic's last messages.
const FLUSH_WAIT: Duration = Duration::from_secs(5);

/// How often [`matched_and_settled`] reads the matched counts.
const POLL: Duration = Duration::from_millis(20);

/// What [`matched_and_settled`] waits for: `want` readers on every writer, the counts unchanged
/// for `settled`, within `limit`, read every `poll`.
#[derive(Clone, Copy, Debug)]
struct Matching {
    want: usize,
    limit: Duration,
    settled: Duration,
    poll: Duration,
}

/// Wait until every count of `counts()` (one per writer) is at least `need.want` and no count
/// has changed for `need.settled`, reading them every `need.poll` (`sleep`) on the clock
/// `elapsed` (time since the wait began). A count that reaches `want` while another writer's
/// readers are still being discovered restarts the settling, so a reader matched just after
/// the first ones is waited for. `Err((writer, count))`, the writer with the fewest readers
/// and their number, once `elapsed` passes `need.limit`. Pure: the clock and the sleep are
/// injected (tested on a fake clock).
fn matched_and_settled(
    need: &Matching,
    mut counts: impl FnMut() -> Vec<usize>,
    mut elapsed: impl FnMut() -> Duration,
    mut sleep: impl FnMut(Duration),
) -> Result<(), (usize, usize)> {
    let mut last = counts();
    let mut since = elapsed();
    loop {
        let now = elapsed();
        let enough = last.iter().all(|&n| n >= need.want);
        if enough && now.saturating_sub(since) >= need.settled {
            return Ok(());
        }
        if now >= need.limit {
            let fewest = last.iter().enumerate().min_by_key(|(_, n)| **n);
            return Err(fewest.map_or((0, 0), |(k, n)| (k, *n)));
        }
        sleep(need.poll);
        let next = counts();
        if next != last {
            (last, since) = (next, elapsed());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    const NEED: Matching = Matching {
        want: 2,
        limit: Duration::from_secs(10),
        settled: Duration::from_millis(500),
        poll: Duration::from_millis(20),
    };

    /// Run [`matched_and_settled`] on a fake clock where `counts_at(t)` gives the matched
    /// counts at time t; returns the outcome and the time it came.
    fn wait_on_fake_clock(
        need: &Matching,
        counts_at: impl Fn(Duration) -> Vec<usize>,
    ) -> (Result<(), (usize, usize)>, Duration) {
        let t = Cell::new(Duration::ZERO);
        let r = matched_and_settled(
            need,
            || counts_at(t.get()),
            || t.get(),
            |d| t.set(t.get() + d),
        );
        (r, t.get())
    }

    #[test]
    fn starts_once_every_writer_has_its_readers_settled() {
        let ms = Duration::from_millis;
        // writer 0 matches two readers at 100 ms, writer 1 its second only at 1.5 s
        let (r, t) = wait_on_fake_clock(&NEED, |t| {
            vec![
                if t >= ms(100) { 2 } else { 0 },
                if t >= ms(1500) { 2 } else { 1 },
            ]
        });
        assert_eq!(r, Ok(()));
        assert!(t >= ms(2000) && t <= ms(2040), "{t:?}");
    }

    #[test]
    fn a_count_that_keeps_changing_is_not_settled() {
        let ms = Duration::from_millis;
        // a third reader comes and goes every 300 ms: never still for 500 ms
        let (r, t) = wait_on_fake_clock(&NEED, |t| vec![2 + (t.as_millis() / 300 % 2) as usize]);
        // 10 s / 300 ms is odd: the count at the limit is 3
        assert_eq!(r, Err((0, 3)));
        assert!(t >= NEED.limit && t <= NEED.limit + ms(20), "{t:?}");
    }

    #[test]
    fn too_few_readers_fail_at_the_limit_with_the_lowest_count() {
        let (r, t) = wait_on_fake_clock(&NEED, |_| vec![3, 1]);
        assert_eq!(r, Err((1, 1)));
        assert!(t >= NEED.limit, "{t:?}");
    }

    #[test]
    fn readers_present_from_the_start_wait_only_the_settling() {
        let (r, t) = wait_on_fake_clock(&NEED, |_| vec![2, 5]);
        assert_eq!(r, Ok(()));
        assert_eq!(t, Duration::from_millis(500));
    }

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
