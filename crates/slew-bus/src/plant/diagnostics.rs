//! What the plant says on `/diagnostics`: its [`PlantState`] and the setpoint each joint holds
//! ([`diagnostics`]), and reading the held setpoints back ([`held_setpoints`]).

use super::PlantReport;
use slew_msgs::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};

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
