//! `slew tune`: from a recording to a better command, on the bus (thesis ch. 7: MACE's modes
//! were identified on orbit and the commands redesigned from them).
//!
//! One session ([`crate::session`]), one MCAP file:
//!
//! 1. **before**: the design model's command (`--kind`, default time-optimal) is solved by
//!    `/slew/solve` and played on the plant, from rest, held for `--hold` seconds;
//! 2. **identify** from the recording being written ([`slew_identify`]: the file is read as
//!    it stands, every closed chunk, once it holds the move's final status): the window from
//!    just before the move's tick 0 to its final status, the order by BIC. The fit is *poor*
//!    when its residual RMS exceeds [`POOR_FIT_RATIO`] times the noise estimated from the data
//!    alone; then (or always, with `--excite always`) the excitation (`--excitation`, default
//!    `excite:chirp`) is played and the plant identified again over both moves;
//! 3. **recommend** ([`slew_design::recommend`]) on the identified problem (the design
//!    problem's limits, move and options with the identified system) over the band the fit
//!    leaves open ([`Band::from_estimates`]: three standard errors of the least certain mode,
//!    at least 1 % in frequency and 10 % in damping);
//! 4. **after**: the recommended kind on the identified problem, solved by the service and
//!    played `--rest` seconds after the last move ended (the structure has stopped ringing);
//! 5. the recording is analysed ([`crate::demo::analyze_recording`], the one analysis) for
//!    both moves' residual, settling time and move time, and the identified model, its
//!    problem file and the recommendation are written into the file (metadata `slew.tune`,
//!    attachments `slew/identified.json`, `slew/identified_problem.toml`,
//!    `slew/recommendation.json`, [`slew_recording::recover::annotate`]) so it explains
//!    itself; an SVG plot is drawn beside it.
//!
//! [`Band::from_estimates`]: slew_design::recommend::Band::from_estimates

mod bus;
mod fit;
mod identify;
mod options;
mod report;
#[cfg(test)]
mod tests;

use std::path::PathBuf;
use std::sync::Arc;

use crate::config::BusConfig;
use crate::demo::{analyze_recording, DemoError};
use crate::session::Session;
use bus::on_bus;
use report::annotate;
use slew_design::recommend;
use slew_msgs::SolveCommandResponse;

pub use fit::{band_for, band_of, excitation_needed, fit_ratio, POOR_FIT_BAND, POOR_FIT_RATIO};
pub use options::{Excite, TuneOptions};
pub use report::{format_report, ModeCheck, Played, TuneReport};

/// The least solve budget of the tune's own service (s): the redesign on an identified model
/// of many modes may take longer than `serve.budget_s` allows a request in operation (a
/// debug build solving MACE with seven modes took more than 5 s).
pub const TUNE_BUDGET_S: f64 = 100.0;

/// Errors of a tune (what failed, at which step).
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    #[error(transparent)]
    Session(#[from] DemoError),
    #[error("{step}: {message}")]
    Step { step: &'static str, message: String },
}

fn step(step: &'static str) -> impl Fn(String) -> TuneError {
    move |message| TuneError::Step { step, message }
}

/// The flexible modes of `model` as (Hz, ζ).
fn modes_hz(model: &slew_model::Model) -> Vec<(f64, f64)> {
    recommend::flexible(model)
        .into_iter()
        .map(|(w, z)| (w / std::f64::consts::TAU, z))
        .collect()
}

/// Run a tune with `cfg` (its plant is the truth, its `[design]` problem the model believed),
/// recording to `out`. A step that fails still leaves a finished recording of what ran.
pub async fn run(
    cfg: Arc<BusConfig>,
    out: PathBuf,
    o: &TuneOptions,
) -> Result<TuneReport, TuneError> {
    let joint = cfg.joints.driven_index().map_err(DemoError::from)?;
    let design = cfg.problem_for(joint).clone();
    let design_toml = toml::to_string(&design).map_err(|e| step("design")(e.to_string()))?;
    let cfg = {
        let mut c = (*cfg).clone();
        c.serve.budget_s = c.serve.budget_s.max(TUNE_BUDGET_S);
        Arc::new(c)
    };
    let mut s = Session::start(cfg.clone(), out.clone(), "tune").await?;
    let p = match on_bus(&mut s, &cfg, &out, o, joint, &design, &design_toml).await {
        Ok(p) => p,
        Err(e) => {
            if let Err(f) = s.finish(None).await {
                tracing::warn!("stopping the nodes after the failure: {f}");
            }
            return Err(match e {
                TuneError::Step { step, message } => TuneError::Step {
                    step,
                    message: format!("{message} (what ran is recorded in {})", out.display()),
                },
                other => other,
            });
        }
    };
    let summary = s.finish(Some((cfg.topics.status.clone(), p.last))).await?;

    // 5. figures from the recording, and the file made to explain itself
    let analysis =
        analyze_recording(&summary.path, &cfg).map_err(|e| step("analyze")(e.to_string()))?;
    let row = |label: &str, kind: &str, model: &'static str, r: &SolveCommandResponse| {
        let m = analysis.finished_move(&r.command_id);
        Played {
            label: label.to_string(),
            kind: kind.to_string(),
            command_id: r.command_id.clone(),
            model,
            move_time_s: r.arrival_time,
            residual: m.and_then(|m| m.response.peak_residual),
            settling_time_2pct_s: m.and_then(|m| m.response.settling_time_2pct_s),
        }
    };
    let before = row("before", &o.kind.to_string(), "design", &p.before);
    let excitation = p
        .excitation
        .as_ref()
        .map(|r| row("excitation", &o.excitation.to_string(), "design", r));
    let after = row("after", &p.kind.to_string(), "identified", &p.after);
    let truth = cfg
        .truth_model_for(joint)
        .map(|m| modes_hz(&m))
        .unwrap_or_default();
    let modes = p
        .identified
        .modes
        .iter()
        .map(|m| {
            let near = truth
                .iter()
                .min_by(|a, b| (a.0 - m.hz).abs().total_cmp(&(b.0 - m.hz).abs()));
            ModeCheck {
                hz: m.hz,
                hz_se: m.hz_se,
                zeta: m.zeta,
                zeta_se: m.zeta_se,
                truth_hz: near.map(|t| t.0),
                truth_zeta: near.map(|t| t.1),
            }
        })
        .collect();
    let improvement = match (before.residual, after.residual) {
        (Some(b), Some(a)) if a > 0.0 => Some(b / a),
        _ => None,
    };
    let mut report = TuneReport {
        recording: summary.path.clone(),
        joint: cfg.joints.names[joint].clone(),
        before,
        excitation,
        after,
        excitation_reason: p.excitation_reason,
        identified: p.identified,
        fit_ratios: p.fit_ratios,
        modes,
        band: p.band,
        band_reason: p.band_reason,
        recommendation: p.recommendation,
        improvement,
        plot: Err(String::new()),
    };
    annotate(&report, &p.problem_toml).map_err(step("annotate"))?;
    let svg = crate::demo::svg_for(&summary.path);
    report.plot = slew_recording::plot::plot_recording(&summary.path, &svg, &[])
        .map(|_| svg)
        .map_err(|e| e.to_string());
    Ok(report)
}
