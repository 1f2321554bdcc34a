//! `ros2msg` schema texts for MCAP, generated from the `.msg` files at build time.
//!
//! The texts are the repository's own `.msg` files (`interfaces/slew_interfaces/msg/`) and the
//! ROS 2 definitions of the standard types (`crates/slew-bus/ros_msgs/`), embedded with
//! `include_str!`. [`ros2msg_schema`] follows the rosbag2 convention: the root type's `.msg`,
//! then for every dependency (depth first, each once) a line of 80 `=`, a line
//! `MSG: pkg/Type`, and that type's `.msg`.

use std::collections::BTreeSet;

/// One known `.msg` file: `(package, type name, text)`.
const MSG_FILES: &[(&str, &str, &str)] = &[
    (
        "builtin_interfaces",
        "Time",
        include_str!("../ros_msgs/builtin_interfaces/msg/Time.msg"),
    ),
    (
        "std_msgs",
        "Header",
        include_str!("../ros_msgs/std_msgs/msg/Header.msg"),
    ),
    (
        "std_msgs",
        "MultiArrayDimension",
        include_str!("../ros_msgs/std_msgs/msg/MultiArrayDimension.msg"),
    ),
    (
        "std_msgs",
        "MultiArrayLayout",
        include_str!("../ros_msgs/std_msgs/msg/MultiArrayLayout.msg"),
    ),
    (
        "std_msgs",
        "Float64MultiArray",
        include_str!("../ros_msgs/std_msgs/msg/Float64MultiArray.msg"),
    ),
    (
        "sensor_msgs",
        "JointState",
        include_str!("../ros_msgs/sensor_msgs/msg/JointState.msg"),
    ),
    (
        "diagnostic_msgs",
        "KeyValue",
        include_str!("../ros_msgs/diagnostic_msgs/msg/KeyValue.msg"),
    ),
    (
        "diagnostic_msgs",
        "DiagnosticStatus",
        include_str!("../ros_msgs/diagnostic_msgs/msg/DiagnosticStatus.msg"),
    ),
    (
        "diagnostic_msgs",
        "DiagnosticArray",
        include_str!("../ros_msgs/diagnostic_msgs/msg/DiagnosticArray.msg"),
    ),
    (
        "slew_interfaces",
        "Play",
        include_str!("../../../interfaces/slew_interfaces/msg/Play.msg"),
    ),
    (
        "slew_interfaces",
        "PlaybackStatus",
        include_str!("../../../interfaces/slew_interfaces/msg/PlaybackStatus.msg"),
    ),
    (
        "slew_interfaces",
        "Solution",
        include_str!("../../../interfaces/slew_interfaces/msg/Solution.msg"),
    ),
];

/// The `.srv` file of the solve service (request, `---`, response).
pub const SOLVE_COMMAND_SRV: &str =
    include_str!("../../../interfaces/slew_interfaces/srv/SolveCommand.srv");

/// Why a schema could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SchemaError {
    /// The type name is not `pkg/Type` or `pkg/msg/Type`.
    #[error("malformed message type name {0:?} (expected pkg/msg/Type)")]
    BadName(String),
    /// No `.msg` file for this type is embedded.
    #[error("no .msg definition embedded for {0}")]
    Unknown(String),
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// Split `pkg/Type` or `pkg/msg/Type` into `(pkg, Type)`.
pub fn split_type_name(full: &str) -> Result<(&str, &str), SchemaError> {
    let parts: Vec<&str> = full.split('/').collect();
    match parts.as_slice() {
        [pkg, name] | [pkg, "msg", name] if !pkg.is_empty() && !name.is_empty() => Ok((pkg, name)),
        _ => Err(SchemaError::BadName(full.to_string())),
    }
}

/// The embedded `.msg` text of `pkg/Type`.
pub fn msg_text(pkg: &str, name: &str) -> Option<&'static str> {
    MSG_FILES
        .iter()
        .find(|(p, n, _)| *p == pkg && *n == name)
        .map(|(_, _, t)| *t)
}

/// The non-primitive field types a `.msg` text refers to, in order of appearance, resolved to
/// `(pkg, Type)` (a bare `Type` is in `own_pkg`). Constants and comments are skipped.
pub fn dependencies<'a>(text: &'a str, own_pkg: &'a str) -> Vec<(&'a str, &'a str)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        // strip array suffixes `[]`, `[N]`, `[<=N]` and string bounds `string<=N`
        let base = ty.split('[').next().unwrap_or(ty);
        let base = base.split("<=").next().unwrap_or(base);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let dep = match base.split_once('/') {
            Some((pkg, rest)) => (pkg, rest.rsplit('/').next().unwrap_or(rest)),
            None => (own_pkg, base),
        };
        if !out.contains(&dep) {
            out.push(dep);
        }
    }
    out
}

/// The rosbag2 `ros2msg` schema text of `full_name` (`pkg/msg/Type` or `pkg/Type`).
pub fn ros2msg_schema(full_name: &str) -> Result<String, SchemaError> {
    let (pkg, name) = split_type_name(full_name)?;
    let root = msg_text(pkg, name).ok_or_else(|| SchemaError::Unknown(full_name.to_string()))?;
    let mut out = String::from(root.trim_end());
    out.push('\n');
    let mut seen = BTreeSet::new();
    seen.insert((pkg.to_string(), name.to_string()));
    append_deps(root, pkg, &mut seen, &mut out)?;
    Ok(out)
}

fn append_deps(
    text: &str,
    pkg: &str,
    seen: &mut BTreeSet<(String, String)>,
    out: &mut String,
) -> Result<(), SchemaError> {
    for (dpkg, dname) in dependencies(text, pkg) {
        if !seen.insert((dpkg.to_string(), dname.to_string())) {
            continue;
        }
        let dtext = msg_text(dpkg, dname)
            .ok_or_else(|| SchemaError::Unknown(format!("{dpkg}/msg/{dname}")))?;
        out.push_str(&"=".repeat(80));
        out.push('\n');
        out.push_str(&format!("MSG: {dpkg}/{dname}\n"));
        out.push_str(dtext.trim_end());
        out.push('\n');
        append_deps(dtext, dpkg, seen, out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_schema_has_header_and_time() {
        let s = ros2msg_schema("sensor_msgs/msg/JointState").unwrap();
        assert!(s.starts_with("# This is a message that holds data"));
        let sep = "=".repeat(80);
        assert_eq!(s.matches(&sep).count(), 2);
        let i_header = s.find("MSG: std_msgs/Header\n").unwrap();
        let i_time = s.find("MSG: builtin_interfaces/Time\n").unwrap();
        assert!(i_header < i_time);
    }

    #[test]
    fn float64_multi_array_resolves_same_package_types() {
        let s = ros2msg_schema("std_msgs/msg/Float64MultiArray").unwrap();
        assert!(s.contains("MSG: std_msgs/MultiArrayLayout\n"));
        assert!(s.contains("MSG: std_msgs/MultiArrayDimension\n"));
    }

    #[test]
    fn status_schema_skips_constants_and_dedups() {
        let s = ros2msg_schema("slew_interfaces/msg/PlaybackStatus").unwrap();
        // Time is used twice but listed once
        assert_eq!(s.matches("MSG: builtin_interfaces/Time").count(), 1);
        assert!(s.contains("uint8 STATE_DONE=2"));
    }

    #[test]
    fn all_embedded_types_resolve() {
        for (p, n, _) in MSG_FILES {
            ros2msg_schema(&format!("{p}/msg/{n}")).unwrap();
        }
    }

    #[test]
    fn errors() {
        assert_eq!(
            ros2msg_schema("nope"),
            Err(SchemaError::BadName("nope".into()))
        );
        assert!(matches!(
            ros2msg_schema("std_msgs/msg/String"),
            Err(SchemaError::Unknown(_))
        ));
    }

    #[test]
    fn dependency_parser() {
        let d = dependencies(
            "Foo[] a # x\nbar/Baz b\nstring<=3 c\nuint8 K=1\n#Q q\n",
            "p",
        );
        assert_eq!(d, vec![("p", "Foo"), ("bar", "Baz")]);
    }
}
