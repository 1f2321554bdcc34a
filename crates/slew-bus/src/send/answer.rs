//! The service's answer as `slew solve` gives it ([`answer`]: the solver's own types) and
//! prints it ([`render`]: its table or JSON, with the `command_id`).

use serde_json::json;
use slew_design::{CommandKind, Designed};
use slew_msgs::SolveCommandResponse;
use slew_solver::{PmpStatus, Solution, TailTerm, Verification};

use super::SendError;

/// The answer as `slew solve` would give it: the solver's [`Solution`] for the time-optimal
/// family (verified, `pmp` other than `not_applicable`), else a [`Designed`] command.
#[derive(Debug)]
pub enum Answer {
    Solved(Solution),
    Designed(Designed),
}

/// The response as the solver's own types (peer input: `None` when it does not make a command).
pub fn answer(r: &SolveCommandResponse, kind: CommandKind) -> Option<Answer> {
    // a command with polynomial pieces (a rate-limited one) is shown as a designed command
    let pmp = match r.pmp.as_str() {
        _ if !r.piece_starts.is_empty() => None,
        "optimal" => Some(PmpStatus::Optimal),
        "not_optimal" => Some(PmpStatus::NotOptimal),
        _ => None,
    };
    match pmp {
        Some(pmp) => {
            let n = r.tail_zeros_re.len();
            let ok = [
                r.tail_zeros_im.len(),
                r.tail_coefficients_re.len(),
                r.tail_coefficients_im.len(),
                r.tail_powers.len(),
            ]
            .iter()
            .all(|&l| l == n)
                && r.switch_times.len() == r.amplitudes.len();
            ok.then(|| {
                Answer::Solved(Solution {
                    switch_times: r.switch_times.clone(),
                    amplitudes: r.amplitudes.clone(),
                    slopes: Vec::new(),
                    fuel: None,
                    deflection: Vec::new(),
                    tail: (0..n)
                        .map(|i| TailTerm {
                            zero: [r.tail_zeros_re[i], r.tail_zeros_im[i]],
                            coefficient: [r.tail_coefficients_re[i], r.tail_coefficients_im[i]],
                            power: r.tail_powers[i],
                        })
                        .collect(),
                    final_value: r.final_value,
                    arrival_time: r.arrival_time,
                    verification: Verification {
                        pmp,
                        max_residual: r.max_residual,
                        peak_command: r.peak_command,
                    },
                    notes: Vec::new(),
                    solve_time_us: r.solve_time_us,
                })
            })
        }
        None => {
            let msg = r.solution(&kind.to_string())?;
            let command = crate::command::from_msg(&msg).ok()?;
            Some(Answer::Designed(Designed {
                kind,
                command,
                move_time: r.arrival_time,
                sample_period: None,
                notes: Vec::new(),
            }))
        }
    }
}

/// What `slew send` prints on stdout: the table of [`Answer`] (headed as `slew solve` heads
/// it: `label` for the time-optimal family) and the id, or the JSON of the answer with a
/// `command_id` field.
pub fn render(
    r: &SolveCommandResponse,
    kind: CommandKind,
    label: &str,
    json: bool,
) -> Result<String, SendError> {
    let a = answer(r, kind).ok_or_else(|| SendError::Call(format!(
        "the service answered {} with a command that does not check (switch times {}, amplitudes {}, tail {} terms)",
        r.command_id,
        r.switch_times.len(),
        r.amplitudes.len(),
        r.tail_zeros_re.len()
    )))?;
    if json {
        let mut v = match &a {
            Answer::Solved(s) => serde_json::to_value(s),
            Answer::Designed(d) => serde_json::to_value(d),
        }
        .map_err(|e| SendError::Call(e.to_string()))?;
        if let Some(o) = v.as_object_mut() {
            o.insert("command_id".into(), json!(r.command_id));
        }
        return serde_json::to_string_pretty(&v)
            .map(|s| s + "\n")
            .map_err(|e| SendError::Call(e.to_string()));
    }
    let table = match &a {
        Answer::Solved(s) => s.table(label),
        Answer::Designed(d) => d.table(),
    };
    Ok(format!("{table}command_id: {}\n", r.command_id))
}
