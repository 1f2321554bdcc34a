//! A Play's inline problem, solved off the node's message loop: on a blocking task, one at a
//! time, within the service's budget (`serve.budget_s`, from the Play's receipt). The loop
//! keeps taking Plays and solutions meanwhile; the 500 Hz thread is never involved.
//!
//! A solve that does not finish by the budget is answered with a reject naming it; it cannot be
//! stopped midway, so it goes on holding the one solver slot (later inline problems then wait,
//! and time out by their own budgets) and its result is dropped.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{mpsc, Semaphore};
use tokio::time::Instant;

use slew_msgs::{Play, Solution};

/// An inline problem's outcome, back on the node's loop: the Play, its id, its arrival number
/// (for ordering) and the solution or why there is none.
#[derive(Debug)]
pub(super) struct InlineSolved {
    pub seq: u64,
    pub play: Play,
    pub id: String,
    pub result: Result<Solution, String>,
}

/// Solve `play`'s inline problem as command `id` on a blocking task holding `slot`, and send
/// the outcome on `done` by `received + budget` at the latest.
pub(super) fn spawn_solve(
    slot: Arc<Semaphore>,
    budget: Duration,
    done: mpsc::UnboundedSender<InlineSolved>,
    seq: u64,
    play: Play,
    id: String,
) {
    let received = Instant::now();
    let (text, method, id2) = (play.problem_toml.clone(), play.method.clone(), id.clone());
    tokio::spawn(async move {
        let solve = async move {
            let permit = slot.acquire_owned().await;
            tokio::task::spawn_blocking(move || {
                let _slot = permit;
                crate::solve::solve_text(&text, &method, &id2)
            })
            .await
        };
        let result = match tokio::time::timeout_at(received + budget, solve).await {
            Ok(Ok(Ok(sol))) => Ok(sol),
            Ok(Ok(Err(e))) => Err(e.to_string()),
            Ok(Err(_)) => Err("solver task failed".into()),
            Err(_) => Err(format!(
                "timeout: the inline problem was not solved within the budget of {} s \
                 (serve.budget_s)",
                budget.as_secs_f64()
            )),
        };
        // the node's loop is gone only when it stops
        let _ = done.send(InlineSolved {
            seq,
            play,
            id,
            result,
        });
    });
}
