//! A Play read as the joints it moves and where each joint's command comes from, checked
//! against the playback's joints before anything is solved or streamed.
//!
//! The rules (`Play.msg`): with `joints` empty, the Play moves the configured joint
//! (`joints.driven`) with `command_id` or, if that is empty, `problem_toml`. With `joints`,
//! `problem_toml` is empty, `command_id` (optional) names the move in its statuses, and joint
//! `i` (a name of `joints.names`, each at most once) takes `joint_command_ids[i]` or `joint_problems_toml[i]`, exactly one of them (an
//! array may also be empty: no entries of that source). `sync` is empty or `"arrival"`, which
//! needs every axis as a problem (the playback solves them again at scaled limits).

use slew_msgs::Play;

/// Where an axis's command comes from.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Source {
    /// A command solved by `/slew/solve` (seen on `/slew/solutions`).
    Id(String),
    /// A problem file the playback solves.
    Problem(String),
}

/// One joint of a Play.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct AxisRequest {
    /// Index in `joints.names`.
    pub joint: usize,
    pub source: Source,
}

/// A checked Play.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct PlayRequest {
    pub axes: Vec<AxisRequest>,
    pub sync_arrival: bool,
    /// The move's id in its statuses, if the Play names it (a Play with joints).
    pub name: Option<String>,
}

impl PlayRequest {
    /// The command ids of the axes played by id, with their joints.
    pub fn ids(&self) -> impl Iterator<Item = (usize, &str)> {
        self.axes.iter().filter_map(|a| match &a.source {
            Source::Id(id) => Some((a.joint, id.as_str())),
            Source::Problem(_) => None,
        })
    }

    /// The problems to solve, with their joints.
    pub fn problems(&self) -> impl Iterator<Item = (usize, &str)> {
        self.axes.iter().filter_map(|a| match &a.source {
            Source::Problem(p) => Some((a.joint, p.as_str())),
            Source::Id(_) => None,
        })
    }

    /// The id of its statuses when every axis is played by id: its name, else the ids joined
    /// by `+` (one id alone is itself).
    pub fn joined_ids(&self) -> String {
        match &self.name {
            Some(n) => n.clone(),
            None => self.ids().map(|(_, id)| id).collect::<Vec<_>>().join("+"),
        }
    }
}

/// `play` checked against the joints `names` (the configured `driven` one for a Play without
/// joints); the error says what is wrong and what is accepted.
pub(super) fn parse(play: &Play, names: &[String], driven: usize) -> Result<PlayRequest, String> {
    let sync_arrival = match play.sync.as_str() {
        "" => false,
        "arrival" => true,
        other => {
            return Err(format!(
                "sync {other:?}: expected \"\" (each axis at its own limits) or \"arrival\""
            ))
        }
    };
    if play.joints.is_empty() {
        if !(play.joint_command_ids.is_empty() && play.joint_problems_toml.is_empty()) {
            return Err("joint_command_ids / joint_problems_toml given without joints".into());
        }
        let source = if !play.command_id.is_empty() {
            Source::Id(play.command_id.clone())
        } else if !play.problem_toml.is_empty() {
            Source::Problem(play.problem_toml.clone())
        } else {
            return Err("Play has neither command_id nor problem_toml".into());
        };
        let axes = vec![AxisRequest {
            joint: driven,
            source,
        }];
        return checked_sync(PlayRequest {
            axes,
            sync_arrival,
            name: None,
        });
    }
    if !play.problem_toml.is_empty() {
        return Err(
            "a Play with joints carries its problems in joint_problems_toml: \
                    problem_toml must be empty"
                .into(),
        );
    }
    let n = play.joints.len();
    for (name, len) in [
        ("joint_command_ids", play.joint_command_ids.len()),
        ("joint_problems_toml", play.joint_problems_toml.len()),
    ] {
        if len != 0 && len != n {
            return Err(format!(
                "{name} has {len} entries for {n} joints (one per joint, or none)"
            ));
        }
    }
    let entry = |v: &[String], i: usize| v.get(i).cloned().unwrap_or_default();
    let mut axes: Vec<AxisRequest> = Vec::with_capacity(n);
    for (i, name) in play.joints.iter().enumerate() {
        let joint = names.iter().position(|j| j == name).ok_or_else(|| {
            format!("unknown joint {name:?}: the playback's joints are {names:?}")
        })?;
        if axes.iter().any(|a| a.joint == joint) {
            return Err(format!("joint {name:?} is named twice"));
        }
        let source = match (
            entry(&play.joint_command_ids, i),
            entry(&play.joint_problems_toml, i),
        ) {
            (id, p) if !id.is_empty() && p.is_empty() => Source::Id(id),
            (id, p) if id.is_empty() && !p.is_empty() => Source::Problem(p),
            (id, _) => {
                let what = if id.is_empty() { "neither" } else { "both" };
                return Err(format!(
                    "joint {name:?} has {what} a command id and a problem (exactly one)"
                ));
            }
        };
        axes.push(AxisRequest { joint, source });
    }
    let name = (!play.command_id.is_empty()).then(|| play.command_id.clone());
    checked_sync(PlayRequest {
        axes,
        sync_arrival,
        name,
    })
}

fn checked_sync(r: PlayRequest) -> Result<PlayRequest, String> {
    if r.sync_arrival && r.ids().next().is_some() {
        return Err(
            "sync = \"arrival\" needs every axis as a problem (joint_problems_toml): \
                    a command given by id cannot be solved again"
                .into(),
        );
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Vec<String> {
        vec!["el".into(), "az".into()]
    }

    fn joints(j: &[&str], ids: &[&str], problems: &[&str]) -> Play {
        let v = |x: &[&str]| x.iter().map(|s| s.to_string()).collect();
        Play {
            joints: v(j),
            joint_command_ids: v(ids),
            joint_problems_toml: v(problems),
            ..Play::default()
        }
    }

    #[test]
    fn a_play_without_joints_moves_the_configured_joint() {
        let by_id = Play {
            command_id: "a".into(),
            problem_toml: "ignored".into(),
            ..Play::default()
        };
        let r = parse(&by_id, &names(), 1).unwrap();
        assert_eq!(
            r.axes,
            vec![AxisRequest {
                joint: 1,
                source: Source::Id("a".into())
            }]
        );
        assert_eq!(r.joined_ids(), "a");
        let inline = Play {
            problem_toml: "[system]".into(),
            ..Play::default()
        };
        let r = parse(&inline, &names(), 0).unwrap();
        assert_eq!(r.problems().collect::<Vec<_>>(), vec![(0, "[system]")]);
        assert_eq!(
            parse(&Play::default(), &names(), 0).unwrap_err(),
            "Play has neither command_id nor problem_toml"
        );
    }

    #[test]
    fn joints_by_name_with_ids_problems_or_both_kinds() {
        let r = parse(&joints(&["az", "el"], &["x", ""], &["", "P"]), &names(), 0).unwrap();
        assert_eq!(r.ids().collect::<Vec<_>>(), vec![(1, "x")]);
        assert_eq!(r.problems().collect::<Vec<_>>(), vec![(0, "P")]);
        // an empty array: none of that source
        let mut p = joints(&["az", "el"], &["x", "y"], &[]);
        let r = parse(&p, &names(), 0).unwrap();
        assert_eq!(r.joined_ids(), "x+y");
        // command_id names the move
        p.command_id = "slew-1".into();
        assert_eq!(parse(&p, &names(), 0).unwrap().joined_ids(), "slew-1");
        let r = parse(&joints(&["el"], &[], &["P"]), &names(), 0).unwrap();
        assert_eq!(r.problems().count(), 1);
    }

    #[test]
    fn bad_plays_say_what_is_wrong() {
        let err = |p: Play| parse(&p, &names(), 0).unwrap_err();
        assert!(err(joints(&["tilt"], &["x"], &[])).contains("unknown joint \"tilt\""));
        assert!(err(joints(&["el", "el"], &["x", "y"], &[])).contains("named twice"));
        assert!(err(joints(&["el", "az"], &["x"], &[])).contains("1 entries for 2 joints"));
        assert!(err(joints(&["el"], &["x"], &["P"])).contains("both"));
        assert!(err(joints(&["el"], &[""], &[""])).contains("neither"));
        let mut p = joints(&["el"], &["x"], &[]);
        p.problem_toml = "[system]".into();
        assert!(err(p).contains("must be empty"));
        let mut p = joints(&["el"], &[], &["P"]);
        p.sync = "together".into();
        assert!(err(p).contains("sync \"together\""));
        let mut p = joints(&["el", "az"], &["x", ""], &["", "P"]);
        p.sync = "arrival".into();
        assert!(err(p).contains("needs every axis as a problem"));
        let p = Play {
            joint_command_ids: vec!["x".into()],
            command_id: "x".into(),
            ..Play::default()
        };
        assert!(err(p).contains("without joints"));
    }
}
