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

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use serde::Serialize;

use crate::config::BusConfig;
use crate::demo::{analyze_options, analyze_recording, DemoError};
use crate::session::Session;
use slew_design::recommend::{
    self, Band, Recommendation, MIN_DAMPING_BAND, MIN_FREQUENCY_BAND, SIGMAS,
};
use slew_design::CommandKind;
use slew_identify::{DataOptions, FitOptions, Identified, ProblemBase};
use slew_msgs::{Play, PlaybackStatus, SolveCommandResponse};
use slew_recording::read::{AttachmentRec, Recording};
use slew_solver::Problem;

/// A fit whose residual RMS exceeds this many times the noise estimate is poor.
pub const POOR_FIT_RATIO: f64 = 1.5;
/// The least band recommended over when even the last fit is poor (it leaves dynamics out,
/// so its standard errors, which count only the noise, say too little).
pub const POOR_FIT_BAND: Band = Band {
    frequency: 0.05,
    damping: 0.2,
};
/// The least solve budget of the tune's own service (s): the redesign on an identified model
/// of many modes may take longer than `serve.budget_s` allows a request in operation (a
/// debug build solving MACE with seven modes took more than 5 s).
pub const TUNE_BUDGET_S: f64 = 100.0;
/// Seconds of rest recorded before the first move's tick 0 in the identification window.
const LEAD_S: f64 = 0.2;

/// When to play the excitation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Excite {
    /// Only when the fit of the first move is poor.
    Auto,
    /// Always, and identify from both moves.
    Always,
    /// Never.
    Never,
}

/// Settings of a tune.
#[derive(Clone, Debug)]
pub struct TuneOptions {
    /// The command of the design model played first.
    pub kind: CommandKind,
    pub excite: Excite,
    pub excitation: CommandKind,
    /// Each move is held this long after its command ends (s).
    pub hold_s: f64,
    /// Rest between the last identification move's end and the redesigned move (s).
    pub rest_s: f64,
    /// The recommendation's tolerance (% of the move).
    pub max_residual_percent: f64,
    /// Monte-Carlo draws of the recommendation, and their seed.
    pub samples: usize,
    pub seed: u64,
}

impl Default for TuneOptions {
    fn default() -> Self {
        TuneOptions {
            kind: CommandKind::TimeOptimal,
            excite: Excite::Auto,
            excitation: "excite:chirp".parse().unwrap_or(CommandKind::TimeOptimal),
            hold_s: 6.0,
            rest_s: 8.0,
            max_residual_percent: 5.0,
            samples: 200,
            seed: 1,
        }
    }
}

/// One played move, from the recording.
#[derive(Clone, Debug, Serialize)]
pub struct Played {
    pub label: String,
    pub kind: String,
    pub command_id: String,
    /// The model the command was designed on (`design` or `identified`).
    pub model: &'static str,
    /// t_n of the command (s).
    pub move_time_s: f64,
    /// max |y - target| after t_n (rad), from the recording.
    pub residual: Option<f64>,
    /// From t = 0 until |y - target| stays within 2 % of the move (s).
    pub settling_time_2pct_s: Option<f64>,
}

/// One identified mode beside the truth mode nearest in frequency.
#[derive(Clone, Debug, Serialize)]
pub struct ModeCheck {
    pub hz: f64,
    pub hz_se: Option<f64>,
    pub zeta: f64,
    pub zeta_se: Option<f64>,
    pub truth_hz: Option<f64>,
    pub truth_zeta: Option<f64>,
}

/// What a tune did and found.
#[derive(Debug, Serialize)]
pub struct TuneReport {
    pub recording: PathBuf,
    pub joint: String,
    pub before: Played,
    pub excitation: Option<Played>,
    pub after: Played,
    /// Why the excitation was played (or not).
    pub excitation_reason: String,
    /// The identification the redesign used, and the fit ratio (residual / noise) of each.
    pub identified: Identified,
    pub fit_ratios: Vec<f64>,
    pub modes: Vec<ModeCheck>,
    pub band: Band,
    /// Where the band comes from.
    pub band_reason: String,
    pub recommendation: Recommendation,
    /// before residual / after residual.
    pub improvement: Option<f64>,
    /// The SVG drawn beside the recording, or why not.
    pub plot: Result<PathBuf, String>,
}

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

/// Run `f` on a thread of its own at the solver workers' `nice` (`serve.worker_nice`): the
/// fit and the recommendation take seconds of CPU, and the 500 Hz loops and the bus come
/// first.
async fn niced<T: Send + 'static>(
    cfg: &BusConfig,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, String> {
    let nice = cfg.serve.worker_nice;
    let (tx, rx) = tokio::sync::oneshot::channel();
    std::thread::Builder::new()
        .name("slew-tune".into())
        .spawn(move || {
            crate::serve::request::set_thread_nice(nice);
            let _ = tx.send(f());
        })
        .map_err(|e| format!("no thread: {e}"))?;
    rx.await
        .map_err(|_| "the computation's thread failed".to_string())
}

/// Identify the driven joint from `rec` over `[from_ns, to_ns]` (on a [`niced`] thread).
async fn identify(
    rec: Recording,
    cfg: &Arc<BusConfig>,
    joint: usize,
    window: (u64, u64),
    design: &Problem,
) -> Result<Identified, String> {
    let (c, d) = (cfg.clone(), design.clone());
    niced(cfg, move || identify_now(&rec, &c, joint, window, &d)).await?
}

fn identify_now(
    rec: &Recording,
    cfg: &BusConfig,
    joint: usize,
    (from_ns, to_ns): (u64, u64),
    design: &Problem,
) -> Result<Identified, String> {
    let start = rec.time_span().map_or(0, |s| s.0);
    let rel = |t: u64| t.saturating_sub(start) as f64 / 1e9;
    let topics = analyze_options(cfg).map_err(|e| e.to_string())?;
    let samples = slew_identify::from_recording(
        rec,
        &DataOptions {
            topics,
            joint: Some(joint),
            window: Some(((rel(from_ns) - LEAD_S).max(0.0), rel(to_ns))),
        },
    )
    .map_err(|e| e.to_string())?;
    let t = std::time::Instant::now();
    let id = slew_identify::identify(
        &samples,
        &FitOptions::default(),
        &ProblemBase::Template(Box::new(design.clone())),
    )
    .map_err(|e| e.to_string())?;
    tracing::info!(
        "identified {} modes from {} samples ({:.1} s of data) in {:.1} s: residual {:.3e} rad, noise {:.3e}",
        id.modes.len(),
        id.samples,
        samples.duration(),
        t.elapsed().as_secs_f64(),
        id.residual_rms,
        id.noise_rms_estimate
    );
    Ok(id)
}

/// Residual RMS / the noise estimated from the data alone: near 1 the fit leaves nothing but
/// noise.
pub fn fit_ratio(id: &Identified) -> f64 {
    id.residual_rms / id.noise_rms_estimate.max(f64::MIN_POSITIVE)
}

/// Whether to play the excitation after the first identification, and why (module doc).
pub fn excitation_needed(first: &Result<Identified, String>, excite: Excite) -> (bool, String) {
    match (first, excite) {
        (_, Excite::Never) => (false, "not played (--excite never)".to_string()),
        (_, Excite::Always) => (true, "played (--excite always)".to_string()),
        (Ok(id), Excite::Auto) => {
            let r = fit_ratio(id);
            if r > POOR_FIT_RATIO {
                (true, format!("played: the first fit's residual is {r:.2} x the noise (> {POOR_FIT_RATIO})"))
            } else {
                (false, format!("not needed: the first fit's residual is {r:.2} x the noise (<= {POOR_FIT_RATIO})"))
            }
        }
        (Err(e), Excite::Auto) => (
            true,
            format!("played: the first move could not be identified ({e})"),
        ),
    }
}

/// The band the recommendation covers for identification `id`
/// ([`Band::from_estimates`]).
pub fn band_of(id: &Identified) -> Band {
    let est: Vec<_> = id
        .modes
        .iter()
        .map(|m| (m.hz, m.hz_se, m.zeta, m.zeta_se))
        .collect();
    Band::from_estimates(&est)
}

/// The band recommended over for `id`, and why: [`band_of`], widened to at least
/// [`POOR_FIT_BAND`] when the fit is poor.
pub fn band_for(id: &Identified) -> (Band, String) {
    let b = band_of(id);
    let r = fit_ratio(id);
    if r <= POOR_FIT_RATIO {
        return (
            b,
            format!(
                "{SIGMAS} standard errors of the least certain mode, at least {:.0} % / {:.0} %",
                MIN_FREQUENCY_BAND * 100.0,
                MIN_DAMPING_BAND * 100.0
            ),
        );
    }
    let w = Band {
        frequency: b.frequency.max(POOR_FIT_BAND.frequency),
        damping: b.damping.max(POOR_FIT_BAND.damping),
    };
    (
        w,
        format!(
            "the fit leaves {r:.2} x the noise (dynamics the model does not hold; its standard errors count only the noise): at least +-{:.0} % / +-{:.0} %",
            POOR_FIT_BAND.frequency * 100.0,
            POOR_FIT_BAND.damping * 100.0
        ),
    )
}

/// The flexible modes of `model` as (Hz, ζ).
fn modes_hz(model: &slew_model::Model) -> Vec<(f64, f64)> {
    recommend::flexible(model)
        .into_iter()
        .map(|(w, z)| (w / std::f64::consts::TAU, z))
        .collect()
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

/// Steps 1 to 4 of the module doc on the session's bus.
async fn on_bus(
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

/// What the moves on the bus produced (steps 1 to 4 of the module doc).
struct Played4 {
    before: SolveCommandResponse,
    excitation: Option<SolveCommandResponse>,
    excitation_reason: String,
    identified: Identified,
    fit_ratios: Vec<f64>,
    problem_toml: String,
    band: Band,
    band_reason: String,
    recommendation: Recommendation,
    kind: CommandKind,
    after: SolveCommandResponse,
    /// The stamp of the last final status.
    last: u64,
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

/// Write the tune's findings into its recording (module doc).
fn annotate(r: &TuneReport, problem_toml: &str) -> Result<(), String> {
    let mdeg =
        |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{:.4}", v.to_degrees() * 1e3));
    let meta = mcap::records::Metadata {
        name: "slew.tune".into(),
        metadata: [
            ("joint", r.joint.clone()),
            ("before_kind", r.before.kind.clone()),
            ("before_residual_mdeg", mdeg(r.before.residual)),
            ("after_kind", r.after.kind.clone()),
            ("after_residual_mdeg", mdeg(r.after.residual)),
            ("excitation", r.excitation_reason.clone()),
            ("recommendation_rule", r.recommendation.rule.clone()),
            (
                "identified_modes_hz",
                r.identified
                    .modes
                    .iter()
                    .map(|m| format!("{:.4}", m.hz))
                    .collect::<Vec<_>>()
                    .join(","),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
    };
    let now = crate::rt::system_now_ns();
    let att = |name: &str, media: &str, data: Vec<u8>| AttachmentRec {
        name: name.into(),
        media_type: media.into(),
        log_time: now,
        create_time: now,
        data,
    };
    let attachments = vec![
        att(
            "slew/identified.json",
            "application/json",
            json_bytes(&r.identified),
        ),
        att(
            "slew/identified_problem.toml",
            "application/toml",
            problem_toml.as_bytes().to_vec(),
        ),
        att(
            "slew/recommendation.json",
            "application/json",
            json_bytes(&r.recommendation),
        ),
    ];
    slew_recording::recover::annotate(&r.recording, vec![meta], attachments)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn json_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec_pretty(v).unwrap_or_default()
}

/// The tune's report as text: the identified vs true modes, the recommendation's rule, the
/// before / after table (angles in millidegrees).
pub fn format_report(r: &TuneReport) -> String {
    let mdeg = |x: Option<f64>| x.map_or(f64::NAN, |v| v.to_degrees() * 1e3);
    let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
    let mut s = format!(
        "slew tune, joint {}: identified from the recording ({} samples, {:.1} to {:.1} s; excitation {})\n",
        r.joint, r.identified.samples, r.identified.window_s.0, r.identified.window_s.1, r.excitation_reason
    );
    s += &format!(
        "fit: residual {:.3} urad rms = {:.2} x the noise estimate ({:.3} urad), variance explained {:.6}, DC gain {:.5}\n",
        r.identified.residual_rms * 1e6,
        r.fit_ratios.last().copied().unwrap_or(f64::NAN),
        r.identified.noise_rms_estimate * 1e6,
        r.identified.variance_explained,
        r.identified.dc_gain
    );
    s += "mode   identified [Hz]        zeta                  truth [Hz]  zeta    error f / zeta\n";
    for (i, m) in r.modes.iter().enumerate() {
        let err = |a: f64, b: Option<f64>| {
            b.map_or("-".into(), |b| format!("{:+.3} %", (a / b - 1.0) * 100.0))
        };
        s += &format!(
            "{:>4}   {:>8.4} +- {:<9} {:>7.4} +- {:<9} {:>10} {:>7}   {} / {}\n",
            i + 1,
            m.hz,
            opt(m.hz_se, 4),
            m.zeta,
            opt(m.zeta_se, 4),
            opt(m.truth_hz, 4),
            opt(m.truth_zeta, 4),
            err(m.hz, m.truth_hz),
            err(m.zeta, m.truth_zeta)
        );
    }
    s += &format!(
        "recommend over +-{:.1} % frequency, +-{:.1} % damping ({}): {}\n",
        r.band.frequency * 100.0,
        r.band.damping * 100.0,
        r.band_reason,
        r.recommendation.rule
    );
    s += &format!(
        "{:12} {:18} {:11} {:>9} {:>14} {:>10}\n",
        "move", "kind", "model", "t_n [s]", "resid [mdeg]", "settle [s]"
    );
    for p in [Some(&r.before), r.excitation.as_ref(), Some(&r.after)]
        .into_iter()
        .flatten()
    {
        s += &format!(
            "{:12} {:18} {:11} {:>9.4} {:>14.4} {:>10}\n",
            p.label,
            p.kind,
            p.model,
            p.move_time_s,
            mdeg(p.residual),
            opt(p.settling_time_2pct_s, 3)
        );
    }
    s += &format!(
        "residual before / after: {}\n",
        r.improvement
            .map_or("-".to_string(), |x| format!("{x:.1} x"))
    );
    s += "resid: max |y - target| on /joint_states from t_n + 2 ms, from the recording; settle: until within 2 % of the move.\n";
    s += &format!(
        "recording: {} (metadata slew.tune; attachments slew/identified.json, slew/identified_problem.toml, slew/recommendation.json)\n",
        r.recording.display()
    );
    match &r.plot {
        Ok(p) => s += &format!("plot:      {}\n", p.display()),
        Err(e) => s += &format!("plot:      not drawn: {e}\n"),
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_identify::IdentifiedMode;

    fn identified(modes: Vec<IdentifiedMode>, residual: f64, noise: f64) -> Identified {
        Identified {
            joint: 0,
            joint_name: None,
            samples: 1000,
            period_s: 0.002,
            window_s: (0.0, 2.0),
            method: slew_identify::report::METHOD,
            order_rule: "bic",
            trials: vec![],
            structure: slew_identify::model::Structure::ModalSum,
            modes,
            dc_gain: 1.0,
            dc_gain_se: None,
            zeros: vec![],
            feedthrough_delay: 0,
            input_shift: 0,
            residual_rms: residual,
            noise_rms_estimate: noise,
            variance_explained: 0.99,
            problem_toml: None,
            notes: vec![],
        }
    }

    fn mode(hz: f64, hz_se: Option<f64>, zeta: f64, zeta_se: Option<f64>) -> IdentifiedMode {
        IdentifiedMode {
            hz,
            hz_se,
            zeta,
            zeta_se,
        }
    }

    #[test]
    fn the_band_is_that_of_the_identified_modes() {
        let id = identified(vec![mode(2.0, Some(0.04), 0.2, Some(0.001))], 1.0, 1.0);
        assert_eq!(
            band_of(&id),
            Band::from_estimates(&[(2.0, Some(0.04), 0.2, Some(0.001))])
        );
        assert!((band_of(&id).frequency - 0.06).abs() < 1e-12);
    }

    #[test]
    fn a_poor_fit_widens_the_band() {
        let m = vec![mode(2.0, Some(1e-6), 0.2, Some(1e-6))];
        let (b, why) = band_for(&identified(m.clone(), 1.0e-6, 1.0e-6));
        assert_eq!(
            b,
            Band::from_estimates(&[(2.0, Some(1e-6), 0.2, Some(1e-6))])
        );
        assert!(why.contains("standard errors"), "{why}");
        let (b, why) = band_for(&identified(m, 4.0e-6, 1.0e-6));
        assert_eq!(b, POOR_FIT_BAND);
        assert!(why.contains("4.00 x the noise"), "{why}");
    }

    #[test]
    fn the_excitation_is_played_when_the_fit_is_poor_or_failed_or_asked_for() {
        let good = Ok(identified(vec![], 1.2e-6, 1.0e-6));
        let poor = Ok(identified(vec![], 1.6e-6, 1.0e-6));
        let failed: Result<Identified, String> = Err("too short".into());
        assert!(!excitation_needed(&good, Excite::Auto).0);
        assert!(excitation_needed(&poor, Excite::Auto).0);
        let (yes, why) = excitation_needed(&failed, Excite::Auto);
        assert!(yes && why.contains("too short"), "{why}");
        assert!(excitation_needed(&good, Excite::Always).0);
        assert!(!excitation_needed(&poor, Excite::Never).0);
        assert!(excitation_needed(&poor, Excite::Auto)
            .1
            .contains("1.60 x the noise"));
    }
}
