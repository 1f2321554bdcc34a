//! One node run as its own process ([`run_node`]): under SCHED_FIFO if asked
//! ([`process_fifo`]), until SIGINT/SIGTERM or its duration ([`shutdown_signal`]).

use std::future::Future;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use ros2_client::Context;
use tokio::sync::watch;

use super::{fail, runtime};
use crate::config::BusConfig;
use crate::dds;

/// Run one node until SIGINT/SIGTERM or `duration` seconds, then print its report: the four
/// node subcommands (`serve`, `play`, `plant`, `record`). The process goes under SCHED_FIFO
/// first if `fifo` asks for it (see [`process_fifo`]), then the runtime and the DDS context
/// are made; `node` gets the configuration, the context and the stop signal. A failure to
/// start or of the node is exit code 1.
pub(super) fn run_node<R, E, F>(
    what: &'static str,
    cfg: Arc<BusConfig>,
    fifo: Option<i32>,
    duration: Option<Duration>,
    node: impl FnOnce(Arc<BusConfig>, Context, watch::Receiver<bool>) -> F,
    report: impl FnOnce(R),
) -> Result<(), ExitCode>
where
    F: Future<Output = Result<R, E>> + Send + 'static,
    R: Send + 'static,
    E: std::fmt::Display + Send + 'static,
{
    process_fifo(fifo);
    runtime()?.block_on(async move {
        let ctx = dds::context(&cfg).map_err(|e| fail(what, e))?;
        let (tx, rx) = watch::channel(false);
        let task = tokio::spawn(node(cfg, ctx, rx));
        shutdown_signal(duration).await;
        let _ = tx.send(true);
        let r = task
            .await
            .map_err(|e| fail(what, e))?
            .map_err(|e| fail(what, e))?;
        report(r);
        Ok(())
    })
}

/// Put the calling (main) thread under SCHED_FIFO at `priority` before the runtime and the DDS
/// participant exist, so their threads inherit it: the RustDDS event loop must not be preempted
/// by ordinary load while the real-time loop waits on its locks (priority inversion). The
/// real-time loop itself runs 10 above. No-op for `None`/0; failure is logged.
pub(super) fn process_fifo(priority: Option<i32>) {
    if let Some(p) = priority.filter(|p| *p > 0) {
        let p = (p - 10).max(1);
        match crate::rt::set_sched_fifo(p) {
            Ok(()) => tracing::info!("process threads under SCHED_FIFO {p}"),
            Err(e) => tracing::warn!("SCHED_FIFO {p} not permitted ({e}); normal scheduler"),
        }
    }
}

/// Resolves on SIGINT or SIGTERM, or after `duration`.
pub async fn shutdown_signal(duration: Option<Duration>) {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = match signal(SignalKind::terminate()) {
        Ok(s) => Some(s),
        Err(e) => {
            tracing::warn!("no SIGTERM handler: {e}");
            None
        }
    };
    let term_fut = async {
        match term.as_mut() {
            Some(t) => {
                t.recv().await;
            }
            None => std::future::pending::<()>().await,
        }
    };
    let dur = async {
        match duration {
            Some(d) => tokio::time::sleep(d).await,
            None => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {},
        _ = term_fut => {},
        _ = dur => {},
    }
}
