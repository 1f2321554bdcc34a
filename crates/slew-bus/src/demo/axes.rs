//! A demo move of several axes: one problem per joint, with `sync = "arrival"` each at the
//! limit scale that makes it arrive with the slowest ([`synced_axes`]).

use crate::config::BusConfig;

/// The problems of demo move `i` of several axes, one per joint of `axes` (its joint's problem
/// with the move's design options), as TOML for the service: with `sync = "arrival"` each at
/// the limit scale that makes it arrive with the slowest ([`crate::solve::solve_parsed_axes`],
/// deterministic: the service's solve of the scaled problem is the command found here).
pub(super) fn synced_axes(
    cfg: &BusConfig,
    cmd: &crate::config::DemoCommand,
    axes: &[String],
    i: usize,
) -> Result<(Vec<usize>, Vec<String>), String> {
    let joints: Vec<usize> = axes.iter().filter_map(|a| cfg.joints.index(a)).collect();
    let parsed: Vec<_> = joints
        .iter()
        .map(|&j| (cmd.problem(cfg.problem_for(j)), cmd.kind()))
        .collect();
    // without sync every axis is solved at its own limits: nothing to find here
    let scales: Vec<f64> = if cmd.sync.as_deref() == Some("arrival") {
        let id = |k: usize| format!("demo-{i}/{k}");
        tokio::task::block_in_place(|| crate::solve::solve_parsed_axes(&parsed, id, true))
            .map_err(|(k, e)| format!("{}: {e}", axes[k]))?
            .into_iter()
            .map(|(scale, _)| scale)
            .collect()
    } else {
        vec![1.0; parsed.len()]
    };
    let texts = parsed
        .iter()
        .zip(&scales)
        .map(|((p, _), scale)| {
            toml::to_string(&crate::solve::scaled(p, *scale)).map_err(|e| e.to_string())
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((joints, texts))
}
