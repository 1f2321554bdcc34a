//! The QoS of a topic as slew configures it, and its rosbag2 form: the `offered_qos_profiles`
//! YAML that MCAP channels carry (written by the recorder, read back by the replayer).

use serde::Deserialize;

/// One QoS profile.
#[derive(Clone, Debug, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct QosSetting {
    pub reliability: Reliability,
    pub durability: Durability,
    /// Keep-last depth.
    pub depth: usize,
    /// What a reliable publish does when its send window is full: `fail` (default; the
    /// 500 Hz loops count the failure and never wait) or `wait_100ms`.
    #[serde(default)]
    pub when_full: WhenFull,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    Reliable,
    BestEffort,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    Volatile,
    TransientLocal,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WhenFull {
    #[default]
    Fail,
    #[serde(rename = "wait_100ms")]
    Wait100ms,
}

/// rosbag2's YAML for one offered QoS profile (rmw enum values: reliability 1 reliable / 2 best
/// effort, durability 1 transient local / 2 volatile, history 1 keep last, liveliness 1
/// automatic; infinite durations as the maximum sec/nsec).
pub fn offered_qos_yaml(q: &QosSetting) -> String {
    let reliability = match q.reliability {
        Reliability::Reliable => 1,
        Reliability::BestEffort => 2,
    };
    let durability = match q.durability {
        Durability::TransientLocal => 1,
        Durability::Volatile => 2,
    };
    let inf = "\n    sec: 2147483647\n    nsec: 4294967295";
    format!(
        "- history: 1\n  depth: {}\n  reliability: {reliability}\n  durability: {durability}\n  deadline:{inf}\n  lifespan:{inf}\n  liveliness: 1\n  liveliness_lease_duration:{inf}\n  avoid_ros_namespace_conventions: false",
        q.depth
    )
}

/// The QoS of rosbag2's `offered_qos_profiles` YAML (first profile; rmw enums: reliability
/// 1 reliable / 2 best effort, durability 1 transient local / 2 volatile). Unknown or missing:
/// reliable, volatile, depth 10.
pub fn qos_from_offered(yaml: Option<&str>) -> QosSetting {
    let mut q = QosSetting {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
        when_full: WhenFull::Fail,
    };
    let Some(yaml) = yaml else {
        return q;
    };
    let mut seen = 0;
    for line in yaml.lines() {
        let l = line.trim_start_matches(['-', ' ']);
        if line.trim_start().starts_with('-') {
            seen += 1;
            if seen > 1 {
                break;
            }
        }
        let Some((k, v)) = l.split_once(':') else {
            continue;
        };
        let v = v.trim();
        match k.trim() {
            "reliability" if v == "2" || v == "best_effort" => {
                q.reliability = Reliability::BestEffort;
            }
            "durability" if v == "1" || v == "transient_local" => {
                q.durability = Durability::TransientLocal;
            }
            "depth" => {
                if let Ok(d) = v.parse::<usize>() {
                    q.depth = d.max(1);
                }
            }
            _ => {}
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offered_qos_round_trips() {
        let y = "- history: 1\n  depth: 8\n  reliability: 2\n  durability: 1\n  deadline:\n    sec: 1\n";
        let q = qos_from_offered(Some(y));
        assert_eq!(q.depth, 8);
        assert_eq!(q.reliability, Reliability::BestEffort);
        assert_eq!(q.durability, Durability::TransientLocal);
        assert_eq!(qos_from_offered(None).reliability, Reliability::Reliable);
        assert_eq!(qos_from_offered(Some(&offered_qos_yaml(&q))), q);
    }
}
