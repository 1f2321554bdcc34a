//! Steps 1 to 4 of the tune (the [`tune`](super) module doc) on the session's bus: the moves
//! played, the identification from the recording being written and the recommendation
//! ([`on_bus`], [`Played4`]).

use std::sync::Arc;
use std::time::Duration;

use super::identify::{identify, niced};
use super::{band_for, excitation_needed, fit_ratio, step, TuneError, TuneOptions};
use crate::config::BusConfig;
use crate::demo::analyze_options;
use crate::session::Session;
use slew_design::recommend::{self, Band, Recommendation};
use slew_design::CommandKind;
use slew_identify::Identified;
use slew_msgs::{Play, PlaybackStatus, SolveCommandResponse};
use slew_recording::read::Recording;
use slew_solver::Problem;

/// The move of command `resp` played through the session at once, held `hold_s`; its final
/// status.
async fn play(
    s: &mut Session,
    resp: &SolveCommandResponse,
    hold_s: f64,
) -> Result<PlaybackStatus, String> {
    let play = Play {
        command_id: resp.command_id.clone(),
        hold_s,
        ..Default::default()
    };
    let limit = Duration::from_secs_f64(resp.arrival_time.clamp(0.0, 3600.0) + hold_s + 60.0);
    s.play(play, &resp.command_id, limit).await
}

/// Read the recording at `path` as it stands once it holds the final status stamped
/// `stamp_ns` (the recorder closes a chunk every `recorder.chunk_interval_s`).
async fn read_until(
    path: &std::path::Path,
    cfg: &BusConfig,
    stamp_ns: u64,
) -> Result<Recording, String> {
    let wait = Duration::from_secs_f64(cfg.recorder.chunk_interval_s.max(0.05));
    for _ in 0..100 {
        tokio::time::sleep(wait).await;
        let rec = Recording::read(path).map_err(|e| e.to_string())?;
        let opts = analyze_options(cfg).map_err(|e| e.to_string())?;
        let d = slew_recording::analysis::decode(&rec, &opts);
        if d.statuses.iter().any(|s| s.stamp.to_nanos() >= stamp_ns) {
            return Ok(rec);
        }
    }
    Err(format!(
        "{} does not hold the move's final status after 100 chunk intervals",
        path.display()
    ))
}

/// Solve `problem_toml` as `kind` on the service and play it.
async fn solve_and_play(
    s: &mut Session,
    what: &'static str,
    problem_toml: String,
    kind: &CommandKind,
    hold_s: f64,
) -> Result<(SolveCommandResponse, PlaybackStatus), TuneError> {
    let resp = s
        .solve(problem_toml, &kind.to_string())
        .await
        .map_err(step(what))?;
    tracing::info!(
        "{what}: {kind} solved, id {} t_n = {:.4} s; playing",
        resp.command_id,
        resp.arrival_time
    );
    let status = play(s, &resp, hold_s).await.map_err(step(what))?;
    Ok((resp, status))
}

/// Steps 1 to 4 of the [`tune`](super) module doc on the session's bus.
pub(super) async fn on_bus(
    s: &mut Session,
    cfg: &Arc<BusConfig>,
    out: &std::path::Path,
    o: &TuneOptions,
    joint: usize,
    design: &Problem,
    design_toml: &str,
) -> Result<Played4, TuneError> {
    // 1. before
    let (before, st1) =
        solve_and_play(s, "before", design_toml.to_string(), &o.kind, o.hold_s).await?;
    let mut window = (st1.start_time.to_nanos(), st1.stamp.to_nanos());
    let mut last = st1.stamp.to_nanos();

    // 2. identify (and excite)
    let rec = read_until(out, cfg, last).await.map_err(step("identify"))?;
    let first = identify(rec, cfg, joint, window, design).await;
    let mut fit_ratios = Vec::new();
    if let Ok(id) = &first {
        fit_ratios.push(fit_ratio(id));
    }
    let (excite, excitation_reason) = excitation_needed(&first, o.excite);
    let mut excitation = None;
    let identified = if excite {
        let (resp, st) = solve_and_play(
            s,
            "excitation",
            design_toml.to_string(),
            &o.excitation,
            o.hold_s,
        )
        .await?;
        window.1 = st.stamp.to_nanos();
        last = window.1;
        excitation = Some(resp);
        let rec = read_until(out, cfg, last).await.map_err(step("identify"))?;
        identify(rec, cfg, joint, window, design)
            .await
            .map_err(step("identify"))?
    } else {
        first.map_err(step("identify"))?
    };
    if excite {
        fit_ratios.push(fit_ratio(&identified));
    }
    let problem_toml = identified
        .problem_toml
        .clone()
        .ok_or_else(|| step("identify")("the fit wrote no problem file".into()))?;
    let problem = Problem::from_toml_str(&problem_toml)
        .map_err(|e| step("identify")(format!("the identified problem: {e}")))?;

    // 3. recommend
    let (band, band_reason) = band_for(&identified);
    let model = problem
        .system
        .to_model()
        .map_err(|e| step("recommend")(e.to_string()))?;
    let kinds = slew_design::default_kinds(&model);
    let rec_t = std::time::Instant::now();
    let recommendation = {
        let (p, tol, n, seed) = (problem.clone(), o.max_residual_percent, o.samples, o.seed);
        niced(cfg, move || {
            recommend::recommend(&p, &kinds, band, tol, n, seed)
        })
        .await
        .map_err(step("recommend"))?
        .map_err(|e| step("recommend")(e.to_string()))?
    };
    tracing::info!(
        "recommended {:?} over ±{:.1} % frequency, ±{:.1} % damping in {:.1} s",
        recommendation.recommended,
        band.frequency * 100.0,
        band.damping * 100.0,
        rec_t.elapsed().as_secs_f64()
    );
    let kind: CommandKind = recommendation
        .recommended
        .as_deref()
        .ok_or_else(|| step("recommend")(recommendation.rule.clone()))?
        .parse()
        .map_err(|e: slew_design::AnalysisError| step("recommend")(e.to_string()))?;

    // 4. after, once the structure has rested
    tokio::time::sleep(Duration::from_secs_f64(o.rest_s)).await;
    let (after, st3) = solve_and_play(s, "after", problem_toml.clone(), &kind, o.hold_s).await?;
    last = last.max(st3.stamp.to_nanos());
    Ok(Played4 {
        before,
        excitation,
        excitation_reason,
        identified,
        fit_ratios,
        problem_toml,
        band,
        band_reason,
        recommendation,
        kind,
        after,
        last,
    })
}

/// What the moves on the bus produced (steps 1 to 4 of the [`tune`](super) module doc).
pub(super) struct Played4 {
    pub(super) before: SolveCommandResponse,
    pub(super) excitation: Option<SolveCommandResponse>,
    pub(super) excitation_reason: String,
    pub(super) identified: Identified,
    pub(super) fit_ratios: Vec<f64>,
    pub(super) problem_toml: String,
    pub(super) band: Band,
    pub(super) band_reason: String,
    pub(super) recommendation: Recommendation,
    pub(super) kind: CommandKind,
    pub(super) after: SolveCommandResponse,
    /// The stamp of the last final status.
    pub(super) last: u64,
}
