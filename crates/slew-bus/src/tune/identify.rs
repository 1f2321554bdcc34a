//! Step 2's identification: the driven joint fitted from the recording's window of the moves
//! ([`identify`]), on a thread at the solver workers' `nice` ([`niced`]).

use std::sync::Arc;

use crate::config::BusConfig;
use crate::demo::analyze_options;
use slew_identify::{DataOptions, FitOptions, Identified, ProblemBase};
use slew_recording::read::Recording;
use slew_solver::Problem;

/// Seconds of rest recorded before the first move's tick 0 in the identification window.
const LEAD_S: f64 = 0.2;

/// Run `f` on a thread of its own at the solver workers' `nice` (`serve.worker_nice`): the
/// fit and the recommendation take seconds of CPU, and the 500 Hz loops and the bus come
/// first.
pub(super) async fn niced<T: Send + 'static>(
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
pub(super) async fn identify(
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
