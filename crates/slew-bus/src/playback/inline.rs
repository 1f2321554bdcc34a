//! A Play's inline problems (one per axis it gives as a problem), solved off the node's message
//! loop: by one solver task, in order of arrival, one Play at a time on a blocking thread
//! (with `sync = "arrival"` the axes are solved together, [`crate::solve::solve_axes`]), within the service's budget
//! (`serve.budget_s`, from the Play's receipt). The loop keeps taking Plays and solutions
//! meanwhile; the 500 Hz thread is never involved.
//!
//! A solve that does not finish by its budget is answered with a reject naming it; it cannot be
//! stopped midway, so it is abandoned and its result dropped, and the next problem waits for it
//! to end (at most one solver thread), each until its own budget.

use std::time::Duration;

use tokio::sync::mpsc;
use tokio::time::Instant;

use super::request::PlayRequest;
use slew_msgs::{Play, Solution};

/// An inline problem for the solver task: its arrival number (for ordering), the Play (and as
/// checked), its id.
#[derive(Debug)]
pub(super) struct InlineRequest {
    pub seq: u64,
    pub play: Play,
    pub request: PlayRequest,
    pub id: String,
    pub received: Instant,
}

/// An inline problem's outcome, back on the node's loop: the request's fields and the
/// solutions (one per problem of the request, in its order) or why there are none (with the
/// index of the problem it is about, if one).
#[derive(Debug)]
pub(super) struct InlineSolved {
    pub seq: u64,
    pub play: Play,
    pub request: PlayRequest,
    pub id: String,
    pub result: Result<Vec<Solution>, (Option<usize>, String)>,
}

type Solving = tokio::task::JoinHandle<Result<Vec<Solution>, (usize, crate::solve::SolveFailure)>>;

/// Start the solver task (on the current tokio runtime): requests in, outcomes on `done`, each
/// by `received + budget`. It ends when the request sender is dropped.
pub(super) fn spawn_solver(
    budget: Duration,
    done: mpsc::UnboundedSender<InlineSolved>,
) -> mpsc::UnboundedSender<InlineRequest> {
    let (tx, mut rx) = mpsc::unbounded_channel::<InlineRequest>();
    tokio::spawn(async move {
        // an abandoned solve still running
        let mut running: Option<Solving> = None;
        while let Some(r) = rx.recv().await {
            let deadline = r.received + budget;
            let timeout = || {
                Err((
                    None,
                    format!(
                        "timeout: the inline problem was not solved within the budget of {} s \
                         (serve.budget_s)",
                        budget.as_secs_f64()
                    ),
                ))
            };
            // wait for an abandoned solve to end, at most until this one's budget
            let blocked = match running.as_mut() {
                Some(h) => tokio::time::timeout_at(deadline, h).await.is_err(),
                None => false,
            };
            let result = if blocked {
                timeout()
            } else {
                let texts: Vec<String> = r.request.problems().map(|(_, p)| p.to_string()).collect();
                let (method, id, sync) =
                    (r.play.method.clone(), r.id.clone(), r.request.sync_arrival);
                let mut h = tokio::task::spawn_blocking(move || {
                    let texts: Vec<&str> = texts.iter().map(String::as_str).collect();
                    crate::solve::solve_axes(&texts, &method, &id, sync)
                });
                running = None;
                match tokio::time::timeout_at(deadline, &mut h).await {
                    // (a result polled ready after its deadline is late all the same)
                    Ok(Ok(_)) if tokio::time::Instant::now() > deadline => timeout(),
                    Ok(Ok(Ok(sols))) => Ok(sols),
                    Ok(Ok(Err((i, e)))) => Err((Some(i), e.to_string())),
                    Ok(Err(_)) => Err((None, "solver task failed".into())),
                    Err(_) => {
                        running = Some(h);
                        timeout()
                    }
                }
            };
            // the node's loop is gone only when it stops
            let _ = done.send(InlineSolved {
                seq: r.seq,
                play: r.play,
                request: r.request,
                id: r.id,
                result,
            });
        }
    });
    tx
}
